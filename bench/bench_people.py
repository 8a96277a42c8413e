"""Speed and memory of the whole `mvcap run` on real 4 x 1080p clips, one person and two (issue 12).

    python bench/bench_people.py [--frames 600] [--memory-frames 100 1000] [--runs 3]

Pose2Sim's demo clips (`python scripts/fetch_pose2sim_demo.py`) are 100 frames long; each camera's clip is
looped back and forth (so the motion has no jump) into an N-frame H.264 video, cached under
~/.cache/mvcap-data/loops/. For Demo_SinglePerson (one person) and Demo_MultiPerson (two participants and an
experimenter) it prints, on the same machine in the same run:

- the reference (issue 29): the bare PyAV decode of the four streams to full-frame RGB24, one stream after the
  other, as four-view frames per second; it does not change when mvcap's own decoding does. Beside it the
  floor, the same decode without the colour conversion, and mvcap's synced decoding alone;
- the whole `mvcap run` (sync, detection of every person, association, triangulation, fit, exports, report),
  median wall time over ``--runs`` runs in fresh output folders, as four-view frames per second, and its ratio
  to the reference; with ``--baseline TREE`` (a checkout of older mvcap code), the same runs of that code,
  alternating with today's, so that both see the same load;
- with ``--short``, the same on the original 100-frame single-person clip, with the fit stage's share of the run;
- the peak resident memory of `mvcap run` at each of ``--memory-frames`` lengths.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
from common import header  # noqa: E402
from fetch_pose2sim_demo import demo_root  # noqa: E402

LOOPS = Path.home() / ".cache" / "mvcap-data" / "loops"
POSE2SIM_ROOT: Path | None = None


def looped(demo: str, frames: int) -> Path:
    """Folder with cam01..cam04.mp4: the demo's clips looped back and forth to ``frames`` frames (cached)."""
    from mvcap.io.video import iter_frames, probe, write_video

    out = LOOPS / f"{demo}_{frames}"
    src = POSE2SIM_ROOT / demo / "videos"
    if (out / "done").is_file():
        return out
    out.mkdir(parents=True, exist_ok=True)
    for video in sorted(src.glob("cam*.mp4")):
        clip = [f.image for f in iter_frames(video)]
        order = list(range(len(clip))) + list(range(len(clip) - 2, 0, -1))  # 0..99..1: no jump at the seam
        picks = [clip[order[i % len(order)]] for i in range(frames)]
        write_video(out / video.name, picks, fps=probe(video).fps)
    (out / "done").write_text("ok")
    return out


def reference_rates(folder: Path) -> tuple[float, float]:
    """(RGB24, no conversion): four-view frames per second of the bare PyAV decode of ``folder``'s cam*.mp4, one
    stream after the other, to full-frame RGB24 arrays, and of the same decode without the colour conversion."""
    import av

    videos = sorted(folder.glob("cam*.mp4"))
    rates = []
    for convert in (True, False):
        t0, n = time.perf_counter(), 0
        for video in videos:
            with av.open(str(video)) as container:
                for frame in container.decode(video=0):
                    if convert:
                        frame.to_ndarray(format="rgb24")
                    n += 1
        rates.append(n / len(videos) / (time.perf_counter() - t0))
    return rates[0], rates[1]


def decode_rate(folder: Path, calib: Path) -> float:
    """Four-view frames per second of mvcap's synced decoding alone."""
    from mvcap.calib.io import load_rig
    from mvcap.io.timeline import build_sync_table, iter_synced_frames
    from mvcap.io.video import packet_timestamps

    videos = sorted(folder.glob("cam*.mp4"))
    rig = load_rig(calib)
    table = build_sync_table([packet_timestamps(v) for v in videos], [rig[v.stem].name for v in videos])
    t0 = time.perf_counter()
    n = sum(1 for _ in iter_synced_frames([str(v) for v in videos], table))
    return n / (time.perf_counter() - t0)


def run_once(folder: Path, calib: Path, out: Path, tree: Path | None = None) -> tuple[float, float, dict]:
    """(seconds, peak RSS in GB, summary) of one `mvcap run` in a child process (of the mvcap code in ``tree``, a
    checkout, when given; else the installed one)."""
    videos = sorted(str(v) for v in folder.glob("cam*.mp4"))
    # VmHWM, the peak of this process's own memory (ru_maxrss would also count the parent's at the fork)
    cmd = [
        sys.executable,
        "-c",
        "import sys; from mvcap.cli.main import entry\n"
        "try:\n    entry(sys.argv[1:])\nfinally:\n"
        "    hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]\n"
        "    sys.stderr.write('MAXRSS %s\\n' % hwm)",
        "run",
        *videos,
        "--calib",
        str(calib),
        "-o",
        str(out),
        "--json",
    ]
    env = None if tree is None else {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    secs = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"mvcap run failed ({p.returncode}): {p.stderr[-2000:]}")
    rss_kb = max(int(line.split()[1]) for line in p.stderr.splitlines() if line.startswith("MAXRSS"))
    return secs, rss_kb / 1024**2, json.loads(p.stdout)


def speed_rows(demo: str, folder: Path, calib: Path, frames: int, runs: int, baseline: Path | None, tmp: Path):
    """The speed table's rows for one clip: the reference decodes, then today's code (and the baseline's), alternating."""
    ref, floor = reference_rates(folder)
    synced = decode_rate(folder, calib)
    print(f"| {demo} | {frames} | reference (PyAV to RGB24) | {ref:.1f} | | | 1.000 | |")
    print(f"| {demo} | {frames} | floor (PyAV, no conversion) | {floor:.1f} | | | {floor / ref:.3f} | |")
    print(f"| {demo} | {frames} | mvcap's synced decoding alone | {synced:.1f} | | | {synced / ref:.3f} | |")
    trees = {"today": None} if baseline is None else {"today": None, f"baseline ({baseline.name})": baseline}
    times: dict[str, list[float]] = {k: [] for k in trees}
    fit_share: dict[str, list[float]] = {k: [] for k in trees}
    for r in range(runs):
        for label, tree in trees.items():
            out = tmp / f"{demo}_{frames}_{label.split()[0]}_{r}"
            secs, _, _ = run_once(folder, calib, out, tree)
            times[label].append(secs)
            stages = json.loads((out / "run.json").read_text())["stages"]
            fit_share[label].append(stages["fit"]["seconds"] / secs)
    for label in trees:
        med = float(np.median(times[label]))
        share = float(np.median(fit_share[label]))
        print(
            f"| {demo} | {frames} | whole `mvcap run`, {label} | {frames / med:.1f} | {med:.1f} | {100 * share:.0f} % | "
            f"{frames / med / ref:.3f} | {', '.join(f'{t:.1f}' for t in times[label])} |"
        )
    return times


def main() -> None:
    global POSE2SIM_ROOT
    POSE2SIM_ROOT = demo_root()
    if POSE2SIM_ROOT is None:
        raise SystemExit("Pose2Sim's demo clips are not fetched: run `python scripts/fetch_pose2sim_demo.py`")
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--memory-frames", type=int, nargs="*", default=[100, 1000])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--baseline", type=Path, default=None, help="a checkout of older mvcap code, run alternately")
    ap.add_argument("--short", action="store_true", help="also the original 100-frame single-person clip")
    ap.add_argument("--clips", nargs="*", default=["Demo_SinglePerson", "Demo_MultiPerson"])
    a = ap.parse_args()
    print(
        header(
            "Whole `mvcap run` on real 4 x 1080p clips against the bare decode: speed and memory (issues 12, 29)",
            "python bench/bench_people.py " + " ".join(sys.argv[1:]),
        )
    )
    print(f"- load average at the start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print(
        "| clip | frames | what | four-view frames/s | median (s) | fit stage's share | ratio to the reference | runs (s) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        if a.short:
            demo = "Demo_SinglePerson"
            calib = POSE2SIM_ROOT / demo / "calibration" / "Calib.qca.txt"
            speed_rows(demo, POSE2SIM_ROOT / demo / "videos", calib, 100, a.runs, a.baseline, Path(tmp))
        for demo in a.clips if a.frames else ():
            calib = POSE2SIM_ROOT / demo / "calibration" / "Calib.qca.txt"
            speed_rows(demo, looped(demo, a.frames), calib, a.frames, a.runs, a.baseline, Path(tmp))
        print(f"- load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
        if a.memory_frames:
            print("\n| clip | frames | peak RSS of `mvcap run` (GB) |\n|---|---|---|")
        for demo in a.clips if a.memory_frames else ():
            calib = POSE2SIM_ROOT / demo / "calibration" / "Calib.qca.txt"
            for n in a.memory_frames:
                _, gb, _ = run_once(looped(demo, n), calib, Path(tmp) / f"mem_{demo}_{n}")
                print(f"| {demo} | {n} | {gb:.2f} |")


if __name__ == "__main__":
    main()
