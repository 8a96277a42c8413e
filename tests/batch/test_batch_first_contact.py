"""``mvcap batch`` at first contact (issue 26): two batches into one folder, formulas in study.csv, an unquoted
list in a manifest row, a keypoint folder changed after its trial finished, names that look like rich markup,
a trial named like the batch's own files, a malformed ``--scheduler``, and the manifest's error messages.

The batches run on keypoint-only trials (a synthetic body's 2D keypoints in 4 views, 8 frames): a few seconds each.
"""

from __future__ import annotations

import csv
import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli, write_keypoint_capture

MVCAP = [sys.executable, "-m", "mvcap.cli.main"]
BATCH_ARGS = ["--threads", "1", "--export", "npz"]


def one_line(text: str) -> str:
    """stderr with rich's line breaks undone (a message is one paragraph)."""
    return " ".join(text.split())


@pytest.fixture(scope="module")
def keypoints(tmp_path_factory) -> dict:
    """Two trials' true 2D keypoints (CAM.npz per camera, 4 cameras, 8 frames) and their rig.yaml."""
    root = tmp_path_factory.mktemp("batch_kp")
    for seed in (3, 4):
        write_keypoint_capture(root, f"kp{seed}", seed=seed)
    return {"dir": root, "calib": root / "rig.yaml", "folders": [root / "kp3", root / "kp4"]}


def study(root: Path, keypoints: dict, trials: dict[str, int], header: str = "trial,keypoints,calib,fps") -> Path:
    """A manifest beside copies of the keypoint folders: {trial: 3 or 4 (which synthetic body)}."""
    import shutil

    root.mkdir(parents=True, exist_ok=True)
    shutil.copy(keypoints["calib"], root / "rig.yaml")
    lines = [header]
    for tid, seed in trials.items():
        shutil.copytree(keypoints["dir"] / f"kp{seed}", root / tid)
        lines.append(f"{tid},{tid},rig.yaml,30")
    manifest = root / "trials.csv"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def rows_of(out: Path) -> dict[str, dict]:
    with open(out / "study.csv", newline="") as fh:
        return {r["trial"]: r for r in csv.DictReader(fh)}


def wait_for(predicate, proc: subprocess.Popen, what: str, timeout: float = 600.0):
    """Poll ``predicate`` until true; fails at once when ``proc`` ends first (the timeout only guards a hang)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = predicate()
        if value:
            return value
        if proc.poll() is not None:
            raise AssertionError(
                f"the process ended (exit {proc.returncode}) before {what}: {proc.stderr.read()[-3000:]}"
            )
        time.sleep(0.05)
    raise AssertionError(f"no {what} after {timeout:.0f} s")


def lock_record(out: Path) -> dict | None:
    try:
        return json.loads((out / ".mvcap-batch.lock").read_text())
    except (OSError, ValueError):
        return None


# --- 2: one batch at a time in an output folder -----------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="pauses the first batch with SIGSTOP (POSIX)")
def test_second_batch_into_the_same_folder_is_refused_and_the_first_finishes_intact(tmp_path, keypoints):
    manifest = study(tmp_path / "s", keypoints, {"A": 3, "B": 4})
    out = tmp_path / "out"
    first = subprocess.Popen(
        [*MVCAP, "batch", str(manifest), "-o", str(out), *BATCH_ARGS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # the event: the first batch holds the lock (its record names it); pausing it there keeps it holding the lock
        # however fast or slow this machine is (its worker goes on with the trial meanwhile)
        wait_for(lambda: (lock_record(out) or {}).get("pid") == first.pid, first, "lock file of the first batch")
        first.send_signal(signal.SIGSTOP)
        try:
            second = subprocess.run(
                [*MVCAP, "batch", str(manifest), "-o", str(out), *BATCH_ARGS],
                capture_output=True,
                text=True,
                timeout=600,
            )
        finally:
            first.send_signal(signal.SIGCONT)
        msg = one_line(second.stderr)
        assert second.returncode == 2, second.stderr[-3000:]
        assert f"{out}: another mvcap batch is writing into this folder" in msg, msg
        assert f"PID {first.pid} on host {socket.gethostname()}" in msg, msg
        assert "nothing was changed" in msg and "another -o" in msg
        _, err = first.communicate(timeout=600)
        assert first.returncode == 0, err[-3000:]
    finally:
        if first.poll() is None:
            first.send_signal(signal.SIGCONT)
            first.kill()
            first.wait()
    assert {t: r["status"] for t, r in rows_of(out).items()} == {"A": "done", "B": "done"}
    for tid in "AB":  # each trial's run is whole: every stage done, its result readable
        run = json.loads((out / tid / "run.json").read_text())
        assert all(
            run["stages"][s]["status"] == "done" for s in ("inputs", "detect", "triangulate", "fit", "export")
        ), run["stages"]
        with np.load(out / tid / "smpl.npz", allow_pickle=False) as npz:
            assert npz["poses"].shape == (8, 72) and npz["valid"].all()
    assert sorted(p.name for p in out.iterdir()) == [
        "A",
        "B",
        "index.html",
        "study.csv",
        "study.json",
    ]  # no lock file, no .partial


def test_a_summary_file_half_written_by_a_crashed_batch_does_not_lock_the_folder_out(tmp_path, capsys):
    session = failing_session(tmp_path / "session", ("T1",))
    out = tmp_path / "out"
    out.mkdir()
    (out / ".study.csv.k2j4x9_q.csv.part").write_text("trial,sta")  # atomic_write_text's temporary name, left by a kill
    code, _, err = run_cli(["batch", session, "-o", out, *BATCH_ARGS], capsys)
    assert code == 1 and "holds files" not in err, err  # the trial failed (as it should); the folder was accepted
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "study.csv", "study.json"]
    (out / "thesis.part").write_text("mine")  # a file that is not mvcap's is still refused, and kept
    code, _, err = run_cli(["batch", session, "-o", out, *BATCH_ARGS], capsys)
    assert code == 2 and "thesis.part" in err and (out / "thesis.part").read_text() == "mine", err


@pytest.mark.slow
def test_a_killed_batch_leaves_no_lock_that_blocks_the_next(tmp_path, keypoints, capsys):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, pathlib\nfrom mvcap.batch.lock import batch_lock\n"
            "with batch_lock(pathlib.Path(sys.argv[1])):\n    print('locked', flush=True)\n    sys.stdin.read()\n",
            str(out),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        manifest = study(tmp_path / "s", keypoints, {"A": 3})
        code, _, err = run_cli(["batch", manifest, "-o", out, *BATCH_ARGS], capsys)
        assert code == 2 and f"PID {holder.pid}" in one_line(err), err
        holder.kill()  # SIGKILL: no clean-up ran, the lock file stays; the kernel released the lock
        holder.wait()
        assert lock_record(out)["pid"] == holder.pid
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()
    code, _, err = run_cli(["batch", manifest, "-o", out, *BATCH_ARGS], capsys)
    assert code == 0, err
    assert rows_of(out)["A"]["status"] == "done" and not (out / ".mvcap-batch.lock").exists()


# --- 5: no formulas in study.csv -----------------------------------------------------------------------------


def test_csv_cells_that_start_like_a_formula_are_neutralised_and_numbers_are_not():
    from mvcap.io.spreadsheet import csv_cell, csv_text

    for text in ("=1+2*3", "+1+2", "-2+3", "@SUM(A1:A2)", "\t=1", "\r=1", "-x", '=HYPERLINK("http://e.vil")'):
        assert csv_text(text) == "'" + text
    for text in ("A", "walk_01", "", "-12.5", "+3", "1e-05", "-.5", "'=1"):
        assert csv_text(text) == text
    assert [csv_cell(v, ".4g") for v in (-0.123456, -3, None, float("nan"), float("-inf"), True)] == [
        "-0.1235",
        "-3",
        "",
        "nan",
        "-inf",
        "True",
    ]


def failing_session(session: Path, names) -> Path:
    """A session of trials that fail at once (no keypoints, a calibration that is not one): their rows still name them."""
    (session / "calibration").mkdir(parents=True)
    (session / "calibration" / "rig.yaml").write_text("not: a rig\n")
    for name in names:
        (session / name / "pose").mkdir(parents=True)
    return session


def test_study_csv_has_no_formula_from_a_trial_folder_name(tmp_path, capsys):
    session = failing_session(tmp_path / "session", ("=1+2*3", "@SUM(1+1)", "-2+3"))
    out = tmp_path / "out"
    code, _, err = run_cli(["batch", session, "-o", out, *BATCH_ARGS], capsys)
    assert code == 1, err
    with open(out / "study.csv", newline="") as fh:
        cells = [c for row in csv.reader(fh) for c in row]
    assert not [c for c in cells if c[:1] in ("=", "+", "-", "@", "\t", "\r")], cells
    assert {"'=1+2*3", "'@SUM(1+1)", "'-2+3"} <= set(cells)
    trials = {t["trial"] for t in json.loads((out / "study.json").read_text())["trials"]}
    assert trials == {"=1+2*3", "@SUM(1+1)", "-2+3"}  # study.json keeps the names as they are


def test_study_csv_keeps_negative_numbers_as_numbers(tmp_path):
    from mvcap.batch.summary import write_summary

    rows = [
        {
            "trial": "A",
            "status": "done",
            "seconds": 1.5,
            "jitter_m_s2": -0.25,
            "frames": -3,
            "reproj_px": {"cam01": -1.0},
            "error": "-1+1",
        }
    ]
    write_summary(tmp_path, "s", rows, {})
    row = rows_of(tmp_path)["A"]
    assert (row["jitter_m_s2"], row["frames"], row["reproj_px_cam01"], row["error"]) == ("-0.25", "-3", "-1", "'-1+1")


# --- 14: a row with more cells than the header ----------------------------------------------------------------


def test_unquoted_list_in_a_manifest_row_is_refused_with_file_line_and_fix(tmp_path, keypoints, capsys):
    manifest = study(tmp_path / "s", keypoints, {"A": 3}, header="trial,keypoints,calib,fps,export")
    text = manifest.read_text().splitlines()
    manifest.write_text(
        "\n".join(["# two comment lines", "", text[0], text[1] + ",npz,trc,c3d"]) + "\n"
    )  # the row is line 4
    code, _, err = run_cli(["batch", manifest, "--list"], capsys)
    msg = one_line(err)
    assert code == 2, err
    assert f"{manifest}:4: 7 cells where the header has 5" in msg and "'export'" in msg and "trc,c3d" in msg, msg
    assert 'Quote a cell that holds commas, e.g. "npz,trc,c3d"' in msg
    manifest.write_text(
        "\n".join([text[0], text[1] + ', "npz,trc"']) + "\n"
    )  # quoted (after a space, as people type it): accepted
    code, out, err = run_cli(["batch", manifest, "--list", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["trials"][0]["export"] == ["npz", "trc"]


def test_manifest_line_numbers_count_comments_and_blank_lines(tmp_path, keypoints, capsys):
    manifest = study(tmp_path / "s", keypoints, {"A": 3})
    header, row = manifest.read_text().splitlines()
    manifest.write_text("\n".join(["# study of 2026", "", header, "# first", row, "", "B,missing,rig.yaml,30"]) + "\n")
    code, _, err = run_cli(["batch", manifest, "--list"], capsys)
    assert code == 2 and f"{manifest}:7: keypoints 'missing': not a folder" in one_line(err), err


# --- 15: a changed keypoint folder is not "finished earlier" --------------------------------------------------


@pytest.mark.slow
def test_trial_whose_keypoints_changed_is_run_again_not_skipped(tmp_path, keypoints, capsys):
    manifest = study(tmp_path / "s", keypoints, {"A": 3, "B": 4})
    out = tmp_path / "out"
    code, _, err = run_cli(["batch", manifest, "-o", out, *BATCH_ARGS], capsys)
    assert code == 0, err
    before = {t: np.load(out / t / "smpl.npz")["trans"] for t in "AB"}
    # the lab re-exports trial A's 2D keypoints into the same folder: every point moves by 4 px in cam01
    f = tmp_path / "s" / "A" / "cam01.npz"
    det = dict(np.load(f, allow_pickle=False))
    det["keypoints"] = det["keypoints"].copy()
    det["keypoints"][..., :2] += 4.0
    np.savez(f, **det)
    code, _, err = run_cli(["batch", manifest, "-o", out, *BATCH_ARGS], capsys)
    assert code == 0, err
    assert "B: finished earlier, skipped" in err and "A: finished earlier" not in err
    assert {t: r["status"] for t, r in rows_of(out).items()} == {"A": "done", "B": "skipped"}
    run = json.loads((out / "A" / "run.json").read_text())
    from mvcap.run.keys import folder_sha256

    assert run["inputs"]["keypoints"]["sha256"] == folder_sha256(tmp_path / "s" / "A")  # the run of the new keypoints
    assert "changed since the run" in (out / "A" / "mvcap.log").read_text()
    assert not np.array_equal(np.load(out / "A" / "smpl.npz")["trans"], before["A"])
    assert np.array_equal(np.load(out / "B" / "smpl.npz")["trans"], before["B"])
    assert sorted(p.name for p in out.iterdir()) == ["A", "B", "index.html", "study.csv", "study.json"]
    code, _, err = run_cli(["batch", manifest, "-o", out, *BATCH_ARGS], capsys)  # unchanged now: both skipped
    assert code == 0 and "A: finished earlier, skipped" in err and "B: finished earlier, skipped" in err, err
    # B's folder moved, its files the same: B runs again, and its stages are the ones already made (its run seeds the attempt)
    detected = json.loads((out / "B" / "run.json").read_text())["stages"]["detect"]["started"]
    (tmp_path / "s" / "B").rename(tmp_path / "s" / "B_moved")
    manifest.write_text(manifest.read_text().replace("B,B,", "B,B_moved,"))
    code, _, err = run_cli(["batch", manifest, "-o", out, *BATCH_ARGS], capsys)
    assert code == 0 and "B: done" in err, err
    run = json.loads((out / "B" / "run.json").read_text())
    assert run["stages"]["detect"]["started"] == detected and run["inputs"]["keypoints"]["path"] == str(
        tmp_path / "s" / "B_moved"
    )
    assert "changed since the run" not in (out / "B" / "mvcap.log").read_text()
    assert np.array_equal(np.load(out / "B" / "smpl.npz")["trans"], before["B"])


# --- internal errors that must be exit 2 -----------------------------------------------------------------------


def test_output_folder_that_cannot_be_made_is_exit_2(tmp_path, keypoints, capsys):
    manifest = study(tmp_path / "s", keypoints, {"A": 3})
    (tmp_path / "notes.txt").write_text("mine")
    out = tmp_path / "notes.txt" / "out"  # below a file
    code, _, err = run_cli(["batch", manifest, "-o", out, *BATCH_ARGS], capsys)
    assert (
        code == 2 and f"{out}: cannot make the study's output folder" in one_line(err) and "choose another -o" in err
    ), err
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_batch_list_prints_names_that_look_like_rich_markup_as_text(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")  # no path cut short
    session = tmp_path / "lab[" / "old]" / "session"  # its calibration's path holds '[/old]', a closing tag to rich
    (session / "calibration").mkdir(parents=True)
    (session / "calibration" / "rig.yaml").write_text("x")
    for name in ("[bold]run", "walk[", "[red]"):
        (session / name / "pose").mkdir(parents=True)
    code, out, err = run_cli(["batch", session, "--list"], capsys)
    assert code == 0, err
    for text in ("[bold]run", "walk[", "[red]", str(session / "calibration" / "rig.yaml")):
        assert text in out, (text, out)


def test_trial_named_like_the_batch_summary_is_refused(tmp_path, keypoints, capsys):
    manifest = study(tmp_path / "s", keypoints, {"A": 3})
    header, row = manifest.read_text().splitlines()
    manifest.write_text("\n".join([header, row, row.replace("A,", "Study.CSV,", 1)]) + "\n")
    code, _, err = run_cli(["batch", manifest, "--list"], capsys)
    msg = one_line(err)
    assert (
        code == 2
        and f"{manifest}:3: trial 'Study.CSV': the batch writes its own study.csv" in msg
        and "rename the trial" in msg
    ), msg
    session = tmp_path / "session"
    (session / "calibration").mkdir(parents=True)
    (session / "calibration" / "rig.yaml").write_text("x")
    (session / "index.html" / "pose").mkdir(parents=True)
    code, _, err = run_cli(["batch", session, "--list"], capsys)
    assert code == 2 and f"{session / 'index.html'}: trial 'index.html'" in one_line(err), err


@pytest.mark.parametrize(
    "address", ["nonsense-address", "tcp://host", "tcp://host:port", "http://h:8786", "tcp://h:99999", ":8786"]
)
def test_malformed_scheduler_address_is_exit_2_naming_the_flag_and_the_form(tmp_path, keypoints, capsys, address):
    manifest = study(tmp_path / "s", keypoints, {"A": 3})
    code, _, err = run_cli(["batch", manifest, "-o", tmp_path / "out", "--scheduler", address], capsys)
    msg = one_line(err)
    assert code == 2 and f"--scheduler {address!r}: not a Dask scheduler address; expected tcp://HOST:PORT" in msg, msg
    assert not (tmp_path / "out").exists()


def test_scheduler_address_forms_dask_accepts_pass_the_check():
    from mvcap.batch.executors import check_scheduler_address

    for address in (
        "tcp://127.0.0.1:8786",
        "10.0.0.5:8786",
        "tls://sched.lab.org:8786",
        "tcp://[::1]:8786",
        "ws://node-7:8786",
    ):
        check_scheduler_address(address)


@pytest.mark.parametrize(
    "body, words",
    [
        ("trial,videos,calib,\nA,x.mp4,rig.yaml,\n", [":1: unknown column(s) ''", "trailing comma"]),
        ("trial,calib,calib\nA,rig.yaml,rig.yaml\n", [":1: column(s) calib appear twice", "keep one"]),
        (
            "trial;keypoints;calib\nA;kp;rig.yaml\n",
            [":1: unknown column(s) 'trial;keypoints;calib'", "comma-separated"],
        ),
        ("trial,videos\nA,x.mp4\n", [":1: no 'calib' column"]),
        ("trial,keypoints,calib\nA,kp,\n", [":2: calib is empty", "calibration file"]),
        ("trial,keypoints,calib\nA,kp,nope.yaml\n", [":2: calib 'nope.yaml': no such file", "manifest's folder"]),
        ("trial,keypoints,calib\nA,,rig.yaml\n", [":2: trial 'A' has neither videos nor keypoints", "fill its videos"]),
        (
            "trial,keypoints,calib\nA,nope,rig.yaml\n",
            [":2: keypoints 'nope': not a folder", "OpenPose JSON or CAM.npz"],
        ),
        (
            "trial,keypoints,calib\n../" + "x" * 500 + ",kp,rig.yaml\n",
            [":2: trial '../xxxxxxxx", "...'", "letters, digits"],
        ),
        ('trial,keypoints,calib\nA,"kp,rig.yaml\n', [":2: not a CSV row", "quotes"]),
        ("# nothing\n\n", ["empty manifest", "header line"]),
    ],
)
def test_manifest_errors_name_the_file_the_line_and_the_fix(tmp_path, capsys, body, words):
    (tmp_path / "kp").mkdir()
    (tmp_path / "rig.yaml").write_text("x")
    manifest = tmp_path / "m.csv"
    manifest.write_text(body)
    code, _, err = run_cli(["batch", manifest, "--list"], capsys)
    msg = one_line(err)
    assert code == 2, err
    assert f"{manifest}" in msg and len(msg) < 700, msg  # a 500-character cell is not copied whole
    for w in words:
        assert w in msg, (w, msg)


# --- a calibration refused in a batch: the advice it prints works there ---------------------------------------------


def test_batch_takes_the_units_and_calib_checks_its_calibration_advice_names(tmp_path, keypoints, capsys):
    """A rig.yaml in millimetres that says nothing of its unit: each trial is refused with "pass --units mm",
    and ``mvcap batch`` takes that flag (it had neither --units nor --no-calib-checks, so the advice was false)."""
    import dataclasses

    from mvcap.calib.camera import Rig
    from mvcap.calib.io import load_rig, save_rig

    manifest = study(tmp_path / "s", keypoints, {"t1": 3})
    rig = load_rig(tmp_path / "s" / "rig.yaml")
    save_rig(Rig([dataclasses.replace(c, t=np.asarray(c.t) * 1000.0) for c in rig]), tmp_path / "s" / "rig.yaml")
    code, _, err = run_cli(["batch", manifest, "-o", tmp_path / "out", "--estimator", "none", "--no-refine"], capsys)
    assert code == 1
    assert "--units mm" in rows_of(tmp_path / "out")["t1"]["error"]
    code, _, err = run_cli(
        ["batch", manifest, "-o", tmp_path / "out", "--estimator", "none", "--no-refine", "--units", "mm"], capsys
    )
    assert code == 0, err
    assert rows_of(tmp_path / "out")["t1"]["status"] == "done"
    code, _, err = run_cli(["batch", manifest, "-o", tmp_path / "out2", "--units", "km"], capsys)
    assert code == 2 and "--units km" in one_line(err)
