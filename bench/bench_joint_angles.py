"""OpenSim joint angles against ground truth on synthetic captures: anatomical vs keypoint markers (issue 28).

    python bench/bench_joint_angles.py [--seeds 3 4 5] [--seconds 6] [--work /tmp/mvcap-bench-angles]

For the bundled sample (samples/synth4) and one ``mvcap synth --seconds 6 --seed S`` capture per seed: ``mvcap run``
with mvcap's own detector, then ``mvcap opensim`` with each marker set. The truth of each set is the true body
(gt_smpl.npz) through the same set's scaling and IK (``mvcap synth``'s gt_joint_angles.mot for the anatomical set,
``mvcap opensim gt_smpl.npz --markers keypoints`` for the keypoint one), so a difference is what the fit got wrong.
Prints a Markdown table: per capture and marker set, the median RMSE (degrees, rows paired by time) over the 37
rotational coordinates, over the 13 main ones (mvcap.opensim.workflow.MAIN_COORDINATES), and over the coordinates
the set's IK moves at all (the truth's range over 0.5°: the model's locked ones, e.g. the wrists, never move).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import header  # noqa: E402

from mvcap.export.mot import read_storage  # noqa: E402
from mvcap.opensim import GT_ANGLES  # noqa: E402
from mvcap.opensim.compare import coordinate_errors  # noqa: E402

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "synth4"
#: a coordinate whose true range is below this (degrees) does not move in the set's IK
STILL_DEG = 0.5


def mvcap(*args) -> None:
    subprocess.run([sys.executable, "-m", "mvcap.cli.main", *map(str, args)], check=True, stdout=subprocess.DEVNULL)


def capture(work: Path, seed: int | None, seconds: float) -> Path:
    """The capture folder: a copy of the bundled sample (seed None), or a new ``mvcap synth`` capture."""
    cap = work / ("sample" if seed is None else f"seed{seed}")
    if not (cap / GT_ANGLES).is_file():
        shutil.rmtree(cap, ignore_errors=True)
        if seed is None:
            shutil.copytree(SAMPLE, cap)
        else:
            mvcap("synth", cap, "--seconds", seconds, "--seed", seed)
    return cap


def score(cap: Path) -> dict[str, dict]:
    """Run, OpenSim with both marker sets, and their errors against the same set's truth."""
    run = cap / "run"
    if not (run / "smpl.npz").is_file():
        mvcap("run", *sorted(cap.glob("*.mp4")), "--calib", cap / "rig.yaml", "-o", run)
    truth = {"anatomical": cap / GT_ANGLES, "keypoints": cap / "gt_opensim_keypoints" / "joint_angles.mot"}
    if not truth["keypoints"].is_file():
        mvcap("opensim", cap / "gt_smpl.npz", "--markers", "keypoints", "-o", truth["keypoints"].parent)
    out = {}
    for marker_set, folder in (("anatomical", run / "opensim"), ("keypoints", run / "opensim_keypoints")):
        mvcap("opensim", run, "--markers", marker_set, "-o", folder)
        gt = read_storage(truth[marker_set])
        r = coordinate_errors(read_storage(folder / "joint_angles.mot"), gt)
        moving = [c for c in r["rmse_deg"] if np.ptp(gt.column(c)) > STILL_DEG]
        r["median_rmse_moving_deg"] = float(np.median([r["rmse_deg"][c] for c in moving]))
        r["moving"] = len(moving)
        rms = read_storage(folder / "marker_errors.sto").column("marker_error_RMS")
        r["ik_rms_mm"] = 1000 * float(np.median(rms))
        out[marker_set] = r
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="*", default=[3, 4, 5])
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--work", type=Path, default=Path("/tmp/mvcap-bench-angles"))
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in [None, *a.seeds]:
        cap = capture(a.work, seed, a.seconds)
        rows.append((cap.name, score(cap)))
    cmd = f"python bench/bench_joint_angles.py --seeds {' '.join(map(str, a.seeds))} --seconds {a.seconds:g}"
    print(header("OpenSim joint angles against ground truth, anatomical vs keypoint markers (issue 28)", cmd))
    print("| capture | markers | rows | 37 coordinates (°) | 13 main (°) | moving ones (°) | IK marker RMS (mm) |")
    print("|---|---|---|---|---|---|---|")
    for name, by_set in rows:
        for marker_set, r in by_set.items():
            print(
                f"| {name} | {marker_set} | {r['rows_compared']} | **{r['median_rmse_deg']:.2f}** | "
                f"**{r['median_rmse_main_deg']:.2f}** | {r['median_rmse_moving_deg']:.2f} ({r['moving']}) | {r['ik_rms_mm']:.1f} |"
            )
    for marker_set in ("anatomical", "keypoints"):
        m37 = np.median([by[marker_set]["median_rmse_deg"] for _, by in rows])
        m13 = np.median([by[marker_set]["median_rmse_main_deg"] for _, by in rows])
        print(f"\n- {marker_set}: median over the captures {m37:.2f}° (37), {m13:.2f}° (13 main)", end="")
    print()
    worst = max(rows, key=lambda r: r[1]["anatomical"]["median_rmse_main_deg"])
    print(f"\nPer coordinate, anatomical, {worst[0]} (the capture with the largest main-coordinate error):\n")
    print("| coordinate | RMSE (°) |\n|---|---|")
    for c, e in worst[1]["anatomical"]["rmse_deg"].items():
        print(f"| {c} | {e:.2f} |")


if __name__ == "__main__":
    main()
