"""Synthetic cameras: a look-at pose and a ring of cameras (for tests, benchmarks and samples).

World +z up unless ``up`` says otherwise; cameras OpenCV-style (world->camera).
"""

from __future__ import annotations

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


def ring_rig(n: int = 4, radius: float = 4.0, height: float = 1.6, size=(1920, 1080), f: float = 1100.0, distortion=True) -> Rig:
    """n cameras on a circle around the origin, facing a point 1 m up (+z world)."""
    cams = []
    w, h = size
    for i in range(n):
        a = 2 * np.pi * i / n + 0.3
        R, t = look_at([radius * np.cos(a), radius * np.sin(a), height + 0.2 * (i % 2)], [0.0, 0.0, 1.0])
        K = np.array([[f, 0, w / 2 - 0.5 + 7 * i], [0, f * 1.001, h / 2 - 0.5 - 5 * i], [0, 0, 1]])
        dist = np.array([-0.08, 0.03, 0.0005, -0.0003, 0.0]) if distortion else np.zeros(5)
        cams.append(Camera(f"cam{i + 1:02d}", size, K, dist, R, t))
    return Rig(tuple(cams), source="<ring_rig>")
