"""``mvcap detect``: 2D keypoints of one person in every view (the bundled BlazePose)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from mvcap.cli.common import log, parse_assignments, print_json, progress


def detect(
    videos: list[Path] = typer.Argument(..., help="One video per camera (matched to cameras by name)."),
    calib: Path = typer.Option(..., "--calib", help="Calibration file (any supported format)."),
    out: Path = typer.Option(..., "-o", "--out", help="Run directory: writes OUT/detections/CAM.npz and OUT/sync.npz."),
    offset: list[str] = typer.Option(None, "--offset", help="CAM=SECONDS added to that camera's times. Repeatable."),
    fps: float = typer.Option(None, "--fps", help="Output frame rate (default: the slowest camera's)."),
    mapping: list[str] = typer.Option(None, "--map", help="NAME=FILE: pair a camera with a video explicitly. Repeatable."),
    tracking: bool = typer.Option(True, "--tracking/--no-tracking", help="Follow the person from frame to frame (the person detector runs only when lost)."),
    threads: int = typer.Option(None, "--threads", help="Inference threads (default: all cores on small machines)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Detect one person's 33 BlazePose keypoints in every view and frame of the synced videos."""
    from mvcap.detect.models import ensure_models
    from mvcap.detect.blazepose import BlazePose
    from mvcap.detect.stage import detect_videos, lost_warnings
    from mvcap.detect.store import save_detections
    from mvcap.pipeline import SyncSettings, compute_sync, load_inputs

    inputs = load_inputs(videos, calib, parse_assignments(mapping, "--map"))
    for w in inputs.warnings:
        log(f"warning: {w}")
    table = compute_sync(inputs, SyncSettings(parse_assignments(offset, "--offset", float), fps))
    detector = BlazePose(ensure_models(log), num_threads=threads)
    t0 = time.perf_counter()
    with progress("detecting", table.n_frames, "frames") as bar:
        dets = detect_videos(inputs.videos, table, detector=detector, tracking=tracking, log=log, progress=bar)
    elapsed = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    table.save(out / "sync.npz")
    paths = save_detections(out, dets)
    warnings = lost_warnings(dets, table.fps)
    for w in warnings:
        log(f"warning: {w}")
    rate = table.n_frames / max(elapsed, 1e-9)
    log(f"{table.n_frames} frames x {len(dets)} views in {elapsed:.1f} s ({rate:.1f} frames/s); wrote {out / 'detections'}")
    if as_json:
        print_json(
            {
                "out": str(out),
                "files": [str(p) for p in paths],
                "frames": table.n_frames,
                "fps": table.fps,
                "seconds": elapsed,
                "frames_per_second": rate,
                "cameras": [d.summary() for d in dets.values()],
                "warnings": list(inputs.warnings) + warnings,
            }
        )
