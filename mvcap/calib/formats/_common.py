"""Helpers every calibration reader and writer shares.

Readers turn parsed file content (dicts, lists, strings) into :class:`Camera`
objects and report every problem as one :class:`MvcapInputError` that names the
file, the camera and the field, and says what was expected. Nothing else may
escape a reader: no KeyError, IndexError, TypeError or parser exception.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mvcap.calib.camera import Camera, Rig
from mvcap.errors import MvcapInputError
from mvcap.rotations import axis_angle_to_matrix_np

#: Length units a calibration may use, as metres per unit.
UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
#: Camera centres further apart than this (metres) mean the units are wrong.
IMPLAUSIBLE_SPREAD_M = 100.0
MAX_FILE_BYTES = 64 * 1024 * 1024


class Where:
    """The place a value came from, for messages: file, camera, field."""

    def __init__(self, source: str | Path, camera: str | None = None) -> None:
        self.source = str(source)
        self.camera = camera

    def cam(self, camera) -> "Where":
        return Where(self.source, str(camera))

    def error(self, message: str, field: str | None = None) -> MvcapInputError:
        parts = [self.source]
        if self.camera is not None:
            parts.append(f"camera '{self.camera}'")
        if field is not None:
            parts.append(f"field '{field}'")
        return MvcapInputError(": ".join(parts) + ": " + message)


def read_text(path: str | Path) -> str:
    """The file's text (UTF-8, BOM stripped), or a clean error."""
    p = Path(path)
    try:
        if p.is_dir():
            raise MvcapInputError(f"{p}: is a folder (expected a calibration file)")
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise MvcapInputError(f"{p}: {size} bytes is too large for a calibration file (expected < 64 MiB)")
        data = p.read_bytes()
    except FileNotFoundError:
        raise MvcapInputError(f"{p}: file not found") from None
    except OSError as e:
        raise MvcapInputError(f"{p}: cannot read ({e.strerror or e})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise MvcapInputError(
            f"{p}: not a text file (invalid UTF-8 at byte {e.start}); expected a calibration file"
        ) from None
    if "\x00" in text:
        raise MvcapInputError(f"{p}: contains NUL bytes; expected a text calibration file")
    return text.lstrip("\ufeff")


def type_name(value) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, str):
        short = value if len(value) <= 30 else value[:27] + "..."
        return f"the string {short!r}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    return type(value).__name__


def require(mapping, key: str, where: Where, expected: str):
    """``mapping[key]`` or an error that names the missing field."""
    if not isinstance(mapping, dict):
        raise where.error(f"expected a mapping of fields, got {type_name(mapping)}")
    if key not in mapping:
        raise where.error(f"missing (expected {expected})", key)
    return mapping[key]


def read_mapping(path: str | Path, load, expected: str, empty: bool = True) -> tuple[Where, dict]:
    """``Where(path)`` and the file's content parsed by ``load(text, where)``, which must be a mapping (``empty``:
    may it be empty); ``expected``: what the error says the file should hold."""
    where = Where(path)
    doc = load(read_text(path), where)
    if not isinstance(doc, dict) or not (empty or doc):
        raise where.error(f"expected {expected}, got {type_name(doc)}")
    return where, doc


def camera_list(doc: dict, where: Where) -> list:
    """The non-empty list under the document's ``cameras`` key."""
    items = require(doc, "cameras", where, "a list of cameras")
    if not isinstance(items, list) or not items:
        raise where.error(f"expected a non-empty list of cameras, got {type_name(items)}", "cameras")
    return items


def number(value, where: Where, field: str) -> float:
    """A finite real number (bools and strings refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise where.error(f"expected a number, got {type_name(value)}", field)
    try:
        f = float(value)
    except (OverflowError, ValueError):
        raise where.error("expected a number of sensible size", field) from None
    if not math.isfinite(f):
        raise where.error(f"expected a finite number, got {f}", field)
    return f


def parse_float(text, where: Where, field: str) -> float:
    """A finite float from a string (XML attributes)."""
    if not isinstance(text, str):
        raise where.error(f"expected a number, got {type_name(text)}", field)
    try:
        f = float(text.strip())
    except ValueError:
        raise where.error(f"expected a number, got {text!r}", field) from None
    if not math.isfinite(f):
        raise where.error(f"expected a finite number, got {text!r}", field)
    return f


def integer(value, where: Where, field: str) -> int:
    """A whole number (integral floats such as 1920.0 accepted)."""
    f = number(value, where, field)
    if f != int(f):
        raise where.error(f"expected a whole number of pixels, got {f:g}", field)
    return int(f)


def numbers(
    value, where: Where, field: str, shape: tuple[int, ...] | None = None, sizes: tuple[int, ...] | None = None
) -> np.ndarray:
    """Nested lists of numbers -> float64 array.

    ``shape``: reshape to it (any nesting with the right count is accepted,
    e.g. t as [x, y, z] or [[x], [y], [z]]). ``sizes``: allowed total counts,
    returned flat.
    """
    flat: list[float] = []

    def walk(v, depth: int) -> None:
        if depth > 4:
            raise where.error("expected a list of numbers, got lists nested too deep", field)
        if isinstance(v, (list, tuple)):
            for x in v:
                walk(x, depth + 1)
        elif isinstance(v, np.ndarray):
            walk(v.tolist(), depth + 1)
        else:
            flat.append(number(v, where, field))

    if not isinstance(value, (list, tuple, np.ndarray)):
        want = f"{shape[0]}x{shape[1]} matrix" if shape and len(shape) == 2 else "list of numbers"
        raise where.error(f"expected a {want}, got {type_name(value)}", field)
    walk(value, 0)
    a = np.asarray(flat, dtype=np.float64)
    if shape is not None:
        if a.size != int(np.prod(shape)):
            n = int(np.prod(shape))
            desc = f"{n} numbers" if len(shape) == 1 else "x".join(str(s) for s in shape) + f" = {n} numbers"
            raise where.error(f"expected {desc}, got {a.size}", field)
        return a.reshape(shape)
    if sizes is not None and a.size not in sizes:
        raise where.error(f"expected {' or '.join(str(s) for s in sizes)} numbers, got {a.size}", field)
    return a


def required_numbers(
    mapping, key: str, where: Where, expected: str, shape: tuple[int, ...] | None = None
) -> np.ndarray:
    """The required field ``key`` of ``mapping`` as :func:`numbers` (``expected``: what the message asks for when
    it is missing)."""
    return numbers(require(mapping, key, where, expected), where, key, shape=shape)


def required_number(mapping, key: str, where: Where, expected: str) -> float:
    """The required field ``key`` of ``mapping`` as :func:`number` (``expected``: as for :func:`require`)."""
    return number(require(mapping, key, where, expected), where, key)


def size_pair(value: np.ndarray, where: Where, field: str) -> tuple[int, int]:
    """(2,) numbers (``numbers(..., shape=(2,))``; floats such as 1920.0 allowed) -> (width, height) whole pixels."""
    return integer(float(value[0]), where, field), integer(float(value[1]), where, field)


def width_height(mapping, where: Where, unit: str = "") -> tuple[int, int]:
    """(width, height) in whole pixels from a mapping's ``width`` and ``height`` keys, both required (``unit``:
    what follows "the image width" in the message when one is missing, e.g. " in pixels")."""
    return (
        integer(require(mapping, "width", where, f"the image width{unit}"), where, "width"),
        integer(require(mapping, "height", where, f"the image height{unit}"), where, "height"),
    )


def parse_text(parse, text: str, where: Where, language: str, syntax_error: type[Exception]):
    """``parse(text)``, or a clean error naming the file: ``not valid LANGUAGE: ...`` (the parser's message for
    ``syntax_error``, the exception's type for a RecursionError or ValueError)."""
    try:
        return parse(text)
    except syntax_error as e:
        raise where.error(f"not valid {language}: {e}") from None
    except (RecursionError, ValueError) as e:
        raise where.error(f"not valid {language}: {type(e).__name__}") from None


def string(value, where: Where, field: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise where.error(f"expected a non-empty string, got {type_name(value)}", field)
    return value.strip()


def rotation_from(value, where: Where, field: str) -> np.ndarray:
    """A 3x3 matrix (9 numbers) or a Rodrigues vector (3 numbers) -> (3, 3)."""
    a = numbers(value, where, field, sizes=(3, 9))
    if a.size == 3:
        return axis_angle_to_matrix_np(a)
    return a.reshape(3, 3)


def make_camera(where: Where, **fields) -> Camera:
    """``Camera(**fields)`` with the file name prefixed to its validation errors."""
    try:
        return Camera(**fields)
    except MvcapInputError as e:
        raise MvcapInputError(f"{where.source}: {e}") from None


def make_rig(
    where: Where,
    cameras: list[Camera],
    format: str,
    notes: list[str] | tuple[str, ...] = (),
    intrinsics_only: bool = False,
) -> Rig:
    try:
        return Rig(
            tuple(cameras), source=where.source, format=format, notes=tuple(notes), intrinsics_only=intrinsics_only
        )
    except MvcapInputError as e:
        msg = str(e)
        if not msg.startswith(where.source):
            msg = f"{where.source}: {msg}"
        raise MvcapInputError(msg) from None


def scale_for(units: str | None, where: Where, default: str) -> tuple[float, str]:
    """Metres per file unit for ``units`` (or the format's ``default``)."""
    u = default if units is None else units
    if not isinstance(u, str) or u.strip().lower() not in UNITS:
        raise where.error(f"unknown units {u!r} (expected one of {', '.join(UNITS)})", "units")
    u = u.strip().lower()
    return UNITS[u], u


def check_spread(centres_m: list[np.ndarray], where: Where, units: str, why: str) -> None:
    """Refuse a rig whose camera centres are implausibly far apart for ``units``.

    Used where a format does not state its units; ``why`` says how they were chosen.
    """
    if not centres_m:
        return
    c = np.stack(centres_m)
    spread = float(np.linalg.norm(c[:, None] - c[None], axis=-1).max()) if len(c) > 1 else float(np.linalg.norm(c[0]))
    if spread > IMPLAUSIBLE_SPREAD_M:
        guess = "mm" if spread > 1000 else "cm"
        raise where.error(
            f"camera centres are {spread:.0f} m apart when read as {units} ({why}), which is implausible; "
            f"the file is probably in {guess}. Load it with units='{guess}' (CLI: --units {guess}) if so"
        )


# --- writing helpers -------------------------------------------------------------


def fnum(x: float) -> str:
    """Shortest exact text for a float that YAML 1.1, TOML and JSON all read as a float."""
    x = float(x)
    if x == 0:
        x = 0.0  # no "-0.0"
    r = repr(x)
    if "e" in r:
        mant, exp = r.split("e")
        if "." not in mant:
            mant += ".0"
        sign = exp[0] if exp[0] in "+-" else "+"
        digits = exp.lstrip("+-")
        r = f"{mant}e{sign}{digits}"
    elif "." not in r:
        r += ".0"
    return r


def check_writable(
    rig: Rig,
    fmt: str,
    *,
    fisheye: bool = True,
    max_dist: int = 14,
    skew: bool = True,
    dist_lengths: tuple[int, ...] | None = None,
) -> None:
    """Refuse to write what ``fmt`` cannot carry (instead of dropping it silently)."""
    for cam in rig:
        who = f"camera '{cam.name}'"
        if cam.fisheye and not fisheye:
            raise MvcapInputError(
                f"{fmt} cannot store fisheye cameras ({who}); write rig.yaml or the anipose TOML instead"
            )
        if cam.dist.size > max_dist and np.any(cam.dist[max_dist:] != 0):
            raise MvcapInputError(
                f"{fmt} stores at most {max_dist} distortion coefficients but {who} has {cam.dist.size} "
                "with non-zero higher terms; write rig.yaml instead"
            )
        if not skew and cam.K[0, 1] != 0:
            raise MvcapInputError(
                f"{fmt} cannot store a skewed K ({who} has K[0,1] = {cam.K[0, 1]:g}); write rig.yaml instead"
            )


def write_checked(
    rig: Rig, path: Path, dumps, fmt: str, *, fisheye: bool = True, max_dist: int = 14, skew: bool = True
) -> list[str]:
    """Write the one file of a format: :func:`check_writable` (``fmt``, ``fisheye``, ``max_dist``, ``skew``), then
    ``dumps(rig)`` to ``path`` atomically. Returns the format's :func:`dropped_notes`."""
    from mvcap.io.atomic import atomic_write_text  # at call time, as the writers did: reading a file needs no writer

    check_writable(rig, fmt, fisheye=fisheye, max_dist=max_dist, skew=skew)
    atomic_write_text(path, dumps(rig))
    return dropped_notes(rig, fmt)


def dropped_notes(rig: Rig, fmt: str, *, time_offset: bool = False, video: bool = False) -> list[str]:
    """Notes about fields ``fmt`` cannot carry that the rig actually uses."""
    notes = []
    if not time_offset and any(c.time_offset != 0 for c in rig):
        notes.append(f"{fmt} cannot store camera time offsets; they were dropped")
    if not video and any(c.video for c in rig):
        notes.append(f"{fmt} cannot store video file names; they were dropped")
    return notes
