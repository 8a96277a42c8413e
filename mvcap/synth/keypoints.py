"""Synthetic multi-view keypoint tracks (a walking stick figure seen by a ring of
cameras), for tests, benchmarks and sanity checks of triangulation and sync.

Everything is metres / seconds / pixels, +z up, cameras OpenCV-style.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.detect.store import Detections, boxes_from_keypoints
from mvcap.skeletons import KeypointSet, get_keypoint_set

# per body part: height above ground (m), lateral offset (m, + = the body's left), forward offset (m)
_PARTS_TABLE = """
part         up      left    forward
nose         1.62    0.0     0.10
eye_inner    1.67    0.02    0.09
eye          1.67    0.035   0.085
eye_outer    1.67    0.05    0.08
ear          1.64    0.08    0.0
mouth        1.57    0.025   0.09
neck         1.50    0.0     0.0
upper_neck   1.55    0.0     0.0
head_top     1.78    0.0     0.0
head         1.70    0.0     0.0
shoulder     1.45    0.19    0.0
elbow        1.17    0.24   -0.02
wrist        0.92    0.26    0.02
pinky        0.84    0.27    0.03
index        0.83    0.25    0.05
thumb        0.86    0.23    0.06
mid_hip      0.95    0.0     0.0
hip          0.95    0.11    0.0
knee         0.52    0.12    0.04
ankle        0.09    0.12   -0.02
heel         0.04    0.12   -0.07
foot_index   0.03    0.12    0.15
big_toe      0.03    0.10    0.16
small_toe    0.03    0.15    0.13
"""
_PARTS = {
    row[0]: (float(row[1]), float(row[2]), float(row[3]))
    for row in (line.split() for line in _PARTS_TABLE.strip().splitlines()[1:])
}


def _template(kset: KeypointSet) -> np.ndarray:
    """(K, 3) body-frame offsets (forward x, left y, up z) for a keypoint set."""
    out = np.zeros((len(kset), 3))
    for i, n in enumerate(kset.names):
        side, part = 0.0, n
        for prefix, s in (("left_", 1.0), ("right_", -1.0)):
            if n.startswith(prefix):
                side, part = s, n[len(prefix) :]
        if n in ("mouth_left", "mouth_right"):
            side, part = (1.0 if n.endswith("left") else -1.0), "mouth"
        if part not in _PARTS:
            raise KeyError(f"no synthetic template for keypoint '{n}'")
        z, lat, fwd = _PARTS[part]
        out[i] = (fwd, lat * side, z)
    return out


def walking_body(
    T: int, fps: float = 30.0, keypoint_set: str = "blazepose33", seed: int = 0, times: np.ndarray | None = None
) -> np.ndarray:
    """(T, K, 3) world keypoints of a figure walking a 1 m circle and turning, with
    swinging limbs (so keypoint speeds carry a signal for time sync). ``times``
    (seconds) overrides the sample times ``arange(T) / fps``."""
    kset = get_keypoint_set(keypoint_set)
    tpl = _template(kset)
    rng = np.random.default_rng(seed)
    t = np.arange(T) / fps if times is None else np.asarray(times, np.float64)
    T = len(t)
    phase = rng.uniform(0, 2 * np.pi)
    yaw = 0.7 * t + phase
    root = np.stack([0.8 * np.cos(0.35 * t + phase), 0.8 * np.sin(0.5 * t + phase), 0.02 * np.sin(4 * t)], -1)
    pts = np.repeat(tpl[None], T, 0)
    # limb swing: irregular (sum of sines) so cross-correlation has one clear peak
    swing = (
        0.25 * np.sin(2 * np.pi * 0.9 * t + phase)
        + 0.1 * np.sin(2 * np.pi * 0.37 * t + 1.0)
        + 0.06 * np.sin(2 * np.pi * 1.7 * t)
    )
    for i, n in enumerate(kset.names):
        s = 1.0 if n.startswith("left_") else (-1.0 if n.startswith("right_") else 0.0)
        if any(p in n for p in ("wrist", "pinky", "index", "thumb", "elbow")):
            pts[:, i, 0] += -s * swing * (1.0 if "elbow" not in n else 0.5)
        if any(p in n for p in ("ankle", "heel", "foot", "toe", "knee")):
            pts[:, i, 0] += s * swing * (1.0 if "knee" not in n else 0.5)
    # irregular events seen from every side: quick dips of the whole body (knee bends); feet stay put
    ev_rng = np.random.default_rng(seed + 1000)
    for tk in np.cumsum(ev_rng.uniform(0.8, 2.5, 64)) - 0.5:
        dip = 0.12 * np.exp(-(((t - tk) / 0.25) ** 2))
        pts[..., 2] -= dip[:, None] * np.clip(pts[..., 2] / 0.5, 0, 1)
    c, s_ = np.cos(yaw), np.sin(yaw)
    x = c[:, None] * pts[..., 0] - s_[:, None] * pts[..., 1]
    y = s_[:, None] * pts[..., 0] + c[:, None] * pts[..., 1]
    return np.stack([x, y, pts[..., 2]], -1) + root[:, None]


@dataclass(frozen=True)
class DetectorNoise:
    """How the synthetic detector errs (:func:`project_detections`): px, Gaussian pixel noise (σ, pixels); miss_rate,
    the share of points dropped (confidence 0) per view and frame; swap_rate, the share of frames per view whose
    left/right labels are swapped (as BlazePose does on back views)."""

    px: float = 0.0
    miss_rate: float = 0.0
    swap_rate: float = 0.0


def project_detections(
    rig: Rig,
    points: np.ndarray,
    keypoint_set: str = "blazepose33",
    noise: DetectorNoise = DetectorNoise(),
    fps: float = 30.0,
    seed: int | np.random.Generator = 0,
    confidence: float = 0.9,
) -> dict[str, Detections]:
    """Project (T, K, 3) world points (metres) into every camera as a detector would report them:
    {name: Detections} at times ``arange(T) / fps``, the one detector-noise model of the synthetic data.

    noise: the detector's errors (:class:`DetectorNoise`; none by default); confidence: of every point seen (0 behind
    a camera or outside its image); seed: or a generator to draw from (per camera: the pixel noise, the misses, the
    swaps). A view's person is present where it sees a point; its box bounds them.
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    kset = get_keypoint_set(keypoint_set)
    T, K, _ = points.shape
    out = {}
    for cam in rig:
        uv = cam.project(points)
        if noise.px:
            uv = uv + rng.normal(0, noise.px, (T, K, 2))
        w, h = cam.size
        inside = (cam.depth(points) > 0.1) & (uv[..., 0] >= 0) & (uv[..., 0] < w) & (uv[..., 1] >= 0) & (uv[..., 1] < h)
        conf = np.where(inside, confidence, 0.0)
        if noise.miss_rate:
            conf = conf * (rng.random((T, K)) >= noise.miss_rate)
        kp = np.concatenate([uv, conf[..., None]], -1).astype(np.float32)
        if noise.swap_rate:
            swap = rng.random(T) < noise.swap_rate
            kp[swap] = kp[swap][:, kset.flip_permutation]
        out[cam.name] = Detections(
            cam.name, kp, boxes_from_keypoints(kp), (kp[..., 2] > 0).any(1), kset.name, np.arange(T) / fps
        )
    return out


def hide_keypoints(
    detections: dict[str, Detections], frames: slice | np.ndarray, keypoints: list[int]
) -> dict[str, Detections]:
    """The same detections with ``keypoints`` (indices into the keypoint set) at confidence 0 in ``frames`` of every
    view, as when a limb is hidden from every camera (a new dict; the inputs are not changed)."""
    out = {}
    for name, det in detections.items():
        kp = det.keypoints.copy()
        kp[frames, keypoints, 2] = 0.0
        out[name] = dataclasses.replace(det, keypoints=kp)
    return out
