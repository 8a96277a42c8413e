"""``mvcap sync``: build, print and save the sync table of a set of videos."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from mvcap.cli.common import console, log, parse_assignments, print_json
from mvcap.pipeline import SyncSettings, compute_sync, load_inputs


def sync(
    videos: list[Path] = typer.Argument(..., help="One video per camera (matched to cameras by name)."),
    calib: Path = typer.Option(..., "--calib", help="Calibration file (any supported format)."),
    out: Path = typer.Option(Path("sync.npz"), "-o", "--out", help="Where to write the table: a .npz file, or a folder (gets sync.npz)."),
    offset: list[str] = typer.Option(None, "--offset", help="CAM=SECONDS added to that camera's times (overrides the calibration). Repeatable."),
    fps: float = typer.Option(None, "--fps", help="Output frame rate (default: the slowest camera's)."),
    mapping: list[str] = typer.Option(None, "--map", help="NAME=FILE: pair a camera with a video explicitly. Repeatable."),
    rows: int = typer.Option(10, "--rows", help="How many table rows to print (first and last)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Print the sync table (output time -> each camera's frame and |Δt|) and write it."""
    settings = SyncSettings(parse_assignments(offset, "--offset", float), fps)
    inputs = load_inputs(videos, calib, parse_assignments(mapping, "--map"))
    for w in inputs.warnings:
        log(f"warning: {w}")
    table = compute_sync(inputs, settings)
    path = out / "sync.npz" if (out.is_dir() or out.suffix == "") else out
    table.save(path)
    summary = table.summary()
    if as_json:
        print_json({"out": str(path), "frames": table.n_frames, "fps": table.fps, "cameras": summary, "warnings": list(inputs.warnings)})
        return
    cams = Table(title=f"{table.n_frames} output frames at {table.fps:.3f} fps")
    for col in ("camera", "offset (s)", "fps", "frames", "missing", "max |Δt| (ms)"):
        cams.add_column(col, justify="left" if col == "camera" else "right")
    for r in summary:
        cams.add_row(r["camera"], f"{r['offset_s']:+.4f}", f"{r['fps']:.3f}", str(r["frames"]), str(r["missing"]), f"{1000 * r['max_dt_s']:.2f}")
    console.print(cams)
    t = Table(title="sync table (source frame / |Δt| ms; - = no frame)")
    t.add_column("frame", justify="right")
    t.add_column("time (s)", justify="right")
    for name in table.camera_names:
        t.add_column(name, justify="right")
    T = table.n_frames
    shown = list(range(T)) if T <= 2 * rows else list(range(rows)) + [-1] + list(range(T - rows, T))
    for i in shown:
        if i < 0:
            t.add_row("…", "…", *["…"] * len(table.camera_names))
            continue
        cells = [("-" if table.source_index[i, v] < 0 else f"{table.source_index[i, v]} / {1000 * table.dt[i, v]:.1f}") for v in range(len(table.camera_names))]
        t.add_row(str(i), f"{table.times[i]:.4f}", *cells)
    console.print(t)
    log(f"wrote {path}")
