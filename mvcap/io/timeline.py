"""The common timeline and the sync table that maps it to every camera's frames.

Each camera's frame times (seconds from its first frame) are shifted by its
offset (calibration ``time_offset`` or ``--offset CAM=SECONDS``) onto a common
clock. The output timeline runs at ``fps`` (default: the slowest camera's) over
the interval that every camera covers. Each output frame takes the nearest
source frame of every camera; the time error |Δt| is recorded, and a camera
with no frame within half a frame period (the longer of its own and the
output's: a dropped frame, a gap) gets -1 for that output frame.
"""

from __future__ import annotations

import queue
from fractions import Fraction
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_savez
from mvcap.io.heap import RELEASE_EVERY, release_free_memory
from mvcap.io.video import VideoReader


@dataclass(frozen=True)
class SyncTable:
    """Per output frame: its time, and per camera the source frame index and |Δt|.

    camera_names: (V,) names in rig order.
    times: (T,) float64 seconds on the common timeline.
    source_index: (T, V) int64 frame index into each camera's video, -1 = no frame.
    dt: (T, V) float64 |Δt| seconds between the output time and that frame, rounded to the nanosecond (NaN where -1).
    fps: output frame rate, frames/s. offsets: (V,) seconds added to each camera's times.
    camera_fps: (V,) each camera's own measured frame rate.
    """

    camera_names: tuple[str, ...]
    times: np.ndarray
    source_index: np.ndarray
    dt: np.ndarray
    fps: float
    offsets: np.ndarray
    camera_fps: np.ndarray

    @property
    def n_frames(self) -> int:
        return len(self.times)

    def save(self, path: str | Path) -> None:
        atomic_savez(
            path,
            camera_names=np.array(self.camera_names),
            times=self.times,
            source_index=self.source_index,
            dt=self.dt,
            fps=np.float64(self.fps),
            offsets=self.offsets,
            camera_fps=self.camera_fps,
        )

    @classmethod
    def load(cls, path: str | Path) -> "SyncTable":
        try:
            with np.load(path, allow_pickle=False) as z:
                return cls(
                    tuple(str(n) for n in z["camera_names"]),
                    z["times"],
                    z["source_index"],
                    z["dt"],
                    float(z["fps"]),
                    z["offsets"],
                    z["camera_fps"],
                )
        except (OSError, KeyError, ValueError) as e:
            raise MvcapInputError(
                f"{path}: not a readable sync table ({e}); expected the sync.npz that 'mvcap sync' writes"
            ) from None

    def summary(self) -> list[dict]:
        """Per camera: offset, fps, frames used, frames missing, max |Δt| (s)."""
        rows = []
        for v, name in enumerate(self.camera_names):
            ok = self.source_index[:, v] >= 0
            rows.append(
                {
                    "camera": name,
                    "offset_s": float(self.offsets[v]),
                    "fps": float(self.camera_fps[v]),
                    "frames": int(ok.sum()),
                    "missing": int((~ok).sum()),
                    "first_source_frame": int(self.source_index[ok, v][0]) if ok.any() else -1,
                    "max_dt_s": float(np.nanmax(self.dt[:, v])) if ok.any() else float("nan"),
                }
            )
        return rows


def estimate_fps(times: np.ndarray) -> float:
    """Frame rate from frame times (median interval), frames/s."""
    if len(times) < 2:
        raise MvcapInputError("need at least two frames to measure a frame rate")
    step = float(np.median(np.diff(times)))
    if step <= 0:
        raise MvcapInputError("frame times do not increase")
    # snap to the nearest simple rational (25, 30000/1001, ...) to undo timestamp rounding
    return float(Fraction(1.0 / step).limit_denominator(1001))


def build_sync_table(
    timestamps: Sequence[np.ndarray],
    names: Sequence[str],
    offsets: Sequence[float] | None = None,
    fps: float | None = None,
) -> SyncTable:
    """Build the common timeline.

    timestamps: per camera, (N_v,) float64 frame times in seconds (sorted).
    offsets: per camera, seconds added to its times (default 0).
    fps: output rate; default the slowest camera's measured rate.
    """
    V = len(names)
    if len(timestamps) != V:
        raise MvcapInputError(f"got {len(timestamps)} timestamp lists for {V} cameras")
    offsets = np.zeros(V) if offsets is None else np.asarray(offsets, dtype=np.float64)
    shifted = []
    cam_fps = np.zeros(V)
    for v, (name, ts) in enumerate(zip(names, timestamps)):
        ts = np.asarray(ts, dtype=np.float64)
        if ts.ndim != 1 or len(ts) < 2:
            raise MvcapInputError(f"camera '{name}': has {ts.size} frame(s); expected at least 2 to build a timeline")
        if np.any(np.diff(ts) <= 0):
            raise MvcapInputError(f"camera '{name}': frame times are not strictly increasing")
        cam_fps[v] = estimate_fps(ts)
        shifted.append(ts + offsets[v])
    out_fps = float(fps) if fps else float(cam_fps.min())
    if out_fps <= 0:
        raise MvcapInputError(f"--fps {fps}: expected a positive frame rate")
    period = 1.0 / out_fps
    start = max(s[0] for s in shifted)
    end = min(s[-1] for s in shifted)
    if end < start:
        spans = ", ".join(f"'{n}' {s[0]:.3f}-{s[-1]:.3f} s" for n, s in zip(names, shifted))
        raise MvcapInputError(
            f"the cameras' recordings do not overlap in time after offsets ({spans}); check the time offsets"
        )
    T = int(np.floor((end - start) / period + 1e-9)) + 1
    times = start + np.arange(T) * period
    source = np.full((T, V), -1, dtype=np.int64)
    dt = np.full((T, V), np.nan)
    for v, s in enumerate(shifted):
        nearest = nearest_index(s, times)
        err = np.round(
            np.abs(s[nearest] - times), 9
        )  # to the nanosecond: what is left below is float noise (4e-16 s, not 0)
        ok = err <= 0.5 * max(period, 1.0 / cam_fps[v]) * 1.01 + 1e-9
        source[ok, v] = nearest[ok]
        dt[ok, v] = err[ok]
    return SyncTable(tuple(names), times, source, dt, out_fps, offsets, cam_fps)


def nearest_index(sorted_times: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(N,) int: for each of ``times`` (N,), the index of the nearest of ``sorted_times`` (M,) (ascending, M >= 1; a tie
    goes to the earlier)."""
    s, t = np.asarray(sorted_times), np.asarray(times)
    if s.size == 1:
        return np.zeros(t.shape, dtype=np.int64)
    j = np.clip(np.searchsorted(s, t), 1, s.size - 1)
    return np.where(np.abs(t - s[j - 1]) <= np.abs(s[j] - t), j - 1, j)


class SyncedFrames:
    """The synced frames of one video per camera, to iterate once: ``(t, images)`` for every output frame of
    ``table``, one (H, W, 3) uint8 RGB image (with ``planar``, a :class:`mvcap.io.planar.Yuv420Frame` where the
    stream allows it) or None per camera (None where the table has -1 or decoding stopped early). What decoding
    lost is read from the object, during or after the iteration:

    faults: the decoders' messages (file name and frame numbers).
    undecoded: {camera: output frames whose source frame could not be decoded} (the table's -1 not counted).
    """

    def __init__(
        self, video_paths: Sequence[str | Path], table: SyncTable, queue_size: int = 8, planar: bool = False
    ) -> None:
        if len(video_paths) != len(table.camera_names):
            raise MvcapInputError(
                f"got {len(video_paths)} videos for a sync table of {len(table.camera_names)} cameras"
            )
        self.video_paths, self.table, self.queue_size, self.planar = list(video_paths), table, queue_size, planar
        self.faults: list[str] = []
        self.undecoded: dict[str, list[int]] = {n: [] for n in table.camera_names}

    def __iter__(self) -> Iterator[tuple[int, list[np.ndarray | None]]]:
        names, source = self.table.camera_names, self.table.source_index
        for t, images in _decode_synced(self.video_paths, self.table, self.queue_size, self.faults, self.planar):
            for v, img in enumerate(images):
                if img is None and source[t, v] >= 0:
                    self.undecoded[names[v]].append(t)
            yield t, images


def iter_synced_frames(
    video_paths: Sequence[str | Path], table: SyncTable, queue_size: int = 8, planar: bool = False
) -> SyncedFrames:
    """The synced frames of the videos (:class:`SyncedFrames`: iterate it for ``(t, images)``; its ``faults`` and
    ``undecoded`` say what decoding lost). With ``planar``, the images are :class:`mvcap.io.planar.Yuv420Frame`
    where the stream allows it (for consumers that only warp small crops out of them: the detector)."""
    return SyncedFrames(video_paths, table, queue_size, planar)


def _decode_synced(
    video_paths: Sequence[str | Path], table: SyncTable, queue_size: int, fault_list: list[str], planar: bool = False
) -> Iterator[tuple[int, list[np.ndarray | None]]]:
    """Yield ``(t, images)`` for every output frame (see :class:`SyncedFrames`).

    One background thread per camera decodes ahead into a bounded queue, so
    decoding overlaps across cameras and with the caller's work. Decoder faults
    are appended to ``fault_list`` (file name and frame number). The C heap's free
    memory (the decoders' freed images) is handed back every ``RELEASE_EVERY``
    frames and at the end (:mod:`mvcap.io.heap`), so a long clip does not creep up.
    """
    V = len(table.camera_names)
    queues = [queue.Queue(maxsize=queue_size) for _ in range(V)]
    stop = threading.Event()
    _END = object()

    def put(v: int, item) -> bool:
        while not stop.is_set():
            try:
                queues[v].put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def worker(v: int) -> None:
        wanted = table.source_index[:, v]
        needed = set(int(i) for i in wanted[wanted >= 0])
        last_needed = max(needed) if needed else -1
        reader = VideoReader(video_paths[v], planar=planar)
        try:
            for frame in reader:
                if stop.is_set() or frame.index > last_needed:
                    break
                if frame.index in needed and not put(v, (frame.index, frame.image)):
                    break
            if reader.fault:
                fault_list.append(reader.fault)
        except Exception as e:  # noqa: BLE001 - handed to the consumer below
            put(v, e)
        finally:
            put(v, _END)

    threads = [threading.Thread(target=worker, args=(v,), daemon=True, name=f"decode-{v}") for v in range(V)]
    for th in threads:
        th.start()
    current: list[tuple[int, np.ndarray] | None] = [None] * V
    finished = [False] * V
    try:
        for t in range(table.n_frames):
            images: list[np.ndarray | None] = []
            for v in range(V):
                want = int(table.source_index[t, v])
                if want < 0:
                    images.append(None)
                    continue
                while not finished[v] and (current[v] is None or current[v][0] < want):
                    item = queues[v].get()
                    if item is _END:
                        finished[v] = True
                    elif isinstance(item, Exception):
                        raise item
                    else:
                        current[v] = item
                cur = current[v]
                images.append(cur[1] if cur is not None and cur[0] == want else None)
            yield t, images
            if t % RELEASE_EVERY == RELEASE_EVERY - 1:
                release_free_memory()
    finally:
        stop.set()
        for th in threads:
            th.join(timeout=5)
        release_free_memory()
