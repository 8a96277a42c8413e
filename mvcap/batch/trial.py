"""One trial of a batch, on a worker: the same :func:`mvcap.run.pipeline.run_pipeline` as ``mvcap run``.

A trial's run folder ``OUT/<id>/`` only ever holds a finished run. The work happens in a fresh
attempt folder ``OUT/.partial/<id>.XXXXXXXX/``; when the pipeline has finished there, the folder
is renamed into place (one ``rename``: a reader sees the old run or the new one, never a mix).
Two workers that both ran a trial (a worker presumed dead that was not) cannot both win: the
second rename fails on the first one's folder, and the second attempt is discarded.

- A trial whose run folder is finished (every stage done, as :meth:`RunDir.require` checks) with
  the same settings (run.json's ``config`` record) and unchanged inputs is skipped.
- An interrupted trial (an attempt folder left by a killed worker or a Ctrl-C) is resumed: its
  files are copied into the new attempt, and the pipeline's stage cache redoes only the stages
  that had not finished.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from mvcap.batch.study import Trial
from mvcap.errors import MvcapInputError
from mvcap.io.atomic import _UMASK, atomic_write_text
from mvcap.io.rundir import MANIFEST, RunDir, sha256_file
from mvcap.io.rundir import STAGES
from mvcap.io.threads import limit_threads
from mvcap.run.keys import folder_sha256
from mvcap.run.pipeline import run_pipeline
from mvcap.run.config import RunConfig

#: the folder of attempts in progress (and of failed ones, kept for inspection and resumption)
PARTIAL = ".partial"
#: the pipeline's log of a trial, in its run folder
LOG = "mvcap.log"


@dataclass(frozen=True)
class BatchSettings:
    """What the trials of a batch share.

    out: the study's output folder (absolute); each trial goes to ``out/<id>/``.
    base: the ``mvcap run`` settings of every trial, in a ``--config`` file's layout (``mvcap batch``'s
      ``--config`` file, with its options and ``SECTION.KEY=VALUE`` overrides over it; paths absolute); a
      trial's own cells go over them (:func:`trial_config`).
    threads: torch and detector threads per trial (None: the cores this worker may use divided by
      the trials it runs at once, :func:`threads_here`).
    force: redo every trial and every stage.
    """

    out: Path
    base: dict = field(default_factory=dict)
    threads: int | None = None
    force: bool = False


def merged(base: dict, over: dict) -> dict:
    """``over``'s keys over ``base``'s (a new mapping), section by section (``sync``, ``fit``, ...)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for key, value in over.items():
        out[key] = {**out[key], **value} if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def trial_config(trial: Trial, settings: BatchSettings, out: Path, threads: int | None) -> RunConfig:
    """The :class:`RunConfig` of ``mvcap run`` for this trial, writing into ``out``: :meth:`RunConfig.from_mapping`
    of the batch's settings with the trial's own over them (its inputs, its manifest cells). A bad setting raises
    MvcapInputError naming the trial's manifest line or folder."""
    data = merged(settings.base, {**trial.settings(), "out": str(out)})
    cfg = RunConfig.from_mapping(data, trial.source or trial.id)
    return replace(cfg, force=settings.force, detect=replace(cfg.detect, num_threads=threads))


def available_cores() -> int:
    """The cores this process may run on (SLURM and cgroups restrict the affinity)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def threads_here() -> int:
    """Threads for one trial on this worker: its cores divided by the trials a Dask worker runs at once."""
    slots = 1
    try:
        from distributed import get_worker

        slots = max(1, get_worker().state.nthreads)
    except (ImportError, ValueError):  # no distributed, or not inside a Dask worker
        pass
    return max(1, available_cores() // slots)


def invisible(paths: list[Path]) -> list[Path]:
    """The paths this machine cannot see (for a worker without the shared filesystem)."""
    return [p for p in paths if not os.path.exists(p)]


def _check_visible(trial: Trial, out: Path) -> None:
    """Raise MvcapInputError, naming this worker and the first paths at fault, unless this machine sees the
    trial's inputs and the study's output folder ``out`` (a worker without the shared filesystem)."""
    hidden = invisible([*trial.input_paths(), out])
    if hidden:
        raise MvcapInputError(
            f"worker {socket.gethostname()} cannot see {', '.join(map(str, hidden[:3]))}{' ...' if len(hidden) > 3 else ''}: every worker "
            "needs the study's inputs and the output folder at the same paths (a shared filesystem)"
        )


def _normalised(config: dict | None) -> dict | None:
    """A run's settings as run.json's ``config`` record holds them (:meth:`RunConfig.to_mapping`), without what
    changes no result: the run folder (a trial runs in an attempt folder, then moves) and the thread count."""
    if config is None:
        return None
    s = json.loads(json.dumps(config, default=str))
    s.pop("out", None)
    s.get("detect", {}).pop("num_threads", None)
    return s


def _input_stats(cfg: RunConfig) -> set[tuple[str, int, int]]:
    out = set()
    for p in [cfg.calib, *cfg.videos]:
        st = Path(p).resolve().stat()
        out.add((str(Path(p).resolve()), st.st_size, st.st_mtime_ns))
    return out


def stages_of(run: RunDir) -> tuple[str, ...]:
    """The stages a finished run of this kind has: all of :data:`STAGES`, less sync for imported keypoints
    (their detect stage writes sync.npz)."""
    imported = run.manifest["stages"].get("detect", {}).get("source") == "imported"
    return tuple(s for s in STAGES if not (imported and s == "sync"))


def require_finished(run: RunDir) -> None:
    """Raise unless ``run`` is a finished run: every stage done (:meth:`RunDir.require`); for a ``--person all``
    run, the root's detection and every person's folder that it lists as written."""
    folders = run.people_folders()
    if folders is None:
        run.require(*stages_of(run))
        return
    run.require(*(s for s in stages_of(run) if STAGES.index(s) <= STAGES.index("detect")))
    if not folders:
        raise MvcapInputError(f"{run.path}: --person all: no person's folder was written")
    for folder in folders.values():
        person = RunDir.open_finished(folder)
        person.require(*stages_of(person))


def is_finished(folder: Path, cfg: RunConfig) -> bool:
    """True when ``folder`` holds a finished run of this trial (:func:`require_finished`) with the same settings,
    the calibration and videos unchanged (path, size, mtime) and the keypoint folder unchanged (path and
    :func:`mvcap.run.keys.folder_sha256`, the fingerprint the run's cache keys use)."""
    if not (folder / MANIFEST).is_file():
        return False
    try:
        run = RunDir.open(folder)
        require_finished(run)
    except MvcapInputError:
        return False
    m = run.manifest
    if _normalised(m.get("config")) != _normalised(cfg.to_mapping()):
        return False
    recorded = {
        (r.get("path"), r.get("size"), r.get("mtime_ns"))
        for role, r in m.get("inputs", {}).items()
        if role == "calibration" or role.startswith("video:")
    }
    try:
        return recorded == _input_stats(cfg) and _keypoints_record(m) == _keypoints_print(cfg)
    except OSError:
        return False


def same_inputs(folder: Path, cfg: RunConfig) -> bool:
    """True when the run in ``folder`` (finished or not) was made from the trial's inputs as they are now, by content
    as the pipeline compares them: the calibration's and videos' sha256 (a file with the recorded path, size and
    mtime keeps its recorded sha256; any other is hashed) and the keypoint folder's :func:`folder_sha256`. A run of
    other inputs cannot seed a new attempt: the pipeline refuses to run into it."""
    try:
        m = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        recorded = [r for role, r in m.get("inputs", {}).items() if role == "calibration" or role.startswith("video:")]
        by_path = {r.get("path"): r for r in recorded}
        now = []
        for p in (Path(x).resolve() for x in [cfg.calib, *cfg.videos]):
            r, st = by_path.get(str(p), {}), p.stat()
            same_file = (r.get("size"), r.get("mtime_ns")) == (st.st_size, st.st_mtime_ns)
            now.append(r["sha256"] if same_file else sha256_file(p))
        if sorted(now) != sorted(str(r.get("sha256")) for r in recorded):
            return False
        kp_then, kp_now = _keypoints_record(m), _keypoints_print(cfg)
        return (kp_then is None) == (kp_now is None) and (kp_now is None or kp_then[1] == kp_now[1])
    except (OSError, ValueError, KeyError, AttributeError):  # no readable run.json, an input gone: nothing to reuse
        return False


def _keypoints_record(manifest: dict) -> tuple[str, str] | None:
    """(path, sha256) of the keypoint folder a run recorded (run.json ``inputs.keypoints``), None for a run of videos."""
    r = manifest.get("inputs", {}).get("keypoints")
    return (r.get("path"), r.get("sha256")) if isinstance(r, dict) else None


def _keypoints_print(cfg: RunConfig) -> tuple[str, str] | None:
    """(path, sha256) of the trial's keypoint folder now, as the pipeline records it; None without one."""
    if cfg.keypoints is None:
        return None
    kp = Path(cfg.keypoints)
    return str(kp.resolve()), folder_sha256(kp)


def attempts_of(out: Path, trial_id: str) -> list[Path]:
    """The attempt folders of a trial under ``out/.partial``, oldest first."""
    work = out / PARTIAL
    if not work.is_dir():
        return []
    found = [p for p in work.iterdir() if p.is_dir() and p.name.rsplit(".", 1)[0] == trial_id]
    return sorted(found, key=lambda p: p.stat().st_mtime_ns)


def _copy_run(seed: Path, attempt: Path) -> None:
    """Copy a run folder's finished files into a fresh attempt (temporary ``.part`` files are left behind)."""
    shutil.copytree(seed, attempt, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.part"), symlinks=True)


def _resume(attempt: Path, resume_from: Path | None, final: Path, cfg: RunConfig, trial_id: str) -> list[str]:
    """Seed the fresh ``attempt`` folder with the run it resumes: ``resume_from`` (an interrupted attempt) when it
    is there, else the trial's earlier run in ``final``; its files are copied when its inputs are still those of
    ``cfg`` (the stage cache then redoes only the stages that had not finished). Returns the notes for the
    trial's log: when the inputs changed since, every stage runs again and the new run replaces the old one
    (:func:`_place`)."""
    seed = resume_from if resume_from is not None and resume_from.is_dir() else (final if final.is_dir() else None)
    if seed is None:
        return []
    if same_inputs(seed, cfg):
        _copy_run(seed, attempt)
        return []
    return [f"note: the inputs of trial {trial_id!r} changed since the run in {seed}; running every stage again"]


def _place(attempt: Path, final: Path, cfg: RunConfig) -> str:
    """Rename the finished attempt into ``final``; returns "done", or "duplicate" when another worker got there first."""
    if final.exists():  # an older run of this trial (other settings or inputs): swap it out, then remove it
        old = attempt.with_name(f"{attempt.name}.replaced")
        os.rename(final, old)
        os.rename(attempt, final)
        shutil.rmtree(old, ignore_errors=True)
        return "done"
    try:
        os.rename(attempt, final)
    except OSError:
        if is_finished(final, replace(cfg, out=final)):
            shutil.rmtree(attempt, ignore_errors=True)
            return "duplicate"
        raise
    return "done"


def slurm_job() -> dict[str, str]:
    """{"slurm_job_id", "slurm_node"} of the SLURM job this process runs in (its environment), {} outside one."""
    job = os.environ.get("SLURM_JOB_ID")
    if not job:
        return {}
    return {"slurm_job_id": job, "slurm_node": os.environ.get("SLURMD_NODENAME") or socket.gethostname()}


def run_trial(
    trial: Trial, settings: BatchSettings, threads: int | None = None, resume_from: Path | None = None
) -> dict:
    """Run one trial into ``settings.out/<id>/`` (the task a worker runs); never raises for a failing trial.

    threads: torch and detector threads (None: ``settings.threads``, else :func:`threads_here`).
    resume_from: an attempt folder left by an interrupted run of this trial, to resume from.
    Returns {"trial", "status" ("done", "skipped" or "failed"), "seconds" (this task's wall time),
    "error" (failed), "partial" (the attempt folder kept for a failed trial), "host", "pid", "threads",
    "started", "finished" (Unix times, s), and in a SLURM job "slurm_job_id" and "slurm_node" (its
    SLURM_JOB_ID and SLURMD_NODENAME)}.
    """
    t0 = time.perf_counter()
    threads = threads or settings.threads or threads_here()
    row = {
        "trial": trial.id,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "threads": threads,
        "started": time.time(),
        **slurm_job(),
    }
    attempt = None
    lines: list[str] = []  # the pipeline's log of this trial, kept in its run folder as mvcap.log
    try:
        out = settings.out
        _check_visible(trial, out)
        final = out / trial.id
        cfg = trial_config(trial, settings, final, threads)
        if not settings.force and is_finished(final, cfg):
            return {**row, "status": "skipped", "seconds": round(time.perf_counter() - t0, 3), "finished": time.time()}
        if final.exists() and not (final / MANIFEST).is_file():
            raise MvcapInputError(
                f"{final}: exists and is not a run folder; move it aside (the trial {trial.id!r} is written there)"
            )
        (out / PARTIAL).mkdir(exist_ok=True)
        attempt = Path(tempfile.mkdtemp(prefix=f"{trial.id}.", dir=out / PARTIAL))
        os.chmod(attempt, 0o777 & ~_UMASK)  # mkdtemp makes 0700; a run folder gets the usual permissions
        if not settings.force:
            lines += _resume(attempt, resume_from, final, cfg, trial.id)
        limit_threads(threads)
        run_pipeline(replace(cfg, out=attempt), lines.append)
        atomic_write_text(attempt / LOG, "\n".join(lines) + "\n")
        status = _place(attempt, final, cfg)
        attempt = None
        if resume_from is not None and resume_from.is_dir():
            shutil.rmtree(resume_from, ignore_errors=True)
        return {
            **row,
            "status": "done",
            "placed": status,
            "seconds": round(time.perf_counter() - t0, 3),
            "finished": time.time(),
        }
    except MvcapInputError as e:
        error = str(e)
    except Exception as e:  # noqa: BLE001 - a trial's internal error is recorded; the other trials carry on
        error = f"internal error: {type(e).__name__}: {e}"
    if attempt is not None and not (attempt / MANIFEST).is_file():  # refused before any stage ran: nothing to keep
        shutil.rmtree(attempt, ignore_errors=True)
        attempt = None
    if attempt is not None:
        atomic_write_text(attempt / LOG, "\n".join([*lines, f"error: {error}"]) + "\n")
    if attempt is not None and resume_from is not None and resume_from.is_dir() and resume_from != attempt:
        shutil.rmtree(resume_from, ignore_errors=True)  # the new attempt holds everything the old one had
    return {
        **row,
        "status": "failed",
        "error": error,
        "partial": str(attempt) if attempt else None,
        "seconds": round(time.perf_counter() - t0, 3),
        "finished": time.time(),
    }
