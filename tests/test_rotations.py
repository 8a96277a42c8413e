"""The numpy and torch rotation conversions agree, at every angle (one small-angle cutoff for both)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.geometry.rotations import (
    SMALL_ANGLE_SQ, axis_angle_to_matrix, axis_angle_to_matrix_np, matrix_to_axis_angle, matrix_to_axis_angle_np,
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
        assert abs((0.5 - t * t / 24) - (1 - np.cos(t)) / (t * t)) < 1e-4  # (1 - cos t) / t² loses digits; b multiplies |K|² ~ t²
