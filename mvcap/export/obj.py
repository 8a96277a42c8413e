"""Wavefront OBJ meshes: one file per frame (OUT/meshes/NNNNNN.obj).

Text, one ``v x y z`` line per vertex (metres, 6 decimals, in the frame the
caller's vertices are in: mvcap writes OBJ's Y-up convention, the calibration's
world rotated by the run's up axis, see
:func:`mvcap.export.from_result.write_posed_obj`) and one ``f i j k`` line per triangle (1-based indices, the caller's
winding order: counter-clockwise seen from outside for SMPL faces).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mvcap.export._checks import as_faces, as_float
from mvcap.io.atomic import atomic_write_text


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """The OBJ text of one triangle mesh: vertices (N, 3) metres, faces (F, 3) 0-based indices."""
    v = as_float("vertices", vertices, (None, 3))
    f = as_faces("faces", faces, v.shape[0])
    lines = [f"# {v.shape[0]} vertices, {f.shape[0]} faces; units: metres"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v.tolist()]
    lines += [f"f {a} {b} {c}" for a, b, c in (f + 1).tolist()]
    return "\n".join(lines) + "\n"


def write_obj(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write one mesh to ``path`` (atomically). vertices (N, 3) metres; faces (F, 3) 0-based ints."""
    atomic_write_text(path, obj_text(vertices, faces))
    return Path(path)


def write_obj_sequence(
    folder: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray, start: int = 0
) -> list[Path]:
    """Write ``folder/000000.obj`` ... one mesh per frame.

    vertices: (T, N, 3) metres; faces: (F, 3) shared by all frames; file k is
    named ``f"{start + k:06d}.obj"``. Returns the paths in frame order.
    """
    v = as_float("vertices", vertices, (None, None, 3))
    f = as_faces("faces", faces, v.shape[1])
    folder = Path(folder)
    return [write_obj(folder / f"{start + t:06d}.obj", v[t], f) for t in range(v.shape[0])]
