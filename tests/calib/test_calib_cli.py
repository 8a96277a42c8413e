"""`mvcap calib show` and `mvcap calib convert` through the real entry point (exit codes included)."""

from __future__ import annotations

import json

import pytest

from calib_fixtures import EXAMPLE_FILES, example_rig, without_extras
from mvcap.calib.io import load_rig

from conftest import run_cli

OUTPUTS = {
    "rig": "out.yaml",
    "toml": "out.toml",
    "panoptic": "out.json",
    "qualisys": "out.qca.txt",
    "easymocap": "out_em/",
}


@pytest.mark.parametrize("fmt", sorted(EXAMPLE_FILES))
def test_show_prints_cameras_distances_and_warnings(capsys, fmt):
    code, out, err = run_cli(["calib", "show", EXAMPLE_FILES[fmt]], capsys)
    assert code == 0, err
    for name in ("cam01", "cam04", "1920x1080", "distances between camera centres", "no warnings"):
        assert name in out


@pytest.mark.parametrize("fmt", sorted(EXAMPLE_FILES))
def test_show_json_is_one_object_on_stdout(capsys, fmt):
    code, out, err = run_cli(["calib", "show", EXAMPLE_FILES[fmt], "--json"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["format"] == fmt and doc["camera_names"] == ["cam01", "cam02", "cam03", "cam04"]
    assert len(doc["distances_m"]) == 4 and doc["warnings"] == []
    assert doc["cameras"][0]["center_m"] == pytest.approx([3.5, 0.0, 1.8], abs=1e-9)


@pytest.mark.parametrize("src", sorted(EXAMPLE_FILES))
@pytest.mark.parametrize("dst", sorted(OUTPUTS))
def test_convert_between_every_pair(capsys, tmp_path, src, dst):
    out_path = tmp_path / OUTPUTS[dst]
    code, out, err = run_cli(["calib", "convert", EXAMPLE_FILES[src], out_path, "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["output_format"] == dst
    back = load_rig(out_path)
    assert back.format == dst
    assert all(without_extras(a).allclose(without_extras(b)) for a, b in zip(example_rig(), back))


def test_convert_with_explicit_formats(capsys, tmp_path):
    code, _, err = run_cli(
        ["calib", "convert", EXAMPLE_FILES["toml"], tmp_path / "x.json", "--format", "shelf", "--from", "toml"], capsys
    )
    assert code == 0, err
    assert load_rig(tmp_path / "x.json").format == "shelf"


def test_show_flags_implausible_values(capsys, tmp_path):
    text = EXAMPLE_FILES["rig"].read_text().replace("units: m", "units: m\nnotes: in mm really")
    text = text.replace(
        "t: [0.0, 0.9748585065718672, 3.8130894157053894]", "t: [0.0, 974.8585065718672, 3813.0894157053894]"
    )
    (tmp_path / "r.yaml").write_text(text)
    code, out, err = run_cli(
        ["calib", "show", tmp_path / "r.yaml"], capsys
    )  # shown, then refused as every command would
    assert code == 2 and "implausible" in out and "--units mm" in err and "--no-calib-checks" in err
    code, out, err = run_cli(["calib", "show", tmp_path / "r.yaml", "--no-calib-checks"], capsys)
    assert code == 0, err
    assert "warning" in out and "millimetres" in out


def test_bad_input_exits_2_and_leaves_existing_output_intact(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("units: m\ncameras:\n  - name: a\n")
    code, out, err = run_cli(["calib", "show", bad], capsys)
    assert code == 2 and "bad.yaml: camera 'a'" in err and "missing" in err and "Traceback" not in err
    target = tmp_path / "out.json"
    target.write_text("precious")
    fisheye = tmp_path / "fish.yaml"
    fisheye.write_text(
        EXAMPLE_FILES["rig"]
        .read_text()
        .replace(
            "    dist: [-0.112, 0.0871, 0.00031, -0.00042, -0.0213]\n",
            "    dist: [0.01, 0.0, 0.0, 0.0]\n    model: fisheye\n",
        )
    )
    code, out, err = run_cli(["calib", "convert", fisheye, target], capsys)
    assert code == 2 and "fisheye" in err
    assert target.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "fish.yaml", "out.json"]  # no temporary left
    code, out, err = run_cli(["calib", "show", tmp_path / "missing.toml"], capsys)
    assert code == 2 and "file not found" in err
    code, out, err = run_cli(["calib", "convert", EXAMPLE_FILES["rig"], tmp_path / "x.bin"], capsys)
    assert code == 2 and "--format" in err
