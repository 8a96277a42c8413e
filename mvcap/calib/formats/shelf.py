"""Shelf / Campus calibration JSON, as VoxelPose (calibration_shelf.json) and its followers use it.

A JSON object keyed by camera id, in one of two layouts:

* VoxelPose: ``{"0": {"R": 3x3, "T": 3x1, "fx", "fy", "cx", "cy", "k": 3x1, "p": 2x1}}``
  where R is world->camera and **T is the camera centre in world coordinates, in mm**
  (VoxelPose projects with ``R @ (X - T)``). k = (k1, k2, k3) and p = (p1, p2) are
  OpenCV's radial and tangential terms (VoxelPose's p[0] multiplies 2xy in x, as OpenCV's p1).
* Panoptic-like: ``{"0": {"K": 3x3, "distCoef": [...], "R": 3x3, "t": 3x1}}`` with t the
  world->camera translation. Its units are not fixed: metres are assumed and a rig whose
  cameras then lie more than 100 m apart is refused with the reason (pass ``units``).

Neither layout stores the image size: mvcap reads optional ``"width"``/``"height"``
(or ``"resolution": [w, h]``) keys, which it also writes, and otherwise takes
twice the principal point, with a note. Cameras are named by their key, in file order.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.calib.formats._common import (
    Where,
    check_spread,
    make_camera,
    make_rig,
    numbers,
    read_mapping,
    required_number,
    required_numbers,
    scale_for,
    size_pair,
    type_name,
    width_height,
    write_checked,
)
from mvcap.calib.formats._json import load_json

NAME = "shelf"
TITLE = "Shelf/Campus (VoxelPose) calibration JSON"
EXTENSIONS = (".json",)


def sniff(text: str) -> bool:
    s = text.lstrip()
    return s.startswith("{") and '"cameras"' not in s and '"R"' in s and ('"T"' in s or '"t"' in s)


def _size(c: dict, K: np.ndarray, w: Where, guessed: list[str]) -> tuple[int, int]:
    if "resolution" in c:
        r = numbers(c["resolution"], w, "resolution", shape=(2,))
        return size_pair(r, w, "resolution")
    if "width" in c or "height" in c:
        return width_height(c, w)
    guessed.append(w.camera)
    return int(round(2 * K[0, 2])), int(round(2 * K[1, 2]))


def read(path: Path, units: str | None = None) -> Rig:
    where, doc = read_mapping(path, load_json, "a JSON object keyed by camera id", empty=False)
    cameras, guessed, centres, layouts = [], [], [], set()
    for key, c in doc.items():
        w = where.cam(key)
        if not isinstance(c, dict):
            raise w.error(f"expected a camera object, got {type_name(c)}")
        R = required_numbers(c, "R", w, "the 3x3 world->camera rotation", shape=(3, 3))
        if "fx" in c or "T" in c:
            layouts.add("voxelpose")
            K = np.array(
                [
                    [
                        required_number(c, "fx", w, "the focal length in pixels"),
                        0.0,
                        required_number(c, "cx", w, "the principal point x"),
                    ],
                    [
                        0.0,
                        required_number(c, "fy", w, "the focal length in pixels"),
                        required_number(c, "cy", w, "the principal point y"),
                    ],
                    [0.0, 0.0, 1.0],
                ]
            )
            k = required_numbers(c, "k", w, "[k1, k2, k3]", shape=(3,))
            p = required_numbers(c, "p", w, "[p1, p2]", shape=(2,))
            dist = [k[0], k[1], p[0], p[1], k[2]]
            centre = required_numbers(c, "T", w, "the 3x1 camera centre in mm", shape=(3,))
            scale, u = scale_for(units, where, "mm")
            t = -R @ (centre * scale)
        else:
            layouts.add("k-r-t")
            K = required_numbers(c, "K", w, "the 3x3 intrinsic matrix (or fx, fy, cx, cy)", shape=(3, 3))
            dist = required_numbers(c, "distCoef", w, "OpenCV distortion coefficients")
            scale, u = scale_for(units, where, "m")
            t = required_numbers(c, "t", w, "the 3x1 world->camera translation", shape=(3,)) * scale
        cam = make_camera(where, name=str(key), size=_size(c, K, w, guessed), K=K, dist=dist, R=R, t=t)
        cameras.append(cam)
        centres.append(cam.center)
    if len(layouts) > 1:
        raise where.error(
            "mixes the VoxelPose layout (fx, T) and the K/R/t layout; expected one layout for all cameras"
        )
    if units is None and layouts == {"k-r-t"}:
        check_spread(centres, where, "m", "this layout does not state its units; metres assumed")
    notes = []
    if guessed:
        notes.append(f"no image size for {guessed}: taken as twice the principal point; check it against the videos")
    return make_rig(where, cameras, NAME, notes)


def dumps(rig: Rig) -> str:
    out = {}
    for c in rig:
        d = np.zeros(5)
        d[: min(5, c.dist.size)] = c.dist[:5]
        out[c.name] = {
            "R": c.R.tolist(),
            "T": (c.center * 1000.0).reshape(3, 1).tolist(),
            "fx": float(c.K[0, 0]),
            "fy": float(c.K[1, 1]),
            "cx": float(c.K[0, 2]),
            "cy": float(c.K[1, 2]),
            "k": [[d[0]], [d[1]], [d[4]]],
            "p": [[d[2]], [d[3]]],
            "width": c.width,
            "height": c.height,
        }
    return json.dumps(out, indent=1) + "\n"


def write(rig: Rig, path: Path) -> list[str]:
    return write_checked(rig, path, dumps, "Shelf/Campus JSON", fisheye=False, max_dist=5, skew=False)
