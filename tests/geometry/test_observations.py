"""One Observations type: stacked once, one missing-value rule, one accessor per consumer."""

from __future__ import annotations

import numpy as np
import pytest

from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.geometry.observations import Observations


def _dets(name, T=4, K=17, seen=(True, False, True, True), seed=0):
    rng = np.random.default_rng(seed)
    kp = rng.uniform(0, 100, (T, K, 3)).astype(np.float32)
    present = np.array(seen)
    kp[~present] = 0.0  # the detector writes zeros where it found nobody
    return Detections(name, kp, np.zeros((T, 4), np.float32), present, "coco17", np.arange(T) / 25.0)


def test_stacks_in_the_order_given_with_nan_where_a_view_saw_nobody():
    dets = {"b": _dets("b", seed=1), "a": _dets("a", seen=(True, True, False, True))}
    obs = Observations.from_detections(dets, ["a", "b"])
    assert obs.keypoints.shape == (4, 2, 17, 3) and obs.camera_names == ("a", "b") and obs.keypoint_set == "coco17"
    np.testing.assert_array_equal(obs.present, [[True, True], [True, False], [False, True], [True, True]])
    assert np.isnan(obs.keypoints[2, 0]).all() and np.isnan(obs.keypoints[1, 1]).all()
    np.testing.assert_array_equal(obs.keypoints[0, 1], dets["b"].keypoints[0].astype(np.float64))
    assert not obs.keypoints.flags.writeable
    z = obs.zero_filled()
    assert np.all(z[2, 0] == 0) and np.all(z[1, 1] == 0) and np.isfinite(z).all()
    np.testing.assert_array_equal(z[0, 0], obs.keypoints[0, 0])


def test_refuses_views_that_do_not_share_frames():
    with pytest.raises(MvcapInputError, match="frame count or keypoint set"):
        Observations.from_detections({"a": _dets("a"), "b": _dets("b", T=3, seen=(True,) * 3)}, ["a", "b"])


def _old_selfcal_stack(detections, names):
    """mvcap.selfcal.common.stack_keypoints before issue 27 (the reference the accessor must still equal)."""
    dets = [detections[n] for n in names]
    kp = np.stack([np.asarray(d.keypoints, np.float64) for d in dets])
    present = np.stack([d.present for d in dets])
    kp[..., 2] = np.where(present[..., None] & np.isfinite(kp[..., :2]).all(-1), np.nan_to_num(kp[..., 2]), 0.0)
    return kp


def test_the_bundle_form_equals_the_self_calibrations_old_stack():
    """The self-calibration reads its (T, V, K, 3) weights from the one Observations (its own stack is gone):
    equal to the old one, also where a seen keypoint has NaN pixels or a NaN confidence."""
    dets = {"a": _dets("a", seed=2), "b": _dets("b", seen=(True, True, False, True), seed=3)}
    dets["a"].keypoints[0, 3, :2] = np.nan  # a seen frame with a keypoint not placed
    dets["b"].keypoints[1, 5, 2] = np.nan  # and one with a NaN confidence
    kp = Observations.from_detections(dets, ["b", "a"]).weighted()
    old = _old_selfcal_stack(dets, ["b", "a"])  # (V, T, K, 3)
    assert kp.shape == (4, 2, 17, 3) and kp.dtype == np.float64
    np.testing.assert_array_equal(kp, old.transpose(1, 0, 2, 3))  # NaN where both have NaN pixels
    assert kp[0, 1, 3, 2] == 0 and kp[1, 0, 5, 2] == 0
