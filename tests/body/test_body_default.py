"""The embedded default model (built from Anny): known answers, smplx agreement, keypoints."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mvcap.body.loading import DEFAULT_MODEL_FILE, load_body_model, read_npz
from mvcap.body.model import BodyModel
from mvcap.skeletons import KEYPOINT_SETS, SMPL24, SMPL24_PARENTS, get_keypoint_set

J = {n: i for i, n in enumerate(SMPL24.names)}


@pytest.fixture(scope="module")
def data():
    return load_body_model()


@pytest.fixture(scope="module")
def model(data):
    return BodyModel(data, dtype=torch.float64)


def zeros(B=1):
    return torch.zeros(B, 3, dtype=torch.float64), torch.zeros(B, 23, 3, dtype=torch.float64)


def test_asset_is_compact_and_smpl_format(data):
    assert DEFAULT_MODEL_FILE.stat().st_size <= 15e6
    assert data.num_joints == 24 and data.num_betas >= 10 and data.parents == tuple(SMPL24_PARENTS)
    assert data.gender == "neutral" and data.posedirs is None  # Anny has no pose blend shapes
    np.testing.assert_allclose(data.weights.sum(1), 1.0, atol=1e-5)
    np.testing.assert_allclose(data.J_regressor.sum(1), 1.0, atol=1e-5)
    assert (data.J_regressor >= 0).all()
    assert data.faces.shape[1] == 3 and data.faces.max() < data.num_vertices


def test_rest_pose_is_t_pose_facing_z_left_at_plus_x(model):
    j = model.rest_joints(torch.zeros(1, 0, dtype=torch.float64))[0].numpy()
    for side, sign in (("left", 1.0), ("right", -1.0)):
        arm = j[J[f"{side}_wrist"]] - j[J[f"{side}_shoulder"]]
        arm /= np.linalg.norm(arm)
        assert arm @ np.array([sign, 0.0, 0.0]) > 0.995, arm  # arms horizontal along +-x
        fore = j[J[f"{side}_wrist"]] - j[J[f"{side}_elbow"]]
        assert fore @ arm / np.linalg.norm(fore) > 0.995  # elbows straight
    assert j[J["left_hip"], 0] > 0.05 and j[J["right_hip"], 0] < -0.05  # joint 1 = left hip at +x
    assert j[J["head"], 1] > j[J["neck"], 1] > j[J["pelvis"], 1] > j[J["left_knee"], 1]  # +y up
    assert j[J["left_foot"], 2] > j[J["left_ankle"], 2] + 0.05  # toes point +z: the body faces +z
    nose = model.keypoints(*zeros(), None, None, "coco17")[0, 0].numpy()
    assert nose[2] > j[J["head"], 2] + 0.05  # the face is in front (+z) of the head joint


def test_knee_flexion_moves_shank_backwards(model):
    go, bp = zeros()
    bp[0, J["left_knee"] - 1, 0] = math.pi / 2  # +90 deg about x at the left knee
    out = model(go, bp)
    j = out.joints[0].numpy()
    shank = j[J["left_ankle"]] - j[J["left_knee"]]
    shank /= np.linalg.norm(shank)
    assert shank[2] < -0.97 and abs(shank[1]) < 0.15, shank  # backwards (-z): the knee bends anatomically
    rest = model(*zeros()).joints[0].numpy()
    rest_shank = rest[J["left_ankle"]] - rest[J["left_knee"]]
    assert rest_shank[1] < -0.3 and abs(shank[0] - rest_shank[0] / np.linalg.norm(rest_shank)) < 1e-9  # about x only
    np.testing.assert_allclose(j[J["right_ankle"]], rest[J["right_ankle"]], atol=1e-9)  # other leg unmoved


def test_stature_range_plausible(model):
    betas = torch.zeros(3, 1, dtype=torch.float64)
    betas[:, 0] = torch.tensor([-2.0, 0.0, 2.0])
    s = model.stature(betas).numpy()
    assert 1.40 < s[0] < 1.60 and 1.62 < s[1] < 1.76 and 1.80 < s[2] < 2.00, s
    # Random betas ~ N(0, I) give adults, never children or giants.
    g = torch.Generator().manual_seed(0)
    r = model.stature(torch.randn(500, model.num_betas, generator=g, dtype=torch.float64)).numpy()
    assert 1.35 < r.min() and r.max() < 2.10 and r.std() > 0.05


def test_matches_smplx_layer(data, tmp_path):
    smplx = pytest.importorskip("smplx")
    from smplx.utils import Struct

    raw = read_npz(DEFAULT_MODEL_FILE)
    rng = np.random.default_rng(0)
    raw_pd = dict(
        raw, posedirs=(rng.normal(size=raw["posedirs"].shape) * 1e-3).astype(np.float32)
    )  # exercise pose correctives too
    for arrays in (raw, raw_pd):
        ref = smplx.SMPL(model_path=str(DEFAULT_MODEL_FILE), data_struct=Struct(**arrays), num_betas=10).double()
        from mvcap.body.loading import model_data_from_arrays

        ours = BodyModel(model_data_from_arrays(arrays, "x.npz"), dtype=torch.float64)
        g = torch.Generator().manual_seed(1)
        B = 3
        go, bp = (
            torch.randn(B, 3, generator=g, dtype=torch.float64) * 0.5,
            torch.randn(B, 23, 3, generator=g, dtype=torch.float64) * 0.5,
        )
        be, tr = (
            torch.randn(B, 10, generator=g, dtype=torch.float64),
            torch.randn(B, 3, generator=g, dtype=torch.float64),
        )
        r = ref(global_orient=go, body_pose=bp.reshape(B, 69), betas=be, transl=tr)
        o = ours(go, bp, be, tr)
        np.testing.assert_allclose(o.vertices.numpy(), r.vertices.detach().numpy(), atol=1e-5)
        np.testing.assert_allclose(o.joints.numpy(), r.joints[:, :24].detach().numpy(), atol=1e-5)


@pytest.mark.parametrize("name", sorted(KEYPOINT_SETS))
def test_every_keypoint_set_available_and_fast_path_equal(model, name):
    kset = get_keypoint_set(name)
    g = torch.Generator().manual_seed(2)
    go, bp = (
        torch.randn(2, 3, generator=g, dtype=torch.float64) * 0.3,
        torch.randn(2, 23, 3, generator=g, dtype=torch.float64) * 0.3,
    )
    be, tr = torch.randn(2, 10, generator=g, dtype=torch.float64), torch.randn(2, 3, generator=g, dtype=torch.float64)
    out = model(go, bp, be, tr, keypoint_set=kset)
    assert out.keypoints.shape == (2, len(kset), 3) and bool(out.keypoint_mask.all())
    fast = model.keypoints(go, bp, be, tr, kset)
    torch.testing.assert_close(fast, out.keypoints, atol=1e-10, rtol=0)
    reg = model.regressor(kset)
    assert len(reg.vertex_index) < model.num_vertices // 10  # the fast path reads few vertices


@pytest.mark.parametrize("name", ["coco17", "body25", "blazepose33", "halpe26", "body25b", "openpose_coco18"])
def test_keypoints_sit_where_they_belong_in_rest_pose(model, name):
    kset = get_keypoint_set(name)
    kp = model.keypoints(*zeros(), None, None, kset)[0].numpy()
    j = model.rest_joints(torch.zeros(1, 0, dtype=torch.float64))[0].numpy()
    for i, n in enumerate(kset.names):
        if n.startswith("left_"):
            assert kp[i, 0] > 0.0, n  # every left point on the body's left (+x)
            twin = kset.index("right_" + n[5:])
            np.testing.assert_allclose(kp[twin] * [-1, 1, 1], kp[i], atol=0.02)  # mirror-symmetric
        if n in ("left_hip", "left_knee", "left_ankle", "left_shoulder", "left_elbow", "left_wrist"):
            assert np.linalg.norm(kp[i] - j[J[n]]) < 0.08, n  # near the matching joint
    if kset.has("nose"):
        assert kp[kset.index("nose"), 1] > j[J["neck"], 1]
    for toe in ("left_big_toe", "left_foot_index"):
        if kset.has(toe):
            assert kp[kset.index(toe), 2] > j[J["left_ankle"], 2] + 0.08  # toes in front of the ankle
    if kset.has("left_heel"):
        assert kp[kset.index("left_heel"), 2] < j[J["left_ankle"], 2]


def test_official_smpl_topology_landmarks():
    from mvcap.body.regressors import SMPL_LANDMARK_VERTICES, build_regressor, smpl_topology_landmarks

    table = smpl_topology_landmarks()
    reg = build_regressor(table, "body25", 6890, 24)
    names = get_keypoint_set("body25").names
    vi = {
        n: reg.vertex_index[np.argmax(reg.vertex_weights[k])]
        for k, n in enumerate(names)
        if reg.vertex_weights[k].any()
    }
    assert vi["nose"] == 332 and vi["left_heel"] == 3387 and vi["right_big_toe"] == 6617 and vi["left_ear"] == 583
    assert SMPL_LANDMARK_VERTICES["right_eye"] == 6260 and reg.joint_weights[names.index("left_hip"), 1] == 1.0
    assert np.allclose(reg.joint_weights[names.index("neck"), [16, 17]], 0.5)  # derived from the shoulders
    blaze = build_regressor(table, "blazepose33", 6890, 24)
    bn = get_keypoint_set("blazepose33").names
    assert not blaze.available[bn.index("mouth_left")] and blaze.available[bn.index("left_index")]
