"""Import precomputed 2D keypoints (``--keypoints DIR``) instead of detecting.

DIR holds one entry per camera, matched to calibration cameras by name the
same way videos are (:func:`mvcap.calib.matching.match_videos`: file stem,
normalised name, camera number, ``--map``; a trailing ``_json`` is ignored):

* a folder of OpenPose JSON files, one per frame, in frame order (sorted by
  the number in the file name): ``{"people": [{"pose_keypoints_2d": [x, y, c, ...]}]}``
  in BODY_25, BODY_25B or COCO (OpenPose COCO-18). A frame with no person is
  allowed (``"people": []``).
* ``CAM.npz`` in mvcap's detections format (see :mod:`mvcap.detect.store`).

The keypoint set comes from ``keypoint_set`` or from the data: 18 values per
person -> OpenPose COCO-18, 33 -> BlazePose, 26 -> HALPE, 17 -> COCO-17. For 25
(BODY_25 or BODY_25B) the rule is: BODY_25's keypoint 8 is the mid-hip, the
midpoint of keypoints 9 and 12 (its hips); in BODY_25B keypoint 8 is an elbow.
If over the frames where all three are confident the median distance of
keypoint 8 from that midpoint is under 0.25 of the hip width, it is BODY_25;
above 0.75, BODY_25B; otherwise (or with no such frames) ``--keypoint-set`` is
required.

Several people in a frame: people[0] is taken first; then, where a view has
several people, the one whose hip midpoint lies nearest to the projection of
the pelvis triangulated from all views is chosen.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.detect.keypoints import BODY25, BODY25B, KeypointSet, get_keypoint_set, sets_with_count
from mvcap.detect.store import Detections, boxes_from_keypoints
from mvcap.errors import MvcapInputError

_COUNT_TO_SET = {18: "openpose_coco18", 33: "blazepose33", 26: "halpe26", 17: "coco17"}


def _frame_sort_key(p: Path):
    nums = re.findall(r"\d+", p.stem)
    return (int(nums[-1]) if nums else -1, p.name)


def read_openpose_folder(folder: str | Path) -> tuple[list[list[np.ndarray]], int | None]:
    """Read one camera's OpenPose JSON frames.

    Returns (frames, K): per frame a list of (K, 3) arrays, one per person;
    K is the keypoint count (None when no frame has a person).
    """
    folder = Path(folder)
    files = sorted(folder.glob("*.json"), key=_frame_sort_key)
    if not files:
        raise MvcapInputError(f"{folder}: no OpenPose .json files found (expected one file per frame)")
    frames: list[list[np.ndarray]] = []
    K: int | None = None
    for f in files:
        try:
            doc = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise MvcapInputError(f"{f}: not readable JSON ({e})") from None
        people = doc.get("people") if isinstance(doc, dict) else None
        if not isinstance(people, list):
            raise MvcapInputError(f"{f}: no 'people' list (expected OpenPose output: {{\"people\": [{{\"pose_keypoints_2d\": [x, y, c, ...]}}]}})")
        persons = []
        for i, person in enumerate(people):
            vals = person.get("pose_keypoints_2d") if isinstance(person, dict) else None
            if vals is None:
                raise MvcapInputError(f"{f}: people[{i}] has no 'pose_keypoints_2d'")
            a = np.asarray(vals, dtype=np.float64)
            if a.ndim != 1 or a.size % 3 or a.size == 0:
                raise MvcapInputError(f"{f}: people[{i}].pose_keypoints_2d has {a.size} values (expected 3 per keypoint: x, y, confidence)")
            k = a.size // 3
            if K is None:
                K = k
            elif k != K:
                raise MvcapInputError(f"{f}: people[{i}].pose_keypoints_2d has {k} keypoints but earlier frames have {K}")
            persons.append(a.reshape(k, 3))
        frames.append(persons)
    return frames, K


def _is_body25(kps: np.ndarray, min_conf: float = 0.3) -> bool | None:
    """BODY_25 vs BODY_25B from (N, 25, 3) samples (see the module docstring)."""
    k8, r, l = kps[:, 8], kps[:, 9], kps[:, 12]
    ok = (k8[:, 2] > min_conf) & (r[:, 2] > min_conf) & (l[:, 2] > min_conf)
    if ok.sum() < 1:
        return None
    mid = 0.5 * (r[ok, :2] + l[ok, :2])
    width = np.linalg.norm(r[ok, :2] - l[ok, :2], axis=1)
    ratio = float(np.median(np.linalg.norm(k8[ok, :2] - mid, axis=1) / np.maximum(width, 1.0)))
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
            raise MvcapInputError(f"{where}: 25 keypoints per person could be BODY_25 or BODY_25B and the data does not tell; pass --keypoint-set body25 or body25b")
        return BODY25 if verdict else BODY25B
    cands = sets_with_count(K)
    if len(cands) == 1:
        return cands[0]
    raise MvcapInputError(f"{where}: {K} keypoints per person fit no known keypoint set (known: 17 COCO, 18 OpenPose COCO, 25 BODY_25/BODY_25B, 26 HALPE, 33 BlazePose); pass --keypoint-set NAME")


def _camera_entries(root: Path) -> list[Path]:
    entries = [p for p in sorted(root.iterdir()) if (p.is_dir() and any(p.glob("*.json"))) or (p.is_file() and p.suffix == ".npz")]
    if not entries:
        raise MvcapInputError(f"{root}: no per-camera keypoint folders (OpenPose .json files) or CAM.npz files found")
    return entries


def import_keypoints(
    dir: str | Path,
    rig: Rig,
    keypoint_set: str | None = None,
    fps: float | None = None,
    mapping: dict[str, str] | None = None,
) -> dict[str, Detections]:
    """Read precomputed 2D keypoints for every camera of ``rig``.

    dir: folder with one entry per camera (see the module docstring).
    keypoint_set: set name (default: recognised from the data).
    fps: frame rate of the JSON frames (needed unless every entry is an NPZ with times).
    mapping: {camera name: entry name or path}, like ``--map``.
    Returns {camera name: Detections} in rig order, all with the same frame count.
    """
    from mvcap.calib.matching import match_videos

    root = Path(dir)
    if not root.is_dir():
        raise MvcapInputError(f"--keypoints {root}: not a folder (expected one OpenPose JSON folder or CAM.npz per camera)")
    entries = _camera_entries(root)
    auto = dict(mapping or {})
    for p in entries:  # OpenPose's habit: cam01_json/
        stem = p.name[: -len("_json")] if p.name.endswith("_json") else None
        if stem and stem in rig.names and stem not in auto:
            auto[stem] = str(p)
    pairs = match_videos(rig, entries, auto)

    kset = get_keypoint_set(keypoint_set) if keypoint_set else None
    raw: dict[str, list[list[np.ndarray]]] = {}
    npz: dict[str, Detections] = {}
    counts: dict[str, int] = {}
    for cam, path in pairs:
        if path.is_file():
            d = Detections.load(path, camera=cam, keypoint_set=kset.name if kset else None)
            npz[cam] = d
            counts[cam] = d.n_frames
        else:
            frames, K = read_openpose_folder(path)
            raw[cam] = frames
            counts[cam] = len(frames)
            if K is not None and kset is not None and K != len(kset):
                raise MvcapInputError(f"{path}: pose_keypoints_2d has {K} keypoints per person but --keypoint-set {kset.name} has {len(kset)}")
    if len(set(counts.values())) > 1:
        raise MvcapInputError("--keypoints: cameras have different frame counts (" + ", ".join(f"{c}: {n}" for c, n in counts.items()) + "); expected the same frames in every view")
    T = next(iter(counts.values()))

    if raw:
        Ks = {len(p) for frames in raw.values() for persons in frames for p in persons}
        if not Ks:
            K = len(kset) if kset else None
        elif len(Ks) > 1:
            raise MvcapInputError(f"--keypoints {root}: cameras disagree on the keypoint count ({sorted(Ks)}); expected one keypoint set")
        else:
            K = Ks.pop()
        if kset is None:
            if K is None:
                raise MvcapInputError(f"--keypoints {root}: no person in any frame; nothing to import")
            samples = np.array([persons[0] for frames in raw.values() for persons in frames if persons])
            kset = guess_keypoint_set(K, samples, f"--keypoints {root}")
    sets = {d.keypoint_set for d in npz.values()} | ({kset.name} if raw and kset else set())
    if len(sets) > 1:
        raise MvcapInputError(f"--keypoints {root}: cameras use different keypoint sets ({', '.join(sorted(sets))})")
    kset = get_keypoint_set(sets.pop())

    if fps is None:
        with_times = [d for d in npz.values() if np.isfinite(d.times).all()]
        if raw or not with_times:
            raise MvcapInputError("--keypoints: the frame rate is unknown (OpenPose JSON has no times); pass --fps RATE")
        times = with_times[0].times
    else:
        if fps <= 0:
            raise MvcapInputError(f"--fps {fps}: expected a positive frame rate")
        times = np.arange(T) / float(fps)

    K = len(kset)
    out: dict[str, Detections] = {}
    for cam, _ in pairs:
        if cam in npz:
            d = npz[cam]
            out[cam] = Detections(cam, d.keypoints, d.box, d.present, d.keypoint_set, times if fps is not None else d.times, d.person_score)
            continue
        kp = np.zeros((T, K, 3), np.float32)
        for t, persons in enumerate(raw[cam]):
            if persons:
                kp[t] = persons[0]
        out[cam] = _detections(cam, kp, kset, times)
    multi = {cam: [t for t, persons in enumerate(frames) if len(persons) > 1] for cam, frames in raw.items()}
    if any(multi.values()) and len(out) >= 2:
        out = _pick_people(rig, out, raw, multi, kset, times)
    return out


def _detections(cam: str, kp: np.ndarray, kset: KeypointSet, times: np.ndarray) -> Detections:
    kp = kp.astype(np.float32)
    present = (kp[..., 2] > 0).any(1)
    return Detections(cam, kp, boxes_from_keypoints(kp), present, kset.name, times)


def _pick_people(rig, dets, raw, multi, kset, times):
    """Where a view has several people, take the one nearest the triangulated pelvis."""
    from mvcap.geometry.triangulation import triangulate_sequence

    tri = triangulate_sequence(rig, dets, fix_swaps=False)
    li, ri = kset.hip_indices
    out = dict(dets)
    for cam, frames in multi.items():
        if not frames:
            continue
        kp = dets[cam].keypoints.copy()
        cam_obj = rig[cam]
        for t in frames:
            if not tri.pelvis_valid[t]:
                continue
            target = cam_obj.project(tri.pelvis[t])
            best, best_d = None, np.inf
            for p in raw[cam][t]:
                if min(p[li, 2], p[ri, 2]) <= 0:
                    continue
                d = np.linalg.norm(0.5 * (p[li, :2] + p[ri, :2]) - target)
                if d < best_d:
                    best, best_d = p, d
            if best is not None:
                kp[t] = best
        out[cam] = _detections(cam, kp, kset, times)
    return out
