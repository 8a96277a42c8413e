"""Headlight Lambert shading and body-part colours (vertex normals: :func:`mvcap.geometry.mesh.vertex_normals`).

All vectors are in the world frame (metres); a camera enters only through its
centre. Colours are RGB float32 in [0, 1].
"""

from __future__ import annotations

import numpy as np

from mvcap.errors import MvcapInputError

MESH_RGB = (0.62, 0.74, 0.92)  # default mesh colour (light blue)
#: one colour per person of a ``--person all`` run (person id modulo its length); far apart in hue
PERSON_PALETTE = (
    (0.95, 0.55, 0.20),
    (0.30, 0.80, 0.35),
    (0.85, 0.30, 0.80),
    (0.20, 0.75, 0.90),
    (0.95, 0.85, 0.20),
    (0.90, 0.25, 0.25),
)

# 24 distinct colours, one per SMPL joint (the argmax of the skinning weights).
PART_PALETTE = np.array(
    [
        (0.90, 0.90, 0.90),
        (0.12, 0.47, 0.71),
        (0.89, 0.10, 0.11),
        (0.60, 0.60, 0.60),
        (0.65, 0.81, 0.89),
        (0.98, 0.60, 0.60),
        (0.80, 0.80, 0.50),
        (0.20, 0.63, 0.17),
        (1.00, 0.50, 0.00),
        (0.55, 0.55, 0.80),
        (0.70, 0.87, 0.54),
        (0.99, 0.75, 0.44),
        (0.42, 0.24, 0.60),
        (0.79, 0.70, 0.84),
        (0.69, 0.35, 0.16),
        (0.98, 0.85, 0.20),
        (0.40, 0.76, 0.65),
        (0.99, 0.55, 0.38),
        (0.55, 0.63, 0.80),
        (0.91, 0.54, 0.76),
        (0.65, 0.85, 0.33),
        (1.00, 0.85, 0.18),
        (0.90, 0.77, 0.58),
        (0.70, 0.70, 0.70),
    ],
    dtype=np.float32,
)


def headlight(
    vertices: np.ndarray, normals: np.ndarray, camera_center: np.ndarray, ambient: float = 0.25
) -> np.ndarray:
    """(N,) float32 Lambert intensity in [ambient, 1] with the light at the camera.

    vertices, normals: (N, 3) world frame (metres, unit vectors). camera_center:
    (3,) metres. Two-sided: ``ambient + (1 - ambient) * |n . l|`` with l the unit
    vector from the vertex to the camera.
    """
    l = np.asarray(camera_center, dtype=np.float32)[None] - np.asarray(vertices, dtype=np.float32)
    l /= np.maximum(np.linalg.norm(l, axis=1, keepdims=True), 1e-9)
    cos = np.abs(np.einsum("ij,ij->i", l, np.asarray(normals, dtype=np.float32)))
    return (ambient + (1.0 - ambient) * cos).astype(np.float32)


def part_colors(weights: np.ndarray, palette: np.ndarray = PART_PALETTE) -> np.ndarray:
    """(N, 3) float32 RGB per vertex: the palette colour of its argmax skinning joint.

    weights: (N, J) skinning weights. palette: (P, 3) RGB in [0, 1], used cyclically when J > P.
    """
    w = np.asarray(weights)
    if w.ndim != 2:
        raise MvcapInputError(f"part_colors: weights has shape {w.shape}, expected (N, J)")
    part = np.argmax(w, axis=1)
    return np.ascontiguousarray(palette[part % len(palette)], dtype=np.float32)


def uniform_colors(n: int, rgb: tuple[float, float, float] = MESH_RGB) -> np.ndarray:
    """(n, 3) float32: the same RGB for every vertex."""
    return np.tile(np.asarray(rgb, dtype=np.float32), (n, 1))


def person_rgb(person: int | None) -> tuple[float, float, float]:
    """The mesh colour of person ``person`` of a ``--person all`` run (:data:`PERSON_PALETTE`), or the
    default :data:`MESH_RGB` for a run of one person (None)."""
    return MESH_RGB if person is None else PERSON_PALETTE[person % len(PERSON_PALETTE)]
