"""Is the fitted body believable? The check behind quality.json's ``"status"`` and ``mvcap run --strict``.

The triangulation keeps, frame by frame, the views that agree with each other, so its reprojection
error stays near the detector's own 2D noise even when one view sees someone else. The fitted body
has to explain every view it uses with one body over the whole sequence. When the fit's median
reprojection error is far above the triangulation's, the body is not the person the views agree on:
typically a body stitched from two people in view, a camera whose calibration or sync is wrong, or a
view that followed another person.

Rule (pixels of the distorted images, medians over the frames and keypoints):

* the run is **suspect** when the fit's median error is above ``MAX_PX`` (50 px), or above
  ``RATIO`` (3) times the triangulation's and above ``FLOOR_PX`` (10 px; below it both are within
  a detector's noise, and a synthetic run's 1 px triangulation would make 3 px "suspect");
* the same rule, camera by camera, names the cameras at fault (one camera at fault also makes the run
  suspect: a wrong camera hides in the overall median), and, for each, the frames whose error
  is above that camera's threshold (``min(MAX_PX, max(FLOOR_PX, RATIO x its triangulation error))``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RATIO = 3.0
MAX_PX = 50.0
FLOOR_PX = 10.0
_SHOWN_RANGES = 4


def _median(a: np.ndarray) -> float | None:
    a = np.asarray(a, np.float64)
    return float(np.nanmedian(a)) if np.isfinite(a).any() else None


def _too_far(fit_px: float | None, tri_px: float | None) -> bool:
    if fit_px is None:
        return False
    if fit_px > MAX_PX:
        return True
    return tri_px is not None and fit_px > FLOOR_PX and fit_px > RATIO * tri_px


def frame_ranges(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) frame-index ranges where ``mask`` (T,) is True."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def _ranges_text(ranges: list[tuple[int, int]]) -> str:
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in ranges[:_SHOWN_RANGES]]
    more = len(ranges) - _SHOWN_RANGES
    return ", ".join(parts) + (f" and {more} more range{'s' if more > 1 else ''}" if more > 0 else "")


@dataclass(frozen=True)
class FitCheck:
    """The outcome of :func:`check_fit`.

    status: "ok" or "suspect". fit_px / tri_px: overall medians (px; None where nothing was seen).
    cameras: {name: {"fit_px", "tri_px", "frames": [[first, last], ...]}} for the cameras at fault.
    valid_frames / frames: the fit's valid frames and all frames.
    """

    status: str
    fit_px: float | None
    tri_px: float | None
    valid_frames: int
    frames: int
    cameras: dict = field(default_factory=dict)

    @property
    def suspect(self) -> bool:
        return self.status == "suspect"

    def record(self) -> dict:
        """For quality.json and run.json."""
        return {
            "status": self.status,
            "fit_median_reproj_error_px": self.fit_px,
            "triangulation_median_reproj_error_px": self.tri_px,
            "rule": f"fit median > {MAX_PX:g} px, or > {RATIO:g} x the triangulation's and > {FLOOR_PX:g} px",
            "cameras": self.cameras,
        }

    def warning(self) -> str:
        """One line naming the cameras and frames at fault (only meaningful when suspect)."""
        tri = f"{self.tri_px:.1f} px" if self.tri_px is not None else "no value"
        cams = "; ".join(
            f"{n} {c['fit_px']:.0f} px (triangulation {c['tri_px']:.0f} px)"
            + (f" in frames {_ranges_text(c['frames'])} (from 0)" if c["frames"] else "")
            if c["tri_px"] is not None
            else f"{n} {c['fit_px']:.0f} px"
            for n, c in self.cameras.items()
        )
        return (
            f"suspect result: the fitted body's median reprojection error is {self.fit_px:.1f} px against the triangulation's {tri} "
            f"({self.valid_frames} of {self.frames} frames valid); worst: {cams or 'no single camera'}. "
            "A second person in view, a wrong calibration or sync, or a view following someone else does this; see report.html"
        )


def check_fit(fit_reproj_px: np.ndarray, tri_reproj_px: np.ndarray, camera_names, valid: np.ndarray) -> FitCheck:
    """Compare the fit's and the triangulation's reprojection errors (both (T, V) px, NaN where unseen)."""
    fit = np.asarray(fit_reproj_px, np.float64)
    tri = np.asarray(tri_reproj_px, np.float64)
    fit_px, tri_px = _median(fit), _median(tri)
    cameras = {}
    for v, name in enumerate(camera_names):
        f, t = _median(fit[:, v]), _median(tri[:, v])
        if not _too_far(f, t):
            continue
        threshold = MAX_PX if t is None else min(MAX_PX, max(FLOOR_PX, RATIO * t))
        bad = np.nan_to_num(fit[:, v], nan=0.0) > threshold
        cameras[str(name)] = {"fit_px": f, "tri_px": t, "frames": [list(r) for r in frame_ranges(bad)]}
    cameras = dict(sorted(cameras.items(), key=lambda kv: -kv[1]["fit_px"]))
    status = "suspect" if _too_far(fit_px, tri_px) or cameras else "ok"
    valid = np.asarray(valid, bool)
    return FitCheck(status, fit_px, tri_px, int(valid.sum()), int(valid.size), cameras)
