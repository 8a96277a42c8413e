"""The CPU rasteriser: silhouette vs. the analytically projected mesh, z-buffer, distortion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from mvcap.body import BodyModel, load_body_model
from mvcap.calib.camera import Camera
from mvcap.synth.rigs import look_at
from mvcap.errors import MvcapInputError
from mvcap.render.overlay import ColoredMesh, composite, draw_keypoints, field_of_view, mosaic, render_mesh
from mvcap.render.raster import rasterize
from mvcap.geometry.mesh import vertex_normals
from mvcap.render.shading import headlight, part_colors, uniform_colors


def camera(
    size=(320, 240), f=300.0, dist=(0.0, 0.0, 0.0, 0.0, 0.0), center=(3.2, 0.4, 1.1), target=(0.0, 0.0, 0.9)
) -> Camera:
    R, t = look_at(np.array(center), np.array(target))
    w, h = size
    K = np.array([[f, 0, w / 2 - 0.5], [0, f, h / 2 - 0.5], [0, 0, 1]])
    return Camera("c", size, K, np.array(dist, dtype=np.float64), R, t)


@pytest.fixture(scope="module")
def body():
    data = load_body_model(None)
    model = BodyModel(data)
    pose = torch.zeros(1, 69)
    pose[0, 15 * 3 + 2], pose[0, 16 * 3 + 2] = -0.9, 0.9  # arms down a little
    pose[0, 0], pose[0, 4 * 3] = -0.4, 0.6  # a step
    with torch.no_grad():
        v = model(torch.tensor([[np.pi / 2, 0.0, 0.0]]), pose, None, torch.tensor([[0.0, 0.0, 1.0]])).vertices[0]
    return v.numpy().astype(np.float64), np.asarray(data.faces), data


def reference_mask(uv: np.ndarray, faces: np.ndarray, size, s: int = 4) -> np.ndarray:
    """The analytic silhouette: every projected triangle filled with cv2.fillPoly on an
    s-times finer grid (4 more bits sub-pixel), then a pixel is in where it is at least half covered.

    A pixel (x, y) spans [x - 0.5, x + 0.5]; fine pixel i has its centre at (i + 0.5) / s - 0.5.
    """
    w, h = size
    fine = np.zeros((h * s, w * s), np.uint8)
    q = np.round((s * (uv + 0.5) - 0.5) * 16).astype(np.int32)
    for f in faces:
        cv2.fillPoly(fine, [q[f]], 1, cv2.LINE_8, 4)
    cover = fine.reshape(h, s, w, s).mean(axis=(1, 3))
    return cover >= 0.5


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def test_silhouette_matches_projected_mesh(body):
    verts, faces, _ = body
    cam = camera(size=(480, 360), f=700.0, dist=(-0.12, 0.03, 0.0005, -0.0003, 0.0))
    uv = cam.project(verts)
    frags = rasterize(uv, cam.depth(verts), faces, cam.size)
    ours = frags.full_mask(cam.size)
    ref = reference_mask(uv, faces, cam.size)
    assert ref.sum() > 10_000  # the body covers a good part of the image
    assert iou(ours, ref) >= 0.98
    # depth of covered pixels lies within the mesh's depth range
    z = cam.depth(verts)
    d = frags.depth[frags.mask]
    assert d.min() >= z.min() - 1e-4 and d.max() <= z.max() + 1e-4


def test_near_triangle_hides_far_one():
    cam = camera(size=(64, 48), f=50.0, center=(0.0, -5.0, 0.0), target=(0.0, 0.0, 0.0))
    # camera looks along +y (world); two triangles facing it, near at y=-3 (z=2), far at y=0 (z=5), overlapping in the image
    near = np.array([[-0.6, -3.0, -0.5], [0.6, -3.0, -0.5], [0.0, -3.0, 0.6]])
    far = np.array([[-1.2, 0.0, -1.0], [1.5, 0.0, -1.0], [0.0, 0.0, 1.4]])
    verts = np.concatenate([near, far])
    for faces, near_id in ((np.array([[0, 1, 2], [3, 4, 5]]), 0), (np.array([[3, 4, 5], [0, 1, 2]]), 1)):
        frags = rasterize(cam.project(verts), cam.depth(verts), faces, cam.size)
        only_far = rasterize(cam.project(verts), cam.depth(verts), faces[[1 - near_id]], cam.size).full_mask(cam.size)
        only_near = rasterize(cam.project(verts), cam.depth(verts), faces[[near_id]], cam.size).full_mask(cam.size)
        full_face = np.full((cam.height, cam.width), -1)
        full_depth = np.full((cam.height, cam.width), np.inf)
        bh, bw = frags.face.shape
        full_face[frags.y0 : frags.y0 + bh, frags.x0 : frags.x0 + bw] = frags.face
        full_depth[frags.y0 : frags.y0 + bh, frags.x0 : frags.x0 + bw] = frags.depth
        overlap = only_far & only_near
        assert overlap.sum() > 50
        assert np.all(full_face[overlap] == near_id)
        np.testing.assert_allclose(full_depth[overlap], 2.0, atol=1e-5)
        far_only = only_far & ~only_near
        assert np.all(full_face[far_only] == 1 - near_id)
        np.testing.assert_allclose(full_depth[far_only], 5.0, atol=1e-5)


def test_interpenetrating_triangles_are_resolved_per_pixel():
    # camera at the origin looking along world +y; A leans one way, B the other: they cross at x = 0
    cam = camera(size=(64, 48), f=40.0, center=(0.0, 0.0, 0.0), target=(0.0, 1.0, 0.0))
    a = np.array([[-1.0, 3.0 - 0.5, -1.0], [1.0, 3.0 + 0.5, -1.0], [0.0, 3.0, 1.0]])  # depth 3 + x / 2
    b = np.array([[-1.0, 3.0 + 0.5, -1.2], [1.0, 3.0 - 0.5, -1.2], [0.0, 3.0, 1.2]])  # depth 3 - x / 2
    verts = np.concatenate([a, b])
    frags = rasterize(cam.project(verts), cam.depth(verts), np.array([[0, 1, 2], [3, 4, 5]]), cam.size)
    face = np.full((48, 64), -1)
    face[frags.y0 : frags.y0 + frags.face.shape[0], frags.x0 : frags.x0 + frags.face.shape[1]] = frags.face
    row = int(round(cam.project(np.array([[0.0, 3.0, 0.0]]))[0, 1]))
    cx = cam.K[0, 2]
    left, right = face[row, : int(cx) - 1], face[row, int(cx) + 2 :]
    assert set(left[left >= 0]) == {0} and set(right[right >= 0]) == {1}
    assert (left >= 0).sum() > 5 and (right >= 0).sum() > 5


def test_bad_shapes_and_indices_are_refused():
    uv, z = np.zeros((3, 2)), np.ones(3)
    with pytest.raises(MvcapInputError, match="faces index"):
        rasterize(uv, z, np.array([[0, 1, 3]]), (8, 8))
    with pytest.raises(MvcapInputError, match=r"expected \(N, 2\)"):
        rasterize(np.zeros((3, 3)), z, np.array([[0, 1, 2]]), (8, 8))


def test_triangles_behind_the_camera_are_skipped():
    cam = camera(size=(64, 48), f=50.0, center=(0.0, -5.0, 0.0), target=(0.0, 0.0, 0.0))
    verts = np.array([[-1.0, -6.0, -1.0], [1.0, -6.0, -1.0], [0.0, -6.0, 1.0]])  # 1 m behind
    frags = rasterize(cam.project(verts), cam.depth(verts), np.array([[0, 1, 2]]), cam.size)
    assert not frags.mask.any()


def test_strong_distortion_puts_a_straight_line_where_project_does():
    # a thin straight ribbon near the top of a strongly distorted view
    cam = camera(
        size=(320, 240), f=220.0, dist=(-0.35, 0.08, 0.0, 0.0, 0.0), center=(0.0, -3.0, 0.0), target=(0.0, 0.0, 0.0)
    )
    n = 60
    x = np.linspace(-1.6, 1.6, n)
    top = np.stack([x, np.zeros(n), np.full(n, 0.93)], 1)
    bottom = np.stack([x, np.zeros(n), np.full(n, 0.88)], 1)
    verts = np.concatenate([top, bottom])
    faces = np.array([[i, i + 1, n + i] for i in range(n - 1)] + [[i + 1, n + i + 1, n + i] for i in range(n - 1)])
    frags = rasterize(cam.project(verts), cam.depth(verts), faces, cam.size)
    mask = frags.full_mask(cam.size)
    # where Camera.project puts the ribbon's centre line, the ribbon is drawn
    centre = np.stack([np.linspace(-1.55, 1.55, 200), np.zeros(200), np.full(200, 0.905)], 1)
    uv = cam.project(centre)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= cam.width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= cam.height - 1)
    px = np.round(uv[inside]).astype(int)
    assert inside.sum() > 100
    assert mask[px[:, 1], px[:, 0]].mean() >= 0.99
    # and not where a pinhole camera would put it: the line is visibly bent
    pinhole = cam.with_(dist=np.zeros(5))
    uv0 = pinhole.project(centre)[inside]
    assert np.abs(uv0[:, 1] - uv[inside][:, 1]).max() > 6
    bent = np.abs(uv0[:, 1] - uv[inside][:, 1]) > 4
    q = np.round(uv0[bent]).astype(int)
    ok = (q[:, 1] >= 0) & (q[:, 1] < cam.height)
    assert not mask[q[ok, 1], q[ok, 0]].any()


def test_render_mesh_shades_and_blends(body):
    verts, faces, data = body
    cam = camera(size=(160, 120), f=140.0)
    img = np.full((120, 160, 3), 40, np.uint8)
    normals = vertex_normals(verts, faces)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    shade = headlight(verts, normals, cam.center)
    assert shade.min() >= 0.25 - 1e-6 and shade.max() <= 1.0 + 1e-6
    out = render_mesh(img, cam, ColoredMesh(verts, faces, normals, uniform_colors(len(verts))), alpha=0.6)
    mask = rasterize(cam.project(verts), cam.depth(verts), faces, cam.size).full_mask(cam.size)
    assert np.array_equal(out[~mask], img[~mask]) and np.all(img == 40)  # input untouched
    assert (out[mask].astype(int) - 40).mean() > 30
    parts = render_mesh(img, cam, ColoredMesh(verts, faces, normals, part_colors(data.weights)), alpha=1.0)
    assert len(np.unique(parts[mask].reshape(-1, 3), axis=0)) > 20
    with pytest.raises(MvcapInputError):
        composite(
            img,
            rasterize(cam.project(verts), cam.depth(verts), faces, cam.size),
            faces,
            uniform_colors(len(verts)),
            1.5,
        )


def test_keypoints_and_mosaic():
    cam = camera(size=(64, 48), f=50.0, center=(0.0, -5.0, 0.0), target=(0.0, 0.0, 0.0))
    img = np.zeros((48, 64, 3), np.uint8)
    pts = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    out = draw_keypoints(img, cam, pts, np.array([[0, 1], [1, 2]]))
    u = np.round(cam.project(pts[:2])).astype(int)
    assert out[u[0, 1], u[0, 0]].any() and out[u[1, 1], u[1, 0]].any() and not img.any()
    grid = mosaic([img, out, None], (32, 24))
    assert grid.shape == (48, 64, 3) and grid[:24, 32:].any() and not grid[24:].any()


def test_points_folded_back_by_the_lens_are_not_drawn():
    # k1 = -0.35 alone folds at x/z ~ 0.98: a point at x/z = 1.75 (60 degrees off axis) projects back near the centre
    cam = camera(
        size=(320, 240), f=350.0, dist=(-0.35, 0.0, 0.0, 0.0, 0.0), center=(0.0, 0.0, 0.0), target=(0.0, 1.0, 0.0)
    )
    normals, colors, faces = np.tile([0.0, 0.0, 1.0], (3, 1)), uniform_colors(3), np.array([[0, 1, 2]])
    img = np.zeros((240, 320, 3), np.uint8)

    def world(pc):  # camera frame (x/z, y/z, 1) * 3 m -> world
        return (np.asarray(pc) * 3.0 - cam.t) @ cam.R

    folded = world([[1.72, -0.03, 1.0], [1.80, -0.03, 1.0], [1.76, 0.03, 1.0]])
    uv = cam.project(folded)
    assert np.all((uv >= 0) & (uv < [320, 240]))  # the lens model puts them inside the image
    assert not render_mesh(img, cam, ColoredMesh(folded, faces, normals, colors), alpha=1.0).any()
    seen = world([[0.0, -0.05, 1.0], [0.1, -0.05, 1.0], [0.05, 0.05, 1.0]])
    assert render_mesh(img, cam, ColoredMesh(seen, faces, normals, colors), alpha=1.0).any()
    fov = field_of_view(cam)
    assert np.all(np.isfinite(fov)) and fov[1, 0] < 1.2


def test_blend_is_alpha_times_shaded_colour():
    cam = camera(size=(64, 48), f=50.0, center=(0.0, -5.0, 0.0), target=(0.0, 0.0, 0.0))
    verts = np.array(
        [[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [0.0, 0.0, 2.0]]
    )  # faces the camera: shade ~ 1 at the centre
    normals = np.tile([0.0, -1.0, 0.0], (3, 1))
    img = np.full((48, 64, 3), 100, np.uint8)
    out = render_mesh(
        img,
        cam,
        ColoredMesh(verts, np.array([[0, 1, 2]]), normals, uniform_colors(3, (1.0, 0.5, 0.0))),
        alpha=0.5,
        ambient=0.0,
    )
    c = np.round(cam.project(np.array([[0.0, 0.0, 0.0]]))[0]).astype(int)
    s = headlight(verts, normals, cam.center, ambient=0.0)  # per vertex, interpolated in the image
    shade = 0.25 * s[0] + 0.25 * s[1] + 0.5 * s[2]  # barycentrics of the origin (the triangle is parallel to the image)
    expected = 0.5 * 100 + 0.5 * 255 * np.array([1.0, 0.5, 0.0]) * shade
    np.testing.assert_allclose(out[c[1], c[0]], expected, atol=4)


def test_sink_abort_leaves_no_file(tmp_path):
    from mvcap.render.sink import VideoSink

    sink = VideoSink(tmp_path / "a.mp4", 25.0)
    for _ in range(3):
        sink.put(np.zeros((48, 64, 3), np.uint8))
    sink.abort()
    assert not any(tmp_path.iterdir())
    sink = VideoSink(tmp_path / "b.mp4", 25.0)
    for _ in range(3):
        sink.put(np.zeros((48, 64, 3), np.uint8))
    sink.close()
    assert (tmp_path / "b.mp4").is_file() and sink.frames == 3
