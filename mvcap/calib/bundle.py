"""Bundle adjustment: cameras and structure refined together on 2D observations.

Structure is a set of *frames*, each holding a few local points:

* rigid frames (a board): 6 parameters each (rotation, translation), local points =
  the board's corners in the board frame;
* free points (a person's keypoints): 3 parameters each (the point), one local
  point at the origin.

An observation ``(camera c, frame f, local point l, pixel uv, weight w)`` has the
residual ``sqrt(w) * (project_c(T_f(L_l)) - uv)`` in pixels (distorted, the image's
own pixels). Camera and frame rotations are updated multiplicatively
(``R = exp(δ) R0``). Solved with scipy's ``least_squares`` (trust region, robust
loss, finite differences over a sparse Jacobian pattern).

Intrinsics can be refined per camera (``intrinsics="all"``: fx, fy, cx, cy and the
first two distortion coefficients; ``"focal"``: fx, fy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from mvcap.calib import distortion as D
from mvcap.calib.camera import Camera
from mvcap.errors import MvcapInputError
from mvcap.rotations import axis_angle_to_matrix_np

LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")


@dataclass(frozen=True)
class BundleObservations:
    """M observations. camera, frame, local: (M,) int indices; uv: (M, 2) pixels; weight: (M,) >= 0."""

    camera: np.ndarray
    frame: np.ndarray
    local: np.ndarray
    uv: np.ndarray
    weight: np.ndarray

    def __post_init__(self) -> None:
        M = len(self.camera)
        for name, shape in (("frame", (M,)), ("local", (M,)), ("uv", (M, 2)), ("weight", (M,))):
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"BundleObservations.{name}: shape {np.shape(getattr(self, name))}, expected {shape}")

    def __len__(self) -> int:
        return len(self.camera)

    def subset(self, keep: np.ndarray) -> "BundleObservations":
        return BundleObservations(
            self.camera[keep], self.frame[keep], self.local[keep], self.uv[keep], self.weight[keep]
        )


@dataclass(frozen=True)
class BundleResult:
    """cameras: refined; frames: (F, 3, 3) rotations and (F, 3) translations (rigid), or points (F, 3);
    errors_px: (M,) reprojection error of every observation after the adjustment; errors0_px: before;
    nfev: function evaluations; message: scipy's."""

    cameras: tuple[Camera, ...]
    frame_R: np.ndarray | None
    frame_t: np.ndarray
    errors_px: np.ndarray
    errors0_px: np.ndarray
    nfev: int
    message: str


_N_INTR = {"none": 0, "focal": 2, "all": 6}


class _Problem:
    """The parameter layout of one adjustment: ``[camera extrinsics 6V | intrinsics ni V | frames pf F]``
    (rotation updates in radians, translations and points in metres, intrinsics in pixels), the free ones
    and the observations' residuals over them."""

    def __init__(
        self, cameras, frame_R, frame_t, local, obs: BundleObservations, intrinsics: str, fixed_cameras: tuple[int, ...]
    ):
        self.cams = list(cameras)
        self.V = len(self.cams)
        self.rigid = frame_R is not None
        self.F = len(frame_t)
        self.R0c = np.stack([c.R for c in self.cams])
        self.t0c = np.stack([c.t for c in self.cams])
        self.R0f = None if frame_R is None else np.asarray(frame_R, np.float64)
        self.t0f = np.asarray(frame_t, np.float64)
        self.local = np.asarray(local, np.float64)
        self.obs = obs
        self.ni = _N_INTR[intrinsics]
        self.intrinsics = intrinsics
        self.pf = 6 if self.rigid else 3
        # full parameter layout: [cam ext 6V | cam intr ni V | frames pf F]
        n_full = 6 * self.V + self.ni * self.V + self.pf * self.F
        free = np.ones(n_full, bool)
        for c in fixed_cameras:
            free[6 * c : 6 * c + 6] = False
        off = 6 * self.V + self.ni * self.V
        self.free = free
        self.off = off
        self.x_full0 = np.zeros(n_full)
        for c, cam in enumerate(self.cams):
            self.x_full0[6 * self.V + self.ni * c : 6 * self.V + self.ni * (c + 1)] = self._intr_of(cam)
        if not self.rigid:
            self.x_full0[off:] = self.t0f.reshape(-1)
        self.by_cam = [np.flatnonzero(obs.camera == c) for c in range(self.V)]
        self.sw = np.sqrt(np.maximum(obs.weight, 0.0))

    def _intr_of(self, cam: Camera) -> np.ndarray:
        if self.ni == 0:
            return np.zeros(0)
        K = cam.K
        if self.ni == 2:
            return np.array([K[0, 0], K[1, 1]])
        d = np.zeros(2) if cam.dist.size == 0 else cam.dist[:2]
        return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], d[0], d[1]])

    def unpack(self, x: np.ndarray):
        xf = self.x_full0.copy()
        xf[self.free] = x
        V, ni, pf = self.V, self.ni, self.pf
        ext = xf[: 6 * V].reshape(V, 6)
        Rc = axis_angle_to_matrix_np(ext[:, :3]) @ self.R0c
        tc = self.t0c + ext[:, 3:]
        intr = xf[6 * V : self.off].reshape(V, ni)
        fr = xf[self.off :].reshape(self.F, pf)
        if self.rigid:
            Rf = axis_angle_to_matrix_np(fr[:, :3]) @ self.R0f
            tf = self.t0f + fr[:, 3:]
        else:
            Rf, tf = None, fr
        return Rc, tc, intr, Rf, tf

    def camera_params(self, c: int, intr: np.ndarray):
        cam = self.cams[c]
        K = cam.K.copy()
        dist = cam.dist.copy()
        if self.ni:
            K[0, 0], K[1, 1] = intr[c, 0], intr[c, 1]
            if self.ni == 6:
                K[0, 2], K[1, 2] = intr[c, 2], intr[c, 3]
                if dist.size == 0:
                    dist = np.zeros(4 if cam.fisheye else 5)
                dist[:2] = intr[c, 4:6]
        return K, dist

    def world_points(self, Rf, tf) -> np.ndarray:
        o = self.obs
        if self.rigid:
            return np.einsum("mij,mj->mi", Rf[o.frame], self.local[o.local]) + tf[o.frame]
        return tf[o.frame] + self.local[o.local]

    def project(self, x: np.ndarray) -> np.ndarray:
        Rc, tc, intr, Rf, tf = self.unpack(x)
        Xw = self.world_points(Rf, tf)
        uv = np.zeros((len(self.obs), 2))
        for c, idx in enumerate(self.by_cam):
            if not len(idx):
                continue
            K, dist = self.camera_params(c, intr)
            Xc = Xw[idx] @ Rc[c].T + tc[c]
            z = np.where(np.abs(Xc[:, 2]) < 1e-9, 1e-9, Xc[:, 2])
            xy = torch.from_numpy(Xc[:, :2] / z[:, None])
            xyd = D.distort_normalized(xy, torch.from_numpy(dist), self.cams[c].fisheye).numpy()
            uv[idx, 0] = K[0, 0] * xyd[:, 0] + K[0, 1] * xyd[:, 1] + K[0, 2]
            uv[idx, 1] = K[1, 1] * xyd[:, 1] + K[1, 2]
        return uv

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return ((self.project(x) - self.obs.uv) * self.sw[:, None]).reshape(-1)

    def sparsity(self):
        o = self.obs
        M = len(o)
        n_full = len(self.free)
        cols_of_full = -np.ones(n_full, np.int64)
        cols_of_full[self.free] = np.arange(self.free.sum())
        S = lil_matrix((2 * M, int(self.free.sum())), dtype=np.int8)
        rows = np.arange(M)
        blocks = [6 * o.camera[:, None] + np.arange(6)]
        if self.ni:
            blocks.append(6 * self.V + self.ni * o.camera[:, None] + np.arange(self.ni))
        blocks.append(self.off + self.pf * o.frame[:, None] + np.arange(self.pf))
        full = np.concatenate(blocks, 1)  # (M, k)
        col = cols_of_full[full]
        for r2 in (0, 1):
            rr = np.repeat(2 * rows + r2, full.shape[1])
            cc = col.reshape(-1)
            keep = cc >= 0
            S[rr[keep], cc[keep]] = 1
        return S


@dataclass(frozen=True)
class BundleSettings:
    """How :func:`bundle_adjust` solves: the intrinsics refined per camera ("none", "focal": fx, fy, or "all":
    fx, fy, cx, cy, k1, k2); scipy's robust ``loss`` and its scale ``f_scale_px`` (pixels); at most ``max_nfev``
    evaluations of the residuals; ``ftol``, scipy's relative tolerance on the cost."""

    intrinsics: str = "none"
    loss: str = "soft_l1"
    f_scale_px: float = 1.0
    max_nfev: int = 200
    ftol: float = 1e-8


def bundle_adjust(
    cameras: list[Camera] | tuple[Camera, ...],
    frame_t: np.ndarray,
    local_points: np.ndarray,
    obs: BundleObservations,
    *,
    frame_R: np.ndarray | None = None,
    fixed_cameras: tuple[int, ...] = (),
    settings: BundleSettings = BundleSettings(),
) -> BundleResult:
    """Refine cameras and structure on observations (see the module docstring).

    cameras: V starting cameras. frame_t: (F, 3) frame translations (rigid) or points (free), metres.
    local_points: (L, 3) points in a frame (board corners; ``[[0, 0, 0]]`` for free points).
    frame_R: (F, 3, 3) frame rotations (frame -> world) for rigid frames; None for free points.
    fixed_cameras: indices of the cameras held at their starting poses (the gauge).
    settings: the intrinsics refined, the robust loss and the solver's budget (:class:`BundleSettings`).
    Returns a :class:`BundleResult`; the cameras keep names, sizes and other fields.
    """
    intrinsics, loss = settings.intrinsics, settings.loss
    if intrinsics not in _N_INTR:
        raise MvcapInputError(
            f"--refine-intrinsics {str(intrinsics)[:40]!r}: expected none, focal (fx, fy) or all (fx, fy, cx, cy, k1, k2)"
        )
    if loss not in LOSSES:
        raise MvcapInputError(f"loss {loss!r}: expected one of {', '.join(LOSSES)}")
    if len(obs) == 0:
        raise MvcapInputError("bundle adjustment: no observations")
    p = _Problem(cameras, frame_R, frame_t, local_points, obs, intrinsics, tuple(fixed_cameras))
    x0 = np.zeros(int(p.free.sum()))
    x0[:] = p.x_full0[p.free]
    err0 = np.linalg.norm(p.project(x0) - obs.uv, axis=1)
    if len(x0) == 0:
        return BundleResult(tuple(cameras), frame_R, np.asarray(frame_t), err0, err0, 0, "nothing to adjust")
    res = least_squares(
        p.residuals,
        x0,
        jac_sparsity=p.sparsity(),
        loss=loss,
        f_scale=settings.f_scale_px,
        method="trf",
        x_scale="jac",
        max_nfev=settings.max_nfev,
        ftol=settings.ftol,
        xtol=1e-10,
        gtol=1e-10,
        tr_solver="lsmr",
    )
    Rc, tc, intr, Rf, tf = p.unpack(res.x)
    out = []
    for c, cam in enumerate(p.cams):
        K, dist = p.camera_params(c, intr)
        U, _, Vt = np.linalg.svd(Rc[c])
        R = U @ Vt
        out.append(cam.with_(R=R, t=tc[c], K=K, dist=dist))
    err = np.linalg.norm(p.project(res.x) - obs.uv, axis=1)
    return BundleResult(tuple(out), Rf, tf, err, err0, int(res.nfev), str(res.message))
