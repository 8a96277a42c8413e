"""Projection and undistortion: round trips, numpy == torch, gradients, and OpenCV as the reference."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from mvcap.calib import distortion as D
from mvcap.calib.camera import Camera
from mvcap.calib.camera_batch import CameraBatch

RNG = np.random.default_rng(7)

DISTS = {
    0: [],
    4: [-0.12, 0.05, 0.001, -0.0007],
    5: [-0.12, 0.05, 0.001, -0.0007, -0.01],
    8: [-0.12, 0.05, 0.001, -0.0007, -0.01, 0.02, -0.01, 0.003],
    12: [-0.12, 0.05, 0.001, -0.0007, -0.01, 0.02, -0.01, 0.003, 0.0008, -0.0004, 0.0006, 0.0002],
    14: [-0.12, 0.05, 0.001, -0.0007, -0.01, 0.02, -0.01, 0.003, 0.0008, -0.0004, 0.0006, 0.0002, 0.004, -0.003],
}
FISHEYE = [0.05, -0.01, 0.002, -0.0005]
CASES = [(f"pinhole{n}", d, False) for n, d in DISTS.items()] + [("fisheye4", FISHEYE, True), ("fisheye0", [], True)]


def _camera(dist, fisheye) -> Camera:
    R = cv2.Rodrigues(np.array([0.1, -0.2, 0.05]))[0]
    return Camera(
        "c",
        (1280, 720),
        [[900.0, 0.4, 641.0], [0, 905.0, 359.0], [0, 0, 1]],
        dist,
        R,
        [0.1, -0.2, 3.0],
        fisheye=fisheye,
    )


def _points(n: int = 200) -> np.ndarray:
    """World points that land inside a 1280x720 image of :func:`_camera` (|x/z|, |y/z| < 0.6)."""
    cam = _camera([], False)
    xy = RNG.uniform(-0.6, 0.6, (n, 2))
    z = RNG.uniform(1.0, 6.0, (n, 1))
    pc = np.hstack([xy * z, z])
    return (pc - cam.t) @ cam.R  # camera -> world


@pytest.mark.parametrize("label,dist,fisheye", CASES)
def test_project_then_undistort_gives_the_ideal_ray(label, dist, fisheye):
    cam = _camera(dist, fisheye)
    X = _points()
    uv = cam.project(X)
    xy = cam.undistort_points(uv, normalized=True)
    pc = X @ cam.R.T + cam.t
    np.testing.assert_allclose(xy, pc[:, :2] / pc[:, 2:], atol=1e-9, rtol=0)
    # and undistorted pixels are the pinhole projection with the same K
    ideal = (pc / pc[:, 2:]) @ cam.K.T
    np.testing.assert_allclose(cam.undistort_points(uv), ideal[:, :2], atol=1e-6, rtol=0)


def _tensors(cam, dtype) -> dict:
    """K, R, t, dist of one camera as tensors, through the one camera-batch type."""
    b = CameraBatch.from_cameras([cam], dtype=dtype)
    return {"K": b.K[0, 0], "R": b.R[0, 0], "t": b.t[0, 0], "dist": b.dist[0, 0]}


@pytest.mark.parametrize("label,dist,fisheye", CASES)
def test_numpy_and_torch_agree(label, dist, fisheye):
    cam = _camera(dist, fisheye)
    X = _points(50)
    p = _tensors(cam, torch.float64)
    uv_t = D.project_points(torch.from_numpy(X), p["K"], p["R"], p["t"], p["dist"], fisheye)
    np.testing.assert_allclose(uv_t.numpy(), cam.project(X), atol=1e-12, rtol=0)
    und_t = D.undistort_pixels(uv_t, p["K"], p["dist"], fisheye, normalized=True)
    np.testing.assert_allclose(und_t.numpy(), cam.undistort_points(cam.project(X), normalized=True), atol=1e-12, rtol=0)
    # float32 torch is close to the float64 numpy result
    p32 = _tensors(cam, torch.float32)
    uv32 = D.project_points(torch.from_numpy(X).float(), p32["K"], p32["R"], p32["t"], p32["dist"], fisheye)
    np.testing.assert_allclose(uv32.numpy(), cam.project(X), atol=2e-2, rtol=0)


@pytest.mark.parametrize("label,dist,fisheye", [c for c in CASES if c[0] in ("pinhole5", "pinhole14", "fisheye4")])
def test_torch_projection_is_differentiable(label, dist, fisheye):
    cam = _camera(dist, fisheye)
    p = {k: v.clone().requires_grad_(True) for k, v in _tensors(cam, torch.float64).items()}
    X = torch.from_numpy(_points(6)).requires_grad_(True)

    def f(X, K, R, t, d):
        return D.project_points(X, K, R, t, d, fisheye)

    assert torch.autograd.gradcheck(f, (X, p["K"], p["R"], p["t"], p["dist"]), eps=1e-6, atol=1e-5)


@pytest.mark.parametrize("n", sorted(DISTS))
def test_pinhole_matches_cv2_project_points(n):
    cam = _camera(DISTS[n], False).with_(K=[[900.0, 0, 641.0], [0, 905.0, 359.0], [0, 0, 1]])  # cv2 ignores skew
    X = _points()
    rvec = cv2.Rodrigues(cam.R)[0]
    ref, _ = cv2.projectPoints(X, rvec, cam.t, cam.K, np.asarray(DISTS[n], dtype=np.float64) if n else None)
    np.testing.assert_allclose(cam.project(X), ref[:, 0], atol=1e-9, rtol=0)


def test_fisheye_matches_cv2_fisheye_project_points():
    cam = _camera(FISHEYE, True).with_(K=[[900.0, 0, 641.0], [0, 905.0, 359.0], [0, 0, 1]])
    X = _points()
    rvec = cv2.Rodrigues(cam.R)[0]
    ref, _ = cv2.fisheye.projectPoints(X[:, None], rvec, cam.t, cam.K, np.asarray(FISHEYE))
    np.testing.assert_allclose(cam.project(X), ref[:, 0], atol=1e-9, rtol=0)


def test_undistort_matches_cv2_undistort_points():
    cam = _camera(DISTS[5], False).with_(K=[[900.0, 0, 641.0], [0, 905.0, 359.0], [0, 0, 1]])
    uv = cam.project(_points())
    ref = cv2.undistortPoints(
        uv[:, None], cam.K, cam.dist, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    )[:, 0]
    np.testing.assert_allclose(cam.undistort_points(uv, normalized=True), ref, atol=1e-7, rtol=0)
