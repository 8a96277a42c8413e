"""The driver of ``mvcap run``: the stages in order, into a run directory.

Stages are plain functions over plain data; this module decides their order,
their cache keys and where their outputs go in the run directory:

1. ``inputs``: calibration, video (or keypoint-folder) matching, size checks (:mod:`mvcap.run.inputs`);
2. ``sync``: the common timeline (sync.npz; :mod:`mvcap.sync.stage`);
3. ``detect``: 2D keypoints per view (detections/CAM.npz), from the bundled
   detector or imported with ``--keypoints`` (several people: :mod:`mvcap.run.people`);
4. ``triangulate``: pelvis and keypoints3d (triangulation.npz);
5. ``fit``: the SMPL body over the whole sequence (smpl.npz; :mod:`mvcap.run.fit`, :mod:`mvcap.fit.stage`);
6. ``export``: the other files asked for with ``--export`` (body.glb, ...);
7. ``report``: quality.json and the self-contained report.html.

Each stage's cache key covers its settings and the key of the stage before it
(:mod:`mvcap.run.keys`), so a change anywhere redoes everything downstream and nothing upstream.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from mvcap.detect.store import DETECTIONS_DIR, Detections, load_detections
from mvcap.errors import MvcapInputError
from mvcap.export.folders import run_owner
from mvcap.export.registry import EXPORT_OUTPUTS, export_parts
from mvcap.export.smpl_npz import load_smpl_npz
from mvcap.geometry.triangulation import Triangulation, triangulate_sequence
from mvcap.io.rundir import PEOPLE_DIR, PERSON_ALL, RunDir, key_of
from mvcap.io.timeline import SyncTable
from mvcap.opensim.folder import opensim_is_stale
from mvcap.report.html import write_report
from mvcap.run.config import RunConfig
from mvcap.run.detect import detect_stage, import_stage
from mvcap.run.fit import fit_stage
from mvcap.run.inputs import check_same_trial, record_inputs, validate_run
from mvcap.run.keys import cache_keys, fingerprints, input_records
from mvcap.run.people import EVERYONE_DIR, PEOPLE_FILE, drop_other_mode, run_people, seed_person
from mvcap.sync.stage import Progress, no_progress, write_sync

Log = Callable[[str], None]
#: a median triangulation reprojection error above this (pixels) means the views do not agree with the calibration
DISAGREEING_VIEWS_PX = 20.0
#: the files of a run's report stage
REPORT_FILES = ("quality.json", "report.html")


class Pipeline:
    """One run of the stages into a run directory."""

    def __init__(self, config: RunConfig, log: Log = print, progress: Progress = no_progress) -> None:
        checked = validate_run(config)  # before anything is written
        self.config, self.log, self.progress = config, log, progress
        self.inputs = checked.inputs
        for note in self.inputs.rig.notes:
            log(f"note: {self.inputs.rig.source}: {note}")
        self.run = RunDir.open(config.out)
        self.run.check_inside(self._written())  # no link out of the run folder on the way to what the run writes
        self.checked = checked  # the body model (None when the run stops before the fit) and the estimator, loaded once
        self._records = input_records(config, self.run, self.inputs)
        check_same_trial(config, self.run, self._records)
        self._prints = fingerprints(config, self.run, self._records, checked.body, checked.weights)
        self.keys = cache_keys(config, self._prints)

    def _written(self) -> list[str]:
        """What the stages write or remove in the run folder (relative paths), checked before the first stage:
        the stage outputs, every export, and ``--person all``'s people/ folders."""
        names = [
            "sync.npz",
            DETECTIONS_DIR,
            *(f"{DETECTIONS_DIR}/{n}.npz" for n in self.inputs.rig.names),
            PEOPLE_FILE,
            EVERYONE_DIR,
            "triangulation.npz",
            "smpl.npz",
            *EXPORT_OUTPUTS,
            *REPORT_FILES,
            PEOPLE_DIR,
        ]
        people = self.run.path / PEOPLE_DIR
        if people.is_dir() and not people.is_symlink():
            names += [f"{PEOPLE_DIR}/{p.name}" for p in people.iterdir()]
        return names

    def _fresh(self, name: str, key: str, outputs: list[str]) -> bool:
        """Whether stage ``name`` is reused (:meth:`mvcap.io.rundir.RunDir.reuse`; never with ``--force``)."""
        return not self.config.force and self.run.reuse(name, key, outputs, self.log)

    # --- stages -----------------------------------------------------------------
    def stage_sync_and_detect(self) -> tuple[SyncTable, dict[str, Detections]]:
        """The sync and detect stages (imported keypoints: one stage, detect, that also makes the timeline);
        returns the sync table and the subject's detections ({} when the run stops before detection)."""
        cfg, run, names = self.config, self.run, self.inputs.rig.names
        if cfg.keypoints is not None:
            outputs = (
                [f"{DETECTIONS_DIR}/{n}.npz" for n in names]
                + ["sync.npz"]
                + ([EVERYONE_DIR] if cfg.person == PERSON_ALL else [])
            )
            if not self._fresh("detect", self.keys.detect, outputs):
                import_stage(run, cfg, self.inputs, self.keys.detect, outputs, self.log)
            return SyncTable.load(run.file("sync.npz")), load_detections(run.path, names)
        if not self._fresh("sync", self.keys.sync, ["sync.npz"]):
            write_sync(
                run, self.keys.sync, self.inputs.rig, self.inputs.videos, cfg.sync.offsets, cfg.sync.fps, self.log
            )
        table = SyncTable.load(run.file("sync.npz"))
        if not cfg.wants("detect"):
            return table, {}
        outputs = [f"{DETECTIONS_DIR}/{n}.npz" for n in names] + ([PEOPLE_FILE] if cfg.detect.max_people > 1 else [])
        outputs += [EVERYONE_DIR] if cfg.person == PERSON_ALL else []
        if not self._fresh("detect", self.keys.detect, outputs):
            table = detect_stage(run, cfg, self.inputs, self.keys, table, outputs, self.log, self.progress)
        return table, load_detections(run.path, names)

    def stage_triangulate(self, dets: dict[str, Detections]) -> Triangulation:
        key, out, run = self.keys.triangulate, "triangulation.npz", self.run
        if not self._fresh("triangulate", key, [out]):
            with run.running("triangulate", key, [out]) as info:
                tri = triangulate_sequence(self.inputs.rig, dets, self.config.triangulate)
                tri.save(run.file(out))
                info.update(tri.summary())
            s = tri.summary()
            med = s["median_reproj_error_px"]
            self.log(
                f"triangulate: pelvis in {s['pelvis_valid']}/{s['frames']} frames, median reprojection error {med or float('nan'):.2f} px"
            )
            if med is not None and med > DISAGREEING_VIEWS_PX:
                w = (
                    f"triangulation: the views disagree (median reprojection error {med:.1f} px, expected a few px); the calibration may "
                    "not belong to these videos or keypoints, or its cameras are in another order or convention"
                )
                self.log(f"warning: {w}")
                run.add_warning("triangulate", w)
        return Triangulation.load(run.file(out))

    def stage_fit(self, dets: dict[str, Detections], tri: Triangulation, fps: float):
        """The fit stage (smpl.npz; :func:`mvcap.run.fit.fit_stage`): the body over the whole sequence, its up axis
        and the checks of the result, logged; returns the fit's SmplResult (reused or new)."""
        key, out, run = self.keys.fit, "smpl.npz", self.run
        if not self._fresh("fit", key, [out]):
            if not tri.pelvis_valid.any():
                seen = ", ".join(f"'{n}': {int(d.present.sum())}" for n, d in dets.items())
                raise MvcapInputError(
                    f"{run.path}: no frame in which at least two views see the person (frames with a person per camera: {seen}); "
                    "nothing to fit. The detections and triangulation are kept in the run folder"
                )
            with run.running("fit", key, [out]) as info:
                info.update(fit_stage(run, self.config, self.checked, dets, tri, fps, self.log, self.progress))
            med = info["median_reproj_error_px"]
            self.log(
                f"fit: {info['valid']}/{info['frames']} frames, median reprojection error {med if med is not None else float('nan'):.2f} px, "
                f"up axis {info['up_axis']}"
            )
            for w in run.stage("fit").get("warnings", []):
                self.log(f"warning: {w}")
        return load_smpl_npz(run.file(out))

    def stage_export(self, result) -> list[str]:
        """The files asked for with ``--export`` besides smpl.npz (a marker format's keypoint and/or anatomical file, as
        ``--markers`` says: :func:`mvcap.export.registry.export_parts`), from ``result`` (the fit's SmplResult); exports
        of an earlier fit that were not asked for this time are removed. Returns the names written (or reused)."""
        cfg, run = self.config, self.run
        parts = [p for e in cfg.exports if e != "npz" for p in export_parts(e, cfg.markers)]
        outputs = [p.output for p in parts]
        key, fit_key = self.keys.export, self.keys.fit
        if not self._fresh("export", key, outputs):
            with run.running("export", key, outputs):
                owner = run_owner(run.path, run.created)
                for p in parts:  # a folder export replaces only this run's own (marked, or recorded in run.json)
                    p.write(
                        result,
                        self.checked.body,
                        run.file(p.output),
                        owner=owner,
                        own_folder=p.output in run.export_names(),
                    )
                    run.record_export(p.output, fit_key)
            if outputs:
                self.log(f"export: wrote {', '.join(outputs)}")
        removed = run.remove_stale_exports(fit_key, EXPORT_OUTPUTS, keep=outputs)
        if removed:
            self.log(
                f"export: removed {', '.join(removed)}: made from an earlier fit and not asked for this time (--export)"
            )
        return outputs

    def stage_report(self) -> None:
        """quality.json and report.html (always rewritten: they are cheap and carry the warnings)."""
        with self.run.running("report", self.keys.report, list(REPORT_FILES)):
            write_report(self.run.path, list(self.inputs.warnings) + self.run.stage_warnings())
        self.log(f"report: wrote {', '.join(REPORT_FILES)}")
        opensim_dir = self.run.path / "opensim"  # read only (mvcap opensim checks its own writes)
        if (opensim_dir / "joint_angles.mot").is_file() and opensim_is_stale(opensim_dir, self.run.file("smpl.npz")):
            self.log(
                f"note: {opensim_dir} is from an earlier fit: the report leaves its joint angles out; run 'mvcap opensim {self.run.path}' again"
            )

    # --- driver -------------------------------------------------------------------
    def _person_pipeline(self, pid: int, work: Path, final: Path, dets: dict[str, Detections]) -> "Pipeline":
        """This pipeline, writing person ``pid``'s run into ``work`` (to become ``final``) for ``--person all``
        (:func:`mvcap.run.people.seed_person`: the root's inputs and first stages, the person's detections)."""
        child = copy.copy(self)
        child.config = replace(self.config, out=final, person=str(pid))
        child.log = lambda msg: self.log(f"person {pid}: {msg}")
        child.run = RunDir.open(work)
        child.run.check_inside(
            child._written()
        )  # an earlier result copied with a link in it is refused, not written through
        key = key_of({"up": self.keys.detect, "person": pid})
        seed_person(self.run, child.run, pid, dets, key, child.config)
        child.keys = cache_keys(child.config, self._prints, detect_key=key)
        return child

    def run_fit_stages(self, dets: dict[str, Detections]) -> dict:
        """triangulate, fit, export and report (as far as ``until`` asks) on ``dets``, at sync.npz's frame rate; returns
        their summary (paths under ``config.out``, where a ``--person all`` person's folder will be)."""
        cfg, summary = self.config, {}
        tri = self.stage_triangulate(dets)
        summary["triangulation"] = tri.summary()
        if cfg.wants("fit"):
            result = self.stage_fit(dets, tri, SyncTable.load(self.run.file("sync.npz")).fps)
            summary["fit"] = _fit_summary(result, cfg.out / "smpl.npz")
            if cfg.wants("export"):
                summary["exports"] = [str(cfg.out / o) for o in self.stage_export(result)]
            if cfg.wants("report"):
                self.stage_report()
                summary["report"] = [str(cfg.out / o) for o in REPORT_FILES]
        summary["stages"] = self.run.statuses()
        summary["warnings"] = self.run.stage_warnings()
        if cfg.wants("fit"):
            summary["status"] = self.run.stage("fit").get("fit_status", "ok")
        return summary

    def run_all(self) -> dict:
        """Every stage up to ``config.until`` (``--person all``: the stages after detection once per person); returns the summary."""
        drop_other_mode(self.run, self.config.person, self.log)
        record_inputs(self.run, self.config, self.inputs, self._records, self.keys.inputs, self.log)
        table, dets = self.stage_sync_and_detect()
        summary = {
            "out": str(self.run.path),
            "cameras": self.inputs.rig.names,
            "frames": table.n_frames,
            "fps": table.fps,
        }
        if self.config.person == PERSON_ALL and self.config.wants("triangulate"):
            summary.update(run_people(self.run, self.inputs.rig.names, self._person_pipeline, self.log))
            summary["stages"] = self.run.statuses(("inputs", "sync", "detect"))
        elif dets and self.config.wants("triangulate"):
            summary.update(self.run_fit_stages(dets))
        else:
            summary["stages"] = self.run.statuses()
        summary["warnings"] = list(self.inputs.warnings) + self.run.stage_warnings()
        return summary


def _fit_summary(result, smpl_path) -> dict:
    """The fit's part of the run summary (``--json``): frames and fitted frames, the median reprojection error
    of the fitted body over every camera and fitted frame (pixels; None when no frame was fitted; the same
    figure as quality.json's), the up axis and the smpl.npz path. ``result``: the run's SmplResult."""
    reproj = np.asarray(result.reproj_error_px, float)
    return {
        "frames": int(result.n_frames),
        "valid_frames": int(np.asarray(result.valid).sum()),
        "median_reproj_error_px": float(np.nanmedian(reproj)) if np.isfinite(reproj).any() else None,
        "up_axis": result.up_axis,
        "smpl": str(smpl_path),
    }


def run_pipeline(config: RunConfig, log: Log = print, progress: Progress = no_progress) -> dict:
    """Run every stage up to ``config.until``, skipping those already done; returns a summary."""
    return Pipeline(config, log, progress).run_all()
