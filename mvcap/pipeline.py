"""The one module that joins the stages into ``mvcap run``.

Stages are plain functions over plain data; this module decides their order,
their cache keys and where their outputs go in the run directory:

1. ``inputs``: calibration, video (or keypoint-folder) matching, size checks;
2. ``sync``: the common timeline (sync.npz);
3. ``detect``: 2D keypoints per view (detections/CAM.npz), from the bundled
   detector or imported with ``--keypoints``;
4. ``triangulate``: pelvis and keypoints3d (triangulation.npz);
5. ``fit``: the SMPL body over the whole sequence (smpl.npz);
6. ``export``: the other files asked for with ``--export`` (body.glb, ...);
7. ``report``: quality.json and the self-contained report.html.

Each stage's cache key covers its settings and the key of the stage before it,
so a change anywhere redoes everything downstream and nothing upstream.
"""

from __future__ import annotations

import contextlib
import hashlib
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable, ContextManager

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.detect.store import DETECTIONS_DIR, Detections, load_detections, save_detections
from mvcap.errors import MvcapInputError
from mvcap.export.registry import EXPORT_FILES, EXPORT_FORMATS
from mvcap.export.folders import run_owner
from mvcap.fit.refine import evaluation_budget
from mvcap.geometry.association import PERSON_ALL_RULE, PERSON_MIN_FRAMES
from mvcap.geometry.triangulation import Triangulation, triangulate_sequence
from mvcap.io.rundir import PEOPLE_DIR, PERSON_ALL, RunDir, is_person_id, key_of
from mvcap.io.timeline import SyncTable, build_sync_table, estimate_fps
from mvcap.io.video import declared_length, frame_spans, packet_timestamps, probe
from mvcap.run.config import RunConfig, SyncSettings

Log = Callable[[str], None]
Progress = Callable[[str, int, str], ContextManager]
#: a median triangulation reprojection error above this (pixels) means the views do not agree with the calibration
DISAGREEING_VIEWS_PX = 20.0


@contextlib.contextmanager
def _no_progress(description: str, total: int, unit: str):
    class _Bar:
        def advance(self, n: int = 1) -> None:
            pass

    yield _Bar()


#: every person in every view, as detected (with ``max_people`` > 1): :class:`mvcap.detect.people.PeopleDetections`
PEOPLE_FILE = "people.npz"
#: ``--person all``: every person's detections, DETECTIONS_DIR/people/ID/CAM.npz (the root's CAM.npz are the subject's)
EVERYONE_DIR = f"{DETECTIONS_DIR}/{PEOPLE_DIR}"


@dataclass(frozen=True)
class Inputs:
    """The matched inputs of a run: the rig (cameras in order) and one video per camera (or none)."""

    rig: Rig
    videos: tuple[Path, ...]
    warnings: tuple[str, ...] = ()


def load_inputs(
    video_paths: list[str | Path], calib_path: str | Path, mapping: dict[str, str] | None = None, units: str | None = None,
    calib_checks: bool = True,
) -> Inputs:
    """Load the calibration, match videos to cameras and check image sizes.

    units, calib_checks: as for :func:`mvcap.calib.io.load_rig` (``--units``, ``--no-calib-checks``).
    Returns the rig restricted to, and ordered like, the matched cameras.
    Raises MvcapInputError for missing videos, unmatched videos/cameras or sizes that disagree.
    """
    from mvcap.calib.io import load_rig
    from mvcap.calib.matching import check_image_size, match_videos

    missing = [str(v) for v in video_paths if not Path(v).is_file()]
    if missing:
        what = "video file not found" if len(missing) == 1 else f"{len(missing)} video files not found"
        raise MvcapInputError(f"{what}: {', '.join(missing)} (check the path; nothing was written)")
    rig = load_rig(calib_path, units=units, checks=calib_checks)
    if not video_paths:
        return Inputs(rig, (), tuple(rig.warnings()))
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


def compute_sync(inputs: Inputs, settings: SyncSettings, warnings: list[str] | None = None) -> SyncTable:
    """Build the sync table from the videos' packet timestamps (no decoding).

    A video cut short (its stream declares more frames than its packets hold)
    does not shorten the trial: its timeline is extended to the declared length
    and the frames it lacks are missing (-1) for that camera only, with a
    message in ``warnings``.
    """
    stamps, present = [], []
    for name, path in zip(inputs.rig.names, inputs.videos):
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
    table = build_sync_table(stamps, inputs.rig.names, camera_offsets(inputs.rig, settings.offsets), settings.fps)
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


def auto_sync(inputs: Inputs, settings: SyncSettings, log: Log = print, progress: Progress = _no_progress, plot_path: Path | None = None):
    """Estimate the cameras' time offsets from the person's motion.

    Detects the person in every view on the timeline of ``settings`` (the
    calibration's or given offsets), estimates the residual offsets from the
    detections (keypoint-speed cross-correlation refined by reprojection
    error), and returns (table built with the corrected offsets, SyncEstimate).
    """
    from mvcap.sync.autosync import estimate_offsets
    from mvcap.detect.blazepose import BlazePose
    from mvcap.detect.models import ensure_models
    from mvcap.detect.stage import detect_videos

    base = camera_offsets(inputs.rig, settings.offsets)
    table = compute_sync(inputs, settings)
    detector = BlazePose(ensure_models(log))
    with progress("detecting for auto sync", table.n_frames, "frames") as bar:
        dets = detect_videos(inputs.videos, table, detector=detector, log=log, progress=bar)
    est = estimate_offsets(dets, inputs.rig, table.fps, plot_path=plot_path)
    offsets = {name: float(base[v] + est.offsets[v]) for v, name in enumerate(inputs.rig.names)}
    return compute_sync(inputs, SyncSettings(offsets, settings.fps)), est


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
        tuple(rig.names), first.times.copy(), np.repeat(np.arange(T)[:, None], V, 1), np.zeros((T, V)), fps, np.zeros(V), np.full(V, fps)
    )
    return mark_undecoded(table, missing) if missing else table


def folder_sha256(folder: Path) -> str:
    """The sha256 of a folder's files, names (relative) and contents, in sorted order: the keypoint folder's fingerprint."""
    h = hashlib.sha256()
    for p in sorted(q for q in folder.rglob("*") if q.is_file()):
        h.update(str(p.relative_to(folder)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


@dataclass
class Validated:
    """What :func:`validate_run` checked and loaded: the matched inputs, the body model
    (None when the run stops before the fit) and the estimator weights' path."""

    inputs: Inputs
    body: object | None = None
    weights: Path | None = None


def validate_run(config: RunConfig) -> Validated:
    """Every check of what the run reads from disk, in one place, before any stage runs (the settings
    checked themselves when ``config`` was made).

    The calibration (loaded with ``units`` and its sanity checks), the videos (exist, match the cameras,
    frame sizes) or the keypoint folder (exists, its entries match the cameras), the cameras of
    ``--offset``, at least two cameras when the run triangulates, and, when the run reaches the fit, the
    body model (loaded: a missing or malicious file is refused here), the pose prior and the estimator
    weights. Nothing is written. Raises MvcapInputError.
    """
    if config.keypoints is not None and not Path(config.keypoints).is_dir():
        raise MvcapInputError(f"--keypoints {config.keypoints}: not a folder (expected one OpenPose JSON folder or CAM.npz per camera)")
    inputs = load_inputs(list(config.videos), config.calib, config.mapping, config.units, config.calib_checks)
    camera_offsets(inputs.rig, config.sync.offsets)
    if config.keypoints is not None:
        from mvcap.detect.importers import match_keypoint_entries

        match_keypoint_entries(config.keypoints, inputs.rig, config.mapping)
    if config.wants("triangulate") and len(inputs.rig) < 2:
        raise MvcapInputError(
            f"{config.calib}: the run has {len(inputs.rig)} camera ({', '.join(inputs.rig.names)}); at least two calibrated views "
            "are needed to triangulate a body (add the other cameras' videos, or stop earlier with 'mvcap detect')"
        )
    out = Validated(inputs)
    if config.wants("fit"):
        from mvcap.body import BodyModel

        out.body = BodyModel.load(config.fit.body_model)
        if config.fit.pose_prior is not None:
            from mvcap.body.priors import load_pose_prior

            load_pose_prior(config.fit.pose_prior)
        if config.estimator.weights is not None:
            from mvcap.estimator.inference import load_estimator
            from mvcap.estimator.weights import resolve_weights

            out.weights = resolve_weights(config.estimator.weights)
            if not out.weights.is_file():
                raise MvcapInputError(f"{config.estimator.weights}: no such estimator weights file (--estimator)")
            load_estimator(out.weights, mode="heatmaps")
    return out


@dataclass(frozen=True)
class Fingerprints:
    """The sha256 of what a run reads besides its settings: the inputs by role ("calibration", "video:CAM",
    "keypoints"), and, when the run reaches the fit, the body model, the pose prior and the estimator weights
    (None: not used)."""

    inputs: dict[str, str]
    body: str | None = None
    prior: str | None = None
    estimator: str | None = None


@dataclass(frozen=True)
class CacheKeys:
    """Every stage's cache key (:func:`cache_keys`); None for a stage the run cannot key (the fit and later
    when the run stops before the fit). ``people``: the key of everyone's detections (people.npz), which a
    new ``--person`` reuses; ``sync`` is ``detect``'s key for imported keypoints (they make the timeline)."""

    inputs: str
    sync: str
    people: str | None
    detect: str
    triangulate: str
    fit: str | None
    export: str | None
    report: str | None


def cache_keys(config: RunConfig, prints: Fingerprints, detect_key: str | None = None) -> CacheKeys:
    """The stages' cache keys from the config and the inputs' fingerprints (``detect_key``: the detect stage's
    key as given, for one person of a ``--person all`` run, whose detections are cut from everyone's). Each key covers its stage's
    settings and the key of the stage before it, so a change anywhere redoes everything downstream and
    nothing upstream. A setting added after runs were made enters a key only when it differs from its old
    behaviour (``units``, a ``person`` of imported keypoints, ``fit.up``, the estimator), so those runs stay cached."""
    parts = dict(prints.inputs)
    if config.units is not None:
        parts["units"] = config.units
    inputs = key_of(parts)
    people = None
    if config.keypoints is not None:  # imported 2D: the keypoints define the timeline
        parts = {"up": inputs, "fps": config.sync.fps, "set": config.keypoint_set, "map": config.mapping}
        if config.person != "auto":
            parts["person"] = config.person
        sync = detect = key_of(parts)
    else:
        sync = key_of({"up": inputs, "settings": asdict(config.sync)})
        people = key_of({"up": sync, "settings": asdict(config.detect)})
        detect = key_of({"up": people, "person": config.person})
    if detect_key is not None:
        detect = detect_key
    triangulate = key_of({"up": detect, "settings": asdict(config.triangulate)})
    if prints.body is None:
        return CacheKeys(inputs, sync, people, detect, triangulate, None, None, None)
    fit = config.fit
    parts = {"up": triangulate, "body": prints.body, "prior": prints.prior, "refine": fit.refine, "fit": asdict(fit.solver), "filter": fit.filter}
    if fit.up is not None:
        parts["up_axis"] = fit.up
    if prints.estimator is not None:
        parts["estimator"] = prints.estimator
        parts["estimator_gate"] = 1  # issue 32: the start and anchor gated by agreement (a fit made before is redone)
        if config.estimator.bf16:
            parts["estimator_bf16"] = True
        if config.estimator.only:
            parts["estimator_only"] = True
    fit_key = key_of(parts)
    export = key_of({"up": fit_key, "exports": [e for e in config.exports if e != "npz"]})
    return CacheKeys(inputs, sync, people, detect, triangulate, fit_key, export, key_of({"up": fit_key}))


def record_export(run: RunDir, name: str, fit_key: str) -> None:
    """Note in run.json that export ``name`` (a file or folder in the run) was made from the fit of that cache key."""
    run.manifest.setdefault("exports", {})[name] = {"fit_key": fit_key}
    run.save()


def remove_stale_exports(run: RunDir, fit_key: str, keep: list[str]) -> list[str]:
    """Remove export files that were not made from the current fit (other than ``keep``).

    An export is current when run.json records it as made from this fit (by
    ``mvcap run`` or ``mvcap export``); one with no record is stale. Returns the names removed.
    """
    import shutil

    made = run.manifest.get("exports", {})
    removed = []
    for name in EXPORT_FILES.values():
        path = run.file(name)
        if name == "smpl.npz" or name in keep or not path.exists():
            continue
        if made.get(name, {}).get("fit_key") == fit_key:
            continue
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
        made.pop(name, None)
        removed.append(name)
    if removed:
        run.manifest["exports"] = made
        run.save()
    return removed


def _unreadable(path: Path) -> str | None:
    """Why a stage output no longer loads (None: it reads): a damaged .npz or .json."""
    import json
    import zipfile

    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as npz:
                for k in npz.files:
                    npz[k]
        elif path.suffix == ".json":
            json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as e:
        return f"{type(e).__name__}: {e}"
    return None


class Pipeline:
    """One run of the stages into a run directory."""

    def __init__(self, config: RunConfig, log: Log = print, progress: Progress = _no_progress) -> None:
        checked = validate_run(config)  # before anything is written
        self.config, self.log, self.progress = config, log, progress
        self.inputs = checked.inputs
        for note in self.inputs.rig.notes:
            log(f"note: {self.inputs.rig.source}: {note}")
        self.run = RunDir.open(config.out)
        self.run.check_inside(self._written())  # no link out of the run folder on the way to what the run writes
        self._body = checked.body  # the body model, loaded on first use by body()
        self._weights = checked.weights
        self._records = self._input_records()
        self._check_same_trial()
        self._prints = self._fingerprints()
        self.keys = cache_keys(config, self._prints)

    def _written(self) -> list[str]:
        """What the stages write or remove in the run folder (relative paths), checked before the first stage:
        the stage outputs, every export, and ``--person all``'s people/ folders."""
        names = ["sync.npz", DETECTIONS_DIR, *(f"{DETECTIONS_DIR}/{n}.npz" for n in self.inputs.rig.names), PEOPLE_FILE, EVERYONE_DIR,
                 "triangulation.npz", "smpl.npz", *EXPORT_FILES.values(), "quality.json", "report.html", PEOPLE_DIR]
        people = self.run.path / PEOPLE_DIR
        if people.is_dir() and not people.is_symlink():
            names += [f"{PEOPLE_DIR}/{p.name}" for p in people.iterdir()]
        return names

    def _fingerprints(self) -> Fingerprints:
        """The inputs' sha256 and, when the run reaches the fit, the body model's, the prior's and the weights'."""
        cfg, run = self.config, self.run
        inputs = {k: v["sha256"] for k, v in self._records.items()}
        if not cfg.wants("fit"):
            return Fingerprints(inputs)
        prior = run.fingerprint("pose_prior", cfg.fit.pose_prior)["sha256"] if cfg.fit.pose_prior else None
        weights = run.fingerprint("estimator", self._weights)["sha256"] if self._weights is not None else None
        return Fingerprints(inputs, self.body().data.sha256, prior, weights)

    def _input_records(self) -> dict[str, dict]:
        """Fingerprints of the inputs (calibration, videos, keypoint folder), by role."""
        cfg, run = self.config, self.run
        records = {"calibration": run.fingerprint("calibration", cfg.calib)}
        for cam, video in zip(self.inputs.rig.names, self.inputs.videos):
            records[f"video:{cam}"] = run.fingerprint(f"video:{cam}", video)
        if cfg.keypoints is not None:
            kp = Path(cfg.keypoints)
            records["keypoints"] = {"path": str(kp.resolve()), "sha256": folder_sha256(kp)}
        return records

    def _check_same_trial(self) -> None:
        """Refuse to replace a run of other inputs (unless force): its results would be lost."""
        old_stage = self.run.manifest["stages"].get("inputs")
        old = self.run.manifest.get("trial")
        if self.config.force or not old_stage or not isinstance(old, dict):
            return
        new = {k: v["sha256"] for k, v in self._records.items()}
        if self.config.units is not None:
            new["units"] = self.config.units
        diff = []
        for role in sorted(set(old) | set(new)):
            if old.get(role) != new.get(role):
                what = role.replace("video:", "the video of camera ")
                diff.append(f"{what} {'differs' if role in old and role in new else ('is new' if role in new else 'is gone')}")
        if diff:
            raise MvcapInputError(
                f"{self.run.path}: holds a run of other inputs ({'; '.join(diff)}); nothing was changed. "
                "Choose another -o for this trial, or pass --force to replace that run"
            )

    def _fresh(self, name: str, key: str, outputs: list[str]) -> bool:
        if not self.config.force and self.run.is_fresh(name, key, outputs):
            for o in outputs:
                damage = _unreadable(self.run.file(o))
                if damage:
                    self.log(f"note: {name}: {o} is damaged ({damage}); doing the stage again")
                    return False
            self.log(f"{name}: unchanged, reusing {', '.join(outputs) or 'earlier result'}")
            return True
        return False

    # --- stages -----------------------------------------------------------------
    def stage_inputs(self) -> None:
        cfg, run, inputs = self.config, self.run, self.inputs
        records = self._records
        if "keypoints" in records:
            run.manifest["inputs"]["keypoints"] = records["keypoints"]
        trial = {k: v["sha256"] for k, v in records.items()}
        if cfg.units is not None:
            trial["units"] = cfg.units
        run.manifest["trial"] = trial
        run.record_calibration(inputs.rig.to_record())
        run.record_settings(cfg.settings_record(), cfg.to_mapping())
        run.manifest["warnings"] = list(inputs.warnings)
        for w in inputs.warnings:
            self.log(f"warning: {w}")
        with run.running("inputs", self.keys.inputs, []) as info:
            info["cameras"] = inputs.rig.names

    def stage_sync_and_detect(self) -> tuple[SyncTable, dict[str, Detections]]:
        cfg, run = self.config, self.run
        names = self.inputs.rig.names
        det_outputs = [f"{DETECTIONS_DIR}/{n}.npz" for n in names]
        if cfg.keypoints is not None:  # imported 2D: the keypoints define the timeline
            from mvcap.detect.importers import import_keypoints

            key = self.keys.detect
            outputs = det_outputs + ["sync.npz"] + ([EVERYONE_DIR] if cfg.person == PERSON_ALL else [])
            if not self._fresh("detect", key, outputs):
                with run.running("detect", key, outputs) as info:
                    warnings: list[str] = []
                    lacking: dict[str, list[int]] = {}
                    people: dict = {}
                    everyone: dict = {}
                    dets = import_keypoints(
                        cfg.keypoints, self.inputs.rig, cfg.keypoint_set, cfg.sync.fps, cfg.mapping, warnings, lacking, cfg.person, people, everyone
                    )
                    info.update(people)
                    if cfg.person == PERSON_ALL:
                        self._save_everyone(everyone)
                        info.setdefault("person", {"requested": PERSON_ALL, "chosen": None})["written"] = sorted(everyone)
                    if people.get("person", {}).get("chosen") is not None:
                        listing = ", ".join(f"{r['id']} ({r['frames']} frames)" for r in people["people"])
                        self.log(f"people: {len(people['people'])} seen in two views or more: {listing}; reconstructing person {people['person']['chosen']}")
                    table = table_from_detections(dets, self.inputs.rig, lacking, cfg.sync.fps)
                    if table.n_frames == 1 and cfg.sync.fps is None:
                        warnings.append(
                            f"--keypoints {cfg.keypoints}: one frame and no --fps: the frame rate cannot be measured from one frame's time, "
                            "so the exports say 1 frame/s; pass --fps RATE to record the cameras' rate"
                        )
                    table.save(run.file("sync.npz"))
                    save_detections(run.path, dets)
                    for w in warnings:
                        self.log(f"warning: {w}")
                    info.update(source="imported", frames=table.n_frames, keypoint_set=next(iter(dets.values())).keypoint_set, warnings=warnings)
                self.log(f"detect: imported {table.n_frames} frames x {len(dets)} views from {cfg.keypoints}")
            return SyncTable.load(run.file("sync.npz")), load_detections(run.path, names)

        key = self.keys.sync
        if not self._fresh("sync", key, ["sync.npz"]):
            with run.running("sync", key, ["sync.npz"]) as info:
                warnings: list[str] = []
                table = compute_sync(self.inputs, cfg.sync, warnings)
                table.save(run.file("sync.npz"))
                for w in warnings:
                    self.log(f"warning: {w}")
                info.update(frames=table.n_frames, fps=table.fps, missing={r["camera"]: r["missing"] for r in table.summary()}, warnings=warnings)
            self.log(f"sync: {table.n_frames} frames at {table.fps:.3f} fps over {len(names)} cameras")
        table = SyncTable.load(run.file("sync.npz"))
        if not self.config.wants("detect"):
            return table, {}
        people_key, dkey = self.keys.people, self.keys.detect
        if cfg.detect.max_people > 1:
            det_outputs = det_outputs + [PEOPLE_FILE]
        if cfg.person == PERSON_ALL:
            det_outputs = det_outputs + [EVERYONE_DIR]
        if not self._fresh("detect", dkey, det_outputs):
            from mvcap.detect.blazepose import BlazePose
            from mvcap.detect.models import ensure_models
            from mvcap.detect.stage import detect_videos, lost_warnings

            old = run.manifest["stages"].get("detect", {})
            # another --person of the same detections: only the choice is redone
            reuse = (
                cfg.detect.max_people > 1 and not cfg.force and old.get("status") == "done" and old.get("people_key") == people_key
                and not _unreadable(run.file(PEOPLE_FILE))
            )
            with run.running("detect", dkey, det_outputs) as info:
                d = cfg.detect
                undecoded: dict[str, list[int]] = dict(old.get("undecoded", {})) if reuse else {}
                faults: list[str] = list(old.get("decoding", [])) if reuse else []
                info["people_key"] = people_key
                with self.progress("detecting", table.n_frames, "frames") as bar:
                    if reuse:
                        from mvcap.detect.people import PeopleDetections

                        people_dets = PeopleDetections.load(run.file(PEOPLE_FILE))
                        self.log(f"detect: reusing {PEOPLE_FILE} (everyone's detections); choosing --person {cfg.person}")
                        bar.advance(table.n_frames)
                    else:
                        detector = BlazePose(ensure_models(self.log), d.num_threads, d.detection_threshold, d.presence_threshold)
                        if d.max_people > 1:
                            from mvcap.detect.people import detect_people_videos

                            people_dets = detect_people_videos(
                                self.inputs.videos, table, detector, d.max_people, d.min_person_height, d.redetect_every, bar, undecoded, faults
                            )
                        else:
                            dets = detect_videos(
                                self.inputs.videos, table, detector=detector, tracking=d.tracking, batch_frames=d.batch_frames, log=self.log,
                                progress=bar, undecoded=undecoded, faults=faults,
                            )
                if d.max_people > 1:
                    if not reuse:
                        for f in faults:
                            self.log(f"warning: decoding: {f}")
                        people_dets.save(run.file(PEOPLE_FILE))
                    info["decoding"], info["undecoded"] = faults, {n: [int(t) for t in fr] for n, fr in undecoded.items()}
                    dets = self._one_person(people_dets, info)
                if any(undecoded.values()):  # decoding faults: those frames are missing, not "no person"
                    table = mark_undecoded(table, undecoded)
                    table.save(run.file("sync.npz"))
                save_detections(run.path, dets)
                warnings = [f"decoding: {f}" for f in faults] + [
                    f"camera '{n}': {len(fr)} frame(s) of the timeline could not be decoded (output frames {frame_spans(fr)}); they are "
                    "missing frames of that view, the other cameras carry on"
                    for n, fr in undecoded.items() if fr
                ]
                warnings += lost_warnings(dets, table.fps, d.lost_warning_s, missing=table.source_index < 0)
                for w in warnings[len(faults):]:  # detect_videos logged the decoders' own messages
                    self.log(f"warning: {w}")
                info.update(source="blazepose", frames=table.n_frames, warnings=warnings, present={n: int(x.present.sum()) for n, x in dets.items()})
        return table, load_detections(run.path, names)

    def _one_person(self, people_dets, info: dict) -> dict[str, Detections]:
        """Associate the people found in every view and keep the one ``--person`` names (run.json's detect
        stage records everyone and the choice)."""
        from mvcap.skeletons import get_keypoint_set
        from mvcap.geometry.association import associate_people, pick_person

        rig, names = self.inputs.rig, list(people_dets.camera_names)
        kset = get_keypoint_set(people_dets.keypoint_set)
        people = associate_people(
            rig, names, people_dets.candidates(), people_dets.times, flip=kset.flip_permutation, view_tracks=people_dets.view_tracks()
        )
        chosen, record = pick_person(people, self.config.person)
        info.update(record)
        if self.config.person == PERSON_ALL:
            written = record["person"]["written"]
            self._save_everyone({pid: people_dets.person(people.index[n]) for n, pid in enumerate(people.ids) if pid in written})
        if chosen is None:
            self.log("people: nobody was seen in two views; keeping each view's first person")
            index = np.where((people_dets.track >= 0)[..., 0], 0, -1)
            return people_dets.person(index)
        listing = ", ".join(f"{r['id']} ({r['frames']} frames, {r['view_frames']} view-frames)" for r in record["people"])
        self.log(f"people: {people.n_people} seen in two views or more: {listing}; reconstructing person {chosen}")
        return people_dets.person(people.index[list(people.ids).index(chosen)])

    def _save_everyone(self, everyone: dict[int, dict[str, Detections]]) -> None:
        """``--person all``: every person's detections into EVERYONE_DIR/ID/CAM.npz (inside the detect stage;
        the folder is made again, so a person of an earlier detection does not linger)."""
        import shutil

        root = self.run.file(EVERYONE_DIR)
        shutil.rmtree(root, ignore_errors=True)
        root.mkdir(parents=True)
        for pid, dets in everyone.items():
            for cam, d in dets.items():
                d.save(root / str(pid) / f"{cam}.npz")

    def _load_everyone(self) -> dict[int, dict[str, Detections]]:
        """{person id: {camera: Detections}} written by :meth:`_save_everyone`, by id."""
        root, names = self.run.file(EVERYONE_DIR), self.inputs.rig.names
        ids = sorted(int(p.name) for p in root.iterdir() if p.is_dir() and is_person_id(p.name))
        return {pid: {n: Detections.load(root / str(pid) / f"{n}.npz", camera=n) for n in names} for pid in ids}

    def stage_triangulate(self, dets: dict[str, Detections]) -> Triangulation:
        cfg, run = self.config, self.run
        key = self.keys.triangulate
        out = "triangulation.npz"
        if not self._fresh("triangulate", key, [out]):
            with run.running("triangulate", key, [out]) as info:
                tri = triangulate_sequence(self.inputs.rig, dets, **cfg.triangulate.kwargs())
                tri.save(run.file(out))
                info.update(tri.summary())
            s = tri.summary()
            self.log(f"triangulate: pelvis in {s['pelvis_valid']}/{s['frames']} frames, median reprojection error {s['median_reproj_error_px'] or float('nan'):.2f} px")
            med = s["median_reproj_error_px"]
            if med is not None and med > DISAGREEING_VIEWS_PX:
                w = (
                    f"triangulation: the views disagree (median reprojection error {med:.1f} px, expected a few px); the calibration may "
                    "not belong to these videos or keypoints, or its cameras are in another order or convention"
                )
                self.log(f"warning: {w}")
                run.manifest["stages"]["triangulate"].setdefault("warnings", []).append(w)
                run.save()
        return Triangulation.load(run.file(out))

    def body(self):
        """The body model (loaded once), its record for run.json and the cache key part."""
        if self._body is None:
            from mvcap.body import BodyModel

            self._body = BodyModel.load(self.config.fit.body_model)
        return self._body

    def stage_fit(self, dets: dict[str, Detections], tri: Triangulation, fps: float):
        from mvcap.body.priors import load_pose_prior
        from mvcap.report.suspect import check_fit
        from mvcap.geometry.up_axis import find_up
        from mvcap.export.smpl_npz import load_smpl_npz, save_smpl_npz
        from mvcap.fit.stage import FitStart, SequenceFitSettings, fit_sequence, make_result
        from mvcap.skeletons import get_keypoint_set

        cfg, run = self.config, self.run
        model = self.body()
        fs, weights = cfg.fit, self._weights  # weights: resolved and checked by validate_run
        fit_cfg, refine_2d = (replace(fs.solver, iterations_3d=0), False) if cfg.estimator.only else (fs.solver, fs.refine)
        key = self.keys.fit
        out = "smpl.npz"
        if not self._fresh("fit", key, [out]):
            if not tri.pelvis_valid.any():
                seen = ", ".join(f"'{n}': {int(d.present.sum())}" for n, d in dets.items())
                raise MvcapInputError(
                    f"{run.path}: no frame in which at least two views see the person (frames with a person per camera: {seen}); "
                    "nothing to fit. The detections and triangulation are kept in the run folder"
                )
            with run.running("fit", key, [out]) as info:
                prior = load_pose_prior(fs.pose_prior)
                init = init_sigma = skipped = None
                if weights is not None:
                    from mvcap.estimator.inference import estimate_sequence, load_estimator

                    shipped = str(cfg.estimator.weights) == "default"
                    net, est_cfg = load_estimator(weights, keypoint_set=None if shipped else tri.keypoint_set, mode="heatmaps")
                    if est_cfg.reads(tri.keypoint_set):
                        estimate = estimate_sequence(
                            net, est_cfg, self.inputs.rig, dets, tri, cfg.estimator.batch_size, cfg.estimator.device, cfg.estimator.bf16
                        )
                        init, init_sigma = estimate.params, estimate.joint_sigma
                        self.log(f"fit: starting from the estimator {cfg.estimator.weights}" + ("" if cfg.estimator.only else ", which anchors the fit"))
                    elif cfg.estimator.only:
                        raise MvcapInputError(
                            f"--estimator-only: the shipped estimator reads {', '.join(est_cfg.accepted)}, not these '{tri.keypoint_set}' keypoints"
                        )
                    else:  # the shipped weights, not asked for by name: say so and fit without them
                        skipped = f"the shipped estimator reads {', '.join(est_cfg.accepted)}, not '{tri.keypoint_set}': the fit starts from the triangulated keypoints"
                        self.log(f"warning: {skipped}")
                steps = evaluation_budget(fit_cfg, refine_2d, tri.n_frames)
                with self.progress("fitting", steps, "evaluations") as bar:
                    start = None if init is None else FitStart(init, None if cfg.estimator.only else init_sigma)
                    fit = fit_sequence(model, self.inputs.rig, dets, tri, prior, SequenceFitSettings(fit_cfg, refine_2d, fs.filter, fps), start, bar.advance)
                valid, reproj, jit = fit.valid, fit.reproj_error_px, fit.jitter
                if not np.asarray(valid).any():
                    s = tri.summary()
                    raise MvcapInputError(
                        f"{run.path}: the fit found no frame that at least two views agree on (the pelvis was triangulated in "
                        f"{s['pelvis_valid']}/{s['frames']} frames with a median reprojection error of "
                        f"{s['median_reproj_error_px'] or float('nan'):.1f} px); the calibration may not belong to these views. "
                        "No smpl.npz was written; the detections and triangulation are kept in the run folder"
                    )
                found = find_up(list(self.inputs.rig), tri.keypoints3d, get_keypoint_set(tri.keypoint_set))
                up_axis, up_record = found.up_axis, found.record()
                if fs.up is not None:
                    from mvcap.export.axes import normalize_up_axis

                    up_axis = normalize_up_axis(fs.up)
                    up_record = {"up_axis": up_axis, "evidence": "--up", "found": up_record}
                    if found.up_axis not in ("unknown", up_axis):
                        self.log(f"warning: --up {up_axis} overrides the up axis found from the data ({found.up_axis})")
                result = make_result(model, fit.params, valid, reproj, tri, fps, up_axis, fit.calibration)
                save_smpl_npz(run.file(out), result)
                med = float(np.nanmedian(reproj)) if np.isfinite(reproj).any() else None
                info.update(
                    valid=int(valid.sum()), frames=int(len(valid)), median_reproj_error_px=med, up_axis=up_axis, up=up_record,
                    keypoint_calibration=fit.calibration.record(),
                    refined=refine_2d, filter=fs.filter, jitter_m_s2=jit, body_model=model.data.name,
                    init="estimator" if init is not None else "keypoints3d", fitted=not cfg.estimator.only,
                )
                if skipped:
                    info["estimator_skipped"] = skipped
                if fit.estimator_gate is not None:  # issue 32: where the estimate disagreed with what was seen, the fit's prior
                    info["estimator_gate"] = fit.estimator_gate
                    if fit.estimator_gate.get("joint_frames_gated"):
                        g = fit.estimator_gate
                        info.setdefault("warnings", []).append(
                            f"the estimator's pose disagreed with the seen keypoints in {g['frames_gated']} frame(s) where joints lack 2D "
                            f"({g['joint_frames_gated']} of {g['joint_frames_weak']} weak joint-frames; median visible misfit "
                            f"{g['visible_rms_mm_median']} mm): those joints were fitted without it, from the triangulated keypoints and the priors"
                        )
                from mvcap.fit.evidence import unseen_record, unseen_warnings

                unseen = unseen_warnings(unseen_record(result, info))  # issue 32: a guessed limb is said, not hidden
                if unseen:
                    info.setdefault("warnings", []).extend(unseen)
                check = check_fit(reproj, tri.reproj_error_px, tri.camera_names, valid)
                info["fit_status"] = check.status
                if check.suspect:
                    info["fit_check"] = check.record()
                    info["warnings"] = [check.warning(), *info.get("warnings", [])]
            self.log(f"fit: {int(valid.sum())}/{len(valid)} frames, median reprojection error {med if med is not None else float('nan'):.2f} px, up axis {up_axis}")
            for w in run.manifest["stages"]["fit"].get("warnings", []):
                self.log(f"warning: {w}")
        return load_smpl_npz(run.file(out))

    def stage_export(self, result) -> list[str]:
        cfg, run = self.config, self.run
        wanted = [e for e in cfg.exports if e != "npz"]
        outputs = [EXPORT_FILES[e] for e in wanted]
        key, fit_key = self.keys.export, self.keys.fit
        if not self._fresh("export", key, outputs):
            with run.running("export", key, outputs):
                owner = run_owner(run.path, run.manifest.get("created"))
                for e in wanted:  # a folder export replaces only this run's own (marked, or recorded in run.json)
                    EXPORT_FORMATS[e].write(result, self.body(), run.file(EXPORT_FILES[e]), owner=owner,
                                            own_folder=EXPORT_FILES[e] in run.manifest.get("exports", {}))
                    record_export(run, EXPORT_FILES[e], fit_key)
            if outputs:
                self.log(f"export: wrote {', '.join(outputs)}")
        removed = remove_stale_exports(run, fit_key, keep=outputs)
        if removed:
            self.log(f"export: removed {', '.join(removed)}: made from an earlier fit and not asked for this time (--export)")
        return outputs

    def stage_report(self) -> list[str]:
        """quality.json and report.html (always rewritten: they are cheap and carry the warnings)."""
        from mvcap.report.html import opensim_is_stale, write_report

        outputs = ["quality.json", "report.html"]
        with self.run.running("report", self.keys.report, outputs):
            paths = write_report(self.run.path, list(self.inputs.warnings) + self._stage_warnings())
        self.log(f"report: wrote {', '.join(outputs)}")
        opensim_dir = self.run.path / "opensim"  # read only (mvcap opensim checks its own writes)
        if (opensim_dir / "joint_angles.mot").is_file() and opensim_is_stale(opensim_dir, self.run.file("smpl.npz")):
            self.log(f"note: {opensim_dir} is from an earlier fit: the report leaves its joint angles out; run 'mvcap opensim {self.run.path}' again")
        return list(paths)

    def _stage_warnings(self) -> list[str]:
        out = []
        for st in self.run.manifest["stages"].values():
            out += [w for w in st.get("warnings", []) if isinstance(w, str)]
        return out

    # --- everyone (--person all) ----------------------------------------------------
    def run_people(self) -> dict:
        """``--person all``: the stages after detection for every person, each in a run folder of its own,
        OUT/people/ID/ (run.json, sync.npz, detections/, triangulation.npz, smpl.npz, the exports,
        quality.json, report.html), made in a hidden folder beside it (``.ID.partial``, seeded from an
        earlier result so finished stages are reused) and renamed into place only when its stages have
        finished; an earlier result stays as it was until then. A person whose stages fail (e.g. no frame
        to fit) is recorded with the error and the others go on. run.json ``people`` says who was written.
        Returns {"people": {id: summary}, "status": "suspect" when anyone's fit is}."""
        from mvcap.io.atomic import replace_dir, seed_dir

        root = self.run
        folder = root.file(PEOPLE_DIR)
        everyone = self._load_everyone()
        if not everyone:
            raise MvcapInputError(
                f"{root.path}: --person all: nobody was seen in two views in {PERSON_MIN_FRAMES} frames or more; nothing to fit. "
                "The detections are kept in the run folder"
            )
        record: dict = {"written": [], "failed": {}, "folders": {}}
        summaries: dict[int, dict] = {}
        for pid, dets in everyone.items():
            final, work = root.file(f"{PEOPLE_DIR}/{pid}"), root.file(f"{PEOPLE_DIR}/.{pid}.partial")
            seed_dir(final, work)
            child = self._person_pipeline(pid, work, final, dets)
            try:
                summaries[pid] = child.run_fit_stages(dets)
            except MvcapInputError as e:
                import shutil

                shutil.rmtree(work, ignore_errors=True)
                self.log(f"warning: person {pid}: {e}")
                record["failed"][str(pid)] = str(e)
                continue
            replace_dir(work, final)
            record["written"].append(pid)
            record["folders"][str(pid)] = f"{PEOPLE_DIR}/{pid}"
            summaries[pid]["out"] = str(final)
        stale = [root.file(f"{PEOPLE_DIR}/{p.name}") for p in folder.iterdir() if p.is_dir() and is_person_id(p.name) and int(p.name) not in everyone]
        if stale:
            import shutil

            for p in stale:
                shutil.rmtree(p)
            self.log(f"people: removed {', '.join(str(p) for p in stale)}: people of an earlier detection, not found this time")
        if not record["written"]:
            raise MvcapInputError(f"{root.path}: --person all: no person could be reconstructed ({'; '.join(record['failed'].values())})")
        root.manifest["people"] = record
        root.save()
        self.log(f"people: wrote {', '.join(str(folder / str(p)) for p in record['written'])}")
        status = "suspect" if any(s.get("status") == "suspect" for s in summaries.values()) else "ok"
        return {"people": {str(p): s for p, s in summaries.items()}, "status": status}

    def _person_pipeline(self, pid: int, work: Path, final: Path, dets: dict[str, Detections]) -> "Pipeline":
        """This pipeline, writing person ``pid``'s run into ``work`` (to become ``final``): its run.json
        holds the root's inputs, calibration, settings and first stages, its detect stage the person's
        detections (key: the root's detect key and the id), and sync.npz and detections/ are written."""
        import copy
        import shutil

        from mvcap.io.atomic import atomic_path

        root = self.run
        child = copy.copy(self)
        child.config = replace(self.config, out=final, person=str(pid))
        child.log = lambda msg: self.log(f"person {pid}: {msg}")
        child.run = RunDir.open(work)
        child.run.check_inside(child._written())  # an earlier result copied with a link in it is refused, not written through
        m = child.run.manifest
        for k in ("inputs", "trial", "calibration", "warnings"):
            m[k] = copy.deepcopy(root.manifest.get(k))
        child.run.record_settings(child.config.settings_record(), child.config.to_mapping())
        m["person"] = {"id": pid, "of": str(root.path), "rule": PERSON_ALL_RULE}
        for st in ("inputs", "sync"):
            if st in root.manifest["stages"]:
                m["stages"][st] = copy.deepcopy(root.manifest["stages"][st])
        key = key_of({"up": self.keys.detect, "person": pid})
        detect = copy.deepcopy(root.manifest["stages"]["detect"])
        detect.update(key=key, person={"rule": PERSON_ALL_RULE, "requested": PERSON_ALL, "chosen": pid},
                      outputs=[f"{DETECTIONS_DIR}/{n}.npz" for n in dets] + ["sync.npz"],
                      present={n: int(d.present.sum()) for n, d in dets.items()})
        m["stages"]["detect"] = detect
        child.keys = cache_keys(child.config, self._prints, detect_key=key)
        with atomic_path(work / "sync.npz") as tmp:
            shutil.copyfile(root.file("sync.npz"), tmp)
        save_detections(work, dets)
        child.run.save()
        return child

    def run_fit_stages(self, dets: dict[str, Detections]) -> dict:
        """triangulate, fit, export and report (as far as ``until`` asks) on ``dets``; returns their summary."""
        from mvcap.io.timeline import SyncTable

        summary: dict = {}
        tri = self.stage_triangulate(dets)
        summary["triangulation"] = tri.summary()
        if self.config.wants("fit"):
            result = self.stage_fit(dets, tri, SyncTable.load(self.run.file("sync.npz")).fps)
            summary["fit"] = _fit_summary(result, self.config.out / "smpl.npz")
            if self.config.wants("export"):
                outputs = self.stage_export(result)
                summary["exports"] = [str(self.config.out / o) for o in outputs]
            if self.config.wants("report"):
                self.stage_report()
                summary["report"] = [str(self.config.out / o) for o in ("quality.json", "report.html")]
            summary["status"] = self.run.manifest["stages"]["fit"].get("fit_status", "ok")
        summary["stages"] = {n: st["status"] for n, st in self.run.manifest["stages"].items()}
        summary["warnings"] = self._stage_warnings()
        return summary

    # --- driver -------------------------------------------------------------------
    def _drop_other_mode(self) -> None:
        """Remove the results mvcap made in this folder under the other way of choosing people, before any stage runs:
        ``--person all`` into a folder of a run of one person removes that run's root results (the triangulate, fit,
        export and report stages' outputs and the exports run.json records) and their stage records; a run of one
        person into a ``--person all`` folder removes people/ID/ (and their hidden work folders), everyone's
        detections (detections/people/) and run.json's ``people``. Each removal is logged. Without this, run.json
        would mark the other mode's files done under the new settings."""
        import shutil

        run, m = self.run, self.run.manifest
        removed: list[str] = []
        if self.config.person == PERSON_ALL:
            names = [o for st in ("triangulate", "fit", "export", "report") for o in m["stages"].get(st, {}).get("outputs", [])]
            names += list(m.get("exports", {}))
            for name in dict.fromkeys(names):
                path = run.file(name)
                if path.is_dir():
                    shutil.rmtree(path)
                elif path.exists():
                    path.unlink()
                else:
                    continue
                removed.append(name)
            stale = [st for st in ("triangulate", "fit", "export", "report") if st in m["stages"]]
            for st in stale:
                del m["stages"][st]
            m.pop("exports", None)
            if stale or removed:
                run.save()
            if removed:
                self.log(f"people: removed {', '.join(removed)}: the results of an earlier run of one person in {run.path} "
                         "(--person all writes one run folder per person, under people/)")
            return
        folder = run.file(PEOPLE_DIR)
        if folder.is_dir():
            for p in sorted(folder.iterdir()):
                name = p.name.strip(".").split(".")[0]
                if p.is_dir() and is_person_id(name) and p.name in (name, f".{name}.partial", f".{name}.previous"):
                    shutil.rmtree(run.file(f"{PEOPLE_DIR}/{p.name}"))
                    removed.append(f"{PEOPLE_DIR}/{p.name}")
            if not any(folder.iterdir()):
                folder.rmdir()
        everyone = run.file(EVERYONE_DIR)
        if everyone.is_dir():
            shutil.rmtree(everyone)
            removed.append(EVERYONE_DIR)
        if "people" in m:
            del m["people"]
            run.save()
        if removed:
            self.log(f"people: removed {', '.join(removed)}: the results of an earlier --person all run in {run.path} "
                     f"(--person {self.config.person} writes one result, at the root)")

    def run_all(self) -> dict:
        self._drop_other_mode()
        self.stage_inputs()
        table, dets = self.stage_sync_and_detect()
        summary = {"out": str(self.run.path), "cameras": self.inputs.rig.names, "frames": table.n_frames, "fps": table.fps}
        if self.config.person == PERSON_ALL and self.config.wants("triangulate"):
            summary.update(self.run_people())
            summary["stages"] = {n: s["status"] for n, s in self.run.manifest["stages"].items() if n in ("inputs", "sync", "detect")}
            summary["warnings"] = list(self.inputs.warnings) + self._stage_warnings()
            return summary
        if dets and self.config.wants("triangulate"):
            tri = self.stage_triangulate(dets)
            summary["triangulation"] = tri.summary()
            if self.config.wants("fit"):
                result = self.stage_fit(dets, tri, table.fps)
                summary["fit"] = _fit_summary(result, self.run.file("smpl.npz"))
                if self.config.wants("export"):
                    summary["exports"] = [str(self.run.file(o)) for o in self.stage_export(result)]
                if self.config.wants("report"):
                    summary["report"] = self.stage_report()
        stages = self.run.manifest["stages"]
        summary["stages"] = {n: s["status"] for n, s in stages.items()}
        summary["warnings"] = list(self.inputs.warnings) + self._stage_warnings()
        if "fit" in stages and self.config.wants("fit"):
            summary["status"] = stages["fit"].get("fit_status", "ok")
        return summary


def _fit_summary(result, smpl_path) -> dict:
    """The fit's part of the run summary (``--json``): frames and fitted frames, the median reprojection error
    of the fitted body over every camera and fitted frame (pixels; None when no frame was fitted; the same
    figure as quality.json's), the up axis and the smpl.npz path. ``result``: the run's SmplResult."""
    reproj = np.asarray(result.reproj_error_px, float)
    return {
        "frames": int(result.n_frames), "valid_frames": int(np.asarray(result.valid).sum()),
        "median_reproj_error_px": float(np.nanmedian(reproj)) if np.isfinite(reproj).any() else None,
        "up_axis": result.up_axis, "smpl": str(smpl_path),
    }


def run_pipeline(config: RunConfig, log: Log = print, progress: Progress = _no_progress) -> dict:
    """Run every stage up to ``config.until``, skipping those already done; returns a summary."""
    return Pipeline(config, log, progress).run_all()

