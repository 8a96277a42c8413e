"""Multi-view refinement over a whole sequence, SMPLify style.

Variables: per-frame global orientation, body pose (axis-angle) and
translation, and one β shared by every frame. Loss (all terms averaged so the
weights do not depend on T, V or K):

* robust reprojection: Geman–McClure ρ(e) = e² σ² / (e² + σ²) of each model
  keypoint's pixel error in every view, weighted by the detector's confidence;
* the pose prior and the shape prior ||β||²;
* temporal smoothness: squared joint acceleration in m/s² with the true frame
  rate, so one weight smooths alike at 25, 30, 60 and 120 fps (the data and the
  smoothness term are both means over frames, so their balance, and with it the
  cut-off frequency of the smoothing, does not depend on the frame rate);
* optionally a 3D keypoint term against triangulated keypoints;
* the keypoint calibration's prior (:mod:`mvcap.fit.keypoint_calibration`): per-keypoint
  offsets and per-segment scales estimated with β, once per sequence;
* optionally the learned estimator's pose and shape as a per-frame prior, strong where the 2D
  evidence of a joint is weak (:mod:`mvcap.fit.anchor`).

Two stages: first a 3D fit to the triangulated keypoints (orientation,
translation, pose, shape), which places the body, then the full multi-view
reprojection fit. Both run batched over all frames with L-BFGS (or Adam).
Frames with no person are carried along for smoothness but get no data term,
and are reported as invalid, never invented.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
import torch

from mvcap.body.model import BodyModel
from mvcap.calib.camera import Rig
from mvcap.calib.camera_batch import CameraBatch
from mvcap.calib.distortion import project_points
from mvcap.skeletons import SMPL24, KeypointSet
from mvcap.errors import MvcapInputError, check_number
from mvcap.fit.keypoint_calibration import (
    SEGMENT_NAMES,
    KeypointCalibration,
    KeypointChains,
    apply_calibration,
    calibration_prior,
    model_keypoint_bones,
)
from mvcap.body.params import BodyParams
from mvcap.fit.anchor import PoseAnchor
from mvcap.rotations import (
    axis_angle_to_matrix,
    axis_angle_to_matrix_np,
    matrix_to_axis_angle_np,
    matrix_to_quaternion_np,
    quaternion_to_matrix_np,
)

PosePrior = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class RefineConfig:
    """Weights and optimiser settings of the refinement.

    robust_sigma_px: Geman–McClure scale in pixels. min_confidence: 2D points
    below it are ignored. iterations: L-BFGS iterations per stage (or Adam steps).
    w_smooth: weight of the mean squared joint acceleration, per (m/s²)², for 2D whose noise is
    smooth_reference_px; it grows with the square of the 2D noise the data show (``noise_px`` of
    :class:`RefineProblem`, e.g. the triangulation's median reprojection error), as in a MAP fit whose data
    term is scaled by the noise variance, so noisy detections are smoothed more than clean ones.
    min_view_keypoints: confident keypoints a view needs to count as seeing the body, and
    max_view_error_px the fitted body's median reprojection error there under which the view agrees
    with it; a frame is valid when at least 2 views see the body and agree.
    calibrate_keypoints: estimate per-keypoint offsets (prior sd keypoint_offset_sd_m, metres, in the
    bone's frame) and per-segment length scales (prior sd segment_scale_sd, in log-scale) with β;
    w_calibration weighs that prior. The calibration is kept only where it explains the triangulated
    keypoints markedly better: when it lowers the RMS 3D residual of the first stage by at least
    calibration_min_gain_mm; otherwise the body model's own keypoints are used (a
    detector that already places its keypoints like the body model gains nothing from it, and the
    freedom would only trade against β). That trial fits at most calibration_trial_frames frames, evenly
    strided (0: every frame); when it keeps the calibration, the first stage then fits it on every frame.
    w_anchor: weight of the learned estimator's pose as a per-frame prior when the fit starts from it
    (:mod:`mvcap.fit.anchor`; 0: none), per squared Frobenius distance of a rotation with no 2D
    evidence; anchor_floor: the share of it kept where the evidence is full; anchor_sigma_ref_m: the
    estimator's expected joint error (metres) at which its confidence is 1; w_anchor_betas: weight of
    ||β - β_est||² for a sequence with no 2D evidence (it falls with the evidence).
    window_frames, window_overlap: a sequence longer than window_frames is fitted in windows of that
    many frames overlapping by window_overlap frames (blended across the overlap), so memory does not
    grow with its length; the subject's shape and keypoint calibration come from the window with the most
    2D and are kept for the others (:func:`refine_in_windows`). 0: the whole sequence at once. A sequence
    no longer than one window is fitted exactly as at once.
    """

    robust_sigma_px: float = 20.0
    min_confidence: float = 0.2
    w_reproj: float = 1.0
    w_pose_prior: float = 2.0
    w_shape: float = 0.01
    w_smooth: float = 0.003
    smooth_reference_px: float = 3.0
    min_view_keypoints: int = 6
    max_view_error_px: float = 50.0
    calibrate_keypoints: bool = True
    keypoint_offset_sd_m: float = 0.03
    segment_scale_sd: float = 0.05
    w_calibration: float = 10.0
    calibration_min_gain_mm: float = 5.0
    calibration_trial_frames: int = 30
    w_anchor: float = 20.0
    anchor_floor: float = 0.0
    anchor_sigma_ref_m: float = 0.05
    w_anchor_betas: float = 1.0
    w_3d: float = 0.0
    w_init_3d: float = 1.0e4
    iterations_3d: int = 25
    iterations: int = 100
    optimizer: str = "lbfgs"
    device: str = "cpu"
    window_frames: int = 300
    window_overlap: int = 30

    def __post_init__(self) -> None:
        for name in ("robust_sigma_px", "keypoint_offset_sd_m", "segment_scale_sd", "anchor_sigma_ref_m"):
            check_number(f"fit.{name}", getattr(self, name), above=0)
        for name in (
            "w_reproj",
            "w_pose_prior",
            "w_shape",
            "w_smooth",
            "smooth_reference_px",
            "w_calibration",
            "w_3d",
            "w_init_3d",
            "max_view_error_px",
            "calibration_min_gain_mm",
            "w_anchor",
            "w_anchor_betas",
        ):
            check_number(f"fit.{name}", getattr(self, name), minimum=0)
        check_number("fit.min_confidence", self.min_confidence, minimum=0, maximum=1)
        check_number("fit.anchor_floor", self.anchor_floor, minimum=0, maximum=1)
        for name in ("min_view_keypoints", "iterations_3d", "iterations", "calibration_trial_frames"):
            check_number(f"fit.{name}", getattr(self, name), minimum=0, integer=True)
        if self.optimizer not in ("lbfgs", "adam"):
            raise MvcapInputError(f"fit.optimizer = {self.optimizer!r}: expected lbfgs or adam")
        for name in ("window_frames", "window_overlap"):
            check_number(f"fit.{name}", getattr(self, name), minimum=0, integer=True)
        W, O = self.window_frames, self.window_overlap
        if W > 0 and not O < W // 2:
            raise MvcapInputError(
                f"fit.window_frames {W}, fit.window_overlap {O}: expected an overlap of under half a window (window_frames 0: no windows)"
            )


@dataclass(frozen=True)
class FitQuality:
    """Per-frame quality of the fit.

    reproj_error_px: (T, V) median keypoint reprojection error per view, NaN where unseen.
    views_used: (T,) views that see the body (``min_view_keypoints`` confident keypoints) and agree with
    the fitted body (median error ≤ ``max_view_error_px``).
    valid: (T,) fitted from >= 2 such views.
    """

    reproj_error_px: np.ndarray
    views_used: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class RefineProblem:
    """What one refinement (:func:`refine`, :func:`refine_in_windows`) fits: T frames seen by V views.

    model: the body model. rig: the V cameras. keypoints2d: (T, V, K, 3) pixels (distorted, as detected) +
    confidence in [0, 1]; NaN or confidence 0 where missing. kset: their keypoint set. pose_prior: body_pose
    (T, 69) -> (T,) penalty. fps: the true frame rate (frames/s), for the acceleration term. keypoints3d: (T, K, 4)
    triangulated keypoints + quality in [0, 1] (NaN where missing), used for the first stage and, with ``w_3d`` > 0,
    throughout; None: no 3D term and no first stage. noise_px: the 2D noise the data show, pixels (clamped to
    [1, 20]; None: the reference noise), which scales the acceleration term. config: the weights and optimiser.
    """

    model: BodyModel
    rig: Rig
    keypoints2d: np.ndarray
    kset: KeypointSet
    pose_prior: PosePrior
    fps: float
    keypoints3d: np.ndarray | None = None
    noise_px: float | None = None
    config: RefineConfig = RefineConfig()

    def window(self, start: int, frames: int) -> "RefineProblem":
        """The same problem on frames ``start`` to ``start + frames`` (fewer at the end)."""
        cut = slice(start, start + frames)
        return replace(
            self,
            keypoints2d=self.keypoints2d[cut],
            keypoints3d=None if self.keypoints3d is None else self.keypoints3d[cut],
        )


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

    def __init__(
        self, problem: RefineProblem, init: BodyParams, dtype, shape: KeypointCalibration | None = None
    ) -> None:
        model, rig, keypoints2d, kset, config = (
            problem.model,
            problem.rig,
            problem.keypoints2d,
            problem.kset,
            problem.config,
        )
        dev = torch.device(config.device)
        self.model, self.kset, self.config = model, kset, config
        t = lambda a: torch.tensor(np.asarray(a), dtype=dtype, device=dev)  # noqa: E731
        cams = CameraBatch.from_cameras(list(rig), dtype=dtype, device=dev)
        self.K, self.R, self.tc, self.dist = (
            cams.K[0],
            cams.R[0],
            cams.t[0],
            cams.dist[0],
        )  # (V, 3, 3), (V, 3, 3), (V, 3), (V, n)
        self.fisheye = list(cams.fisheye)
        obs = np.nan_to_num(np.asarray(keypoints2d, dtype=np.float64), nan=0.0)  # (T, V, K, 3)
        self.uv = t(obs[..., :2])
        conf = obs[..., 2] * (obs[..., 2] >= config.min_confidence)
        mask = model.regressor(kset).available  # keypoints the model can place
        self.conf = t(conf * np.asarray(mask, dtype=np.float64)[None, None])
        self.available = t(np.asarray(mask, dtype=np.float64))
        self.go = torch.nn.Parameter(t(init.global_orient))
        self.bp = torch.nn.Parameter(t(init.body_pose.reshape(init.n_frames, -1)))
        self.tr = torch.nn.Parameter(t(init.transl))
        self.betas = torch.nn.Parameter(t(init.betas))
        self.calibrate = config.calibrate_keypoints and kset.name != SMPL24.name
        self.bones = model_keypoint_bones(model, kset, dev)
        self._chains = KeypointChains.of(self.bones, model.parents, dtype, dev)
        self.calibration_rms_mm = (float("nan"), float("nan"))  # RMS 3D residual without / with it (NaN: not tried)
        self.offsets = torch.nn.Parameter(torch.zeros(len(kset), 3, dtype=dtype, device=dev))
        self.log_scales = torch.nn.Parameter(torch.zeros(len(SEGMENT_NAMES), dtype=dtype, device=dev))
        self.shape = shape  # β and the calibration kept as they are (found in another window), or None
        if shape is not None:
            self.calibrate = shape.applied
            self.calibration_rms_mm = shape.residual_mm
            with torch.no_grad():
                self.offsets.copy_(t(shape.offsets))
                self.log_scales.copy_(t(np.log(shape.segment_scales)))

    @property
    def variables(self) -> list[torch.nn.Parameter]:
        if self.shape is not None:
            return [self.go, self.bp, self.tr]
        return [self.go, self.bp, self.tr, self.betas] + ([self.offsets, self.log_scales] if self.calibrate else [])

    def keypoints_and_joints(self) -> tuple[torch.Tensor, torch.Tensor]:
        """((T, K, 3) model keypoints, calibrated, (T, 24, 3) SMPL joints), metres, from one FK pass."""
        T = self.go.shape[0]
        kp, J, rot = self.model.keypoints_joints_rotations(
            self.go, self.bp, self.betas.expand(T, -1), self.tr, self.kset
        )
        if self.calibrate:
            kp = apply_calibration(kp, J, rot, self.offsets, self.log_scales, self._chains)
        return kp, J

    def calibration_prior(self) -> torch.Tensor:
        if not self.calibrate:
            return torch.zeros((), dtype=self.go.dtype, device=self.go.device)
        c = self.config
        return c.w_calibration * calibration_prior(
            self.offsets, self.log_scales, c.keypoint_offset_sd_m, c.segment_scale_sd, self.available
        )

    def calibration(self) -> KeypointCalibration:
        if not self.calibrate:
            return KeypointCalibration.identity(self.bones, self.calibration_rms_mm)
        return KeypointCalibration(
            self.offsets.detach().cpu().double().numpy(),
            self.bones,
            np.exp(self.log_scales.detach().cpu().double().numpy()),
            True,
            self.calibration_rms_mm,
        )

    def project(self, pts: torch.Tensor) -> torch.Tensor:
        """(T, K, 3) world -> (T, V, K, 2) pixels in every view."""
        T, K = pts.shape[:2]
        flat = pts.reshape(1, T * K, 3)
        if not any(self.fisheye):
            uv = project_points(flat.expand(len(self.fisheye), -1, -1), self.K, self.R, self.tc, self.dist)
        else:
            uv = torch.stack(
                [
                    project_points(flat[0], self.K[v], self.R[v], self.tc[v], self.dist[v], f)
                    for v, f in enumerate(self.fisheye)
                ]
            )
        return uv.reshape(-1, T, K, 2).transpose(0, 1)


def max_evaluations(iterations: int) -> int:
    """Loss evaluations L-BFGS may spend on ``iterations`` iterations (torch's default cap)."""
    return iterations * 5 // 4


def acceleration_penalty(points: torch.Tensor, fps: float) -> torch.Tensor:
    """Mean squared acceleration, (m/s²)², of (T, J, 3) points (metres) sampled at ``fps`` frames/s.

    Second differences times fps²: the same motion gives the same value at any frame rate. 0 for T < 3.
    """
    if points.shape[0] < 3:
        return points.new_zeros(())
    acc = (points[2:] - 2 * points[1:-1] + points[:-2]) * float(fps) ** 2
    return (acc**2).sum(-1).mean()


def evaluation_budget(config: RefineConfig, refine_2d: bool = True, n_frames: int | None = None) -> int:
    """Loss evaluations a whole :func:`refine` may spend at most (for progress bars): the 3D stage, three times
    when the keypoint calibration is tried (its trial, then, when kept, the stage with it), then the multi-view
    stage; with ``n_frames`` longer than a window, that of :func:`refine_in_windows` (the first window's, then the
    others' without the calibration's trial)."""
    stage_2d = max_evaluations(config.iterations) if refine_2d else 0
    first = max_evaluations(config.iterations_3d) * (3 if config.calibrate_keypoints else 1) + stage_2d
    n = len(window_starts(n_frames, config)) if n_frames is not None else 1
    return first + (n - 1) * (max_evaluations(config.iterations_3d) + stage_2d)


def window_starts(n_frames: int, config: RefineConfig) -> list[int]:
    """First frames of the windows of :func:`refine_in_windows` over ``n_frames`` frames ([0]: one window,
    the whole sequence). Windows are ``window_frames`` long, step ``window_frames - window_overlap``; the
    last ends at the last frame (so it may overlap its neighbour by more)."""
    W, O = config.window_frames, config.window_overlap
    if W <= 0 or n_frames <= W:
        return [0]
    if not 0 <= O < W // 2:
        raise MvcapInputError(f"fit: window_overlap {O}: expected 0 to {W // 2 - 1} frames (window_frames {W})")
    starts = list(range(0, n_frames - W + 1, W - O))
    if starts[-1] + W < n_frames:
        starts.append(n_frames - W)
    return starts


def _minimise(
    params: list[torch.nn.Parameter],
    closure_loss: Callable[[], torch.Tensor],
    config: RefineConfig,
    iterations: int,
    on_step=None,
) -> float:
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
    opt = torch.optim.LBFGS(
        params,
        lr=1.0,
        max_iter=iterations,
        max_eval=max_evaluations(iterations),
        history_size=20,
        line_search_fn="strong_wolfe",
        tolerance_grad=1e-9,
        tolerance_change=1e-12,
    )

    def closure():
        opt.zero_grad()
        loss = closure_loss()
        loss.backward()
        step(1)
        return loss

    return float(opt.step(closure).detach())


class _Objective:
    """The loss terms of one refinement, over the tensors of a :class:`_Problem` (all means, see the module text)."""

    def __init__(self, P: _Problem, problem: RefineProblem, anchor: PoseAnchor | None) -> None:
        config, fps, T = problem.config, problem.fps, P.go.shape[0]
        dtype, dev = P.go.dtype, P.go.device
        self.P, self.config, self.pose_prior, self.fps, self.anchor = P, config, problem.pose_prior, fps, anchor
        self.n_obs = P.conf.sum().clamp_min(1.0)
        self.kp3 = self.w3 = None  # (T, K, 3) metres and (T, K) weights of the 3D term, or None
        if problem.keypoints3d is not None:
            k3 = np.asarray(problem.keypoints3d, dtype=np.float64)
            ok = np.isfinite(k3).all(-1)
            self.kp3 = torch.as_tensor(np.where(ok[..., None], k3[..., :3], 0.0), dtype=dtype, device=dev)
            w3 = torch.as_tensor(np.where(ok, k3[..., 3], 0.0), dtype=dtype, device=dev)
            self.w3 = w3 * torch.as_tensor(
                np.asarray(P.model.regressor(P.kset).available, dtype=np.float64), dtype=dtype, device=w3.device
            )
        if not fps > 0:
            raise MvcapInputError(f"refine: frame rate {fps} (expected > 0 frames/s)")
        noise_px = problem.noise_px
        noise = (
            config.smooth_reference_px
            if noise_px is None or not np.isfinite(noise_px)
            else float(np.clip(noise_px, 1.0, 20.0))
        )
        self.w_smooth = config.w_smooth * (noise / config.smooth_reference_px) ** 2
        if anchor is not None:
            if anchor.weights.shape != (T, 24) or anchor.rotations.shape != (T, 24, 3, 3):
                raise MvcapInputError(f"refine: the anchor has {anchor.weights.shape[0]} frames, the sequence {T}")
            self.a_rot = torch.as_tensor(anchor.rotations, dtype=dtype, device=dev)  # (T, 24, 3, 3)
            self.a_w = torch.as_tensor(anchor.weights, dtype=dtype, device=dev)  # (T, 24)
            self.a_betas = torch.as_tensor(anchor.betas, dtype=dtype, device=dev)[: P.betas.shape[0]]

    def anchor_term(self) -> torch.Tensor:
        """The estimator's pose and shape as a prior (:mod:`mvcap.fit.anchor`)."""
        P, T = self.P, self.P.go.shape[0]
        rots = axis_angle_to_matrix(torch.cat([P.go[:, None], P.bp.reshape(T, -1, 3)], 1))  # (T, 24, 3, 3)
        pose = (self.a_w * ((rots - self.a_rot) ** 2).sum((-1, -2))).sum(-1).mean()
        return pose + self.anchor.betas_weight * ((P.betas[: self.a_betas.shape[0]] - self.a_betas) ** 2).sum()

    def priors(self, J: torch.Tensor) -> torch.Tensor:
        """Pose, shape and calibration priors, the anchor and the joint-acceleration term (m/s²); J (T, 24, 3)."""
        P, config = self.P, self.config
        loss = (
            config.w_pose_prior * self.pose_prior(P.bp).mean()
            + config.w_shape * (P.betas**2).sum()
            + P.calibration_prior()
        )
        if self.anchor is not None:
            loss = loss + self.anchor_term()
        return loss + self.w_smooth * acceleration_penalty(J, self.fps)

    def term_3d(self, kp: torch.Tensor) -> torch.Tensor:
        """Weighted mean squared distance, m², of the (T, K, 3) model keypoints from the triangulated ones."""
        return ((kp - self.kp3) ** 2).sum(-1).mul(self.w3).sum() / self.w3.sum().clamp_min(1.0)

    def loss_3d(self) -> torch.Tensor:
        """The first stage's loss: the 3D term and the priors."""
        kp, J = self.P.keypoints_and_joints()
        return self.config.w_init_3d * self.term_3d(kp) + self.priors(J)

    def full_loss(self) -> torch.Tensor:
        """The multi-view stage's loss: robust reprojection, the priors and (``w_3d`` > 0) the 3D term."""
        P, config = self.P, self.config
        kp, J = P.keypoints_and_joints()
        err2 = ((P.project(kp) - P.uv) ** 2).sum(-1)  # (T, V, K)
        loss = config.w_reproj * (
            P.conf * geman_mcclure(err2, config.robust_sigma_px)
        ).sum() / self.n_obs + self.priors(J)
        if self.kp3 is not None and config.w_3d > 0:
            loss = loss + config.w_3d * self.term_3d(kp)
        return loss


def _fit_3d(P: _Problem, objective: _Objective, problem: RefineProblem, on_step=None) -> None:
    """The first stage: fit to the triangulated keypoints; where β is fitted, then the keypoint calibration's trial
    (:func:`_calibration_trial`) and, when it is kept, the same fit with the calibration on every frame."""
    config = objective.config
    wanted = P.calibrate and P.shape is None  # the calibration is tried where β is fitted
    P.calibrate = P.calibrate and P.shape is not None
    _minimise(P.variables, objective.loss_3d, config, config.iterations_3d, on_step)
    if not wanted:
        return
    trial = _calibration_trial(P, objective, problem, on_step)
    if trial is None:
        return
    with torch.no_grad():
        if trial.go.shape[0] == P.go.shape[0]:  # the trial fitted every frame: its fit is the stage's
            P.calibrate = True
            for v, s in zip(P.variables, trial.variables):
                v.copy_(s)
            return
        before = float(objective.term_3d(P.keypoints_and_joints()[0]))
        P.calibrate = True
        for v, s in zip((P.betas, P.offsets, P.log_scales), (trial.betas, trial.offsets, trial.log_scales)):
            v.copy_(s)  # a warm start from the trial's shape and calibration, shared by every frame
    _minimise(P.variables, objective.loss_3d, config, config.iterations_3d, on_step)
    with torch.no_grad():
        after = float(objective.term_3d(P.keypoints_and_joints()[0]))
    P.calibration_rms_mm = (1000 * before**0.5, 1000 * after**0.5)


def trial_frames(n_frames: int, config: RefineConfig) -> np.ndarray:
    """Indices of the frames the keypoint calibration's trial fits: every s-th frame, s the smallest stride that
    leaves at most ``config.calibration_trial_frames`` of the ``n_frames`` (all of them when that is 0 or more)."""
    n = config.calibration_trial_frames
    stride = 1 if n <= 0 or n_frames <= n else -(-n_frames // n)
    return np.arange(0, n_frames, stride)


def _calibration_trial(P: _Problem, objective: _Objective, problem: RefineProblem, on_step=None) -> _Problem | None:
    """The keypoint calibration's trial after the first stage's fit without it: the same fit with it, from there,
    on the frames of :func:`trial_frames` (a sub-sequence at ``fps / stride``). Kept when it lowers their RMS 3D
    residual by ``calibration_min_gain_mm``: -> the trial's fitted problem (its β, offsets and log-scales to start
    from on every frame; on every frame, the stage's fit itself); None otherwise (``P`` keeps the body model's own
    keypoints). ``P.calibration_rms_mm`` gets the trial's RMS residuals (mm) without and with it, on its frames."""
    config, T = objective.config, P.go.shape[0]
    idx = trial_frames(T, config)
    stride = int(idx[1] - idx[0]) if len(idx) > 1 else 1
    sub = replace(
        problem,
        keypoints2d=problem.keypoints2d[idx],
        keypoints3d=problem.keypoints3d[idx],
        fps=problem.fps / stride,
    )
    with torch.no_grad():
        start = BodyParams(
            P.go.detach()[idx].double().numpy(),
            P.bp.detach()[idx].double().numpy().reshape(len(idx), -1, 3),
            P.betas.detach().double().numpy(),
            P.tr.detach()[idx].double().numpy(),
        )
    anchor = objective.anchor
    if anchor is not None:
        anchor = replace(anchor, rotations=anchor.rotations[idx], weights=anchor.weights[idx])
    Q = _Problem(sub, start, P.go.dtype)
    trial = _Objective(Q, sub, anchor)
    Q.calibrate = False
    with torch.no_grad():
        before = float(trial.term_3d(Q.keypoints_and_joints()[0]))
    Q.calibrate = True
    _minimise(Q.variables, trial.loss_3d, config, config.iterations_3d, on_step)
    with torch.no_grad():
        after = float(trial.term_3d(Q.keypoints_and_joints()[0]))
    P.calibration_rms_mm = (1000 * before**0.5, 1000 * after**0.5)
    if P.calibration_rms_mm[0] - P.calibration_rms_mm[1] < config.calibration_min_gain_mm:
        return None
    return Q


def refine(
    problem: RefineProblem,
    init: BodyParams,
    anchor: PoseAnchor | None = None,
    shape: KeypointCalibration | None = None,
    on_step=None,
) -> tuple[BodyParams, FitQuality, KeypointCalibration]:
    """Fit the body to the 2D keypoints of every view over the whole sequence (:class:`RefineProblem`).

    init: starting parameters (the estimator's output, or init_from_keypoints3d). anchor: the estimator's pose
    and shape with their weights (:mod:`mvcap.fit.anchor`), a prior in both stages; None: no such term. shape:
    the subject's keypoint calibration found elsewhere (another window of the sequence): β (``init.betas``) and
    it are then kept as they are, only the poses fitted. on_step: called with 1 after every loss evaluation.
    Returns the fitted body, its quality and the keypoint calibration.
    """
    config = problem.config
    P = _Problem(problem, init, torch.float32, shape)
    objective = _Objective(P, problem, anchor)
    if objective.kp3 is not None and config.iterations_3d > 0:
        _fit_3d(P, objective, problem, on_step)
    if config.iterations > 0:
        _minimise(P.variables, objective.full_loss, config, config.iterations, on_step)
    T = init.n_frames
    result = BodyParams(
        P.go.detach().cpu().double().numpy(),
        P.bp.detach().cpu().double().numpy().reshape(T, -1, 3),
        P.betas.detach().cpu().double().numpy(),
        P.tr.detach().cpu().double().numpy(),
    )
    return result, _quality(P), P.calibration()


def _quality(P: _Problem) -> FitQuality:
    """The fit quality of the problem's current parameters (no gradients)."""
    config = P.config
    with torch.no_grad():
        err = torch.sqrt(((P.project(P.keypoints_and_joints()[0]) - P.uv) ** 2).sum(-1)).cpu().numpy()  # (T, V, K)
    seen = P.conf.cpu().numpy() > 0
    reproj = median_error_per_view(err, seen)
    with np.errstate(invalid="ignore"):
        agrees = reproj <= config.max_view_error_px  # NaN (unseen) compares False
    views_used = ((seen.sum(-1) >= config.min_view_keypoints) & agrees).sum(-1)
    return FitQuality(reproj, views_used, views_used >= 2)


def refine_in_windows(
    problem: RefineProblem,
    init: BodyParams,
    anchor: PoseAnchor | None = None,
    on_step=None,
) -> tuple[BodyParams, FitQuality, KeypointCalibration]:
    """:func:`refine` (the same problem, start, anchor and result) in the overlapping windows of :func:`window_starts`, so
    that memory is one window's whatever the sequence's length; one window (a sequence no longer than
    ``problem.config.window_frames``) is exactly :func:`refine`.

    The window with the most confident 2D is fitted first, β and the keypoint calibration free; the others
    keep its β and calibration and fit their poses, each from its own part of ``init``. Across an overlap
    the poses are blended with a weight rising linearly from one window to the next (rotations by
    normalised quaternion interpolation, translations linearly); the quality is then measured on the
    blended body, one window at a time.
    """
    config = problem.config
    T = init.n_frames
    starts = window_starts(T, config)
    if len(starts) == 1:
        return refine(problem, init, anchor, on_step=on_step)
    W = config.window_frames

    def held(s: int) -> PoseAnchor | None:  # the anchor of the window that starts at frame s
        return (
            None
            if anchor is None
            else replace(anchor, rotations=anchor.rotations[s : s + W], weights=anchor.weights[s : s + W])
        )

    part = lambda p, s: BodyParams(p.global_orient[s : s + W], p.body_pose[s : s + W], p.betas, p.transl[s : s + W])  # noqa: E731
    seen = (np.nan_to_num(np.asarray(problem.keypoints2d)[..., 2]) >= config.min_confidence).sum((1, 2))  # (T,)
    first = max(starts, key=lambda s: int(seen[s : s + W].sum()))
    fitted = {}
    fitted[first], _, calibration = refine(problem.window(first, W), part(init, first), held(first), on_step=on_step)
    betas = fitted[first].betas
    for s in starts:
        if s != first:
            start = replace(part(init, s), betas=betas)
            fitted[s] = refine(problem.window(s, W), start, held(s), calibration, on_step)[0]
    params = _blend([fitted[s] for s in starts], starts, T, betas)
    qualities = [_quality(_Problem(problem.window(s, W), part(params, s), torch.float32, calibration)) for s in starts]
    reproj, views = np.full((T, len(problem.rig)), np.nan), np.zeros(T, np.int64)
    for s, q in zip(starts, qualities):  # the blended body is the same in every window holding a frame
        reproj[s : s + W], views[s : s + W] = q.reproj_error_px, q.views_used
    return params, FitQuality(reproj, views, views >= 2), calibration


def _blend(parts: list[BodyParams], starts: list[int], T: int, betas: np.ndarray) -> BodyParams:
    """One (T-frame) body from overlapping windows (in order); in an overlap of n frames the later window's
    weight is (i + 1) / (n + 1) at its i-th frame."""
    J = parts[0].body_pose.shape[1] + 1
    quat = np.zeros((T, J, 4))
    transl = np.zeros((T, 3))
    for k, (p, s) in enumerate(zip(parts, starts)):
        n = len(p.transl)
        q = matrix_to_quaternion_np(axis_angle_to_matrix_np(np.concatenate([p.global_orient[:, None], p.body_pose], 1)))
        w = np.ones(n)
        if k > 0:
            lap = starts[k - 1] + len(parts[k - 1].transl) - s
            w[:lap] = np.arange(1, lap + 1) / (lap + 1)
            prev = quat[s : s + lap]
            q[:lap] *= np.sign(
                np.sum(q[:lap] * prev, -1, keepdims=True) + 1e-12
            )  # the same hemisphere as the earlier window
            q[:lap] = (1 - w[:lap, None, None]) * prev + w[:lap, None, None] * q[:lap]
            transl[s : s + lap] = (1 - w[:lap, None]) * transl[s : s + lap] + w[:lap, None] * p.transl[:lap]
            quat[s : s + lap], quat[s + lap : s + n] = q[:lap], q[lap:]
            transl[s + lap : s + n] = p.transl[lap:]
        else:
            quat[s : s + n], transl[s : s + n] = q, p.transl
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    aa = matrix_to_axis_angle_np(quaternion_to_matrix_np(quat))
    return BodyParams(aa[:, 0], aa[:, 1:], betas, transl)
