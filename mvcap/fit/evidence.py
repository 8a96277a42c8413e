"""Which joints were measured and which were guessed (issue 32: unseen joints are reported, not hidden).

A keypoint is *seen* in a frame when it was triangulated there (smpl.npz's ``keypoints3d`` quality > 0:
at least two views agreed on it) and the frame was fitted (``valid``). A keypoint the capture never
gives (never triangulated in any fitted frame: a source without feet) is *not given*, not unseen: it is
listed on its own and left as it was. A given keypoint is *unseen* in a run of at least
:data:`MIN_UNSEEN_FRAMES` consecutive fitted frames without it; shorter gaps are the fit's ordinary
bridging and stay unmarked. An SMPL joint is unseen where every given keypoint that marks it
(:func:`smpl_joint_of`: the keypoint set's names, e.g. ``left_knee`` -> left_knee, ``left_heel`` and
the toes -> left_foot) is unseen.

Where a joint is unseen, its pose came from somewhere else than its own 2D (:func:`pose_source`):
``"estimator"`` (the learned estimate anchored it), ``"prior"`` (the fit's pose prior and smoothness,
from the seen joints around it), ``"mixed"`` (the estimator where its agreement gate accepted it, the
prior where the gate refused it: run.json counts them), or ``"interpolation"`` (frames not fitted at
all, whose parameters are interpolated between fitted ones).

Everything here reads arrays of smpl.npz only (:class:`mvcap.fit.result.SmplResult`'s fields), so the
exports, the report and ``mvcap opensim`` mark the same frames.
"""

from __future__ import annotations

import numpy as np

from mvcap.skeletons import SMPL24

#: the shortest run of fitted frames without a keypoint's 2D in two views that is reported as unseen
#: (5 frames: 1/6 s at 30 fps, 1/12 s at 60 fps; shorter gaps are bridged by the fit's smoothness)
MIN_UNSEEN_FRAMES = 5

POSE_SOURCES = ("estimator", "prior", "mixed", "interpolation")

_PART_TO_JOINT = {
    "hip": "hip",
    "knee": "knee",
    "ankle": "ankle",
    "heel": "foot",
    "big_toe": "foot",
    "small_toe": "foot",
    "foot_index": "foot",
    "shoulder": "shoulder",
    "elbow": "elbow",
    "wrist": "wrist",
    "pinky": "hand",
    "index": "hand",
    "thumb": "hand",
}
_HEAD_WORDS = ("nose", "eye", "ear", "mouth", "head")


def smpl_joint_of(keypoint: str) -> str | None:
    """The SMPL joint (SMPL24 name) a keypoint name marks, or None: ``left_knee`` -> ``left_knee``, ``right_heel`` /
    ``right_big_toe`` / ``right_foot_index`` -> ``right_foot``, ``left_pinky`` -> ``left_hand``, the face's and
    ``head_top`` -> ``head``, ``neck`` / ``upper_neck`` -> ``neck``, ``mid_hip`` -> ``pelvis``."""
    for side in ("left", "right"):
        if keypoint.startswith(side + "_"):
            part = _PART_TO_JOINT.get(keypoint[len(side) + 1 :])
            if part is not None:
                return f"{side}_{part}"
    if keypoint in ("neck", "upper_neck"):
        return "neck"
    if keypoint == "mid_hip":
        return "pelvis"
    if any(w in keypoint for w in _HEAD_WORDS):
        return "head"
    return None


def marking_matrix(keypoint_names) -> np.ndarray:
    """(K, 24) bool: keypoint k marks SMPL joint j (:func:`smpl_joint_of`)."""
    out = np.zeros((len(keypoint_names), len(SMPL24.names)), bool)
    for k, name in enumerate(keypoint_names):
        j = smpl_joint_of(str(name))
        if j is not None:
            out[k, SMPL24.names.index(j)] = True
    return out


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True in the (T,) bool ``mask``."""
    d = np.diff(np.concatenate([[0], np.asarray(mask, bool).astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def long_runs(mask: np.ndarray, min_frames: int = MIN_UNSEEN_FRAMES) -> np.ndarray:
    """(T, ...) bool: ``mask`` kept only in its runs along time (axis 0) of at least ``min_frames`` frames."""
    mask = np.asarray(mask, bool)
    flat = mask.reshape(len(mask), -1)
    out = np.zeros_like(flat)
    for c in range(flat.shape[1]):
        for s, e in runs(flat[:, c]):
            if e - s >= min_frames:
                out[s:e, c] = True
    return out.reshape(mask.shape)


def keypoint_seen(keypoints3d: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, K) bool: triangulated (quality > 0 in ``keypoints3d`` (T, K, 4)) in a fitted frame (``valid`` (T,))."""
    q = np.nan_to_num(np.asarray(keypoints3d, np.float64)[..., 3], nan=0.0)
    return (q > 0) & np.asarray(valid, bool)[:, None]


def unseen_keypoints(keypoints3d: np.ndarray, valid: np.ndarray, min_frames: int = MIN_UNSEEN_FRAMES) -> np.ndarray:
    """(T, K) bool: a given keypoint without 2D in two views for a run of at least ``min_frames`` fitted frames
    (see the module text); False for keypoints the capture never gives and on frames not fitted."""
    seen = keypoint_seen(keypoints3d, valid)
    given = seen.any(0)
    return long_runs(~seen & np.asarray(valid, bool)[:, None] & given[None], min_frames)


def unseen_joints(unseen: np.ndarray, keypoints3d: np.ndarray, valid: np.ndarray, keypoint_names) -> np.ndarray:
    """(T, 24) bool: the SMPL joints all of whose given marking keypoints are ``unseen`` ((T, K), :func:`unseen_keypoints`)."""
    mark = (
        marking_matrix(keypoint_names) & keypoint_seen(keypoints3d, valid).any(0)[:, None]
    )  # (K, 24), given keypoints only
    has = mark.any(0)
    hidden_all = ~(mark[None] & ~np.asarray(unseen, bool)[..., None]).any(1)  # no marking keypoint left seen
    return hidden_all & has[None]


def joint_evidence(keypoints3d: np.ndarray, valid: np.ndarray, keypoint_names) -> np.ndarray:
    """(T, 24) float32, smpl.npz's ``joint_evidence``: per frame, the mean triangulation quality (in (0, 1]) of the
    keypoints that mark each SMPL joint (:func:`smpl_joint_of`) and were triangulated in that frame; NaN where a
    joint's given marking keypoints were all not triangulated (unseen, however briefly) and on frames not fitted.
    Joints that no given keypoint of the set marks (the spine, the collars; the feet of COCO-17) take the mean
    over the frame's triangulated keypoints (NaN where there are none)."""
    kp = np.asarray(keypoints3d, np.float64)
    seen = keypoint_seen(kp, valid)
    q = np.where(seen, np.nan_to_num(kp[..., 3]), np.nan)  # (T, K)
    mark = marking_matrix(keypoint_names) & seen.any(0)[:, None]
    T = len(kp)
    with np.errstate(invalid="ignore", divide="ignore"):
        frame = np.where(seen.any(1), np.nansum(np.nan_to_num(q), 1) / np.maximum(seen.sum(1), 1), np.nan)
        out = np.empty((T, mark.shape[1]))
        for j in range(mark.shape[1]):
            ks = np.flatnonzero(mark[:, j])
            if not len(ks):
                out[:, j] = frame
            else:
                n = seen[:, ks].sum(1)
                out[:, j] = np.where(n > 0, np.nansum(np.nan_to_num(q[:, ks]), 1) / np.maximum(n, 1), np.nan)
    return out.astype(np.float32)


def pose_source(fit_record: dict | None) -> tuple[str, str]:
    """(source, why) of the pose of unseen joints, from run.json's fit stage record (``init``, ``fitted``,
    ``estimator_gate``). source is one of :data:`POSE_SOURCES` but "interpolation"."""
    rec = fit_record or {}
    if rec.get("init") != "estimator":
        return "prior", "the fit's pose prior and smoothness, from the seen joints around them; no estimator"
    if rec.get("fitted") is False:
        return "estimator", "the learned estimator's pose (--estimator-only: no fit)"
    gate = rec.get("estimator_gate")
    if not isinstance(gate, dict) or "joint_frames_gated" not in gate:
        return "estimator", "anchored by the learned estimator's pose"
    weak, gated = int(gate.get("joint_frames_weak") or 0), int(gate.get("joint_frames_gated") or 0)
    if gated == 0:
        return "estimator", "anchored by the learned estimator's pose (its agreement gate accepted it)"
    if gated >= weak:
        return (
            "prior",
            "the fit's pose prior and smoothness: the estimator's pose disagreed with the seen keypoints and was refused",
        )
    return "mixed", (
        f"the estimator where its agreement gate accepted it, the fit's prior where the gate refused it "
        f"({gated} of {weak} weak joint-frames refused; run.json's fit estimator_gate)"
    )


def _ranges(mask: np.ndarray, times: np.ndarray, fps: float) -> list[dict]:
    return [
        {
            "frames": [s, e - 1],
            "start_s": round(float(times[s]), 6),
            "end_s": round(float(times[e - 1]), 6),
            "n_frames": e - s,
            "duration_s": round((e - s) / fps, 6),
        }
        for s, e in runs(mask)
    ]


def unseen_record(
    result, fit_record: dict | None = None, marker_names=None, min_frames: int = MIN_UNSEEN_FRAMES
) -> dict:
    """quality.json's ``unseen`` section for a :class:`~mvcap.fit.result.SmplResult` (see README, quality.json).

    ``joints``: one entry per unseen SMPL joint (``joint``, ``keypoints`` that mark it, ``ranges``: frames
    [first, last] 0-based and inclusive, start_s / end_s (frame times), n_frames, duration_s; ``frames_total``,
    ``pose_source``); ``keypoints``: the same per keypoint; ``not_given``: keypoints never triangulated;
    ``not_fitted``: runs of >= ``min_frames`` frames not fitted (pose from interpolation). ``marker_names``: (K,)
    the exports' names of the keypoints (keypoints.trc / .c3d), given per keypoint as ``marker``; None: left out."""
    kp3d, valid, names = result.keypoints3d, np.asarray(result.valid, bool), [str(n) for n in result.keypoint_names]
    times, fps = np.asarray(result.frame_times, np.float64), float(result.mocap_framerate)
    unseen = unseen_keypoints(kp3d, valid, min_frames)
    joints = unseen_joints(unseen, kp3d, valid, names)
    source, why = pose_source(fit_record)
    mark = marking_matrix(names)
    given = keypoint_seen(kp3d, valid).any(0)
    out_j = [
        {
            "joint": SMPL24.names[j],
            "keypoints": [names[k] for k in np.flatnonzero(mark[:, j] & given)],
            "ranges": _ranges(joints[:, j], times, fps),
            "frames_total": int(joints[:, j].sum()),
            "pose_source": source,
        }
        for j in range(joints.shape[1])
        if joints[:, j].any()
    ]
    out_k = [
        {
            "keypoint": names[k],
            **({} if marker_names is None else {"marker": str(marker_names[k])}),
            "joint": smpl_joint_of(names[k]),
            "ranges": _ranges(unseen[:, k], times, fps),
            "frames_total": int(unseen[:, k].sum()),
        }
        for k in range(unseen.shape[1])
        if unseen[:, k].any()
    ]
    not_fitted = [dict(r, pose_source="interpolation") for r in _ranges(long_runs(~valid, min_frames), times, fps)]
    return {
        "min_frames": int(min_frames),
        "pose_source": source,
        "pose_source_detail": why,
        "joints": out_j,
        "keypoints": out_k,
        "not_given": [names[k] for k in np.flatnonzero(~given)],
        "not_fitted": not_fitted,
    }


def unseen_warnings(record: dict) -> list[str]:
    """One warning per set of joints unseen in the same frames, e.g. "left knee, left ankle, left foot unseen in
    frames 20–79 (1.00 s): pose from prior (...)"."""
    groups: dict[tuple, list[str]] = {}
    for j in record.get("joints", []):
        groups.setdefault(tuple(tuple(r["frames"]) for r in j["ranges"]), []).append(j)
    out = []
    for _, js in groups.items():
        ranges = js[0]["ranges"]
        where = ", ".join(f"{r['frames'][0]}–{r['frames'][1]} ({r['duration_s']:.2f} s)" for r in ranges[:4])
        if len(ranges) > 4:
            where += f" and {len(ranges) - 4} more range(s)"
        who = ", ".join(j["joint"].replace("_", " ") for j in js)
        source = {"mixed": "the estimator or the prior"}.get(record["pose_source"], record["pose_source"])
        out.append(
            f"{who} unseen (no 2D in two views) in frames {where}: pose from {source} "
            f"({record['pose_source_detail']}); quality.json's 'unseen' lists them, and the exports mark them as missing"
        )
    return out
