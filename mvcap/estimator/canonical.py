"""The canonical frame: "up" found from the rig and the person, never assumed.

A calibration's world can have any up axis (Qualisys +z, CMU Panoptic -y,
a checkerboard whatever the board defined). The estimator works in a canonical
frame with +y up, like SMPL's rest pose, and maps its results back to the world.

"Up" comes from :func:`mvcap.geometry.up_axis.find_up` (the horizon, the camera plane, the cameras' up,
the person and the floor).

The canonical frame is a pure rotation ``X_can = world_to_canonical @ X_world``
(origins coincide). Its heading (rotation about up) is taken from the data too
(camera 0's horizontal viewing direction), so rotating the whole world rotates
nothing in the canonical frame; when "up" is snapped to a world axis, the
heading follows the world's axes instead so the cuboid is aligned with them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mvcap.calib.camera import Camera
from mvcap.skeletons import KeypointSet
from mvcap.geometry.up_axis import find_up, unit_vector


@dataclass(frozen=True)
class CanonicalFrame:
    """world_to_canonical: (3, 3) float64 rotation, ``X_can = M @ X_world`` (+y up in canonical).
    up: (3,) float64 unit "up" in world coordinates.
    up_axis: closest signed world axis ("+z", "-y", ...) or "unknown" if none within tolerance.
    axis_angle_deg: angle between ``up`` as estimated (before any snapping) and that axis.
    snapped: ``up`` is exactly the named world axis.
    evidence: which cues decided (e.g. "camera_up+plane+person").
    """

    world_to_canonical: np.ndarray
    up: np.ndarray
    up_axis: str
    axis_angle_deg: float
    snapped: bool
    evidence: str


def estimate_canonical_frame(
    cameras: Sequence[Camera], keypoints3d: np.ndarray | None = None, keypoint_set: KeypointSet | None = None,
    tolerance_deg: float = 10.0, snap: bool = True,
) -> CanonicalFrame:  # fmt: skip
    """The canonical frame of a rig (and optionally the triangulated person): up from :func:`find_up` (the
    arguments are its own), then the heading; with ``snap`` the world's axes also give the heading."""
    cams = list(cameras)
    est = find_up(cams, keypoints3d, keypoint_set, tolerance_deg, snap)
    up, snapped = est.up, est.snapped
    R0 = cams[0].R
    if snapped:
        i = int(np.argmax(np.abs(up)))
        forward = np.zeros(3)
        forward[(i + 1) % 3] = 1.0  # +z up -> forward +x; -y up -> forward +z; +x up -> forward +y
    else:
        forward = -R0[2] - np.dot(-R0[2], up) * up  # towards camera 0, horizontal
        if np.linalg.norm(forward) < 1e-3:
            forward = R0[0] - np.dot(R0[0], up) * up
    z = unit_vector(forward - np.dot(forward, up) * up)
    y = unit_vector(up)
    x = np.cross(y, z)
    M = np.stack([x, y, z])
    return CanonicalFrame(M, y.copy(), est.up_axis, est.axis_angle_deg, snapped, est.evidence)


def yaw_rotation(yaw: np.ndarray) -> np.ndarray:
    """(...,) radians about canonical +y -> (..., 3, 3) rotation matrices."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def body_yaw(keypoints_canonical: np.ndarray, keypoint_set: KeypointSet) -> np.ndarray:
    """Heading of the body about canonical +y, radians.

    keypoints_canonical: (..., K, 3) metres, canonical frame (NaN = missing).
    Returns (...,) yaw such that ``yaw_rotation(yaw)[..., :, 0]`` (the cuboid's x
    axis) points from the right hip to the left hip, horizontally (SMPL's +x is
    the body's left); 0 where the hips are missing.
    """
    kp = np.asarray(keypoints_canonical, dtype=np.float64)
    li, ri = keypoint_set.hip_indices
    d = kp[..., li, :] - kp[..., ri, :]
    yaw = np.arctan2(-d[..., 2], d[..., 0])
    return np.where(np.isfinite(yaw), yaw, 0.0)
