"""Procedural everyday motions for synthetic data, on named SMPL joints.

Two forms of the same motions, in the model's own frame (+y up, +x the body's left, the body facing +z
at t = 0; axis-angle radians, see :mod:`mvcap.body.priors` for the joint axes):

- phase -> pose (:func:`motion_pose`, :data:`MOTIONS`): one (23, 3) body pose at a phase in [0, 1) with
  random amplitudes, for the estimator's training samples;
- whole sequences (:data:`SEQUENCES`: gait, squat, arm raise): global orientation (T, 3), body pose
  (T, 23, 3) and the root path (T, 3) in metres on the y = 0 floor plane plus a height, smooth, periodic
  where the motion is, and inside the default prior's joint limits, for rendered captures and fits.

The gait of both is :func:`gait_pose`. Use :func:`to_world` to place a sequence in a rig's world frame.
"""

from __future__ import annotations

import math

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np
from mvcap.skeletons import SMPL24

J = {n: i - 1 for i, n in enumerate(SMPL24.names)}  # body_pose row of each SMPL joint (pelvis = -1)
#: the motions of :func:`motion_pose`
MOTIONS = ("gait", "squat", "sit_to_stand", "reach", "single_leg_balance", "arm_raise")


def _pose(T: int) -> np.ndarray:
    return np.zeros((T, 23, 3))


def _arms_down(p: np.ndarray, angle: float = 1.2) -> None:
    """Lower the T-pose arms of poses (..., 23, 3) towards the sides (rotation about the body's z)."""
    p[..., J["left_shoulder"], 2] -= angle
    p[..., J["right_shoulder"], 2] += angle


def gait_pose(phase, amp: float = 0.45, arms_down: float = 1.2) -> np.ndarray:
    """Walking at ``phase`` (cycles, any shape (...)): hip flexion ``amp`` (rad) each way, the knee bent in
    swing, ankle flexion, the arms lowered by ``arms_down`` (rad) from the T-pose and swinging about the
    vertical against the legs, elbows bent, a little trunk twist. Returns (..., 23, 3) axis-angle."""
    ph = 2 * np.pi * np.asarray(phase, np.float64)
    p = np.zeros((*ph.shape, 23, 3))
    hip = amp * np.sin(ph)  # flexion is -x on the hips
    p[..., J["left_hip"], 0] = -hip
    p[..., J["right_hip"], 0] = hip
    p[..., J["left_knee"], 0] = 0.6 * np.clip(np.sin(ph + 1.2), 0, None) + 0.1
    p[..., J["right_knee"], 0] = 0.6 * np.clip(np.sin(ph + 1.2 + np.pi), 0, None) + 0.1
    p[..., J["left_ankle"], 0] = 0.15 * np.sin(ph + 0.5)
    p[..., J["right_ankle"], 0] = -0.15 * np.sin(ph + 0.5)
    _arms_down(p, arms_down)
    swing = 0.35 * amp / 0.45 * np.sin(ph)
    p[..., J["left_shoulder"], 1] = -swing
    p[..., J["right_shoulder"], 1] = -swing
    p[..., J["left_elbow"], 1] = -0.3
    p[..., J["right_elbow"], 1] = 0.3
    p[..., J["spine2"], 1] = 0.08 * np.sin(ph)
    return p


def gait(
    T: int, fps: float, speed: float = 1.2, cadence_hz: float = 0.9, radius: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walking (:func:`gait_pose`) with forward progression at ``speed`` m/s.

    radius: walk a circle of this radius (m) instead of a straight line.
    Returns (global_orient (T, 3), body_pose (T, 23, 3), root (T, 3)).
    """
    t = np.arange(T) / fps
    ph = 2 * np.pi * cadence_hz * t
    p = gait_pose(cadence_hz * t)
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


#: whole sequences by name: (T, fps) -> (global_orient, body_pose, root)
SEQUENCES = {"gait": gait, "squat": squat, "arm_raise": arm_raise}


def _mirror(pose: np.ndarray) -> np.ndarray:
    """Left-side axis-angle values -> the right side's (x kept, y and z negated)."""
    return pose * np.array([1.0, -1.0, -1.0])


def _set_pair(pose: np.ndarray, name: str, value) -> None:
    v = np.asarray(value, dtype=np.float64)
    pose[J["left_" + name]] += v
    pose[J["right_" + name]] += _mirror(v)


def motion_pose(motion: str, phase: float, rng: np.random.Generator) -> np.ndarray:
    """(23, 3) axis-angle body pose of a procedural everyday motion at ``phase`` in [0, 1).

    Axes follow the SMPL rest frame (+x the body's left, +y up, +z forward); see
    mvcap.body.priors for the joint-axis conventions. The gait is :func:`gait_pose` with a random
    amplitude and arm angle.
    """
    if motion not in MOTIONS:
        raise MvcapInputError(f"unknown motion '{motion}' (expected one of {', '.join(MOTIONS)})")
    p = np.zeros((23, 3))
    s = math.sin(2 * math.pi * phase)
    arms_down = rng.uniform(1.1, 1.4)
    if motion == "gait":
        return gait_pose(phase, rng.uniform(0.25, 0.5), arms_down)
    _set_pair(p, "shoulder", [0.0, 0.0, -arms_down])
    if motion in ("squat", "sit_to_stand"):
        d = 0.5 * (1 - math.cos(2 * math.pi * phase)) * rng.uniform(0.6, 1.0)
        hip, knee = (1.6, 2.0) if motion == "squat" else (1.45, 1.55)
        _set_pair(p, "hip", [-hip * d, 0.0, 0.1 * d])
        _set_pair(p, "knee", [knee * d, 0.0, 0.0])
        _set_pair(p, "ankle", [-0.45 * d, 0.0, 0.0])
        lean = 0.35 * d if motion == "squat" else 0.6 * math.sin(math.pi * phase)
        p[J["spine1"], 0] += lean / 2
        p[J["spine2"], 0] += lean / 2
        if motion == "squat":
            _set_pair(p, "shoulder", [-1.3 * d, 0.0, 0.9 * d])
    elif motion == "reach":
        side = "left" if rng.random() < 0.5 else "right"
        e = rng.uniform(-0.3, 1.2) * math.sin(math.pi * phase)
        fwd = rng.uniform(0.0, 1.2)
        v = np.array([0.0, -fwd, arms_down + e])
        p[J[side + "_shoulder"]] += v if side == "left" else _mirror(v)
        p[J["spine2"], 0] += 0.3 * math.sin(math.pi * phase)
        p[J["spine3"], 2] += (0.15 if side == "left" else -0.15) * math.sin(math.pi * phase)
    elif motion == "single_leg_balance":
        side = "left" if rng.random() < 0.5 else "right"
        lift = rng.uniform(0.6, 1.6)
        p[J[side + "_hip"], 0] += -lift
        p[J[side + "_knee"], 0] += rng.uniform(0.5, 1.8)
        _set_pair(p, "shoulder", [0.0, 0.0, rng.uniform(0.3, 1.0)])
        p[J["spine1"], 2] += 0.1 * s
    elif motion == "arm_raise":
        up = (arms_down + rng.uniform(0.8, 1.5)) * math.sin(math.pi * phase)
        forward = rng.random() < 0.5
        if forward:
            _set_pair(p, "shoulder", [-up, 0.0, 0.0])
        else:
            _set_pair(p, "shoulder", [0.0, 0.0, up])
    return p


def to_world(
    global_orient: np.ndarray, root: np.ndarray, model_to_world: np.ndarray, origin: np.ndarray, root_rest: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Place a motion from the model frame into a world frame.

    model_to_world: (3, 3) rotation (e.g. +y up -> +z up); origin: (3,) world
    point of the model frame's origin; root_rest: (3,) the model's rest root joint J_0(β).
    Returns (global_orient (T, 3) in the world, transl (T, 3)) such that the root
    joint lands at ``origin + model_to_world @ root``.
    """
    R = model_to_world @ axis_angle_to_matrix_np(global_orient)
    root_world = origin + root @ model_to_world.T
    return matrix_to_axis_angle_np(R), root_world - root_rest
