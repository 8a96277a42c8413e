"""Peak memory of the triangulation stage against the clip's length (issue 12: memory must not grow with it).

A synthetic walk (:func:`mvcap.synth.keypoints.walking_body`) in a 4-camera 1080p ring, 33 BlazePose keypoints,
2 px noise; the peak that ``tracemalloc`` traces inside :func:`mvcap.geometry.triangulation.triangulate_sequence`.

Usage: python bench/bench_triangulate_memory.py [--frames 300,1000,3000]
"""

from __future__ import annotations

import argparse
import tracemalloc

from mvcap.geometry.triangulation import triangulate_sequence
from mvcap.synth.keypoints import DetectorNoise, project_detections, walking_body
from mvcap.synth.rigs import ring_rig


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", default="300,1000,3000")
    args = ap.parse_args()
    rig = ring_rig(4, size=(1920, 1080), f=1400.0)
    print("| frames | peak MB | KB per frame |\n|---|---|---|")
    for T in (int(t) for t in args.frames.split(",")):
        dets = project_detections(
            rig,
            walking_body(T, 60.0, keypoint_set="blazepose33", seed=0),
            "blazepose33",
            noise=DetectorNoise(px=2.0),
            seed=1,
        )
        tracemalloc.start()
        triangulate_sequence(rig, dets)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"| {T} | {peak / 1e6:.1f} | {peak / T / 1e3:.1f} |")


if __name__ == "__main__":
    main()
