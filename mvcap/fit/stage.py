"""The fit stage: from detections and triangulation to one SMPL result.

Starting point: the body placed on the triangulated keypoints (orientation
from hips and shoulders, translation from the pelvis), or, when given, the
learned estimator's per-frame estimate (:mod:`mvcap.estimator.inference`), which then also
anchors the fit where the 2D evidence is weak (:mod:`mvcap.fit.anchor`). Then the multi-view
refinement of :mod:`mvcap.fit.refine` (or, with ``refine=False``, only its
first stage, the fit to the triangulated keypoints). Frames seen by fewer than
two views are flagged invalid, never invented.
"""

from __future__ import annotations

import functools
from typing import Callable

from dataclasses import dataclass, replace

import numpy as np
import torch

from mvcap.body.model import BodyModel
from mvcap.body.params import BodyParams
from mvcap.calib.camera import Rig
from mvcap.skeletons import SMPL24, KeypointSet, get_keypoint_set
from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.fit.result import SmplResult
from mvcap.fit.filters import butterworth, jitter, smooth_params
from mvcap.fit.anchor import (
    AnchorEvidence,
    AnchorGate,
    GateSettings,
    PoseAnchor,
    anchor_weights,
    blend_start,
    gate_estimate,
    keypoint_evidence,
    provided_keypoints,
)
from mvcap.fit.keypoint_calibration import (
    SEGMENT_NAMES,
    KeypointCalibration,
    KeypointChains,
    apply_calibration,
    model_keypoint_bones,
)
from mvcap.fit.params import init_from_keypoints3d
from mvcap.fit.refine import RefineConfig, RefineProblem, median_error_per_view, refine_in_windows
from mvcap.geometry.observations import Observations
from mvcap.rotations import axis_angle_to_matrix_np
from mvcap.geometry.triangulation import Triangulation, repair_swaps
from mvcap.geometry.up_axis import find_up

N_BETAS = 10


def stack_keypoints(rig: Rig, detections: dict[str, Detections], tri: Triangulation | None = None) -> np.ndarray:
    """(T, V, K, 3) pixels + confidence in rig order; pixels and confidence 0 where a view saw no person.

    tri: when given, the left/right swaps its triangulation found are undone (:func:`repair_swaps`).
    """
    kp = Observations.from_detections(detections, rig.names).zero_filled()
    if tri is not None:
        order = [tri.camera_names.index(n) for n in rig.names]
        kp = repair_swaps(kp, tri.swap_groups[:, order], get_keypoint_set(tri.keypoint_set))
    return kp


@dataclass(frozen=True)
class SequenceFit:
    """What :func:`fit_sequence` returns for T frames and V views.

    params: the fitted body. valid: (T,) bool. reproj_error_px: (T, V) float64, NaN where unseen or invalid.
    jitter: {"fit", "filtered"} mean joint acceleration, m/s². calibration: the subject's keypoint calibration.
    estimator_gate: where the estimator's start and anchor were checked against the seen keypoints and refused
    (:meth:`mvcap.fit.anchor.AnchorGate.record`); None without the estimator.
    """

    params: BodyParams
    valid: np.ndarray
    reproj_error_px: np.ndarray
    jitter: dict
    calibration: KeypointCalibration
    estimator_gate: dict | None = None


@dataclass(frozen=True)
class SequenceFitSettings:
    """How :func:`fit_sequence` fits a sequence.

    solver: the refinement's weights and optimiser settings. refine_2d: False: only the first stage (the fit to the
    triangulated keypoints), no multi-view iterations. filter_method: temporal filter of the fitted body (see
    :mod:`mvcap.fit.filters`; "none": unfiltered). fps: the sequence's true frame rate, frames/s (the acceleration
    term, the filter and the low-pass of the start).
    """

    solver: RefineConfig = RefineConfig()
    refine_2d: bool = True
    filter_method: str = "none"
    fps: float = 30.0


@dataclass(frozen=True)
class FitStart:
    """Where :func:`fit_sequence` starts, when not from the triangulated keypoints.

    params: starting parameters for the T frames (e.g. the estimator's). joint_sigma: (T, 24) the estimator's
    expected joint errors, metres: with it, ``params`` is also the fit's per-frame anchor (:func:`estimator_anchor`),
    and both the start and the anchor only where the estimate agrees with what was seen; None: only a start.
    estimated: (T,) bool, the frames the estimate covers (:func:`estimator_frames`; params and joint_sigma are NaN
    elsewhere, where the fit starts from the triangulated keypoints, as it does there with the estimate); None: all.
    """

    params: BodyParams
    joint_sigma: np.ndarray | None = None
    estimated: np.ndarray | None = None


def fit_sequence(
    model: BodyModel,
    rig: Rig,
    detections: dict[str, Detections],
    tri: Triangulation,
    pose_prior: torch.nn.Module,
    settings: SequenceFitSettings = SequenceFitSettings(),
    start: FitStart | None = None,
    on_step=None,
) -> SequenceFit:
    """Fit one body to the whole sequence (in overlapping windows when it is longer than ``settings.solver.window_frames``).

    settings: the solver, the stages, the filter and the frame rate (:class:`SequenceFitSettings`).
    start: starting parameters for the T frames (e.g. the estimator's, :class:`FitStart`); None: placed on the
    triangulated keypoints. With the estimator's expected joint errors (``start.joint_sigma``), the start is also
    the fit's per-frame anchor (:func:`estimator_anchor`; ``solver.w_anchor`` 0 switches that off), both only where
    the estimate agrees with what was seen (:func:`mvcap.fit.anchor.gate_estimate`; elsewhere as without it).
    on_step: called with 1 after every loss evaluation (for progress).
    The 2D keypoints enter with the left/right swaps the triangulation found undone; the triangulation's
    median reprojection error is the 2D noise level that scales the smoothness term.
    """
    config, fps, filter_method = settings.solver, settings.fps, settings.filter_method
    kset = get_keypoint_set(tri.keypoint_set)
    kp2d = stack_keypoints(rig, detections, tri)
    rest = model.rest_joints(torch.zeros(1, N_BETAS))[0].double().numpy()
    keypoints3d, pelvis = low_passed_start(tri, fps)
    init = init_from_keypoints3d(keypoints3d, kset, rest, model.parents, N_BETAS, pelvis)
    anchor = gate_record = None
    if start is not None and start.params.n_frames != tri.n_frames:
        raise MvcapInputError(
            f"fit: the starting parameters have {start.params.n_frames} frames, the triangulation {tri.n_frames}"
        )
    if (
        start is not None and start.joint_sigma is not None
    ):  # the estimator's: a start where the evidence is weak, and the anchor
        estimate, sigma = _filled_estimate(start, init)
        evidence = _anchor_evidence(model, kset, kp2d, config.min_confidence)
        est_betas = _padded_betas(estimate.betas)
        shift = model.rest_joints(torch.tensor(est_betas[None], dtype=model.dtype))[0, 0].double().numpy() - rest[0]
        est_keypoints = _model_keypoints(model, replace(estimate, betas=est_betas), kset)
        gate = gate_estimate(
            est_keypoints,
            tri.keypoints3d,
            evidence,
            kset.flip_permutation,
            fps,
            sigma,
        )
        if start.estimated is not None:  # the frames not estimated are not checked
            gate = gate.restricted(start.estimated)
        strength = evidence.joints()
        init, start_rot = blend_start(
            init, estimate, strength, tri.pelvis_valid, shift, keep=gate.keep, align=gate.align
        )
        gate_record = gate.record(strength < 1.0)
        if config.w_anchor > 0:
            anchor = estimator_anchor(FitStart(estimate, sigma), evidence, config, gate, start_rot)
            if (
                not anchor.weights.any() and anchor.betas_weight == 0
            ):  # every joint seen well: the term is 0, skip its cost
                anchor = None
    elif start is not None:
        init = replace(start.params, betas=_padded_betas(start.params.betas))
    cfg = config if settings.refine_2d else replace(config, iterations=0)
    noise = float(np.nanmedian(tri.reproj_error_px)) if np.isfinite(tri.reproj_error_px).any() else None
    problem = RefineProblem(model, rig, kp2d, kset, pose_prior, fps, tri.keypoints3d, noise, cfg)
    params, quality, calibration = refine_in_windows(problem, init, anchor, on_step)
    valid = quality.valid & tri.pelvis_valid
    reproj = np.where(valid[:, None], quality.reproj_error_px, np.nan)
    jit = {"fit": jitter(body_joints(model, params) * np.where(valid[:, None, None], 1, np.nan), fps)}
    if filter_method != "none":
        params = smooth_params(params, fps, filter_method, valid)
        jit["filtered"] = jitter(body_joints(model, params) * np.where(valid[:, None, None], 1, np.nan), fps)
        out = calibrated_keypoints(model, params, kset, calibration)  # the reprojection error of what is reported
        uv = np.stack([cam.project(out) for cam in rig], 1)  # (T, V, K, 2)
        err = np.linalg.norm(uv - kp2d[..., :2], axis=-1)
        reproj = np.where(valid[:, None], median_error_per_view(err, kp2d[..., 2] >= config.min_confidence), np.nan)
    return SequenceFit(params, valid, reproj, jit, calibration, gate_record)


def _anchor_evidence(model: BodyModel, kset: KeypointSet, kp2d: np.ndarray, min_confidence: float) -> AnchorEvidence:
    """What the 2D ((T, V, K, 3), :func:`stack_keypoints`) shows of ``kset``'s keypoints, for the anchor and the gate."""
    keypoints = keypoint_evidence(kp2d, min_confidence)
    available = np.asarray(model.regressor(kset).available, bool)
    return AnchorEvidence(
        keypoints, model_keypoint_bones(model, kset), available, provided_keypoints(keypoints), model.parents
    )


def estimator_frames(
    model: BodyModel, rig: Rig, detections: dict[str, Detections], tri: Triangulation, config: RefineConfig, fps: float
) -> np.ndarray:
    """(T,) bool: the frames whose estimate the fit of ``tri`` (with ``config``, at ``fps`` frames/s) can use.

    The estimate starts and anchors a joint only where its 2D evidence is not full (:mod:`mvcap.fit.anchor`: the
    anchor's weight is 0 where every keypoint on the bones a rotation turns is seen by two views, unless
    ``config.anchor_floor`` > 0), and places the body where the pelvis is not triangulated. So it is needed in the
    frames where a keypoint the capture gives is not seen by two views, a joint's evidence is not full, or the pelvis
    is missing, and in the frames within :attr:`GateSettings.neighbours_s` (and one frame) of them, against which
    the gate checks a hidden run. Every frame when ``config.anchor_floor`` > 0 and ``config.w_anchor`` > 0."""
    T = tri.n_frames
    if config.anchor_floor > 0 and config.w_anchor > 0:
        return np.ones(T, bool)
    kset = get_keypoint_set(tri.keypoint_set)
    evidence = _anchor_evidence(model, kset, stack_keypoints(rig, detections, tri), config.min_confidence)
    hidden = ((evidence.keypoints < 1.0) & evidence.given[None]).any(1)
    weak = hidden | (evidence.joints() < 1.0).any(1) | ~np.asarray(tri.pelvis_valid, bool)
    reach = int(np.ceil(GateSettings().neighbours_s * fps)) + 1
    count = np.concatenate([[0], np.cumsum(weak)])  # weak frames before each frame
    t = np.arange(T)
    return count[np.minimum(t + reach + 1, T)] > count[np.maximum(t - reach, 0)]


def _filled_estimate(start: FitStart, init: BodyParams) -> tuple[BodyParams, np.ndarray]:
    """The estimate of ``start`` and its (T, 24) expected joint errors (metres), with the frames it does not cover
    (``start.estimated``) taken from ``init`` (the start on the triangulated keypoints) and the median error: the
    gate, the start and the anchor then leave those frames as without the estimate (their evidence is full)."""
    est, sigma = start.params, np.asarray(start.joint_sigma, np.float64)
    if start.estimated is None or np.all(start.estimated):
        return est, sigma
    on = np.asarray(start.estimated, bool)
    filled = replace(
        est,
        global_orient=np.where(on[:, None], est.global_orient, init.global_orient),
        body_pose=np.where(on[:, None, None], est.body_pose, init.body_pose),
        transl=np.where(on[:, None], est.transl, init.transl),
    )
    return filled, np.where(on[:, None], sigma, np.nanmedian(sigma[on], axis=0))


def _padded_betas(betas: np.ndarray) -> np.ndarray:
    """(n,) shape coefficients -> (N_BETAS,): cut or padded with zeros."""
    out = np.zeros(N_BETAS)
    n = min(N_BETAS, len(betas))
    out[:n] = betas[:n]
    return out


def estimator_anchor(
    start: FitStart,
    evidence: AnchorEvidence,
    config: RefineConfig,
    gate: AnchorGate | None = None,
    start_rotations: np.ndarray | None = None,
    threshold: float = 0.3,
) -> PoseAnchor:
    """The estimator's estimate (``start.params``, T frames) with its confidence (``start.joint_sigma`` (T, 24) metres)
    and the keypoints' 2D evidence (:class:`mvcap.fit.anchor.AnchorEvidence`, ``provided`` set) -> the fit's
    :class:`PoseAnchor` (see :mod:`mvcap.fit.anchor`).

    gate: where the estimate may anchor (:func:`mvcap.fit.anchor.gate_estimate`; the weight is 0 elsewhere); with
    ``start_rotations`` ((T, 24, 3, 3), :func:`mvcap.fit.anchor.blend_start`'s), a joint the start took from the
    estimate (joint evidence < ``threshold``, kept) is anchored to the start's re-parented rotation, the others to
    the estimate's own. The shape's weight is scaled by :meth:`mvcap.fit.anchor.AnchorGate.shape_trust`."""
    estimate = start.params
    weights = anchor_weights(
        evidence,
        np.asarray(start.joint_sigma, np.float64),
        config.w_anchor,
        config.anchor_floor,
        config.anchor_sigma_ref_m,
    )
    T = estimate.n_frames
    rotations = axis_angle_to_matrix_np(
        np.concatenate([estimate.global_orient[:, None], estimate.body_pose], 1).reshape(-1, 3)
    ).reshape(T, 24, 3, 3)
    if gate is not None:
        weights = np.where(gate.keep, weights, 0.0)
        if start_rotations is not None:
            took = gate.keep & (evidence.joints() < threshold)
            rotations = np.where(took[..., None, None], start_rotations, rotations)
    given = evidence.given
    seen = float(np.median(evidence.keypoints[:, given].mean(1))) if given.any() else 0.0
    trust = 1.0 if gate is None else gate.shape_trust()
    return PoseAnchor(
        rotations, weights, np.asarray(estimate.betas, np.float64), config.w_anchor_betas * (1.0 - seen) * trust
    )


#: cut-off (Hz) of the zero-phase low-pass applied to the triangulated keypoints the fit starts from
START_CUTOFF_HZ = 6.0


def low_passed_start(tri: Triangulation, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """((T, K, 4) keypoints3d, (T, 3) pelvis) low-passed at :data:`START_CUTOFF_HZ` (zero phase), to start from.

    A start as jittery as the raw triangulation makes the acceleration term dominate the first
    iterations; a smooth start is close to the smooth optimum, and the fit then adds back whatever
    the 2D evidence shows. A keypoint missing for some frames starts where it was last (or is next)
    seen, linearly in between, so an unseen limb starts near its neighbours' pose rather than at rest
    (its quality stays 0: it adds no 3D evidence). Not low-passed when the frame rate is too low for
    the cut-off.
    """
    k3 = np.array(tri.keypoints3d, dtype=np.float64, copy=True)
    pelvis = np.array(tri.pelvis, dtype=np.float64, copy=True)
    k3[..., :3] = _fill_gaps(k3[..., :3])
    if fps > 2.5 * START_CUTOFF_HZ:
        k3[..., :3] = butterworth(k3[..., :3], fps, START_CUTOFF_HZ)
        pelvis = butterworth(pelvis, fps, START_CUTOFF_HZ)
    return k3, pelvis


def _fill_gaps(x: np.ndarray) -> np.ndarray:
    """(T, K, 3) with NaN frames -> each keypoint linearly interpolated over time, held at the ends;
    keypoints never seen stay NaN."""
    out = x.copy()
    t = np.arange(len(x))
    for k in range(x.shape[1]):
        ok = np.isfinite(x[:, k]).all(-1)
        if ok.any() and not ok.all():
            out[:, k] = np.stack([np.interp(t, t[ok], x[ok, k, c]) for c in range(3)], -1)
    return out


#: frames posed at a time when a fitted body's joints and keypoints are computed (memory bounded by it, not by T)
POSE_CHUNK = 300


def _chunked(fn):
    """``fn(model, params, ...)`` -> (T, ...) array, evaluated :data:`POSE_CHUNK` frames at a time."""

    @functools.wraps(fn)
    def run(model: BodyModel, params: BodyParams, *args) -> np.ndarray:
        T = params.n_frames
        if T <= POSE_CHUNK:
            return fn(model, params, *args)

        def cut(s: int) -> BodyParams:  # the frames s .. s + POSE_CHUNK
            return BodyParams(
                params.global_orient[s : s + POSE_CHUNK],
                params.body_pose[s : s + POSE_CHUNK],
                params.betas,
                params.transl[s : s + POSE_CHUNK],
            )

        return np.concatenate([fn(model, cut(s), *args) for s in range(0, T, POSE_CHUNK)])

    return run


@_chunked
def calibrated_keypoints(
    model: BodyModel, params: BodyParams, kset: KeypointSet, calibration: KeypointCalibration
) -> np.ndarray:
    """(T, K, 3) float64 the body's keypoints with the subject's keypoint calibration applied, metres."""
    with torch.no_grad():
        kp, J, rot = model.keypoints_joints_rotations(*_tensors(model, params), kset)
        f = lambda a: torch.as_tensor(np.asarray(a), dtype=model.dtype)  # noqa: E731
        chains = KeypointChains.of(calibration.bones, model.parents, model.dtype)
        out = apply_calibration(kp, J, rot, f(calibration.offsets), f(np.log(calibration.segment_scales)), chains)
    return out.double().numpy()


def _tensors(model: BodyModel, params: BodyParams):
    f = lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=model.dtype)  # noqa: E731
    T = params.n_frames
    return f(params.global_orient), f(params.body_pose), f(np.repeat(params.betas[None], T, 0)), f(params.transl)


@_chunked
def body_joints(model: BodyModel, params: BodyParams) -> np.ndarray:
    """(T, 24, 3) SMPL joints of ``params``, metres."""
    with torch.no_grad():
        return model.keypoints(*_tensors(model, params), SMPL24).double().numpy()


@_chunked
def _model_keypoints(model: BodyModel, params: BodyParams, kset: KeypointSet) -> np.ndarray:
    """(T, K, 3) float64 the body model's own keypoints of ``params``, metres."""
    with torch.no_grad():
        return model.keypoints(*_tensors(model, params), kset).double().numpy()


def make_result(
    model: BodyModel,
    params: BodyParams,
    valid: np.ndarray,
    reproj_error_px: np.ndarray,
    tri: Triangulation,
    fps: float,
    up_axis: str,
    calibration: KeypointCalibration | None = None,
) -> SmplResult:
    """Everything smpl.npz holds; invalid frames get NaN joints and keypoints.

    calibration: the subject's keypoint calibration, applied to ``model_keypoints`` and recorded
    (None: the body model's own keypoints).
    """
    kset = get_keypoint_set(tri.keypoint_set)
    joints = body_joints(model, params)
    if calibration is None:
        keypoints = _model_keypoints(model, params, kset)
    else:
        keypoints = calibrated_keypoints(model, params, kset, calibration)
    nan = np.where(valid[:, None, None], 1.0, np.nan)
    return SmplResult(
        poses=params.poses,
        trans=params.transl,
        betas=params.betas,
        joints=joints * nan,
        model_keypoints=keypoints * nan,
        keypoints3d=tri.keypoints3d,
        keypoint_set=kset.name,
        keypoint_names=np.array(kset.names),
        camera_names=np.array(tri.camera_names),
        frame_times=tri.frame_times,
        valid=valid,
        reproj_error_px=reproj_error_px,
        mocap_framerate=float(fps),
        body_model=model.data.name,
        body_model_sha256=model.data.sha256,
        gender=model.data.gender,
        up_axis=up_axis,
        keypoint_offsets=None if calibration is None else calibration.offsets,
        keypoint_bones=None if calibration is None else calibration.bone_names,
        segment_scales=None if calibration is None else calibration.segment_scales,
        segment_names=None if calibration is None else np.array(SEGMENT_NAMES),
    )


def estimator_start(
    accepted: tuple[str, ...], keypoint_set: str, only: bool, estimate: Callable[[], FitStart]
) -> tuple[FitStart | None, str | None]:
    """The fit's start from the estimator whose weights read the keypoint sets ``accepted``, on keypoints of
    ``keypoint_set``: (the start, None), the start ``estimate()`` (run only when the weights read them; with
    ``only``, ``--estimator-only``, no anchor: the estimate is the result), or, for the shipped weights not asked
    for by name, (None, why the fit starts from the triangulated keypoints instead).
    With ``only``, weights that cannot read the keypoints raise MvcapInputError."""
    if keypoint_set in accepted:
        start = estimate()
        return (replace(start, joint_sigma=None) if only else start), None
    if only:
        raise MvcapInputError(
            f"--estimator-only: the shipped estimator reads {', '.join(accepted)}, not these '{keypoint_set}' keypoints"
        )
    return (
        None,
        f"the shipped estimator reads {', '.join(accepted)}, not '{keypoint_set}': the fit starts from the triangulated keypoints",
    )


def gate_warning(gate: dict | None) -> str | None:
    """The warning of an estimator gate record (:attr:`SequenceFit.estimator_gate`) that refused the estimate for
    some weak joint-frames (issue 32: where it disagreed with what was seen, the fit used its prior); None otherwise."""
    if not gate or not gate.get("joint_frames_gated"):
        return None
    return (
        f"the estimator's pose disagreed with the seen keypoints in {gate['frames_gated']} frame(s) where joints lack 2D "
        f"({gate['joint_frames_gated']} of {gate['joint_frames_weak']} weak joint-frames; median visible misfit "
        f"{gate['visible_rms_mm_median']} mm): those joints were fitted without it, from the triangulated keypoints and the priors"
    )


@dataclass(frozen=True)
class UpChoice:
    """The world's up axis of a fit: ``up_axis`` ("+z", "-y", ..., "unknown"), ``record`` (run.json's fit ``up``:
    the finder's evidence, or the given axis with what the finder found) and ``warning`` (a given axis that
    overrides the one found; None otherwise)."""

    up_axis: str
    record: dict
    warning: str | None = None


def choose_up_axis(rig: Rig, tri: Triangulation, up: str | None) -> UpChoice:
    """The up axis of the fit of ``tri``: found from the rig and the triangulated person
    (:func:`mvcap.geometry.up_axis.find_up`), unless given (``up``, ``--up``, normalised: "+z", "-y", ...)."""
    found = find_up(list(rig), tri.keypoints3d, get_keypoint_set(tri.keypoint_set))
    if up is None:
        return UpChoice(found.up_axis, found.record())
    warning = (
        f"--up {up} overrides the up axis found from the data ({found.up_axis})"
        if found.up_axis not in ("unknown", up)
        else None
    )
    return UpChoice(up, {"up_axis": up, "evidence": "--up", "found": found.record()}, warning)
