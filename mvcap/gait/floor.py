"""The floor plane of a trial, from the up axis and the lowest foot points.

In walking at least one foot is on the floor in every frame, so the lowest of the four contact points
(:data:`mvcap.body.feet.CONTACT_POINTS`) of a frame is a floor point, give or take the fit's error. The floor is
then:

* its normal: the capture's up axis, tilted to the plane fitted through those lowest points (Huber-weighted least
  squares) only when they cover at least :data:`MIN_EXTENT_M` in both floor directions; a straight walk or a
  treadmill covers one direction or none, and a tilt about the walking line cannot be seen, so the up axis stays;
* its height: the median of the lowest points' heights (half of the frames at or below it: a robust level for
  fitted feet that go a few centimetres through the floor and above it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvcap.errors import MvcapInputError

#: the lowest points must spread this far (metres, 4 standard deviations) in both floor directions for a tilt
MIN_EXTENT_M = 1.0
#: Huber's threshold for the plane fit (metres)
HUBER_M = 0.02


@dataclass(frozen=True)
class Floor:
    """The plane {x : up . x = offset_m}: up (3,) unit world vector; offset_m metres; tilted: whether ``up`` was
    fitted to the feet (else it is the capture's up axis); extent_m: (2,) the lowest points' spread (4 SD) in the
    two floor directions, metres."""

    up: np.ndarray
    offset_m: float
    tilted: bool
    extent_m: tuple[float, float]

    def height(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world metres -> (...) metres above the floor."""
        return np.asarray(points) @ self.up - self.offset_m

    def to_dict(self) -> dict:
        return {
            "up": [float(v) for v in self.up],
            "offset_m": float(self.offset_m),
            "tilt_fitted": bool(self.tilted),
            "extent_m": [float(v) for v in self.extent_m],
        }


def _plane_basis(up: np.ndarray) -> np.ndarray:
    """(2, 3) two unit vectors spanning the plane normal to ``up``."""
    a = np.eye(3)[int(np.argmin(np.abs(up)))]
    e1 = np.cross(up, a)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(up, e1)])


def _huber_plane(xy: np.ndarray, h: np.ndarray, iterations: int = 10) -> np.ndarray:
    """(3,) (a, b, c) of h = a x + b y + c by Huber-weighted least squares; xy (N, 2), h (N,) metres."""
    A = np.concatenate([xy, np.ones((len(h), 1))], 1)
    w = np.ones(len(h))
    for _ in range(iterations):
        coef = np.linalg.lstsq(A * w[:, None], h * w, rcond=None)[0]
        r = np.abs(A @ coef - h)
        w = np.sqrt(np.where(r <= HUBER_M, 1.0, HUBER_M / np.maximum(r, 1e-12)))
    return coef


def estimate_floor(points: np.ndarray, up: np.ndarray) -> Floor:
    """The :class:`Floor` of a trial. points: (T, 4, 3) world metres, the contact points (NaN where not fitted);
    up: (3,) the capture's up axis (world)."""
    up = np.asarray(up, np.float64)
    up = up / np.linalg.norm(up)
    pts = np.asarray(points, np.float64)
    ok = np.isfinite(pts).all((1, 2))
    if ok.sum() < 10:
        raise MvcapInputError(f"the feet are fitted in {int(ok.sum())} frames: at least 10 are needed for a floor")
    pts = pts[ok]
    h = pts @ up
    lowest = pts[np.arange(len(pts)), np.argmin(h, 1)]  # (N, 3)
    basis = _plane_basis(up)
    xy = (lowest - lowest.mean(0)) @ basis.T
    extent = 4 * xy.std(0)
    tilted = bool(extent.min() >= MIN_EXTENT_M)
    if tilted:
        a, b, _ = _huber_plane(xy, lowest @ up)
        n = up - a * basis[0] - b * basis[1]
        up = n / np.linalg.norm(n)
    return Floor(up, float(np.median(lowest @ up)), tilted, (float(extent[0]), float(extent[1])))
