"""smpl.npz: round trip, AMASS-style reading without pickle, and clear errors for bad files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mvcap.skeletons import COCO17
from mvcap.errors import MvcapInputError
from mvcap.fit.result import EVIDENCE_KEYS, SMPL_NPZ_KEYS, SmplResult
from mvcap.export.smpl_npz import load_smpl_npz, save_smpl_npz

T, K, V = 5, 17, 4


def make_result(**changes) -> SmplResult:
    rng = np.random.default_rng(0)
    reproj = rng.uniform(0.5, 3.0, size=(T, V))
    reproj[2, 1] = np.nan  # camera 2 did not see frame 2
    kwargs = dict(
        poses=rng.normal(scale=0.3, size=(T, 72)),
        trans=rng.normal(size=(T, 3)),
        betas=rng.normal(size=10),
        joints=rng.normal(size=(T, 24, 3)),
        model_keypoints=rng.normal(size=(T, K, 3)),
        keypoints3d=rng.normal(size=(T, K, 4)),
        keypoint_set="coco17",
        keypoint_names=np.array(COCO17.names),
        camera_names=["cam01", "cam02", "cam03", "cam04"],
        frame_times=np.arange(T) / 25.0 + 0.04,
        valid=[True, True, False, True, True],
        reproj_error_px=reproj,
        mocap_framerate=25.0,
        body_model="mvcap-default-v1.npz",
        body_model_sha256="ab" * 32,
        gender="neutral",
        up_axis="+z",
    )
    kwargs.update(changes)
    return SmplResult(**kwargs)


def test_round_trip(tmp_path):
    r = make_result()
    path = save_smpl_npz(tmp_path / "smpl.npz", r)
    back = load_smpl_npz(path)
    for f in dataclasses.fields(SmplResult):
        a, b = getattr(r, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, f.name
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name
    assert back.keypoint_names.tolist() == list(COCO17.names)
    assert back.valid.dtype == bool and back.valid.tolist() == [True, True, False, True, True]
    assert np.isnan(back.reproj_error_px[2, 1])
    assert [p.name for p in tmp_path.iterdir()] == ["smpl.npz"]


def test_amass_style_reader_without_pickle(tmp_path):
    r = make_result()
    save_smpl_npz(tmp_path / "smpl.npz", r)
    with np.load(tmp_path / "smpl.npz", allow_pickle=False) as d:
        assert set(d.files) == set(SMPL_NPZ_KEYS) | set(
            EVIDENCE_KEYS
        )  # issue 32 added joint_evidence (written, not required)
        assert d["joint_evidence"].shape == (T, 24) and d["joint_evidence"].dtype == np.float32
        assert np.isnan(d["joint_evidence"][2]).all()  # frame 2 is not fitted
        assert d["poses"].shape == (T, 72) and d["trans"].shape == (T, 3)
        np.testing.assert_array_equal(d["poses"][:, :3], d["global_orient"])
        np.testing.assert_array_equal(d["poses"][:, 3:], d["body_pose"])
        np.testing.assert_array_equal(d["trans"], d["transl"])
        assert float(d["mocap_framerate"]) == 25.0
        assert str(d["gender"]) == "neutral" and d["betas"][:10].shape == (10,)
        assert str(d["up_axis"]) == "+z" and str(d["units"]) == "m"
        assert d["keypoint_names"].dtype.kind == "U" and d["joints"].shape == (T, 24, 3)
        assert all(d[k].dtype != object for k in d.files)


def test_views_and_immutability():
    r = make_result()
    np.testing.assert_array_equal(r.global_orient, r.poses[:, :3])
    assert r.body_pose.shape == (T, 69) and r.transl is r.trans and r.n_frames == T
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.gender = "male"
    with pytest.raises(ValueError):
        r.poses[0, 0] = 1.0  # read-only copy


def test_missing_key_names_file_and_key(tmp_path):
    arrays = make_result().to_arrays()
    del arrays["joints"], arrays["valid"]
    np.savez(tmp_path / "old.npz", **arrays)
    with pytest.raises(MvcapInputError, match=r"old\.npz: missing key\(s\) joints, valid"):
        load_smpl_npz(tmp_path / "old.npz")


def test_wrong_shape_says_what_was_expected(tmp_path):
    arrays = make_result().to_arrays()
    arrays["trans"] = arrays["trans"][:-1]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(
        MvcapInputError,
        match=r"bad\.npz: key 'trans' \(root translation.*\): expected shape \(T, 3\) with T = 5 \(from 'poses'\), got \(4, 3\)",
    ):
        load_smpl_npz(tmp_path / "bad.npz")
    arrays = make_result().to_arrays()
    arrays["poses"] = np.zeros((T, 66))
    np.savez(tmp_path / "bad2.npz", **arrays)
    with pytest.raises(MvcapInputError, match=r"bad2\.npz: key 'poses' .*expected shape \(T, 72\), got \(5, 66\)"):
        load_smpl_npz(tmp_path / "bad2.npz")


def test_pickled_objects_and_edits_are_refused(tmp_path):
    arrays = make_result().to_arrays()
    arrays["gender"] = np.array({"neutral": 1}, dtype=object)
    np.savez(tmp_path / "pickled.npz", **arrays)
    with pytest.raises(MvcapInputError, match=r"pickled\.npz: key 'gender' holds pickled Python objects"):
        load_smpl_npz(tmp_path / "pickled.npz")
    arrays = make_result().to_arrays()
    arrays["transl"] = arrays["transl"] + 0.1
    np.savez(tmp_path / "edited.npz", **arrays)
    with pytest.raises(MvcapInputError, match=r"edited\.npz: key 'transl' disagrees with trans"):
        load_smpl_npz(tmp_path / "edited.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(MvcapInputError, match=r"junk\.npz"):
        load_smpl_npz(tmp_path / "junk.npz")


@pytest.mark.parametrize(
    "change, message",
    [
        ({"gender": "robot"}, "gender': expected one of neutral, male, female"),
        ({"up_axis": "up"}, "up_axis': expected one of"),
        ({"units": "mm"}, "units': expected 'm'"),
        ({"mocap_framerate": 0.0}, "mocap_framerate': expected frames per second > 0"),
        (
            {"camera_names": ["a", "b"]},
            r"reproj_error_px' .*: expected shape \(T, V\) with V = 2 \(from 'camera_names'\), got \(5, 4\)",
        ),
        ({"frame_times": np.zeros(T)}, "frame_times': expected strictly increasing"),
        ({"poses": np.full((T, 72), np.nan)}, "poses' .*NaN"),
    ],
)
def test_constructor_checks(change, message):
    with pytest.raises(MvcapInputError, match=r"SmplResult: key '" + message):
        make_result(**change)
