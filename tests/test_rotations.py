"""The numpy and torch rotation conversions agree, at every angle (one small-angle cutoff for both)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.rotations import (
    SMALL_ANGLE_SQ,
    axis_angle_to_matrix,
    axis_angle_to_matrix_np,
    matrix_to_axis_angle,
    matrix_to_axis_angle_np,
)

# 0, either side of the cutoff (1e-6 rad), small, ordinary and near pi
ANGLES = (0.0, 1e-9, 3e-7, 0.999e-6, 1.001e-6, 1e-5, 1e-3, 0.5, 2.0, np.pi - 1e-4)


@pytest.mark.parametrize("angle", ANGLES)
def test_numpy_and_torch_give_the_same_matrix_and_back(angle):
    rng = np.random.default_rng(0)
    axes = rng.normal(size=(256, 3))
    rvec = axes / np.linalg.norm(axes, axis=-1, keepdims=True) * angle
    R_np = axis_angle_to_matrix_np(rvec)
    R_t = axis_angle_to_matrix(torch.from_numpy(rvec)).numpy()
    # about the cutoff both take the same branch with the same arithmetic: identical to the last bit
    # (with the old cutoffs, 1e-8 rad in numpy and 1e-6 in torch, they differed between the two)
    np.testing.assert_allclose(R_np, R_t, rtol=0, atol=0.0 if angle <= 1e-5 else 1e-15)
    np.testing.assert_allclose(R_np.transpose(0, 2, 1) @ R_np, np.broadcast_to(np.eye(3), R_np.shape), atol=1e-14)
    back_np = matrix_to_axis_angle_np(R_np)
    back_t = matrix_to_axis_angle(torch.from_numpy(R_np)).numpy()
    np.testing.assert_allclose(back_np, back_t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back_np, rvec, rtol=0, atol=1e-7 if angle > 3 else 1e-12)


def test_the_cutoff_sits_where_both_formulas_agree():
    """Just above and below the cutoff the Taylor and closed forms agree to float64 precision."""
    theta = np.sqrt(SMALL_ANGLE_SQ)
    for t in (theta * 0.999, theta * 1.001):
        assert abs((1 - t * t / 6) - np.sin(t) / t) < 1e-15
        assert (
            abs((0.5 - t * t / 24) - (1 - np.cos(t)) / (t * t)) < 1e-4
        )  # (1 - cos t) / t² loses digits; b multiplies |K|² ~ t²


def _old_bundle_rodrigues(rvec: np.ndarray) -> np.ndarray:
    """calib/bundle.py's own axis-angle -> matrix before issue 27 (kept here as the reference it was)."""
    r = np.asarray(rvec, np.float64)
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    small = theta < 1e-12
    k = r / np.where(small, 1.0, theta)
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    Kx = np.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], -1).reshape(*r.shape[:-1], 3, 3)
    s, c = np.sin(theta)[..., None], np.cos(theta)[..., None]
    R = np.eye(3) + s * Kx + (1 - c) * (Kx @ Kx)
    Rs = np.eye(3) + np.stack(
        [zero, -r[..., 2], r[..., 1], r[..., 2], zero, -r[..., 0], -r[..., 1], r[..., 0], zero], -1
    ).reshape(*r.shape[:-1], 3, 3)
    return np.where(small[..., None], Rs, R)


def test_the_one_converter_agrees_with_opencv_and_the_twins_it_replaced():
    """axis_angle_to_matrix_np / matrix_to_axis_angle_np against cv2.Rodrigues (both directions) and the old
    bundle adjuster's converter, on random vectors of every size up to just below pi (atol 1e-12)."""
    import cv2

    from mvcap.rotations import matrix_to_axis_angle_np

    rng = np.random.default_rng(27)
    axes = rng.normal(size=(400, 3))
    rvecs = axes / np.linalg.norm(axes, axis=-1, keepdims=True) * rng.uniform(0.0, np.pi - 1e-3, (400, 1))
    rvecs[:20] *= 10.0 ** rng.uniform(-14, -5, (20, 1))  # tiny angles too
    R = axis_angle_to_matrix_np(rvecs)
    np.testing.assert_allclose(R, _old_bundle_rodrigues(rvecs), rtol=0, atol=1e-12)
    for rv, Ri in zip(rvecs, R):
        np.testing.assert_allclose(Ri, cv2.Rodrigues(rv)[0], rtol=0, atol=1e-12)
        if np.linalg.norm(rv) > 1e-4:  # below about 1e-5 rad OpenCV returns the zero vector
            np.testing.assert_allclose(matrix_to_axis_angle_np(Ri), cv2.Rodrigues(Ri)[0].ravel(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(matrix_to_axis_angle_np(R), rvecs, rtol=0, atol=1e-12)


def test_procrustes_and_the_angle_between_rotations_live_with_the_rotations():
    from mvcap.rotations import apply_similarity, procrustes, rotation_angle_deg

    rng = np.random.default_rng(3)
    x = rng.normal(size=(12, 3))
    R = axis_angle_to_matrix_np(np.array([0.3, -0.2, 0.9]))
    s, Rh, t = procrustes(x, 1.5 * x @ R.T + [0.1, 0.2, 0.3])
    np.testing.assert_allclose(apply_similarity(x, s, Rh, t), 1.5 * x @ R.T + [0.1, 0.2, 0.3], atol=1e-12)
    assert abs(rotation_angle_deg(Rh, np.eye(3)) - np.degrees(np.linalg.norm([0.3, -0.2, 0.9]))) < 1e-9


@pytest.mark.parametrize("scale", [1e-9, 0.3, 2.5])
def test_gradcheck_the_torch_conversions(scale):
    """The module's differentiable ops (float64): axis-angle -> matrix (also below the small-angle cutoff),
    matrix -> axis-angle (away from pi), and the 6D form both ways."""
    from mvcap.rotations import matrix_to_rot6d, rot6d_to_matrix

    g = torch.Generator().manual_seed(int(scale * 10))
    r = (torch.randn(5, 3, generator=g, dtype=torch.float64) * scale).requires_grad_()
    assert torch.autograd.gradcheck(axis_angle_to_matrix, (r,), eps=1e-7 if scale > 1e-6 else 1e-12, atol=1e-6)
    if scale > 1e-6:
        R = axis_angle_to_matrix(r.detach()).requires_grad_()
        assert torch.autograd.gradcheck(
            lambda M: matrix_to_axis_angle(rot6d_to_matrix(matrix_to_rot6d(M))), (R,), eps=1e-7, atol=1e-6
        )
    x6 = torch.randn(4, 6, generator=g, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(rot6d_to_matrix, (x6,), eps=1e-7, atol=1e-6)
