"""``mvcap batch`` throughput: the same small synthetic trials on 1 and on 2 local workers, in the same run.

Each measurement is a whole ``mvcap batch`` command into a fresh output folder (the CLI's start, the
worker processes' start, the trials and the summary), repeated with 1 and 2 workers alternately so that
load from other jobs falls on both. The machine's load average is recorded beside every run.

Scheduling overhead per trial, two ways: the median gap on a worker between the end of one trial's task and
the start of the next (dispatch and result handling), and all the time the worker slots were not inside a
trial's task, (batch wall time x workers - sum of the tasks' wall times) / trials, which adds the worker
processes' start and the idle slots at the tail of the batch. The command's own start and the summary are given apart.

Usage: python bench/bench_batch.py [--trials 8] [--seconds 1] [--size 256x192] [--repeats 3] [--out bench/RESULTS.md]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import emit, header  # noqa: E402

MVCAP = [sys.executable, "-m", "mvcap.cli.main"]


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def make_session(root: Path, trials: int, seconds: float, size: str) -> Path:
    """A Pose2Sim-layout session of ``trials`` synthetic trials (one seed each, each rig in the trial's own calibration/)."""
    session = root / "session"
    for i in range(trials):
        cap = root / f"synth{i}"
        subprocess.run(
            [
                *MVCAP,
                "synth",
                str(cap),
                "--cameras",
                "3",
                "--seconds",
                str(seconds),
                "--size",
                size,
                "--seed",
                str(i),
                "--no-offsets",
            ],
            check=True,
            capture_output=True,
        )
        trial = session / f"trial{i:02d}"
        (trial / "calibration").mkdir(parents=True)
        shutil.move(str(cap / "rig.yaml"), trial / "calibration" / "rig.yaml")
        (cap / "gt_smpl.npz").unlink()
        shutil.move(str(cap), trial / "videos")
    return session


def one_batch(session: Path, out: Path, workers: int) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    before = load()
    t0 = time.perf_counter()
    subprocess.run(
        [*MVCAP, "batch", str(session), "-o", str(out), "--workers", str(workers), "--export", "npz"],
        check=True,
        capture_output=True,
    )
    command_s = time.perf_counter() - t0
    study = json.loads((out / "study.json").read_text())
    tasks = [t["seconds"] for t in study["trials"]]
    stages = [json.loads((out / t["trial"] / "run.json").read_text())["stages"] for t in study["trials"]]
    stage_s = [sum(s.get("seconds") or 0 for s in st.values()) for st in stages]
    wall = study["wall_s"]
    by_worker: dict[int, list[dict]] = {}
    for t in study["trials"]:
        by_worker.setdefault(t["pid"], []).append(t)
    gaps = []  # between one trial's end and the next one's start on the same worker: dispatch and result handling
    for ts in by_worker.values():
        ts.sort(key=lambda t: t["started"])
        gaps += [b["started"] - a["finished"] for a, b in zip(ts, ts[1:])]
    return {
        "workers": workers,
        "command_s": command_s,
        "batch_s": wall,
        "task_s": tasks,
        "stage_s": stage_s,
        "idle_s_per_trial": (wall * workers - sum(tasks)) / len(tasks),
        "gap_s": statistics.median(gaps) if gaps else 0.0,
        "load_before": before,
        "load_after": load(),
        "failed": study["counts"]["failed"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--size", default="256x192")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=None, help="append the section to this markdown file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        root = Path(tmp)
        session = make_session(root, args.trials, args.seconds, args.size)
        runs = []
        for r in range(args.repeats):
            for workers in (1, 2) if r % 2 == 0 else (2, 1):
                res = one_batch(session, root / "out", workers)
                runs.append(res)
                print(
                    f"repeat {r + 1}, {workers} worker(s): batch {res['batch_s']:.1f} s, command {res['command_s']:.1f} s, "
                    f"gap {res['gap_s']:.3f} s, idle {res['idle_s_per_trial']:.2f} s/trial, load {res['load_before']} -> {res['load_after']}",
                    flush=True,
                )
    by = {w: [x for x in runs if x["workers"] == w] for w in (1, 2)}
    med = {w: statistics.median(x["batch_s"] for x in by[w]) for w in (1, 2)}
    cmd = {w: statistics.median(x["command_s"] for x in by[w]) for w in (1, 2)}
    over = {w: statistics.median(x["idle_s_per_trial"] for x in by[w]) for w in (1, 2)}
    gap = {w: statistics.median(x["gap_s"] for x in by[w]) for w in (1, 2)}
    trial_1t = statistics.median(
        s for x in by[2] for s in x["stage_s"]
    )  # one trial's stages, 1 thread (2 workers on 2 cores)
    trial_2t = statistics.median(s for x in by[1] for s in x["stage_s"])
    speedup = med[1] / med[2]
    lines = [
        header(
            "Batches: `mvcap batch` on 1 and 2 local workers (issue 15)",
            f"python bench/bench_batch.py --trials {args.trials} --seconds {args.seconds:g} --size {args.size} --repeats {args.repeats}",
        ),
        f"- {args.trials} synthetic trials (`mvcap synth --cameras 3 --seconds {args.seconds:g} --size {args.size}`, one seed each) in a Pose2Sim-layout "
        "session, `--export npz`; 1 and 2 workers alternated, each a fresh output folder; medians of "
        f"{args.repeats} runs",
        "",
        "| workers | threads / trial | batch s (median) | runs | command s (with CLI start + summary) | one trial's stages s | gap between trials s | idle s / trial | load before -> after |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for w in (1, 2):
        each = ", ".join(f"{x['batch_s']:.1f}" for x in by[w])
        loads = "; ".join(f"{x['load_before']} -> {x['load_after']}" for x in by[w])
        stages = trial_2t if w == 1 else trial_1t
        lines.append(
            f"| {w} | {max(1, (os.cpu_count() or 1) // w)} | {med[w]:.1f} | {each} | {cmd[w]:.1f} | {stages:.2f} | {gap[w]:.3f} | {over[w]:.2f} | {loads} |"
        )
    lines += [
        "",
        f"- speed-up of 2 workers over 1: **{speedup:.2f}x** (target >= 1.6x: {'met' if speedup >= 1.6 else f'missed by {1.6 - speedup:.2f}'})",
        f"- scheduling overhead: gap between trials on a worker **{max(gap.values()):.3f} s**, all idle worker time "
        f"**{max(over.values()):.2f} s per trial** at most (target <= 1 s: {'met' if max(over.values()) <= 1.0 else 'met by the gap, missed by all idle time' if max(gap.values()) <= 1.0 else 'missed'})",
        f"- failed trials: {sum(x['failed'] for x in runs)}",
    ]
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
