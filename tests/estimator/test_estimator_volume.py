"""Back-projection, crops and aggregation of the volumetric estimator: known answers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from mvcap.calib import distortion as D
from mvcap.calib.camera import Camera
from mvcap.synth.rigs import look_at, ring_rig
from mvcap.errors import MvcapInputError
from mvcap.calib.camera_batch import CameraBatch, crop_affine, crop_intrinsics, resize_intrinsics
from mvcap.estimator.heatmaps import heatmap_inputs, person_boxes, render_heatmaps
from mvcap.estimator.volume import aggregate, back_project, cuboid_points, voxel_offsets

DT = torch.float64


def _camera(size=(20, 12), dist=(0.05, -0.02, 0.001, -0.0005, 0.0), f=15.0, fisheye=False) -> Camera:
    """A camera at (3, -1, 1.2) looking at (0, 0, 1), K in feature-map pixels (non-square map)."""
    R, t = look_at([3.0, -1.0, 1.2], [0.0, 0.0, 1.0])
    w, h = size
    K = np.array([[f, 0.3, (w - 1) / 2 + 0.7], [0, f * 1.05, (h - 1) / 2 - 0.4], [0, 0, 1]])
    return Camera("c", size, K, np.array(dist, dtype=float), R, t, fisheye=fisheye)


def _point_at_pixel(cam: Camera, uv, depth: float) -> np.ndarray:
    """World point that ``cam`` sees at distorted pixel ``uv`` at ``depth`` metres."""
    xy = cam.undistort_points(np.asarray(uv, float)[None], normalized=True)[0]
    xc = np.array([xy[0] * depth, xy[1] * depth, depth])
    return cam.R.T @ (xc - cam.t)


def _one_hot(h, w, u, v, dtype=DT):
    f = torch.zeros(1, 1, 1, h, w, dtype=dtype)
    f[..., v, u] = 1.0
    return f


# --------------------------------------------------------------------------- crops


def test_crop_intrinsics_projects_to_the_same_place_in_the_crop():
    cam = ring_rig(1, size=(640, 480), f=500.0)[0]
    X = np.array([[0.1, 0.2, 1.1], [-0.3, 0.1, 0.4], [0.2, -0.2, 1.6]])
    uv = cam.project(X)
    box = torch.tensor([200.3, 100.7, 450.3, 350.7], dtype=DT)  # 250 x 250 -> 64 x 64
    A = crop_affine(box, (64, 64)).numpy()
    Kc = crop_intrinsics(torch.tensor(cam.K), box, (64, 64)).numpy()
    uv_crop = cam.with_(K=Kc, size=(64, 64)).project(X)
    expected = (A[:2, :2] @ uv.T).T + A[:2, 2]
    np.testing.assert_allclose(uv_crop, expected, atol=1e-9)
    # the whole image is the identity box
    full = torch.tensor([-0.5, -0.5, 639.5, 479.5], dtype=DT)
    np.testing.assert_allclose(crop_affine(full, (640, 480)).numpy(), np.eye(3), atol=1e-12)


def test_crop_affine_matches_opencv_warp_and_resize():
    img = np.zeros((24, 32), np.float32)
    img[9, 21] = 1.0
    box = torch.tensor([9.5, 4.5, 25.5, 16.5], dtype=DT)  # 16 x 12, scale 1: u -> u - 10, v -> v - 5
    A = crop_affine(box, (16, 12)).numpy()
    out = cv2.warpAffine(img, A[:2], (16, 12), flags=cv2.INTER_LINEAR)
    assert np.unravel_index(out.argmax(), out.shape) == (4, 11) and out[4, 11] == pytest.approx(1.0)
    # resize x2 of a ramp: OpenCV's resize shares the pixel-centre convention
    ramp = np.tile(np.arange(32, dtype=np.float32), (24, 1))
    big = cv2.resize(ramp, (64, 48), interpolation=cv2.INTER_LINEAR)
    K = torch.eye(3, dtype=DT)
    Kr = resize_intrinsics(K, (32, 24), (64, 48)).numpy()
    u_new = np.arange(2, 62)  # interior columns
    u_old = (u_new - Kr[0, 2]) / Kr[0, 0]
    np.testing.assert_allclose(big[10, u_new], u_old, atol=1e-5)


def test_crop_box_must_be_positive():
    with pytest.raises(MvcapInputError):
        crop_affine(torch.tensor([5.0, 5.0, 5.0, 9.0]), (8, 8))


# --------------------------------------------------------------------------- back-projection


def test_projection_includes_distortion_like_camera_project():
    rig = ring_rig(4, size=(640, 480), f=500.0)
    cams = CameraBatch.from_cameras(rig, dtype=DT)
    X = np.random.default_rng(0).uniform([-0.5, -0.5, 0.2], [0.5, 0.5, 1.8], (50, 3))
    uv, valid = cams.project(torch.tensor(X)[None])
    for i, cam in enumerate(rig):
        np.testing.assert_allclose(uv[0, i].numpy(), cam.project(X), atol=1e-9)
    assert bool(valid.all())
    fish = _camera(dist=(0.02, -0.01, 0.003, -0.001), fisheye=True)
    pin = _camera()
    mixed = CameraBatch.from_cameras([pin, fish], dtype=DT)
    assert mixed.fisheye == (False, True)
    uv, _ = mixed.project(torch.tensor(X)[None])
    np.testing.assert_allclose(uv[0, 0].numpy(), pin.project(X), atol=1e-9)
    np.testing.assert_allclose(uv[0, 1].numpy(), fish.project(X), atol=1e-9)


def test_hot_pixel_known_answers_on_a_non_square_map():
    cam = _camera(size=(20, 12))
    cams = CameraBatch.from_cameras([cam], dtype=DT)
    u0, v0 = 14, 3  # far from the centre, where u/h instead of u/w would miss
    feats = _one_hot(12, 20, u0, v0)
    X = _point_at_pixel(cam, (u0, v0), 2.7)
    X_half = _point_at_pixel(cam, (u0 + 0.5, v0), 2.7)  # halfway to the next column
    X_quarter = _point_at_pixel(cam, (u0, v0 - 0.25), 2.7)
    pts = torch.tensor(np.stack([X, X_half, X_quarter]))[None]
    vals, mask = back_project(feats, cams, pts)
    assert vals.shape == (1, 1, 1, 3) and bool(mask.all())
    np.testing.assert_allclose(vals[0, 0, 0].numpy(), [1.0, 0.5, 0.75], atol=1e-9)


def test_hot_pixels_light_the_voxel_containing_the_point():
    rig = ring_rig(4, size=(640, 480), f=500.0)
    fw, fh = 80, 60  # feature maps, non-square, 1/8 of the image
    cams = CameraBatch.from_cameras(rig, dtype=DT).resized((640, 480), (fw, fh))
    centre = torch.tensor([[0.1, -0.05, 1.0]], dtype=DT)
    D_, side = 16, 2.5
    c2w = torch.eye(3, dtype=DT)[None]
    idx = (9, 5, 12)
    off = voxel_offsets(D_, side, DT)[idx]
    X = centre[0] + off + torch.tensor([0.02, -0.03, 0.01], dtype=DT)  # inside voxel idx, off its centre
    uv, _ = cams.project(X[None, None])
    feats = torch.zeros(1, 4, 1, fh, fw, dtype=DT)
    for v in range(4):
        u_, v_ = uv[0, v, 0].round().long().tolist()
        feats[0, v, 0, v_, u_] = 1.0
    pts = cuboid_points(centre, c2w, D_, side)
    vals, mask = back_project(feats, cams, pts)
    vol = aggregate(vals, mask, "mean")[0, 0]
    assert np.unravel_index(int(vol.argmax()), vol.shape) == idx
    assert float(vol[idx]) > 0.25


def test_voxels_outside_the_view_or_behind_the_camera_are_masked():
    cam = _camera(size=(20, 12))
    cams = CameraBatch.from_cameras([cam], dtype=DT)
    inside = _point_at_pixel(cam, (10, 6), 3.0)
    outside = _point_at_pixel(cam, (25, 6), 3.0)  # right of the map
    edge = _point_at_pixel(cam, (19.3, 6), 3.0)  # beyond the last pixel centre
    xc = cam.R @ inside + cam.t
    behind = cam.R.T @ (-xc - cam.t)  # mirrored through the centre: same pixel, negative depth
    feats = torch.ones(1, 1, 2, 12, 20, dtype=DT) * 7.0
    pts = torch.tensor(np.stack([inside, outside, edge, behind]))[None]
    vals, mask = back_project(feats, cams, pts)
    assert mask[0, 0].tolist() == [True, False, False, False]
    assert vals[0, 0, :, 0].tolist() == [7.0, 7.0] and bool((vals[0, 0, :, 1:] == 0).all())
    # a whole view can be dropped
    _, mask = back_project(feats, cams, pts, view_valid=torch.tensor([[False]]))
    assert not bool(mask.any())


def test_distortion_fold_back_is_masked():
    """Strong barrel distortion folds far-off rays back into the image; those are masked."""
    cam = _camera(size=(20, 12), dist=(-0.5, 0.0, 0.0, 0.0, 0.0), f=8.0)
    cams = CameraBatch.from_cameras([cam], dtype=DT)
    r_max = float(cams.monotonic_radius()[0, 0])
    assert r_max == pytest.approx(np.sqrt(2 / 3), rel=0.01)  # d/dr r(1 - 0.5 r^2) = 0
    xc = np.array([1.5 * 2.0, 0.0, 2.0])  # r = 1.5: r_d = 1.5 (1 - 1.125) < 0 -> lands near the centre
    X = cam.R.T @ (xc - cam.t)
    uv = cam.project(X[None])[0]
    assert 0 <= uv[0] <= 19 and 0 <= uv[1] <= 11  # inside the map, yet wrong
    _, mask = back_project(torch.ones(1, 1, 1, 12, 20, dtype=DT), cams, torch.tensor(X)[None, None])
    assert not bool(mask.any())


# --------------------------------------------------------------------------- aggregation


def _random_volumes(seed=0, B=2, V=3, C=4, N=10):
    g = torch.Generator().manual_seed(seed)
    vals = torch.randn(B, V, C, N, generator=g, dtype=DT)
    mask = torch.rand(B, V, N, generator=g) > 0.4
    mask[:, :, 0] = False  # a voxel no view sees
    return vals, mask


@pytest.mark.parametrize("method", ["softmax", "mean", "confidence"])
def test_aggregation_ignores_garbage_in_masked_views(method):
    vals, mask = _random_volumes()
    conf = torch.rand(2, 3, dtype=DT) + 0.1
    clean = vals.masked_fill(~mask[:, :, None], 0.0)
    dirty = vals.clone()
    dirty[~mask[:, :, None].expand_as(vals)] = 1e30
    dirty[0, 0, 0, 0] = float("nan")
    a = aggregate(clean, mask, method, conf)
    b = aggregate(dirty, mask, method, conf)
    torch.testing.assert_close(a, b)
    assert bool((a[:, :, 0] == 0).all())


def test_aggregation_known_answers():
    vals = torch.tensor([1.0, 2.0, 5.0], dtype=DT).reshape(1, 3, 1, 1)
    mask = torch.tensor([True, True, False]).reshape(1, 3, 1)
    e = np.exp([1.0, 2.0])
    soft = (e[0] * 1 + e[1] * 2) / e.sum()
    assert float(aggregate(vals, mask, "softmax")) == pytest.approx(soft)
    assert float(aggregate(vals, mask, "mean")) == pytest.approx(1.5)
    conf = torch.tensor([[3.0, 1.0, 100.0]], dtype=DT)
    assert float(aggregate(vals, mask, "confidence", conf)) == pytest.approx((3 * 1 + 1 * 2) / 4)
    one = torch.tensor([False, True, False]).reshape(1, 3, 1)
    assert float(aggregate(vals, one, "softmax")) == pytest.approx(2.0)  # a single view passes through
    with pytest.raises(MvcapInputError):
        aggregate(vals, mask, "confidence")
    with pytest.raises(MvcapInputError):
        aggregate(vals, mask, "max")


@pytest.mark.parametrize("method", ["softmax", "mean", "confidence"])
def test_gradcheck_back_projection_and_aggregation(method):
    rig = ring_rig(2, size=(64, 48), f=50.0)
    cams = CameraBatch.from_cameras(rig, dtype=DT).resized((64, 48), (7, 5))
    pts = cuboid_points(torch.tensor([[0.0, 0.0, 1.0]], dtype=DT), torch.eye(3, dtype=DT)[None], 3, 5.0)
    conf = torch.tensor([[0.7, 0.3]], dtype=DT)
    feats = torch.randn(1, 2, 2, 5, 7, dtype=DT, requires_grad=True)

    def f(x):
        vals, mask = back_project(x, cams, pts)
        return aggregate(vals, mask, method, conf)

    _, mask = back_project(feats, cams, pts)
    assert bool(mask.any()) and not bool(mask.all())
    assert torch.autograd.gradcheck(f, (feats,), eps=1e-6, atol=1e-6)


# --------------------------------------------------------------------------- heatmaps


def test_heatmaps_peak_where_the_crop_camera_projects():
    rig = ring_rig(2, size=(640, 480), f=500.0)
    X = np.array([[0.0, 0.0, 1.6], [0.1, 0.2, 1.0], [-0.1, 0.1, 0.1], [0.2, -0.1, 0.9]])
    kp = np.stack([np.concatenate([c.project(X), np.full((4, 1), 0.8)], 1) for c in rig])[None]  # (1, 2, 4, 3)
    kp[0, 1, 3] = np.nan  # not seen
    cams = CameraBatch.from_cameras(rig, dtype=DT)
    heat, crop_cams, present = heatmap_inputs(torch.tensor(kp), cams, (640, 480))  # 64 px heatmaps, sigma 2 px
    assert heat.shape == (1, 2, 4, 64, 64) and bool(present.all())
    uv, _ = crop_cams.project(torch.tensor(X)[None])
    for v in range(2):
        for j in range(4):
            if v == 1 and j == 3:
                assert float(heat[0, v, j].max()) == 0.0
                continue
            peak = np.unravel_index(int(heat[0, v, j].argmax()), (64, 64))
            assert abs(peak[1] - float(uv[0, v, j, 0])) <= 0.5 and abs(peak[0] - float(uv[0, v, j, 1])) <= 0.5
            assert float(heat[0, v, j].max()) == pytest.approx(0.8, abs=0.1)
    boxes, _ = person_boxes(torch.tensor(kp))
    side = boxes[..., 2] - boxes[..., 0]
    torch.testing.assert_close(side, boxes[..., 3] - boxes[..., 1])  # square


def test_heatmaps_of_an_undetected_view_are_empty_and_flagged():
    kp = torch.full((1, 1, 5, 3), float("nan"), dtype=DT)
    boxes, present = person_boxes(kp, (640, 480))
    assert not bool(present.any())
    torch.testing.assert_close(boxes[0, 0], torch.tensor([-0.5, -80.5, 639.5, 559.5], dtype=DT))
    assert float(render_heatmaps(kp, boxes).abs().sum()) == 0.0


def test_camera_batch_checks_shapes():
    with pytest.raises(MvcapInputError, match="cameras.R"):
        CameraBatch(
            torch.eye(3).expand(1, 2, 3, 3),
            torch.eye(3).expand(1, 3, 3, 3),
            torch.zeros(1, 2, 3),
            torch.zeros(1, 2, 5),
            (False, False),
        )
    cams = CameraBatch.from_cameras(ring_rig(2), dtype=DT)
    with pytest.raises(MvcapInputError, match="back_project"):
        back_project(torch.zeros(1, 3, 1, 4, 4, dtype=DT), cams, torch.zeros(1, 5, 3, dtype=DT))
    # the torch projection is the calibration module's, not a twin
    X = torch.tensor([[0.1, 0.2, 1.0]], dtype=DT)
    uv, _ = cams.project(X[None])
    ref = D.project_points(X, cams.K[0, 0], cams.R[0, 0], cams.t[0, 0], cams.dist[0, 0])
    torch.testing.assert_close(uv[0, 0], ref)


@pytest.mark.parametrize("method", ["softmax", "mean", "confidence"])
def test_the_zero_promise_changes_nothing_for_back_projected_values(method):
    vals, mask = _random_volumes(seed=5)
    clean = vals.masked_fill(~mask[:, :, None], 0.0)
    conf = torch.rand(2, 3, dtype=DT)
    torch.testing.assert_close(
        aggregate(clean, mask, method, conf, masked_are_zero=True), aggregate(vals, mask, method, conf)
    )
    with torch.no_grad():  # the in-place inference path
        torch.testing.assert_close(
            aggregate(clean, mask, method, conf, masked_are_zero=True), aggregate(vals, mask, method, conf)
        )
