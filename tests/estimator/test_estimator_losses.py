"""Estimator losses: known answers and a gradient through the body model."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvcap.body import BodyModel
from mvcap.synth.rigs import ring_rig
from mvcap.synth.keypoints import walking_body
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.canonical import estimate_canonical_frame
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import heatmap_inputs
from mvcap.estimator.losses import (
    LossTargets,
    estimator_loss,
    keypoints_3d_loss,
    parameter_loss,
    prior_loss,
    reprojection_loss,
)
from mvcap.estimator.network import VolumetricEstimator

DT = torch.float64


def test_keypoints_3d_loss_known_answer_and_missing_points():
    target = torch.zeros(1, 3, 3, dtype=DT)
    pred = target + torch.tensor([0.03, 0.04, 0.0], dtype=DT)
    assert float(keypoints_3d_loss(pred, target)) == pytest.approx(0.05)
    target[0, 1] = float("nan")
    pred2 = pred.clone()
    pred2[0, 1] += 10.0
    assert float(keypoints_3d_loss(pred2, target)) == pytest.approx(0.05)


def test_reprojection_loss_is_zero_at_the_truth_and_counts_pixels_over_focal():
    rig = ring_rig(3, size=(640, 480), f=500.0)
    cams = CameraBatch.from_cameras(rig, dtype=DT)
    X = np.array([[0.0, 0.1, 1.2], [0.2, -0.1, 0.5]])
    kp = np.stack([np.concatenate([c.project(X), np.ones((2, 1))], 1) for c in rig])[None]
    kp_t = torch.tensor(kp)
    pts = torch.tensor(X)[None].requires_grad_(True)
    assert float(reprojection_loss(pts, kp_t, cams).detach()) == pytest.approx(0.0, abs=1e-9)
    shifted = kp_t.clone()
    shifted[..., 0] += 5.0  # 5 px everywhere -> 5 / fx
    loss = reprojection_loss(pts, shifted, cams)
    assert float(loss.detach()) == pytest.approx(5.0 / 500.0, rel=1e-6)
    loss.backward()
    assert float(pts.grad.abs().sum()) > 0
    garbage = shifted.clone()
    garbage[0, 2, :, :2] = 1e6  # view 2 is dropped: its garbage does not count
    valid = torch.tensor([[True, True, False]])
    assert float(reprojection_loss(pts, garbage, cams, valid).detach()) == pytest.approx(5.0 / 500.0, rel=1e-6)


def test_parameter_and_prior_losses():
    R = torch.eye(3, dtype=DT).expand(2, 23, 3, 3)
    go = torch.eye(3, dtype=DT).expand(2, 3, 3)
    b = torch.zeros(2, 10, dtype=DT)
    assert float(parameter_loss(R, go, b, R, go, b)) == 0.0
    assert float(parameter_loss(R, go, b + 1.0, R, go, b)) == pytest.approx(1.0)
    p0 = prior_loss(R.float(), b.float())
    p1 = prior_loss(R.float(), b.float() + 1.0)
    assert torch.isfinite(p0) and float(p1 - p0) == pytest.approx(10.0, rel=1e-5)


def test_estimator_loss_through_the_body_model_reaches_every_stage():
    torch.manual_seed(0)
    body = BodyModel.load()
    rig = ring_rig(4, size=(640, 480), f=500.0)
    B = 2
    kp3 = walking_body(B)
    kp2 = np.stack([np.concatenate([c.project(kp3), np.full((B, 33, 1), 0.9)], -1) for c in rig], 1)
    cams = CameraBatch.from_cameras(rig, B)
    kp2_t = torch.tensor(kp2, dtype=torch.float32)
    heat, crop_cams, present = heatmap_inputs(kp2_t, cams, (640, 480))
    cfg = EstimatorConfig(
        encoder2d_widths=(8, 16), feature_channels=8, encoder3d_widths=(8, 8, 16), regressor_hidden=64
    )
    net = VolumetricEstimator(cfg)
    net.set_rest_pelvis_from_body_model(body)
    M = torch.tensor(estimate_canonical_frame(rig).world_to_canonical, dtype=torch.float32)
    pelvis = torch.tensor(kp3[:, [23, 24]].mean(1), dtype=torch.float32)
    out = net(heat, crop_cams, pelvis, M, view_valid=present)
    posed = body(out.global_orient, out.body_pose, out.betas, out.transl, keypoint_set="blazepose33")
    # the body's pelvis lands where the network put it: transl is consistent with the rest pelvis
    torch.testing.assert_close(posed.joints[:, 0], out.pelvis, atol=1e-5, rtol=0)
    targets = LossTargets(
        keypoints3d=torch.tensor(kp3, dtype=torch.float32), keypoints2d=kp2_t, cameras=cams, view_valid=present
    )
    terms = estimator_loss(out, posed.joints, posed.keypoints, targets)
    assert set(terms) == {"keypoints3d", "reprojection", "prior", "total"}
    terms["total"].backward()
    for name in ("e2d.stem.0.weight", "g.weight", "e3d.body.0.conv1.weight", "regressor.fc1.weight"):
        grad = dict(net.named_parameters())[name].grad
        assert grad is not None and float(grad.abs().sum()) > 0, name
