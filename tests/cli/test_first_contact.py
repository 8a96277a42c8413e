"""What a lab meets first (issue 26): the terminal and logs, ``--json``, quality.json, report.html on a phone,
the wheel's licence and metadata, the README's links, the demo fetcher's ``--help``.

The CLI tests run ``mvcap`` as a child process where the terminal matters (a pipe, a pseudo-terminal), on a
tiny synthetic capture (8 frames of 2D keypoints in 4 views). A child waits for events, with caps that are
safety nets only, and its process group is killed in ``finally``.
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
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import write_keypoint_capture
from mvcap.cli.main import entry

REPO = Path(__file__).resolve().parents[2]
MVCAP = [sys.executable, "-c", "from mvcap.cli.main import entry; entry()"]
#: the longest a child may take: a safety net against a hung child (the runs take seconds), never a measure of speed
CAP_S = 1800
ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b[()][0-9A-Za-z]|\r")


@pytest.fixture(scope="module")
def npz_capture(tmp_path_factory):
    """A synthetic body's 2D keypoints in 4 views (npz/CAM.npz) and its rig.yaml."""
    root = tmp_path_factory.mktemp("first_contact")
    write_keypoint_capture(root, "npz")
    return root


def run_args(capture: Path, out: Path, *extra) -> list[str]:
    return [
        "run",
        "--calib",
        str(capture / "rig.yaml"),
        "--keypoints",
        str(capture / "npz"),
        "--fps",
        "30",
        "--no-refine",
        "-o",
        str(out),
        *extra,
    ]


def call(args) -> tuple[int, str, str]:
    """``mvcap ARGS`` through the real entry point in this process: (exit code, stdout, stderr)."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), pytest.raises(SystemExit) as exc:
        entry([str(a) for a in args])
    return exc.value.code, out.getvalue(), err.getvalue()


def child_env(**extra) -> dict:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("COLUMNS", "LINES", "FORCE_COLOR", "NO_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE")
    }
    return {**env, **extra}


def kill_group(proc: subprocess.Popen) -> None:
    """Kill what is left of ``proc``'s process group (started with ``start_new_session=True``) and reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass  # the group has exited
    proc.wait()


def run_capped(cmd: list[str], env: dict | None = None) -> tuple[int, str, str]:
    """``cmd`` as a child in a process group of its own, stdout and stderr piped, its group killed when it ends or
    after CAP_S: (exit code, stdout, stderr)."""
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True
    )
    try:
        out, err = proc.communicate(timeout=CAP_S)
    finally:
        kill_group(proc)
    return proc.returncode, out, err


def run_piped(args: list[str], env: dict, cwd: Path) -> tuple[int, str, str]:
    """``mvcap ARGS`` as a child with stdout and stderr to files (not a terminal): (exit code, stdout, stderr)."""
    out, err = cwd / "stdout.txt", cwd / "stderr.txt"
    with open(out, "w") as fo, open(err, "w") as fe:
        proc = subprocess.Popen([*MVCAP, *args], stdout=fo, stderr=fe, env=env, start_new_session=True)
        try:
            proc.wait(timeout=CAP_S)
        finally:
            kill_group(proc)
    return proc.returncode, out.read_text(), err.read_text()


def run_in_pty(args: list[str], env: dict) -> tuple[int, str]:
    """``mvcap ARGS`` as a child on a pseudo-terminal (stdin, stdout and stderr): (exit code, everything it wrote)."""
    import pty
    import select

    master, slave = pty.openpty()
    proc = subprocess.Popen([*MVCAP, *args], stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True)
    os.close(slave)
    chunks = []
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < CAP_S:
            ready, _, _ = select.select([master], [], [], 1.0)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: every end of the terminal is closed, the child has exited
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
    finally:
        kill_group(proc)
        os.close(master)
    return proc.returncode, b"".join(chunks).decode("utf-8", "replace")


# --- the terminal and logs ----------------------------------------------------------------------------------


def test_the_fit_progress_bar_ends_complete_on_a_terminal(npz_capture, tmp_path):
    """On success the fit's bar ends at its count done (100 %, rich's finished colour), not at the share of the
    evaluation budget an early-converging fit used (it ended at 86 % in red)."""
    env = child_env(TERM="xterm-256color", COLORTERM="truecolor", COLUMNS="200")
    code, text = run_in_pty(run_args(npz_capture, tmp_path / "run"), env)
    assert code == 0, text[-3000:]
    bars = [
        line
        for line in text.replace("\r", "\n").split("\n")
        if re.search(r"fitting.*\d+/\d+ evaluations", ANSI.sub("", line))
    ]
    assert bars, text[-3000:]
    last = bars[-1]  # the bar as it was left on the screen
    done, total = map(int, re.findall(r"(\d+)/(\d+) evaluations", ANSI.sub("", last))[-1])
    assert done == total, f"the fit's bar ended at {done}/{total}: {ANSI.sub('', last)!r}"
    assert "249;38;114" not in last, "the last bar is drawn in rich's unfinished (red) style"


def test_logs_are_never_wrapped_outside_a_terminal(npz_capture, tmp_path):
    """stderr to a file: a long path stays on one line (rich wrapped at 80 columns), and the fit's progress
    says it is done."""
    out = tmp_path / ("a_long_folder_name_for_the_lab_trial_" * 3) / "trial_with_a_long_name"
    code, _, err = run_piped(run_args(npz_capture, out), child_env(), tmp_path)
    assert code == 0, err
    done = [line for line in err.splitlines() if line.startswith("done:")]
    assert done and str(out) in done[0], err
    assert any(len(line) > 80 for line in err.splitlines())
    fitting = [line for line in err.splitlines() if line.startswith("fitting:")]
    assert fitting and "done" in fitting[-1], err


def test_litert_info_line_stays_out_of_stderr(tmp_path):
    """The bundled detector on a real (tiny) video: no "INFO: Created TensorFlow Lite XNNPACK delegate" line,
    which LiteRT's C++ runtime wrote into the detection bar."""
    from conftest import circle_rig
    from mvcap.calib.io import save_rig
    from mvcap.detect import models as M
    from mvcap.errors import MvcapInputError
    from mvcap.io.video import write_video

    home = os.environ["MVCAP_HOME"]  # the tests' model cache (conftest)
    if M.installed_paths() is None:
        try:
            M.fetch()
        except MvcapInputError as e:
            pytest.skip(f"BlazePose model files are absent and could not be fetched: {e}")
    rig = circle_rig(2)
    rng = np.random.default_rng(0)
    videos = []
    for cam in rig:
        p = tmp_path / f"{cam.name}.mp4"
        write_video(p, [(rng.random((48, 64, 3)) * 255).astype(np.uint8) for _ in range(3)], fps=25)
        videos.append(str(p))
    save_rig(rig, tmp_path / "rig.yaml")
    code, _, err = run_piped(
        ["detect", *videos, "--calib", str(tmp_path / "rig.yaml"), "-o", str(tmp_path / "out")],
        child_env(MVCAP_HOME=home),
        tmp_path,
    )
    assert code == 0, err
    assert (tmp_path / "out" / "detections").is_dir()
    assert "TensorFlow Lite" not in err and "INFO:" not in err, err


def test_litert_lines_other_than_info_still_reach_stderr(capfd):
    """What the C++ runtime writes to fd 2 while an interpreter is made: its INFO lines are dropped, a warning or
    an error is passed on."""
    from mvcap.detect.blazepose import _without_litert_info

    with _without_litert_info():
        os.write(2, b"INFO: Created TensorFlow Lite XNNPACK delegate for CPU.\nERROR: something LiteRT says\n")
    os.write(2, b"after\n")
    err = capfd.readouterr().err
    assert "INFO:" not in err and "ERROR: something LiteRT says" in err and err.rstrip().endswith("after")


# --- --json and quality.json --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def finished(npz_capture, tmp_path_factory):
    """A finished run of the capture with --json: (run folder, the JSON summary)."""
    out = tmp_path_factory.mktemp("finished") / "run"
    code, stdout, err = call(run_args(npz_capture, out, "--json"))
    assert code == 0, err
    return out, json.loads(stdout)


def test_json_success_says_ok_and_gives_the_fit_error(finished, npz_capture, tmp_path):
    out, summary = finished
    assert summary["ok"] is True and next(iter(summary)) == "ok"
    q = json.loads((out / "quality.json").read_text())
    fit = summary["fit"]
    assert fit["frames"] == q["frames"] == 8 and fit["valid_frames"] == q["valid_frames"] > 0
    assert fit["median_reproj_error_px"] == pytest.approx(q["median_reproj_error_px"], abs=1e-9)
    assert 0 < fit["median_reproj_error_px"] < 10
    # other commands too, and a failure still says false
    code, stdout, _ = call(["calib", "show", npz_capture / "rig.yaml", "--json"])
    assert code == 0 and json.loads(stdout)["ok"] is True
    code, stdout, _ = call(["calib", "show", tmp_path / "absent.yaml", "--json"])
    assert code == 2 and json.loads(stdout)["ok"] is False


def test_quality_json_gives_the_stature(finished):
    from mvcap.body import BodyModel
    from mvcap.export.smpl_npz import load_smpl_npz

    out, _ = finished
    q = json.loads((out / "quality.json").read_text())
    betas = np.asarray(load_smpl_npz(out / "smpl.npz").betas, np.float32)
    expected = float(BodyModel.load().stature(betas[None])[0])
    assert q["stature_m"] == pytest.approx(expected, abs=1e-4)
    assert 0.5 < q["stature_m"] < 2.6  # a human stature
    assert "stature 1." in (out / "report.html").read_text()


def test_sync_error_is_exactly_zero_where_the_frames_coincide():
    """samples/synth4's rate and offsets: 25 fps cameras started -0.04, +0.16, -0.12 s after the first, whose
    frames fall exactly on the output frames; the error was 4.4e-13 ms of float noise."""
    from mvcap.io.timeline import build_sync_table

    stamps = [np.arange(100) / 25.0 for _ in range(4)]
    table = build_sync_table(stamps, ["a", "b", "c", "d"], offsets=[0.0, -0.04, 0.16, -0.12])
    assert np.nanmax(table.dt) == 0.0


def test_the_sync_plot_draws_no_float_noise():
    """|Δt| of a few 1e-13 ms (sync.npz files written before the rounding): a flat line at 0 with plain ticks."""
    from mvcap.report.html import _sync_error_ms
    from mvcap.report.svg import line_plot
    from mvcap.io.timeline import SyncTable

    t = np.arange(6) / 25.0
    dt = np.array([0.0, 4.4e-16, 8.9e-16, 0.0, 4.4e-16, 0.0])[:, None]
    table = SyncTable(("a",), t, np.zeros((6, 1), np.int64), dt, 25.0, np.zeros(1), np.full(1, 25.0))
    assert (_sync_error_ms(table) == 0).all()
    svg = line_plot({"a": (t, 1000 * dt[:, 0])}, "sync", "time (s)", "|Δt| (ms)", y_floor=0.0)  # even unrounded
    labels = re.findall(r'text-anchor="end">([^<]*)<', svg)
    assert labels and not any("e-" in s for s in labels), labels
    assert "-" not in "".join(labels), labels  # |Δt| cannot be negative: the axis starts at 0


def test_swap_counts_add_up():
    """A view-frame where legs and upper body were both swapped back counts once in each total (it made 30
    against 13 + 18)."""
    from mvcap.geometry.triangulation import Triangulation

    groups = np.zeros((5, 2), np.uint8)
    groups[0, 0], groups[1, 0], groups[2, 1], groups[3, 1] = 1, 2, 3, 2  # legs, upper body, both, upper body
    T, V = groups.shape
    tri = Triangulation(
        np.zeros((T, 3)),
        np.ones(T, bool),
        np.zeros((T, 2, 4)),
        np.ones((T, V)),
        np.full(T, V),
        np.zeros(T, np.uint8),
        groups,
        ("a", "b"),
        "blazepose33",
        np.arange(T) / 30.0,
    )
    s = tri.summary()
    assert s["swaps_fixed"] == 4
    assert s["swaps_fixed_by_group"] == {"legs": 1, "upper_body": 2, "whole_body": 1}
    assert sum(s["swaps_fixed_by_group"].values()) == s["swaps_fixed"]


def test_per_camera_swaps_add_up_to_the_total_in_a_run(finished):
    out, _ = finished
    q = json.loads((out / "quality.json").read_text())
    total = q["triangulation"]["swaps_fixed"]
    assert (
        sum(c["swaps_fixed"] for c in q["cameras"].values())
        == total
        == sum(q["triangulation"]["swaps_fixed_by_group"].values())
    )


# --- report.html on a phone ---------------------------------------------------------------------------------


def test_report_html_fits_a_phone(finished):
    out, _ = finished
    html = (out / "report.html").read_text()
    assert '<meta name="viewport" content="width=device-width, initial-scale=1">' in html
    svgs = re.findall(r"<svg\b[^>]*>", html)
    assert svgs
    for tag in svgs:
        assert 'width="100%"' in tag and "viewBox=" in tag, tag
        assert not re.search(r'\b(width|height)="\d+"', tag), tag  # no fixed size in pixels
    assert not re.search(r">-0(\.0*)?<", html)


def test_ticks_never_read_minus_zero():
    from mvcap.report.svg import line_plot

    # an axis from just below 0: the old ticks began at ceil(lo / step) * step = -0.0
    svg = line_plot({"a": (np.arange(3.0), np.array([-0.1, 0.4, 1.6]))}, "t", "x", "y")
    labels = re.findall(r">(-?[\d.e+-]+)</text>", svg)
    assert "0" in labels and "-0" not in labels, labels
    from mvcap.report.svg import tick_label

    assert tick_label(-0.0) == "0" and tick_label(-1e-17) != "-0" and tick_label(-0.5) == "-0.5"


def test_report_html_has_no_horizontal_scroll_on_a_phone_in_chromium(finished, tmp_path):
    """Headless Chromium at its narrowest window (500 px: it does not go down to a phone's 390): the page is no
    wider than the window, the cameras' table scrolling in its own box (the plots were 844 px wide)."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if browser is None:
        pytest.skip("needs Chromium (apt-get install chromium)")
    out, _ = finished
    page = tmp_path / "measure.html"
    html = (out / "report.html").read_text()
    probe = "<script>document.title = 'width=' + document.documentElement.scrollWidth + ' window=' + window.innerWidth;</script></body>"
    page.write_text(html.replace("</body>", probe))
    _, dom, _ = run_capped(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--window-size=390,844", "--dump-dom", page.as_uri()]
    )
    width = re.search(r"<title>width=(\d+) window=(\d+)</title>", dom)
    assert width, dom[:2000]
    assert int(width[2]) <= 600 and int(width[1]) <= int(width[2]), (
        f"the report is {width[1]} px wide in a {width[2]} px window"
    )


# --- packaging ------------------------------------------------------------------------------------------------


def test_wheel_carries_the_licence_and_its_metadata(tmp_path):
    """The wheel as a user installs it: the full Apache-2.0 LICENSE inside, License-Expression (PEP 639) rather
    than the license table setuptools is dropping, classifiers for Python 3.10-3.13."""
    setuptools = pytest.importorskip("setuptools")
    if int(setuptools.__version__.split(".")[0]) < 77:
        pytest.skip(f"setuptools {setuptools.__version__}: the build needs setuptools>=77 (pyproject's build-system)")
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(REPO / name, src / name)
    shutil.copytree(REPO / "mvcap", src / "mvcap", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    built = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            ".",
            "-w",
            str(tmp_path / "dist"),
        ],
        cwd=src,
        capture_output=True,
        text=True,
    )
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    (wheel,) = (tmp_path / "dist").glob("mvcap-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        licence = [n for n in names if n.endswith(".dist-info/licenses/LICENSE")]
        assert licence, names[-20:]
        text = z.read(licence[0]).decode()
        meta = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "Apache License" in text and "Version 2.0, January 2004" in text and "END OF TERMS AND CONDITIONS" in text
    assert text == (REPO / "LICENSE").read_text()
    assert "License-Expression: Apache-2.0" in meta.splitlines()
    assert "License-File: LICENSE" in meta.splitlines()
    classifiers = {line.split(": ", 1)[1] for line in meta.splitlines() if line.startswith("Classifier: ")}
    for v in ("3.10", "3.11", "3.12", "3.13"):
        assert f"Programming Language :: Python :: {v}" in classifiers
    assert any(c.startswith("Operating System ::") for c in classifiers) and any(
        c.startswith("Topic :: Scientific/Engineering") for c in classifiers
    )
    assert not any(c.startswith("License ::") for c in classifiers)  # PEP 639: the expression, not a classifier


def test_readme_has_no_links_that_break_on_pypi():
    """PyPI shows README.md without the repository around it: a relative link (bench/RESULTS.md) leads nowhere.
    Files of the source tree are named as code instead."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    relative = [u for u in links if not re.match(r"(https?:|mailto:|#)", u)]
    assert not relative, relative


def test_fetch_script_help_prints_help_and_fetches_nothing(tmp_path):
    cache = tmp_path / "cache"
    env = child_env(MVCAP_DATA=str(cache), PIP_NO_INDEX="1")  # were it to fetch, pip would fail, offline
    code, out, err = run_capped([sys.executable, str(REPO / "scripts" / "fetch_pose2sim_demo.py"), "--help"], env)
    assert code == 0, err
    assert out.startswith("usage:") and "Pose2Sim" in out and "MVCAP_DATA" in out
    assert not cache.exists()
    code, _, err = run_capped([sys.executable, str(REPO / "scripts" / "fetch_pose2sim_demo.py"), "--bogus"], env)
    assert code == 2 and "unrecognized arguments" in err and not cache.exists()
