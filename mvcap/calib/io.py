"""Load and save a :class:`~mvcap.calib.camera.Rig` in any supported format.

A file's format is recognised by its content first (an OpenCV ``%YAML:1.0``
header or ``!!opencv-matrix`` -> EasyMocap; XML with ``<camera>`` -> Qualisys;
a JSON object with a ``"cameras"`` list -> Panoptic, one keyed by camera id with
R and T/t -> Shelf/Campus; ``[cam_N]`` tables -> anipose TOML; YAML with
``cameras`` and ``units`` -> rig.yaml), then by its extension. A folder holding
intri.yml/extri.yml is EasyMocap. Units are converted to metres on load.
"""

from __future__ import annotations

import os
from pathlib import Path

from mvcap.calib.camera import Rig
from mvcap.calib.formats import ALIASES, FORMATS
from mvcap.calib.formats._common import UNITS, read_text
from mvcap.errors import MvcapInputError


def format_module(name: str):
    """The reader/writer module for a format name or alias."""
    key = str(name).strip().lower()
    key = ALIASES.get(key, key)
    if key not in FORMATS:
        raise MvcapInputError(f"unknown calibration format {name!r} (expected one of {', '.join(FORMATS)})")
    return FORMATS[key]


def detect_format(path: str | os.PathLike) -> str:
    """The format name of the calibration at ``path``, recognised by content, then extension."""
    p = Path(path)
    if p.is_dir():
        if (p / "intri.yml").exists() or (p / "extri.yml").exists():
            return "easymocap"
        raise MvcapInputError(
            f"{p}: a folder without intri.yml/extri.yml (expected a calibration file or an EasyMocap folder)"
        )
    text = read_text(p)
    for name, mod in FORMATS.items():
        if mod.sniff(text):
            return name
    low = p.name.lower()
    if low.endswith((".qca.txt", ".qca")):
        return "qualisys"
    if low in ("intri.yml", "extri.yml"):
        return "easymocap"
    for name in ("toml", "rig", "panoptic"):
        if any(low.endswith(e) for e in FORMATS[name].EXTENSIONS):
            return name
    raise MvcapInputError(
        f"{p}: cannot tell which calibration format this is (expected one of: "
        + "; ".join(f"{m.NAME} = {m.TITLE}" for m in FORMATS.values())
        + "); pass --format"
    )


def load_rig(path: str | os.PathLike, format: str | None = None, units: str | None = None, checks: bool = True) -> Rig:
    """Read a calibration; t in metres, cameras in file order.

    format: a name from :data:`FORMAT_NAMES` (or an alias); None recognises it.
    units: overrides the format's (or the file's) unit convention for translations ("m", "cm", "mm").
    checks: refuse an implausible rig (:func:`mvcap.calib.sanity.check_rig`: wrong units,
      focal lengths that cannot fit the image, cameras looking away from each other);
      the CLI's ``--no-calib-checks`` turns this off.
    Raises MvcapInputError naming the file, camera and field for any bad input.
    """
    from mvcap.calib.sanity import check_rig

    p = Path(path)
    if not p.exists():
        raise MvcapInputError(f"{p}: file not found")
    if units is not None and (not isinstance(units, str) or units.strip().lower() not in UNITS):
        raise MvcapInputError(f"--units {units}: unknown unit (expected one of {', '.join(UNITS)})")
    mod = format_module(format) if format is not None else FORMATS[detect_format(p)]
    try:
        rig = mod.read(p, units=units.strip().lower() if units else None)
    except MvcapInputError:
        raise
    except (
        KeyError,
        IndexError,
        TypeError,
        ValueError,
        AttributeError,
        OverflowError,
        RecursionError,
    ) as e:  # pragma: no cover - a reader bug
        raise MvcapInputError(f"{p}: could not read as {mod.TITLE} ({type(e).__name__}: {e})") from e
    check_rig(rig, checks)
    return rig


def load_intrinsics(path: str | os.PathLike, checks: bool = True) -> Rig:
    """Read a calibration for its intrinsics only (K, distortion, image size; R and t ignored).

    The file ``mvcap calib intrinsics`` writes (every camera at R = I, t = 0) and a full rig are both
    accepted; only the focal-length check applies (``checks``; the CLI's ``--no-calib-checks``)."""
    from mvcap.calib.sanity import check_rig

    rig = load_rig(path, checks=False)
    check_rig(rig, checks, extrinsics=False)
    return rig


def output_format_for(path: str | os.PathLike) -> str:
    """The format an output path asks for: .yaml/.yml -> rig, .toml -> toml,
    a folder / intri.yml / extri.yml -> easymocap, .json -> panoptic, .qca.txt -> qualisys."""
    p = Path(path)
    low = p.name.lower()
    if low in ("intri.yml", "extri.yml") or p.is_dir() or str(path).endswith(("/", os.sep)) or not p.suffix:
        return "easymocap"
    if low.endswith((".qca.txt", ".qca")):
        return "qualisys"
    if low.endswith((".yaml", ".yml")):
        return "rig"
    if low.endswith(".toml"):
        return "toml"
    if low.endswith(".json"):
        return "panoptic"
    raise MvcapInputError(
        f"{p}: cannot tell the output format from the name (expected .yaml, .toml, .json, .qca.txt, intri.yml or a folder); pass --format"
    )


def save_rig(rig: Rig, path: str | os.PathLike, format: str | None = None) -> list[str]:
    """Write ``rig`` atomically; returns notes about fields the format cannot carry.

    Raises MvcapInputError when the rig has something the format cannot store
    exactly (a fisheye camera in Panoptic JSON, 8 distortion terms in Qualisys, ...).
    """
    mod = format_module(format) if format is not None else FORMATS[output_format_for(path)]
    return mod.write(rig, Path(path))
