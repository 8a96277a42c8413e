"""Default pose prior, shape prior, and the ``mvcap body show`` command."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import torch

from mvcap.body.priors import JointLimitPrior, load_pose_prior, shape_prior
from mvcap.skeletons import SMPL24
from conftest import run_cli

JI = {n: i - 1 for i, n in enumerate(SMPL24.names)}  # index into body_pose


def pose(**deg):
    """body_pose (1, 23, 3) from {joint_axis: degrees}, e.g. left_knee_x=90."""
    p = torch.zeros(1, 23, 3, dtype=torch.float64)
    for key, v in deg.items():
        joint, axis = key[:-2], "xyz".index(key[-1])
        p[0, JI[joint], axis] = math.radians(v)
    return p


def test_joint_limits_penalise_only_outside_the_range():
    prior = JointLimitPrior(pull_weight=0.0)
    assert prior(pose()).item() == 0.0
    assert prior(pose(left_knee_x=120)).item() == 0.0  # knee flexion is fine
    assert prior(pose(left_knee_x=-40)).item() > 0.05  # hyperextension is not
    assert prior(pose(right_knee_x=-40)).item() == pytest.approx(prior(pose(left_knee_x=-40)).item())
    assert prior(pose(left_elbow_y=-120)).item() == 0.0 and prior(pose(left_elbow_y=60)).item() > 0.1
    assert prior(pose(right_elbow_y=120)).item() == 0.0 and prior(pose(right_elbow_y=-60)).item() > 0.1  # mirrored
    assert (
        prior(pose(left_hip_x=-100)).item() == 0.0 and prior(pose(left_hip_x=60)).item() > 0.05
    )  # flexion fine, hyperextension not


def test_pull_toward_mean_pose_and_gradients():
    prior = JointLimitPrior(pull_weight=0.01)
    arms_down = pose(
        left_shoulder_z=-70, right_shoulder_z=70, left_elbow_y=-15, right_elbow_y=15, left_knee_x=5, right_knee_x=5
    )
    assert prior(arms_down).item() == pytest.approx(0.0, abs=1e-12)
    assert prior(pose()).item() > 0.0
    x = (torch.randn(2, 69, dtype=torch.float64) * 1.5).requires_grad_()
    assert torch.autograd.gradcheck(prior, (x,))
    assert isinstance(load_pose_prior(None), JointLimitPrior)


def test_shape_prior():
    b = torch.tensor([[1.0, 2.0], [0.0, 0.0]], requires_grad=True)
    v = shape_prior(b)
    np.testing.assert_allclose(v.detach().numpy(), [5.0, 0.0])
    v.sum().backward()
    np.testing.assert_allclose(b.grad.numpy(), [[2.0, 4.0], [0.0, 0.0]])


# --- CLI -----------------------------------------------------------------------


def test_body_show_default_and_obj(tmp_path, capsys):
    obj = tmp_path / "tpose.obj"
    code, out, err = run_cli(["body", "show", "-o", obj, "--json"], capsys)
    assert code == 0, err
    import json

    summary = json.loads(out)
    assert summary["joints"] == 24 and summary["vertices"] > 6000
    s = summary["stature_m"]
    assert s["-2"] < s["+0"] < s["+2"] and 1.4 < s["-2"] and s["+2"] < 2.0
    lines = obj.read_text().splitlines()
    assert sum(1 for ln in lines if ln.startswith("v ")) == summary["vertices"]
    assert sum(1 for ln in lines if ln.startswith("f ")) == summary["faces"]
    code, out, err = run_cli(["body", "show"], capsys)
    assert code == 0 and "24 joints" in err and "stature over beta_1" in err and out == ""


def test_body_show_bad_inputs_exit_2(tmp_path, capsys):
    code, _, err = run_cli(["body", "show", "--body-model", tmp_path / "missing.pkl"], capsys)
    assert code == 2 and "missing.pkl" in err and "not found" in err

    class Evil:
        def __reduce__(self):
            import os

            return (os.system, ("echo pwned",))

    bad = tmp_path / "SMPL_NEUTRAL.pkl"
    bad.write_bytes(pickle.dumps({"f": Evil()}, protocol=2))
    code, out, err = run_cli(["body", "show", "--body-model", bad], capsys)
    assert code == 2 and "refused to unpickle" in err and "system" in err and "pwned" not in out + err

    np.savez(tmp_path / "nokeys.npz", v_template=np.zeros((5, 3)))
    code, _, err = run_cli(["body", "show", "--body-model", tmp_path / "nokeys.npz"], capsys)
    assert code == 2 and "nokeys.npz" in err and "missing key 'kintree_table'" in err
    code, _, err = run_cli(["body", "show", "--no-such-option"], capsys)
    assert code == 2
