"""``SECTION.KEY=VALUE`` overrides of any setting on mvcap run's and detect's command lines (issue 27), parsed as
``mvcap train``'s are (:func:`mvcap.io.config.apply_overrides`): end to end, and every refusal exits 2 naming the key."""

from __future__ import annotations

import json

import pytest

from conftest import run_cli, write_keypoint_capture


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("overrides")
    write_keypoint_capture(root, "kp")
    return {"calib": root / "rig.yaml", "keypoints": root / "kp"}


def _run(capture, out, *extra):
    return [
        "run",
        "--calib",
        capture["calib"],
        "--keypoints",
        capture["keypoints"],
        "--fps",
        "30",
        "-o",
        out,
        "--estimator",
        "none",
        "--export",
        "npz",
        *extra,
    ]


def test_overrides_reach_every_section_and_run_json_records_them(capture, tmp_path, capsys):
    out = tmp_path / "run"
    overrides = [
        "fit.iterations=7",
        "fit.iterations_3d=5",
        "triangulate.max_gap=3",
        "estimator.batch_size=4",
        "detect.redetect_every=10",
        "sync.offsets={cam01: 0.0}",
        "fit.optimizer=adam",
    ]
    code, _, err = run_cli(_run(capture, out, *overrides), capsys)
    assert code == 0, err
    config = json.loads((out / "run.json").read_text())["config"]
    assert (
        config["fit"]["iterations"] == 7
        and config["fit"]["iterations_3d"] == 5
        and config["fit"]["optimizer"] == "adam"
    )
    assert config["triangulate"]["max_gap"] == 3 and config["estimator"]["batch_size"] == 4
    assert config["detect"]["redetect_every"] == 10 and config["sync"]["offsets"] == {"cam01": 0.0}
    assert config["estimator"]["weights"] is None and config["sync"]["fps"] == 30.0  # the flags beside them
    assert (out / "smpl.npz").is_file()


def test_an_override_goes_over_the_config_file(capture, tmp_path, capsys):
    import yaml

    path = tmp_path / "run.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "calib": str(capture["calib"]),
                "keypoints": str(capture["keypoints"]),
                "out": str(tmp_path / "o"),
                "fit": {"iterations": 9, "refine": False},
                "sync": {"fps": 30},
                "estimator": {"weights": "none"},
            }
        )
    )
    code, _, err = run_cli(["run", "--config", path, "fit.iterations=4", "--until", "fit"], capsys)
    assert code == 0, err
    config = json.loads((tmp_path / "o" / "run.json").read_text())["config"]
    assert config["fit"]["iterations"] == 4 and config["fit"]["refine"] is False


@pytest.mark.parametrize(
    "override, words",
    [
        ("fit.iteratons=50", ["override 'fit.iteratons=50'", "unknown key 'iteratons' in section 'fit'", "iterations"]),
        ("fitt.iterations=50", ["override 'fitt.iterations=50'", "unknown section 'fitt'", "triangulate"]),
        ("fit.iterations=many", ["section 'fit'", "key 'iterations' = 'many'", "whole number"]),
        ("fit.iterations=-3", ["fit.iterations = -3"]),
        ("triangulate.min_views=1", ["triangulate.min_views = 1"]),
        ("estimator.batch_size=0", ["--batch-size 0 (estimator.batch_size)"]),
        ("sync.fps=25", ["override 'sync.fps=25'", "also given by its option"]),  # --fps 30 is given too
        ("fit.filter=kalman", ["fit.filter", "kalman"]),
        ("estimator.device=[cpu", ["override 'estimator.device=[cpu'", "not YAML"]),
    ],
)
def test_a_bad_override_exits_2_naming_the_key_and_runs_nothing(capture, tmp_path, capsys, override, words):
    out = tmp_path / "run"
    code, _, err = run_cli(_run(capture, out, override), capsys)
    message = " ".join(err.split())
    assert code == 2, err
    for w in words:
        assert w in message, (w, message)
    assert not out.exists()


def test_detect_takes_detect_and_sync_overrides_only(tmp_path, capsys):
    code, _, err = run_cli(
        ["detect", tmp_path / "cam01.mp4", "--calib", tmp_path / "rig.yaml", "-o", tmp_path / "o", "fit.iterations=3"],
        capsys,
    )
    assert code == 2 and "mvcap detect runs the sync and detect stages only" in " ".join(err.split()), err
    assert not (tmp_path / "o").exists()


def test_a_video_whose_name_has_a_dot_and_equals_is_a_video(tmp_path):
    from mvcap.cli.options import split_overrides

    video = tmp_path / "cam.a=1.mp4"
    video.write_bytes(b"")
    assert split_overrides([str(video), "fit.iterations=3", "videos/c.x=1.mp4"]) == (
        [str(video), "videos/c.x=1.mp4"],
        ["fit.iterations=3"],
    )
