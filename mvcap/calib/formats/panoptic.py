"""CMU Panoptic Studio ``calibration_<seq>.json``.

```json
{"calibDataSource": "...",
 "cameras": [{"name": "00_00", "type": "hd", "resolution": [1920, 1080], "panel": 0, "node": 0,
              "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], "distCoef": [k1, k2, p1, p2, k3],
              "R": [[...], [...], [...]], "t": [[tx], [ty], [tz]]}]}
```

R, t are world->camera with t in **centimetres**; distCoef is in OpenCV order.
Camera selection: when any camera has ``"type": "hd"`` only the hd cameras are
kept (the VGA and Kinect cameras of the dome are dropped, and a note says how
many); a file without hd cameras keeps all of them. Order is file order.
The writer emits hd cameras with panel 0 and node = index.
"""

from __future__ import annotations

import json
from pathlib import Path

from mvcap.calib.camera import Rig
from mvcap.calib.formats._common import (
    Where,
    camera_list,
    make_camera,
    make_rig,
    read_mapping,
    require,
    required_numbers,
    scale_for,
    size_pair,
    string,
    type_name,
    write_checked,
)
from mvcap.calib.formats._json import load_json

NAME = "panoptic"
TITLE = "CMU Panoptic calibration JSON"
EXTENSIONS = (".json",)


def sniff(text: str) -> bool:
    s = text.lstrip()
    return s.startswith("{") and '"cameras"' in s and '"K"' in s


def read(path: Path, units: str | None = None) -> Rig:
    where, doc = read_mapping(path, load_json, "a JSON object with a 'cameras' list")
    scale, _ = scale_for(units, where, "cm")
    items = camera_list(doc, where)
    for i, c in enumerate(items):
        if not isinstance(c, dict):
            raise Where(path, f"#{i + 1}").error(f"expected a camera object, got {type_name(c)}")
    notes = []
    if any(c.get("type") == "hd" for c in items):
        dropped = len(items) - sum(c.get("type") == "hd" for c in items)
        items = [c for c in items if c.get("type") == "hd"]
        if dropped:
            notes.append(f"kept the {len(items)} hd cameras; dropped {dropped} others (vga, kinect)")
    cameras = []
    for i, c in enumerate(items):
        w0 = Where(path, f"#{i + 1}")
        name = string(require(c, "name", w0, "the camera name, e.g. '00_03'"), w0, "name")
        w = where.cam(name)
        res = required_numbers(c, "resolution", w, "[width, height] in pixels", shape=(2,))
        cameras.append(
            make_camera(
                where,
                name=name,
                size=size_pair(res, w, "resolution"),
                K=required_numbers(c, "K", w, "the 3x3 intrinsic matrix", shape=(3, 3)),
                dist=required_numbers(c, "distCoef", w, "OpenCV distortion coefficients"),
                R=required_numbers(c, "R", w, "the 3x3 world->camera rotation", shape=(3, 3)),
                t=required_numbers(c, "t", w, "the 3x1 world->camera translation in cm", shape=(3,)) * scale,
            )
        )
    return make_rig(where, cameras, NAME, notes)


def dumps(rig: Rig) -> str:
    cams = []
    for i, c in enumerate(rig):
        cams.append(
            {
                "name": c.name,
                "type": "hd",
                "resolution": [c.width, c.height],
                "panel": 0,
                "node": i,
                "K": c.K.tolist(),
                "distCoef": c.dist.tolist(),
                "R": c.R.tolist(),
                "t": (c.t * 100.0).reshape(3, 1).tolist(),
            }
        )
    return json.dumps({"calibDataSource": "mvcap", "cameras": cams}, indent=1) + "\n"


def write(rig: Rig, path: Path) -> list[str]:
    return write_checked(rig, path, dumps, "Panoptic JSON", fisheye=False)
