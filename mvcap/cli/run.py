"""``mvcap run``: the whole pipeline, stage by stage, into a run directory."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, parse_assignments, print_json, progress
from mvcap.export.registry import DEFAULT_EXPORTS
from mvcap.io.rundir import STAGES


#: command-line parameter -> its place in a run config (``--config`` file, :meth:`RunConfig.from_mapping`)
_CONFIG_PATHS = {
    "calib": ("calib",), "out": ("out",), "videos": ("videos",), "keypoints": ("keypoints",), "keypoint_set": ("keypoint_set",),
    "offset": ("sync", "offsets"), "fps": ("sync", "fps"), "mapping": ("mapping",),
    "tracking": ("detect", "tracking"), "threads": ("detect", "num_threads"), "max_people": ("detect", "max_people"), "person": ("person",),
    "body_model": ("fit", "body_model"), "pose_prior": ("fit", "pose_prior"), "refine": ("fit", "refine"), "up": ("fit", "up"),
    "keypoint_calibration": ("fit", "calibrate_keypoints"), "filter_": ("fit", "filter"), "export": ("exports",),
    "estimator": ("estimator", "weights"), "batch_size": ("estimator", "batch_size"), "device": ("estimator", "device"),
    "estimator_only": ("estimator", "only"), "bf16": ("estimator", "bf16"), "units": ("units",), "calib_checks": ("calib_checks",),
}


def _config_value(name: str, value):
    """A command-line value in the form a config file holds it."""
    if name == "offset":
        return parse_assignments(value, "--offset", float)
    if name == "mapping":
        return parse_assignments(value, "--map")
    if name == "export":
        return [e.strip() for e in value.split(",") if e.strip()]
    if name == "videos":
        return [str(v) for v in value]
    return str(value) if isinstance(value, Path) else value


def run(
    ctx: typer.Context,
    videos: list[Path] = typer.Argument(None, help="One video per camera (matched to calibration cameras by name). Optional with --keypoints."),
    config_file: Path = typer.Option(None, "--config", help="Run config (YAML; README 'mvcap run --config'); the flags given here override it."),
    calib: Path = opt.calib(required=False),
    out: Path = typer.Option(Path("mvcap_out"), "-o", "--out", help="Run directory (created; an earlier run there is resumed)."),
    keypoints: Path = opt.keypoints(),
    keypoint_set: str = opt.keypoint_set(),
    offset: list[str] = opt.offset(),
    fps: float = opt.fps("the slowest camera's; required with --keypoints JSON"),
    mapping: list[str] = opt.mapping(),
    tracking: bool = opt.tracking(),
    max_people: int = opt.max_people(),
    person: str = opt.person(),
    threads: int = opt.threads(),
    body_model: Path = opt.body_model(),
    pose_prior: Path = typer.Option(None, "--pose-prior", help="SMPLify GMM pose prior (gmm_08.pkl); default: built-in joint limits."),
    refine: bool = opt.refine(),
    up: str = typer.Option("auto", "--up", help="The world's up axis (+x, -x, +y, -y, +z, -z); auto: found from the cameras, the person and the floor (run.json records the evidence)."),
    keypoint_calibration: bool = typer.Option(True, "--keypoint-calibration/--no-keypoint-calibration", help="Estimate per-keypoint offsets and segment scales of this detector on this subject (kept when they explain the 3D markedly better)."),
    filter_: str = opt.fit_filter(),
    export: str = opt.export(",".join(DEFAULT_EXPORTS)),
    estimator: Path = opt.estimator(None),
    batch_size: int = opt.batch_size(16),
    device: str = opt.device("cpu"),
    estimator_only: bool = typer.Option(False, "--estimator-only", help="Report the estimator's output as the result, without fitting: the fast path, and the way to judge the estimator on your data."),
    bf16: bool = typer.Option(False, "--bf16", help="Run the estimator's CNNs under bfloat16 autocast (same accuracy, see bench/RESULTS.md)."),
    units: str = opt.units(),
    calib_checks: bool = opt.calib_checks(),
    force: bool = typer.Option(False, "--force", help="Redo every stage even if its inputs are unchanged, and replace a run of other inputs in OUT."),
    until: str = typer.Option(None, "--until", help="Stop after this stage: " + ", ".join(STAGES) + " (default: all)."),
    strict: bool = typer.Option(False, "--strict", help="Exit 3 when the result is suspect (quality.json \"status\": \"suspect\"; the results are still written)."),
    as_json: bool = opt.as_json(),
) -> None:
    """Run the pipeline on VIDEOS with the calibration, writing into OUT.

    Exit codes: 0 done; 2 bad input (nothing lost); 3 with --strict, done but the fitted body is
    suspect (its reprojection error is far above the triangulation's: see quality.json).
    """
    from dataclasses import replace

    from mvcap.io.config import read_yaml_mapping
    from mvcap.pipeline import run_pipeline
    from mvcap.run.config import RunConfig

    data = read_yaml_mapping(config_file, "run config") if config_file is not None else {}
    source = str(config_file) if config_file is not None else "the command line"
    if config_file is None or "out" not in data:
        data["out"] = str(out)
    given = dict(calib=calib, out=out, videos=videos, keypoints=keypoints, keypoint_set=keypoint_set, offset=offset, fps=fps, mapping=mapping,
                 tracking=tracking, threads=threads, max_people=max_people, person=person.strip().lower(), body_model=body_model, pose_prior=pose_prior, refine=refine, up=up,
                 keypoint_calibration=keypoint_calibration, filter_=filter_, export=export, estimator=estimator, batch_size=batch_size,
                 device=device, estimator_only=estimator_only, bf16=bf16, units=units, calib_checks=calib_checks)
    for name, value in given.items():
        if getattr(ctx.get_parameter_source(name), "name", None) in ("COMMANDLINE", "ENVIRONMENT"):  # a flag given, not a default
            *sections, key = _CONFIG_PATHS[name]
            target = data
            for sec in sections:
                target = target.setdefault(sec, {})
                if not isinstance(target, dict):
                    break
            else:
                target[key] = _config_value(name, value)
    config = replace(RunConfig.from_mapping(data, source), force=force, until=until)
    if threads is not None:
        from mvcap.io.threads import limit_threads

        limit_threads(threads)
    out = config.out
    summary = run_pipeline(config, log, progress)
    if as_json:
        print_json(summary)
    else:
        log(f"done: {summary['frames']} frames in {out}; stages: " + ", ".join(f"{k}={v}" for k, v in summary["stages"].items()))
    if summary.get("status") == "suspect":
        where = [Path(p["out"]) for p in summary.get("people", {}).values() if p.get("status") == "suspect"] or [Path(out)]
        log(f"status: suspect (see {', '.join(str(w / 'quality.json') for w in where)} and report.html)" + ("; --strict: exit 3" if strict else ""))
        if strict:
            raise typer.Exit(3)
