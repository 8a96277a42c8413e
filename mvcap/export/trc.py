"""OUT/keypoints.trc: 3D markers for OpenSim, laid out as Pose2Sim writes them.

Layout (tab-separated, ``\\n`` line ends)::

    PathFileType<TAB>4<TAB>(X/Y/Z)<TAB>keypoints.trc
    DataRate<TAB>CameraRate<TAB>NumFrames<TAB>NumMarkers<TAB>Units<TAB>OrigDataRate<TAB>OrigDataStartFrame<TAB>OrigNumFrames
    30<TAB>30<TAB>T<TAB>M<TAB>m<TAB>30<TAB>1<TAB>T
    Frame#<TAB>Time<TAB>name1<TAB><TAB><TAB>name2 ... nameM
    <TAB><TAB>X1<TAB>Y1<TAB>Z1<TAB>X2 ... ZM
    (blank line)
    1<TAB>0.000000<TAB>x<TAB>y<TAB>z ... z

* Units are metres ("m"); Frame# counts from 1 at the first frame, as OpenSim's
  own writer (``TRCFileAdapter``) numbers rows; Time is the frame's time in
  seconds (``frame_times``, or ``index / fps`` from 0).
* The first four lines are Pose2Sim's. No line ends with a tab (a trailing tab
  breaks Pose2Sim's TRC-to-C3D converter).
* A missing marker (any NaN coordinate) is written as ``NaN NaN NaN``, which
  OpenSim and pandas both read as NaN. (Empty fields would do in the middle of
  a row, but OpenSim 4's reader drops trailing empty fields, so a row whose last
  marker is missing would come up short without a trailing tab.)
* Marker names are the caller's; :func:`mvcap.export.from_result.export_trc`
  writes the OpenSim / Pose2Sim names of :mod:`mvcap.export.opensim_names`.
* Axes: OpenSim is Y-up. Positions are rotated by
  ``C = mvcap.export.axes.up_to_y_matrix(up_axis)``: for a +z world the file's
  (X, Y, Z) = world (y, z, x), which is Pose2Sim's ``zup2yup`` column order;
  +y worlds are written unchanged, -y worlds as (x, -y, -z); see
  :mod:`mvcap.export.axes` for every axis. ``read_trc`` returns the file's
  (Y-up) coordinates.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError, check_shape
from mvcap.export._checks import as_markers, frame_rate, read_lines
from mvcap.export.axes import up_to_y_matrix
from mvcap.io.atomic import atomic_write_text

_HEADER_KEYS = (
    "DataRate",
    "CameraRate",
    "NumFrames",
    "NumMarkers",
    "Units",
    "OrigDataRate",
    "OrigDataStartFrame",
    "OrigNumFrames",
)


@dataclass(frozen=True, eq=False)
class TrcData:
    """A TRC file's content.

    marker_names: (M,) names. positions: (T, M, 3) float64 in the file's
    frame and units (mvcap writes metres, Y-up), NaN for missing markers.
    times: (T,) seconds. frame_numbers: (T,) ints. header: the 8 key/value
    pairs of lines 2-3 as strings (DataRate, ..., OrigNumFrames).
    """

    marker_names: tuple[str, ...]
    positions: np.ndarray
    times: np.ndarray
    frame_numbers: np.ndarray
    header: dict[str, str]

    @property
    def data_rate(self) -> float:
        return float(self.header["DataRate"])

    @property
    def units(self) -> str:
        return self.header["Units"]


def trc_text(
    marker_names,
    positions: np.ndarray,
    frame_times: np.ndarray | None = None,
    fps: float | None = None,
    up_axis: str = "unknown",
    file_name: str = "keypoints.trc",
    decimals: int = 6,
) -> str:
    """The TRC text. See :func:`write_trc`."""
    names, X = as_markers(
        marker_names,
        positions,
        "TRC",
        lambda n: (
            None
            if n and not any(c in n for c in "\t\r\n")
            else "is empty or holds a tab/newline; TRC names must be single tab-free words"
        ),
    )
    T, M = X.shape[:2]
    times, rate = _times_and_rate(T, frame_times, fps)
    Y = X @ up_to_y_matrix(up_axis).T  # (T, M, 3) Y-up, metres
    missing = np.any(np.isnan(Y), axis=-1)  # (T, M)

    r = _number(rate)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
        "\t".join(_HEADER_KEYS),
        "\t".join([r, r, str(T), str(M), "m", r, "1", str(T)]),
        "Frame#\tTime\t" + "\t\t\t".join(names),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, M + 1)),
        "",
    ]
    fmt = f"{{:.{int(decimals)}f}}"
    for t in range(T):
        fields = [str(t + 1), fmt.format(times[t])]
        for m in range(M):
            fields += ["NaN", "NaN", "NaN"] if missing[t, m] else [fmt.format(c) for c in Y[t, m]]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def write_trc(
    path: str | os.PathLike,
    marker_names,
    positions: np.ndarray,
    frame_times: np.ndarray | None = None,
    fps: float | None = None,
    up_axis: str = "unknown",
    decimals: int = 6,
) -> Path:
    """Write OpenSim markers to ``path`` (atomically).

    marker_names: (M,) names (tab-free). positions: (T, M, 3) metres, world
    frame, NaN where a marker is missing. frame_times: (T,) seconds, or None to
    use ``index / fps``. fps: the DataRate; by default 1 / median frame step of
    ``frame_times``. up_axis: the world's up axis; the file is rotated to Y-up.
    """
    path = Path(path)
    atomic_write_text(path, trc_text(marker_names, positions, frame_times, fps, up_axis, path.name, decimals))
    return path


def read_trc(path: str | os.PathLike) -> TrcData:
    """Read a TRC file (PathFileType 4); MvcapInputError names the file and line at fault."""
    path = Path(path)
    lines = read_lines(path, "TRC file")
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MvcapInputError(f"{path}: not a TRC file (expected 'PathFileType' on line 1 and 5 header lines)")
    keys = [k for k in lines[1].split("\t") if k.strip()]
    values = [v for v in lines[2].split("\t") if v.strip()]
    if tuple(k.strip() for k in keys) != _HEADER_KEYS or len(values) != len(keys):
        raise MvcapInputError(f"{path}: line 2-3: expected the keys {' '.join(_HEADER_KEYS)} with one value each")
    header = {k.strip(): v.strip() for k, v in zip(keys, values)}
    M = int(header["NumMarkers"])
    label_row = lines[3].split("\t")
    if label_row[:2] != ["Frame#", "Time"]:
        raise MvcapInputError(f"{path}: line 4: expected 'Frame#<TAB>Time' first")
    names = tuple(n.strip() for n in label_row[2:] if n.strip())
    if len(names) != M:
        raise MvcapInputError(f"{path}: line 4: expected {M} marker names (NumMarkers), found {len(names)}")
    xyz = [c.strip() for c in lines[4].split("\t") if c.strip()]
    if xyz != [f"{a}{i}" for i in range(1, M + 1) for a in "XYZ"]:
        raise MvcapInputError(f"{path}: line 5: expected X1 Y1 Z1 ... Z{M}")
    # OpenSim's writer ends the XYZ line and every row with a tab, Pose2Sim's ends neither: follow the XYZ line
    trailing_tab = lines[4].endswith("\t")
    frames, times, rows = [], [], []
    for lineno, line in enumerate(lines[5:], start=6):
        if not line.strip():
            if rows:
                break  # as OpenSim: an empty line after data ends the data
            continue
        fields = line.split("\t")
        if trailing_tab and fields[-1] == "":
            fields = fields[:-1]
        if len(fields) != 3 * M + 2:
            raise MvcapInputError(
                f"{path}: line {lineno}: expected {3 * M + 2} tab-separated fields (Frame#, Time, 3 per marker), got {len(fields)}"
            )
        try:
            frames.append(int(fields[0]))
            times.append(float(fields[1]))
            rows.append([float(c) if c.strip() else np.nan for c in fields[2:]])  # "NaN" and "" are both NaN
        except ValueError as exc:
            raise MvcapInputError(f"{path}: line {lineno}: {exc}") from None
    positions = np.array(rows, dtype=np.float64).reshape(len(rows), M, 3)
    return TrcData(names, positions, np.array(times, dtype=np.float64), np.array(frames, dtype=np.int64), header)


def _times_and_rate(T: int, frame_times, fps) -> tuple[np.ndarray, float]:
    if frame_times is None:
        if fps is None:
            raise MvcapInputError("write_trc: give frame_times (T,) seconds or fps")
        rate = frame_rate("fps", fps)
        return np.arange(T, dtype=np.float64) / rate, rate
    times = np.asarray(frame_times, dtype=np.float64)
    check_shape("frame_times", times, (T,))
    if not np.all(np.isfinite(times)) or (T > 1 and np.any(np.diff(times) <= 0)):
        raise MvcapInputError("frame_times: expected finite, strictly increasing seconds")
    if fps is not None:
        return times, frame_rate("fps", fps)
    if T < 2:
        raise MvcapInputError("write_trc: one frame gives no frame rate; pass fps")
    # rounded to 1e-6 Hz so that 1 / (1/30) prints as 30
    return times, frame_rate("frame rate from frame_times", round(1.0 / float(np.median(np.diff(times))), 6))


def _number(x: float) -> str:
    """30.0 -> '30', 29.97 -> '29.97' (shortest form that reads back the same)."""
    return np.format_float_positional(float(x), trim="-")
