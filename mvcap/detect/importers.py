"""Import precomputed 2D keypoints (``--keypoints DIR``) instead of detecting.

DIR holds one entry per camera, matched to calibration cameras by name the
same way videos are (:func:`mvcap.calib.matching.match_videos`: file stem,
normalised name, camera number, ``--map``; a trailing ``_json`` is ignored):

* a folder of OpenPose JSON files (:mod:`mvcap.io.openpose`), one per frame, in frame order (sorted by
  the number in the file name): ``{"people": [{"pose_keypoints_2d": [x, y, c, ...]}]}``
  in BODY_25, BODY_25B or COCO (OpenPose COCO-18). A frame with no person is
  allowed (``"people": []``, or a person entry ``{}`` as Pose2Sim writes, which
  is reported). Frames are paired across cameras by the number in the file
  name: a camera that lacks a file has a missing frame there, reported.
* ``CAM.npz`` in mvcap's detections format (see :mod:`mvcap.detect.store`).

The keypoint set comes from ``keypoint_set`` or from the data: 18 values per
person -> OpenPose COCO-18, 33 -> BlazePose, 26 -> HALPE, 17 -> COCO-17. For 25
(BODY_25 or BODY_25B) the rule is: BODY_25's keypoint 8 is the mid-hip, the
midpoint of keypoints 9 and 12 (its hips); in BODY_25B keypoint 8 is an elbow.
If over the frames where all three are confident the median distance of
keypoint 8 from that midpoint is under 0.25 of the hip width, it is BODY_25;
above 0.75, BODY_25B; otherwise (or with no such frames) ``--keypoint-set`` is
required.

Several people in a frame: every person of every view is returned as read
(:class:`mvcap.detect.people.PeopleDetections`, as the detector gives them with
``--max-people`` > 1), and the run associates them across views and over time and
keeps one, by one path for both (:func:`mvcap.run.people.one_person`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.skeletons import BODY25, BODY25B, KeypointSet, get_keypoint_set, sets_with_count
from mvcap.detect.people import PeopleDetections
from mvcap.detect.store import Detections, boxes_from_keypoints
from mvcap.errors import MvcapInputError
from mvcap.io.openpose import OpenPoseFrames, read_folder
from mvcap.io.video import frame_spans

_COUNT_TO_SET = {18: "openpose_coco18", 33: "blazepose33", 26: "halpe26", 17: "coco17"}


def _mid_hip_ratio(kps: np.ndarray, min_conf: float = 0.3) -> float | None:
    """Median distance of keypoint 8 from the midpoint of keypoints 9 and 12, in hip widths ((N, 25, 3) samples)."""
    k8, r, l = kps[:, 8], kps[:, 9], kps[:, 12]
    ok = (k8[:, 2] > min_conf) & (r[:, 2] > min_conf) & (l[:, 2] > min_conf)
    if ok.sum() < 1:
        return None
    mid = 0.5 * (r[ok, :2] + l[ok, :2])
    width = np.linalg.norm(r[ok, :2] - l[ok, :2], axis=1)
    return float(np.median(np.linalg.norm(k8[ok, :2] - mid, axis=1) / np.maximum(width, 1.0)))


def _is_body25(kps: np.ndarray, min_conf: float = 0.3) -> bool | None:
    """BODY_25 vs BODY_25B from (N, 25, 3) samples (see the module docstring)."""
    ratio = _mid_hip_ratio(kps, min_conf)
    if ratio is None:
        return None
    if ratio < 0.25:
        return True
    if ratio > 0.75:
        return False
    return None


def guess_keypoint_set(K: int, samples: np.ndarray | None, where: str) -> KeypointSet:
    """The keypoint set for K keypoints per person (``samples``: (N, K, 3) to tell BODY_25 from BODY_25B)."""
    if K in _COUNT_TO_SET:
        return get_keypoint_set(_COUNT_TO_SET[K])
    if K == 25:
        verdict = _is_body25(samples) if samples is not None and len(samples) else None
        if verdict is None:
            raise MvcapInputError(
                f"{where}: 25 keypoints per person could be BODY_25 or BODY_25B and the data does not tell; pass --keypoint-set body25 or body25b"
            )
        return BODY25 if verdict else BODY25B
    cands = sets_with_count(K)
    if len(cands) == 1:
        return cands[0]
    raise MvcapInputError(
        f"{where}: {K} keypoints per person fit no known keypoint set (known: 17 COCO, 18 OpenPose COCO, 25 BODY_25/BODY_25B, 26 HALPE, 33 BlazePose); pass --keypoint-set NAME"
    )


def _camera_entries(root: Path) -> list[Path]:
    try:
        entries = [
            p
            for p in sorted(root.iterdir())
            if (p.is_dir() and any(p.glob("*.json"))) or (p.is_file() and p.suffix == ".npz")
        ]
    except OSError as e:
        raise MvcapInputError(f"--keypoints {root}: cannot read the folder ({e.strerror or e})") from None
    if not entries:
        raise MvcapInputError(
            f"--keypoints {root}: no per-camera keypoint folders (OpenPose .json files) or CAM.npz files found; expected one entry per "
            "camera, named after it (cam01/ or cam01_json/ holding one .json per frame, or cam01.npz)"
        )
    return entries


def match_keypoint_entries(dir: str | Path, rig: Rig, mapping: dict[str, str] | None = None) -> list[tuple[str, Path]]:
    """Pair every camera of ``rig`` with one entry of the ``--keypoints`` folder; [(camera, path)] in rig order."""
    from mvcap.calib.matching import match_videos

    root = Path(dir)
    if not root.is_dir():
        raise MvcapInputError(
            f"--keypoints {root}: not a folder (expected one OpenPose JSON folder or CAM.npz per camera)"
        )
    entries = _camera_entries(root)
    auto = dict(mapping or {})
    for p in entries:  # OpenPose's habit: cam01_json/
        stem = p.name[: -len("_json")] if p.name.endswith("_json") else None
        if stem and stem in rig.names and stem not in auto:
            auto[stem] = str(p)
    return match_videos(rig, entries, auto, what="keypoint entry")


@dataclass
class ImportedKeypoints:
    """What :func:`import_keypoints` read.

    detections: {camera name: Detections} in rig order, all with the same frame count: the first person of each
      file as read (with several people per file, the run keeps the one ``--person`` names from ``candidates``).
    warnings: the messages about missing frames and empty person entries.
    missing: {camera: frames without a file} (numbered JSON only; else empty).
    candidates: with several people in some file (and two views or more), every person of every view as read
      (:class:`mvcap.detect.people.PeopleDetections`, the detector's form with ``--max-people`` > 1, every
      skeleton a track of its own: the files carry no identity over time), which the run associates and
      chooses from (:func:`mvcap.run.people.one_person`); else None.
    everyone: with one person per file and ``person`` "all", {0: the detections}; else empty.
    """

    detections: dict[str, Detections]
    warnings: list[str] = field(default_factory=list)
    missing: dict[str, list[int]] = field(default_factory=dict)
    candidates: PeopleDetections | None = None
    everyone: dict[int, dict[str, Detections]] = field(default_factory=dict)


def import_keypoints(
    dir: str | Path,
    rig: Rig,
    keypoint_set: str | None = None,
    fps: float | None = None,
    mapping: dict[str, str] | None = None,
    person: str = "auto",
) -> ImportedKeypoints:
    """Read precomputed 2D keypoints for every camera of ``rig``.

    dir: folder with one entry per camera (see the module docstring).
    keypoint_set: set name (default: recognised from the data); a named BODY_25 /
      BODY_25B that the data contradict is refused.
    fps: frame rate of the JSON frames (needed unless every entry is an NPZ with times); an NPZ whose own times
      run at another rate is refused (:data:`FPS_AGREEMENT`), the frames are then at ``index / fps`` seconds.
    mapping: {camera name: entry name or path}, like ``--map``.
    person: ``--person``: with one person per file only "auto" and "all" (id 0) are accepted; with several, the
      run chooses from the result's ``candidates``.
    Returns an :class:`ImportedKeypoints` (the detections, warnings, missing frames and candidates).

    JSON frames are paired across cameras by the frame number in their file names
    (when every file of every JSON camera has one): a file a camera lacks is a
    missing frame of that camera (no person), reported in the warnings.
    """
    root = Path(dir)
    pairs = match_keypoint_entries(root, rig, mapping)
    kset = get_keypoint_set(keypoint_set) if keypoint_set else None
    got = ImportedKeypoints({})
    raw, read, npz, counts = _read_entries(pairs, kset, got.warnings)
    T = _pair_frames(root, raw, read, npz, counts, got)
    kset = _keypoint_set_of(root, raw, npz, kset)
    times = _frame_times(root, pairs, raw, npz, fps, T)
    out: dict[str, Detections] = {}
    for cam, _ in pairs:
        if cam in npz:
            d = npz[cam]
            out[cam] = Detections(
                cam,
                d.keypoints,
                d.box,
                d.present,
                d.keypoint_set,
                times if fps is not None else d.times,
                d.person_score,
            )
            continue
        kp = np.zeros((T, len(kset), 3), np.float32)
        for t, persons in enumerate(raw[cam]):
            if persons:
                kp[t] = persons[0]
        out[cam] = _detections(cam, kp, kset, times)
    multi = any(len(persons) > 1 for frames in raw.values() for persons in frames)
    if multi and len(out) >= 2:
        got.candidates = _candidates(out, raw, kset, times)
    elif person == "all":
        got.everyone[0] = out
    elif person != "auto":
        raise MvcapInputError(
            f"--person {person}: the keypoint files in {root} hold one person per frame; leave --person out (or pass --person auto)"
        )
    got.detections = out
    return got


def _read_entries(pairs: list[tuple[str, Path]], kset: KeypointSet | None, notes: list[str]):
    """Read every camera's entry: (raw {camera: per frame the persons' (K, 3) keypoints} and read {camera:
    OpenPoseFrames} of the JSON folders, npz {camera: Detections} of the CAM.npz files, counts {camera: frames}
    in ``pairs`` order); ``notes`` gets the empty person entries."""
    raw: dict[str, list[list[np.ndarray]]] = {}
    read: dict[str, OpenPoseFrames] = {}
    npz: dict[str, Detections] = {}
    counts: dict[str, int] = {}
    for cam, path in pairs:
        if path.is_file():
            npz[cam] = Detections.load(path, camera=cam, keypoint_set=kset.name if kset else None)
            counts[cam] = npz[cam].n_frames
            continue
        r = read_folder(path)
        read[cam] = r
        raw[cam] = r.frames
        counts[cam] = len(r.frames)
        if r.K is not None and kset is not None and r.K != len(kset):
            raise MvcapInputError(
                f"{path}: pose_keypoints_2d has {r.K} keypoints per person but --keypoint-set {kset.name} has {len(kset)}; "
                "pass the set these files hold, or leave --keypoint-set out to recognise it from the data"
            )
        if r.empty_people:
            notes.append(
                f"camera '{cam}': {len(r.empty_people)} person entr{'y' if len(r.empty_people) == 1 else 'ies'} without keypoints "
                f"in {path} (first: {r.empty_people[0]}) read as no person in that view"
            )
    return raw, read, npz, counts


def _pair_frames(
    root: Path,
    raw: dict,
    read: dict[str, OpenPoseFrames],
    npz: dict[str, Detections],
    counts: dict[str, int],
    got: ImportedKeypoints,
) -> int:
    """The frame count T of the import. Numbered JSON (every file of every JSON camera has a frame number):
    ``raw`` is laid out on the frame numbers (a file a camera lacks: no person there, in ``got.missing`` and its
    warnings); otherwise every camera must have the same frame count."""
    if not (read and not npz and all(r.numbers is not None for r in read.values())):
        if len(set(counts.values())) > 1:
            raise MvcapInputError(
                f"--keypoints {root}: cameras have different frame counts ("
                + ", ".join(f"{c}: {n}" for c, n in counts.items())
                + "); expected the same frames in every view (JSON files are paired by the frame number in their names only "
                "when every file has one)"
            )
        return next(iter(counts.values()))
    first = min(min(r.numbers) for r in read.values())
    last = max(max(r.numbers) for r in read.values())
    longest = max(len(r.frames) for r in read.values())
    if last - first + 1 > 4 * longest + 100:
        raise MvcapInputError(
            f"--keypoints {root}: the frame numbers in the file names run from {first} to {last}, but the longest camera has "
            f"{longest} files; expected one file per frame (rename the files, or check for a stray file)"
        )
    T = last - first + 1
    for cam, r in read.items():
        frames: list[list[np.ndarray]] = [[] for _ in range(T)]
        for n, persons in zip(r.numbers, r.frames):
            frames[n - first] = persons
        raw[cam] = frames
        have = {n - first for n in r.numbers}
        lacking = [t for t in range(T) if t not in have]
        got.missing[cam] = lacking
        if lacking:
            got.warnings.append(
                f"camera '{cam}': no keypoint file for {len(lacking)} of {T} frames (frames {frame_spans(lacking)}, numbered from "
                f"{first} as in the file names of {r.folder}); they are missing frames of that view, the other views carry on"
            )
    return T


def _keypoint_set_of(root: Path, raw: dict, npz: dict[str, Detections], kset: KeypointSet | None) -> KeypointSet:
    """The one keypoint set of every camera: the JSON's (``kset`` as given, checked against BODY_25/BODY_25B data,
    or recognised from the keypoint count) and the CAM.npz files'."""
    if raw:
        Ks = {len(p) for frames in raw.values() for persons in frames for p in persons}
        if not Ks:
            K = len(kset) if kset else None
        elif len(Ks) > 1:
            per_camera = {cam: sorted({len(p) for persons in frames for p in persons}) for cam, frames in raw.items()}
            raise MvcapInputError(
                f"--keypoints {root}: cameras disagree on the keypoint count ("
                + ", ".join(f"{cam}: {'/'.join(map(str, n)) or 'none'}" for cam, n in per_camera.items())
                + "); expected one keypoint set in every camera's files (run the same detector on every view)"
            )
        else:
            K = Ks.pop()
        samples = np.array([persons[0] for frames in raw.values() for persons in frames if persons]) if K else None
        if kset is None:
            if K is None:
                raise MvcapInputError(f"--keypoints {root}: no person in any frame; nothing to import")
            kset = guess_keypoint_set(K, samples, f"--keypoints {root}")
        elif K == 25 and kset.name in (BODY25.name, BODY25B.name) and samples is not None and len(samples):
            _check_named_body25(kset, samples, root)
    sets = {d.keypoint_set for d in npz.values()} | ({kset.name} if raw and kset else set())
    if len(sets) > 1:
        used = {cam: d.keypoint_set for cam, d in npz.items()} | (
            {cam: kset.name for cam in raw} if raw and kset else {}
        )
        raise MvcapInputError(
            f"--keypoints {root}: cameras use different keypoint sets ({', '.join(f'{cam}: {name}' for cam, name in used.items())}); "
            "expected one set in every view (run the same detector on every view)"
        )
    return get_keypoint_set(sets.pop())


def _frame_times(
    root: Path, pairs: list[tuple[str, Path]], raw: dict, npz: dict[str, Detections], fps: float | None, T: int
) -> np.ndarray:
    """(T,) seconds of the frames: ``index / fps``, or without ``fps`` the CAM.npz files' own times (JSON has none)."""
    if fps is None:
        with_times = [d for d in npz.values() if np.isfinite(d.times).all()]
        if raw or not with_times:
            what = "OpenPose JSON has no times" if raw else "its CAM.npz files hold no 'times'"
            raise MvcapInputError(
                f"--keypoints {root}: the frame rate is unknown ({what}); pass --fps RATE (the cameras' frames per second)"
            )
        return with_times[0].times
    if not (np.isfinite(fps) and fps > 0):
        raise MvcapInputError(f"--fps {fps}: expected a positive frame rate")
    for cam, path in pairs:
        if cam in npz:
            _check_fps_against_times(path, npz[cam].times, float(fps))
    return np.arange(T) / float(fps)


#: ``--fps`` and an NPZ's own times agree when their rates differ by at most this fraction (30 against NTSC's 30000/1001)
FPS_AGREEMENT = 0.002


def _check_fps_against_times(path: Path, times: np.ndarray, fps: float) -> None:
    """Refuse ``--fps`` where the NPZ ``path`` has times ((T,) seconds) of another rate: the motion would be
    stretched in time. Times that are absent (NaN), of one frame, or not increasing say no rate and pass."""
    from mvcap.io.timeline import estimate_fps

    times = np.asarray(times, np.float64)
    if len(times) < 2 or not np.isfinite(times).all() or not (np.diff(times) > 0).all():
        return
    rate = estimate_fps(times)
    if abs(rate - fps) > FPS_AGREEMENT * rate:
        raise MvcapInputError(
            f"{path}: its 'times' run at {rate:g} frames/s but --fps {fps:g} was given; with --fps the file's times would be replaced "
            f"and the motion stretched {rate / fps:.3g}x in time. Leave --fps out to use the file's times, or pass --fps {rate:g}"
        )


def _check_named_body25(kset: KeypointSet, samples: np.ndarray, root: Path) -> None:
    """Refuse --keypoint-set body25 on BODY_25B data and the reverse (keypoint 8: the mid-hip or an elbow)."""
    ratio = _mid_hip_ratio(samples)
    verdict = _is_body25(samples)
    if verdict is None or verdict == (kset.name == BODY25.name):
        return
    seen, other = ("BODY_25B", "body25b") if kset.name == BODY25.name else ("BODY_25", "body25")
    raise MvcapInputError(
        f"--keypoints {root}: --keypoint-set {kset.name} contradicts the data: keypoint 8 lies {ratio:.2f} hip widths from "
        f"the midpoint of keypoints 9 and 12 (median over the frames), which is {seen} (BODY_25's keypoint 8 is the mid-hip, "
        f"BODY_25B's an elbow); pass --keypoint-set {other}, or leave it out to recognise the set from the data"
    )


def _detections(cam: str, kp: np.ndarray, kset: KeypointSet, times: np.ndarray) -> Detections:
    kp = kp.astype(np.float32)
    present = (kp[..., 2] > 0).any(1)
    return Detections(cam, kp, boxes_from_keypoints(kp), present, kset.name, times)


def _candidates(dets: dict[str, Detections], raw, kset: KeypointSet, times: np.ndarray) -> PeopleDetections:
    """Several people per file: every skeleton of every view and frame, in file order, as PeopleDetections
    (score 1, the imported data's; every skeleton a track of its own). Cameras read from NPZ (one person) take
    part with their one skeleton where it is present."""
    names, K, T = list(dets), len(kset), len(times)
    cands = []
    for cam in names:
        if cam in raw:
            cands.append([np.asarray(persons, np.float32).reshape(len(persons), K, 3) for persons in raw[cam]])
        else:
            d = dets[cam]
            cands.append(
                [d.keypoints[t][None] if d.present[t] else np.zeros((0, K, 3), np.float32) for t in range(d.n_frames)]
            )
    P = max(len(c) for view in cands for c in view)
    keypoints = np.zeros((T, len(names), P, K, 3), np.float32)
    track = np.full((T, len(names), P), -1, np.int32)
    for v, view in enumerate(cands):
        for t, c in enumerate(view):
            keypoints[t, v, : len(c)] = c
            track[t, v, : len(c)] = t * P + np.arange(len(c))
    return PeopleDetections(
        keypoints, track, (track >= 0).astype(np.float32), tuple(names), kset.name, np.asarray(times, np.float64)
    )
