"""mvcap.io.openpose: OpenPose's per-frame JSON read and written (round trip, a real file's layout, bad files)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from mvcap.errors import MvcapInputError
from mvcap.io.openpose import (
    frame_document,
    frame_name,
    frame_number,
    read_folder,
    read_frame,
    write_folder,
    write_frame,
)

#: one file as OpenPose 1.7 writes it (``--write_json``, BODY_25 cut to 3 keypoints): no spaces, every key of a person
REAL = (
    '{"version":1.3,"people":[{"person_id":[-1],"pose_keypoints_2d":[578.849,478.809,0.559184,0,0,0,568.451,457.937,0.551993],'
    '"face_keypoints_2d":[],"hand_left_keypoints_2d":[],"hand_right_keypoints_2d":[],"pose_keypoints_3d":[],"face_keypoints_3d":[],'
    '"hand_left_keypoints_3d":[],"hand_right_keypoints_3d":[]},{}]}'
)


def test_round_trip_array_and_per_frame_lists(tmp_path):
    rng = np.random.default_rng(0)
    frames = np.concatenate([rng.uniform(0, 640, (5, 2, 25, 2)), rng.uniform(0, 1, (5, 2, 25, 1))], -1).astype(
        np.float32
    )  # (T, P, K, 3)
    paths = write_folder(tmp_path / "cam01", frames, "cam01")
    assert [p.name for p in paths] == [f"cam01_{t:012d}_keypoints.json" for t in range(5)]
    got = read_folder(tmp_path / "cam01")
    assert got.K == 25 and got.numbers == [0, 1, 2, 3, 4] and got.empty_people == []
    for t in range(5):
        assert len(got.frames[t]) == 2
        for p in range(2):
            np.testing.assert_array_equal(
                got.frames[t][p], frames[t, p].astype(np.float64)
            )  # float32 values survive exactly
    # per-frame lists: people come and go, None is an entry without keypoints ({})
    ragged = [[frames[0, 0]], [], [None, frames[2, 1]], [frames[3, 1], frames[3, 0]]]
    write_folder(tmp_path / "cam02", ragged, "trial")
    got = read_folder(tmp_path / "cam02")
    assert [len(f) for f in got.frames] == [1, 0, 1, 2] and got.empty_people == [
        "trial_000000000002_keypoints.json: people[0]"
    ]
    np.testing.assert_array_equal(got.frames[3][0], frames[3, 1])
    assert read_frame(tmp_path / "cam02" / frame_name("trial", 2))[0] is None


def test_written_text_is_openpose_layout():
    doc = frame_document([np.array([[1.25, 2.0, 0.9]], np.float32), None])
    assert (
        json.dumps(doc)
        == '{"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": [1.25, 2.0, 0.8999999761581421]}, {}]}'
    )
    assert frame_document([np.array([[1.23456, 2.0, 0.9]])], decimals=3)["people"][0]["pose_keypoints_2d"] == [
        1.235,
        2.0,
        0.9,
    ]


def test_reads_a_real_openpose_file(tmp_path):
    f = tmp_path / "cam01.0012.json"  # Pose2Sim's name for frame 12
    f.write_text(REAL)
    persons = read_frame(f)
    assert persons[1] is None
    np.testing.assert_array_equal(persons[0], [[578.849, 478.809, 0.559184], [0, 0, 0], [568.451, 457.937, 0.551993]])
    assert frame_number(f) == 12 and frame_number(tmp_path / "x_000000000007_keypoints.json") == 7


def test_reads_pose2sim_demo_json():
    """Pose2Sim's single-person demo as OpenPose BODY_25B JSON (100 frames; OpenPose found two or three people in each)."""
    folder = (
        Path(os.environ.get("MVCAP_DATA", Path.home() / ".cache" / "mvcap-data"))
        / "pose2sim-openpose-7b11028"
        / "cam01_json"
    )
    if not folder.is_dir():
        pytest.skip(
            f"the demo's OpenPose JSON is not in {folder} (bench/bench_hidden_limbs.py --real --from-git CLONE)"
        )
    got = read_folder(folder)
    assert got.K == 25 and got.numbers == list(range(100)) and len(got.frames) == 100
    assert (
        min(len(f) for f in got.frames) == 2
        and max(len(f) for f in got.frames) == 3
        and all(0 <= p[:, 2].min() and p[:, 2].max() <= 1 for f in got.frames for p in f)
    )
    first = json.loads((folder / "cam01.0000.json").read_text())["people"][0]["pose_keypoints_2d"]
    np.testing.assert_array_equal(got.frames[0][0].ravel(), first)


def test_values_made_safe(tmp_path):
    f = tmp_path / "a_000000000000_keypoints.json"
    f.write_text(
        json.dumps({"people": [{"pose_keypoints_2d": [None, 2.0, 0.5, 1e9, 3.0, 0.5, 4.0, 5.0, 1.7, 6.0, 7.0, -0.2]}]})
    )
    np.testing.assert_array_equal(read_frame(f)[0], [[0, 0, 0], [0, 0, 0], [4, 5, 1], [6, 7, 0]])


@pytest.mark.parametrize(
    "text, words",
    [
        ('{"people": [{"pose_keypoints_2d": [1', "not readable JSON"),
        ("[1, 2]", "no 'people' list"),
        ('{"people": [{}, 3]}', "people[1] is not an object"),
        (
            '{"people": [{"pose_keypoints_2d": [1, "x", 0.5]}]}',
            "people[0].pose_keypoints_2d is not a flat list of numbers",
        ),
        (
            '{"people": [{"pose_keypoints_2d": [1, 2]}]}',
            "people[0].pose_keypoints_2d has 2 values (expected 3 per keypoint",
        ),
        (
            '{"people": [{"pose_keypoints_2d": [1, 2, 1%s]}]}' % ("0" * 400),
            "people[0].pose_keypoints_2d holds a number too large",
        ),
        (
            '{"people": [{"pose_keypoints_2d": [1, 2, 1]}, {"pose_keypoints_2d": [1, 2, 1, 3, 4, 1]}]}',
            "people[1].pose_keypoints_2d has 2 keypoints but earlier frames have 1",
        ),
    ],
)
def test_malformed_file_named_in_the_message(tmp_path, text, words):
    f = tmp_path / "cam01_000000000003_keypoints.json"
    f.write_text(text)
    with pytest.raises(MvcapInputError) as e:
        read_frame(f)
    assert str(e.value).startswith(f"{f}: ") and words in str(e.value)


def test_keypoint_count_must_agree_across_files(tmp_path):
    write_folder(tmp_path, [[np.zeros((25, 3))], [np.zeros((18, 3))]], "v")
    with pytest.raises(
        MvcapInputError,
        match=r"v_000000000001_keypoints.json: people\[0\].pose_keypoints_2d has 18 keypoints but earlier frames have 25",
    ):
        read_folder(tmp_path)
    with pytest.raises(MvcapInputError, match="no OpenPose .json files found"):
        read_folder(tmp_path / "nothing")


def test_write_replaces_the_file_whole(tmp_path):
    """A frame file is replaced by a rename (io.atomic), never rewritten in place: a reader holding the
    earlier file (here a hard link to it) still sees the earlier frame whole, and no temporary is left."""
    f = tmp_path / "cam01" / frame_name("cam01", 0)
    write_frame(f, [np.ones((2, 3))])
    before = f.read_bytes()
    os.link(f, tmp_path / "held.json")
    write_frame(f, [np.full((2, 3), 0.5)])
    assert (tmp_path / "held.json").read_bytes() == before and f.read_bytes() != before
    assert os.listdir(f.parent) == [f.name]
