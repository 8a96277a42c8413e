"""``mvcap calib from-person``: extrinsics from a person walking through the volume.

1. The pair of cameras that share the most confident keypoints gets an essential
   matrix (RANSAC on undistorted keypoints) and its relative pose; their common
   keypoints are triangulated.
2. Every other camera is added by PnP (RANSAC) on the triangulated keypoints,
   in the order of how many it sees; the keypoints are triangulated again with
   every camera registered so far (robust, :mod:`mvcap.geometry.triangulation`).
3. A bundle adjustment refines every camera and every 3D keypoint (robust loss,
   confidence weights).
4. Scale: the median ratio of the body's segment lengths (shoulder-elbow,
   elbow-wrist, hip-knee, knee-ankle, hip and shoulder widths, shoulder-hip) to
   those of the body model's mean shape, scaled to ``height_m`` when given.
   Up: the median direction from the ankles to the shoulders. World: +z up,
   floor (the lowest 2 % of ankle heights) at z = 0, origin under the mean pelvis
   position, +x along the first camera's viewing direction on the floor; metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mvcap.calib.bundle import BundleSettings, bundle_adjust
from mvcap.calib.camera import Camera, Rig
from mvcap.skeletons import KeypointSet, get_keypoint_set
from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.geometry.observations import Observations
from mvcap.geometry.triangulation import triangulate_robust
from mvcap.rotations import axis_angle_to_matrix_np
from mvcap.selfcal.common import check_motion, keypoint_observations, motion_extent, transform_rig

SEGMENTS = (
    ("left_shoulder", "left_elbow"),
    ("right_shoulder", "right_elbow"),
    ("left_elbow", "left_wrist"),
    ("right_elbow", "right_wrist"),
    ("left_hip", "left_knee"),
    ("right_hip", "right_knee"),
    ("left_knee", "left_ankle"),
    ("right_knee", "right_ankle"),
    ("left_hip", "right_hip"),
    ("left_shoulder", "right_shoulder"),
    ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"),
)


@dataclass(frozen=True)
class FromPersonResult:
    """rig: the calibrated cameras (world +z up, metres); per_camera: name -> median reprojection error px;
    scale_source: how the scale was set; stature_m: the body's stature it assumed; motion_m: pelvis path extent;
    pair: the two cameras the reconstruction started from."""

    rig: Rig
    per_camera: dict
    scale_source: str
    stature_m: float
    motion_m: float
    pair: tuple[str, str]
    points: int

    def summary(self) -> dict:
        return {
            "cameras": self.rig.names,
            "per_camera_median_px": self.per_camera,
            "scale": self.scale_source,
            "stature_m": self.stature_m,
            "motion_m": self.motion_m,
            "initial_pair": list(self.pair),
            "points": self.points,
            "centres_m": {c.name: c.center.tolist() for c in self.rig},
        }


def body_model_segments(kset: KeypointSet, body_model=None) -> tuple[dict[tuple[str, str], float], float]:
    """Segment lengths (metres) of the body model's mean shape in ``kset``, and its stature (metres)."""
    import torch

    from mvcap.body import BodyModel

    model = BodyModel.load(body_model)
    z = torch.zeros(1, 3, dtype=model.dtype)
    with torch.no_grad():
        out = model(
            z, torch.zeros(1, 23, 3, dtype=model.dtype), torch.zeros(1, 10, dtype=model.dtype), z, keypoint_set=kset
        )
    kp = out.keypoints[0].double().numpy()
    v = out.vertices[0].double().numpy()
    stature = float(v[:, 1].max() - v[:, 1].min())  # the model is y-up, zero pose stands upright
    segs = {}
    for a, b in SEGMENTS:
        if a in kset.names and b in kset.names:
            segs[(a, b)] = float(np.linalg.norm(kp[kset.names.index(a)] - kp[kset.names.index(b)]))
    return segs, stature


def _normalised(kp: np.ndarray, cams: list[Camera]) -> np.ndarray:
    """(T, V, K, 3) pixels -> (T, V, K, 2) undistorted normalised coordinates (NaN where confidence 0)."""
    out = np.full(kp.shape[:-1] + (2,), np.nan)
    for v, cam in enumerate(cams):
        ok = kp[:, v, :, 2] > 0
        out[:, v][ok] = cam.undistort_points(kp[:, v][ok][:, :2], normalized=True)
    return out


def _triangulate(
    cams: list[Camera], registered: list[int], xy: np.ndarray, w: np.ndarray, threshold_px: float
) -> np.ndarray:
    """(T, K, 3) points from the registered views (NaN where fewer than 2 agree). xy: (T, V, K, 2); w: (T, V, K)."""
    T, V, K, _ = xy.shape
    Rt = np.stack([np.hstack([cams[v].R, cams[v].t[:, None]]) for v in registered])
    f = np.stack([[cams[v].K[0, 0], cams[v].K[1, 1]] for v in registered])
    xx = np.nan_to_num(xy[:, registered]).transpose(0, 2, 1, 3).reshape(T * K, len(registered), 2)
    ww = w[:, registered].transpose(0, 2, 1).reshape(T * K, len(registered))
    r = triangulate_robust(Rt, f, xx, ww, threshold_px, 2)
    return r.points.reshape(T, K, 3)


@dataclass(frozen=True)
class FromPersonSettings:
    """Settings of :func:`calibrate_from_person` (``mvcap calib from-person``'s flag in brackets).

    height_m: the person's stature in metres (default: the body model's mean shape's) (--height).
    body_model: the SMPL-format model whose mean shape gives the proportions (None: the default) (--body-model).
    min_confidence: 2D keypoints below it are not used. min_motion_m: refuse when the pelvis moves less
    (metres) (--min-motion). threshold_px: the RANSAC and triangulation inlier threshold (pixels).
    loss, f_scale_px: the bundle adjustment's robust loss and its scale (pixels).
    """

    height_m: float | None = None
    body_model: str | Path | None = None
    min_confidence: float = 0.6
    min_motion_m: float = 0.5
    threshold_px: float = 15.0
    loss: str = "soft_l1"
    f_scale_px: float = 2.0


def _initial_pair(
    cams: list[Camera], names: list[str], xy: np.ndarray, seen: np.ndarray, threshold_px: float
) -> tuple[int, int]:
    """Step 1: the pair (i, j) of views that share the most confident keypoints; camera j is placed relative to
    camera i (at the origin) by the essential matrix (RANSAC), in ``cams`` (changed in place), up to scale.
    xy: (T, V, K, 2) undistorted normalised coordinates; seen: (T, V, K) bool confident keypoints."""
    V = len(cams)
    common = np.array([[int((seen[:, i] & seen[:, j]).sum()) for j in range(V)] for i in range(V)])
    np.fill_diagonal(common, 0)
    i, j = np.unravel_index(int(np.argmax(common)), common.shape)
    if common[i, j] < 30:
        raise MvcapInputError(
            f"from-person: the best pair of cameras ({names[i]}, {names[j]}) shares only {common[i, j]} confident keypoints (expected at least 30); "
            "the person must be seen by neighbouring cameras at the same time (synchronised videos)"
        )
    both = seen[:, i] & seen[:, j]
    f_mean = 0.5 * (cams[i].K[0, 0] + cams[j].K[0, 0])
    pi, pj = xy[:, i][both], xy[:, j][both]
    E, mask = cv2.findEssentialMat(
        pi, pj, np.eye(3), method=cv2.RANSAC, prob=0.9999, threshold=threshold_px / 3 / f_mean
    )
    if E is None or E.shape != (3, 3):
        raise MvcapInputError(
            f"from-person: no consistent relative pose between {names[i]} and {names[j]}; check the intrinsics and that the videos are synchronised"
        )
    _, R, t, mask2 = cv2.recoverPose(E, pi, pj, np.eye(3), mask=mask)
    cams[j] = cams[j].with_(R=R, t=t.ravel())
    return int(i), int(j)


def _register_others(
    cams: list[Camera], names: list[str], registered: list[int], xy: np.ndarray, w: np.ndarray, threshold_px: float
) -> np.ndarray:
    """Step 2: every other camera placed by PnP (RANSAC) on the keypoints triangulated so far, the one that sees
    the most of them first, the keypoints triangulated again after each; ``cams`` and ``registered`` are changed
    in place. xy: (T, V, K, 2) normalised; w: (T, V, K) weights. Returns the (T, K, 3) points (model units)."""
    V = len(cams)
    seen = w > 0
    X = _triangulate(cams, registered, xy, w, threshold_px)
    while len(registered) < V:
        have = np.isfinite(X).all(-1)
        rest = [v for v in range(V) if v not in registered]
        counts = [int((have & seen[:, v]).sum()) for v in rest]
        v = rest[int(np.argmax(counts))]
        m = have & seen[:, v]
        if m.sum() < 12:
            raise MvcapInputError(
                f"from-person: camera {names[v]} sees only {int(m.sum())} of the reconstructed keypoints (expected at least 12); it shares too little of the person with the others"
            )
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            X[m].astype(np.float64),
            xy[:, v][m].astype(np.float64),
            np.eye(3),
            None,
            reprojectionError=threshold_px / cams[v].K[0, 0],
            iterationsCount=500,
            confidence=0.999,
            flags=cv2.SOLVEPNP_EPNP,
        )
        if not ok:
            raise MvcapInputError(f"from-person: could not place camera {names[v]} from the person's keypoints")
        cams[v] = cams[v].with_(R=axis_angle_to_matrix_np(rvec.ravel()), t=tvec.ravel())
        registered.append(v)
        X = _triangulate(cams, registered, xy, w, threshold_px)
    return X


def _adjust(
    cams: list[Camera], kpw: np.ndarray, xy: np.ndarray, X: np.ndarray, fixed: int, settings: FromPersonSettings
):
    """Step 3: bundle adjustment of every camera and 3D keypoint, twice, re-triangulating in between; camera
    ``fixed`` held. kpw: (T, V, K, 3) pixels + weight; xy: (T, V, K, 2) normalised; X: (T, K, 3) start.
    Returns (the last adjustment's result, its observations, its points' (t, k), the cameras, (T, K, 3) points)."""
    V = len(cams)
    w = kpw[..., 2]
    for it in range(2):
        ok = np.isfinite(X).all(-1)
        obs, tk = keypoint_observations(kpw, ok, settings.min_confidence)
        pts = X[tk[:, 0], tk[:, 1]]
        bundle = BundleSettings(loss=settings.loss, f_scale_px=settings.f_scale_px, max_nfev=80 if it else 40)
        res = bundle_adjust(cams, pts, np.zeros((1, 3)), obs, fixed_cameras=(fixed,), settings=bundle)
        cams = list(res.cameras)
        X = _triangulate(cams, list(range(V)), xy, w, settings.threshold_px)
    return res, obs, tk, cams, X


def _scale(X: np.ndarray, kset: KeypointSet, settings: FromPersonSettings) -> tuple[float, float, float]:
    """Step 4, scale: the median ratio of the body model's segment lengths (scaled to ``height_m`` when given)
    to the reconstruction's. Returns (metres per model unit, the stature assumed (m), the model's stature (m))."""
    segs, model_stature = body_model_segments(kset, settings.body_model)
    stature = model_stature if settings.height_m is None else float(settings.height_m)
    ratios = []
    for (a, b), L in segs.items():
        d = np.linalg.norm(X[:, kset.names.index(a)] - X[:, kset.names.index(b)], axis=-1)
        d = d[np.isfinite(d)]
        if len(d) >= 5:
            ratios.append(L * stature / model_stature / np.median(d))
    if not ratios:
        raise MvcapInputError("from-person: too few frames with both ends of a limb triangulated to set the scale")
    return float(np.median(ratios)), stature, model_stature


def _to_world(cams: list[Camera], X: np.ndarray, pelvis: np.ndarray, kset: KeypointSet, s: float) -> list[Camera]:
    """Step 4, world: the cameras scaled by ``s`` (metres per model unit) and moved to +z up (from the person),
    the floor (2 % of the feet's heights) at z = 0, the origin under the mean pelvis, +x along the first camera's
    view on the floor. X: (T, K, 3) points in model units; pelvis: (T, 3) metres."""
    up = _up_direction(X, kset)
    Xs = X * s
    feet = [kset.names.index(n) for n in ("left_ankle", "right_ankle", "left_heel", "right_heel") if n in kset.names]
    hf = (Xs[:, feet] @ up).ravel()
    floor = float(np.nanpercentile(hf, 2)) if np.isfinite(hf).any() else 0.0
    centre = np.nanmean(pelvis, axis=0)
    view = cams[0].view_direction
    xw = view - (view @ up) * up
    if np.linalg.norm(xw) < 1e-6:
        xw = np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0.0, 1.0, 0.0])
    xw /= np.linalg.norm(xw)
    yw = np.cross(up, xw)
    Rw = np.stack([xw, yw, up])  # old (scaled) -> new axes
    origin = centre - ((centre @ up) - floor) * up
    cams = transform_rig(cams, s, np.eye(3), np.zeros(3))
    return transform_rig(cams, 1.0, Rw, -Rw @ origin)


def calibrate_from_person(
    intrinsics: list[Camera], detections: dict[str, Detections], settings: FromPersonSettings = FromPersonSettings()
) -> FromPersonResult:
    """World->camera poses of every camera from one person's 2D keypoints (see the module docstring).

    intrinsics: the cameras (K, dist, size used; R, t ignored) with detections of the same names.
    settings: the stature, body model, thresholds and the adjustment's loss (:class:`FromPersonSettings`).
    """
    names = [c.name for c in intrinsics if c.name in detections]
    if len(names) < 2:
        raise MvcapInputError(
            f"from-person needs at least 2 cameras with detections (got {len(names)}: {', '.join(names) or 'none'}); pass one video per camera"
        )
    from mvcap.body import STATURE_RANGE_M  # mvcap.body imports torch: deferred to a call

    height_m = settings.height_m
    if height_m is not None and not (STATURE_RANGE_M[0] <= height_m <= STATURE_RANGE_M[1]):
        raise MvcapInputError(
            f"--height {height_m}: expected the person's stature in metres ({STATURE_RANGE_M[0]:g}-{STATURE_RANGE_M[1]:g})"
        )
    cams = [c.with_(R=np.eye(3), t=np.zeros(3)) for c in intrinsics if c.name in names]
    kset = get_keypoint_set(detections[names[0]].keypoint_set)
    kp = Observations.from_detections(detections, names).weighted()  # (T, V, K, 3)
    T = kp.shape[0]
    w = np.where(kp[..., 2] >= settings.min_confidence, kp[..., 2], 0.0)
    kpw = np.concatenate([kp[..., :2], w[..., None]], -1)
    xy = _normalised(kpw, cams)
    i, j = _initial_pair(cams, names, xy, w > 0, settings.threshold_px)
    X = _register_others(cams, names, [i, j], xy, w, settings.threshold_px)
    res, obs, tk, cams, X = _adjust(cams, kpw, xy, X, i, settings)
    s, stature, model_stature = _scale(X, kset, settings)
    li, ri = kset.hip_indices
    pelvis = 0.5 * (X[:, li] + X[:, ri]) * s
    extent = motion_extent(pelvis)
    check_motion(extent, settings.min_motion_m, T, "calib from-person")
    cams = _to_world(cams, X, pelvis, kset, s)
    per = {}
    for v, n in enumerate(names):
        e = res.errors_px[obs.camera == v]
        per[n] = float(np.median(e)) if len(e) else None
    src = (
        f"--height {height_m:g} m" if height_m is not None else f"the body model's mean stature ({model_stature:.2f} m)"
    )
    rig = Rig(
        tuple(cams),
        source="<from-person>",
        notes=(f"extrinsics from the person's keypoints; scale from {src}; +z up from the person, floor at z = 0",),
    )
    return FromPersonResult(rig, per, src, stature, extent, (names[i], names[j]), int(len(tk)))


def _up_direction(X: np.ndarray, kset: KeypointSet) -> np.ndarray:
    """Unit vector from the mid-ankles to the mid-shoulders, median over frames."""
    need = ("left_shoulder", "right_shoulder", "left_ankle", "right_ankle")
    if not all(n in kset.names for n in need):
        raise MvcapInputError(f"from-person: keypoint set {kset.name} lacks shoulders/ankles to find 'up'")
    ix = [kset.names.index(n) for n in need]
    d = 0.5 * (X[:, ix[0]] + X[:, ix[1]]) - 0.5 * (X[:, ix[2]] + X[:, ix[3]])
    d = d[np.isfinite(d).all(-1)]
    if len(d) < 5:
        raise MvcapInputError("from-person: too few frames with shoulders and ankles triangulated to find 'up'")
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    u = np.median(d, axis=0)
    return u / np.linalg.norm(u)
