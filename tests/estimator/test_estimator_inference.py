"""Estimator weights files (header, errors) and estimate_sequence (shapes, world frame)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.synth.rigs import ring_rig
from mvcap.skeletons import SMPL24, get_keypoint_set
from mvcap.synth.keypoints import project_detections, walking_body
from mvcap.errors import MvcapInputError
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.canonical import estimate_canonical_frame
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import heatmap_inputs
from mvcap.estimator.inference import InferenceSettings, estimate_sequence
from mvcap.estimator.network import VolumetricEstimator
from mvcap.estimator.weights import (
    FORMAT,
    FORMAT_VERSION,
    export_weights,
    load_estimator,
    save_estimator,
    weights_header,
)
from mvcap.rotations import axis_angle_to_matrix_np
from mvcap.geometry.triangulation import triangulate_sequence

SMALL = dict(encoder2d_widths=(4, 8), feature_channels=4, volume_size=8, encoder3d_widths=(4, 8), regressor_hidden=32)


@pytest.fixture(scope="module")
def weights(tmp_path_factory, body_model):
    torch.manual_seed(0)
    config = EstimatorConfig(**SMALL)
    net = VolumetricEstimator(config)
    net.set_rest_pelvis_from_body_model(body_model)
    path = tmp_path_factory.mktemp("weights") / "est.pt"
    save_estimator(path, net, config, step=7)
    return path, net.eval(), config


@pytest.fixture(scope="module")
def scene():
    rig = ring_rig(4, size=(640, 480), f=500.0)
    points = walking_body(5, seed=1)
    dets = project_detections(rig, points)
    return rig, points, dets, triangulate_sequence(rig, dets)


def test_save_load_roundtrip(weights):
    path, net, config = weights
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == FORMAT and raw["format_version"] == FORMAT_VERSION and raw["step"] == 7
    assert raw["mode"] == "heatmaps" and raw["keypoint_set"] == "blazepose33" and raw["estimator"] == config.to_dict()
    loaded, cfg = load_estimator(path, keypoint_set="blazepose33", mode="heatmaps")
    assert cfg == config and not loaded.training
    for k, v in net.state_dict().items():
        assert torch.equal(loaded.state_dict()[k], v), k


def test_export_strips_training_state(tmp_path, weights):
    path, net, config = weights
    ckpt = tmp_path / "last.pt"
    torch.save(
        {**weights_header(config), "model": net.state_dict(), "step": 3, "optimizer": {"state": {}}, "config": {}}, ckpt
    )
    out = export_weights(ckpt, tmp_path / "shipped.pt")
    data = torch.load(out, weights_only=True)
    assert "optimizer" not in data and data["step"] == 3
    assert load_estimator(out)[1] == config


def test_load_errors(tmp_path, weights):
    path, net, config = weights
    with pytest.raises(MvcapInputError, match="no such estimator weights file"):
        load_estimator(tmp_path / "missing.pt")
    cut = tmp_path / "cut.pt"
    cut.write_bytes(path.read_bytes()[:200])
    with pytest.raises(MvcapInputError, match="damaged"):
        load_estimator(cut)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file at all")
    with pytest.raises(MvcapInputError, match="junk.pt"):
        load_estimator(junk)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": net.state_dict()}, foreign)
    with pytest.raises(MvcapInputError, match="not an mvcap estimator weights file"):
        load_estimator(foreign)
    future = tmp_path / "future.pt"
    torch.save({**weights_header(config), "format_version": FORMAT_VERSION + 1, "model": net.state_dict()}, future)
    with pytest.raises(MvcapInputError, match="format version"):
        load_estimator(future)
    with pytest.raises(MvcapInputError, match=r"trained on keypoint set\(s\) blazepose33.*'coco17'"):
        load_estimator(path, keypoint_set="coco17")
    with pytest.raises(MvcapInputError, match="mode 'heatmaps', not 'rgb'"):
        load_estimator(path, mode="rgb")
    rgb = tmp_path / "rgb.pt"
    torch.save({**weights_header(EstimatorConfig(mode="rgb", **SMALL)), "model": {}}, rgb)
    with pytest.raises(MvcapInputError, match="mode 'rgb', not 'heatmaps'"):
        load_estimator(rgb, mode="heatmaps")
    mismatch = tmp_path / "mismatch.pt"
    torch.save(
        {**weights_header(EstimatorConfig(**{**SMALL, "regressor_hidden": 16})), "model": net.state_dict()}, mismatch
    )
    with pytest.raises(MvcapInputError, match="do not fit the network"):
        load_estimator(mismatch)


def test_estimate_sequence_shapes_and_world_frame(weights, scene, body_model):
    path, _, _ = weights
    net, config = load_estimator(path)
    rig, points, dets, tri = scene
    T = tri.n_frames
    assert tri.pelvis_valid.all()
    estimate = estimate_sequence(net, config, rig, dets, tri, InferenceSettings(batch_size=2))
    params = estimate.params
    assert estimate.joint_sigma.shape == (T, 24) and (estimate.joint_sigma > 0).all()
    np.testing.assert_allclose(estimate.centres, tri.pelvis)  # a clean pelvis is the centre as it is
    assert params.global_orient.shape == (T, 3) and params.body_pose.shape == (T, 23, 3)
    assert params.betas.shape == (10,) and params.transl.shape == (T, 3)
    assert all(np.isfinite(a).all() for a in (params.global_orient, params.body_pose, params.betas, params.transl))

    # frame 2 by hand: one forward pass on that frame, pelvis-centred, canonical frame of the sequence
    t = 2
    kp2 = torch.tensor(np.stack([dets[n].keypoints[t] for n in rig.names])[None], dtype=torch.float32)
    cams = CameraBatch.from_cameras(list(rig), 1)
    heat, crop_cams, present = heatmap_inputs(kp2, cams, rig[0].size)
    fr = estimate_canonical_frame(list(rig), tri.keypoints3d, get_keypoint_set(tri.keypoint_set))
    with torch.no_grad():
        out = net(
            heat,
            crop_cams,
            torch.tensor(tri.pelvis[t : t + 1], dtype=torch.float32),
            torch.tensor(fr.world_to_canonical, dtype=torch.float32),
            present,
            kp2[..., 2].mean(-1),
        )
    R = axis_angle_to_matrix_np(params.global_orient[t])
    np.testing.assert_allclose(R, out.global_orient[0].double().numpy(), atol=1e-4)
    np.testing.assert_allclose(
        axis_angle_to_matrix_np(params.body_pose[t]), out.body_pose[0].double().numpy(), atol=1e-4
    )
    # the returned world parameters put the SMPL pelvis where the network put it (world frame, metres)
    go, bp = (torch.tensor(a[None], dtype=body_model.dtype) for a in (params.global_orient[t], params.body_pose[t]))
    beta, tr = (
        torch.tensor(params.betas[None], dtype=body_model.dtype),
        torch.tensor(params.transl[t : t + 1], dtype=body_model.dtype),
    )
    with torch.no_grad():
        pelvis = body_model.keypoints(go, bp, beta, tr, SMPL24)[0, 0].double().numpy()
    np.testing.assert_allclose(pelvis, out.pelvis[0].double().numpy(), atol=1e-4)
    # the batch size does not change the answer
    again = estimate_sequence(net, config, rig, dets, tri, InferenceSettings(batch_size=5)).params
    np.testing.assert_allclose(again.body_pose, params.body_pose, atol=1e-5)
    # some frames only (issue 29): the same estimate there, NaN elsewhere, the mask returned
    frames = np.isin(np.arange(T), [1, T - 1])
    part = estimate_sequence(net, config, rig, dets, tri, InferenceSettings(batch_size=5), frames)
    np.testing.assert_array_equal(part.estimated, frames)
    np.testing.assert_allclose(part.params.body_pose[frames], params.body_pose[frames], atol=1e-5)
    np.testing.assert_allclose(part.joint_sigma[frames], estimate.joint_sigma[frames], atol=1e-5)
    assert np.isnan(part.params.body_pose[~frames]).all() and np.isnan(part.params.transl[~frames]).all()
    assert np.isnan(part.joint_sigma[~frames]).all() and np.isfinite(part.params.betas).all()
    assert estimate.estimated.all()


def test_estimate_sequence_errors(weights, scene):
    import dataclasses

    path, _, _ = weights
    net, config = load_estimator(path)
    rig, points, dets, tri = scene
    with pytest.raises(MvcapInputError, match=r"keypoint set\(s\) blazepose33.*'coco17'"):
        estimate_sequence(net, config, rig, dets, dataclasses.replace(tri, keypoint_set="coco17"))
    with pytest.raises(MvcapInputError, match="no detections for camera"):
        estimate_sequence(net, config, rig, {k: v for k, v in list(dets.items())[1:]}, tri)
    with pytest.raises(MvcapInputError, match="mode is 'rgb'"):
        estimate_sequence(net, dataclasses.replace(config, mode="rgb"), rig, dets, tri)
    none = dataclasses.replace(tri, pelvis_valid=np.zeros(tri.n_frames, bool))
    with pytest.raises(MvcapInputError, match="no frame has a triangulated pelvis"):
        estimate_sequence(net, config, rig, dets, none)
    with pytest.raises(MvcapInputError, match="batch_size"):
        estimate_sequence(net, config, rig, dets, tri, InferenceSettings(batch_size=0))
    for frames in (np.zeros(tri.n_frames, bool), np.ones(tri.n_frames + 1, bool)):
        with pytest.raises(MvcapInputError, match="frames must be a"):
            estimate_sequence(net, config, rig, dets, tri, InferenceSettings(), frames)


def test_frames_without_pelvis_take_their_neighbours_centre(weights, scene):
    import dataclasses

    path, _, _ = weights
    net, config = load_estimator(path)
    rig, points, dets, tri = scene
    valid = tri.pelvis_valid.copy()
    valid[:2] = False
    pelvis = tri.pelvis.copy()
    pelvis[:2] = np.nan
    params = estimate_sequence(
        net, config, rig, dets, dataclasses.replace(tri, pelvis=pelvis, pelvis_valid=valid)
    ).params
    assert np.isfinite(params.transl).all()
    full = estimate_sequence(net, config, rig, dets, tri).params
    np.testing.assert_allclose(params.body_pose[2:], full.body_pose[2:], atol=1e-5)
    # frames 0 and 1 are cut around frame 2's pelvis: the same cuboid, their own detections
    assert np.linalg.norm(params.transl[0] - params.transl[2]) < np.linalg.norm(full.transl[0] - full.transl[2]) + 0.5


def test_default_weights():
    from mvcap.estimator.weights import DEFAULT_WEIGHTS, resolve_weights

    if not DEFAULT_WEIGHTS.is_file():
        with pytest.raises(MvcapInputError, match="ships no trained weights"):
            load_estimator("default")
        return
    assert resolve_weights("default") == DEFAULT_WEIGHTS
    net, config = load_estimator("default", keypoint_set="blazepose33", mode="heatmaps")
    assert config.mode == "heatmaps" and not net.training
    assert float(net.rest_pelvis.abs().sum()) > 0  # the body model's rest pelvis came with the weights


@pytest.mark.parametrize("motion", ["squat", "gait"])
def test_shipped_weights_estimate_a_capture(body_model, motion):
    """The shipped weights, run as `mvcap run --estimator default` runs them, land near the true body
    on a synthetic 4-camera capture with 2 px detector noise, in a +z-up world."""
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.eval.metrics import joint_errors

    rig = ring_rig(4, size=(1280, 720), f=900.0)
    cap = make_capture(body_model, rig, 12, motion=motion, noise=DetectorNoise(px=2.0), seed=3)
    tri = triangulate_sequence(rig, cap.detections)
    net, config = load_estimator("default")
    params = estimate_sequence(net, config, rig, cap.detections, tri, InferenceSettings(batch_size=6)).params
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    T = params.transl.shape[0]
    joints = body_model(
        f(params.global_orient), f(params.body_pose), f(np.repeat(params.betas[None], T, 0)), f(params.transl)
    ).joints
    mpjpe = joint_errors(joints.double().numpy(), cap.joints).mean() * 1000
    assert mpjpe < 60.0, mpjpe  # measured 29 (squat) and 30 mm (gait) with the shipped weights


def test_robust_centres_replace_outliers_and_fill_gaps():
    from mvcap.estimator.inference import robust_centres

    T = 30
    truth = np.stack([np.linspace(0, 1.5, T), 0.05 * np.sin(np.arange(T) / 5), np.full(T, 0.9)], 1)  # metres
    pelvis, valid = truth.copy(), np.ones(T, bool)
    pelvis[7] += [0.0, 0.4, 0.0]  # a hip mis-triangulated in one frame
    valid[15:19] = False  # a gap
    pelvis[15:19] = np.nan
    valid[0] = False  # and the first frame
    pelvis[0] = np.nan
    got = robust_centres(pelvis, valid)
    assert np.isfinite(got).all()
    assert np.linalg.norm(got[7] - truth[7]) < 0.06  # the outlier replaced by its neighbours' median
    assert np.abs(got[15:19] - truth[15:19]).max() < 0.06  # the gap interpolated
    np.testing.assert_allclose(got[0], got[1])  # the end takes the nearest
    np.testing.assert_allclose(got[20:], truth[20:])  # clean frames as they are
