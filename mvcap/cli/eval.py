"""``mvcap eval``: accuracy of a result against ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.table import Table

from mvcap.cli import options as opt
from mvcap.cli.common import console, log, print_json
from mvcap.errors import MvcapInputError


#: an MPJPE above this (metres) means the two are not the same capture in the same world frame
UNRELATED_MPJPE_M = 0.5


def _smpl_path(p: Path) -> Path:
    if (
        p / "run.json"
    ).is_file():  # a run folder: one person's (a --person all run's root is refused, naming its people)
        from mvcap.io.rundir import RunDir

        RunDir.open(p).require_one_person("mvcap eval")
    path = p / "smpl.npz" if p.is_dir() else p
    if path.is_file():
        with open(path, "rb") as fh:
            head = fh.read(12)
        if not head.startswith(b"PK"):
            kind = (
                "a video"
                if head[4:8] in (b"ftyp", b"moov", b"mdat") or head.startswith(b"\x1aE\xdf\xa3")
                else "not a zip archive"
            )
            raise MvcapInputError(
                f"{path}: is {kind}, not an .npz (expected a run folder or the smpl.npz that 'mvcap run' or 'mvcap synth' writes)"
            )
    return path


def plausibility_warnings(report: dict) -> list[str]:
    """Warnings about a comparison whose figures say the two results cannot be of one capture."""
    out = []
    mpjpe = report.get("mpjpe_m")
    if mpjpe is not None and mpjpe > UNRELATED_MPJPE_M:
        pa = report.get("pa_mpjpe_m")
        out.append(
            f"MPJPE is {1000 * mpjpe:.1f} mm (PA-MPJPE {1000 * pa:.1f} mm): more than {1000 * UNRELATED_MPJPE_M:.0f} mm, so PRED and GT "
            "are probably different captures, or in different world frames or units; the figures mean little"
        )
    return out


def eval_(
    pred: Path = typer.Argument(..., help="The result: a run folder or its smpl.npz."),
    gt: Path = typer.Argument(..., help="Ground truth: a smpl.npz (e.g. from 'mvcap synth')."),
    body_model: Path = opt.body_model(
        "the one both were made with, when it is found", ": the model that poses both sides for PVE"
    ),
    as_json: bool = opt.as_json("everything, per joint and per frame, as one JSON object"),
) -> None:
    """MPJPE, PA-MPJPE, PCK@150 mm, AUC, PVE and joint-angle errors of PRED against GT."""
    from mvcap.body import BodyModel, load_body_model
    from mvcap.eval.compare import compare
    from mvcap.export.smpl_npz import load_smpl_npz

    p, g = load_smpl_npz(_smpl_path(pred)), load_smpl_npz(_smpl_path(gt))
    model = None
    if p.body_model_sha256 and p.body_model_sha256 == g.body_model_sha256:
        try:
            data = load_body_model(body_model)
        except MvcapInputError:
            data = None
        if data is not None and data.sha256 == p.body_model_sha256:
            model = BodyModel(data)
    report = compare(p, g, model)
    report["opensim"] = opensim_angles(pred, gt)
    report["gait"] = gait_scores(pred, gt, body_model)
    report["warnings"] = plausibility_warnings(report)
    for w in report["warnings"]:
        log(f"warning: {w}")
    if as_json:
        print_json(report)
        return
    t = Table(title=f"{pred} vs {gt}: {report['frames_compared']} frames compared")
    t.add_column("metric")
    t.add_column("value", justify="right")
    t.add_row("MPJPE", f"{1000 * report['mpjpe_m']:.1f} mm")
    t.add_row("PA-MPJPE", f"{1000 * report['pa_mpjpe_m']:.1f} mm")
    t.add_row("PCK@150 mm", f"{100 * report['pck150']:.1f} %")
    t.add_row("AUC 0-150 mm", f"{report['auc_0_150mm']:.3f}")
    t.add_row(
        "PVE",
        f"{1000 * report['pve_m']:.1f} mm" if report["pve_m"] is not None else "n/a (different or unknown body models)",
    )
    console.print(t)
    a = Table(title="joint-angle errors (degrees, mean absolute)")
    for col in ("joint", "flexion", "ab/adduction", "rotation"):
        a.add_column(col, justify="left" if col == "joint" else "right")
    for name, e in report["joint_angle_error_deg"].items():
        a.add_row(name, *(f"{e[c]:.1f}" for c in ("flexion", "abduction", "rotation")))
    console.print(a)
    _print_opensim(report["opensim"])
    _print_gait(report["gait"])


def _print_opensim(section: dict) -> None:
    if section.get("note"):
        log(section["note"])
        return
    o = Table(
        title=f"OpenSim joint angles vs the truth ({section['marker_set']} markers, {section['rows_compared']} rows): "
        f"median RMSE {section['median_rmse_deg']:.2f}° over {len(section['rmse_deg'])} coordinates, "
        f"{section['median_rmse_main_deg']:.2f}° over the {len(section['main_coordinates'])} main ones"
    )
    o.add_column("coordinate")
    o.add_column("RMSE (°)", justify="right")
    for name, e in section["rmse_deg"].items():
        o.add_row(name, f"{e:.2f}")
    console.print(o)


def opensim_angles(pred: Path, gt: Path) -> dict:
    """eval's ``opensim`` section: the run's OpenSim angles (RUN/opensim/joint_angles.mot) against the true ones
    (gt_joint_angles.mot beside GT's smpl.npz, from ``mvcap synth``), or ``{"note": why not}`` when either is absent
    or the angles are of an earlier fit (:func:`mvcap.opensim.folder.opensim_is_stale`, as the report decides it)."""
    from mvcap.opensim import GT_ANGLES

    truth = (gt if gt.is_dir() else gt.parent) / GT_ANGLES
    angles = (pred if pred.is_dir() else pred.parent) / "opensim" / "joint_angles.mot"
    if not truth.is_file():
        return {
            "note": f"no OpenSim angles compared: {truth} is absent (mvcap synth writes it when OpenSim is installed)"
        }
    if not angles.is_file():
        return {"note": f"no OpenSim angles compared: {angles} is absent; run 'mvcap opensim' on the run first"}
    from mvcap.opensim.compare import compare_angle_files
    from mvcap.opensim.folder import opensim_is_stale

    if opensim_is_stale(angles.parent, _smpl_path(pred)):
        return {"note": f"no OpenSim angles compared: {angles} was made from an earlier fit; run 'mvcap opensim' again"}
    summary = json.loads((angles.parent / "summary.json").read_text(encoding="utf-8"))
    return {"marker_set": summary.get("marker_set", "keypoints"), **compare_angle_files(angles, truth)}


def gait_scores(pred: Path, gt: Path, body_model: Path | None) -> dict:
    """eval's ``gait`` section (:func:`mvcap.gait.score.score_gait`): the run's gait events, parameters and feet on
    the floor against a synthetic walk's truth (gt_gait.npz, gt_events.csv beside GT), or ``{"note": why not}``."""
    from mvcap.gait.score import truth_folder

    folder = truth_folder(gt)
    if folder is None:
        return {"note": "no gait scored: GT's folder has no gt_gait.npz / gt_events.csv (mvcap synth --motion walk)"}
    from mvcap.body import BodyModel
    from mvcap.body.feet import contact_points
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.gait.analysis import NotAWalk, analyse_result
    from mvcap.gait.score import score_gait

    smpl = _smpl_path(pred)
    if pred.is_dir():
        from mvcap.io.rundir import RunDir

        body_model = RunDir.open_finished(pred, "fit").body_model_path()
    result, model = load_smpl_npz(smpl), BodyModel.load(body_model)
    try:
        analysis = analyse_result(result, model, pred if pred.is_dir() else None, smpl)
    except NotAWalk as exc:
        return {"note": f"no gait scored: {exc}"}
    points = contact_points(model, result.global_orient, result.body_pose, result.betas, result.transl)
    return score_gait(analysis, points, result.mocap_framerate, folder)


def _print_gait(section: dict) -> None:
    if section.get("note"):
        log(section["note"])
        return
    t = Table(title=f"gait against the truth ({section['trial']}): events, run minus truth, frames")
    for col in ("event", "median |error|", "p95 |error|", "paired", "missed", "extra"):
        t.add_column(col, justify="left" if col == "event" else "right")
    for kind, e in section["events"].items():
        med, p95 = e["median_abs_frames"], e["p95_abs_frames"]
        cells = ["n/a" if v is None else f"{v:.1f}" for v in (med, p95)]
        t.add_row(kind, *cells, str(e["paired"]), str(e["missed"]), str(e["extra"]))
    console.print(t)
    p = Table(title="gait parameters (both sides): run, truth, error")
    for col in ("parameter", "run", "truth", "error", "unit"):
        p.add_column(col, justify="left" if col in ("parameter", "unit") else "right")
    for name, v in section["parameters"].items():
        p.add_row(name, *("n/a" if v[k] is None else f"{v[k]:.4g}" for k in ("run", "truth", "error")), v["unit"])
    console.print(p)
    f = section["feet_on_floor"]
    if f["samples"]:
        log(
            f"feet on the floor in true stance: contact point height median {100 * f['height_median_m']:.2f} cm, "
            f"slide median {100 * f['slide_median_m_s']:.2f} cm/s ({f['samples']} point-frames)"
        )
