"""OUT/body.bvh: the 24-joint SMPL skeleton and its motion as Biovision Hierarchy text.

Conventions
-----------
* The file starts with the keyword ``HIERARCHY`` on a line of its own, as the format asks (BVH has
  no comments; a comment line breaks three.js inside the hierarchy and Blender after the motion).
* Units: metres by default (``units="m"``: Blender's importer at scale 1 gives a 1.7 m figure), or
  centimetres (``units="cm"``, what some older BVH tools assume). The file cannot say which; the
  README and ``mvcap export --bvh-units`` do.
* Y-up, with an upright rest pose: every OFFSET is the rest bone ``J_j - J_parent`` in the body
  model's own frame, which is Y-up for SMPL-format models (+y up, the body facing +z), so at rest
  (all channels zero) the skeleton stands in a T-pose along +Y, as retargeting tools expect. The
  capture world enters only through the root's channels: its position channels carry
  ``scale * C (J_0 + transl_t)`` and its rotation ``C R_0`` with
  ``C = mvcap.export.axes.up_to_y_matrix(up_axis)`` (for a +z world, BVH (X, Y, Z) = world (y, z, x));
  the other joints' rotations are SMPL's local ``R_j`` unchanged. So the animated skeleton is the
  world's posed skeleton rotated upright: ``x_bvh = scale * C @ x_world`` for every joint and frame.
* HIERARCHY: the SMPL joint names (``SMPL24``), children in joint-index order. The root's OFFSET is
  0 0 0 and its position channels carry the whole pelvis position, so readers that add OFFSET to the
  channels and readers that replace it agree. A leaf joint (head, feet, hands) gets an End Site at
  half its own bone's length beyond it (``end_site_scale``), along the same direction.
* Channels: root ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``; other joints
  ``Zrotation Xrotation Yrotation``. The local rotation is ``R = Rz(z) @ Rx(x) @ Ry(y)`` (degrees,
  in the listed order, applied to column vectors), and a joint's transform is
  ``parent @ [R | OFFSET]``. MOTION rows list the channels in HIERARCHY (depth-first) order;
  ``Frame Time`` is ``1 / fps`` seconds.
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
from mvcap.export.axes import up_to_y_matrix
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
    units: str = "m",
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

    offsets = scale * (J_rest - np.where(par[:, None] < 0, 0.0, J_rest[np.maximum(par, 0)]))  # (J, 3) file units, model frame (Y-up)
    root = scale * (J_rest[0] + tr) @ C.T  # (T, 3) file units, world rotated to Y-up
    R_file = R.copy()  # (T, J, 3, 3): the world's rotation goes into the root's channels only
    R_file[:, 0] = C @ R[:, 0]
    with warnings.catch_warnings():
        # at x = +-90 deg scipy warns "Gimbal lock detected" and still returns angles that rebuild R
        warnings.simplefilter("ignore", UserWarning)
        euler = Rotation.from_matrix(R_file.reshape(-1, 3, 3)).as_euler("ZXY", degrees=True).reshape(T, J, 3)

    children = [[c for c in range(J) if par[c] == j] for j in range(J)]
    fmt = f"{{:.{int(decimals)}f}}"
    vec = lambda a: " ".join(fmt.format(x + 0.0) for x in a)  # noqa: E731  (+0.0 turns -0.0 into 0.0)
    lines = ["HIERARCHY"]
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
            lines.append(f"{pad}\tOFFSET {vec(offsets[j])}")
            lines.append(f"{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            lines.append(f"{pad}\tEnd Site")
            lines.append(f"{pad}\t{{")
            lines.append(f"{pad}\t\tOFFSET {vec(end_site_scale * offsets[j])}")
            lines.append(f"{pad}\t}}")
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.8f}"]
    for t in range(T):
        row = [root[t]] + [euler[t, j] for j in order]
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
    units: str = "m",
) -> Path:
    """Write the skeleton's motion to ``path`` (atomically).

    rest_joints: (J, 3) metres, the body model's frame (Y-up for SMPL-format models): the shaped rest
        joints (joint 0's rotation and ``transl`` carry them into the world); the OFFSETs.
    parents: (J,) parent indices, -1 for joint 0, parents before children.
    local_rotations: (T, J, 3, 3) SMPL's local rotations (joint 0: global orientation).
    transl: (T, 3) metres, SMPL's root translation (world frame).
    fps: frames per second. up_axis: the world's up axis (the file is Y-up).
    joint_names: (J,) names without spaces; SMPL24's names by default when J == 24.
    units: "m" (default) or "cm".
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
