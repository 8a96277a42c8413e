"""``mvcap export``: write an export format again from a finished run directory."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json
from mvcap.errors import MvcapInputError


def export(
    run: Path = typer.Argument(..., help="A finished run directory (from 'mvcap run')."),
    export: str = opt.export(...),
    up: str = typer.Option(
        None,
        "--up",
        help="The capture world's up axis (+x, -x, +y, -y, +z, -z), overriding the one recorded in smpl.npz; glb/bvh/obj/trc/c3d are rotated by it.",
    ),
    bvh_units: str = typer.Option(
        "m", "--bvh-units", help="BVH units: m (default; Blender imports it life-size at scale 1) or cm."
    ),
    markers: str = typer.Option(
        "both",
        "--markers",
        help="Marker sets of the trc and c3d exports: anatomical (anatomical.trc/.c3d: OpenSim's LSTM markers on the body's "
        "surface), keypoints (keypoints.trc/.c3d) or both, each in its own file.",
    ),
    out: Path = typer.Option(
        None, "-o", "--out", help="Output path (one format only; default: the usual name inside RUN)."
    ),
    as_json: bool = opt.as_json(),
) -> None:
    """Re-export the fitted body of RUN (smpl.npz + the body model recorded in run.json); a
    'mvcap run --person all' run: every person's, each into RUN/people/ID/."""
    from mvcap.export.registry import EXPORTS, export_parts
    from mvcap.io.rundir import RunDir

    formats = [f.strip() for f in export.split(",") if f.strip()]
    unknown = [f for f in formats if f not in EXPORTS]
    if unknown or not formats:
        raise MvcapInputError(f"--export {export[:60]}: expected one or more of {', '.join(EXPORTS)}")
    parts = [p for f in formats for p in export_parts(f, markers)]
    if out is not None and len(formats) > 1:
        raise MvcapInputError("--out names one output; give one format in --export with it")
    if out is not None and len(parts) > 1:
        raise MvcapInputError(
            f"--out names one output, and --markers {markers} writes {len(parts)} ({', '.join(p.output for p in parts)}); "
            "give --markers keypoints or --markers anatomical with it"
        )
    if bvh_units not in ("cm", "m"):
        raise MvcapInputError(f"--bvh-units {bvh_units[:20]}: expected m or cm")
    rd = RunDir.open_finished(run)
    folders = rd.people_folders()
    if folders is None:
        rd.require("fit")
        runs = [rd]
    else:  # a --person all run: every person's folder in turn
        if out is not None:
            raise MvcapInputError(
                f"{run}: --out names one output, and this 'mvcap run --person all' run has one result per person; give one person's folder (RUN/people/ID)"
            )
        runs = [RunDir.open_finished(f, "fit") for f in folders.values()]
        if not runs:
            raise MvcapInputError(
                f"{run}: this 'mvcap run --person all' run wrote nobody (run.json 'people'); nothing to export"
            )
    written = []
    for one in runs:
        written += _export_run(one, parts, up, bvh_units, out)
    if as_json:
        print_json({"run": str(run), "written": written})


def _export_run(rd, parts, up: str | None, bvh_units: str, out: Path | None) -> list[str]:
    """Write ``parts`` (:class:`mvcap.export.registry.ExportFormat` outputs, :func:`~mvcap.export.registry.export_parts`)
    from the finished run ``rd`` (a RunDir) into its folder (or ``out``); returns the paths."""
    import dataclasses
    import os

    from mvcap.body import BodyModel, load_body_model
    from mvcap.export.axes import normalize_up_axis
    from mvcap.export.folders import run_owner
    from mvcap.export.smpl_npz import load_smpl_npz

    result = load_smpl_npz(rd.file("smpl.npz"))
    if up is not None:
        up = normalize_up_axis(up)
        if any(p.name == "npz" for p in parts):
            raise MvcapInputError(
                "--up changes the exports' axes, not smpl.npz (which records the fit's own up axis); leave npz out of --export"
            )
        if up != result.up_axis:
            log(f"export: {rd.path}: up axis {up} (smpl.npz records {result.up_axis})")
        result = dataclasses.replace(result, up_axis=up)
    data = load_body_model(rd.body_model_path())
    if result.body_model_sha256 and data.sha256 != result.body_model_sha256:
        raise MvcapInputError(
            f"{rd.file('smpl.npz')}: was fitted with body model '{result.body_model}' (sha256 {result.body_model_sha256[:12]}…) "
            f"but {data.source or 'the model found now'} has sha256 {data.sha256[:12]}…; set --body-model/MVCAP_BODY_MODEL to the original model"
        )
    model = BodyModel(data)
    owner = run_owner(rd.path, rd.manifest.get("created"))
    written = []
    for p in parts:
        target = out if out is not None else rd.file(p.output)
        # a folder format replaces only this run's own earlier export (its marker, or RUN/NAME recorded in run.json)
        same = os.path.abspath(target) == os.path.abspath(rd.file(p.output))  # no symlink followed
        own = same and p.output in rd.manifest.get("exports", {})
        options = {"units": bvh_units} if p.name == "bvh" else {}
        p.write(result, model, target, owner=owner, own_folder=own, **options)
        if out is None and p.name != "npz":
            rd.record_export(p.output, rd.stage_key("fit"))
        written.append(str(target))
        log(f"export: wrote {target}")
    return written
