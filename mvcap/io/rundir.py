"""The run directory: the manifest (run.json), input fingerprints and the stage cache.

``run.json`` records the inputs (path, size, sha256), the calibration as
loaded, the settings, the versions of mvcap and its main dependencies, and each
stage's status, cache key and timing. A stage whose key (inputs + settings +
upstream keys) is unchanged and whose outputs exist is skipped on a re-run;
``force`` redoes it. A stage killed mid-way is left "running" and is redone
next time; stages finished before it are kept. Every write is atomic, and every path written or removed in
the folder is checked first (:meth:`RunDir.inside`): no symbolic link on the way, nothing outside the folder.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import platform
import shutil
import tempfile
import time
import zipfile
from contextlib import contextmanager
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Iterator

import mvcap
from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_json

MANIFEST = "run.json"
#: the stages of ``mvcap run`` in order, as run.json names them
STAGES = ("inputs", "sync", "detect", "triangulate", "fit", "export", "report")
#: the folder of a ``--person all`` run that holds one run folder per person (``people/ID/``)
PEOPLE_DIR = "people"
#: ``--person all``: one result per person, each a run folder of its own under OUT/people/ID/
PERSON_ALL = "all"
FORMAT_VERSION = 1


def sha256_file(path: str | Path, chunk: int = 1 << 22) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def key_of(obj) -> str:
    """Stable sha256 of a JSON-serialisable object (the stage cache key)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def dependency_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in ("numpy", "torch", "av", "opencv-python-headless", "scipy", "typer", "ai-edge-litert"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


class RunDir:
    """A run directory on disk. Create with :meth:`open`."""

    def __init__(self, path: Path, manifest: dict) -> None:
        self.path = path
        self.manifest = manifest

    @classmethod
    def open(cls, path: str | Path) -> "RunDir":
        """Open (or create) a run directory.

        A folder that holds files but no run.json is refused (so mvcap never
        writes into someone else's folder), as is a run.json from an
        incompatible mvcap version.
        """
        p = Path(path)
        if p.exists() and not p.is_dir():
            raise MvcapInputError(f"{p}: exists and is not a folder (expected an output folder for the run)")
        mpath = p / MANIFEST
        if p.is_dir():
            _check_writable(p)
        if mpath.is_file():
            try:
                manifest = json.loads(mpath.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as e:
                raise MvcapInputError(
                    f"{mpath}: unreadable run manifest ({e}); move the folder aside or choose another -o"
                ) from None
            fv = manifest.get("format_version")
            if fv != FORMAT_VERSION:
                raise MvcapInputError(
                    f"{mpath}: written by an incompatible mvcap (run format {fv}, expected {FORMAT_VERSION}); "
                    "nothing was changed; choose another -o for a new run"
                )
            return cls(p, manifest)
        if p.is_dir() and any(p.iterdir()):
            raise MvcapInputError(
                f"{p}: folder is not empty and holds no {MANIFEST} (expected a new or an earlier mvcap run folder); nothing was changed"
            )
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise MvcapInputError(f"{p}: cannot create the run folder ({e.strerror or e}); choose another -o") from None
        _check_writable(p)
        manifest = {
            "format_version": FORMAT_VERSION,
            "created": _now(),
            "mvcap_version": mvcap.__version__,
            "versions": dependency_versions(),
            "platform": platform.platform(),
            "inputs": {},
            "config": {},
            "stages": {},
        }
        run = cls(p, manifest)
        run.save()
        return run

    @classmethod
    def open_finished(cls, path: str | Path, *stages: str) -> "RunDir":
        """An existing run whose ``stages`` are done (for the commands that read a finished run:
        export, render, opensim); one message for a folder that is not a run, one for an unfinished one."""
        p = Path(path)
        if not (p / MANIFEST).is_file():
            raise MvcapInputError(
                f"{p}: not an mvcap run folder (no {MANIFEST}); expected the -o folder of 'mvcap run'"
            )
        run = cls.open(p)
        run.require(*stages)
        return run

    # --- manifest -------------------------------------------------------------------
    def save(self) -> None:
        atomic_write_json(self.inside(MANIFEST), self.manifest)

    def file(self, name: str | Path) -> Path:
        """The path of ``name`` (relative) in the run folder, checked by :meth:`inside` (every read and write
        of a run's files goes through here)."""
        return self.inside(name)

    def inside(self, name: str | Path) -> Path:
        """``name`` (a path relative to the run folder) as a path in it, once checked that neither it nor any
        folder on the way to it is a symbolic link and that it resolves inside the run folder: mvcap never
        writes, or removes, through a link out of a run folder (a ``meshes/`` linked to another trial's).
        Raises MvcapInputError naming the path (the CLI's exit 2) before anything is written there."""
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts:
            raise MvcapInputError(
                f"{str(rel)[:200]}: not a path inside the run folder {self.path} (expected a relative path without '..')"
            )
        p = self.path
        for part in rel.parts:
            p = p / part
            if p.is_symlink():
                try:
                    target = f" (to {os.readlink(p)})"
                except OSError:
                    target = ""
                raise MvcapInputError(
                    f"{p}: is a symbolic link{target}; mvcap writes and removes files only inside the run folder {self.path} and never "
                    "through a link out of it; nothing was written there. Replace the link with a folder of its own, or choose another -o"
                )
        root = self.path.resolve()
        resolved = p.resolve()
        if resolved != root and root not in resolved.parents:
            raise MvcapInputError(
                f"{p}: resolves to {resolved}, outside the run folder {root}; nothing was written there. Choose another -o"
            )
        return p

    def check_inside(self, names) -> None:
        """:meth:`inside` for each of ``names`` (what a run will write), before the first stage writes anything."""
        for name in names:
            self.inside(name)

    def fingerprint(self, role: str, path: str | Path) -> dict:
        """Record an input file (path, size, sha256) under ``role``; the hash is
        reused while size and mtime are unchanged."""
        p = Path(path).resolve()
        st = p.stat()
        old = self.manifest["inputs"].get(role)
        if (
            old
            and old.get("path") == str(p)
            and old.get("size") == st.st_size
            and old.get("mtime_ns") == st.st_mtime_ns
        ):
            return old
        rec = {"path": str(p), "size": st.st_size, "mtime_ns": st.st_mtime_ns, "sha256": sha256_file(p)}
        self.manifest["inputs"][role] = rec
        return rec

    def record_config(self, config: dict) -> None:
        """run.json ``config``: the resolved run config, in a ``--config`` file's layout
        (:meth:`mvcap.run.config.RunConfig.to_mapping`); written with the next :meth:`save`. The flat ``settings``
        twin that runs before issue 27 wrote beside it is dropped."""
        self.manifest.pop("settings", None)
        self.manifest["config"] = config

    def record_calibration(self, calibration: dict) -> None:
        """run.json ``calibration``: the cameras as loaded (:meth:`mvcap.calib.camera.Rig.to_record`)."""
        self.manifest["calibration"] = calibration

    def record_trial(self, trial: dict[str, str], keypoints: dict | None = None) -> None:
        """run.json ``trial`` (each input's sha256 by role, and ``units`` when given: what a later run into this
        folder must match) and, with imported keypoints, their folder's record among the ``inputs``."""
        if keypoints is not None:
            self.manifest["inputs"]["keypoints"] = keypoints
        self.manifest["trial"] = trial

    def recorded_trial(self) -> dict | None:
        """The trial this folder's run recorded (:meth:`record_trial`); None when its inputs stage never ran."""
        trial = self.manifest.get("trial")
        return trial if self.manifest["stages"].get("inputs") and isinstance(trial, dict) else None

    def record_warnings(self, warnings: list[str]) -> None:
        """run.json ``warnings``: the inputs' warnings (the stages keep their own in their records)."""
        self.manifest["warnings"] = warnings

    @property
    def created(self) -> str | None:
        """When the run folder was made (run.json ``created``, ISO 8601 UTC)."""
        return self.manifest.get("created")

    def body_model_path(self) -> str | None:
        """The body model file the run's fit used, as given (None: $MVCAP_BODY_MODEL or the embedded one)."""
        return config_value(self.manifest, "fit", "body_model")

    def people_folders(self) -> dict[int, Path] | None:
        """{person id: its run folder} of a ``--person all`` run (run.json ``people.written``), None for a
        run of one person (a later run with another ``--person`` makes the folder that again)."""
        record = people_record(self.manifest)
        if record is None:
            return None
        return {int(pid): self.path / PEOPLE_DIR / str(pid) for pid in record.get("written", [])}

    def require_one_person(self, command: str) -> None:
        """Refuse a ``--person all`` run's root for a command that reads one person's result, naming the people's folders."""
        folders = self.people_folders()
        if folders is not None:
            listing = ", ".join(str(p) for p in folders.values()) or "none was written"
            raise MvcapInputError(
                f"{self.path}: a 'mvcap run --person all' run holds one result per person; give one person's folder to '{command}' ({listing})"
            )

    def record_people(self, record: dict) -> None:
        """run.json ``people`` of a ``--person all`` run ({"written": [ids], "failed": {id: error}, "folders": {id: folder}}), saved."""
        self.manifest["people"] = record
        self.save()

    def forget_people(self) -> bool:
        """Remove run.json ``people`` (saved); False when there was none."""
        if "people" not in self.manifest:
            return False
        del self.manifest["people"]
        self.save()
        return True

    def seed_from(self, root: "RunDir", stages: tuple[str, ...], person: dict, config: dict) -> None:
        """A ``--person all`` person's run: ``root``'s inputs, trial, calibration and warnings, the person's
        ``config`` (as for :meth:`record_config`), the ``person`` record, and ``root``'s ``stages`` records (those
        it has), copied into this run.json (written with the next :meth:`save`)."""
        for k in ("inputs", "trial", "calibration", "warnings"):
            self.manifest[k] = copy.deepcopy(root.manifest.get(k))
        self.record_config(config)
        self.manifest["person"] = person
        for st in stages:
            if st in root.manifest["stages"]:
                self.manifest["stages"][st] = copy.deepcopy(root.manifest["stages"][st])

    # --- exports --------------------------------------------------------------------
    def record_export(self, name: str, fit_key: str) -> None:
        """Note in run.json that export ``name`` (a file or folder in the run) was made from the fit of that cache key."""
        self.manifest.setdefault("exports", {})[name] = {"fit_key": fit_key}
        self.save()

    def export_names(self) -> list[str]:
        """The exports run.json records (:meth:`record_export`), by name."""
        return list(self.manifest.get("exports", {}))

    def remove_stale_exports(self, fit_key: str, names, keep: list[str]) -> list[str]:
        """Remove the export files among ``names`` that were not made from the current fit (other than ``keep``;
        smpl.npz, the fit's own output, is never removed).

        An export is current when run.json records it as made from this fit (by
        ``mvcap run`` or ``mvcap export``); one with no record is stale. Returns the names removed.
        """
        made = self.manifest.get("exports", {})
        removed = []
        for name in names:
            path = self.file(name)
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
            self.manifest["exports"] = made
            self.save()
        return removed

    # --- stages ---------------------------------------------------------------------
    def stage(self, name: str) -> dict:
        """Stage ``name``'s record in run.json (status, key, outputs, the facts it stored); {} when it never ran."""
        return self.manifest["stages"].get(name, {})

    def set_stage(self, name: str, record: dict) -> None:
        """Stage ``name``'s record, as given (written with the next :meth:`save`)."""
        self.manifest["stages"][name] = record

    def statuses(self, names: tuple[str, ...] | None = None) -> dict[str, str]:
        """{stage: status} of the stages run.json records, in their order (only ``names`` when given)."""
        return {n: st["status"] for n, st in self.manifest["stages"].items() if names is None or n in names}

    def stage_warnings(self) -> list[str]:
        """Every stage's warnings, in stage order."""
        return [w for st in self.manifest["stages"].values() for w in st.get("warnings", []) if isinstance(w, str)]

    def add_warning(self, name: str, warning: str) -> None:
        """Append ``warning`` to finished stage ``name``'s warnings, saved."""
        self.manifest["stages"][name].setdefault("warnings", []).append(warning)
        self.save()

    def forget(self, names: tuple[str, ...], exports: bool = False) -> list[str]:
        """Remove the records of stages ``names`` (and, with ``exports``, run.json's ``exports``), saved when one
        was there; returns the stages whose records were removed. Their files are the caller's."""
        gone = [st for st in names if st in self.manifest["stages"]]
        for st in gone:
            del self.manifest["stages"][st]
        had = exports and self.manifest.pop("exports", None) is not None
        if gone or had:
            self.save()
        return gone

    def stage_key(self, name: str) -> str | None:
        st = self.manifest["stages"].get(name)
        return st.get("key") if st else None

    def is_fresh(self, name: str, key: str, outputs: list[str]) -> bool:
        """True when stage ``name`` finished with this key and its outputs exist."""
        st = self.manifest["stages"].get(name)
        return bool(
            st and st.get("status") == "done" and st.get("key") == key and all(self.inside(o).exists() for o in outputs)
        )

    def reuse(self, name: str, key: str, outputs: list[str], log) -> bool:
        """True when stage ``name`` is fresh (:meth:`is_fresh`) and every output still loads (:func:`unreadable`), logged
        as reused; a damaged output is noted in ``log`` (a callable taking a line) and the stage is to be done again."""
        if not self.is_fresh(name, key, outputs):
            return False
        for o in outputs:
            damage = unreadable(self.file(o))
            if damage:
                log(f"note: {name}: {o} is damaged ({damage}); doing the stage again")
                return False
        log(f"{name}: unchanged, reusing {', '.join(outputs) or 'earlier result'}")
        return True

    @contextmanager
    def running(self, name: str, key: str, outputs: list[str]) -> Iterator[dict]:
        """Mark stage ``name`` running; on success done (with timing), on error failed.

        Yields a dict the stage may fill with extra facts (counts, warnings)
        that are stored in run.json.
        """
        info: dict = {}
        self.manifest["stages"][name] = {"status": "running", "key": key, "started": _now(), "outputs": outputs}
        self.save()
        t0 = time.perf_counter()
        try:
            yield info
        except BaseException as e:
            self.manifest["stages"][name].update(
                status="failed", error=f"{type(e).__name__}: {e}", seconds=round(time.perf_counter() - t0, 3)
            )
            self.save()
            raise
        self.manifest["stages"][name].update(
            status="done", seconds=round(time.perf_counter() - t0, 3), finished=_now(), **info
        )
        self.save()

    def require(self, *names: str) -> None:
        """Raise unless each stage is done (for commands that read a finished run)."""
        for n in names:
            st = self.manifest["stages"].get(n)
            if not st or st.get("status") != "done":
                state = st.get("status") if st else "missing"
                raise MvcapInputError(
                    f"{self.path}: stage '{n}' is {state} (expected a finished run; re-run 'mvcap run')"
                )


def unreadable(path: Path) -> str | None:
    """Why a stage output no longer loads (None: it reads): a damaged .npz or .json."""
    import numpy as np  # function-level: the CLI imports this module for its help, which loads no numpy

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


def config_value(manifest: dict, *keys: str):
    """A setting from a run.json's ``config`` record (``config_value(m, "fit", "body_model")``); None when absent."""
    value = manifest.get("config")
    for key in keys:
        value = value.get(key) if isinstance(value, dict) else None
    return value


def people_record(manifest: dict) -> dict | None:
    """A run.json's ``people`` record ({"written": [ids], "failed": {id: error}, ...}) when it is a ``--person all``
    run's, else None (a run of one person, or an earlier ``all`` record left by a later run of one)."""
    if config_value(manifest, "person") != PERSON_ALL:
        return None
    return manifest.get("people")


def is_person_id(text: str) -> bool:
    """Whether ``text`` is a person's id: ASCII digits only (``str.isdigit`` also takes "²" and other digits)."""
    return bool(text) and text.isascii() and text.isdigit()


def is_person_choice(person: str) -> bool:
    """Whether ``person`` (lower case) is a ``--person`` value: auto, all or a person's id (a whole number in ASCII digits)."""
    return person in ("auto", PERSON_ALL) or is_person_id(person)


def _check_writable(folder: Path) -> None:
    """Refuse a run folder mvcap cannot write into (read-only, no permission), before any stage runs."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".mvcap-write-test-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise MvcapInputError(
            f"{folder}: the run folder is not writable ({e.strerror or e}); nothing was changed. "
            "Choose another -o, or make the folder writable"
        ) from None


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")
