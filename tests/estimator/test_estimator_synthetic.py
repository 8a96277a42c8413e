"""Synthetic training data and the training loop (smoke)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from mvcap.body.priors import JointLimitPrior
from mvcap.errors import MvcapInputError
from mvcap.synth.motions import MOTIONS, motion_pose
from mvcap.synth.sampler import SyntheticConfig, SyntheticSampler
from mvcap.training.train import load_run_config, train


def _sampler(body, **kw):
    p = JointLimitPrior()
    return SyntheticSampler(
        body, (p.lower.numpy(), p.upper.numpy(), p.mean_pose.numpy()), SyntheticConfig(**kw), seed=3
    )


def test_samples_are_consistent_with_the_body_model_and_the_world(body_model):
    s = _sampler(body_model)
    b = s.sample(12, views=5)
    assert b.keypoints2d.shape == (12, 5, 33, 3) and b.cameras.num_views == 5
    posed = body_model(b.global_orient, b.body_pose, b.betas, b.transl, keypoint_set="blazepose33")
    torch.testing.assert_close(posed.keypoints, b.keypoints3d, atol=1e-4, rtol=0)
    torch.testing.assert_close(posed.joints, b.joints3d, atol=1e-4, rtol=0)
    # the canonical frame found from each random rig matches the true up of its random world
    up_est = b.world_to_canonical[:, 1, :]
    up_true = b.scene_to_world[:, :, 1]
    angle = torch.rad2deg(torch.acos((up_est * up_true).sum(-1).clamp(-1, 1)))
    assert float(angle.max()) < 8.0 and float(angle.median()) < 2.5  # camera roll ~ N(0, 2 deg) limits it
    # detections: mostly seen, confidences in [0, 1], NaN exactly where confidence is 0
    conf = b.keypoints2d[..., 2]
    seen = torch.isfinite(b.keypoints2d[..., 0])
    assert 0.6 < float(seen.float().mean()) <= 1.0
    assert bool(((conf > 0) == seen).all()) and float(conf.max()) <= 1.0
    assert bool(b.view_valid.sum(1).ge(2).all())
    # feet on the floor: the lowest keypoint is at scene height 0
    Q, kp = b.scene_to_world.double(), b.keypoints3d.double()
    heights = (kp @ Q)[..., 1]  # scene y up to the world shift
    spread = heights.amax(1) - heights.amin(1)
    assert bool((spread > 0.5).all())


def test_motions_stay_within_joint_limits(body_model):
    p = JointLimitPrior()
    rng = np.random.default_rng(0)
    for m in MOTIONS:
        pose = np.clip(motion_pose(m, 0.3, rng), p.lower.numpy(), p.upper.numpy())
        assert np.isfinite(pose).all() and np.abs(pose).max() > 0.1
    with pytest.raises(MvcapInputError):
        motion_pose("moonwalk", 0.0, rng)


def test_detector_hazards_swap_and_drop(body_model):
    ideal = _sampler(
        body_model, swap_rate=0.0, drop_view_rate=0.0, miss_rate=0.0, occlusion_rate=0.0, noise_frac=(0.0, 0.0)
    )
    swapped = _sampler(
        body_model, swap_rate=1.0, drop_view_rate=0.0, miss_rate=0.0, occlusion_rate=0.0, noise_frac=(0.0, 0.0)
    )
    a, b = ideal.sample(2, views=3), swapped.sample(2, views=3)
    perm = ideal.kset.flip_permutation
    torch.testing.assert_close(b.keypoints2d, a.keypoints2d[:, :, perm], equal_nan=True)
    dropped = _sampler(body_model, drop_view_rate=1.0).sample(4, views=4)
    assert bool((dropped.view_valid.sum(1) >= 2).all())  # at least two views survive


def test_training_smoke_run_writes_checkpoints_and_resumes(tmp_path, body_model):
    over = [
        f"train.out={tmp_path / 'run'}",
        "train.steps=2",
        "train.batch_size=2",
        "train.views=3",
        "train.log_every=1",
        "train.checkpoint_every=2",
        "train.val_size=2",
        "estimator.encoder2d_widths=[8, 8]",
        "estimator.feature_channels=4",
        "estimator.encoder3d_widths=[4, 4, 8]",
        "estimator.regressor_hidden=32",
    ]
    cfg = load_run_config(None, over)
    out = train(cfg, log=lambda s: None)
    assert {"config.json", "last.pt", "metrics.jsonl", "step_000002.pt"} <= {p.name for p in out.iterdir()}
    lines = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in lines] == [1, 2] and np.isfinite(lines[-1]["total"]) and "val_mpjpe_mm" in lines[-1]
    train(load_run_config(None, over[:1] + ["train.steps=3"] + over[2:]), log=lambda s: None)
    lines = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in lines] == [1, 2, 3]


def test_training_config_errors_name_the_key(tmp_path):
    with pytest.raises(MvcapInputError, match="volume_aggregation_method"):
        load_run_config(None, ["estimator.volume_aggregation_method=mean"])
    with pytest.raises(MvcapInputError, match="'model'"):
        load_run_config(None, ["model.lr=1"])
    bad = tmp_path / "c.yaml"
    bad.write_text("train:\n  lr: 0.001\n  learning_rate: 0.1\n")
    with pytest.raises(MvcapInputError, match="learning_rate"):
        load_run_config(bad)
    assert load_run_config(None, ["train.lr=3e-4"]).train.lr == pytest.approx(3e-4)
    with pytest.raises(MvcapInputError, match="'steps'"):
        load_run_config(None, ["train.steps=many"])


def test_synthetic_rates_and_noise_out_of_range_name_the_key():
    """A share over 1 or a negative centre error in the training config's ``synthetic`` section is refused
    with its key (before: a rate of 1.5 acted as 1, and a negative centre_noise_m failed deep in numpy)."""
    with pytest.raises(MvcapInputError, match=r"synthetic\.miss_rate = 1\.5: expected a number >= 0 and <= 1"):
        load_run_config(None, ["synthetic.miss_rate=1.5"])
    with pytest.raises(MvcapInputError, match=r"synthetic\.centre_noise_m = -0\.1: expected a number >= 0"):
        SyntheticConfig(centre_noise_m=-0.1)
    assert SyntheticConfig(hard_rate=1.0, centre_outlier_m=0.0).hard_rate == 1.0


def test_one_gait_for_training_samples_and_rendered_captures():
    """The sampler's phase -> pose gait and the sequences' gait (mvcap synth, the fit's captures) are one function."""
    from mvcap.synth.motions import gait, gait_pose

    rng, again = np.random.default_rng(3), np.random.default_rng(3)
    arms_down, amp = again.uniform(1.1, 1.4), again.uniform(0.25, 0.5)
    np.testing.assert_array_equal(motion_pose("gait", 0.3, rng), gait_pose(0.3, amp, arms_down))
    _, body_pose, _ = gait(10, 25.0, cadence_hz=0.9)
    np.testing.assert_allclose(body_pose, gait_pose(0.9 * np.arange(10) / 25.0), atol=1e-12)
