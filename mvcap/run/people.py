"""More than one person in view: who ``mvcap run`` reconstructs, and ``--person all``.

With ``--max-people`` > 1 the detections hold every person of every view (:data:`PEOPLE_FILE`);
:func:`one_person` associates them across views and keeps the one ``--person`` names. ``--person all``
keeps everyone's detections (:data:`EVERYONE_DIR`, :func:`save_everyone`) and reconstructs each person
into a run folder of their own, OUT/people/ID/ (:func:`run_people`); :func:`drop_other_mode` removes what
a run under the other way of choosing left in the folder.
"""

from __future__ import annotations

import copy
import shutil
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.detect.people import PeopleDetections
from mvcap.detect.store import DETECTIONS_DIR, Detections, save_detections
from mvcap.errors import MvcapInputError
from mvcap.geometry.association import PERSON_ALL_RULE, PERSON_MIN_FRAMES, associate_people, pick_person
from mvcap.io.atomic import atomic_path, replace_dir, seed_dir
from mvcap.io.rundir import PEOPLE_DIR, PERSON_ALL, RunDir, is_person_id
from mvcap.run.config import RunConfig
from mvcap.skeletons import get_keypoint_set

Log = Callable[[str], None]

#: every person in every view, as detected (with ``max_people`` > 1): :class:`mvcap.detect.people.PeopleDetections`
PEOPLE_FILE = "people.npz"
#: ``--person all``: every person's detections, DETECTIONS_DIR/people/ID/CAM.npz (the root's CAM.npz are the subject's)
EVERYONE_DIR = f"{DETECTIONS_DIR}/{PEOPLE_DIR}"
#: the stages a run of one person writes at the root of its folder, which a ``--person all`` run does not
_ROOT_RESULTS = ("triangulate", "fit", "export", "report")


class PersonRun(Protocol):
    """One person's run of a ``--person all`` run (the driver's pipeline, writing into that person's folder)."""

    def run_fit_stages(self, dets: dict[str, Detections]) -> dict: ...


def save_everyone(run: RunDir, everyone: dict[int, dict[str, Detections]]) -> None:
    """``--person all``: every person's detections into EVERYONE_DIR/ID/CAM.npz (inside the detect stage;
    the folder is made again, so a person of an earlier detection does not linger)."""
    root = run.file(EVERYONE_DIR)
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    for pid, dets in everyone.items():
        for cam, d in dets.items():
            d.save(root / str(pid) / f"{cam}.npz")


def load_everyone(run: RunDir, names: list[str]) -> dict[int, dict[str, Detections]]:
    """{person id: {camera: Detections}} written by :func:`save_everyone`, by id; ``names``: the cameras."""
    root = run.file(EVERYONE_DIR)
    ids = sorted(int(p.name) for p in root.iterdir() if p.is_dir() and is_person_id(p.name))
    return {pid: {n: Detections.load(root / str(pid) / f"{n}.npz", camera=n) for n in names} for pid in ids}


def one_person(
    people_dets: PeopleDetections,
    rig: Rig,
    person: str,
    run: RunDir,
    info: dict,
    log: Log,
    first: dict[str, Detections] | None = None,
) -> dict[str, Detections]:
    """Associate the people found in every view (by the detector, or read from keypoint files) and keep the one
    ``person`` (``--person``) names: the run's one person-choice path. ``info`` (run.json's detect stage) gets
    everyone and the choice. ``--person all``: everyone seen long enough is saved too (:func:`save_everyone`).
    Nobody seen in two views: each view's first person (``first``, the imported files' as read; None: the first
    of ``people_dets``)."""
    names = list(people_dets.camera_names)
    kset = get_keypoint_set(people_dets.keypoint_set)
    people = associate_people(
        rig,
        names,
        people_dets.candidates(),
        people_dets.times,
        flip=kset.flip_permutation,
        view_tracks=people_dets.view_tracks(),
    )
    chosen, record = pick_person(people, person)
    info.update(record)
    if person == PERSON_ALL:
        written = record["person"]["written"]
        save_everyone(
            run, {pid: people_dets.person(people.index[n]) for n, pid in enumerate(people.ids) if pid in written}
        )
    if chosen is None:
        log("people: nobody was seen in two views; keeping each view's first person")
        if first is not None:
            return first
        index = np.where((people_dets.track >= 0)[..., 0], 0, -1)
        return people_dets.person(index)
    listing = ", ".join(f"{r['id']} ({r['frames']} frames, {r['view_frames']} view-frames)" for r in record["people"])
    log(f"people: {people.n_people} seen in two views or more: {listing}; reconstructing person {chosen}")
    return people_dets.person(people.index[list(people.ids).index(chosen)])


def run_people(
    root: RunDir, names: list[str], person_run: Callable[[int, Path, Path, dict], PersonRun], log: Log
) -> dict:
    """``--person all``: the stages after detection for every person, each in a run folder of its own,
    OUT/people/ID/ (run.json, sync.npz, detections/, triangulation.npz, smpl.npz, the exports,
    quality.json, report.html), made in a hidden folder beside it (``.ID.partial``, seeded from an
    earlier result so finished stages are reused) and renamed into place only when its stages have
    finished; an earlier result stays as it was until then. A person whose stages fail (e.g. no frame
    to fit) is recorded with the error and the others go on. run.json ``people`` says who was written.

    names: the cameras; person_run(id, work folder, final folder, detections): that person's run, set up
    (:func:`seed_person`). Returns {"people": {id: summary}, "status": "suspect" when anyone's fit is}."""
    folder = root.file(PEOPLE_DIR)
    everyone = load_everyone(root, names)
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
        child = person_run(pid, work, final, dets)
        try:
            summaries[pid] = child.run_fit_stages(dets)
        except MvcapInputError as e:
            shutil.rmtree(work, ignore_errors=True)
            log(f"warning: person {pid}: {e}")
            record["failed"][str(pid)] = str(e)
            continue
        replace_dir(work, final)
        record["written"].append(pid)
        record["folders"][str(pid)] = f"{PEOPLE_DIR}/{pid}"
        summaries[pid]["out"] = str(final)
    stale = [
        root.file(f"{PEOPLE_DIR}/{p.name}")
        for p in folder.iterdir()
        if p.is_dir() and is_person_id(p.name) and int(p.name) not in everyone
    ]
    if stale:
        for p in stale:
            shutil.rmtree(p)
        log(f"people: removed {', '.join(str(p) for p in stale)}: people of an earlier detection, not found this time")
    if not record["written"]:
        raise MvcapInputError(
            f"{root.path}: --person all: no person could be reconstructed ({'; '.join(record['failed'].values())})"
        )
    root.record_people(record)
    log(f"people: wrote {', '.join(str(folder / str(p)) for p in record['written'])}")
    status = "suspect" if any(s.get("status") == "suspect" for s in summaries.values()) else "ok"
    return {"people": {str(p): s for p, s in summaries.items()}, "status": status}


def seed_person(
    root: RunDir, child: RunDir, pid: int, dets: dict[str, Detections], key: str, config: RunConfig
) -> None:
    """Person ``pid``'s run folder ``child``: ``root``'s inputs, calibration and first stages (:meth:`RunDir.seed_from`),
    the person's settings (``config``), a detect stage of the person's detections (cache ``key``: the root's detect key
    and the id), and sync.npz and detections/ written; run.json saved."""
    child.seed_from(
        root, ("inputs", "sync"), {"id": pid, "of": str(root.path), "rule": PERSON_ALL_RULE}, config=config.to_mapping()
    )
    detect = copy.deepcopy(root.stage("detect"))
    detect.update(
        key=key,
        person={"rule": PERSON_ALL_RULE, "requested": PERSON_ALL, "chosen": pid},
        outputs=[f"{DETECTIONS_DIR}/{n}.npz" for n in dets] + ["sync.npz"],
        present={n: int(d.present.sum()) for n, d in dets.items()},
    )
    child.set_stage("detect", detect)
    with atomic_path(child.path / "sync.npz") as tmp:
        shutil.copyfile(root.file("sync.npz"), tmp)
    save_detections(child.path, dets)
    child.save()


def drop_other_mode(run: RunDir, person: str, log: Log) -> None:
    """Remove the results mvcap made in this folder under the other way of choosing people, before any stage runs:
    ``--person all`` into a folder of a run of one person removes that run's root results (the triangulate, fit,
    export and report stages' outputs and the exports run.json records) and their stage records; a run of one
    person into a ``--person all`` folder removes people/ID/ (and their hidden work folders), everyone's
    detections (detections/people/) and run.json's ``people``. Each removal is logged. Without this, run.json
    would mark the other mode's files done under the new settings."""
    removed: list[str] = []
    if person == PERSON_ALL:
        names = [o for st in _ROOT_RESULTS for o in run.stage(st).get("outputs", [])] + run.export_names()
        for name in dict.fromkeys(names):
            if _remove(run.file(name)):
                removed.append(name)
        run.forget(_ROOT_RESULTS, exports=True)
        if removed:
            log(
                f"people: removed {', '.join(removed)}: the results of an earlier run of one person in {run.path} "
                "(--person all writes one run folder per person, under people/)"
            )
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
    run.forget_people()
    if removed:
        log(
            f"people: removed {', '.join(removed)}: the results of an earlier --person all run in {run.path} "
            f"(--person {person} writes one result, at the root)"
        )


def _remove(path: Path) -> bool:
    """Remove the file or folder ``path`` (checked inside the run by the caller); False when there is none."""
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    else:
        return False
    return True
