"""The one camera model and the rig that holds several.

A :class:`Camera` is immutable and validated on construction. Extrinsics are
world->camera (``x_cam = R @ X_world + t``, t in metres); K is in pixels;
``dist`` holds OpenCV coefficients (see :mod:`mvcap.calib.distortion`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from itertools import combinations

import numpy as np

from mvcap.calib import distortion as D
from mvcap.errors import MvcapInputError


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera.

    name: unique within a rig.
    size: (width, height) in pixels.
    K: (3, 3) float64 intrinsics in pixels.
    dist: (n,) float64 OpenCV coefficients; n in 0/4/5/8/12/14, or 0/4 when fisheye.
    R: (3, 3) float64 world->camera rotation; t: (3,) float64 metres.
    fisheye: Kannala-Brandt model instead of the pinhole + OpenCV model.
    time_offset: seconds added to this camera's timestamps to put them on the common timeline.
    video: optional video file name recorded with the calibration.
    """

    name: str
    size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    fisheye: bool = False
    time_offset: float = 0.0
    video: str | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "K", _array(self, "K", self.K, (3, 3)))
        set_(self, "R", _array(self, "R", self.R, (3, 3)))
        set_(self, "t", _array(self, "t", self.t, (3,)))
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        set_(self, "dist", dist)
        for a in (self.K, self.R, self.t, self.dist):
            a.setflags(write=False)
        self._validate()

    def _validate(self) -> None:
        who = f"camera '{self.name}'"
        if not isinstance(self.name, str) or not self.name:
            raise MvcapInputError(f"camera name {self.name!r}: expected a non-empty string")
        try:
            w, h = (int(v) for v in self.size)
        except (TypeError, ValueError):
            raise MvcapInputError(f"{who} has size {self.size!r} (expected two integers: width, height)") from None
        if w <= 0 or h <= 0:
            raise MvcapInputError(f"{who} has image size {w}x{h} (expected positive width and height)")
        object.__setattr__(self, "size", (w, h))
        if not np.all(np.isfinite(self.K)) or not np.all(np.isfinite(self.R)) or not np.all(np.isfinite(self.t)):
            raise MvcapInputError(f"{who} has non-finite values in K, R or t")
        if not np.all(np.isfinite(self.dist)):
            raise MvcapInputError(f"{who} has non-finite distortion coefficients")
        fx, fy = self.K[0, 0], self.K[1, 1]
        if fx <= 0 or fy <= 0:
            raise MvcapInputError(f"{who} has K with focal lengths fx={fx:g}, fy={fy:g} (expected both > 0)")
        if not np.allclose(self.K[2], [0, 0, 1]) or self.K[1, 0] != 0:
            raise MvcapInputError(f"{who} has K third row {self.K[2].tolist()} (expected [0, 0, 1] and K[1,0] = 0)")
        allowed = D.FISHEYE_DIST_LENGTHS if self.fisheye else D.PINHOLE_DIST_LENGTHS
        if self.dist.size not in allowed:
            model = "fisheye" if self.fisheye else "OpenCV"
            raise MvcapInputError(
                f"{who} has {self.dist.size} distortion coefficients (expected one of {allowed} for the {model} model)"
            )
        det = float(np.linalg.det(self.R))
        if abs(det - 1.0) > 1e-5:
            hint = "; R may be transposed or mirrored" if det < 0 else ""
            raise MvcapInputError(f"{who} has R with det {det:+.2f} (expected +1){hint}")
        err = float(np.abs(self.R @ self.R.T - np.eye(3)).max())
        if err > 1e-5:
            raise MvcapInputError(f"{who} has R that is not orthonormal (|R Rᵀ - I| = {err:.2g}, expected < 1e-5)")

    # --- derived quantities -------------------------------------------------------
    @property
    def width(self) -> int:
        return self.size[0]

    @property
    def height(self) -> int:
        return self.size[1]

    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in world coordinates, metres: ``-Rᵀ t``."""
        return -self.R.T @ self.t

    @property
    def view_direction(self) -> np.ndarray:
        """(3,) unit optical axis (+z of the camera) in world coordinates."""
        return self.R[2].copy()

    @property
    def P(self) -> np.ndarray:
        """(3, 4) projection matrix ``K [R | t]`` for undistorted pixels."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    # --- geometry -----------------------------------------------------------------
    def project(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world points, metres -> (..., 2) distorted pixels."""
        pts = np.asarray(points, dtype=np.float64)
        flat = pts.reshape(-1, 3)
        uv = D.project_points_np(flat, self.K, self.R, self.t, self.dist, self.fisheye)
        return uv.reshape(*pts.shape[:-1], 2)

    def depth(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> (...,) z in the camera frame, metres (> 0 in front)."""
        pts = np.asarray(points, dtype=np.float64)
        return pts @ self.R[2] + self.t[2]

    def undistort_points(self, pixels: np.ndarray, normalized: bool = False) -> np.ndarray:
        """(..., 2) distorted pixels -> undistorted pixels (same K), or normalised coordinates."""
        px = np.asarray(pixels, dtype=np.float64)
        out = D.undistort_pixels_np(px.reshape(-1, 2), self.K, self.dist, self.fisheye, normalized)
        return out.reshape(px.shape)

    def with_(self, **changes) -> "Camera":
        """A copy with some fields changed (cameras are never edited in place)."""
        return replace(self, **changes)

    def allclose(self, other: "Camera", atol: float = 1e-9) -> bool:
        """Same name, size, model and parameters to ``atol`` (distortion zero-padded)."""
        if (self.name, self.size, self.fisheye) != (other.name, other.size, other.fisheye):
            return False
        n = max(self.dist.size, other.dist.size)
        da, db = np.zeros(n), np.zeros(n)
        da[: self.dist.size], db[: other.dist.size] = self.dist, other.dist
        return (
            all(
                np.allclose(a, b, atol=atol, rtol=0)
                for a, b in ((self.K, other.K), (self.R, other.R), (self.t, other.t), (da, db))
            )
            and abs(self.time_offset - other.time_offset) <= atol
        )


def _array(cam: Camera, field_name: str, value, shape) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise MvcapInputError(f"camera '{cam.name}' field {field_name}: expected numbers of shape {shape}") from None
    if a.size == int(np.prod(shape)):
        a = a.reshape(shape)
    if a.shape != shape:
        raise MvcapInputError(f"camera '{cam.name}' field {field_name}: expected shape {shape}, got {a.shape}")
    return a


@dataclass(frozen=True)
class Rig:
    """An ordered set of cameras with unique names.

    source: the file it came from (for messages); format: the reader's name.
    intrinsics_only: the file says it holds intrinsics only (rig.yaml ``intrinsics_only: true``, as
    ``mvcap calib intrinsics`` writes): R and t mean nothing (see :attr:`has_extrinsics`).
    """

    cameras: tuple[Camera, ...]
    source: str = "<memory>"
    format: str = "rig"
    notes: tuple[str, ...] = field(default=())
    intrinsics_only: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "cameras", tuple(self.cameras))
        if not self.cameras:
            raise MvcapInputError(f"{self.source}: no cameras found (expected at least one)")
        seen: set[str] = set()
        for c in self.cameras:
            if c.name in seen:
                raise MvcapInputError(f"{self.source}: duplicate camera name '{c.name}' (expected unique names)")
            seen.add(c.name)

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self):
        return iter(self.cameras)

    def __getitem__(self, key: int | str) -> Camera:
        if isinstance(key, str):
            for c in self.cameras:
                if c.name == key:
                    return c
            raise KeyError(key)
        return self.cameras[key]

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    def subset(self, names: list[str]) -> "Rig":
        """The cameras named, in that order."""
        return replace(self, cameras=tuple(self[n] for n in names))

    @property
    def has_extrinsics(self) -> bool:
        """False for a file of intrinsics only: marked so, or two or more cameras all at R = I, t = 0
        (what an intrinsics calibration writes in any format)."""
        if self.intrinsics_only:
            return False
        if len(self.cameras) < 2:
            return True
        return not all(
            np.allclose(c.R, np.eye(3), atol=1e-9) and np.allclose(c.t, 0.0, atol=1e-12) for c in self.cameras
        )

    def to_record(self) -> dict:
        """run.json's ``calibration`` record: the rig as loaded (metres, world->camera), JSON-ready.

        ``{"source", "format", "cameras": [{"name", "size" [w, h], "K" 3x3, "dist" [n], "R" 3x3, "t" [3],
        "fisheye", "time_offset"}, ...]}`` (no notes, no video names); :meth:`from_record` reads it back."""
        return {
            "source": self.source,
            "format": self.format,
            "cameras": [
                {
                    "name": c.name,
                    "size": list(c.size),
                    "K": c.K.tolist(),
                    "dist": c.dist.tolist(),
                    "R": c.R.tolist(),
                    "t": c.t.tolist(),
                    "fisheye": c.fisheye,
                    "time_offset": c.time_offset,
                }
                for c in self.cameras
            ],
        }

    @classmethod
    def from_record(cls, record: dict, where: str) -> "Rig":
        """The rig of a :meth:`to_record` record (run.json's ``calibration``). ``where`` names the run (its folder) in
        messages, and is the source when the record has none. A record missing a field, or of the wrong
        type, raises :class:`MvcapInputError` naming ``where`` (a camera's bad value names that camera)."""
        try:
            cameras = tuple(
                Camera(
                    c["name"],
                    tuple(c["size"]),
                    c["K"],
                    c["dist"],
                    c["R"],
                    c["t"],
                    fisheye=bool(c.get("fisheye", False)),
                    time_offset=float(c.get("time_offset", 0.0)),
                )
                for c in record["cameras"]
            )
            return cls(cameras, source=str(record.get("source", where)), format=str(record.get("format", "rig")))
        except (KeyError, TypeError, AttributeError) as e:
            raise MvcapInputError(
                f"{where}: run.json has no usable 'calibration' section ({e!r}); re-run 'mvcap run'"
            ) from None
        except MvcapInputError as e:
            raise MvcapInputError(f"{where}: run.json's 'calibration': {e}") from None

    def distances(self) -> np.ndarray:
        """(V, V) distances between camera centres, metres."""
        c = np.stack([cam.center for cam in self.cameras])
        return np.linalg.norm(c[:, None] - c[None], axis=-1)

    def warnings(self) -> list[str]:
        """Human-readable warnings about implausible values (never raised)."""
        out: list[str] = []
        for cam in self.cameras:
            w, h = cam.size
            fx, fy = cam.K[0, 0], cam.K[1, 1]
            if not (0.1 * max(w, h) <= fx <= 20 * max(w, h)):
                out.append(
                    f"camera '{cam.name}': fx = {fx:.1f} px is implausible for a {w}x{h} image (expected 0.1-20x the width)"
                )
            if abs(fx - fy) > 0.1 * max(fx, fy):
                out.append(f"camera '{cam.name}': fx = {fx:.1f} and fy = {fy:.1f} differ by more than 10%")
            cx, cy = cam.K[0, 2], cam.K[1, 2]
            if not (0 <= cx <= w and 0 <= cy <= h):
                out.append(f"camera '{cam.name}': principal point ({cx:.1f}, {cy:.1f}) lies outside the {w}x{h} image")
            if not cam.fisheye and cam.dist.size and abs(cam.dist[0]) > 2:
                out.append(f"camera '{cam.name}': k1 = {cam.dist[0]:.3g} is very large; is this a fisheye lens?")
        if len(self.cameras) > 1 and self.has_extrinsics:
            d = self.distances()
            iu = np.triu_indices(len(self.cameras), 1)
            if d[iu].max() > 30:
                out.append(
                    f"camera centres are up to {d[iu].max():.1f} m apart; is the file in millimetres or centimetres? "
                    "(set 'units' in the file)"
                )
            for i, j in combinations(range(len(self.cameras)), 2):
                if d[i, j] < 1e-3:
                    out.append(f"cameras '{self.cameras[i].name}' and '{self.cameras[j].name}' share one centre")
        return out
