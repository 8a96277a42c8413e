"""Multi-view triangulation: confidence-weighted DLT, robust view selection,
left/right swap repair, and the per-sequence stage (pelvis + keypoints3d).

Convention: world points in metres; observations are undistorted *normalised*
image coordinates (x/z, y/z) with the camera matrices ``[R | t]`` (world->camera),
which keeps the linear systems well conditioned. Reprojection errors are in
pixels (normalised errors scaled by fx, fy; the stage output uses the full
distorted projection).

The DLT fixes the homogeneous coordinate to 1 and solves the 3x3 normal
equations of the weighted algebraic error for every point in one batched
solve (no Python loop over points). With no noise it is exact; a second solve
reweights every row by f/z so that the algebraic error approximates the pixel
error.

Robustness (:func:`triangulate_robust`): every pair of views is a hypothesis
(all pairs: an exhaustive RANSAC over minimal samples), scored by a truncated
quadratic of the pixel reprojection error of all views (MSAC); the best is
refitted on its inliers twice. A point needs ``min_views`` inlier views.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field
from itertools import combinations
from pathlib import Path

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.skeletons import SWAP_GROUPS, KeypointSet, get_keypoint_set
from mvcap.errors import MvcapInputError, bounded, check_fields
from mvcap.geometry.observations import Observations
from mvcap.io.atomic import atomic_savez
from mvcap.io.npz import field_arrays

# Per-frame flag bits in Triangulation.flags.
FLAG_INTERPOLATED = 1  # pelvis interpolated across a short gap
FLAG_GAP = 2  # pelvis missing: fewer than min_views agreeing views, gap too long to interpolate
FLAG_SWAP_FIXED = 4  # a left/right swap was undone in at least one view
FLAG_SWAP_UNSTABLE = 8  # a view's swap decision toggled for a single frame (check the detector)
FLAG_PELVIS_FROM_TRUNK = 16  # one hip unseen in every view: pelvis placed from the other hip and the shoulders
ALL_GROUPS = (1 << len(SWAP_GROUPS)) - 1  # a swap mask with every group set: the whole body
FLAG_NAMES = {
    FLAG_INTERPOLATED: "interpolated",
    FLAG_GAP: "gap",
    FLAG_SWAP_FIXED: "swap_fixed",
    FLAG_SWAP_UNSTABLE: "swap_unstable",
    FLAG_PELVIS_FROM_TRUNK: "pelvis_from_trunk",
}

_MAX_HYPOTHESES = 45  # view pairs tried per point (all pairs up to 10 views)
_CHUNK_ELEMENTS = (
    250_000  # points x hypotheses x views per block (bounds the temporaries at a few MB, whatever the clip length)
)


# --------------------------------------------------------------------------- linear core


def _nanmedian(a: np.ndarray, axis: int) -> np.ndarray:
    """np.nanmedian without the all-NaN warning (all-NaN gives NaN)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(a, axis=axis)


def _dlt_basis(Rt: np.ndarray) -> np.ndarray:
    """(V, 3, 4) [R | t] -> (V, 4, 16) per-view basis of the DLT normal matrix.

    For a view with rows ``r1 = x P3 - P1`` and ``r2 = y P3 - P2`` (weight w), the
    normal matrix ``w² (r1 r1ᵀ + r2 r2ᵀ)`` is ``Σ_c coeff_c B_c`` with coefficients
    ``(w²(x²+y²), -w² x, -w² y, w²)`` and basis ``P3P3ᵀ, P3P1ᵀ+P1P3ᵀ, P3P2ᵀ+P2P3ᵀ,
    P1P1ᵀ+P2P2ᵀ``. Sums over views are then one matrix product.
    """
    P1, P2, P3 = Rt[:, 0], Rt[:, 1], Rt[:, 2]
    o = lambda a, b: a[:, :, None] * b[:, None, :]  # noqa: E731
    B = np.stack([o(P3, P3), o(P3, P1) + o(P1, P3), o(P3, P2) + o(P2, P3), o(P1, P1) + o(P2, P2)], 1)
    return B.reshape(len(Rt), 4, 16)


def _dlt_coeffs(xy: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(..., V, 2), (..., V) -> (..., V, 4) coefficients for :func:`_dlt_basis`."""
    w2 = w * w
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([w2 * (x * x + y * y), -w2 * x, -w2 * y, w2], -1)


def _normal_sum(coeffs: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """(..., V, 4) coefficients, (V, 4, 16) basis -> (..., 4, 4) normal matrices summed over views."""
    lead = coeffs.shape[:-2]
    M = coeffs.reshape(-1, basis.shape[0] * 4) @ basis.reshape(-1, 16)
    return M.reshape(*lead, 4, 4)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


def _solve_normal(M: np.ndarray) -> np.ndarray:
    """(..., 4, 4) summed normal matrices -> (..., 3) points with X4 = 1.

    Solves ``M[:3,:3] X = -M[:3,3]`` by the adjugate (M is symmetric), all at once.
    Singular systems (fewer than 2 usable views) give NaN.
    """
    a = M[..., :3, :3]
    b = -M[..., :3, 3]
    c0 = _cross(a[..., 1, :], a[..., 2, :])
    c1 = _cross(a[..., 2, :], a[..., 0, :])
    c2 = _cross(a[..., 0, :], a[..., 1, :])
    det = (a[..., 0, :] * c0).sum(-1)
    tr = a[..., 0, 0] + a[..., 1, 1] + a[..., 2, 2]
    ok = np.abs(det) > 1e-12 * np.maximum(tr**3, 1e-300)
    safe = np.where(ok, det, 1.0)
    X = (c0 * b[..., 0:1] + c1 * b[..., 1:2] + c2 * b[..., 2:3]) / safe[..., None]
    return np.where(ok[..., None], X, np.nan)


def camera_arrays(rig: Rig, names: list[str]):
    """The views ``names`` of ``rig`` as arrays: (cameras, Rt (V, 3, 4) world->camera [R | t] metres,
    f (V, 2) focal lengths fx, fy in pixels), the inputs of :func:`dlt` and :func:`pixel_errors`."""
    cams = [rig[n] for n in names]
    Rt = np.stack([np.hstack([c.R, c.t[:, None]]) for c in cams])  # (V, 3, 4)
    f = np.stack([[c.K[0, 0], c.K[1, 1]] for c in cams])  # (V, 2)
    return cams, Rt, f


def _project_normalised(Rt: np.ndarray, X: np.ndarray):
    """(V, 3, 4), (..., 3) -> normalised xy (..., V, 2), depth (..., V)."""
    V = len(Rt)
    Rcat = Rt[:, :, :3].transpose(2, 0, 1).reshape(3, V * 3)  # X @ Rcat = (R_v X) for all v
    Xc = (X.reshape(-1, 3) @ Rcat).reshape(*X.shape[:-1], V, 3) + Rt[:, :, 3]
    z = Xc[..., 2]
    zs = np.where(np.abs(z) < 1e-12, 1e-12, z)
    return Xc[..., :2] / zs[..., None], z


def pixel_errors(Rt, f, X, xy, w) -> np.ndarray:
    """Pixel reprojection error (..., V) of points X (..., 3) against xy (..., V, 2);
    inf where the point is behind the camera or X is NaN, NaN where w == 0."""
    proj, z = _project_normalised(Rt, X)
    d = (proj - xy) * f
    err = np.sqrt((d * d).sum(-1))
    err = np.where((z > 1e-6) & np.isfinite(err), err, np.inf)
    return np.where(w > 0, err, np.nan)


def dlt(Rt: np.ndarray, xy: np.ndarray, w: np.ndarray, focal: np.ndarray | None = None) -> np.ndarray:
    """Confidence-weighted linear triangulation of many points at once.

    Rt: (V, 3, 4) world->camera [R | t] (metres).
    xy: (N, V, 2) undistorted normalised coordinates of each point in each view.
    w: (N, V) weights (confidences; 0 = not seen).
    focal: (V,) or (V, 2) focal lengths in pixels; when given, a second solve
      reweights rows by f/z so the error minimised approximates pixels.
    Returns (N, 3) metres; NaN where fewer than 2 views have weight > 0.
    """
    Rt = np.asarray(Rt, np.float64)
    xy = np.asarray(xy, np.float64)
    w = np.asarray(w, np.float64)
    w = np.where(np.isfinite(xy).all(-1), w, 0.0)
    xy = np.nan_to_num(xy)
    basis = _dlt_basis(Rt)
    X = _solve_normal(_normal_sum(_dlt_coeffs(xy, w), basis))
    if focal is not None:
        fv = np.asarray(focal, np.float64).reshape(len(Rt), -1).mean(-1)
        _, z = _project_normalised(Rt, np.nan_to_num(X))
        scale = np.where(z > 1e-6, fv / np.maximum(z, 1e-6), 0.0)
        scale = scale / np.maximum(scale.max(-1, keepdims=True), 1e-300)
        X2 = _solve_normal(_normal_sum(_dlt_coeffs(xy, w * scale), basis))
        X = np.where(np.isfinite(X).all(-1, keepdims=True) & np.isfinite(X2).all(-1, keepdims=True), X2, X)
    return X


@dataclass(frozen=True)
class RobustResult:
    """Result of :func:`triangulate_robust` for N points and V views.

    points: (N, 3) metres, NaN where invalid. valid: (N,) bool.
    inliers: (N, V) bool views used. errors: (N, V) pixel reprojection error
    (NaN where the view has no observation). n_views: (N,) inlier count.
    """

    points: np.ndarray
    valid: np.ndarray
    inliers: np.ndarray
    errors: np.ndarray
    n_views: np.ndarray

    @classmethod
    def unseen(cls, N: int, V: int) -> RobustResult:
        """N invalid points in V views: NaN points and errors (N, 3), (N, V), no inliers, 0 views."""
        nan = np.full((N, 3), np.nan)
        return cls(nan, np.zeros(N, bool), np.zeros((N, V), bool), np.full((N, V), np.nan), np.zeros(N, np.int64))

    @classmethod
    def concatenate(cls, parts: list[RobustResult]) -> RobustResult:
        """The results of consecutive blocks of points joined along N, in order."""
        return cls(
            *(
                np.concatenate([getattr(p, k) for p in parts])
                for k in ("points", "valid", "inliers", "errors", "n_views")
            )
        )


def triangulate_robust(
    Rt: np.ndarray, focal: np.ndarray, xy: np.ndarray, w: np.ndarray, threshold_px: float = 20.0, min_views: int = 2
) -> RobustResult:
    """Triangulate N points with outlier views rejected.

    Rt: (V, 3, 4) world->camera; focal: (V, 2) fx, fy pixels;
    xy: (N, V, 2) undistorted normalised coordinates; w: (N, V) confidences (0 = unseen).
    threshold_px: reprojection error (pixels) under which a view is an inlier.
    min_views: inlier views a valid point needs (>= 2).

    Steps: the all-view DLT, kept where every observing view agrees; for the other points, the view pair
    whose DLT explains the most views (:func:`_pair_points`, :func:`_msac_inliers`), refitted on its inliers;
    then a final refit of every point on its inliers (:func:`_refit_on_inliers`).
    """
    Rt = np.asarray(Rt, np.float64)
    f = np.asarray(focal, np.float64).reshape(len(Rt), 2)
    xy = np.asarray(xy, np.float64)
    w = np.asarray(w, np.float64)
    N, V = w.shape
    H = max(1, min(_MAX_HYPOTHESES, V * (V - 1) // 2))
    chunk = max(1, _CHUNK_ELEMENTS // (H * V))
    if N > chunk:  # bound memory: (N, H, V) temporaries
        return RobustResult.concatenate(
            [
                triangulate_robust(Rt, f, xy[s : s + chunk], w[s : s + chunk], threshold_px, min_views)
                for s in range(0, N, chunk)
            ]
        )
    seen = (w > 0) & np.isfinite(xy).all(-1)
    w = np.where(seen, w, 0.0)
    xy = np.where(seen[..., None], xy, 0.0)
    min_views = max(2, int(min_views))
    pairs = _hypothesis_pairs(V)
    if not pairs:
        return RobustResult.unseen(N, V)
    thr = float(threshold_px)
    basis = _dlt_basis(Rt)
    coeffs = _dlt_coeffs(xy, w)  # (N, V, 4)
    # Fast path: the all-view solution, kept where every observing view agrees.
    X_all = _solve_normal(_normal_sum(coeffs, basis))
    err = pixel_errors(Rt, f, X_all, xy, w)
    with np.errstate(invalid="ignore"):
        agree = np.where(seen, err < thr, True).all(-1) & np.isfinite(X_all).all(-1)
    hard = np.flatnonzero(~agree & (seen.sum(-1) >= 2))
    if len(hard):
        sh, xh, wh = seen[hard], xy[hard], w[hard]
        Xh, pair_ok = _pair_points(coeffs[hard], basis, sh, pairs)
        inl = _msac_inliers(Rt, f, Xh, xh, wh, sh, pair_ok, thr)
        Xr = dlt(Rt, xh, wh * inl)
        err[hard] = pixel_errors(Rt, f, Xr, xh, wh)
    return _refit_on_inliers(Rt, f, xy, w, seen, err, thr, min_views)


def _hypothesis_pairs(V: int) -> list[tuple[int, int]]:
    """The view pairs (i, j), i < j, tried as hypotheses for V views: all of them, or a fixed random sample
    (seed 0, in index order) of ``_MAX_HYPOTHESES`` when there are more; empty for V < 2."""
    pairs = list(combinations(range(V), 2))
    if len(pairs) > _MAX_HYPOTHESES:
        rng = np.random.default_rng(0)
        pairs = [pairs[i] for i in sorted(rng.choice(len(pairs), _MAX_HYPOTHESES, replace=False))]
    return pairs


def _pair_points(
    coeffs: np.ndarray, basis: np.ndarray, seen: np.ndarray, pairs: list[tuple[int, int]]
) -> tuple[np.ndarray, np.ndarray]:
    """The DLT of n points from each of H view pairs.

    coeffs: (n, V, 4) :func:`_dlt_coeffs` of the points; basis: (V, 4, 16) :func:`_dlt_basis`;
    seen: (n, V) bool; pairs: H view pairs (i, j).
    Returns (points (n, H, 3) metres, NaN where singular; ok (n, H) bool: both views seen and the point finite).
    """
    i_idx = np.array([p[0] for p in pairs])
    j_idx = np.array([p[1] for p in pairs])
    mask = np.zeros((len(pairs), seen.shape[1]))
    mask[np.arange(len(pairs)), i_idx] = 1.0
    mask[np.arange(len(pairs)), j_idx] = 1.0
    X = _solve_normal(_normal_sum(coeffs[:, None] * mask[None, :, :, None], basis))  # (n, H, 3)
    ok = seen[:, i_idx] & seen[:, j_idx] & np.isfinite(X).all(-1)
    return X, ok


def _msac_inliers(
    Rt: np.ndarray,
    f: np.ndarray,
    X: np.ndarray,
    xy: np.ndarray,
    w: np.ndarray,
    seen: np.ndarray,
    ok: np.ndarray,
    thr: float,
) -> np.ndarray:
    """The inlier views (n, V) bool of the best of H hypotheses per point (MSAC).

    Rt: (V, 3, 4) world->camera; f: (V, 2) pixels; X: (n, H, 3) metres, the hypotheses; xy: (n, V, 2)
    normalised; w: (n, V) confidences; seen: (n, V) bool; ok: (n, H) bool usable hypotheses; thr: pixels.
    A hypothesis scores sum_v w (1 - (e_v / thr)²) over the views with pixel error e_v < thr; an unusable one -1.
    """
    err = pixel_errors(Rt, f, X, xy[:, None], w[:, None])  # (n, H, V)
    with np.errstate(invalid="ignore"):
        gain = np.where(err < thr, w[:, None] * (1.0 - (err / thr) ** 2), 0.0)
    score = np.where(ok, np.nan_to_num(gain).sum(-1), -1.0)
    best = np.argmax(score, axis=1)
    err_best = np.take_along_axis(err, best[:, None, None], 1)[:, 0]  # (n, V)
    with np.errstate(invalid="ignore"):
        return seen & (err_best < thr)


def _refit_on_inliers(
    Rt: np.ndarray,
    f: np.ndarray,
    xy: np.ndarray,
    w: np.ndarray,
    seen: np.ndarray,
    err: np.ndarray,
    thr: float,
    min_views: int,
) -> RobustResult:
    """The final refit of N points on their inlier views, rows reweighted towards pixel error.

    Rt: (V, 3, 4) world->camera; f: (V, 2) pixels; xy: (N, V, 2) normalised; w: (N, V) confidences;
    seen: (N, V) bool; err: (N, V) pixel errors of the current solution (inliers: seen and err < thr pixels);
    min_views: the inlier views a valid point needs, after the refit.
    """
    with np.errstate(invalid="ignore"):
        inl = seen & (err < thr)
    X = dlt(Rt, xy, w * inl, f)
    err = pixel_errors(Rt, f, X, xy, w)
    with np.errstate(invalid="ignore"):
        inl = seen & (err < thr)
    n = inl.sum(-1)
    valid = (n >= min_views) & np.isfinite(X).all(-1)
    X = np.where(valid[:, None], X, np.nan)
    return RobustResult(X, valid, inl & valid[:, None], err, n * valid)


# --------------------------------------------------------------------------- the stage


@dataclass(frozen=True)
class TriangulationConfig:
    """Settings of the triangulation stage (see :func:`triangulate_sequence`), each with the range it is checked against."""

    threshold_px: float = bounded(20.0, above=0)
    """the inlier reprojection threshold, pixels"""
    min_views: int = bounded(2, minimum=2, integer=True)
    """the agreeing views a point needs"""
    min_confidence: float = bounded(0.3, minimum=0, maximum=1)
    """2D keypoints below it are ignored"""
    max_gap: int = bounded(10, minimum=0, integer=True)
    """pelvis gaps up to this many frames are interpolated"""
    fix_swaps: bool = True
    """test each view's swapped left/right labelling per frame and keep the one the other views explain better"""
    swap_ratio: float = bounded(1.5, minimum=1)
    """with ``fix_swaps``: how many times better the other views must explain the swapped labelling"""

    def __post_init__(self) -> None:
        check_fields(self, "triangulate")


#: triangulation.npz's keys in order, before ``settings`` (the repr of its sorted items); ``swapped`` is the
#: property ``swap_groups > 0``
_NPZ_KEYS = (
    "pelvis pelvis_valid keypoints3d reproj_error_px views_used flags swapped swap_groups"
    " camera_names keypoint_set frame_times"
)


@dataclass(frozen=True)
class Triangulation:
    """The triangulation stage's output for T frames, V views, K keypoints.

    pelvis: (T, 3) float64 metres, world frame (midpoint of the hips); NaN where invalid.
    pelvis_valid: (T,) bool (True also for interpolated frames, see flags).
    keypoints3d: (T, K, 4) float64: x, y, z metres (NaN where invalid) and a quality in [0, 1].
    reproj_error_px: (T, V) float64 median distorted-pixel reprojection error of keypoints3d
      over the keypoints seen in that view; NaN where the view saw none.
    views_used: (T,) int64 views that agreed on the pelvis.
    flags: (T,) uint8 bit mask (FLAG_* constants).
    swap_groups: (T, V) uint8: the body parts whose left/right labels were swapped back in that view and
      frame (bit i: ``SWAP_GROUPS[i]`` of :mod:`mvcap.skeletons`: legs, upper body); 0 = none.
    camera_names: (V,); keypoint_set: name; frame_times: (T,) seconds.
    """

    pelvis: np.ndarray
    pelvis_valid: np.ndarray
    keypoints3d: np.ndarray
    reproj_error_px: np.ndarray
    views_used: np.ndarray
    flags: np.ndarray
    swap_groups: np.ndarray
    camera_names: tuple[str, ...]
    keypoint_set: str
    frame_times: np.ndarray
    settings: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.pelvis)

    @property
    def swapped(self) -> np.ndarray:
        """(T, V) bool: some left/right labels of the view were swapped back in that frame."""
        return self.swap_groups > 0

    def save(self, path: str | Path) -> None:
        settings = np.array(repr(sorted(self.settings.items())))
        atomic_savez(path, **field_arrays(self, _NPZ_KEYS), settings=settings)

    @classmethod
    def load(cls, path: str | Path) -> "Triangulation":
        try:
            with np.load(path, allow_pickle=False) as z:
                # files written before the per-group test hold whole-body swaps only
                groups = z["swap_groups"] if "swap_groups" in z.files else z["swapped"].astype(np.uint8) * ALL_GROUPS
                return cls(
                    z["pelvis"],
                    z["pelvis_valid"].astype(bool),
                    z["keypoints3d"],
                    z["reproj_error_px"],
                    z["views_used"],
                    z["flags"],
                    groups.astype(np.uint8),
                    tuple(str(n) for n in z["camera_names"]),
                    str(z["keypoint_set"]),
                    z["frame_times"],
                )
        except (OSError, KeyError, ValueError) as e:
            raise MvcapInputError(
                f"{path}: not a readable triangulation file ({e}); expected the triangulation.npz of a run"
            ) from None

    def summary(self) -> dict:
        """Counts for logs and --json. ``swaps_fixed``: view-frames (a camera in a frame) whose left/right labels
        were swapped back, in some body part; ``swaps_fixed_by_group`` splits them by what was swapped back
        (:func:`swaps_by_group`), so its counts add up to ``swaps_fixed``."""
        flags = self.flags
        return {
            "frames": int(self.n_frames),
            "pelvis_valid": int(self.pelvis_valid.sum()),
            "interpolated": int(((flags & FLAG_INTERPOLATED) > 0).sum()),
            "gap_frames": int(((flags & FLAG_GAP) > 0).sum()),
            "swaps_fixed": int(self.swapped.sum()),
            "swaps_fixed_by_group": swaps_by_group(self.swap_groups),
            "swap_unstable_frames": int(((flags & FLAG_SWAP_UNSTABLE) > 0).sum()),
            "median_reproj_error_px": float(np.nanmedian(self.reproj_error_px))
            if np.isfinite(self.reproj_error_px).any()
            else None,
        }


def swaps_by_group(swap_groups: np.ndarray) -> dict[str, int]:
    """swap_groups (T, V) uint8 (:attr:`Triangulation.swap_groups`) -> view-frames by what was swapped back in
    them: one part only (``legs``, ``upper_body``), every part at once (``whole_body``), or some parts
    (``A+B``, only with more than two groups). Each view-frame with a swap is counted once, so the counts add
    up to the number of view-frames with a swap (:attr:`Triangulation.swapped`)."""
    g = np.asarray(swap_groups)
    out = {name: 0 for name in SWAP_GROUPS} | {"whole_body": 0}
    for mask in np.unique(g[g > 0]).tolist():
        name = "whole_body" if mask == ALL_GROUPS else "+".join(n for i, n in enumerate(SWAP_GROUPS) if mask >> i & 1)
        out[name] = out.get(name, 0) + int((g == mask).sum())
    return out


def _trunk_frames(hip: np.ndarray, ls: np.ndarray, rs: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations (columns: shoulder line, hip -> shoulders' midpoint made orthogonal, their cross)
    of the trunk triangle of one hip and the two shoulders; NaN where a point is missing."""
    e1 = ls - rs
    e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
    up = 0.5 * (ls + rs) - hip
    e2 = up - (up * e1).sum(-1, keepdims=True) * e1
    e2 = e2 / np.linalg.norm(e2, axis=-1, keepdims=True)
    return np.stack([e1, e2, np.cross(e1, e2)], -1)


def pelvis_from_trunk(X: np.ndarray, valid: np.ndarray, kset: KeypointSet, both: np.ndarray) -> np.ndarray:
    """(T, 3) pelvis from one hip and the two shoulders, for frames where the other hip is unseen.

    X: (T, K, 3) triangulated keypoints (metres); valid: (T, K) bool; both: (T,) frames with both hips.
    The pelvis's place in the trunk triangle of the seen hip and the shoulders (:func:`_trunk_frames`) is
    measured in the frames where both hips are seen, as a median (the trunk is near rigid), and applied
    where one is missing. NaN where the shoulders or the seen hip are missing too, or no frame shows both hips.
    """
    T = len(X)
    li, ri = kset.hip_indices
    out = np.full((T, 3), np.nan)
    if not (kset.has("left_shoulder") and kset.has("right_shoulder")) or not both.any():
        return out
    ls, rs = kset.index("left_shoulder"), kset.index("right_shoulder")
    shoulders = valid[:, ls] & valid[:, rs]
    pelvis = 0.5 * (X[:, li] + X[:, ri])
    for seen, missing in ((li, ri), (ri, li)):
        F = _trunk_frames(X[:, seen], X[:, ls], X[:, rs])
        ref = both & shoulders
        use = valid[:, seen] & ~valid[:, missing] & shoulders
        if not ref.any() or not use.any():
            continue
        local = np.median(np.einsum("tji,tj->ti", F[ref], pelvis[ref] - X[ref, seen]), axis=0)  # Fᵀ (p - hip)
        out[use] = X[use, seen] + F[use] @ local
    return out


def _interpolate_gaps(x: np.ndarray, valid: np.ndarray, max_gap: int):
    """Linear interpolation of (T, D) over runs of invalid frames of length <= max_gap
    that have valid frames on both sides. Returns (x, filled mask)."""
    x = x.copy()
    filled = np.zeros(len(valid), bool)
    idx = np.flatnonzero(valid)
    if len(idx) < 2 or max_gap <= 0:
        return x, filled
    for a, b in zip(idx[:-1], idx[1:]):
        gap = b - a - 1
        if 0 < gap <= max_gap:
            s = (np.arange(a + 1, b) - a) / (b - a)
            x[a + 1 : b] = x[a] + s[:, None] * (x[b] - x[a])
            filled[a + 1 : b] = True
    return x, filled


def _swap_decisions(evidence: np.ndarray, strong: float, window: int = 2):
    """Per view, per frame swap decisions from log-ratio evidence (T, V).

    evidence > strong: swapped; < -strong: not swapped; weak or missing (NaN):
    swapped only when the nearest decided frames before and after (within
    ``window``) both say swapped. Returns (swapped (T, V), unstable (T, V)) where
    unstable marks a decided frame whose decision differs from both neighbours'.
    """
    T, V = evidence.shape
    e = np.nan_to_num(evidence, nan=0.0)
    decided = np.where(e > strong, 1, np.where(e < -strong, -1, 0))
    swapped = decided == 1
    unstable = np.zeros_like(swapped)
    for v in range(V):
        d = decided[:, v]
        for t in np.flatnonzero(d == 0):
            lo, hi = max(0, t - window), min(T, t + window + 1)
            before = d[lo:t][d[lo:t] != 0]
            after = d[t + 1 : hi][d[t + 1 : hi] != 0]
            if len(before) and len(after) and before[-1] == 1 and after[0] == 1:
                swapped[t, v] = True
        dec_idx = np.flatnonzero(d != 0)
        for a, b, c in zip(dec_idx[:-2], dec_idx[1:-1], dec_idx[2:]):
            if d[b] != d[a] and d[b] != d[c] and c - a <= 2 * window + 2:
                unstable[b, v] = True
    return swapped, unstable


def repair_swaps(points: np.ndarray, swap_groups: np.ndarray, kset: KeypointSet) -> np.ndarray:
    """Undo left/right swaps: (T, V, K, C) per-view keypoints with the labels of each (frame, view) permuted
    back within the groups set in ``swap_groups`` (T, V) (see :attr:`Triangulation.swap_groups`)."""
    out = np.array(points, copy=True)
    for mask in np.unique(swap_groups[swap_groups > 0]):
        sel = swap_groups == mask
        out[sel] = out[sel][:, kset.group_flip_permutation(int(mask))]
    return out


def _swap_evidence(Rt, f, xy, w, kset: KeypointSet, solve, chunk: int = 256) -> np.ndarray:
    """(T, V, G) log-ratio evidence that each view's labels of each swap group are swapped (> 0: swapped).

    Frames are judged independently, ``chunk`` at a time (the temporaries are bounded by the chunk, not the clip).

    Each view is judged against the points triangulated from the other views (with 3 or more; with 2,
    from both), so a swapped limb a few pixels off cannot pull the solution it is judged by. Per group of
    :attr:`KeypointSet.flip_groups`: log(1 + median error as labelled) - log(1 + median error as swapped),
    over the group's keypoints, pixels; NaN where the group is unseen.
    """
    T, K, V = w.shape
    if T > chunk:
        return np.concatenate(
            [_swap_evidence(Rt, f, xy[s : s + chunk], w[s : s + chunk], kset, solve, chunk) for s in range(0, T, chunk)]
        )
    perm = kset.flip_permutation
    xy_flip, w_flip = xy[:, perm], w[:, perm]  # every label swapped, once for all views
    groups = list(kset.flip_groups.values())
    evidence = np.full((T, V, len(groups)), np.nan)
    X_all = solve(xy, w).points.reshape(T, K, 3) if V < 3 else None
    for v in range(V):
        if X_all is None:
            others = w.copy()
            others[..., v] = 0.0
            X = solve(xy, others).points.reshape(T, K, 3)
        else:
            X = X_all
        one = (slice(None), slice(None), slice(v, v + 1))
        err_keep = pixel_errors(Rt[v : v + 1], f[v : v + 1], X, xy[one], w[one])[..., 0]  # (T, K)
        err_flip = pixel_errors(Rt[v : v + 1], f[v : v + 1], X, xy_flip[one], w_flip[one])[..., 0]
        for g, pairs in enumerate(groups):
            idx = pairs.reshape(-1)
            if not len(idx):
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                ek = _nanmedian(np.where(np.isfinite(err_keep[:, idx]), err_keep[:, idx], np.nan), axis=1)
                ef = _nanmedian(np.where(np.isfinite(err_flip[:, idx]), err_flip[:, idx], np.nan), axis=1)
                evidence[:, v, g] = np.log(ek + 1.0) - np.log(ef + 1.0)  # +1 px keeps it sane near zero
    return evidence


def _find_swaps(Rt, f, xy, w, kset: KeypointSet, swap_ratio: float, solve):
    """Per view and frame, which body parts' left/right labels are swapped.

    xy, w: (T, K, V, 2), (T, K, V) observations; solve(xy, w): the robust triangulation.
    Rounds of :func:`_swap_evidence`: in each, per frame and group, only the view with the strongest
    evidence may be repaired (one swapped view would otherwise make the views it is compared with look
    swapped too), decided over time by :func:`_swap_decisions`; repeated on the repaired observations
    until nothing changes (at most one round per view).
    Returns (swap_groups (T, V) uint8 bit mask, unstable (T, V) bool, repaired xy, repaired w).
    """
    T, K, V = w.shape
    swap_groups = np.zeros((T, V), np.uint8)
    unstable = np.zeros((T, V), bool)
    strong = np.log(swap_ratio)
    for _ in range(V):
        ev = _swap_evidence(Rt, f, xy, w, kset, solve)  # (T, V, G)
        best = np.nanargmax(np.where(np.isfinite(ev), ev, -np.inf), axis=1)  # (T, G)
        ev = np.where(np.arange(V)[None, :, None] == best[:, None, :], ev, np.minimum(np.nan_to_num(ev, nan=0.0), 0.0))
        change = np.zeros((T, V), np.uint8)
        for g in range(ev.shape[2]):
            sw, un = _swap_decisions(ev[..., g], strong)
            change |= sw.astype(np.uint8) << g
            unstable |= un
        if not change.any():
            break
        swap_groups ^= change
        xy = repair_swaps(xy.transpose(0, 2, 1, 3), change, kset).transpose(0, 2, 1, 3)
        w = repair_swaps(w.transpose(0, 2, 1)[..., None], change, kset)[..., 0].transpose(0, 2, 1)
    return swap_groups, unstable, xy, w


def normalised_observations(rig: Rig, names: list[str], kp: np.ndarray, min_conf: float):
    """(T, V, K, 3) pixels + confidence -> undistorted normalised xy (T, K, V, 2), weights (T, K, V).

    A keypoint is missing (xy 0, weight 0) where its pixels or confidence are not finite or the
    confidence is below ``min_conf``; views are ``names`` of ``rig``, in that order."""
    T, V, K, _ = kp.shape
    xy = np.zeros((T, K, V, 2))
    w = np.zeros((T, K, V))
    for v, n in enumerate(names):
        px = kp[:, v, :, :2].astype(np.float64)
        c = kp[:, v, :, 2].astype(np.float64)
        ok = np.isfinite(px).all(-1) & np.isfinite(c) & (c >= min_conf)
        und = rig[n].undistort_points(np.where(ok[..., None], px, 0.0), normalized=True)
        xy[:, :, v] = np.where(ok[..., None], und, 0.0)
        w[:, :, v] = np.where(ok, c, 0.0)
    return xy, w


def _check_detections(rig: Rig, detections: dict) -> tuple[list[str], list, KeypointSet]:
    """The views (the rig's cameras with detections, in rig order), their Detections and keypoint set;
    MvcapInputError for no detections, an unknown camera, fewer than 2 views, or views that disagree in
    frame count or keypoint set."""
    if not detections:
        raise MvcapInputError("triangulation: no detections given (expected one set per camera)")
    unknown = [n for n in detections if n not in rig.names]
    if unknown:
        raise MvcapInputError(
            f"triangulation: detections for camera(s) {', '.join(unknown)} that the calibration lacks (it has: {', '.join(rig.names)})"
        )
    names = [n for n in rig.names if n in detections]
    if len(names) < 2:
        raise MvcapInputError(
            f"triangulation: detections for {len(names)} camera(s) ({', '.join(names)}); at least 2 are needed"
        )
    dets = [detections[n] for n in names]
    counts = {n: d.keypoints.shape[0] for n, d in zip(names, dets)}
    if len(set(counts.values())) != 1:
        raise MvcapInputError(
            "triangulation: cameras have different frame counts ("
            + ", ".join(f"{n}: {c}" for n, c in counts.items())
            + "); expected one synced timeline"
        )
    sets = {d.keypoint_set for d in dets}
    if len(sets) != 1:
        raise MvcapInputError(
            f"triangulation: cameras use different keypoint sets ({', '.join(sorted(sets))}); expected one"
        )
    return names, dets, get_keypoint_set(dets[0].keypoint_set)


def _keypoint_quality(res: RobustResult, w: np.ndarray, threshold_px: float) -> np.ndarray:
    """(T, K) quality in [0, 1] of the robust points: mean inlier confidence x exp(-(median inlier error /
    threshold)²) x min(1, inlier views / 3); 0 where invalid. w: (T, K, V) weights; res holds T * K points."""
    T, K, V = w.shape
    errs = res.errors.reshape(T, K, V)
    inl = res.inliers.reshape(T, K, V)
    with np.errstate(invalid="ignore"):
        conf_in = np.where(inl, w, 0.0).sum(-1) / np.maximum(inl.sum(-1), 1)
        med_in = _nanmedian(np.where(inl, errs, np.nan), axis=-1)
    med_in = np.nan_to_num(med_in, nan=threshold_px)
    return np.where(
        res.valid.reshape(T, K),
        conf_in * np.exp(-((med_in / threshold_px) ** 2)) * np.minimum(1.0, inl.sum(-1) / 3.0),
        0.0,
    )


def _pelvis(res: RobustResult, xy: np.ndarray, w: np.ndarray, kset: KeypointSet, solve_points):
    """The pelvis of every frame, before gap filling: ((T, 3) metres, NaN where unknown; (T,) views used;
    (T,) bool frames placed from the trunk).

    The midpoint of the two robust 3D hips; where only one hip is found, the robust triangulation of each
    view's 2D hip midpoint (swap-invariant); where a hip is unseen in every view, :func:`pelvis_from_trunk`.
    xy, w: (T, K, V, 2), (T, K, V) observations; solve_points(xy (N, V, 2), w (N, V)): the robust triangulation."""
    T, K, _ = w.shape
    X = res.points.reshape(T, K, 3)
    li, ri = kset.hip_indices
    valid_k = res.valid.reshape(T, K)
    n_k = res.n_views.reshape(T, K)
    both = valid_k[:, li] & valid_k[:, ri]
    pelvis = np.where(both[:, None], 0.5 * (X[:, li] + X[:, ri]), np.nan)
    views_used = np.where(both, np.minimum(n_k[:, li], n_k[:, ri]), 0)
    if not both.all():
        pr = solve_points(0.5 * (xy[:, li] + xy[:, ri]), np.minimum(w[:, li], w[:, ri]))
        use = ~both & pr.valid
        pelvis[use] = pr.points[use]
        views_used[use] = pr.n_views[use]
    trunk = ~np.isfinite(pelvis).all(-1)
    if trunk.any():  # a hip unseen in every view: place the pelvis from the other hip and the shoulders
        pelvis[trunk] = pelvis_from_trunk(X, valid_k, kset, both)[trunk]
        trunk &= np.isfinite(pelvis).all(-1)
        views_used[trunk] = np.max(np.where(valid_k[trunk][:, [li, ri]], n_k[trunk][:, [li, ri]], 0), axis=1)
    return pelvis, views_used, trunk


def _view_errors(
    cams: list,
    X: np.ndarray,
    valid: np.ndarray,
    w: np.ndarray,
    kp: np.ndarray,
    swap_groups: np.ndarray,
    kset: KeypointSet,
) -> np.ndarray:
    """(T, V) median reprojection error (distorted pixels, the detector's own image) of the valid points
    X (T, K, 3) (valid: (T, K)) over the keypoints each view saw (w (T, K, V) > 0), against its 2D keypoints
    kp (T, V, K, 3) with the swaps undone; NaN where a view saw none."""
    T, K, V = w.shape
    reproj = np.full((T, V), np.nan)
    for v, cam in enumerate(cams):
        ok = (w[:, :, v] > 0) & valid
        if not ok.any():
            continue
        Xs = np.where(ok[..., None], X, 0.0)
        uv = cam.project(Xs)
        raw = repair_swaps(kp[:, v, None, :, :2], swap_groups[:, v, None], kset)[:, 0]
        e = np.linalg.norm(uv - raw, axis=-1)
        e = np.where(ok & (cam.depth(Xs) > 0), e, np.nan)
        has = np.isfinite(e).any(1)
        reproj[has, v] = _nanmedian(e[has], axis=1)
    return reproj


def triangulate_sequence(
    rig: Rig, detections: dict, config: TriangulationConfig = TriangulationConfig()
) -> Triangulation:
    """The triangulation stage: pelvis and keypoints3d for every frame.

    rig: the calibration. detections: {camera name: Detections} (see
    :mod:`mvcap.detect.store`), all with the same frames and keypoint set; views
    are taken in rig order. config: the settings (:class:`TriangulationConfig` documents each).

    The pelvis is the midpoint of the two robustly triangulated hips; in frames
    where only one hip is found, it is triangulated from each view's 2D hip
    midpoint (which a left/right swap cannot move).
    """
    names, dets, kset = _check_detections(rig, detections)
    kp = Observations.from_detections(detections, names).keypoints  # (T, V, K, 3), NaN where a view missed the person
    T, V, K, _ = kp.shape
    cams, Rt, f = camera_arrays(rig, names)
    xy, w = normalised_observations(rig, names, kp, config.min_confidence)

    def solve_points(xy_, w_):  # (N, V, 2), (N, V) -> the robust triangulation of N points
        return triangulate_robust(Rt, f, xy_, w_, config.threshold_px, config.min_views)

    def solve(xy_, w_):  # (t, K, V, 2), (t, K, V) -> the robust triangulation of t * K points
        return solve_points(xy_.reshape(-1, V, 2), w_.reshape(-1, V))

    res = solve(xy, w)
    swap_groups = np.zeros((T, V), np.uint8)
    unstable = np.zeros((T, V), bool)
    if config.fix_swaps and len(kset.flip_pairs):
        swap_groups, unstable, xy, w = _find_swaps(Rt, f, xy, w, kset, config.swap_ratio, solve)
        if swap_groups.any():
            res = solve(xy, w)
    X = res.points.reshape(T, K, 3)
    keypoints3d = np.concatenate([X, _keypoint_quality(res, w, config.threshold_px)[..., None]], -1)
    pelvis, views_used, trunk = _pelvis(res, xy, w, kset, solve_points)
    pvalid = np.isfinite(pelvis).all(-1)
    pelvis, filled = _interpolate_gaps(pelvis, pvalid, config.max_gap)
    flags = np.zeros(T, np.uint8)
    flags[trunk] |= FLAG_PELVIS_FROM_TRUNK
    flags[filled] |= FLAG_INTERPOLATED
    flags[~(pvalid | filled)] |= FLAG_GAP
    flags[swap_groups.any(1)] |= FLAG_SWAP_FIXED
    flags[unstable.any(1)] |= FLAG_SWAP_UNSTABLE
    times = np.asarray(getattr(dets[0], "times", np.arange(T, dtype=np.float64)), np.float64)
    return Triangulation(
        pelvis=pelvis,
        pelvis_valid=pvalid | filled,
        keypoints3d=keypoints3d,
        reproj_error_px=_view_errors(cams, X, res.valid.reshape(T, K), w, kp, swap_groups, kset),
        views_used=views_used.astype(np.int64),
        flags=flags,
        swap_groups=swap_groups,
        camera_names=tuple(names),
        keypoint_set=kset.name,
        frame_times=times,
        settings=asdict(config),
    )
