"""``mvcap batch --slurm`` against a real one-node SLURM cluster (issue 31; ``bash scripts/slurm_local.sh start``):
the batch equals the local one, a worker job cancelled mid-batch, a trial killed for memory, a partition that
does not exist and a SLURM that does not answer, and the README's whole-batch-as-one-job script under sbatch.

The trials are keypoint-only (a synthetic body's 2D keypoints in 4 views, 8 frames): a few seconds each. Every
scheduler and worker listens on and connects to 127.0.0.1 (``--interface lo``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import call, write_keypoint_capture
from slurm_fixtures import freeze_job, node_name, same_as_local, study_rows

MVCAP = [sys.executable, "-m", "mvcap.cli.main"]
REPO = Path(__file__).resolve().parents[2]
ARGS = ["--threads", "1", "--export", "npz"]
#: two jobs of one core each, every connection on 127.0.0.1
SLURM = ["--slurm", "--interface", "lo", "--jobs", "2", "--cores", "1", "--memory", "2GB", "--walltime", "00:10:00"]
TRIALS = {"a": 3, "b": 4, "c": 3, "d": 4}


def _manifest(root: Path, source: Path, trials: dict[str, int]) -> Path:
    """A manifest beside copies of the keypoint folders: {trial: 3 or 4 (which synthetic body)}."""
    root.mkdir(parents=True)
    shutil.copy(source / "rig.yaml", root / "rig.yaml")
    lines = ["trial,keypoints,calib,fps"]
    for tid, seed in trials.items():
        shutil.copytree(source / f"kp{seed}", root / tid)
        lines.append(f"{tid},{tid},rig.yaml,30")
    (root / "trials.csv").write_text("\n".join(lines) + "\n")
    return root / "trials.csv"


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> dict:
    """A 4-trial manifest and its local batch (2 workers, 1 thread per trial): the reference of the SLURM batches."""
    root = tmp_path_factory.mktemp("slurm_study")
    for seed in (3, 4):
        write_keypoint_capture(root / "kp", f"kp{seed}", seed=seed)
    manifest = _manifest(root / "study", root / "kp", TRIALS)
    local = root / "local"
    r = subprocess.run(
        [*MVCAP, "batch", str(manifest), "-o", str(local), "--workers", "2", *ARGS], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return {"manifest": manifest, "local": local, "kp": root / "kp"}


def _slurm_batch(manifest: Path, out: Path, cwd: Path) -> subprocess.CompletedProcess:
    """``mvcap batch MANIFEST -o OUT`` on the local SLURM (:data:`SLURM`, :data:`ARGS`), started in ``cwd`` (where the
    jobs' slurm-JOBID.out logs land)."""
    return subprocess.run(
        [*MVCAP, "batch", str(manifest), "-o", str(out), *SLURM, *ARGS], capture_output=True, text=True, cwd=cwd
    )


def _nothing_half_made(out: Path) -> None:
    assert not (out / ".partial").exists()
    assert not list(out.rglob("*.part"))


def _loopback_only(folder: Path) -> None:
    """Each worker job's log (slurm-JOBID.out) shows its worker listening on 127.0.0.1 and a scheduler at 127.0.0.1."""
    logs = sorted(folder.glob("slurm-*.out"))
    assert logs
    for log in logs:
        text = log.read_text()
        if "Start worker at" not in text:
            continue  # a job cancelled before its worker started
        assert re.findall(r"Start worker at:\s+tcp://([\d.]+):", text) == ["127.0.0.1"], text[-2000:]
        assert set(re.findall(r"Registered to:\s+tcp://([\d.]+):", text)) == {"127.0.0.1"}, text[-2000:]


def _listening(batch: subprocess.Popen, jobs) -> set[str]:
    """The addresses on which the batch (its process and children) and its jobs' processes listen."""
    import psutil

    def job_of(p) -> str | None:
        try:
            return p.environ().get("SLURM_JOB_ID")
        except psutil.Error:
            return None

    procs = [psutil.Process(batch.pid), *psutil.Process(batch.pid).children(recursive=True)]
    pids = {p.pid for p in procs} | {p.pid for p in psutil.process_iter() if job_of(p) in jobs}
    return {c.laddr.ip for c in psutil.net_connections("inet") if c.status == "LISTEN" and c.pid in pids}


@pytest.mark.slurm
def test_slurm_batch_equals_the_local_batch_and_records_each_trials_job_and_node(slurm, study, tmp_path):
    out = tmp_path / "out"
    r = _slurm_batch(study["manifest"], out, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "the scheduler is at tcp://127.0.0.1:" in r.stderr
    same_as_local(out, study["local"], TRIALS)
    assert {t: row["status"] for t, row in study_rows(out).items()} == dict.fromkeys(TRIALS, "done")
    _nothing_half_made(out)
    jobs = {log.name[len("slurm-") : -len(".out")] for log in tmp_path.glob("slurm-*.out")}
    assert len(jobs) == 2, jobs  # the two worker jobs, ended with the batch
    record = json.loads((out / "study.json").read_text())
    for t in record["trials"]:
        assert t["slurm_job_id"] in jobs and t["slurm_node"] == node_name(), t
    _loopback_only(tmp_path)
    assert not slurm.jobs()  # the batch's jobs ended with it


@pytest.mark.slurm
def test_a_worker_job_cancelled_mid_batch_is_replaced_and_the_batch_finishes(slurm, study, tmp_path):
    out = tmp_path / "out"
    batch = subprocess.Popen(
        [*MVCAP, "batch", str(study["manifest"]), "-o", str(out), *SLURM, *ARGS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        start_new_session=True,
    )
    try:
        # both workers inside a trial: two attempt folders holding a run.json
        slurm.wait(
            lambda: (
                (out / ".partial").is_dir()
                and len([p for p in (out / ".partial").iterdir() if (p / "run.json").is_file()]) >= 2
            ),
            "two trials in progress",
            proc=batch,
        )
        running = sorted(j for j, s in slurm.jobs().items() if s == "RUNNING")
        assert len(running) == 2, slurm.jobs()
        assert _listening(batch, running) == {"127.0.0.1"}  # the scheduler, its dashboard, the nannies, the workers
        victim = running[0]
        subprocess.run(["scancel", victim], check=True)
        cancelled_at = time.time()
        slurm.wait_state(victim, "CANCELLED", proc=None)
        stdout, stderr = batch.communicate(timeout=600)  # a safety net: the batch's end is the event waited for
    finally:
        if batch.poll() is None:
            os.killpg(batch.pid, signal.SIGKILL)
        batch.wait()
    assert batch.returncode == 0, stderr[-3000:]
    assert f"job {victim} CANCELLED; submitted 1 job(s) in their place" in stderr, stderr[-3000:]
    same_as_local(out, study["local"], TRIALS)
    _nothing_half_made(out)
    for t in json.loads((out / "study.json").read_text())["trials"]:  # what the cancelled job returned, it had finished
        assert t["slurm_job_id"] != victim or t["finished"] < cancelled_at, t
    made = {tid: (out / tid / "run.json").stat().st_mtime_ns for tid in TRIALS}
    # a rerun finds every trial finished: nothing submitted, no attempt folder, the run folders untouched
    r = _slurm_batch(study["manifest"], out, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert {t: row["status"] for t, row in study_rows(out).items()} == dict.fromkeys(TRIALS, "skipped")
    assert "submitted" not in r.stderr and not (out / ".partial").exists()
    assert made == {tid: (out / tid / "run.json").stat().st_mtime_ns for tid in TRIALS}


@pytest.mark.slurm
def test_when_every_job_is_cancelled_before_its_worker_starts_the_batch_exits_1_naming_the_trials_and_a_rerun_runs_them(
    slurm, study, tmp_path
):
    """One job, held (never started); each job the batch submits is cancelled: the batch replaces it once
    (--jobs), then fails the trials that did not run, naming them; nothing else is written. A rerun runs them."""
    two = {"a": 3, "b": 4}
    manifest = _manifest(tmp_path / "study", study["kp"], two)
    out = tmp_path / "out"
    one_job = [*SLURM[: SLURM.index("--jobs")], "--jobs", "1", *SLURM[SLURM.index("--cores") :]]
    batch = subprocess.Popen(
        [*MVCAP, "batch", str(manifest), "-o", str(out), *one_job, "--job-directive=--hold", *ARGS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        start_new_session=True,
    )
    cancelled: set[str] = set()
    try:

        def cancel_new() -> bool:  # every job as it appears (held: pending, its worker never starts)
            for job in set(slurm.jobs()) - cancelled:
                subprocess.run(["scancel", job], check=True)
                cancelled.add(job)
            return batch.poll() is not None

        slurm.wait(cancel_new, "the batch's end")
        stdout, stderr = batch.communicate(timeout=600)
    finally:
        if batch.poll() is None:
            os.killpg(batch.pid, signal.SIGKILL)
        batch.wait()
    assert batch.returncode == 1, stderr[-3000:]
    assert len(cancelled) == 2, cancelled  # the job and its one replacement
    said = " ".join(stderr.split())
    for tid in two:
        assert f"failed: {tid}: not run: every SLURM job of the batch ended (" in said, said[-3000:]
    assert all(f"job {j}: CANCELLED" in said for j in cancelled), said[-3000:]
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "study.csv", "study.json"]
    r = _slurm_batch(manifest, out, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    same_as_local(out, study["local"], two)
    assert {t: row["status"] for t, row in study_rows(out).items()} == dict.fromkeys(two, "done")
    _nothing_half_made(out)


def _big_estimator(path: Path) -> Path:
    """An (untrained) estimator of 128 voxels a side: its forward pass on a trial's 8 frames needs about 4 GB."""
    import torch

    from mvcap.body import BodyModel
    from mvcap.estimator.config import EstimatorConfig
    from mvcap.estimator.network import VolumetricEstimator
    from mvcap.estimator.weights import save_estimator

    torch.manual_seed(0)
    config = EstimatorConfig(
        encoder2d_widths=(4, 8), feature_channels=4, volume_size=128, encoder3d_widths=(4,) * 7, regressor_hidden=32
    )
    net = VolumetricEstimator(config)
    net.set_rest_pelvis_from_body_model(BodyModel.load())
    save_estimator(path, net, config)
    return path


@pytest.mark.slurm
@pytest.mark.slow
def test_a_trial_killed_for_memory_is_failed_out_of_memory_and_the_others_finish(slurm, study, tmp_path):
    """Jobs of 2 GB (--memory: SLURM's --mem and the Dask worker's limit); one trial's estimator needs about 4 GB."""
    root = tmp_path / "study"
    manifest = _manifest(root, study["kp"], TRIALS)
    weights = _big_estimator(root / "big.pt")
    shutil.copytree(study["kp"] / "kp3", root / "big")
    lines = manifest.read_text().splitlines()
    # estimator.only: on this clean capture the estimator's output has weight in no frame, so the fit would not run
    # it (issue 29); alone, it runs on every frame
    lines = [
        lines[0] + ",estimator.weights,estimator.only",
        *(f"{x},," for x in lines[1:]),
        f"big,big,rig.yaml,30,{weights},true",
    ]
    manifest.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    r = _slurm_batch(manifest, out, tmp_path)
    assert r.returncode == 1, r.stderr[-3000:]
    rows = study_rows(out)
    assert rows["big"]["status"] == "failed", rows["big"]
    assert rows["big"]["error"].startswith("out of memory: the worker of SLURM job "), rows["big"]["error"]
    assert "exceeded the job's memory (2GB, --memory" in rows["big"]["error"]
    assert "Traceback" not in r.stderr and "failed: big: out of memory" in " ".join(r.stderr.split())
    del rows["big"]
    same_as_local(out, study["local"], TRIALS)
    assert {t: row["status"] for t, row in rows.items()} == dict.fromkeys(TRIALS, "done")
    assert not (out / "big").exists() and not list(out.rglob("*.part"))
    # the failed trial's newest attempt is kept (to inspect or resume); no attempt of a finished trial is left
    assert [p.name.rsplit(".", 1)[0] for p in (out / ".partial").iterdir()] == ["big"]


@pytest.mark.slurm
def test_a_partition_that_does_not_exist_a_job_slurm_refuses_or_a_slurm_that_does_not_answer_is_exit_2(
    slurm, study, tmp_path, monkeypatch
):
    """Each refused before anything is submitted: no job, no job log, no trial's folder."""
    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path)  # where a job's slurm-JOBID.out would go
    base = ["batch", study["manifest"], "-o", out, *SLURM, *ARGS]

    def refused(*extra: str) -> str:
        code, _, err = call([*base, *extra])
        assert code == 2, err[-3000:]
        assert not list(tmp_path.glob("slurm-*.out")) and not slurm.jobs()
        assert not out.exists() or not any(out.iterdir())
        return " ".join(err.split())

    said = refused("--partition", "nosuch")
    assert "--partition 'nosuch': SLURM has no such partition (it has: debug (default)); nothing was submitted" in said
    said = refused("--gpus", "1")  # the node has none: sbatch --test-only says so
    assert "--slurm: SLURM refuses the job (sbatch --test-only: sbatch: error: Invalid generic resource" in said, said
    assert "nothing was submitted" in said
    # a controller that does not answer: the same configuration with another port
    conf = tmp_path / "slurm.conf"
    conf.write_text(Path("/etc/slurm/slurm.conf").read_text() + "SlurmctldPort=9\n")
    monkeypatch.setenv("SLURM_CONF", str(conf))
    said = refused()
    assert "--slurm: SLURM does not answer (sinfo: " in said and "nothing was submitted" in said, said
    monkeypatch.delenv("SLURM_CONF")
    # no SLURM commands at all
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    assert "there is no sinfo on this machine" in refused()


def test_an_interface_that_does_not_exist_is_exit_2_naming_the_ones_there_are(tmp_path):
    pytest.importorskip("dask_jobqueue", reason="the job queues need the cluster extra: pip install 'mvcap[cluster]'")
    write_keypoint_capture(tmp_path / "kp", "kp3", seed=3)
    out = tmp_path / "out"
    base = ["batch", _manifest(tmp_path / "study", tmp_path / "kp", {"a": 3}), "-o", out, *ARGS]
    code, _, err = call([*base, "--slurm", "--interface", "nosuch0"])
    said = " ".join(err.split())
    assert code == 2 and "--interface 'nosuch0': is not a network interface of this machine (it has: " in said
    assert "lo 127.0.0.1" in said and not out.exists()
    code, _, err = call([*base, "--interface", "lo"])
    assert code == 2 and "--interface is the network of --slurm, --pbs or --lsf" in " ".join(err.split())


# --- the whole batch as one job (the README's job script) -------------------------------------------------------

JOB_SCRIPT = REPO / "docs" / "slurm" / "study.sh"


def test_the_readme_shows_the_job_script_the_tests_submit():
    """README.md's SLURM section holds docs/slurm/study.sh verbatim in a ```bash block (indented alike, as in a list item)."""
    import textwrap

    blocks = re.findall(r"^( *)```bash\n(.*?)^\1```", (REPO / "README.md").read_text(), re.M | re.S)
    assert JOB_SCRIPT.read_text() in [textwrap.dedent(body) for _, body in blocks], (
        "README.md's SLURM section must hold docs/slurm/study.sh verbatim, in a ```bash block"
    )


def _submit(script: Path, folder: Path, env: dict, *options: str) -> str:
    """sbatch ``script`` on the local one-node cluster (its directives for a big cluster overridden by ``options``);
    returns the job id."""
    r = subprocess.run(
        [
            "sbatch",
            "--parsable",
            "--partition=debug",
            "--nodes=1",
            "--cpus-per-task=2",
            "--mem=4G",
            f"--output={folder}/job-%j.log",
            *options,
            str(script),
        ],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return r.stdout.strip().split(";")[0]


@pytest.mark.slurm
@pytest.mark.slow
def test_the_readme_job_script_runs_the_batch_in_one_job_and_a_rerun_after_its_walltime_resumes_it(
    slurm, study, tmp_path
):
    """The job script is submitted as written (sbatch's options replace its directives for a big cluster; the
    paths come from the environment). The first job reaches its walltime (1 minute) mid-batch, frozen after its
    first trial; the finished trials are whole run folders; the same script submitted again skips them and
    resumes the rest."""
    out = tmp_path / "out"
    env = {
        **os.environ,
        "STUDY": str(study["manifest"]),
        "OUT": str(out),
        "IFACE": "lo",
        "VENV": sys.prefix,
    }
    first = _submit(JOB_SCRIPT, tmp_path, env, "--time=1")
    slurm.wait(
        lambda: (
            any((out / t / "run.json").is_file() for t in TRIALS)
            and (out / ".partial").is_dir()
            and any((p / "run.json").is_file() for p in (out / ".partial").iterdir())
        ),
        "a trial finished and another in progress",
    )
    assert freeze_job(first) >= 3  # the script, mvcap batch, the scheduler, the worker
    assert slurm.wait_state(first, "TIMEOUT", "FAILED", "COMPLETED", "CANCELLED") == "TIMEOUT"
    finished = {t: (out / t / "run.json").stat().st_mtime_ns for t in TRIALS if (out / t).exists()}
    assert finished and len(finished) < len(TRIALS)
    for t in finished:  # a run folder is whole or absent
        assert (out / t / "report.html").is_file() and (out / t / "smpl.npz").is_file()
    second = _submit(JOB_SCRIPT, tmp_path, env, "--time=10", "--wait")
    log = (tmp_path / f"job-{second}.log").read_text()
    assert slurm.state(second) == "COMPLETED", log[-3000:]
    assert "resuming 1 interrupted trial(s)" in log or "resuming 2 interrupted trial(s)" in log, log[-3000:]
    same_as_local(out, study["local"], TRIALS)
    _nothing_half_made(out)
    rows = study_rows(out)
    assert {t for t, r in rows.items() if r["status"] == "skipped"} == set(finished)
    assert finished == {t: (out / t / "run.json").stat().st_mtime_ns for t in finished}
    record = json.loads((out / "study.json").read_text())
    made = [t for t in record["trials"] if t["status"] == "done"]
    assert made and all(t["slurm_job_id"] == second and t["slurm_node"] == node_name() for t in made)
    assert sorted(p.name for p in out.iterdir()) == [*sorted(TRIALS), "index.html", "study.csv", "study.json"]
