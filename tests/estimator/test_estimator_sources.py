"""One set of estimator weights for every keypoint source: the canonical joints, the source planes,
weights carried over from a one-set network, multi-source training and inference from OpenPose 2D."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from mvcap.errors import MvcapInputError
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import canonical_keypoints, estimator_inputs, source_planes
from mvcap.estimator.network import VolumetricEstimator
from mvcap.estimator.weights import canonical_state, load_estimator, save_estimator
from mvcap.skeletons import CANONICAL25, KEYPOINT_SETS, canonical_index, get_keypoint_set

SMALL = dict(encoder2d_widths=(4, 8), feature_channels=4, volume_size=8, encoder3d_widths=(4, 8), regressor_hidden=32)
SOURCES = ("blazepose33", "body25", "body25b", "openpose_coco18", "coco17", "halpe26")


def test_canonical_index_matches_names_and_aliases():
    for name in SOURCES:
        kset = get_keypoint_set(name)
        index = canonical_index(kset)
        assert index.shape == (25,)
        for i, canon in enumerate(CANONICAL25.names):  # same-named joints map to each other
            if kset.has(canon):
                assert index[i] == kset.index(canon), (name, canon)
        assert (index[:17] >= 0).all()  # every source has the COCO-17 joints
    blaze = get_keypoint_set("blazepose33")
    assert canonical_index(blaze)[CANONICAL25.index("left_big_toe")] == blaze.index("left_foot_index")
    halpe = get_keypoint_set("halpe26")
    assert canonical_index(halpe)[CANONICAL25.index("head_top")] == halpe.index("head")
    assert (canonical_index(get_keypoint_set("coco17"))[17:] == -1).all()
    assert "canonical25" not in KEYPOINT_SETS  # no detector writes it: data are never recognised as it


def test_canonical_keypoints_and_planes():
    coco = get_keypoint_set("coco17")
    kp = torch.rand(2, 3, len(coco), 3)
    out = canonical_keypoints(kp, "coco17")
    assert out.shape == (2, 3, 25, 3)
    torch.testing.assert_close(out[..., :17, :], kp)
    assert torch.isnan(out[..., 17:, :2]).all() and (out[..., 17:, 2] == 0).all()
    planes = source_planes("coco17", SOURCES)
    assert planes.shape == (25 + len(SOURCES),)
    assert planes[:17].eq(1).all() and planes[17:25].eq(0).all()
    assert planes[25:].tolist() == [0, 0, 0, 0, 1, 0]
    with pytest.raises(MvcapInputError, match="read blazepose33"):
        source_planes("coco17", ("blazepose33",))


def test_config_checks_sources():
    cfg = EstimatorConfig(keypoint_set="canonical25", sources=SOURCES)
    assert cfg.canonical and cfg.reads("body25") and not cfg.reads("smpl24")
    assert cfg.input_channels == 2 * 25 + 6
    assert EstimatorConfig().accepted == ("blazepose33",) and EstimatorConfig().input_channels == 33
    with pytest.raises(MvcapInputError, match="sources are given exactly when"):
        EstimatorConfig(keypoint_set="canonical25")
    with pytest.raises(MvcapInputError, match="sources are given exactly when"):
        EstimatorConfig(sources=("body25",))
    with pytest.raises(MvcapInputError, match="unknown keypoint set 'mystery'"):
        EstimatorConfig(keypoint_set="canonical25", sources=("mystery",))


def test_weights_of_one_set_carry_over_exactly(tmp_path):
    """A COCO-17 network made canonical answers COCO-17 input exactly as before: every COCO-17 joint has a
    canonical twin, and the new channels start at zero."""
    from mvcap.calib.camera_batch import CameraBatch
    from mvcap.synth.rigs import ring_rig

    torch.manual_seed(0)
    one = EstimatorConfig(keypoint_set="coco17", **SMALL)
    many = dataclasses.replace(one, keypoint_set="canonical25", sources=SOURCES)
    net = VolumetricEstimator(one).eval()
    canon = VolumetricEstimator(many)
    canon.load_state_dict({**canon.state_dict(), **canonical_state(net.state_dict(), one, many)})
    canon.eval()
    rig = ring_rig(3)
    cams = CameraBatch.from_cameras(list(rig), 2)
    rng = np.random.default_rng(0)
    kp = torch.tensor(
        np.concatenate([rng.uniform(300, 900, (2, 3, 17, 2)), rng.uniform(0.5, 1, (2, 3, 17, 1))], -1),
        dtype=torch.float32,
    )
    centre, w2c = torch.zeros(2, 3), torch.eye(3)
    with torch.no_grad():
        a = net(*estimator_inputs(one, kp, "coco17", cams, rig[0].size)[:2], centre, w2c)
        b = canon(*estimator_inputs(many, kp, "coco17", cams, rig[0].size)[:2], centre, w2c)
    torch.testing.assert_close(a.body_pose, b.body_pose)
    torch.testing.assert_close(a.pelvis, b.pelvis)
    with pytest.raises(MvcapInputError, match="read keypoint set\\(s\\) coco17, but the detections are 'body25'"):
        estimator_inputs(one, torch.zeros(2, 3, 25, 3), "body25", cams, rig[0].size)
    # saved and loaded, the canonical weights take every source and refuse others
    path = save_estimator(tmp_path / "many.pt", canon, many)
    for name in SOURCES:
        load_estimator(path, keypoint_set=name)
    with pytest.raises(MvcapInputError, match="smpl24"):
        load_estimator(path, keypoint_set="smpl24")


def test_weights_without_the_confidence_head_load_with_a_constant_one(tmp_path):
    config = EstimatorConfig(**SMALL)
    net = VolumetricEstimator(config)
    path = save_estimator(tmp_path / "old.pt", net, config)
    data = torch.load(path, weights_only=True)
    data["model"] = {k: v for k, v in data["model"].items() if not k.startswith("regressor.sigma.")}
    torch.save(data, path)
    loaded, _ = load_estimator(path)
    assert float(loaded.regressor.sigma.weight.detach().abs().sum()) == 0.0


def test_sampler_draws_each_sample_with_its_own_source():
    from mvcap.body import BodyModel
    from mvcap.body.priors import JointLimitPrior
    from mvcap.synth.sampler import SyntheticConfig, SyntheticSampler

    body = BodyModel.load()
    prior = JointLimitPrior()
    limits = (prior.lower.numpy(), prior.upper.numpy(), prior.mean_pose.numpy())
    cfg = SyntheticConfig(
        sources=SOURCES, hard_rate=1.0, centre_outlier_rate=1.0, centre_outlier_m=0.2, min_views=3, max_views=3
    )
    sampler = SyntheticSampler(body, limits, cfg, seed=0)
    seen = set()
    for _ in range(6):
        b = sampler.sample(4)
        assert b.keypoint_set == "canonical25" and b.keypoints2d.shape[2] == 25 and len(b.sources) == 4
        for i, name in enumerate(b.sources):  # each sample its own source, in the canonical order
            have = torch.as_tensor(canonical_index(get_keypoint_set(name)) >= 0)
            assert torch.isnan(b.keypoints3d[i, ~have]).all() and torch.isfinite(b.keypoints3d[i, have]).all()
            assert (b.keypoints2d[i][:, ~have, 2] == 0).all()
            missed = float((b.keypoints2d[i][:, have, 2] == 0).float().mean())  # the hard cases: about 30 % missed
            assert 0.1 < missed < 0.7, (name, missed)
        seen |= set(b.sources)
        hips = b.keypoints3d[:, list(CANONICAL25.hip_indices)].mean(1)
        assert float(torch.linalg.norm(b.center - hips, dim=-1).mean()) > 0.1  # outlier centres
    assert len(seen) >= 4


def test_training_reads_every_source_and_validates_each(tmp_path):
    from mvcap.training.train import Trainer, load_run_config

    overrides = [f"estimator.{k}={list(v) if isinstance(v, tuple) else v}" for k, v in SMALL.items()] + [
        "estimator.keypoint_set=canonical25",
        f"estimator.sources={list(SOURCES[:3])}",
        "estimator.align_yaw=true",
        "train.batch_size=2",
        "train.val_size=2",
        "synthetic.max_views=3",
        "synthetic.hard_rate=0.5",
        f"train.out={tmp_path}",
    ]
    config = load_run_config(None, overrides)
    trainer = Trainer(config)
    assert trainer.sampler.config.sources == SOURCES[:3]
    step = trainer.train_step()
    assert np.isfinite(step["total"]) and "uncertainty" in step
    val = trainer.validate()
    assert {f"val_mpjpe_mm_{s}" for s in SOURCES[:3]} <= set(val)
    # a one-set network starts the canonical run
    one = VolumetricEstimator(EstimatorConfig(**{**SMALL, "align_yaw": True}))
    one.set_rest_pelvis_from_body_model(trainer.body)
    save_estimator(tmp_path / "one.pt", one, EstimatorConfig(**{**SMALL, "align_yaw": True}))
    trainer.init_from(str(tmp_path / "one.pt"))
    other = EstimatorConfig(**{**SMALL, "align_yaw": True, "regressor_hidden": 16})
    save_estimator(tmp_path / "other.pt", VolumetricEstimator(other), other)
    with pytest.raises(MvcapInputError, match="another estimator config"):
        trainer.init_from(str(tmp_path / "other.pt"))
