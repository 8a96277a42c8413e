"""The rotation maths: axis-angle (Rodrigues), rotation matrices, quaternions, the 6D form, and Procrustes.

A bottom-layer module (no mvcap imports): the calibration, the geometry, the body and everything above
use it. Names say the direction (``axis_angle_to_matrix``, ``matrix_to_axis_angle``).

Every conversion is batched over leading dimensions and comes in a numpy flavour
(``*_np``, float64) and a torch flavour (differentiable, any float dtype/device); the two share one
small-angle cutoff and agree to 1e-15 (tests/test_rotations.py). Angles are radians; matrices act on
column vectors (``x' = R @ x``).

The 6D form (Zhou et al. 2019) is the first two *columns* of R, laid out as
``(..., 6) = [R[:, 0], R[:, 1]]``.

Procrustes (Umeyama 1991, :func:`procrustes`): s, R, t minimising ``sum_i w_i |s R x_i + t - y_i|²``
for each batch item, with R a proper rotation (det +1).
"""

from __future__ import annotations

import numpy as np
import torch

#: below this squared angle (rad², i.e. 1e-6 rad) Rodrigues' coefficients are their Taylor series; numpy and
#: torch use the same cutoff, so that both give the same matrices (tests/test_rotations.py compares them)
SMALL_ANGLE_SQ = 1e-12
#: below this quaternion vector norm the axis-angle is taken from the small-angle limit (numpy and torch)
SMALL_SIN_HALF = 1e-12

# --- numpy ------------------------------------------------------------------


def axis_angle_to_matrix_np(rvec: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle in radians -> (..., 3, 3) rotation matrices."""
    rvec = np.asarray(rvec, dtype=np.float64)
    theta2 = (rvec * rvec).sum(-1, keepdims=True)[..., None]  # (..., 1, 1)
    K = _skew_np(rvec)
    small = theta2 < SMALL_ANGLE_SQ
    theta2_safe = np.where(small, 1.0, theta2)
    safe = np.sqrt(theta2_safe)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / theta2_safe)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + a * K + b * (K @ K)


def matrix_to_axis_angle_np(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle, angle in [0, pi]."""
    R = np.asarray(R, dtype=np.float64)
    quat = matrix_to_quaternion_np(R)  # (w, x, y, z), w >= 0
    w = quat[..., :1]
    xyz = quat[..., 1:]
    s = np.linalg.norm(xyz, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    small = s < SMALL_SIN_HALF
    scale = np.where(small, 2.0 / np.maximum(w, 1e-12), angle / np.where(small, 1.0, s))
    return xyz * scale


def _quaternion_rows(m, stack):
    """The four candidate quaternions of rotation matrices, for numpy and torch alike.

    m: (..., 3, 3) array or tensor; stack: ``np.stack`` or ``torch.stack``. Returns rows (..., 4, 4), row i being
    (w, x, y, z) scaled by 4 q_i, and diag (..., 4) = 4 q_i² (i = w, x, y, z): the row with the largest is the
    best-conditioned one.
    """
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    dx, dy, dz = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    sxy, sxz, syz = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1]
    d = (1 + tr, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22)
    table = ((d[0], dx, dy, dz), (dx, d[1], sxy, sxz), (dy, sxy, d[2], syz), (dz, sxz, syz, d[3]))
    return stack([stack(row, -1) for row in table], -2), stack(d, -1)


def matrix_to_quaternion_np(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4) unit quaternions (w, x, y, z) with w >= 0."""
    cand, diag = _quaternion_rows(np.asarray(R, dtype=np.float64), np.stack)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None].repeat(4, -1), axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quaternion_to_matrix_np(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3, 3) rotation matrices."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _skew_np(v: np.ndarray) -> np.ndarray:
    z = np.zeros_like(v[..., 0])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


# --- torch ------------------------------------------------------------------


def axis_angle_to_matrix(rvec: torch.Tensor) -> torch.Tensor:
    """(..., 3) axis-angle -> (..., 3, 3); differentiable, also at zero angle."""
    theta2 = (rvec * rvec).sum(-1, keepdim=True)[..., None]  # (..., 1, 1)
    small = theta2 < SMALL_ANGLE_SQ
    theta2_safe = torch.where(small, torch.ones_like(theta2), theta2)
    theta = torch.sqrt(theta2_safe)
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / theta2_safe)
    K = _skew(rvec)
    eye = torch.eye(3, dtype=rvec.dtype, device=rvec.device).expand(K.shape)
    return eye + a * K + b * (K @ K)


def _skew(v: torch.Tensor) -> torch.Tensor:
    z = torch.zeros_like(v[..., 0])
    x, y, w = v.unbind(-1)
    return torch.stack([torch.stack([z, -w, y], -1), torch.stack([w, z, -x], -1), torch.stack([-y, x, z], -1)], -2)


def matrix_to_axis_angle(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 3) axis-angle (angle in [0, pi]); via quaternions."""
    q = matrix_to_quaternion(R)
    w, xyz = q[..., :1], q[..., 1:]
    s = torch.linalg.norm(xyz, dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, w)
    small = s < SMALL_SIN_HALF
    scale = torch.where(small, 2.0 / w.clamp_min(1e-12), angle / torch.where(small, torch.ones_like(s), s))
    return xyz * scale


def matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 4) unit quaternions (w, x, y, z), w >= 0."""
    rows, diag = _quaternion_rows(R, torch.stack)
    best = diag.argmax(-1)
    q = torch.gather(rows, -2, best[..., None, None].expand(*best.shape, 1, 4))[..., 0, :]
    q = q / torch.linalg.norm(q, dim=-1, keepdim=True)
    return torch.where(q[..., :1] < 0, -q, q)


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt on the two stored columns."""
    a1, a2 = x[..., 0:3], x[..., 3:6]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = torch.nn.functional.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 6): the first two columns."""
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle of ``Ra Rbᵀ`` in degrees; Ra, Rb (3, 3)."""
    c = (np.trace(np.asarray(Ra) @ np.asarray(Rb).T) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


# --- Procrustes (numpy) --------------------------------------------------------


def procrustes(x: np.ndarray, y: np.ndarray, scale: bool = True, weights: np.ndarray | None = None):
    """Align ``x`` to ``y``.

    x, y: (..., N, 3) point sets (same units). weights: (..., N) >= 0, optional.
    Returns (s (...,), R (..., 3, 3), t (..., 3)) with ``s * x @ R.T + t ≈ y``.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    w = np.ones(x.shape[:-1]) if weights is None else np.asarray(weights, dtype=np.float64)
    wsum = np.maximum(w.sum(-1, keepdims=True), 1e-12)  # (..., 1)
    mx = (w[..., None] * x).sum(-2) / wsum
    my = (w[..., None] * y).sum(-2) / wsum
    xc, yc = x - mx[..., None, :], y - my[..., None, :]
    cov = np.einsum("...n,...ni,...nj->...ij", w, yc, xc) / wsum[..., None]  # (..., 3, 3)
    U, S, Vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones(S.shape)
    D[..., 2] = d
    R = U @ (D[..., :, None] * Vt)
    if scale:
        var_x = (w * (xc**2).sum(-1)).sum(-1) / wsum[..., 0]
        s = (S * D).sum(-1) / np.maximum(var_x, 1e-300)
    else:
        s = np.ones(x.shape[:-2])
    t = my - s[..., None] * np.einsum("...ij,...j->...i", R, mx)
    return s, R, t


def apply_similarity(x: np.ndarray, s: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``s * x @ R.T + t`` for x (..., N, 3)."""
    return s[..., None, None] * np.einsum("...ij,...nj->...ni", R, x) + t[..., None, :]
