"""The command-line options that several commands share: one name, one meaning, one help text.

Each function returns a fresh ``typer.Option`` for a command's signature. Where commands differ only in
a default (``--batch-size``, ``--estimator``), the default is the argument; where they differ in what
the default is made of, ``default`` is a few words of help. A name here means the same everywhere:

- ``--keypoints DIR``: a folder of precomputed 2D keypoints (never a switch: ``render --skeleton`` draws them);
- ``--views NAMES``: camera names (a count is ``--num-views N``);
- ``--threads N``: CPU threads of this process's torch and detector;
- ``--batch-size N``: samples (frames) per estimator forward pass;
- ``--device cpu|cuda``: where torch runs the estimator (or training).

Importing this module imports typer only (``mvcap COMMAND --help`` stays fast).
"""

from __future__ import annotations

from pathlib import Path

import typer


def calib(required: bool = True):
    """``--calib FILE``."""
    extra = "" if required else "; required unless the --config file names it"
    return typer.Option(... if required else None, "--calib", help=f"Calibration file (any supported format){extra}.")


def offset():
    """``--offset CAM=SECONDS`` (repeatable)."""
    return typer.Option(None, "--offset", help="CAM=SECONDS time offset of that camera (overrides the calibration's). Repeatable.")


def fps(default: str = "the slowest camera's"):
    """``--fps RATE``, the output timeline's frame rate."""
    return typer.Option(None, "--fps", help=f"Output frame rate (default: {default}).")


def mapping():
    """``--map NAME=FILE`` (repeatable)."""
    return typer.Option(None, "--map", help="NAME=FILE: pair a camera with a video (or keypoint folder) explicitly. Repeatable.")


def keypoints():
    """``--keypoints DIR``."""
    return typer.Option(None, "--keypoints", help="Folder of precomputed 2D keypoints (OpenPose JSON or mvcap NPZ per camera) instead of detecting.")


def tracking():
    """``--tracking/--no-tracking``."""
    return typer.Option(True, "--tracking/--no-tracking", help="Follow the person from frame to frame (the person detector runs only when lost; with --max-people 1; several people are always tracked).")


def max_people():
    """``--max-people N``."""
    return typer.Option(4, "--max-people", help="People detected and tracked per view (1: one person per view, the old single-person tracker).")


def person(what: str = "Who is reconstructed", everyone: str = ", or all (everyone, each under OUT/people/ID/)"):
    """``--person auto|ID|all`` (``everyone``: how ``all`` reads for the command; "" where it has no ``all``)."""
    return typer.Option("auto", "--person", help=f"{what} when several people are in view: auto (the person seen by the most views for the longest), an id listed in run.json{everyone}.")


def threads(default: str = "every core on machines with up to 4 cores, else all but 2"):
    """``--threads N``."""
    return typer.Option(None, "--threads", min=1, help=f"CPU threads of this process's torch and detector (default: {default}).")


def units():
    """``--units m|cm|mm``."""
    return typer.Option(None, "--units", help="Units of the calibration's translations (m, cm, mm), overriding the file's.")


def calib_checks():
    """``--calib-checks/--no-calib-checks``."""
    return typer.Option(True, "--calib-checks/--no-calib-checks", help="Refuse an implausible calibration (wrong units, focal lengths, cameras facing away); --no-calib-checks uses it as it is.")


def body_model(default: str = "$MVCAP_BODY_MODEL, else the embedded model"):
    """``--body-model PATH``."""
    return typer.Option(None, "--body-model", help=f"SMPL-format model file (.pkl/.npz) or folder (default: {default}).")


def refine():
    """``--refine/--no-refine``."""
    return typer.Option(True, "--refine/--no-refine", help="Multi-view refinement of the body (off: fit to the triangulated keypoints only).")


def fit_filter():
    """``--filter`` of the fitted body."""
    return typer.Option("none", "--filter", help="Temporal filter of the fitted body: none, butterworth (6 Hz, zero-phase) or one-euro.")


def export(default: str | None, note: str = ""):
    """``--export FMT,...``."""
    from mvcap.export.registry import EXPORTS

    return typer.Option(default, "--export", help=f"Comma-separated outputs: {', '.join(EXPORTS)}{note}.")


def estimator(default: Path | None):
    """``--estimator WEIGHTS``."""
    return typer.Option(
        default, "--estimator",
        help="Weights of the learned estimator, which starts the fit and anchors it where the 2D evidence is weak: 'default' (the shipped ones, "
             "the default), a file from mvcap train, or 'none' (the body placed on the triangulated keypoints, no anchor).",
    )


def batch_size(default: int):
    """``--batch-size N``."""
    return typer.Option(default, "--batch-size", min=1, help="Samples (frames) per estimator forward pass.")


def device(default: str | None = "cpu", note: str = ""):
    """``--device cpu|cuda``."""
    return typer.Option(default, "--device", help=f"Where torch runs the estimator: cpu or cuda{note}.")


def as_json(what: str = "one JSON summary"):
    """``--json``."""
    return typer.Option(False, "--json", help=f"Print {what} on stdout.")

