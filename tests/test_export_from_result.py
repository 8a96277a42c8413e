"""export_<fmt>(result, body, out_path): a toy SMPL-format body and a SmplResult through every format."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from mvcap.detect.keypoints import COCO17
from mvcap.errors import MvcapInputError
from mvcap.export.axes import up_to_y_matrix
from mvcap.export.from_result import EXPORTERS, shaped_rest
from mvcap.export.smpl_npz import SmplResult, load_smpl_npz
from mvcap.export.trc import read_trc
from test_export_fixtures import posed_joints, toy_motion


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(2)
    m = toy_motion(T=3, seed=7)
    N = len(m.vertices)
    body = SimpleNamespace(
        v_template=m.vertices,
        shapedirs=rng.normal(scale=0.01, size=(N, 3, 10)),
        J_regressor=np.zeros((24, N)),
        weights=m.weights,
        faces=m.faces,
        parents=m.parents,
    )
    owner = np.repeat(np.arange(24), 3)
    body.J_regressor[owner, np.arange(N)] = 1 / 3  # each joint = mean of its three vertices
    betas = rng.normal(size=10)
    v_shaped, J = shaped_rest(body, betas)
    m.vertices, m.joints = v_shaped, J
    T = 3
    result = SmplResult(
        poses=m.rotvecs.reshape(T, 72), trans=m.transl, betas=betas, joints=posed_joints(m),
        model_keypoints=rng.normal(size=(T, 17, 3)), keypoints3d=np.concatenate([rng.normal(size=(T, 17, 3)), np.ones((T, 17, 1))], -1),
        keypoint_set="coco17", keypoint_names=np.array(COCO17.names), camera_names=np.array(["a", "b"]),
        frame_times=np.arange(T) / 30.0, valid=np.array([True, False, True]), reproj_error_px=np.ones((T, 2)),
        mocap_framerate=30.0, body_model="toy", body_model_sha256="0" * 64, up_axis="+z",
    )
    return body, result, m


def test_shaped_rest(case):
    body, result, m = case
    expected_v = body.v_template + np.einsum("nck,k->nc", body.shapedirs, result.betas)
    np.testing.assert_allclose(m.vertices, expected_v)
    np.testing.assert_allclose(m.joints[5], expected_v[15:18].mean(0))
    with pytest.raises(MvcapInputError, match="shape directions"):
        shaped_rest(body, np.ones(12))


def test_every_format_writes(tmp_path, case):
    body, result, m = case
    outs = {fmt: fn(result, body, tmp_path / name) for fmt, fn, name in (
        ("npz", EXPORTERS["npz"], "smpl.npz"), ("glb", EXPORTERS["glb"], "body.glb"), ("bvh", EXPORTERS["bvh"], "body.bvh"),
        ("trc", EXPORTERS["trc"], "keypoints.trc"), ("easymocap", EXPORTERS["easymocap"], "smpl"))}
    assert load_smpl_npz(outs["npz"]).n_frames == 3
    assert outs["glb"].read_bytes()[:4] == b"glTF"
    assert "Frames: 3" in outs["bvh"].read_text()
    trc = read_trc(outs["trc"])
    assert trc.marker_names == COCO17.names and np.isnan(trc.positions[1]).all()
    np.testing.assert_allclose(trc.positions[0], result.model_keypoints[0] @ up_to_y_matrix("+z").T, atol=1e-6)
    assert [json.loads(p.read_text()) == [] for p in outs["easymocap"]] == [False, True, False]
    joints = EXPORTERS["trc"](result, body, tmp_path / "joints.trc", source="joints")
    np.testing.assert_allclose(read_trc(joints).positions[2], result.joints[2] @ up_to_y_matrix("+z").T, atol=1e-6)
