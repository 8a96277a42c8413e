"""export_<fmt>(result, body, out_path): a toy SMPL-format body and a SmplResult through every format."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from mvcap.skeletons import COCO17
from mvcap.errors import MvcapInputError
from mvcap.export.axes import up_to_y_matrix
from mvcap.export import from_result
from mvcap.export.from_result import shaped_rest
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import load_smpl_npz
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
        ("npz", from_result.export_npz, "smpl.npz"), ("glb", from_result.export_glb, "body.glb"), ("bvh", from_result.export_bvh, "body.bvh"),
        ("trc", from_result.export_trc, "keypoints.trc"), ("easymocap", from_result.export_easymocap, "smpl"))}
    assert load_smpl_npz(outs["npz"]).n_frames == 3
    assert outs["glb"].read_bytes()[:4] == b"glTF"
    assert "Frames: 3" in outs["bvh"].read_text()
    trc = read_trc(outs["trc"])
    assert trc.marker_names[:6] == ("Nose", "LEye", "REye", "LEar", "REar", "LShoulder") and len(trc.marker_names) == 17
    assert np.isnan(trc.positions[1]).all()
    np.testing.assert_allclose(trc.positions[0], result.model_keypoints[0] @ up_to_y_matrix("+z").T, atol=1e-6)
    assert [json.loads(p.read_text()) == [] for p in outs["easymocap"]] == [False, True, False]
    joints = from_result.export_trc(result, body, tmp_path / "joints.trc", source="joints")
    np.testing.assert_allclose(read_trc(joints).positions[2], result.joints[2] @ up_to_y_matrix("+z").T, atol=1e-6)


def test_c3d_read_back_by_ezc3d_and_c3d(tmp_path, case):
    """keypoints.c3d: labels, mm, rate, first frame 1, residual -1 on the invalid frame, Z-up; two independent readers."""
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d is not installed (pip install 'mvcap[c3d]')")
    c3d = pytest.importorskip("c3d", reason="the c3d package is not installed (pip install -e '.[test]')")
    _, result, _ = case
    world = np.asarray(result.model_keypoints)  # +z world: Z-up already, so the file holds world mm
    path = from_result.export_c3d(result, None, tmp_path / "keypoints.c3d")

    e = ezc3d.c3d(str(path))
    assert list(e["parameters"]["POINT"]["LABELS"]["value"])[:3] == ["Nose", "LEye", "REye"]
    assert e["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert e["header"]["points"]["frame_rate"] == pytest.approx(30.0) and e["header"]["points"]["first_frame"] == 0
    pts = e["data"]["points"]  # (4, M, T)
    np.testing.assert_allclose(pts[:3, :, 0].T, 1000 * world[0], atol=1e-2)
    assert np.isnan(pts[:3, :, 1]).all()
    res = e["data"]["meta_points"]["residuals"][0]  # (M, T)
    assert (res[:, 1] == -1).all() and (res[:, [0, 2]] >= 0).all()

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "No analog data found in file."
        with open(path, "rb") as fh:
            r = c3d.Reader(fh)
            assert [n.strip() for n in r.point_labels][:2] == ["Nose", "LEye"] and r.point_rate == pytest.approx(30.0)
            assert r.first_frame == 1 and r.get("POINT:UNITS").string_value.strip() == "mm"
            frames = [(i, p.copy()) for i, p, _ in r.read_frames()]
    assert [i for i, _ in frames] == [1, 2, 3]
    np.testing.assert_allclose(frames[2][1][:, :3], 1000 * world[2], atol=1e-2)
    assert (frames[1][1][:, 3] == -1).all() and (frames[0][1][:, 3] >= 0).all()


@pytest.mark.parametrize("up", ["-y", "+x"])
def test_c3d_is_z_up(tmp_path, up):
    pytest.importorskip("ezc3d", reason="ezc3d is not installed (pip install 'mvcap[c3d]')")
    import ezc3d

    from mvcap.export.c3d import up_to_z_matrix, write_c3d

    axis = np.zeros(3)
    axis["xyz".index(up[1])] = 1.0 if up[0] == "+" else -1.0
    np.testing.assert_array_equal(up_to_z_matrix(up) @ axis, [0, 0, 1])
    path = write_c3d(tmp_path / "up.c3d", ["Head"], axis[None, None] * 1.7, fps=50, up_axis=up)
    np.testing.assert_allclose(ezc3d.c3d(str(path))["data"]["points"][:3, 0, 0], [0, 0, 1700], atol=1e-3)


def test_amass_npz_is_float32_and_smplx_runs_it(tmp_path, case):
    _, result, _ = case
    path = from_result.export_amass(result, None, tmp_path / "amass.npz")
    d = np.load(path, allow_pickle=False)
    for k in ("poses", "trans", "betas", "global_orient", "body_pose", "transl", "root_orient", "pose_body"):
        assert d[k].dtype == np.float32, k
    assert d["poses"].shape == (3, 72) and d["trans"].shape == (3, 3) and d["betas"].shape == (10,)
    assert str(d["gender"]) == "neutral" and float(d["mocap_framerate"]) == 30.0
    np.testing.assert_allclose(d["poses"], result.poses, atol=1e-6)
    from_result.export_npz(result, None, tmp_path / "smpl.npz")
    with np.load(tmp_path / "smpl.npz") as raw:
        assert raw["poses"].dtype == np.float64 and raw["betas"].dtype == np.float64

    # smplx's float32 SMPL layer (with the free default model, which has SMPL's format) takes the arrays as they are
    smplx = pytest.importorskip("smplx")
    import torch
    from smplx.utils import Struct

    from mvcap.body.loading import DEFAULT_MODEL_FILE, load_body_model
    from mvcap.body.model import BodyModel

    raw = dict(np.load(DEFAULT_MODEL_FILE, allow_pickle=False))
    layer = smplx.SMPL(model_path=str(DEFAULT_MODEL_FILE), data_struct=Struct(**raw), num_betas=10, batch_size=3)
    t = torch.from_numpy
    out = layer(global_orient=t(d["global_orient"]), body_pose=t(d["body_pose"]), transl=t(d["transl"]), betas=t(d["betas"])[None].expand(3, -1))
    ours = BodyModel(load_body_model(), dtype=torch.float64)
    ref = ours(t(result.global_orient.copy()), t(result.body_pose.copy()), t(np.repeat(result.betas[None], 3, 0)), t(result.trans.copy()))
    np.testing.assert_allclose(out.joints[:, :24].detach().numpy(), ref.joints.numpy(), atol=1e-4)


def test_obj_meshes_are_y_up(tmp_path):
    """write_posed_obj rotates the +z world into OBJ's Y-up; trimesh reads the mesh standing along +Y."""
    import dataclasses

    import trimesh

    from mvcap.body import BodyModel, load_body_model
    from mvcap.export.from_result import write_posed_obj

    model = BodyModel(load_body_model())
    T = 2
    poses = np.zeros((T, 72))
    poses[:, 0] = np.pi / 2  # SMPL's +y (up) turned onto the world's +z
    base = SmplResult(
        poses=poses, trans=np.zeros((T, 3)), betas=np.zeros(10), joints=np.zeros((T, 24, 3)),
        model_keypoints=np.zeros((T, 17, 3)), keypoints3d=np.zeros((T, 17, 4)), keypoint_set="coco17",
        keypoint_names=np.array(COCO17.names), camera_names=np.array(["a"]), frame_times=np.arange(T) / 30.0,
        valid=np.ones(T, bool), reproj_error_px=np.ones((T, 1)), mocap_framerate=30.0, body_model="default",
        body_model_sha256="", up_axis="+z",
    )
    paths = write_posed_obj(base, model, tmp_path / "meshes")
    mesh = trimesh.load(paths[0], process=False)
    extent = mesh.vertices.max(0) - mesh.vertices.min(0)
    assert extent[1] > 1.4 and extent[1] > 2 * min(extent[0], extent[2])  # tall along +Y (T-pose: the arms span the other way)
    head = mesh.vertices[np.argmax(mesh.vertices[:, 1])]
    assert head[1] > 0.4  # the head is up, not down
    unknown = write_posed_obj(dataclasses.replace(base, up_axis="unknown"), model, tmp_path / "raw")
    assert np.ptp(trimesh.load(unknown[0], process=False).vertices[:, 2]) > 1.4  # unrotated: still along the world's z


def test_the_export_registry_names_real_writers():
    """Every format's writer resolves to a function of from_result, and its options are that function's."""
    import importlib
    import inspect

    from mvcap.export.registry import DEFAULT_EXPORTS, EXPORT_FORMATS

    assert set(DEFAULT_EXPORTS) <= set(EXPORT_FORMATS)
    for fmt in EXPORT_FORMATS.values():
        module, name = fmt.writer.split(":")
        params = inspect.signature(getattr(importlib.import_module(module), name)).parameters
        assert set(fmt.options) <= set(params), (fmt.name, fmt.options, list(params))
    with pytest.raises(TypeError, match="unknown option"):
        EXPORT_FORMATS["glb"].write(None, None, "x.glb", units="m")
