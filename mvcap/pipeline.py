"""The one module that joins the stages into ``mvcap run``.

Stages are plain functions over plain data; this module decides their order,
their cache keys and where their outputs go in the run directory. Stages in
order: ``inputs`` (calibration + video matching + size checks), ``sync``
(the common timeline, sync.npz). Later stages plug in after these.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.errors import MvcapInputError
from mvcap.io.rundir import RunDir, key_of
from mvcap.io.sync import SyncTable, build_sync_table
from mvcap.io.video import packet_timestamps, probe

Log = Callable[[str], None]


@dataclass(frozen=True)
class SyncSettings:
    """offsets: CAM -> seconds, overriding the calibration's time offsets;
    fps: output frame rate (None: the slowest camera's)."""

    offsets: dict[str, float] = field(default_factory=dict)
    fps: float | None = None


@dataclass(frozen=True)
class Inputs:
    """The matched inputs of a run: the rig (cameras in order) and one video per camera."""

    rig: Rig
    videos: tuple[Path, ...]
    warnings: tuple[str, ...] = ()


def load_inputs(video_paths: list[str | Path], calib_path: str | Path, mapping: dict[str, str] | None = None) -> Inputs:
    """Load the calibration, match videos to cameras and check image sizes.

    Returns the rig restricted to, and ordered like, the matched cameras.
    Raises MvcapInputError for unmatched videos/cameras or sizes that disagree.
    """
    from mvcap.calib.io import load_rig
    from mvcap.calib.matching import check_image_size, match_videos

    rig = load_rig(calib_path)
    matched = match_videos(rig, [Path(v) for v in video_paths], mapping or {})
    rig = rig.subset([name for name, _ in matched])
    warnings = list(rig.warnings())
    for name, path in matched:
        info = probe(path)
        msg = check_image_size(rig[name], info.size, path)
        if msg:
            warnings.append(msg)
    return Inputs(rig, tuple(Path(p) for _, p in matched), tuple(warnings))


def camera_offsets(rig: Rig, overrides: dict[str, float]) -> np.ndarray:
    """(V,) seconds per camera: the calibration's time_offset unless overridden."""
    unknown = sorted(set(overrides) - set(rig.names))
    if unknown:
        raise MvcapInputError(f"--offset names camera(s) {', '.join(unknown)} not in the calibration (cameras: {', '.join(rig.names)})")
    return np.array([overrides.get(c.name, c.time_offset) for c in rig], dtype=np.float64)


def compute_sync(inputs: Inputs, settings: SyncSettings) -> SyncTable:
    """Build the sync table from the videos' packet timestamps (no decoding)."""
    stamps = [packet_timestamps(p) for p in inputs.videos]
    return build_sync_table(stamps, inputs.rig.names, camera_offsets(inputs.rig, settings.offsets), settings.fps)


def rig_record(rig: Rig) -> dict:
    """The calibration as loaded, for run.json (metres, world->camera)."""
    return {
        "source": rig.source,
        "format": rig.format,
        "cameras": [
            {
                "name": c.name, "size": list(c.size), "K": c.K.tolist(), "dist": c.dist.tolist(), "R": c.R.tolist(),
                "t": c.t.tolist(), "fisheye": c.fisheye, "time_offset": c.time_offset,
            }
            for c in rig
        ],
    }


def stage_inputs(run: RunDir, inputs: Inputs, calib_path: str | Path, log: Log) -> str:
    """Fingerprint the inputs and record the calibration; returns the stage key."""
    records = {"calibration": run.fingerprint("calibration", calib_path)}
    for cam, video in zip(inputs.rig.names, inputs.videos):
        records[f"video:{cam}"] = run.fingerprint(f"video:{cam}", video)
    key = key_of({k: v["sha256"] for k, v in records.items()})
    run.manifest["calibration"] = rig_record(inputs.rig)
    run.manifest["warnings"] = list(inputs.warnings)
    for w in inputs.warnings:
        log(f"warning: {w}")
    with run.running("inputs", key, []) as info:
        info["cameras"] = inputs.rig.names
    return key


def stage_sync(run: RunDir, inputs: Inputs, settings: SyncSettings, upstream: str, force: bool, log: Log) -> tuple[SyncTable, str]:
    key = key_of({"upstream": upstream, "settings": asdict(settings)})
    out = "sync.npz"
    if not force and run.is_fresh("sync", key, [out]):
        log("sync: unchanged, reusing sync.npz")
        return SyncTable.load(run.file(out)), key
    with run.running("sync", key, [out]) as info:
        table = compute_sync(inputs, settings)
        table.save(run.file(out))
        info.update(frames=table.n_frames, fps=table.fps, missing={r["camera"]: r["missing"] for r in table.summary()})
    log(f"sync: {table.n_frames} frames at {table.fps:.3f} fps over {len(inputs.rig)} cameras -> {run.file(out)}")
    return table, key


def run_pipeline(
    video_paths: list[str | Path],
    calib_path: str | Path,
    out: str | Path,
    settings: SyncSettings = SyncSettings(),
    mapping: dict[str, str] | None = None,
    force: bool = False,
    log: Log = print,
) -> dict:
    """Run every stage that exists, skipping those already done; returns a summary."""
    inputs = load_inputs(video_paths, calib_path, mapping)
    camera_offsets(inputs.rig, settings.offsets)  # check the settings before anything is written
    run = RunDir.open(out)
    run.manifest["settings"] = {"sync": asdict(settings), "mapping": mapping or {}}
    run.save()
    key = stage_inputs(run, inputs, calib_path, log)
    table, key = stage_sync(run, inputs, settings, key, force, log)
    return {
        "out": str(run.path),
        "cameras": inputs.rig.names,
        "frames": table.n_frames,
        "fps": table.fps,
        "stages": {n: s["status"] for n, s in run.manifest["stages"].items()},
        "warnings": list(inputs.warnings),
    }
