"""``mvcap detect``: 2D keypoints of the people in every view (the bundled BlazePose), and the chosen person's.

Its settings' options are made from RunConfig's flags (:func:`mvcap.cli.options.config_options`), as ``mvcap run``'s."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, progress
from mvcap.cli.run import run_config


def detect(
    ctx: typer.Context,
    videos: list[Path] = typer.Argument(
        ...,
        help="One video per camera (matched to cameras by name), and SECTION.KEY=VALUE overrides of the detect and sync "
        "settings, values parsed as YAML (e.g. detect.redetect_every=10).",
    ),
    out: Path = opt.out(..., "Run directory: writes OUT/sync.npz and OUT/detections/CAM.npz (reused by 'mvcap run')."),
    as_json: bool = opt.as_json(),
) -> None:
    """Detect the people's 33 BlazePose keypoints in every view and frame of the synced videos; everyone's go to
    OUT/people.npz, the chosen person's (--person) to OUT/detections/CAM.npz."""
    import time
    from dataclasses import replace

    from mvcap.detect.store import load_detections
    from mvcap.errors import MvcapInputError
    from mvcap.run.pipeline import run_pipeline

    _, overrides = opt.split_overrides(videos)
    unused = [o for o in overrides if o.partition(".")[0] not in ("detect", "sync")]
    if unused:
        raise MvcapInputError(
            f"override '{unused[0][:60]}': mvcap detect runs the sync and detect stages only (overrides of detect.KEY and sync.KEY)"
        )
    config = replace(run_config(ctx, "detect", None, videos, out), until="detect")
    t0 = time.perf_counter()
    summary = run_pipeline(config, log, progress)
    elapsed = time.perf_counter() - t0
    dets = load_detections(out, summary["cameras"])
    log(f"{summary['frames']} frames x {len(dets)} views in {elapsed:.1f} s; wrote {out / 'detections'}")
    if as_json:
        summary.update(seconds=elapsed, detections=[d.summary() for d in dets.values()])
        print_json(summary)


detect.command_class = opt.config_command("detect", {"person": ("Whose detections go to OUT/detections", "")})
