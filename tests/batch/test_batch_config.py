"""A batch is a base run config plus each trial's cells (issue 27): every setting of RunConfig given in ``mvcap batch
--config`` reaches the trial's run (its run.json ``config`` record holds it), every ``mvcap run`` option is an option of
``mvcap batch`` too, and a finished trial is found by that record."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import run_cli, write_keypoint_capture
from mvcap.run.config import ACTIONS, RunConfig

#: a value other than the default for every setting a --config file holds (the trial's own inputs aside); a trial of 8
#: frames runs with all of them at once. fit.device and estimator.device keep "cpu" (no other device is sure to exist),
#: person "auto" (the capture has one person).
VALUES = {
    "keypoint_set": "blazepose33",
    "mapping": {"cam01": "cam01.npz"},
    "units": "m",
    "calib_checks": False,
    "person": "auto",
    "sync.offsets": {"cam02": 0.0},
    "sync.fps": 30.0,
    "detect.tracking": False,
    "detect.batch_frames": 2,
    "detect.num_threads": 1,
    "detect.detection_threshold": 0.4,
    "detect.presence_threshold": 0.4,
    "detect.lost_warning_s": 0.25,
    "detect.max_people": 2,
    "detect.min_person_height": 0.1,
    "detect.redetect_every": 10,
    "triangulate.threshold_px": 25.0,
    "triangulate.min_views": 3,
    "triangulate.min_confidence": 0.25,
    "triangulate.max_gap": 8,
    "triangulate.fix_swaps": False,
    "triangulate.swap_ratio": 1.6,
    "fit.refine": False,
    "fit.filter": "one-euro",
    "fit.up": "+z",
    "fit.body_model": "BODY",
    "fit.pose_prior": "PRIOR",
    "fit.robust_sigma_px": 15.0,
    "fit.min_confidence": 0.25,
    "fit.w_reproj": 0.9,
    "fit.w_pose_prior": 1.5,
    "fit.w_shape": 0.02,
    "fit.w_smooth": 0.004,
    "fit.smooth_reference_px": 2.5,
    "fit.min_view_keypoints": 5,
    "fit.max_view_error_px": 40.0,
    "fit.calibrate_keypoints": False,
    "fit.keypoint_offset_sd_m": 0.02,
    "fit.segment_scale_sd": 0.04,
    "fit.w_calibration": 9.0,
    "fit.calibration_min_gain_mm": 4.0,
    "fit.calibration_trial_frames": 6,
    "fit.w_anchor": 10.0,
    "fit.anchor_floor": 0.1,
    "fit.anchor_sigma_ref_m": 0.04,
    "fit.w_anchor_betas": 0.5,
    "fit.w_3d": 0.5,
    "fit.w_init_3d": 5000.0,
    "fit.iterations_3d": 6,
    "fit.iterations": 7,
    "fit.optimizer": "adam",
    "fit.device": "cpu",
    "fit.window_frames": 6,
    "fit.window_overlap": 2,
    "estimator.weights": None,
    "estimator.batch_size": 4,
    "estimator.device": "cpu",
    "estimator.bf16": True,
    "estimator.only": False,
    "exports": ["npz", "trc"],
    "markers": "keypoints",
}
#: what each trial brings itself (its manifest row), not the batch
PER_TRIAL = ("calib", "out", "videos", "keypoints")


def _leaves(mapping: dict, prefix: str = "") -> dict:
    """{dotted key: value} of a config mapping's settings (``mapping`` and ``sync.offsets`` are one value each)."""
    out = {}
    for k, v in mapping.items():
        if isinstance(v, dict) and k not in ("mapping", "offsets"):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _nested(leaves: dict) -> dict:
    out: dict = {}
    for key, value in leaves.items():
        *sections, name = key.split(".")
        target = out
        for s in sections:
            target = target.setdefault(s, {})
        target[name] = value
    return out


def test_the_values_cover_every_setting_of_a_config_file():
    defaults = _leaves(RunConfig(calib=Path("c"), out=Path("o"), videos=(Path("v"),)).to_mapping())
    assert set(VALUES) == set(defaults) - set(PER_TRIAL)
    same = {k for k, v in VALUES.items() if v == defaults[k]}
    # each other one differs from its default; estimator.only (it needs weights) is given by the flags test below
    assert same == {"person", "fit.device", "estimator.device", "estimator.only"}, same


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory) -> dict:
    """One trial (8 frames of keypoints) run by mvcap batch with every setting of VALUES in its --config file."""
    import shutil

    from mvcap.body.loading import DEFAULT_MODEL_FILE
    from pickle_fixtures import py2_dumps

    root = tmp_path_factory.mktemp("batch_config")
    write_keypoint_capture(root, "t1")
    (root / "trials.csv").write_text("trial,keypoints,calib\nt1,t1,rig.yaml\n")
    shutil.copy(DEFAULT_MODEL_FILE, root / "body.npz")
    (root / "gmm_08.pkl").write_bytes(
        py2_dumps({"means": np.zeros((2, 69)), "covars": np.stack([np.eye(69)] * 2), "weights": np.full(2, 0.5)})
    )
    values = {**VALUES, "fit.body_model": str(root / "body.npz"), "fit.pose_prior": str(root / "gmm_08.pkl")}
    (root / "base.yaml").write_text(yaml.safe_dump(_nested(values)))
    return {"root": root, "values": values, "out": root / "out"}


def _batch(run: dict, *extra: str) -> list:
    return ["batch", run["root"] / "trials.csv", "-o", run["out"], "--config", run["root"] / "base.yaml", *extra]


@pytest.fixture(scope="module")
def recorded(batch_run) -> dict:
    """The trial's run.json after the batch (run once for the module: capsys is per test)."""
    from mvcap.cli.main import entry

    with pytest.raises(SystemExit) as exc:
        entry([str(a) for a in _batch(batch_run)])
    rows = (batch_run["out"] / "study.csv").read_text()
    assert exc.value.code == 0, rows
    return json.loads((batch_run["out"] / "t1" / "run.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(VALUES))
def test_every_setting_in_a_batch_config_reaches_the_trial(batch_run, recorded, key):
    recorded_value = _leaves(recorded["config"])[key]
    assert recorded_value == batch_run["values"][key], (key, recorded_value)


@pytest.mark.slow
def test_the_finished_trial_is_found_by_its_config_record_and_a_changed_setting_runs_it_again(
    batch_run, recorded, capsys
):
    code, _, err = run_cli(_batch(batch_run), capsys)
    assert code == 0 and "t1: finished earlier, skipped" in err, err
    code, _, err = run_cli(_batch(batch_run, "fit.iterations=8"), capsys)
    assert code == 0 and "t1: done" in err, err
    assert json.loads((batch_run["out"] / "t1" / "run.json").read_text())["config"]["fit"]["iterations"] == 8


def test_every_run_option_is_a_batch_option():
    """mvcap batch takes every setting's option of mvcap run, but the trial's own inputs (its row's calib and
    keypoints) and --until/--force (a batch has its own --force, and runs every stage)."""
    import typer

    from mvcap.cli.main import make_app

    group = typer.main.get_command(make_app())
    names = {
        cmd: {
            o for p in group.commands[cmd].params if p.param_type_name == "option" for o in (*p.opts, *p.secondary_opts)
        }
        for cmd in ("run", "batch")
    }
    from mvcap.cli.options import FLAGS

    run_only = {"--" + r["path"][0] for r in FLAGS if "batch" not in r["commands"]}
    assert run_only == {"--calib", "--keypoints", "--force", "--until"}
    assert names["run"] - names["batch"] - run_only == {"--strict"}
    assert ACTIONS == ("force", "until")


@pytest.mark.slow
def test_run_options_given_to_batch_reach_the_trial(batch_run, tmp_path, capsys):
    """The same settings as flags of mvcap batch (no --config): the estimator's own, where weights are needed."""
    out = tmp_path / "out"
    args = [
        "batch",
        batch_run["root"] / "trials.csv",
        "-o",
        out,
        "--fps",
        "30",
        "--estimator-only",
        "--bf16",
        "--batch-size",
        "4",
        "--up",
        "+z",
        "--no-keypoint-calibration",
        "--export",
        "npz",
        "--keypoint-set",
        "blazepose33",
        "--pose-prior",
        batch_run["root"] / "gmm_08.pkl",
        "--threads",
        "1",
        "fit.iterations=3",
    ]
    code, _, err = run_cli(args, capsys)
    assert code == 0, err
    config = json.loads((out / "t1" / "run.json").read_text())["config"]
    assert config["estimator"] == {"weights": "default", "batch_size": 4, "device": "cpu", "bf16": True, "only": True}
    assert (
        config["fit"]["up"] == "+z"
        and config["fit"]["calibrate_keypoints"] is False
        and config["fit"]["iterations"] == 3
    )
    assert (
        config["fit"]["pose_prior"] == str(batch_run["root"] / "gmm_08.pkl") and config["keypoint_set"] == "blazepose33"
    )
    assert config["detect"]["num_threads"] == 1 and config["sync"]["fps"] == 30.0


def test_a_manifest_column_can_be_any_setting(tmp_path):
    """Per-trial columns: SECTION.KEY of any setting (the cell parsed as YAML, an empty cell keeps the batch's), over
    the batch's base; an unknown setting column or a bad cell names the file, the line and the key."""
    from mvcap.batch.study import find_trials
    from mvcap.batch.trial import BatchSettings, trial_config
    from mvcap.errors import MvcapInputError

    (tmp_path / "rig.yaml").write_text("x")
    (tmp_path / "kp").mkdir()
    m = tmp_path / "m.csv"
    m.write_text(
        "trial,keypoints,calib,fps,fit.iterations,triangulate.fix_swaps\nA,kp,rig.yaml,30,12,false\nB,kp,rig.yaml,30,,\n"
    )
    base = {"fit": {"iterations": 40, "refine": False}, "triangulate": {"max_gap": 4}}
    a, b = (trial_config(t, BatchSettings(tmp_path / "o", base), tmp_path / "o" / t.id, None) for t in find_trials(m))
    assert (a.fit.solver.iterations, a.triangulate.fix_swaps, a.fit.refine, a.triangulate.max_gap) == (
        12,
        False,
        False,
        4,
    )
    assert (b.fit.solver.iterations, b.triangulate.fix_swaps) == (40, True)
    m.write_text("trial,keypoints,calib,fit.iteratons\nA,kp,rig.yaml,12\n")
    with pytest.raises(MvcapInputError, match=r"m.csv:1: unknown column\(s\) 'fit.iteratons'.*SECTION.KEY"):
        find_trials(m)
    m.write_text("trial,keypoints,calib,fit.iterations\nA,kp,rig.yaml,many\n")
    with pytest.raises(MvcapInputError, match=r"m.csv:2.*section 'fit': key 'iterations' = 'many'"):
        trial_config(find_trials(m)[0], BatchSettings(tmp_path / "o"), tmp_path / "o" / "A", None)
