"""Clinical joint angles from SMPL local rotations, in degrees.

Each joint's local rotation (relative to its parent, SMPL rest frame: +x the
body's left, +y up, +z forward; rest = T-pose) is split into three Cardan
angles, flexion/extension first, then ab/adduction, then axial rotation, as
the ISB recommendations order them:

* legs (hip, knee, ankle; the segment runs along -y): intrinsic X-Z-Y;
  flexion about x, ab/adduction about z, rotation about y;
* arms (shoulder, elbow; the segment runs along ±x in the T-pose):
  intrinsic Y-Z-X; flexion (horizontal, forward) about y, ab/adduction (elevation)
  about z, rotation about the arm's own axis x.

Signs are set per side so that a positive value means the same motion on both
sides: hip flexion, knee flexion, ankle dorsiflexion, hip adduction, hip internal
rotation; shoulder horizontal flexion, shoulder elevation (abduction from the
T-pose), internal rotation; elbow flexion. The shoulder angles are measured from
the T-pose, not from the arm hanging down as a goniometer would.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# joint: (SMPL index, euler sequence, signs for (flexion, abduction-or-adduction, rotation) on the left side)
_LEFT = {
    "hip": (1, "XZY", (-1.0, -1.0, -1.0)),  # flexion -x; adduction -z; internal rotation -y
    "knee": (4, "XZY", (1.0, -1.0, -1.0)),  # flexion +x
    "ankle": (7, "XZY", (-1.0, -1.0, -1.0)),  # dorsiflexion -x
    "shoulder": (16, "YZX", (-1.0, 1.0, 1.0)),  # horizontal flexion -y; elevation +z; rotation about +x
    "elbow": (18, "YZX", (-1.0, 1.0, 1.0)),  # flexion -y
}
COMPONENTS = ("flexion", "abduction", "rotation")
JOINTS = tuple(f"{side}_{j}" for j in _LEFT for side in ("left", "right"))


def _spec(name: str) -> tuple[int, str, np.ndarray]:
    side, joint = name.split("_", 1)
    idx, seq, signs = _LEFT[joint]
    s = np.array(signs)
    if side == "right":
        # mirror through the sagittal plane (x -> -x): rotations about y and z change sign
        idx += 1
        axis_of = {"X": 0, "Y": 1, "Z": 2}
        mirror = np.array([1.0, -1.0, -1.0])
        s = s * np.array([mirror[axis_of[a]] for a in seq])
    return idx, seq, s


def joint_angles(poses: np.ndarray) -> dict[str, np.ndarray]:
    """(T, 72) SMPL axis-angle poses -> {joint: (T, 3) degrees (flexion, ab/adduction, rotation)}.

    "abduction" is hip/knee/ankle adduction and shoulder/elbow elevation (see the module notes).
    NaN rows stay NaN.
    """
    poses = np.asarray(poses, dtype=np.float64)
    T = poses.shape[0]
    out = {}
    for name in JOINTS:
        idx, seq, signs = _spec(name)
        rv = poses[:, 3 * idx : 3 * idx + 3]
        ok = np.isfinite(rv).all(-1)
        ang = np.full((T, 3), np.nan)
        if ok.any():
            ang[ok] = Rotation.from_rotvec(rv[ok]).as_euler(seq, degrees=True) * signs
        out[name] = ang
    return out


def angle_errors(pred_poses: np.ndarray, gt_poses: np.ndarray) -> dict[str, dict[str, float]]:
    """Mean absolute angle difference (degrees) per joint and component over frames seen in both."""
    p, g = joint_angles(pred_poses), joint_angles(gt_poses)
    out = {}
    for name in JOINTS:
        d = np.abs((p[name] - g[name] + 180.0) % 360.0 - 180.0)
        with np.errstate(invalid="ignore"):
            out[name] = {
                c: float(np.nanmean(d[:, i])) if np.isfinite(d[:, i]).any() else float("nan")
                for i, c in enumerate(COMPONENTS)
            }
    return out
