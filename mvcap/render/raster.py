"""A z-buffered triangle rasteriser on the CPU (numba), for overlays on video frames.

Convention: pixels are OpenCV's, (u, v) = (column, row) with the centre of the
top-left pixel at (0, 0). A pixel belongs to a triangle when its centre lies
inside it (edges included, to within 1e-7 of the area). Depth is the camera-frame
z in metres (+z forward, OpenCV camera); the buffer keeps the largest 1/z, which
is the nearest surface, and 1/z is interpolated linearly in image space (exact
for a pinhole camera). No OpenGL, no GPU, no display, and no OpenGL-style axis
flips: everything stays in OpenCV's camera and pixel conventions.

Distortion: callers project the vertices with the calibrated lens model
(:meth:`mvcap.calib.camera.Camera.project`) and the triangles are filled with
straight edges in that distorted pixel space. A lens bends straight edges, so
this is an approximation whose error grows with a triangle's size and the
distortion's curvature; for a body mesh (triangles a few pixels across) it is
well below a pixel.

Work is confined to the bounding box of the projected vertices, clipped to
the image; the result holds buffers of that box only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from mvcap.errors import MvcapInputError

NEAR_M = 1e-3  # triangles with a vertex closer than this (metres, camera z) are skipped
_EDGE_EPS = 1e-7


@dataclass(frozen=True, eq=False)
class Fragments:
    """What the rasteriser found inside the box ``x0 <= u < x0 + w, y0 <= v < y0 + h``.

    x0, y0: top-left pixel of the box in the image (ints). face: (h, w) int32
    index of the visible triangle, -1 where none. bary: (h, w, 2) float32 image-space
    barycentric weights of the visible triangle's first two vertices (the third is
    1 - sum). depth: (h, w) float32 camera z of the visible surface, metres; inf where none.
    """

    x0: int
    y0: int
    face: np.ndarray
    bary: np.ndarray
    depth: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """(h, w) bool: covered pixels."""
        return self.face >= 0

    def full_mask(self, size: tuple[int, int]) -> np.ndarray:
        """(H, W) bool coverage on the whole image of ``size`` = (width, height)."""
        w, h = size
        out = np.zeros((h, w), dtype=bool)
        bh, bw = self.face.shape
        out[self.y0 : self.y0 + bh, self.x0 : self.x0 + bw] = self.mask
        return out


def rasterize(uv: np.ndarray, z: np.ndarray, faces: np.ndarray, size: tuple[int, int]) -> Fragments:
    """Rasterise a triangle mesh already projected to pixels.

    uv: (N, 2) float pixels (distorted, OpenCV convention). z: (N,) float metres,
    camera-frame depth of each vertex. faces: (F, 3) int vertex indices.
    size: (width, height) of the image in pixels. Triangles with a vertex at
    z < NEAR_M (behind or at the camera) or with a non-finite vertex are skipped.
    """
    uv = np.asarray(uv, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    faces = np.asarray(faces)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise MvcapInputError(f"rasterize: uv has shape {uv.shape}, expected (N, 2)")
    if z.shape != (uv.shape[0],):
        raise MvcapInputError(f"rasterize: z has shape {z.shape}, expected ({uv.shape[0]},)")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise MvcapInputError(f"rasterize: faces has shape {faces.shape}, expected (F, 3)")
    if len(faces) and (faces.min() < 0 or faces.max() >= uv.shape[0]):
        raise MvcapInputError(
            f"rasterize: faces index vertices {faces.min()}..{faces.max()}, expected 0..{uv.shape[0] - 1}"
        )
    W, H = (int(s) for s in size)
    ok = np.isfinite(uv).all(axis=1) & np.isfinite(z) & (z >= NEAR_M)
    x0, y0, x1, y1 = _box(uv[ok], W, H)
    bw, bh = max(x1 - x0, 0), max(y1 - y0, 0)
    face = np.full((bh, bw), -1, dtype=np.int32)
    bary = np.zeros((bh, bw, 2), dtype=np.float32)
    invz_buf = np.zeros((bh, bw), dtype=np.float64)
    if bw and bh and len(faces):
        invz = np.where(ok, 1.0 / np.where(ok, z, 1.0), -1.0)
        _raster_kernel(
            np.ascontiguousarray(uv[:, 0] - x0),
            np.ascontiguousarray(uv[:, 1] - y0),
            invz,
            np.ascontiguousarray(faces, dtype=np.int32),
            face,
            bary,
            invz_buf,
        )
    with np.errstate(divide="ignore"):
        depth = np.where(face >= 0, 1.0 / invz_buf, np.inf).astype(np.float32)
    return Fragments(x0, y0, face, bary, depth)


def _box(uv: np.ndarray, W: int, H: int) -> tuple[int, int, int, int]:
    """Pixel box [x0, x1) x [y0, y1) holding every pixel centre the points can cover, clipped to the image."""
    if not len(uv):
        return 0, 0, 0, 0
    lo = np.ceil(uv.min(axis=0))
    hi = np.floor(uv.max(axis=0)) + 1
    x0, y0 = int(min(max(lo[0], 0), W)), int(min(max(lo[1], 0), H))
    x1, y1 = int(min(max(hi[0], 0), W)), int(min(max(hi[1], 0), H))
    return x0, y0, x1, y1


@numba.njit(cache=True, nogil=True)
def _raster_kernel(u, v, invz, faces, face_buf, bary_buf, invz_buf):  # pragma: no cover - compiled
    """Fill face_buf / bary_buf / invz_buf (box coordinates) with the nearest triangle per pixel."""
    h, w = face_buf.shape
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        za, zb, zc = invz[i0], invz[i1], invz[i2]
        if za <= 0.0 or zb <= 0.0 or zc <= 0.0:
            continue
        ax, ay, bx, by, cx, cy = u[i0], v[i0], u[i1], v[i1], u[i2], v[i2]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area == 0.0 or not np.isfinite(area):
            continue
        xmin = max(int(np.ceil(min(ax, bx, cx))), 0)
        xmax = min(int(np.floor(max(ax, bx, cx))), w - 1)
        ymin = max(int(np.ceil(min(ay, by, cy))), 0)
        ymax = min(int(np.floor(max(ay, by, cy))), h - 1)
        if xmin > xmax or ymin > ymax:
            continue
        inv = 1.0 / area
        # barycentrics are affine in (x, y): value at the box corner + steps
        w0_x = -(cy - by) * inv
        w0_y = (cx - bx) * inv
        w1_x = -(ay - cy) * inv
        w1_y = (ax - cx) * inv
        w0_r = ((bx - xmin) * (cy - ymin) - (by - ymin) * (cx - xmin)) * inv
        w1_r = ((cx - xmin) * (ay - ymin) - (cy - ymin) * (ax - xmin)) * inv
        for py in range(ymin, ymax + 1):
            w0 = w0_r
            w1 = w1_r
            for px in range(xmin, xmax + 1):
                w2 = 1.0 - w0 - w1
                if w0 >= -_EDGE_EPS and w1 >= -_EDGE_EPS and w2 >= -_EDGE_EPS:
                    iz = w0 * za + w1 * zb + w2 * zc
                    if iz > invz_buf[py, px]:
                        invz_buf[py, px] = iz
                        face_buf[py, px] = f
                        bary_buf[py, px, 0] = w0
                        bary_buf[py, px, 1] = w1
                w0 += w0_x
                w1 += w1_x
            w0_r += w0_y
            w1_r += w1_y
