"""Draw docs/anatomical_markers.png: the anatomical marker set (mvcap.body.anatomical) on the default body's template
in its rest pose, front and right-side views, each marker labelled with its OpenSim name.

    python scripts/draw_anatomical_markers.py [--body-model PATH] [-o docs/anatomical_markers.png]

Orthographic views (front, right side, back, left side) drawn with mvcap's own rasteriser (mvcap.render), labels with OpenCV.
Each surface marker is drawn (a filled dot) in the view, of those that see it, its triangle faces most; the joint centres and keypoint
landmarks, inside the body, as rings in the front view.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mvcap.body import BodyModel
from mvcap.body.anatomical import anatomical_marker_set
from mvcap.geometry.mesh import vertex_normals
from mvcap.render.overlay import composite
from mvcap.render.raster import rasterize
from mvcap.render.shading import MESH_RGB

PX_PER_M = 285.0
MARGIN = 24
LABEL_W = 150
FONT, FONT_SCALE, LINE = cv2.FONT_HERSHEY_SIMPLEX, 0.36, 11
SURFACE_RGB, JOINT_RGB, LANDMARK_RGB = (200, 30, 30), (30, 90, 200), (20, 140, 60)


def view(vertices: np.ndarray, axis: int, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """((N, 2) horizontal, vertical) metres and (N,) depth (larger is farther) of an orthographic view along the
    model axis ``axis`` (0: x, 2: z), looking from the ``sign`` side; +y is up in the picture."""
    right = np.cross(-sign * np.eye(3)[axis], np.eye(3)[1])  # the picture's right: forward x up (front: +x)
    return np.stack([vertices @ right, vertices[:, 1]], 1), -sign * vertices[:, axis]


#: the views drawn, in a 2 x 2 grid (row by row): (name, model axis looked along, the side looked from)
VIEWS = (("front", 2, 1.0), ("right side", 0, -1.0), ("back", 2, -1.0), ("left side", 0, 1.0))


@dataclass(frozen=True)
class View:
    """One orthographic view of the rest template: the shaded picture (H, W, 3) uint8, the rasteriser's fragments,
    and how model points map to its pixels and depths."""

    axis: int
    sign: float
    picture: np.ndarray
    frags: object
    lo: np.ndarray
    hi: np.ndarray
    depth0: float

    def pixels(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((N, 2) pixels, (N,) depths in the rasteriser's frame) of model points (N, 3)."""
        hv, depth = project(points, self.axis, self.sign)
        px = np.stack([(hv[:, 0] - self.lo[0]) * PX_PER_M + MARGIN, (self.hi[1] - hv[:, 1]) * PX_PER_M + MARGIN], 1)
        return px, depth - self.depth0

    def visible(self, point: np.ndarray, tolerance_m: float = 0.01) -> bool:
        """Whether ``point`` (3,) is on the surface this view sees (not hidden behind another part)."""
        px, depth = self.pixels(point[None])
        iu, iw = int(round(px[0, 0])) - self.frags.x0, int(round(px[0, 1])) - self.frags.y0
        h, w = self.frags.depth.shape
        return 0 <= iw < h and 0 <= iu < w and depth[0] <= self.frags.depth[iw, iu] + tolerance_m


def project(vertices: np.ndarray, axis: int, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """((N, 2) horizontal, vertical) metres and (N,) depth (larger is farther) of an orthographic view along the
    model axis ``axis`` (0: x, 2: z), looking from the ``sign`` side; +y is up in the picture."""
    right = np.cross(-sign * np.eye(3)[axis], np.eye(3)[1])  # the picture's right: forward x up (front: +x)
    return np.stack([vertices @ right, vertices[:, 1]], 1), -sign * vertices[:, axis]


def make_view(model, axis: int, sign: float) -> View:
    """The shaded template (headlight-like Lambert shading) seen along ``axis`` from the ``sign`` side."""
    v, faces = np.asarray(model.data.v_template, np.float64), np.asarray(model.data.faces)
    hv, depth = project(v, axis, sign)
    lo, hi = hv.min(0), hv.max(0)
    size = (int((hi[0] - lo[0]) * PX_PER_M) + 2 * MARGIN, int((hi[1] - lo[1]) * PX_PER_M) + 2 * MARGIN)
    empty = View(axis, sign, np.zeros(0), None, lo, hi, float(depth.min()) - 1.0)
    frags = rasterize(empty.pixels(v)[0], depth - empty.depth0, faces, size)
    shade = 0.3 + 0.7 * np.clip(vertex_normals(v, faces) @ (sign * np.eye(3)[axis]), 0.0, 1.0)
    rgb = np.asarray(MESH_RGB)[None] * shade[:, None]
    picture = composite(np.full((size[1], size[0], 3), 255, np.uint8), frags, faces, rgb, 1.0)
    return View(axis, sign, picture, frags, lo, hi, empty.depth0)


def assign_views(model, markers, X: np.ndarray, views: list[View]) -> list[int]:
    """The view each marker is labelled in: for a surface marker, of the views that see it, the one its triangle
    faces most (any view when none sees it); joint centres and keypoint landmarks (inside the body): the front."""
    v, faces = np.asarray(model.data.v_template, np.float64), np.asarray(model.data.faces)
    out = []
    for m, kind in enumerate(markers.kinds):
        if kind != "surface":
            out.append(0)
            continue
        a, b, c = v[faces[markers.triangle[m]]]
        facing = np.array([np.cross(b - a, c - a) @ (w.sign * np.eye(3)[w.axis]) for w in views])
        seen = np.array([w.visible(X[m]) for w in views])
        out.append(int(np.argmax(np.where(seen, facing, -np.inf) if seen.any() else facing)))
    return out


def panel(view: View, X: np.ndarray, kinds, names) -> np.ndarray:
    """``view``'s picture with the markers ``X`` (M, 3) labelled in columns on both sides."""
    H, W = view.picture.shape[:2]
    image = np.full((H, W + 2 * LABEL_W, 3), 255, np.uint8)
    image[:, LABEL_W : LABEL_W + W] = view.picture
    px = view.pixels(X)[0] + [LABEL_W, 0]
    _labels(image, px, names, kinds, list(range(len(names))), W)
    return image


def _labels(image, px, names, kinds, rows, W) -> None:
    """Dots at the markers and their names in a column on the side of the picture nearer to each."""
    centre = LABEL_W + W / 2
    for left in (True, False):
        chosen = sorted((px[m][1], i) for i, m in enumerate(rows) if (px[m][0] < centre) == left)
        y_next = 0.0
        for y, i in chosen:
            m = rows[i]
            y_label = max(y, y_next)
            y_next = y_label + LINE
            x_text = 4 if left else image.shape[1] - LABEL_W + 4
            x_line = LABEL_W - 2 if left else image.shape[1] - LABEL_W + 2
            rgb = {"surface": SURFACE_RGB, "joint": JOINT_RGB, "landmark": LANDMARK_RGB}[kinds[i]]
            p = (int(round(px[m][0])), int(round(px[m][1])))
            cv2.line(image, p, (x_line, int(y_label)), (170, 170, 170), 1, cv2.LINE_AA)
            if kinds[i] != "surface":
                cv2.circle(image, p, 4, rgb, 1, cv2.LINE_AA)
            else:
                cv2.circle(image, p, 3, rgb, -1, cv2.LINE_AA)
            cv2.putText(image, names[i], (x_text, int(y_label) + 4), FONT, FONT_SCALE, rgb, 1, cv2.LINE_AA)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--body-model", default=None, help="SMPL-format model (default: the embedded body)")
    parser.add_argument(
        "-o", "--out", type=Path, default=Path(__file__).resolve().parent.parent / "docs" / "anatomical_markers.png"
    )
    args = parser.parse_args()
    model = BodyModel.load(args.body_model)
    markers = anatomical_marker_set(model)
    d = model.data
    X = markers.place(d.v_template, d.J_regressor @ d.v_template)
    views = [make_view(model, axis, sign) for _, axis, sign in VIEWS]
    where = np.array(assign_views(model, markers, X, views))
    panels = []
    for k, view in enumerate(views):
        sel = np.flatnonzero(where == k)
        pick = lambda seq: [seq[i] for i in sel]  # noqa: E731
        panels.append(panel(view, X[sel], pick(markers.kinds), pick(markers.names)))
        cv2.putText(panels[-1], VIEWS[k][0], (LABEL_W, 16), FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    rows = [panels[0:2], panels[2:4]]
    H = max(p.shape[0] for p in panels)
    widths = [max(rows[0][c].shape[1], rows[1][c].shape[1]) for c in range(2)]
    pad = lambda a, w: np.pad(a, ((0, H - a.shape[0]), (0, w - a.shape[1]), (0, 0)), constant_values=255)  # noqa: E731
    picture = np.concatenate([np.concatenate([pad(p, w) for p, w in zip(r, widths)], 1) for r in rows], 0)
    title = (
        f"mvcap anatomical markers ({len(markers.names)}) on {d.name}, rest pose: {', '.join(n for n, _, _ in VIEWS)}; "
        "red: on the surface, blue: joint centre, green: keypoint landmark (both inside the body)"
    )
    picture = np.concatenate([np.full((22, picture.shape[1], 3), 255, np.uint8), picture], 0)
    cv2.putText(picture, title, (8, 15), FONT, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"wrote {args.out} ({picture.shape[1]}x{picture.shape[0]}, {args.out.stat().st_size // 1024} kB)")


if __name__ == "__main__":
    main()
