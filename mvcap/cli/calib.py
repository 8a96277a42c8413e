"""``mvcap calib show|convert``: inspect a calibration, convert between formats."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from mvcap.calib.camera import Rig
from rich.markup import escape

from mvcap.calib.sanity import calibration_problems, check_rig
from mvcap.calib.io import FORMAT_NAMES, format_module, load_rig, output_format_for, save_rig
from mvcap.cli.common import log, print_json

app = typer.Typer(
    help="Inspect camera calibrations and convert between formats (" + ", ".join(FORMAT_NAMES) + ").",
    no_args_is_help=True,
)

_FORMAT_HELP = "Calibration format: " + ", ".join(FORMAT_NAMES) + " (default: recognised from the content)."
_UNITS_HELP = "Units of the file's translations (m, cm, mm), overriding the format's convention (and a rig.yaml's 'units')."
_CHECKS_HELP = "Use the calibration even if it looks implausible (wrong units, focal lengths, cameras facing away from each other)."


def rig_summary(rig: Rig) -> dict:
    """The JSON form of ``calib show``: cameras, distances (m), warnings, notes."""
    cams = []
    for c in rig:
        cams.append(
            {
                "name": c.name,
                "size": list(c.size),
                "fx": float(c.K[0, 0]),
                "fy": float(c.K[1, 1]),
                "cx": float(c.K[0, 2]),
                "cy": float(c.K[1, 2]),
                "skew": float(c.K[0, 1]),
                "model": "fisheye" if c.fisheye else "pinhole",
                "dist": c.dist.tolist(),
                "center_m": c.center.tolist(),
                "view_direction": c.view_direction.tolist(),
                "time_offset_s": c.time_offset,
                "video": c.video,
                "K": c.K.tolist(),
                "R": c.R.tolist(),
                "t_m": c.t.tolist(),
            }
        )
    return {
        "file": rig.source,
        "format": rig.format,
        "cameras": cams,
        "camera_names": rig.names,
        "distances_m": rig.distances().tolist(),
        "warnings": rig.warnings(),
        "notes": list(rig.notes),
    }


def _vec(v, fmt: str = "{:+.3f}") -> str:
    return "(" + ", ".join(fmt.format(x) for x in v) + ")"


@app.command("show")
def show(
    file: Path = typer.Argument(..., help="Calibration file (or EasyMocap folder)."),
    format: Optional[str] = typer.Option(None, "--format", "-f", help=_FORMAT_HELP),
    units: Optional[str] = typer.Option(None, "--units", help=_UNITS_HELP),
    calib_checks: bool = typer.Option(True, "--calib-checks/--no-calib-checks", help=_CHECKS_HELP),
    json_: bool = typer.Option(False, "--json", help="Print one JSON object on stdout instead of tables."),
) -> None:
    """Show the cameras of a calibration, their distances and any implausible values.

    An implausible calibration is shown, then refused (exit 2) as every command
    that uses it would refuse it, unless --no-calib-checks."""
    rig = load_rig(file, format=format, units=units, checks=False)
    problems = calibration_problems(rig)
    if json_:
        check_rig(rig, calib_checks)  # refused: the error object (with the problems) is the one JSON object
        print_json({**rig_summary(rig), "problems": problems})
        return
    out = Console(highlight=False)
    title = f"{file}  ({format_module(rig.format).TITLE}, {len(rig)} cameras)"
    table = Table(title=title, title_justify="left")
    for col in ("camera", "size", "fx / fy", "principal point", "distortion", "centre (m)", "viewing direction"):
        table.add_column(col)
    for c in rig:
        dist = "none" if not np.any(c.dist) else " ".join(f"{d:.3g}" for d in c.dist)
        if c.fisheye:
            dist = "fisheye " + dist
        table.add_row(
            c.name,
            f"{c.width}x{c.height}",
            f"{c.K[0, 0]:.1f} / {c.K[1, 1]:.1f}",
            f"({c.K[0, 2]:.1f}, {c.K[1, 2]:.1f})",
            dist,
            _vec(c.center, "{:+.3f}"),
            _vec(c.view_direction, "{:+.2f}"),
        )
    out.print(table)
    if len(rig) > 1:
        d = rig.distances()
        dt = Table(title="distances between camera centres (m)", title_justify="left")
        dt.add_column("")
        for n in rig.names:
            dt.add_column(n, justify="right")
        for i, n in enumerate(rig.names):
            dt.add_row(n, *("" if i == j else f"{d[i, j]:.3f}" for j in range(len(rig))))
        out.print(dt)
    for note in rig.notes:
        out.print(f"note: {note}", markup=False)
    warnings = rig.warnings()
    for w in warnings:
        out.print(f"[yellow]warning:[/] {w}", soft_wrap=True)
    for p in problems:
        out.print(f"[red]implausible:[/] {escape(p)}", soft_wrap=True)
    if not warnings and not problems:
        out.print("no warnings")
    check_rig(rig, calib_checks)


@app.command("convert")
def convert(
    src: Path = typer.Argument(..., metavar="IN", help="Calibration to read (file or EasyMocap folder)."),
    dst: Path = typer.Argument(..., metavar="OUT", help="Where to write; the extension picks the format unless --format is given."),
    format: Optional[str] = typer.Option(
        None, "--format", "-f", help="Output format: " + ", ".join(FORMAT_NAMES) + " (default: from OUT: .yaml rig, .toml, .json panoptic, .qca.txt, folder or intri.yml easymocap)."
    ),
    from_: Optional[str] = typer.Option(None, "--from", help="Input format (default: recognised from the content)."),
    units: Optional[str] = typer.Option(None, "--units", help=_UNITS_HELP),
    calib_checks: bool = typer.Option(True, "--calib-checks/--no-calib-checks", help=_CHECKS_HELP),
    json_: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
) -> None:
    """Convert a calibration to another format (written atomically, in metres)."""
    rig = load_rig(src, format=from_, units=units, checks=calib_checks)
    fmt = format_module(format).NAME if format else output_format_for(dst)
    notes = save_rig(rig, dst, format=fmt)
    for n in [*rig.notes, *notes]:
        log(f"note: {n}")
    for w in rig.warnings():
        log(f"warning: {w}")
    log(f"wrote {len(rig)} cameras to {dst} ({format_module(fmt).TITLE})")
    if json_:
        print_json({"input": str(src), "input_format": rig.format, "output": str(dst), "output_format": fmt, "cameras": rig.names, "notes": [*rig.notes, *notes]})
