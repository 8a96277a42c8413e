"""The canonical frame: "up" found from the rig and the person, never assumed.

A calibration's world can have any up axis (Qualisys +z, CMU Panoptic -y,
a checkerboard whatever the board defined). The estimator works in a canonical
frame with +y up, like SMPL's rest pose, and maps its results back to the world.

Evidence for "up", in world coordinates:

* the horizon: people mount cameras without roll, so each image's rows (camera
  +x; a portrait video too) are horizontal in the world, however much the
  camera is tilted; up is the direction perpendicular to all of them (needs
  cameras facing at least two directions);
* else the normal of the plane of camera centres, when the rig is a level ring
  (centres spread in two directions and flat in the third);
* else the average of the cameras' up vectors (-y of each camera, ``-R[1]``);
* the sign comes from the cameras' up vectors, and from the triangulated
  person (head above feet) when given, which wins.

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
from mvcap.detect.keypoints import KeypointSet
from mvcap.errors import MvcapInputError

_AXES = ("x", "y", "z")
_HEAD = ("head_top", "head", "nose", "left_eye", "right_eye", "left_ear", "right_ear", "upper_neck", "neck")
_FEET = (
    "left_ankle", "right_ankle", "left_heel", "right_heel", "left_foot_index", "right_foot_index",
    "left_big_toe", "right_big_toe", "left_small_toe", "right_small_toe", "left_foot", "right_foot",
)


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

    @property
    def canonical_to_world(self) -> np.ndarray:
        return self.world_to_canonical.T


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def closest_axis(up: np.ndarray, tolerance_deg: float = 10.0) -> tuple[str, float, np.ndarray]:
    """(3,) unit vector -> (name like "+z" or "unknown", angle to the closest signed axis in degrees, that axis)."""
    up = _unit(np.asarray(up, dtype=np.float64))
    i = int(np.argmax(np.abs(up)))
    sign = 1.0 if up[i] >= 0 else -1.0
    axis = np.zeros(3)
    axis[i] = sign
    angle = float(np.degrees(np.arccos(np.clip(abs(up[i]), -1.0, 1.0))))
    name = f"{'+' if sign > 0 else '-'}{_AXES[i]}" if angle <= tolerance_deg else "unknown"
    return name, angle, axis


def person_up(keypoints3d: np.ndarray, keypoint_set: KeypointSet) -> np.ndarray | None:
    """The person's head-minus-feet direction, world frame (unit), or None without evidence.

    keypoints3d: (K, 3|4) or (T, K, 3|4) metres; a 4th column is a quality/confidence
    (<= 0 means missing); NaN rows are missing. Falls back to shoulders minus hips.
    """
    kp = np.asarray(keypoints3d, dtype=np.float64)
    if kp.ndim == 2:
        kp = kp[None]
    if kp.ndim != 3 or kp.shape[1] != len(keypoint_set) or kp.shape[2] not in (3, 4):
        raise MvcapInputError(
            f"keypoints3d: expected shape (T, {len(keypoint_set)}, 3 or 4) for keypoint set '{keypoint_set.name}', got {kp.shape}"
        )
    ok = np.all(np.isfinite(kp[..., :3]), -1)
    if kp.shape[2] == 4:
        ok &= kp[..., 3] > 0
    def group_mean(names):
        idx = [keypoint_set.index(n) for n in names if keypoint_set.has(n)]
        if not idx:
            return None, None
        w = ok[:, idx].astype(np.float64)
        p = np.where(ok[:, idx, None], kp[:, idx, :3], 0.0)
        cnt = w.sum(1)
        return (p.sum(1) / np.maximum(cnt, 1)[:, None]), cnt > 0
    for top, bottom in ((_HEAD, _FEET), (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"))):
        a, ha = group_mean(top)
        b, hb = group_mean(bottom)
        if a is None or b is None:
            continue
        both = ha & hb
        if not both.any():
            continue
        d = a[both] - b[both]
        d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        v = d.sum(0)
        if np.linalg.norm(v) > 1e-6:
            return _unit(v)
    return None


def estimate_canonical_frame(
    cameras: Sequence[Camera],
    keypoints3d: np.ndarray | None = None,
    keypoint_set: KeypointSet | None = None,
    tolerance_deg: float = 10.0,
    snap: bool = True,
) -> CanonicalFrame:
    """Find "up" from a rig (and optionally the triangulated person).

    cameras: the rig's V cameras (world->camera R, t).
    keypoints3d: optional (K, 3|4) or (T, K, 3|4) triangulated keypoints, metres, world frame.
    keypoint_set: the set of ``keypoints3d`` (required with it).
    tolerance_deg: an up within this angle of a world axis is named after it.
    snap: then use that exact axis as up (and the world's axes for the heading).
    """
    cams = list(cameras)
    if not cams:
        raise MvcapInputError("estimate_canonical_frame: no cameras given")
    R = np.stack([c.R for c in cams])
    centres = np.stack([c.center for c in cams])
    # each image's rows are horizontal in the world (camera +x), landscape or portrait video alike
    horizontals = R[:, 0, :]
    up_sum = -R[:, 1, :].sum(0)
    cam_up = _unit(up_sum)
    cam_agree = np.linalg.norm(up_sum) / len(cams)  # 1 when all cameras share one up
    up, evidence = None, []
    # 1. the horizon: up is perpendicular to every image's horizontal axis (tilt does not matter)
    lam, vec = np.linalg.eigh(horizontals.T @ horizontals)
    if lam[1] > 0.05 * len(cams):
        up, evidence = vec[:, 0], ["horizon"]
    # 2. the plane of a level ring of cameras
    if up is None and len(cams) >= 3:
        c0 = centres - centres.mean(0)
        _, sv, vt = np.linalg.svd(c0, full_matrices=False)
        if sv[0] > 1e-6 and sv[1] > 0.2 * sv[0] and sv[2] < 0.25 * sv[1]:
            up, evidence = vt[2], ["plane"]
    # 3. the average camera up
    if up is None and cam_agree > 0:
        up, evidence = cam_up, ["camera_up"]
    if up is None:
        up, evidence = _unit(np.cross(horizontals[0], R[0, 2])), ["guess"]
    up = _unit(up)
    if cam_agree > 0 and np.dot(up, cam_up) < 0:
        up = -up
    if cam_agree > 0:
        evidence.append("camera_up_sign")
    if keypoints3d is not None:
        if keypoint_set is None:
            raise MvcapInputError("estimate_canonical_frame: keypoints3d given without its keypoint_set")
        p = person_up(keypoints3d, keypoint_set)
        if p is not None:
            if np.dot(up, p) < 0:
                up = -up
                evidence.append("person_flip")
            else:
                evidence.append("person")
    name, angle, axis = closest_axis(up, tolerance_deg)
    snapped = bool(snap and name != "unknown")
    if snapped:
        up = axis
        i = int(np.argmax(np.abs(axis)))
        forward = np.zeros(3)
        forward[(i + 1) % 3] = 1.0  # +z up -> forward +x; -y up -> forward +z; +x up -> forward +y
    else:
        forward = -R[0, 2] - np.dot(-R[0, 2], up) * up  # towards camera 0, horizontal
        if np.linalg.norm(forward) < 1e-3:
            forward = R[0, 0] - np.dot(R[0, 0], up) * up
    z = _unit(forward - np.dot(forward, up) * up)
    y = _unit(up)
    x = np.cross(y, z)
    M = np.stack([x, y, z])
    return CanonicalFrame(M, y.copy(), name, angle, snapped, "+".join(evidence))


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
