"""The detection stage: BlazePose on every view of every synced frame.

Decoding runs in :func:`mvcap.io.timeline.iter_synced_frames`'s background threads
while the detector works. All views of a frame go through the models in one
batch; with ``tracking`` each view's crop follows the previous frame's
landmarks and the person detector runs only when the person is lost. Without
tracking, ``batch_frames`` frames x all views are batched together.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from mvcap.detect.blazepose import N_KEYPOINTS, BlazePose, PoseResult, Roi
from mvcap.detect.models import ensure_models
from mvcap.skeletons import BLAZEPOSE33
from mvcap.detect.store import Detections
from mvcap.errors import bounded, check_fields
from mvcap.io.timeline import iter_synced_frames

Log = Callable[[str], None]


@dataclass(frozen=True)
class DetectConfig:
    """Settings of the detection stage (see :func:`detect_frames`; with ``max_people`` > 1,
    :func:`mvcap.detect.people.detect_people_frames`), each with the range it is checked against."""

    tracking: bool = True
    """each view's crop follows the previous frame's landmarks; the person detector runs only when the person is lost"""
    batch_frames: int = bounded(4, minimum=1, integer=True)
    """without tracking: frames (x all views) batched through the models together"""
    num_threads: int | None = bounded(None, minimum=1, integer=True, optional=True, option="--threads")
    """the detector's threads (None: :func:`mvcap.detect.blazepose.default_threads`)"""
    detection_threshold: float = bounded(0.5, minimum=0, maximum=1)
    """person-detector score to accept a person"""
    presence_threshold: float = bounded(0.5, minimum=0, maximum=1)
    """landmark pose-presence score under which tracking is lost"""
    lost_warning_s: float = bounded(0.5, minimum=0)
    """a view that loses the person for at least this long (seconds) is warned about"""
    max_people: int = bounded(4, minimum=1, integer=True, option="--max-people")
    """the most people tracked per view; above 1, every person is detected (:mod:`mvcap.detect.people`)"""
    min_person_height: float = bounded(0.15, above=0, maximum=1)
    """the smallest person detected, as a share of the image height"""
    redetect_every: int = bounded(30, minimum=1, integer=True)
    """with several people: frames between reruns of the person detector"""

    def __post_init__(self) -> None:
        check_fields(self, "detect")


def detect_frames(
    frames: Iterable[tuple[int, Sequence[np.ndarray | None]]],
    camera_names: Sequence[str],
    times: np.ndarray,
    detector: BlazePose,
    tracking: bool = True,
    batch_frames: int = 4,
    on_frame: Callable[[int], None] | None = None,
) -> dict[str, Detections]:
    """Detect one person per view in a stream of synced frames.

    frames: iterable of (t, images) with one (H, W, 3) uint8 RGB image or None per
      camera (as :func:`mvcap.io.timeline.iter_synced_frames` yields), t = 0..T-1.
    times: (T,) seconds of the output frames.
    Returns {camera name: Detections} (BlazePose-33 keypoints in the views' pixels).
    """
    V, T = len(camera_names), len(times)
    kp = np.zeros((T, V, N_KEYPOINTS, 3), np.float32)
    box = np.full((T, V, 4), np.nan, np.float32)
    present = np.zeros((T, V), bool)
    score = np.zeros((T, V), np.float32)

    def store(t: int, res: list[PoseResult]) -> None:
        for v, r in enumerate(res):
            kp[t, v], box[t, v], present[t, v], score[t, v] = r.keypoints, r.box, r.present, r.score

    rois: list[Roi | None] = [None] * V
    pending: list[tuple[int, Sequence[np.ndarray | None]]] = []

    def flush() -> None:
        """No tracking: all views of the pending frames through the models at once."""
        if not pending:
            return
        flat = [img for _, imgs in pending for img in imgs]
        res = detector.process(flat)
        for i, (t, _) in enumerate(pending):
            store(t, res[i * V : (i + 1) * V])
        pending.clear()

    for t, images in frames:
        if t >= T:
            break
        if len(images) != V:
            raise ValueError(f"frame {t}: {len(images)} images for {V} cameras")
        if tracking:
            res = detector.process(list(images), rois)
            rois = [r.next_roi if r.present else None for r in res]
            store(t, res)
        else:
            pending.append((t, images))
            if len(pending) >= max(1, batch_frames):
                flush()
        if on_frame is not None:
            on_frame(t)
    flush()
    return {
        n: Detections(
            n, kp[:, v], box[:, v], present[:, v], BLAZEPOSE33.name, np.asarray(times, np.float64), score[:, v]
        )
        for v, n in enumerate(camera_names)
    }


def lost_warnings(
    detections: dict[str, Detections], fps: float, min_seconds: float = 0.5, missing: np.ndarray | None = None
) -> list[str]:
    """Messages for views that lose the person for at least ``min_seconds``.

    missing: (T, V) bool, frames a camera has no image for (reported as missing
    frames elsewhere, so not counted here as frames without a person).
    """
    out = []
    for v, (name, d) in enumerate(detections.items()):
        runs = d.lost_runs
        if missing is not None and missing[:, v].any():
            gone = missing[:, v]
            if gone.all():
                continue
            runs = replace(d, present=d.present | gone).lost_runs  # frames without an image are not "no person"
        long = [(a, b) for a, b in runs if (b - a) / fps >= min_seconds]
        if len(long) and (~d.present).all():
            out.append(f"camera '{name}': no person found in any of its {d.n_frames} frames")
        elif long:
            spans = ", ".join(f"{a}-{b - 1}" for a, b in long[:5]) + (" ..." if len(long) > 5 else "")
            out.append(
                f"camera '{name}': no person for {sum(b - a for a, b in long)} frames (frames {spans}); the other views carry on"
            )
    return out


def detect_videos(
    video_paths: Sequence[str | Path],
    table,
    *,
    detector: BlazePose | None = None,
    tracking: bool = True,
    batch_frames: int = 4,
    log: Log = lambda s: None,
    progress=None,
) -> dict[str, Detections]:
    """The detection stage on videos: {camera name: Detections} over the sync table's frames.

    video_paths: one per camera, in ``table.camera_names`` order.
    table: :class:`mvcap.io.timeline.SyncTable`. detector: a BlazePose (default: built
    from the installed models with their default thresholds, fetched first if missing, which ``log`` reports).
    progress: an object with ``.advance(n)`` (e.g. mvcap.cli.common.progress).
    The decoders' messages are logged (``mvcap run`` reads them, and the frames that could not be decoded, from
    the :class:`mvcap.io.timeline.SyncedFrames` it passes to :func:`detect_frames`).
    """
    if detector is None:
        detector = BlazePose(ensure_models(log))
    frames = iter_synced_frames(video_paths, table, planar=True)  # the models see crops only
    on_frame = (lambda t: progress.advance(1)) if progress is not None else None
    dets = detect_frames(
        frames,
        table.camera_names,
        table.times,
        detector,
        tracking=tracking,
        batch_frames=batch_frames,
        on_frame=on_frame,
    )
    for f in frames.faults:
        log(f"warning: decoding: {f}")
    return dets
