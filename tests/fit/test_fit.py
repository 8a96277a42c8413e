"""Refinement on synthetic captures with known ground truth (4 views, 2D from the true keypoints)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.body.priors import load_pose_prior
from mvcap.synth.rigs import ring_rig
from mvcap.eval.metrics import evaluate_joints
from mvcap.errors import MvcapInputError
from mvcap.fit.refine import RefineConfig
from mvcap.fit.stage import SequenceFitSettings, fit_sequence, make_result
from mvcap.synth.bodies import make_capture
from mvcap.synth.keypoints import DetectorNoise
from mvcap.geometry.triangulation import triangulate_sequence


def _fit(model, capture, refine_2d=True):
    rig = ring_rig()
    tri = triangulate_sequence(rig, capture.detections)
    fit = fit_sequence(model, rig, capture.detections, tri, load_pose_prior(), SequenceFitSettings(refine_2d=refine_2d))
    res = make_result(model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z", fit.calibration)
    return res, evaluate_joints(res.joints, capture.joints)


@pytest.mark.slow
def test_noise_free_2d_converges_to_the_truth(body_model):
    cap = make_capture(body_model, ring_rig(), T=16)
    res, m = _fit(body_model, cap)
    assert res.valid.all()
    assert m["mpjpe"] < 0.005 and m["pa_mpjpe"] < 0.005, (m["mpjpe"], m["pa_mpjpe"])
    assert np.nanmedian(res.reproj_error_px) < 1.0


@pytest.mark.slow
def test_realistic_noise_stays_within_targets(body_model):
    cap = make_capture(
        body_model, ring_rig(), T=16, noise=DetectorNoise(px=3.0, miss_rate=0.05, swap_rate=0.01), seed=1
    )
    res, m = _fit(body_model, cap)
    assert m["mpjpe"] < 0.025 and m["pa_mpjpe"] < 0.018, (m["mpjpe"], m["pa_mpjpe"])


def test_frames_without_two_views_are_flagged_not_invented(body_model):
    cap = make_capture(body_model, ring_rig(), T=6, seed=2)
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
    fit = fit_sequence(body_model, rig, dets, tri, load_pose_prior(), SequenceFitSettings(refine_2d=False))
    assert not fit.valid[3] and fit.valid[[0, 1, 2, 4, 5]].all()
    res = make_result(body_model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z")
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


def test_smooth_params_keeps_rotations_valid_and_reports_jitter(body_model):
    from mvcap.fit.filters import smooth_params

    cap = make_capture(body_model, ring_rig(), T=20)
    p = cap.params
    noisy = type(p)(
        p.global_orient + 0.02 * np.random.default_rng(1).normal(size=p.global_orient.shape),
        p.body_pose,
        p.betas,
        p.transl,
    )
    sm = smooth_params(noisy, 30.0, "butterworth")
    assert (
        np.abs(sm.global_orient - p.global_orient)[4:-4].mean()
        < np.abs(noisy.global_orient - p.global_orient)[4:-4].mean()
    )
    diff = np.abs(sm.body_pose - p.body_pose)[4:-4]  # smooth input passes nearly unchanged (edges aside;
    assert diff.mean() < 2e-3 and diff.max() < 0.03  # the knee kink of the gait is rounded off)


def test_acceleration_penalty_is_in_physical_units_at_any_frame_rate():
    """The same motion (x = 2 t², a constant 4 m/s²) costs the same at 25, 60 and 120 fps: (4 m/s²)² = 16."""
    from mvcap.fit.refine import acceleration_penalty

    for fps in (25.0, 60.0, 120.0):
        t = torch.arange(int(fps), dtype=torch.float64) / fps
        pts = torch.zeros(len(t), 1, 3, dtype=torch.float64)
        pts[:, 0, 0] = 2 * t**2
        assert float(acceleration_penalty(pts, fps)) == pytest.approx(16.0, rel=1e-9)


@pytest.mark.parametrize("fps", [25.0, 60.0, 120.0])
def test_one_smoothing_weight_smooths_alike_at_any_frame_rate(body_model, fps):
    """One second of a squat with 3 px noise: the fitted knee keeps the truth's course (no lag, not flattened)
    and the smoothing holds the jitter down, whatever the frame rate (measured: 2.0 / 3.2 / 4.3° knee RMSE,
    jitter 7.0 / 7.3 / 4.8 m/s² at 25 / 60 / 120 fps, against 17 / 99 / 397 m/s² for the raw triangulation)."""
    from mvcap.fit.filters import jitter
    from mvcap.fit.stage import body_joints

    rig = ring_rig()
    cap = make_capture(body_model, rig, T=int(fps), fps=fps, motion="squat", noise=DetectorNoise(px=3.0), seed=4)
    tri = triangulate_sequence(rig, cap.detections)
    fit = fit_sequence(body_model, rig, cap.detections, tri, load_pose_prior(), SequenceFitSettings(fps=fps))
    J = body_joints(body_model, fit.params)

    def knee(joints):
        u, v = joints[:, 1] - joints[:, 4], joints[:, 7] - joints[:, 4]
        return np.degrees(np.arccos((u * v).sum(-1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)))

    err = knee(J) - knee(cap.joints)
    assert np.sqrt(np.mean(err**2)) < 5.0
    assert np.ptp(knee(J)) > 0.95 * np.ptp(knee(cap.joints))  # the deepest flexion is reached: not flattened
    assert jitter(J, fps) < 10.0 < jitter(tri.keypoints3d[..., :3], fps)


def test_the_fit_reads_the_triangulations_left_right_repairs(body_model):
    from mvcap.skeletons import BLAZEPOSE33

    rig = ring_rig()
    cap = make_capture(body_model, rig, T=12, seed=5)
    dets = dict(cap.detections)
    d = dets["cam02"]
    kp = d.keypoints.copy()
    kp[3:9] = kp[3:9][:, BLAZEPOSE33.flip_permutation]  # the detector swapped left and right for 6 frames
    dets["cam02"] = type(d)(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    tri = triangulate_sequence(rig, dets)
    assert tri.swapped[3:9, 1].all()
    fit = fit_sequence(body_model, rig, dets, tri, load_pose_prior())
    assert np.nanmax(fit.reproj_error_px[3:9, 1]) < 3.0  # measured against the repaired labels, and fitted to them


def test_keypoint_calibration_learns_a_detectors_placement_and_stays_off_without_one(body_model, tmp_path):
    """A detector whose hips sit 4 cm higher and 3 cm wider and whose shoulders 3 cm higher than the body
    model's (in the bones' frames): the calibration finds it, and the calibrated keypoints follow that
    detector; on unbiased 2D it is not applied."""
    from mvcap.skeletons import BLAZEPOSE33
    from mvcap.detect.store import Detections
    from mvcap.fit.stage import calibrated_keypoints

    rig = ring_rig()
    cap = make_capture(body_model, rig, T=24, seed=6)
    bias = np.zeros((len(BLAZEPOSE33), 3))
    for side, sx in (("left", 1.0), ("right", -1.0)):
        bias[BLAZEPOSE33.index(f"{side}_hip")] = [0.03 * sx, 0.04, 0.0]
        bias[BLAZEPOSE33.index(f"{side}_shoulder")] = [0.0, 0.03, 0.0]
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=body_model.dtype)  # noqa: E731
    p = cap.params
    with torch.no_grad():
        kp, _, rot = body_model.keypoints_joints_rotations(
            f(p.global_orient), f(p.body_pose), f(np.repeat(p.betas[None], 24, 0)), f(p.transl), BLAZEPOSE33
        )
    fit0 = fit_sequence(body_model, rig, cap.detections, triangulate_sequence(rig, cap.detections), load_pose_prior())
    bones = fit0.calibration.bones
    assert not fit0.calibration.applied  # the body model's own keypoints: nothing to calibrate
    detector = kp.double().numpy() + np.einsum("tkxy,ky->tkx", rot.double().numpy()[:, bones], bias)
    dets = {}
    for cam in rig:
        d = cap.detections[cam.name]
        obs = d.keypoints.copy()
        obs[..., :2] = cam.project(detector)
        dets[cam.name] = Detections(d.camera, obs, d.box, d.present, d.keypoint_set, d.times)
    tri = triangulate_sequence(rig, dets)
    on = fit_sequence(body_model, rig, dets, tri, load_pose_prior())
    off = fit_sequence(
        body_model, rig, dets, tri, load_pose_prior(), SequenceFitSettings(RefineConfig(calibrate_keypoints=False))
    )
    assert on.calibration.applied
    hips = [BLAZEPOSE33.index("left_hip"), BLAZEPOSE33.index("right_hip")]
    strided = SequenceFitSettings(RefineConfig(calibration_trial_frames=12))  # the trial on every 2nd frame
    sub = fit_sequence(body_model, rig, dets, tri, load_pose_prior(), strided)
    assert sub.calibration.applied  # the same decision, and the same calibration once fitted on every frame
    np.testing.assert_allclose(sub.calibration.offsets[hips], on.calibration.offsets[hips], atol=0.003)
    unbiased = fit_sequence(
        body_model, rig, cap.detections, triangulate_sequence(rig, cap.detections), load_pose_prior(), strided
    )
    assert not unbiased.calibration.applied
    assert (
        on.calibration.offsets[hips, 1] > 0.015
    ).all()  # raised, as the detector has them (the prior shrinks it: 0.022 of 0.04)
    err_on = np.linalg.norm(
        calibrated_keypoints(body_model, on.params, BLAZEPOSE33, on.calibration) - detector, axis=-1
    )[:, hips]
    err_off = np.linalg.norm(
        calibrated_keypoints(body_model, off.params, BLAZEPOSE33, off.calibration) - detector, axis=-1
    )[:, hips]
    assert err_on.mean() < 0.01 < err_off.mean()
    res = make_result(body_model, on.params, on.valid, on.reproj_error_px, tri, 30.0, "+z", on.calibration)
    assert list(res.segment_names)[:2] == ["pelvis_width", "thigh"] and res.keypoint_bones[hips[0]] == "left_hip"
    from mvcap.export.smpl_npz import load_smpl_npz, save_smpl_npz

    back = load_smpl_npz(save_smpl_npz(tmp_path / "smpl.npz", res))
    np.testing.assert_array_equal(back.keypoint_offsets, res.keypoint_offsets)
    np.testing.assert_array_equal(back.segment_scales, on.calibration.segment_scales)


def test_a_frame_with_one_hip_hidden_everywhere_is_still_fitted(body_model):
    from mvcap.skeletons import BLAZEPOSE33

    rig = ring_rig()
    cap = make_capture(body_model, rig, T=20, noise=DetectorNoise(px=1.0), seed=7)
    dets = dict(cap.detections)
    ri = BLAZEPOSE33.index("right_hip")
    for n, d in dets.items():
        kp = d.keypoints.copy()
        kp[5:17, ri, 2] = 0.0
        dets[n] = type(d)(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    tri = triangulate_sequence(rig, dets)
    fit = fit_sequence(body_model, rig, dets, tri, load_pose_prior())
    assert fit.valid.all()
    m = evaluate_joints(
        make_result(body_model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z").joints, cap.joints
    )
    assert m["mpjpe"] < 0.03


def test_a_long_sequence_is_fitted_in_windows_as_well_as_at_once(body_model):
    """Windows of 40 frames overlapping by 10 on 100 frames of noisy gait: as accurate as the whole-sequence
    fit, one shape for all, no jump where the windows meet; a sequence of one window is the same fit."""
    from dataclasses import replace

    from mvcap.fit.refine import window_starts
    from mvcap.fit.stage import body_joints

    rig = ring_rig()
    cap = make_capture(body_model, rig, T=100, noise=DetectorNoise(px=2.0), seed=2)
    tri = triangulate_sequence(rig, cap.detections)
    whole = RefineConfig(iterations=15, iterations_3d=10, window_frames=0)
    windowed = replace(whole, window_frames=40, window_overlap=10)
    assert window_starts(100, windowed) == [0, 30, 60]
    runs = {}
    for name, cfg in (("whole", whole), ("windowed", windowed)):
        fit = fit_sequence(body_model, rig, cap.detections, tri, load_pose_prior(), SequenceFitSettings(cfg))
        res = make_result(body_model, fit.params, fit.valid, fit.reproj_error_px, tri, 30.0, "+z", fit.calibration)
        runs[name] = (fit, evaluate_joints(res.joints, cap.joints))
    (fw, mw), (_, ma) = runs["windowed"], runs["whole"]
    assert fw.valid.all() and np.isfinite(fw.reproj_error_px).all()
    assert mw["mpjpe"] < ma["mpjpe"] + 0.003 and mw["pa_mpjpe"] < ma["pa_mpjpe"] + 0.003, (mw, ma)
    joints = body_joints(body_model, fw.params)
    acc = (
        np.linalg.norm(joints[2:] - 2 * joints[1:-1] + joints[:-2], axis=-1).max(-1) * 30.0**2
    )  # (T-2,) m/s², worst joint
    seams = [s - 1 for s in (30, 40, 60, 70)]  # where a window's blend starts or ends
    assert acc[seams].max() < 2.0 * np.percentile(acc, 95), (acc[seams], np.percentile(acc, 95))
    # no longer than one window: exactly the whole-sequence fit
    short = make_capture(body_model, rig, T=12, noise=DetectorNoise(px=2.0), seed=3)
    tri = triangulate_sequence(rig, short.detections)
    a = fit_sequence(
        body_model,
        rig,
        short.detections,
        tri,
        load_pose_prior(),
        SequenceFitSettings(replace(whole, window_frames=12, window_overlap=3)),
    )
    b = fit_sequence(body_model, rig, short.detections, tri, load_pose_prior(), SequenceFitSettings(whole))
    assert np.array_equal(a.params.poses, b.params.poses) and np.array_equal(
        a.reproj_error_px, b.reproj_error_px, equal_nan=True
    )


def test_the_calibration_trial_fits_evenly_strided_frames():
    from mvcap.fit.refine import trial_frames

    assert trial_frames(24, RefineConfig(calibration_trial_frames=8)).tolist() == list(range(0, 24, 3))
    assert trial_frames(100, RefineConfig(calibration_trial_frames=30)).tolist() == list(range(0, 100, 4))
    assert len(trial_frames(20, RefineConfig(calibration_trial_frames=30))) == 20  # fewer frames: all of them
    assert len(trial_frames(300, RefineConfig(calibration_trial_frames=0))) == 300  # 0: every frame
    with pytest.raises(MvcapInputError, match="calibration_trial_frames"):
        RefineConfig(calibration_trial_frames=-1)
