"""The full estimator network: shapes, world frames, modes, config."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.synth.rigs import ring_rig
from mvcap.synth.keypoints import walking_body
from mvcap.errors import MvcapInputError
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.canonical import estimate_canonical_frame
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import heatmap_inputs
from mvcap.estimator.network import VolumetricEstimator
from mvcap.rotations import axis_angle_to_matrix_np

SMALL = dict(encoder2d_widths=(8, 16), feature_channels=8, encoder3d_widths=(8, 8, 16), regressor_hidden=64)


def _inputs(rig, B=2, seed=0):
    """Heatmaps + crop cameras + pelvis for B frames of the synthetic walker."""
    kp3 = walking_body(B, seed=seed)  # (B, 33, 3) world, +z up
    kp2 = np.stack([np.concatenate([c.project(kp3), np.full((B, 33, 1), 0.9)], -1) for c in rig], 1)  # (B, V, 33, 3)
    cams = CameraBatch.from_cameras(rig, B)
    heat, crop_cams, present = heatmap_inputs(torch.tensor(kp2, dtype=torch.float32), cams, rig[0].size)
    pelvis = torch.tensor(kp3[:, [23, 24]].mean(1), dtype=torch.float32)
    return heat, crop_cams, pelvis, present


def test_forward_shapes_batch2_4views():
    torch.manual_seed(0)
    rig = ring_rig(4, size=(640, 480), f=500.0)
    net = VolumetricEstimator(EstimatorConfig(**SMALL)).eval()
    heat, cams, pelvis, present = _inputs(rig)
    fr = estimate_canonical_frame(rig)
    with torch.no_grad():
        out = net(heat, cams, pelvis, torch.tensor(fr.world_to_canonical, dtype=torch.float32), view_valid=present)
    assert out.body_pose.shape == (2, 23, 3, 3)
    assert out.global_orient.shape == (2, 3, 3)
    assert out.betas.shape == (2, 10) and out.pelvis.shape == (2, 3) and out.transl.shape == (2, 3)
    assert out.poses_axis_angle().shape == (2, 72)
    assert len(out.thetas) == 3 and out.thetas[0].shape == (2, 23 * 6 + 6 + 10 + 3)
    assert out.coverage.shape == (2, 16, 16, 16) and int(out.coverage.max()) == 4
    assert torch.isfinite(out.transl).all() and torch.isfinite(out.body_pose).all()
    # the untrained network starts at the mean pose, upright in the canonical frame (+z up here)
    up_body = out.global_orient[:, :, 1]  # SMPL's +y in the world
    torch.testing.assert_close(up_body, torch.tensor([[0.0, 0.0, 1.0]]).expand(2, 3), atol=0.05, rtol=0)
    # gradients reach the 2D encoder through the back-projection
    net.train()
    out = net(heat, cams, pelvis, torch.tensor(fr.world_to_canonical, dtype=torch.float32))
    (out.pelvis.sum() + out.body_pose.sum()).backward()
    assert net.e2d.stem[0].weight.grad is not None and float(net.e2d.stem[0].weight.grad.abs().sum()) > 0


def test_rotated_world_gives_results_in_that_world():
    torch.manual_seed(1)
    rig = list(ring_rig(4, size=(640, 480), f=500.0))
    Q = axis_angle_to_matrix_np(np.array([0.9, -1.7, 0.4]))
    offset = np.array([3.0, -1.0, 2.0])
    rotated = [c.with_(R=c.R @ Q.T, t=c.t - c.R @ Q.T @ offset) for c in rig]
    net = VolumetricEstimator(EstimatorConfig(**SMALL)).eval()
    net.set_rest_pelvis(torch.tensor([0.0, -0.22, 0.03]), torch.randn(3, 10) * 0.01)
    with torch.no_grad():
        net.regressor.out.bias.normal_(0, 0.05)  # a non-trivial estimate
    heat, cams, pelvis, present = _inputs(rig)
    cams_r = CameraBatch.from_cameras(rotated, 2).with_K(cams.K)  # same images and crops, rotated world
    Qt = torch.tensor(Q, dtype=torch.float32)
    pelvis_r = pelvis @ Qt.T + torch.tensor(offset, dtype=torch.float32)
    fa = estimate_canonical_frame(rig, snap=False)
    fb = estimate_canonical_frame(rotated, snap=False)
    with torch.no_grad():
        a = net(heat, cams, pelvis, torch.tensor(fa.world_to_canonical, dtype=torch.float32))
        b = net(heat, cams_r, pelvis_r, torch.tensor(fb.world_to_canonical, dtype=torch.float32))
    torch.testing.assert_close(b.pelvis, a.pelvis @ Qt.T + torch.tensor(offset, dtype=torch.float32), atol=2e-4, rtol=0)
    torch.testing.assert_close(b.global_orient, Qt @ a.global_orient, atol=2e-4, rtol=0)
    torch.testing.assert_close(b.body_pose, a.body_pose, atol=2e-4, rtol=0)
    torch.testing.assert_close(b.betas, a.betas, atol=2e-4, rtol=0)
    rest = net.rest_pelvis + b.betas @ net.rest_pelvis_dirs.T
    torch.testing.assert_close(b.transl, b.pelvis - rest)  # transl is in the rotated world
    assert float((b.transl - a.transl).abs().max()) > 0.5


def test_yaw_alignment_needs_a_yaw():
    rig = ring_rig(4, size=(640, 480), f=500.0)
    net = VolumetricEstimator(EstimatorConfig(align_yaw=True, **SMALL)).eval()
    heat, cams, pelvis, _ = _inputs(rig)
    M = torch.tensor(estimate_canonical_frame(rig).world_to_canonical, dtype=torch.float32)
    with pytest.raises(MvcapInputError, match="yaw"):
        net(heat, cams, pelvis, M)
    with torch.no_grad():
        out = net(heat, cams, pelvis, M, yaw=torch.tensor([0.3, -1.0]))
    # the cuboid's x axis turns about up (+z) by the yaw
    x_axis = out.cuboid_to_world[0, :, 0]
    assert float(x_axis[2]) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("aggregation", ["mean", "confidence"])
def test_aggregation_options(aggregation):
    rig = ring_rig(4, size=(640, 480), f=500.0)
    net = VolumetricEstimator(EstimatorConfig(aggregation=aggregation, **SMALL)).eval()
    heat, cams, pelvis, present = _inputs(rig)
    M = torch.tensor(estimate_canonical_frame(rig).world_to_canonical, dtype=torch.float32)
    conf = heat.flatten(2).amax(-1) if aggregation == "confidence" else None
    with torch.no_grad():
        out = net(heat, cams, pelvis, M, view_valid=present, view_confidence=conf)
    assert torch.isfinite(out.pelvis).all()


def test_rgb_mode_resnet50_shapes():
    torch.manual_seed(0)
    net = VolumetricEstimator(
        EstimatorConfig(mode="rgb", feature_channels=8, encoder3d_widths=(8, 8, 16), regressor_hidden=64)
    ).eval()
    assert sum(p.numel() for p in net.e2d.parameters()) == 23_508_032  # torchvision's resnet50 minus fc
    rig = list(ring_rig(2, size=(640, 480), f=500.0))
    cams = CameraBatch.from_cameras(rig, 1)
    boxes = torch.tensor([[[200.0, 120.0, 440.0, 360.0], [180.0, 100.0, 460.0, 380.0]]])
    crop_cams = cams.cropped(boxes, (224, 224))
    images = torch.rand(1, 2, 3, 224, 224)
    with torch.no_grad():
        feats = net.features(images)
        out = net(
            images,
            crop_cams,
            torch.tensor([[0.0, 0.0, 1.0]]),
            torch.eye(3)[[0, 2, 1]] * torch.tensor([1.0, 1.0, -1.0])[:, None],
        )
    assert feats.shape == (1, 2, 8, 7, 7)
    assert out.body_pose.shape == (1, 23, 3, 3) and out.transl.shape == (1, 3)


def test_config_rejects_unknown_keys_and_bad_values():
    with pytest.raises(MvcapInputError, match="volume_aggregation_method"):
        EstimatorConfig.from_dict({"volume_aggregation_method": "mean"})
    with pytest.raises(MvcapInputError, match="aggregation"):
        EstimatorConfig(aggregation="max")
    with pytest.raises(MvcapInputError, match="volume_size"):
        EstimatorConfig(volume_size=12)
    with pytest.raises(MvcapInputError, match="encoder3d_widths"):
        EstimatorConfig(encoder3d_widths=(8, 8))
    cfg = EstimatorConfig.from_dict({"aggregation": "mean", "encoder3d_widths": [8, 16, 32]})
    assert cfg.encoder3d_widths == (8, 16, 32)
    assert EstimatorConfig.from_dict(cfg.to_dict()) == cfg
