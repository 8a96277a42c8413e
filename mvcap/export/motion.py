"""The one value the skeleton exporters take: a shaped rest skeleton and its motion.

:func:`mvcap.export.gltf.write_glb`, :func:`mvcap.export.bvh.write_bvh` and
:func:`mvcap.export.easymocap.write_easymocap` each take a :class:`SkeletonMotion`;
:func:`mvcap.export.from_result.skeleton_motion` builds it once from a fit's result and the body model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mvcap.errors import MvcapInputError, check_shape
from mvcap.export._checks import as_float, as_parents, frame_rate
from mvcap.export.axes import normalize_up_axis
from mvcap.rotations import axis_angle_to_matrix_np
from mvcap.skeletons import SMPL24


@dataclass(frozen=True, eq=False)
class SkeletonMotion:
    """A skeleton's shaped rest pose and its motion over T frames (SMPL's kinematics, J joints).

    rest_joints: (J, 3) float64 metres, the body model's own frame (Y-up for SMPL-format models): the
        shaped rest joints ``J_regressor @ (v_template + shapedirs @ betas)``, the bind pose.
    parents: (J,) int64 parent index per joint, -1 for joint 0, parents before children.
    rotvecs: (T, J, 3) float64 axis-angle radians: joint j's rotation relative to its parent;
        joint 0's is the global orientation (world frame), about the rest pelvis ``rest_joints[0]``.
    transl: (T, 3) float64 metres, world frame: SMPL's root translation (added after rotating about
        the pelvis, as smplx's ``transl``).
    fps: frames per second (> 0); frame t is at ``t / fps`` seconds.
    up_axis: the world's up axis ("+z", "-y", ..., "unknown"), stored normalised ("+z").
    joint_names: (J,) names; SMPL24's names by default when J == 24, else ``joint_00``, ``joint_01``, ...
    betas: (B,) float64 shape coefficients that shaped ``rest_joints``, or None where unknown.
    valid: (T,) bool, the frames that were fitted (others interpolated); all True by default.
    local_rotations: (T, J, 3, 3) float64, ``rotvecs`` as rotation matrices (derived, not an argument).

    Arrays are checked (shapes, finite values, the tree) and stored as float64/int64/bool.
    """

    rest_joints: np.ndarray
    parents: np.ndarray
    rotvecs: np.ndarray
    transl: np.ndarray
    fps: float
    up_axis: str = "unknown"
    joint_names: tuple[str, ...] | None = None
    betas: np.ndarray | None = None
    valid: np.ndarray | None = None
    local_rotations: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        joints = as_float("rest_joints", self.rest_joints, (None, 3))
        J = joints.shape[0]
        rotvecs = as_float("rotvecs", self.rotvecs, (None, J, 3))
        T = rotvecs.shape[0]
        valid = np.ones(T, dtype=bool) if self.valid is None else np.asarray(self.valid, dtype=bool)
        check_shape("valid", valid, (T,))
        clean = {
            "rest_joints": joints,
            "parents": as_parents("parents", self.parents, J),
            "rotvecs": rotvecs,
            "transl": as_float("transl", self.transl, (T, 3)),
            "fps": frame_rate("fps", self.fps),
            "up_axis": normalize_up_axis(self.up_axis),
            "joint_names": _joint_names(self.joint_names, J),
            "betas": None if self.betas is None else as_float("betas", self.betas, (None,)),
            "valid": valid,
            "local_rotations": axis_angle_to_matrix_np(rotvecs),
        }
        for k, v in clean.items():
            object.__setattr__(self, k, v)

    def rest_offsets(self) -> np.ndarray:
        """(J, 3) metres, model frame: each joint's rest bone ``J_j - J_parent(j)``; joint 0's is ``J_0``."""
        par = self.parents
        return self.rest_joints - np.where(par[:, None] < 0, 0.0, self.rest_joints[np.maximum(par, 0)])

    @property
    def n_frames(self) -> int:
        """T."""
        return int(self.rotvecs.shape[0])

    @property
    def n_joints(self) -> int:
        """J."""
        return int(self.rest_joints.shape[0])


def _joint_names(joint_names, J: int) -> tuple[str, ...]:
    if joint_names is None:
        return tuple(SMPL24.names) if J == len(SMPL24) else tuple(f"joint_{j:02d}" for j in range(J))
    names = tuple(str(n) for n in joint_names)
    if len(names) != J:
        raise MvcapInputError(f"joint_names: expected {J} names, got {len(names)}")
    return names
