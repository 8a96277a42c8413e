"""``mvcap gait``: gait events, spatiotemporal parameters and cycle-normalised joint angles of a walking run."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import console, log, print_json, settings_command


@dataclass(frozen=True)
class GaitOptions:
    """``mvcap gait``'s argument and options (each field's default is its typer declaration)."""

    run: Path = typer.Argument(
        ..., help="A finished run directory (from 'mvcap run'; one person's), or a smpl.npz by itself."
    )
    body_model: Path = opt.body_model(use=": with a smpl.npz given by itself, the model that poses it")
    as_json: bool = opt.as_json("the summary and every parameter row as one JSON object")


@settings_command(GaitOptions)
def gait(given: GaitOptions) -> None:
    """Write RUN/gait/: events.csv (heel strikes, toe offs), parameters.csv (cadence, speed, step and stride length,
    step width, stance / swing / double support, left and right, mean and SD, symmetry indices) and cycles.npz
    (the cycles and the joint angles over 0-100 % of the cycle). A trial that is not a walk: exit 2, nothing written."""
    from rich.table import Table

    from mvcap.gait.analysis import analyse_run, summary, write_gait

    if (given.run / "run.json").is_file():
        from mvcap.io.rundir import RunDir

        RunDir.open(given.run).require_one_person("mvcap gait")
    analysis, folder = analyse_run(given.run, given.body_model)
    out = write_gait(analysis, folder)
    if (folder / "run.json").is_file() and (folder / "report.html").is_file():
        from mvcap.report.html import add_opensim_to_report  # rewrites the report with its OpenSim and gait sections

        log(f"report: added the gait section to {add_opensim_to_report(folder)}")
    for note in analysis.notes:
        log(f"note: {note}")
    included = sum(c.included for c in analysis.cycles)
    log(
        f"gait: {analysis.trial} walk, {len(analysis.events)} events, {included} of {len(analysis.cycles)} cycles "
        f"in the averages ({analysis.angle_source} angles); wrote {out}/"
    )
    if given.as_json:
        print_json({"out": str(out), **summary(analysis), "parameters": analysis.rows})
        return
    t = Table(title=f"gait parameters ({analysis.trial}, mean ± SD over the included cycles)")
    for col in ("parameter", "unit", "left", "right", "both"):
        t.add_column(col, justify="left" if col in ("parameter", "unit") else "right")
    by = {(r["parameter"], r["side"]): r for r in analysis.rows}
    for name in dict.fromkeys(r["parameter"] for r in analysis.rows):
        cells = [_cell(by.get((name, s))) for s in ("left", "right", "both")]
        t.add_row(name, next(r["unit"] for r in analysis.rows if r["parameter"] == name), *cells)
    console.print(t)


def _cell(row: dict | None) -> str:
    import math

    if row is None or not math.isfinite(row["mean"]):
        return ""
    return f"{row['mean']:.3g}" + (f" ± {row['sd']:.2g}" if math.isfinite(row["sd"]) else "")
