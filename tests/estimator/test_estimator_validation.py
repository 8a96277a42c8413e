"""Held-out validation (``mvcap validate``), the averaging baseline, bf16, the LR schedule and fine-tuning."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from conftest import run_cli
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.network import VolumetricEstimator
from mvcap.training.train import Trainer, load_run_config
from mvcap.training.validation import ValidationSettings, chordal_mean, validate
from mvcap.estimator.weights import DEFAULT_WEIGHTS, load_estimator
from mvcap.rotations import axis_angle_to_matrix


def test_chordal_mean_of_rotations():
    z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    R = axis_angle_to_matrix(torch.stack([0.2 * z, 0.6 * z]))[:, None]  # (V=2, B=1, 3, 3)
    mean = chordal_mean(R, torch.ones(2, 1))
    np.testing.assert_allclose(mean[0].numpy(), axis_angle_to_matrix(0.4 * z).numpy(), atol=1e-12)
    only_second = chordal_mean(R, torch.tensor([[0.0], [1.0]]))
    np.testing.assert_allclose(only_second[0].numpy(), R[1, 0].numpy(), atol=1e-12)


@pytest.fixture(scope="module")
def shipped():
    return load_estimator("default")


def test_validation_scores_the_shipped_weights(shipped):
    net, config = shipped
    a = validate(net, config, ValidationSettings(samples=12, views=4, batch_size=6))
    b = validate(net, config, ValidationSettings(samples=12, views=4, batch_size=6))
    assert a.mpjpe_mm == b.mpjpe_mm  # the held-out draw is fixed by its seed
    assert a.pa_mpjpe_mm <= a.mpjpe_mm
    # moving the pelvis onto the truth's changes each joint's error by at most the pelvis joint's own error
    assert a.root_mpjpe_mm != a.mpjpe_mm and abs(a.root_mpjpe_mm - a.mpjpe_mm) < a.pelvis_mm + 1.0
    assert sum(s["samples"] for s in a.per_source.values()) == 12
    motions = {k: v for k, v in a.per_source.items() if k != "limits"}
    n = sum(v["samples"] for v in motions.values())
    assert a.motions_mpjpe_mm == pytest.approx(sum(v["mpjpe_mm"] * v["samples"] for v in motions.values()) / n)
    assert a.mpjpe_mm < 150.0  # trained weights; an untrained network of the same config is far off (next test)
    untrained = VolumetricEstimator(config)
    untrained.set_rest_pelvis(net.rest_pelvis, net.rest_pelvis_dirs)
    assert validate(untrained, config, ValidationSettings(samples=12, views=4, batch_size=6)).mpjpe_mm > a.mpjpe_mm + 50
    other = validate(net, config, ValidationSettings(samples=12, views=4, batch_size=6, seed=5))
    assert other.mpjpe_mm != a.mpjpe_mm
    bf16 = validate(net, config, ValidationSettings(samples=12, views=4, batch_size=6, bf16=True))
    assert bf16.precision == "bf16" and abs(bf16.mpjpe_mm - a.mpjpe_mm) < 3.0


def test_per_view_average_uses_one_view_at_a_time(shipped):
    net, config = shipped
    avg = validate(net, config, ValidationSettings(samples=8, views=3, batch_size=8, method="per_view_average"))
    assert avg.method == "per_view_average" and math.isfinite(avg.mpjpe_mm)
    single = validate(net, config, ValidationSettings(samples=8, views=1, batch_size=8, method="per_view_average"))
    assert single.mpjpe_mm != avg.mpjpe_mm
    with pytest.raises(Exception, match="at least 2 views"):
        validate(net, config, ValidationSettings(samples=2, views=1))


def test_validate_command(tmp_path, capsys):
    code, stdout, _ = run_cli(["validate", "--samples", "4", "--batch-size", "4", "--threads", "1", "--json"], capsys)
    assert code == 0
    out = json.loads(stdout)
    assert out["weights"] == "default" and out["samples"] == 4 and out["mpjpe_mm"] > 0
    code, _, err = run_cli(["validate", tmp_path / "missing.pt"], capsys)
    assert code == 2
    assert "no such estimator weights file" in err
    assert run_cli(["validate", "--samples", "2", "--method", "median"], capsys)[0] == 2


def test_cosine_learning_rate_and_init_weights(tmp_path):
    config = load_run_config(
        "mvcap/estimator/configs/heatmaps_multi_cpu.yaml",  # the shipped weights' recipe
        [
            f"train.out={tmp_path}",
            "train.steps=100",
            "train.lr=1e-3",
            "train.lr_final_factor=0.1",
            "train.val_size=2",
            "train.warmup_steps=0",
        ],
    )
    trainer = Trainer(config)
    assert trainer.learning_rate(0) == pytest.approx(1e-3)
    assert trainer.learning_rate(50) == pytest.approx(0.55e-3)
    assert trainer.learning_rate(100) == pytest.approx(1e-4)
    trainer.init_from(str(DEFAULT_WEIGHTS))
    shipped, _ = load_estimator("default")
    for (name, a), b in zip(trainer.net.state_dict().items(), shipped.state_dict().values()):
        assert torch.equal(a, b), name
    mean = load_run_config(
        "mvcap/estimator/configs/heatmaps_multi_cpu.yaml",
        [f"train.out={tmp_path}", "train.val_size=2", "estimator.aggregation=mean"],
    )
    trainer = Trainer(mean)  # the aggregation has no parameters: the softmax network's weights carry over whole
    trainer.init_from(str(DEFAULT_WEIGHTS))
    for (name, a), b in zip(trainer.net.state_dict().items(), shipped.state_dict().values()):
        assert torch.equal(a, b), name
    assert trainer.net.aggregation == "mean"
    other = load_run_config(None, [f"train.out={tmp_path}", "train.val_size=2", "estimator.feature_channels=8"])
    with pytest.raises(Exception, match="another estimator config"):
        Trainer(other).init_from(str(DEFAULT_WEIGHTS))
    assert isinstance(config.estimator, EstimatorConfig)
