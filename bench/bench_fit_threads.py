"""The fit stage's time against torch's thread count and OpenMP's wait policy, on a real run folder.

The fit evaluates small tensors (a few hundred frames × 286 vertices) some 200 times. With two OpenMP threads
that spin between parallel regions (OpenMP's default "active" wait), a busy second core makes every region wait
for a thread that is not running: the same fit then takes several times longer. This benchmark times
``fit_sequence`` (the fit stage of ``mvcap run`` after the estimator, which the default fit of a clip where every
keypoint is seen does not run) on the detections and triangulation of an existing run folder, each configuration in
a fresh process (the wait policy is read when OpenMP loads), alternating the configurations, and prints the median
per configuration and its ratio to the first one (the baseline: 2 threads, the default wait policy).

Usage: python bench/bench_fit_threads.py RUN CALIB [--repeats 3] [--out bench/RESULTS.md]
(RUN: a folder written by ``mvcap run`` with triangulation.npz and detections/; CALIB: its calibration file)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import emit, header  # noqa: E402

#: (label, torch threads, OMP_WAIT_POLICY or None for OpenMP's own default)
CONFIGS = (
    ("2 threads, default wait", 2, None),
    ("2 threads, passive wait", 2, "PASSIVE"),
    ("1 thread", 1, None),
)

_CHILD = r"""
import json, sys, time
from pathlib import Path
import torch
from mvcap.body import BodyModel
from mvcap.body.priors import load_pose_prior
from mvcap.calib.io import load_rig
from mvcap.detect.store import load_detections
from mvcap.fit.stage import SequenceFitSettings, fit_sequence
from mvcap.geometry.triangulation import Triangulation
from mvcap.run.sections import FitSettings

run, calib, threads = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
torch.set_num_threads(threads)
fps = json.loads((run / "run.json").read_text())["stages"]["sync"]["fps"]
tri = Triangulation.load(run / "triangulation.npz")
dets = load_detections(run, tri.camera_names)
fs = FitSettings()
args = (BodyModel.load(), load_rig(calib), dets, tri, load_pose_prior(fs.pose_prior))
t = time.perf_counter()
fit_sequence(*args, SequenceFitSettings(fs.solver, fs.refine, "none", fps))
print(json.dumps({"seconds": time.perf_counter() - t, "frames": tri.n_frames}))
"""


def time_once(run: Path, calib: Path, threads: int, policy: str | None) -> dict:
    """One fit in a fresh process: {"seconds", "frames"}."""
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if policy is not None:
        env["OMP_WAIT_POLICY"] = policy
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(run), str(calib), str(threads)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("calib", type=Path)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    times: dict[str, list[float]] = {label: [] for label, _, _ in CONFIGS}
    frames = 0
    for _ in range(args.repeats):  # alternating, so that the machine's load falls on every configuration alike
        for label, threads, policy in CONFIGS:
            r = time_once(args.run, args.calib, threads, policy)
            times[label].append(r["seconds"])
            frames = r["frames"]
            print(f"{label}: {r['seconds']:.1f} s", file=sys.stderr, flush=True)
    load = os.getloadavg()
    base = statistics.median(times[CONFIGS[0][0]])
    lines = [
        header(
            "The fit stage against threads and OpenMP's wait policy",
            f"python bench/bench_fit_threads.py {args.run} {args.calib} --repeats {args.repeats}",
        ),
        f"- {frames} frames; load average at the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}\n",
        "| configuration | runs (s) | median (s) | ms / frame | ratio to the first |",
        "|---|---|---|---|---|",
    ]
    for label, _, _ in CONFIGS:
        med = statistics.median(times[label])
        runs = ", ".join(f"{t:.1f}" for t in times[label])
        lines.append(f"| {label} | {runs} | {med:.1f} | {1000 * med / frames:.0f} | {med / base:.2f} |")
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
