"""Benchmark: triangulating 100 frames x 33 keypoints x 4 views (target <= 20 ms).

    python bench/bench_triangulate.py [--runs 30]

Reports medians of several runs for: a plain vectorised DLT (baseline, one
batched solve), the robust core (pair hypotheses + inlier refit), and the whole
stage (undistortion, swap test, pelvis, per-view errors), on clean data and with
10% of the observations 200 px off.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import median_ms  # noqa: E402

from mvcap.synth.keypoints import DetectorNoise, project_detections, walking_body  # noqa: E402
from mvcap.synth.rigs import ring_rig  # noqa: E402
from mvcap.detect.store import Detections  # noqa: E402
from mvcap.geometry import triangulation as tri  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=30)
    args = ap.parse_args()
    rig = ring_rig(4)
    P = walking_body(100)
    for label, frac in (("clean (0.5 px noise)", 0.0), ("10% outliers (200 px)", 0.1)):
        dets = project_detections(rig, P, noise=DetectorNoise(px=0.5))
        rng = np.random.default_rng(0)
        for n, d in list(dets.items()):
            kp = d.keypoints.copy()
            bad = rng.random(kp.shape[:2]) < frac
            kp[bad, 0] += 200
            dets[n] = Detections(n, kp, d.box, d.present, d.keypoint_set, d.times)
        kp = np.stack([dets[n].keypoints for n in rig.names], 1).astype(np.float64)  # (T, V, K, 3)
        xy, w = tri.normalised_observations(rig, rig.names, kp, 0.3)
        _, Rt, f = tri.camera_arrays(rig, rig.names)
        xy, w = xy.reshape(-1, 4, 2), w.reshape(-1, 4)
        base = median_ms(lambda: tri.dlt(Rt, xy, w), args.runs)
        robust = median_ms(lambda: tri.triangulate_robust(Rt, f, xy, w), args.runs)
        stage = median_ms(lambda: tri.triangulate_sequence(rig, dets), max(5, args.runs // 3))
        print(
            f"{label}: plain DLT {base:.2f} ms | robust core {robust:.2f} ms ({robust / base:.1f}x) | whole stage {stage:.2f} ms ({stage / base:.1f}x)"
        )


if __name__ == "__main__":
    main()
