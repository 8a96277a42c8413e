"""Shared inputs and numpy references for the export tests (no tests here).

A toy SMPL-shaped body: SMPL's 24-joint tree with human-like rest joints, a few
skinned vertices around each joint, random local rotations and translations.
The references are the plain equations of SMPL's forward kinematics and LBS:
``G_0 = [R_0 | J_0 + transl]``, ``G_j = G_parent [R_j | J_j - J_parent]``,
``v' = sum_j w_j G_j (v - J_j)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvcap.export.motion import SkeletonMotion
from mvcap.skeletons import SMPL24_PARENTS
from mvcap.rotations import axis_angle_to_matrix_np

# rough SMPL rest joints (metres, SMPL model frame: +y up, body faces +z, left at +x)
REST_JOINTS = np.array(
    [
        [0.00, 0.00, 0.00],
        [0.06, -0.09, 0.00],
        [-0.06, -0.09, 0.00],
        [0.00, 0.11, -0.02],
        [0.10, -0.47, 0.01],
        [-0.10, -0.47, 0.01],
        [0.00, 0.25, 0.00],
        [0.09, -0.87, -0.03],
        [-0.09, -0.87, -0.03],
        [0.00, 0.30, 0.02],
        [0.11, -0.93, 0.09],
        [-0.11, -0.93, 0.09],
        [0.00, 0.51, -0.01],
        [0.08, 0.41, 0.00],
        [-0.08, 0.41, 0.00],
        [0.01, 0.60, 0.04],
        [0.18, 0.44, -0.01],
        [-0.18, 0.44, -0.01],
        [0.44, 0.43, -0.03],
        [-0.44, 0.43, -0.03],
        [0.69, 0.44, -0.03],
        [-0.69, 0.44, -0.03],
        [0.77, 0.43, -0.04],
        [-0.77, 0.43, -0.04],
    ]
)
PARENTS = np.array(SMPL24_PARENTS)


@dataclass
class ToyMotion:
    vertices: np.ndarray  # (N, 3) rest, metres
    faces: np.ndarray  # (F, 3)
    weights: np.ndarray  # (N, 24), at most 4 non-zero per vertex
    joints: np.ndarray  # (24, 3) rest
    parents: np.ndarray  # (24,)
    rotvecs: np.ndarray  # (T, 24, 3) axis-angle
    rotations: np.ndarray  # (T, 24, 3, 3)
    transl: np.ndarray  # (T, 3)
    fps: float

    def skeleton(
        self, up_axis: str = "unknown", betas: np.ndarray | None = None, valid: np.ndarray | None = None
    ) -> SkeletonMotion:
        """The exporters' value for this motion (its rest joints, parents, rotvecs, translations and fps)."""
        return SkeletonMotion(
            self.joints, self.parents, self.rotvecs, self.transl, self.fps, up_axis=up_axis, betas=betas, valid=valid
        )


def toy_motion(T: int = 5, seed: int = 0, per_joint: int = 3, max_angle: float = 1.2) -> ToyMotion:
    rng = np.random.default_rng(seed)
    J = REST_JOINTS + rng.normal(scale=0.005, size=REST_JOINTS.shape)
    N = 24 * per_joint
    owner = np.repeat(np.arange(24), per_joint)
    v = J[owner] + rng.normal(scale=0.04, size=(N, 3))
    w = np.zeros((N, 24))
    for i, j in enumerate(owner):
        others = rng.choice([k for k in range(24) if k != j], size=rng.integers(0, 4), replace=False)
        w[i, j] = 1.0
        w[i, others] = rng.uniform(0.05, 0.6, size=others.size)
    w /= w.sum(1, keepdims=True)
    faces = np.array([rng.choice(N, size=3, replace=False) for _ in range(2 * N)])
    axes = rng.normal(size=(T, 24, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    rotvecs = axes * rng.uniform(0.0, max_angle, size=(T, 24, 1))
    transl = rng.normal(scale=0.5, size=(T, 3)) + np.array([0.2, -0.1, 0.9])
    return ToyMotion(v, faces, w, J, PARENTS.copy(), rotvecs, axis_angle_to_matrix_np(rotvecs), transl, 30.0)


def fk(rotations: np.ndarray, joints: np.ndarray, parents, transl: np.ndarray) -> np.ndarray:
    """(T, J, 4, 4) world transforms G_j of SMPL's forward kinematics."""
    T, J = rotations.shape[:2]
    G = np.zeros((T, J, 4, 4))
    G[..., 3, 3] = 1.0
    for j in range(J):
        local = np.zeros((T, 4, 4))
        local[:, :3, :3] = rotations[:, j]
        local[:, 3, 3] = 1.0
        if parents[j] < 0:
            local[:, :3, 3] = joints[j] + transl
            G[:, j] = local
        else:
            local[:, :3, 3] = joints[j] - joints[parents[j]]
            G[:, j] = G[:, parents[j]] @ local
    return G


def posed_joints(m: ToyMotion) -> np.ndarray:
    """(T, J, 3) metres, world."""
    return fk(m.rotations, m.joints, m.parents, m.transl)[..., :3, 3]


def lbs(m: ToyMotion) -> np.ndarray:
    """(T, N, 3) skinned vertices, world, metres."""
    G = fk(m.rotations, m.joints, m.parents, m.transl)
    A = G.copy()
    A[..., :3, 3] -= np.einsum("tjab,jb->tja", G[..., :3, :3], m.joints)  # G_j @ translate(-J_j)
    vh = np.concatenate([m.vertices, np.ones((len(m.vertices), 1))], 1)
    per_joint = np.einsum("tjab,nb->tnja", A, vh)[..., :3]  # (T, N, J, 3)
    return np.einsum("nj,tnja->tna", m.weights, per_joint)
