"""--keypoints import: OpenPose JSON folders and mvcap NPZ, keypoint-set recognition, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mvcap.detect.importers import import_keypoints
from mvcap.io.openpose import write_folder
from mvcap.skeletons import get_keypoint_set
from mvcap.synth.keypoints import project_detections, walking_body
from mvcap.synth.rigs import ring_rig
from mvcap.errors import MvcapInputError
from mvcap.geometry.triangulation import triangulate_sequence
from mvcap.run.people import one_person


@pytest.fixture(scope="module")
def ring3_rig():
    return ring_rig(3)


def _write_openpose(root: Path, dets, names=None, decoy_frames=(), folder_suffix=""):
    for name, d in dets.items():
        folder = root / f"{(names or {}).get(name, name)}{folder_suffix}"
        frames = []
        for t in range(d.n_frames):
            people = [d.keypoints[t]]
            if t in decoy_frames:  # another person first in the list, 300 px to the right
                other = d.keypoints[t].astype(float).copy()
                other[:, 0] += 300
                people.insert(0, other)
            frames.append(people)
        folder.mkdir(parents=True)
        write_folder(folder, frames, "video")


@pytest.mark.parametrize("kset", ["body25", "body25b", "openpose_coco18"])
def test_openpose_json_import_recognises_the_set(tmp_path, ring3_rig, kset):
    P = walking_body(8, keypoint_set=kset)
    dets = project_detections(ring3_rig, P, keypoint_set=kset)
    _write_openpose(tmp_path, dets)
    got = import_keypoints(tmp_path, ring3_rig, fps=25).detections
    assert list(got) == ring3_rig.names
    for name, d in got.items():
        assert d.keypoint_set == get_keypoint_set(kset).name
        np.testing.assert_allclose(d.keypoints, dets[name].keypoints, atol=1e-4)
        np.testing.assert_allclose(d.times, np.arange(8) / 25)
    tri = triangulate_sequence(ring3_rig, got)
    li, ri = get_keypoint_set(kset).hip_indices
    assert np.abs(tri.pelvis - 0.5 * (P[:, li] + P[:, ri])).max() < 1e-3


def test_several_people_pick_the_one_at_the_pelvis(tmp_path, ring3_rig):
    P = walking_body(10, keypoint_set="body25")
    dets = project_detections(ring3_rig, P, keypoint_set="body25")
    _write_openpose(tmp_path, {"cam01": dets["cam01"]}, decoy_frames={2, 5, 6}, folder_suffix="_json")
    _write_openpose(tmp_path, {k: v for k, v in dets.items() if k != "cam01"})
    imported = import_keypoints(tmp_path, ring3_rig, keypoint_set="BODY_25", fps=30)
    assert imported.candidates is not None and imported.candidates.keypoints.shape[:3] == (
        10,
        3,
        2,
    )  # everyone, as read
    # the run's one person-choice path, as for the detector's people (issue 27)
    got = one_person(imported.candidates, ring3_rig, "auto", None, {}, lambda line: None, first=imported.detections)
    np.testing.assert_allclose(got["cam01"].keypoints, dets["cam01"].keypoints, atol=1e-4)


def test_npz_import_and_mixed(tmp_path, ring3_rig):
    P = walking_body(6)
    dets = project_detections(ring3_rig, P)
    for name, d in dets.items():
        d.save(tmp_path / f"{name.upper().replace('CAM', 'cam_')}.npz")  # cam_01.npz: normalised-name match
    got = import_keypoints(tmp_path, ring3_rig).detections  # times come from the files
    assert list(got) == ring3_rig.names and got["cam02"].keypoint_set == "blazepose33"
    np.testing.assert_array_equal(got["cam02"].keypoints, dets["cam02"].keypoints)
    np.testing.assert_allclose(got["cam02"].times, dets["cam02"].times)


def test_bad_input_messages(tmp_path, ring3_rig):
    dets = project_detections(ring3_rig, walking_body(5, keypoint_set="body25"), keypoint_set="body25")
    # folder names that match no camera
    _write_openpose(tmp_path / "a", dets, names={"cam03": "side_view"})
    with pytest.raises(MvcapInputError, match="unmatched cameras: cam03.*side_view"):
        import_keypoints(tmp_path / "a", ring3_rig, fps=25)
    # keypoint count that does not fit the set given
    _write_openpose(tmp_path / "b", dets)
    with pytest.raises(MvcapInputError, match="25 keypoints per person but --keypoint-set openpose_coco18 has 18"):
        import_keypoints(tmp_path / "b", ring3_rig, keypoint_set="coco18", fps=25)
    # frame counts that disagree, in files without frame numbers
    for i, f in enumerate(sorted((tmp_path / "b" / "cam02").glob("*.json"))):
        f.rename(f.with_name(f"frame_{'abcdefgh'[i]}_keypoints.json"))
    next((tmp_path / "b" / "cam02").glob("*.json")).unlink()
    with pytest.raises(MvcapInputError, match="different frame counts.*cam02: 4"):
        import_keypoints(tmp_path / "b", ring3_rig, fps=25)
    # JSON without a frame rate
    _write_openpose(tmp_path / "c", dets)
    with pytest.raises(MvcapInputError, match="--fps"):
        import_keypoints(tmp_path / "c", ring3_rig)
    # a truncated keypoint list
    f = next((tmp_path / "c" / "cam01").glob("*.json"))
    f.write_text(json.dumps({"people": [{"pose_keypoints_2d": [1.0, 2.0]}]}))
    with pytest.raises(MvcapInputError, match=r"_keypoints.json: people\[0\].pose_keypoints_2d has 2 values"):
        import_keypoints(tmp_path / "c", ring3_rig, fps=25)
    # 25 keypoints that cannot be told apart (no confident hips)
    blind = {k: v for k, v in dets.items()}
    for name, d in blind.items():
        kp = d.keypoints.copy()
        kp[:, [8, 9, 12], 2] = 0
        blind[name] = type(d)(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    _write_openpose(tmp_path / "d", blind)
    with pytest.raises(MvcapInputError, match="BODY_25 or BODY_25B"):
        import_keypoints(tmp_path / "d", ring3_rig, fps=25)
    with pytest.raises(MvcapInputError, match="not a folder"):
        import_keypoints(tmp_path / "nothing", ring3_rig, fps=25)


def test_an_npz_holding_an_object_array_is_refused_naming_the_file_and_key(tmp_path, ring3_rig):
    """issue 26: np.load(allow_pickle=False) raised a bare ValueError on an object array (an internal error)."""
    dets = project_detections(ring3_rig, walking_body(4))
    for name, d in dets.items():
        d.save(tmp_path / f"{name}.npz")
    d = dets["cam02"]
    np.savez(tmp_path / "cam02.npz", keypoints=d.keypoints, times=np.array([{"t": 0.0}] * d.n_frames, dtype=object))
    with pytest.raises(
        MvcapInputError, match=r"cam02\.npz: key 'times' holds an array that cannot be read without pickle"
    ):
        import_keypoints(tmp_path, ring3_rig)


@pytest.mark.parametrize("fps, refused", [(60.0, True), (29.97, False), (30.0, False)])
def test_fps_that_contradicts_the_npz_times_is_refused(tmp_path, ring3_rig, fps, refused):
    """issue 26: the files' 30 fps times were replaced by --fps 60's with no word (the motion ran twice as fast).
    Rates within 0.2 % (NTSC's 29.97 against 30) agree."""
    dets = project_detections(ring3_rig, walking_body(6), fps=30.0)
    for name, d in dets.items():
        d.save(tmp_path / f"{name}.npz")
    if refused:
        with pytest.raises(
            MvcapInputError, match=r"cam01\.npz: its 'times' run at 30 frames/s but --fps 60 was given.*Leave --fps out"
        ):
            import_keypoints(tmp_path, ring3_rig, fps=fps)
    else:
        got = import_keypoints(tmp_path, ring3_rig, fps=fps).detections
        np.testing.assert_allclose(got["cam01"].times, np.arange(6) / fps)


def test_the_import_says_on_its_result_which_frames_a_camera_lacks(tmp_path, ring3_rig):
    """issue 27: import_keypoints returns what it found (ImportedKeypoints) instead of filling lists and dicts passed in:
    a JSON file cam02 lacks is a missing frame of cam02 only, in ``missing`` and in a warning naming the camera."""
    dets = project_detections(ring3_rig, walking_body(6, keypoint_set="body25"), keypoint_set="body25")
    _write_openpose(tmp_path, dets)
    sorted((tmp_path / "cam02").glob("*.json"))[3].unlink()
    got = import_keypoints(tmp_path, ring3_rig, fps=25)
    assert got.missing == {"cam01": [], "cam02": [3], "cam03": []}
    assert len(got.warnings) == 1 and "camera 'cam02': no keypoint file for 1 of 6 frames" in got.warnings[0]
    assert not got.detections["cam02"].present[3] and got.detections["cam01"].present.all()
    assert got.candidates is None and got.everyone == {}
