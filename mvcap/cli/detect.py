"""``mvcap detect``: 2D keypoints of the people in every view (the bundled BlazePose), and the chosen person's."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli.common import log, parse_assignments, print_json, progress


def detect(
    videos: list[Path] = typer.Argument(..., help="One video per camera (matched to cameras by name)."),
    calib: Path = typer.Option(..., "--calib", help="Calibration file (any supported format)."),
    out: Path = typer.Option(..., "-o", "--out", help="Run directory: writes OUT/sync.npz and OUT/detections/CAM.npz (reused by 'mvcap run')."),
    offset: list[str] = typer.Option(None, "--offset", help="CAM=SECONDS added to that camera's times. Repeatable."),
    fps: float = typer.Option(None, "--fps", help="Output frame rate (default: the slowest camera's)."),
    mapping: list[str] = typer.Option(None, "--map", help="NAME=FILE: pair a camera with a video explicitly. Repeatable."),
    tracking: bool = typer.Option(True, "--tracking/--no-tracking", help="Follow the person from frame to frame (the person detector runs only when lost; with --max-people 1)."),
    max_people: int = typer.Option(4, "--max-people", help="People detected and tracked per view (1: one person per view, the old single-person tracker)."),
    person: str = typer.Option("auto", "--person", help="Whose detections go to OUT/detections: auto (the person seen by the most views for the longest) or an id listed in run.json."),
    threads: int = typer.Option(None, "--threads", help="Inference threads (default: every core on machines with up to 4 cores, else all but 2)."),
    units: str = typer.Option(None, "--units", help="Units of the calibration's translations (m, cm, mm), overriding the file's."),
    calib_checks: bool = typer.Option(True, "--calib-checks/--no-calib-checks", help="Refuse an implausible calibration (wrong units, focal lengths, cameras facing away); --no-calib-checks uses it as it is."),
    force: bool = typer.Option(False, "--force", help="Detect again even if the inputs are unchanged, and replace a run of other inputs in OUT."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Detect the people's 33 BlazePose keypoints in every view and frame of the synced videos; everyone's go to
    OUT/people.npz, the chosen person's (--person) to OUT/detections/CAM.npz."""
    import time

    from mvcap.detect.stage import DetectConfig
    from mvcap.detect.store import load_detections
    from mvcap.pipeline import RunConfig, SyncSettings, run_pipeline

    config = RunConfig(
        calib=calib,
        out=out,
        videos=tuple(videos),
        sync=SyncSettings(parse_assignments(offset, "--offset", float), fps),
        mapping=parse_assignments(mapping, "--map"),
        detect=DetectConfig(tracking=tracking, num_threads=threads, max_people=max_people),
        person=person.strip().lower(),
        force=force,
        until="detect",
        units=units,
        calib_checks=calib_checks,
    )
    t0 = time.perf_counter()
    summary = run_pipeline(config, log, progress)
    elapsed = time.perf_counter() - t0
    dets = load_detections(out, summary["cameras"])
    log(f"{summary['frames']} frames x {len(dets)} views in {elapsed:.1f} s; wrote {out / 'detections'}")
    if as_json:
        summary.update(seconds=elapsed, detections=[d.summary() for d in dets.values()])
        print_json(summary)
