"""Bench: `mvcap calib from-person` on a 10 s synthetic walk (issue 18).

A stick figure walks for 10 s at 30 fps inside a ring of N distorted cameras; its
BlazePose-33 keypoints are projected with 1 px Gaussian noise (confidence 0.9).
The rig is rebuilt from the keypoints with the true intrinsics, aligned to the
truth by the similarity that maps the estimated camera centres onto the true
ones, and compared: centre error (mm) and rotation error (degrees) per camera.

    python bench/calib_from_person.py [--cameras 4 6 8] [--noise 1.0] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mvcap.rotations import rotation_angle_deg
from mvcap.synth.rigs import ring_rig
from mvcap.synth.keypoints import DetectorNoise, project_detections, walking_body
from mvcap.rotations import procrustes
from mvcap.selfcal.common import transform_rig
from mvcap.selfcal.from_person import calibrate_from_person


def one(n_cams: int, noise: float, seed: int) -> dict:
    rig = ring_rig(n_cams, radius=4.0, size=(1920, 1080), f=1100.0)
    fps, T = 30.0, 300
    pts = walking_body(T, fps, seed=seed)
    dets = project_detections(rig, pts, noise=DetectorNoise(px=noise), fps=fps, seed=seed)
    t0 = time.perf_counter()
    res = calibrate_from_person(list(rig), dets)
    sec = time.perf_counter() - t0
    est = list(res.rig)
    s, R, t = procrustes(np.stack([c.center for c in est]), np.stack([c.center for c in rig]), scale=True)
    al = transform_rig(est, float(s), R, t)
    ce = [1000 * float(np.linalg.norm(a.center - b.center)) for a, b in zip(al, rig)]
    re = [rotation_angle_deg(a.R, b.R) for a, b in zip(al, rig)]
    up_true = np.array([0.0, 0.0, 1.0])
    up_est_in_truth = R @ np.array([0.0, 0.0, 1.0])  # the estimate's +z, in the true world
    return {
        "cameras": n_cams,
        "seed": seed,
        "centre_mm_max": max(ce),
        "rot_deg_max": max(re),
        "centre_mm": ce,
        "rot_deg": re,
        "scale_vs_truth": float(1 / s),
        "up_error_deg": float(np.degrees(np.arccos(np.clip(up_est_in_truth @ up_true, -1, 1)))),
        "seconds": sec,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cameras", type=int, nargs="+", default=[4, 6, 8])
    ap.add_argument("--noise", type=float, default=1.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    a = ap.parse_args()
    rows = [one(n, a.noise, s) for n in a.cameras for s in a.seeds]
    for r in rows:
        print(
            f"{r['cameras']} cams seed {r['seed']}: centre max {r['centre_mm_max']:.1f} mm, rotation max {r['rot_deg_max']:.3f} deg, "
            f"up {r['up_error_deg']:.2f} deg, scale x{r['scale_vs_truth']:.3f}, {r['seconds']:.1f} s"
        )
    print(
        json.dumps(
            {
                "median_centre_mm_max": float(np.median([r["centre_mm_max"] for r in rows])),
                "median_rot_deg_max": float(np.median([r["rot_deg_max"] for r in rows])),
                "rows": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
