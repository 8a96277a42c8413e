"""Gaps in the markers IK follows (``mvcap opensim``): frames with too few of the model's markers, short gaps
interpolated per marker, and summary.json's records of them (see :mod:`mvcap.opensim.workflow`)."""

from __future__ import annotations

import numpy as np

#: a frame with fewer of the model's markers than this is a gap: IK cannot place even the pelvis from fewer
MIN_MARKERS = 3


def runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True in the (T,) bool ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def frames_with_markers(X: np.ndarray, names, model_markers: frozenset[str]) -> np.ndarray:
    """(T,) bool: the frames of X (T, M, 3; NaN where missing; M ``names``) with at least :data:`MIN_MARKERS`
    of the model's markers."""
    cols = [i for i, n in enumerate(names) if n in model_markers]
    return np.isfinite(X[:, cols]).all(-1).sum(-1) >= MIN_MARKERS


def interior_gaps(have: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of frames without markers between the first and the last frame with one.

    have: (T,) bool, a frame has markers (:func:`frames_with_markers`)."""
    idx = np.flatnonzero(have)
    if idx.size == 0:
        return []
    inside = ~have.copy()
    inside[: idx[0]] = False
    inside[idx[-1] + 1 :] = False
    return runs_of(inside)


def fill_short_gaps(X: np.ndarray, times: np.ndarray, max_frames: int) -> tuple[np.ndarray, int]:
    """Linear interpolation in time of each marker's gaps of at most ``max_frames`` frames with a frame
    on both sides (gaps at the start and end of a marker's data are left NaN).

    X: (T, M, 3) positions, NaN where missing. times: (T,) seconds. Returns (X filled, number of marker gaps filled).
    """
    X = np.array(X, dtype=np.float64, copy=True)
    filled = 0
    if max_frames < 1:
        return X, 0
    for m in range(X.shape[1]):
        ok = np.isfinite(X[:, m]).all(-1)
        for s, e in interior_gaps(ok):
            if e - s <= max_frames:
                w = ((times[s:e] - times[s - 1]) / (times[e] - times[s - 1]))[:, None]
                X[s:e, m] = (1 - w) * X[s - 1, m] + w * X[e, m]
                filled += 1
    return X, filled


def gap_record(times: np.ndarray, s: int, e: int) -> dict:
    """A gap [s, e) as summary.json lists it: its number of frames and the times of its first and last frame (seconds)."""
    return {"frames": int(e - s), "from_s": round(float(times[s]), 6), "to_s": round(float(times[e - 1]), 6)}


def unseen_record(names, unseen: np.ndarray, times: np.ndarray, model_markers: frozenset[str]) -> dict:
    """summary.json's ``gaps.unseen_markers``: the model's markers left out of IK where they were unseen
    (``unseen`` (T, M) bool, :func:`mvcap.export.from_result.unseen_markers`): per marker its number of frames and
    the [from_s, to_s] times of each run."""
    from mvcap.fit.evidence import MIN_UNSEEN_FRAMES

    out = []
    for m, name in enumerate(names):
        if name in model_markers and unseen[:, m].any():
            out.append(
                {
                    "marker": str(name),
                    "frames": int(unseen[:, m].sum()),
                    "ranges_s": [
                        [round(float(times[s]), 6), round(float(times[e - 1]), 6)] for s, e in runs_of(unseen[:, m])
                    ],
                }
            )
    return {"min_frames": MIN_UNSEEN_FRAMES, "markers": out}
