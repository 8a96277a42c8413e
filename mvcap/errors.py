"""Exceptions shared by every stage.

Library code raises :class:`MvcapInputError` for anything a user can fix (a bad
file, a missing camera, a wrong shape). The CLI prints it as one paragraph and
exits with code 2; every other exception is an internal error (exit code 1).
"""

from __future__ import annotations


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
        ok = len(shape) >= len(tail) and all(
            e is None or e == s for e, s in zip(tail, shape[len(shape) - len(tail):])
        )
    else:
        ok = len(shape) == len(exp) and all(e is None or e == s for e, s in zip(exp, shape))
    if not ok:
        pretty = "(" + ", ".join("..." if e is Ellipsis else ("*" if e is None else str(e)) for e in exp) + ")"
        raise MvcapInputError(f"{name}: expected shape {pretty}, got {shape}")
