"""LBS layer on a tiny random SMPL-format model: gradients, rotation forms, batching, dtypes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.body.lbs import forward_kinematics, kinematic_levels
from mvcap.body.model import BodyModel, BodyModelData, rotations_to_matrices
from mvcap.skeletons import SMPL24_PARENTS
from mvcap.errors import MvcapInputError
from mvcap.rotations import axis_angle_to_matrix, matrix_to_rot6d


def tiny_data(V: int = 30, n: int = 4, seed: int = 0, posedirs: bool = True) -> BodyModelData:
    rng = np.random.default_rng(seed)
    w = rng.random((V, 24)) ** 4
    w /= w.sum(1, keepdims=True)
    jr = rng.random((24, V))
    jr /= jr.sum(1, keepdims=True)
    return BodyModelData(
        name="tiny",
        v_template=rng.normal(size=(V, 3)),
        shapedirs=rng.normal(size=(V, 3, n)) * 0.1,
        posedirs=rng.normal(size=(V, 3, 207)) * 0.01 if posedirs else None,
        J_regressor=jr,
        weights=w,
        parents=tuple(SMPL24_PARENTS),
        faces=np.array([[0, 1, 2], [2, 3, 0]]),
    )


def reference_lbs(d: BodyModelData, go, bp, betas, transl):
    """Independent float64 numpy implementation, one body at a time, joint by joint."""
    R = np.concatenate([go[None], bp])  # (24, 3) axis-angle
    Rm = axis_angle_to_matrix(torch.as_tensor(R, dtype=torch.float64)).numpy()
    n = betas.shape[0]
    v = d.v_template + d.shapedirs[..., :n] @ betas
    J = d.J_regressor @ v
    if d.posedirs is not None:
        v = v + d.posedirs @ (Rm[1:] - np.eye(3)).reshape(-1)
    G = np.zeros((24, 4, 4))
    for j, p in enumerate(d.parents):
        T = np.eye(4)
        T[:3, :3] = Rm[j]
        T[:3, 3] = J[j] - (J[p] if p >= 0 else 0)
        G[j] = T if p < 0 else G[p] @ T
    posed_J = G[:, :3, 3].copy()
    A = G.copy()
    A[:, :3, 3] -= np.einsum("jab,jb->ja", G[:, :3, :3], J)
    Tv = np.einsum("vj,jab->vab", d.weights, A)
    out = np.einsum("vab,vb->va", Tv[:, :3, :3], v) + Tv[:, :3, 3]
    return out + transl, posed_J + transl


def random_inputs(B, n, dtype=torch.float64, seed=1):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.randn(B, 3, generator=g, dtype=dtype) * 0.5,
        torch.randn(B, 23, 3, generator=g, dtype=dtype) * 0.5,
        torch.randn(B, n, generator=g, dtype=dtype),
        torch.randn(B, 3, generator=g, dtype=dtype),
    )


def test_matches_independent_reference_float64():
    d = tiny_data()
    m = BodyModel(d, dtype=torch.float64)
    go, bp, be, tr = random_inputs(3, 4)
    out = m(go, bp, be, tr)
    for b in range(3):
        v_ref, j_ref = reference_lbs(d, go[b].numpy(), bp[b].numpy(), be[b].numpy(), tr[b].numpy())
        np.testing.assert_allclose(out.vertices[b].numpy(), v_ref, atol=1e-10)
        np.testing.assert_allclose(out.joints[b].numpy(), j_ref, atol=1e-10)


def test_gradcheck_all_inputs():
    m = BodyModel(tiny_data(V=12, n=3), dtype=torch.float64)
    go, bp, be, tr = (t.requires_grad_() for t in random_inputs(2, 3))

    def f(go, bp, be, tr):
        out = m(go, bp, be, tr)
        return out.vertices, out.joints

    assert torch.autograd.gradcheck(f, (go, bp, be, tr), eps=1e-6, atol=1e-5)


def test_gradcheck_keypoints_path():
    d = tiny_data(V=12, n=3)
    from mvcap.body.regressors import LandmarkTable

    d = BodyModelData(
        **{
            **d.__dict__,
            "landmarks": LandmarkTable.from_dict({"nose": ({3: 0.5, 7: 0.5}, {}), "left_hip": ({}, {1: 1.0})}, 24),
        }
    )
    m = BodyModel(d, dtype=torch.float64)
    go, bp, be, tr = random_inputs(2, 3)
    with torch.inference_mode():  # the cached rows built here must still work with autograd later
        fast = m.keypoints(go, bp, be, tr, "coco")
    torch.testing.assert_close(fast, m(go, bp, be, tr, keypoint_set="coco17").keypoints, atol=1e-12, rtol=0)
    go, bp, be, tr = (t.requires_grad_() for t in (go, bp, be, tr))
    assert torch.autograd.gradcheck(lambda *a: m.keypoints(*a, "coco17"), (go, bp, be, tr), eps=1e-6, atol=1e-5)


def test_rotation_forms_agree_and_batch_is_independent():
    m = BodyModel(tiny_data(), dtype=torch.float64)
    go, bp, be, tr = random_inputs(4, 4)
    ref = m(go, bp, be, tr)
    go_m, bp_m = axis_angle_to_matrix(go), axis_angle_to_matrix(bp)
    for g, b in ((go_m, bp_m), (matrix_to_rot6d(go_m), matrix_to_rot6d(bp_m)), (go[:, None], bp.reshape(4, 69))):
        out = m(g, b, be, tr)
        torch.testing.assert_close(out.vertices, ref.vertices, atol=1e-10, rtol=0)
    one = m(go[2:3], bp[2:3], be[2:3], tr[2:3])
    torch.testing.assert_close(one.vertices[0], ref.vertices[2], atol=1e-12, rtol=0)


def test_rest_pose_is_template_and_fewer_betas_allowed():
    d = tiny_data(posedirs=True)
    m = BodyModel(d, dtype=torch.float64)
    z = torch.zeros(2, 23, 3, dtype=torch.float64)
    out = m(
        torch.zeros(2, 3, dtype=torch.float64), z, None, torch.tensor([[1.0, 2, 3], [0, 0, 0]], dtype=torch.float64)
    )
    np.testing.assert_allclose(out.vertices[1].numpy(), d.v_template, atol=1e-12)
    np.testing.assert_allclose(out.vertices[0].numpy(), d.v_template + [1, 2, 3], atol=1e-12)
    two = m(torch.zeros(1, 3), torch.zeros(1, 23, 3), torch.tensor([[0.5, -1.0]]))
    expect = d.v_template + d.shapedirs[..., :2] @ np.array([0.5, -1.0])
    np.testing.assert_allclose(two.vertices[0].numpy(), expect, atol=1e-12)


def test_float32_close_to_float64():
    d = tiny_data()
    go, bp, be, tr = random_inputs(2, 4)
    v64 = BodyModel(d, dtype=torch.float64)(go, bp, be, tr).vertices
    v32 = BodyModel(d)(go.float(), bp.float(), be.float(), tr.float()).vertices
    assert v32.dtype == torch.float32
    np.testing.assert_allclose(v32.numpy(), v64.numpy(), atol=1e-5)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    d = tiny_data()
    go, bp, be, tr = random_inputs(2, 4, dtype=torch.float32)
    cpu = BodyModel(d)(go, bp, be, tr, keypoint_set="smpl24")
    gpu = BodyModel(d).to("cuda")(go.cuda(), bp.cuda(), be.cuda(), tr.cuda(), keypoint_set="smpl24")
    np.testing.assert_allclose(gpu.vertices.cpu().numpy(), cpu.vertices.numpy(), atol=1e-5)


def test_bad_shapes_raise_input_error():
    m = BodyModel(tiny_data())
    with pytest.raises(MvcapInputError, match=r"body_pose: expected .* got shape \(2, 22, 3\)"):
        m(torch.zeros(2, 3), torch.zeros(2, 22, 3))
    with pytest.raises(MvcapInputError, match="betas"):
        m(torch.zeros(2, 3), torch.zeros(2, 23, 3), torch.zeros(2, 9))
    with pytest.raises(MvcapInputError, match="batch size"):
        m(torch.zeros(2, 3), torch.zeros(3, 23, 3))
    with pytest.raises(MvcapInputError, match="global_orient"):
        rotations_to_matrices(torch.zeros(2, 4), 1, "global_orient")


def test_kinematic_levels_and_fk_translation():
    levels = kinematic_levels(SMPL24_PARENTS)
    assert levels[0] == [0] and sorted(sum(levels, [])) == list(range(24))
    with pytest.raises(ValueError):
        kinematic_levels([-1, 2, 0])
    J = torch.randn(1, 24, 3, dtype=torch.float64)
    R = torch.eye(3, dtype=torch.float64).expand(1, 24, 3, 3)
    posed, T = forward_kinematics(R, J, SMPL24_PARENTS)
    torch.testing.assert_close(posed, J)
    torch.testing.assert_close(T[..., 3], torch.zeros(1, 24, 3, dtype=torch.float64))
