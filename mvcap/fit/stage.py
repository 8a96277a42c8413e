"""The fit stage: from detections and triangulation to one SMPL result.

Starting point: the body placed on the triangulated keypoints (orientation
from hips and shoulders, translation from the pelvis), or, when given, the
learned estimator's per-frame estimate (:mod:`mvcap.estimator.inference`). Then the multi-view
refinement of :mod:`mvcap.fit.refine` (or, with ``refine=False``, only its
first stage, the fit to the triangulated keypoints). Frames seen by fewer than
two views are flagged invalid, never invented.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from mvcap.body.model import BodyModel
from mvcap.calib.camera import Rig
from mvcap.detect.keypoints import SMPL24, get_keypoint_set
from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.export.smpl_npz import SmplResult
from mvcap.fit.filters import jitter, smooth_params
from mvcap.fit.params import BodyParams, init_from_keypoints3d
from mvcap.fit.refine import RefineConfig, median_error_per_view, refine
from mvcap.geometry.triangulation import Triangulation

N_BETAS = 10


def stack_keypoints(rig: Rig, detections: dict[str, Detections]) -> np.ndarray:
    """(T, V, K, 3) pixels + confidence in rig order; confidence 0 where no person."""
    kp = np.stack([detections[n].keypoints for n in rig.names], axis=1).astype(np.float64)
    present = np.stack([detections[n].present for n in rig.names], axis=1)
    kp[..., 2] = np.where(present[..., None], kp[..., 2], 0.0)
    return kp


def fit_sequence(
    model: BodyModel,
    rig: Rig,
    detections: dict[str, Detections],
    tri: Triangulation,
    pose_prior: torch.nn.Module,
    config: RefineConfig = RefineConfig(),
    refine_2d: bool = True,
    on_step=None,
    filter_method: str = "none",
    fps: float = 30.0,
    init: BodyParams | None = None,
) -> tuple[BodyParams, np.ndarray, np.ndarray, dict]:
    """Fit one body to the whole sequence.

    on_step: called with 1 after every loss evaluation (for progress).
    filter_method: temporal filter of the fitted body (see :mod:`mvcap.fit.filters`); fps: the true frame rate.
    init: starting parameters for the T frames (e.g. the estimator's); None: placed on the triangulated keypoints.
    Returns (params, valid (T,) bool, reproj_error_px (T, V), jitter {"fit", "filtered"} in m/s²).
    """
    kset = get_keypoint_set(tri.keypoint_set)
    kp2d = stack_keypoints(rig, detections)
    rest = model.rest_joints(torch.zeros(1, N_BETAS))[0].double().numpy()
    start, ok = init_from_keypoints3d(tri.keypoints3d, kset, rest, model.parents, N_BETAS)
    if init is not None:
        if init.n_frames != tri.n_frames:
            raise MvcapInputError(f"fit: the starting parameters have {init.n_frames} frames, the triangulation {tri.n_frames}")
        betas = np.zeros(N_BETAS)
        n = min(N_BETAS, init.betas.shape[0])
        betas[:n] = init.betas[:n]
        start = replace(init, betas=betas)
    init = start
    cfg = config if refine_2d else replace(config, iterations=0)
    params, quality = refine(model, rig, kp2d, kset, init, pose_prior, tri.keypoints3d, cfg, on_step)
    valid = quality.valid & ok & tri.pelvis_valid
    reproj = np.where(valid[:, None], quality.reproj_error_px, np.nan)
    jit = {"fit": jitter(body_joints(model, params) * np.where(valid[:, None, None], 1, np.nan), fps)}
    if filter_method != "none":
        params = smooth_params(params, fps, filter_method, valid)
        jit["filtered"] = jitter(body_joints(model, params) * np.where(valid[:, None, None], 1, np.nan), fps)
        with torch.no_grad():  # the reprojection error of what is reported
            out = model.keypoints(*_tensors(model, params), kset)
        uv = np.stack([cam.project(out.double().numpy()) for cam in rig], 1)  # (T, V, K, 2)
        err = np.linalg.norm(uv - kp2d[..., :2], axis=-1)
        reproj = np.where(valid[:, None], median_error_per_view(err, kp2d[..., 2] >= config.min_confidence), np.nan)
    return params, valid, reproj, jit


def _tensors(model: BodyModel, params: BodyParams):
    f = lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=model.dtype)  # noqa: E731
    T = params.n_frames
    return f(params.global_orient), f(params.body_pose), f(np.repeat(params.betas[None], T, 0)), f(params.transl)


def body_joints(model: BodyModel, params: BodyParams) -> np.ndarray:
    """(T, 24, 3) SMPL joints of ``params``, metres."""
    with torch.no_grad():
        return model.keypoints(*_tensors(model, params), SMPL24).double().numpy()


def make_result(
    model: BodyModel,
    params: BodyParams,
    valid: np.ndarray,
    reproj_error_px: np.ndarray,
    tri: Triangulation,
    fps: float,
    up_axis: str,
) -> SmplResult:
    """Everything smpl.npz holds; invalid frames get NaN joints and keypoints."""
    with torch.no_grad():
        out = model(*_tensors(model, params), keypoint_set=tri.keypoint_set)
    nan = np.where(valid[:, None, None], 1.0, np.nan)
    kset = get_keypoint_set(tri.keypoint_set)
    return SmplResult(
        poses=params.poses,
        trans=params.transl,
        betas=params.betas,
        joints=out.joints.double().numpy() * nan,
        model_keypoints=out.keypoints.double().numpy() * nan,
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
    )
