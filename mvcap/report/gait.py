"""The report's gait section, from RUN/gait/ (``mvcap gait``): the trial, the parameters with their units (left,
right, both: mean ± SD over the included cycles), the cycles left out and why, and the joint angles over 0-100 %
of the cycle (each side's mean and mean ± SD). No section without RUN/gait/ (a run that is not a walk has none:
``mvcap gait`` writes nothing then), a note in its place when gait/ is from an earlier fit."""

from __future__ import annotations

import csv
import json
from html import escape
from pathlib import Path

import numpy as np

from mvcap.io.rundir import sha256_file
from mvcap.report.svg import line_plot

#: the angle curves drawn (cycles.npz's names without the side), OpenSim's or SMPL's
CURVES = (
    ("Hip flexion", ("hip_flexion",)),
    ("Knee flexion", ("knee_angle", "knee_flexion")),
    ("Ankle dorsiflexion", ("ankle_angle", "ankle_dorsiflexion")),
)


def _cell(row: dict | None) -> str:
    """A parameters.csv row's "mean ± SD" (3 and 2 significant digits), "" without a value."""
    if row is None or not row["mean"]:
        return ""
    return escape(f"{float(row['mean']):.3g}" + (f" ± {float(row['sd']):.2g}" if row["sd"] else ""))


def _table(rows: list[dict]) -> str:
    by = {(r["parameter"], r["side"]): r for r in rows}
    lines = []
    for name in dict.fromkeys(r["parameter"] for r in rows):
        unit = next(r["unit"] for r in rows if r["parameter"] == name)
        cells = "".join(f"<td>{_cell(by.get((name, s)))}</td>" for s in ("left", "right", "both"))
        lines.append(f"<tr><td>{escape(name)}</td><td>{escape(unit)}</td>{cells}</tr>")
    head = "<tr><th>parameter</th><th>unit</th><th>left</th><th>right</th><th>both</th></tr>"
    return f"<div class='scroll'><table>{head}{''.join(lines)}</table></div>"


def _plots(cycles: Path) -> list[str]:
    out = []
    with np.load(cycles, allow_pickle=False) as z:
        pct, source = z["percent"], str(z["angle_source"])
        for title, names in CURVES:
            series = {}
            for side in ("left", "right"):
                key = next((f"angle_{side}_{n}" for n in names if f"angle_{side}_{n}_mean" in z.files), None)
                if key is None or not np.isfinite(z[key + "_mean"]).any():
                    continue
                mean, sd = z[key + "_mean"], z[key + "_sd"]
                series[f"{side} mean"] = (pct, mean)
                if np.isfinite(sd).any():
                    series[f"{side} ± SD"] = (pct, mean + sd)
                    series[f"{side} − SD"] = (pct, mean - sd)
            if series:
                out.append(
                    line_plot(series, f"{title} over the gait cycle ({source})", "% of the gait cycle", "degrees")
                )
    return out


def gait_section(run: str | Path) -> str:
    """The section's HTML from RUN/gait/, "" without it."""
    d = Path(run) / "gait"
    if not (d / "summary.json").is_file() or not (d / "parameters.csv").is_file():
        return ""
    summary = json.loads((d / "summary.json").read_text(encoding="utf-8"))
    if summary.get("smpl_sha256") != sha256_file(Path(run) / "smpl.npz"):
        return (
            "<h2>Gait</h2><p><b>gait/ is from an earlier fit</b> of this run directory, so its figures are not shown. "
            "Run <code>mvcap gait RUN</code> again for this fit.</p>"
        )
    with open(d / "parameters.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    notes = "".join(f"<li>{escape(n)}</li>" for n in summary.get("notes", [])) or "<li>none</li>"
    cycles = summary.get("cycles", {})
    feet = summary.get("feet_on_floor") or {}
    stance = (
        f" In stance the contact points are {100 * feet['height_median_m']:.1f} cm from the floor and slide at "
        f"{100 * feet['slide_median_m_s']:.1f} cm/s (medians)."
        if feet.get("samples")
        else ""
    )
    return (
        f"<h2>Gait</h2><p>{escape(summary['trial'])} walk: {summary['events']} gait events, "
        f"{cycles.get('included', 0)} of {cycles.get('found', 0)} cycles in the averages (mean ± SD over them; "
        "cadence and gait speed over both sides are the trial's); files in gait/ (events.csv, parameters.csv, "
        f"cycles.npz); joint angles: {escape(summary['angle_source'])}.{stance}</p>"
        + _table(rows)
        + f"<p>Notes:</p><ul>{notes}</ul>"
        + "".join(_plots(d / "cycles.npz"))
    )
