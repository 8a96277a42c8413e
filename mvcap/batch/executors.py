"""Where the trials run: a local process pool, an existing Dask cluster, or SLURM/PBS/LSF jobs.

Every executor runs :func:`mvcap.batch.trial.run_trial` once per trial and hands each result to
``on_result`` as it arrives. Dask (``distributed``, ``dask-jobqueue``) is imported only here and
only for ``--scheduler`` and the job queues: ``pip install 'mvcap[cluster]'``.
"""

from __future__ import annotations

import os
import re
import sys
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from mvcap.batch.study import Trial
from mvcap.batch.trial import BatchSettings, available_cores, run_trial
from mvcap.errors import MvcapInputError

OnResult = Callable[[dict], None]
_CLUSTER_HINT = "pip install 'mvcap[cluster]' (Dask distributed and dask-jobqueue)"
JOB_QUEUES = ("slurm", "pbs", "lsf")


def _failed(trial: Trial, error: str) -> dict:
    return {"trial": trial.id, "status": "failed", "error": error, "seconds": None}


def _init_worker(threads: int) -> None:
    """Process-pool initialiser: cap the thread pools before torch and OpenCV start theirs, and (Linux) end
    with the batch: a batch stopped by SIGTERM or SIGKILL (scancel, a job's time limit) leaves no worker running."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = str(threads)
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def run_local(
    trials: list[Trial], settings: BatchSettings, workers: int, resume: dict[str, Path], on_result: OnResult
) -> None:
    """Run the trials on ``workers`` local processes, each with cores // workers threads (or ``settings.threads``).

    A worker process that dies (killed, out of memory) fails the trials it had not returned,
    with that reason; the next batch resumes them.
    """
    import multiprocessing

    threads = settings.threads or max(1, available_cores() // workers)
    ctx = multiprocessing.get_context("spawn")  # torch and the decoders' threads do not survive fork
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker, initargs=(threads,)) as pool:
        futures = {pool.submit(run_trial, t, settings, threads, resume.get(t.id)): t for t in trials}
        try:
            for f in as_completed(futures):
                try:
                    result = f.result()
                except BrokenProcessPool:
                    result = _failed(
                        futures[f],
                        "a worker process died (killed or out of memory) while this trial ran or waited; run the batch again to resume it",
                    )
                on_result(result)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise MvcapInputError(f"--scheduler and the job queues need Dask: {_CLUSTER_HINT}") from None
    return distributed


#: a Dask scheduler's address: [PROTOCOL://]HOST:PORT, HOST a name, an IPv4 address or [an IPv6 one]
_ADDRESS = re.compile(r"(?:(tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9.-]*):(\d{1,5})")
_ADDRESS_FORM = "tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786 (the address 'dask scheduler' prints; tls://, ws://, wss:// and ucx:// too)"


def check_scheduler_address(address: str) -> None:
    """Raise MvcapInputError naming ``--scheduler`` unless ``address`` has the form of a Dask scheduler's address
    (checked before any trial runs, without Dask)."""
    m = _ADDRESS.fullmatch(address.strip())
    if m is None or not 0 < int(m.group(3)) < 65536:
        shown = address if len(address) <= 60 else address[:57] + "..."
        raise MvcapInputError(f"--scheduler {shown!r}: not a Dask scheduler address; expected {_ADDRESS_FORM}")


def connect(address: str, timeout_s: float = 20.0):
    """A Dask client of the scheduler at ``address`` (tcp://HOST:8786); MvcapInputError when it cannot be reached."""
    distributed = _import_distributed()
    try:
        return distributed.Client(address, timeout=timeout_s)
    except ValueError as e:  # an address Dask cannot parse, though it has the form check_scheduler_address admits
        raise MvcapInputError(f"--scheduler {address}: {e}; expected {_ADDRESS_FORM}") from None
    except (OSError, TimeoutError) as e:
        raise MvcapInputError(
            f"--scheduler {address}: cannot reach the Dask scheduler ({type(e).__name__}: {e}); start one with 'dask scheduler' "
            "and its workers with 'dask worker ADDRESS'"
        ) from None


def _visible_here(paths: list[str], probe: str, token: str, out: str) -> dict:
    """Run on every worker: which inputs it cannot see, whether it reads the client's probe file and can write the output folder."""
    import socket
    import tempfile

    import mvcap

    report = {
        "host": socket.gethostname(),
        "missing": [p for p in paths if not os.path.exists(p)],
        "mvcap": mvcap.__version__,
    }
    try:
        report["probe"] = Path(probe).read_text(encoding="utf-8") == token
    except OSError:
        report["probe"] = False
    try:
        fd, name = tempfile.mkstemp(prefix=".mvcap-write-test-", dir=out)
        os.close(fd)
        os.unlink(name)
        report["writable"] = True
    except OSError:
        report["writable"] = False
    return report


def check_shared_filesystem(client, trials: list[Trial], out: Path, wait_s: float = 30.0) -> int:
    """Check that every connected worker sees every input path and the output folder (the same files: a probe
    written here must read back there) and runs the same mvcap; returns the number of workers.

    Raises MvcapInputError naming the workers and paths at fault, or when no worker connects within ``wait_s``.
    """
    import mvcap

    try:
        client.wait_for_workers(1, timeout=wait_s)
    except TimeoutError:
        raise MvcapInputError(
            f"no Dask worker connected to the scheduler within {wait_s:g} s (start them with 'dask worker ADDRESS')"
        ) from None
    token = uuid.uuid4().hex
    probe = out / f".mvcap-probe-{token}"
    probe.write_text(token, encoding="utf-8")
    try:
        paths = sorted({str(p) for t in trials for p in t.input_paths()})
        reports = client.run(_visible_here, paths, str(probe), token, str(out))
    finally:
        probe.unlink(missing_ok=True)
    problems = []
    for address, r in sorted(reports.items()):
        who = f"worker {address} ({r['host']})"
        if r["missing"]:
            more = f" and {len(r['missing']) - 3} more" if len(r["missing"]) > 3 else ""
            problems.append(f"{who} cannot see {', '.join(r['missing'][:3])}{more}")
        if not r["probe"]:
            problems.append(
                f"{who} does not see the output folder {out} as this machine does (a file written here did not read back there)"
            )
        elif not r["writable"]:
            problems.append(f"{who} cannot write into the output folder {out}")
        if r["mvcap"] != mvcap.__version__:
            problems.append(
                f"{who} runs mvcap {r['mvcap']}, this machine {mvcap.__version__} (install the same version on every worker)"
            )
    if problems:
        raise MvcapInputError(
            "; ".join(problems)
            + ". Every worker must see the study's inputs and the output folder at the same paths (a shared "
            "filesystem mounted alike everywhere) and run the same mvcap; nothing was run"
        )
    return len(reports)


def run_dask(
    client,
    trials: list[Trial],
    settings: BatchSettings,
    resume: dict[str, Path],
    on_result: OnResult,
    resources: dict | None = None,
) -> None:
    """Submit every trial to the Dask cluster of ``client``; a trial whose worker dies is rerun elsewhere by the
    scheduler (up to its ``allowed-failures``), then recorded as failed.

    resources: Dask resources each trial asks for (the job queues: {"cpu": threads}).
    """
    distributed = _import_distributed()
    batch = uuid.uuid4().hex[:8]
    futures = {}
    for t in trials:
        f = client.submit(
            run_trial,
            t,
            settings,
            settings.threads,
            resume.get(t.id),
            key=f"mvcap-trial-{t.id}-{batch}",
            pure=False,
            resources=resources,
        )
        futures[f.key] = (f, t)
    try:
        for f in distributed.as_completed([f for f, _ in futures.values()]):
            trial = futures[f.key][1]
            try:
                result = f.result()
            except Exception as e:  # noqa: BLE001 - KilledWorker, a lost scheduler: that trial fails, the others carry on
                result = _failed(trial, f"{type(e).__name__}: {e}; run the batch again to resume it")
            on_result(result)
    except KeyboardInterrupt:
        client.cancel([f for f, _ in futures.values()])
        raise


@dataclass(frozen=True)
class JobQueueSettings:
    """One batch job of a job queue (dask-jobqueue): ``cores`` and ``memory`` ("16GB") per job, ``walltime``
    ("02:00:00"), ``queue`` (SLURM partition), ``gpus`` per job, ``jobs`` to start, extra scheduler directives."""

    kind: str = "slurm"
    queue: str | None = None
    cores: int = 4
    memory: str = "16GB"
    walltime: str = "02:00:00"
    gpus: int = 0
    jobs: int = 1
    account: str | None = None
    directives: tuple[str, ...] = ()


def _gpu_directives(kind: str, gpus: int) -> list[str]:
    if gpus <= 0:
        return []
    return {"slurm": [f"--gres=gpu:{gpus}"], "pbs": [f"-l ngpus={gpus}"], "lsf": [f'-gpu "num={gpus}"']}[kind]


def jobqueue_cluster(q: JobQueueSettings, threads: int):
    """The dask-jobqueue cluster (not yet scaled): one worker process per job with ``q.cores`` threads, which runs
    ``q.cores // threads`` trials at once (a "cpu" resource of ``q.cores``, each trial asking for ``threads``)."""
    if q.kind not in JOB_QUEUES:
        raise MvcapInputError(f"unknown job queue {q.kind!r} (expected one of {', '.join(JOB_QUEUES)})")
    if q.cores < threads:
        raise MvcapInputError(f"--cores {q.cores}: fewer than the --threads {threads} one trial uses")
    try:
        import dask_jobqueue
    except ImportError:
        raise MvcapInputError(f"--{q.kind} needs dask-jobqueue: {_CLUSTER_HINT}") from None
    cls = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster, "lsf": dask_jobqueue.LSFCluster}[
        q.kind
    ]
    env = [f"export {v}={threads}" for v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")]
    try:
        return cls(
            queue=q.queue,
            account=q.account,
            cores=q.cores,
            processes=1,
            memory=q.memory,
            walltime=q.walltime,
            job_extra_directives=[*_gpu_directives(q.kind, q.gpus), *q.directives],
            job_script_prologue=env,
            worker_extra_args=["--resources", f"cpu={q.cores}"],
            python=sys.executable,
        )
    except ValueError as e:
        raise MvcapInputError(f"--{q.kind}: {e}") from None


def run_jobqueue(
    q: JobQueueSettings, trials: list[Trial], settings: BatchSettings, resume: dict[str, Path], on_result: OnResult, log
) -> None:
    """Start ``q.jobs`` batch jobs, run the trials on their workers, and stop the jobs at the end."""
    distributed = _import_distributed()
    threads = settings.threads or 1
    cluster = jobqueue_cluster(q, threads)
    try:
        cluster.scale(jobs=q.jobs)
        log(f"{q.kind}: submitted {q.jobs} job(s) of {q.cores} cores; the scheduler is at {cluster.scheduler_address}")
        with distributed.Client(cluster) as client:
            run_dask(client, trials, replace(settings, threads=threads), resume, on_result, resources={"cpu": threads})
    finally:
        cluster.close()
