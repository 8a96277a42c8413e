"""``mvcap detect``: 2D keypoints of the people in every view (the bundled BlazePose), and the chosen person's."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, parse_assignments, print_json, progress


def detect(
    videos: list[Path] = typer.Argument(..., help="One video per camera (matched to cameras by name)."),
    calib: Path = opt.calib(),
    out: Path = typer.Option(..., "-o", "--out", help="Run directory: writes OUT/sync.npz and OUT/detections/CAM.npz (reused by 'mvcap run')."),
    offset: list[str] = opt.offset(),
    fps: float = opt.fps(),
    mapping: list[str] = opt.mapping(),
    tracking: bool = opt.tracking(),
    max_people: int = opt.max_people(),
    person: str = opt.person("Whose detections go to OUT/detections", ""),
    threads: int = opt.threads(),
    units: str = opt.units(),
    calib_checks: bool = opt.calib_checks(),
    force: bool = typer.Option(False, "--force", help="Detect again even if the inputs are unchanged, and replace a run of other inputs in OUT."),
    as_json: bool = opt.as_json(),
) -> None:
    """Detect the people's 33 BlazePose keypoints in every view and frame of the synced videos; everyone's go to
    OUT/people.npz, the chosen person's (--person) to OUT/detections/CAM.npz."""
    import time

    from mvcap.detect.stage import DetectConfig
    from mvcap.detect.store import load_detections
    from mvcap.pipeline import run_pipeline
    from mvcap.run.config import RunConfig, SyncSettings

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
    if threads is not None:
        from mvcap.io.threads import limit_threads

        limit_threads(threads)
    t0 = time.perf_counter()
    summary = run_pipeline(config, log, progress)
    elapsed = time.perf_counter() - t0
    dets = load_detections(out, summary["cameras"])
    log(f"{summary['frames']} frames x {len(dets)} views in {elapsed:.1f} s; wrote {out / 'detections'}")
    if as_json:
        summary.update(seconds=elapsed, detections=[d.summary() for d in dets.values()])
        print_json(summary)
