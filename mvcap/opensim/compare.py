"""Joint angles against ground truth in OpenSim's coordinates (issue 28): ``mvcap eval``'s OpenSim section.

A run's ``opensim/joint_angles.mot`` is compared with the true angles that ``mvcap synth`` writes
(``gt_joint_angles.mot``: the true body's markers through the same scaling and IK). Rows are paired by time
(nearest within half a row interval of the prediction; IK leaves out the frames it had no markers for, so
either side may lack rows). The pelvis translations (metres) are left out; every other coordinate is an angle
in degrees.
"""

from __future__ import annotations

import os

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.export.mot import Storage, read_storage
from mvcap.io.timeline import nearest_index
from mvcap.opensim.workflow import MAIN_COORDINATES

#: the pelvis translations (metres), not angles
TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")

#: fewer paired rows than this and the comparison says nothing
MIN_PAIRED_ROWS = 2


def paired_rows(pred: Storage, gt: Storage) -> tuple[np.ndarray, np.ndarray]:
    """(ip, ig) row indices of pred and gt at the same time (within half of pred's median row interval)."""
    tp, tg = np.asarray(pred.time, float), np.asarray(gt.time, float)
    if tp.size == 0 or tg.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    step = float(np.median(np.diff(tp))) if tp.size > 1 else float("inf")
    j = nearest_index(tg, tp)
    ok = np.abs(tg[j] - tp) <= 0.5 * step + 1e-9
    return np.flatnonzero(ok), j[ok]


def coordinate_errors(pred: Storage, gt: Storage) -> dict:
    """RMSE (degrees) of every rotational coordinate the two share, and its medians.

    Returns ``{"rows_compared", "rmse_deg": {coordinate: float}, "median_rmse_deg", "median_rmse_main_deg",
    "main_coordinates"}`` (the main ones: :data:`MAIN_COORDINATES`). MvcapInputError when either is not in degrees,
    they share no rotational coordinate, or fewer than :data:`MIN_PAIRED_ROWS` rows meet in time.
    """
    for name, s in (("the prediction", pred), ("the ground truth", gt)):
        if not s.in_degrees:
            raise MvcapInputError(f"{name}'s joint angles are not in degrees (inDegrees=no); expected IK's .mot")
    shared = [c for c in pred.labels if c in gt.labels and c not in TRANSLATIONS]
    if not shared:
        raise MvcapInputError("the two joint-angle files share no rotational coordinate (different OpenSim models?)")
    ip, ig = paired_rows(pred, gt)
    if ip.size < MIN_PAIRED_ROWS:
        raise MvcapInputError(
            f"only {ip.size} rows of the joint angles meet the ground truth's in time (prediction "
            f"{pred.time[:1].tolist()}..{pred.time[-1:].tolist()} s, truth {gt.time[:1].tolist()}..{gt.time[-1:].tolist()} s): "
            "are they of the same capture?"
        )
    rmse = {c: float(np.sqrt(np.mean((pred.column(c)[ip] - gt.column(c)[ig]) ** 2))) for c in shared}
    main = [rmse[c] for c in MAIN_COORDINATES if c in rmse]
    return {
        "rows_compared": int(ip.size),
        "rmse_deg": rmse,
        "median_rmse_deg": float(np.median(list(rmse.values()))),
        "median_rmse_main_deg": float(np.median(main)) if main else None,
        "main_coordinates": [c for c in MAIN_COORDINATES if c in rmse],
    }


def compare_angle_files(pred_mot: str | os.PathLike, gt_mot: str | os.PathLike) -> dict:
    """:func:`coordinate_errors` of two .mot files, with their paths."""
    report = coordinate_errors(read_storage(pred_mot), read_storage(gt_mot))
    return {"pred": str(pred_mot), "gt": str(gt_mot), **report}
