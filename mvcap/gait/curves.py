"""Joint angles over the gait cycle: each included cycle resampled to 0-100 % (101 samples), per side.

The angles are OpenSim's (``RUN/opensim/joint_angles.mot``, degrees, from ``mvcap opensim``) when that folder was
made from this fit (its summary.json records the smpl.npz's sha256, as the report checks), else SMPL's own
clinical angles (:func:`mvcap.eval.angles.joint_angles`: Cardan angles of the local rotations, degrees). A side's
curve of a cycle is that side's joint over that side's cycle (the left knee over the left cycles).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mvcap.eval.angles import joint_angles
from mvcap.export.mot import read_storage
from mvcap.opensim.folder import opensim_is_stale

#: samples per normalised cycle (0, 1, ..., 100 %)
SAMPLES = 101
#: OpenSim coordinates per side (suffix _l / _r added)
OPENSIM_COORDINATES = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle")
#: SMPL angles: (joint, component index, name)
SMPL_ANGLES = (
    ("hip", 0, "hip_flexion"),
    ("hip", 1, "hip_adduction"),
    ("hip", 2, "hip_rotation"),
    ("knee", 0, "knee_flexion"),
    ("ankle", 0, "ankle_dorsiflexion"),
)


def opensim_angles(run: Path, smpl_npz: Path) -> tuple[np.ndarray, dict] | None:
    """(times (N,) s, {"left_<coordinate>": (N,) degrees, ...}) from RUN/opensim/joint_angles.mot when it was made
    from ``smpl_npz``; None otherwise."""
    folder = Path(run) / "opensim"
    mot = folder / "joint_angles.mot"
    if not mot.is_file() or opensim_is_stale(folder, smpl_npz):
        return None
    table = read_storage(mot)
    scale = 1.0 if table.in_degrees else 180.0 / np.pi
    out = {}
    for name in OPENSIM_COORDINATES:
        for side, suffix in (("left", "_l"), ("right", "_r")):
            if name + suffix in table.labels:
                out[f"{side}_{name}"] = table.column(name + suffix) * scale
    return table.time, out


def smpl_angles(poses: np.ndarray) -> dict:
    """{"left_hip_flexion": (T,) degrees, ...} of :data:`SMPL_ANGLES` from (T, 72) poses."""
    ang = joint_angles(poses)
    return {
        f"{side}_{name}": ang[f"{side}_{joint}"][:, comp]
        for joint, comp, name in SMPL_ANGLES
        for side in ("left", "right")
    }


def normalise(times: np.ndarray, values: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """(SAMPLES,) the curve ``values`` (N,) at ``times`` (N,) s, linearly resampled over [t0, t1]."""
    ok = np.isfinite(values)
    if ok.sum() < 2:
        return np.full(SAMPLES, np.nan)
    return np.interp(np.linspace(t0, t1, SAMPLES), times[ok], values[ok])


def cycle_curves(angle_times: np.ndarray, angles: dict, frame_times: np.ndarray, cycles: list) -> dict:
    """cycles.npz's curve arrays: per side and angle ``<side>_<angle>`` (n, SAMPLES) degrees over the side's included
    cycles (:class:`mvcap.gait.cycles.Cycle`), with ``<side>_<angle>_mean`` and ``_sd`` (SAMPLES,) (NaN without
    cycles; sd over two or more)."""
    out = {}
    names = sorted({k.split("_", 1)[1] for k in angles})
    for side in ("left", "right"):
        mine = [c for c in cycles if c.included and c.side == side]
        for name in names:
            key = f"{side}_{name}"
            if key not in angles:
                continue
            rows = [normalise(angle_times, angles[key], frame_times[c.start], frame_times[c.end]) for c in mine]
            a = np.array(rows).reshape(len(rows), SAMPLES)
            out[key] = a
            out[key + "_mean"] = a.mean(0) if len(a) else np.full(SAMPLES, np.nan)
            out[key + "_sd"] = a.std(0, ddof=1) if len(a) > 1 else np.full(SAMPLES, np.nan)
    return out
