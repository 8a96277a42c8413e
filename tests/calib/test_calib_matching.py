"""Videos <-> calibration cameras, and the image-size check."""

from __future__ import annotations

from pathlib import Path

import pytest

from calib_fixtures import example_rig
from mvcap.calib.camera import Rig
from mvcap.calib.matching import check_image_size, match_videos, normalise_name
from mvcap.errors import MvcapInputError


def _rig(*names: str, videos=None) -> Rig:
    base = example_rig(time_offsets=False)
    cams = [base[i % 4].with_(name=n, video=(videos or {}).get(n)) for i, n in enumerate(names)]
    return Rig(tuple(cams))


def test_normalised_names():
    assert normalise_name("cam_01") == normalise_name("CAM01") == normalise_name("Cam-1") == "cam1"
    assert normalise_name("007") == "7" and normalise_name("0") == "0" and normalise_name("cam10") == "cam10"


def test_match_by_stem_in_rig_order():
    rig = _rig("cam01", "cam02", "cam03")
    got = match_videos(rig, ["v/cam03.mp4", "v/cam01.mp4", "v/cam02.mov"])
    assert got == [("cam01", Path("v/cam01.mp4")), ("cam02", Path("v/cam02.mov")), ("cam03", Path("v/cam03.mp4"))]


def test_match_by_normalised_name_and_by_number():
    rig = _rig("cam01", "cam02", "cam03")
    got = dict(match_videos(rig, ["CAM_01.mp4", "2.mp4", "Cam-3.MP4"]))
    assert got == {"cam01": Path("CAM_01.mp4"), "cam02": Path("2.mp4"), "cam03": Path("Cam-3.MP4")}
    shelf = _rig("0", "1", "2")
    assert dict(match_videos(shelf, ["Camera1.avi", "Camera0.avi", "Camera2.avi"]))["0"] == Path("Camera0.avi")


def test_stem_beats_normalised_name():
    rig = _rig("cam1", "cam01")
    got = dict(match_videos(rig, ["cam01.mp4", "cam1.mp4"]))
    assert got == {"cam1": Path("cam1.mp4"), "cam01": Path("cam01.mp4")}


def test_recorded_video_name_and_explicit_mapping():
    rig = _rig("left", "right", videos={"left": "take3_a.mp4"})
    got = dict(match_videos(rig, ["x/take3_a.mp4", "x/take3_b.mp4"], mapping={"right": "take3_b.mp4"}))
    assert got == {"left": Path("x/take3_a.mp4"), "right": Path("x/take3_b.mp4")}
    # the mapping overrides the automatic rules
    rig2 = _rig("cam01", "cam02")
    got = dict(match_videos(rig2, ["cam01.mp4", "cam02.mp4"], mapping={"cam01": "cam02.mp4", "cam02": "cam01"}))
    assert got == {"cam01": Path("cam02.mp4"), "cam02": Path("cam01.mp4")}


def test_unmatched_lists_both_sides():
    rig = _rig("cam01", "cam02", "cam03")
    with pytest.raises(MvcapInputError) as e:
        match_videos(rig, ["cam01.mp4", "side.mp4", "cam03.mp4"])
    msg = str(e.value)
    assert "unmatched cameras: cam02" in msg and "unmatched videos: side.mp4" in msg and "--map" in msg


def test_bad_mappings_and_ambiguity():
    rig = _rig("cam01", "cam02")
    with pytest.raises(MvcapInputError, match="no camera 'cam09'"):
        match_videos(rig, ["a.mp4", "b.mp4"], mapping={"cam09": "a.mp4"})
    with pytest.raises(MvcapInputError, match="matches none"):
        match_videos(rig, ["a.mp4", "b.mp4"], mapping={"cam01": "c.mp4"})
    with pytest.raises(MvcapInputError, match="several videos"):
        match_videos(rig, ["cam_01.mp4", "CAM01.mov", "cam02.mp4"])
    with pytest.raises(MvcapInputError, match="given twice"):
        match_videos(rig, ["cam01.mp4", "./cam01.mp4"])


def test_image_size_check():
    cam = example_rig()[0]  # 1920x1080
    assert check_image_size(cam, (1920, 1080), "a.mp4") is None
    warn = check_image_size(cam, (1920, 1088), "a.mp4")
    assert "1920x1088" in warn and "1920x1080" in warn and "a.mp4" in warn
    with pytest.raises(MvcapInputError, match="portrait"):
        check_image_size(cam, (1080, 1920), "a.mp4")
    with pytest.raises(MvcapInputError, match="resized"):
        check_image_size(cam, (1280, 720), "a.mp4")
    with pytest.raises(MvcapInputError, match="differ by 30 x 0 px"):
        check_image_size(cam, (1950, 1080), "a.mp4")
    portrait = cam.with_(size=(1088, 1920))
    assert "1080x1920" in check_image_size(portrait, (1080, 1920), "p.mp4")
