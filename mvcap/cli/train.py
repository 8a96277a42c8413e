"""``mvcap train``: train the volumetric estimator on synthetic data.

A thin front for :mod:`mvcap.training.train`: the same YAML config and
``SECTION.KEY=VALUE`` overrides, plus a few options for the common ones.
Several processes: ``torchrun --nproc_per_node N -m mvcap.cli.main train ...``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, settings_command


def train(
    config: Path = typer.Argument(
        ...,
        help="Training config (YAML with sections estimator, synthetic, loss, train), e.g. mvcap/estimator/configs/heatmaps_cpu.yaml; '-' for the defaults.",
    ),
    overrides: list[str] = typer.Argument(
        None,
        help="SECTION.KEY=VALUE overrides, values parsed as YAML (e.g. train.steps=2000 estimator.aggregation=mean).",
    ),
    out: Path = opt.out(None, "Run directory for checkpoints and metrics.jsonl (overrides train.out)."),
    steps: int = typer.Option(None, "--steps", help="Total optimiser steps (overrides train.steps)."),
    device: str = opt.device(None, " (overrides train.device; under torchrun each process takes cuda:LOCAL_RANK)"),
    threads: int = opt.threads("train.threads, else torch's"),
    resume: bool = typer.Option(
        None, "--resume/--no-resume", help="Continue from OUT/last.pt if it exists (default: train.resume, on)."
    ),
    as_json: bool = opt.as_json(),
) -> None:
    """Train (or resume training) the estimator; writes config.json, metrics.jsonl, last.pt and step_NNNNNN.pt."""
    import json

    from mvcap.training.train import DistInfo, load_run_config
    from mvcap.training.train import train as run_training

    extra = list(overrides or ())
    for key, value in (("out", out), ("steps", steps), ("device", device), ("threads", threads), ("resume", resume)):
        if value is not None:
            extra.append(f"train.{key}={json.dumps(str(value) if isinstance(value, Path) else value)}")
    run_config = load_run_config(None if str(config) == "-" else config, extra)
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


@dataclass(frozen=True)
class ValidateOptions:
    """``mvcap validate``'s argument and options (each field's default is its typer declaration)."""

    weights: str = typer.Argument(
        "default", help="Estimator weights file or training checkpoint ('default': the shipped weights)."
    )
    samples: int = typer.Option(512, "--samples", help="Held-out synthetic samples to score.")
    num_views: int = typer.Option(4, "--num-views", help="Cameras per sample.")
    seed: int = typer.Option(
        None, "--seed", help="Seed of the held-out draw (default: mvcap's validation seed, never used in training)."
    )
    method: str = typer.Option(
        "multiview",
        "--method",
        help="multiview (all views at once) or per_view_average (the paper's averaging baseline: one view at a time, parameters averaged).",
    )
    batch_size: int = opt.batch_size(32)
    threads: int = opt.threads("torch's")
    bf16: bool = typer.Option(
        False, "--bf16", help="Run the network's CNNs under bfloat16 autocast (the geometry stays float32)."
    )
    keypoint_set: str = opt.keypoint_set(
        "The detector's keypoint set the 2D are drawn for",
        "the first the weights read; see run.json or mvcap validate --json for the list",
    )
    as_json: bool = opt.as_json("the scores as JSON")


@settings_command(ValidateOptions)
def validate(given: ValidateOptions) -> None:
    """Score estimator weights on held-out synthetic multi-view samples: MPJPE / PA-MPJPE (mm, 24 joints), per pose source."""
    import torch

    from mvcap.cli.common import console, progress
    from mvcap.training.validation import VALIDATION_SEED, ValidationSettings
    from mvcap.training.validation import validate as run_validation
    from mvcap.estimator.weights import load_estimator

    weights, method, num_views = given.weights, given.method, given.num_views
    if given.threads is not None:
        torch.set_num_threads(max(1, given.threads))
    net, config = load_estimator(weights)
    settings = ValidationSettings(
        samples=given.samples,
        views=num_views,
        seed=VALIDATION_SEED if given.seed is None else given.seed,
        method=method,
        batch_size=given.batch_size,
        bf16=given.bf16,
        source=given.keypoint_set,
    )
    with progress(f"validating ({method})", given.samples, "samples") as bar:
        result = run_validation(net, config, settings, progress=bar.advance)
    if given.as_json:
        print_json({"weights": str(weights), **result.to_dict()})
        return
    from rich.table import Table

    table = Table(
        title=f"{weights}: {result.source} keypoints, {method}, {num_views} views, seed {result.seed}, {result.precision}"
    )
    for col in ("poses", "samples", "MPJPE mm", "root-aligned mm", "PA-MPJPE mm"):
        table.add_column(col, justify="right" if col != "poses" else "left")
    for name, s in result.per_source.items():
        table.add_row(
            name, str(s["samples"]), f"{s['mpjpe_mm']:.1f}", f"{s['root_mpjpe_mm']:.1f}", f"{s['pa_mpjpe_mm']:.1f}"
        )
    table.add_row(
        "[bold]all",
        str(result.samples),
        f"[bold]{result.mpjpe_mm:.1f}",
        f"[bold]{result.root_mpjpe_mm:.1f}",
        f"[bold]{result.pa_mpjpe_mm:.1f}",
    )
    console.print(table)
    log(
        f"everyday motions only: {result.motions_mpjpe_mm:.1f} / {result.motions_pa_mpjpe_mm:.1f} mm; pelvis error {result.pelvis_mm:.1f} mm"
    )
