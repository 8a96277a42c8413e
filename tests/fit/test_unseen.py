"""Unseen joints are reported, not hidden (issue 32): a capture whose left leg no view sees for a window, run end
to end through ``mvcap run --keypoints``; quality.json, report.html, keypoints.c3d, keypoints.trc, smpl.npz and
``mvcap opensim`` must each tell the guessed frames from the measured ones."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from realdata import pose2sim_demo
from mvcap.fit.evidence import (
    MIN_UNSEEN_FRAMES,
    joint_evidence,
    long_runs,
    pose_source,
    smpl_joint_of,
    unseen_joints,
    unseen_keypoints,
)
from mvcap.skeletons import BODY25, SMPL24
from conftest import run_cli

T, FPS = 30, 30.0
HIDDEN = slice(10, 22)  # frames 10-21: 12 frames, 0.40 s
LEG = ("left_knee", "left_ankle", "left_big_toe", "left_small_toe", "left_heel")
LEG_JOINTS = ("left_knee", "left_ankle", "left_foot")


def test_keypoint_names_mark_smpl_joints():
    assert [smpl_joint_of(n) for n in LEG] == ["left_knee", "left_ankle", "left_foot", "left_foot", "left_foot"]
    assert (
        smpl_joint_of("right_foot_index") == "right_foot"
        and smpl_joint_of("nose") == "head"
        and smpl_joint_of("mid_hip") == "pelvis"
    )
    assert smpl_joint_of("left_pinky") == "left_hand" and smpl_joint_of("upper_neck") == "neck"


def test_only_runs_of_the_bound_count_and_never_given_keypoints_are_not_unseen():
    K = len(BODY25.names)
    kp = np.ones((T, K, 4))
    ki, kn, kt = BODY25.names.index("left_knee"), BODY25.names.index("right_knee"), BODY25.names.index("left_big_toe")
    kp[10:22, ki, 3] = 0  # 12 frames: unseen
    kp[3 : 3 + MIN_UNSEEN_FRAMES - 1, kn, 3] = 0  # one frame short of the bound: bridged, not unseen
    kp[:, kt, 3] = 0  # never given
    valid = np.ones(T, bool)
    u = unseen_keypoints(kp, valid)
    assert np.flatnonzero(u[:, ki]).tolist() == list(range(10, 22)) and not u[:, kn].any() and not u[:, kt].any()
    j = unseen_joints(u, kp, valid, BODY25.names)
    assert np.flatnonzero(j.any(0)).tolist() == [SMPL24.names.index("left_knee")]
    ev = joint_evidence(kp, valid, BODY25.names)
    assert ev.dtype == np.float32 and ev.shape == (T, 24)
    assert (
        np.isnan(ev[10:22, SMPL24.names.index("left_knee")]).all()
        and np.isnan(ev[3:7, SMPL24.names.index("right_knee")]).all()
    )
    assert np.isfinite(ev[:, SMPL24.names.index("left_foot")]).all()  # its small toe and heel are still seen
    assert long_runs(np.array([1, 1, 0, 1, 1, 1, 1, 1], bool)).tolist() == [False] * 3 + [True] * 5


def test_pose_source_from_the_fit_record():
    """run.json's fit stage says where an unseen joint's pose came from: the estimator's anchor where its gate accepted it."""
    assert pose_source({"init": "keypoints3d", "fitted": True})[0] == "prior"
    assert pose_source({"init": "estimator", "fitted": False})[0] == "estimator"  # --estimator-only
    gate = {"joint_frames_weak": 144, "joint_frames_gated": 0}
    assert pose_source({"init": "estimator", "fitted": True, "estimator_gate": gate})[0] == "estimator"
    assert (
        pose_source({"init": "estimator", "fitted": True, "estimator_gate": dict(gate, joint_frames_gated=144)})[0]
        == "prior"
    )
    source, why = pose_source(
        {"init": "estimator", "fitted": True, "estimator_gate": dict(gate, joint_frames_gated=48)}
    )
    assert source == "mixed" and "48 of 144" in why


@pytest.fixture(scope="module")
def hidden_leg_run(tmp_path_factory):
    """A synthetic BODY_25 walk from 4 views whose left knee, ankle, toes and heel have confidence 0 in every view
    for frames 10-21, run with every export (--estimator none: the pose there comes from the prior)."""
    from mvcap.body import BodyModel
    from mvcap.calib.io import save_rig
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.synth.keypoints import hide_keypoints
    from mvcap.synth.rigs import ring_rig

    root = tmp_path_factory.mktemp("hidden_leg")
    rig = ring_rig()
    cap = make_capture(BodyModel.load(), rig, T=T, fps=FPS, keypoint_set="body25", noise=DetectorNoise(px=1.0), seed=3)
    idx = [BODY25.names.index(n) for n in LEG]
    for name, det in hide_keypoints(cap.detections, HIDDEN, idx).items():
        det.save(root / "keypoints" / f"{name}.npz")
    save_rig(rig, root / "rig.yaml")
    return root


def _run_args(root, run, exports: str) -> list:
    """``mvcap run`` of the hidden-leg capture in ``root`` into ``run`` with ``--estimator none`` and ``exports``."""
    return ["run", "--calib", root / "rig.yaml", "--keypoints", root / "keypoints", "--fps", FPS, "-o", run,
            "--estimator", "none", "--export", exports]  # fmt: skip


def test_a_hidden_leg_is_reported_shaded_and_marked_in_every_export(hidden_leg_run, capsys):
    import c3d as c3d_pkg
    import ezc3d

    from mvcap.export.trc import read_trc

    root = hidden_leg_run
    run = root / "run"
    code, _, err = run_cli(_run_args(root, run, "npz,trc,c3d"), capsys)
    assert code == 0, err
    # the run log says it
    assert re.search(
        r"warning: left knee, left ankle, left foot unseen \(no 2D in two views\) in frames 10–21 \(0\.40 s\): pose from prior",
        err,
    ), err

    q = json.loads((run / "quality.json").read_text())
    un = q["unseen"]
    assert un["min_frames"] == MIN_UNSEEN_FRAMES and un["pose_source"] == "prior"
    assert {j["joint"] for j in un["joints"]} == set(LEG_JOINTS)
    for j in un["joints"]:
        assert j["ranges"] == [
            {
                "frames": [10, 21],
                "start_s": pytest.approx(10 / FPS),
                "end_s": pytest.approx(21 / FPS),
                "n_frames": 12,
                "duration_s": pytest.approx(0.4),
            }
        ], j
        assert j["pose_source"] == "prior"
    assert {k["keypoint"] for k in un["keypoints"]} == set(LEG)
    assert {k["marker"] for k in un["keypoints"]} == {"LKnee", "LAnkle", "LBigToe", "LSmallToe", "LHeel"}
    assert un["not_given"] == [] and un["not_fitted"] == []
    assert any(w.startswith("left knee, left ankle, left foot unseen") for w in q["warnings"])

    html = (run / "report.html").read_text()
    bands = re.findall(r'<rect class="band"[^>]*><title>unseen: pose guessed: ([\d.]+) to ([\d.]+)</title>', html)
    assert (
        len(bands) == 3
    )  # the hip, knee and ankle plots (the left knee, ankle and foot); not the shoulders and elbows
    for a, b in bands:
        assert float(a) == pytest.approx(9.5 / FPS, abs=1e-3) and float(b) == pytest.approx(21.5 / FPS, abs=1e-3)
    assert html.count(">unseen: pose guessed</text>") == 3  # the legend

    leg_markers = ["LKnee", "LAnkle", "LBigToe", "LSmallToe", "LHeel"]
    trc = read_trc(run / "keypoints.trc")  # missing cells (NaN NaN NaN) for the unseen markers in those frames
    cols = [trc.marker_names.index(m) for m in leg_markers]
    assert np.isnan(trc.positions[HIDDEN][:, cols]).all()
    assert np.isfinite(np.delete(trc.positions, cols, axis=1)).all() and np.isfinite(trc.positions[:10][:, cols]).all()

    with open(run / "keypoints.c3d", "rb") as fh:  # the C3D standard's residual word, as Mokka and Vicon read it
        frames = list(c3d_pkg.Reader(fh).read_frames())
    labels = [s.strip() for s in c3d_pkg.Reader(open(run / "keypoints.c3d", "rb")).point_labels]
    res = np.array([f[1][:, 3] for f in frames])  # (T, M)
    ci = [labels.index(m) for m in leg_markers]
    assert (res[HIDDEN][:, ci] == -1).all() and (res[:10][:, ci] >= 0).all() and (res[22:][:, ci] >= 0).all()
    assert (np.delete(res, ci, axis=1) >= 0).all()
    pts = ezc3d.c3d(str(run / "keypoints.c3d"))["data"]["points"]  # (4, M, T)
    assert np.isnan(pts[:3][:, ci][:, :, HIDDEN]).all() and np.isfinite(pts[:3][:, ci][:, :, :10]).all()

    with np.load(run / "smpl.npz", allow_pickle=False) as d:
        ev = d["joint_evidence"]
    assert ev.shape == (T, 24) and ev.dtype == np.float32
    leg = [SMPL24.names.index(j) for j in LEG_JOINTS]
    assert np.isnan(ev[HIDDEN][:, leg]).all()
    assert (
        np.isfinite(np.delete(ev, leg, axis=1)).all()
        and np.isfinite(ev[:10][:, leg]).all()
        and np.isfinite(ev[22:][:, leg]).all()
    )


@pytest.mark.slow
def test_mvcap_opensim_leaves_unseen_markers_out_of_ik(hidden_leg_run, capsys):
    """The hidden leg's markers are missing in opensim/markers.trc in those frames (weight 0 in IK), after the short-gap
    filling (a 0.4 s gap is longer than --max-gap, but a shorter one would be filled), and the command says so."""
    pytest.importorskip("opensim", reason="OpenSim is not installed: pip install 'mvcap[opensim]'")
    from mvcap.export.trc import read_trc
    from mvcap.opensim.workflow import model_marker_names

    root = hidden_leg_run
    run = root / "run_os"
    code, _, err = run_cli(_run_args(root, run, "npz"), capsys)
    assert code == 0, err
    code, stdout, err = run_cli(["opensim", run, "--markers", "keypoints", "--max-gap", "1.0", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    unseen = summary["gaps"]["unseen_markers"]
    assert unseen["min_frames"] == MIN_UNSEEN_FRAMES
    assert {m["marker"] for m in unseen["markers"]} == {
        "LKnee",
        "LAnkle",
        "LBigToe",
        "LSmallToe",
        "LHeel",
    } & model_marker_names("body25")
    assert {"LKnee", "LAnkle"} <= {m["marker"] for m in unseen["markers"]}
    for m in unseen["markers"]:
        assert m["frames"] == 12 and m["ranges_s"] == [
            [pytest.approx(10 / FPS, abs=1e-5), pytest.approx(21 / FPS, abs=1e-5)]
        ]
    assert "left out of IK in those frames" in err and any("left out of IK" in w for w in summary["warnings"])
    trc = read_trc(run / "opensim" / "markers.trc")
    cols = [trc.marker_names.index(m["marker"]) for m in unseen["markers"]]
    assert np.isnan(trc.positions[HIDDEN][:, cols]).all() and np.isfinite(trc.positions[:10][:, cols]).all()
    assert summary["frames"] == T  # every frame still has the other markers: IK ran on all of them
    # the anatomical set (the default): the hidden leg's surface markers are unseen with its knee and ankle
    code, stdout, err = run_cli(["opensim", run, "--max-gap", "1.0", "-o", run / "opensim_anat", "--json"], capsys)
    assert code == 0, err
    anat = json.loads(stdout)["gaps"]["unseen_markers"]["markers"]
    leg = {f"L_{p}_study" for p in ("knee", "mknee", "ankle", "mankle", "calc", "toe", "5meta", "thigh1", "sh3")}
    assert leg <= {m["marker"] for m in anat} and not {"r_knee_study", "L.ASIS_study", "LHJC_study"} & {
        m["marker"] for m in anat
    }
    assert all(m["frames"] == 12 for m in anat)
    trc = read_trc(run / "opensim_anat" / "markers.trc")
    cols = [trc.marker_names.index(m) for m in sorted(leg)]
    assert np.isnan(trc.positions[HIDDEN][:, cols]).all() and np.isfinite(trc.positions[:10][:, cols]).all()


@pytest.mark.slow
def test_real_clip_with_the_left_leg_hidden_for_a_second_names_it(tmp_path, capsys):
    """Issue 32's case: Pose2Sim's single-person demo from its OpenPose BODY_25B JSON, the left knee, ankle, toes and
    heel blanked in every view for frames 20-79 (1 s at 60 fps). quality.json names the left knee, ankle and foot as
    unseen in exactly those frames, the report shades them, the C3D marks them -1. Skips without the demo's JSON."""
    import sys
    from pathlib import Path

    import c3d as c3d_pkg

    demo = pose2sim_demo("Demo_SinglePerson")
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from bench_hidden_limbs import HIDDEN_LEG, WINDOW, blank, data_root

    from mvcap.skeletons import get_keypoint_set

    openpose = data_root() / "pose2sim-openpose-7b11028"
    if not openpose.is_dir():
        pytest.skip(
            f"the demo's OpenPose BODY_25B JSON is not in {openpose} (bench/bench_hidden_limbs.py --real --from-git CLONE)"
        )
    assert WINDOW == (20, 80)
    kset = get_keypoint_set("body_25b")
    blank(openpose, tmp_path / "kp", [kset.index(n) for n in HIDDEN_LEG], WINDOW)
    run = tmp_path / "run"
    code, _, err = run_cli(
        [
            "run",
            "--keypoints",
            tmp_path / "kp",
            "--keypoint-set",
            "body_25b",
            "--fps",
            "60",
            "--calib",
            demo / "calibration" / "Calib.qca.txt",
            "-o",
            run,
            "--estimator",
            "none",
            "--export",
            "npz,c3d",
        ],
        capsys,
    )
    assert code == 0, err
    assert (
        "left knee, left ankle, left foot unseen (no 2D in two views) in frames 20–79 (1.00 s): pose from prior" in err
    ), err
    un = json.loads((run / "quality.json").read_text())["unseen"]
    leg = {j["joint"]: j for j in un["joints"] if j["joint"] in LEG_JOINTS}
    assert set(leg) == set(LEG_JOINTS)
    assert all(
        [r["frames"] for r in j["ranges"]] == [[20, 79]] and j["pose_source"] == "prior" for j in leg.values()
    ), leg
    assert not any(j["joint"].startswith("left_") and j["joint"] not in LEG_JOINTS for j in un["joints"]), un["joints"]
    html = (run / "report.html").read_text()
    assert len(re.findall(r'<rect class="band"[^>]*><title>unseen: pose guessed: 0\.325 to 1\.325</title>', html)) == 3
    with open(run / "keypoints.c3d", "rb") as fh:
        reader = c3d_pkg.Reader(fh)
        labels = [s.strip() for s in reader.point_labels]
        res = np.array([f[1][:, 3] for f in reader.read_frames()])
    ci = [labels.index(m) for m in ("LKnee", "LAnkle", "LBigToe", "LSmallToe", "LHeel")]
    assert (res[20:80][:, ci] == -1).all() and (res[:20][:, ci] >= 0).all() and (res[80:][:, ci] >= 0).all()
