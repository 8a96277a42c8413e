"""``mvcap batch``: every trial of a study, each an ordinary run folder, on local workers, a Dask cluster or SLURM/PBS/LSF."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, progress
from mvcap.errors import MvcapInputError


def batch(
    study: Path = typer.Argument(..., help="A session folder (Pose2Sim's layout: calibration/ and trial folders with videos/ or pose/) or a CSV manifest."),
    out: Path = typer.Option(Path("mvcap_study"), "-o", "--out", help="Study folder: one run folder per trial, study.csv, study.json, index.html."),
    list_: bool = typer.Option(False, "--list", help="Show the trials found and stop."),
    workers: int = typer.Option(1, "--workers", min=1, help="Local worker processes (each gets cores/N threads)."),
    threads: int = opt.threads("cores / trials running at once on a worker"),
    scheduler: str = typer.Option(None, "--scheduler", help="Send the trials to this Dask scheduler (tcp://HOST:8786); every worker must see the inputs and OUT at the same paths."),
    slurm: bool = typer.Option(False, "--slurm", help="Run the trials in SLURM jobs through dask-jobqueue."),
    pbs: bool = typer.Option(False, "--pbs", help="Run the trials in PBS jobs through dask-jobqueue."),
    lsf: bool = typer.Option(False, "--lsf", help="Run the trials in LSF jobs through dask-jobqueue."),
    queue: str = typer.Option(None, "--partition", "--queue", help="Job queue: the SLURM partition or PBS/LSF queue."),
    account: str = typer.Option(None, "--account", help="Job queue account (project) to charge."),
    cores: int = typer.Option(4, "--cores", min=1, help="Cores per job (a job runs cores/threads trials at once)."),
    memory: str = typer.Option("16GB", "--memory", help="Memory per job, e.g. 16GB."),
    walltime: str = typer.Option("02:00:00", "--walltime", help="Wall time per job, HH:MM:SS."),
    gpus: int = typer.Option(0, "--gpus", min=0, help="GPUs per job (SLURM --gres=gpu:N; PBS -l ngpus; LSF -gpu num); for --estimator with --device cuda."),
    jobs: int = typer.Option(1, "--jobs", min=1, help="Jobs to start."),
    directive: list[str] = typer.Option(None, "--job-directive", help="An extra scheduler directive for the job script (e.g. '--constraint=avx2'). Repeatable."),
    job_script: bool = typer.Option(False, "--job-script", help="Print the job script that --slurm/--pbs/--lsf would submit, and stop."),
    export: str = opt.export(None, " (a manifest's export column overrides it; default: as for mvcap run)"),
    fps: float = opt.fps("each trial's; a manifest's fps column overrides it"),
    body_model: Path = opt.body_model(),
    refine: bool = opt.refine(),
    filter_: str = opt.fit_filter(),
    estimator: Path = opt.estimator(Path("default")),
    device: str = opt.device("cpu"),
    person: str = opt.person("Who is reconstructed in each trial (a manifest's person column overrides it)"),
    units: str = opt.units(),
    calib_checks: bool = opt.calib_checks(),
    force: bool = typer.Option(False, "--force", help="Redo every trial and every stage, even the finished ones."),
    as_json: bool = opt.as_json(),
) -> None:
    """Run every trial of STUDY into OUT/<trial>/ (the same pipeline as mvcap run); finished trials are skipped, interrupted ones resumed.

    Exit code 1 when a trial failed (the others still run; study.csv gives each one's error).
    """
    from mvcap.batch.driver import Executor, run_batch
    from mvcap.batch.executors import JobQueueSettings
    from mvcap.batch.study import find_trials, parse_exports
    from mvcap.batch.trial import BatchSettings

    kinds = [k for k, on in (("slurm", slurm), ("pbs", pbs), ("lsf", lsf)) if on]
    if len(kinds) > 1 or (kinds and scheduler):
        raise MvcapInputError("choose one of --scheduler, --slurm, --pbs and --lsf")
    if job_script and not kinds:
        raise MvcapInputError("--job-script prints the job of --slurm, --pbs or --lsf: give one of them")
    if scheduler is not None:
        from mvcap.batch.executors import check_scheduler_address

        check_scheduler_address(scheduler)
    out = out.expanduser().resolve()
    trials = find_trials(study, exclude=out)
    if list_:
        _show(trials, as_json)
        return
    q = None
    if kinds:
        q = JobQueueSettings(kind=kinds[0], queue=queue, cores=cores, memory=memory, walltime=walltime, gpus=gpus, jobs=jobs, account=account,
                             directives=tuple(directive or ()))
    if job_script:
        from mvcap.batch.executors import jobqueue_cluster

        cluster = jobqueue_cluster(q, threads or 1)
        try:
            typer.echo(cluster.job_script())
        finally:
            cluster.close()
        return
    exports = parse_exports(export, "--export") if export else None
    person = person.strip().lower()
    _check_settings(fps, filter_, person, units)
    settings = BatchSettings(
        out=out, exports=exports, fps=fps, body_model=body_model.expanduser().resolve() if body_model else None, refine=refine,
        filter=filter_, estimator=None if str(estimator).lower() == "none" else estimator if str(estimator) == "default" else estimator.expanduser().resolve(),
        device=device, threads=threads, person=person, units=units, calib_checks=calib_checks, force=force,
    )
    summary = run_batch(str(study), trials, settings, Executor(workers=workers, scheduler=scheduler, queue=q), log, progress)
    c = summary["counts"]
    log(f"batch: {c['done']} made, {c['skipped']} finished earlier, {c['failed']} failed in {summary['wall_s']:.1f} s; summary in "
        f"{out / 'study.csv'}, {out / 'index.html'}")
    if as_json:
        print_json({"ok": not summary["failed"], **summary})
    if summary["failed"]:
        for r in summary["trials"]:
            if r["status"] == "failed":
                log(f"failed: {r['trial']}: {r['error']}")
        raise typer.Exit(1)


def _check_settings(fps: float | None, filter_: str, person: str = "auto", units: str | None = None) -> None:
    """The batch-wide settings, checked before any trial runs (each trial would be refused alike)."""
    from mvcap.calib.io import UNITS
    from mvcap.fit.filters import FILTERS
    from mvcap.io.rundir import is_person_choice

    if fps is not None and not fps > 0:
        raise MvcapInputError(f"--fps {fps:g}: expected a positive frame rate")
    if filter_ not in FILTERS:
        raise MvcapInputError(f"--filter {filter_}: expected one of {', '.join(FILTERS)}")
    if not is_person_choice(person):
        raise MvcapInputError(f"--person {person}: expected auto, all or a person's id (a whole number)")
    if units is not None and units.strip().lower() not in UNITS:
        raise MvcapInputError(f"--units {units[:20]}: unknown unit (expected one of {', '.join(UNITS)})")


def _show(trials, as_json: bool) -> None:
    if as_json:
        print_json({"trials": [{"trial": t.id, "calib": str(t.calib), "videos": [str(v) for v in t.videos],
                                "keypoints": str(t.keypoints) if t.keypoints else None, "fps": t.fps,
                                "export": list(t.exports) if t.exports else None, "person": t.person, "source": t.source} for t in trials]})
        return
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    table = Table(title=f"{len(trials)} trial(s)")
    for col in ("trial", "inputs", "calibration", "overrides"):
        table.add_column(col)
    for t in trials:
        inputs = f"{len(t.videos)} videos" if t.videos else f"keypoints {t.keypoints}"
        over = ", ".join(f"{k}={v}" for k, v in (("fps", t.fps), ("export", ",".join(t.exports or ())), ("keypoint_set", t.keypoint_set), ("person", t.person)) if v)
        table.add_row(*(Text(cell) for cell in (t.id, inputs, str(t.calib), over)))  # Text: names and paths are never rich markup
    Console(highlight=False).print(table)
