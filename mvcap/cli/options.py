"""The command-line options that several commands share: one name, one meaning, one help text.

Each function returns a fresh ``typer.Option`` for a command's signature. Where commands differ only in
a default (``--batch-size``, ``--estimator``), the default is the argument; where they differ in what
the default is made of, ``default`` is a few words of help. A name here means the same everywhere:

- ``--keypoints DIR``: a folder of precomputed 2D keypoints (never a switch: ``render --skeleton`` draws them);
- ``--views NAMES``: camera names (a count is ``--num-views N``);
- ``--threads N``: CPU threads of this process's torch and detector;
- ``--batch-size N``: samples (frames) per estimator forward pass;
- ``--device cpu|cuda``: where torch runs the estimator (or training);
- ``--keypoint-set NAME``: a detector's keypoint set (``mvcap validate``'s former ``--source``);
- ``--export FMT,...``: the formats to write (``mvcap export``'s former ``--format``);
- ``--filter``: the fitted body's temporal filter (opensim's marker low-pass is ``--marker-filter``);
- ``--board SPEC``: a board description (synth's switch is ``--board-capture``);
- ``--intrinsics FILE``: a calibration that gives the intrinsics (refine's choice is ``--refine-intrinsics``);
- ``-o/--out PATH``: where the command writes.

A name that a function here defines is defined by that function wherever it appears, and any other name that
several commands use has one type there (tests/test_cli_flags.py walks every command). A flag that was renamed
stays in :data:`RENAMED`: :func:`mvcap.cli.main.entry` refuses the old spelling with exit 2 and names the new one,
rather than keeping an alias alive.

Importing this module imports typer only (``mvcap COMMAND --help`` stays fast).
"""

from __future__ import annotations

import functools
import weakref
from pathlib import Path

import typer

#: Renamed flags: command ("export", "calib refine"; "" for every command) -> {old spelling: new spelling}.
RENAMED: dict[str, dict[str, str]] = {
    "opensim": {"--filter": "--marker-filter"},
    "calib refine": {"--intrinsics": "--refine-intrinsics"},
    "synth": {"--board": "--board-capture"},
    "export": {"--format": "--export", "-f": "--export"},
    "body show": {"--output": "--out"},
    "validate": {"--source": "--keypoint-set", "--views": "--num-views"},
    "render": {"--keypoints": "--skeleton"},
}

#: the option each function below made -> that function's name (what the flag test checks a shared name against)
FACTORY_OF: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _shared(factory):
    """Record every option ``factory`` makes in :data:`FACTORY_OF`."""

    @functools.wraps(factory)
    def make(*args, **kwargs):
        info = factory(*args, **kwargs)
        FACTORY_OF[info] = factory.__name__
        return info

    return make


@_shared
def calib(required: bool = True):
    """``--calib FILE``."""
    extra = "" if required else "; required unless the --config file names it"
    return typer.Option(... if required else None, "--calib", help=f"Calibration file (any supported format){extra}.")


@_shared
def offset():
    """``--offset CAM=SECONDS`` (repeatable)."""
    return typer.Option(None, "--offset", help="CAM=SECONDS time offset of that camera (overrides the calibration's). Repeatable.")


@_shared
def fps(default: str = "the slowest camera's", what: str = "Output frame rate", value: float | None = None):
    """``--fps RATE``: the frame rate (Hz) of what the command writes (``value``: the default rate, if any)."""
    return typer.Option(value, "--fps", help=f"{what} (default: {default}).")


@_shared
def mapping():
    """``--map NAME=FILE`` (repeatable)."""
    return typer.Option(None, "--map", help="NAME=FILE: pair a camera with a video (or keypoint folder) explicitly. Repeatable.")


@_shared
def keypoints():
    """``--keypoints DIR``."""
    return typer.Option(None, "--keypoints", help="Folder of precomputed 2D keypoints (OpenPose JSON or mvcap NPZ per camera) instead of detecting.")


@_shared
def tracking():
    """``--tracking/--no-tracking``."""
    return typer.Option(True, "--tracking/--no-tracking", help="Follow the person from frame to frame (the person detector runs only when lost; with --max-people 1; several people are always tracked).")


@_shared
def max_people():
    """``--max-people N``."""
    return typer.Option(4, "--max-people", help="People detected and tracked per view (1: one person per view, the old single-person tracker).")


@_shared
def person(what: str = "Who is reconstructed", everyone: str = ", or all (everyone, each under OUT/people/ID/)"):
    """``--person auto|ID|all`` (``everyone``: how ``all`` reads for the command; "" where it has no ``all``)."""
    return typer.Option("auto", "--person", help=f"{what} when several people are in view: auto (the person seen by the most views for the longest), an id listed in run.json{everyone}.")


@_shared
def threads(default: str = "every core on machines with up to 4 cores, else all but 2"):
    """``--threads N``."""
    return typer.Option(None, "--threads", min=1, help=f"CPU threads of this process's torch and detector (default: {default}).")


@_shared
def units(overriding: str = "the file's"):
    """``--units m|cm|mm``."""
    return typer.Option(
        None, "--units", help=f"Units of the calibration's translations (m, cm, mm), overriding {overriding}."
    )


@_shared
def calib_checks(refuse: str = "an implausible calibration (wrong units, focal lengths, cameras facing away)"):
    """``--calib-checks/--no-calib-checks`` (``refuse``: what the checks refuse, for the command)."""
    return typer.Option(
        True, "--calib-checks/--no-calib-checks", help=f"Refuse {refuse}; --no-calib-checks uses it as it is."
    )


@_shared
def body_model(default: str = "$MVCAP_BODY_MODEL, else the embedded model", use: str = ""):
    """``--body-model PATH`` (``use``: what the command does with it, e.g. ": the one whose mean shape ...")."""
    return typer.Option(
        None, "--body-model", help=f"SMPL-format model file (.pkl/.npz) or folder{use} (default: {default})."
    )


@_shared
def refine():
    """``--refine/--no-refine``."""
    return typer.Option(True, "--refine/--no-refine", help="Multi-view refinement of the body (off: fit to the triangulated keypoints only).")


@_shared
def fit_filter():
    """``--filter`` of the fitted body."""
    return typer.Option("none", "--filter", help="Temporal filter of the fitted body: none, butterworth (6 Hz, zero-phase) or one-euro.")


@_shared
def export(default: str | None = None, note: str = ""):
    """``--export FMT,...``."""
    from mvcap.export.registry import EXPORTS

    return typer.Option(default, "--export", help=f"Comma-separated outputs: {', '.join(EXPORTS)}{note}.")


@_shared
def estimator(default: Path | None):
    """``--estimator WEIGHTS``."""
    return typer.Option(
        default, "--estimator",
        help="Weights of the learned estimator, which starts the fit and anchors it where the 2D evidence is weak: 'default' (the shipped ones, "
             "the default), a file from mvcap train, or 'none' (the body placed on the triangulated keypoints, no anchor).",
    )


@_shared
def batch_size(default: int):
    """``--batch-size N``."""
    return typer.Option(default, "--batch-size", min=1, help="Samples (frames) per estimator forward pass.")


@_shared
def device(default: str | None = "cpu", note: str = ""):
    """``--device cpu|cuda``."""
    return typer.Option(default, "--device", help=f"Where torch runs the estimator: cpu or cuda{note}.")


@_shared
def as_json(what: str = "one JSON summary"):
    """``--json``."""
    return typer.Option(False, "--json", help=f"Print {what} on stdout.")


@_shared
def keypoint_set(what: str = "Keypoint set of --keypoints", default: str = "recognised from the data"):
    """``--keypoint-set NAME``: a detector's keypoint set (mvcap.skeletons)."""
    return typer.Option(None, "--keypoint-set", help=f"{what} (default: {default}).")


@_shared
def intrinsics():
    """``--intrinsics FILE``: the calibration that gives every camera's intrinsics."""
    return typer.Option(
        ..., "--intrinsics",
        help="Calibration holding every camera's intrinsics (the file 'mvcap calib intrinsics' writes, or any rig; "
             "R, t ignored).",
    )
