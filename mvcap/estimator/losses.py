"""Training losses of the estimator (Shin & Halilaj, section 3.3).

* L3D: 3D joints / keypoints against ground truth, metres (mean Euclidean distance).
* L2D: reprojection of the predicted keypoints in every view, distortion
  included, against the 2D detections (confidence-weighted), in units of the
  focal length (pixels / fx, about radians) so rigs of any resolution weigh alike.
* LΘ: the parameters against ground truth when it exists (rotation matrices,
  so the loss is continuous; plus betas).
* Otherwise the priors: the body model's pose prior plus ||β||².

All functions return scalar tensors and are differentiable in the predictions.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mvcap.errors import MvcapInputError, check_shape
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.network import EstimatorOutput
from mvcap.rotations import matrix_to_axis_angle


def _weighted_mean(x: torch.Tensor, w: torch.Tensor | None) -> torch.Tensor:
    if w is None:
        return x.mean()
    w = w.to(x.dtype)
    return (x * w).sum() / w.sum().clamp_min(1e-9)


def keypoints_3d_loss(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
    """L3D: pred, target (B, J, 3) metres, same frame; weight (B, J) (0 = missing). Mean distance, metres."""
    check_shape("pred", pred, (None, None, 3))
    check_shape("target", target, tuple(pred.shape))
    ok = torch.isfinite(target).all(-1)
    w = ok.to(pred.dtype) if weight is None else weight.to(pred.dtype) * ok
    d = torch.linalg.norm(pred - torch.where(ok[..., None], target, pred.detach()), dim=-1)
    return _weighted_mean(d, w)


def reprojection_loss(
    points: torch.Tensor,
    keypoints2d: torch.Tensor,
    cameras: CameraBatch,
    view_valid: torch.Tensor | None = None,
) -> torch.Tensor:
    """L2D: sum over views of the reprojection error, as a confidence-weighted mean.

    points: (B, J, 3) predicted keypoints, world frame, metres.
    keypoints2d: (B, V, J, 3) u, v pixels of ``cameras``' K + confidence (NaN = not seen).
    cameras: the B x V cameras of the detections (image or crop K).
    view_valid: (B, V) bool, views to use.
    Returns the mean of ``||uv_pred - uv|| / fx`` weighted by confidence; points
    behind a camera or outside its lens model's valid radius do not count.
    """
    check_shape("points", points, (cameras.batch_size, None, 3))
    check_shape("keypoints2d", keypoints2d, (cameras.batch_size, cameras.num_views, points.shape[1], 3))
    uv, valid = cameras.project(points)  # (B, V, J, 2), (B, V, J)
    obs = keypoints2d.to(uv.dtype)
    conf = obs[..., 2]
    ok = torch.isfinite(obs).all(-1) & valid & (conf > 0)
    if view_valid is not None:
        ok = ok & view_valid.bool()[..., None]
    target = torch.where(ok[..., None], obs[..., :2], uv.detach())
    err = torch.linalg.norm(uv - target, dim=-1) / cameras.K[..., 0, 0][..., None]
    return _weighted_mean(err, torch.where(ok, conf, torch.zeros_like(conf)))


def parameter_loss(
    body_pose: torch.Tensor,
    global_orient: torch.Tensor,
    betas: torch.Tensor,
    target_body_pose: torch.Tensor,
    target_global_orient: torch.Tensor,
    target_betas: torch.Tensor,
) -> torch.Tensor:
    """LΘ: mean squared error of rotation matrices (body pose (B, 23, 3, 3), global
    orientation (B, 3, 3), same world frame) plus of betas (B, n)."""
    check_shape("target_body_pose", target_body_pose, tuple(body_pose.shape))
    check_shape("target_global_orient", target_global_orient, tuple(global_orient.shape))
    check_shape("target_betas", target_betas, tuple(betas.shape))
    rot = ((body_pose - target_body_pose) ** 2).mean() + ((global_orient - target_global_orient) ** 2).mean()
    return rot + ((betas - target_betas) ** 2).mean()


def prior_loss(
    body_pose: torch.Tensor, betas: torch.Tensor, pose_prior: torch.nn.Module | None = None, shape_weight: float = 1.0
) -> torch.Tensor:
    """Priors when no parameters are known: mean over B of pose_prior(θ) + shape_weight ||β||².

    body_pose: (B, 23, 3, 3); betas: (B, n). pose_prior: a module mapping (B, 23, 3)
    axis-angle to (B,) (mvcap.body.priors; None loads its default).
    """
    from mvcap.body.priors import load_pose_prior, shape_prior

    prior = load_pose_prior() if pose_prior is None else pose_prior
    prior = prior.to(body_pose.device)
    aa = matrix_to_axis_angle(body_pose)
    return prior(aa).mean() + shape_weight * shape_prior(betas).mean()


@dataclass(frozen=True)
class LossWeights:
    """Weights of the terms of :func:`estimator_loss` (0 switches a term off)."""

    keypoints3d: float = 1.0
    joints3d: float = 1.0
    reprojection: float = 1.0
    params: float = 1.0
    pose_prior: float = 1e-3
    shape_prior: float = 1e-3
    uncertainty: float = 0.01


@dataclass
class LossTargets:
    """What a training sample knows (None = unknown).

    joints3d: (B, 24, 3) world metres; keypoints3d: (B, K, 3) world metres (NaN = missing).
    keypoints2d: (B, V, K, 3) pixels of ``cameras`` + confidence; cameras: their CameraBatch.
    body_pose (B, 23, 3, 3), global_orient (B, 3, 3) world frame, betas (B, n).
    view_valid: (B, V) bool.
    """

    joints3d: torch.Tensor | None = None
    keypoints3d: torch.Tensor | None = None
    keypoints2d: torch.Tensor | None = None
    cameras: CameraBatch | None = None
    body_pose: torch.Tensor | None = None
    global_orient: torch.Tensor | None = None
    betas: torch.Tensor | None = None
    view_valid: torch.Tensor | None = None


def estimator_loss(
    estimate: EstimatorOutput,
    joints3d: torch.Tensor,
    keypoints3d: torch.Tensor,
    targets: LossTargets,
    weights: LossWeights = LossWeights(),
    pose_prior: torch.nn.Module | None = None,
) -> dict[str, torch.Tensor]:
    """The sum of the terms that the targets allow: {"total", and each term used}.

    estimate: the network's output: body_pose (B, 23, 3, 3), global_orient (B, 3, 3) world, betas (B, n), and
    joint_sigma (B, 24) its expected joint errors, metres (None: no uncertainty term);
    joints3d (B, 24, 3), keypoints3d (B, K, 3) world metres: the body model posed with it.
    LΘ is used when the targets have parameters, the priors otherwise.
    With the target joints, joint_sigma gets the Laplace negative log-likelihood of the (detached) errors, which
    trains it to the error's size.
    """
    body_pose, global_orient, betas, joint_sigma = (
        estimate.body_pose,
        estimate.global_orient,
        estimate.betas,
        estimate.joint_sigma,
    )
    terms: dict[str, torch.Tensor] = {}
    if joint_sigma is not None and targets.joints3d is not None and weights.uncertainty:
        err = torch.linalg.norm(joints3d.detach() - targets.joints3d.to(joints3d), dim=-1)
        terms["uncertainty"] = weights.uncertainty * (err / joint_sigma + torch.log(joint_sigma)).mean()
    if targets.joints3d is not None and weights.joints3d:
        terms["joints3d"] = weights.joints3d * keypoints_3d_loss(joints3d, targets.joints3d.to(joints3d))
    if targets.keypoints3d is not None and weights.keypoints3d:
        terms["keypoints3d"] = weights.keypoints3d * keypoints_3d_loss(keypoints3d, targets.keypoints3d.to(keypoints3d))
    if targets.keypoints2d is not None and weights.reprojection:
        if targets.cameras is None:
            raise MvcapInputError("estimator_loss: keypoints2d given without their cameras")
        terms["reprojection"] = weights.reprojection * reprojection_loss(
            keypoints3d, targets.keypoints2d, targets.cameras, targets.view_valid
        )
    has_params = targets.body_pose is not None and targets.global_orient is not None and targets.betas is not None
    if has_params and weights.params:
        terms["params"] = weights.params * parameter_loss(
            body_pose, global_orient, betas, targets.body_pose, targets.global_orient, targets.betas
        )
    elif not has_params and (weights.pose_prior or weights.shape_prior):
        shape_w = weights.shape_prior / weights.pose_prior if weights.pose_prior else 0.0
        if weights.pose_prior:
            terms["prior"] = weights.pose_prior * prior_loss(body_pose, betas, pose_prior, shape_w)
        else:
            terms["prior"] = weights.shape_prior * (betas**2).sum(-1).mean()
    if not terms:
        raise MvcapInputError("estimator_loss: no loss term applies (give targets or non-zero weights)")
    terms["total"] = sum(terms.values())
    return terms
