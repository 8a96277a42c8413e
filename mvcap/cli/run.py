"""``mvcap run``: the whole pipeline, stage by stage, into a run directory."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli.common import log, parse_assignments, print_json
from mvcap.pipeline import SyncSettings, run_pipeline


def run(
    videos: list[Path] = typer.Argument(..., help="One video per camera (matched to calibration cameras by name)."),
    calib: Path = typer.Option(..., "--calib", help="Calibration file (any supported format)."),
    out: Path = typer.Option(Path("mvcap_out"), "-o", "--out", help="Run directory (created; an earlier run there is resumed)."),
    offset: list[str] = typer.Option(None, "--offset", help="CAM=SECONDS time offset (overrides the calibration). Repeatable."),
    fps: float = typer.Option(None, "--fps", help="Output frame rate (default: the slowest camera's)."),
    mapping: list[str] = typer.Option(None, "--map", help="NAME=FILE: pair a camera with a video explicitly. Repeatable."),
    force: bool = typer.Option(False, "--force", help="Redo every stage even if its inputs are unchanged."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Run the pipeline on VIDEOS with the calibration, writing into OUT."""
    settings = SyncSettings(parse_assignments(offset, "--offset", float), fps)
    summary = run_pipeline(videos, calib, out, settings, parse_assignments(mapping, "--map"), force, log)
    if as_json:
        print_json(summary)
    else:
        log(f"done: {summary['frames']} frames, stages: " + ", ".join(f"{k}={v}" for k, v in summary["stages"].items()))
