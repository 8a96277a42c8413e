"""The estimator's estimate as a per-frame anchor of the fit (mvcap.fit.anchor)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mvcap.fit.anchor import (
    AnchorEvidence,
    anchor_weights,
    informative_keypoints,
    joint_evidence,
    keypoint_evidence,
    provided_keypoints,
)
from mvcap.skeletons import SMPL24, SMPL24_PARENTS


def test_informative_keypoints_are_those_below_the_joint():
    # keypoints riding on the left knee (4), left ankle (7) and left foot (10)
    bones = np.array([4, 7, 10, 0, 12])
    info = informative_keypoints(bones)
    assert set(info[SMPL24.index("left_hip")]) == {0, 1}  # child knee, grandchild ankle
    assert set(info[SMPL24.index("left_knee")]) == {1, 2}
    assert len(info[SMPL24.index("right_knee")]) == 0


def test_weights_follow_the_evidence_and_the_confidence():
    T, bones = 3, np.array([4, 7, 5, 8])  # left knee, left ankle, right knee, right ankle keypoints
    kp = np.ones((T, 2, 4, 3))
    kp[:, :, 0:2, 2] = 0.0  # the left leg unseen in both views
    kp[1, 1, 2:, 2] = 0.0  # frame 1: the right leg seen by one view only
    ev = keypoint_evidence(kp, 0.2)
    np.testing.assert_allclose(ev[0], [0, 0, 1, 1])
    np.testing.assert_allclose(ev[1], [0, 0, 0.5, 0.5])
    sigma = np.full((T, 24), 0.05)
    sigma[2] = 0.1  # frame 2: the estimator is twice as unsure
    w = anchor_weights(AnchorEvidence(ev, bones, np.ones(4, bool)), sigma, weight=10.0, floor=0.0)
    lh, rh = SMPL24.index("left_hip"), SMPL24.index("right_hip")
    assert w[0, lh] == pytest.approx(10.0) and w[0, rh] == pytest.approx(0.0)
    assert w[1, rh] == pytest.approx(5.0)
    assert w[2, lh] == pytest.approx(2.5)  # (0.05 / 0.1)² of the full weight
    assert (w >= 0).all() and w.shape == (T, len(SMPL24_PARENTS))


def test_keypoints_the_capture_never_gives_are_no_evidence():
    """A keypoint the capture never gives (Panoptic's feet in BODY_25B files) does not make the joints above it
    look unseen; a limb of which the capture gives nothing has no evidence; the spine takes the frame's mean."""
    T = 20
    bones = np.array([4, 7, 10, 5, 8])  # left knee, left ankle, left foot (toe), right knee, right ankle keypoints
    kp = np.ones((T, 2, 5, 3))
    kp[:, :, 2, 2] = 0.0  # the toe: never given
    kp[1:, :, 3:, 2] = 0.0  # the right leg: given in frame 0 only (5 % of the frames)
    ev = keypoint_evidence(kp, 0.3)
    provided = provided_keypoints(ev)
    np.testing.assert_array_equal(provided, [True, True, False, False, False])
    e = joint_evidence(ev, bones, np.ones(5, bool), provided=provided)
    assert (e[:, SMPL24.index("left_knee")] == 1.0).all()  # the ankle alone: the toe does not count against it
    assert (e[:, SMPL24.index("right_hip")] == 0.0).all()  # nothing of the right leg given: unseen
    assert (e[:, SMPL24.index("spine1")] == 1.0).all()  # no keypoint of its own: the frame's mean of the given ones
    every = joint_evidence(ev, bones, np.ones(5, bool))  # without `provided`: the toe's zeros count
    assert (every[:, SMPL24.index("left_knee")] == 0.5).all()


def test_the_anchor_holds_a_limb_no_camera_sees():
    """The left leg unseen by every camera: without the anchor the fit leaves it where its priors put it;
    anchored to the true pose (a perfect estimator), it lands on the truth."""
    from mvcap.body import BodyModel
    from mvcap.body.priors import JointLimitPrior
    from mvcap.synth.keypoints import hide_keypoints
    from mvcap.synth.rigs import ring_rig
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import SequenceFitSettings, FitStart, body_joints, fit_sequence
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.geometry.triangulation import triangulate_sequence
    from mvcap.skeletons import get_keypoint_set

    body = BodyModel.load()
    rig = ring_rig(4)
    cap = make_capture(body, rig, T=8, motion="gait", noise=DetectorNoise(px=1.0), seed=1)
    kset = get_keypoint_set("blazepose33")
    hidden = [kset.index(n) for n in ("left_knee", "left_ankle", "left_heel", "left_foot_index")]
    dets = hide_keypoints(cap.detections, slice(None), hidden)
    tri = triangulate_sequence(rig, dets)
    cfg = RefineConfig(iterations_3d=15, iterations=20)
    leg = [SMPL24.index("left_knee"), SMPL24.index("left_ankle"), SMPL24.index("left_foot")]

    def leg_error(fit) -> float:
        return float(np.linalg.norm(body_joints(body, fit.params)[:, leg] - cap.joints[:, leg], axis=-1).mean())

    free = fit_sequence(body, rig, dets, tri, JointLimitPrior(), SequenceFitSettings(cfg))
    sigma = np.full((8, 24), 0.02)
    anchored = fit_sequence(
        body, rig, dets, tri, JointLimitPrior(), SequenceFitSettings(cfg), FitStart(cap.params, sigma)
    )
    off = fit_sequence(
        body,
        rig,
        dets,
        tri,
        JointLimitPrior(),
        SequenceFitSettings(replace(cfg, w_anchor=0.0)),
        FitStart(cap.params, sigma),
    )
    # measured: 133 mm free, 34 mm anchored (the rest is the fitted shape's leg length), 42 mm without the anchor
    assert leg_error(anchored) < 0.045  # metres
    assert leg_error(anchored) < 0.4 * leg_error(free)
    assert leg_error(anchored) < leg_error(off)  # the same start without the anchor drifts away


def _walking_leg_hidden(T: int = 30, span=slice(10, 20)):
    """A walking body's true BODY_25B keypoints as the triangulation, the left leg unseen by two views in ``span``."""
    from mvcap.body import BodyModel
    from mvcap.fit.keypoint_calibration import model_keypoint_bones
    from mvcap.skeletons import get_keypoint_set
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.rigs import ring_rig

    body = BodyModel.load()
    kset = get_keypoint_set("body25b")
    cap = make_capture(body, ring_rig(4), T=T, fps=30.0, motion="gait", keypoint_set="body25b", seed=2)
    k3 = np.concatenate([cap.keypoints, np.ones((T, len(kset.names), 1))], -1)
    evidence = np.ones((T, len(kset.names)))
    left = [kset.index(n) for n in ("left_knee", "left_ankle", "left_big_toe", "left_small_toe", "left_heel")]
    evidence[span, left] = 0.0
    tri = k3.copy()
    tri[span, left] = np.nan
    bones = model_keypoint_bones(body, kset)
    available = np.asarray(body.regressor(kset).available, bool)
    return cap, kset, tri, evidence, bones, available, left


def test_gate_rejects_a_hidden_leg_placed_on_the_other_leg_and_keeps_an_agreeing_one():
    """Issue 32: the estimator's hidden left leg lying on the seen right leg is refused (no start, no anchor for
    the left hip, knee and ankle in those frames); the same estimate with the leg where it is is kept."""
    from mvcap.fit.anchor import gate_estimate

    span = slice(10, 20)
    cap, kset, tri, evidence, bones, available, left = _walking_leg_hidden(span=span)
    provided = np.ones(len(kset.names), bool)
    seen = AnchorEvidence(evidence, bones, available, provided)
    rng = np.random.default_rng(0)
    rotate = np.array(
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    )  # the estimate in another heading: aligned first
    agreeing = (cap.keypoints + rng.normal(0, 0.01, cap.keypoints.shape)) @ rotate.T + [0.3, -0.2, 0.0]
    gate = gate_estimate(agreeing, tri, seen, kset.flip_permutation, 30.0)
    assert gate.keep.all(), gate.record()
    assert np.nanmax(gate.visible_rms_m) < 0.03
    np.testing.assert_allclose(gate.align[0], rotate.T, atol=0.02)

    on_other = cap.keypoints.copy()
    on_other[span, left] = cap.keypoints[span][
        :, kset.flip_permutation[left]
    ]  # the hidden left leg drawn on the right one
    gate = gate_estimate(on_other @ rotate.T, tri, seen, kset.flip_permutation, 30.0)
    leg = [SMPL24.index(n) for n in ("left_hip", "left_knee", "left_ankle", "left_foot")]
    assert not gate.keep[span][:, leg].any(), gate.record()
    assert gate.mirrored[span][:, left[:2]].all()  # the knee and the ankle lie on the seen right ones
    assert gate.keep[:, [SMPL24.index("right_hip"), SMPL24.index("right_knee"), SMPL24.index("left_shoulder")]].all()
    assert not gate.keep[
        span, SMPL24.index("pelvis")
    ].any()  # weak only by the refused knee: no anchor of the root there
    assert not gate.keep[span, SMPL24.index("spine1")].any() and gate.keep[: span.start, SMPL24.index("spine1")].all()
    assert gate.keep[: span.start].all() and gate.keep[span.stop :].all()  # where the leg is seen nothing is refused
    record = gate.record(np.ones_like(gate.keep))
    assert record["keypoint_frames_on_other_side"] >= 20 and record["frames_gated"] == span.stop - span.start


def test_gate_rejects_an_estimate_off_the_seen_track_or_off_the_visible_body():
    from mvcap.fit.anchor import gate_estimate

    span = slice(10, 20)
    cap, kset, tri, evidence, bones, available, left = _walking_leg_hidden(span=span)
    provided = np.ones(len(kset.names), bool)
    seen = AnchorEvidence(evidence, bones, available, provided)
    jumped = cap.keypoints.copy()
    inside = span.start + 4
    jumped[inside, left] += [0.0, 0.0, 0.7]  # 70 cm from where the leg was seen 5 frames before: that frame is refused
    gate = gate_estimate(jumped, tri, seen, kset.flip_permutation, 30.0)
    assert gate.jumped[inside, left].all() and not gate.keep[inside, SMPL24.index("left_hip")]
    assert gate.keep[:inside].all() and gate.keep[inside + 1 :].all()
    jumped[span.start, left] += [
        0.0,
        0.0,
        0.5,
    ]  # at the run's first frame: the estimate lost the leg, the whole run is refused
    gate = gate_estimate(jumped, tri, seen, kset.flip_permutation, 30.0)
    assert gate.jumped[span][:, left].all() and not gate.keep[span, SMPL24.index("left_hip")].any()
    sigma = np.full((len(evidence), 24), 0.05)
    sigma[span, SMPL24.index("left_ankle")] = 0.08  # the network itself unsure of the hidden ankle (x1.6)
    gate = gate_estimate(cap.keypoints, tri, seen, kset.flip_permutation, 30.0, joint_sigma=sigma)
    assert gate.jumped[span, kset.index("left_ankle")].all() and not gate.jumped[span, kset.index("left_knee")].any()
    assert not gate.keep[span, SMPL24.index("left_knee")].any()  # the shank: neither start nor anchor from the estimate
    assert not gate.keep[span, SMPL24.index("left_hip")].any()  # weak also by the refused ankle: no anchor
    assert gate.keep[span, SMPL24.index("right_hip")].all()
    wrong = cap.keypoints.copy()
    wrong[span, kset.index("left_wrist")] += [0.0, 0.0, 0.5]  # a seen arm 50 cm off: the frame's estimate is refused
    gate = gate_estimate(wrong, tri, seen, kset.flip_permutation, 30.0)
    assert gate.disagree[span].all() and not gate.disagree[: span.start].any()
    assert not gate.keep[span].any()


def test_reparented_start_points_the_hidden_bone_where_the_estimate_does():
    """A weak joint under a strong parent whose orientation differs from the estimate's: its world rotation is the
    (aligned) estimate's, not the estimate's relative rotation composed with the other parent (issue 32)."""
    from mvcap.fit.anchor import chain_rotations, reparented
    from mvcap.rotations import axis_angle_to_matrix_np

    rng = np.random.default_rng(3)
    T = 4
    est = axis_angle_to_matrix_np(rng.normal(0, 0.4, (T * 24, 3))).reshape(T, 24, 3, 3)
    start = axis_angle_to_matrix_np(rng.normal(0, 0.4, (T * 24, 3))).reshape(T, 24, 3, 3)
    take = np.zeros((T, 24), bool)
    leg = [SMPL24.index(n) for n in ("left_hip", "left_knee", "left_ankle", "left_foot")]
    take[:, leg] = True
    align = axis_angle_to_matrix_np(rng.normal(0, 0.3, (T, 3)))
    out = reparented(start, est, take, align)
    G, G_est = chain_rotations(out), align[:, None] @ chain_rotations(est)
    np.testing.assert_allclose(G[:, leg], G_est[:, leg], atol=1e-9)
    others = [j for j in range(24) if j not in leg]
    np.testing.assert_allclose(out[:, others], start[:, others])


def test_a_leg_hidden_for_a_second_is_no_worse_with_the_shipped_estimator_than_without():
    """Issue 32 end to end (the fit stage as `mvcap run` runs it, the shipped estimator): a walking body's left leg
    unseen by every camera for a second. The estimator's hidden leg is a guess (its error there is 30-40 cm); the
    gate refuses it, so the default's hidden joints are no worse than `--estimator none`'s, and the fit says so."""
    from mvcap.body import BodyModel
    from mvcap.body.priors import JointLimitPrior
    from mvcap.estimator.inference import InferenceSettings, estimate_sequence, load_estimator
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import SequenceFitSettings, FitStart, body_joints, fit_sequence
    from mvcap.geometry.triangulation import triangulate_sequence
    from mvcap.skeletons import get_keypoint_set
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.synth.keypoints import hide_keypoints
    from mvcap.synth.rigs import ring_rig

    body = BodyModel.load()
    rig = ring_rig(4, size=(1920, 1080), f=1400.0)
    T, span = 40, slice(10, 30)
    cap = make_capture(
        body, rig, T=T, fps=20.0, motion="gait", keypoint_set="body25b", noise=DetectorNoise(px=3.0), seed=0
    )
    kset = get_keypoint_set("body25b")
    hidden = [kset.index(n) for n in ("left_knee", "left_ankle", "left_big_toe", "left_small_toe", "left_heel")]
    dets = hide_keypoints(cap.detections, span, hidden)
    tri = triangulate_sequence(rig, dets)
    cfg = RefineConfig(iterations_3d=15, iterations=30)
    net, est_cfg = load_estimator("default")
    estimate = estimate_sequence(net, est_cfg, rig, dets, tri, InferenceSettings(batch_size=40))
    leg = [SMPL24.index(n) for n in ("left_knee", "left_ankle", "left_foot")]

    def leg_error(params) -> float:
        return float(np.linalg.norm(body_joints(body, params)[span][:, leg] - cap.joints[span][:, leg], axis=-1).mean())

    none = fit_sequence(body, rig, dets, tri, JointLimitPrior(), SequenceFitSettings(cfg, fps=20.0))
    default = fit_sequence(
        body,
        rig,
        dets,
        tri,
        JointLimitPrior(),
        SequenceFitSettings(cfg, fps=20.0),
        FitStart(estimate.params, estimate.joint_sigma),
    )
    assert none.estimator_gate is None
    assert leg_error(default.params) <= leg_error(none.params) + 0.002, (
        leg_error(default.params),
        leg_error(none.params),
    )
    gate = default.estimator_gate
    assert gate["frames_gated"] >= 15 and gate["joint_frames_gated"] >= 4 * 15, gate
