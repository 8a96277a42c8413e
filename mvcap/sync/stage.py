"""The sync stage of ``mvcap run`` (and ``mvcap sync``): the common timeline of the cameras, sync.npz.

From the videos, the table is built from their packet timestamps and the cameras' time offsets
(:func:`compute_sync`; ``--auto``: offsets estimated from the person's motion first, :func:`auto_sync`);
from imported keypoints, every camera's frame t is output frame t (:func:`table_from_detections`).
Frames that could not be decoded are marked missing afterwards (:func:`mark_undecoded`).
"""

from __future__ import annotations

import contextlib
from dataclasses import replace
from pathlib import Path
from typing import Callable, ContextManager, Sequence

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.detect.blazepose import BlazePose
from mvcap.detect.models import ensure_models
from mvcap.detect.stage import detect_videos
from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.io.rundir import RunDir
from mvcap.io.timeline import SyncTable, build_sync_table, estimate_fps
from mvcap.io.video import declared_length, packet_timestamps
from mvcap.sync.autosync import estimate_offsets

Log = Callable[[str], None]
Progress = Callable[[str, int, str], ContextManager]


@contextlib.contextmanager
def no_progress(description: str, total: int, unit: str):
    """A progress context that shows nothing (``progress`` when none is given): its bar's ``advance`` does nothing."""

    class _Bar:
        def advance(self, n: int = 1) -> None:
            pass

    yield _Bar()


def camera_offsets(rig: Rig, overrides: dict[str, float]) -> np.ndarray:
    """(V,) seconds per camera: the calibration's time_offset unless overridden."""
    unknown = sorted(set(overrides) - set(rig.names))
    if unknown:
        raise MvcapInputError(
            f"--offset names camera(s) {', '.join(unknown)} not in the calibration (cameras: {', '.join(rig.names)})"
        )
    return np.array([overrides.get(c.name, c.time_offset) for c in rig], dtype=np.float64)


def compute_sync(
    rig: Rig, videos: Sequence[Path], offsets: dict[str, float], fps: float | None, warnings: list[str] | None = None
) -> SyncTable:
    """Build the sync table from the videos' packet timestamps (no decoding).

    videos: one per camera of ``rig``, in its order; offsets: CAM -> seconds overriding the calibration's
    (``--offset``); fps: the output frame rate (None: the slowest camera's).
    A video cut short (its stream declares more frames than its packets hold)
    does not shorten the trial: its timeline is extended to the declared length
    and the frames it lacks are missing (-1) for that camera only, with a
    message in ``warnings``.
    """
    stamps, present = [], []
    for name, path in zip(rig.names, videos):
        ts = packet_timestamps(path)
        present.append(len(ts))
        if len(ts) >= 2:
            step = 1.0 / estimate_fps(ts)
            frames, seconds = declared_length(path)
            if frames:  # the stream's index counts its frames (MP4, MOV): exact, dropped frames included
                extra = frames - len(ts)
            else:  # only a duration (Matroska): a shortfall of more than 1.5 frame periods
                short = (seconds or 0.0) - (ts[-1] + step)
                extra = int(round(short / step)) if short > 1.5 * step else 0
            if extra > 0:
                ts = np.concatenate([ts, ts[-1] + step * np.arange(1, extra + 1)])
                if warnings is not None:
                    warnings.append(
                        f"camera '{name}': {path} ends early, after frame {len(ts) - extra - 1} ({len(ts) - extra} of {len(ts)} frames; "
                        "it may be truncated); its later frames are missing, the other cameras carry on"
                    )
        stamps.append(ts)
    table = build_sync_table(stamps, rig.names, camera_offsets(rig, offsets), fps)
    for v, n in enumerate(present):
        cut = table.source_index[:, v] >= n
        if cut.any():
            table.source_index[cut, v] = -1
            table.dt[cut, v] = np.nan
    return table


def mark_undecoded(table: SyncTable, undecoded: dict[str, list[int]]) -> SyncTable:
    """The table with the output frames whose source frame could not be decoded (or has no file) set to -1 (missing) per camera."""
    source, dt = table.source_index.copy(), table.dt.copy()
    for name, frames in undecoded.items():
        v = table.camera_names.index(name)
        source[frames, v] = -1
        dt[frames, v] = np.nan
    return replace(table, source_index=source, dt=dt)


def auto_sync(
    rig: Rig,
    videos: Sequence[Path],
    offsets: dict[str, float],
    fps: float | None,
    log: Log = print,
    progress: Progress = no_progress,
    plot_path: Path | None = None,
):
    """Estimate the cameras' time offsets from the person's motion.

    Detects the person in every view on the timeline of ``offsets`` and ``fps`` (as for :func:`compute_sync`:
    the calibration's or given offsets), estimates the residual offsets from the detections (keypoint-speed
    cross-correlation refined by reprojection error), and returns (table built with the corrected offsets,
    :class:`mvcap.sync.autosync.SyncEstimate`).
    """
    base = camera_offsets(rig, offsets)
    table = compute_sync(rig, videos, offsets, fps)
    detector = BlazePose(ensure_models(log))
    with progress("detecting for auto sync", table.n_frames, "frames") as bar:
        dets = detect_videos(videos, table, detector=detector, log=log, progress=bar)
    est = estimate_offsets(dets, rig, table.fps, plot_path=plot_path)
    corrected = {name: float(base[v] + est.offsets[v]) for v, name in enumerate(rig.names)}
    return compute_sync(rig, videos, corrected, fps), est


def table_from_detections(
    dets: dict[str, Detections], rig: Rig, missing: dict[str, list[int]] | None = None, fps: float | None = None
) -> SyncTable:
    """The sync table of imported keypoints: every camera's frame t is output frame t,
    except the frames in ``missing`` ({camera: frames}, no keypoint file): -1. fps: the frame rate
    (``--fps``); None: measured from the keypoints' times, and 1 frame/s for a single frame (no rate to measure)."""
    first = next(iter(dets.values()))
    T, V = first.n_frames, len(rig)
    if fps is None:
        fps = estimate_fps(first.times) if T > 1 else 1.0
    fps = float(fps)
    table = SyncTable(
        tuple(rig.names),
        first.times.copy(),
        np.repeat(np.arange(T)[:, None], V, 1),
        np.zeros((T, V)),
        fps,
        np.zeros(V),
        np.full(V, fps),
    )
    return mark_undecoded(table, missing) if missing else table


def write_sync(
    run: RunDir, key: str, rig: Rig, videos: Sequence[Path], offsets: dict[str, float], fps: float | None, log: Log
) -> SyncTable:
    """The sync stage of a run from videos: the table (:func:`compute_sync`) into ``run``'s sync.npz, its stage
    record in run.json (frames, fps, missing frames per camera, warnings; cache ``key``), the warnings logged."""
    with run.running("sync", key, ["sync.npz"]) as info:
        warnings: list[str] = []
        table = compute_sync(rig, videos, offsets, fps, warnings)
        table.save(run.file("sync.npz"))
        for w in warnings:
            log(f"warning: {w}")
        info.update(
            frames=table.n_frames,
            fps=table.fps,
            missing={r["camera"]: r["missing"] for r in table.summary()},
            warnings=warnings,
        )
    log(f"sync: {table.n_frames} frames at {table.fps:.3f} fps over {len(rig)} cameras")
    return table
