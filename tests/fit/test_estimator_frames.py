"""Issue 29: the estimator runs only on the frames where its output has weight (:func:`estimator_frames`), and a
fit from an estimate of some frames leaves the others as a fit without it would."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mvcap.skeletons import get_keypoint_set


@pytest.fixture(scope="module")
def walk():
    """Two seconds of a walking body at 30 frames/s in a 4-camera ring, 1 px detector noise."""
    from mvcap.body import BodyModel
    from mvcap.geometry.triangulation import triangulate_sequence
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.synth.rigs import ring_rig

    body = BodyModel.load()
    rig = ring_rig(4)
    cap = make_capture(body, rig, T=60, fps=30.0, motion="gait", noise=DetectorNoise(px=1.0), seed=3)
    return body, rig, cap, triangulate_sequence(rig, cap.detections)


def _wrist_hidden(cap, frames: slice):
    from mvcap.synth.keypoints import hide_keypoints

    return hide_keypoints(cap.detections, frames, [get_keypoint_set("blazepose33").index("left_wrist")])


def test_the_frames_where_the_estimate_has_weight(walk):
    from mvcap.fit.anchor import GateSettings
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import estimator_frames
    from mvcap.geometry.triangulation import triangulate_sequence

    body, rig, cap, tri = walk
    config = RefineConfig()
    assert not estimator_frames(body, rig, cap.detections, tri, config, 30.0).any()  # every keypoint seen: none
    dets = _wrist_hidden(cap, slice(30, 32))
    frames = estimator_frames(body, rig, dets, triangulate_sequence(rig, dets), config, 30.0)
    reach = int(np.ceil(GateSettings().neighbours_s * 30.0)) + 1  # the gate's seen neighbours of a hidden run
    np.testing.assert_array_equal(np.flatnonzero(frames), np.arange(30 - reach, 32 + reach))
    # with a floor, the anchor has weight where everything is seen: every frame
    assert estimator_frames(body, rig, cap.detections, tri, replace(config, anchor_floor=0.1), 30.0).all()
    # a missing pelvis: the estimate places the body there
    lost = replace(tri, pelvis_valid=np.where(np.arange(60) == 5, False, tri.pelvis_valid))
    assert np.flatnonzero(estimator_frames(body, rig, cap.detections, lost, config, 30.0)).tolist() == list(
        range(0, 5 + reach + 1)
    )


def test_a_fit_from_an_estimate_of_some_frames(walk):
    """A perfect estimate (the true pose) given on the frames :func:`estimator_frames` picks: the gate checks only
    those, and the fit equals the one from the same estimate given on every frame to within a millimetre (the frames
    outside have full evidence, where the estimate has no weight)."""
    from mvcap.body.priors import JointLimitPrior
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import FitStart, SequenceFitSettings, body_joints, estimator_frames, fit_sequence
    from mvcap.geometry.triangulation import triangulate_sequence

    body, rig, cap, _ = walk
    dets = _wrist_hidden(cap, slice(30, 32))
    tri = triangulate_sequence(rig, dets)
    cfg = RefineConfig(iterations_3d=10, iterations=15)
    frames = estimator_frames(body, rig, dets, tri, cfg, 30.0)
    nan = lambda a: np.where(frames.reshape((-1,) + (1,) * (a.ndim - 1)), a, np.nan)  # noqa: E731
    p = cap.params
    part = replace(p, global_orient=nan(p.global_orient), body_pose=nan(p.body_pose), transl=nan(p.transl))
    sigma = np.full((60, 24), 0.02)
    settings = SequenceFitSettings(cfg, fps=30.0)
    full = fit_sequence(body, rig, dets, tri, JointLimitPrior(), settings, FitStart(p, sigma))
    some = fit_sequence(body, rig, dets, tri, JointLimitPrior(), settings, FitStart(part, nan(sigma), frames))
    assert some.estimator_gate["frames_checked"] == frames.sum() < full.estimator_gate["frames_checked"] == 60
    assert np.isfinite(some.params.body_pose).all()
    gap = np.linalg.norm(body_joints(body, some.params) - body_joints(body, full.params), axis=-1)
    assert gap.max() < 0.001, gap.max()
