"""mvcap's own rig.yaml: every Camera field, explicit units (schema in calib/README.md).

```yaml
mvcap_rig: 1            # format marker and version (optional when reading)
units: m                # required: m, cm or mm; applies to every t
notes: free text        # optional
intrinsics_only: true   # optional: the file holds intrinsics only (R = I, t = 0), as 'mvcap calib intrinsics' writes
cameras:
  - name: cam01
    width: 1920
    height: 1080
    K: [[1400.0, 0.0, 960.0], [0.0, 1400.0, 540.0], [0.0, 0.0, 1.0]]
    dist: [-0.1, 0.02, 0.0, 0.0, 0.0]     # OpenCV order; 0/4/5/8/12/14 values (4 for fisheye)
    model: pinhole                          # optional: pinhole (default) or fisheye
    R: [[...], [...], [...]]                # world->camera; or rvec: [rx, ry, rz] (Rodrigues, radians)
    t: [0.0, 1.2, 3.5]                      # world->camera translation, in `units`
    time_offset: 0.0                        # optional, seconds
    video: cam01.mp4                        # optional
```

An unknown key anywhere is an error that names it.
"""

from __future__ import annotations

from pathlib import Path

from mvcap.calib.camera import Rig
from mvcap.calib.formats._common import (
    UNITS,
    Where,
    camera_list,
    fnum,
    make_camera,
    make_rig,
    number,
    numbers,
    read_mapping,
    require,
    required_numbers,
    rotation_from,
    string,
    type_name,
    width_height,
)
from mvcap.calib.formats._yaml import load_yaml

NAME = "rig"
TITLE = "mvcap rig.yaml"
EXTENSIONS = (".yaml", ".yml")

_TOP_KEYS = {"mvcap_rig", "units", "notes", "intrinsics_only", "cameras"}
_CAM_KEYS = {"name", "width", "height", "K", "dist", "model", "R", "rvec", "t", "time_offset", "video"}


def sniff(text: str) -> bool:
    s = text.lstrip()
    if s.startswith("%YAML") or "!!opencv-matrix" in s:
        return False
    return ("mvcap_rig:" in s) or ("cameras:" in s and "units:" in s)


def read(path: Path, units: str | None = None) -> Rig:
    where, doc = read_mapping(path, load_yaml, "a mapping with 'units' and 'cameras' at the top")
    for key in doc:
        if key not in _TOP_KEYS:
            raise where.error(f"unknown key {key!r} at the top level (expected one of {', '.join(sorted(_TOP_KEYS))})")
    if "mvcap_rig" in doc and doc["mvcap_rig"] != 1:
        raise where.error(f"unsupported version {doc['mvcap_rig']!r} (expected 1)", "mvcap_rig")
    file_units = require(doc, "units", where, f"the length unit of t: one of {', '.join(UNITS)}")
    if not isinstance(file_units, str) or file_units.strip().lower() not in UNITS:
        raise where.error(f"expected one of {', '.join(UNITS)}, got {type_name(file_units)}", "units")
    file_units = file_units.strip().lower()
    override_note = None
    if units is not None and units != file_units:
        if not isinstance(units, str) or units.strip().lower() not in UNITS:
            raise where.error(f"unknown units {units!r} requested (expected one of {', '.join(UNITS)})", "units")
        override_note = f"the file says units: {file_units}, read as {units.strip().lower()} as requested (--units)"
        file_units = units.strip().lower()
    scale = UNITS[file_units]
    notes = doc.get("notes")
    if notes is not None and not isinstance(notes, str):
        raise where.error(f"expected a string, got {type_name(notes)}", "notes")
    intrinsics_only = doc.get("intrinsics_only", False)
    if not isinstance(intrinsics_only, bool):
        raise where.error(f"expected true or false, got {type_name(intrinsics_only)}", "intrinsics_only")
    cameras = []
    for i, c in enumerate(camera_list(doc, where)):
        w0 = Where(path, f"#{i + 1}")
        if not isinstance(c, dict):
            raise w0.error(f"expected a mapping of camera fields, got {type_name(c)}")
        name = require(c, "name", w0, "the camera name (a string)")
        if not isinstance(name, str):
            raise w0.error(f"expected a string (quote numbers such as '01'), got {type_name(name)}", "name")
        w = where.cam(string(name, w0, "name"))
        for key in c:
            if key not in _CAM_KEYS:
                raise w.error(f"unknown key {key!r} (expected one of {', '.join(sorted(_CAM_KEYS))})")
        if "R" not in c and "rvec" not in c:
            raise w.error("missing (expected the 3x3 world->camera rotation, or rvec: a Rodrigues vector)", "R")
        if "R" in c and "rvec" in c:
            raise w.error("has both R and rvec (expected only one)")
        if "R" in c:
            rot = numbers(c["R"], w, "R", shape=(3, 3))
        else:
            rot = rotation_from(numbers(c["rvec"], w, "rvec", shape=(3,)).tolist(), w, "rvec")
        model = c.get("model", "pinhole")
        if model not in ("pinhole", "fisheye"):
            raise w.error(f"expected 'pinhole' or 'fisheye', got {type_name(model)}", "model")
        video = c.get("video")
        if video is not None:
            video = string(video, w, "video")
        cameras.append(
            make_camera(
                where,
                name=w.camera,
                size=width_height(c, w, " in pixels"),
                K=required_numbers(c, "K", w, "the 3x3 intrinsic matrix in pixels", shape=(3, 3)),
                dist=required_numbers(c, "dist", w, "a list of OpenCV distortion coefficients (may be empty)"),
                R=rot,
                t=required_numbers(c, "t", w, f"the world->camera translation in {file_units}", shape=(3,)) * scale,
                fisheye=model == "fisheye",
                time_offset=number(c.get("time_offset", 0.0), w, "time_offset"),
                video=video,
            )
        )
    return make_rig(
        where, cameras, NAME, ([notes] if notes else []) + ([override_note] if override_note else []), intrinsics_only
    )


def _row(values) -> str:
    return "[" + ", ".join(fnum(v) for v in values) + "]"


def _q(s: str) -> str:
    import json

    return json.dumps(s, ensure_ascii=False)  # a JSON string is a valid YAML double-quoted scalar


def dumps(rig: Rig) -> str:
    lines = [
        "# mvcap camera rig: world->camera x_cam = R @ X + t; K in pixels; OpenCV distortion order",
        "mvcap_rig: 1",
        "units: m",
    ]
    if rig.notes:
        lines.append("notes: " + _q("; ".join(rig.notes)))
    if rig.intrinsics_only:
        lines.append("intrinsics_only: true")
    lines.append("cameras:")
    for cam in rig:
        lines.append(f"  - name: {_q(cam.name)}")
        lines.append(f"    width: {cam.width}")
        lines.append(f"    height: {cam.height}")
        lines.append("    K: [" + ", ".join(_row(r) for r in cam.K) + "]")
        lines.append("    dist: " + _row(cam.dist))
        if cam.fisheye:
            lines.append("    model: fisheye")
        lines.append("    R: [" + ", ".join(_row(r) for r in cam.R) + "]")
        lines.append("    t: " + _row(cam.t))
        if cam.time_offset != 0:
            lines.append(f"    time_offset: {fnum(cam.time_offset)}")
        if cam.video:
            lines.append(f"    video: {_q(cam.video)}")
    return "\n".join(lines) + "\n"


def write(rig: Rig, path: Path) -> list[str]:
    from mvcap.io.atomic import atomic_write_text

    atomic_write_text(path, dumps(rig))
    return []
