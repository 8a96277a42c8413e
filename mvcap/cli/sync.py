"""``mvcap sync``: build, print and save the sync table of a set of videos."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import typer
from rich.table import Table
from rich.text import Text

from mvcap.cli import options as opt
from mvcap.cli.common import console, log, parse_assignments, print_json, progress, settings_command
from mvcap.errors import MvcapInputError


LOW_CONFIDENCE = 0.5


@dataclass(frozen=True)
class SyncOptions:
    """``mvcap sync``'s arguments and options (each field's default is its declaration)."""

    videos: list[Path] = typer.Argument(..., help="One video per camera (matched to cameras by name).")
    calib: Path = opt.calib()
    out: Path = opt.out(Path("sync.npz"), "Where to write the table: a .npz file, or a folder (gets sync.npz).")
    offset: list[str] = opt.offset()
    fps: float = opt.fps()
    mapping: list[str] = opt.mapping()
    auto: bool = typer.Option(
        False, "--auto", help="Estimate the offsets from the person's motion (detects the person in every view first)."
    )
    rows: int = typer.Option(10, "--rows", help="How many table rows to print (first and last).")
    units: str = opt.units()
    calib_checks: bool = opt.calib_checks()
    as_json: bool = opt.as_json()


def _print_tables(table, summary: list[dict], rows: int) -> None:
    """The cameras' table (offset s, fps, frames, missing, max |Δt| ms) and the sync table's first and last
    ``rows`` output frames (each camera's source frame and |Δt| in ms), on stderr."""
    cams = Table(title=f"{table.n_frames} output frames at {table.fps:.3f} fps")
    for col in ("camera", "offset (s)", "fps", "frames", "missing", "max |Δt| (ms)"):
        cams.add_column(col, justify="left" if col == "camera" else "right")
    for r in summary:
        cams.add_row(
            Text(r["camera"]),
            f"{r['offset_s']:+.4f}",
            f"{r['fps']:.3f}",
            str(r["frames"]),
            str(r["missing"]),
            f"{1000 * r['max_dt_s']:.2f}",
        )
    console.print(cams)
    t = Table(title="sync table (source frame / |Δt| ms; - = no frame)")
    t.add_column("frame", justify="right")
    t.add_column("time (s)", justify="right")
    for name in table.camera_names:
        t.add_column(Text(name), justify="right")  # Text: a camera's name is never rich markup
    T = table.n_frames
    shown = list(range(T)) if T <= 2 * rows else list(range(rows)) + [-1] + list(range(T - rows, T))
    for i in shown:
        if i < 0:
            t.add_row("…", "…", *["…"] * len(table.camera_names))
            continue
        cells = [
            ("-" if table.source_index[i, v] < 0 else f"{table.source_index[i, v]} / {1000 * table.dt[i, v]:.1f}")
            for v in range(len(table.camera_names))
        ]
        t.add_row(str(i), f"{table.times[i]:.4f}", *cells)
    console.print(t)


@settings_command(SyncOptions)
def sync(o: SyncOptions) -> None:
    """Print the sync table (output time -> each camera's frame and |Δt|) and write it."""
    from mvcap.run.inputs import load_inputs
    from mvcap.sync.stage import auto_sync, compute_sync
    from mvcap.run.sections import SyncSettings

    fps = o.fps
    if fps is not None and not fps > 0:
        raise MvcapInputError(
            f"--fps {fps:g}: expected a positive frame rate (leave --fps out for the slowest camera's rate)"
        )
    settings = SyncSettings(parse_assignments(o.offset, "--offset", float), fps)
    inputs = load_inputs(o.videos, o.calib, parse_assignments(o.mapping, "--map"), o.units, o.calib_checks)
    for w in inputs.warnings:
        log(f"warning: {w}")
    out = o.out
    path = out / "sync.npz" if (out.is_dir() or out.suffix == "") else out
    estimate = None
    if o.auto:
        plot = path.with_name(path.stem + "_auto.png")
        table, estimate = auto_sync(inputs.rig, inputs.videos, settings.offsets, settings.fps, log, progress, plot)
        for name, rec in estimate.as_dict().items():
            log(
                f"auto sync: {name}: {rec['offset_s']:+.4f} s relative to the start offsets (confidence {rec['confidence']:.2f}, {rec['method']})"
            )
            if rec["confidence"] < LOW_CONFIDENCE:
                log(
                    f"warning: auto sync: camera '{name}' has low confidence ({rec['confidence']:.2f} < {LOW_CONFIDENCE}); "
                    "the motion may be too short or too periodic to tell; check the correlation plot or pass --offset"
                )
        log(f"wrote the correlation curves to {plot}")
    else:
        notes: list[str] = []
        table = compute_sync(inputs.rig, inputs.videos, settings.offsets, settings.fps, notes)
        for w in notes:
            log(f"warning: {w}")
        inputs = type(inputs)(inputs.rig, inputs.videos, tuple(inputs.warnings) + tuple(notes))
    table.save(path)
    summary = table.summary()
    if o.as_json:
        print_json(
            {
                "out": str(path),
                "frames": table.n_frames,
                "fps": table.fps,
                "cameras": summary,
                "warnings": list(inputs.warnings),
                "auto": estimate.as_dict() if estimate is not None else None,
            }
        )
        return
    _print_tables(table, summary, o.rows)
    log(f"wrote {path}")
