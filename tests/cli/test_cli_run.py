"""End to end through the CLI: `mvcap sync` and `mvcap run` on tiny captures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import circle_rig, counter_frames, frame_number, run_cli
from mvcap.io.timeline import SyncTable, iter_synced_frames
from mvcap.io.video import write_video


@pytest.fixture
def staggered_capture(tmp_path, write_rig_yaml):
    """Four cameras that started at global frames 0, 3, 1, 5 (offsets in rig.yaml); cam03 dropped global frame 12."""
    fps = 25.0
    starts = [0, 3, 1, 5]
    rig = circle_rig()
    rig = type(rig)(tuple(c.with_(time_offset=s / fps) for c, s in zip(rig, starts)), source=rig.source)
    videos = []
    for cam, s in zip(rig, starts):
        imgs, times = counter_frames(24, start=s), np.arange(24) / fps
        if cam.name == "cam03":
            drop = 12 - s
            imgs, times = imgs[:drop] + imgs[drop + 1 :], np.delete(times, drop)
        p = tmp_path / "videos" / f"{cam.name}.mp4"
        p.parent.mkdir(exist_ok=True)
        write_video(p, imgs, fps=fps, timestamps=times)
        videos.append(p)
    return {"videos": videos, "calib": write_rig_yaml(rig), "starts": starts, "fps": fps, "dir": tmp_path}


def test_sync_command_gives_the_right_table(staggered_capture, capsys):
    cap = staggered_capture
    out = cap["dir"] / "sync.npz"
    code, stdout, err = run_cli(["sync", *cap["videos"], "--calib", cap["calib"], "-o", out, "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["frames"] == 19 and summary["fps"] == pytest.approx(25.0)
    table = SyncTable.load(out)
    glob = np.arange(5, 24)  # global frames every camera covers: 5 .. 23
    np.testing.assert_allclose(table.times, glob / cap["fps"], atol=1e-9)
    for v, s in enumerate(cap["starts"]):
        expected = glob - s
        if v == 2:
            expected = np.where(glob < 12, expected, expected - 1)
            expected[glob == 12] = -1
        np.testing.assert_array_equal(table.source_index[:, v], expected)
    # the images delivered for each output frame all show the same global frame
    for t, images in iter_synced_frames(cap["videos"], table):
        for img in images:
            assert img is None or frame_number(img) == glob[t]
    assert [r["missing"] for r in summary["cameras"]] == [0, 0, 1, 0]


def test_sync_offset_option_overrides_calibration(staggered_capture, capsys):
    cap = staggered_capture
    out = cap["dir"] / "s2.npz"
    code, _, err = run_cli(
        ["sync", *cap["videos"], "--calib", cap["calib"], "-o", out, "--offset", "cam02=0.2"], capsys
    )
    assert code == 0, err
    assert SyncTable.load(out).offsets[1] == pytest.approx(0.2)


def test_run_from_keypoints_writes_every_output_and_skips_on_rerun(keypoint_capture, capsys, tmp_path):
    from mvcap.eval.metrics import evaluate_joints
    from mvcap.export.smpl_npz import load_smpl_npz

    cap = keypoint_capture
    out = tmp_path / "run"
    args = ["run", "--calib", cap["calib"], "--keypoints", cap["keypoints"], "--fps", "30", "-o", out]
    code, stdout, err = run_cli([*args, "--export", "npz,glb,trc,bvh,obj,easymocap", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["stages"] == {
        "inputs": "done",
        "detect": "done",
        "triangulate": "done",
        "fit": "done",
        "export": "done",
        "report": "done",
    }
    for name in (
        "smpl.npz",
        "body.glb",
        "keypoints.trc",
        "anatomical.trc",
        "body.bvh",
        "triangulation.npz",
        "sync.npz",
        "detections/cam01.npz",
        "quality.json",
        "report.html",
    ):
        assert (out / name).is_file(), name
    quality = json.loads((out / "quality.json").read_text())
    assert quality["valid_frames"] == 8 and set(quality["cameras"]) == {"cam01", "cam02", "cam03", "cam04"}
    assert quality["median_reproj_error_px"] < 3.0
    html = (out / "report.html").read_text()
    import re
    import xml.etree.ElementTree as ET

    svgs = re.findall(r"<svg.*?</svg>", html, re.S)
    assert len(svgs) == 8 and all(ET.fromstring(s).tag.endswith("svg") for s in svgs)
    assert "cam04" in html and "http" not in html.replace("http://www.w3.org/2000/svg", "")  # self-contained
    assert len(list((out / "meshes").glob("*.obj"))) == 8 and len(list((out / "smpl").glob("*.json"))) == 8
    result = load_smpl_npz(out / "smpl.npz")
    assert result.valid.all() and result.up_axis == "+z"
    assert evaluate_joints(result.joints, cap["joints"])["mpjpe"] < 0.03
    manifest = json.loads((out / "run.json").read_text())
    assert "keypoints" in manifest["inputs"] and len(manifest["inputs"]["calibration"]["sha256"]) == 64
    mtime = (out / "smpl.npz").stat().st_mtime_ns
    code, _, err = run_cli([*args, "--export", "npz,glb,trc,bvh,obj,easymocap"], capsys)
    assert code == 0 and "fit: unchanged" in err and "export: unchanged" in err
    assert (out / "smpl.npz").stat().st_mtime_ns == mtime
    # a run killed during export resumes there: the fit is kept
    manifest["stages"]["export"]["status"] = "running"
    (out / "run.json").write_text(json.dumps(manifest))
    code, _, err = run_cli([*args, "--export", "npz,glb,trc,bvh,obj,easymocap"], capsys)
    assert code == 0 and "fit: unchanged" in err and "export: unchanged" not in err
    code, _, err = run_cli([*args, "--export", "npz,glb,trc,bvh,obj,easymocap", "--force"], capsys)
    assert code == 0 and "unchanged" not in err


def test_run_on_videos_without_a_person_exits_2_and_keeps_earlier_stages(staggered_capture, capsys):
    cap = staggered_capture
    out = cap["dir"] / "run"
    code, _, err = run_cli(["run", *cap["videos"], "--calib", cap["calib"], "-o", out], capsys)
    assert code == 2 and "no frame in which at least two views see the person" in err and "Traceback" not in err
    assert (out / "sync.npz").is_file() and (out / "detections" / "cam01.npz").is_file()
    stages = json.loads((out / "run.json").read_text())["stages"]
    assert stages["sync"]["status"] == "done" and stages["detect"]["status"] == "done" and "fit" not in stages
    code, _, err = run_cli(["run", *cap["videos"], "--calib", cap["calib"], "-o", out], capsys)
    assert code == 2 and "sync: unchanged" in err and "detect: unchanged" in err


def test_unknown_export_format_exits_2(staggered_capture, capsys):
    cap = staggered_capture
    code, _, err = run_cli(
        ["run", *cap["videos"], "--calib", cap["calib"], "-o", cap["dir"] / "x", "--export", "npz,fbx"], capsys
    )
    assert code == 2 and "fbx" in err and not (cap["dir"] / "x").exists()


def test_changed_setting_redoes_sync(staggered_capture, capsys):
    cap = staggered_capture
    out = cap["dir"] / "s.npz"
    assert run_cli(["sync", *cap["videos"], "--calib", cap["calib"], "-o", out], capsys)[0] == 0
    code, _, err = run_cli(
        ["sync", *cap["videos"], "--calib", cap["calib"], "-o", out, "--fps", "12.5", "--json"], capsys
    )
    assert code == 0 and SyncTable.load(out).fps == pytest.approx(12.5)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda c: c["videos"][:3], "unmatched cameras: cam04"),
        (lambda c: c["videos"] + [c["dir"] / "videos" / "extra.mp4"], "extra.mp4"),
    ],
)
def test_unmatched_inputs_exit_2_and_write_nothing(staggered_capture, capsys, mutate, message):
    cap = staggered_capture
    (cap["dir"] / "videos" / "extra.mp4").write_bytes(cap["videos"][0].read_bytes())
    out = cap["dir"] / "never"
    code, _, err = run_cli(["run", *mutate(cap), "--calib", cap["calib"], "-o", out], capsys)
    assert code == 2 and message in err and "Traceback" not in err
    assert not out.exists()


def test_bad_inputs_exit_2_with_one_paragraph(staggered_capture, capsys, tmp_path):
    cap = staggered_capture
    code, _, err = run_cli(["run", *cap["videos"], "--calib", tmp_path / "none.yaml"], capsys)
    assert code == 2 and "none.yaml" in err and "Traceback" not in err
    code, _, err = run_cli(
        ["run", *cap["videos"], "--calib", cap["calib"], "-o", tmp_path / "o", "--offset", "cam9=1"], capsys
    )
    assert code == 2 and "cam9" in err and not (tmp_path / "o").exists()
    code, _, err = run_cli(
        ["run", *cap["videos"], "--calib", cap["calib"], "-o", tmp_path / "o", "--offset", "cam01"], capsys
    )
    assert code == 2 and "NAME=VALUE" in err
    code, _, _ = run_cli(["run", "--calib", cap["calib"]], capsys)  # usage error: no videos
    assert code == 2


def test_version_and_help(capsys):
    code, out, _ = run_cli(["--version"], capsys)
    assert code == 0 and out.startswith("mvcap ")
    commands = [
        ["--help"],
        ["run", "--help"],
        ["sync", "--help"],
        ["detect", "--help"],
        ["export", "--help"],
        ["calib", "--help"],
        ["calib", "show", "--help"],
        ["calib", "convert", "--help"],
        ["models", "--help"],
        ["models", "fetch", "--help"],
        ["models", "import", "--help"],
        ["models", "list", "--help"],
        ["body", "--help"],
        ["body", "show", "--help"],
    ]
    for cmd in commands:
        code, out, _ = run_cli(cmd, capsys)
        assert code == 0 and "Usage" in out, cmd


def test_version_and_every_help_load_neither_torch_nor_the_detector():
    """Start-up stays light: ``mvcap --version`` and every ``COMMAND --help`` import no torch, numpy, OpenCV,
    PyAV, SciPy or detector runtime (bench/bench_startup.py times them)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from mvcap.cli.main import _COMMANDS, entry\n"
        "calls = [['--version'], ['--help']] + [[name, '--help'] for _, _, _, name in _COMMANDS]\n"
        "calls += [['calib', sub, '--help'] for sub in ('show', 'convert', 'intrinsics', 'extrinsics', 'refine', 'from-person')]\n"
        "calls += [['models', sub, '--help'] for sub in ('fetch', 'import', 'list')] + [['body', 'show', '--help']]\n"
        "for args in calls:\n"
        "    try:\n"
        "        entry(args)\n"
        "    except SystemExit as e:\n"
        "        assert e.code == 0, (args, e.code)\n"
        "heavy = ('torch', 'numpy', 'cv2', 'av', 'scipy', 'numba', 'ai_edge_litert', 'trimesh')\n"
        "sys.stderr.write('LOADED ' + ' '.join(m for m in heavy if m in sys.modules) + '\\n')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    loaded = [line for line in proc.stderr.splitlines() if line.startswith("LOADED")]
    assert loaded == ["LOADED "], loaded


def test_internal_error_exits_1_without_traceback_unless_debug(staggered_capture, capsys, monkeypatch):
    import mvcap.run.pipeline

    def boom(*a, **k):
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(mvcap.run.pipeline, "run_pipeline", boom)  # mvcap run imports it when it runs
    cap = staggered_capture
    code, _, err = run_cli(["run", *cap["videos"], "--calib", cap["calib"]], capsys)
    assert code == 1 and "simulated bug" in err and "Traceback" not in err
    code, _, err = run_cli(["--debug", "run", *cap["videos"], "--calib", cap["calib"]], capsys)
    assert code == 1 and "Traceback" in err


@pytest.mark.slow
def test_sync_auto_recovers_the_sample_offsets(tmp_path, capsys):
    """samples/synth4's cameras started -0.04, +0.16 and -0.12 s after cam01; --auto finds that from the motion alone."""
    from pathlib import Path

    from mvcap.calib.io import load_rig

    sample = Path(__file__).resolve().parents[2] / "samples" / "synth4"
    truth = [c.time_offset for c in load_rig(sample / "rig.yaml")]
    out = tmp_path / "auto.npz"
    zero = [a for n in ("cam02", "cam03", "cam04") for a in ("--offset", f"{n}=0")]
    code, stdout, err = run_cli(
        ["sync", *sorted(sample.glob("*.mp4")), "--calib", sample / "rig.yaml", *zero, "-o", out, "--auto", "--json"],
        capsys,
    )
    assert code == 0, err
    auto = json.loads(stdout)["auto"]
    assert list(auto) == ["cam01", "cam02", "cam03", "cam04"] and auto["cam01"]["method"] == "reference"
    for name, t in zip(auto, truth):
        assert abs(auto[name]["offset_s"] - t) < 0.25 / 25.0, (name, auto[name], t)  # within a quarter frame
        assert 0 <= auto[name]["confidence"] <= 1
    assert (tmp_path / "auto_auto.png").stat().st_size > 1000
    np.testing.assert_allclose(SyncTable.load(out).offsets, [auto[n]["offset_s"] for n in auto])


def test_export_command_rewrites_from_a_finished_run_and_refuses_unfinished(keypoint_capture, capsys, tmp_path):
    import trimesh

    cap = keypoint_capture
    out = tmp_path / "run"
    assert (
        run_cli(
            [
                "run",
                "--calib",
                cap["calib"],
                "--keypoints",
                cap["keypoints"],
                "--fps",
                "30",
                "-o",
                out,
                "--export",
                "npz",
            ],
            capsys,
        )[0]
        == 0
    )
    assert not (out / "body.glb").exists()
    code, stdout, err = run_cli(["export", out, "--export", "glb,trc", "--json"], capsys)
    assert code == 0, err
    assert json.loads(stdout)["written"] == [str(out / n) for n in ("body.glb", "keypoints.trc", "anatomical.trc")]
    scene = trimesh.load(out / "body.glb")
    assert sum(len(g.vertices) for g in scene.geometry.values()) > 1000
    code, _, err = run_cli(["export", out, "--export", "bvh", "-o", tmp_path / "other.bvh"], capsys)
    assert code == 0 and (tmp_path / "other.bvh").read_text().startswith("HIERARCHY")
    # an unfinished run: clear message naming the stage, nothing written
    manifest = json.loads((out / "run.json").read_text())
    del manifest["stages"]["fit"]
    (out / "run.json").write_text(json.dumps(manifest))
    before = sorted(p.name for p in out.iterdir())
    code, _, err = run_cli(["export", out, "--export", "bvh"], capsys)
    assert code == 2 and "stage 'fit' is missing" in err
    assert sorted(p.name for p in out.iterdir()) == before
    code, _, err = run_cli(["export", tmp_path / "nothing", "--export", "glb"], capsys)
    assert code == 2 and "not an mvcap run folder" in err


def test_keypoints_that_are_not_a_folder_exit_2_and_write_nothing(keypoint_capture, capsys, tmp_path):
    out = tmp_path / "never"
    code, _, err = run_cli(
        ["run", "--calib", keypoint_capture["calib"], "--keypoints", tmp_path / "nope", "--fps", "30", "-o", out],
        capsys,
    )
    assert code == 2 and "not a folder" in err and not out.exists()


def test_up_option_overrides_the_found_axis_and_run_json_keeps_the_evidence(keypoint_capture, capsys, tmp_path):
    from mvcap.export.smpl_npz import load_smpl_npz

    cap = keypoint_capture
    out = tmp_path / "run"
    base = ["run", "--calib", cap["calib"], "--keypoints", cap["keypoints"], "--fps", "30", "--export", "npz"]
    code, _, err = run_cli([*base, "-o", out, "--up", "-y"], capsys)
    assert code == 0, err
    assert "overrides the up axis found from the data (+z)" in err
    assert load_smpl_npz(out / "smpl.npz").up_axis == "-y"
    up = json.loads((out / "run.json").read_text())["stages"]["fit"]["up"]
    assert up["evidence"] == "--up" and up["found"]["up_axis"] == "+z" and "horizon" in up["found"]["cues"]
    code, _, err = run_cli([*base, "-o", tmp_path / "auto"], capsys)
    assert code == 0 and load_smpl_npz(tmp_path / "auto" / "smpl.npz").up_axis == "+z"
    for bad in ("unknown", "up"):
        code, _, err = run_cli([*base, "-o", tmp_path / f"bad_{bad}", "--up", bad], capsys)
        assert code == 2 and "up" in err and not (tmp_path / f"bad_{bad}").exists()


def test_one_meaning_per_flag_and_the_old_spellings_name_the_new(tmp_path, capsys):
    """render --skeleton (a boolean; render's --views names cameras) and validate --num-views (a count); issue 27:
    the old spellings --keypoints and --views are refused (exit 2) with the new one named, not kept as aliases."""
    code, out, _ = run_cli(["render", "--help"], capsys)
    assert code == 0 and "--skeleton" in out and "--keypoints" not in out
    code, out, _ = run_cli(["validate", "--help"], capsys)
    assert code == 0 and "--num-views" in out and "--views" not in out
    code, _, err = run_cli(["render", tmp_path, "--skeleton"], capsys)
    assert code == 2 and "No such option" not in err and "run.json" in err, err
    code, _, err = run_cli(["render", tmp_path, "--keypoints"], capsys)
    assert code == 2 and "mvcap render: --keypoints is now --skeleton" in err, err


@pytest.mark.parametrize("folder, export", [("meshes", "obj"), ("smpl", "easymocap")])
def test_a_run_never_writes_through_a_linked_export_folder(keypoint_capture, capsys, tmp_path, folder, export):
    """issue 26: with OUT/meshes (or OUT/smpl) a symbolic link to another folder, the exports were written there.
    Exit 2 naming the link; the other folder keeps exactly what it held."""
    cap = keypoint_capture
    out, outside = tmp_path / "run", tmp_path / "another_trial" / folder
    args = ["run", "--calib", cap["calib"], "--keypoints", cap["keypoints"], "--fps", "30", "-o", out, "--no-refine"]
    assert run_cli([*args, "--export", "npz"], capsys)[0] == 0
    outside.mkdir(parents=True)
    (outside / "notes.txt").write_text("the other trial's\n")
    (out / folder).symlink_to(outside, target_is_directory=True)
    code, _, err = run_cli([*args, "--export", f"npz,{export}"], capsys)
    assert code == 2 and f"{out / folder}: is a symbolic link" in err and "Traceback" not in err
    code, _, err = run_cli(
        ["export", out, "--export", export], capsys
    )  # mvcap export into the run folder: the same check
    assert code == 2 and f"{out / folder}: is a symbolic link" in err
    assert (
        sorted(p.name for p in outside.iterdir()) == ["notes.txt"]
        and (outside / "notes.txt").read_text() == "the other trial's\n"
    )
    assert (out / folder).is_symlink()


def test_a_one_frame_run_keeps_the_fps_given(keypoint_capture, capsys, tmp_path):
    """issue 26: the rate of imported keypoints was measured from their times, and one frame gave 1 fps to every export."""
    from mvcap.detect.store import Detections
    from mvcap.export.smpl_npz import load_smpl_npz

    kp = tmp_path / "one"
    for p in sorted(keypoint_capture["keypoints"].glob("*.npz")):
        d = Detections.load(p)
        Detections(
            d.camera, d.keypoints[:1], d.box[:1], d.present[:1], d.keypoint_set, d.times[:1] * 0.0 + np.nan
        ).save(kp / p.name)
    out = tmp_path / "run"
    code, _, err = run_cli(
        [
            "run",
            "--calib",
            keypoint_capture["calib"],
            "--keypoints",
            kp,
            "--fps",
            "50",
            "-o",
            out,
            "--no-refine",
            "--export",
            "npz,trc,bvh",
        ],
        capsys,
    )
    assert code == 0, err
    assert load_smpl_npz(out / "smpl.npz").mocap_framerate == pytest.approx(50.0)
    assert "Frame Time: 0.02000000" in (out / "body.bvh").read_text()
    rates = (out / "keypoints.trc").read_text().splitlines()[2].split("\t")
    assert float(rates[0]) == float(rates[1]) == pytest.approx(50.0)  # DataRate, CameraRate
    # without --fps, one frame's time gives no rate: the run says so
    timed = tmp_path / "timed"
    for p in sorted(kp.glob("*.npz")):
        d = Detections.load(p)
        Detections(d.camera, d.keypoints, d.box, d.present, d.keypoint_set, np.zeros(1)).save(timed / p.name)
    code, _, err = run_cli(
        [
            "run",
            "--calib",
            keypoint_capture["calib"],
            "--keypoints",
            timed,
            "-o",
            tmp_path / "run2",
            "--no-refine",
            "--export",
            "npz",
        ],
        capsys,
    )
    assert code == 0 and "one frame and no --fps" in " ".join(err.split()), err


def test_camera_names_that_look_like_rich_markup_are_printed_as_text(tmp_path, rig, write_rig_yaml, capsys):
    """A camera named ``a[/]1`` or ``[bold]b`` (calibration files allow any name) is shown as written in the sync
    tables and the progress lines: rich read it as markup (MarkupError, an internal error, or a name restyled)."""
    import dataclasses

    from mvcap.calib.camera import Rig

    names = ["a[/]1", "[bold]b", "c", "d"]
    named = Rig([dataclasses.replace(cam, name=n) for cam, n in zip(rig, names)])
    calib = write_rig_yaml(named)
    maps = []
    for i, n in enumerate(names):
        p = tmp_path / f"v{i}.mp4"
        write_video(p, counter_frames(20), fps=25)
        maps += ["--map", f"{n}={p}"]
    code, stdout, err = run_cli(
        ["sync", *[tmp_path / f"v{i}.mp4" for i in range(4)], "--calib", calib, *maps, "-o", tmp_path / "sync.npz"],
        capsys,
    )
    assert code == 0, err
    assert "a[/]1" in err and "[bold]b" in err  # the tables go to stderr with the logs
