"""Running a trained estimator over a sequence: detections + triangulation -> SMPL parameters.

Per frame, the cuboid is centred on the triangulated pelvis (the midpoint of
the hips, as in training) and aligned with the canonical frame estimated once
for the sequence from the rig and the triangulated keypoints. Frames are
independent; they are batched only for speed.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import torch

from mvcap.calib.camera import Rig
from mvcap.skeletons import get_keypoint_set
from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.canonical import body_yaw, estimate_canonical_frame
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import estimator_inputs
from mvcap.estimator.network import VolumetricEstimator
from mvcap.estimator.weights import load_estimator
from mvcap.body.params import BodyParams
from mvcap.geometry.observations import Observations
from mvcap.rotations import matrix_to_axis_angle
from mvcap.geometry.triangulation import Triangulation

__all__ = ["Estimate", "InferenceSettings", "estimate_sequence", "load_estimator", "robust_centres"]


def _stack_detections(rig: Rig, detections: dict[str, Detections], keypoint_set: str) -> np.ndarray:
    """(T, V, K, 3) pixels + confidence in rig order; NaN / confidence 0 where the person is absent."""
    missing = [n for n in rig.names if n not in detections]
    if missing:
        raise MvcapInputError(f"estimate_sequence: no detections for camera(s) {', '.join(missing)}")
    for n in rig.names:
        if detections[n].keypoint_set != keypoint_set:
            raise MvcapInputError(
                f"estimate_sequence: camera '{n}' has '{detections[n].keypoint_set}' keypoints, the triangulation '{keypoint_set}'"
            )
    lengths = {n: len(detections[n].keypoints) for n in rig.names}
    if len(set(lengths.values())) != 1:
        raise MvcapInputError(f"estimate_sequence: cameras have different frame counts {lengths} (sync them first)")
    return np.array(Observations.from_detections(detections, rig.names).keypoints)


def _nearest_fill(values: np.ndarray, ok: np.ndarray) -> np.ndarray:
    good = np.flatnonzero(ok)
    nearest = good[np.abs(np.arange(len(ok))[:, None] - good[None]).argmin(axis=1)]
    return values[nearest]


def robust_centres(pelvis: np.ndarray, valid: np.ndarray, window: int = 7, max_jump_m: float = 0.1) -> np.ndarray:
    """Cuboid centres for T frames from the triangulated pelvis, robust to its outliers and gaps.

    pelvis: (T, 3) metres (the midpoint of the triangulated hips, or rebuilt from one hip and the trunk);
    valid: (T,) bool. A frame's pelvis further than ``max_jump_m`` from the median of the valid pelvises
    within ``window`` frames around it (a hip mis-triangulated in that frame) is replaced by that median;
    frames without one are interpolated linearly between their valid neighbours (the nearest one at
    the ends). Returns (T, 3) metres; needs at least one valid frame.
    """
    P = np.where(valid[:, None], np.asarray(pelvis, np.float64), np.nan)
    T, half = len(P), max(int(window) // 2, 1)
    pad = np.pad(P, ((half, half), (0, 0)), constant_values=np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1, axis=0)  # (T, 3, W)
    enough = np.isfinite(windows[:, 0]).sum(-1) >= 3
    with warnings.catch_warnings():  # all-NaN windows (long gaps) give NaN, which is what is wanted
        warnings.simplefilter("ignore", RuntimeWarning)
        local = np.nanmedian(windows, axis=-1)  # (T, 3)
    far = valid & enough & (np.linalg.norm(P - local, axis=-1) > max_jump_m)
    P[far] = local[far]
    ok = np.isfinite(P).all(1)
    t = np.arange(T)
    return np.stack([np.interp(t, t[ok], P[ok, i]) for i in range(3)], -1)


@dataclass(frozen=True)
class Estimate:
    """The estimator's output for a sequence.

    params: world-frame :class:`BodyParams` (see :func:`estimate_sequence`).
    joint_sigma: (T, 24) the network's own expected error of each SMPL joint, metres.
    centres: (T, 3) the cuboid centres used, metres.
    estimated: (T,) bool, the frames estimated (params and joint_sigma are NaN in the others).
    """

    params: BodyParams
    joint_sigma: np.ndarray
    centres: np.ndarray
    estimated: np.ndarray


@dataclass(frozen=True)
class InferenceSettings:
    """How :func:`estimate_sequence` runs the network: ``batch_size`` frames per forward pass, on ``device``
    ("cpu" or "cuda"), with ``bf16`` the CNNs under bfloat16 autocast."""

    batch_size: int = 16
    device: str | torch.device = "cpu"
    bf16: bool = False


def _device(device: str | torch.device) -> torch.device:
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise MvcapInputError(f"estimator device '{device}' (expected cpu or cuda)") from None
    if dev.type not in ("cpu", "cuda"):
        raise MvcapInputError(f"estimator device '{device}' (expected cpu or cuda)")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise MvcapInputError(f"estimator device '{device}': CUDA is not available on this machine (use cpu)")
    return dev


@torch.no_grad()
def estimate_sequence(
    network: VolumetricEstimator,
    config: EstimatorConfig,
    rig: Rig,
    detections: dict[str, Detections],
    triangulation: Triangulation,
    settings: InferenceSettings = InferenceSettings(),
    frames: np.ndarray | None = None,
) -> Estimate:
    """Estimate SMPL parameters for the frames of a synchronised sequence (every frame, or those of ``frames``).

    network, config: from :func:`load_estimator` (mode "heatmaps"; the "rgb" mode needs images).
    rig: the V calibrated cameras; detections: camera name -> its synchronised 2D keypoints (T frames).
    triangulation: the triangulation stage's output for the same T frames (pelvis, keypoints3d).
    settings: how the network runs (:class:`InferenceSettings`).
    frames: (T,) bool, the frames to estimate (None: all; frames are independent, so a frame's estimate does not
    depend on which others are estimated, but for the shape's median).
    The detections may be of any keypoint set the weights read (``config.accepted``).
    Returns an :class:`Estimate` whose params are world-frame: global_orient (T, 3), body_pose (T, 23, 3)
    axis-angle, betas (num_betas,) (the median over the estimated frames with a triangulated pelvis, or over
    the estimated frames when none has one), transl (T, 3) metres for those betas; NaN in the frames not
    estimated. The cuboid is centred by :func:`robust_centres` (from every frame); frames without a
    triangulated pelvis are estimated around the centre interpolated from their neighbours.
    """
    source = triangulation.keypoint_set
    batch_size, bf16 = settings.batch_size, settings.bf16
    kp2d, ok = _checked_inputs(config, rig, detections, triangulation, batch_size)
    centre = robust_centres(np.asarray(triangulation.pelvis, np.float64), ok)
    w2c, yaw_all = _cuboid_frame(config, rig, triangulation)
    device = _device(settings.device)
    dt = torch.float32
    network = network.to(device).eval()
    sizes = torch.tensor([cam.size for cam in rig], dtype=dt)  # (V, 2)
    w2c_t = torch.tensor(w2c, dtype=dt, device=device)
    T = triangulation.n_frames
    chosen = np.ones(T, bool) if frames is None else _chosen_frames(frames, T)
    index = np.flatnonzero(chosen)
    rots, betas, pelvis, sigmas = [], [], [], []
    for start in range(0, len(index), int(batch_size)):
        sl = index[start : start + int(batch_size)]
        B = len(sl)
        cams = CameraBatch.from_cameras(list(rig), B, dtype=dt)
        kp = torch.tensor(kp2d[sl], dtype=dt)
        heat, crop_cams, present = estimator_inputs(config, kp, source, cams, sizes.expand(B, -1, -1))
        conf = torch.nan_to_num(kp[..., 2]).mean(-1)
        yaw = torch.tensor(yaw_all[sl], dtype=dt, device=device) if yaw_all is not None else None
        out = network(
            heat.to(device),
            crop_cams.to(device=device),
            torch.tensor(centre[sl], dtype=dt, device=device),
            w2c_t,
            present.to(device),
            conf.to(device),
            yaw,
            bf16,
        )
        rots.append(torch.cat([out.global_orient[:, None], out.body_pose], 1).double().cpu())
        betas.append(out.betas.double().cpu())
        pelvis.append(out.pelvis.double().cpu())
        sigmas.append(out.joint_sigma.double().cpu())
    n = len(index)
    aa = np.full((T, 24, 3), np.nan)
    aa[index] = matrix_to_axis_angle(torch.cat(rots).reshape(-1, 3, 3)).reshape(n, 24, 3).numpy()
    beta_all = torch.cat(betas).numpy()
    shape = np.median(beta_all[ok[index]] if ok[index].any() else beta_all, axis=0)
    rest = network.rest_pelvis_at(torch.tensor(shape)).numpy()
    transl = np.full((T, 3), np.nan)
    transl[index] = torch.cat(pelvis).numpy() - rest
    sigma = np.full((T, sigmas[0].shape[1]), np.nan)
    sigma[index] = torch.cat(sigmas).numpy()
    params = BodyParams(global_orient=aa[:, 0].copy(), body_pose=aa[:, 1:].copy(), betas=shape, transl=transl)
    return Estimate(params, sigma, centre, chosen)


def _chosen_frames(frames: np.ndarray, T: int) -> np.ndarray:
    """``frames`` checked: (T,) bool with at least one frame (MvcapInputError otherwise)."""
    chosen = np.asarray(frames, bool)
    if chosen.shape != (T,) or not chosen.any():
        raise MvcapInputError(
            f"estimate_sequence: frames must be a (T,) = ({T},) mask with at least one frame, got shape "
            f"{chosen.shape} with {int(chosen.sum())} frame(s)"
        )
    return chosen


def _checked_inputs(
    config: EstimatorConfig, rig: Rig, detections: dict[str, Detections], triangulation: Triangulation, batch_size: int
) -> tuple[np.ndarray, np.ndarray]:
    """MvcapInputError unless the heatmap weights of ``config`` can run on these inputs (:func:`estimate_sequence`'s);
    returns the detections stacked (T, V, K, 3) in the rig's camera order and ok (T,) bool: frames with a triangulated pelvis."""
    if config.mode != "heatmaps":
        raise MvcapInputError(
            f"estimate_sequence: the estimator's mode is '{config.mode}'; only 'heatmaps' runs from detections"
        )
    source = triangulation.keypoint_set
    if not config.reads(source):
        raise MvcapInputError(
            f"estimate_sequence: the estimator was trained on keypoint set(s) {', '.join(config.accepted)}, the triangulation "
            f"has '{source}'"
        )
    if int(batch_size) < 1:
        raise MvcapInputError(f"estimate_sequence: batch_size {batch_size} (expected >= 1)")
    kp2d = _stack_detections(rig, detections, source)
    T = triangulation.n_frames
    if kp2d.shape[0] != T:
        raise MvcapInputError(f"estimate_sequence: {kp2d.shape[0]} frames of detections but {T} triangulated frames")
    ok = np.asarray(triangulation.pelvis_valid, bool) & np.isfinite(triangulation.pelvis).all(1)
    if not ok.any():
        raise MvcapInputError(
            "estimate_sequence: no frame has a triangulated pelvis (the person is seen by fewer than two views throughout)"
        )
    return kp2d, ok


def _cuboid_frame(
    config: EstimatorConfig, rig: Rig, triangulation: Triangulation
) -> tuple[np.ndarray, np.ndarray | None]:
    """The cuboid's orientation over the sequence: world_to_canonical (3, 3) (the canonical frame, +y up, from the
    cameras and the triangulated keypoints) and, with ``config.align_yaw``, the body's heading (T,) radians about
    canonical +y (frames without both hips take their nearest neighbour's), else None."""
    kset = get_keypoint_set(triangulation.keypoint_set)
    kp3 = np.asarray(triangulation.keypoints3d, np.float64)
    frame = estimate_canonical_frame(list(rig), kp3, kset, config.up_axis_tolerance_deg, config.snap_up)
    w2c = frame.world_to_canonical
    yaw_all = None
    if config.align_yaw:
        kp_can = kp3[..., :3] @ w2c.T
        hips = np.isfinite(kp_can[:, list(kset.hip_indices)]).all((1, 2))
        yaw_all = body_yaw(kp_can, kset)
        if hips.any():
            yaw_all = _nearest_fill(yaw_all, hips)
    return w2c, yaw_all
