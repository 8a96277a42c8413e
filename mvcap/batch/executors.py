"""Where the trials run: a local process pool, an existing Dask cluster, or SLURM/PBS/LSF jobs.

Every executor runs :func:`mvcap.batch.trial.run_trial` once per trial and hands each result to
``on_result`` as it arrives. Dask (``distributed``, ``dask-jobqueue``) is imported only here and
only for ``--scheduler`` and the job queues: ``pip install 'mvcap[cluster]'``.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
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


def workers_of(client) -> dict[str, dict]:
    """{address: worker info} of every connected worker (Dask 2025 and later list only the first few unless asked for all)."""
    try:
        return client.scheduler_info(n_workers=-1)["workers"]
    except TypeError:  # an older distributed: it lists them all
        return client.scheduler_info()["workers"]


def _slots(client, resources: dict | None) -> int:
    """Trials the connected workers can run at once: their threads, or with ``resources`` ({"cpu": threads}) their
    "cpu" resource over a trial's; at least 1 (a trial waits for the first worker)."""
    per = (resources or {}).get("cpu")
    total = 0
    for w in workers_of(client).values():
        total += int(w.get("resources", {}).get("cpu", 0)) // per if per else int(w.get("nthreads", 1))
    return max(1, total)


def run_dask(
    client,
    trials: list[Trial],
    settings: BatchSettings,
    resume: dict[str, Path],
    on_result: OnResult,
    resources: dict | None = None,
    watch: "JobWatch | None" = None,
) -> None:
    """Run every trial on the Dask cluster of ``client``; a trial whose worker dies is rerun elsewhere by the
    scheduler (up to its ``allowed-failures``), then recorded as failed.

    Trials are handed to the scheduler only as the workers have room for them (:func:`_slots`): a worker
    holds only the trials it runs, so one that dies (killed for memory by a trial, its job cancelled) counts
    against those trials only, never against trials that merely waited there.
    resources: Dask resources each trial asks for (the job queues: {"cpu": threads}).
    watch: the job queue's jobs (:class:`JobWatch`): checked every few seconds while trials run; when no job is
    left to run them, the trials not yet returned fail with its reason; it also explains a lost worker.
    """
    distributed = _import_distributed()
    batch = uuid.uuid4().hex[:8]
    waiting = list(trials)
    pending: dict = {}  # key -> (future, trial)
    done = distributed.as_completed()
    try:
        while waiting or pending:
            while waiting and len(pending) < _slots(client, resources):
                t = waiting.pop(0)
                f = client.submit(
                    run_trial,
                    *(t, settings, settings.threads, resume.get(t.id)),
                    key=f"mvcap-trial-{t.id}-{batch}",
                    pure=False,
                    resources=resources,
                )
                pending[f.key] = (f, t)
                done.add(f)
            for f in done.next_batch(block=False) if done.has_ready() else ():
                on_result(_result_of(f, pending.pop(f.key)[1], watch))
            gone = watch.no_job_left() if watch is not None else None
            if gone:
                client.cancel([f for f, _ in pending.values()])
                for trial in sorted([t for _, t in pending.values()] + waiting, key=lambda t: t.id):
                    on_result(_failed(trial, f"not run: {gone}; run the batch again to run it"))
                pending.clear()
                waiting.clear()
            elif not done.has_ready():
                time.sleep(0.2)
    except KeyboardInterrupt:
        client.cancel([f for f, _ in pending.values()])
        raise


def _result_of(future, trial: Trial, watch: "JobWatch | None") -> dict:
    """The trial's record from its finished future; a lost worker (KilledWorker) or scheduler: failed, explained."""
    try:
        return future.result()
    except Exception as e:  # noqa: BLE001 - KilledWorker, a lost scheduler: that trial fails, the others carry on
        why = watch.explain(e) if watch is not None else f"{type(e).__name__}: {e}"
        return _failed(trial, f"{why}; run the batch again to resume it")


@dataclass(frozen=True)
class JobQueueSettings:
    """One batch job of a job queue (dask-jobqueue): ``cores`` and ``memory`` ("16GB") per job, ``walltime``
    ("02:00:00"), ``queue`` (SLURM partition), ``gpus`` per job, ``jobs`` to start, extra scheduler directives,
    ``interface``: the network interface (``ib0``, ``eth0``, ``lo``) the scheduler listens on and the workers
    connect through (None: Dask's choice, the address of this machine's default route)."""

    kind: str = "slurm"
    queue: str | None = None
    cores: int = 4
    memory: str = "16GB"
    walltime: str = "02:00:00"
    gpus: int = 0
    jobs: int = 1
    account: str | None = None
    directives: tuple[str, ...] = ()
    interface: str | None = None


#: the workers' HTTP server (their dashboard, metrics and health) on their node's loopback only, under an
#: interface (Dask would serve it on every address of the node, whatever the interface)
_WORKER_HTTP = ["--dashboard-address", "127.0.0.1:0"]


def _dashboard_on(interface: str | None) -> dict:
    """The scheduler's options for ``interface``: its dashboard there too (port 8787, else a free one), not on
    every address of this machine; {} (dask-jobqueue's defaults) without an interface."""
    if interface is None:
        return {}
    import psutil

    ip = next(a.address for a in psutil.net_if_addrs()[interface] if a.family == socket.AF_INET)
    return {"dashboard_address": f"{ip}:8787"}


def check_interface(name: str) -> None:
    """Raise MvcapInputError naming ``--interface`` unless this machine has a network interface ``name`` with an
    IPv4 address (the scheduler listens there); the message lists the interfaces it has."""
    import psutil

    found = {
        nic: [a.address for a in addrs if a.family == socket.AF_INET] for nic, addrs in psutil.net_if_addrs().items()
    }
    if found.get(name):
        return
    have = ", ".join(f"{nic} {' '.join(ips)}" for nic, ips in sorted(found.items()) if ips) or "none with IPv4"
    why = "has no IPv4 address" if name in found else "is not a network interface of this machine"
    raise MvcapInputError(
        f"--interface {name!r}: {why} (it has: {have}); give the interface the compute nodes reach this machine "
        "through (ip -br addr lists them; InfiniBand is often ib0)"
    )


def _sinfo_partitions() -> dict[str, tuple[bool, str]]:
    """{partition: (is the default, availability "up"/"down"/...)} from ``sinfo``; MvcapInputError when SLURM does not answer."""
    if shutil.which("sinfo") is None:
        raise MvcapInputError(
            "--slurm: there is no sinfo on this machine (SLURM's commands); run mvcap batch --slurm on a login node "
            "of the cluster, or add --job-script to print the job it would submit; nothing was submitted"
        )
    try:
        r = subprocess.run(["sinfo", "-h", "-o", "%P %a"], capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        r = subprocess.CompletedProcess(["sinfo"], 1, "", "no answer within 60 s")
    if r.returncode != 0:
        said = (r.stderr.strip().splitlines() or ["no message"])[-1]
        raise MvcapInputError(
            f"--slurm: SLURM does not answer (sinfo: {said}); check that its controller runs (scontrol ping); "
            "nothing was submitted"
        )
    parts = {}
    for line in r.stdout.split("\n"):
        if line.strip():
            name, avail = line.split()[:2]
            parts[name.rstrip("*")] = (name.endswith("*"), avail)
    return parts


def check_job_queue(q: JobQueueSettings) -> None:
    """Before anything is submitted: ``--interface`` exists here and, for SLURM, the controller answers and
    ``--partition`` (or the default partition) exists and is up. Raises MvcapInputError saying which and why.
    (PBS and LSF are not checked: their jobs are only generated, never tried against a real scheduler.)"""
    if q.interface is not None:
        check_interface(q.interface)
    if q.kind != "slurm":
        return
    parts = _sinfo_partitions()
    shown = ", ".join(f"{p} (default)" if d else p for p, (d, _) in sorted(parts.items())) or "none"
    if q.queue is not None and q.queue not in parts:
        raise MvcapInputError(
            f"--partition {q.queue!r}: SLURM has no such partition (it has: {shown}); nothing was submitted"
        )
    name = q.queue or next((p for p, (d, _) in parts.items() if d), None)
    if name is None:
        raise MvcapInputError(f"--slurm: SLURM has no default partition; give --partition (one of: {shown})")
    if parts[name][1] != "up":
        raise MvcapInputError(
            f"--partition {name!r}: the partition is {parts[name][1]}, not up (sinfo); nothing was submitted"
        )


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
            worker_extra_args=["--resources", f"cpu={q.cores}", *(_WORKER_HTTP if q.interface else [])],
            python=sys.executable,
            interface=q.interface,
            scheduler_options=_dashboard_on(q.interface),
        )
    except ValueError as e:
        raise MvcapInputError(f"--{q.kind}: {e}") from None


#: Dask settings of a job queue's scheduler: a trial is tried on at most 3 workers (its worker's job may be
#: cancelled or reach its walltime, or the trial may exceed the job's memory); a worker that is lost does not
#: get its job cancelled by dask-jobqueue (its nanny restarts it, as after a memory kill): :class:`JobWatch`
#: replaces the jobs that end
_JOBQUEUE_DASK = {"distributed.scheduler.allowed-failures": 2, "distributed.deploy.lost-worker-timeout": "24h"}


def _job_states(user: str) -> dict[str, str]:
    """{job id: state} of ``user``'s jobs that SLURM lists (squeue: pending, running, completing); {} when it does not answer."""
    try:
        r = subprocess.run(["squeue", "-h", "-u", user, "-o", "%i %T"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return {}
    return dict(line.split()[:2] for line in r.stdout.splitlines() if len(line.split()) >= 2)


def _end_state(job_id: str) -> str:
    """How a job that squeue no longer lists ended: its JobState (CANCELLED, TIMEOUT, OUT_OF_MEMORY, ...) from
    ``scontrol show job`` while the controller remembers it, else "ended"."""
    try:
        r = subprocess.run(["scontrol", "show", "job", "-o", job_id], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return "ended"
    m = re.search(r"JobState=(\S+)", r.stdout)
    return m.group(1) if m else "ended"


class JobWatch:
    """The batch's SLURM jobs while the trials run: a job that ends (scancel, its walltime, a node lost) is
    replaced by a new one; a job that ends before its Dask worker connected is replaced at most ``--jobs`` times
    in all (a job that cannot start a worker would be submitted forever). When no job is left, the trials that
    are still waiting fail (:meth:`no_job_left`). Lost workers are explained from the jobs' end states and the
    Dask nannies' memory kills (:meth:`explain`). Only SLURM is watched (squeue, scontrol)."""

    def __init__(self, cluster, client, q: JobQueueSettings, log, every_s: float = 2.0):
        import getpass

        self.cluster, self.client, self.q, self.log, self.every_s = cluster, client, q, log, every_s
        self.user = getpass.getuser()
        self.ended: dict[str, str] = {}  # job id -> how it ended
        self.job_of: dict[str, str] = {}  # a worker's address -> its job id
        self.never_connected = 0
        self.last = 0.0

    def _note_workers(self) -> set[str]:
        """Record each connected worker's job; returns the job ids that have a connected worker."""
        names = {w.get("name"): addr for addr, w in workers_of(self.client).items()}
        for name, job in list(self.cluster.workers.items()):
            if name in names and getattr(job, "job_id", None):
                self.job_of[names[name]] = job.job_id
        return set(self.job_of.values())

    def no_job_left(self) -> str | None:
        """Check the jobs (every ``every_s``); replace the ended ones; a reason when none is left and none may be submitted."""
        if self.q.kind != "slurm" or time.monotonic() - self.last < self.every_s:
            return None
        self.last = time.monotonic()
        connected = self._note_workers()
        live = _job_states(self.user)
        jobs = {name: getattr(job, "job_id", None) for name, job in list(self.cluster.workers.items())}
        gone = {name: jid for name, jid in jobs.items() if jid and jid not in live}
        for name, jid in gone.items():
            self.ended[jid] = _end_state(jid)
            self.cluster.workers.pop(name, None)
            self.cluster.worker_spec.pop(name, None)
            self.never_connected += jid not in connected
        if gone and self.never_connected <= self.q.jobs:
            self.cluster.scale(jobs=self.q.jobs)
            ended = ", ".join(f"job {j} {self.ended[j]}" for j in gone.values())
            self.log(f"slurm: {ended}; submitted {len(gone)} job(s) in their place")
            return None
        if self.cluster.workers:  # jobs pending, running, or being submitted
            return None
        ended = ", ".join(f"job {j}: {st}" for j, st in sorted(self.ended.items()))
        return (
            f"every SLURM job of the batch ended ({ended}) and no more were submitted ({self.never_connected} ended "
            "before their Dask worker started: see their slurm-JOBID.out)"
        )

    def explain(self, error: Exception) -> str:
        """What a trial's lost worker means: "out of memory" (the Dask nanny's memory kill, or SLURM's), its job's end, or the error."""
        text = f"{type(error).__name__}: {error}"
        last = getattr(getattr(error, "last_worker", None), "address", None)
        if last is None:
            return text
        job = self.job_of.get(last)
        on = f"the worker of SLURM job {job}" if job else f"the worker {last}"
        try:
            killed = [e for _, e in self.client.get_events("worker-restart-memory") if e.get("worker") == last]
        except Exception:  # noqa: BLE001 - no events from a scheduler that is going: the plain error
            killed = []
        if killed or self.ended.get(job) == "OUT_OF_MEMORY":
            rss = f", {killed[-1]['rss'] / 1e9:.2f} GB" if killed and "rss" in killed[-1] else ""
            return (
                f"out of memory: {on} exceeded the job's memory ({self.q.memory}, --memory{rss}) while running this "
                "trial, on each of its tries; give the jobs more --memory, or run fewer trials at once in a job "
                "(more --threads or fewer --cores)"
            )
        if job in self.ended:
            return f"lost: {on} ended ({self.ended[job]}) while running this trial, on each of its tries ({text})"
        return text


def check_job_script(cluster, kind: str) -> None:
    """SLURM: ``sbatch --test-only`` of the cluster's job script (nothing is submitted); MvcapInputError with
    sbatch's reason when SLURM would refuse the job (a --gpus the nodes lack, a bad --job-directive, --account)."""
    import tempfile

    if kind != "slurm":
        return
    with tempfile.NamedTemporaryFile("w", suffix=".sh", prefix="mvcap-job-") as fh:
        fh.write(cluster.job_script())
        fh.flush()
        try:
            r = subprocess.run(["sbatch", "--test-only", fh.name], capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired:
            r = subprocess.CompletedProcess(["sbatch"], 1, "", "no answer within 60 s")
    if r.returncode != 0:
        said = " ".join(line.strip() for line in r.stderr.strip().splitlines()[-2:]) or f"exit {r.returncode}"
        raise MvcapInputError(
            f"--slurm: SLURM refuses the job (sbatch --test-only: {said}); see the job with --job-script; "
            "nothing was submitted"
        )


def run_jobqueue(
    q: JobQueueSettings, trials: list[Trial], settings: BatchSettings, resume: dict[str, Path], on_result: OnResult, log
) -> None:
    """Start ``q.jobs`` batch jobs, run the trials on their workers (:class:`JobWatch` replaces the jobs that end
    early), and stop the jobs at the end."""
    import dask

    distributed = _import_distributed()
    threads = settings.threads or 1
    with dask.config.set(_JOBQUEUE_DASK):
        cluster = jobqueue_cluster(q, threads)
        try:
            check_job_script(cluster, q.kind)
            cluster.scale(jobs=q.jobs)
            log(
                f"{q.kind}: submitted {q.jobs} job(s) of {q.cores} cores; the scheduler is at {cluster.scheduler_address}"
                f", its dashboard at {cluster.dashboard_link}"
            )
            with distributed.Client(cluster) as client:
                watch = JobWatch(cluster, client, q, log)
                run_dask(
                    client,
                    trials,
                    replace(settings, threads=threads),
                    resume,
                    on_result,
                    resources={"cpu": threads},
                    watch=watch,
                )
        finally:
            cluster.close()
