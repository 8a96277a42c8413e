"""calibration.toml as written by anipose (aniposelib), Pose2Sim and FreeMoCap.

```toml
[cam_0]
name = "cam01"
size = [1920, 1080]                 # width, height (Pose2Sim writes floats: 1920.0)
matrix = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
distortions = [k1, k2, p1, p2, k3]  # OpenCV order; 4 values when fisheye
rotation = [rx, ry, rz]             # Rodrigues, world->camera (9 values are read as a matrix)
translation = [tx, ty, tz]          # world->camera
fisheye = false                     # optional (aniposelib writes it only for fisheye cameras)

[metadata]                          # optional
```

Every table other than ``[metadata]`` is a camera, in file order.

Units of ``translation`` (the format does not say, so this rule decides):

1. ``units`` given by the caller (CLI ``--units``) wins;
2. else ``[metadata] units = "m" | "cm" | "mm"`` (mvcap writes ``units = "m"``);
3. else a ``[metadata]`` with ``charuco_square_size`` marks a FreeMoCap file: millimetres;
4. else metres (Pose2Sim's convention) -- and a rig whose camera centres then lie
   more than 100 m apart is refused with the reason, since anipose files calibrated
   with a board measured in mm are in mm. It is never rescaled silently.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from mvcap.calib.camera import Rig
from mvcap.errors import MvcapInputError
from mvcap.calib.formats._common import (
    Where,
    check_spread,
    fnum,
    make_camera,
    make_rig,
    parse_text,
    read_text,
    require,
    required_numbers,
    rotation_from,
    scale_for,
    size_pair,
    string,
    type_name,
    write_checked,
)
from mvcap.rotations import matrix_to_axis_angle_np

NAME = "toml"
TITLE = "anipose / Pose2Sim / FreeMoCap calibration.toml"
EXTENSIONS = (".toml",)

_SECTION = re.compile(r"^\s*\[\s*[\"']?(cam_?\w*|metadata)[\"']?\s*\]", re.M | re.I)


def sniff(text: str) -> bool:
    s = text.lstrip()
    if s.startswith(("{", "<", "%")):
        return False
    return bool(_SECTION.search(text)) and "matrix" in text


def _units(doc: dict, units: str | None, where: Where) -> tuple[float, str, str, bool]:
    """(scale, unit, why, checked): how the units were chosen."""
    meta = doc.get("metadata")
    if units is not None:
        s, u = scale_for(units, where, "m")
        return s, u, "as requested", False
    if isinstance(meta, dict) and "units" in meta:
        s, u = scale_for(meta["units"], Where(where.source), "m")
        return s, u, "[metadata] units", False
    if isinstance(meta, dict) and "charuco_square_size" in meta:
        return 1e-3, "mm", "FreeMoCap file ([metadata] charuco_square_size): millimetres", False
    return 1.0, "m", "no units stated, metres assumed", True


def _toml_module():
    """The TOML parser: the standard library's ``tomllib`` (Python >= 3.11), else the ``tomli`` backport."""
    try:
        import tomllib
    except ImportError:  # Python 3.10: pyproject.toml installs tomli there
        try:
            import tomli as tomllib
        except ImportError:
            raise MvcapInputError(
                "reading a TOML calibration on Python < 3.11 needs the 'tomli' package: pip install 'tomli>=2'"
            ) from None
    return tomllib


def read(path: Path, units: str | None = None) -> Rig:
    where = Where(path)
    text = read_text(path)
    toml = _toml_module()
    doc = parse_text(toml.loads, text, where, "TOML", toml.TOMLDecodeError)
    scale, u, why, check = _units(doc, units, where)
    cameras = []
    for key, sec in doc.items():
        if key == "metadata":
            continue
        w0 = Where(path, f"[{key}]")
        if not isinstance(sec, dict):
            raise w0.error(
                f"expected a camera table, got {type_name(sec)} (only [cam_N] tables and [metadata] are expected)"
            )
        raw_name = require(sec, "name", w0, "the camera name")
        is_int = isinstance(raw_name, int) and not isinstance(raw_name, bool)
        name = str(raw_name) if is_int else string(raw_name, w0, "name")
        w = where.cam(name)
        size = required_numbers(sec, "size", w, "[width, height] in pixels", shape=(2,))
        fisheye = sec.get("fisheye", False)
        if not isinstance(fisheye, bool):
            raise w.error(f"expected true or false, got {type_name(fisheye)}", "fisheye")
        cameras.append(
            make_camera(
                where,
                name=name,
                size=size_pair(size, w, "size"),
                K=required_numbers(sec, "matrix", w, "the 3x3 intrinsic matrix", shape=(3, 3)),
                dist=required_numbers(sec, "distortions", w, "a list of distortion coefficients"),
                R=rotation_from(require(sec, "rotation", w, "a Rodrigues vector [rx, ry, rz]"), w, "rotation"),
                t=required_numbers(sec, "translation", w, "[tx, ty, tz]", shape=(3,)) * scale,
                fisheye=fisheye,
            )
        )
    if not cameras:
        raise where.error("no [cam_N] tables found (expected one per camera)")
    if check:
        check_spread([c.center for c in cameras], where, u, why)
    notes = [f"translation units: {u} ({why})"] if u != "m" else []
    return make_rig(where, cameras, NAME, notes)


def _vec(values) -> str:
    return "[" + ", ".join(fnum(v) for v in values) + "]"


def dumps(rig: Rig) -> str:
    out = []
    for i, c in enumerate(rig):
        out += [
            f"[cam_{i}]",
            f"name = {json.dumps(c.name)}",
            f"size = [{c.width}, {c.height}]",
            "matrix = [" + ", ".join(_vec(r) for r in c.K) + "]",
            f"distortions = {_vec(c.dist)}",
            f"rotation = {_vec(matrix_to_axis_angle_np(c.R))}",
            f"translation = {_vec(c.t)}",
            f"fisheye = {'true' if c.fisheye else 'false'}",
            "",
        ]
    out += ["[metadata]", "adjusted = false", "error = 0.0", 'units = "m"', 'generator = "mvcap"', ""]
    return "\n".join(out)


def write(rig: Rig, path: Path) -> list[str]:
    return write_checked(rig, path, dumps, "calibration.toml")
