"""Mesh geometry shared by the exports and the renderer: area-weighted vertex normals.

Vertices are metres in any frame (the normals are in the same frame); faces index them, counter-clockwise
seen from outside for outward normals.
"""

from __future__ import annotations

import numba
import numpy as np

from mvcap.errors import MvcapInputError


def vertex_normals(
    vertices: np.ndarray, faces: np.ndarray, unused: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """(N, 3) float32 unit area-weighted vertex normals of a mesh (accumulated in float32).

    vertices: (N, 3) float metres. faces: (F, 3) int, counter-clockwise seen from
    outside for outward normals (the sign does not matter for headlight shading).
    A vertex used by no face (or whose faces cancel) gets ``unused``.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise MvcapInputError(f"vertex_normals: expected vertices (N, 3) and faces (F, 3), got {v.shape} and {f.shape}")
    n = _normals_kernel(v, f)
    if any(unused):
        n[~(n != 0).any(1)] = np.asarray(unused, np.float32)
    return n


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
