"""``mvcap run``: the whole pipeline, stage by stage, into a run directory.

Its settings' options are made from RunConfig's flags (:func:`mvcap.cli.options.config_options`); the function
below takes only the command's own parameters and reads the settings from the click context.
"""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, progress


def run(
    ctx: typer.Context,
    videos: list[Path] = typer.Argument(
        None,
        help="One video per camera (matched to calibration cameras by name; optional with --keypoints), and "
        "SECTION.KEY=VALUE overrides of any setting of the run config, values parsed as YAML (e.g. fit.iterations=50).",
    ),
    config_file: Path = opt.config("Run config (YAML; README 'mvcap run --config')"),
    out: Path = opt.out(Path("mvcap_out"), "Run directory (created; an earlier run there is resumed)."),
    strict: bool = typer.Option(
        False,
        "--strict",
        help='Exit 3 when the result is suspect (quality.json "status": "suspect"; the results are still written).',
    ),
    as_json: bool = opt.as_json(),
) -> None:
    """Run the pipeline on VIDEOS with the calibration, writing into OUT.

    Exit codes: 0 done; 2 bad input (nothing lost); 3 with --strict, done but the fitted body is
    suspect (its reprojection error is far above the triangulation's: see quality.json).
    """
    log("run: loading the models and checking the inputs")  # issue 29: a few seconds that were silent
    from mvcap.run.pipeline import run_pipeline

    config = run_config(ctx, "run", config_file, videos, out)
    summary = run_pipeline(config, log, progress)
    out = config.out
    if as_json:
        print_json(summary)
    else:
        log(
            f"done: {summary['frames']} frames in {out}; stages: "
            + ", ".join(f"{k}={v}" for k, v in summary["stages"].items())
        )
    if summary.get("status") == "suspect":
        where = [Path(p["out"]) for p in summary.get("people", {}).values() if p.get("status") == "suspect"] or [
            Path(out)
        ]
        log(
            f"status: suspect (see {', '.join(str(w / 'quality.json') for w in where)} and report.html)"
            + ("; --strict: exit 3" if strict else "")
        )
        if strict:
            raise typer.Exit(3)


run.command_class = opt.config_command(
    "run", {"calib": (False,), "sync.fps": ("the slowest camera's; required with --keypoints JSON",)}
)


def run_config(ctx: typer.Context, command: str, config_file: Path | None, words: list[Path] | None, out: Path):
    """The :class:`mvcap.run.config.RunConfig` of ``mvcap run`` or ``detect``: the ``--config`` file (if any), the
    settings' options given over it, the ``SECTION.KEY=VALUE`` overrides among ``words`` over both; the other
    words are the videos; ``out`` (-o) unless the file names the run folder and -o is not given. Limits this
    process's threads when ``--threads`` is given."""
    from dataclasses import replace

    from mvcap.io.config import read_yaml_mapping
    from mvcap.run.config import ACTIONS, RunConfig

    videos, overrides = opt.split_overrides(words)
    data = read_yaml_mapping(config_file, "run config") if config_file is not None else {}
    given = opt.settings_given(ctx, command)
    source = str(config_file) if config_file is not None else "the command line"
    if given or overrides:
        source = f"{config_file} with the command line" if config_file is not None else source
    if (
        config_file is None
        or "out" not in data
        or getattr(ctx.get_parameter_source("out"), "name", None) == "COMMANDLINE"
    ):
        data["out"] = str(out)
    if videos:
        data["videos"] = videos
    actions = {path[0]: given.pop(path) for path in list(given) if path[0] in ACTIONS}
    config = replace(RunConfig.from_mapping(opt.settings_mapping(data, given, overrides), source), **actions)
    if config.detect.num_threads is not None:
        from mvcap.io.threads import limit_threads

        limit_threads(config.detect.num_threads)
    return config
