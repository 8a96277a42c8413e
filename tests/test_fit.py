"""Refinement on synthetic captures with known ground truth (4 views, 2D from the true keypoints)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.body import BodyModel, load_body_model
from mvcap.body.priors import load_pose_prior
from mvcap.detect.synthetic import ring_rig
from mvcap.eval.metrics import evaluate_joints
from mvcap.fit.stage import fit_sequence, make_result
from mvcap.fit.synthetic import make_capture
from mvcap.geometry.triangulation import triangulate_sequence


@pytest.fixture(scope="module")
def model():
    return BodyModel(load_body_model())


def _fit(model, capture, refine_2d=True):
    rig = ring_rig()
    tri = triangulate_sequence(rig, capture.detections)
    fit = fit_sequence(model, rig, capture.detections, tri, load_pose_prior(), refine_2d=refine_2d)
    res = make_result(model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z", fit.calibration)
    return res, evaluate_joints(res.joints, capture.joints)


@pytest.mark.slow
def test_noise_free_2d_converges_to_the_truth(model):
    cap = make_capture(model, ring_rig(), T=16)
    res, m = _fit(model, cap)
    assert res.valid.all()
    assert m["mpjpe"] < 0.005 and m["pa_mpjpe"] < 0.005, (m["mpjpe"], m["pa_mpjpe"])
    assert np.nanmedian(res.reproj_error_px) < 1.0


@pytest.mark.slow
def test_realistic_noise_stays_within_targets(model):
    cap = make_capture(model, ring_rig(), T=16, noise_px=3.0, miss_rate=0.05, swap_rate=0.01, seed=1)
    res, m = _fit(model, cap)
    assert m["mpjpe"] < 0.025 and m["pa_mpjpe"] < 0.018, (m["mpjpe"], m["pa_mpjpe"])


def test_frames_without_two_views_are_flagged_not_invented(model):
    cap = make_capture(model, ring_rig(), T=6, seed=2)
    dets = dict(cap.detections)
    names = list(dets)
    for n in names[1:]:  # frame 3 seen by one view only
        d = dets[n]
        kp = d.keypoints.copy()
        kp[3, :, 2] = 0
        present = d.present.copy()
        present[3] = False
        dets[n] = type(d)(d.camera, kp, d.box, present, d.keypoint_set, d.times)
    rig = ring_rig()
    tri = triangulate_sequence(rig, dets)
    fit = fit_sequence(model, rig, dets, tri, load_pose_prior(), refine_2d=False)
    assert not fit.valid[3] and fit.valid[[0, 1, 2, 4, 5]].all()
    res = make_result(model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z")
    assert np.isnan(res.joints[3]).all() and np.isnan(res.reproj_error_px[3]).all()


def test_geman_mcclure_is_bounded_and_quadratic_near_zero():
    from mvcap.fit.refine import geman_mcclure

    sq = torch.tensor([0.0, 1e-4, 1e6])
    out = geman_mcclure(sq, 10.0)
    assert out[0] == 0 and out[1] == pytest.approx(1e-4, rel=1e-3) and out[2] < 100.0


def test_filters_reduce_jitter_and_keep_gaps():
    from mvcap.fit.filters import butterworth, jitter, one_euro

    rng = np.random.default_rng(0)
    t = np.arange(120) / 30.0
    clean = np.stack([np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 0.3 * t), t], -1)[:, None, :]  # (T, 1, 3)
    noisy = clean + rng.normal(0, 0.005, clean.shape)
    noisy[50:53] = np.nan
    for f, max_error in ((butterworth, 0.004), (one_euro, 0.1)):  # One-Euro is causal: it lags on the 1 m/s ramp
        out = f(noisy, 30.0)
        assert np.isnan(out[50:53]).all() and np.isfinite(out[:50]).all()
        assert jitter(out, 30.0) < 0.5 * jitter(noisy, 30.0)
        assert np.nanmean(np.abs(out - clean)[5:45]) < max_error


def test_smooth_params_keeps_rotations_valid_and_reports_jitter(model):
    from mvcap.fit.filters import smooth_params

    cap = make_capture(model, ring_rig(), T=20)
    p = cap.params
    noisy = type(p)(p.global_orient + 0.02 * np.random.default_rng(1).normal(size=p.global_orient.shape), p.body_pose, p.betas, p.transl)
    sm = smooth_params(noisy, 30.0, "butterworth")
    assert np.abs(sm.global_orient - p.global_orient)[4:-4].mean() < np.abs(noisy.global_orient - p.global_orient)[4:-4].mean()
    diff = np.abs(sm.body_pose - p.body_pose)[4:-4]  # smooth input passes nearly unchanged (edges aside;
    assert diff.mean() < 2e-3 and diff.max() < 0.03  # the knee kink of the gait is rounded off)
