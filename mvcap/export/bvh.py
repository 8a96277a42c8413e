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

from scipy.spatial.transform import Rotation

from mvcap.errors import MvcapInputError
from mvcap.export.axes import up_to_y_matrix
from mvcap.export.motion import SkeletonMotion
from mvcap.io.atomic import atomic_write_text

CM_PER_M = 100.0
UNITS = {"cm": CM_PER_M, "m": 1.0}


def bvh_text(motion: SkeletonMotion, units: str = "m", end_site_scale: float = 0.5, decimals: int | None = None) -> str:
    """The BVH text. See :func:`write_bvh`."""
    if units not in UNITS:
        raise MvcapInputError(f"BVH units '{units}': expected one of {', '.join(UNITS)}")
    scale = UNITS[units]
    if decimals is None:
        decimals = 6 if units == "cm" else 8  # 0.01 um either way
    T, J, par = motion.n_frames, motion.n_joints, motion.parents
    names = _names(motion.joint_names)
    C = up_to_y_matrix(motion.up_axis)

    offsets = scale * motion.rest_offsets()  # (J, 3) file units, model frame (Y-up)
    root = scale * (motion.rest_joints[0] + motion.transl) @ C.T  # (T, 3) file units, world rotated to Y-up
    R = motion.local_rotations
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
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / motion.fps:.8f}"]
    for t in range(T):
        row = [root[t]] + [euler[t, j] for j in order]
        lines.append(" ".join(vec(a) for a in row))
    return "\n".join(lines) + "\n"


def write_bvh(
    path: str | os.PathLike,
    motion: SkeletonMotion,
    units: str = "m",
    end_site_scale: float = 0.5,
    decimals: int | None = None,
) -> Path:
    """Write the skeleton's motion to ``path`` (atomically).

    motion: the skeleton (its ``rest_joints`` give the OFFSETs), every frame of its motion (``valid`` or
        not), the world's up axis (the file is Y-up) and the joint names (one word each, no braces).
    units: "m" (default) or "cm".
    end_site_scale: a leaf's End Site lies this fraction of its own bone beyond it.
    decimals: digits after the point (default 8 for metres, 6 for centimetres).
    """
    atomic_write_text(path, bvh_text(motion, units, end_site_scale, decimals))
    return Path(path)


def _names(joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """``joint_names``, checked to be valid BVH joint names."""
    for n in joint_names:
        if not n or any(c.isspace() for c in n) or any(c in n for c in "{}"):
            raise MvcapInputError(
                f"joint_names: '{n}' is not a valid BVH joint name (expected one word without spaces or braces)"
            )
    return joint_names
