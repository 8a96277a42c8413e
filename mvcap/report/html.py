"""The per-run quality figures (quality.json) and the self-contained report.html.

Everything comes from the run directory's own files: sync.npz, the
detections, triangulation.npz and smpl.npz. Units: pixels, seconds, metres,
degrees (joint angles).
"""

from __future__ import annotations

from datetime import datetime, timezone
from html import escape
from pathlib import Path

import numpy as np

from mvcap import __version__
from mvcap.detect.store import Detections
from mvcap.eval.angles import joint_angles
from mvcap.report.suspect import check_fit
from mvcap.report.svg import line_plot
from mvcap.export.opensim_names import opensim_marker_names
from mvcap.fit.evidence import MIN_UNSEEN_FRAMES, unseen_record, unseen_warnings
from mvcap.fit.result import SmplResult
from mvcap.fit.filters import jitter
from mvcap.geometry.triangulation import Triangulation
from mvcap.io.timeline import SyncTable
from mvcap.opensim import GT_ANGLES
from mvcap.opensim.folder import opensim_is_stale


def _f(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def _nanmedian(a) -> float | None:
    a = np.asarray(a, float)
    return _f(np.nanmedian(a)) if np.isfinite(a).any() else None


def _sync_error_ms(table: SyncTable) -> np.ndarray:
    """(T, V) float64 |Δt| in milliseconds, rounded to the nanosecond (sync.npz files written before the sync
    table rounded it hold float noise such as 4.4e-13 ms where the frames coincide)."""
    return np.round(1000 * table.dt, 6)


def quality(
    table: SyncTable,
    detections: dict[str, Detections],
    tri: Triangulation,
    result: SmplResult,
    warnings: list[str],
    stature_m: float | None = None,
    fit_record: dict | None = None,
) -> dict:
    """The numbers a lab reads first, per camera and overall. ``stature_m``: the fitted body's standing height
    in the rest pose (metres, :meth:`mvcap.body.BodyModel.stature` of its betas), None when not known.
    ``fit_record``: run.json's fit stage (what the pose of unseen joints came from, :func:`mvcap.fit.evidence.pose_source`).

    ``unseen`` (issue 32): the joints and keypoints without 2D in two views for at least
    :data:`mvcap.fit.evidence.MIN_UNSEEN_FRAMES` frames, their frames and the source of their pose
    (:func:`mvcap.fit.evidence.unseen_record`), with a warning per set of joints unseen in the same frames.

    Left/right swaps count view-frames (a camera in an output frame) whose labels were swapped back: per camera
    ``swaps_fixed``, which add up to ``triangulation.swaps_fixed``; ``triangulation.swaps_fixed_by_group`` splits
    that total by what was swapped back (legs only, upper body only, whole body)."""
    names = list(result.camera_names)
    sync_ms = _sync_error_ms(table)
    cams = {}
    for v, n in enumerate(names):
        d = detections[n]
        conf = np.where(d.present[:, None], d.keypoints[..., 2], np.nan)
        cams[n] = {
            "frames_with_person": int(d.present.sum()),
            "mean_keypoint_confidence": _f(np.nanmean(conf)) if np.isfinite(conf).any() else None,
            "sync_offset_s": _f(table.offsets[v]),
            "max_sync_error_ms": _f(np.nanmax(sync_ms[:, v])) if np.isfinite(sync_ms[:, v]).any() else None,
            "missing_frames": int((table.source_index[:, v] < 0).sum()),
            "swaps_fixed": int(tri.swapped[:, v].sum()),
            "median_reproj_error_px": _nanmedian(result.reproj_error_px[:, v]),
            "p95_reproj_error_px": _f(np.nanpercentile(result.reproj_error_px[:, v], 95))
            if np.isfinite(result.reproj_error_px[:, v]).any()
            else None,
        }
    valid = np.asarray(result.valid, bool)
    check = check_fit(result.reproj_error_px, tri.reproj_error_px, names, valid)
    if check.suspect and check.warning() not in warnings:
        warnings = [check.warning(), *warnings]
    unseen = unseen_record(result, fit_record, opensim_marker_names(result.keypoint_names, result.keypoint_set))
    warnings = list(warnings) + [w for w in unseen_warnings(unseen) if w not in warnings]
    return {
        "status": check.status,
        "fit_check": check.record(),
        "mvcap_version": __version__,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "frames": int(result.n_frames),
        "valid_frames": int(valid.sum()),
        "fps": float(result.mocap_framerate),
        "duration_s": float(result.frame_times[-1] - result.frame_times[0]) if result.n_frames > 1 else 0.0,
        "median_reproj_error_px": _nanmedian(result.reproj_error_px),
        "jitter_m_s2": _f(jitter(result.joints, result.mocap_framerate)),
        "up_axis": result.up_axis,
        "body_model": result.body_model,
        "stature_m": None if stature_m is None else round(float(stature_m), 4),
        "betas": [float(b) for b in result.betas],
        "triangulation": tri.summary(),
        "cameras": cams,
        "unseen": unseen,
        "warnings": list(warnings),
    }


def true_angles(manifest: dict) -> Path | None:
    """The true joint angles of a synthetic capture run: gt_joint_angles.mot (``mvcap synth``, the anatomical set's
    truth) beside the calibration file the run recorded (run.json ``inputs.calibration``), or None."""
    record = (manifest.get("inputs") or {}).get("calibration")
    if not isinstance(record, dict) or not isinstance(record.get("path"), str):
        return None
    truth = Path(record["path"]).parent / GT_ANGLES
    return truth if truth.is_file() else None


def opensim_section(opensim_dir, smpl_npz, truth: Path | None = None) -> str:
    """The report's OpenSim section from RUN/opensim/ (joint_angles.mot, marker_errors.sto), "" when absent,
    or a note in its place when the folder is from an earlier fit than ``smpl_npz``. ``truth``: a
    gt_joint_angles.mot (:func:`true_angles`) drawn beside the anatomical set's angles, each curve's "(truth)"."""
    from mvcap.export.mot import read_storage

    d = Path(opensim_dir)
    if not (d / "joint_angles.mot").is_file():
        return ""
    if opensim_is_stale(d, smpl_npz):
        return (
            "<h2>OpenSim</h2><p><b>opensim/ is from an earlier fit</b> of this run directory, so its joint angles are "
            "not shown. Run <code>mvcap opensim RUN</code> again for this fit.</p>"
        )
    mot = read_storage(d / "joint_angles.mot")
    unit = "degrees" if mot.in_degrees else "radians"
    made_by = _opensim_marker_set(d)
    groups = [
        ("Hip flexion / adduction", ("hip_flexion_r", "hip_flexion_l", "hip_adduction_r", "hip_adduction_l")),
        ("Knee and ankle angles", ("knee_angle_r", "knee_angle_l", "ankle_angle_r", "ankle_angle_l")),
        ("Pelvis and trunk", ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "L5_S1_Flex_Ext")),
        ("Shoulder and elbow", ("arm_flex_r", "arm_flex_l", "elbow_flex_r", "elbow_flex_l")),
    ]
    gt = read_storage(truth) if truth is not None and made_by == "anatomical markers" else None
    plots = [
        line_plot(
            {c: (mot.time, mot.column(c)) for c in cols if c in mot.labels}
            | ({f"{c} (truth)": (gt.time, gt.column(c)) for c in cols if c in gt.labels} if gt is not None else {}),
            f"{title} (OpenSim, {made_by}{', beside the truth' if gt is not None else ''})",
            "time (s)",
            unit,
        )
        for title, cols in groups
        if any(c in mot.labels for c in cols)
    ]
    if (d / "marker_errors.sto").is_file():
        err = read_storage(d / "marker_errors.sto")
        plots.append(
            line_plot(
                {
                    k: (err.time, 1000 * err.column(f"marker_error_{k}"))
                    for k in ("RMS", "max")
                    if f"marker_error_{k}" in err.labels
                },
                f"OpenSim IK marker error per frame ({made_by})",
                "time (s)",
                "error (mm)",
            )
        )
    return (
        "<h2>OpenSim</h2><p>Inverse kinematics of the scaled full-body model (opensim/model_scaled.osim) over the trial "
        f"on the {made_by}: opensim/joint_angles.mot, OpenSim's coordinate names and signs."
        + (
            f" The true angles of this synthetic capture ({escape(str(truth))}) are drawn beside them."
            if gt is not None
            else ""
        )
        + "</p>"
        + "".join(plots)
    )


def _opensim_marker_set(opensim_dir) -> str:
    """Which markers made RUN/opensim/'s angles, in words, from its summary.json's ``marker_set`` (and ``source``):
    "anatomical markers", "keypoint markers (model)" / "(triangulated)" / "(a TRC file)"; "keypoint markers" for an
    output of an earlier version (which had only the keypoint set)."""
    import json

    try:
        summary = json.loads((Path(opensim_dir) / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = {}
    if summary.get("marker_set") == "anatomical":
        return "anatomical markers"
    source = summary.get("source")
    if source in ("model", "triangulated"):
        return f"keypoint markers ({source})"
    return "keypoint markers" + (" (a TRC file)" if source else "")


def _camera_plots(table: SyncTable, detections: dict[str, Detections], result: SmplResult) -> list[str]:
    """Three inline SVG plots with one line per camera over time (s): the fitted body's median reprojection
    error (px, ``result.reproj_error_px`` (T, V)), the detection confidence (mean over keypoints, 0-1; NaN where
    the camera saw nobody) and the sync |Δt| between each output frame and the camera frame used (ms)."""
    t = np.asarray(result.frame_times)
    names = list(result.camera_names)
    return [
        line_plot(
            {n: (t, result.reproj_error_px[:, v]) for v, n in enumerate(names)},
            "Reprojection error of the fitted body per camera",
            "time (s)",
            "median error (px)",
        ),
        line_plot(
            {
                n: (
                    detections[n].times,
                    np.where(detections[n].present, detections[n].keypoints[..., 2].mean(-1), np.nan),
                )
                for n in names
            },
            "Detection confidence per camera (mean over keypoints)",
            "time (s)",
            "confidence",
        ),
        line_plot(
            {n: (table.times, _sync_error_ms(table)[:, v]) for v, n in enumerate(names)},
            "Sync: |Δt| between each output frame and the camera frame used",
            "time (s)",
            "|Δt| (ms)",
            y_floor=0.0,
        ),
    ]


def _angle_plots(result: SmplResult, unseen: dict | None) -> list[str]:
    """One inline SVG plot per joint (hip, knee, ankle, shoulder, elbow): the Cardan angles (degrees: flexion,
    ab/adduction, rotation) of both sides over time (s), NaN in frames not fitted (``result.valid`` (T,) False),
    with shaded bands where the angle is guessed (:func:`guessed_bands` of quality.json's ``unseen``)."""
    t = np.asarray(result.frame_times)
    ang = joint_angles(np.where(result.valid[:, None], result.poses, np.nan))
    return [
        line_plot(
            {
                f"{side} {c}": (t, ang[f"{side}_{joint}"][:, i])
                for side in ("left", "right")
                for i, c in enumerate(("flexion", "ab/adduction", "rotation"))
            },
            f"{joint.capitalize()} angles",
            "time (s)",
            "degrees",
            bands=guessed_bands(unseen, joint, result.mocap_framerate),
        )
        for joint in ("hip", "knee", "ankle", "shoulder", "elbow")
    ]


def _camera_rows(cameras: dict[str, dict]) -> str:
    """The cameras table's HTML rows, one per camera of quality.json's ``cameras`` (frames, confidence 0-1,
    sync offset s, max |Δt| ms, missing frames, swaps fixed, median and p95 reprojection error px; n/a: None)."""
    return "".join(
        f"<tr><td>{escape(n)}</td><td>{c['frames_with_person']}</td><td>{_fmt(c['mean_keypoint_confidence'], '.2f')}</td>"
        f"<td>{_fmt(c['sync_offset_s'], '+.3f')}</td><td>{_fmt(c['max_sync_error_ms'], '.1f')}</td><td>{c['missing_frames']}</td>"
        f"<td>{c['swaps_fixed']}</td><td>{_fmt(c['median_reproj_error_px'], '.2f')}</td><td>{_fmt(c['p95_reproj_error_px'], '.2f')}</td></tr>"
        for n, c in cameras.items()
    )


def _status_banner(q: dict) -> str:
    """The red "Status: suspect" paragraph (the fit's and the triangulation's median reprojection errors in px,
    the cameras at fault) when quality.json's ``status`` is "suspect"; "" otherwise."""
    if q.get("status") != "suspect":
        return ""
    bad = ", ".join(escape(c) for c in q["fit_check"]["cameras"]) or "no single camera"
    return (
        '<p style="background:#fdd;border:2px solid #c00;padding:8px"><b>Status: suspect.</b> The fitted body does not match what '
        f"the views agree on (median reprojection error {_fmt(q['fit_check']['fit_median_reproj_error_px'], '.1f')} px against the "
        f"triangulation's {_fmt(q['fit_check']['triangulation_median_reproj_error_px'], '.1f')} px; cameras at fault: {bad}). "
        "Do not use these results before checking the warnings below.</p>"
    )


def report_html(
    q: dict, table: SyncTable, detections: dict[str, Detections], result: SmplResult, extra_html: str = ""
) -> str:
    """One HTML page with inline SVG plots; no external files or scripts. ``extra_html``: sections appended (OpenSim)."""
    plots = _camera_plots(table, detections, result) + _angle_plots(result, q.get("unseen"))
    rows = _camera_rows(q["cameras"])
    warnings = "".join(f"<li>{escape(w)}</li>" for w in q["warnings"]) or "<li>none</li>"
    unseen_min = (q.get("unseen") or {}).get("min_frames", MIN_UNSEEN_FRAMES)
    status = _status_banner(q)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1"><title>mvcap quality report</title>
<style>body{{font-family:sans-serif;margin:0 auto;padding:12px;max-width:1000px}} .scroll{{overflow-x:auto}} table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}} td:first-child,th:first-child{{text-align:left}} svg{{display:block;margin:12px 0;width:100%;max-width:760px;height:auto}}</style>
</head><body>
<h1>mvcap quality report</h1>
{status}<p>mvcap {escape(q["mvcap_version"])}, {escape(q["created"])}. {q["frames"]} frames at {q["fps"]:.3f} fps ({q["duration_s"]:.2f} s), {q["valid_frames"]} fitted;
median reprojection error {_fmt(q["median_reproj_error_px"], ".2f")} px; jitter {_fmt(q["jitter_m_s2"], ".2f")} m/s²; up axis {escape(q["up_axis"])}; body model {escape(q["body_model"])}, stature {_fmt(q.get("stature_m"), ".3f")} m.</p>
<h2>Cameras</h2>
<div class="scroll"><table><tr><th>camera</th><th>frames with person</th><th>mean confidence</th><th>sync offset (s)</th><th>max |Δt| (ms)</th><th>missing frames</th><th>swaps fixed</th><th>median reproj (px)</th><th>p95 reproj (px)</th></tr>{rows}</table></div>
<h2>Warnings</h2><ul>{warnings}</ul>
<h2>Plots</h2>
{"".join(plots)}
<p>Joint angles: Cardan angles of SMPL's local rotations (flexion first), signs mirrored so positive means the same motion on both sides; shoulders measured from the T-pose.
Shaded bands (unseen: pose guessed): frames in which that joint or the one below it (which its angle turns) was unseen by two views for {unseen_min} or more frames, so the angle is not measured (quality.json's <code>unseen</code>).</p>
{extra_html}
</body></html>
"""


#: the angle plots' joints -> the SMPL joint below each, whose position its angle (the rotation) places
_CHILD = {"hip": "knee", "knee": "ankle", "ankle": "foot", "shoulder": "elbow", "elbow": "wrist"}


def guessed_bands(unseen: dict | None, joint: str, fps: float) -> list[tuple[float, float]]:
    """[(from s, to s)]: the time ranges in which the angle plot of ``joint`` ("hip", "knee", ...) shows a guessed
    angle on either side: that joint or the one below it unseen (quality.json's ``unseen``); each range widened by
    half a frame at both ends, so a band covers its frames' samples."""
    if not unseen:
        return []
    names = {f"{side}_{j}" for side in ("left", "right") for j in (joint, _CHILD[joint])}
    half = 0.5 / float(fps)
    spans = sorted(
        (r["start_s"] - half, r["end_s"] + half)
        for e in unseen.get("joints", [])
        if e["joint"] in names
        for r in e["ranges"]
    )
    merged: list[tuple[float, float]] = []
    for a, b in spans:
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    return merged


def _fmt(x, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


def _stature(manifest: dict, result: SmplResult) -> float:
    """The fitted body's stature (m): the rest-pose height of its betas with the run's body model (run.json's
    ``config.fit.body_model``; None there: the default model), as ``mvcap opensim`` and ``mvcap batch`` measure it."""
    from mvcap.body import BodyModel
    from mvcap.io.rundir import config_value

    model = BodyModel.load(config_value(manifest, "fit", "body_model"))
    return float(model.stature(np.asarray(result.betas, np.float32)[None])[0])


def _fit_record(manifest: dict) -> dict | None:
    """run.json's fit stage record (``init``, ``fitted``, ``estimator_gate``, ...), None when absent."""
    rec = manifest.get("stages", {}).get("fit")
    return rec if isinstance(rec, dict) else None


def write_report(run_path, warnings: list[str]) -> tuple[str, str]:
    """Write RUN/quality.json and RUN/report.html from a run's files (atomically).

    Returns the two paths. Needs sync.npz, detections/, triangulation.npz and smpl.npz.
    """
    import json

    from mvcap.detect.store import load_detections
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.io.atomic import atomic_write_json, atomic_write_text
    from mvcap.report.gait import gait_section

    run = Path(run_path)
    result = load_smpl_npz(run / "smpl.npz")
    table = SyncTable.load(run / "sync.npz")
    detections = load_detections(run, list(result.camera_names))
    tri = Triangulation.load(run / "triangulation.npz")
    manifest = json.loads((run / "run.json").read_text(encoding="utf-8"))
    q = quality(table, detections, tri, result, warnings, _stature(manifest, result), _fit_record(manifest))
    atomic_write_json(run / "quality.json", q)
    opensim = opensim_section(run / "opensim", run / "smpl.npz", true_angles(manifest))
    gait = gait_section(run)  # "" until mvcap gait has written RUN/gait/
    atomic_write_text(run / "report.html", report_html(q, table, detections, result, opensim + gait))
    return str(run / "quality.json"), str(run / "report.html")


def add_opensim_to_report(run_path) -> str:
    """Rewrite RUN/report.html (and quality.json) with the OpenSim section, keeping the run's warnings."""
    import json

    run = Path(run_path)
    warnings = []
    if (run / "quality.json").is_file():
        warnings = list(json.loads((run / "quality.json").read_text(encoding="utf-8")).get("warnings", []))
    return write_report(run, warnings)[1]
