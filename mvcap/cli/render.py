"""``mvcap render``: overlay videos of a finished run (the fitted mesh drawn over every view)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, progress, settings_command


@dataclass(frozen=True)
class RenderOptions:
    """``mvcap render``'s argument and options (each field's default is its typer declaration)."""

    run: Path = typer.Argument(..., help="A finished run directory (from 'mvcap run').")
    out: Path = opt.out(None, "Output folder (default: RUN/overlays).")
    views: str = typer.Option(None, "--views", help="Comma-separated camera names (default: every camera).")
    with_mosaic: bool = typer.Option(False, "--mosaic", help="Also write mosaic.mp4, a grid of all views.")
    skeleton: bool = typer.Option(False, "--skeleton", help="Draw the fitted model keypoints and their skeleton.")
    parts: bool = typer.Option(
        False, "--parts", help="Colour the mesh by body part (the skinning weights' main joint)."
    )
    alpha: float = typer.Option(0.6, "--alpha", help="Mesh opacity, 0-1.")
    force: bool = typer.Option(
        False,
        "--force",
        help="Draw over the videos even if they are not the files the run was made from (sha256 in run.json).",
    )
    as_json: bool = opt.as_json()


@settings_command(RenderOptions)
def render(given: RenderOptions) -> None:
    """Write RUN/overlays/CAM.mp4 (and mosaic.mp4): each view's video with the fitted body drawn over it."""
    from mvcap.render.overlays import RenderSettings, prepare_render, render_job

    run, views = given.run, given.views
    names = tuple(v.strip() for v in views.split(",") if v.strip()) if views else None
    settings = RenderSettings(names, given.with_mosaic, given.skeleton, given.parts, given.alpha, force=given.force)
    job = prepare_render(run, given.out, settings)
    with progress("rendering", job.n_frames, "frames") as bar:
        summary = render_job(job, advance=bar.advance)
    for fault in summary.faults:
        log(f"warning: {fault}")
    log(f"render: wrote {len(summary.videos)} video(s) of {summary.frames} frames to {summary.out_dir}")
    if given.as_json:
        print_json(
            {
                "run": str(run),
                "out": str(summary.out_dir),
                "frames": summary.frames,
                "videos": {k: str(v) for k, v in summary.videos.items()},
            }
        )
