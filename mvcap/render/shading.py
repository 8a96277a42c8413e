"""Vertex normals, headlight Lambert shading and body-part colours.

All vectors are in the world frame (metres); a camera enters only through its
centre. Colours are RGB float32 in [0, 1].
"""

from __future__ import annotations

import numba
import numpy as np

from mvcap.errors import MvcapInputError

MESH_RGB = (0.62, 0.74, 0.92)  # default mesh colour (light blue)

# 24 distinct colours, one per SMPL joint (the argmax of the skinning weights).
PART_PALETTE = np.array(
    [
        (0.90, 0.90, 0.90), (0.12, 0.47, 0.71), (0.89, 0.10, 0.11), (0.60, 0.60, 0.60),
        (0.65, 0.81, 0.89), (0.98, 0.60, 0.60), (0.80, 0.80, 0.50), (0.20, 0.63, 0.17),
        (1.00, 0.50, 0.00), (0.55, 0.55, 0.80), (0.70, 0.87, 0.54), (0.99, 0.75, 0.44),
        (0.42, 0.24, 0.60), (0.79, 0.70, 0.84), (0.69, 0.35, 0.16), (0.98, 0.85, 0.20),
        (0.40, 0.76, 0.65), (0.99, 0.55, 0.38), (0.55, 0.63, 0.80), (0.91, 0.54, 0.76),
        (0.65, 0.85, 0.33), (1.00, 0.85, 0.18), (0.90, 0.77, 0.58), (0.70, 0.70, 0.70),
    ],
    dtype=np.float32,
)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 3) float32 unit area-weighted vertex normals of a mesh.

    vertices: (N, 3) float metres. faces: (F, 3) int, counter-clockwise seen from
    outside for outward normals (the sign does not matter for headlight shading).
    A vertex used by no face gets (0, 0, 0).
    """
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise MvcapInputError(f"vertex_normals: expected vertices (N, 3) and faces (F, 3), got {v.shape} and {f.shape}")
    return _normals_kernel(v, f)


@numba.njit(cache=True, nogil=True)
def _normals_kernel(v, f):  # pragma: no cover - compiled
    n = np.zeros(v.shape, dtype=np.float32)
    for k in range(f.shape[0]):
        a, b, c = f[k, 0], f[k, 1], f[k, 2]
        e1x, e1y, e1z = v[b, 0] - v[a, 0], v[b, 1] - v[a, 1], v[b, 2] - v[a, 2]
        e2x, e2y, e2z = v[c, 0] - v[a, 0], v[c, 1] - v[a, 1], v[c, 2] - v[a, 2]
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        for i in (a, b, c):
            n[i, 0] += nx
            n[i, 1] += ny
            n[i, 2] += nz
    for i in range(n.shape[0]):
        s = np.sqrt(n[i, 0] ** 2 + n[i, 1] ** 2 + n[i, 2] ** 2)
        if s > 0:
            n[i, 0] /= s
            n[i, 1] /= s
            n[i, 2] /= s
    return n


def headlight(vertices: np.ndarray, normals: np.ndarray, camera_center: np.ndarray, ambient: float = 0.25) -> np.ndarray:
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
