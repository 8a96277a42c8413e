"""The one vertex-normal function (glTF export and the renderer both use it)."""

from __future__ import annotations

import numpy as np

from mvcap.geometry.mesh import vertex_normals


def _cube():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) - 0.5
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]  # outward, ccw
    faces = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return np.vstack([v, [[9.0, 9.0, 9.0]]]), np.array(faces)  # plus a vertex no face uses


def test_cube_corners_point_outward_and_an_unused_vertex_gets_the_fill():
    v, f = _cube()
    n = vertex_normals(v, f)
    assert n.dtype == np.float32 and n.shape == v.shape
    corners = v[:8] / np.linalg.norm(v[:8], axis=1, keepdims=True)
    # each corner touches three faces with two or one triangles: the normal leans outward, within 20 degrees of the diagonal
    assert np.all(np.sum(n[:8] * corners, axis=1) > np.cos(np.radians(20)))
    np.testing.assert_allclose(np.linalg.norm(n[:8], axis=1), 1.0, atol=1e-6)
    assert np.all(n[8] == 0)
    np.testing.assert_array_equal(vertex_normals(v, f, unused=(0.0, 1.0, 0.0))[8], [0, 1, 0])


def test_matches_the_float64_area_weighted_sum():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(200, 3))
    f = rng.integers(0, 200, size=(400, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    ref = np.zeros_like(v)
    for c in range(3):
        np.add.at(ref, f[:, c], fn)
    used = np.linalg.norm(ref, axis=1) > 1e-9
    ref = ref[used] / np.linalg.norm(ref[used], axis=1, keepdims=True)
    np.testing.assert_allclose(vertex_normals(v, f)[used], ref, atol=2e-5)
