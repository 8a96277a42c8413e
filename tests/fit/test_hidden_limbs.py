"""Issue 32 on a real clip: Pose2Sim's single-person demo from its OpenPose BODY_25B JSON, the left leg blanked in
every view for one second. The estimator used to put the hidden leg beside the other one (knee / ankle 262 /
514 mm from the reference, against 93 / 69 mm with ``--estimator none``); now it may not make them worse.

Skips, saying why, without the demo (``python scripts/fetch_pose2sim_demo.py``) or its BODY_25B JSON
(``python bench/bench_hidden_limbs.py --real --from-git CLONE`` copies it from a clone of perfanalytics/pose2sim).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from realdata import pose2sim_demo

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))


@pytest.mark.slow
def test_real_clip_left_leg_hidden_for_a_second_default_no_worse_than_without_the_estimator(tmp_path):
    demo = pose2sim_demo("Demo_SinglePerson")
    from bench_hidden_limbs import HIDDEN_LEG, WINDOW, blank, data_root, mvcap

    from mvcap.calib.io import load_rig
    from mvcap.detect.store import load_detections
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.fit.stage import stack_keypoints
    from mvcap.geometry.triangulation import dlt
    from mvcap.skeletons import get_keypoint_set

    openpose = data_root() / "pose2sim-openpose-7b11028"
    if not openpose.is_dir():
        pytest.skip(
            f"the demo's OpenPose BODY_25B JSON is not in {openpose} (bench/bench_hidden_limbs.py --real --from-git CLONE)"
        )
    calib = demo / "calibration" / "Calib.qca.txt"
    kset = get_keypoint_set("body_25b")
    common = ["--keypoint-set", "body_25b", "--fps", "60", "--calib", str(calib)]
    mvcap("run", "--keypoints", str(openpose), *common, "-o", str(tmp_path / "ref"), "--until", "triangulate")
    rig = load_rig(calib)
    obs = stack_keypoints(rig, load_detections(tmp_path / "ref", rig.names))
    xy = np.stack(
        [rig[n].undistort_points(np.nan_to_num(obs[:, i, :, :2]), normalized=True) for i, n in enumerate(rig.names)], 2
    )
    w = np.where(obs[..., 2] >= 0.3, obs[..., 2], 0.0).transpose(0, 2, 1)
    Rt = np.stack([np.hstack([rig[n].R, rig[n].t[:, None]]) for n in rig.names])
    T, K = w.shape[:2]
    ref = dlt(Rt, xy.reshape(T * K, len(rig.names), 2), w.reshape(T * K, -1)).reshape(T, K, 3)
    blank(openpose, tmp_path / "kp", [kset.index(n) for n in HIDDEN_LEG], WINDOW)
    err = {}
    for est in ("none", "default"):
        mvcap(
            "run",
            "--keypoints",
            str(tmp_path / "kp"),
            *common,
            "-o",
            str(tmp_path / est),
            "--export",
            "npz",
            "--estimator",
            est,
        )
        kp = load_smpl_npz(tmp_path / est / "smpl.npz").model_keypoints[slice(*WINDOW)]
        err[est] = [
            float(np.median(np.linalg.norm(kp[:, kset.index(n)] - ref[slice(*WINDOW), kset.index(n)], axis=-1)))
            for n in ("left_knee", "left_ankle")
        ]
    assert err["default"][0] <= err["none"][0] + 0.002 and err["default"][1] <= err["none"][1] + 0.002, (
        err
    )  # was 262 / 514 mm
    assert max(err["default"]) < 0.12, err
    fit = json.loads((tmp_path / "default" / "run.json").read_text())["stages"]["fit"]
    gate = fit["estimator_gate"]
    assert gate["frames_gated"] >= 50 and gate["joint_frames_gated"] > 0, gate
    assert any("disagreed with the seen keypoints" in w for w in fit.get("warnings", [])), fit.get("warnings")
