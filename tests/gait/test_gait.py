"""Gait analysis (issue 30) on tiny synthetic walks: the synthetic walk's truth, the floor, contacts, events,
cycles and parameters (overground and treadmill), a trial that is not a walk, and ``mvcap gait`` end to end on a
smpl.npz."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from conftest import circle_rig, run_cli
from mvcap.body.feet import contact_points, contact_vertices
from mvcap.body.params import BodyParams
from mvcap.errors import MvcapInputError
from mvcap.gait.analysis import NotAWalk, analyse_result, facing, gait_from_points, write_gait
from mvcap.gait.cycles import Kinematics
from mvcap.gait.floor import estimate_floor
from mvcap.synth.bodies import place_motion
from mvcap.synth.walk import true_contacts, true_events, walk

FPS = 60.0
SPEED, CADENCE = 1.1, 110.0


@pytest.fixture(scope="module")
def walking(body_model):
    """A 4 s straight walk of the mean body in the +z-up world: (BodyParams, contact points (T, 4, 3), joints)."""
    T = int(4 * FPS)
    betas = np.zeros(body_model.num_betas)
    go, bp, root = walk(body_model, betas, T, FPS, SPEED, CADENCE)
    params = place_motion(body_model, go, bp, root, betas, np.zeros(3))
    _, joints, _ = body_model.posed(params.global_orient, params.body_pose, betas, params.transl)
    pts = contact_points(body_model, params.global_orient, params.body_pose, betas, params.transl)
    return params, pts, joints


def _kinematics(params, pts, joints, pelvis=None) -> Kinematics:
    T = len(pts)
    pelvis = joints[:, 0] if pelvis is None else pelvis
    return Kinematics(
        np.arange(T) / FPS, pts[:, [0, 2]], pelvis, facing(params.global_orient), np.ones(T, bool), np.eye(3)[2], 0
    )


def _both(rows, name):
    return next(r for r in rows if r["parameter"] == name and r["side"] == "both")


def test_contact_points_are_under_the_heel_and_the_forefoot(body_model):
    rest = body_model.rest_vertices(np.zeros((1, body_model.num_betas)))[0].numpy()
    lh, lf, rh, rf = rest[contact_vertices(body_model)]
    assert lh[0] > 0 > rh[0] and lf[0] > 0 > rf[0]  # +x is the body's left
    assert lf[2] - lh[2] > 0.08 and rf[2] - rh[2] > 0.08  # the forefoot ahead of the heel (facing +z)
    assert max(lh[1], lf[1]) < rest[:, 1].min() + 0.03  # on the sole


def test_the_synthetic_walk_keeps_its_stance_foot_still_at_the_speed_and_cadence_asked(walking):
    params, pts, joints = walking
    contact = true_contacts(pts)
    assert (pts[..., 2].min(1) > -1e-6).all() and np.abs(pts[..., 2].min(1)).max() < 1e-6  # lowest point on z = 0
    slide = np.linalg.norm(np.diff(pts[..., :2], axis=0), axis=-1)[contact[1:] & contact[:-1]] * FPS
    assert np.median(slide) < 0.005  # m/s
    strikes = [t for t, _, e in true_events(contact) if e == "heel_strike"]
    assert len(strikes) >= 6
    a, b = strikes[0], strikes[-1]  # whole steps: the pelvis's speed changes within one
    speed = np.linalg.norm(joints[b, 0, :2] - joints[a, 0, :2]) / ((b - a) / FPS)
    assert speed == pytest.approx(SPEED, rel=0.02)
    assert 60 * FPS / np.median(np.diff(strikes)) == pytest.approx(CADENCE, abs=2.0)


def test_the_detector_finds_the_true_events_and_parameters_of_the_true_feet(walking):
    params, pts, joints = walking
    kin = _kinematics(params, pts, joints)
    floor, contacts, found, treadmill, cycles, rows = gait_from_points(pts, kin, FPS)
    assert not treadmill and abs(floor.offset_m) < 1e-3 and floor.up @ np.eye(3)[2] > 0.999
    truth = true_events(true_contacts(pts))
    assert len(found) == len(truth)
    for t0, side, kind in truth:
        assert min(abs(t - t0) for t, s, k in found if (s, k) == (side, kind)) <= 2, (t0, side, kind, found)
    assert _both(rows, "cadence")["mean"] == pytest.approx(CADENCE, abs=1.5)
    assert _both(rows, "gait_speed")["mean"] == pytest.approx(SPEED, abs=0.03)
    assert _both(rows, "stride_length")["mean"] == pytest.approx(2 * SPEED * 60 / CADENCE, abs=0.03)
    assert 0.08 < _both(rows, "step_width")["mean"] < 0.2
    stance = _both(rows, "stance")["mean"]
    assert 50 < stance < 65 and _both(rows, "swing")["mean"] == pytest.approx(100 - stance)
    assert sum(c.included for c in cycles) >= 4


def test_a_treadmill_walk_is_found_and_measured_against_the_belt(walking):
    params, pts, joints = walking
    d = joints[-1, 0] - joints[0, 0]
    d[2] = 0
    belt = SPEED * d / np.linalg.norm(d)  # a belt at the walking speed carries everything back
    advance = (np.arange(len(pts)) / FPS)[:, None, None] * belt
    kin = _kinematics(params, pts - advance, joints, pelvis=joints[:, 0] - advance[:, 0])
    floor, contacts, found, treadmill, cycles, rows = gait_from_points(pts - advance, kin, FPS)
    assert treadmill
    assert np.linalg.norm(contacts.ground_velocity) == pytest.approx(SPEED, rel=0.05)
    assert _both(rows, "stride_length")["mean"] == pytest.approx(2 * SPEED * 60 / CADENCE, abs=0.04)
    assert _both(rows, "gait_speed")["mean"] == pytest.approx(SPEED, abs=0.05)


def test_standing_still_is_not_a_walk(walking):
    params, pts, joints = walking
    still = np.repeat(pts[:1], len(pts), 0)
    with pytest.raises(NotAWalk, match="not a walk: 0 left and 0 right heel strikes"):
        gait_from_points(still, _kinematics(params, still, joints), FPS)


def test_the_floor_is_robust_and_tilted_only_where_the_feet_cover_it():
    rng = np.random.default_rng(0)
    T = 400
    xy = rng.uniform(-1.5, 1.5, (T, 4, 2))
    n = np.array([0.05, 0.0, 1.0]) / np.linalg.norm([0.05, 0.0, 1.0])  # a 2.9 degree tilt about y
    h = np.where(np.arange(4) == 0, 0.0, rng.uniform(0.05, 0.3, (T, 4)))  # point 0 on the floor, the rest above
    h[::25, 0] = -0.2  # a few points through the floor
    z = (0.1 - n[0] * xy[..., 0]) / n[2] + h / n[2]
    floor = estimate_floor(np.concatenate([xy, z[..., None]], -1), np.eye(3)[2])
    assert floor.tilted and np.degrees(np.arccos(floor.up @ n)) < 0.3 and floor.offset_m == pytest.approx(0.1, abs=0.01)
    line = np.concatenate([xy[..., :1], np.zeros((T, 4, 1)), z[..., None]], -1)  # a straight walk along x
    assert not estimate_floor(line, np.eye(3)[2]).tilted
    with pytest.raises(MvcapInputError, match="at least 10"):
        estimate_floor(np.full((T, 4, 3), np.nan), np.eye(3)[2])


def _truth_npz(tmp_path, body_model, params, name="walk.npz"):
    """params as a smpl.npz of mvcap synth's kind (every frame valid), via mvcap.synth.capture.save_truth."""
    from mvcap.skeletons import BLAZEPOSE33
    from mvcap.synth.capture import save_truth

    _, joints, kp = body_model.posed(params.global_orient, params.body_pose, params.betas, params.transl, BLAZEPOSE33)
    T = len(joints)
    save_truth(tmp_path, body_model, circle_rig(), [(params, joints, kp)], np.arange(T), np.arange(T) / FPS, FPS)
    path = tmp_path / name
    (tmp_path / "gt_smpl.npz").rename(path)
    return path


def test_mvcap_gait_writes_events_parameters_and_cycles_and_refuses_standing_still(
    tmp_path, body_model, walking, capsys
):
    params = walking[0]
    npz = _truth_npz(tmp_path, body_model, params)
    code, out, err = run_cli(["gait", npz], capsys)
    assert code == 0, err
    assert "overground walk" in err
    with open(tmp_path / "gait" / "parameters.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["parameter", "side", "mean", "sd", "n", "unit", "trial"]
    by = {(r["parameter"], r["side"]): r for r in rows}
    assert by[("cadence", "both")]["unit"] == "steps/min" and float(by[("cadence", "both")]["mean"]) > 100
    assert {r["trial"] for r in rows} == {"overground"} and ("symmetry_index_step_length", "both") in by
    events = (tmp_path / "gait" / "events.csv").read_text().splitlines()
    assert events[0] == "time_s,frame,side,event" and len(events) > 10
    with np.load(tmp_path / "gait" / "cycles.npz") as z:
        assert z["angle_left_knee_flexion"].shape[1] == 101 and str(z["angle_source"]) == "smpl"
        knee = z["angle_left_knee_flexion_mean"]
        assert knee[55:85].max() > 45 and knee[:10].min() < 25  # flexed in swing, nearly straight at the strike
    T = len(params.transl)
    still = BodyParams(
        params.global_orient, np.repeat(params.body_pose[:1], T, 0), params.betas, np.repeat(params.transl[:1], T, 0)
    )
    code, out, err = run_cli(["gait", _truth_npz(tmp_path, body_model, still, "still.npz")], capsys)
    assert code == 2 and "not a walk" in err


def test_write_gait_replaces_the_folder_whole(tmp_path, body_model, walking):
    from mvcap.export.smpl_npz import load_smpl_npz

    result = load_smpl_npz(_truth_npz(tmp_path, body_model, walking[0]))
    analysis = analyse_result(result, body_model)
    (tmp_path / "gait").mkdir()
    (tmp_path / "gait" / "stale.txt").write_text("from an earlier run")
    write_gait(analysis, tmp_path)
    assert sorted(p.name for p in (tmp_path / "gait").iterdir()) == [
        "cycles.npz",
        "events.csv",
        "parameters.csv",
        "summary.json",
    ]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".gait")]


def test_the_report_shows_gait_with_units_only_for_the_fit_it_was_made_from(tmp_path, body_model, walking):
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.report.gait import gait_section

    assert gait_section(tmp_path) == ""  # no gait/: no section (a run that is not a walk, or mvcap gait not run)
    smpl = _truth_npz(tmp_path, body_model, walking[0], "smpl.npz")
    write_gait(analyse_result(load_smpl_npz(smpl), body_model), tmp_path)
    html = gait_section(tmp_path)
    assert "<h2>Gait</h2>" in html and "overground walk" in html
    assert "steps/min" in html and "m/s" in html and "% cycle" in html and " ± " in html
    assert html.count("<svg") == 3 and "% of the gait cycle" in html
    assert "In stance the contact points are 0.0 cm from the floor and slide at 0.0 cm/s" in html  # the true feet
    smpl.write_bytes(smpl.read_bytes() + b"\0")  # another fit
    assert "from an earlier fit" in gait_section(tmp_path)


@pytest.mark.slow
def test_a_synthetic_walk_through_run_gait_and_eval(tmp_path, capsys):
    """mvcap synth --motion walk (4 cameras, 60 fps, 400x240, 3 s at 120 steps/min: six steps), mvcap run with the
    bundled detector, mvcap gait (events, parameters, cycles; the report's gait section) and mvcap eval's gait
    scores against the truth."""
    import json

    cap, run = tmp_path / "cap", tmp_path / "run"
    args = ["synth", cap, "--motion", "walk", "--seconds", "3", "--fps", "60", "--size", "400x240", "--cadence"]
    code, _, err = run_cli([*args, "120", "--no-gt-angles", "--seed", "1"], capsys)
    assert code == 0, err
    assert (cap / "gt_gait.npz").is_file() and len((cap / "gt_events.csv").read_text().splitlines()) > 8
    code, _, err = run_cli(["run", *sorted(cap.glob("cam*.mp4")), "--calib", cap / "rig.yaml", "-o", run], capsys)
    assert code == 0, err
    code, _, err = run_cli(["gait", run], capsys)
    assert code == 0, err
    assert {p.name for p in (run / "gait").iterdir()} >= {"events.csv", "parameters.csv", "cycles.npz"}
    assert "<h2>Gait</h2>" in (run / "report.html").read_text()
    code, out, err = run_cli(["eval", run, cap / "gt_smpl.npz", "--json"], capsys)
    assert code == 0, err
    gait = json.loads(out)["gait"]
    assert gait["events"]["heel_strike"]["paired"] >= 3 and gait["events"]["heel_strike"]["median_abs_frames"] <= 3
    assert abs(gait["parameters"]["stride_length"]["error"]) < 0.05
    assert abs(gait["parameters"]["cadence"]["error"]) < 6


def test_the_curves_are_opensims_when_opensim_ran_on_this_fit_else_smpls(tmp_path, body_model, walking):
    """RUN/opensim/joint_angles.mot (here a knee flexing 0-60 degrees once a second) is used when its summary.json
    names this smpl.npz's sha256; of another fit, SMPL's own angles are."""
    import json

    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.io.rundir import sha256_file

    smpl = _truth_npz(tmp_path, body_model, walking[0], "smpl.npz")
    result = load_smpl_npz(smpl)
    t = np.asarray(result.frame_times)
    knee = 30 - 30 * np.cos(2 * np.pi * t)
    (tmp_path / "opensim").mkdir()
    rows = "\n".join(f"{a:.6f}\t{k:.6f}\t{k:.6f}" for a, k in zip(t, knee))
    head = "joint_angles\nversion=1\nnRows={}\nnColumns=3\ninDegrees=yes\nendheader\ntime\tknee_angle_l\tknee_angle_r\n"
    (tmp_path / "opensim" / "joint_angles.mot").write_text(head.format(len(t)) + rows + "\n")
    summary = tmp_path / "opensim" / "summary.json"
    summary.write_text(json.dumps({"smpl_sha256": sha256_file(smpl)}))
    analysis = analyse_result(result, body_model, tmp_path, smpl)
    assert analysis.angle_source == "opensim" and set(analysis.curves) >= {"left_knee_angle", "right_knee_angle_mean"}
    assert np.nanmax(analysis.curves["left_knee_angle"]) <= 60 + 1e-6
    summary.write_text(json.dumps({"smpl_sha256": "0" * 64}))  # made from another fit
    analysis = analyse_result(result, body_model, tmp_path, smpl)
    assert analysis.angle_source == "smpl" and "left_knee_flexion" in analysis.curves
