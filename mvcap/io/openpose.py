"""OpenPose's per-frame keypoint JSON: read and write (one camera, one file per frame).

OpenPose (``--write_json``) and Pose2Sim write one file per frame and camera, named
``{video}_{frame:012d}_keypoints.json`` (Pose2Sim's tracked files: ``cam01.0012.json``)::

    {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": [x0, y0, c0, x1, y1, c1, ...]}, ...]}

A person is a (K, 3) array per keypoint: x, y in pixels (column, row of the image), confidence in
[0, 1]; OpenPose writes 0, 0, 0 for a keypoint it did not find. A person entry without keypoints
(``{}``, as Pose2Sim's person association writes for someone a view does not see, or an empty list)
means nobody there: read as None. Other keys (face and hand keypoints, ids) are ignored on reading
and not written. Plain data: numpy arrays and lists, no mvcap types.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_text

#: the "version" written in every file (OpenPose 1.3 and later)
VERSION = 1.3

#: the layout of one person entry, for messages
_PERSON = '{"pose_keypoints_2d": [x, y, c, ...]}'


def frame_name(video: str, t: int) -> str:
    """OpenPose's file name for frame ``t`` (from 0) of ``video``: ``{video}_{t:012d}_keypoints.json``."""
    return f"{video}_{t:012d}_keypoints.json"


def frame_number(path: Path) -> int | None:
    """The frame number in a file's name: its last run of digits (``cam01_000000000012_keypoints.json`` and
    ``cam01.0012.json`` -> 12), None when the name has none."""
    nums = re.findall(r"\d+", path.stem)
    return int(nums[-1]) if nums else None


def _frame_sort_key(p: Path):
    n = frame_number(p)
    return (n if n is not None else -1, p.name)


def frame_document(persons: Sequence[np.ndarray | None], decimals: int | None = None) -> dict:
    """One frame's JSON object: ``persons`` are (K, 3) arrays (x, y px, confidence), None for an entry
    without keypoints (``{}``); ``decimals`` rounds the values (None: float64 as given)."""
    people = []
    for p in persons:
        if p is None:
            people.append({})
            continue
        a = np.asarray(p, np.float64).reshape(-1)
        people.append({"person_id": [-1], "pose_keypoints_2d": (a if decimals is None else a.round(decimals)).tolist()})
    return {"version": VERSION, "people": people}


def write_frame(path: str | Path, persons: Sequence[np.ndarray | None], decimals: int | None = None) -> None:
    """Write one frame file atomically (see :func:`frame_document`; the folder is made if needed)."""
    atomic_write_text(path, json.dumps(frame_document(persons, decimals)))


def write_folder(
    folder: str | Path,
    frames: Sequence[Sequence[np.ndarray | None]] | np.ndarray,
    video: str,
    decimals: int | None = None,
) -> list[Path]:
    """Write one camera's frames into ``folder``, file t named :func:`frame_name` (``video``, t).

    frames: (T, P, K, 3) float (x, y px, confidence), or per frame a sequence of (K, 3) persons (None: an entry
      without keypoints), P may differ between frames. Returns the paths written, in frame order.
    """
    folder = Path(folder)
    paths = []
    for t, persons in enumerate(frames):
        paths.append(folder / frame_name(video, t))
        write_frame(paths[-1], list(persons), decimals)
    return paths


def read_frame(path: str | Path, keypoints: int | None = None) -> list[np.ndarray | None]:
    """One frame file's people: per person entry a (K, 3) float64 array (x, y px, confidence), or None for
    an entry without keypoints (``{}``, no ``pose_keypoints_2d`` or an empty list).

    keypoints: the count K every person must have (the earlier frames'); None: the first person's.
    Keypoints whose x or y is not a finite number (or beyond 1e7 px) become 0, 0, 0; confidences are
    clipped to [0, 1]. A file that is not OpenPose JSON raises MvcapInputError naming it and the entry.
    """
    f = Path(path)
    try:
        doc = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as e:
        raise MvcapInputError(
            f"{f}: not readable JSON ({type(e).__name__}: {str(e)[:120]}); expected one OpenPose keypoint file per frame"
        ) from None
    people = doc.get("people") if isinstance(doc, dict) else None
    if not isinstance(people, list):
        raise MvcapInputError(f"{f}: no 'people' list (expected OpenPose output: {{\"people\": [{_PERSON}]}})")
    persons: list[np.ndarray | None] = []
    K = keypoints
    for i, person in enumerate(people):
        if not isinstance(person, dict):
            raise MvcapInputError(f"{f}: people[{i}] is not an object (expected {_PERSON})")
        vals = person.get("pose_keypoints_2d")
        if vals is None or (isinstance(vals, list) and not vals):
            persons.append(None)
            continue
        if not isinstance(vals, list) or not all(isinstance(v, (int, float)) or v is None for v in vals):
            raise MvcapInputError(
                f"{f}: people[{i}].pose_keypoints_2d is not a flat list of numbers (expected x, y, confidence per keypoint)"
            )
        try:
            a = np.asarray([np.nan if v is None else v for v in vals], dtype=np.float64)
        except (OverflowError, ValueError):
            raise MvcapInputError(
                f"{f}: people[{i}].pose_keypoints_2d holds a number too large for a pixel coordinate"
            ) from None
        if a.size % 3:
            raise MvcapInputError(
                f"{f}: people[{i}].pose_keypoints_2d has {a.size} values (expected 3 per keypoint: x, y, confidence)"
            )
        k = a.size // 3
        if K is None:
            K = k
        elif k != K:
            raise MvcapInputError(
                f"{f}: people[{i}].pose_keypoints_2d has {k} keypoints but earlier frames have {K}; expected one keypoint set in every file "
                "(a file from another detector or model in the folder?)"
            )
        kp = a.reshape(k, 3)
        bad = ~np.isfinite(kp).all(1) | (np.abs(kp[:, :2]) > 1e7).any(1)
        kp[bad] = 0.0
        kp[:, 2] = np.clip(kp[:, 2], 0.0, 1.0)
        persons.append(kp)
    return persons


@dataclass
class OpenPoseFrames:
    """One camera's OpenPose JSON files, read (:func:`read_folder`).

    frames: per file (in frame order) a list of (K, 3) float64 arrays (x, y px, confidence), one per person
      with keypoints.
    K: keypoints per person (None when no file has a person).
    numbers: per file the frame number in its name (:func:`frame_number`), or None when a name has no
      number or two files share one (then files count in sort order).
    empty_people: "file: people[i]" for person entries without keypoints (``{}``), read as no person.
    """

    folder: Path
    frames: list[list[np.ndarray]]
    K: int | None
    numbers: list[int] | None
    empty_people: list[str] = field(default_factory=list)


def read_folder(folder: str | Path) -> OpenPoseFrames:
    """Read one camera's folder of OpenPose JSON frames (``*.json``, sorted by :func:`frame_number`, then name).

    Every file is read with :func:`read_frame`, every person must have the first person's keypoint count.
    A folder that cannot be listed or has no .json file raises MvcapInputError naming it.
    """
    folder = Path(folder)
    try:
        files = sorted((f for f in folder.glob("*.json") if f.is_file()), key=_frame_sort_key)
    except OSError as e:
        raise MvcapInputError(f"{folder}: cannot list the folder ({e.strerror or e})") from None
    if not files:
        raise MvcapInputError(f"{folder}: no OpenPose .json files found (expected one file per frame)")
    frames: list[list[np.ndarray]] = []
    empty: list[str] = []
    K: int | None = None
    for f in files:
        persons = read_frame(f, K)
        empty.extend(f"{f.name}: people[{i}]" for i, p in enumerate(persons) if p is None)
        frames.append([p for p in persons if p is not None])
        K = next((len(p) for p in frames[-1]), K)
    numbers = [frame_number(f) for f in files]
    if any(n is None for n in numbers) or len(set(numbers)) != len(numbers):
        numbers = None
    return OpenPoseFrames(folder, frames, K, numbers, empty)
