"""What grows with the clip's length in `mvcap run`'s stages after detection (issue 12): peak resident memory
of each stage on a synthetic gait capture of T frames (4 cameras, BlazePose-33, σ = 2 px), one fresh process
per length.

    python bench/bench_memory.py [--frames 100 1000 3000] [--window 300]

For each T it prints the process's peak resident set (VmHWM, reset before each stage through
/proc/self/clear_refs) after start-up and the body model, during the triangulation, the fit
(:func:`mvcap.fit.stage.fit_sequence`: both its stages, the keypoint calibration and the filter) and making the
result, the slope in MB per 1000 frames between the shortest and the longest clip, and the fitted joints'
MPJPE against the truth. ``--window 0`` fits the whole sequence at once (the fit before windows), for the baseline.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import header  # noqa: E402


def _hwm_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def _reset_hwm() -> None:
    Path("/proc/self/clear_refs").write_text("5")  # resets the peak resident set to the current one


def child(T: int, window: int) -> dict:
    """Run the stages on T frames in this process; {stage: peak MB}."""
    import torch

    from mvcap.body import BodyModel
    from mvcap.body.priors import load_pose_prior
    from mvcap.synth.rigs import ring_rig
    from mvcap.eval.metrics import evaluate_joints
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import SequenceFitSettings, fit_sequence, make_result
    from mvcap.detect.store import load_detections
    from mvcap.geometry.triangulation import triangulate_sequence

    torch.set_num_threads(1)
    model = BodyModel.load()
    rig = ring_rig(4)
    with (
        tempfile.TemporaryDirectory() as tmp
    ):  # the capture is made in another process: its meshes stay out of this one's memory
        subprocess.run([sys.executable, __file__, "--make", str(T), tmp], check=True)
        dets = load_detections(tmp, rig.names)
        truth = np.load(Path(tmp) / "joints.npy")
    out = {"start": _hwm_mb()}
    _reset_hwm()
    tri = triangulate_sequence(rig, dets)
    out["triangulate"] = _hwm_mb()
    _reset_hwm()
    t0 = time.perf_counter()
    cfg = RefineConfig(window_frames=window)
    fit = fit_sequence(
        model, rig, dets, tri, load_pose_prior(), SequenceFitSettings(cfg, filter_method="butterworth", fps=30.0)
    )
    seconds = time.perf_counter() - t0
    out["fit"] = _hwm_mb()
    _reset_hwm()
    res = make_result(model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z", fit.calibration)
    out["result"] = _hwm_mb()
    m = evaluate_joints(res.joints, truth)
    return {"mb": out, "mpjpe_mm": 1000 * m["mpjpe"], "pa_mpjpe_mm": 1000 * m["pa_mpjpe"], "fit_s": seconds}


def make(T: int, folder: str) -> None:
    """The synthetic capture of T frames: FOLDER/detections/CAM.npz and joints.npy (T, 24, 3) metres."""
    from mvcap.body import BodyModel
    from mvcap.synth.rigs import ring_rig
    from mvcap.detect.store import save_detections
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise

    cap = make_capture(BodyModel.load(), ring_rig(4), T=T, noise=DetectorNoise(px=2.0), seed=1)
    save_detections(folder, cap.detections)
    np.save(Path(folder) / "joints.npy", cap.joints)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, nargs="+", default=[100, 1000, 3000])
    ap.add_argument("--window", type=int, default=300, help="the fit's window_frames (0: the whole sequence at once)")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--make", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.make:
        make(int(args.make[0]), args.make[1])
        return
    if args.child:
        print(json.dumps(child(args.child, args.window)))
        return
    print(
        header(
            "bench_memory",
            f"python bench/bench_memory.py --frames {' '.join(map(str, args.frames))} --window {args.window}",
        )
    )
    rows = {}
    for T in args.frames:
        res = subprocess.run(
            [sys.executable, __file__, "--child", str(T), "--window", str(args.window)],
            capture_output=True,
            text=True,
            check=True,
        )
        got = json.loads(res.stdout.strip().splitlines()[-1])
        rows[T] = got["mb"]
        print(
            f"T={T:5d}: "
            + ", ".join(f"{k} {v:.0f} MB" for k, v in rows[T].items())
            + f"; fit {got['fit_s']:.1f} s, MPJPE {got['mpjpe_mm']:.1f} mm, PA-MPJPE {got['pa_mpjpe_mm']:.1f} mm",
            flush=True,
        )
    lo, hi = min(rows), max(rows)
    if hi > lo:
        print(
            "slope, MB per 1000 frames: "
            + ", ".join(f"{k} {1000 * (rows[hi][k] - rows[lo][k]) / (hi - lo):.0f}" for k in rows[lo])
        )


if __name__ == "__main__":
    main()
