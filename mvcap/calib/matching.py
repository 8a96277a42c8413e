"""Match video files to calibration cameras, and check their image sizes.

Rules, applied in this order to what is still unmatched:

0. the explicit ``mapping`` {camera name: video file} (CLI ``--map NAME=FILE``);
   it comes first so that it can override the automatic rules;
1. the video's file name equals the camera's recorded ``video`` field;
2. the file stem equals the camera name (``cam01.mp4`` <-> ``cam01``);
3. normalised names are equal: lower case, non-alphanumerics removed, leading
   zeros of the trailing number removed (``cam_01``, ``CAM01``, ``Cam-1`` -> ``cam1``);
4. a bare number matches the other side's trailing number (``1.mp4`` <-> ``cam01``,
   ``Camera0.avi`` <-> camera ``0``).

A rule that would pair one item with two is an error; so is any video or camera
left unmatched at the end (the message lists both sides).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from mvcap.calib.camera import Camera, Rig
from mvcap.errors import MvcapInputError

#: a calibration and a video whose sizes differ by at most this many pixels (per axis) only warn
SIZE_TOLERANCE_PX = 16


def normalise_name(name: str) -> str:
    """``cam_01`` / ``CAM01`` / ``Cam-1`` -> ``cam1``; ``007`` -> ``7``."""
    s = re.sub(r"[^0-9a-z]", "", str(name).lower())
    return re.sub(r"0+(\d+)$", r"\1", s)


def _trailing_number(name: str) -> int | None:
    m = re.search(r"(\d+)$", normalise_name(name))
    return int(m.group(1)) if m else None


def _is_number(name: str) -> bool:
    return bool(re.fullmatch(r"\d+", normalise_name(name)))


def _stem(p: Path) -> str:
    return p.stem


def match_videos(
    rig: Rig, video_paths, mapping: dict[str, str] | None = None, what: str = "video"
) -> list[tuple[str, Path]]:
    """Pair every camera of ``rig`` with one video; returns [(camera name, path)] in rig order.

    what: the name of the items in messages ("video", or "keypoint entry" for ``--keypoints``).
    """
    what_pl = what + "s" if not what.endswith("y") else what[:-1] + "ies"
    videos = [Path(v) for v in video_paths]
    seen: dict[str, Path] = {}
    for v in videos:
        key = os.path.normpath(str(v))
        if key in seen:
            raise MvcapInputError(f"{what} {v} is given twice")
        seen[key] = v
    pairs: dict[str, Path] = {}
    free_videos = list(videos)
    names = rig.names

    def take(cam: str, video: Path) -> None:
        pairs[cam] = video
        free_videos.remove(video)

    for cam, file in (mapping or {}).items():
        if cam not in names:
            raise MvcapInputError(
                f"--map {cam}={file}: the calibration has no camera '{cam}' (cameras: {', '.join(names)})"
            )
        if cam in pairs:
            raise MvcapInputError(f"--map names camera '{cam}' twice")
        f = Path(file)
        hits = [v for v in free_videos if os.path.normpath(str(v)) == os.path.normpath(str(f))]
        if not hits:
            hits = [v for v in free_videos if v.name == f.name] or [v for v in free_videos if _stem(v) == str(file)]
        if len(hits) != 1:
            found = "matches none" if not hits else f"matches {len(hits)}"
            raise MvcapInputError(
                f"--map {cam}={file}: {found} of the {what_pl} still unmatched ({', '.join(str(v) for v in free_videos) or 'none'}); "
                f"expected one {what} path, file name or stem"
            )
        take(cam, hits[0])

    rules = [
        ("recorded video name", lambda c, v: bool(c.video) and Path(c.video).name == v.name),
        ("file stem", lambda c, v: _stem(v) == c.name),
        ("normalised name", lambda c, v: normalise_name(_stem(v)) == normalise_name(c.name)),
        (
            "camera number",
            lambda c, v: (
                (_is_number(_stem(v)) or _is_number(c.name))
                and _trailing_number(_stem(v)) is not None
                and _trailing_number(_stem(v)) == _trailing_number(c.name)
            ),
        ),
    ]
    for rule, test in rules:
        cams = [rig[n] for n in names if n not in pairs]
        found: dict[str, list[Path]] = {c.name: [v for v in free_videos if test(c, v)] for c in cams}
        by_video: dict[Path, list[str]] = {}
        for c, vs in found.items():
            for v in vs:
                by_video.setdefault(v, []).append(c)
        for c, vs in found.items():
            if len(vs) > 1:
                raise MvcapInputError(
                    f"camera '{c}' matches several {what_pl} by {rule}: {', '.join(str(v) for v in vs)}; use --map {c}=FILE"
                )
        for v, cs in by_video.items():
            if len(cs) > 1:
                raise MvcapInputError(
                    f"{what} {v} matches several cameras by {rule}: {', '.join(cs)}; use --map NAME={v.name}"
                )
        for c, vs in found.items():
            if vs:
                take(c, vs[0])

    left_cams = [n for n in names if n not in pairs]
    if left_cams or free_videos:
        raise MvcapInputError(
            f"{what_pl} and calibration cameras do not match one to one: "
            f"unmatched cameras: {', '.join(left_cams) or 'none'}; "
            f"unmatched {what_pl}: {', '.join(str(v) for v in free_videos) or 'none'}"
            f" (all cameras: {', '.join(names)}). Rename the files, or pair them with --map NAME=FILE"
        )
    return [(n, pairs[n]) for n in names]


def check_image_size(camera: Camera, video_size: tuple[int, int], video_path) -> str | None:
    """Compare a video's (width, height) with the camera's calibrated size.

    Returns None when equal, a warning string for a difference of at most 16 px
    per axis (pixel coordinates keep their top-left origin; the calibration is
    used as is), and raises MvcapInputError for a larger difference or when one is
    portrait and the other landscape.
    """
    try:
        vw, vh = (int(x) for x in video_size)
    except (TypeError, ValueError):
        raise MvcapInputError(f"{video_path}: video size {video_size!r} is not (width, height)") from None
    cw, ch = camera.size
    if (vw, vh) == (cw, ch):
        return None
    both = f"{video_path} is {vw}x{vh} but camera '{camera.name}' is calibrated for {cw}x{ch}"
    if (vw > vh and cw < ch) or (vw < vh and cw > ch):
        raise MvcapInputError(
            f"{both}: one is portrait and the other landscape; the video may be rotated (check its rotation metadata) "
            "or the calibration was made for the sensor before rotation"
        )
    dw, dh = abs(vw - cw), abs(vh - ch)
    if dw <= SIZE_TOLERANCE_PX and dh <= SIZE_TOLERANCE_PX:
        return (
            f"{both} (a difference of {dw} x {dh} px, e.g. codec padding); pixel coordinates keep their top-left origin"
        )
    hint = (
        " (the same aspect ratio: the video looks resized; scale the calibration to it)"
        if abs(vw * ch - vh * cw) <= max(vw, cw)
        else ""
    )
    raise MvcapInputError(
        f"{both}: the sizes differ by {dw} x {dh} px (at most {SIZE_TOLERANCE_PX} px is tolerated){hint}"
    )
