"""Input checks shared by the export writers (shapes, finite values, skeleton trees, marker names, frame rates)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError, check_shape


def as_float(name: str, array, expected: tuple, finite: bool = True) -> np.ndarray:
    """``array`` as float64 after checking its shape (and that it holds no NaN/inf when ``finite``)."""
    arr = np.asarray(array, dtype=np.float64)
    check_shape(name, arr, expected)
    if finite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise MvcapInputError(
            f"{name}: non-finite value at index {tuple(int(i) for i in bad)}; expected finite numbers"
        )
    return arr


def as_faces(name: str, faces, n_vertices: int) -> np.ndarray:
    """(F, 3) int64 vertex indices, each in [0, n_vertices)."""
    arr = np.asarray(faces)
    check_shape(name, arr, (None, 3))
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.all(arr == np.round(arr)):
            raise MvcapInputError(f"{name}: expected integer vertex indices, got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < 0 or arr.max() >= n_vertices):
        raise MvcapInputError(f"{name}: vertex indices must lie in [0, {n_vertices}); got [{arr.min()}, {arr.max()}]")
    return arr


def as_parents(name: str, parents, n_joints: int) -> np.ndarray:
    """(J,) int64 parent indices: joint 0 is the only root (-1) and every parent precedes its child."""
    arr = np.asarray(parents).astype(np.int64).reshape(-1)
    if arr.shape != (n_joints,):
        raise MvcapInputError(f"{name}: expected {n_joints} parent indices, got {arr.shape[0]}")
    if n_joints == 0 or arr[0] != -1:
        raise MvcapInputError(f"{name}: joint 0 must be the root (parent -1)")
    for j in range(1, n_joints):
        if not 0 <= arr[j] < j:
            raise MvcapInputError(
                f"{name}: joint {j} has parent {arr[j]}; expected a parent index in [0, {j}) (parents before children, one root)"
            )
    return arr


def as_markers(marker_names, positions, fmt: str, bad_name) -> tuple[list[str], np.ndarray]:
    """(names, (T, M, 3) float64 positions) of a marker file in format ``fmt`` ("TRC", "C3D").

    bad_name(name) -> str or None: why a name is not valid in that format. Names must be unique;
    positions may hold NaN (a missing marker), never inf.
    """
    names = [str(n) for n in marker_names]
    for n in names:
        why = bad_name(n)
        if why:
            raise MvcapInputError(f"marker_names: '{n}' {why}")
    if len(set(names)) != len(names):
        raise MvcapInputError(f"marker_names: duplicate names; each {fmt} marker needs its own name")
    X = np.asarray(positions, dtype=np.float64)
    check_shape("positions", X, (None, len(names), 3))
    if np.any(np.isinf(X)):
        raise MvcapInputError("positions: infinite values; use NaN for a missing marker")
    return names, X


def read_lines(path, what: str) -> list[str]:
    """The UTF-8 lines of ``path``; MvcapInputError names the file and ``what`` it should be."""
    try:
        return Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise MvcapInputError(f"{path}: cannot read {what} ({exc})") from None


def frame_rate(name: str, fps) -> float:
    fps = float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise MvcapInputError(f"{name}: expected a frame rate > 0 frames per second, got {fps}")
    return fps
