"""The detect stage of ``mvcap run``: the 2D keypoints of every view (detections/CAM.npz), imported from
``--keypoints`` (:func:`import_stage`, which also makes the timeline) or detected in the videos (:func:`detect_stage`).

The detectors and importers are :mod:`mvcap.detect`'s; here are the run's sides of them: the run directory's
files and records, the choice of the person among several (:func:`mvcap.run.people.one_person`) and the
frames that could not be decoded, marked missing on the timeline (:func:`mvcap.sync.stage.mark_undecoded`).
"""

from __future__ import annotations

from typing import Callable

from mvcap.detect.blazepose import BlazePose
from mvcap.detect.importers import import_keypoints
from mvcap.detect.models import ensure_models
from mvcap.detect.people import PeopleDetections, detect_people_frames
from mvcap.detect.stage import detect_frames, lost_warnings
from mvcap.detect.store import save_detections
from mvcap.io.rundir import PERSON_ALL, RunDir, unreadable
from mvcap.io.timeline import SyncTable, iter_synced_frames
from mvcap.io.video import frame_spans
from mvcap.run.config import RunConfig
from mvcap.run.inputs import Inputs
from mvcap.run.keys import CacheKeys
from mvcap.run.people import PEOPLE_FILE, one_person, save_everyone
from mvcap.sync.stage import Progress, mark_undecoded, table_from_detections

Log = Callable[[str], None]


def import_stage(run: RunDir, cfg: RunConfig, inputs: Inputs, key: str, outputs: list[str], log: Log) -> None:
    """The detect stage of imported keypoints (``--keypoints``): the subject's detections, the timeline they make, and
    with ``--person all`` everyone's."""
    with run.running("detect", key, outputs) as info:
        imported = import_keypoints(cfg.keypoints, inputs.rig, cfg.keypoint_set, cfg.sync.fps, cfg.mapping, cfg.person)
        dets, warnings = imported.detections, list(imported.warnings)
        if imported.candidates is not None:  # several people per file: chosen as the detector's are
            dets = one_person(imported.candidates, inputs.rig, cfg.person, run, info, log, first=dets)
        elif cfg.person == PERSON_ALL:
            save_everyone(run, imported.everyone)
        if cfg.person == PERSON_ALL:
            person = info.setdefault("person", {"requested": PERSON_ALL, "chosen": None})
            person["written"] = sorted(person.get("written", imported.everyone))
        table = table_from_detections(dets, inputs.rig, imported.missing, cfg.sync.fps)
        if table.n_frames == 1 and cfg.sync.fps is None:
            warnings.append(
                f"--keypoints {cfg.keypoints}: one frame and no --fps: the frame rate cannot be measured from one frame's time, "
                "so the exports say 1 frame/s; pass --fps RATE to record the cameras' rate"
            )
        table.save(run.file("sync.npz"))
        save_detections(run.path, dets)
        for w in warnings:
            log(f"warning: {w}")
        info.update(
            source="imported",
            frames=table.n_frames,
            keypoint_set=next(iter(dets.values())).keypoint_set,
            warnings=warnings,
        )
    log(f"detect: imported {table.n_frames} frames x {len(dets)} views from {cfg.keypoints}")


def detect_stage(
    run: RunDir,
    cfg: RunConfig,
    inputs: Inputs,
    keys: CacheKeys,
    table: SyncTable,
    outputs: list[str],
    log: Log,
    progress: Progress,
) -> SyncTable:
    """The detect stage from the videos: the bundled detector on every synced frame (several people with
    ``--max-people`` > 1, then the one ``--person`` names; another ``--person`` of the same detections reuses
    people.npz); frames that could not be decoded are marked missing in sync.npz. Returns the table, so marked."""
    d = cfg.detect
    old = run.stage("detect")
    reuse = (  # another --person of the same detections: only the choice is redone
        d.max_people > 1
        and not cfg.force
        and old.get("status") == "done"
        and old.get("people_key") == keys.people
        and not unreadable(run.file(PEOPLE_FILE))
    )
    with run.running("detect", keys.detect, outputs) as info:
        info["people_key"] = keys.people
        with progress("detecting", table.n_frames, "frames") as bar:
            if reuse:
                undecoded, faults = dict(old.get("undecoded", {})), list(old.get("decoding", []))
                people_dets = PeopleDetections.load(run.file(PEOPLE_FILE))
                log(f"detect: reusing {PEOPLE_FILE} (everyone's detections); choosing --person {cfg.person}")
                bar.advance(table.n_frames)
            else:
                detector = BlazePose(ensure_models(log), d.num_threads, d.detection_threshold, d.presence_threshold)
                frames = iter_synced_frames(inputs.videos, table, planar=True)  # the models see crops only
                on_frame = lambda t: bar.advance(1)  # noqa: E731
                if d.max_people > 1:
                    people_dets = detect_people_frames(
                        frames,
                        table.camera_names,
                        table.times,
                        detector,
                        d.max_people,
                        d.min_person_height,
                        d.redetect_every,
                        on_frame,
                    )
                else:
                    dets = detect_frames(
                        frames, table.camera_names, table.times, detector, d.tracking, d.batch_frames, on_frame
                    )
                undecoded, faults = frames.undecoded, frames.faults
        if not reuse:
            for f in faults:
                log(f"warning: decoding: {f}")
        if d.max_people > 1:
            if not reuse:
                people_dets.save(run.file(PEOPLE_FILE))
            info["decoding"], info["undecoded"] = faults, {n: [int(t) for t in fr] for n, fr in undecoded.items()}
            dets = one_person(people_dets, inputs.rig, cfg.person, run, info, log)
        if any(undecoded.values()):  # decoding faults: those frames are missing, not "no person"
            table = mark_undecoded(table, undecoded)
            table.save(run.file("sync.npz"))
        save_detections(run.path, dets)
        warnings = [f"decoding: {f}" for f in faults] + [
            f"camera '{n}': {len(fr)} frame(s) of the timeline could not be decoded (output frames {frame_spans(fr)}); they are "
            "missing frames of that view, the other cameras carry on"
            for n, fr in undecoded.items()
            if fr
        ]
        warnings += lost_warnings(dets, table.fps, d.lost_warning_s, missing=table.source_index < 0)
        for w in warnings[len(faults) :]:  # the decoders' own messages were logged above
            log(f"warning: {w}")
        info.update(
            source="blazepose",
            frames=table.n_frames,
            warnings=warnings,
            present={n: int(x.present.sum()) for n, x in dets.items()},
        )
    return table
