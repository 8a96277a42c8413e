"""A gait analysis against a synthetic walk's truth (``mvcap synth --motion walk``: gt_gait.npz, gt_events.csv,
gt_smpl.npz), for ``mvcap eval``.

* events: each true event inside the run's timeline (after its first frame, before its last) is paired with the run's nearest event of the same foot and kind within
  :data:`MATCH_S`; errors are run minus truth in frames of the run (signed; the median and 95th percentile of their
  absolute values are reported), unpaired ones are counted as missed (truth) or extra (run);
* parameters: the truth's are the same definitions (:mod:`mvcap.gait.cycles`) on the true contact points, true
  events and true pelvis; the error of each is the run's mean minus the truth's, over both sides;
* feet on the floor: over the frames where the truth has a contact point on the floor, that point's fitted height
  above the true floor (median of its absolute value) and its fitted speed along the floor (median; a still
  stance foot has 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.gait.cycles import PARAMETERS, Kinematics, find_cycles, summarise, trial_rates

#: a run's event further than this from a true one (seconds) is not its estimate
MATCH_S = 0.15


def read_events(path: Path) -> list[tuple[float, str, str]]:
    """[(time_s, side, kind), ...] of an events.csv (``time_s,frame,side,event``)."""
    lines = Path(path).read_text(encoding="utf-8").split()
    if not lines or lines[0] != "time_s,frame,side,event":
        raise MvcapInputError(f"{path}: expected the header 'time_s,frame,side,event'")
    out = []
    for i, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != 4:
            raise MvcapInputError(f"{path}: line {i}: expected 4 cells, got {len(cells)}")
        out.append((float(cells[0]), cells[2], cells[3]))
    return out


def score_events(pred: list, truth: list, fps: float) -> dict:
    """{"<kind>": {median_abs_frames, p95_abs_frames, mean_frames, paired, missed, extra, errors_frames}} for
    heel_strike and toe_off; ``pred`` and ``truth`` are [(time_s, side, kind), ...]."""
    out = {}
    for kind in ("heel_strike", "toe_off"):
        errors, used = [], set()
        for t, side, k in truth:
            if k != kind:
                continue
            cands = [(abs(p - t), i) for i, (p, s, kk) in enumerate(pred) if s == side and kk == kind and i not in used]
            best = min(cands, default=None)
            if best is not None and best[0] <= MATCH_S:
                used.add(best[1])
                errors.append((pred[best[1]][0] - t) * fps)
        e = np.abs(np.array(errors))
        n_true = sum(1 for _, _, k in truth if k == kind)
        n_pred = sum(1 for _, _, k in pred if k == kind)
        out[kind] = {
            "median_abs_frames": float(np.median(e)) if len(e) else None,
            "p95_abs_frames": float(np.percentile(e, 95)) if len(e) else None,
            "mean_frames": float(np.mean(errors)) if errors else None,
            "paired": len(errors),
            "missed": n_true - len(errors),
            "extra": n_pred - len(errors),
            "errors_frames": [round(float(x), 3) for x in errors],
        }
    return out


def true_parameters(gt_gait: dict, gt_smpl, true_events: list) -> list[dict]:
    """parameters.csv's rows of the truth: :func:`mvcap.gait.cycles.summarise` of the true cycles. gt_gait: the
    arrays of gt_gait.npz; gt_smpl: the true :class:`~mvcap.fit.result.SmplResult`; true_events: [(frame, side,
    kind)]."""
    from mvcap.gait.analysis import facing

    pts = np.asarray(gt_gait["points"])
    T = len(pts)
    kin = Kinematics(
        np.asarray(gt_gait["times"]),
        pts[:, [0, 2]],
        np.asarray(gt_smpl.joints)[:T, 0],
        facing(np.asarray(gt_smpl.global_orient)[:T]),
        np.ones(T, bool),
        np.asarray(gt_gait["up"]),
        np.zeros(3),
    )
    cycles = find_cycles(kin, true_events, treadmill=False)
    return summarise(cycles, trial_rates(kin, true_events, cycles, treadmill=False))


def score_parameters(pred_rows: list[dict], true_rows: list[dict]) -> dict:
    """{parameter: {"run", "truth", "error", "unit"}} of the side "both" rows of :data:`PARAMETERS`."""
    truth = {r["parameter"]: r for r in true_rows if r["side"] == "both"}
    out = {}
    for r in pred_rows:
        if r["side"] != "both" or r["parameter"] not in dict(PARAMETERS):
            continue
        t = truth[r["parameter"]]["mean"]
        ok = np.isfinite(r["mean"]) and np.isfinite(t)
        out[r["parameter"]] = {
            "run": float(r["mean"]) if np.isfinite(r["mean"]) else None,
            "truth": float(t) if np.isfinite(t) else None,
            "error": float(r["mean"] - t) if ok else None,
            "unit": r["unit"],
        }
    return out


def feet_on_floor(points: np.ndarray, times: np.ndarray, contact: np.ndarray, up: np.ndarray, fps: float) -> dict:
    """Median |height| (m) above the floor {up . x = 0} and median speed along it (m/s, central differences) of the
    (T, 4, 3) fitted contact points over the frames (T, 4) ``contact`` says they touch (NaN points left out; the
    frames are consecutive ones of the run)."""
    pts = np.asarray(points, np.float64)
    ok = np.isfinite(pts).all(2) & np.asarray(contact, bool)
    filled = np.where(np.isfinite(pts), pts, 0.0)
    vel = np.gradient(filled, axis=0) * fps  # plain central differences, as Contacts.slide_m_s
    flat = vel - (vel @ up)[..., None] * up
    if not ok.any():
        return {"height_median_m": None, "slide_median_m_s": None, "samples": 0}
    return {
        "height_median_m": float(np.median(np.abs(pts[ok] @ up))),
        "slide_median_m_s": float(np.median(np.linalg.norm(flat[ok], axis=-1))),
        "samples": int(ok.sum()),
    }


def truth_folder(gt: Path) -> Path | None:
    """The capture folder of ``gt`` (a gt_smpl.npz or its folder) when it holds a walk's gait truth, else None."""
    from mvcap.gait import GT_EVENTS, GT_GAIT

    folder = gt if gt.is_dir() else gt.parent
    return folder if (folder / GT_GAIT).is_file() and (folder / GT_EVENTS).is_file() else None


def score_gait(analysis, points: np.ndarray, fps: float, folder: Path) -> dict:
    """eval's ``gait`` section: the events, parameters and feet-on-floor figures of ``analysis`` (a
    :class:`mvcap.gait.analysis.GaitAnalysis` with its (T, 4, 3) fitted contact points ``points``) against the truth
    in the capture ``folder``. Run frames are paired with true ones by time (nearest within half a frame)."""
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.gait import GT_EVENTS, GT_GAIT

    with np.load(folder / GT_GAIT, allow_pickle=False) as npz:
        gt = {k: npz[k] for k in npz.files}
    gt_smpl = load_smpl_npz(folder / "gt_smpl.npz")
    true_times = np.asarray(gt["times"])
    truth = read_events(folder / GT_EVENTS)
    true_frames = [(int(np.argmin(np.abs(true_times - t))), s, k) for t, s, k in truth]
    pred = [(float(analysis.times[f]), s, k) for f, s, k in analysis.events]
    idx = np.rint((analysis.times - true_times[0]) * fps).astype(int)
    paired = (idx >= 0) & (idx < len(true_times))
    paired[paired] &= np.abs(true_times[idx[paired]] - analysis.times[paired]) <= 0.5 / fps
    seen = [e for e in truth if analysis.times[0] < e[0] < analysis.times[-1]]  # the run's timeline can show them
    return {
        "events": score_events(pred, seen, fps),
        "parameters": score_parameters(analysis.rows, true_parameters(gt, gt_smpl, true_frames)),
        "feet_on_floor": feet_on_floor(
            points[paired], analysis.times[paired], gt["contact"][idx[paired]], gt["up"], fps
        ),
        "trial": analysis.trial,
    }
