"""Keypoint heatmaps: the e2D input of the default "heatmaps" mode.

The detector's 2D keypoints and confidences become one Gaussian per keypoint,
scaled by its confidence, in a square crop around the person. The crop's
camera is the image camera with K updated for the crop (see
:mod:`mvcap.calib.camera_batch`), so the network never needs the image.
"""

from __future__ import annotations

import torch

import numpy as np

from mvcap.errors import MvcapInputError, check_shape
from mvcap.calib.camera_batch import CameraBatch, crop_affine
from mvcap.estimator.config import EstimatorConfig
from mvcap.skeletons import CANONICAL25, canonical_index, get_keypoint_set


def person_boxes(
    keypoints: torch.Tensor,
    image_size: torch.Tensor | tuple[int, int] | None = None,
    scale: float = 1.25,
    min_side_px: float = 32.0,
    min_confidence: float = 0.1,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Square crop boxes around the person's 2D keypoints.

    keypoints: (..., J, 3) float; u, v in image pixels, confidence in [0, 1]
        (NaN or confidence < ``min_confidence`` = not seen).
    image_size: (w, h) or (..., 2), used for views without keypoints (the box is
        then the centred square of side max(w, h)); None gives a unit box there.
    Returns boxes (..., 4) (u0, v0, u1, v1) edges in pixels, square, side =
    ``scale`` x the larger side of the keypoints' bounding box (at least
    ``min_side_px``), and present (...,) bool: at least two keypoints seen.
    """
    check_shape("keypoints", keypoints, (..., None, 3))
    uv, conf = keypoints[..., :2], keypoints[..., 2]
    seen = torch.isfinite(uv).all(-1) & torch.isfinite(conf) & (conf >= min_confidence)
    big = torch.finfo(keypoints.dtype).max
    lo = torch.where(seen[..., None], uv, torch.full_like(uv, big)).amin(-2)
    hi = torch.where(seen[..., None], uv, torch.full_like(uv, -big)).amax(-2)
    present = seen.sum(-1) >= 2
    centre = (lo + hi) / 2
    side = ((hi - lo).amax(-1) * scale).clamp_min(min_side_px)
    if image_size is not None:
        size = torch.as_tensor(image_size, dtype=keypoints.dtype, device=keypoints.device).expand(*present.shape, 2)
        fallback_centre = (size - 1) / 2
        fallback_side = size.amax(-1)
    else:
        fallback_centre = torch.zeros_like(centre)
        fallback_side = torch.ones_like(side)
    centre = torch.where(present[..., None], centre, fallback_centre)
    side = torch.where(present, side, fallback_side)
    half = side[..., None] / 2
    return torch.cat([centre - half, centre + half], -1), present


def render_heatmaps(
    keypoints: torch.Tensor, boxes: torch.Tensor, size: int = 64, sigma_px: float = 2.0
) -> torch.Tensor:
    """One Gaussian per keypoint, scaled by its confidence, in each crop.

    keypoints: (..., J, 3) u, v image pixels + confidence in [0, 1] (NaN = not seen).
    boxes: (..., 4) (u0, v0, u1, v1) crop edges in image pixels.
    size: side of the square output, pixels; sigma_px: Gaussian sigma in output pixels.
    Returns (..., J, size, size) float, peak value = confidence at the keypoint's
    crop position (pixel centres at integer coordinates).
    """
    check_shape("keypoints", keypoints, (..., None, 3))
    check_shape("boxes", boxes, (*keypoints.shape[:-2], 4))
    A = crop_affine(boxes, (size, size)).to(keypoints.dtype)  # (..., 3, 3)
    u = A[..., 0:1, 0] * keypoints[..., 0] + A[..., 0:1, 2]  # (..., J)
    v = A[..., 1:2, 1] * keypoints[..., 1] + A[..., 1:2, 2]
    conf = keypoints[..., 2]
    ok = torch.isfinite(u) & torch.isfinite(v) & torch.isfinite(conf)
    conf = torch.where(ok, conf.clamp(0.0, 1.0), torch.zeros_like(conf))
    u = torch.where(ok, u, torch.full_like(u, -1e4))
    v = torch.where(ok, v, torch.full_like(v, -1e4))
    grid = torch.arange(size, dtype=keypoints.dtype, device=keypoints.device)
    gx = torch.exp(-((grid - u[..., None]) ** 2) / (2 * sigma_px**2))  # (..., J, S)
    gy = torch.exp(-((grid - v[..., None]) ** 2) / (2 * sigma_px**2))
    return conf[..., None, None] * gy[..., :, None] * gx[..., None, :]


def heatmap_inputs(
    keypoints: torch.Tensor,
    cameras: CameraBatch,
    image_size: torch.Tensor | tuple[int, int],
    config: EstimatorConfig = EstimatorConfig(),
    planes: torch.Tensor | None = None,
) -> tuple[torch.Tensor, CameraBatch, torch.Tensor]:
    """Detections -> the heatmap network's inputs.

    keypoints: (B, V, J, 3) u, v image pixels + confidence (NaN = not seen).
    cameras: the B x V image cameras (K in image pixels).
    image_size: (w, h) or (B, V, 2) image sizes in pixels.
    config: the crops and heatmaps it reads: ``heatmap_size`` S (pixels), ``heatmap_sigma_px``, ``crop_scale``,
        ``min_crop_px`` and ``min_confidence`` (:func:`person_boxes`, :func:`render_heatmaps`).
    planes: (P,) or (B, P) values of constant channels appended after the J heatmaps (the source's mask
        and identity, :func:`source_planes`), or None.
    Returns heatmaps (B, V, J + P, S, S), the crops' cameras (K in heatmap
    pixels) and present (B, V) bool (views where the person was detected).
    """
    check_shape("keypoints", keypoints, (cameras.batch_size, cameras.num_views, None, 3))
    size = config.heatmap_size
    kp = keypoints.to(cameras.K.dtype)
    boxes, present = person_boxes(kp, image_size, config.crop_scale, config.min_crop_px, config.min_confidence)
    heat = render_heatmaps(kp, boxes, size, config.heatmap_sigma_px)
    if planes is not None:
        B, V = heat.shape[:2]
        planes = planes.to(heat).expand(B, -1)  # (B, P)
        const = planes[:, None, :, None, None].expand(B, V, -1, size, size)
        heat = torch.cat([heat, const], 2)
    return heat, cameras.cropped(boxes, (size, size)), present


def canonical_keypoints(keypoints: torch.Tensor, source: str) -> torch.Tensor:
    """(..., K, 3) keypoints of the set ``source`` -> (..., 25, 3) in the order of
    :data:`~mvcap.skeletons.CANONICAL25`; NaN position and confidence 0 where the set lacks a joint."""
    kset = get_keypoint_set(source)
    check_shape("keypoints", keypoints, (..., len(kset), 3))
    index = canonical_index(kset)
    have = torch.as_tensor(index >= 0)
    picked = keypoints[..., torch.as_tensor(np.maximum(index, 0)), :]
    gone = torch.tensor([float("nan"), float("nan"), 0.0], dtype=keypoints.dtype, device=keypoints.device)
    return torch.where(have.to(keypoints.device)[:, None], picked, gone)


def canonical_points(
    body_model: torch.nn.Module,
    vertices: torch.Tensor,
    joints: torch.Tensor,
    sources: list[str],
    fill: torch.Tensor | None = None,
) -> torch.Tensor:
    """Each sample's landmarks in its own keypoint set, in the canonical order: vertices (B, N, 3) and
    joints (B, J, 3) of a posed body model (mvcap.body.BodyModel), sources (B,) set names -> (B, 25, 3)
    metres; a joint the sample's set lacks is NaN, or ``fill`` (B, 3) (e.g. the pelvis, so that
    losses see finite points where the target is missing)."""
    B = len(sources)
    out = torch.full((B, len(CANONICAL25), 3), float("nan"), dtype=vertices.dtype, device=vertices.device)
    if fill is not None:
        out = fill[:, None].expand(-1, len(CANONICAL25), -1).clone()
    for name in sorted(set(sources)):
        rows = torch.as_tensor([b for b, s in enumerate(sources) if s == name], device=vertices.device)
        reg = body_model.regressor(name)
        kp = reg.apply(vertices[rows][:, torch.as_tensor(reg.vertex_index, device=vertices.device)], joints[rows])
        index = canonical_index(get_keypoint_set(name))
        have = torch.as_tensor(np.flatnonzero(index >= 0), device=vertices.device)
        out[rows[:, None], have[None]] = kp[:, torch.as_tensor(index[index >= 0], device=vertices.device)]
    return out


def source_planes(source: str, sources: tuple[str, ...]) -> torch.Tensor:
    """(25 + S,) float: 1 for each canonical joint the set ``source`` has, then a one-hot of ``source`` in ``sources``."""
    if source not in sources:
        raise MvcapInputError(f"keypoint set '{source}': these estimator weights read {', '.join(sources)}")
    have = torch.as_tensor(canonical_index(get_keypoint_set(source)) >= 0, dtype=torch.float32)
    onehot = torch.zeros(len(sources))
    onehot[sources.index(source)] = 1.0
    return torch.cat([have, onehot])


def estimator_inputs(
    config: EstimatorConfig,
    keypoints: torch.Tensor,
    source: str,
    cameras: CameraBatch,
    image_size: torch.Tensor | tuple[int, int],
    sample_sources: list[str] | None = None,
) -> tuple[torch.Tensor, CameraBatch, torch.Tensor]:
    """2D detections of the keypoint set ``source`` -> the heatmap network's inputs, as :func:`heatmap_inputs`
    (keypoints (B, V, K, 3) image pixels + confidence); weights that read several sets get the canonical
    joints with the source's planes. ``source`` "canonical25": the keypoints are canonical already, each
    sample from the set ``sample_sources[b]`` (a training batch that mixes sources)."""
    if source == CANONICAL25.name and config.canonical:
        if sample_sources is None or len(sample_sources) != keypoints.shape[0]:
            raise MvcapInputError("canonical keypoints need each sample's keypoint set (sample_sources)")
        planes = torch.stack([source_planes(s, config.sources) for s in sample_sources])  # (B, P)
        return heatmap_inputs(keypoints, cameras, image_size, config, planes)
    if not config.reads(source):
        raise MvcapInputError(
            f"these estimator weights read keypoint set(s) {', '.join(config.accepted)}, but the detections are '{source}'"
        )
    planes = None
    if config.canonical:
        keypoints, planes = canonical_keypoints(keypoints, source), source_planes(source, config.sources)
    return heatmap_inputs(keypoints, cameras, image_size, config, planes)
