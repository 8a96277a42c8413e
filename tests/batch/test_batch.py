"""``mvcap batch`` (issue 15): study discovery, the output folder's rules, the job script, and end-to-end batches
on tiny synthetic captures: local workers, a real Dask scheduler with two workers (one killed mid-batch), a broken
video failing alone, resumption, and Pose2Sim's Demo_Batch session."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mvcap.cli.main import app
from mvcap.errors import MvcapInputError
from realdata import pose2sim_demo

runner = CliRunner()
MVCAP = [sys.executable, "-m", "mvcap.cli.main"]
#: every array of smpl.npz must be identical between mvcap batch and mvcap run
EXPORT = "npz,trc"


def _touch(path: Path, text: str = "x") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


# --- discovery (no pipeline) -------------------------------------------------------------------------------------


def test_session_layout_trials_participants_and_nearest_calibration(tmp_path):
    s = tmp_path / "session"
    _touch(s / "calibration" / "Calib.qca.txt")
    _touch(s / "calibration" / "intrinsics" / "img.png")  # Pose2Sim's calibration images: not a calibration file
    for cam in ("cam01", "cam02"):
        _touch(s / "Trial_1" / "videos" / f"{cam}.mp4")
        _touch(s / "P02" / "walk" / "videos" / f"{cam}.MP4")
    _touch(s / "P03" / "calibration" / "rig.yaml")  # a participant with its own calibration
    (s / "P03" / "squat" / "pose" / "cam01_json").mkdir(parents=True)
    (s / "notes").mkdir()  # neither videos/ nor pose/: not a trial
    res = runner.invoke(app, ["batch", str(s), "--list", "--json"])
    assert res.exit_code == 0, res.output
    trials = {t["trial"]: t for t in json.loads(res.stdout)["trials"]}
    assert sorted(trials) == ["P02_walk", "P03_squat", "Trial_1"]
    assert (
        trials["Trial_1"]["calib"] == str(s / "calibration" / "Calib.qca.txt") and len(trials["Trial_1"]["videos"]) == 2
    )
    assert trials["P02_walk"]["calib"] == str(s / "calibration" / "Calib.qca.txt")
    assert trials["P03_squat"]["calib"] == str(s / "P03" / "calibration" / "rig.yaml")
    assert trials["P03_squat"]["keypoints"] == str(s / "P03" / "squat" / "pose") and trials["P03_squat"]["videos"] == []
    res = runner.invoke(app, ["batch", str(s), "--list"])  # the table
    assert res.exit_code == 0 and "P03_squat" in res.stdout and "3 trial(s)" in res.stdout


def test_session_without_calibration_is_refused(tmp_path):
    _touch(tmp_path / "s" / "T1" / "videos" / "cam01.mp4")
    res = runner.invoke(app, ["batch", str(tmp_path / "s"), "--list"], catch_exceptions=True)
    assert res.exit_code != 0 and "no calibration/ folder" in str(res.exception)


def test_manifest_rows_globs_overrides_and_errors(tmp_path):
    _touch(tmp_path / "rig.yaml")
    for cam in ("cam01", "cam02", "cam03"):
        _touch(tmp_path / "data" / "s1" / f"{cam}.mp4")
    (tmp_path / "data" / "s2" / "pose").mkdir(parents=True)
    m = _touch(
        tmp_path / "study.csv",
        "# a comment\ntrial,videos,keypoints,calib,fps,export,person\n"
        'S1_walk,data/s1/*.mp4,,rig.yaml,,,\nS2_squat,,data/s2/pose,rig.yaml,50,"npz,trc",1\n',
    )
    res = runner.invoke(app, ["batch", str(m), "--list", "--json"])
    assert res.exit_code == 0, res.output
    t = json.loads(res.stdout)["trials"]
    assert [x["trial"] for x in t] == ["S1_walk", "S2_squat"] and len(t[0]["videos"]) == 3
    assert t[1]["fps"] == 50 and t[1]["export"] == ["npz", "trc"] and t[1]["keypoints"].endswith("s2/pose")
    assert t[0]["person"] is None and t[1]["person"] == "1"
    from mvcap.batch.study import find_trials
    from mvcap.batch.trial import BatchSettings, trial_config

    cfgs = [trial_config(x, BatchSettings(tmp_path / "o"), tmp_path / "o" / x.id, None) for x in find_trials(m)]
    assert [c.person for c in cfgs] == ["auto", "1"]  # the row's person, else mvcap run's default

    def refused(body: str, *words: str) -> None:  # MvcapInputError: exit 2 through the entry point
        bad = _touch(tmp_path / "bad.csv", body)
        res = runner.invoke(app, ["batch", str(bad), "--list"])
        assert isinstance(res.exception, MvcapInputError), res.output
        for w in words:
            assert w in str(res.exception), res.exception

    refused("trial,videos,calib,subject\nA,data/s1/*.mp4,rig.yaml,1\n", "bad.csv:1", "unknown column(s) 'subject'")
    refused("trial,videos,calib,person\nA,data/s1/*.mp4,rig.yaml,her\n", "bad.csv:2", "--person her (person)")
    refused("trial,videos,calib,fps\nA,data/s1/*.mp4,rig.yaml,-5\n", "bad.csv:2", "--fps -5 (sync.fps)")
    refused("trial,videos,calib,fps\nA,data/s1/*.mp4,rig.yaml,fast\n", "bad.csv:2", "key 'fps' = 'fast'")
    refused("trial,videos,calib\nA,data/s9/*.mp4,rig.yaml\n", "bad.csv:2", "matches no file")
    refused("trial,videos,calib,export\nA,data/s1/*.mp4,rig.yaml,npz;fbx\n", "export npz;fbx")
    refused("trial,videos,calib\nA,data/s1/*.mp4,rig.yaml\nA,data/s1/*.mp4,rig.yaml\n", "'A' appears twice")
    refused("trial,videos,calib\n../x,data/s1/*.mp4,rig.yaml\n", "trial '../x'")


def test_output_folder_of_other_files_is_refused_unchanged(tmp_path):
    _touch(tmp_path / "s" / "calibration" / "rig.yaml")
    _touch(tmp_path / "s" / "T1" / "videos" / "cam01.mp4")
    other = _touch(tmp_path / "mine" / "thesis.tex")
    out = subprocess.run(
        [*MVCAP, "batch", str(tmp_path / "s"), "-o", str(other.parent)], capture_output=True, text=True
    )
    assert out.returncode == 2 and "thesis.tex" in out.stderr and "nothing was changed" in out.stderr
    assert sorted(p.name for p in other.parent.iterdir()) == ["thesis.tex"]


def test_batch_wide_settings_are_checked_before_any_trial_runs(tmp_path):
    _touch(tmp_path / "s" / "calibration" / "rig.yaml")
    _touch(tmp_path / "s" / "T1" / "videos" / "cam01.mp4")
    for args, words in (
        (["--export", "npz,fbx"], "--export fbx (exports): unknown format"),
        (["--fps", "0"], "--fps 0"),
        (["fit.iterations=-1"], "fit.iterations = -1"),
        (["--scheduler", "tcp://h:1", "--slurm"], "choose one of"),
    ):
        res = runner.invoke(app, ["batch", str(tmp_path / "s"), "-o", str(tmp_path / "out"), *args])
        assert isinstance(res.exception, MvcapInputError) and words in str(res.exception), (args, res.exception)
    res = runner.invoke(
        app, ["batch", str(tmp_path / "s"), "-o", str(tmp_path / "out"), "--filter", "kalman"]
    )  # a Literal: click's choice
    assert res.exit_code == 2 and "'kalman' is not one of" in res.output, res.output
    assert not (tmp_path / "out").exists()


def test_help_and_core_commands_do_not_import_dask():
    code = "import sys, mvcap.cli.main, mvcap.batch.driver; print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', 'dask_jobqueue')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_slurm_job_script_has_the_partition_cores_memory_walltime_and_gpus(tmp_path):
    pytest.importorskip("dask_jobqueue", reason="the job queues need the cluster extra: pip install 'mvcap[cluster]'")
    _touch(tmp_path / "s" / "calibration" / "rig.yaml")
    _touch(tmp_path / "s" / "T1" / "videos" / "cam01.mp4")
    args = [
        "batch",
        str(tmp_path / "s"),
        "-o",
        str(tmp_path / "out"),
        "--slurm",
        "--partition",
        "gpu",
        "--account",
        "lab42",
        "--cores",
        "8",
        "--memory",
        "32GB",
        "--walltime",
        "04:00:00",
        "--gpus",
        "1",
        "--threads",
        "2",
        "--job-directive",
        "--constraint=avx2",
        "--job-script",
    ]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    script = res.stdout
    for line in (
        "#SBATCH -p gpu",
        "#SBATCH -A lab42",
        "#SBATCH -n 1",
        "#SBATCH --cpus-per-task=8",
        "#SBATCH --mem=30G",
        "#SBATCH -t 04:00:00",
        "#SBATCH --gres=gpu:1",
        "#SBATCH --constraint=avx2",
        "export OMP_NUM_THREADS=2",
        "--resources cpu=8",
        sys.executable,
    ):
        assert line in script, (line, script)
    assert not (tmp_path / "out").exists()  # nothing submitted, nothing written
    res = runner.invoke(app, [*args[:-1], "--pbs", "--job-script"])
    assert res.exit_code != 0 and "choose one of" in str(res.exception)


# --- end to end on tiny synthetic captures ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    """Two tiny synthetic captures (3 cameras, 0.6 s, 192x144) made by ``mvcap synth``, and each one's ``mvcap run`` reference
    with one thread (torch and detector), as the batches below run each trial."""
    root = tmp_path_factory.mktemp("batch_captures")
    made = {}
    for seed in (3, 4):
        cap = root / f"synth{seed}"
        res = runner.invoke(
            app, ["synth", str(cap), "--cameras", "3", "--seconds", "0.6", "--size", "192x144", "--seed", str(seed)]
        )
        assert res.exit_code == 0, res.output
        ref = root / f"ref{seed}"
        # with the batch's thread count (1 per trial): the fit's float sums, hence its last digits, depend on torch's threads
        out = subprocess.run(
            [
                *MVCAP,
                "run",
                *map(str, sorted(cap.glob("*.mp4"))),
                "--calib",
                str(cap / "rig.yaml"),
                "-o",
                str(ref),
                "--export",
                EXPORT,
                "--threads",
                "1",
            ],
            capture_output=True,
            text=True,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
        )
        assert out.returncode == 0, out.stderr[-2000:]
        made[seed] = {"dir": cap, "ref": ref}
    return made


def _session(root: Path, captures: dict, trials: dict[str, int], broken: tuple[str, ...] = ()) -> Path:
    """A Pose2Sim-layout session with a participant per capture (``P3``, ``P4``), each with its capture's calibration
    folder; ``trials``: {trial: capture seed}; ``broken``: trials whose cam02.mp4 is garbage."""
    for tid, seed in trials.items():
        cap = captures[seed]["dir"]
        part = root / f"P{seed}"
        (part / "calibration").mkdir(parents=True, exist_ok=True)
        shutil.copy(cap / "rig.yaml", part / "calibration" / "rig.yaml")
        vids = part / tid / "videos"
        vids.mkdir(parents=True)
        for v in sorted(cap.glob("*.mp4")):
            shutil.copy(v, vids / v.name)
        if tid in broken:
            (vids / "cam02.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + os.urandom(2000))
    return root


def _same_arrays(run: Path, ref: Path) -> None:
    a, b = np.load(run / "smpl.npz", allow_pickle=False), np.load(ref / "smpl.npz", allow_pickle=False)
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
    assert (run / "keypoints.trc").read_bytes() == (ref / "keypoints.trc").read_bytes()


def _no_half_files(out: Path) -> None:
    assert not (out / ".partial").exists()
    assert not [p for p in out.rglob("*.part")]


def _csv(out: Path) -> dict[str, dict]:
    with open(out / "study.csv", newline="") as fh:
        return {r["trial"]: r for r in csv.DictReader(fh)}


@pytest.mark.slow
def test_local_batch_equals_mvcap_run_fails_a_broken_video_alone_and_resumes(tmp_path, captures):
    s = _session(tmp_path / "session", captures, {"walk": 3, "squat": 4, "bad": 4}, broken=("bad",))
    out = tmp_path / "study"
    res = subprocess.run(
        [*MVCAP, "batch", str(s), "-o", str(out), "--workers", "2", "--threads", "1", "--export", EXPORT, "--json"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 1, res.stderr[-3000:]  # one trial failed, the others ran
    summary = json.loads(res.stdout)
    assert summary["failed"] == ["P4_bad"] and summary["counts"] == {"done": 2, "skipped": 0, "failed": 1}
    rows = _csv(out)
    assert rows["P4_bad"]["status"] == "failed" and "cam02.mp4" in rows["P4_bad"]["error"], rows["P4_bad"]
    assert "failed: P4_bad" in res.stderr
    for tid, seed in (("P3_walk", 3), ("P4_squat", 4)):
        assert (
            rows[tid]["status"] == "done" and int(rows[tid]["valid_frames"]) > 0 and float(rows[tid]["stature_m"]) > 1.3
        )
        # per-camera errors, empty where the tiny 192x144 view lost the person (seed 4's cam01 is borderline)
        reproj = [float(v) for k, v in rows[tid].items() if k.startswith("reproj_px_") and v]
        assert len(reproj) >= 2 and max(reproj) < 10 and rows[tid]["report"] == f"{tid}/report.html"
        _same_arrays(out / tid, captures[seed]["ref"])
        assert "fit: " in (out / tid / "mvcap.log").read_text()  # the trial's own log
    study = json.loads((out / "study.json").read_text())
    assert [t["trial"] for t in study["trials"]] == ["P3_walk", "P4_bad", "P4_squat"]
    html = (out / "index.html").read_text()
    assert 'href="P3_walk/report.html"' in html and "P4_bad" in html
    # the broken video was refused before any stage ran: no run folder, no attempt kept, nothing half-made
    assert not (out / "P4_bad").exists() and rows["P4_bad"]["run"] == ""
    _no_half_files(out)

    # an interrupted trial: its folder is gone and an attempt stopped after detection is left in .partial
    shutil.rmtree(out / "P4_squat")
    (s / "P4" / "bad" / "videos" / "cam02.mp4").unlink()
    shutil.copy(captures[4]["dir"] / "cam02.mp4", s / "P4" / "bad" / "videos" / "cam02.mp4")  # the video is fixed
    attempt = out / ".partial" / "P4_squat.interrupted"
    videos = sorted(map(str, (s / "P4" / "squat" / "videos").glob("*.mp4")))
    r = subprocess.run(
        [
            *MVCAP,
            "run",
            *videos,
            "--calib",
            str(s / "P4" / "calibration" / "rig.yaml"),
            "-o",
            str(attempt),
            "--export",
            EXPORT,
            "--until",
            "detect",
            "--threads",
            "1",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    detected = json.loads((attempt / "run.json").read_text())["stages"]["detect"]["started"]
    res = subprocess.run(
        [*MVCAP, "batch", str(s), "-o", str(out), "--workers", "2", "--threads", "1", "--export", EXPORT],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert "resuming 1 interrupted trial(s): P4_squat" in res.stderr
    assert "P3_walk: finished earlier, skipped" in res.stderr
    rows = _csv(out)
    assert {t: r["status"] for t, r in rows.items()} == {"P3_walk": "skipped", "P4_squat": "done", "P4_bad": "done"}
    manifest = json.loads((out / "P4_squat" / "run.json").read_text())
    assert (
        manifest["stages"]["detect"]["started"] == detected
    )  # resumed: the interrupted attempt's detections were kept
    _same_arrays(out / "P4_squat", captures[4]["ref"])
    _same_arrays(out / "P4_bad", captures[4]["ref"])
    _no_half_files(out)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(predicate, what: str, cap_s: float = 1800.0):
    """Poll ``predicate()`` until it is true (an event, not a time); ``cap_s`` is only a safety net against a hung
    child, far above what a busy machine needs."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < cap_s:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"no sign of {what} after {cap_s:.0f} s")


def _kill_groups(procs) -> None:
    """Kill each child's process group (they start with ``start_new_session=True``) and reap the children."""
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass  # that group has exited
    for p in procs:
        p.wait()


@pytest.mark.slow
def test_dask_scheduler_two_workers_one_killed_mid_batch(tmp_path, captures):
    distributed = pytest.importorskip("distributed", reason="needs the cluster extra: pip install 'mvcap[cluster]'")
    from mvcap.batch.executors import check_shared_filesystem
    from mvcap.batch.study import Trial

    bindir = Path(sys.executable).parent
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "MVCAP_HOME": os.environ["MVCAP_HOME"]}
    procs = [
        subprocess.Popen(
            [str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
    ]
    try:
        workers = [
            subprocess.Popen(
                [
                    str(bindir / "dask"),
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--name",
                    f"w{i}",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                env=env,
                start_new_session=True,
            )
            for i in range(2)
        ]
        procs += workers
        s = _session(tmp_path / "session", captures, {"a": 3, "b": 4, "c": 3, "d": 4})
        out = tmp_path / "study"
        with distributed.Client(address, timeout=600) as client:  # safety nets, far above what a busy machine needs
            client.wait_for_workers(2, timeout=600)
            # the shared-filesystem check, on the real workers: a path they cannot see is named, with the worker
            with pytest.raises(MvcapInputError, match="cannot see /nonexistent/rig.yaml"):
                out.mkdir()
                check_shared_filesystem(client, [Trial("x", Path("/nonexistent/rig.yaml"))], out)
            out.rmdir()
        batch = subprocess.Popen(
            [*MVCAP, "batch", str(s), "-o", str(out), "--scheduler", address, "--threads", "1", "--export", EXPORT],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,
        )
        procs.append(batch)
        # kill worker 0 while both workers are inside a trial (two attempt folders with a run.json)
        _wait_for(
            lambda: (
                batch.poll() is not None
                or (out / ".partial").is_dir()
                and len([p for p in (out / ".partial").iterdir() if (p / "run.json").is_file()]) >= 2
            ),
            "two trials in progress",
        )
        assert batch.poll() is None, (
            f"the batch ended before two trials were in progress: {batch.communicate()[1][-3000:]}"
        )
        workers[0].send_signal(signal.SIGKILL)
        workers[0].wait()
        stdout, stderr = batch.communicate(timeout=1800)  # a safety net: the batch's end is the event waited for
        assert batch.returncode == 0, stderr[-3000:]
    finally:
        _kill_groups(procs)
    rows = _csv(out)
    assert {t: r["status"] for t, r in rows.items()} == {f"P{3 + (i % 2)}_{t}": "done" for i, t in enumerate("abcd")}
    hosts = json.loads((out / "study.json").read_text())
    assert hosts["counts"] == {"done": 4, "skipped": 0, "failed": 0}
    for tid, r in rows.items():
        _same_arrays(out / tid, captures[int(tid[1])]["ref"])
    assert sorted(p.name for p in out.iterdir()) == [
        "P3_a",
        "P3_c",
        "P4_b",
        "P4_d",
        "index.html",
        "study.csv",
        "study.json",
    ]
    _no_half_files(out)


#: Pose2Sim's Demo_Batch as the batch tests run it: smpl.npz only, one torch and detector thread per trial
DEMO_BATCH_ARGS = ["--export", "npz", "--threads", "1", "--json"]


@pytest.fixture(scope="module")
def demo_batch(tmp_path_factory) -> tuple[Path, Path]:
    """(Pose2Sim's Demo_Batch session, its local batch on 2 workers): skipped, saying why, without the demo."""
    demo = pose2sim_demo("Demo_Batch")
    out = tmp_path_factory.mktemp("demo_batch") / "local"
    r = subprocess.run(
        [*MVCAP, "batch", str(demo), "-o", str(out), "--workers", "2", *DEMO_BATCH_ARGS], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return demo, out


@pytest.mark.slow
def test_pose2sim_demo_batch_session_runs_both_trials_with_its_shared_calibration(demo_batch):
    demo, out = demo_batch
    res = runner.invoke(app, ["batch", str(demo), "--list", "--json"])
    assert res.exit_code == 0, res.output
    found = json.loads(res.stdout)["trials"]
    assert [t["trial"] for t in found] == ["Trial_1", "Trial_2"]
    assert {t["calib"] for t in found} == {str(demo / "calibration" / "Calib.qca.txt")}
    rows = _csv(out)
    t1 = rows["Trial_1"]  # one person: fitted in every frame
    assert (
        int(t1["valid_frames"]) == int(t1["frames"]) == 100
        and float(t1["median_reproj_error_px"]) < 20
        and 1.5 < float(t1["stature_m"]) < 1.9
    ), t1
    # Trial_2 has two participants (and an experimenter) in view: the subject is found in every view and fitted alone
    t2 = rows["Trial_2"]
    assert (
        t2["status"] == "done"
        and int(t2["valid_frames"]) == int(t2["frames"]) == 100
        and float(t2["median_reproj_error_px"]) < 20
    ), t2
    for tid in ("Trial_1", "Trial_2"):
        assert json.loads((out / tid / "run.json").read_text())["inputs"]["calibration"]["path"] == str(
            demo / "calibration" / "Calib.qca.txt"
        )
    _no_half_files(out)


@pytest.mark.slurm
@pytest.mark.slow
def test_pose2sim_demo_batch_on_slurm_equals_the_local_batch(slurm, demo_batch, tmp_path):
    """Issue 31: the real demo session through `mvcap batch --slurm` (2 jobs of 1 core, every connection on
    127.0.0.1): study.csv and every smpl.npz array as the local batch's with the same threads, each trial's job and
    node recorded."""
    from slurm_fixtures import node_name, same_as_local

    demo, local = demo_batch
    out = tmp_path / "slurm"
    jobs = ["--slurm", "--interface", "lo", "--jobs", "2", "--cores", "1", "--memory", "3GB", "--walltime", "00:20:00"]
    r = subprocess.run(
        [*MVCAP, "batch", str(demo), "-o", str(out), *jobs, *DEMO_BATCH_ARGS],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    same_as_local(out, local, ["Trial_1", "Trial_2"])
    record = json.loads((out / "study.json").read_text())
    assert {t["trial"] for t in record["trials"]} == {"Trial_1", "Trial_2"}
    assert all(t["slurm_job_id"] and t["slurm_node"] == node_name() for t in record["trials"]), record["trials"]
    _no_half_files(out)
