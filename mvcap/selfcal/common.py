"""What refine and from-person share: keypoint observations, the motion check, similarity moves of a rig."""

from __future__ import annotations

import numpy as np

from mvcap.calib.bundle import BundleObservations
from mvcap.calib.camera import Camera, Rig
from mvcap.errors import MvcapInputError


def keypoint_observations(
    kp: np.ndarray, points_ok: np.ndarray, min_confidence: float
) -> tuple[BundleObservations, np.ndarray]:
    """Bundle observations of free points: one point per (frame, keypoint) with points_ok (T, K).

    kp: (T, V, K, 3) pixels + weight. Returns (observations with frame = point index, (P, 2) (t, k) of each point)."""
    T, V, K, _ = kp.shape
    tk = np.argwhere(points_ok)
    pid = -np.ones((T, K), np.int64)
    pid[tk[:, 0], tk[:, 1]] = np.arange(len(tk))
    cams, pts, uvs, ws = [], [], [], []
    for v in range(V):
        conf = kp[:, v, :, 2]
        ok = points_ok & (conf >= min_confidence)
        idx = np.argwhere(ok)
        cams.append(np.full(len(idx), v))
        pts.append(pid[idx[:, 0], idx[:, 1]])
        uvs.append(kp[idx[:, 0], v, idx[:, 1], :2])
        ws.append(conf[idx[:, 0], idx[:, 1]])
    obs = BundleObservations(
        np.concatenate(cams),
        np.concatenate(pts),
        np.zeros(sum(map(len, cams)), np.int64),
        np.concatenate(uvs),
        np.concatenate(ws),
    )
    return obs, tk


def motion_extent(points: np.ndarray) -> float:
    """Diagonal (metres) of the 5-95 % box of a (T, 3) trajectory (NaN rows ignored)."""
    p = points[np.isfinite(points).all(-1)]
    if len(p) < 2:
        return 0.0
    lo, hi = np.percentile(p, 5, axis=0), np.percentile(p, 95, axis=0)
    return float(np.linalg.norm(hi - lo))


def check_motion(extent_m: float, min_motion_m: float, frames: int, what: str) -> None:
    if extent_m < min_motion_m:
        raise MvcapInputError(
            f"{what}: the person moves over only {extent_m:.2f} m in {frames} frames (expected at least {min_motion_m:.2f} m); "
            "too little motion to constrain the cameras: record the person walking through the whole volume, "
            "or lower --min-motion if you know the rig is nearly right"
        )


def transform_rig(cameras: list[Camera], s: float, R: np.ndarray, t: np.ndarray) -> list[Camera]:
    """Cameras after the world moves by ``X' = s R X + t`` (world->camera poses updated, image unchanged)."""
    out = []
    for c in cameras:
        Rn = c.R @ R.T
        out.append(c.with_(R=Rn, t=s * c.t - Rn @ t))
    return out


def per_camera_median(errors: np.ndarray, names: list[str]) -> dict[str, float | None]:
    """(T, V) errors -> camera -> median over frames (None where never seen)."""
    out = {}
    for v, n in enumerate(names):
        e = errors[:, v]
        e = e[np.isfinite(e)]
        out[n] = float(np.median(e)) if len(e) else None
    return out


def rig_like(rig: Rig, cameras: list[Camera], note: str) -> Rig:
    return Rig(tuple(cameras), source=rig.source, format="rig", notes=(*rig.notes, note))
