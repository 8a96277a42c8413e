"""The local SLURM cluster (``bash scripts/slurm_local.sh start``) for the tests marked ``slurm``.

:func:`not_up` says why the tests cannot run here; conftest's ``slurm`` fixture skips with it, else yields a
:class:`Slurm` that waits for job states (squeue, then scontrol; events, not sleeps) and cancels, in a
``finally``, every job that appeared while the test ran (the test's own and those ``mvcap batch`` submitted),
waiting until they are gone so that the next test finds the node free.
"""

from __future__ import annotations

import csv
import getpass
import re
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np

#: node states in which the node takes jobs
UP = ("idle", "mixed", "allocated", "completing")
#: a safety net only: far above what a busy machine needs for a tiny job's state to change
CAP_S = 600.0


#: SLURM's commands where they are now (a test may change PATH)
_BIN = {c: shutil.which(c) or c for c in ("sinfo", "squeue", "scontrol", "scancel")}


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run([_BIN.get(cmd[0], cmd[0]), *cmd[1:]], capture_output=True, text=True, timeout=120)


def not_up() -> str | None:
    """Why the slurm tests cannot run here (None when they can)."""
    if shutil.which("sinfo") is None:
        return "no sinfo: SLURM is not installed here (bash scripts/slurm_local.sh start installs and starts a one-node cluster)"
    r = _run("sinfo", "-h", "-o", "%T")
    if r.returncode != 0:
        return f"SLURM does not answer ({r.stderr.strip()[-200:]}); start it with bash scripts/slurm_local.sh start"
    states = r.stdout.split()
    if not any(s.rstrip("*~#") in UP for s in states):
        return f"no SLURM node takes jobs (sinfo: {' '.join(states) or 'no node'}); bash scripts/slurm_local.sh start"
    return None


def node_name() -> str:
    return socket.gethostname().split(".")[0]


class Slurm:
    """This user's jobs, less those that existed when the test started."""

    def __init__(self):
        self.user = getpass.getuser()
        self.before = set(self.listed())

    def listed(self) -> dict[str, str]:
        """{job id: state} of every job of this user that squeue lists (pending, running, completing)."""
        r = _run("squeue", "-h", "-u", self.user, "-o", "%i %T")
        return dict(line.split()[:2] for line in r.stdout.splitlines() if line.strip())

    def jobs(self) -> dict[str, str]:
        """{job id: state} of the jobs submitted since the test started that squeue still lists."""
        return {j: s for j, s in self.listed().items() if j not in self.before}

    def state(self, job: str) -> str:
        """The job's state: squeue's while it lists the job, then scontrol's JobState (CANCELLED, TIMEOUT, ...)."""
        listed = self.listed()
        if job in listed:
            return listed[job]
        m = re.search(r"JobState=(\S+)", _run("scontrol", "show", "job", "-o", job).stdout)
        return m.group(1) if m else "GONE"

    def wait(self, predicate, what: str, cap_s: float = CAP_S, proc: subprocess.Popen | None = None):
        """Poll ``predicate()`` until it is true; fails at once when ``proc`` ends first."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < cap_s:
            value = predicate()
            if value:
                return value
            if proc is not None and proc.poll() is not None:
                raise AssertionError(f"the process ended (exit {proc.returncode}) before {what}")
            time.sleep(0.2)
        raise AssertionError(f"no sign of {what} after {cap_s:.0f} s")

    def wait_state(self, job: str, *states: str, proc: subprocess.Popen | None = None) -> str:
        """Wait until ``job`` is in one of ``states`` (e.g. "RUNNING"); returns the state."""
        return self.wait(lambda: (s := self.state(job)) in states and s, f"job {job} in {states}", proc=proc)

    def cancel_all(self) -> None:
        """scancel every job submitted since the test started, and wait until squeue no longer lists them."""
        mine = list(self.jobs())
        if mine:
            _run("scancel", *mine)
            self.wait(lambda: not set(mine) & set(self.listed()), f"jobs {mine} gone")


def study_rows(out: Path) -> dict[str, dict]:
    """{trial: its study.csv row} of the batch folder ``out``."""
    with open(out / "study.csv", newline="") as fh:
        return {r["trial"]: r for r in csv.DictReader(fh)}


def same_as_local(out: Path, local: Path, trials) -> None:
    """study.csv's rows of ``trials`` equal to the local batch's but for the seconds and the status (done or
    skipped); every smpl.npz array identical."""
    rows, ref = study_rows(out), study_rows(local)
    assert set(trials) <= set(rows), sorted(rows)
    for tid in trials:
        assert rows[tid]["status"] in ("done", "skipped")
        assert {k: v for k, v in rows[tid].items() if k not in ("seconds", "status")} == {
            k: v for k, v in ref[tid].items() if k not in ("seconds", "status")
        }, tid
        a, b = np.load(out / tid / "smpl.npz"), np.load(local / tid / "smpl.npz")
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), (tid, k)


def freeze_job(job: str) -> int:
    """SIGSTOP every process of SLURM job ``job`` but slurmstepd (the batch or trainers and their children): the
    job makes no more progress, as if stuck, until its walltime or a requeue. Returns how many were stopped."""
    import psutil

    stopped = 0
    for p in psutil.process_iter():
        try:
            if p.environ().get("SLURM_JOB_ID") == job and "slurmstepd" not in p.name():
                p.send_signal(signal.SIGSTOP)
                stopped += 1
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return stopped
