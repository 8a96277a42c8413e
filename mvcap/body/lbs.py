"""Batched linear blend skinning for SMPL-format models (pure functions, no state).

Convention: right-handed model frame in metres; for SMPL-format models +y is
up, the body faces +z and its left side is at +x in the rest pose. Rotations
are matrices acting on column vectors, relative to the parent joint's frame
(SMPL's local joint rotations). Letters: B batch, V vertices, J joints (24 for
SMPL), n shape coefficients, P pose-corrective coefficients (9 * (J - 1)).

The steps follow the SMPL paper (Loper et al. 2015, eqs. 2-10):

1. ``v_shaped = v_template + shapedirs @ betas``; joints ``J = J_regressor @ v_shaped``
   (here precomputed linearly: ``J = J_template + J_shapedirs @ betas``);
2. ``v_posed = v_shaped + posedirs @ vec(R[1:] - I)`` (pose correctives);
3. forward kinematics along the tree; each joint's transform removes its rest
   position, so that ``G_j @ x`` maps rest points to posed points;
4. per vertex, the weighted sum of joint transforms applied to ``v_posed``.
"""

from __future__ import annotations

import functools
from typing import Protocol

import torch


def kinematic_levels(parents: list[int] | tuple[int, ...]) -> list[list[int]]:
    """Group joints by depth in the tree (root first); each level only needs the previous ones.

    parents: (J,) parent index per joint, -1 for the root; parents precede children.
    """
    depth: list[int] = []
    for j, p in enumerate(parents):
        if p >= j:
            raise ValueError(f"joint {j} has parent {p}: parents must come before their children")
        depth.append(0 if p < 0 else depth[p] + 1)
    levels: list[list[int]] = [[] for _ in range(max(depth) + 1)]
    for j, d in enumerate(depth):
        levels[d].append(j)
    return levels


def shape_blend(template: torch.Tensor, dirs: torch.Tensor, betas: torch.Tensor) -> torch.Tensor:
    """template (N, 3) + dirs (N, 3, n) @ betas (B, n') -> (B, N, 3); uses the first n' <= n dirs."""
    n = betas.shape[1]
    if n == 0:
        return template.expand(betas.shape[0], -1, -1)
    offsets = torch.einsum("bk,nck->bnc", betas, dirs[..., :n])
    return template.unsqueeze(0) + offsets


def pose_feature(rotmats: torch.Tensor) -> torch.Tensor:
    """(B, J, 3, 3) local rotations -> (B, 9 * (J - 1)) = vec(R_j - I) for j >= 1, row-major (SMPL's layout)."""
    eye = torch.eye(3, dtype=rotmats.dtype, device=rotmats.device)
    return (rotmats[:, 1:] - eye).reshape(rotmats.shape[0], -1)


@functools.lru_cache(maxsize=32)
def _plan(
    parents: tuple[int, ...], device: torch.device
) -> tuple[list[tuple[torch.Tensor, torch.Tensor]], torch.Tensor, torch.Tensor]:
    """Per tree level: (joint indices, positions of their parents in the previous level);
    the permutation from level order back to joint order; parent index (root -> itself)."""
    levels = kinematic_levels(parents)
    pos = {}
    for level in levels:
        for k, j in enumerate(level):
            pos[j] = k
    plan = [
        (
            torch.as_tensor(level, device=device),
            torch.as_tensor([pos[parents[j]] if parents[j] >= 0 else 0 for j in level], device=device),
        )
        for level in levels
    ]
    order = [j for level in levels for j in level]
    inverse = torch.as_tensor([order.index(j) for j in range(len(parents))], device=device)
    par = torch.as_tensor([max(p, 0) for p in parents], device=device)
    return plan, inverse, par


def forward_kinematics(
    rotmats: torch.Tensor, joints: torch.Tensor, parents: list[int] | tuple[int, ...]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pose the skeleton.

    rotmats: (B, J, 3, 3) local rotations (joint 0: global orientation).
    joints: (B, J, 3) rest joint positions, metres.
    Returns (posed_joints (B, J, 3), skinning transforms (B, J, 3, 4)): the
    transform of joint j maps a rest-pose point rigidly attached to joint j to
    its posed position (root at its rest position, no translation added). The tree's plan (its levels) is
    cached per ``parents``.
    """
    plan, inverse, par = _plan(tuple(int(p) for p in parents), joints.device)
    rel = joints - joints[:, par]
    rel = torch.cat([joints[:, :1], rel[:, 1:]], dim=1) if parents[0] < 0 else rel
    Rs, ts = [], []
    for depth, (idx, ppos) in enumerate(plan):
        R_loc, t_loc = rotmats[:, idx], rel[:, idx]
        if depth == 0:
            R_w, t_w = R_loc, t_loc
        else:
            pR, pt = Rs[-1][:, ppos], ts[-1][:, ppos]
            R_w = pR @ R_loc
            t_w = pt + (pR @ t_loc.unsqueeze(-1)).squeeze(-1)
        Rs.append(R_w)
        ts.append(t_w)
    R = torch.cat(Rs, 1)[:, inverse]
    posed = torch.cat(ts, 1)[:, inverse]
    t = posed - (R @ joints.unsqueeze(-1)).squeeze(-1)
    return posed, torch.cat([R, t.unsqueeze(-1)], dim=-1)


def skin(points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Linear blend skinning.

    points: (B, N, 3) rest-pose points (already shaped and pose-corrected).
    weights: (N, J) skinning weights, rows summing to 1.
    transforms: (B, J, 3, 4) from :func:`forward_kinematics`.
    Returns (B, N, 3) posed points.
    """
    B, J = transforms.shape[:2]
    # Blend the 3x4 transforms per point: (N, J) @ (B, J, 12) -> (B, N, 3, 4); then apply them.
    T = torch.matmul(weights, transforms.reshape(B, J, 12)).reshape(B, -1, 3, 4)
    return torch.matmul(T[..., :3], points.unsqueeze(-1)).squeeze(-1) + T[..., 3]


class SkinnedMesh(Protocol):
    """What :func:`lbs` reads of a body model (:class:`mvcap.body.BodyModel` has it): v_template (V, 3) metres;
    shapedirs (V, 3, n_max); posedirs (P, V * 3) or None (no pose correctives); J_template (J, 3) = J_regressor @
    v_template; J_shapedirs (J, 3, n_max) = J_regressor @ shapedirs; lbs_weights (V, J); parents (J,), -1 for the root."""

    v_template: torch.Tensor
    shapedirs: torch.Tensor
    posedirs: torch.Tensor | None
    J_template: torch.Tensor
    J_shapedirs: torch.Tensor
    lbs_weights: torch.Tensor
    parents: list[int] | tuple[int, ...]


def lbs(betas: torch.Tensor, rotmats: torch.Tensor, mesh: SkinnedMesh) -> tuple[torch.Tensor, torch.Tensor]:
    """Shape, pose-correct and skin the mesh of a body model.

    betas: (B, n) shape coefficients (n <= mesh.shapedirs.shape[2]).
    rotmats: (B, J, 3, 3) local rotations.
    mesh: the model's template, blend shapes and skinning weights (:class:`SkinnedMesh`).
    Returns (vertices (B, V, 3), joints (B, J, 3)), posed, root not translated.
    """
    B = rotmats.shape[0]
    v = shape_blend(mesh.v_template, mesh.shapedirs, betas)
    joints_rest = shape_blend(mesh.J_template, mesh.J_shapedirs, betas)
    if mesh.posedirs is not None:
        v = v + (pose_feature(rotmats) @ mesh.posedirs).reshape(B, -1, 3)
    joints, transforms = forward_kinematics(rotmats, joints_rest, mesh.parents)
    return skin(v, mesh.lbs_weights, transforms), joints
