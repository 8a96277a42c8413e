"""mvcap eval: frame matching, metrics against known answers, joint angles."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mvcap.eval.angles import joint_angles
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import save_smpl_npz


def _result(poses, joints, times, valid=None, sha="abc"):
    T = len(poses)
    return SmplResult(
        poses=poses,
        trans=np.zeros((T, 3)),
        betas=np.zeros(10),
        joints=joints,
        model_keypoints=np.zeros((T, 1, 3)),
        keypoints3d=np.zeros((T, 1, 4)),
        keypoint_set="smpl24",
        keypoint_names=np.array(["pelvis"]),
        camera_names=np.array(["c"]),
        frame_times=times,
        valid=np.ones(T, bool) if valid is None else valid,
        reproj_error_px=np.zeros((T, 1)),
        mocap_framerate=30.0,
        body_model="m",
        body_model_sha256=sha,
    )


def test_joint_angles_known_answers():
    poses = np.zeros((4, 72))
    poses[0, 3 * 4] = np.radians(90)  # left knee flexion (+x)
    poses[1, 3 * 5] = np.radians(90)  # right knee flexion (+x on both sides)
    poses[2, 3 * 1] = -np.radians(30)  # left hip flexion (-x)
    poses[3, 3 * 16 + 2] = np.radians(40)  # left shoulder elevation (+z)
    poses[3, 3 * 17 + 2] = -np.radians(40)  # right shoulder elevation (mirror: -z)
    a = joint_angles(poses)
    assert a["left_knee"][0, 0] == pytest.approx(90) and a["right_knee"][1, 0] == pytest.approx(90)
    assert a["left_hip"][2, 0] == pytest.approx(30) and abs(a["left_hip"][2, 1]) < 1e-9
    assert a["left_shoulder"][3, 1] == pytest.approx(40) and a["right_shoulder"][3, 1] == pytest.approx(40)
    assert np.allclose(a["left_elbow"], 0)


def test_eval_command_by_hand(tmp_path, capsys):
    from mvcap.cli.main import entry

    T = 5
    rng = np.random.default_rng(0)
    joints = rng.normal(size=(T, 24, 3))
    gt = _result(np.zeros((T, 72)), joints, np.arange(T) / 30.0)
    pred_joints = joints.copy()
    pred_joints[:, :, 0] += 0.012  # 12 mm everywhere
    pred_poses = np.zeros((T, 72))
    pred_poses[:, 3 * 4] = np.radians(5)  # 5 degrees of extra left-knee flexion
    valid = np.ones(T, bool)
    valid[2] = False
    pred = _result(
        pred_poses, pred_joints, np.arange(T) / 30.0 + 0.004, valid
    )  # a 4 ms clock offset still pairs frames
    save_smpl_npz(tmp_path / "gt.npz", gt)
    save_smpl_npz(tmp_path / "pred.npz", pred)
    with pytest.raises(SystemExit) as e:
        entry(["eval", str(tmp_path / "pred.npz"), str(tmp_path / "gt.npz"), "--json"])
    assert e.value.code == 0
    r = json.loads(capsys.readouterr().out)
    assert r["frames_compared"] == 4
    assert r["mpjpe_m"] == pytest.approx(0.012) and r["pa_mpjpe_m"] < 1e-9
    assert r["pck150"] == 1.0 and r["auc_0_150mm"] == pytest.approx(28 / 31)  # passes from the 15 mm threshold on
    assert r["joint_angle_error_deg"]["left_knee"]["flexion"] == pytest.approx(5.0)
    assert r["joint_angle_error_deg"]["right_knee"]["flexion"] == pytest.approx(0.0)
    assert len(r["per_frame"]["mpjpe_m"]) == 4 and set(r["per_joint"]) >= {"pelvis", "left_knee"}
    # frames that do not overlap in time: a clear error
    far = _result(pred_poses, pred_joints, np.arange(T) / 30.0 + 10.0)
    save_smpl_npz(tmp_path / "far.npz", far)
    with pytest.raises(SystemExit) as e:
        entry(["eval", str(tmp_path / "far.npz"), str(tmp_path / "gt.npz")])
    assert e.value.code == 2 and "same capture" in capsys.readouterr().err
