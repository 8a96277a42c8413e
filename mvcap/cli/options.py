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
several commands use has one type there (tests/cli/test_cli_flags.py walks every command). A flag that was renamed
stays in :data:`RENAMED`: :func:`mvcap.cli.main.entry` refuses the old spelling with exit 2 and names the new one,
rather than keeping an alias alive.

The options of ``mvcap run``, ``detect`` and ``batch`` that set a run's settings are not written here: they are
made from the :class:`mvcap.run.config.Flag` of each setting (:func:`config_options`, through the copy of
:func:`mvcap.run.config.flag_table` in flag_table.json, :data:`FLAGS`), and those commands take
``SECTION.KEY=VALUE`` overrides of any setting (:func:`settings_mapping`).

Importing this module imports typer only (``mvcap COMMAND --help`` stays fast).
"""

from __future__ import annotations

import functools
import inspect
import os
import json
import typing
import weakref
from pathlib import Path
from typing import Any

import typer
from typer.core import TyperCommand

#: the settings that mvcap run, detect and batch take as options, one row a setting: a copy of
#: :func:`mvcap.run.config.flag_table` as data, so that ``--help`` imports none of the stages
#: (``python -m mvcap.cli.options`` writes it; tests/cli/test_cli_flags.py fails when it is stale)
FLAGS: list[dict] = json.loads(Path(__file__).with_name("flag_table.json").read_text(encoding="utf-8"))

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
    return typer.Option(
        None, "--offset", help="CAM=SECONDS time offset of that camera (overrides the calibration's). Repeatable."
    )


@_shared
def fps(default: str = "the slowest camera's", what: str = "Output frame rate", value: float | None = None):
    """``--fps RATE``: the frame rate (Hz) of what the command writes (``value``: the default rate, if any)."""
    return typer.Option(value, "--fps", help=f"{what} (default: {default}).")


@_shared
def mapping():
    """``--map NAME=FILE`` (repeatable)."""
    return typer.Option(
        None, "--map", help="NAME=FILE: pair a camera with a video (or keypoint folder) explicitly. Repeatable."
    )


@_shared
def keypoints():
    """``--keypoints DIR``."""
    return typer.Option(
        None,
        "--keypoints",
        help="Folder of precomputed 2D keypoints (OpenPose JSON or mvcap NPZ per camera) instead of detecting.",
    )


@_shared
def tracking():
    """``--tracking/--no-tracking``."""
    return typer.Option(
        True,
        "--tracking/--no-tracking",
        help="Follow the person from frame to frame (the person detector runs only when lost; with --max-people 1; several people are always tracked).",
    )


@_shared
def max_people():
    """``--max-people N``."""
    return typer.Option(
        4,
        "--max-people",
        help="People detected and tracked per view (1: one person per view, the old single-person tracker).",
    )


@_shared
def person(what: str = "Who is reconstructed", everyone: str = ", or all (everyone, each under OUT/people/ID/)"):
    """``--person auto|ID|all`` (``everyone``: how ``all`` reads for the command; "" where it has no ``all``)."""
    return typer.Option(
        "auto",
        "--person",
        help=f"{what} when several people are in view: auto (the person seen by the most views for the longest), an id listed in run.json{everyone}.",
    )


@_shared
def threads(default: str = "every core on machines with up to 4 cores, else all but 2"):
    """``--threads N``."""
    return typer.Option(
        None, "--threads", min=1, help=f"CPU threads of this process's torch and detector (default: {default})."
    )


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
    return typer.Option(
        True,
        "--refine/--no-refine",
        help="Multi-view refinement of the body (off: fit to the triangulated keypoints only).",
    )


@_shared
def fit_filter():
    """``--filter`` of the fitted body."""
    return typer.Option(
        "none", "--filter", help="Temporal filter of the fitted body: none, butterworth (6 Hz, zero-phase) or one-euro."
    )


@_shared
def export(default: str | None = None, note: str = ""):
    """``--export FMT,...``."""
    from mvcap.export.registry import EXPORTS

    return typer.Option(default, "--export", help=f"Comma-separated outputs: {', '.join(EXPORTS)}{note}.")


@_shared
def estimator(default: Path | None = None):
    """``--estimator WEIGHTS``."""
    return typer.Option(
        default,
        "--estimator",
        help="Weights of the learned estimator, which starts the fit and anchors it where the 2D evidence is weak: 'default' (the shipped ones, "
        "the default), a file from mvcap train, or 'none' (the body placed on the triangulated keypoints, no anchor).",
    )


@_shared
def batch_size(default: int | None = None):
    """``--batch-size N``."""
    return typer.Option(default, "--batch-size", min=1, help="Samples (frames) per estimator forward pass.")


@_shared
def device(default: str | None = "cpu", note: str = ""):
    """``--device cpu|cuda``."""
    return typer.Option(default, "--device", help=f"Where torch runs the estimator: cpu or cuda{note}.")


@_shared
def out(default, help: str):
    """``-o/--out PATH``: where a command writes (``default``: ``...`` when it is required)."""
    return typer.Option(default, "-o", "--out", help=help)


@_shared
def config(what: str):
    """``--config FILE``: the run config (``what``), which the command's flags and overrides override."""
    return typer.Option(None, "--config", help=f"{what}; the flags and overrides given here override it.")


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
        ...,
        "--intrinsics",
        help="Calibration holding every camera's intrinsics (the file 'mvcap calib intrinsics' writes, or any rig; "
        "R, t ignored).",
    )


# --- the options of mvcap run, detect and batch: made from RunConfig's flags ---------------------------------
_KINDS = {"bool": bool, "int": int, "float": float, "str": str, "path": Path}


def param_name(path: list[str] | tuple[str, ...]) -> str:
    """The click parameter's name (its key in ``ctx.params``) of the setting at ``path``: ``sync.fps`` -> ``sync_fps``."""
    return "_".join(path)


def flags_of(command: str) -> list[dict]:
    """The rows of :data:`FLAGS` (one per setting) that ``command`` takes as options."""
    return [row for row in FLAGS if command in row["commands"]]


def _option(row: dict, texts: tuple) -> tuple[Any, typer.models.OptionInfo]:
    """(annotation, typer.Option) of one setting: the shared function's option (called with ``texts``) or the
    setting's own spelling and help; its default is the setting's, its choices the setting's ``Literal``."""
    kind = typing.Literal[tuple(row["choices"])] if row["choices"] else _KINDS[row["kind"]]
    if row["shared"]:
        info = globals()[row["shared"]](*texts)
        if info.default is not ...:  # a required option (detect's --calib) stays required
            info.default = row["default"]
    else:
        info = typer.Option(row["default"], *row["spelling"].split(","), help=row["help"])
    return (list[kind] if row["repeatable"] else kind), info


def config_options(
    command: str, texts: dict[str, tuple] | None = None, extra: dict[str, tuple] | None = None
) -> tuple[list, dict]:
    """The click options of ``command``'s settings, made by typer as it makes a command's, and {parameter name:
    the typer.Option it was made from} (whose maker :data:`FACTORY_OF` records). ``texts``: setting path
    ("sync.fps") -> the arguments of its shared option's function for this command (its help's wording);
    ``extra``: {parameter name: (annotation, typer.Option)} of the command's own options read from the context
    too (mvcap batch's executor options), listed first."""
    texts = texts or {}
    options = {
        **(extra or {}),
        **{param_name(row["path"]): _option(row, texts.get(".".join(row["path"]), ())) for row in flags_of(command)},
    }

    def settings() -> None:
        """(a stand-in whose signature typer reads)"""

    settings.__signature__ = inspect.Signature(
        [
            inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=info, annotation=kind)
            for name, (kind, info) in options.items()
        ]
    )
    settings.__annotations__ = {name: kind for name, (kind, _) in options.items()}
    app = typer.Typer(add_completion=False)
    app.command()(settings)
    return typer.main.get_command(app).params, {name: info for name, (_, info) in options.items()}


class ConfigCommand(TyperCommand):
    """A typer command that takes, besides its function's own parameters, the options of a run's settings
    (:func:`config_options` for :attr:`command`); its function reads those from ``ctx.params``
    (:func:`settings_given`). Made per command by :func:`config_command`."""

    command = ""
    texts: dict[str, tuple] = {}
    extra: dict[str, tuple] = {}

    @property
    def params(self) -> list:
        return self._params

    @params.setter
    def params(self, own: list) -> None:  # click.Command.__init__ sets the function's parameters
        generated, self.option_infos = config_options(self.command, self.texts, self.extra)
        self.own_names = {p.name for p in own}
        self._params = [*own, *generated]

    def invoke(self, ctx):
        """Call the function with its own parameters only; the settings stay in ``ctx.params``."""
        return ctx.invoke(self.callback, **{k: v for k, v in ctx.params.items() if k in self.own_names})


def config_command(
    command: str, texts: dict[str, tuple] | None = None, extra: dict[str, tuple] | None = None
) -> type[ConfigCommand]:
    """The :class:`ConfigCommand` class of ``command`` ("run", "detect" or "batch"; ``texts`` and ``extra`` as for
    :func:`config_options`); a command function names it as its ``command_class`` (:func:`mvcap.cli.main.make_app`)."""
    attrs = {"command": command, "texts": dict(texts or {}), "extra": dict(extra or {})}
    return type(f"{command.title()}Command", (ConfigCommand,), attrs)


def _setting_value(row: dict, value: Any, flag: str) -> Any:
    """An option's value (of the option ``flag``) as a ``--config`` file holds the setting."""
    from mvcap.cli.common import parse_assignments

    if row["parse"].startswith("assignments"):
        return parse_assignments(value, flag, float if row["parse"].endswith(":float") else str)
    if row["parse"] == "csv":
        return [e.strip() for e in value.split(",") if e.strip()]
    if row["none"] is not None and str(value).strip().lower() == row["none"]:
        return None
    return str(value) if isinstance(value, Path) else value


def settings_given(ctx: typer.Context, command: str) -> dict[tuple[str, ...], Any]:
    """{setting path: value as a ``--config`` file holds it} of the settings' options given on the command line
    (or in the environment), not left at their defaults."""
    given = {}
    flags = {p.name: max(p.opts, key=len) for p in ctx.command.params}
    for row in flags_of(command):
        name = param_name(row["path"])
        if getattr(ctx.get_parameter_source(name), "name", None) in ("COMMANDLINE", "ENVIRONMENT"):
            given[tuple(row["path"])] = _setting_value(row, ctx.params[name], flags[name])
    return given


def split_overrides(words: list[str] | None) -> tuple[list[str], list[str]]:
    """(paths, overrides) of a command's arguments: an override is ``SECTION.KEY=VALUE`` (a dot before the first
    ``=``, no path separator before it) that names no existing file."""
    paths, overrides = [], []
    for word in map(str, words or ()):
        key, sep, _ = word.partition("=")
        is_override = sep and "." in key and "/" not in key and os.sep not in key and not os.path.exists(word)
        (overrides if is_override else paths).append(word)
    return paths, overrides


def settings_mapping(data: dict, given: dict[tuple[str, ...], Any], overrides: list[str]) -> dict:
    """A run's settings in the ``--config`` layout: ``data`` (a config file's mapping, changed and returned), the
    options ``given`` over it, then the ``SECTION.KEY=VALUE`` ``overrides`` (values parsed as YAML) over both. An
    override of an unknown section or key, or of a setting an option also gave, raises MvcapInputError naming it."""
    from mvcap.errors import MvcapInputError
    from mvcap.io.config import apply_overrides
    from mvcap.run.config import config_keys

    for (*sections, key), value in given.items():
        target = data
        for sec in sections:
            target = target.setdefault(sec, {})
            if not isinstance(target, dict):
                break  # a section that is not a mapping: RunConfig.from_mapping names it
        else:
            target[key] = value
    apply_overrides(data, overrides, config_keys(), "fit.iterations=50", check_keys=True)
    for item in overrides:
        path = tuple(item.partition("=")[0].split(".", 1))
        if path in given:
            raise MvcapInputError(f"override '{item[:60]}': {'.'.join(path)} is also given by its option; give it once")
    return data


def write_flag_table(path: Path = Path(__file__).with_name("flag_table.json")) -> None:
    """Write :func:`mvcap.run.config.flag_table` into flag_table.json beside this module (``python -m mvcap.cli.options``)."""
    from mvcap.run.config import flag_table

    path.write_text(json.dumps(flag_table(), indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":  # pragma: no cover
    write_flag_table()
