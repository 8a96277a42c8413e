"""Pose accuracy metrics: MPJPE, PA-MPJPE, PCK, AUC and PVE.

All inputs are in metres; errors are returned in metres (callers print mm).
Arrays are (T, J, 3): frames, joints, xyz. A joint missing on either side
(NaN) is left out of every mean.
"""

from __future__ import annotations

import numpy as np

from mvcap.rotations import apply_similarity, procrustes

PCK_THRESHOLD_M = 0.150
AUC_THRESHOLDS_M = np.arange(0, 151, 5) / 1000.0  # 0..150 mm in 5 mm steps (MPI-INF-3DHP)


def joint_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(T, J) Euclidean distance per frame and joint, NaN where either side is NaN."""
    return np.linalg.norm(np.asarray(pred, float) - np.asarray(gt, float), axis=-1)


def root_aligned(pred: np.ndarray, gt: np.ndarray, root: int = 0) -> np.ndarray:
    """pred moved per frame so that its ``root`` joint (SMPL's pelvis) lies on gt's: the MPJPE of Human3.6M's
    protocol 1 and of the Shin & Halilaj paper is the joint error after this alignment."""
    pred = np.asarray(pred, float)
    return pred - pred[:, root : root + 1] + np.asarray(gt, float)[:, root : root + 1]


def pa_aligned(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """pred aligned to gt per frame by a similarity Procrustes over the joints seen."""
    pred = np.asarray(pred, float)
    gt = np.asarray(gt, float)
    ok = np.isfinite(pred).all(-1) & np.isfinite(gt).all(-1)
    s, R, t = procrustes(
        np.where(ok[..., None], pred, 0), np.where(ok[..., None], gt, 0), scale=True, weights=ok.astype(float)
    )
    return apply_similarity(pred, s, R, t)


def pck(errors: np.ndarray, threshold: float = PCK_THRESHOLD_M) -> float:
    """Fraction of finite errors at or below ``threshold`` metres."""
    e = errors[np.isfinite(errors)]
    return float((e <= threshold).mean()) if e.size else float("nan")


def auc(errors: np.ndarray, thresholds: np.ndarray = AUC_THRESHOLDS_M) -> float:
    """Mean PCK over ``thresholds`` (area under the PCK curve, normalised to [0, 1])."""
    return float(np.mean([pck(errors, t) for t in thresholds]))


def evaluate_joints(pred: np.ndarray, gt: np.ndarray) -> dict:
    """Every joint metric, overall, per joint and per frame (metres; PCK/AUC in [0, 1])."""
    err = joint_errors(pred, gt)
    pa_err = joint_errors(pa_aligned(pred, gt), gt)
    with np.errstate(invalid="ignore"):
        return {
            "mpjpe": float(np.nanmean(err)),
            "pa_mpjpe": float(np.nanmean(pa_err)),
            "pck150": pck(err),
            "auc": auc(err),
            "per_joint": {
                "mpjpe": np.nanmean(err, 0),
                "pa_mpjpe": np.nanmean(pa_err, 0),
                "pck150": np.array([pck(err[:, j]) for j in range(err.shape[1])]),
            },
            "per_frame": {"mpjpe": np.nanmean(err, 1), "pa_mpjpe": np.nanmean(pa_err, 1)},
        }


def pve(pred_vertices: np.ndarray, gt_vertices: np.ndarray) -> float:
    """Mean per-vertex error (metres) over (T, N, 3) meshes of the same topology."""
    return float(np.nanmean(joint_errors(pred_vertices, gt_vertices)))
