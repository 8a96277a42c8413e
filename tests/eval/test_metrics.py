"""Metrics against values computed by hand, and Procrustes against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import procrustes as scipy_procrustes
from scipy.spatial.transform import Rotation

from mvcap.eval.metrics import auc, evaluate_joints, joint_errors, pck, root_aligned
from mvcap.rotations import apply_similarity, procrustes


def test_mpjpe_pck_auc_by_hand():
    gt = np.zeros((1, 4, 3))
    pred = gt.copy()
    pred[0, :, 0] = [0.0, 0.010, 0.100, 0.200]  # 0, 10, 100, 200 mm
    err = joint_errors(pred, gt)
    np.testing.assert_allclose(err, [[0, 0.01, 0.1, 0.2]])
    assert pck(err) == 0.75
    # AUC over 0..150 step 5 mm (31 thresholds): joint0 counts 31, joint1 (10 mm) 29, joint2 (100 mm) 11, joint3 0
    assert auc(err) == pytest.approx((31 + 29 + 11 + 0) / (4 * 31))
    m = evaluate_joints(pred, gt)
    assert m["mpjpe"] == pytest.approx(0.0775)


def test_nan_joints_are_left_out():
    gt = np.zeros((2, 3, 3))
    pred = gt + [0.01, 0, 0]
    pred[0, 1] = np.nan
    assert evaluate_joints(pred, gt)["mpjpe"] == pytest.approx(0.01)


def test_procrustes_recovers_similarity_and_matches_scipy():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(20, 3))
    R = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()
    y = 1.7 * x @ R.T + [0.2, -0.5, 3.0]
    s, Rh, t = procrustes(x, y)
    assert s == pytest.approx(1.7) and np.allclose(Rh, R) and np.allclose(t, [0.2, -0.5, 3.0])
    noisy = y + rng.normal(scale=0.05, size=y.shape)
    aligned = apply_similarity(x, *procrustes(x, noisy))
    # scipy standardises both sets; compare the residual after the same normalisation
    _, _, disparity = scipy_procrustes(noisy, x)
    yc = noisy - noisy.mean(0)
    ours = ((aligned - noisy) ** 2).sum() / (yc**2).sum()
    assert ours == pytest.approx(disparity, rel=1e-9)


def test_pa_mpjpe_is_zero_for_a_scaled_rotated_copy():
    rng = np.random.default_rng(2)
    gt = rng.normal(size=(3, 17, 3))
    R = Rotation.random(3, random_state=3).as_matrix()
    pred = 0.8 * np.einsum("tij,tnj->tni", R, gt) + 1.0
    m = evaluate_joints(pred, gt)
    assert m["pa_mpjpe"] < 1e-9 and m["mpjpe"] > 0.1


def test_root_aligned_removes_the_pelvis_offset_only():
    rng = np.random.default_rng(3)
    gt = rng.normal(size=(5, 24, 3))
    shifted = gt + rng.normal(size=(5, 1, 3))  # every joint off by one offset per frame: the root error
    np.testing.assert_allclose(root_aligned(shifted, gt), gt, atol=1e-12)
    bent = shifted.copy()
    bent[:, 7] += [0.1, 0.0, 0.0]  # one joint 10 cm off besides: only that remains
    err = joint_errors(root_aligned(bent, gt), gt)
    np.testing.assert_allclose(err[:, 7], 0.1, atol=1e-12)
    assert np.abs(np.delete(err, 7, axis=1)).max() < 1e-12
