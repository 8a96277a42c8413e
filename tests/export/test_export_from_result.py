"""export_<fmt>(result, body, out_path): a toy SMPL-format body and a SmplResult through every format."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from mvcap.skeletons import COCO17, SMPL24
from mvcap.errors import MvcapInputError
from mvcap.export.axes import up_to_y_matrix
from mvcap.export import from_result
from mvcap.export.from_result import shaped_rest
from mvcap.export.motion import SkeletonMotion
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import load_smpl_npz
from mvcap.export.trc import read_trc
from motion_fixtures import posed_joints, toy_motion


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
        poses=m.rotvecs.reshape(T, 72),
        trans=m.transl,
        betas=betas,
        joints=posed_joints(m),
        model_keypoints=rng.normal(size=(T, 17, 3)),
        keypoints3d=np.concatenate([rng.normal(size=(T, 17, 3)), np.ones((T, 17, 1))], -1),
        keypoint_set="coco17",
        keypoint_names=np.array(COCO17.names),
        camera_names=np.array(["a", "b"]),
        frame_times=np.arange(T) / 30.0,
        valid=np.array([True, False, True]),
        reproj_error_px=np.ones((T, 2)),
        mocap_framerate=30.0,
        body_model="toy",
        body_model_sha256="0" * 64,
        up_axis="+z",
    )
    return body, result, m


def test_shaped_rest(case):
    body, result, m = case
    expected_v = body.v_template + np.einsum("nck,k->nc", body.shapedirs, result.betas)
    np.testing.assert_allclose(m.vertices, expected_v)
    np.testing.assert_allclose(m.joints[5], expected_v[15:18].mean(0))
    with pytest.raises(MvcapInputError, match="shape directions"):
        shaped_rest(body, np.ones(12))


def test_skeleton_motion_is_built_once_from_the_result(case):
    """glb, bvh and easymocap take one SkeletonMotion (issue 27): the shaped rest joints, the poses as (T, 24, 3)
    axis-angle and their matrices, the translations, the rate, the normalised up axis, SMPL24's names, betas, valid."""
    body, result, m = case
    motion = from_result.skeleton_motion(result, body)
    np.testing.assert_array_equal(motion.rest_joints, m.joints)
    np.testing.assert_array_equal(motion.parents, m.parents)
    np.testing.assert_array_equal(motion.rotvecs, m.rotvecs)
    np.testing.assert_allclose(motion.local_rotations, m.rotations, atol=1e-12)
    np.testing.assert_array_equal(motion.transl, result.trans)
    np.testing.assert_array_equal(motion.betas, result.betas)
    assert motion.valid.tolist() == [True, False, True]
    assert (motion.n_frames, motion.n_joints, motion.fps, motion.up_axis) == (3, 24, 30.0, "+z")
    assert motion.joint_names == SMPL24.names
    np.testing.assert_allclose(motion.rest_offsets()[4], m.joints[4] - m.joints[1])
    few = SkeletonMotion(m.joints[:3], [-1, 0, 0], m.rotvecs[:, :3], m.transl, 30, up_axis="Z")
    assert (
        few.joint_names == ("joint_00", "joint_01", "joint_02")
        and few.up_axis == "+z"
        and few.valid.all()
        and few.betas is None
    )
    with pytest.raises(MvcapInputError, match="joint_names: expected 3 names, got 2"):
        SkeletonMotion(m.joints[:3], [-1, 0, 0], m.rotvecs[:, :3], m.transl, 30, joint_names=["a", "b"])
    with pytest.raises(MvcapInputError, match=r"valid: expected shape \(3\), got \(1,\)"):
        SkeletonMotion(m.joints, m.parents, m.rotvecs, m.transl, 30, valid=[True])


def test_every_format_writes(tmp_path, case):
    body, result, m = case
    outs = {
        fmt: fn(result, body, tmp_path / name)
        for fmt, fn, name in (
            ("npz", from_result.export_npz, "smpl.npz"),
            ("glb", from_result.export_glb, "body.glb"),
            ("bvh", from_result.export_bvh, "body.bvh"),
            ("trc", from_result.export_trc, "keypoints.trc"),
            ("easymocap", from_result.export_easymocap, "smpl"),
        )
    }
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


def test_c3d_residuals_are_the_fits_error_per_point(tmp_path, case):
    """Issue 26: every residual was 0. Now each point's is the fit's 3D error there (fitted keypoint to triangulated
    one, mm), 0 where it has none (no triangulated keypoint), -1 where there is no fit; read back by both readers."""
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d is not installed (pip install 'mvcap[c3d]')")
    c3d = pytest.importorskip("c3d", reason="the c3d package is not installed (pip install -e '.[test]')")
    import dataclasses
    import warnings

    _, base, _ = case
    T, K = 3, 17
    rng = np.random.default_rng(4)
    tri = rng.normal(size=(T, K, 3))
    direction = rng.normal(size=(T, K, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    error_mm = rng.uniform(1.0, 80.0, size=(T, K))
    error_mm[0, :3] = [
        0.2,
        17.6,
        300.0,
    ]  # below one step: 1 (a measured point never reads as 0); 18; past the byte: 255
    quality = np.ones((T, K, 1))
    quality[2, 5] = 0.0  # keypoint 5 not triangulated in frame 2: the fit has no error to give there
    result = dataclasses.replace(
        base,
        model_keypoints=tri + direction * error_mm[..., None] / 1000,
        keypoints3d=np.concatenate([tri, quality], -1),
    )
    path = from_result.export_c3d(result, None, tmp_path / "keypoints.c3d")
    expected = np.clip(np.round(error_mm), 1, 255)
    expected[2, 5] = 0.0
    expected[1] = -1.0  # frame 1 is not valid: no fit
    assert expected[0, :3].tolist() == [1.0, 18.0, 255.0]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "No analog data found in file."
        with open(path, "rb") as fh:
            got = np.stack(
                [p[:, 3].copy() for _, p, _ in c3d.Reader(fh).read_frames()]
            )  # (T, M) the standard's reading
    np.testing.assert_array_equal(got, expected)
    # ezc3d reads the same file: the positions and the invalid points (-1); it reads the valid residuals as 0,
    # its own byte order for float files (ezc3d issue 386), which the mvcap.export.c3d docstring describes
    e = ezc3d.c3d(str(path))
    res = e["data"]["meta_points"]["residuals"][0].T  # (T, M)
    assert (res[1] == -1).all() and (res[[0, 2]] >= 0).all()
    np.testing.assert_allclose(e["data"]["points"][:3, :, 2].T, 1000 * result.model_keypoints[2], atol=1e-2)
    assert np.isnan(e["data"]["points"][:3, :, 1]).all()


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


def amass_case():
    """A SmplResult on the free default model with every joint posed, the hands included (seeded)."""
    rng = np.random.default_rng(11)
    T = 3
    poses = rng.normal(scale=0.3, size=(T, 72))
    return SmplResult(
        poses=poses,
        trans=rng.normal(size=(T, 3)),
        betas=rng.normal(size=10),
        joints=np.zeros((T, 24, 3)),
        model_keypoints=np.zeros((T, 17, 3)),
        keypoints3d=np.zeros((T, 17, 4)),
        keypoint_set="coco17",
        keypoint_names=np.array(COCO17.names),
        camera_names=np.array(["a"]),
        frame_times=np.arange(T) / 60.0,
        valid=np.array([True, False, True]),
        reproj_error_px=np.ones((T, 1)),
        mocap_framerate=60.0,
        body_model="mvcap-default",
        body_model_sha256="ab" * 32,
        up_axis="+z",
    )


def test_amass_npz_has_amass_smplh_layout_as_its_loaders_read_it(tmp_path):
    """Issue 26: pose_body was (T, 69); AMASS (and human_body_prior) have (T, 63) and pose_hand (T, 90)."""
    result = amass_case()
    path = from_result.export_amass(result, None, tmp_path / "amass.npz")
    bdata = np.load(path, allow_pickle=False)  # AMASS files are read without pickle
    T = 3
    # AMASS SMPL+H keys, shapes and dtypes
    assert bdata["poses"].shape == (T, 156) and bdata["trans"].shape == (T, 3) and bdata["dmpls"].shape == (T, 8)
    assert bdata["betas"].shape == (16,) and int(bdata["num_betas"]) == 10
    for k in (
        "poses",
        "trans",
        "betas",
        "dmpls",
        "root_orient",
        "pose_body",
        "pose_hand",
        "global_orient",
        "body_pose",
        "transl",
    ):
        assert bdata[k].dtype == np.float32, k
    assert bdata["mocap_framerate"].dtype == np.float64 and float(bdata["mocap_framerate"]) == 60.0 == float(
        bdata["mocap_frame_rate"]
    )
    assert str(bdata["gender"]) == "neutral"
    assert str(bdata["surface_model_type"]) == "smplh"
    assert str(bdata["betas_body_model"]).startswith("smpl: ") and "mvcap-default" in str(bdata["betas_body_model"])
    # human_body_prior's AMASS tutorial, as it reads a file (num_betas = 16, num_dmpls = 8)
    body_parms = {
        "root_orient": bdata["poses"][:, :3],
        "pose_body": bdata["poses"][:, 3:66],
        "pose_hand": bdata["poses"][:, 66:],
        "trans": bdata["trans"],
        "betas": np.repeat(bdata["betas"][:16][np.newaxis], repeats=len(bdata["trans"]), axis=0),
        "dmpls": bdata["dmpls"][:, :8],
    }
    assert {k: v.shape for k, v in body_parms.items()} == {
        "root_orient": (T, 3),
        "pose_body": (T, 63),
        "pose_hand": (T, 90),
        "trans": (T, 3),
        "betas": (T, 16),
        "dmpls": (T, 8),
    }
    np.testing.assert_array_equal(bdata["root_orient"], body_parms["root_orient"])
    np.testing.assert_array_equal(bdata["pose_body"], body_parms["pose_body"])
    np.testing.assert_array_equal(bdata["pose_hand"], body_parms["pose_hand"])
    # joints 0..21 are SMPL's own; SMPL's hand joints 22/23 sit on the four finger bases of each hand
    np.testing.assert_allclose(bdata["poses"][:, :66], result.poses[:, :66], atol=1e-6)
    hands = bdata["pose_hand"].reshape(T, 2, 15, 3)
    for side in (0, 1):
        for k in range(15):
            want = result.poses[:, 3 * (22 + side) : 3 * (23 + side)] if k in (0, 3, 6, 9) else np.zeros((T, 3))
            np.testing.assert_allclose(hands[:, side, k], want, atol=1e-6)
    np.testing.assert_allclose(bdata["body_pose"], result.body_pose, atol=1e-6)  # the fit's SMPL layout, for smplx.SMPL
    assert bdata["valid"].tolist() == [True, False, True] and str(bdata["up_axis"]) == "+z"
    from_result.export_npz(result, None, tmp_path / "smpl.npz")
    with np.load(tmp_path / "smpl.npz") as raw:
        assert raw["poses"].dtype == np.float64 and raw["betas"].dtype == np.float64


def smplh_from_smpl(raw: dict) -> dict:
    """An SMPL-H-format model made from an SMPL-format one: SMPL's hand joint becomes the four finger bases of that
    hand (regressor row copied, skin weights and pose blend shapes split in four); the thumb and the other finger
    joints sit there too and move no vertex. Posed with amass_poses, it gives SMPL's mesh exactly."""
    N = raw["v_template"].shape[0]
    J_reg = np.zeros((52, N))
    J_reg[:22] = raw["J_regressor"][:22]
    J_reg[22:37], J_reg[37:52] = raw["J_regressor"][22], raw["J_regressor"][23]
    weights = np.zeros((N, 52))
    weights[:, :22] = raw["weights"][:, :22]
    posedirs = np.zeros((N, 3, 51 * 9))
    posedirs[..., : 21 * 9] = raw["posedirs"][..., : 21 * 9]
    parents = list(raw["kintree_table"][0][:22])
    for side in (0, 1):
        first = 22 + 15 * side
        for finger in range(5):
            parents += [20 + side, first + 3 * finger, first + 3 * finger + 1]
        for base in (0, 3, 6, 9):
            j = first + base
            weights[:, j] = raw["weights"][:, 22 + side] / 4
            posedirs[..., (j - 1) * 9 : j * 9] = raw["posedirs"][..., (21 + side) * 9 : (22 + side) * 9] / 4
    kintree = np.stack([np.array(parents), np.arange(52)])
    eye, zero = np.eye(45), np.zeros(45)
    return dict(
        v_template=raw["v_template"],
        shapedirs=raw["shapedirs"],
        f=raw["f"],
        J_regressor=J_reg,
        weights=weights,
        posedirs=posedirs,
        kintree_table=kintree,
        hands_componentsl=eye,
        hands_componentsr=eye,
        hands_meanl=zero,
        hands_meanr=zero,
    )


def test_amass_npz_poses_smplx_smplh_as_smplx_smpl_poses_the_fit(tmp_path):
    """smplx's SMPL-H layer (on an SMPL-H-format model built from the default SMPL-format one) posed by the file's
    AMASS keys gives the mesh smplx's SMPL layer gives from the fit's own SMPL keys: the hand mapping loses nothing."""
    smplx = pytest.importorskip("smplx")
    import torch
    from smplx.utils import Struct

    from mvcap.body.loading import DEFAULT_MODEL_FILE

    result = amass_case()
    d = np.load(from_result.export_amass(result, None, tmp_path / "amass.npz"), allow_pickle=False)
    raw = dict(np.load(DEFAULT_MODEL_FILE, allow_pickle=False))
    t = torch.from_numpy
    smpl = smplx.SMPL(model_path=str(DEFAULT_MODEL_FILE), data_struct=Struct(**raw), num_betas=10, batch_size=3)
    ref = smpl(
        global_orient=t(d["global_orient"]),
        body_pose=t(d["body_pose"]),
        transl=t(d["transl"]),
        betas=t(d["betas"][:10])[None].expand(3, -1),
    )
    smplh = smplx.SMPLH(
        model_path=str(DEFAULT_MODEL_FILE),
        data_struct=Struct(**smplh_from_smpl(raw)),
        use_pca=False,
        flat_hand_mean=True,
        num_betas=10,
        batch_size=3,
    )  # smplx keeps 10 of a 16-direction model
    assert (
        smplh.NUM_BODY_JOINTS * 3 == d["pose_body"].shape[1]
        and 2 * smplh.NUM_HAND_JOINTS * 3 == d["pose_hand"].shape[1]
    )
    out = smplh(
        global_orient=t(d["root_orient"]),
        body_pose=t(d["pose_body"]),
        left_hand_pose=t(d["pose_hand"][:, :45]),
        right_hand_pose=t(d["pose_hand"][:, 45:]),
        transl=t(d["trans"]),
        betas=t(d["betas"][:10])[None].expand(3, -1),
    )
    assert not d["betas"][10:].any()  # the zero padding to AMASS's 16
    np.testing.assert_allclose(out.vertices.detach().numpy(), ref.vertices.detach().numpy(), atol=1e-5)
    # and smplx's SMPL layer on the fit's SMPL keys is mvcap's own body model
    from mvcap.body.model import BodyModel

    ours = BodyModel.load(dtype=torch.float64)
    mine = ours(
        t(result.global_orient.copy()),
        t(result.body_pose.copy()),
        t(np.repeat(result.betas[None], 3, 0)),
        t(result.trans.copy()),
    )
    np.testing.assert_allclose(ref.joints[:, :24].detach().numpy(), mine.joints.numpy(), atol=1e-4)


def test_obj_meshes_are_y_up(tmp_path):
    """write_posed_obj rotates the +z world into OBJ's Y-up; trimesh reads the mesh standing along +Y."""
    import dataclasses

    import trimesh

    from mvcap.body import BodyModel
    from mvcap.export.from_result import write_posed_obj

    model = BodyModel.load()
    T = 2
    poses = np.zeros((T, 72))
    poses[:, 0] = np.pi / 2  # SMPL's +y (up) turned onto the world's +z
    base = SmplResult(
        poses=poses,
        trans=np.zeros((T, 3)),
        betas=np.zeros(10),
        joints=np.zeros((T, 24, 3)),
        model_keypoints=np.zeros((T, 17, 3)),
        keypoints3d=np.zeros((T, 17, 4)),
        keypoint_set="coco17",
        keypoint_names=np.array(COCO17.names),
        camera_names=np.array(["a"]),
        frame_times=np.arange(T) / 30.0,
        valid=np.ones(T, bool),
        reproj_error_px=np.ones((T, 1)),
        mocap_framerate=30.0,
        body_model="default",
        body_model_sha256="",
        up_axis="+z",
    )
    paths = write_posed_obj(base, model, tmp_path / "meshes")
    mesh = trimesh.load(paths[0], process=False)
    extent = mesh.vertices.max(0) - mesh.vertices.min(0)
    assert extent[1] > 1.4 and extent[1] > 2 * min(
        extent[0], extent[2]
    )  # tall along +Y (T-pose: the arms span the other way)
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
    for fmt in (f for top in EXPORT_FORMATS.values() for f in (top, top.anatomical) if f is not None):
        module, name = fmt.writer.split(":")
        params = inspect.signature(getattr(importlib.import_module(module), name)).parameters
        assert set(fmt.options) <= set(params), (fmt.name, fmt.options, list(params))
    with pytest.raises(TypeError, match="unknown option"):
        EXPORT_FORMATS["glb"].write(None, None, "x.glb", units="m")


def test_markers_pick_a_marker_formats_files_and_leave_the_others_alone():
    from mvcap.export.registry import EXPORT_OUTPUTS, export_parts

    outputs = lambda name, markers: [p.output for p in export_parts(name, markers)]  # noqa: E731
    assert outputs("trc", "both") == ["keypoints.trc", "anatomical.trc"]
    assert outputs("c3d", "anatomical") == ["anatomical.c3d"] and outputs("c3d", "keypoints") == ["keypoints.c3d"]
    assert outputs("glb", "anatomical") == ["body.glb"] and outputs("obj", "both") == ["meshes"]
    assert {"anatomical.trc", "anatomical.c3d", "keypoints.trc"} <= set(EXPORT_OUTPUTS)
    assert all(p.posed for p in export_parts("trc", "anatomical"))  # the anatomical writers pose the mesh
    with pytest.raises(MvcapInputError, match="--markers skin: expected one of anatomical, keypoints, both"):
        export_parts("trc", "skin")
