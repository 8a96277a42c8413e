"""``mvcap batch`` without the CLI: check the output folder, send the trials to an executor, report each result, summarise.

The output folder holds only finished run folders (``OUT/<id>/``), the summary files, ``.partial/``
(attempts in progress, and failed ones kept for inspection and resumption) and, while a batch runs,
its lock file ``.mvcap-batch.lock`` (:mod:`mvcap.batch.lock`: one batch at a time).
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from mvcap.batch.executors import JobQueueSettings
from mvcap.batch.lock import batch_lock
from mvcap.batch.study import Trial
from mvcap.batch.summary import SUMMARY_FILES, summary_rows, trial_counts, write_summary
from mvcap.batch.trial import PARTIAL, BatchSettings, attempts_of, is_finished, trial_config
from mvcap.errors import MvcapInputError
from mvcap.io.rundir import MANIFEST


@dataclass(frozen=True)
class Executor:
    """Where the trials run: ``workers`` local processes (default), the Dask ``scheduler`` at an address, or a job ``queue``."""

    workers: int = 1
    scheduler: str | None = None
    queue: JobQueueSettings | None = None

    def describe(self) -> str:
        if self.scheduler:
            return f"dask scheduler {self.scheduler}"
        if self.queue:
            return f"{self.queue.kind}: {self.queue.jobs} job(s) of {self.queue.cores} cores"
        return f"{self.workers} local worker(s)"


def _summary_temp(name: str) -> bool:
    """A summary file being written (or left half-written by a crash): :func:`mvcap.io.atomic.atomic_path`'s ``.study.csv.XXXX.csv.part``."""
    return name.endswith(".part") and any(name.startswith(f".{f}.") for f in SUMMARY_FILES)


def check_out_folder(out: Path) -> None:
    """Refuse an output folder that holds anything but run folders, the summary files (and their temporary files),
    ``.partial/`` and mvcap's ``.mvcap-*`` files (nothing is changed)."""
    if out.exists() and not out.is_dir():
        raise MvcapInputError(f"{out}: exists and is not a folder (expected the study's output folder, -o)")
    if not out.is_dir():
        return
    strangers = [
        p.name
        for p in sorted(out.iterdir())
        if not (
            p.name in SUMMARY_FILES
            or _summary_temp(p.name)
            or p.name == PARTIAL
            or p.name.startswith(".mvcap-")
            or (p.is_dir() and (p / MANIFEST).is_file())
        )
    ]
    if strangers:
        shown = ", ".join(strangers[:5]) + (" ..." if len(strangers) > 5 else "")
        raise MvcapInputError(
            f"{out}: holds files that are neither run folders nor a study's summary ({shown}); nothing was changed. "
            "Choose another -o (an empty or new folder, or an earlier batch's output)"
        )


def resume_points(out: Path, trials: list[Trial]) -> dict[str, Path]:
    """For each trial with attempts left in ``.partial/`` by an interrupted batch: the newest one that holds a run."""
    points = {}
    for t in trials:
        found = [p for p in attempts_of(out, t.id) if (p / MANIFEST).is_file()]
        if found:
            points[t.id] = found[-1]
    return points


def clean_partial(out: Path, results: list[dict]) -> None:
    """Remove the attempts of finished trials (left by killed workers) and all but the newest of failed ones; then an empty ``.partial/``."""
    for r in results:
        attempts = attempts_of(out, r["trial"])
        keep = attempts[-1:] if r["status"] == "failed" else []
        for a in attempts:
            if a not in keep:
                shutil.rmtree(a, ignore_errors=True)
    work = out / PARTIAL
    if work.is_dir() and not any(work.iterdir()):
        work.rmdir()


def run_batch(
    study: str, trials: list[Trial], settings: BatchSettings, executor: Executor, log: Callable[[str], None], progress
) -> dict:
    """Run every trial, logging one line per trial, then write the summary. Returns the summary record
    (``failed``: the ids of the failed trials). ``progress(description, total, unit)`` as in :mod:`mvcap.cli.common`.

    The output folder is locked for the whole batch (:func:`mvcap.batch.lock.batch_lock`): a second batch into
    it is refused (MvcapInputError) before it reads or changes anything there. A job queue is checked first
    (:func:`mvcap.batch.executors.check_job_queue`: its interface, SLURM's controller and partition)."""
    from mvcap.batch.executors import check_job_queue

    if executor.queue is not None:
        check_job_queue(executor.queue)
    out = settings.out
    check_out_folder(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MvcapInputError(
            f"{out}: cannot make the study's output folder ({e.strerror or e}); choose another -o"
        ) from None
    with batch_lock(out):
        return _run_locked(study, trials, settings, executor, log, progress)


def _run_locked(
    study: str, trials: list[Trial], settings: BatchSettings, executor: Executor, log: Callable[[str], None], progress
) -> dict:
    """:func:`run_batch` once the output folder is locked."""
    from mvcap.batch import executors as ex

    out = settings.out
    for p in out.iterdir():  # a summary file half-written by a batch that crashed (no other batch writes one now)
        if _summary_temp(p.name) and p.is_file():
            p.unlink()
    resume = resume_points(out, trials)
    if resume:
        log(f"resuming {len(resume)} interrupted trial(s): {', '.join(sorted(resume))}")
    log(f"batch: {len(trials)} trial(s) on {executor.describe()}, into {out}")
    results: dict[str, dict] = {}
    t0 = time.perf_counter()
    with progress("trials", len(trials), "trials") as bar:

        def on_result(r: dict) -> None:
            results[r["trial"]] = r
            log(f"[{len(results)}/{len(trials)}] {r['trial']}: {_status_line(r)}")
            bar.advance(1)

        todo = []
        for t in trials:  # finished trials are found here, so that a finished study starts no worker
            final = out / t.id
            if not settings.force and is_finished(final, trial_config(t, settings, final, None)):
                on_result({"trial": t.id, "status": "skipped", "seconds": 0.0})
            else:
                todo.append(t)
        if todo and executor.scheduler:
            client = ex.connect(executor.scheduler)
            try:
                n = ex.check_shared_filesystem(client, todo, out)
                log(f"dask: {n} worker(s) see the inputs and {out}")
                ex.run_dask(client, todo, settings, resume, on_result)
            finally:
                client.close()
        elif todo and executor.queue:
            ex.run_jobqueue(executor.queue, todo, settings, resume, on_result, log)
        elif todo:
            ex.run_local(todo, settings, executor.workers, resume, on_result)
    wall = time.perf_counter() - t0
    ordered = [results[t.id] for t in trials if t.id in results]
    clean_partial(out, ordered)
    rows = summary_rows(out, ordered)
    paths = write_summary(out, study, rows, {"executor": executor.describe(), "wall_s": round(wall, 3)})
    failed = list(dict.fromkeys(r["trial"] for r in rows if r["status"] == "failed"))
    return {
        "out": str(out),
        "wall_s": round(wall, 3),
        "summary": [str(p) for p in paths],
        "trials": rows,
        "failed": failed,
        "counts": trial_counts(rows),
    }


def _status_line(r: dict) -> str:
    if r["status"] == "failed":
        return f"FAILED: {r.get('error')}"
    if r["status"] == "skipped":
        return "finished earlier, skipped"
    return f"done in {r['seconds']:.1f} s" + (
        " (another worker finished it first)" if r.get("placed") == "duplicate" else ""
    )
