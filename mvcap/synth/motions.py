"""Procedural everyday motions for synthetic captures (gait, squat, arm raise).

Each motion returns SMPL parameters in the model's own frame (+y up, the body
facing +z at t = 0): global orientation (T, 3) and body pose (T, 23, 3)
axis-angle in radians, and the root path (T, 3) in metres on the y = 0 floor
plane plus a height. They are smooth, periodic where the motion is, and inside
the default prior's joint limits. Use :func:`to_world` to place them in a rig's
world frame.
"""

from __future__ import annotations

import numpy as np

from mvcap.skeletons import SMPL24
from mvcap.geometry.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np

J = {n: i - 1 for i, n in enumerate(SMPL24.names)}  # body_pose index of each joint (pelvis = -1)


def _pose(T: int) -> np.ndarray:
    return np.zeros((T, 23, 3))


def _arms_down(p: np.ndarray, angle: float = 1.2) -> None:
    """Lower the T-pose arms towards the sides (rotation about the body's z)."""
    p[:, J["left_shoulder"], 2] -= angle
    p[:, J["right_shoulder"], 2] += angle


def gait(T: int, fps: float, speed: float = 1.2, cadence_hz: float = 0.9, radius: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walking: hip/knee/ankle flexion cycles, arm swing, forward progression.

    radius: walk a circle of this radius (m) instead of a straight line.
    Returns (global_orient (T, 3), body_pose (T, 23, 3), root (T, 3)).
    """
    t = np.arange(T) / fps
    ph = 2 * np.pi * cadence_hz * t
    p = _pose(T)
    hip = 0.45 * np.sin(ph)  # flexion is -x on the hips
    p[:, J["left_hip"], 0] = -hip
    p[:, J["right_hip"], 0] = hip
    p[:, J["left_knee"], 0] = 0.6 * np.clip(np.sin(ph + 1.2), 0, None) + 0.1
    p[:, J["right_knee"], 0] = 0.6 * np.clip(np.sin(ph + 1.2 + np.pi), 0, None) + 0.1
    p[:, J["left_ankle"], 0] = 0.15 * np.sin(ph + 0.5)
    p[:, J["right_ankle"], 0] = -0.15 * np.sin(ph + 0.5)
    _arms_down(p)
    p[:, J["left_shoulder"], 1] = -0.35 * np.sin(ph)
    p[:, J["right_shoulder"], 1] = -0.35 * np.sin(ph)
    p[:, J["left_elbow"], 1] = -0.3
    p[:, J["right_elbow"], 1] = 0.3
    p[:, J["spine2"], 1] = 0.08 * np.sin(ph)
    dist = speed * t
    if radius:
        a = dist / radius
        root = np.stack([radius * (1 - np.cos(a)), np.zeros(T), radius * np.sin(a)], -1)
        yaw = a
    else:
        root = np.stack([np.zeros(T), np.zeros(T), dist], -1)
        yaw = np.zeros(T)
    root[:, 1] = 0.93 + 0.02 * np.cos(2 * ph)
    go = np.stack([np.zeros(T), yaw, np.zeros(T)], -1)
    return go, p, root


def squat(T: int, fps: float, period_s: float = 3.0, depth: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squats in place: hips and knees flex together, arms forward for balance."""
    t = np.arange(T) / fps
    s = depth * 0.5 * (1 - np.cos(2 * np.pi * t / period_s))  # 0 .. depth
    p = _pose(T)
    for side in ("left", "right"):
        p[:, J[f"{side}_hip"], 0] = -1.4 * s
        p[:, J[f"{side}_knee"], 0] = 1.9 * s
        p[:, J[f"{side}_ankle"], 0] = -0.35 * s
    _arms_down(p, 0.2)
    p[:, J["left_shoulder"], 1] = -1.2 * s - 0.2
    p[:, J["right_shoulder"], 1] = 1.2 * s + 0.2
    p[:, J["spine1"], 0] = 0.3 * s
    root = np.stack([np.zeros(T), 0.93 - 0.42 * s, -0.1 * s], -1)
    return np.zeros((T, 3)), p, root


def arm_raise(T: int, fps: float, period_s: float = 4.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Both arms raised from the sides to overhead and back (shoulder abduction)."""
    t = np.arange(T) / fps
    s = 0.5 * (1 - np.cos(2 * np.pi * t / period_s))
    p = _pose(T)
    p[:, J["left_shoulder"], 2] = -1.3 + 2.4 * s
    p[:, J["right_shoulder"], 2] = 1.3 - 2.4 * s
    p[:, J["left_elbow"], 1] = -0.2
    p[:, J["right_elbow"], 1] = 0.2
    root = np.stack([np.zeros(T), np.full(T, 0.93), np.zeros(T)], -1)
    return np.zeros((T, 3)), p, root


MOTIONS = {"gait": gait, "squat": squat, "arm_raise": arm_raise}


def to_world(global_orient: np.ndarray, root: np.ndarray, model_to_world: np.ndarray, origin: np.ndarray, root_rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Place a motion from the model frame into a world frame.

    model_to_world: (3, 3) rotation (e.g. +y up -> +z up); origin: (3,) world
    point of the model frame's origin; root_rest: (3,) the model's rest root joint J_0(β).
    Returns (global_orient (T, 3) in the world, transl (T, 3)) such that the root
    joint lands at ``origin + model_to_world @ root``.
    """
    R = model_to_world @ axis_angle_to_matrix_np(global_orient)
    root_world = origin + root @ model_to_world.T
    return matrix_to_axis_angle_np(R), root_world - root_rest
