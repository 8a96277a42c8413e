"""Synthetic cameras: a look-at pose and rings of cameras (for tests, benchmarks, samples and ``mvcap synth``).

World +z up unless ``up`` says otherwise; cameras OpenCV-style (world->camera).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvcap.calib.camera import Camera, Rig


def look_at(center, target, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """World->camera (R, t) of a camera at ``center`` (metres) looking at ``target``.

    The image's +y (down) points against ``up``; +x is right.
    """
    center, target, up = (np.asarray(a, np.float64) for a in (center, target, up))
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ center


@dataclass(frozen=True)
class RingLens:
    """The lenses of :func:`ring_rig`'s cameras. distortion: True for a mild lens (k1 -0.08), False for none, or the
    5 OpenCV coefficients; off_centre: principal points shifted by a few pixels per camera and fy 0.1 % above fx."""

    distortion: bool | tuple[float, ...] = True
    off_centre: bool = True


def ring_rig(
    n: int = 4,
    radius: float = 4.0,
    height: float = 1.6,
    size=(1920, 1080),
    f: float = 1100.0,
    lens: RingLens = RingLens(),
    phase: float = 0.3,
    stagger: float = 0.2,
) -> Rig:
    """n cameras on a circle of ``radius`` m around the origin (+z world), the first at angle ``phase``
    (rad), every other one ``stagger`` m above ``height``, facing a point 1 m up; focal length ``f`` px;
    ``lens``: their distortion and principal points (:class:`RingLens`). The rig's source is "<ring_rig>".
    """
    cams = []
    w, h = size
    if lens.distortion is True:
        dist = np.array([-0.08, 0.03, 0.0005, -0.0003, 0.0])
    else:
        dist = np.zeros(5) if lens.distortion is False else np.asarray(lens.distortion, np.float64)
    for i in range(n):
        a = 2 * np.pi * i / n + phase
        R, t = look_at([radius * np.cos(a), radius * np.sin(a), height + stagger * (i % 2)], [0.0, 0.0, 1.0])
        dx, dy, aspect = (7 * i, -5 * i, 1.001) if lens.off_centre else (0, 0, 1.0)
        K = np.array([[f, 0, w / 2 - 0.5 + dx], [0, f * aspect, h / 2 - 0.5 + dy], [0, 0, 1]])
        cams.append(Camera(f"cam{i + 1:02d}", size, K, dist.copy(), R, t))
    return Rig(tuple(cams), source="<ring_rig>")


def room_rig(cameras: int, size: tuple[int, int], fps: float, seed: int = 0, offsets: bool = True) -> Rig:
    """The ring of ``mvcap synth``: cameras on a 3.6 m circle at random heights 1.3-2.0 m facing a point
    0.9 m up, varied focal lengths, mild distortion, and (``offsets``) start times up to ±0.2 s apart in
    whole frames at ``fps`` (the first camera's is 0); videos named CAM.mp4."""
    rng = np.random.default_rng(seed)
    w, h = size
    cams = []
    for i in range(cameras):
        a = 2 * np.pi * i / cameras + np.pi / 4 + rng.uniform(-0.15, 0.15)
        c = np.array([3.6 * np.cos(a), 3.6 * np.sin(a), rng.uniform(1.3, 2.0)])
        R, t = look_at(c, [0.0, 0.0, 0.9])
        f = w * rng.uniform(0.62, 0.75)
        K = np.array([[f, 0, (w - 1) / 2 + rng.uniform(-4, 4)], [0, f, (h - 1) / 2 + rng.uniform(-4, 4)], [0, 0, 1]])
        dist = np.array([rng.uniform(-0.15, -0.05), rng.uniform(0.0, 0.05), 0.0005, -0.0003, 0.0])
        offset = float(np.round(rng.uniform(-0.2, 0.2) * fps) / fps) if (offsets and i) else 0.0
        cams.append(Camera(f"cam{i + 1:02d}", (w, h), K, dist, R, t, time_offset=offset, video=f"cam{i + 1:02d}.mp4"))
    return Rig(tuple(cams), source="<synth>")
