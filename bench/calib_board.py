"""Bench: `mvcap calib extrinsics` on synthetic ChArUco captures (issue 18).

`mvcap synth OUT --board-capture` renders a ChArUco board moving through the volume into
N distorted cameras (exact ray tracing, 3x3 supersampling, H.264 crf 10); the
extrinsics command recovers the rig with the true intrinsics; the result (world =
the board in the reference frame) is moved into the true world with the true
board pose of that frame and compared per camera: centre error (mm), rotation
error (degrees); and, to separate the rig from where its world frame sits (the
world is one board observation, so it carries that frame's pose error), after the
rigid motion that best maps the estimated centres onto the true ones. Also runs `mvcap calib intrinsics` on one camera's video.

    python bench/calib_board.py [--cameras 4 6 8] [--seconds 20] [--fps 5] [--size 1280x720] [--work /tmp/mvcap_board]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mvcap.rotations import rotation_angle_deg
from mvcap.calib.io import load_rig
from mvcap.rotations import procrustes
from mvcap.synth.board import load_board_truth
from mvcap.selfcal.common import transform_rig


def mvcap(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "mvcap.cli.main", *args, "--json"], capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"mvcap {' '.join(args)} failed ({out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def one(n: int, a) -> dict:
    d = Path(a.work) / f"cams{n}_seed{a.seed}"
    if not (d / "board.json").exists():
        mvcap(
            "synth",
            str(d),
            "--board-capture",
            "--cameras",
            str(n),
            "--seconds",
            str(a.seconds),
            "--fps",
            str(a.fps),
            "--size",
            a.size,
            "--seed",
            str(a.seed),
        )
    truth = load_rig(d / "rig.yaml")
    spec, Rb, tb = load_board_truth(d / "board.json")
    t0 = time.perf_counter()
    s = mvcap(
        "calib",
        "extrinsics",
        *[str(d / f"{c}.mp4") for c in truth.names],
        "--board",
        spec,
        "--intrinsics",
        str(d / "rig.yaml"),
        "-o",
        str(d / "est.yaml"),
    )
    sec = time.perf_counter() - t0
    est = load_rig(d / "est.yaml")
    f0 = int(s["world"].split()[-1])
    ce, re = [], []
    for c in est:
        ct = truth[c.name]
        ce.append(1000 * float(np.linalg.norm(Rb[f0] @ c.center + tb[f0] - ct.center)))
        re.append(rotation_angle_deg(c.R @ Rb[f0].T, ct.R))
    # the rig itself, apart from where its world frame sits: the rigid motion that best maps the
    # estimated centres onto the true ones (no scale: the board gives metres)
    s_, R_, t_ = procrustes(
        np.stack([c.center for c in est]), np.stack([truth[c.name].center for c in est]), scale=False
    )
    al = transform_rig(list(est), 1.0, R_, t_)
    ce_r = [1000 * float(np.linalg.norm(c.center - truth[c.name].center)) for c in al]
    re_r = [rotation_angle_deg(c.R, truth[c.name].R) for c in al]
    row = {
        "cameras": n,
        "centre_mm": ce,
        "rot_deg": re,
        "centre_mm_max": max(ce),
        "rot_deg_max": max(re),
        "rigid_centre_mm": ce_r,
        "rigid_rot_deg": re_r,
        "rigid_centre_mm_max": max(ce_r),
        "rigid_rot_deg_max": max(re_r),
        "median_px": {k: v["median_px"] for k, v in s["per_camera"].items()},
        "seconds": sec,
    }
    if a.intrinsics:
        si = mvcap("calib", "intrinsics", str(d / "cam01.mp4"), "--board", spec, "-o", str(d / "cam01_intr.yaml"))[
            "cameras"
        ][0]
        ct = truth["cam01"]
        row["intrinsics_cam01"] = {
            "rms_px": si["rms_px"],
            "fx_rel": si["fx"] / ct.K[0, 0] - 1,
            "fy_rel": si["fy"] / ct.K[1, 1] - 1,
            "images": si["images_used"],
        }
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cameras", type=int, nargs="+", default=[4, 6, 8])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--fps", type=float, default=5.0)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--intrinsics", action="store_true")
    ap.add_argument("--work", default="/tmp/mvcap_board_bench")
    a = ap.parse_args()
    rows = []
    for n in a.cameras:
        r = one(n, a)
        rows.append(r)
        print(
            f"{n} cameras: in the board's world frame: centre max {r['centre_mm_max']:.2f} mm, rotation max {r['rot_deg_max']:.4f} deg; "
            f"after a rigid alignment: centre max {r['rigid_centre_mm_max']:.2f} mm, rotation max {r['rigid_rot_deg_max']:.4f} deg; {r['seconds']:.0f} s",
            flush=True,
        )
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
