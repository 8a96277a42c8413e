"""The fit's initial body parameters (:class:`~mvcap.body.params.BodyParams`) from 3D keypoints.

Axis-angle in radians, metres, world frame. SMPL's rest pose faces +z with +y
up and the body's left at +x; ``global_orient`` rotates that frame into the
world about the root joint, and the root joint ends at ``J_0(β) + transl``.
"""

from __future__ import annotations

import numpy as np

from mvcap.body.params import BodyParams
from mvcap.skeletons import KeypointSet
from mvcap.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-9, n, 1.0)


def _midpoint(kp: np.ndarray, kset: KeypointSet, a: str, b: str) -> np.ndarray:
    return 0.5 * (kp[:, kset.index(a), :3] + kp[:, kset.index(b), :3])


def orientation_from_keypoints(
    keypoints3d: np.ndarray, kset: KeypointSet, pelvis: np.ndarray | None = None
) -> np.ndarray:
    """(T, K, 4) keypoints -> (T, 3, 3) body orientation (columns: left, up, forward).

    left = right hip -> left hip; up = pelvis -> shoulders' midpoint, made orthogonal to left;
    forward = left x up. pelvis: (T, 3) metres (None: the hips' midpoint); where one hip is missing,
    left is taken from the pelvis and the other hip. Frames whose shoulders, pelvis or both hips are
    missing (NaN) give NaN.
    """
    lh, rh = keypoints3d[:, kset.index("left_hip"), :3], keypoints3d[:, kset.index("right_hip"), :3]
    if pelvis is None:
        pelvis = 0.5 * (lh + rh)
    left = lh - rh
    left = np.where(np.isfinite(left), left, np.where(np.isfinite(lh), lh - pelvis, pelvis - rh))
    left = _unit(left)
    up = _midpoint(keypoints3d, kset, "left_shoulder", "right_shoulder") - pelvis
    up = _unit(up - (up * left).sum(-1, keepdims=True) * left)
    fwd = np.cross(left, up)
    return np.stack([left, up, fwd], axis=-1)


#: limb bones placed by inverse kinematics: (SMPL joint, its child joint, keypoint at the joint, keypoint at the child),
#: parents before children
IK_LIMBS = (
    (1, 4, "left_hip", "left_knee"),
    (4, 7, "left_knee", "left_ankle"),
    (2, 5, "right_hip", "right_knee"),
    (5, 8, "right_knee", "right_ankle"),
    (16, 18, "left_shoulder", "left_elbow"),
    (18, 20, "left_elbow", "left_wrist"),
    (17, 19, "right_shoulder", "right_elbow"),
    (19, 21, "right_elbow", "right_wrist"),
)


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) unit vectors -> (..., 3) axis-angle of the smallest rotation taking a to b."""
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)
    c = (a * b).sum(-1, keepdims=True)
    angle = np.arctan2(s, c)
    return np.where(s > 1e-9, axis / np.where(s > 1e-9, s, 1.0) * angle, 0.0)


def limb_pose_from_keypoints(
    keypoints3d: np.ndarray, kset: KeypointSet, R_root: np.ndarray, rest_joints: np.ndarray, parents
) -> np.ndarray:
    """(T, 23, 3) body pose that points the thighs, shanks, upper arms and forearms
    along the triangulated bones (smallest rotations; no twist). Spine, neck,
    collars, head, hands and feet stay at rest; bones with a missing keypoint too.

    keypoints3d: (T, K, 4); R_root: (T, 3, 3) global orientation; rest_joints: (24, 3).
    """
    T = keypoints3d.shape[0]
    world = {0: R_root}
    pose = np.zeros((T, 24, 3))

    def world_of(j: int) -> np.ndarray:
        if j not in world:
            world[j] = world_of(parents[j]) @ axis_angle_to_matrix_np(pose[:, j])
        return world[j]

    for j, child, a, b in IK_LIMBS:
        if not (kset.has(a) and kset.has(b)):
            continue
        rest = _unit(rest_joints[child] - rest_joints[j])
        target = _unit(keypoints3d[:, kset.index(b), :3] - keypoints3d[:, kset.index(a), :3])
        G = world_of(parents[j])
        local = np.einsum("tji,tj->ti", G, target)  # Gᵀ target
        ok = np.isfinite(local).all(-1)
        pose[:, j] = np.where(
            ok[:, None], _rotation_between(np.broadcast_to(rest, local.shape), np.where(ok[:, None], local, rest)), 0.0
        )
        world.pop(j, None)
    return pose[:, 1:]


def init_from_keypoints3d(
    keypoints3d: np.ndarray,
    kset: KeypointSet,
    rest_joints: np.ndarray,
    parents,
    n_betas: int,
    pelvis: np.ndarray | None = None,
) -> BodyParams:
    """A starting point for the refinement from triangulated keypoints.

    keypoints3d: (T, K, 4) metres + quality (NaN where missing).
    rest_joints: (24, 3) the model's rest joints for the mean shape; parents: (24,).
    pelvis: (T, 3) metres, e.g. the triangulation's (which places it also when a hip is hidden);
    None: the hips' midpoint.
    Orientation from hips and shoulders, translation from the pelvis, limbs by
    inverse kinematics (:func:`limb_pose_from_keypoints`). Frames without a
    pelvis, shoulders or orientation start from the nearest frame that has them
    (whether a frame is valid is decided by the fit's evidence, not here).
    """
    T = keypoints3d.shape[0]
    if pelvis is None:
        pelvis = _midpoint(keypoints3d, kset, "left_hip", "right_hip")
    R = orientation_from_keypoints(keypoints3d, kset, pelvis)
    ok = np.isfinite(R).all(axis=(1, 2)) & np.isfinite(pelvis).all(axis=1)
    if not ok.any():
        R = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()
        pelvis = np.zeros((T, 3))
        nearest = np.arange(T)
    else:
        good = np.flatnonzero(ok)
        nearest = good[np.abs(np.arange(T)[:, None] - good[None]).argmin(axis=1)]
        R, pelvis = R[nearest], pelvis[nearest]
    params = BodyParams(
        global_orient=matrix_to_axis_angle_np(R),
        body_pose=limb_pose_from_keypoints(keypoints3d[nearest], kset, R, rest_joints, parents),
        betas=np.zeros(n_betas),
        transl=pelvis - rest_joints[0],
    )
    return params
