"""Automatic time sync on synthetic keypoint tracks with known offsets."""

from __future__ import annotations

import numpy as np
import pytest

from mvcap.sync.autosync import _shift_tracks, estimate_offsets
from mvcap.synth.keypoints import DetectorNoise, project_detections, walking_body
from mvcap.synth.rigs import ring_rig
from mvcap.errors import MvcapInputError

FPS = 30.0


def _capture(offsets, T=240, noise=0.5):
    """Each camera's frame t shows the body at time t / fps + offset (so the offset to add is `offset`)."""
    rig = ring_rig(len(offsets))
    dets = {}
    for cam, o in zip(rig, offsets):
        P = walking_body(T, times=np.arange(T) / FPS + o, seed=7)
        dets[cam.name] = project_detections(
            rig.subset([cam.name]), P, noise=DetectorNoise(px=noise), fps=FPS, seed=hash(cam.name) % 100
        )[cam.name]
    return rig, dets


def test_recovers_half_second_offsets_to_a_quarter_frame(tmp_path):
    true = np.array([0.0, 0.5, -0.5, 0.2137])
    rig, dets = _capture(true)
    est = estimate_offsets(dets, rig, FPS, max_offset_s=1.0, plot_path=tmp_path / "sync.png")
    assert np.abs(est.coarse - true).max() < 1.5 / FPS  # cross-correlation alone: about a frame
    assert np.abs(est.offsets - true).max() < 0.25 / FPS
    assert est.confidence[0] == 1 and (est.confidence[1:] > 0.1).all()
    assert est.method[1] == "xcorr+reprojection" and est.reference == "cam01"
    png = (tmp_path / "sync.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_xcorr_only_without_calibration():
    true = np.array([0.0, 0.5, -0.5, 0.2137])
    _, dets = _capture(true)
    est = estimate_offsets(dets, None, FPS, max_offset_s=1.0)
    assert np.abs(est.offsets - true).max() < 1.5 / FPS
    assert est.method == ("reference", "xcorr", "xcorr", "xcorr")


def test_shift_tracks_interpolates():
    kp = np.zeros((5, 1, 3))
    kp[:, 0, 0] = np.arange(5) * 10.0
    kp[:, 0, 2] = 1.0
    out = _shift_tracks(kp, np.ones(5, bool), 0.25)
    np.testing.assert_allclose(out[:4, 0, 0], [2.5, 12.5, 22.5, 32.5])
    assert out[4, 0, 2] == 0  # beyond the end: unseen


def test_needs_two_cameras():
    _, dets = _capture([0.0, 0.1], T=60)
    with pytest.raises(MvcapInputError, match="at least 2"):
        estimate_offsets({"cam01": dets["cam01"]}, fps=FPS)
