"""Automatic time sync from the detections themselves (for ``mvcap sync --auto``).

1. Coarse: each view's keypoint-speed signal (median over confident keypoints
   of |Δuv| per frame, divided by the person's box height, so views at any
   distance compare) is cross-correlated with the reference view's over lags up
   to ``max_offset_s`` (normalised cross-correlation over the overlap, as
   Pose2Sim and OpenCap do). The peak gives the offset; a parabola through the
   peak and its neighbours gives a fraction of a frame.
2. Fine (needs the calibration): around that value, each view's 2D tracks are
   shifted in time by linear interpolation (sub-frame candidates) and the
   offset that minimises the multi-view triangulation reprojection error is
   kept (a parabola through the best candidates refines it).

Offsets follow mvcap's convention (Camera.time_offset, SyncTable.offsets):
seconds *added* to a camera's times to put it on the common timeline. They are
relative to the timeline the detections were made on (add them to the offsets
used then); the reference view gets 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError


@dataclass(frozen=True)
class SyncEstimate:
    """offsets: (V,) seconds to add to each camera's times; confidence: (V,) in [0, 1]
    (1 for the reference). coarse: (V,) the cross-correlation estimate (s).
    lags_s: (L,) lag axis; curves: (V, L) normalised cross-correlation per view.
    method: per view 'reference', 'xcorr' or 'xcorr+reprojection'."""

    camera_names: tuple[str, ...]
    offsets: np.ndarray
    confidence: np.ndarray
    coarse: np.ndarray
    lags_s: np.ndarray
    curves: np.ndarray
    reference: str
    method: tuple[str, ...]
    reproj_error_px: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def as_dict(self) -> dict:
        return {
            n: {"offset_s": float(o), "confidence": float(c), "coarse_s": float(k), "method": m}
            for n, o, c, k, m in zip(self.camera_names, self.offsets, self.confidence, self.coarse, self.method)
        }


def speed_signal(det: Detections, min_confidence: float = 0.3, smooth: int = 5) -> np.ndarray:
    """(T, K) keypoint speeds in person heights per frame (moving average over
    ``smooth`` frames); NaN where unknown."""
    kp = det.keypoints.astype(np.float64)
    ok = (kp[..., 2] >= min_confidence) & det.present[:, None]
    d = np.linalg.norm(np.diff(kp[..., :2], axis=0), axis=-1)
    d = np.where(ok[1:] & ok[:-1], d, np.nan)
    h = det.box[:, 3] - det.box[:, 1]
    h = np.where(np.isfinite(h) & (h > 1), h, np.nan).astype(np.float64)
    scale = np.nanmedian(h) if np.isfinite(h).any() else 1.0
    s = np.concatenate([np.full((1, kp.shape[1]), np.nan), d / scale])
    if smooth > 1:
        good = np.isfinite(s)
        ker = np.ones(smooth)
        num = np.apply_along_axis(lambda x: np.convolve(x, ker, "same"), 0, np.where(good, s, 0.0))
        den = np.apply_along_axis(lambda x: np.convolve(x, ker, "same"), 0, good.astype(np.float64))
        s = np.where(den >= smooth / 2, num / np.maximum(den, 1e-9), np.nan)
    return s


def _ncc(a: np.ndarray, b: np.ndarray, lags: np.ndarray, min_overlap: int) -> np.ndarray:
    """Normalised cross-correlation of b(t + lag) against a(t) for integer lags,
    per keypoint over the overlap, averaged over keypoints. a, b: (T, K)."""
    T = len(a)
    out = np.full(len(lags), np.nan)
    for i, L in enumerate(lags):
        x, y = (a[: T - L], b[L:]) if L >= 0 else (a[-L:], b[: T + L])
        ok = np.isfinite(x) & np.isfinite(y)
        n = ok.sum(0)
        use = n >= min_overlap
        if not use.any():
            continue
        x, y, ok, n = x[:, use], y[:, use], ok[:, use], n[use]
        xm = np.where(ok, x, 0).sum(0) / n
        ym = np.where(ok, y, 0).sum(0) / n
        xc, yc = np.where(ok, x - xm, 0), np.where(ok, y - ym, 0)
        den = np.sqrt((xc * xc).sum(0) * (yc * yc).sum(0))
        r = np.where(den > 0, (xc * yc).sum(0) / np.maximum(den, 1e-300), np.nan)
        out[i] = np.nanmean(r) if np.isfinite(r).any() else np.nan
    return out


def _parabola(ym: float, y0: float, yp: float) -> float:
    den = ym - 2 * y0 + yp
    return 0.0 if not np.isfinite(den) or den == 0 else float(np.clip(0.5 * (ym - yp) / den, -0.5, 0.5))


def _shift_tracks(kp: np.ndarray, present: np.ndarray, shift_frames: float):
    """Sample (T, K, 3) tracks at t + shift (linear interpolation; conf 0 outside/absent)."""
    T = len(kp)
    tq = np.arange(T) + shift_frames
    i0 = np.floor(tq).astype(int)
    a = tq - i0
    valid = (i0 >= 0) & (i0 + 1 < T)
    i0c = np.clip(i0, 0, T - 2)
    k0, k1 = kp[i0c], kp[i0c + 1]
    xy = (1 - a)[:, None, None] * k0[..., :2] + a[:, None, None] * k1[..., :2]
    conf = np.minimum(k0[..., 2], k1[..., 2]) * (present[i0c] & present[i0c + 1])[:, None]
    conf = np.where(valid[:, None] | (np.abs(a) < 1e-9)[:, None] & (i0 == T - 1)[:, None], conf, 0.0)
    return np.concatenate([xy, conf[..., None]], -1)


def _coarse_offset(a: np.ndarray, b: np.ndarray, lags: np.ndarray, fps: float) -> tuple[np.ndarray, float, float]:
    """Step 1 for one view: b's speed signal (T, K) against the reference's a (T, K) over integer ``lags`` (frames).

    Returns (the (L,) normalised cross-correlation curve, the offset in seconds at its peak refined by a parabola,
    the confidence in [0, 1]: the peak's height discounted by the best competing local maximum; 0 with no curve)."""
    c = _ncc(a, b, lags, min_overlap=max(10, len(a) // 4))
    if not np.isfinite(c).any():
        return c, 0.0, 0.0
    i = int(np.nanargmax(c))
    frac = _parabola(c[i - 1], c[i], c[i + 1]) if 0 < i < len(c) - 1 else 0.0
    offset = -(lags[i] + frac) / fps  # b(t + lag) ~ a(t)  =>  offset = -lag
    # confidence: peak height, discounted by the best competing local maximum
    cc = np.nan_to_num(c, nan=-1.0)
    peaks = [j for j in range(1, len(cc) - 1) if cc[j] >= cc[j - 1] and cc[j] >= cc[j + 1] and abs(j - i) > 1]
    second = max([cc[j] for j in peaks], default=0.0)
    return c, offset, float(np.clip(c[i], 0, 1) * np.clip(1 - max(second, 0) / max(c[i], 1e-9), 0, 1))


@dataclass(frozen=True)
class OffsetSearch:
    """The fine search of :func:`estimate_offsets` (step 2 of the module docstring): candidates up to
    ``range_frames`` frames either side of the coarse offset, ``step_frames`` apart (then narrower, finer sweeps)."""

    range_frames: float = 1.5
    step_frames: float = 0.125


def estimate_offsets(
    detections: dict[str, Detections],
    rig=None,
    fps: float | None = None,
    *,
    reference: str | None = None,
    max_offset_s: float = 2.0,
    refine: OffsetSearch | None = OffsetSearch(),
    min_confidence: float = 0.3,
    plot_path: str | Path | None = None,
) -> SyncEstimate:
    """Estimate per-camera time offsets from 2D detections on one timeline.

    detections: {camera: Detections} with the same frames (e.g. detections made
      with zero offsets). rig: the calibration (enables the reprojection
      refinement). fps: frame rate of the detections (default from their times).
    reference: the camera whose offset is 0 (default: the first).
    max_offset_s: largest offset searched. refine: the reprojection refinement's search (None: cross-correlation
    only). min_confidence: 2D keypoints below it are not used. plot_path: write a PNG of the curves.
    """
    names = list(detections)
    if rig is not None:
        names = [n for n in rig.names if n in detections]
    if len(names) < 2:
        raise MvcapInputError(f"auto sync needs detections from at least 2 cameras (got {len(names)})")
    dets = [detections[n] for n in names]
    T = dets[0].n_frames
    if any(d.n_frames != T for d in dets):
        raise MvcapInputError(
            "auto sync: cameras have different frame counts ("
            + ", ".join(f"{n}: {d.n_frames}" for n, d in zip(names, dets))
            + ")"
        )
    if fps is None:
        dt = np.diff(dets[0].times)
        if not len(dt) or not np.isfinite(dt).all() or np.median(dt) <= 0:
            raise MvcapInputError("auto sync: the detections carry no frame times; pass fps")
        fps = 1.0 / float(np.median(dt))
    ref = names.index(reference) if reference else 0
    if reference and reference not in names:
        raise MvcapInputError(f"auto sync: reference camera '{reference}' not among {', '.join(names)}")
    V = len(names)
    L = int(min(np.ceil(max_offset_s * fps), T // 2))
    lags = np.arange(-L, L + 1)
    signals = [speed_signal(d, min_confidence) for d in dets]
    curves = np.full((V, len(lags)), np.nan)
    coarse = np.zeros(V)
    conf = np.ones(V)
    for v in range(V):
        if v != ref:
            curves[v], coarse[v], conf[v] = _coarse_offset(signals[ref], signals[v], lags, fps)
    offsets = coarse.copy()
    method = ["reference" if v == ref else "xcorr" for v in range(V)]
    reproj = np.full(V, np.nan)
    if refine is not None and rig is not None:
        offsets, reproj = _refine(rig, names, dets, offsets, ref, fps, refine, min_confidence)
        method = ["reference" if v == ref else "xcorr+reprojection" for v in range(V)]
    est = SyncEstimate(tuple(names), offsets, conf, coarse, lags / fps, curves, names[ref], tuple(method), reproj)
    if plot_path is not None:
        save_plot(est, plot_path)
    return est


def _refine(
    rig,
    names: list[str],
    dets: list[Detections],
    offsets: np.ndarray,
    ref: int,
    fps: float,
    search: OffsetSearch,
    min_conf: float,
):
    """Per view, choose the sub-frame offset that minimises the reprojection error
    (undistorted once; tracks shifted by interpolating normalised coordinates).

    offsets: (V,) the coarse offsets (s); ref: the reference view's index; fps: the detections' rate (Hz).
    Returns ((V,) offsets in seconds, (V,) the mean clipped reprojection error (px) at each view's best)."""
    rng_frames, step = search.range_frames, search.step_frames
    from mvcap.geometry import triangulation as tri
    from mvcap.geometry.observations import Observations

    _, Rt, f = tri.camera_arrays(rig, names)
    V = len(names)
    kp = Observations.from_detections(dict(zip(names, dets)), names).zero_filled()  # (T, V, K, 3)
    xy, w = tri.normalised_observations(rig, names, kp, min_conf)  # (T, K, V, 2), (T, K, V)
    tracks = [np.concatenate([xy[:, :, v], w[:, :, v, None]], -1) for v in range(V)]
    present = [np.ones(len(xy), bool)] * V
    offsets = offsets.copy()
    best_err = np.full(V, np.nan)

    def cost(offsets_frames):
        # view v's frame t shows common time t + o_v: on the common timeline, sample it at t - o_v
        sh = np.stack([_shift_tracks(tracks[v], present[v], -offsets_frames[v]) for v in range(V)], 2)  # (T, K, V, 3)
        o, ww = sh[..., :2].reshape(-1, V, 2), sh[..., 2].reshape(-1, V)
        full = (ww > 0).sum(-1) >= V  # points every view sees
        if not full.any():
            return np.inf
        X = tri.dlt(Rt, o[full], ww[full])
        e = tri.pixel_errors(Rt, f, X, o[full], ww[full])
        return float(np.minimum(np.where(np.isfinite(e), e, 50.0), 50.0).mean())

    # Gauss-Seidel sweeps: wide and coarse, then twice narrow and fine
    for rng_, step_ in ((rng_frames, step), (2.5 * step, step / 2.5), (2.5 * step, step / 2.5)):
        cands = np.arange(-rng_, rng_ + 1e-9, step_)
        for v in range(V):
            if v == ref:
                continue
            offsets[v], best_err[v] = _best_shift(cost, offsets, v, cands, step_, fps)
    return offsets, best_err


def _best_shift(cost, offsets: np.ndarray, v: int, cands: np.ndarray, step: float, fps: float) -> tuple[float, float]:
    """Try view v's offset at its current value + each candidate (frames); the
    best by ``cost``, refined by a parabola. Returns (offset s, cost)."""
    base = offsets * fps
    errs = []
    for c in cands:
        s = base.copy()
        s[v] = base[v] + c
        errs.append(cost(s))
    errs = np.array(errs)
    i = int(np.argmin(errs))
    frac = _parabola(errs[i - 1], errs[i], errs[i + 1]) * step if 0 < i < len(errs) - 1 else 0.0
    return (base[v] + cands[i] + frac) / fps, float(errs[i])


def save_plot(est: SyncEstimate, path: str | Path) -> Path:
    """A PNG of each view's cross-correlation curve against the reference (cv2 drawing)."""
    import cv2

    from mvcap.io.atomic import atomic_write_bytes

    rows = [v for v, n in enumerate(est.camera_names) if n != est.reference]
    W, Hrow, m = 900, 180, 50
    img = np.full((Hrow * max(len(rows), 1) + 30, W, 3), 255, np.uint8)
    lags = est.lags_s
    x_of = lambda s: int(m + (s - lags[0]) / max(lags[-1] - lags[0], 1e-9) * (W - 2 * m))  # noqa: E731
    for r, v in enumerate(rows):
        top = 20 + r * Hrow
        y_of = lambda c: int(top + (Hrow - 40) * (1 - (np.clip(c, -1, 1) + 1) / 2) + 10)  # noqa: E731
        cv2.rectangle(img, (m, top + 10), (W - m, top + Hrow - 30), (200, 200, 200), 1)
        cv2.line(img, (m, y_of(0)), (W - m, y_of(0)), (220, 220, 220), 1)
        cv2.line(img, (x_of(0), top + 10), (x_of(0), top + Hrow - 30), (220, 220, 220), 1)
        c = est.curves[v]
        pts = np.array([[x_of(s), y_of(y)] for s, y in zip(lags, c) if np.isfinite(y)], np.int32)
        if len(pts) > 1:
            cv2.polylines(img, [pts], False, (180, 80, 0), 2)
        cv2.line(img, (x_of(est.offsets[v]), top + 10), (x_of(est.offsets[v]), top + Hrow - 30), (0, 0, 220), 1)
        label = f"{est.camera_names[v]} vs {est.reference}: offset {est.offsets[v]:+.4f} s, confidence {est.confidence[v]:.2f}"
        cv2.putText(img, label, (m, top + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        for s in (lags[0], 0.0, lags[-1]):
            cv2.putText(
                img,
                f"{s:+.2f}s",
                (x_of(s) - 20, top + Hrow - 12),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.4,
                (80, 80, 80),
                1,
                cv2.LINE_AA,
            )
    path = Path(path)
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover
        raise MvcapInputError(f"{path}: could not encode the PNG")
    atomic_write_bytes(path, buf.tobytes())
    return path
