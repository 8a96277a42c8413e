"""``mvcap train``: train the volumetric estimator on synthetic data.

A thin front for :mod:`mvcap.estimator.train`: the same YAML config and
``SECTION.KEY=VALUE`` overrides, plus a few options for the common ones.
Several processes: ``torchrun --nproc_per_node N -m mvcap.cli.main train ...``.
"""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli.common import log, print_json


def train(
    config: Path = typer.Argument(..., help="Training config (YAML with sections estimator, synthetic, loss, train); e.g. mvcap/estimator/configs/heatmaps_cpu.yaml."),
    overrides: list[str] = typer.Argument(None, help="SECTION.KEY=VALUE overrides, values parsed as YAML (e.g. train.steps=2000 estimator.aggregation=mean)."),
    out: Path = typer.Option(None, "-o", "--out", help="Run directory for checkpoints and metrics.jsonl (overrides train.out)."),
    steps: int = typer.Option(None, "--steps", help="Total optimiser steps (overrides train.steps)."),
    device: str = typer.Option(None, "--device", help="cpu or cuda (overrides train.device; under torchrun each process takes cuda:LOCAL_RANK)."),
    threads: int = typer.Option(None, "--threads", help="Torch CPU threads per process (overrides train.threads)."),
    resume: bool = typer.Option(None, "--resume/--no-resume", help="Continue from OUT/last.pt if it exists (default: train.resume, on)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Train (or resume training) the estimator; writes config.json, metrics.jsonl, last.pt and step_NNNNNN.pt."""
    import json

    from mvcap.estimator.train import DistInfo, load_run_config
    from mvcap.estimator.train import train as run_training

    extra = list(overrides or ())
    for key, value in (("out", out), ("steps", steps), ("device", device), ("threads", threads), ("resume", resume)):
        if value is not None:
            extra.append(f"train.{key}={json.dumps(str(value) if isinstance(value, Path) else value)}")
    run_config = load_run_config(config, extra)
    run_dir = run_training(run_config, log)
    if not DistInfo.from_env().is_main:
        return  # under torchrun only rank 0 reports
    last = _last_record(run_dir / "metrics.jsonl")
    if as_json:
        print_json({"out": str(run_dir), "checkpoint": str(run_dir / "last.pt"), "last": last})
    else:
        log(f"done: {run_dir / 'last.pt'} (step {last.get('step', 0)})")


def _last_record(path: Path) -> dict:
    import json

    if not path.exists():
        return {}
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    return json.loads(lines[-1]) if lines else {}
