"""``mvcap batch``: every trial of a study, each an ordinary run folder, on local workers, a Dask cluster or SLURM/PBS/LSF.

A batch is a base run config (``--config``, the settings' options and ``SECTION.KEY=VALUE`` overrides, as for
``mvcap run``) plus each trial's own cells; the settings' options are made from RunConfig's flags
(:func:`mvcap.cli.options.config_options`), the executor's below, and the function reads both from the context.
"""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, progress
from mvcap.errors import MvcapInputError

#: mvcap batch's own options besides the settings': parameter name -> (type, option)
_EXECUTOR_OPTIONS = {
    "list_": (bool, typer.Option(False, "--list", help="Show the trials found and stop.")),
    "workers": (int, typer.Option(1, "--workers", min=1, help="Local worker processes (each gets cores/N threads).")),
    "scheduler": (
        str,
        typer.Option(
            None,
            "--scheduler",
            help="Send the trials to this Dask scheduler (tcp://HOST:8786); every worker must see the inputs and OUT at the same paths.",
        ),
    ),
    "slurm": (bool, typer.Option(False, "--slurm", help="Run the trials in SLURM jobs through dask-jobqueue.")),
    "pbs": (bool, typer.Option(False, "--pbs", help="Run the trials in PBS jobs through dask-jobqueue.")),
    "lsf": (bool, typer.Option(False, "--lsf", help="Run the trials in LSF jobs through dask-jobqueue.")),
    "queue": (
        str,
        typer.Option(None, "--partition", "--queue", help="Job queue: the SLURM partition or PBS/LSF queue."),
    ),
    "account": (str, typer.Option(None, "--account", help="Job queue account (project) to charge.")),
    "cores": (int, typer.Option(4, "--cores", min=1, help="Cores per job (a job runs cores/threads trials at once).")),
    "memory": (str, typer.Option("16GB", "--memory", help="Memory per job, e.g. 16GB.")),
    "walltime": (str, typer.Option("02:00:00", "--walltime", help="Wall time per job, HH:MM:SS.")),
    "gpus": (
        int,
        typer.Option(
            0,
            "--gpus",
            min=0,
            help="GPUs per job (SLURM --gres=gpu:N; PBS -l ngpus; LSF -gpu num); for --estimator with --device cuda.",
        ),
    ),
    "jobs": (int, typer.Option(1, "--jobs", min=1, help="Jobs to start.")),
    "interface": (
        str,
        typer.Option(
            None,
            "--interface",
            help="Network interface of the job queue's scheduler and workers (e.g. ib0, eth0; lo for one machine): the one the compute nodes reach this machine through.",
        ),
    ),
    "directive": (
        list[str],
        typer.Option(
            None,
            "--job-directive",
            help="An extra scheduler directive for the job script (e.g. '--constraint=avx2'). Repeatable.",
        ),
    ),
    "job_script": (
        bool,
        typer.Option(
            False, "--job-script", help="Print the job script that --slurm/--pbs/--lsf would submit, and stop."
        ),
    ),
    "force": (bool, typer.Option(False, "--force", help="Redo every trial and every stage, even the finished ones.")),
}


def batch(
    ctx: typer.Context,
    study: list[str] = typer.Argument(
        ...,
        help="A session folder (Pose2Sim's layout: calibration/ and trial folders with videos/ or pose/) or a CSV manifest; then "
        "SECTION.KEY=VALUE overrides of any setting of the run config for every trial, values parsed as YAML (e.g. fit.iterations=50).",
    ),
    out: Path = opt.out(
        Path("mvcap_study"), "Study folder: one run folder per trial, study.csv, study.json, index.html."
    ),
    config_file: Path = opt.config(
        "Run config of every trial (YAML, as for mvcap run --config; each trial's inputs and cells replace its own)"
    ),
    as_json: bool = opt.as_json(),
) -> None:
    """Run every trial of STUDY into OUT/<trial>/ (the same pipeline as mvcap run); finished trials are skipped, interrupted ones resumed.

    Exit code 1 when a trial failed (the others still run; study.csv gives each one's error).
    """
    from mvcap.batch.driver import Executor, run_batch
    from mvcap.batch.study import find_trials
    from mvcap.batch.trial import trial_config

    p = ctx.params
    studies, overrides = opt.split_overrides(study)
    if len(studies) != 1:
        raise MvcapInputError(
            f"mvcap batch takes one STUDY (a session folder or a CSV manifest), got {len(studies)}: {', '.join(studies)[:120]}"
        )
    queue = _job_queue(p)
    out = out.expanduser().resolve()
    trials = find_trials(studies[0], exclude=out)
    settings = _settings(ctx, out, config_file, overrides)
    for t in trials:  # every trial's settings checked before any runs (and before --list shows them)
        trial_config(t, settings, out / t.id, None)
    if p["list_"]:
        _show(trials, as_json)
        return
    if p["job_script"]:
        _print_job_script(queue, settings.threads)
        return
    summary = run_batch(
        studies[0],
        trials,
        settings,
        Executor(workers=p["workers"], scheduler=p["scheduler"], queue=queue),
        log,
        progress,
    )
    c = summary["counts"]
    log(
        f"batch: {c['done']} made, {c['skipped']} finished earlier, {c['failed']} failed in {summary['wall_s']:.1f} s; summary in "
        f"{out / 'study.csv'}, {out / 'index.html'}"
    )
    if as_json:
        print_json({"ok": not summary["failed"], **summary})
    if summary["failed"]:
        for r in summary["trials"]:
            if r["status"] == "failed":
                log(f"failed: {r['trial']}: {r['error']}")
        raise typer.Exit(1)


batch.command_class = opt.config_command(
    "batch",
    {
        "sync.fps": ("each trial's; a manifest's fps column overrides it",),
        "person": ("Who is reconstructed in each trial (a manifest's person column overrides it)",),
        "detect.num_threads": ("cores / trials running at once on a worker",),
        "exports": (None, " (a manifest's export column overrides it)"),
        "keypoint_set": ("Keypoint set of the trials' keypoints (a manifest's keypoint_set column overrides it)",),
    },
    _EXECUTOR_OPTIONS,
)


def _job_queue(p: dict):
    """The job queue of --slurm/--pbs/--lsf (None without one), after checking the executor options agree."""
    from mvcap.batch.executors import JobQueueSettings, check_scheduler_address

    kinds = [k for k in ("slurm", "pbs", "lsf") if p[k]]
    if len(kinds) > 1 or (kinds and p["scheduler"]):
        raise MvcapInputError("choose one of --scheduler, --slurm, --pbs and --lsf")
    if p["job_script"] and not kinds:
        raise MvcapInputError("--job-script prints the job of --slurm, --pbs or --lsf: give one of them")
    if p["scheduler"] is not None:
        check_scheduler_address(p["scheduler"])
    if p["interface"] is not None and not kinds:
        raise MvcapInputError("--interface is the network of --slurm, --pbs or --lsf's scheduler: give one of them")
    if not kinds:
        return None
    return JobQueueSettings(
        kind=kinds[0],
        queue=p["queue"],
        cores=p["cores"],
        memory=p["memory"],
        walltime=p["walltime"],
        gpus=p["gpus"],
        jobs=p["jobs"],
        account=p["account"],
        directives=tuple(p["directive"] or ()),
        interface=p["interface"],
    )


def _print_job_script(queue, threads: int | None) -> None:
    from mvcap.batch.executors import jobqueue_cluster

    cluster = jobqueue_cluster(queue, threads or 1)
    try:
        typer.echo(cluster.job_script())
    finally:
        cluster.close()


def _settings(ctx: typer.Context, out: Path, config_file: Path | None, overrides: list[str]):
    """The batch's :class:`mvcap.batch.trial.BatchSettings`: the base settings of every trial (the ``--config`` file,
    the settings' options given over it, the overrides over both), their paths made absolute (a worker may start
    elsewhere); ``--threads`` is the batch's threads per trial."""
    from mvcap.batch.trial import BatchSettings
    from mvcap.io.config import read_yaml_mapping

    data = read_yaml_mapping(config_file, "run config") if config_file is not None else {}
    given = opt.settings_given(ctx, "batch")
    threads = given.pop(("detect", "num_threads"), None)
    base = opt.settings_mapping(data, given, overrides)
    if threads is None and isinstance(base.get("detect"), dict):
        threads = base["detect"].get("num_threads")  # the file's threads per trial, as --threads
    for row in opt.flags_of(
        "batch"
    ):  # --body-model, --pose-prior, --estimator: from this folder, wherever a worker runs
        *sections, key = row["path"]
        section = base
        for name in sections:
            section = section.get(name) if isinstance(section, dict) else None
        value = section.get(key) if isinstance(section, dict) else None
        if row["kind"] == "path" and isinstance(value, str) and value.strip().lower() not in ("default", "none"):
            section[key] = str(Path(value).expanduser().resolve())
    return BatchSettings(out=out, base=base, threads=threads, force=ctx.params["force"])


def _show(trials, as_json: bool) -> None:
    if as_json:
        print_json(
            {
                "trials": [
                    {
                        "trial": t.id,
                        "calib": str(t.calib),
                        "videos": [str(v) for v in t.videos],
                        "keypoints": str(t.keypoints) if t.keypoints else None,
                        "fps": t.fps,
                        "export": list(t.exports) if t.exports else None,
                        "person": t.person,
                        "settings": dict(t.overrides),
                        "source": t.source,
                    }
                    for t in trials
                ]
            }
        )
        return
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    table = Table(title=f"{len(trials)} trial(s)")
    for col in ("trial", "inputs", "calibration", "overrides"):
        table.add_column(col)
    for t in trials:
        inputs = f"{len(t.videos)} videos" if t.videos else f"keypoints {t.keypoints}"
        over = ", ".join(
            f"{k}={v}"
            for k, v in (
                ("fps", t.fps),
                ("export", ",".join(t.exports or ())),
                ("keypoint_set", t.keypoint_set),
                ("person", t.person),
                *t.overrides,
            )
            if v
        )
        table.add_row(
            *(Text(cell) for cell in (t.id, inputs, str(t.calib), over))
        )  # Text: names and paths are never rich markup
    Console(highlight=False).print(table)
