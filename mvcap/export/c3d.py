"""OUT/keypoints.c3d: the 3D markers as C3D, the format labs exchange markers in (Vicon, Qualisys, Visual3D, Mokka).

Written with ezc3d (``pip install 'mvcap[c3d]'``, a 1.2 MB wheel; imported lazily):

* POINT:LABELS: the marker names (OpenSim / Pose2Sim convention, :mod:`mvcap.export.opensim_names`);
* POINT:UNITS ``mm`` (positions are the metres of mvcap times 1000), POINT:RATE the frame rate,
  POINT:SCALE -1 (float data);
* the first frame is C3D frame 1 (header word 4, 1-based), the same numbering as keypoints.trc's Frame#;
* residuals, C3D's per-point quality word: a marker missing in a frame (a frame not ``valid``, or NaN: also
  a marker unseen there, :func:`mvcap.export.from_result.unseen_markers`, issue 32) has the residual -1, the C3D mark of an invalid point (readers then show a gap), and NaN coordinates in ezc3d;
  a point with an error (``residuals``: for the fitted body's keypoints, the fit's 3D error at that point,
  the distance from the fitted keypoint to the triangulated one) has that error in mm, rounded to whole
  millimetres (the step is ``|POINT:SCALE|`` = 1 mm), at least 1 and at most 255 (the byte's limit); a point
  with no error to give (the fitted body where no keypoint was triangulated: modelled, not measured) has 0,
  C3D's mark of a processed point. The word is written as the C3D standard asks (c3d.org, "Notes for
  programmers - floating-point 3D data": the signed integer value of word 4 holds the camera mask in its
  high byte and the residual / ``|POINT:SCALE|`` in its low byte; mvcap's camera mask is 0), which the
  ``c3d`` package, Mokka and Vicon read. ezc3d up to at least 1.6 writes and reads that word with the bytes
  swapped (ezc3d issue 386), so ezc3d reads these residuals as 0, and -1 for the invalid points;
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
        raise MvcapInputError(
            f"the C3D export needs ezc3d ({exc}); install it with: pip install 'mvcap[c3d]'"
        ) from None
    return ezc3d


def write_c3d(
    path: str | os.PathLike,
    marker_names,
    positions: np.ndarray,
    fps: float,
    up_axis: str = "unknown",
    residuals: np.ndarray | None = None,
) -> Path:
    """Write markers to ``path`` (atomically: a temporary name, then renamed).

    marker_names: (M,) names (ASCII, no spaces). positions: (T, M, 3) metres, world frame, NaN where a
    marker is missing. fps: frames per second. up_axis: the world's up axis (the file is Z-up).
    residuals: (T, M) metres >= 0, each point's error, NaN where there is none to give (written 0); None:
    no point has one. Where a position is missing the residual is -1 whatever is given.
    """
    ezc3d = import_ezc3d()
    names, X = as_markers(
        marker_names,
        positions,
        "C3D",
        lambda n: (
            None
            if n and n.isascii() and not any(c.isspace() for c in n)
            else "is not a C3D label (expected one ASCII word)"
        ),
    )
    rate = frame_rate("fps", fps)
    T, M = X.shape[:2]
    if T == 0:
        raise MvcapInputError("positions: expected at least one frame")
    Z = MM_PER_M * X @ up_to_z_matrix(up_axis).T  # (T, M, 3) mm, Z-up
    missing = np.any(np.isnan(Z), axis=-1)  # (T, M)
    word4 = residual_words(missing, residuals)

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
        _write_point_words(tmp, word4)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def residual_words(missing: np.ndarray, residuals: np.ndarray | None) -> np.ndarray:
    """(T, M) float32 values of each point's word 4 (POINT:SCALE -1, camera mask 0): -1 where ``missing``,
    else the residual in whole mm, 1..255, or 0 where ``residuals`` is NaN or None (see the module doc)."""
    T, M = missing.shape
    if residuals is None:
        mm = np.full((T, M), np.nan)
    else:
        r = np.asarray(residuals, dtype=np.float64)
        if r.shape != (T, M):
            raise MvcapInputError(f"residuals: expected shape ({T}, {M}) (frames, markers), got {r.shape}")
        if np.any(r < 0) or np.any(np.isinf(r)):
            raise MvcapInputError("residuals: expected errors >= 0 metres, or NaN where a point has none")
        mm = MM_PER_M * r
    word = np.where(np.isnan(mm), 0.0, np.clip(np.round(np.nan_to_num(mm)), 1.0, 255.0))
    return np.where(missing, -1.0, word).astype(np.float32)


def _write_point_words(path: Path, word4: np.ndarray) -> None:
    """Set word 4 of every 3D point in the C3D file ezc3d wrote at ``path`` to ``word4`` (T, M) float32.

    The file is ezc3d's: Intel processor, float points (POINT:SCALE < 0), no analog samples; the data block
    (header word 9) holds T frames of M points of four float32 words.
    """
    import struct

    T, M = word4.shape
    with open(path, "r+b") as fh:
        header = fh.read(512)
        param_block, points, analog, first, last = header[0], *struct.unpack_from("<4H", header, 2)
        scale = struct.unpack_from("<f", header, 12)[0]
        data_block = struct.unpack_from("<H", header, 16)[0]
        fh.seek((param_block - 1) * 512 + 3)
        processor = fh.read(1)[0]
        if (processor, points, analog, last - first + 1) != (84, M, 0, T) or scale >= 0:
            raise RuntimeError(
                f"{path}: not the C3D layout ezc3d writes (processor {processor}, {points} points, "
                f"{analog} analog, {last - first + 1} frames, scale {scale})"
            )
        fh.seek((data_block - 1) * 512)
        data = np.frombuffer(fh.read(T * M * 16), dtype="<f4").reshape(T, M, 4).copy()
        data[..., 3] = word4
        fh.seek((data_block - 1) * 512)
        fh.write(data.astype("<f4").tobytes())
