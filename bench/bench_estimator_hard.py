"""Where the learned estimator must pay: the fit with the estimator (start + anchor) against ``--estimator none``.

Synthetic captures with exact ground truth (:func:`mvcap.synth.bodies.make_capture`: the default body model
doing a procedural motion, projected into a 4-camera 1080p ring rig, 3 px detector noise, 5 % of joints
missed), their 2D corrupted as real detectors corrupt it:

* ``easy``: as drawn;
* ``occluded``: 30 % of the joints occluded in every view and frame, as a detector reports them: a
  guessed position (off by a Gaussian of 8 % of the person's height in pixels) with a low confidence (0.2-0.5);
* ``two_cameras``: two adjacent cameras only;
* ``hidden_hip``: the left hip unseen by every camera for one second;
* ``view_flipped``: one camera's left/right labels swapped for one second;
* ``view_lost``: one camera loses the person for one second.

Each case runs the pipeline after detection (triangulation, then the fit as ``mvcap run`` runs it) twice:
from the triangulated keypoints (``--estimator none``) and from the estimator, which then anchors the fit
(the default). Scores: MPJPE of the 24 SMPL joints after the fit, mm, over the frames both call valid,
median over motions and seeds; for the one-second cases also over that second alone (where the estimator
has work to do: the rest of the clip is the easy case).

Usage: python bench/bench_estimator_hard.py [--weights default] [--frames 60] [--seeds 2] [--threads 2] [--out bench/RESULTS.md]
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
from mvcap.calib.camera import Rig  # noqa: E402
from mvcap.synth.rigs import ring_rig  # noqa: E402
from mvcap.estimator.inference import InferenceSettings, estimate_sequence, load_estimator  # noqa: E402
from mvcap.fit.refine import RefineConfig  # noqa: E402
from mvcap.fit.stage import SequenceFitSettings, FitStart, body_joints, estimator_frames, fit_sequence  # noqa: E402
from mvcap.synth.bodies import make_capture  # noqa: E402
from mvcap.synth.keypoints import DetectorNoise  # noqa: E402
from mvcap.geometry.triangulation import triangulate_sequence  # noqa: E402
from mvcap.skeletons import get_keypoint_set  # noqa: E402

CASES = ("easy", "occluded", "two_cameras", "hidden_hip", "view_flipped", "view_lost")
MOTIONS = ("gait", "squat")


SECOND_CASES = ("hidden_hip", "view_flipped", "view_lost")


def fit_none_and_default(model, prior, estimator, rig: Rig, dets, settings: SequenceFitSettings):
    """The pipeline after detection as ``mvcap run`` runs it, twice: from the triangulated keypoints
    (``--estimator none``) and from the estimator's start, which then anchors the fit (the default).

    estimator: (net, its config) from ``load_estimator``; dets: one Detections per camera of ``rig``.
    Returns (none, default, estimate): the two fits and the estimate the second started from. As in the run, the
    estimator runs only on the frames where its output has weight (``estimator_frames``; NaN elsewhere); where
    there are none, the default is the first fit and the estimate None.
    """
    net, est_cfg = estimator
    tri = triangulate_sequence(rig, dets)
    none = fit_sequence(model, rig, dets, tri, prior, settings)
    frames = estimator_frames(model, rig, dets, tri, settings.solver, settings.fps)
    if not frames.any():
        return none, none, None
    e = estimate_sequence(net, est_cfg, rig, dets, tri, InferenceSettings(batch_size=32), frames)
    default = fit_sequence(model, rig, dets, tri, prior, settings, FitStart(e.params, e.joint_sigma, e.estimated))
    return none, default, e


def corrupted_second(fps: float) -> slice:
    """The frames the one-second cases corrupt: ``fps`` frames from frame fps/2."""
    return slice(int(fps // 2), int(fps // 2 + fps))


def corrupt(case: str, rig: Rig, dets: dict, fps: float, rng: np.random.Generator):
    """(rig, detections) of ``case`` from a clean capture's; the one-second cases corrupt :func:`corrupted_second`."""
    dets = {n: replace(d, keypoints=d.keypoints.copy(), present=d.present.copy()) for n, d in dets.items()}
    kset = get_keypoint_set(next(iter(dets.values())).keypoint_set)
    span = corrupted_second(fps)
    if case == "occluded":
        for d in dets.values():
            kp = d.keypoints
            hit = (rng.random(kp.shape[:2]) < 0.3) & (kp[..., 2] > 0)
            height = np.nanmax(kp[..., 1], 1) - np.nanmin(kp[..., 1], 1)  # (T,) pixels
            kp[..., :2] += np.where(
                hit[..., None], rng.normal(0, 1, kp.shape[:2] + (2,)) * 0.08 * height[:, None, None], 0.0
            )
            kp[..., 2] = np.where(hit, rng.uniform(0.2, 0.5, kp.shape[:2]), kp[..., 2])
    elif case == "two_cameras":
        keep = rig.names[:2]
        rig = Rig([rig[n] for n in keep])
        dets = {n: dets[n] for n in keep}
    elif case == "hidden_hip":
        for d in dets.values():
            d.keypoints[span, kset.index("left_hip"), 2] = 0.0
    elif case == "view_flipped":
        d = dets[rig.names[1]]
        d.keypoints[span] = d.keypoints[span][:, kset.flip_permutation]
    elif case == "view_lost":
        d = dets[rig.names[1]]
        d.keypoints[span, :, 2] = 0.0
        d.present[span] = False
    return rig, dets


def score(model, params, valid, truth) -> float:
    joints = body_joints(model, params)
    return float(np.linalg.norm(joints[valid] - truth[valid], axis=-1).mean() * 1000)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights", default="default")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument(
        "--fit", action="append", default=[], help="KEY=VALUE: a RefineConfig setting for both fits (e.g. w_anchor=10)"
    )
    ap.add_argument("--keypoint-set", default="blazepose33")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    fps = 30.0
    model = BodyModel.load()
    prior = load_pose_prior()
    estimator = load_estimator(args.weights)
    cfg = replace(RefineConfig(), **{k: float(v) for k, v in (a.split("=", 1) for a in args.fit)})
    cases = args.cases.split(",")
    rows, t0 = [], time.perf_counter()
    for case in cases:
        none, est, none_s, est_s = [], [], [], []
        for motion in MOTIONS:
            for seed in range(args.seeds):
                rig0 = ring_rig(4, size=(1920, 1080), f=1400.0)
                cap = make_capture(
                    model,
                    rig0,
                    args.frames,
                    fps,
                    motion,
                    args.keypoint_set,
                    noise=DetectorNoise(px=3.0, miss_rate=0.05),
                    seed=seed,
                )
                rig, dets = corrupt(case, rig0, cap.detections, fps, np.random.default_rng(100 + seed))
                a, b, _ = fit_none_and_default(model, prior, estimator, rig, dets, SequenceFitSettings(cfg, fps=fps))
                valid = a.valid & b.valid
                none.append(score(model, a.params, valid, cap.joints))
                est.append(score(model, b.params, valid, cap.joints))
                if case in SECOND_CASES:
                    second = np.zeros_like(valid)
                    second[corrupted_second(fps)] = True
                    none_s.append(score(model, a.params, valid & second, cap.joints))
                    est_s.append(score(model, b.params, valid & second, cap.joints))
        n, e = float(np.median(none)), float(np.median(est))
        ns, es = (float(np.median(none_s)), float(np.median(est_s))) if none_s else (None, None)
        rows.append((case, n, e, ns, es))
        second = f"; that second: none {ns:.1f} mm, estimator {es:.1f} mm ({100 * (es / ns - 1):+.0f} %)" if ns else ""
        print(
            f"{case}: none {n:.1f} mm, estimator {e:.1f} mm ({100 * (e / n - 1):+.0f} %){second}",
            file=sys.stderr,
            flush=True,
        )
    lines = [
        header(
            "estimator where it must pay (synthetic hard cases)",
            "python bench/bench_estimator_hard.py " + " ".join(sys.argv[1:]),
        ),
        f"weights: {args.weights}; {args.frames} frames at {fps:g} fps, motions {', '.join(MOTIONS)}, seeds 0-{args.seeds - 1}, "
        f"keypoints {args.keypoint_set}; fit settings {args.fit or 'default'}; {time.perf_counter() - t0:.0f} s",
        "",
        "| case | --estimator none: MPJPE mm | default (estimator start + anchor): MPJPE mm | change "
        "| the corrupted second alone: none / default mm | change |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {c} | {n:.1f} | {e:.1f} | {100 * (e / n - 1):+.0f} % | "
        + (f"{ns:.1f} / {es:.1f} | {100 * (es / ns - 1):+.0f} % |" if ns else "(the whole clip) | |")
        for c, n, e, ns, es in rows
    ]
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
