"""Bench: calibration on Pose2Sim's demo (issue 18).

1. `mvcap calib intrinsics` on the checkerboard photos of each camera (4x7 inner corners,
   60 mm squares) against the shipped Qualisys calibration: fx, fy relative error and RMS.
2. `mvcap calib refine` on a run of the demo clip: refine on the first half of the frames,
   triangulate the held-out second half with the original and the refined rig, compare the
   median reprojection errors (per camera and overall).

The data come from scripts/fetch_pose2sim_demo.py (cached outside the repo). The run is made
once with `mvcap run .../videos/*.mp4 --calib .../Calib.qca.txt -o RUN` and reused.

    python bench/calib_pose2sim.py [--run /tmp/p2s_single] [--skip-refine]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.realdata import _fetch  # noqa: E402

from mvcap.calib.io import load_rig  # noqa: E402


def mvcap(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "mvcap.cli.main", *args, "--json"], capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"mvcap {' '.join(args)} failed ({out.returncode}):\n{out.stderr[-3000:]}")
    print(out.stderr, file=sys.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", default="/tmp/p2s_single")
    ap.add_argument("--skip-refine", action="store_true")
    a = ap.parse_args()
    root = _fetch.demo_root()
    if root is None:
        raise SystemExit("Pose2Sim's demo is not cached: run python scripts/fetch_pose2sim_demo.py")
    demo = root / "Demo_SinglePerson"
    calib = demo / "calibration"
    ref = load_rig(calib / "Calib.qca.txt")
    with tempfile.TemporaryDirectory() as tmp:
        s = mvcap(
            "calib",
            "intrinsics",
            *[str(calib / "intrinsics" / f"int_{n}_img") for n in ref.names],
            "--board",
            "checker:4x7:60mm",
            "-o",
            f"{tmp}/intr.yaml",
        )
    rows = []
    for c in s["cameras"]:
        r = ref[c["camera"]]
        rows.append(
            {
                "camera": c["camera"],
                "fx_rel": c["fx"] / r.K[0, 0] - 1,
                "fy_rel": c["fy"] / r.K[1, 1] - 1,
                "rms_px": c["rms_px"],
                "images": c["images_used"],
                "missed": c["images_missed"],
            }
        )
        print(
            f"{c['camera']}: fx {100 * rows[-1]['fx_rel']:+.2f} %, fy {100 * rows[-1]['fy_rel']:+.2f} %, RMS {c['rms_px']:.3f} px, {c['images_used']} images ({len(c['images_missed'])} without the board)"
        )
    out = {"intrinsics": rows}
    if not a.skip_refine:
        run = Path(a.run)
        if not (run / "triangulation.npz").exists():
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "mvcap.cli.main",
                    "run",
                    *sorted(map(str, (demo / "videos").glob("*.mp4"))),
                    "--calib",
                    str(calib / "Calib.qca.txt"),
                    "-o",
                    str(run),
                    "--no-refine",
                ],
                check=True,
            )
        with tempfile.TemporaryDirectory() as tmp:
            r = mvcap("calib", "refine", str(run), "-o", f"{tmp}/refined.yaml")
        h = r["held_out_median_px"]
        for n, v in r["held_out_per_camera_px"].items():
            print(f"{n}: held-out median {v['before']:.2f} -> {v['after']:.2f} px")
        print(f"all: {h['before']:.2f} -> {h['after']:.2f} px, drop {100 * h['drop']:.1f} %")
        out["refine"] = r
    print(json.dumps(out))


if __name__ == "__main__":
    main()
