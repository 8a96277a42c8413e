"""Every person in every view: the bundled detector run on each person worth keeping, tracked within each view.

Per view, each person is a track with its own landmark crop, which follows the previous frame's
landmarks as in single-person tracking. The person detector runs on a view in the first frame, every
``redetect_every`` frames, and whenever the view has lost a track; it adds a track for each person it
finds whose body centre (the detector's first alignment keypoint, the hips' midpoint) is not within
``SAME_BODY`` of a crop's size from a track's crop centre (the same point, from the landmarks), whose body is at least ``min_height`` of the image high (twice the span of the
detector's two alignment keypoints) and whose score is at least the detector threshold, up to
``max_people`` per view. (The detector's own box is around the face, so it is not compared with the
tracks' body boxes.) Two tracks that converge on one person (keypoint boxes overlapping by more than
``DUPLICATE_IOU``) keep the older one. All crops of all views of a frame go
through the landmark model in one batch.

The result is, per view and frame, the skeletons found there (the input of
:func:`mvcap.geometry.association.associate_people`) with their within-view track ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

from mvcap.detect.blazepose import N_KEYPOINTS, BlazePose, Roi, box_iou, roi_from_alignment
from mvcap.detect.store import Detections, boxes_from_keypoints
from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_savez
from mvcap.io.npz import field_arrays

DUPLICATE_IOU = 0.5
SAME_BODY = 0.15


@dataclass(frozen=True)
class PeopleDetections:
    """Several people per view over T frames and V views, at most P per view.

    keypoints: (T, V, P, K, 3) float32 pixels of the distorted image and confidence; zeros in empty slots.
    track: (T, V, P) int32 within-view track id of each slot, -1 where empty.
    score: (T, V, P) float32 landmark presence score.
    camera_names: (V,); keypoint_set: name; times: (T,) seconds.
    """

    keypoints: np.ndarray
    track: np.ndarray
    score: np.ndarray
    camera_names: tuple[str, ...]
    keypoint_set: str
    times: np.ndarray

    def candidates(self) -> list[list[np.ndarray]]:
        """Per view and frame the (P_vt, K, 3) skeletons present, in slot order."""
        T, V = self.track.shape[:2]
        return [[self.keypoints[t, v][self.track[t, v] >= 0] for t in range(T)] for v in range(V)]

    def view_tracks(self) -> list[list[np.ndarray]]:
        """Per view and frame the (P_vt,) within-view track ids of :meth:`candidates`' skeletons."""
        T, V = self.track.shape[:2]
        return [[self.track[t, v][self.track[t, v] >= 0] for t in range(T)] for v in range(V)]

    def person(self, index: np.ndarray) -> dict[str, Detections]:
        """One person's Detections per camera. index: (T, V) the person's skeleton in each view and frame
        (an index into :meth:`candidates`' list), -1 where the view does not see it."""
        T, V = self.track.shape[:2]
        K = self.keypoints.shape[3]
        out = {}
        for v, name in enumerate(self.camera_names):
            kp = np.zeros((T, K, 3), np.float32)
            score = np.zeros(T, np.float32)
            for t in range(T):
                i = index[t, v]
                if i >= 0:
                    slots = np.flatnonzero(self.track[t, v] >= 0)
                    kp[t], score[t] = self.keypoints[t, v, slots[i]], self.score[t, v, slots[i]]
            present = index[:, v] >= 0
            out[name] = Detections(name, kp, boxes_from_keypoints(kp), present, self.keypoint_set, self.times, score)
        return out

    def save(self, path) -> None:
        atomic_savez(path, **field_arrays(self))

    @classmethod
    def load(cls, path) -> "PeopleDetections":
        try:
            with np.load(path, allow_pickle=False) as z:
                return cls(
                    z["keypoints"],
                    z["track"],
                    z["score"],
                    tuple(str(n) for n in z["camera_names"]),
                    str(z["keypoint_set"]),
                    z["times"],
                )
        except (OSError, KeyError, ValueError) as e:
            raise MvcapInputError(f"{path}: not a readable people-detections file ({e})") from None


def _same_body(roi: Roi, centre: np.ndarray) -> bool:
    """Whether a detected body centre (2,) px is the body a track's crop follows: within ``SAME_BODY`` of
    the crop's size from the crop's centre (both centres are the hips' midpoint, as the models align)."""
    return bool(np.hypot(centre[0] - roi.cx, centre[1] - roi.cy) < SAME_BODY * roi.size)


@dataclass
class _Track:
    id: int
    roi: Roi
    box: np.ndarray  # x0, y0, x1, y1 of the last keypoints (of the crop before the first landmarks)


def detect_people_frames(
    frames: Iterable[tuple[int, Sequence[np.ndarray | None]]],
    camera_names: Sequence[str],
    times: np.ndarray,
    detector: BlazePose,
    max_people: int = 4,
    min_height: float = 0.15,
    redetect_every: int = 30,
    on_frame: Callable[[int], None] | None = None,
) -> PeopleDetections:
    """Detect and track up to ``max_people`` people per view in a stream of synced frames (see the module
    docstring). frames: (t, images) as :func:`mvcap.io.timeline.iter_synced_frames` yields; times: (T,) s.
    min_height: the smallest person box kept, as a fraction of the image height."""
    V, T, P = len(camera_names), len(times), int(max_people)
    kp = np.zeros((T, V, P, N_KEYPOINTS, 3), np.float32)
    track_ids = np.full((T, V, P), -1, np.int32)
    scores = np.zeros((T, V, P), np.float32)
    tracks: list[list[_Track]] = [[] for _ in range(V)]
    next_id = [0] * V
    lost_last = [True] * V
    for t, images in frames:
        if t >= T:
            break
        if len(images) != V:
            raise ValueError(f"frame {t}: {len(images)} images for {V} cameras")
        look = [
            v
            for v in range(V)
            if images[v] is not None and len(tracks[v]) < P and (lost_last[v] or t % redetect_every == 0)
        ]
        for v, found in zip(look, detector.find_people([images[v] for v in look])):
            h = images[v].shape[0]
            for _, _face_box, align in found:
                if len(tracks[v]) >= P:
                    break
                if any(_same_body(tr.roi, align[0]) for tr in tracks[v]):
                    continue  # someone followed already
                if (align[1][1] - align[0][1]) ** 2 + (align[1][0] - align[0][0]) ** 2 < (min_height * h / 2) ** 2:
                    continue  # too small: the alignment keypoints span about half the body
                roi = roi_from_alignment(align[0], align[1])
                corners = roi.corners()
                tracks[v].append(_Track(next_id[v], roi, np.concatenate([corners.min(0), corners.max(0)])))
                next_id[v] += 1
        jobs = [(v, tr) for v in range(V) if images[v] is not None for tr in tracks[v]]
        outs = detector.landmarks([images[v] for v, _ in jobs], [tr.roi for _, tr in jobs]) if jobs else []
        kept: list[list[tuple[_Track, object]]] = [[] for _ in range(V)]
        for (v, tr), (lm, score) in zip(jobs, outs):
            res = detector.pose_result(lm, score, tr.roi, False, images[v].shape[1::-1])
            if res.present and res.next_roi is not None:
                kept[v].append((tr, res))
        for v in range(V):
            if images[v] is None:
                continue  # no image: the tracks wait for the next frame
            lost_last[v] = len(kept[v]) < len(tracks[v]) or not kept[v]
            alive: list[tuple[_Track, object]] = []
            for tr, res in sorted(
                kept[v], key=lambda tr_res: tr_res[0].id
            ):  # two tracks on one person: the older stays
                if not alive or box_iou(res.box, np.stack([other.box for _, other in alive])).max() <= DUPLICATE_IOU:
                    alive.append((tr, res))
            tracks[v] = []
            for slot, (tr, res) in enumerate(alive[:P]):
                kp[t, v, slot], track_ids[t, v, slot], scores[t, v, slot] = res.keypoints, tr.id, res.score
                tracks[v].append(_Track(tr.id, res.next_roi, res.box.astype(np.float64)))
        if on_frame is not None:
            on_frame(t)
    return PeopleDetections(kp, track_ids, scores, tuple(camera_names), "blazepose33", np.asarray(times, np.float64))
