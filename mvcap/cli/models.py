"""``mvcap models fetch|import|list``: the bundled detector's model files."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from mvcap.cli import options as opt
from mvcap.cli.common import console, log, print_json
from mvcap.detect import models as M

app = typer.Typer(
    help="The BlazePose model files (Apache-2.0, from the mediapipe wheel): fetch, import, list.",
    no_args_is_help=True,
    rich_markup_mode=None,
)


@app.command("fetch")
def fetch(as_json: bool = opt.as_json()) -> None:
    """Download mediapipe==0.10.21 with pip (wheel only, no dependencies) and install its two BlazePose models."""
    paths = M.installed_paths()
    if paths is not None:
        log(f"BlazePose models already installed in {M.model_dir()}")
    else:
        paths = M.fetch(log)
        log(f"installed in {M.model_dir()} (licence: {M.LICENSE_NAME}, see LICENSE and PROVENANCE.json there)")
    if as_json:
        print_json({"dir": str(M.model_dir()), "files": {k: str(v) for k, v in paths.items()}})


@app.command("import")
def import_(
    files: list[Path] = typer.Argument(..., help="A mediapipe wheel, the .tflite files, or a folder holding them."),
    as_json: bool = opt.as_json(),
) -> None:
    """Install the models from local files (for machines without network); sha256 is checked."""
    paths = M.import_files(list(files), log)
    missing = [r["name"] for r in M.status() if not r["ok"]]
    if missing:
        log(f"note: still missing {', '.join(missing)}; import that file too")
    if as_json:
        print_json({"dir": str(M.model_dir()), "files": {k: str(v) for k, v in paths.items()}, "missing": missing})


@app.command("list")
def list_(as_json: bool = opt.as_json()) -> None:
    """Show which model files are installed, where, and whether their sha256 is right."""
    rows = M.status()
    prov = M.provenance()
    if as_json:
        print_json({"dir": str(M.model_dir()), "models": rows, "provenance": prov})
        return
    t = Table(title=f"BlazePose models in {M.model_dir()}")
    for col in ("file", "role", "status"):
        t.add_column(col)
    for r in rows:
        st = "[green]ok[/]" if r["ok"] else ("[red]sha256 mismatch[/]" if r["installed"] else "[yellow]missing[/]")
        t.add_row(r["name"], r["role"], st)
    console.print(t)
    if prov:
        log(
            f"from {prov.get('package')} ({prov.get('license')}), imported from {prov.get('imported_from')} on {prov.get('date')}"
        )
    if not all(r["ok"] for r in rows):
        log("run 'mvcap models fetch' (or 'mvcap models import FILE' offline)")
