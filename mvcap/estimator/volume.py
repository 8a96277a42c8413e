"""The cuboid, the back-projection B_c of feature maps into it, and the
aggregation over views.

Volume layout: ``volume[b, c, i, j, k]`` is the voxel whose centre is at
cuboid coordinates ``(x_i, y_j, z_k)`` with ``x_i = (i + 0.5) * side / D - side / 2``
(metres, cuboid frame). The cuboid frame is the canonical frame (+y up), rotated
about +y by the body's yaw when yaw alignment is on; ``cuboid_to_world`` maps
cuboid coordinates to world directions (its columns are the cuboid axes in the
world frame).

Sampling follows mvcap's pixel convention (pixel centres at integer
coordinates, a map of width w spans ``[-0.5, w - 0.5]``): with
``grid_sample(..., align_corners=False)`` the normalised coordinate is
``(2u + 1) / w - 1`` for u and ``(2v + 1) / h - 1`` for v, so non-square maps
are sampled correctly (u by the width, v by the height).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mvcap.errors import MvcapInputError, check_shape
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.config import AGGREGATIONS


def voxel_offsets(size: int, side_m: float, dtype=torch.float32, device=None) -> torch.Tensor:
    """(D, D, D, 3) voxel-centre coordinates in the cuboid frame, metres, centred on 0."""
    c = (torch.arange(size, dtype=dtype, device=device) + 0.5) * (side_m / size) - side_m / 2
    x, y, z = torch.meshgrid(c, c, c, indexing="ij")
    return torch.stack([x, y, z], -1)


def cuboid_points(center: torch.Tensor, cuboid_to_world: torch.Tensor, size: int, side_m: float) -> torch.Tensor:
    """World coordinates of the voxel centres.

    center: (B, 3) cuboid centre, world frame, metres (the triangulated pelvis).
    cuboid_to_world: (B, 3, 3) rotation (columns: cuboid axes in the world).
    Returns (B, D, D, D, 3) world frame, metres.
    """
    check_shape("center", center, (None, 3))
    check_shape("cuboid_to_world", cuboid_to_world, (center.shape[0], 3, 3))
    off = voxel_offsets(size, side_m, center.dtype, center.device)  # (D, D, D, 3)
    return center[:, None, None, None, :] + torch.einsum("bij,xyzj->bxyzi", cuboid_to_world, off)


def pixel_to_grid(uv: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """(..., 2) pixels (u, v) of a (w, h) map -> grid_sample coordinates for align_corners=False."""
    w, h = size
    return torch.stack([(2 * uv[..., 0] + 1) / w - 1, (2 * uv[..., 1] + 1) / h - 1], -1)


def back_project(
    features: torch.Tensor,
    cameras: CameraBatch,
    points: torch.Tensor,
    view_valid: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """B_c: sample every view's feature map at the projection of every point.

    features: (B, V, C, h, w) float; the feature maps.
    cameras: B x V cameras whose K is in *feature-map* pixels (crop/resize the
        image K with :meth:`CameraBatch.cropped` / :meth:`CameraBatch.resized`).
    points: (B, *P, 3) world frame, metres (e.g. (B, D, D, D, 3) voxel centres).
    view_valid: (B, V) bool, False for a view without the person (masked entirely).
    Returns values (B, V, C, *P) (bilinear samples, exactly 0 where masked) and
    mask (B, V, *P) bool: the point projects inside the hull of the map's pixel
    centres ([0, w-1] x [0, h-1], so every sample interpolates real pixels), in
    front of the camera and where the lens model is valid. Masked entries carry
    no evidence: aggregate them with :func:`aggregate`, which excludes them.
    """
    check_shape("features", features, (None, None, None, None, None))
    B, V, C, h, w = features.shape
    if (cameras.batch_size, cameras.num_views) != (B, V):
        raise MvcapInputError(
            f"back_project: features have B={B}, V={V} but cameras have B={cameras.batch_size}, V={cameras.num_views}"
        )
    if points.shape[0] != B or points.shape[-1] != 3:
        raise MvcapInputError(f"back_project: points: expected shape ({B}, ..., 3), got {tuple(points.shape)}")
    P = points.shape[1:-1]
    flat = points.reshape(B, -1, 3).to(cameras.K.dtype)
    uv, valid = cameras.project(flat)  # (B, V, N, 2), (B, V, N)
    inside = (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= h - 1)
    mask = valid & inside
    if view_valid is not None:
        check_shape("view_valid", view_valid, (B, V))
        mask = mask & view_valid.bool()[..., None]
    grid = pixel_to_grid(uv, (w, h)).to(features.dtype)
    # masked samples go far outside the map, where zero padding returns exactly 0 (no extra pass)
    grid = torch.where(mask[..., None], grid, torch.full_like(grid, -3.0))
    N = flat.shape[1]
    sampled = F.grid_sample(
        features.reshape(B * V, C, h, w),
        grid.reshape(B * V, 1, N, 2),
        mode="bilinear",
        padding_mode="zeros",
        align_corners=False,
    )  # (B*V, C, 1, N)
    return sampled.reshape(B, V, C, *P), mask.reshape(B, V, *P)


def aggregate(
    values: torch.Tensor,
    mask: torch.Tensor,
    method: str = "softmax",
    confidence: torch.Tensor | None = None,
    masked_are_zero: bool = False,
) -> torch.Tensor:
    """Fuse per-view volumes into one, excluding masked views per voxel.

    values: (B, V, C, *P); mask: (B, V, *P) bool (False = no evidence from that view).
    method:
      "softmax": the paper's ``sum_c softmax_c(V_c) * V_c``, per voxel and channel,
          the softmax taken over the unmasked views only;
      "mean": the average over unmasked views;
      "confidence": ``sum_c w_c V_c / sum_c w_c`` over unmasked views, with
          ``confidence`` (B, V) or (B, V, *P) non-negative weights (e.g. the mean
          detection confidence of each view).
    masked_are_zero: promise that masked entries of ``values`` are exactly 0 (as
        :func:`back_project` returns them), which saves a pass over the volume.
    Returns (B, C, *P); voxels seen by no view are 0. Without the promise, masked
    entries of ``values`` (even inf/NaN) do not affect the result or its gradient.
    """
    if method not in AGGREGATIONS:
        raise MvcapInputError(f"aggregate: method '{method}' (expected one of {', '.join(AGGREGATIONS)})")
    B, V, C = values.shape[:3]
    P = values.shape[3:]
    check_shape("mask", mask, (B, V, *P))
    m = mask.bool()[:, :, None]  # (B, V, 1, *P)
    zero = torch.zeros((), dtype=values.dtype, device=values.device)
    clean = values if masked_are_zero else torch.where(m, values, zero)
    if method == "softmax":
        # masked views get logit -inf; a voxel no view sees keeps its zeros (uniform weights x 0 = 0)
        seen = m.any(1, keepdim=True)
        logits = torch.where(m | ~seen, clean, torch.full((), float("-inf"), dtype=values.dtype, device=values.device))
        weights = torch.softmax(logits, 1)
        if weights.requires_grad:
            return (weights * clean).sum(1)
        return weights.mul_(clean).sum(1)  # in place: one large allocation fewer
    if method == "mean":
        count = m.sum(1).clamp_min(1).to(values.dtype)
        return clean.sum(1) / count
    if confidence is None:
        raise MvcapInputError("aggregate: method 'confidence' needs confidence weights (B, V) or (B, V, *P)")
    conf = confidence.to(values.dtype)
    if conf.shape == (B, V):
        conf = conf.reshape(B, V, *([1] * len(P)))
    check_shape("confidence", conf, (B, V, *([None] * len(P))))
    wv = conf.clamp_min(0.0)[:, :, None] * m.to(values.dtype)
    weights = wv / wv.sum(1, keepdim=True).clamp_min(1e-12)
    return (weights * clean).sum(1)
