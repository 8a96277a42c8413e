"""One meaning per flag (issue 27): every command's options walked through typer's click commands, and the
renamed-flag table of mvcap/cli/options.py enforced at mvcap's entry point.

"One meaning" is checked as: a name that a function of mvcap/cli/options.py defines anywhere is defined by that
function everywhere (help texts may differ only where that function takes a parameter); and every name that
several commands use has, in each, the same Python type, the same switch-or-value kind, the same repeatability
and the same companion spellings (``-o`` always goes with ``--out``).
"""

from __future__ import annotations

import inspect
from collections import defaultdict

import pytest
import typer

from mvcap.cli import options as opt
from mvcap.cli.main import make_app
from conftest import run_cli


def _callbacks(app: typer.Typer, path=()):
    """Command path -> the Python function behind it (its parameters' defaults are the options as written)."""
    out = {}
    for info in app.registered_commands:
        out[" ".join((*path, info.name or info.callback.__name__))] = info.callback
    for group in app.registered_groups:
        out.update(_callbacks(group.typer_instance, (*path, group.name)))
    return out


def _commands():
    """(command path, click command) of every leaf command of mvcap."""

    def walk(cmd, path):
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                yield from walk(sub, (*path, name))
        else:
            yield " ".join(path), cmd

    yield from walk(typer.main.get_command(make_app()), ())


def _options():
    """Option name -> [(command, click option, the options.py function that made it or None)] for every spelling
    (``-o``, ``--out``, ``--no-refine``). Typer copies an option into the click command, so the maker is found
    through the command's function."""
    callbacks = _callbacks(make_app())
    by_name = defaultdict(list)
    for path, cmd in _commands():
        defaults = inspect.signature(callbacks[path]).parameters
        made = getattr(cmd, "option_infos", {})  # run, detect, batch: the settings' options (opt.config_options)
        for p in cmd.params:
            if p.param_type_name == "option":
                factory = opt.FACTORY_OF.get(made[p.name] if p.name in made else defaults[p.name].default)
                for name in (*p.opts, *p.secondary_opts):
                    by_name[name].append((path, p, factory))
    return by_name


def _meaning(p) -> tuple:
    return (str(p.type_descriptor.annotation), p.is_flag, p.multiple, tuple(sorted((*p.opts, *p.secondary_opts))))


def test_every_command_is_walked():
    paths = {path for path, _ in _commands()}
    assert {"run", "export", "opensim", "synth", "validate", "render", "calib refine", "body show", "gait"} <= paths
    assert len(paths) == 22


def test_every_option_name_has_one_meaning():
    faults = []
    for name, uses in sorted(_options().items()):
        factories = {factory for *_, factory in uses}
        if factories != {None} and len(factories) > 1:
            made = ", ".join(f"{path}: {factory or 'its own typer.Option'}" for path, _, factory in uses)
            faults.append(f"{name} is made by different functions ({made})")
        meanings = {_meaning(p) for _, p, _ in uses}
        if len(meanings) > 1:
            each = "; ".join(f"{path}: {_meaning(p)}" for path, p, _ in uses)
            faults.append(f"{name} has {len(meanings)} meanings: {each}")
    assert not faults, "\n".join(faults)


def test_the_json_units_checks_and_body_model_flags_come_from_options_py():
    """16 of 21 commands defined their own --json; now every command's (22 with mvcap gait) comes from opt.as_json (and
    likewise)."""
    shared = {"--json": "as_json", "--units": "units", "--calib-checks": "calib_checks", "--body-model": "body_model"}
    by_name = _options()
    for name, factory in shared.items():
        for path, _, made_by in by_name[name]:
            assert made_by == factory, f"{path}: {name}"
    assert len(by_name["--json"]) == 22


def test_the_renamed_flag_table_agrees_with_the_commands():
    """An old spelling is gone from its command and the new one is there (no alias kept alive)."""
    commands = dict(_commands())
    for path, renamed in opt.RENAMED.items():
        params = commands[path].params
        names = {n for p in params for n in (*getattr(p, "opts", ()), *getattr(p, "secondary_opts", ()))}
        for old, new in renamed.items():
            assert old not in names and new in names, (path, old, new)


@pytest.mark.parametrize("path, old, new", [(p, o, n) for p, r in opt.RENAMED.items() for o, n in r.items()])
def test_a_renamed_flag_fails_naming_its_new_spelling(tmp_path, capsys, path, old, new):
    code, out, err = run_cli([*path.split(), tmp_path, old, "x"], capsys)
    assert code == 2 and f"mvcap {path}: {old} is now {new}" in err, err
    assert out == ""
    code, _, err = run_cli([*path.split(), f"{old}=x"], capsys)  # --format=npz is the same flag
    assert code == 2 and f"{old} is now {new}" in err, err


def test_a_renamed_flag_with_json_prints_the_failure_as_json(tmp_path, capsys):
    import json

    code, out, _ = run_cli(["--debug", "export", tmp_path, "--format", "obj", "--json"], capsys)
    assert code == 2
    assert json.loads(out) == {"ok": False, "exit_code": 2, "error": "mvcap export: --format is now --export"}


def test_an_old_spelling_out_of_option_position_or_in_another_command_is_not_refused(tmp_path, capsys):
    # the value of -o (a file that happens to be named --format)
    code, _, err = run_cli(["export", tmp_path, "--export", "obj", "-o", "--format"], capsys)
    assert code == 2 and "is now" not in err and "run.json" in err, err
    # after --, every word is an argument
    code, _, err = run_cli(["render", tmp_path, "--", "--keypoints"], capsys)
    assert code == 2 and "is now" not in err, err
    # other commands keep the name, in their own meaning: run's --filter, calib extrinsics' --intrinsics
    code, _, err = run_cli(
        ["run", "--filter", "none", "--keypoints", tmp_path / "kp", "--calib", tmp_path / "c"], capsys
    )
    assert code == 2 and "is now" not in err, err
    intrinsics = ["--intrinsics", tmp_path / "i.yaml", "--board", "checker:4x7:60mm", "-o", tmp_path / "o.yaml"]
    code, _, err = run_cli(["calib", "extrinsics", tmp_path / "cam1.mp4", *intrinsics], capsys)
    assert code == 2 and "is now" not in err and "i.yaml" in err, err


def test_the_flag_table_is_runconfigs():
    """mvcap/cli/flag_table.json (what run, detect and batch make their options from, without importing the stages)
    is mvcap.run.config.flag_table() as it is now: regenerate it with ``python -m mvcap.cli.options``."""
    from mvcap.cli.options import FLAGS
    from mvcap.run.config import flag_table

    assert FLAGS == flag_table(), "mvcap/cli/flag_table.json is stale: run python -m mvcap.cli.options"


def test_every_setting_flag_is_an_option_with_help_and_the_runconfig_default(capsys):
    """Every option of mvcap run's settings is listed by --help with a help text, and its default is RunConfig's."""
    from mvcap.cli.options import FLAGS

    commands = dict(_commands())
    code, out, _ = run_cli(["run", "--help"], capsys)
    assert code == 0
    for row in FLAGS:
        for command in row["commands"]:
            p = next(p for p in commands[command].params if p.name == opt.param_name(row["path"]))
            assert p.help, (command, p.name)
            assert p.default == row["default"] or p.required, (command, p.name, p.default)
            if command == "run":
                assert p.opts[-1] in out, p.opts
    assert {opt.param_name(r["path"]) for r in FLAGS if "run" in r["commands"]} >= {
        "sync_fps",
        "fit_filter",
        "estimator_weights",
        "exports",
        "until",
        "force",
        "detect_max_people",
        "fit_calibrate_keypoints",
    }
    callbacks = _callbacks(make_app())
    assert (
        max(len(inspect.signature(callbacks[c]).parameters) for c in ("run", "detect", "batch")) <= 8
    )  # they had 32, 14 and 30


def test_a_choice_comes_from_the_literal_type(capsys):
    code, _, err = run_cli(["run", "--calib", "c.yaml", "--filter", "kalman"], capsys)
    assert code == 2 and "'kalman' is not one of 'none', 'butterworth', 'one-euro'" in err, err
    code, _, err = run_cli(["run", "--calib", "c.yaml", "--until", "render"], capsys)
    assert code == 2 and "'render' is not one of" in err, err
