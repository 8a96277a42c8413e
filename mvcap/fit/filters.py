"""Temporal filters for the outputs: Butterworth (zero-phase) and One-Euro.

Both take the true frame rate (frames/s) and work on (T, ...) arrays along
time, on each run of finite samples separately (NaN gaps are kept, never
bridged). :func:`smooth_params` filters a fitted body: joint rotations as
sign-continuous quaternions (renormalised), translation directly.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt

from mvcap.errors import MvcapInputError
from mvcap.body.params import BodyParams
from mvcap.rotations import (
    axis_angle_to_matrix_np,
    matrix_to_axis_angle_np,
    matrix_to_quaternion_np,
    quaternion_to_matrix_np,
)

FILTERS = ("none", "butterworth", "one-euro")


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) ranges where ``ok`` is True."""
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def butterworth(x: np.ndarray, fps: float, cutoff_hz: float = 6.0, order: int = 4) -> np.ndarray:
    """Zero-phase low-pass (filtfilt) of (T, ...) samples along time.

    cutoff_hz: -3 dB frequency (6 Hz is usual for gait kinematics). Runs shorter
    than the filter's padding are left as they are.
    """
    if not 0 < cutoff_hz < fps / 2:
        raise MvcapInputError(
            f"Butterworth cutoff {cutoff_hz} Hz: expected between 0 and half the frame rate ({fps / 2:g} Hz)"
        )
    b, a = butter(order, cutoff_hz / (fps / 2))
    x = np.asarray(x, dtype=np.float64)
    flat = x.reshape(len(x), -1)
    out = flat.copy()
    pad = 3 * max(len(a), len(b))
    for c in range(flat.shape[1]):
        for s, e in _runs(np.isfinite(flat[:, c])):
            if e - s > pad:
                out[s:e, c] = filtfilt(b, a, flat[s:e, c], padlen=pad)
    return out.reshape(x.shape)


def one_euro(
    x: np.ndarray, fps: float, min_cutoff: float = 1.5, beta: float = 0.5, d_cutoff: float = 1.0
) -> np.ndarray:
    """One-Euro filter (Casiez et al. 2012) of (T, ...) samples, causal.

    min_cutoff (Hz) sets the smoothing at rest; beta how fast the cutoff rises
    with speed (per unit/s); d_cutoff (Hz) filters the speed estimate.
    """
    x = np.asarray(x, dtype=np.float64)
    flat = x.reshape(len(x), -1)
    out = np.full_like(flat, np.nan)
    dt = 1.0 / fps

    def alpha(cutoff):
        tau = 1.0 / (2 * np.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    for c in range(flat.shape[1]):
        for s, e in _runs(np.isfinite(flat[:, c])):
            prev, dprev = flat[s, c], 0.0
            out[s, c] = prev
            for t in range(s + 1, e):
                d = (flat[t, c] - prev) / dt
                dprev = dprev + alpha(d_cutoff) * (d - dprev)
                a = alpha(min_cutoff + beta * abs(dprev))
                prev = prev + a * (flat[t, c] - prev)
                out[t, c] = prev
    return out.reshape(x.shape)


def apply_filter(x: np.ndarray, fps: float, method: str) -> np.ndarray:
    if method == "none":
        return np.asarray(x, dtype=np.float64)
    if method == "butterworth":
        return butterworth(x, fps)
    if method == "one-euro":
        return one_euro(x, fps)
    raise MvcapInputError(f"--filter {method}: expected one of {', '.join(FILTERS)}")


def smooth_params(params: BodyParams, fps: float, method: str, valid: np.ndarray | None = None) -> BodyParams:
    """Filter a fitted body over time (frames not ``valid`` are left out of the filter)."""
    if method == "none":
        return params
    T = params.n_frames
    ok = np.ones(T, bool) if valid is None else np.asarray(valid, bool)
    rot = np.concatenate([params.global_orient[:, None], params.body_pose], axis=1)  # (T, 24, 3)
    q = matrix_to_quaternion_np(axis_angle_to_matrix_np(rot))  # (T, 24, 4)
    for t in range(1, T):  # sign continuity so the filter does not average q and -q
        flip = (q[t] * q[t - 1]).sum(-1) < 0
        q[t, flip] *= -1
    q = np.where(ok[:, None, None], q, np.nan)
    qs = apply_filter(q, fps, method)
    qs = np.where(np.isfinite(qs), qs, q)
    qs /= np.linalg.norm(qs, axis=-1, keepdims=True)
    rot_s = np.where(ok[:, None, None], matrix_to_axis_angle_np(quaternion_to_matrix_np(qs)), rot)
    tr = np.where(ok[:, None], apply_filter(np.where(ok[:, None], params.transl, np.nan), fps, method), params.transl)
    tr = np.where(np.isfinite(tr), tr, params.transl)
    return BodyParams(rot_s[:, 0], rot_s[:, 1:], params.betas, tr)


def jitter(joints: np.ndarray, fps: float) -> float:
    """Mean joint acceleration magnitude, m/s², over (T, J, 3) joints (NaN frames skipped)."""
    acc = (joints[2:] - 2 * joints[1:-1] + joints[:-2]) * fps * fps
    mag = np.linalg.norm(acc, axis=-1)
    return float(np.nanmean(mag)) if np.isfinite(mag).any() else float("nan")
