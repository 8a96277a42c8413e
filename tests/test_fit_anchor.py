"""The estimator's estimate as a per-frame anchor of the fit (mvcap.fit.anchor)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mvcap.fit.anchor import anchor_weights, informative_keypoints, joint_evidence, keypoint_evidence, provided_keypoints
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
    w = anchor_weights(ev, sigma, bones, np.ones(4, bool), weight=10.0, floor=0.0)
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
    from mvcap.body import BodyModel, load_body_model
    from mvcap.body.priors import JointLimitPrior
    from mvcap.synth.rigs import ring_rig
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import body_joints, fit_sequence
    from mvcap.synth.bodies import make_capture
    from mvcap.geometry.triangulation import triangulate_sequence
    from mvcap.skeletons import get_keypoint_set

    body = BodyModel(load_body_model())
    rig = ring_rig(4)
    cap = make_capture(body, rig, T=8, motion="gait", noise_px=1.0, seed=1)
    kset = get_keypoint_set("blazepose33")
    hidden = [kset.index(n) for n in ("left_knee", "left_ankle", "left_heel", "left_foot_index")]
    dets = {}
    for n, d in cap.detections.items():
        kp = d.keypoints.copy()
        kp[:, hidden, 2] = 0.0
        dets[n] = replace(d, keypoints=kp)
    tri = triangulate_sequence(rig, dets)
    cfg = RefineConfig(iterations_3d=15, iterations=20)
    leg = [SMPL24.index("left_knee"), SMPL24.index("left_ankle"), SMPL24.index("left_foot")]

    def leg_error(fit) -> float:
        return float(np.linalg.norm(body_joints(body, fit.params)[:, leg] - cap.joints[:, leg], axis=-1).mean())

    free = fit_sequence(body, rig, dets, tri, JointLimitPrior(), cfg, fps=30.0)
    sigma = np.full((8, 24), 0.02)
    anchored = fit_sequence(body, rig, dets, tri, JointLimitPrior(), cfg, fps=30.0, init=cap.params, init_sigma=sigma)
    off = fit_sequence(body, rig, dets, tri, JointLimitPrior(), replace(cfg, w_anchor=0.0), fps=30.0, init=cap.params, init_sigma=sigma)
    # measured: 133 mm free, 34 mm anchored (the rest is the fitted shape's leg length), 42 mm without the anchor
    assert leg_error(anchored) < 0.045  # metres
    assert leg_error(anchored) < 0.4 * leg_error(free)
    assert leg_error(anchored) < leg_error(off)  # the same start without the anchor drifts away
