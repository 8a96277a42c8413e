"""``mvcap calib refine``: bundle adjustment of an existing rig on a finished run's 2D keypoints.

The frames are split in time: the first ``1 - holdout`` share is adjusted on,
the rest is held out. On the fit frames the person is triangulated with the
original rig (left/right swaps undone as the run did), and the cameras (and,
if asked, their focal lengths / principal points / first two distortion terms)
are refined together with every 3D keypoint, weighting each 2D keypoint by its
confidence under a robust loss. The result is then moved by the similarity
that best maps its camera centres onto the original ones, so the world frame
and the scale of the original calibration are kept. The held-out frames are
triangulated with both rigs and their reprojection errors compared.

Refining corrects a rig that is nearly right. A correction that moves a camera's
centre by more than ``max_move_m`` (5 cm) or turns it by more than ``max_turn_deg``
(2°) is refused, nothing written: the detections then come from another rig (or
the rig is far off) and a lower error says only that the new cameras fit them.
The CLI's ``--max-move`` / ``--max-turn`` raise the bound for a rig known to be
off by more.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvcap.calib.bundle import BundleSettings, bundle_adjust
from mvcap.calib.camera import Rig
from mvcap.skeletons import get_keypoint_set
from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.rotations import procrustes, rotation_angle_deg
from mvcap.geometry.observations import Observations
from mvcap.geometry.triangulation import TriangulationConfig, triangulate_sequence
from mvcap.selfcal.common import (
    check_motion,
    keypoint_observations,
    motion_extent,
    per_camera_median,
    rig_like,
    transform_rig,
)


# The keypoints refine adjusts on by default: the body's joints, whose 2D detections agree best across views
# (face and finger landmarks carry view-dependent biases that a bundle adjustment would fold into the cameras).
BODY_KEYPOINTS = tuple(
    f"{s}_{p}"
    for s in ("left", "right")
    for p in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle", "heel", "foot_index")
)


def rig_from_run(run: str | Path) -> Rig:
    """The calibration a run used, as recorded in RUN/run.json."""
    p = Path(run) / "run.json"
    if not p.is_file():
        raise MvcapInputError(f"{run}: no run.json (expected the output folder of 'mvcap run' or 'mvcap detect')")
    try:
        rec = json.loads(p.read_text())["calibration"]
    except (json.JSONDecodeError, KeyError) as e:
        raise MvcapInputError(f"{p}: no calibration recorded ({e}); run 'mvcap run' or 'mvcap detect' again") from None
    return Rig.from_record(rec, str(run))


@dataclass(frozen=True)
class RefineResult:
    """rig: refined; fit_frames, held_frames: frame indices; before/after: camera -> median held-out
    reprojection error (px); median_before/after: over all held-out views and frames;
    motion_m: extent of the pelvis path on the fit frames; moves: camera -> (centre shift m, rotation °)."""

    rig: Rig
    fit_frames: tuple[int, int]
    held_frames: tuple[int, int]
    before: dict
    after: dict
    median_before: float
    median_after: float
    fit_before_px: float
    fit_after_px: float
    motion_m: float
    moves: dict
    observations: int

    def summary(self) -> dict:
        drop = (
            None
            if not np.isfinite(self.median_before) or self.median_before == 0
            else 1 - self.median_after / self.median_before
        )
        return {
            "cameras": self.rig.names,
            "fit_frames": list(self.fit_frames),
            "held_out_frames": list(self.held_frames),
            "held_out_median_px": {"before": self.median_before, "after": self.median_after, "drop": drop},
            "held_out_per_camera_px": {n: {"before": self.before[n], "after": self.after[n]} for n in self.rig.names},
            "fit_median_px": {"before": self.fit_before_px, "after": self.fit_after_px},
            "motion_m": self.motion_m,
            "observations": self.observations,
            "moves": {n: {"centre_m": m[0], "rotation_deg": m[1]} for n, m in self.moves.items()},
        }


def _slice(d: Detections, a: int, b: int) -> Detections:
    return Detections(
        d.camera, d.keypoints[a:b], d.box[a:b], d.present[a:b], d.keypoint_set, d.times[a:b], d.person_score[a:b]
    )


def _median(e: np.ndarray) -> float:
    e = e[np.isfinite(e)]
    return float(np.median(e)) if len(e) else float("nan")


@dataclass(frozen=True)
class RefineSettings:
    """Settings of :func:`refine_rig` (``mvcap calib refine``'s flag in brackets).

    intrinsics: also refined: "none", "focal" (fx, fy) or "all" (fx, fy, cx, cy, k1, k2) (--refine-intrinsics).
    holdout: share of frames, at the end, kept out of the adjustment (0 <= holdout < 1; 0 = evaluate on the
      fit frames) (--holdout). min_confidence: 2D keypoints below it are not used (--min-confidence).
    outlier_px: observations farther than this (pixels) from the original rig's triangulation are left out.
    min_motion_m: refuse when the pelvis moves less (metres) (--min-motion).
    loss, f_scale_px: the bundle adjustment's robust loss and its scale (pixels).
    threshold_px: the triangulation's inlier threshold (pixels).
    keypoints: names of the keypoints to adjust on (default: the body's joints of the set; None: all) (--joints).
    max_move_m, max_turn_deg: the largest correction of a camera's centre (metres) and rotation (degrees)
      accepted; a larger one raises MvcapInputError (see the module docstring) (--max-move, --max-turn).
    """

    intrinsics: str = "none"
    holdout: float = 0.5
    min_confidence: float = 0.5
    outlier_px: float = 30.0
    min_motion_m: float = 0.25
    loss: str = "soft_l1"
    f_scale_px: float = 3.0
    threshold_px: float = 20.0
    keypoints: tuple[str, ...] | None = BODY_KEYPOINTS
    max_move_m: float = 0.05
    max_turn_deg: float = 2.0


def _check_inputs(rig: Rig, detections: dict[str, Detections], settings: RefineSettings) -> tuple[list[str], int, int]:
    """The rig's cameras with detections, the frame count T and the fit frames n_fit (the first ``1 - holdout``
    share); raises MvcapInputError for fewer than 2 such cameras, a bad holdout or min_confidence, or fewer than
    10 fit frames."""
    names = [n for n in rig.names if n in detections]
    if len(names) < 2:
        raise MvcapInputError(
            f"refine needs detections of at least 2 cameras of the rig (found {len(names)}: {', '.join(names) or 'none'}); "
            f"expected RUN/detections/CAM.npz for the cameras {', '.join(rig.names[:12])} (from 'mvcap run' or 'mvcap detect')"
        )
    holdout = settings.holdout
    if not 0 <= holdout < 1:
        raise MvcapInputError(f"--holdout {holdout}: expected a share in [0, 1)")
    if not 0 <= settings.min_confidence <= 1:
        raise MvcapInputError(f"--min-confidence {settings.min_confidence:g}: expected a detector confidence in [0, 1]")
    T = detections[names[0]].n_frames
    n_fit = int(round(T * (1 - holdout)))
    if n_fit < 10:
        raise MvcapInputError(
            f"refine: {n_fit} frames to adjust on (of {T}); expected at least 10: use a longer run or a smaller --holdout"
        )
    return names, T, n_fit


def _keypoint_mask(kset, keypoints: tuple[str, ...] | None) -> np.ndarray | None:
    """(K,) bool: the keypoints of ``kset`` to adjust on (None: all); BODY_KEYPOINTS keeps those the set has,
    other names must all be in the set (MvcapInputError naming the unknown ones and the set's names)."""
    if keypoints is None:
        return None
    keypoints = tuple(k for k in keypoints if k in kset.names) if keypoints is BODY_KEYPOINTS else keypoints
    unknown = [k for k in keypoints if k not in kset.names]
    if unknown:
        names = ", ".join(kset.names)
        raise MvcapInputError(
            f"--joints: {', '.join(k[:40] for k in unknown[:5])} not in the run's keypoint set {kset.name}; "
            f"give body, all, or names of that set separated by commas ({names[:300]}{' ...' if len(names) > 300 else ''})"
        )
    return np.isin(np.arange(len(kset)), [kset.names.index(k) for k in keypoints])


def _fit_observations(rig: Rig, fit: dict[str, Detections], names: list[str], tri, settings: RefineSettings):
    """The bundle adjustment's input on the fit frames: (observations, (P, 3) starting points in metres).

    tri: the original rig's triangulation of ``fit``; each view's 2D keypoints (T, V, K, 3) get its left/right
    swaps undone, the keypoints to adjust on are kept, and observations farther than ``outlier_px`` (pixels)
    from the triangulation under the original rig (wrong person, unrepaired swaps) are left out. Raises
    MvcapInputError when fewer than 50 observations, or fewer than 20 in a camera, are left."""
    kset = get_keypoint_set(tri.keypoint_set)
    kp = Observations.from_detections(fit, names).weighted()  # (T, V, K, 3)
    perm = kset.flip_permutation
    for v in range(len(names)):  # undo the left/right swaps the triangulation found
        sw = tri.swapped[:, v]
        if sw.any():
            kp[sw, v] = kp[sw, v][:, perm]
    X = tri.keypoints3d[..., :3]
    ok = np.isfinite(X).all(-1) & (tri.keypoints3d[..., 3] > 0)
    chosen = _keypoint_mask(kset, settings.keypoints)
    if chosen is not None:
        ok &= chosen[None]
    obs, tk = keypoint_observations(kp, ok, settings.min_confidence)
    pts = X[tk[:, 0], tk[:, 1]]
    # leave out gross outliers (wrong person, unrepaired swaps) by their error under the original rig
    err0 = np.full(len(obs), np.inf)
    for v, cam in enumerate(rig):
        m = obs.camera == v
        err0[m] = np.linalg.norm(cam.project(pts[obs.frame[m]]) - obs.uv[m], axis=1)
    obs = obs.subset(err0 < settings.outlier_px)
    if len(obs) < 50:
        raise MvcapInputError(
            f"refine: only {len(obs)} keypoint observations agree with the rig within {settings.outlier_px:g} px; the calibration may be far off or the detections unusable"
        )
    per_view = np.bincount(obs.camera, minlength=len(names))
    if (per_view < 20).any():
        few = [n for n, c in zip(names, per_view) if c < 20]
        raise MvcapInputError(
            f"refine: camera(s) {', '.join(few)} have fewer than 20 usable keypoints in the fit frames; they cannot be refined"
        )
    return obs, pts


def _check_moves(moves: dict, settings: RefineSettings, fit_median_px: float) -> None:
    """Refuse (MvcapInputError, nothing written) a correction beyond the bound: moves is camera -> (centre
    shift m, rotation °); fit_median_px, the fit frames' median error before the adjustment (pixels)."""
    max_move_m, max_turn_deg = settings.max_move_m, settings.max_turn_deg
    far = {n: m for n, m in moves.items() if m[0] > max_move_m or m[1] > max_turn_deg}
    if far:
        raise MvcapInputError(
            "calib refine: refused, nothing written: the correction would move "
            + ", ".join(f"{n} by {100 * m[0]:.1f} cm and {m[1]:.1f}°" for n, m in list(far.items())[:6])
            + (f" and {len(far) - 6} more camera(s)" if len(far) > 6 else "")
            + f", more than the {100 * max_move_m:g} cm / {max_turn_deg:g}° a refinement of a nearly right rig makes "
            f"(fit-frame median error {fit_median_px:.1f} px before). The run's detections may come from "
            "another rig, or the calibration is far off: calibrate again ('mvcap calib extrinsics' or 'calib from-person'); "
            "if you know the rig moved that much, pass --max-move M and --max-turn DEG above those amounts"
        )


def refine_rig(
    rig: Rig, detections: dict[str, Detections], settings: RefineSettings = RefineSettings()
) -> RefineResult:
    """Refine ``rig`` on the detections (see the module docstring and :class:`RefineSettings`).

    detections: camera name -> Detections (T frames) of the rig's cameras. Returns a :class:`RefineResult`:
    the refined rig in the original world frame and scale, and the held-out errors (pixels) before and after.
    """
    names, T, n_fit = _check_inputs(rig, detections, settings)
    rig = rig.subset(names)
    tri_config = TriangulationConfig(threshold_px=settings.threshold_px, min_confidence=settings.min_confidence)
    fit = {n: _slice(detections[n], 0, n_fit) for n in names}
    tri = triangulate_sequence(rig, fit, tri_config)
    extent = motion_extent(tri.pelvis)
    check_motion(extent, settings.min_motion_m, n_fit, "calib refine")
    obs, pts = _fit_observations(rig, fit, names, tri, settings)
    bundle = BundleSettings(
        intrinsics=settings.intrinsics, loss=settings.loss, f_scale_px=settings.f_scale_px, max_nfev=60
    )
    res = bundle_adjust(list(rig), pts, np.zeros((1, 3)), obs, fixed_cameras=(0,), settings=bundle)
    # keep the original world frame and scale: the similarity mapping new centres onto old ones
    c_new = np.stack([c.center for c in res.cameras])
    c_old = np.stack([c.center for c in rig])
    s, R, t = procrustes(c_new, c_old, scale=True)
    cams = transform_rig(list(res.cameras), float(s), R, t)
    refined = rig_like(rig, cams, f"refined on {len(obs)} keypoints of frames 0-{n_fit - 1} by 'mvcap calib refine'")
    moves = {
        c.name: (float(np.linalg.norm(c.center - o.center)), rotation_angle_deg(c.R, o.R)) for c, o in zip(cams, rig)
    }
    _check_moves(moves, settings, float(np.median(res.errors0_px)))
    # held-out evaluation
    if n_fit < T:
        a, b = n_fit, T
    else:
        a, b = 0, T
    held = {n: _slice(detections[n], a, b) for n in names}
    e_before = triangulate_sequence(rig, held, tri_config).reproj_error_px
    e_after = triangulate_sequence(refined, held, tri_config).reproj_error_px
    return RefineResult(
        refined,
        (0, n_fit),
        (a, b),
        per_camera_median(e_before, names),
        per_camera_median(e_after, names),
        _median(e_before),
        _median(e_after),
        float(np.median(res.errors0_px)),
        float(np.median(res.errors_px)),
        extent,
        moves,
        len(obs),
    )
