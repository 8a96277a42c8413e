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


def _plural(what: str) -> str:
    """``video`` -> ``videos``, ``keypoint entry`` -> ``keypoint entries``."""
    return what + "s" if not what.endswith("y") else what[:-1] + "ies"


def _same_recorded_name(cam: Camera, video: Path) -> bool:
    """Rule 1: the video's file name equals the camera's recorded ``video`` field."""
    return bool(cam.video) and Path(cam.video).name == video.name


def _same_stem(cam: Camera, video: Path) -> bool:
    """Rule 2: the file stem equals the camera name."""
    return _stem(video) == cam.name


def _same_normalised_name(cam: Camera, video: Path) -> bool:
    """Rule 3: the normalised file stem equals the normalised camera name (:func:`normalise_name`)."""
    return normalise_name(_stem(video)) == normalise_name(cam.name)


def _same_camera_number(cam: Camera, video: Path) -> bool:
    """Rule 4: one side is a bare number, equal to the other side's trailing number."""
    return (
        (_is_number(_stem(video)) or _is_number(cam.name))
        and _trailing_number(_stem(video)) is not None
        and _trailing_number(_stem(video)) == _trailing_number(cam.name)
    )


#: the automatic rules, in the order they are applied: (name in messages, test of one camera and one video)
_RULES = (
    ("recorded video name", _same_recorded_name),
    ("file stem", _same_stem),
    ("normalised name", _same_normalised_name),
    ("camera number", _same_camera_number),
)


def match_videos(
    rig: Rig, video_paths, mapping: dict[str, str] | None = None, what: str = "video"
) -> list[tuple[str, Path]]:
    """Pair every camera of ``rig`` with one video; returns [(camera name, path)] in rig order.

    what: the name of the items in messages ("video", or "keypoint entry" for ``--keypoints``).
    The explicit ``mapping`` first (:func:`_mapped_pairs`), then each of ``_RULES`` on what is still unmatched
    (:func:`_rule_pairs`); anything left unmatched at the end is an error.
    """
    names = rig.names
    videos = _distinct_paths(video_paths, what)
    pairs = _mapped_pairs(names, videos, mapping or {}, what)
    for rule, test in _RULES:
        cams = [rig[n] for n in names if n not in pairs]
        pairs.update(_rule_pairs(rule, test, cams, _unmatched(videos, pairs), what))
    _check_all_matched(names, _unmatched(videos, pairs), pairs, what)
    return [(n, pairs[n]) for n in names]


def _unmatched(videos: list[Path], pairs: dict[str, Path]) -> list[Path]:
    """The videos that no camera of ``pairs`` has, in the given order."""
    taken = set(pairs.values())
    return [v for v in videos if v not in taken]


def _distinct_paths(video_paths, what: str) -> list[Path]:
    """The items as Paths, in the given order; one given twice (the same normalised path) is an error."""
    videos = [Path(v) for v in video_paths]
    seen: dict[str, Path] = {}
    for v in videos:
        key = os.path.normpath(str(v))
        if key in seen:
            raise MvcapInputError(f"{what} {v} is given twice")
        seen[key] = v
    return videos


def _mapped_pairs(names: list[str], videos: list[Path], mapping: dict[str, str], what: str) -> dict[str, Path]:
    """Rule 0, the explicit ``mapping`` {camera name: path, file name or stem}: {camera name: video}.

    names: the rig's cameras; videos: the distinct items. A camera the rig lacks, or a file that matches
    none or several of the videos still unmatched, is an error naming the ``--map`` entry.
    """
    pairs: dict[str, Path] = {}
    free_videos = list(videos)
    for cam, file in mapping.items():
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
                f"--map {cam}={file}: {found} of the {_plural(what)} still unmatched ({', '.join(str(v) for v in free_videos) or 'none'}); "
                f"expected one {what} path, file name or stem"
            )
        pairs[cam] = hits[0]
        free_videos.remove(hits[0])
    return pairs


def _rule_pairs(rule: str, test, cams: list[Camera], free_videos: list[Path], what: str) -> dict[str, Path]:
    """One automatic rule on the unmatched cameras and videos: {camera name: video} for those it pairs.

    test: (Camera, Path) -> bool. A camera that matches several videos, or a video several cameras, is an
    error naming ``rule``.
    """
    found: dict[str, list[Path]] = {c.name: [v for v in free_videos if test(c, v)] for c in cams}
    by_video: dict[Path, list[str]] = {}
    for c, vs in found.items():
        for v in vs:
            by_video.setdefault(v, []).append(c)
    for c, vs in found.items():
        if len(vs) > 1:
            raise MvcapInputError(
                f"camera '{c}' matches several {_plural(what)} by {rule}: {', '.join(str(v) for v in vs)}; use --map {c}=FILE"
            )
    for v, cs in by_video.items():
        if len(cs) > 1:
            raise MvcapInputError(
                f"{what} {v} matches several cameras by {rule}: {', '.join(cs)}; use --map NAME={v.name}"
            )
    return {c: vs[0] for c, vs in found.items() if vs}


def _check_all_matched(names: list[str], free_videos: list[Path], pairs: dict[str, Path], what: str) -> None:
    """Fail, listing both sides, when a camera of ``names`` or a video is left unmatched."""
    left_cams = [n for n in names if n not in pairs]
    if left_cams or free_videos:
        what_pl = _plural(what)
        raise MvcapInputError(
            f"{what_pl} and calibration cameras do not match one to one: "
            f"unmatched cameras: {', '.join(left_cams) or 'none'}; "
            f"unmatched {what_pl}: {', '.join(str(v) for v in free_videos) or 'none'}"
            f" (all cameras: {', '.join(names)}). Rename the files, or pair them with --map NAME=FILE"
        )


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
