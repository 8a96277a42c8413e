"""Qualisys QTM calibration export (``.qca.txt``, XML).

```xml
<calibration ...>
  <cameras>
    <camera active="1" serial="26580" model="Miqus Video" viewrotation="0" ...>
      <fov_video left="0" top="0" right="1919" bottom="1087"/>
      <transform x="4263.3" y="2283.8" z="1794.3" r11=".." r12=".." ... r33=".."/>
      <intrinsic focallength="9.27" sensorMinU="0" sensorMaxU="122879" sensorMinV="0" sensorMaxV="69631"
                 focalLengthU="107872.6" focalLengthV="107880.3" centerPointU="60827.3" centerPointV="32684.0"
                 skew="0" radialDistortion1=".." radialDistortion2=".." radialDistortion3=".."
                 tangentalDistortion1=".." tangentalDistortion2=".."/>
    </camera>
  </cameras>
</calibration>
```

Conventions, and what mvcap chose where the format is silent:

* ``transform`` is camera->world: (x, y, z) is the camera centre in **mm**; the
  rotation is stored column by column (r11 r12 r13 is the first column, i.e. the
  camera's x axis in world coordinates). The Qualisys camera frame has +y up and
  looks along -z, so the OpenCV world->camera rotation is ``diag(1,-1,-1) @ Q``
  with ``Q[i][j] = r{i+1}{j+1}``.
* intrinsics are in sensor units of 1/64 pixel: ``fx = focalLengthU / 64``,
  ``cx = centerPointU / 64 - fov_video.left`` (likewise v/top); ``skew / 64`` goes to K[0,1].
* the distortion coefficients are **not** scaled: they act on normalised
  coordinates and are unit-free. OpenCV order is
  ``[radialDistortion1, radialDistortion2, tangentalDistortion1, tangentalDistortion2, radialDistortion3]``.
  (Pose2Sim divides them by 64, which makes typical lens values such as k1 = -0.05 negligible.)
* image size = ``fov_video`` ``right - left + 1`` by ``bottom - top + 1`` (the bounds are
  inclusive pixel indices; ``fov_marker`` or the sensor range are the fall-backs).
* ``viewrotation`` 90/180/270 marks a camera mounted on its side: its video is the
  sensor image turned 90 degrees clockwise / 180 / 90 counter-clockwise. The camera is
  converted into that turned image (size swapped for 90/270, K, distortion and R rotated),
  so the rig describes the video as the user sees it.
* when some cameras' ``model`` contains "Video", only those are kept (marker-only cameras
  have no video to match); otherwise all cameras are kept, in file order. Names are ``serial``.

Writing uses viewrotation 0 (the image frame is the sensor frame), fov bounds
``0..w-1``, ``sensorMaxU = 64 w - 1`` and ``focallength`` in mm assuming 5.54 um pixels
(mvcap ignores that field when reading).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mvcap.calib.camera import Camera, Rig
from mvcap.calib.formats._common import (
    Where,
    fnum,
    make_camera,
    make_rig,
    parse_float,
    parse_text,
    read_text,
    scale_for,
    write_checked,
)
from mvcap.errors import MvcapInputError

NAME = "qualisys"
TITLE = "Qualisys .qca.txt (XML)"
EXTENSIONS = (".qca.txt", ".qca", ".xml")

_FLIP = np.diag([1.0, -1.0, -1.0])  # Qualisys camera frame (y up, looking -z) <-> OpenCV
_PIXEL_MM = 5.54e-3


def sniff(text: str) -> bool:
    s = text.lstrip()
    return s.startswith("<") and "<camera" in s and ("<transform" in s or "<intrinsic" in s or "<calibration" in s)


def _attr(el, key: str, where: Where, default: float | None = None, alts: tuple[str, ...] = ()) -> float:
    for k in (key, *alts):
        if k in el.attrib:
            return parse_float(el.attrib[k], where, f"{el.tag}.{k}")
    if default is not None:
        return default
    raise where.error("missing (expected a number)", f"{el.tag}.{key}")


def _child(cam, tag: str, where: Where, required: bool = True):
    el = cam.find(tag)
    if el is None and required:
        raise where.error(f"missing <{tag}> element")
    return el


def rotate_image(cam: Camera, turns_cw: int) -> Camera:
    """The same camera described in its image turned ``turns_cw`` quarter turns clockwise.

    A point seen at pixel (u, v) in the original W x H image is at
    (H-1-v, u) after one clockwise turn, (W-1-u, H-1-v) after two and (v, W-1-u)
    after three; the returned camera projects it there (distortion included).
    """
    q = turns_cw % 4
    if q == 0:
        return cam
    if not cam.fisheye and cam.dist.size > 5 and np.any(cam.dist[5:] != 0):
        raise MvcapInputError(f"camera '{cam.name}': cannot turn a camera with more than 5 distortion coefficients")
    if cam.K[0, 1] != 0:
        raise MvcapInputError(f"camera '{cam.name}': cannot turn a camera with a skewed K (K[0,1] = {cam.K[0, 1]:g})")
    W, H = cam.size
    fx, fy, cx, cy = cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2]
    d = np.zeros(max(cam.dist.size, 5)) if cam.dist.size else np.zeros(0)
    d[: cam.dist.size] = cam.dist
    if q == 1:  # x' = -y, y' = x
        Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
        K = [[fy, 0, H - 1 - cy], [0, fx, cx], [0, 0, 1]]
        size = (H, W)
        if d.size:
            d[2], d[3] = d[3], -d[2]
    elif q == 2:  # x' = -x, y' = -y
        Rz = np.diag([-1.0, -1, 1])
        K = [[fx, 0, W - 1 - cx], [0, fy, H - 1 - cy], [0, 0, 1]]
        size = (W, H)
        if d.size:
            d[2], d[3] = -d[2], -d[3]
    else:  # x' = y, y' = -x
        Rz = np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])
        K = [[fy, 0, cy], [0, fx, W - 1 - cx], [0, 0, 1]]
        size = (H, W)
        if d.size:
            d[2], d[3] = -d[3], d[2]
    if cam.fisheye:
        d = cam.dist.copy()  # radially symmetric: unchanged by turns
    return cam.with_(size=size, K=np.array(K), dist=d, R=Rz @ cam.R, t=Rz @ cam.t)


def read(path: Path, units: str | None = None) -> Rig:
    where = Where(path)
    text = read_text(path)
    root = parse_text(ET.fromstring, text, where, "XML", ET.ParseError)
    scale, _ = scale_for(units, where, "mm")
    elements = root.findall(".//cameras/camera")
    if not elements:
        raise where.error("no <cameras><camera> elements found (expected a Qualisys calibration export)")
    video = [c for c in elements if "video" in c.attrib.get("model", "").lower()]
    notes = []
    if video and len(video) < len(elements):
        dropped = [c.attrib.get("serial", "?") for c in elements if c not in video]
        notes.append(f"kept the {len(video)} video cameras; dropped marker cameras {dropped}")
        elements = video
    cameras = []
    for i, el in enumerate(elements):
        w0 = Where(path, f"#{i + 1}")
        name = el.attrib.get("serial", "").strip()
        if not name:
            raise w0.error("missing (expected the camera serial, used as its name)", "camera.serial")
        w = where.cam(name)
        rot_text = el.attrib.get("viewrotation", "0").strip() or "0"
        if rot_text not in ("0", "90", "180", "270"):
            raise w.error(f"expected 0, 90, 180 or 270, got {rot_text!r}", "camera.viewrotation")
        fov = _child(el, "fov_video", w, False)
        if fov is None:
            fov = _child(el, "fov_marker", w, False)
        intr = _child(el, "intrinsic", w)
        tr = _child(el, "transform", w)
        if fov is not None:
            left, top = _attr(fov, "left", w), _attr(fov, "top", w)
            width = _attr(fov, "right", w) - left + 1
            height = _attr(fov, "bottom", w) - top + 1
        else:
            left = top = 0.0
            width = (_attr(intr, "sensorMaxU", w) - _attr(intr, "sensorMinU", w, 0.0)) / 64
            height = (_attr(intr, "sensorMaxV", w) - _attr(intr, "sensorMinV", w, 0.0)) / 64
        if width < 1 or height < 1 or width > 1e6 or height > 1e6:
            raise w.error(f"image size {width:g}x{height:g} from <fov_video> is implausible (expected positive sizes)")
        K = np.array(
            [
                [
                    _attr(intr, "focalLengthU", w) / 64,
                    _attr(intr, "skew", w, 0.0) / 64,
                    _attr(intr, "centerPointU", w) / 64 - left,
                ],
                [0.0, _attr(intr, "focalLengthV", w) / 64, _attr(intr, "centerPointV", w) / 64 - top],
                [0.0, 0.0, 1.0],
            ]
        )
        tang = ("tangentialDistortion1",), ("tangentialDistortion2",)
        dist = [
            _attr(intr, "radialDistortion1", w, 0.0),
            _attr(intr, "radialDistortion2", w, 0.0),
            _attr(intr, "tangentalDistortion1", w, 0.0, tang[0]),
            _attr(intr, "tangentalDistortion2", w, 0.0, tang[1]),
            _attr(intr, "radialDistortion3", w, 0.0),
        ]
        Q = np.array([[_attr(tr, f"r{i}{j}", w) for j in (1, 2, 3)] for i in (1, 2, 3)])
        centre = np.array([_attr(tr, k, w) for k in "xyz"]) * scale
        R = _FLIP @ Q
        cam = make_camera(
            where, name=name, size=(int(round(width)), int(round(height))), K=K, dist=dist, R=R, t=-R @ centre
        )
        if rot_text != "0":
            try:
                cam = rotate_image(cam, int(rot_text) // 90)
            except MvcapInputError as e:
                raise MvcapInputError(f"{where.source}: {e}") from None
        cameras.append(cam)
    return make_rig(where, cameras, NAME, notes)


def dumps(rig: Rig) -> str:
    root = ET.Element(
        "calibration",
        {"source": "mvcap", "created": "", "qtm-version": "none", "type": "regular", "wandLength": "none"},
    )
    ET.SubElement(root, "results", {"std-dev": "0.", "min-max-diff": "0."})
    cams = ET.SubElement(root, "cameras")
    for c in rig:
        w, h = c.size
        el = ET.SubElement(
            cams,
            "camera",
            {
                "active": "1",
                "avg-residual": "0.",
                "point-count": "0",
                "serial": c.name,
                "model": "none",
                "viewrotation": "0",
            },
        )
        bounds = {"left": "0", "top": "0", "right": str(w - 1), "bottom": str(h - 1)}
        for tag in ("fov_marker", "fov_marker_max", "fov_video", "fov_video_max"):
            ET.SubElement(el, tag, bounds)
        Q = _FLIP @ c.R
        attrs = {k: fnum(v) for k, v in zip("xyz", c.center * 1000.0)}
        attrs.update({f"r{i + 1}{j + 1}": fnum(Q[i, j]) for i in range(3) for j in range(3)})
        ET.SubElement(el, "transform", attrs)
        d = np.zeros(5)
        d[: min(c.dist.size, 5)] = c.dist[:5]
        K = c.K
        ET.SubElement(
            el,
            "intrinsic",
            {
                "focallength": fnum(K[0, 0] * _PIXEL_MM),
                "sensorMinU": "0",
                "sensorMaxU": str(64 * w - 1),
                "sensorMinV": "0",
                "sensorMaxV": str(64 * h - 1),
                "focalLengthU": fnum(K[0, 0] * 64),
                "focalLengthV": fnum(K[1, 1] * 64),
                "centerPointU": fnum(K[0, 2] * 64),
                "centerPointV": fnum(K[1, 2] * 64),
                "skew": fnum(K[0, 1] * 64),
                "radialDistortion1": fnum(d[0]),
                "radialDistortion2": fnum(d[1]),
                "radialDistortion3": fnum(d[4]),
                "tangentalDistortion1": fnum(d[2]),
                "tangentalDistortion2": fnum(d[3]),
            },
        )
    ET.indent(root, "  ")
    return "<?xml version='1.0' encoding='UTF-8'?>\n" + ET.tostring(root, encoding="unicode") + "\n"


def write(rig: Rig, path: Path) -> list[str]:
    return write_checked(rig, path, dumps, "Qualisys .qca.txt", fisheye=False, max_dist=5)
