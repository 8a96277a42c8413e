"""Cameras as batched tensors (the fit's and the estimator's one camera type in torch), and the intrinsics
of crops and resizes.

Convention (mvcap's, OpenCV's): pixel centres at integer coordinates, so
``u = 0`` is the centre of the first column and the image spans
``[-0.5, w - 0.5] x [-0.5, h - 0.5]``. A *box* is ``(u0, v0, u1, v1)``: the
edges of a crop region in those coordinates (the whole image is
``(-0.5, -0.5, w - 0.5, h - 0.5)``). Cropping a box and resizing it to
``(w_out, h_out)`` maps pixel ``u`` to ``(u - u0) * w_out / (u1 - u0) - 0.5``;
that affine map ``A`` acts after the distortion, so the crop's intrinsics are
exactly ``A @ K`` (skew included) and the distortion coefficients are unchanged.
``cv2.warpAffine(image, A[:2], (w_out, h_out))`` produces the crop itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from mvcap.calib import distortion as D
from mvcap.calib.camera import Camera
from mvcap.errors import MvcapInputError, check_shape

_NEAR_M = 1e-2  # points closer than 1 cm to the camera plane are "behind" it


def crop_affine(box: torch.Tensor, out_size: tuple[int, int]) -> torch.Tensor:
    """The pixel map of a crop + resize.

    box: (..., 4) (u0, v0, u1, v1) crop edges in source pixels (u1 > u0, v1 > v0).
    out_size: (width, height) of the output in pixels.
    Returns (..., 3, 3) ``A`` with ``[u', v', 1] = A @ [u, v, 1]`` (same dtype as box).
    """
    box = torch.as_tensor(box)
    if not box.is_floating_point():
        box = box.double()
    check_shape("box", box, (..., 4))
    w_out, h_out = (int(s) for s in out_size)
    u0, v0, u1, v1 = box.unbind(-1)
    if bool(((u1 - u0) <= 0).any()) or bool(((v1 - v0) <= 0).any()):
        raise MvcapInputError("crop box: expected u1 > u0 and v1 > v0 (boxes are (u0, v0, u1, v1) edges in pixels)")
    sx, sy = w_out / (u1 - u0), h_out / (v1 - v0)
    zero, one = torch.zeros_like(sx), torch.ones_like(sx)
    rows = [
        torch.stack([sx, zero, -u0 * sx - 0.5], -1),
        torch.stack([zero, sy, -v0 * sy - 0.5], -1),
        torch.stack([zero, zero, one], -1),
    ]
    return torch.stack(rows, -2)


def crop_intrinsics(K: torch.Tensor, box: torch.Tensor, out_size: tuple[int, int]) -> torch.Tensor:
    """Intrinsics of a crop + resize: ``A @ K`` (see the module docstring).

    K: (..., 3, 3) pixels; box: (..., 4) (u0, v0, u1, v1) edges in K's pixels;
    out_size: (width, height). Returns (..., 3, 3) in the output's pixels.
    A resize of the whole image is ``box = (-0.5, -0.5, w - 0.5, h - 0.5)``.
    """
    K = torch.as_tensor(K)
    check_shape("K", K, (..., 3, 3))
    A = crop_affine(torch.as_tensor(box, dtype=K.dtype if K.is_floating_point() else None), out_size)
    return A.to(K.dtype) @ K


def resize_intrinsics(K: torch.Tensor, in_size: tuple[int, int], out_size: tuple[int, int]) -> torch.Tensor:
    """(..., 3, 3) K of an image of ``in_size`` (w, h) -> K of the same image resized to ``out_size``
    (e.g. a strided feature map of that image)."""
    w, h = in_size
    box = torch.tensor([-0.5, -0.5, w - 0.5, h - 0.5], dtype=K.dtype, device=K.device)
    return crop_intrinsics(K, box.expand(*K.shape[:-2], 4), out_size)


@dataclass(frozen=True)
class CameraBatch:
    """V cameras for each of B samples, as tensors (never edited in place).

    K: (B, V, 3, 3) intrinsics, pixels of the image the features come from.
    R: (B, V, 3, 3) world->camera rotation; t: (B, V, 3) metres (``x_cam = R X + t``).
    dist: (B, V, n) OpenCV coefficients, zero-padded to a common length (padding
        zeros are neutral in the pinhole model; fisheye views use the first 4).
    fisheye: (V,) one flag per view (Kannala-Brandt model where True).
    """

    K: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor
    dist: torch.Tensor
    fisheye: tuple[bool, ...]

    def __post_init__(self) -> None:
        check_shape("cameras.K", self.K, (None, None, 3, 3))
        B, V = self.K.shape[:2]
        check_shape("cameras.R", self.R, (B, V, 3, 3))
        check_shape("cameras.t", self.t, (B, V, 3))
        check_shape("cameras.dist", self.dist, (B, V, None))
        object.__setattr__(self, "fisheye", tuple(bool(f) for f in self.fisheye))
        if len(self.fisheye) != V:
            raise MvcapInputError(f"cameras.fisheye: expected {V} flags (one per view), got {len(self.fisheye)}")
        if any(self.fisheye) and self.dist.shape[-1] < 4:
            raise MvcapInputError("cameras.dist: fisheye views need 4 coefficients")

    @classmethod
    def from_cameras(
        cls, cameras: Sequence[Camera], batch: int = 1, dtype: torch.dtype = torch.float32, device=None
    ) -> "CameraBatch":
        """V :class:`Camera` objects (a Rig works) -> a batch of ``batch`` identical rigs."""
        cams = list(cameras)
        if not cams:
            raise MvcapInputError("CameraBatch.from_cameras: no cameras given")
        n = max(c.dist.size for c in cams)
        dist = np.zeros((len(cams), n))
        fisheye = []
        for i, c in enumerate(cams):
            dist[i, : c.dist.size] = c.dist
            # A fisheye camera without coefficients is an undistorted pinhole in mvcap.calib.distortion.
            fisheye.append(bool(c.fisheye and c.dist.size > 0))
        if any(fisheye) and n < 4:
            n = 4

        def stack(a):
            x = torch.as_tensor(np.stack(a), dtype=dtype, device=device)
            return x.unsqueeze(0).expand(batch, *x.shape).contiguous()

        return cls(
            K=stack([c.K for c in cams]),
            R=stack([c.R for c in cams]),
            t=stack([c.t for c in cams]),
            dist=stack(list(dist)),
            fisheye=tuple(fisheye),
        )

    @classmethod
    def stack(cls, batches: Sequence["CameraBatch"]) -> "CameraBatch":
        """Concatenate batches with the same views along B (dist padded to a common length)."""
        if len({b.fisheye for b in batches}) != 1:
            raise MvcapInputError("CameraBatch.stack: the batches have different fisheye flags per view")
        n = max(b.dist.shape[-1] for b in batches)
        dist = [torch.nn.functional.pad(b.dist, (0, n - b.dist.shape[-1])) for b in batches]
        return cls(
            K=torch.cat([b.K for b in batches]),
            R=torch.cat([b.R for b in batches]),
            t=torch.cat([b.t for b in batches]),
            dist=torch.cat(dist),
            fisheye=batches[0].fisheye,
        )

    @property
    def batch_size(self) -> int:
        return self.K.shape[0]

    @property
    def num_views(self) -> int:
        return self.K.shape[1]

    def to(self, dtype: torch.dtype | None = None, device=None) -> "CameraBatch":
        return CameraBatch(
            *(x.to(dtype=dtype, device=device) for x in (self.K, self.R, self.t, self.dist)), self.fisheye
        )

    def views(self, indices: Sequence[int]) -> "CameraBatch":
        """The same samples' cameras restricted to the views ``indices`` (into V), in that order."""
        idx = torch.as_tensor(list(indices), dtype=torch.long, device=self.K.device)
        return CameraBatch(
            self.K[:, idx], self.R[:, idx], self.t[:, idx], self.dist[:, idx], tuple(self.fisheye[i] for i in indices)
        )

    def with_K(self, K: torch.Tensor) -> "CameraBatch":
        return CameraBatch(K, self.R, self.t, self.dist, self.fisheye)

    def cropped(self, boxes: torch.Tensor, out_size: tuple[int, int]) -> "CameraBatch":
        """The cameras of crops: boxes (B, V, 4) (u0, v0, u1, v1) edges in pixels -> K of (w, h) crops."""
        check_shape("boxes", boxes, (self.batch_size, self.num_views, 4))
        return self.with_K(crop_intrinsics(self.K, boxes.to(self.K.dtype), out_size))

    def resized(self, in_size: tuple[int, int], out_size: tuple[int, int]) -> "CameraBatch":
        """The cameras of the same images resized from (w, h) ``in_size`` to ``out_size``."""
        return self.with_K(resize_intrinsics(self.K, in_size, out_size))

    def world_to_camera(self, points: torch.Tensor) -> torch.Tensor:
        """points (B, N, 3) world, metres -> (B, V, N, 3) camera frame, metres."""
        check_shape("points", points, (self.batch_size, None, 3))
        return D.world_to_camera(points[:, None], self.R, self.t)

    def project(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Project world points into every view, distortion included; differentiable.

        points: (B, N, 3) world frame, metres.
        Returns uv (B, V, N, 2) distorted pixels of K, and valid (B, V, N) bool:
        in front of the camera (z > 1 cm) and inside the radius where the lens
        model is monotonic (beyond it the polynomial folds back and would put
        far-off points inside the image).
        """
        check_shape("points", points, (self.batch_size, None, 3))
        B, V = self.batch_size, self.num_views
        N = points.shape[1]
        uv = points.new_zeros(B, V, N, 2)
        pts = points[:, None]
        for flag in (False, True):
            idx = [i for i, f in enumerate(self.fisheye) if f == flag]
            if not idx:
                continue
            dist = self.dist[:, idx] if not flag else self.dist[:, idx, :4]
            sub = D.project_points(pts, self.K[:, idx], self.R[:, idx], self.t[:, idx], dist, flag)
            if len(idx) == V:
                uv = sub
            else:
                uv = uv.index_copy(1, torch.tensor(idx, device=uv.device), sub)
        xc = self.world_to_camera(points)
        z = xc[..., 2]
        r2 = (xc[..., 0] ** 2 + xc[..., 1] ** 2) / z.clamp_min(_NEAR_M) ** 2
        r_max = self.monotonic_radius()  # (B, V)
        valid = (z > _NEAR_M) & (r2 < (r_max**2)[..., None])
        return uv, valid

    def monotonic_radius(self) -> torch.Tensor:
        """(B, V) largest undistorted normalised radius r = |(x/z, y/z)| up to which
        the radial distortion is increasing (inf when it is everywhere, up to 89 deg)."""
        with torch.no_grad():
            theta = torch.linspace(0.0, math.radians(89.0), 512, dtype=torch.float64, device=self.K.device)
            r = torch.tan(theta)  # (G,)
            d = self.dist.detach().double()  # (B, V, n)
            out = torch.full(d.shape[:2], math.inf, dtype=torch.float64, device=d.device)
            if d.shape[-1] == 0:
                return out.to(self.K.dtype)
            fish = torch.tensor(self.fisheye, device=d.device)
            # pinhole: r_d(r) = r * (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
            p = D._pad14(d)
            r2 = r * r
            k = [p[..., i : i + 1] for i in (0, 1, 4, 5, 6, 7)]
            num = 1 + k[0] * r2 + k[1] * r2**2 + k[2] * r2**3
            den = 1 + k[3] * r2 + k[4] * r2**2 + k[5] * r2**3
            rd_pin = r * num / den
            # fisheye: theta_d(theta) = theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8)
            f = torch.nn.functional.pad(d, (0, max(0, 4 - d.shape[-1])))[..., :4]
            t2 = theta * theta
            rd_fish = theta * (1 + f[..., 0:1] * t2 + f[..., 1:2] * t2**2 + f[..., 2:3] * t2**3 + f[..., 3:4] * t2**4)
            rd = torch.where(fish[None, :, None], rd_fish, rd_pin)
            bad = (rd[..., 1:] - rd[..., :-1] <= 0) | ((den[..., 1:] <= 0) & ~fish[None, :, None])
            any_bad = bad.any(-1)
            first = bad.float().argmax(-1)  # first non-increasing step
            out = torch.where(any_bad, r[first], out)
        return out.to(self.K.dtype)
