"""Exceptions shared by every stage.

Library code raises :class:`MvcapInputError` for anything a user can fix (a bad
file, a missing camera, a wrong shape). The CLI prints it as one paragraph and
exits with code 2; every other exception is an internal error (exit code 1).
"""

from __future__ import annotations

from dataclasses import field, fields
from typing import Any


class MvcapInputError(ValueError):
    """Bad user input: the message names the file, camera, frame or field at fault."""


def check_shape(name: str, array, expected: tuple) -> None:
    """Raise MvcapInputError unless ``array.shape`` matches ``expected``.

    ``expected`` holds ints or None (any size); a leading ``...`` admits any
    number of batch dimensions, e.g. ``(..., 3)``.
    """
    shape = tuple(array.shape)
    exp = tuple(expected)
    if exp and exp[0] is Ellipsis:
        tail = exp[1:]
        ok = len(shape) >= len(tail) and all(e is None or e == s for e, s in zip(tail, shape[len(shape) - len(tail) :]))
    else:
        ok = len(shape) == len(exp) and all(e is None or e == s for e, s in zip(exp, shape))
    if not ok:
        pretty = "(" + ", ".join("..." if e is Ellipsis else ("*" if e is None else str(e)) for e in exp) + ")"
        raise MvcapInputError(f"{name}: expected shape {pretty}, got {shape}")


def check_number(
    name: str,
    value,
    *,
    minimum: float | None = None,
    above: float | None = None,
    maximum: float | None = None,
    integer: bool = False,
    optional: bool = False,
) -> None:
    """Raise MvcapInputError naming ``name`` (a config field, with its flag: "detect.max_people (--max-people)")
    unless ``value`` is a finite number (a whole one with ``integer``; None allowed with ``optional``) that is
    >= minimum, > above and <= maximum. Config sections call it from ``__post_init__``."""
    if value is None and optional:
        return
    number = not isinstance(value, bool) and isinstance(value, (int, float) if not integer else int)
    ok = number and value == value and abs(value) != float("inf")
    ok = (
        ok
        and (minimum is None or value >= minimum)
        and (above is None or value > above)
        and (maximum is None or value <= maximum)
    )
    if not ok:
        bounds = [
            f">= {minimum:g}" if minimum is not None else "",
            f"> {above:g}" if above is not None else "",
            f"<= {maximum:g}" if maximum is not None else "",
        ]
        what = ("a whole number" if integer else "a number") + (
            " " + " and ".join(b for b in bounds if b) if any(bounds) else ""
        )
        raise MvcapInputError(f"{name} = {value!r}: expected {what}" + (" or null" if optional else ""))


def bounded(
    default: Any,
    *,
    minimum: float | None = None,
    above: float | None = None,
    maximum: float | None = None,
    integer: bool = False,
    optional: bool = False,
    option: str | None = None,
) -> Any:
    """A config section's dataclass field with its default and the range :func:`check_fields` holds it to
    (the keywords of :func:`check_number`; ``option``: the command-line flag that sets it, named in the message)."""
    bounds = {
        "minimum": minimum,
        "above": above,
        "maximum": maximum,
        "integer": integer,
        "optional": optional,
        "option": option,
    }
    return field(default=default, metadata={"bounds": bounds})


def check_fields(config: Any, section: str) -> None:
    """:func:`check_number` for every :func:`bounded` field of the dataclass ``config``, in field order, each named
    ``SECTION.FIELD`` (with its option where it has one: "detect.max_people (--max-people)")."""
    for f in fields(config):
        if "bounds" in f.metadata:
            bounds = dict(f.metadata["bounds"])
            option = bounds.pop("option")
            check_number(f"{section}.{f.name}" + (f" ({option})" if option else ""), getattr(config, f.name), **bounds)
