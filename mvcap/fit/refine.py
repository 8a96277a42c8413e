"""Multi-view refinement over a whole sequence, SMPLify style.

Variables: per-frame global orientation, body pose (axis-angle) and
translation, and one β shared by every frame. Loss (all terms averaged so the
weights do not depend on T, V or K):

* robust reprojection: Geman–McClure ρ(e) = e² σ² / (e² + σ²) of each model
  keypoint's pixel error in every view, weighted by the detector's confidence;
* the pose prior and the shape prior ||β||²;
* temporal smoothness: squared joint acceleration (second differences, m/frame²);
* optionally a 3D keypoint term against triangulated keypoints.

Two stages: first a 3D fit to the triangulated keypoints (orientation,
translation, pose, shape), which places the body, then the full multi-view
reprojection fit. Both run batched over all frames with L-BFGS (or Adam).
Frames with no person are carried along for smoothness but get no data term,
and are reported as invalid, never invented.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from mvcap.body.model import BodyModel
from mvcap.calib.camera import Rig
from mvcap.calib.distortion import project_points
from mvcap.detect.keypoints import KeypointSet
from mvcap.errors import MvcapInputError
from mvcap.fit.params import BodyParams

PosePrior = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class RefineConfig:
    """Weights and optimiser settings of the refinement.

    robust_sigma_px: Geman–McClure scale in pixels. min_confidence: 2D points
    below it are ignored. iterations: L-BFGS iterations per stage (or Adam steps).
    """

    robust_sigma_px: float = 20.0
    min_confidence: float = 0.2
    w_reproj: float = 1.0
    w_pose_prior: float = 2.0
    w_shape: float = 0.01
    w_smooth: float = 100.0
    w_3d: float = 0.0
    w_init_3d: float = 1.0e4
    iterations_3d: int = 25
    iterations: int = 25
    optimizer: str = "lbfgs"
    device: str = "cpu"


@dataclass(frozen=True)
class FitQuality:
    """Per-frame quality of the fit.

    reproj_error_px: (T, V) median keypoint reprojection error per view, NaN where unseen.
    views_used: (T,) views with at least 3 confident keypoints. valid: (T,) fitted from >= 2 views.
    """

    reproj_error_px: np.ndarray
    views_used: np.ndarray
    valid: np.ndarray


def median_error_per_view(err: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """(T, V, K) pixel errors and bool ``seen`` -> (T, V) median over the seen keypoints, NaN where none."""
    counts = seen.sum(-1)
    rows = np.where(counts[..., None] > 0, np.where(seen, err, np.nan), 0.0)  # no all-NaN rows for nanmedian
    return np.where(counts > 0, np.nanmedian(rows, axis=-1), np.nan)


def geman_mcclure(sq: torch.Tensor, sigma: float) -> torch.Tensor:
    """ρ applied to squared residuals (pixels²), bounded by σ²."""
    s2 = sigma * sigma
    return s2 * sq / (sq + s2)


class _Problem:
    """Tensors of one refinement problem (constant data + the variables)."""

    def __init__(self, model: BodyModel, rig: Rig, keypoints2d: np.ndarray, kset: KeypointSet, init: BodyParams, config: RefineConfig, dtype) -> None:
        dev = torch.device(config.device)
        self.model, self.kset, self.config = model, kset, config
        t = lambda a: torch.tensor(np.asarray(a), dtype=dtype, device=dev)  # noqa: E731
        self.K = torch.stack([t(c.K) for c in rig])  # (V, 3, 3)
        self.R = torch.stack([t(c.R) for c in rig])
        self.tc = torch.stack([t(c.t) for c in rig])
        nd = max(c.dist.size for c in rig)
        self.dist = torch.stack([t(np.pad(c.dist, (0, nd - c.dist.size))) for c in rig])
        self.fisheye = [c.fisheye for c in rig]
        obs = np.nan_to_num(np.asarray(keypoints2d, dtype=np.float64), nan=0.0)  # (T, V, K, 3)
        self.uv = t(obs[..., :2])
        conf = obs[..., 2] * (obs[..., 2] >= config.min_confidence)
        mask = model.regressor(kset).available  # keypoints the model can place
        self.conf = t(conf * np.asarray(mask, dtype=np.float64)[None, None])
        self.go = torch.nn.Parameter(t(init.global_orient))
        self.bp = torch.nn.Parameter(t(init.body_pose.reshape(init.n_frames, -1)))
        self.tr = torch.nn.Parameter(t(init.transl))
        self.betas = torch.nn.Parameter(t(init.betas))

    def keypoints_and_joints(self) -> tuple[torch.Tensor, torch.Tensor]:
        """((T, K, 3) model keypoints, (T, 24, 3) SMPL joints), metres, from one FK pass."""
        T = self.go.shape[0]
        return self.model.keypoints_and_joints(self.go, self.bp, self.betas.expand(T, -1), self.tr, self.kset)

    def project(self, pts: torch.Tensor) -> torch.Tensor:
        """(T, K, 3) world -> (T, V, K, 2) pixels in every view."""
        T, K = pts.shape[:2]
        flat = pts.reshape(1, T * K, 3)
        if not any(self.fisheye):
            uv = project_points(flat.expand(len(self.fisheye), -1, -1), self.K, self.R, self.tc, self.dist)
        else:
            uv = torch.stack([project_points(flat[0], self.K[v], self.R[v], self.tc[v], self.dist[v], f) for v, f in enumerate(self.fisheye)])
        return uv.reshape(-1, T, K, 2).transpose(0, 1)


def max_evaluations(iterations: int) -> int:
    """Loss evaluations L-BFGS may spend on ``iterations`` iterations (torch's default cap)."""
    return iterations * 5 // 4


def _minimise(params: list[torch.nn.Parameter], closure_loss: Callable[[], torch.Tensor], config: RefineConfig, iterations: int, on_step=None) -> float:
    """Minimise with ``iterations`` optimiser iterations; ``on_step(1)`` after each loss evaluation."""
    step = on_step or (lambda n: None)
    if config.optimizer == "adam":
        opt = torch.optim.Adam(params, lr=0.02)
        loss = torch.tensor(0.0)
        for _ in range(iterations):
            opt.zero_grad()
            loss = closure_loss()
            loss.backward()
            opt.step()
            step(1)
        return float(loss.detach())
    if config.optimizer != "lbfgs":
        raise MvcapInputError(f"optimizer '{config.optimizer}': expected lbfgs or adam")
    opt = torch.optim.LBFGS(
        params, lr=1.0, max_iter=iterations, max_eval=max_evaluations(iterations), history_size=20,
        line_search_fn="strong_wolfe", tolerance_grad=1e-9, tolerance_change=1e-12,
    )

    def closure():
        opt.zero_grad()
        loss = closure_loss()
        loss.backward()
        step(1)
        return loss

    return float(opt.step(closure).detach())


def refine(
    model: BodyModel,
    rig: Rig,
    keypoints2d: np.ndarray,
    kset: KeypointSet,
    init: BodyParams,
    pose_prior: PosePrior,
    keypoints3d: np.ndarray | None = None,
    config: RefineConfig = RefineConfig(),
    on_step=None,
) -> tuple[BodyParams, FitQuality]:
    """Fit the body to the 2D keypoints of every view over the whole sequence.

    keypoints2d: (T, V, K, 3) pixels (distorted, as detected) + confidence in [0, 1];
    NaN or confidence 0 where missing. kset: their keypoint set.
    init: starting parameters (the estimator's output, or init_from_keypoints3d).
    pose_prior: body_pose (T, 69) -> (T,) penalty. keypoints3d: (T, K, 4) triangulated
    keypoints + quality in [0, 1] (NaN where missing), used for the first stage
    and, with ``w_3d`` > 0, throughout.
    """
    dtype = torch.float32
    P = _Problem(model, rig, keypoints2d, kset, init, config, dtype)
    T = init.n_frames
    obs_w = P.conf  # (T, V, K)
    n_obs = obs_w.sum().clamp_min(1.0)
    kp3 = w3 = None
    if keypoints3d is not None:
        k3 = np.asarray(keypoints3d, dtype=np.float64)
        ok = np.isfinite(k3).all(-1)
        kp3 = torch.as_tensor(np.where(ok[..., None], k3[..., :3], 0.0), dtype=dtype, device=P.go.device)
        w3 = torch.as_tensor(np.where(ok, k3[..., 3], 0.0), dtype=dtype, device=P.go.device)
        w3 = w3 * torch.as_tensor(np.asarray(model.regressor(kset).available, dtype=np.float64), dtype=dtype, device=w3.device)

    def priors(J: torch.Tensor) -> torch.Tensor:
        """Pose and shape priors and the joint-acceleration term; J (T, 24, 3)."""
        loss = config.w_pose_prior * pose_prior(P.bp).mean() + config.w_shape * (P.betas**2).sum()
        if T >= 3:
            acc = J[2:] - 2 * J[1:-1] + J[:-2]
            loss = loss + config.w_smooth * (acc**2).sum(-1).mean()
        return loss

    def term_3d(kp: torch.Tensor) -> torch.Tensor:
        return ((kp - kp3) ** 2).sum(-1).mul(w3).sum() / w3.sum().clamp_min(1.0)

    if kp3 is not None and config.iterations_3d > 0:
        def loss_3d() -> torch.Tensor:
            kp, J = P.keypoints_and_joints()
            return config.w_init_3d * term_3d(kp) + priors(J)

        _minimise([P.go, P.bp, P.tr, P.betas], loss_3d, config, config.iterations_3d, on_step)

    def full_loss() -> torch.Tensor:
        kp, J = P.keypoints_and_joints()
        err2 = ((P.project(kp) - P.uv) ** 2).sum(-1)  # (T, V, K)
        loss = config.w_reproj * (obs_w * geman_mcclure(err2, config.robust_sigma_px)).sum() / n_obs + priors(J)
        if kp3 is not None and config.w_3d > 0:
            loss = loss + config.w_3d * term_3d(kp)
        return loss

    if config.iterations > 0:
        _minimise([P.go, P.bp, P.tr, P.betas], full_loss, config, config.iterations, on_step)
    with torch.no_grad():
        err = torch.sqrt(((P.project(P.keypoints_and_joints()[0]) - P.uv) ** 2).sum(-1)).cpu().numpy()  # (T, V, K)
    seen = obs_w.cpu().numpy() > 0
    reproj = median_error_per_view(err, seen)
    views_used = (seen.sum(-1) >= 3).sum(-1)
    result = BodyParams(
        P.go.detach().cpu().double().numpy(),
        P.bp.detach().cpu().double().numpy().reshape(T, -1, 3),
        P.betas.detach().cpu().double().numpy(),
        P.tr.detach().cpu().double().numpy(),
    )
    return result, FitQuality(reproj, views_used, views_used >= 2)
