"""Which way is up in a calibration's world: found from the rig and the person, never assumed.

A calibration's world can have any up axis (Qualisys +z, CMU Panoptic -y, a checkerboard whatever the
board defined). Evidence for "up", in world coordinates:

* the horizon: people mount cameras without roll, so each image's rows (camera +x; a portrait video too)
  are horizontal in the world, however much the camera is tilted; up is the direction perpendicular to
  all of them (needs cameras facing at least two directions);
* else the normal of the plane of camera centres, when the rig is a level ring (centres spread in two
  directions and flat in the third);
* else the average of the cameras' up vectors (-y of each camera, ``-R[1]``);
* the sign comes from the cameras' up vectors, and from the triangulated person (head above feet) when
  given, which wins.

Real rigs break single cues: hand-held phones are rolled a few degrees (the horizon is then off by 10° or
more), a lab's cameras sit at different heights, a person leans. When the first cue names no world axis
(it is more than ``tolerance_deg`` from every one), the consensus of every cue that is available decides:
the mean of the horizon, the camera plane, the cameras' mean up, the person's up over the sequence, and
the floor (the plane of the lowest foot points, when the feet cover enough of it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from mvcap.calib.camera import Camera
from mvcap.skeletons import KeypointSet
from mvcap.errors import MvcapInputError

_AXES = ("x", "y", "z")
#: the names an up axis is recorded by (smpl.npz ``up_axis``, ``--up``); "unknown" when the data named none
UP_AXES = ("+x", "-x", "+y", "-y", "+z", "-z", "unknown")
_HEAD = ("head_top", "head", "nose", "left_eye", "right_eye", "left_ear", "right_ear", "upper_neck", "neck")
_FEET = tuple(
    f"{side}_{part}"
    for part in ("ankle", "heel", "foot_index", "big_toe", "small_toe", "foot")
    for side in ("left", "right")
)


def unit_vector(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def closest_axis(up: np.ndarray, tolerance_deg: float = 10.0) -> tuple[str, float, np.ndarray]:
    """(3,) unit vector -> (name like "+z" or "unknown", angle to the closest signed axis in degrees, that axis)."""
    up = unit_vector(np.asarray(up, dtype=np.float64))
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
            return unit_vector(v)
    return None


def floor_up(
    keypoints3d: np.ndarray, keypoint_set: KeypointSet, up: np.ndarray, min_extent_m: float = 0.5
) -> np.ndarray | None:
    """The normal of the floor, from the lowest foot point of each frame (world frame, unit, signed like ``up``).

    keypoints3d: (T, K, 3|4) metres; up: (3,) a first guess of up (which point is lowest). None when the
    foot points do not cover at least ``min_extent_m`` in two directions (a person standing in one place).
    """
    kp = np.asarray(keypoints3d, dtype=np.float64)
    idx = [keypoint_set.index(n) for n in _FEET if keypoint_set.has(n)]
    if kp.ndim != 3 or not idx:
        return None
    feet = kp[:, idx, :3]
    if kp.shape[2] == 4:
        feet = np.where((kp[:, idx, 3] > 0)[..., None], feet, np.nan)
    height = np.where(np.isfinite(feet).all(-1), feet @ up, np.inf)
    ok = np.isfinite(height).any(1)
    if ok.sum() < 10:
        return None
    lowest = feet[ok][np.arange(ok.sum()), np.argmin(height[ok], axis=1)]
    centred = lowest - lowest.mean(0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    n = max(len(lowest) - 1, 1)
    if sv[1] / np.sqrt(n) < min_extent_m / 4:  # std along the second direction: too little of the floor seen
        return None
    normal = vt[2]
    return normal if normal @ up >= 0 else -normal


@dataclass(frozen=True)
class UpEstimate:
    """up: (3,) float64 unit "up" in world coordinates (snapped to ``up_axis`` when ``snapped``).
    up_axis: closest signed world axis ("+z", "-y", ...), "unknown" if none within tolerance.
    axis_angle_deg: angle between the estimate (before snapping) and that axis.
    evidence: which cues decided (e.g. "horizon+camera_up_sign+person", "+consensus").
    cues: {cue: (3,) unit vector} every cue that was available, signed like ``up``.
    """

    up: np.ndarray
    up_axis: str
    axis_angle_deg: float
    snapped: bool
    evidence: str
    cues: dict = field(default_factory=dict)

    def record(self) -> dict:
        """For run.json: the axis, the decision and each cue with its angle to the named axis."""
        axis = self.up if self.up_axis != "unknown" else None
        return {
            "up_axis": self.up_axis,
            "evidence": self.evidence,
            "angle_deg": round(self.axis_angle_deg, 2),
            "cues": {
                k: {
                    "vector": [round(float(x), 4) for x in v],
                    "angle_deg": None
                    if axis is None
                    else round(float(np.degrees(np.arccos(np.clip(v @ axis, -1, 1)))), 2),
                }
                for k, v in self.cues.items()
            },
        }


def find_up(
    cameras: Sequence[Camera],
    keypoints3d: np.ndarray | None = None,
    keypoint_set: KeypointSet | None = None,
    tolerance_deg: float = 10.0,
    snap: bool = True,
) -> UpEstimate:
    """Find "up" from a rig (and optionally the triangulated person); see the module docstring.

    cameras: the rig's V cameras (world->camera R, t).
    keypoints3d: optional (K, 3|4) or (T, K, 3|4) triangulated keypoints, metres, world frame.
    keypoint_set: the set of ``keypoints3d`` (required with it).
    tolerance_deg: an up within this angle of a world axis is named after it.
    snap: then use that exact axis as up.
    """
    cams = list(cameras)
    if not cams:
        raise MvcapInputError("find_up: no cameras given")
    if keypoints3d is not None and keypoint_set is None:
        raise MvcapInputError("find_up: keypoints3d given without its keypoint_set")
    R = np.stack([c.R for c in cams])
    up_sum = -R[:, 1, :].sum(0)
    cam_agree = np.linalg.norm(up_sum) / len(cams)  # 1 when all cameras share one up
    cues = _rig_cues(R, np.stack([c.center for c in cams]))
    if cam_agree > 0:
        cues["camera_up"] = unit_vector(up_sum)
    # the first cue is the horizon, else the plane of a level ring, else the cameras' mean up
    first = next((k for k in ("horizon", "camera_plane", "camera_up") if k in cues), None)
    up = cues[first] if first else unit_vector(np.cross(R[0, 0], R[0, 2]))
    evidence = [{"horizon": "horizon", "camera_plane": "plane", "camera_up": "camera_up", None: "guess"}[first]]
    if cam_agree > 0:
        if np.dot(up, cues["camera_up"]) < 0:
            up = -up
        evidence.append("camera_up_sign")
    if keypoints3d is not None:
        p = person_up(keypoints3d, keypoint_set)
        if p is not None:
            cues["person"] = p
            if np.dot(up, p) < 0:
                up = -up
                evidence.append("person_flip")
            else:
                evidence.append("person")
        kp = np.asarray(keypoints3d, dtype=np.float64)
        fl = floor_up(kp, keypoint_set, up) if kp.ndim == 3 else None
        if fl is not None:
            cues["floor"] = fl
    cues = {k: (v if v @ up >= 0 else -v) for k, v in cues.items()}
    name, angle, axis = closest_axis(up, tolerance_deg)
    if name == "unknown" and len(cues) > 1:  # one cue can be thrown off (rolled phones, a leaning person): ask them all
        mean = unit_vector(sum(cues.values()))
        m_name, m_angle, m_axis = closest_axis(mean, tolerance_deg)
        if m_name != "unknown":
            up, name, angle, axis = mean, m_name, m_angle, m_axis
            evidence.append("consensus")
    snapped = bool(snap and name != "unknown")
    return UpEstimate(axis.copy() if snapped else up, name, angle, snapped, "+".join(evidence), cues)


def _rig_cues(R: np.ndarray, centres: np.ndarray) -> dict:
    """{"horizon", "camera_plane"}: unit up candidates (unsigned) from (V, 3, 3) rotations and (V, 3) centres.

    horizon: perpendicular to every image's rows (camera +x), when the cameras face two directions or more;
    camera_plane: the normal of the centres' plane, for a level ring (spread in two directions, flat in the third).
    """
    out = {}
    lam, vec = np.linalg.eigh(R[:, 0, :].T @ R[:, 0, :])
    if lam[1] > 0.05 * len(R):
        out["horizon"] = vec[:, 0]
    if len(R) >= 3:
        c0 = centres - centres.mean(0)
        _, sv, vt = np.linalg.svd(c0, full_matrices=False)
        if sv[0] > 1e-6 and sv[1] > 0.2 * sv[0] and sv[2] < 0.25 * sv[1]:
            out["camera_plane"] = vt[2]
    return out
