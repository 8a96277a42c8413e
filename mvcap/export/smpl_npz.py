"""OUT/smpl.npz, the file codec: a :class:`mvcap.fit.result.SmplResult` as plain arrays (DESIGN.md, "smpl.npz keys").

The file is an ordinary ``.npz`` without pickled objects: strings are numpy
unicode arrays (0-d for one string, (K,) for a list), so
``np.load(path, allow_pickle=False)`` reads it, and AMASS-style readers find
``poses`` (T, 72) (axis-angle, global orientation first), ``trans`` (T, 3),
``betas``, ``gender`` and ``mocap_framerate`` where they expect them. The
smplx names ``global_orient`` (T, 3), ``body_pose`` (T, 69) and ``transl``
(T, 3) are stored too; they are views of ``poses``/``trans`` in memory and
copies in the file.

Frames: T on the output timeline (``frame_times``, seconds); V cameras; K
keypoints of ``keypoint_set``. Positions are metres in the calibration's world
frame, whose up axis ``up_axis`` records ("+z", "-y", ... or "unknown").
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.fit.result import (
    ARRAY_KEYS,
    CALIBRATION_KEYS,
    DERIVED_KEYS,
    SMPL_NPZ_KEYS,
    STRING_KEYS,
    SmplResult,
    validate_fields,
)
from mvcap.io.atomic import atomic_savez


def save_smpl_npz(path: str | os.PathLike, result: SmplResult, compressed: bool = True) -> Path:
    """Write ``result`` to ``path`` (atomically; readable with ``np.load(path, allow_pickle=False)``)."""
    if not isinstance(result, SmplResult):
        raise TypeError(f"save_smpl_npz: expected a SmplResult, got {type(result).__name__}")
    atomic_savez(path, compressed=compressed, **result.to_arrays())
    return Path(path)


def load_smpl_npz(path: str | os.PathLike) -> SmplResult:
    """Read an mvcap smpl.npz; MvcapInputError names the file, the key and what was expected."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise MvcapInputError(f"{where}: no such file (expected an smpl.npz written by mvcap)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            names = set(npz.files)
            missing = [k for k in SMPL_NPZ_KEYS if k not in names]
            if missing:
                raise MvcapInputError(
                    f"{where}: missing key(s) {', '.join(missing)}; an mvcap smpl.npz has {', '.join(SMPL_NPZ_KEYS)}"
                )
            raw = {k: _read_key(npz, k, where) for k in SMPL_NPZ_KEYS}
            calibration = {k: _read_key(npz, k, where) for k in CALIBRATION_KEYS if k in names}
    except MvcapInputError:
        raise
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        # ValueError: np.load found neither a zip nor an .npy and refused to try pickle
        raise MvcapInputError(f"{where}: not a readable .npz file ({exc})") from None
    derived = {k: raw.pop(k) for k in DERIVED_KEYS}
    values: dict = {k: raw[k] for k in ARRAY_KEYS}
    for k in STRING_KEYS:
        values[k] = _scalar_string(raw[k], k, where)
    values["mocap_framerate"] = _scalar_float(raw["mocap_framerate"], "mocap_framerate", where)
    values.update(calibration)
    clean = validate_fields(values, where)
    _check_derived(clean, derived, where)
    return SmplResult(**clean)


# --- validation -------------------------------------------------------------


def _read_key(npz, key: str, where: str) -> np.ndarray:
    try:
        return npz[key]
    except ValueError as exc:  # object arrays need pickle, which we refuse
        raise MvcapInputError(
            f"{where}: key '{key}' holds pickled Python objects ({exc}); expected a plain numpy array"
        ) from None


def _scalar_string(arr: np.ndarray, key: str, where: str) -> str:
    arr = np.asarray(arr)
    if arr.shape != () or arr.dtype.kind not in "US":
        raise MvcapInputError(
            f"{where}: key '{key}': expected one string (a 0-d unicode array), got dtype {arr.dtype} shape {arr.shape}"
        )
    value = arr[()]
    return value.decode() if isinstance(value, bytes) else str(value)


def _scalar_float(arr, key: str, where: str) -> float:
    arr = np.asarray(arr)
    if arr.size != 1 or arr.dtype.kind not in "fiu":
        raise MvcapInputError(f"{where}: key '{key}': expected one number, got dtype {arr.dtype} shape {arr.shape}")
    return float(arr.reshape(()))


def _check_derived(clean: dict, derived: dict, where: str) -> None:
    """The stored smplx-named copies must agree with poses / trans."""
    T = clean["poses"].shape[0]
    truth = {"global_orient": clean["poses"][:, :3], "body_pose": clean["poses"][:, 3:], "transl": clean["trans"]}
    for key, (expected, meaning) in DERIVED_KEYS.items():
        arr = np.asarray(derived[key])
        exp = tuple(T if e == "T" else e for e in expected)
        if arr.shape != exp:
            raise MvcapInputError(f"{where}: key '{key}' ({meaning}): expected shape {exp}, got {arr.shape}")
        if arr.dtype.kind not in "fiu" or not np.allclose(arr, truth[key], rtol=0, atol=1e-9, equal_nan=True):
            raise MvcapInputError(f"{where}: key '{key}' disagrees with {meaning}; the file was edited inconsistently")
