"""OUT/keypoints.c3d: the 3D markers as C3D, the format labs exchange markers in (Vicon, Qualisys, Visual3D, Mokka).

Written with ezc3d (``pip install 'mvcap[c3d]'``, a 1.2 MB wheel; imported lazily):

* POINT:LABELS: the marker names (OpenSim / Pose2Sim convention, :mod:`mvcap.export.opensim_names`);
* POINT:UNITS ``mm`` (positions are the metres of mvcap times 1000), POINT:RATE the frame rate,
  POINT:SCALE -1 (float data);
* the first frame is C3D frame 1 (header word 4, 1-based), the same numbering as keypoints.trc's Frame#;
* a marker missing in a frame (a frame not ``valid``, or NaN) has the residual -1, the C3D mark of an
  invalid point (readers then show a gap), and NaN coordinates in ezc3d; every other point has residual 0;
* axes: C3D labs are Z-up, so the capture's world is rotated by ``C_z = P @ up_to_y_matrix(up_axis)``
  with ``P`` the cyclic permutation Y-up -> Z-up, so that the world's up becomes +Z (a +z world such as a
  Qualisys lab is written unchanged; an "unknown" up axis is written unrotated).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.export._checks import as_markers, frame_rate
from mvcap.export.axes import normalize_up_axis, up_to_y_matrix

MM_PER_M = 1000.0
_YUP_TO_ZUP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # (x, y, z)_zup = (z, x, y)_yup


def up_to_z_matrix(up_axis: str) -> np.ndarray:
    """(3, 3) rotation with ``x_zup = C @ x_world`` and ``C @ up = +z``; the identity for "unknown"."""
    up = normalize_up_axis(up_axis)
    if up == "unknown":
        return np.eye(3)
    return _YUP_TO_ZUP @ up_to_y_matrix(up)


def import_ezc3d():
    try:
        import ezc3d  # noqa: PLC0415
    except ImportError as exc:
        raise MvcapInputError(f"the C3D export needs ezc3d ({exc}); install it with: pip install 'mvcap[c3d]'") from None
    return ezc3d


def write_c3d(
    path: str | os.PathLike,
    marker_names,
    positions: np.ndarray,
    fps: float,
    up_axis: str = "unknown",
) -> Path:
    """Write markers to ``path`` (atomically: a temporary name, then renamed).

    marker_names: (M,) names (ASCII, no spaces). positions: (T, M, 3) metres, world frame, NaN where a
    marker is missing. fps: frames per second. up_axis: the world's up axis (the file is Z-up).
    """
    ezc3d = import_ezc3d()
    names, X = as_markers(
        marker_names, positions, "C3D",
        lambda n: None if n and n.isascii() and not any(c.isspace() for c in n) else "is not a C3D label (expected one ASCII word)",
    )
    rate = frame_rate("fps", fps)
    T, M = X.shape[:2]
    if T == 0:
        raise MvcapInputError("positions: expected at least one frame")
    Z = MM_PER_M * X @ up_to_z_matrix(up_axis).T  # (T, M, 3) mm, Z-up
    missing = np.any(np.isnan(Z), axis=-1)  # (T, M)

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, M, T))
    pts[:3] = np.where(missing[..., None], np.nan, Z).transpose(2, 1, 0)
    c["data"]["points"] = pts
    residuals = np.where(missing, -1.0, 0.0).T[None]  # (1, M, T)
    c["data"]["meta_points"] = {"residuals": residuals, "camera_masks": np.zeros((7, M, T), dtype=bool)}
    c["header"]["points"]["first_frame"] = 0  # ezc3d counts from 0: C3D frame 1 in the file
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.c3d")
    try:
        c.write(str(tmp))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
