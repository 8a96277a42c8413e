"""OUT/body.bvh: the 24-joint SMPL skeleton and its motion as Biovision Hierarchy text.

Conventions
-----------
* Units: centimetres by default (``units="cm"``, what most BVH tools assume), or metres
  (``units="m"``); the first line declares them and the axes as a comment after the keyword,
  ``HIERARCHY # mvcap: units cm, Y-up, ...`` (Blender and the ``bvh`` package read the keyword and
  ignore the rest; three.js logs a notice and loads the file). A comment on a line of its own would
  break three.js inside the hierarchy and Blender after the motion.
* Y-up: every position is ``scale * C @ x_world`` (scale 100 for cm, 1 for m) with
  ``C = mvcap.export.axes.up_to_y_matrix(up_axis)`` (for a +z world,
  BVH (X, Y, Z) = world (y, z, x)); rotations are conjugated the same way,
  ``R' = C R C^T``, so the posed skeleton is the world's, rotated upright.
* HIERARCHY: the SMPL joint names (``SMPL24``), children in joint-index
  order. Each OFFSET is the rest bone ``J_j - J_parent`` (cm, Y-up); the
  root's OFFSET is 0 0 0 and its position channels carry the whole pelvis
  position ``100 * C (J_0 + transl_t)``, so readers that add OFFSET to the
  channels and readers that replace it agree. A leaf joint (head, feet,
  hands) gets an End Site at half its own bone's length beyond it
  (``end_site_scale``), along the same direction.
* Channels: root ``Xposition Yposition Zposition Zrotation Xrotation
  Yrotation``; other joints ``Zrotation Xrotation Yrotation``. The local
  rotation is ``R = Rz(z) @ Rx(x) @ Ry(y)`` (degrees, in the listed order,
  applied to column vectors), and a joint's transform is
  ``parent @ [R | OFFSET]``. MOTION rows list the channels in HIERARCHY
  (depth-first) order; ``Frame Time`` is ``1 / fps`` seconds.
* Rest pose = all rotations zero: SMPL's T-pose with the shaped joints, in
  the body model's frame rotated by C. The model-to-world rotation lives in
  the root's rotation channels, so for a world whose up axis is not the
  model's (+y for SMPL) the rest pose does not stand upright; the motion does.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mvcap.skeletons import SMPL24
from mvcap.errors import MvcapInputError
from mvcap.export._checks import as_float, as_parents, as_rotations, frame_rate
from mvcap.export.axes import normalize_up_axis, up_to_y_matrix
from mvcap.io.atomic import atomic_write_text

CM_PER_M = 100.0
UNITS = {"cm": CM_PER_M, "m": 1.0}


def bvh_text(
    rest_joints: np.ndarray,
    parents,
    local_rotations: np.ndarray,
    transl: np.ndarray,
    fps: float,
    up_axis: str = "unknown",
    joint_names=None,
    end_site_scale: float = 0.5,
    decimals: int | None = None,
    units: str = "cm",
) -> str:
    """The BVH text. See :func:`write_bvh`."""
    if units not in UNITS:
        raise MvcapInputError(f"BVH units '{units}': expected one of {', '.join(UNITS)}")
    scale = UNITS[units]
    if decimals is None:
        decimals = 6 if units == "cm" else 8  # 0.01 um either way
    J_rest = as_float("rest_joints", rest_joints, (None, 3))
    J = J_rest.shape[0]
    par = as_parents("parents", parents, J)
    R = as_rotations("local_rotations", local_rotations, (None, J, 3, 3))
    T = R.shape[0]
    tr = as_float("transl", transl, (T, 3))
    fps = frame_rate("fps", fps)
    names = _names(joint_names, J)
    C = up_to_y_matrix(up_axis)

    offsets = J_rest - np.where(par[:, None] < 0, 0.0, J_rest[np.maximum(par, 0)])  # (J, 3) metres, world
    offsets_cm = scale * offsets @ C.T  # (J, 3) in the file's units
    root_cm = scale * (J_rest[0] + tr) @ C.T  # (T, 3)
    R_yup = C @ R @ C.T  # (T, J, 3, 3)
    with warnings.catch_warnings():
        # at x = +-90 deg scipy warns "Gimbal lock detected" and still returns angles that rebuild R
        warnings.simplefilter("ignore", UserWarning)
        euler = Rotation.from_matrix(R_yup.reshape(-1, 3, 3)).as_euler("ZXY", degrees=True).reshape(T, J, 3)

    children = [[c for c in range(J) if par[c] == j] for j in range(J)]
    fmt = f"{{:.{int(decimals)}f}}"
    vec = lambda a: " ".join(fmt.format(x + 0.0) for x in a)  # noqa: E731  (+0.0 turns -0.0 into 0.0)
    up = normalize_up_axis(up_axis)
    how = "unrotated: the world's up axis is unknown" if up == "unknown" else f"the capture world's {up} rotated to +Y"
    lines = [f"HIERARCHY # mvcap: units {units}, Y-up ({how}), rotations in degrees"]
    order: list[int] = []

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        order.append(j)
        if j == 0:
            lines.append(f"ROOT {names[j]}")
            lines.append("{")
            lines.append(f"\tOFFSET {vec([0.0, 0.0, 0.0])}")
            lines.append("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
        else:
            lines.append(f"{pad}JOINT {names[j]}")
            lines.append(f"{pad}{{")
            lines.append(f"{pad}\tOFFSET {vec(offsets_cm[j])}")
            lines.append(f"{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            lines.append(f"{pad}\tEnd Site")
            lines.append(f"{pad}\t{{")
            lines.append(f"{pad}\t\tOFFSET {vec(end_site_scale * offsets_cm[j])}")
            lines.append(f"{pad}\t}}")
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.8f}"]
    for t in range(T):
        row = [root_cm[t]] + [euler[t, j] for j in order]
        lines.append(" ".join(vec(a) for a in row))
    return "\n".join(lines) + "\n"


def write_bvh(
    path: str | os.PathLike,
    rest_joints: np.ndarray,
    parents,
    local_rotations: np.ndarray,
    transl: np.ndarray,
    fps: float,
    up_axis: str = "unknown",
    joint_names=None,
    end_site_scale: float = 0.5,
    decimals: int | None = None,
    units: str = "cm",
) -> Path:
    """Write the skeleton's motion to ``path`` (atomically).

    rest_joints: (J, 3) metres, the body model's frame: the shaped rest joints
        (joint 0's rotation and ``transl`` carry them into the world).
    parents: (J,) parent indices, -1 for joint 0, parents before children.
    local_rotations: (T, J, 3, 3) SMPL's local rotations (joint 0: global orientation).
    transl: (T, 3) metres, SMPL's root translation (world frame).
    fps: frames per second. up_axis: the world's up axis (the file is Y-up).
    joint_names: (J,) names without spaces; SMPL24's names by default when J == 24.
    units: "cm" (default) or "m"; declared on the first line.
    """
    atomic_write_text(path, bvh_text(rest_joints, parents, local_rotations, transl, fps, up_axis, joint_names, end_site_scale, decimals, units))
    return Path(path)


def _names(joint_names, J: int) -> list[str]:
    if joint_names is None:
        names = list(SMPL24.names) if J == len(SMPL24) else [f"joint_{j:02d}" for j in range(J)]
    else:
        names = [str(n) for n in joint_names]
    if len(names) != J:
        raise MvcapInputError(f"joint_names: expected {J} names, got {len(names)}")
    for n in names:
        if not n or any(c.isspace() for c in n) or any(c in n for c in "{}"):
            raise MvcapInputError(f"joint_names: '{n}' is not a valid BVH joint name (expected one word without spaces or braces)")
    return names
