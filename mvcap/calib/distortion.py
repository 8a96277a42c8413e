"""Camera projection with OpenCV distortion, in torch (differentiable) and numpy.

Convention (OpenCV): world->camera ``x_cam = R @ X + t``; camera +x right, +y
down, +z forward; pixels (u, v) from the centre of the top-left pixel.

Distortion coefficients follow OpenCV's order and lengths:

* pinhole, 4/5/8/12/14 values: ``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tauX tauY]]]]``
  (radial, rational, thin-prism, tilted sensor), as ``cv2.projectPoints``;
* fisheye (Kannala-Brandt), 4 values ``k1 k2 k3 k4``, as ``cv2.fisheye.projectPoints``.

The numpy functions call the torch ones in float64, so both give the same numbers.
"""

from __future__ import annotations

import numpy as np
import torch

PINHOLE_DIST_LENGTHS = (0, 4, 5, 8, 12, 14)
FISHEYE_DIST_LENGTHS = (0, 4)
_NEWTON_ITERS = 30


def _pad14(dist: torch.Tensor) -> torch.Tensor:
    """(..., n) -> (..., 14) zero-padded OpenCV coefficients."""
    n = dist.shape[-1]
    if n == 14:
        return dist
    pad = torch.zeros(*dist.shape[:-1], 14 - n, dtype=dist.dtype, device=dist.device)
    return torch.cat([dist, pad], dim=-1)


def _tilt_matrix(tau_x: torch.Tensor, tau_y: torch.Tensor) -> torch.Tensor:
    """OpenCV's computeTiltProjectionMatrix, batched: (...,) -> (..., 3, 3)."""
    cx, sx, cy, sy = torch.cos(tau_x), torch.sin(tau_x), torch.cos(tau_y), torch.sin(tau_y)
    one, zero = torch.ones_like(cx), torch.zeros_like(cx)
    rot_x = torch.stack([one, zero, zero, zero, cx, sx, zero, -sx, cx], -1).reshape(*cx.shape, 3, 3)
    rot_y = torch.stack([cy, zero, -sy, zero, one, zero, sy, zero, cy], -1).reshape(*cx.shape, 3, 3)
    rxy = rot_y @ rot_x
    proj_z = torch.stack(
        [rxy[..., 2, 2], zero, -rxy[..., 0, 2], zero, rxy[..., 2, 2], -rxy[..., 1, 2], zero, zero, one], -1
    ).reshape(*cx.shape, 3, 3)
    return proj_z @ rxy


def _distort_pinhole_core(x: torch.Tensor, y: torch.Tensor, d: torch.Tensor):
    """Radial/rational/tangential/prism part. x, y (..., N); d (..., 14) -> xd, yd (..., N)."""
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = (d[..., i : i + 1] for i in range(12))
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4
    return xd, yd


def distort_normalized(xy: torch.Tensor, dist: torch.Tensor, fisheye: bool = False) -> torch.Tensor:
    """Apply distortion to normalised image coordinates.

    xy: (..., N, 2) ideal normalised coordinates (x/z, y/z).
    dist: (..., n) OpenCV coefficients (batch dims broadcast with xy's).
    Returns (..., N, 2) distorted normalised coordinates (before K).
    """
    x, y = xy[..., 0], xy[..., 1]
    if dist.shape[-1] == 0:
        return xy
    if fisheye:
        k = dist
        r = torch.sqrt(x * x + y * y + 1e-30)
        theta = torch.atan(r)
        t2 = theta * theta
        theta_d = theta * (1 + t2 * (k[..., 0:1] + t2 * (k[..., 1:2] + t2 * (k[..., 2:3] + t2 * k[..., 3:4]))))
        scale = theta_d / r
        return torch.stack([x * scale, y * scale], -1)
    d = _pad14(dist)
    xd, yd = _distort_pinhole_core(x, y, d)
    if bool((d[..., 12:14] != 0).any()):
        T = _tilt_matrix(d[..., 12], d[..., 13])  # (..., 3, 3)
        v = torch.stack([xd, yd, torch.ones_like(xd)], -1) @ T.transpose(-1, -2)  # (..., N, 3)
        w = v[..., 2]
        w = torch.where(w == 0, torch.ones_like(w), w)
        xd, yd = v[..., 0] / w, v[..., 1] / w
    return torch.stack([xd, yd], -1)


def world_to_camera(points: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """(..., N, 3) world points -> (..., N, 3) camera coordinates, ``R @ X + t``."""
    return points @ R.transpose(-1, -2) + t[..., None, :]


def project_points(
    points: torch.Tensor,
    K: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    dist: torch.Tensor,
    fisheye: bool = False,
) -> torch.Tensor:
    """Project world points to distorted pixels; differentiable in every input.

    points: (..., N, 3) metres, world frame.
    K: (..., 3, 3) pixels; R: (..., 3, 3) world->camera; t: (..., 3) metres;
    dist: (..., n) OpenCV coefficients. Leading dims broadcast (e.g. V cameras).
    Returns (..., N, 2) pixels (u, v). Points at or behind the camera plane
    (z <= 0) give meaningless pixels: check depth with :func:`world_to_camera`.
    """
    xc = world_to_camera(points, R, t)
    z = xc[..., 2:3]
    z = torch.where(z.abs() < 1e-12, torch.full_like(z, 1e-12), z)
    xy = xc[..., :2] / z
    xyd = distort_normalized(xy, dist, fisheye)
    return apply_intrinsics(xyd, K)


def apply_intrinsics(xy: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """(..., N, 2) normalised -> pixels with K (..., 3, 3), skew included."""
    u = K[..., 0:1, 0] * xy[..., 0] + K[..., 0:1, 1] * xy[..., 1] + K[..., 0:1, 2]
    v = K[..., 1:2, 1] * xy[..., 1] + K[..., 1:2, 2]
    return torch.stack([u, v], -1)


def remove_intrinsics(uv: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """(..., N, 2) pixels -> normalised coordinates (inverse of :func:`apply_intrinsics`)."""
    fx, s, cx = K[..., 0:1, 0], K[..., 0:1, 1], K[..., 0:1, 2]
    fy, cy = K[..., 1:2, 1], K[..., 1:2, 2]
    y = (uv[..., 1] - cy) / fy
    x = (uv[..., 0] - cx - s * y) / fx
    return torch.stack([x, y], -1)


def undistort_normalized(xyd: torch.Tensor, dist: torch.Tensor, fisheye: bool = False) -> torch.Tensor:
    """Invert :func:`distort_normalized` (Newton iterations, float64 inside).

    xyd: (..., N, 2) distorted normalised coordinates -> (..., N, 2) ideal ones.
    Accurate to ~1e-12 inside the region where the distortion is monotonic.
    """
    if dist.shape[-1] == 0:
        return xyd
    out_dtype = xyd.dtype
    xyd = xyd.double()
    dist = dist.double()
    if fisheye:
        k = dist
        theta_d = torch.linalg.norm(xyd, dim=-1)
        theta = theta_d.clone()
        k1, k2, k3, k4 = (k[..., i : i + 1] for i in range(4))
        for _ in range(_NEWTON_ITERS):
            t2 = theta * theta
            f = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d
            df = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + 9 * t2 * k4)))
            theta = theta - f / df
            if float(f.abs().max()) < 1e-15:
                break
        scale = torch.where(theta_d > 1e-15, torch.tan(theta) / theta_d.clamp_min(1e-300), torch.ones_like(theta))
        return (xyd * scale[..., None]).to(out_dtype)
    d = _pad14(dist)
    target = xyd
    if bool((d[..., 12:14] != 0).any()):
        T = _tilt_matrix(d[..., 12], d[..., 13])
        v = torch.stack([xyd[..., 0], xyd[..., 1], torch.ones_like(xyd[..., 0])], -1) @ torch.linalg.inv(T).transpose(
            -1, -2
        )
        target = v[..., :2] / v[..., 2:3]
    x, y = target[..., 0].clone(), target[..., 1].clone()
    h = 1e-7
    for _ in range(_NEWTON_ITERS):
        fx, fy = _distort_pinhole_core(x, y, d)
        rx, ry = fx - target[..., 0], fy - target[..., 1]
        if float(torch.maximum(rx.abs(), ry.abs()).max()) < 1e-15:
            break
        ax, ay = _distort_pinhole_core(x + h, y, d)
        bx, by = _distort_pinhole_core(x, y + h, d)
        j11, j21 = (ax - fx) / h, (ay - fy) / h
        j12, j22 = (bx - fx) / h, (by - fy) / h
        det = j11 * j22 - j12 * j21
        det = torch.where(det.abs() < 1e-12, torch.full_like(det, 1e-12), det)
        x = x - (j22 * rx - j12 * ry) / det
        y = y - (-j21 * rx + j11 * ry) / det
    return torch.stack([x, y], -1).to(out_dtype)


def undistort_pixels(
    uv: torch.Tensor, K: torch.Tensor, dist: torch.Tensor, fisheye: bool = False, normalized: bool = False
) -> torch.Tensor:
    """Distorted pixels (..., N, 2) -> undistorted pixels in the same K, or
    normalised coordinates when ``normalized`` (as ``cv2.undistortPoints``)."""
    xy = undistort_normalized(remove_intrinsics(uv, K), dist, fisheye)
    return xy if normalized else apply_intrinsics(xy, K)


# --- numpy wrappers -------------------------------------------------------------


def _t(a) -> torch.Tensor:
    return torch.from_numpy(np.array(a, dtype=np.float64))


def project_points_np(points, K, R, t, dist, fisheye: bool = False) -> np.ndarray:
    """numpy float64 version of :func:`project_points` (same shapes)."""
    return project_points(_t(points), _t(K), _t(R), _t(t), _t(dist), fisheye).numpy()


def undistort_pixels_np(uv, K, dist, fisheye: bool = False, normalized: bool = False) -> np.ndarray:
    """numpy float64 version of :func:`undistort_pixels` (same shapes)."""
    return undistort_pixels(_t(uv), _t(K), _t(dist), fisheye, normalized).numpy()
