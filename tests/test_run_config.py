"""``mvcap run --config``: the README's full example file, the nested RunConfig and flags over the file."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml
from test_cli_run import run_cli

from mvcap.errors import MvcapInputError
from mvcap.pipeline import RunConfig

ROOT = Path(__file__).resolve().parent.parent


def readme_config() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- run-config -->\n```yaml\n(.*?)```\n<!-- /run-config -->", text, re.S)
    assert m, "README.md has no run config example between <!-- run-config --> markers"
    return m.group(1)


def test_the_readme_example_is_every_default_and_round_trips():
    data = yaml.safe_load(readme_config())
    config = RunConfig.from_mapping(data, "README.md")
    videos = tuple(Path(f"samples/synth4/cam0{i}.mp4") for i in range(1, 5))
    assert config == RunConfig(calib=Path("samples/synth4/rig.yaml"), out=Path("trial01"), videos=videos)
    assert config.to_mapping() == data  # the README states every key, with the defaults of the classes


def test_a_number_for_a_text_setting_is_its_text():
    data = yaml.safe_load(readme_config())
    data["person"] = 1  # YAML reads `person: 1` as a number
    assert RunConfig.from_mapping(data, "run.yaml").person == "1"


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(colour="red"), r"unknown section\(s\) colour"),
    (lambda d: d["fit"].update(iteratons=3), r"section 'fit': unknown key\(s\) iteratons"),
    (lambda d: d["estimator"].update(batch_size="many"), r"section 'estimator': key 'batch_size' = 'many' \(expected a int\)"),
    (lambda d: d.pop("calib"), r"no calibration"),
])
def test_a_bad_file_names_the_key(edit, message):
    data = yaml.safe_load(readme_config())
    edit(data)
    with pytest.raises(MvcapInputError, match=message):
        RunConfig.from_mapping(data, "run.yaml")


def test_a_bad_file_exits_2_naming_file_and_key(tmp_path, capsys):
    path = tmp_path / "run.yaml"
    path.write_text(readme_config().replace("max_gap: 10", "max_gapp: 10"))
    code, _, err = run_cli(["run", "--config", path], capsys)
    assert code == 2 and "run.yaml, section 'triangulate': unknown key(s) max_gapp" in err


@pytest.mark.slow
def test_the_readme_example_runs_end_to_end_with_flags_over_the_file(tmp_path, capsys, monkeypatch):
    """The README's file, unchanged, runs the bundled sample; -o and --export given on the command line win."""
    monkeypatch.chdir(ROOT)  # the example's paths are relative to the repository root
    path = tmp_path / "run.yaml"
    path.write_text(readme_config())
    out = tmp_path / "trial"
    code, _, err = run_cli(["run", "--config", path, "-o", out, "--export", "npz,trc", "--json"], capsys)
    assert code == 0, err
    manifest = json.loads((out / "run.json").read_text())
    expected = yaml.safe_load(readme_config())
    expected.update(out=str(out), exports=["npz", "trc"])
    assert manifest["config"] == expected
    assert all(s["status"] == "done" for s in manifest["stages"].values())
    assert (out / "keypoints.trc").is_file() and not (out / "body.glb").exists()
