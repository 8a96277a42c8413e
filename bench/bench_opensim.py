"""mvcap's joint angles through OpenSim: fitted body vs triangulated keypoints (issue 14), and each marker set's
stability when a camera is left out (issue 28).

    python bench/bench_opensim.py RUN [--up +z] [--mass 70]

RUN is a finished `mvcap run` (e.g. on Pose2Sim's Demo_SinglePerson). Runs `mvcap opensim` on it into
RUN/bench_opensim/{anatomical,model,triangulated}: IK on the fitted body's anatomical markers (the default
workflow), on the fitted body's keypoints (`--markers keypoints --source model`) and on the triangulated 3D keypoints
of the same run (`--source triangulated`, same scaled model, marker set, filter and IK setup as `model`). Then IK on
the run's own keypoints.trc as it is (RUN/bench_opensim/keypoints_trc). Prints each one's IK marker error and a
Markdown table: RMSE per rotational coordinate (degrees) between the fitted and the triangulated keypoints' angles,
the median over coordinates, and the median over the main ones (mvcap.opensim.workflow.MAIN_COORDINATES).

    python bench/bench_opensim.py RUN --others RUN_A RUN_B ...

also runs the three marker sources on other runs of the same trial (e.g. the leave-one-camera-out runs that
`bench/bench_real_fit.py --pose2sim` leaves in /tmp/mvcap-bench-real/loo_camNN/run) and prints how far each
source's angles move from the same source's angles on RUN (mvcap.opensim.compare.coordinate_errors: rows paired by
time, the pelvis translations left out), with each run's IK marker error.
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

from mvcap.export.mot import Storage, read_storage  # noqa: E402
from mvcap.opensim.compare import TRANSLATIONS, coordinate_errors, paired_rows  # noqa: E402
from mvcap.opensim.workflow import MAIN_COORDINATES  # noqa: E402

#: output folder name -> the `mvcap opensim` marker flags
SOURCES = {
    "anatomical": ("--markers", "anatomical"),
    "model": ("--markers", "keypoints", "--source", "model"),
    "triangulated": ("--markers", "keypoints", "--source", "triangulated"),
}


def mvcap(*args) -> float:
    """Run the mvcap CLI quietly; returns its wall time in seconds."""
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "mvcap.cli.main", *map(str, args)],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def run_sources(run: Path, mass: float, up: list[str]) -> dict[str, float]:
    """`mvcap opensim` of every source in SOURCES on ``run`` into run/bench_opensim/NAME; wall seconds per source."""
    return {
        name: mvcap("opensim", run, *flags, "--mass", mass, *up, "-o", run / "bench_opensim" / name)
        for name, flags in SOURCES.items()
    }


def angles(run: Path, name: str) -> Storage:
    return read_storage(run / "bench_opensim" / name / "joint_angles.mot")


def marker_rms_mm(folder: Path) -> np.ndarray:
    """(T,) IK marker error RMS per frame in mm, from folder/marker_errors.sto."""
    return 1000 * read_storage(folder / "marker_errors.sto").column("marker_error_RMS")


def all_main(e: dict) -> str:
    """'all / main' median RMSE (degrees) of a coordinate_errors report."""
    return f"{e['median_rmse_deg']:.2f} / {e['median_rmse_main_deg']:.2f}"


def per_coordinate(m: Storage, t: Storage) -> list[tuple[str, float, float, float]]:
    """(coordinate, RMSE °, mean abs diff °, range of m's angle °) of m vs t, rows paired by time."""
    im, it = paired_rows(m, t)
    rows = []
    for c in m.labels:
        if c in TRANSLATIONS:
            continue
        d = m.column(c)[im] - t.column(c)[it]
        rows.append((c, float(np.sqrt(np.mean(d**2))), float(np.mean(np.abs(d))), float(np.ptp(m.column(c)))))
    return rows


def print_stability(run: Path, others: list[Path]) -> None:
    """Each other run's angles vs RUN's, per source (median RMSE over all / main coordinates), and its IK error."""
    ref = {name: angles(run, name) for name in SOURCES}
    print(
        "Stability: each other run's angles vs RUN's angles of the same marker source, median RMSE over all "
        "rotational coordinates / the main ones (°, rows paired by time); IK marker error RMS, median over frames\n"
    )
    print(
        "| other run | anatomical vs RUN's anatomical | fitted keypoints vs RUN's | triangulated vs RUN's "
        "| fitted vs triangulated, same run | IK marker RMS anatomical / fitted keypoints (mm) |"
    )
    print("|---|---|---|---|---|---|")
    for other in others:
        o = {name: angles(other, name) for name in SOURCES}
        e = {name: coordinate_errors(o[name], ref[name]) for name in SOURCES}
        mt = coordinate_errors(o["model"], o["triangulated"])
        ik = [np.median(marker_rms_mm(other / "bench_opensim" / n)) for n in ("anatomical", "model")]
        print(
            f"| {other} | {all_main(e['anatomical'])} | {all_main(e['model'])} | {all_main(e['triangulated'])} "
            f"| {all_main(mt)} | {ik[0]:.1f} / {ik[1]:.1f} |"
        )
    print()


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
    secs = run_sources(a.run, a.mass, up)
    mvcap(
        "opensim", a.run, "--markers", "keypoints", "--trc", a.run / "keypoints.trc", *up, "-o", out / "keypoints_trc"
    )
    for other in a.others:
        run_sources(other, a.mass, up)
    m, t = angles(a.run, "model"), angles(a.run, "triangulated")
    rows = per_coordinate(m, t)
    e = coordinate_errors(m, t)
    others = " ".join(map(str, a.others))
    cmd = (
        f"python bench/bench_opensim.py {a.run}"
        + (f" --up {a.up}" if a.up else "")
        + (f" --others {others}" if others else "")
    )
    print(header("OpenSim joint angles: anatomical markers, fitted body's and triangulated keypoints", cmd))
    frames = ", ".join(f"{angles(a.run, n).time.size} ({n})" for n in SOURCES)
    print(
        f"- IK frames: {frames}, {read_storage(out / 'keypoints_trc' / 'joint_angles.mot').time.size} (keypoints.trc as written by mvcap, unchanged)"
    )
    print("- wall time of `mvcap opensim` (scale + IK): " + ", ".join(f"{s:.1f} s ({n})" for n, s in secs.items()))
    for name in (*SOURCES, "keypoints_trc"):
        ik = marker_rms_mm(out / name)
        print(f"- IK marker error RMS ({name}): median {np.median(ik):.1f} mm, max {np.max(ik):.1f} mm")
    print(
        f"- fitted vs triangulated keypoints: median RMSE over all {len(rows)} rotational coordinates: **{e['median_rmse_deg']:.2f}°**"
    )
    print(
        f"- same, over the {len(e['main_coordinates'])} main coordinates ({', '.join(MAIN_COORDINATES)}): **{e['median_rmse_main_deg']:.2f}°**\n"
    )
    if a.others:
        print_stability(a.run, a.others)
    print("| coordinate | RMSE fitted vs triangulated (°) | mean abs diff (°) | range of the fitted body's angle (°) |")
    print("|---|---|---|---|")
    for c, r, mad, rng in rows:
        print(f"| {c} | {r:.2f} | {mad:.2f} | {rng:.1f} |")


if __name__ == "__main__":
    main()
