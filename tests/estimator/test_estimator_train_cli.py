"""``mvcap train``: a tiny end-to-end run, resume, and bad configs (exit 2, the key named)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from conftest import run_cli
from mvcap.estimator.weights import FORMAT, FORMAT_VERSION

TINY = """\
estimator:
  encoder2d_widths: [4, 8]
  feature_channels: 4
  volume_size: 8
  encoder3d_widths: [4, 8]
  regressor_hidden: 16
  regressor_iterations: 2
synthetic:
  min_views: 2
  max_views: 3
train:
  steps: 2
  batch_size: 2
  log_every: 1
  checkpoint_every: 2
  val_size: 2
  threads: 1
"""


@pytest.fixture
def tiny_config(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY, encoding="utf-8")
    return path


def _records(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def test_train_then_resume(tiny_config, tmp_path, capsys):
    run = tmp_path / "run"
    assert run_cli(["train", tiny_config, "-o", run, "--device", "cpu"], capsys)[0] == 0
    assert (run / "last.pt").is_file() and (run / "step_000002.pt").is_file()
    assert json.loads((run / "config.json").read_text())["train"]["steps"] == 2
    recs = _records(run)
    assert [r["step"] for r in recs] == [1, 2]
    assert "val_mpjpe_mm" in recs[-1] and "val_pa_mpjpe_mm" in recs[-1]
    assert recs[-1]["val_pa_mpjpe_mm"] <= recs[-1]["val_mpjpe_mm"]
    ckpt = torch.load(run / "last.pt", map_location="cpu", weights_only=True)
    assert ckpt["step"] == 2 and ckpt["format"] == FORMAT and ckpt["format_version"] == FORMAT_VERSION
    assert ckpt["mode"] == "heatmaps" and ckpt["keypoint_set"] == "blazepose33"
    before = ckpt["model"]

    # resume: continues from step 2 to step 4 with an override for the step count and a lower rate
    assert run_cli(["train", tiny_config, "train.steps=4", "train.lr=5e-5", "-o", run], capsys)[0] == 0
    recs = _records(run)
    assert [r["step"] for r in recs] == [1, 2, 3, 4]
    after = torch.load(run / "last.pt", map_location="cpu", weights_only=True)
    assert after["step"] == 4 and (run / "step_000004.pt").is_file()
    assert [g["lr"] for g in after["optimizer"]["param_groups"]] == [5e-5, 5e-5]
    assert any(not torch.equal(before[k], after["model"][k]) for k in before if before[k].is_floating_point())

    # --no-resume starts afresh (step 1 again), nothing is lost from the log
    assert run_cli(["train", tiny_config, "-o", run, "--steps", "1", "--no-resume"], capsys)[0] == 0
    assert [r["step"] for r in _records(run)] == [1, 2, 3, 4, 1]


@pytest.mark.parametrize(
    "args, words",
    [
        (["estimator.widths=3"], ["widths", "unknown"]),
        (["train.lr=fast"], ["lr"]),
        (["train.steps=-3"], ["steps"]),
        (["estimator.volume_size=12"], ["volume_size"]),
        (["train.device=tpu"], ["device"]),
        (["optimizer.lr=1"], ["optimizer"]),
        (["train.lr"], ["SECTION.KEY=VALUE"]),
    ],
)
def test_bad_config_names_the_key(tiny_config, tmp_path, capsys, args, words):
    code, out, err = run_cli(["train", tiny_config, *args, "-o", tmp_path / "run"], capsys)
    assert code == 2
    text = out + err
    assert "error" in text
    for w in words:
        assert w in text
    assert not (tmp_path / "run" / "last.pt").exists()


def test_missing_or_bad_config_file(tmp_path, capsys):
    code, out, err = run_cli(["train", tmp_path / "nope.yaml"], capsys)
    assert code == 2
    assert "nope.yaml" in out + err
    bad = tmp_path / "bad.yaml"
    bad.write_text("estimator:\n  mode: heatmaps\n  colour: red\n", encoding="utf-8")
    code, out, err = run_cli(["train", bad], capsys)
    assert code == 2
    text = out + err
    assert "colour" in text and "bad.yaml" in text


def test_recipe_config_loads():
    from mvcap.training.train import load_run_config

    recipe = Path(__file__).parents[2] / "mvcap" / "estimator" / "configs" / "heatmaps_cpu.yaml"
    cfg = load_run_config(recipe)
    assert cfg.estimator.mode == "heatmaps" and cfg.estimator.keypoint_set == "blazepose33"
    assert cfg.train.threads == 1 and cfg.train.device == "cpu"


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_without_cuda_exits_2(tiny_config, tmp_path, capsys):
    code, out, err = run_cli(["train", tiny_config, "-o", tmp_path / "run", "--device", "cuda"], capsys)
    assert code == 2
    assert "CUDA is not available" in " ".join((out + err).split())


def test_every_checkpoint_is_validated_even_between_log_steps(tiny_config, tmp_path, capsys):
    run = tmp_path / "run"
    assert (
        run_cli(
            ["train", tiny_config, "train.log_every=5", "train.checkpoint_every=2", "--steps", "3", "-o", run], capsys
        )[0]
        == 0
    )
    recs = _records(run)
    assert [r["step"] for r in recs] == [2, 3]
    assert all("val_mpjpe_mm" in r for r in recs)


def test_bad_value_in_the_file_names_file_section_and_key(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  batch_size: 0\n", encoding="utf-8")
    code, out, err = run_cli(["train", bad], capsys)
    assert code == 2
    text = " ".join((out + err).split())
    assert "bad.yaml, section 'train'" in text and "batch_size" in text
