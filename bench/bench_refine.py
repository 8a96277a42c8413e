"""Refinement: accuracy and ms per frame on synthetic 4-view captures with known ground truth.

2D comes from the true keypoints of the default body model (BlazePose-33
regressor), projected into a 4-camera 1080p ring rig, either noise-free or
with realistic corruption (σ = 3 px, 5 % missed joints, 1 % left/right swaps).
The whole pipeline after detection runs: robust triangulation, the fit to the
triangulated keypoints, the multi-view refinement. The baseline, measured in
the same run, fits each frame on its own (no batching over frames, no
temporal term) on the first frames and reports its ms per frame.

Usage: python bench/bench_refine.py [--frames 300] [--baseline-frames 10] [--threads 2] [--out bench/RESULTS.md]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from common import emit, header  # noqa: E402

from mvcap.body import BodyModel  # noqa: E402
from mvcap.body.priors import load_pose_prior  # noqa: E402
from mvcap.synth.rigs import ring_rig  # noqa: E402
from mvcap.eval.metrics import evaluate_joints  # noqa: E402
from mvcap.fit.filters import jitter  # noqa: E402
from mvcap.fit.refine import RefineConfig  # noqa: E402
from mvcap.fit.stage import SequenceFitSettings, fit_sequence, make_result  # noqa: E402
from mvcap.synth.bodies import make_capture  # noqa: E402
from mvcap.synth.keypoints import DetectorNoise  # noqa: E402
from mvcap.geometry.triangulation import triangulate_sequence  # noqa: E402


def run_fit(model, rig, dets, config, filter_method="none"):
    t0 = time.perf_counter()
    tri = triangulate_sequence(rig, dets)
    fit = fit_sequence(
        model, rig, dets, tri, load_pose_prior(), SequenceFitSettings(config, filter_method=filter_method, fps=30.0)
    )
    return (
        time.perf_counter() - t0,
        make_result(model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z", fit.calibration),
        fit.jitter,
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--baseline-frames", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = BodyModel.load()
    rig = ring_rig()
    cfg = RefineConfig()
    warm = make_capture(model, rig, T=20)  # one-time costs (regressors, allocator) out of the timings
    run_fit(model, rig, warm.detections, cfg, "butterworth")
    lines = []
    for label, kw in (
        ("noise-free", {}),
        ("σ=3 px, 5% missed, 1% swaps", {"noise": DetectorNoise(px=3.0, miss_rate=0.05, swap_rate=0.01), "seed": 1}),
    ):
        cap = make_capture(model, rig, T=args.frames, **kw)
        runs = [run_fit(model, rig, cap.detections, cfg, "butterworth") for _ in range(args.repeats)]
        secs = float(np.median([r[0] for r in runs]))
        _, res, jit = runs[0]
        m = evaluate_joints(res.joints, cap.joints)
        truth_jitter = jitter(cap.joints, 30.0)
        lines.append(
            f"| {label} | {args.frames} | {1000 * m['mpjpe']:.1f} | {1000 * m['pa_mpjpe']:.1f} | {np.nanmedian(res.reproj_error_px):.2f} | "
            f"{1000 * secs / args.frames:.1f} | {jit['fit']:.2f} / {jit['filtered']:.2f} (truth {truth_jitter:.2f}) |"
        )
        print(lines[-1], flush=True)
    # baseline: the same fit frame by frame (no batching, no temporal term)
    cap = make_capture(model, rig, T=args.baseline_frames)
    single = replace(cfg, w_smooth=0.0)
    t0 = time.perf_counter()
    for t in range(args.baseline_frames):
        dets = {
            n: type(d)(
                d.camera,
                d.keypoints[t : t + 1],
                d.box[t : t + 1],
                d.present[t : t + 1],
                d.keypoint_set,
                d.times[t : t + 1],
            )
            for n, d in cap.detections.items()
        }
        run_fit(model, rig, dets, single)
    base_ms = 1000 * (time.perf_counter() - t0) / args.baseline_frames
    ours_ms = float(lines[0].split("|")[6])
    text = (
        header(
            "Refinement on synthetic 4-view captures",
            f"python bench/bench_refine.py --frames {args.frames} --threads {args.threads} --repeats {args.repeats}",
        )
        + f"- median of {args.repeats} runs after a warm-up fit; timed: triangulation + 3D stage + multi-view refinement + Butterworth filter\n\n"
        + "| 2D | frames | MPJPE mm | PA-MPJPE mm | median reproj px | ms / frame | jitter m/s² fit / filtered |\n|---|---|---|---|---|---|---|\n"
        + "\n".join(lines)
        + f"\n\n- baseline (each frame fitted alone, no batching): {base_ms:.1f} ms / frame over {args.baseline_frames} frames; "
        + f"batched over the sequence: {ours_ms:.1f} ms / frame ({base_ms / ours_ms:.1f}x faster)\n"
        + "- targets (issue 6): MPJPE ≤ 25 mm and PA-MPJPE ≤ 18 mm with noise, ≤ 5 mm noise-free; ≤ 5 ms per frame\n"
    )
    emit(text, args.out)


if __name__ == "__main__":
    main()
