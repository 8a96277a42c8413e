"""Draw a fitted body over one camera's frame: mesh, keypoint skeleton, mosaics.

Images are (H, W, 3) uint8 RGB; functions return new images and never edit
their inputs. Vertices and keypoints are world-frame metres; a
:class:`mvcap.calib.camera.Camera` projects them with its lens distortion.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from mvcap.calib.camera import Camera
from mvcap.errors import MvcapInputError
from mvcap.render.raster import Fragments, rasterize
from mvcap.render.shading import headlight

SKELETON_RGB = (255, 200, 40)
KEYPOINT_RGB = (255, 60, 40)


@dataclass(frozen=True)
class ColoredMesh:
    """A mesh to draw: vertices, normals (N, 3) world frame, metres / unit; faces (F, 3) int; colors (N, 3) float
    RGB in [0, 1] before shading."""

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    colors: np.ndarray


def render_mesh(
    image: np.ndarray,
    camera: Camera,
    mesh: ColoredMesh,
    alpha: float = 0.6,
    ambient: float = 0.25,
    fov: np.ndarray | None = None,
) -> np.ndarray:
    """The frame with the mesh drawn over it: z-buffered, headlight-shaded, alpha-blended.

    image: (H, W, 3) uint8 RGB, the camera's (distorted) frame. mesh: what to draw (:class:`ColoredMesh`).
    alpha: mesh opacity in [0, 1]. ambient: the shading's ambient share. fov: the camera's
    :func:`field_of_view` (computed when None; pass it in to save 3 ms a frame).

    The vertices are projected with ``camera.project`` (distortion included) and
    the triangles filled with straight edges in distorted pixel space (accurate
    for small triangles, see :mod:`mvcap.render.raster`). Vertices outside the
    widened field of view are dropped with their triangles: a lens polynomial can
    fold such far-off points back into the image.
    """
    img = _check_image(image)
    vertices, faces = mesh.vertices, mesh.faces
    fov = field_of_view(camera) if fov is None else fov
    uv = camera.project(vertices)
    z = camera.depth(vertices)
    z = np.where(in_view(camera, vertices, fov), z, -1.0)
    frags = rasterize(uv, z, faces, (img.shape[1], img.shape[0]))
    shade = headlight(vertices, mesh.normals, camera.center, ambient)
    shaded = np.ascontiguousarray(np.asarray(mesh.colors, dtype=np.float32) * shade[:, None])
    return composite(img, frags, faces, shaded, alpha)


def field_of_view(camera: Camera, margin: float = 0.25) -> np.ndarray:
    """(2, 2) float64 ``[[x_lo, y_lo], [x_hi, y_hi]]``: the box of normalised camera
    coordinates (x/z, y/z, OpenCV camera frame) that the image border undistorts to,
    widened by ``margin`` times its size on every side."""
    w, h = camera.size
    s = np.linspace(0.0, 1.0, 9)
    zero, one = np.zeros(9), np.ones(9)
    border = np.concatenate(
        [
            np.stack([s * (w - 1), zero], 1),
            np.stack([s * (w - 1), one * (h - 1)], 1),
            np.stack([zero, s * (h - 1)], 1),
            np.stack([one * (w - 1), s * (h - 1)], 1),
        ]
    )
    n = camera.undistort_points(border, normalized=True)
    # keep the border points that the lens model maps back (beyond a fold it cannot)
    rays = np.concatenate([n, np.ones((len(n), 1))], axis=1) @ camera.R  # camera frame -> world directions
    again = camera.project(camera.center + rays)
    ok = np.all(np.isfinite(n), axis=1) & (np.linalg.norm(again - border, axis=1) < 1.0)
    if not ok.any():
        return np.array([[-np.inf, -np.inf], [np.inf, np.inf]])
    lo, hi = n[ok].min(axis=0), n[ok].max(axis=0)
    pad = margin * (hi - lo)
    return np.stack([lo - pad, hi + pad])


def in_view(camera: Camera, points: np.ndarray, fov: np.ndarray) -> np.ndarray:
    """(N,) bool: world points (N, 3), metres, in front of the camera and inside ``fov`` (see :func:`field_of_view`)."""
    pc = np.asarray(points, dtype=np.float64) @ camera.R.T + camera.t
    z = pc[:, 2]
    front = z > 1e-9
    xy = pc[:, :2] / np.where(front, z, 1.0)[:, None]
    return front & np.all((xy >= fov[0]) & (xy <= fov[1]), axis=1)


def composite(
    image: np.ndarray, frags: Fragments, faces: np.ndarray, vertex_rgb: np.ndarray, alpha: float
) -> np.ndarray:
    """Alpha-blend the rasterised mesh over ``image``.

    image: (H, W, 3) uint8 RGB. frags: from :func:`rasterize` on this image size.
    faces: (F, 3) int, the faces rasterised. vertex_rgb: (N, 3) float RGB in
    [0, 1] (shaded), interpolated with the fragments' barycentrics.
    out = (1 - alpha) * image + alpha * 255 * colour where the mesh is, image elsewhere.
    """
    img = _check_image(image)
    if not 0.0 <= alpha <= 1.0:
        raise MvcapInputError(f"alpha {alpha}: expected a value in [0, 1]")
    out = img.copy()
    bh, bw = frags.face.shape
    if bh and bw:
        region = out[frags.y0 : frags.y0 + bh, frags.x0 : frags.x0 + bw]
        _blend_kernel(
            region,
            frags.face,
            frags.bary,
            np.ascontiguousarray(faces, dtype=np.int32),
            np.ascontiguousarray(vertex_rgb, dtype=np.float32),
            np.float32(alpha),
        )
    return out


@numba.njit(cache=True, nogil=True)
def _blend_kernel(region, face, bary, faces, rgb, alpha):  # pragma: no cover - compiled
    h, w = face.shape
    for y in range(h):
        for x in range(w):
            f = face[y, x]
            if f < 0:
                continue
            b0 = bary[y, x, 0]
            b1 = bary[y, x, 1]
            b2 = 1.0 - b0 - b1
            i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
            for c in range(3):
                col = (b0 * rgb[i0, c] + b1 * rgb[i1, c] + b2 * rgb[i2, c]) * 255.0
                val = (1.0 - alpha) * region[y, x, c] + alpha * col + 0.5
                region[y, x, c] = np.uint8(min(max(val, 0.0), 255.0))


def draw_keypoints(
    image: np.ndarray,
    camera: Camera,
    points: np.ndarray,
    edges: np.ndarray,
    mask: np.ndarray | None = None,
    line_rgb: tuple[int, int, int] | None = None,
) -> np.ndarray:
    """The frame with keypoints reprojected and joined by the keypoint set's edges.

    points: (K, 3) world metres. edges: (E, 2) int index pairs (KeypointSet.edges).
    mask: (K,) bool, points to draw (default: all finite points in front of the camera).
    line_rgb: the skeleton's colour, 0-255 (default SKELETON_RGB; a person's own with ``--person all``).
    Lines are straight between the distorted projections of their end points.
    """
    img = _check_image(image)
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise MvcapInputError(f"draw_keypoints: points has shape {pts.shape}, expected (K, 3)")
    ok = np.isfinite(pts).all(axis=1)
    ok[ok] &= camera.depth(pts[ok]) > 1e-3
    if mask is not None:
        ok &= np.asarray(mask, dtype=bool)
    uv = np.zeros((len(pts), 2))
    if ok.any():
        uv[ok] = camera.project(pts[ok])
    ok &= np.isfinite(uv).all(axis=1) & (np.abs(uv) < 1e5).all(axis=1)
    out = img.copy()
    scale = max(1, int(round(max(img.shape[:2]) / 480)))
    q = np.round(uv * 16).astype(np.int64)  # 4 bits of sub-pixel precision
    for a, b in np.asarray(edges, dtype=np.int64).reshape(-1, 2):
        if ok[a] and ok[b]:
            cv2.line(
                out,
                (int(q[a, 0]), int(q[a, 1])),
                (int(q[b, 0]), int(q[b, 1])),
                line_rgb or SKELETON_RGB,
                scale,
                cv2.LINE_AA,
                4,
            )
    for k in np.flatnonzero(ok):
        cv2.circle(out, (int(q[k, 0]), int(q[k, 1])), 16 * (scale + 1), KEYPOINT_RGB, -1, cv2.LINE_AA, 4)
    return out


def mosaic(images: list[np.ndarray | None], tile_size: tuple[int, int], columns: int | None = None) -> np.ndarray:
    """A grid of the views, row-major, each resized to ``tile_size`` = (width, height).

    images: one (H, W, 3) uint8 RGB per view, or None for a black tile.
    columns: grid width (default ceil(sqrt(V))). Returns (rows * h, columns * w, 3) uint8.
    """
    if not images:
        raise MvcapInputError("mosaic: no views given")
    tw, th = (int(s) for s in tile_size)
    cols = columns or int(np.ceil(np.sqrt(len(images))))
    rows = int(np.ceil(len(images) / cols))
    out = np.zeros((rows * th, cols * tw, 3), dtype=np.uint8)
    for i, im in enumerate(images):
        if im is None:
            continue
        r, c = divmod(i, cols)
        tile = im if im.shape[:2] == (th, tw) else cv2.resize(im, (tw, th), interpolation=cv2.INTER_AREA)
        out[r * th : (r + 1) * th, c * tw : (c + 1) * tw] = tile
    return out


def mosaic_tile_size(sizes: list[tuple[int, int]], max_width: int = 1920) -> tuple[int, int]:
    """Tile (width, height) for a mosaic of views of ``sizes`` (width, height):
    the largest view, shrunk so that the grid is at most ``max_width`` wide; even numbers (for yuv420p)."""
    w = max(s[0] for s in sizes)
    h = max(s[1] for s in sizes)
    cols = int(np.ceil(np.sqrt(len(sizes))))
    f = min(1.0, max_width / (cols * w))
    return max(2, int(w * f) // 2 * 2), max(2, int(h * f) // 2 * 2)


def _check_image(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise MvcapInputError(f"expected an (H, W, 3) uint8 RGB image, got shape {img.shape} dtype {img.dtype}")
    return np.ascontiguousarray(img)
