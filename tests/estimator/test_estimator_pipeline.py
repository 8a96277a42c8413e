"""``mvcap run --estimator``: the fit starts from the learned estimator's output."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from mvcap.errors import MvcapInputError
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.network import VolumetricEstimator
from mvcap.estimator.weights import save_estimator
from mvcap.skeletons import get_keypoint_set
from conftest import run_cli
from run_fixtures import synth_keypoints_run_args

SMALL = dict(encoder2d_widths=(4, 8), feature_channels=4, volume_size=8, encoder3d_widths=(4, 8), regressor_hidden=32)


@pytest.fixture(scope="module")
def estimator_capture(tmp_path_factory):
    from mvcap.body import BodyModel
    from mvcap.calib.io import save_rig
    from mvcap.synth.rigs import ring_rig
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise

    root = tmp_path_factory.mktemp("estcap")
    body = BodyModel.load()
    rig = ring_rig()
    cap = make_capture(body, rig, T=4, noise=DetectorNoise(px=1.0), seed=5)
    wrist = get_keypoint_set("blazepose33").index("left_wrist")
    for i, (name, det) in enumerate(cap.detections.items()):
        if i > 0:  # the left wrist seen by one view in frame 1: the estimator's output has weight (issue 29)
            det.keypoints[1, wrist, 2] = 0.0
        det.save(root / "keypoints" / f"{name}.npz")
    save_rig(rig, root / "rig.yaml")
    torch.manual_seed(0)
    config = EstimatorConfig(**SMALL)
    net = VolumetricEstimator(config)
    net.set_rest_pelvis_from_body_model(body)
    save_estimator(root / "est.pt", net, config)
    coco = EstimatorConfig(keypoint_set="coco17", **SMALL)
    save_estimator(root / "coco.pt", VolumetricEstimator(coco), coco)
    return {"calib": root / "rig.yaml", "keypoints": root / "keypoints", "joints": cap.joints, "dir": root}


def _run_args(capture) -> list:
    """``mvcap run`` of ``capture`` (the estimator_capture fixture) at 30 frames/s, smpl.npz only; add -o and the rest."""
    return ["run", "--calib", capture["calib"], "--keypoints", capture["keypoints"], "--fps", "30", "--export", "npz"]


def test_run_with_estimator_init(estimator_capture, capsys, tmp_path):
    from mvcap.eval.metrics import evaluate_joints
    from mvcap.export.smpl_npz import load_smpl_npz

    out = tmp_path / "run"
    base = [*_run_args(estimator_capture), "-o", out]
    code, _, err = run_cli(
        [*base, "--estimator", estimator_capture["dir"] / "est.pt", "--batch-size", "3", "--device", "cpu"], capsys
    )
    assert code == 0, err
    assert err.splitlines()[0] == "run: loading the models and checking the inputs"  # no silent start (issue 29)
    assert "starting from the estimator" in err
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["stages"]["fit"]["init"] == "estimator" and manifest["stages"]["fit"]["estimator_frames"] == 4
    assert len(manifest["inputs"]["estimator"]["sha256"]) == 64
    assert manifest["config"]["estimator"]["weights"].endswith("est.pt")
    result = load_smpl_npz(out / "smpl.npz")
    assert result.valid.all() and np.isfinite(result.poses).all()
    # an untrained estimator is a poor start, yet the refinement still lands on the body
    assert evaluate_joints(result.joints, estimator_capture["joints"])["mpjpe"] < 0.1
    # with --estimator none the fit is redone from the keypoints3d start
    code, _, err = run_cli([*base, "--estimator", "none"], capsys)
    assert code == 0, err
    assert "fit: unchanged" not in err
    assert json.loads((out / "run.json").read_text())["stages"]["fit"]["init"] == "keypoints3d"


@pytest.mark.parametrize(
    "weights, message",
    [("missing.pt", "no such estimator weights file"), ("coco.pt", "trained on keypoint set(s) coco17")],
)
def test_run_with_bad_estimator_exits_2(estimator_capture, capsys, tmp_path, weights, message):
    out = tmp_path / "run"
    args = [*_run_args(estimator_capture), "-o", out]
    code, _, err = run_cli([*args, "--estimator", estimator_capture["dir"] / weights], capsys)
    assert code == 2
    assert message in " ".join(err.split())
    if weights == "missing.pt":  # found before any stage runs (issue 17): nothing is written
        assert not out.exists()
    else:  # the keypoint set is known only once the keypoints are read
        assert (out / "triangulation.npz").is_file() and not (out / "smpl.npz").exists()


def test_fit_sequence_starts_from_the_given_init():
    """With no optimiser iterations the fit returns its starting point: the estimator's, when given."""
    from mvcap.body import BodyModel
    from mvcap.body.priors import JointLimitPrior
    from mvcap.synth.rigs import ring_rig
    from mvcap.body.params import BodyParams
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import SequenceFitSettings, FitStart, fit_sequence
    from mvcap.synth.bodies import make_capture
    from mvcap.geometry.triangulation import triangulate_sequence

    body = BodyModel.load()
    rig = ring_rig()
    cap = make_capture(body, rig, T=3, seed=2)
    tri = triangulate_sequence(rig, cap.detections)
    rng = np.random.default_rng(0)
    init = BodyParams(
        rng.normal(0, 0.3, (3, 3)), rng.normal(0, 0.2, (3, 23, 3)), rng.normal(0, 1, 8), rng.normal(0, 0.1, (3, 3))
    )
    none = RefineConfig(iterations_3d=0, iterations=0)
    params = fit_sequence(
        body, rig, cap.detections, tri, JointLimitPrior(), SequenceFitSettings(none), FitStart(init)
    ).params
    np.testing.assert_allclose(params.body_pose, init.body_pose, atol=1e-6)
    np.testing.assert_allclose(params.transl, init.transl, atol=1e-6)
    np.testing.assert_allclose(params.betas, np.r_[init.betas, 0.0, 0.0], atol=1e-6)  # padded to 10
    default = fit_sequence(body, rig, cap.detections, tri, JointLimitPrior(), SequenceFitSettings(none)).params
    assert not np.allclose(default.body_pose, init.body_pose)
    with pytest.raises(MvcapInputError, match="2 frames, the triangulation 3"):
        short = BodyParams(init.global_orient[:2], init.body_pose[:2], init.betas, init.transl[:2])
        fit_sequence(body, rig, cap.detections, tri, JointLimitPrior(), SequenceFitSettings(none), FitStart(short))


def test_run_estimator_only_reports_the_shipped_estimate(estimator_capture, capsys, tmp_path):
    """`--estimator default --estimator-only` writes the shipped network's estimate, unfitted, and `--bf16`
    gives nearly the same body; `--estimator-only` with `--estimator none` is refused before anything runs."""
    from mvcap.eval.metrics import evaluate_joints
    from mvcap.export.smpl_npz import load_smpl_npz

    base = _run_args(estimator_capture)
    results = {}
    for name, extra in (("fp32", []), ("bf16", ["--bf16"])):
        out = tmp_path / name
        code, _, err = run_cli([*base, "-o", out, "--estimator", "default", "--estimator-only", *extra], capsys)
        assert code == 0, err
        fit = json.loads((out / "run.json").read_text())["stages"]["fit"]
        assert fit["init"] == "estimator" and fit["fitted"] is False and fit["refined"] is False
        results[name] = load_smpl_npz(out / "smpl.npz")
    mpjpe = evaluate_joints(results["fp32"].joints, estimator_capture["joints"])["mpjpe"]
    assert mpjpe < 0.12  # the estimate alone: a start, not a fit (see bench/RESULTS.md for the validation figures)
    assert np.abs(results["bf16"].joints - results["fp32"].joints).max() < 0.03
    code, _, err = run_cli([*base, "-o", tmp_path / "none", "--estimator", "none", "--estimator-only"], capsys)
    assert code == 2 and "cannot go with --estimator none" in err
    assert not (tmp_path / "none").exists()


def test_shipped_weights_read_openpose_json(tmp_path, capsys):
    """A lab's OpenPose output (BODY_25 JSON, two people per file) through `mvcap run`: the shipped estimator reads
    it (no warning: the fit starts from it), and its estimate alone lands near the chosen person's true body."""
    from mvcap.eval.metrics import evaluate_joints
    from mvcap.export.smpl_npz import load_smpl_npz

    cap = tmp_path / "cap"
    code, _, err = run_cli(
        ["synth", cap, "--people", "2", "--seconds", "1", "--fps", "10", "--size", "320x180", "--no-offsets"], capsys
    )
    assert code == 0, err
    base = synth_keypoints_run_args(cap, "10", "--export", "npz")
    code, _, err = run_cli([*base, "-o", tmp_path / "fit"], capsys)
    assert code == 0, err
    fit = json.loads((tmp_path / "fit" / "run.json").read_text())["stages"]["fit"]
    # the weights read BODY_25 (not skipped: no warning); every keypoint is seen by two views here, so the estimator's
    # output would have no weight and it is not run (issue 29), and the fit starts from the keypoints
    assert "estimator_skipped" not in fit and "shipped estimator reads" not in err
    assert fit["estimator_frames"] == 0 and fit["init"] == "keypoints3d" and "it was not run" in err
    code, _, err = run_cli([*base, "-o", tmp_path / "alone", "--estimator-only"], capsys)
    assert code == 0, err
    estimate = load_smpl_npz(tmp_path / "alone" / "smpl.npz").joints
    truth = [load_smpl_npz(cap / "people" / str(p) / "gt_smpl.npz").joints for p in (0, 1)]
    mpjpe = min(evaluate_joints(estimate, t)["mpjpe"] for t in truth)  # the person auto chose
    assert mpjpe < 0.1, mpjpe
