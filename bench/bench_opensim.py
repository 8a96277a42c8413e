"""mvcap's joint angles through OpenSim vs the triangulated keypoints through the same workflow (issue 14).

    python bench/bench_opensim.py RUN [--up +z] [--mass 70]

RUN is a finished `mvcap run` (e.g. on Pose2Sim's Demo_SinglePerson). Runs `mvcap opensim` twice on it into
RUN/bench_opensim/{model,triangulated}: IK on the fitted body's keypoints (mvcap's result) and on the triangulated
3D keypoints of the same run, with the same scaled model, marker set, filter and IK setup. Then IK on the run's own
keypoints.trc as it is (RUN/bench_opensim/keypoints_trc). Prints a Markdown table: RMSE per rotational coordinate
(degrees) between the two, the median over coordinates, and the median over the main ones
(mvcap.opensim.workflow.MAIN_COORDINATES).

    python bench/bench_opensim.py RUN --others RUN_A RUN_B ...

also runs both marker sources on other runs of the same trial (e.g. the leave-one-camera-out runs that
`bench/bench_real_fit.py --pose2sim` leaves in /tmp/mvcap-bench-real/loo_camNN/run) and prints how far each
source's angles move from RUN's: the repeatability of the reference itself.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import header  # noqa: E402

from mvcap.export.mot import read_storage  # noqa: E402
from mvcap.opensim.workflow import MAIN_COORDINATES  # noqa: E402

TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")


def mvcap(*args) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "mvcap.cli.main", *map(str, args)],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def medians(a, b) -> tuple[float, float]:
    """Median RMSE (degrees) between two motions over all rotational coordinates and over the main ones."""
    n = min(a.time.size, b.time.size)
    r = {
        c: float(np.sqrt(np.mean((a.column(c)[:n] - b.column(c)[:n]) ** 2))) for c in a.labels if c not in TRANSLATIONS
    }
    return float(np.median(list(r.values()))), float(np.median([r[c] for c in MAIN_COORDINATES if c in r]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("--up", default=None)
    ap.add_argument("--mass", type=float, default=70.0)
    ap.add_argument(
        "--others", type=Path, nargs="*", default=[], help="other runs of the same trial (e.g. one camera left out)"
    )
    a = ap.parse_args()
    out = a.run / "bench_opensim"
    up = ["--up", a.up] if a.up else []
    secs = {}
    for src in ("model", "triangulated"):
        secs[src] = mvcap(
            "opensim", a.run, "--markers", "keypoints", "--source", src, "--mass", a.mass, *up, "-o", out / src
        )
    mvcap(
        "opensim", a.run, "--markers", "keypoints", "--trc", a.run / "keypoints.trc", *up, "-o", out / "keypoints_trc"
    )
    m, t = read_storage(out / "model" / "joint_angles.mot"), read_storage(out / "triangulated" / "joint_angles.mot")
    k = read_storage(out / "keypoints_trc" / "joint_angles.mot")
    rows = []
    for c in m.labels:
        if c in TRANSLATIONS:
            continue
        d = m.column(c) - t.column(c)
        rows.append((c, float(np.sqrt(np.mean(d**2))), float(np.mean(np.abs(d))), float(np.ptp(m.column(c)))))
    rmse = {c: r for c, r, _, _ in rows}
    others = []
    for other in a.others:
        o = {}
        for src in ("model", "triangulated"):
            mvcap(
                "opensim",
                other,
                "--markers",
                "keypoints",
                "--source",
                src,
                "--mass",
                a.mass,
                *up,
                "-o",
                other / "bench_opensim" / src,
            )
            o[src] = read_storage(other / "bench_opensim" / src / "joint_angles.mot")
        others.append(
            (other, medians(o["triangulated"], t), medians(o["model"], m), medians(o["model"], o["triangulated"]))
        )
    cmd = f"python bench/bench_opensim.py {a.run}" + (f" --up {a.up}" if a.up else "")
    print(header("OpenSim joint angles: mvcap's fitted body vs triangulated keypoints (issue 14)", cmd))
    print(
        f"- IK frames: {m.time.size} (model), {t.time.size} (triangulated), {k.time.size} (keypoints.trc as written by mvcap, unchanged)"
    )
    print(
        f"- wall time of `mvcap opensim` (scale + IK): {secs['model']:.1f} s (model), {secs['triangulated']:.1f} s (triangulated)"
    )
    for name in ("model", "triangulated", "keypoints_trc"):
        e = read_storage(out / name / "marker_errors.sto").column("marker_error_RMS")
        print(f"- IK marker error RMS ({name}): median {1000 * np.median(e):.1f} mm, max {1000 * np.max(e):.1f} mm")
    print(f"- median RMSE over all {len(rows)} rotational coordinates: **{np.median(list(rmse.values())):.2f}°**")
    main_ = [rmse[c] for c in MAIN_COORDINATES if c in rmse]
    print(
        f"- median RMSE over the {len(main_)} main coordinates ({', '.join(MAIN_COORDINATES)}): **{np.median(main_):.2f}°**\n"
    )
    if others:
        print("Repeatability: each other run's angles vs RUN's, median RMSE over all coordinates / the main ones (°)\n")
        print(
            "| other run | triangulated vs RUN's triangulated | fitted vs RUN's fitted | fitted vs triangulated, same run |"
        )
        print("|---|---|---|---|")
        for other, tt, mm, mt in others:
            print(f"| {other} | {tt[0]:.2f} / {tt[1]:.2f} | {mm[0]:.2f} / {mm[1]:.2f} | {mt[0]:.2f} / {mt[1]:.2f} |")
        print()
    print("| coordinate | RMSE (°) | mean abs diff (°) | range of mvcap's angle (°) |")
    print("|---|---|---|---|")
    for c, r, mad, rng in rows:
        print(f"| {c} | {r:.2f} | {mad:.2f} | {rng:.1f} |")


if __name__ == "__main__":
    main()
