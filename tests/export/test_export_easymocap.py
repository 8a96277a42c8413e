"""EasyMocap per-frame JSON: layout, and Th checked with numpy FK of both models' conventions."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mvcap.errors import MvcapInputError
from mvcap.export.easymocap import read_easymocap, write_easymocap
from mvcap.export.motion import SkeletonMotion
from mvcap.rotations import axis_angle_to_matrix_np
from motion_fixtures import lbs, posed_joints, toy_motion


@pytest.fixture(scope="module")
def motion():
    return toy_motion(T=4, seed=11)


def easymocap_pose(m, Rh: np.ndarray, Th: np.ndarray, poses72: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """EasyMocap's body model: pose with ``poses`` (zero root, zero translation), then X' = R(Rh) X + Th."""
    rot = axis_angle_to_matrix_np(poses72.reshape(-1, 24, 3))
    body = dataclasses.replace(m, rotations=rot, transl=np.zeros_like(m.transl))
    R = axis_angle_to_matrix_np(Rh)  # (T, 3, 3)
    place = lambda X: np.einsum("tab,tnb->tna", R, X) + Th[:, None]  # noqa: E731
    return place(posed_joints(body)), place(lbs(body))


def test_th_reproduces_smpl_with_pelvis_rotation(tmp_path, motion):
    m = motion
    betas = np.linspace(-1, 1, 10)
    paths = write_easymocap(tmp_path / "smpl", m.skeleton(betas=betas))
    assert [p.name for p in paths] == ["000000.json", "000001.json", "000002.json", "000003.json"]
    people = [json.loads(p.read_text()) for p in paths]
    Rh = np.array([p[0]["Rh"][0] for p in people])
    Th = np.array([p[0]["Th"][0] for p in people])
    poses = np.array([p[0]["poses"][0] for p in people])
    assert poses.shape == (4, 72) and np.all(poses[:, :3] == 0)
    np.testing.assert_allclose(Rh, m.rotvecs[:, 0])
    joints, verts = easymocap_pose(m, Rh, Th, poses)
    np.testing.assert_allclose(joints, posed_joints(m), atol=1e-9)
    np.testing.assert_allclose(verts, lbs(m), atol=1e-9)
    # the naive Th = transl would be off by J0 - R J0 (centimetres for a real pelvis)
    naive, _ = easymocap_pose(m, Rh, m.transl, poses)
    assert np.abs(naive - posed_joints(m)).max() > 1e-3


def test_layout_and_read_back(tmp_path, motion):
    m = motion
    valid = np.array([True, False, True, True])
    betas = np.arange(10) / 10
    paths = write_easymocap(tmp_path, m.skeleton(betas=betas, valid=valid), pose_size=69)
    first = json.loads(paths[0].read_text())
    assert isinstance(first, list) and len(first) == 1
    assert set(first[0]) == {"id", "Rh", "Th", "poses", "shapes"} and first[0]["id"] == 0
    assert np.shape(first[0]["Rh"]) == (1, 3) and np.shape(first[0]["Th"]) == (1, 3)
    assert np.shape(first[0]["poses"]) == (1, 69) and first[0]["shapes"] == [betas.tolist()]
    assert json.loads(paths[1].read_text()) == []
    back = read_easymocap(tmp_path, m.joints[0])
    assert back["valid"].tolist() == valid.tolist()
    ok = valid
    np.testing.assert_allclose(back["transl"][ok], m.transl[ok], atol=1e-12)
    np.testing.assert_allclose(back["global_orient"][ok], m.rotvecs[ok, 0])
    np.testing.assert_allclose(back["body_pose"][ok], m.rotvecs[ok, 1:].reshape(-1, 69))
    assert np.isnan(back["transl"][1]).all()


def test_bad_inputs(tmp_path, motion):
    m = motion
    with pytest.raises(MvcapInputError, match="no betas"):
        write_easymocap(tmp_path, m.skeleton())
    with pytest.raises(MvcapInputError, match="expected SMPL's 24 joints, got 23"):
        write_easymocap(
            tmp_path,
            SkeletonMotion(m.joints[:23], m.parents[:23], m.rotvecs[:, :23], m.transl, 30.0, betas=np.zeros(10)),
        )
    with pytest.raises(MvcapInputError, match="pose_size"):
        write_easymocap(tmp_path, m.skeleton(betas=np.zeros(10)), pose_size=63)
    assert not list(tmp_path.iterdir())  # nothing written
    (tmp_path / "000000.json").write_text(
        json.dumps([{"id": 0, "Rh": [[0, 0, 0]], "Th": [[0, 0, 0]], "poses": [[0.1] * 72], "shapes": [[0] * 10]}])
    )
    with pytest.raises(MvcapInputError, match="expected zeros"):
        read_easymocap(tmp_path, np.zeros(3))
