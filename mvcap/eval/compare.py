"""Compare a result with ground truth: frame matching and every metric in one report.

Both sides are :class:`~mvcap.export.smpl_npz.SmplResult` (smpl.npz files).
Frames are paired by time (nearest within half a frame of the prediction's
rate); frames invalid on either side are left out.
"""

from __future__ import annotations

import numpy as np

from mvcap.skeletons import SMPL24
from mvcap.errors import MvcapInputError
from mvcap.eval.angles import angle_errors
from mvcap.eval.metrics import evaluate_joints, pve
from mvcap.fit.result import SmplResult
from mvcap.io.timeline import nearest_index


def match_frames(pred: SmplResult, gt: SmplResult) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (pred_idx, gt_idx) of frames within half a prediction frame in time, both valid."""
    tp, tg = np.asarray(pred.frame_times), np.asarray(gt.frame_times)
    if not len(tp) or not len(tg):
        raise MvcapInputError("eval: a side has no frames")
    best = nearest_index(tg, tp)
    tol = 0.5 / max(pred.mocap_framerate, 1e-9)
    ok = (np.abs(tg[best] - tp) <= tol + 1e-9) & pred.valid & gt.valid[best]
    if not ok.any():
        raise MvcapInputError(
            f"eval: no frame of the prediction ({tp[0]:.3f}-{tp[-1]:.3f} s) lies within {tol * 1000:.0f} ms of a valid "
            f"ground-truth frame ({tg[0]:.3f}-{tg[-1]:.3f} s); are these the same capture?"
        )
    return np.flatnonzero(ok), best[ok]


def compare(pred: SmplResult, gt: SmplResult, body_model=None) -> dict:
    """Every metric: joints (MPJPE, PA-MPJPE, PCK@150 mm, AUC, per joint and frame),
    PVE when ``body_model`` (a BodyModel) can pose both sides, and joint-angle errors.
    Distances in metres, angles in degrees."""
    ip, ig = match_frames(pred, gt)
    m = evaluate_joints(pred.joints[ip], gt.joints[ig])
    report = {
        "frames_compared": int(len(ip)),
        "frames_pred": int(pred.n_frames),
        "frames_gt": int(gt.n_frames),
        "mpjpe_m": m["mpjpe"],
        "pa_mpjpe_m": m["pa_mpjpe"],
        "pck150": m["pck150"],
        "auc_0_150mm": m["auc"],
        "per_joint": {
            n: {"mpjpe_m": float(a), "pa_mpjpe_m": float(b), "pck150": float(c)}
            for n, a, b, c in zip(
                SMPL24.names, m["per_joint"]["mpjpe"], m["per_joint"]["pa_mpjpe"], m["per_joint"]["pck150"]
            )
        },
        "per_frame": {
            "time_s": pred.frame_times[ip].tolist(),
            "mpjpe_m": m["per_frame"]["mpjpe"].tolist(),
            "pa_mpjpe_m": m["per_frame"]["pa_mpjpe"].tolist(),
        },
        "joint_angle_error_deg": angle_errors(pred.poses[ip], gt.poses[ig]),
        "pve_m": None,
    }
    if body_model is not None:
        report["pve_m"] = pve(_vertices(body_model, pred, ip), _vertices(body_model, gt, ig))
    return report


def _vertices(model, r: SmplResult, idx: np.ndarray) -> np.ndarray:
    return model.posed_vertices(r.global_orient[idx], r.body_pose[idx], r.betas[: model.num_betas], r.trans[idx])
