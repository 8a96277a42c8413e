"""The command-line side of a run's settings: a :class:`Flag` in each setting's field metadata, and the table of
them (:func:`table_of`) that ``mvcap run``, ``detect`` and ``batch`` make their options from.

Plain data only: :mod:`mvcap.cli.options` turns the table into click options.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Iterator, get_args, get_type_hints

from mvcap.errors import MvcapInputError

#: the commands whose options are made from the :class:`Flag` of each setting
COMMANDS = ("run", "detect", "batch")


@dataclass(frozen=True)
class Flag:
    """How a setting is given on the command line of ``mvcap run``, ``detect`` and ``batch``
    (:func:`mvcap.cli.options.config_options` makes their options from these; ``SECTION.KEY=VALUE``
    overrides reach every setting, flag or not).

    help: the option's help text (None for a ``shared`` option: the text of mvcap/cli/options.py).
    spelling: the option's names, e.g. ``"--pose-prior"``, ``"--refine/--no-refine"`` for a switch
      (None for a ``shared`` option: the function's).
    shared: the function of :mod:`mvcap.cli.options` that makes the option (one name, one meaning in
      every command), or None.
    commands: the commands (of :data:`COMMANDS`) that take the option.
    parse: how the option's text becomes the setting: "" as it is, "csv" (``npz,trc`` -> a list),
      "assignments" (repeated ``NAME=VALUE`` -> a mapping), "assignments:float" (values are numbers).
    none: the option's word for the setting None (``--up auto``), or None.
    The choices of a setting typed ``Literal[...]`` are the option's choices.
    """

    help: str | None = None
    spelling: str | None = None
    shared: str | None = None
    commands: tuple[str, ...] = ("run", "batch")
    parse: str = ""
    none: str | None = None


def setting(
    default: Any = MISSING, *, flag: Flag | None = None, flags: dict[str, Flag] | None = None, factory: Any = MISSING
):
    """A dataclass field with its command-line :class:`Flag` (``flag``), or the flags of the keys of a section
    defined elsewhere (``flags``: section key -> Flag), in ``metadata``."""
    metadata = {"flag": flag} if flag is not None else {"flags": flags or {}}
    if factory is not MISSING:
        return field(default_factory=factory, metadata=metadata)
    return field(default=default, metadata=metadata)


def choices_of(kind: Any) -> tuple:
    """The choices of a ``Literal[...]`` type, or of ``Literal[...] | None`` (None not among them); () for another type."""
    args = get_args(kind)
    if type(None) in args:
        args = next((get_args(a) for a in args if a is not type(None)), ())
    return args if all(isinstance(a, str) for a in args) else ()


def check_choice(value: Any, kind: Any, flag: str, name: str) -> None:
    """Raise MvcapInputError unless ``value`` is one of the choices of the ``Literal`` type ``kind`` (or None
    where ``kind`` allows it); the message names the ``flag`` and the config field ``name``."""
    if value is None and type(None) in get_args(kind) or value in choices_of(kind):
        return
    raise MvcapInputError(f"{flag} {str(value)[:60]} ({name}): expected one of {', '.join(choices_of(kind))}")


def _flags_of(cls, prefix: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Flag, Any, Any]]:
    """(path in a ``--config`` file's layout, Flag, type, default) of the settings of the dataclass ``cls`` that
    have a :class:`Flag`, in field order; a section's are walked into (RefineConfig's keys sit in ``fit``)."""
    hints = get_type_hints(cls)
    for f in fields(cls):
        default = (
            f.default
            if f.default is not MISSING
            else f.default_factory()
            if f.default_factory is not MISSING
            else MISSING
        )
        if "flag" in f.metadata:
            yield (*prefix, f.name), f.metadata["flag"], hints[f.name], default
        section_prefix = (
            prefix if prefix else (f.name,)
        )  # a section within a section is written inline (fit: RefineConfig's keys)
        for key, flag in f.metadata.get("flags", {}).items():
            yield (*section_prefix, key), flag, get_type_hints(type(default))[key], getattr(default, key)
        if hasattr(default, "__dataclass_fields__") and not f.metadata.get("flags"):
            yield from _flags_of(type(default), (*prefix, f.name))


def _cli_kind(hint: Any, parse: str) -> tuple[str, bool]:
    """(the option's value type: "bool", "int", "float", "str" or "path"; repeatable) of a setting's type."""
    if parse.startswith("assignments"):
        return "str", True
    if parse == "csv" or choices_of(hint):
        return "str", False
    plain = [a for a in get_args(hint) if a is not type(None)] or [hint]
    kinds = {bool: "bool", int: "int", float: "float", str: "str", Path: "path"}
    return kinds[plain[0]], False


def _cli_default(value: Any, flag: Flag) -> Any:
    """A setting's default as its option holds it (``npz,glb,trc,bvh``; ``auto`` for ``--up``'s None)."""
    if value is MISSING or flag.parse.startswith("assignments"):
        return None
    if value is None:
        return flag.none
    if flag.parse == "csv":
        return ",".join(value)
    return str(value) if isinstance(value, Path) else value


def table_of(config_class) -> list[dict]:
    """Every setting of ``config_class`` (:class:`mvcap.run.config.RunConfig`) that ``mvcap run``, ``detect`` or ``batch``
    takes as an option, as plain data in field order: {"path" (in a ``--config`` file's layout), "help", "spelling", "shared", "commands", "parse", "none"
    (the :class:`Flag`), "kind" and "repeatable" (the option's value), "choices" (a ``Literal`` type's, or None),
    "default" (the class default as the option holds it)}. mvcap/cli/flag_table.json holds a copy, written by
    ``python -m mvcap.cli.options`` (tests/cli/test_cli_flags.py checks that it is current), so that
    ``mvcap COMMAND --help`` imports none of the stages that define the sections."""
    table = []
    for path, flag, hint, default in _flags_of(config_class):
        kind, repeatable = _cli_kind(hint, flag.parse)
        table.append(
            {
                "path": list(path),
                "help": flag.help,
                "spelling": flag.spelling,
                "shared": flag.shared,
                "commands": list(flag.commands),
                "parse": flag.parse,
                "none": flag.none,
                "kind": kind,
                "repeatable": repeatable,
                "choices": list(choices_of(hint)) or None,
                "default": _cli_default(default, flag),
            }
        )
    return table
