"""mvcap opensim (scale + IK with the real OpenSim package) and the lab-tool exports of real runs, read by
independent readers: OpenSim (TRC, MOT, .osim), ezc3d and c3d (C3D), trimesh (glTF, root up), the Khronos glTF
validator (node), the bvh package. The OpenSim tests skip, saying why, without the ``opensim`` extra."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from mvcap.cli.main import entry
from mvcap.opensim.scaling import scale_factors, segment_lengths, unmeasured
from mvcap.opensim.gaps import fill_short_gaps, interior_gaps
from mvcap.opensim.folder import output_folder_problem
from conftest import run_cli

SAMPLE = Path(__file__).resolve().parents[2] / "samples" / "synth4"
NEEDS_OPENSIM = "OpenSim is not installed: pip install 'mvcap[opensim]'"


# --- fast: the pieces without OpenSim ------------------------------------------------------------


def test_segment_lengths_and_scale_factors():
    names = ["LHip", "LKnee", "RHip", "RKnee"]
    X = np.array([[[0, 1, 0], [0, 0.5, 0], [0.2, 1, 0], [0.2, 0.45, 0]]] * 3, dtype=float)
    X[1, 1] = np.nan  # a missing marker in one frame is skipped
    subject = segment_lengths(X, names, [("LHip", "LKnee"), ("RHip", "RKnee"), ("LHip", "Nose")])
    assert subject == pytest.approx({("LHip", "LKnee"): 0.5, ("RHip", "RKnee"): 0.55})
    root = ET.fromstring(
        "<S><Measurement name='thigh'><MarkerPair><markers> LHip LKnee</markers></MarkerPair>"
        "<MarkerPair><markers> RHip RKnee</markers></MarkerPair><BodyScale name='femur_r'/><BodyScale name='femur_l'/></Measurement>"
        "<Measurement name='head'><MarkerPair><markers> Nose Neck</markers></MarkerPair><BodyScale name='head'/></Measurement></S>"
    )
    generic = {("LHip", "LKnee"): 0.4, ("RHip", "RKnee"): 0.4}
    bodies, per = scale_factors(root, subject, generic)
    assert per["thigh"] == pytest.approx((0.5 / 0.4 + 0.55 / 0.4) / 2)
    assert bodies == {
        "femur_r": (per["thigh"],) * 3,
        "femur_l": (per["thigh"],) * 3,
        "head": (per["thigh"],) * 3,
    }  # no Nose/Neck: the median factor


def test_scale_factors_per_axis_as_the_anatomical_setup_scales_the_pelvis():
    """Pose2Sim's LSTM setup scales the pelvis X Y from ASIS-PSIS and Z from the hip joint centres' distance; an
    axis no measurement names takes the mean of the others; a measurement none of whose pairs was measured is named."""
    root = ET.fromstring(
        "<S><Measurement name='pelvisXY'><MarkerPair><markers> rASIS rPSIS</markers></MarkerPair>"
        "<BodyScale name='pelvis'><axes> X Y</axes></BodyScale></Measurement>"
        "<Measurement name='pelvisZ'><MarkerPair><markers> RHJC LHJC</markers></MarkerPair>"
        "<BodyScale name='pelvis'><axes> Z</axes></BodyScale><BodyScale name='sacrum'><axes> Z</axes></BodyScale></Measurement>"
        "<Measurement name='foot'><MarkerPair><markers> rcalc rtoe</markers></MarkerPair><BodyScale name='calcn_r'/></Measurement></S>"
    )
    subject = {("rASIS", "rPSIS"): 0.18, ("RHJC", "LHJC"): 0.22}
    generic = {("rASIS", "rPSIS"): 0.15, ("RHJC", "LHJC"): 0.2, ("rcalc", "rtoe"): 0.2}
    bodies, per = scale_factors(root, subject, generic)
    assert bodies["pelvis"] == pytest.approx((1.2, 1.2, 1.1)) and bodies["sacrum"] == pytest.approx((1.1,) * 3)
    assert per["foot"] == pytest.approx(np.median([1.2, 1.1]))  # unmeasured: the median of the others
    assert unmeasured(root, subject) == {"foot": ["rcalc-rtoe"]}


def test_markers_model_is_refused_naming_the_new_source_option(capsys, tmp_path):
    """--markers used to pick the keypoints' source (model|triangulated); it now picks the marker set."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    for old in ("model", "triangulated"):
        code, _, err = run_cli(["opensim", tmp_path, "--markers", old], capsys)
        assert code == 2 and f"--source {old}" in err and "anatomical" in err and "keypoints" in err, err
    code, _, err = run_cli(["opensim", tmp_path, "--source", "triangulated"], capsys)
    assert code == 2 and "--markers keypoints --source triangulated" in err, err


def test_a_measurement_that_scales_no_body_is_not_listed():
    """Pose2Sim's BlazePose/BODY_25/COCO setups carry a head measurement with apply false and no body: its
    factor was listed in summary.json although nothing was scaled by it."""
    root = ET.fromstring(
        "<S><Measurement name='thigh'><apply>true</apply><MarkerPair><markers> LHip LKnee</markers></MarkerPair><BodyScale name='femur_l'/></Measurement>"
        "<Measurement name='head'><apply>false</apply><MarkerPair><markers> LEye REye</markers></MarkerPair></Measurement>"
        "<Measurement name='arm'><apply>false</apply><MarkerPair><markers> LShoulder LElbow</markers></MarkerPair><BodyScale name='humerus_l'/></Measurement></S>"
    )
    subject = {("LHip", "LKnee"): 0.5, ("LEye", "REye"): 0.05, ("LShoulder", "LElbow"): 0.3}
    generic = {("LHip", "LKnee"): 0.4, ("LEye", "REye"): 0.06, ("LShoulder", "LElbow"): 0.3}
    bodies, per = scale_factors(root, subject, generic)
    assert per == {"thigh": pytest.approx(1.25)} and bodies == {"femur_l": pytest.approx((1.25,) * 3)}


def test_short_gaps_are_interpolated_and_long_ones_left():
    t = np.arange(12) / 10.0
    X = np.repeat(t[:, None, None], 2, axis=1) * np.array([1.0, 2.0, 3.0])  # (12, 2, 3), linear in time
    X[0] = np.nan  # before the first frame: left
    X[3:5, 0] = np.nan  # 2 frames, marker 0: filled
    X[6:10] = np.nan  # 4 frames, every marker: left (bound 3)
    assert interior_gaps(np.isfinite(X).all(-1).any(-1)) == [(6, 10)]
    filled, n = fill_short_gaps(X, t, max_frames=3)
    assert n == 1
    np.testing.assert_allclose(filled[3:5, 0], X[[2], 0] + (t[3:5, None] - t[2]) * [1, 2, 3], atol=1e-12)
    assert np.isnan(filled[0]).all() and np.isnan(filled[6:10]).all()
    assert np.isnan(fill_short_gaps(X, t, max_frames=0)[0][3:5, 0]).all()


def test_output_folder_problem(tmp_path):
    """Which -o folders `mvcap opensim` may replace: none it did not make (the checks run before any OpenSim work)."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text("{}")
    assert output_folder_problem(run / "opensim", run) is None  # new
    (run / "opensim").mkdir()
    assert output_folder_problem(run / "opensim", run) is None  # empty
    assert "run folder itself" in output_folder_problem(run, run)
    assert "holds the run folder" in output_folder_problem(tmp_path, run)
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "notes.txt").write_text("subject 3")
    assert "not an output of mvcap opensim" in output_folder_problem(lab, run)
    (lab / "summary.json").write_text(json.dumps({"tool": "something else", "written": ["notes.txt", "summary.json"]}))
    assert "not an output of mvcap opensim" in output_folder_problem(lab, run)
    (tmp_path / "a_file").write_text("")
    assert "is a file" in output_folder_problem(tmp_path / "a_file", run)
    (tmp_path / "link").symlink_to(lab)
    assert "symbolic link" in output_folder_problem(tmp_path / "link", run)
    ours = run / "opensim"
    (ours / "joint_angles.mot").write_text("")
    (ours / "summary.json").write_text(
        json.dumps({"tool": "mvcap opensim", "written": ["joint_angles.mot", "summary.json"]})
    )
    assert output_folder_problem(ours, run) is None
    (ours / "notes.txt").write_text("mine")
    assert "notes.txt, which mvcap did not write" in output_folder_problem(ours, run)
    earlier = tmp_path / "earlier"  # an earlier version's output: its summary.json had no "tool"
    earlier.mkdir()
    (earlier / "ik_setup.xml").write_text("")
    (earlier / "summary.json").write_text(
        json.dumps({"smpl_sha256": "0", "scale_factors": {}, "marker_error_rms_m": {}})
    )
    assert output_folder_problem(earlier, run) is None


def test_without_opensim_the_command_says_how_to_install(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "opensim", None)  # as if not installed: `import opensim` raises ImportError
    code, _, err = run_cli(["opensim", tmp_path], capsys)
    assert code == 2 and "pip install 'mvcap[opensim]'" in err


def test_report_leaves_out_opensim_angles_of_an_earlier_fit(tmp_path):
    from mvcap.opensim.folder import opensim_is_stale
    from mvcap.report.html import opensim_section
    from mvcap.io.rundir import sha256_file

    smpl = tmp_path / "smpl.npz"
    smpl.write_bytes(b"the fit of today")
    d = tmp_path / "opensim"
    d.mkdir()
    (d / "joint_angles.mot").write_text("not read when stale")
    assert opensim_is_stale(d, smpl)  # no summary.json: an unknown fit
    (d / "summary.json").write_text(json.dumps({"smpl_sha256": sha256_file(smpl)}))
    assert not opensim_is_stale(d, smpl)
    smpl.write_bytes(b"a later fit")
    assert opensim_is_stale(d, smpl)
    html = opensim_section(d, smpl)
    assert "from an earlier fit" in html and "<svg" not in html


def test_storage_reader(tmp_path):
    from mvcap.errors import MvcapInputError
    from mvcap.export.mot import read_storage

    p = tmp_path / "a.mot"
    p.write_text(
        "Coordinates\nversion=1\nnRows=2\nnColumns=3\ninDegrees=yes\nendheader\ntime\tknee_angle_r\tpelvis_tx\n0\t10.5\t0.1\n0.1\t12\t0.2\n"
    )
    s = read_storage(p)
    assert s.in_degrees and s.labels == ("knee_angle_r", "pelvis_tx")
    np.testing.assert_allclose(s.column("knee_angle_r"), [10.5, 12])
    p.write_text("no header\n")
    with pytest.raises(MvcapInputError, match="endheader"):
        read_storage(p)


# --- slow: real runs ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    """`mvcap run` on the bundled sample, every lab export asked for."""
    out = tmp_path_factory.mktemp("synth4") / "trial"
    with pytest.raises(SystemExit) as exc:
        entry(
            [
                "run",
                *map(str, sorted(SAMPLE.glob("*.mp4"))),
                "--calib",
                str(SAMPLE / "rig.yaml"),
                "-o",
                str(out),
                "--export",
                "npz,glb,trc,bvh,c3d,amass",
            ]
        )
    assert exc.value.code == 0
    return out


@pytest.mark.slow
def test_mvcap_opensim_on_the_bundled_sample(sample_run, capsys, tmp_path, monkeypatch):
    osim = pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from mvcap.export.mot import read_storage

    run = sample_run
    assert json.loads((run / "quality.json").read_text())["status"] == "ok"
    stray_log = Path.cwd() / "opensim.log"
    had_log = stray_log.exists()
    code, stdout, err = run_cli(["opensim", run, "--markers", "keypoints", "--mass", "65", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)  # stdout holds only the JSON, although OpenSim logs to stdout
    assert summary["marker_set"] == "keypoints" and summary["source"] == "model" and summary["marker_placement"] is None
    assert summary["warnings"] == [] and summary["mass_kg"] == 65.0 and 1.4 < summary["stature_m"] < 2.1
    assert all(0.7 < f < 1.4 for f in summary["scale_factors"].values())
    assert (
        summary["keypoint_set"] == "blazepose33" and "head" not in summary["scale_factors"]
    )  # the setup's head measurement scales no body
    assert summary["gaps"]["left_out"] == [] and summary["gaps"]["interpolated"] == []
    out = run / "opensim"
    assert sorted(p.name for p in out.iterdir() if p.is_file()) == [  # all it holds (and summary.json lists)
        "ik_setup.xml",
        "joint_angles.mot",
        "marker_errors.sto",
        "markers.trc",
        "model_generic.osim",
        "model_scaled.osim",
        "opensim.log",
        "scaling_setup.xml",
        "summary.json",
    ]
    # OpenSim opens what it wrote: the scaled model (with mvcap's marker set) and the motion
    model = osim.Model(str(out / "model_scaled.osim"))
    model.initSystem()
    assert model.getMarkerSet().getSize() == 25 and model.getMarkerSet().contains("RBigToe")
    mass = sum(model.getBodySet().get(i).getMass() for i in range(model.getBodySet().getSize()))
    assert mass == pytest.approx(65.0, rel=1e-3)
    table = osim.TimeSeriesTable(str(out / "joint_angles.mot"))
    assert table.getNumRows() == summary["frames"] >= 90 and "knee_angle_r" in list(table.getColumnLabels())
    mot = read_storage(out / "joint_angles.mot")
    assert mot.in_degrees
    knee = mot.column("knee_angle_r")
    assert knee.min() > -5 and knee.max() > 40  # the sample squats: degrees of knee flexion, not radians
    errors = read_storage(out / "marker_errors.sto").column("marker_error_RMS")
    assert len(errors) == summary["frames"] and np.median(errors) < 0.04  # metres per frame
    html = (run / "report.html").read_text()
    assert "<h2>OpenSim</h2>" in html and "knee_angle_r" in html
    # the "max" the command prints is the report's "max" curve: marker_errors.sto's marker_error_max (the worst marker of a frame)
    worst = read_storage(out / "marker_errors.sto").column("marker_error_max")
    printed = re.search(r"max median ([\d.]+) mm, largest ([\d.]+) mm", err)
    assert printed, err
    assert float(printed[2]) == pytest.approx(1000 * worst.max(), abs=0.051) and float(printed[1]) == pytest.approx(
        1000 * np.median(worst), abs=0.051
    )
    assert (
        summary["marker_error_max_m"]["max"] == pytest.approx(worst.max())
        and worst.max() > summary["marker_error_rms_m"]["max"]
    )
    assert (out / "opensim.log").is_file() and (
        had_log or not stray_log.exists()
    )  # OpenSim's log goes to RUN/opensim/, not ./

    # the folder was made under a hidden name and renamed; its setups' paths are relative to the setup file
    for setup in ("ik_setup.xml", "scaling_setup.xml"):
        text = (out / setup).read_text()
        assert ".partial" not in text and str(run.resolve()) not in text and "S00_" not in text, setup
    assert summary["folder"] == str(out.resolve()) and summary["files"]["mot"] == "joint_angles.mot"
    assert set(summary["written"]) == {p.name for p in out.iterdir()}
    assert not [p.name for p in run.iterdir() if p.name.startswith(".opensim")]
    from mvcap.io.rundir import sha256_file

    assert json.loads((out / "summary.json").read_text())["smpl_sha256"] == sha256_file(run / "smpl.npz")
    assert json.loads((out / "summary.json").read_text())["tool"] == "mvcap opensim"

    # a moved folder still runs in OpenSim, from its own folder as opensim-cmd and the GUI run a setup
    moved = tmp_path / "moved"
    shutil.copytree(out, moved)
    (moved / "joint_angles.mot").unlink()
    (moved / "model_scaled.osim").unlink()
    monkeypatch.chdir(moved)
    osim.ScaleTool("scaling_setup.xml").run()
    osim.InverseKinematicsTool("ik_setup.xml").run()
    monkeypatch.chdir(tmp_path)
    assert (moved / "model_scaled.osim").is_file()
    assert read_storage(moved / "joint_angles.mot").time.size == summary["frames"]
    np.testing.assert_allclose(read_storage(moved / "joint_angles.mot").data, mot.data, atol=1e-3)

    # a run that fails half-way (a TRC without a frame of markers, found in the work folder) leaves the finished folder as it was
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    empty = run / "empty.trc"
    lines = (run / "keypoints.trc").read_text().splitlines()
    empty.write_text("\n".join(lines[:5]) + "\n")
    code, _, err = run_cli(["opensim", run, "--markers", "keypoints", "--trc", empty], capsys)
    empty.unlink()
    assert code == 2 and "empty.trc" in err, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p.name for p in run.iterdir() if p.name.startswith(".opensim")]

    # IK on the run's own keypoints.trc, unchanged (OpenSim names, Y-up, metres)
    code, _, err = run_cli(
        ["opensim", run, "--markers", "keypoints", "--trc", run / "keypoints.trc", "-o", run / "opensim_trc"], capsys
    )
    assert code == 0, err
    assert read_storage(run / "opensim_trc" / "joint_angles.mot").time.size == summary["frames"]


@pytest.mark.slow
def test_mvcap_opensim_on_anatomical_markers_by_default(sample_run, capsys, tmp_path):
    """The default marker set: the fitted body's anatomical markers, Pose2Sim's LSTM set placed on the scaled model,
    IK with the LSTM setup's weights; placement brings the IK marker error well below the keypoint set's."""
    osim = pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from mvcap.body.anatomical import ANATOMICAL_MARKERS
    from mvcap.export.mot import read_storage
    from mvcap.export.trc import read_trc

    run = sample_run
    out = tmp_path / "anatomical"
    code, stdout, err = run_cli(["opensim", run, "--mass", "65", "-o", out, "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["marker_set"] == "anatomical" and summary["source"] == "model" and summary["warnings"] == []
    assert all(0.6 < f < 1.6 for f in summary["scale_factors"].values()) and {"pelvisZ", "torsoZ"} <= set(
        summary["scale_factors"]
    )
    mot = read_storage(out / "joint_angles.mot")
    rotational = [c for c in mot.labels if c not in ("pelvis_tx", "pelvis_ty", "pelvis_tz")]
    assert len(rotational) == 37 and mot.in_degrees and np.all(np.isfinite(mot.data))
    assert mot.time.size == summary["frames"] >= 90 and mot.column("knee_angle_r").max() > 40  # the sample squats
    trc = read_trc(out / "markers.trc")
    assert set(trc.marker_names) == set(ANATOMICAL_MARKERS)
    # the model IK follows: the LSTM set, placed; the first IK (generic marker spots) is kept beside it
    placed, unplaced = (osim.Model(str(out / f)) for f in ("model_scaled.osim", "model_scaled_unplaced.osim"))
    assert placed.getMarkerSet().contains("r_thigh1_study") and placed.getMarkerSet().getSize() == 56
    place = summary["marker_placement"]
    assert place["frames"] == summary["frames"] and 0 < place["moved_mm"]["median"] < 60
    rms = read_storage(out / "marker_errors.sto").column("marker_error_RMS")
    first = read_storage(out / "marker_placement" / "marker_errors.sto").column("marker_error_RMS")
    assert np.median(rms) < 0.012 and np.median(rms) < 0.5 * np.median(first), (np.median(rms), np.median(first))
    assert summary["marker_error_rms_m"]["median"] == pytest.approx(np.median(rms))
    assert ik_marker_task_weight(out / "ik_setup.xml", "r_calc_study") == 60  # the LSTM IK setup's weights
    assert set(summary["written"]) == {p.name for p in out.iterdir()} and unplaced.getMarkerSet().getSize() == 56


def ik_marker_task_weight(setup: Path, marker: str) -> float:
    """The weight of ``marker``'s IKMarkerTask in an IK setup file."""
    task = next(t for t in ET.parse(setup).getroot().iter("IKMarkerTask") if t.get("name") == marker)
    return float(task.findtext("weight"))


@pytest.mark.slow
def test_the_report_names_the_marker_set_and_eval_scores_the_angles_against_the_truth(sample_run, capsys, tmp_path):
    """RUN/report.html's OpenSim plots say which marker set made them; mvcap eval compares RUN/opensim's angles with
    the bundled sample's true ones (samples/synth4/gt_joint_angles.mot, from mvcap.synth.truth), row by row in time."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    run = tmp_path / "run"
    shutil.copytree(sample_run, run, ignore=shutil.ignore_patterns("opensim*"))
    assert run_cli(["opensim", run], capsys)[0] == 0
    html = (run / "report.html").read_text()
    assert (
        "Knee and ankle angles (OpenSim, anatomical markers, beside the truth)" in html
        and "IK marker error per frame (anatomical" in html
    )
    # the sample's true angles (beside its rig.yaml, which the run was calibrated with) are drawn beside the fitted ones
    assert "knee_angle_r (truth)" in html and str(SAMPLE / "gt_joint_angles.mot") in html
    code, stdout, err = run_cli(["eval", run, SAMPLE / "gt_smpl.npz", "--json"], capsys)
    assert code == 0, err
    angles = json.loads(stdout)["opensim"]
    assert angles["marker_set"] == "anatomical" and len(angles["rmse_deg"]) == 37 and angles["rows_compared"] >= 90
    assert "pelvis_tx" not in angles["rmse_deg"] and len(angles["main_coordinates"]) == 13
    # a fit of 28 mm MPJPE: a few degrees; misaligned rows or radians would give tens
    assert 0.5 < angles["median_rmse_deg"] < 8 and 1 < angles["median_rmse_main_deg"] < 10, angles
    assert angles["rmse_deg"]["knee_angle_r"] < 12
    assert run_cli(["opensim", run, "--markers", "keypoints", "--source", "triangulated"], capsys)[0] == 0
    html = (run / "report.html").read_text()
    assert "Knee and ankle angles (OpenSim, keypoint markers (triangulated))" in html and "(truth)" not in html


def _tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_opensim_never_deletes_a_folder_it_did_not_make(sample_run, tmp_path, capsys):
    """-o on the run folder itself, on a lab folder, or on an earlier output holding a file of the user's: refused
    (exit 2) before any work, everything still on disk; an earlier output of its own is replaced."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    run = sample_run
    before = _tree(run)
    assert {"run.json", "smpl.npz", "keypoints.c3d", "report.html"} <= set(before)
    code, _, err = run_cli(["opensim", run, "-o", run], capsys)
    assert code == 2 and "is the run folder itself" in err and "nothing was changed" in err, err
    assert _tree(run) == before
    code, _, err = run_cli(["opensim", run, "-o", run.parent], capsys)
    assert code == 2 and "holds the run folder" in err, err
    assert _tree(run) == before
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "notes.txt").write_text("subject 3, 65 kg\n")
    shutil.copy(run / "keypoints.c3d", lab / "trial3.c3d")
    code, _, err = run_cli(["opensim", run, "-o", lab], capsys)
    assert code == 2 and "never deletes a folder it did not make" in err and str(lab) in err, err
    assert _tree(lab) == {"notes.txt": b"subject 3, 65 kg\n", "trial3.c3d": (run / "keypoints.c3d").read_bytes()}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".lab")]
    # its own earlier output: replaced, unless the user put a file of theirs into it
    out = tmp_path / "osim"
    code, _, err = run_cli(["opensim", run, "--marker-filter", "none", "-o", out], capsys)
    assert code == 0, err
    (out / "notes.txt").write_text("my notes")
    code, _, err = run_cli(["opensim", run, "--marker-filter", "none", "-o", out], capsys)
    assert code == 2 and "notes.txt, which mvcap did not write" in err, err
    assert (out / "notes.txt").read_text() == "my notes" and (out / "joint_angles.mot").is_file()
    (out / "notes.txt").unlink()
    first = (out / "joint_angles.mot").stat().st_mtime_ns
    code, _, err = run_cli(["opensim", run, "--marker-filter", "none", "-o", out], capsys)
    assert code == 0, err
    assert (out / "joint_angles.mot").stat().st_mtime_ns != first and not [
        p for p in tmp_path.iterdir() if p.name.startswith(".osim")
    ]
    assert _tree(run) == before  # -o elsewhere: the run folder untouched (its report is only rewritten for RUN/opensim)


@pytest.mark.slow
def test_opensim_bad_input_names_the_flag_and_the_fix(sample_run, tmp_path, capsys):
    """Every refusal is exit 2 with the flag or file at fault and what to do, before any OpenSim work."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    run = sample_run
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    manifest = json.loads((run / "run.json").read_text())
    manifest["stages"]["fit"]["status"] = "running"
    (unfinished / "run.json").write_text(json.dumps(manifest))
    cases = [
        ([tmp_path / "nowhere"], ["nowhere", "no run.json", "mvcap run"]),
        ([unfinished], ["stage 'fit' is running", "re-run 'mvcap run'"]),
        ([run, "--mass", "5"], ["--mass 5", "kg", "--mass 70"]),
        ([run, "--mass", "nan"], ["--mass nan"]),
        ([run, "--markers", "joints"], ["--markers joints", "anatomical", "keypoints"]),
        ([run, "--markers", "model"], ["--markers model", "--source model", "anatomical"]),
        ([run, "--markers", "keypoints", "--source", "joints"], ["--source joints", "model", "triangulated"]),
        ([run, "--trc", run / "keypoints.trc"], ["keypoints.trc", "anatomical set", "--markers keypoints"]),
        ([run, "--marker-filter", "kalman"], ["--marker-filter kalman", "butterworth or none"]),
        ([run, "--cutoff", "100"], ["--cutoff 100", "12.5 Hz", "--marker-filter none"]),
        ([run, "--up", "north"], ["--up north", "+z"]),
        ([run, "--max-gap", "-1"], ["--max-gap -1", "seconds"]),
        ([run, "--trc", tmp_path / "missing.trc"], ["--trc", "missing.trc", "no such file", "mvcap export"]),
    ]
    for args, words in cases:
        code, _, err = run_cli(["opensim", *args], capsys)
        assert code == 2 and all(w in err for w in words), (args, err)
    assert (
        not (run / "opensim").exists()
        or json.loads((run / "opensim" / "summary.json").read_text())["tool"] == "mvcap opensim"
    )
    # a TRC whose markers the model does not have (another lab's names): OpenSim's IK crashed the process on it (signal 11)
    lines = (run / "keypoints.trc").read_text().splitlines()
    lines[3] = "\t".join(n if n in ("Frame#", "Time", "") else f"lab_{n}" for n in lines[3].split("\t"))
    (tmp_path / "foreign.trc").write_text("\n".join(lines) + "\n")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mvcap.cli.main",
            "opensim",
            str(run),
            "--markers",
            "keypoints",
            "--trc",
            str(tmp_path / "foreign.trc"),
            "-o",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert (
        done.returncode == 2 and "0 of its 33 markers" in done.stderr and "mvcap export RUN --export trc" in done.stderr
    ), done.stderr[-2000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["foreign.trc", "unfinished"]  # no output, no work folder left


@pytest.mark.slow
def test_opensim_refuses_an_impossible_stature(sample_run, tmp_path, capsys):
    """A fitted body 5.9 m tall (a rig in the wrong units) is refused as calib from-person refuses such a --height."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from mvcap.body import STATURE_RANGE_M, load_body_model
    from mvcap.export.from_result import shaped_rest

    run = tmp_path / "tall"
    shutil.copytree(sample_run, run, ignore=shutil.ignore_patterns("opensim*", "bench_opensim"))
    fitted = dict(np.load(run / "smpl.npz"))
    body = load_body_model()

    def stature(betas):
        v, _ = shaped_rest(body, betas)
        return float(v[:, 1].max() - v[:, 1].min())

    betas = fitted["betas"].astype(np.float64)
    direction = np.zeros_like(betas)
    direction[0] = 1.0 if stature(betas + direction) > stature(betas) else -1.0
    k0, k1 = 0.0, 1.0
    for _ in range(20):  # secant steps along the first shape direction to a 5.9 m body
        s0, s1 = stature(betas + k0 * direction), stature(betas + k1 * direction)
        if abs(s1 - 5.9) < 1e-3:
            break
        k0, k1 = k1, k1 + (5.9 - s1) * (k1 - k0) / (s1 - s0)
    fitted["betas"] = (betas + k1 * direction).astype(fitted["betas"].dtype)
    assert stature(fitted["betas"]) == pytest.approx(5.9, abs=0.004) and STATURE_RANGE_M[1] < 5.9
    np.savez(run / "smpl.npz", **fitted)
    code, _, err = run_cli(["opensim", run], capsys)
    assert code == 2 and "smpl.npz" in err and "5.90 m tall" in err and "0.5-2.6 m" in err, err
    assert not (run / "opensim").exists() and not [p for p in run.iterdir() if p.name.startswith(".opensim")]


def _synthetic_run(folder: Path, capsys, T: int, keypoint_set: str, gaps: tuple = ()) -> Path:
    """``mvcap run`` (exports npz, trc) on the 2D keypoints of a synthetic walk seen by ring_rig() (T frames at 30 fps,
    1 px of noise), saved under ``folder`` with no person in any view over each [start, end) frame range of ``gaps``:
    the run folder, folder/run."""
    import dataclasses

    from mvcap.body import BodyModel
    from mvcap.calib.io import save_rig
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.synth.rigs import ring_rig

    rig = ring_rig()
    cap = make_capture(BodyModel.load(), rig, T=T, keypoint_set=keypoint_set, noise=DetectorNoise(px=1.0), seed=5)
    for name, det in cap.detections.items():
        present, kp, box = det.present.copy(), det.keypoints.copy(), det.box.copy()
        for s, e in gaps:
            present[s:e], kp[s:e], box[s:e] = False, 0, np.nan
        dataclasses.replace(det, present=present, keypoints=kp, box=box).save(folder / "keypoints" / f"{name}.npz")
    save_rig(rig, folder / "rig.yaml")
    run = folder / "run"
    argv = ["run", "--calib", folder / "rig.yaml", "--keypoints", folder / "keypoints", "--fps", "30", "-o", run]
    code, _, err = run_cli([*argv, "--export", "npz,trc"], capsys)
    assert code == 0, err
    return run


@pytest.mark.slow
def test_opensim_on_a_trial_with_gaps(tmp_path, capsys):
    """A trial with unfitted frames inside it (no camera saw the person): a 2-frame gap is interpolated, a
    12-frame one (0.4 s, over --max-gap 0.2 s) is left out, IK runs on the two stretches, and the command says so.
    Before, IK stopped at the NaN rows and the command failed with an internal error."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from mvcap.export.mot import read_storage
    from mvcap.export.trc import read_trc

    run = _synthetic_run(tmp_path, capsys, 40, "blazepose33", gaps=((8, 10), (20, 32)))
    valid = np.load(run / "smpl.npz")["valid"]
    assert not valid[8:10].any() and not valid[20:32].any() and valid[:8].all() and valid[32:].all()

    code, stdout, err = run_cli(["opensim", run, "--markers", "keypoints", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["gaps"]["interpolated"] == [
        {"frames": 2, "from_s": pytest.approx(8 / 30, abs=1e-5), "to_s": pytest.approx(9 / 30, abs=1e-5)}
    ]
    assert summary["gaps"]["left_out"] == [
        {"frames": 12, "from_s": pytest.approx(20 / 30, abs=1e-5), "to_s": pytest.approx(31 / 30, abs=1e-5)}
    ]
    assert summary["frames"] == 28 and len(summary["ik_stretches_s"]) == 2
    assert (
        "interpolated a gap of 2 frame(s)" in err
        and "warning: 1 gap without markers" in err
        and "--max-gap 0.2 s" in err
    ), err
    out = run / "opensim"
    mot = read_storage(out / "joint_angles.mot")
    np.testing.assert_allclose(
        mot.time, np.r_[0:20, 32:40] / 30, atol=1e-5
    )  # the interpolated frames in, the long gap out
    assert np.all(np.isfinite(mot.data)) and read_storage(out / "marker_errors.sto").time.size == 28
    assert np.median(read_storage(out / "marker_errors.sto").column("marker_error_RMS")) < 0.05
    trc = read_trc(out / "markers.trc")
    assert np.isnan(trc.positions[20:32]).all() and np.isfinite(trc.positions[8:10]).all()
    assert sorted(p.name for p in (out / "ik_segments").iterdir()) == [
        "ik_setup_1.xml",
        "ik_setup_2.xml",
        "joint_angles_1.mot",
        "joint_angles_2.mot",
        "marker_errors_1.sto",
        "marker_errors_2.sto",
    ]
    assert "knee_angle_r" in (run / "report.html").read_text()

    # the run's keypoints.trc as it is: nothing interpolated, both gaps left out
    code, stdout, err = run_cli(
        ["opensim", run, "--markers", "keypoints", "--trc", run / "keypoints.trc", "-o", run / "opensim_trc", "--json"],
        capsys,
    )
    assert code == 0, err
    summary = json.loads(stdout)
    assert [g["frames"] for g in summary["gaps"]["left_out"]] == [2, 12] and summary["frames"] == 26
    assert "--trc is used as it is" in err
    assert (run / "opensim_trc" / "markers.trc").read_bytes() == (run / "keypoints.trc").read_bytes()


@pytest.mark.slow
def test_exports_of_the_bundled_sample_in_independent_readers(sample_run):
    import trimesh

    run = sample_run
    result = np.load(run / "smpl.npz")
    up = str(result["up_axis"])
    assert up != "unknown"
    # glTF: the scene at frame 0 stands along +Y
    scene = trimesh.load(run / "body.glb")
    y = {n: scene.graph.get(frame_to=n)[0][1, 3] for n in ("pelvis", "head", "left_ankle")}
    assert y["head"] - y["pelvis"] > 0.4 and y["pelvis"] - y["left_ankle"] > 0.5
    found = _gltf_validator()
    if found is not None:  # the Khronos validator on the run's own body.glb (skipped in test_khronos_... when absent)
        done = subprocess.run(
            [found[0], "-e", _VALIDATE_JS, str(run / "body.glb")],
            env=found[1],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 0 and json.loads(done.stdout)["errors"] == 0, done.stdout + done.stderr
    # mvcap export --up: another up axis turns the glTF's top node; smpl.npz is never rewritten with it
    code = subprocess.run(
        [
            sys.executable,
            "-m",
            "mvcap.cli.main",
            "export",
            str(run),
            "--export",
            "glb",
            "--up",
            "+x",
            "-o",
            str(run / "x_up.glb"),
        ],
        capture_output=True,
        text=True,
    )
    assert code.returncode == 0, code.stderr
    gx = trimesh.load(run / "x_up.glb").graph
    assert (
        abs(gx.get(frame_to="head")[0][1, 3] - gx.get(frame_to="pelvis")[0][1, 3]) < 0.3
    )  # a +z body declared +x no longer stands on Y
    refused = subprocess.run(
        [sys.executable, "-m", "mvcap.cli.main", "export", str(run), "--export", "npz", "--up", "+x"],
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 2 and "not smpl.npz" in refused.stderr
    # C3D in both readers
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d is not installed (pip install 'mvcap[c3d]')")
    e = ezc3d.c3d(str(run / "keypoints.c3d"))
    assert "LShoulder" in e["parameters"]["POINT"]["LABELS"]["value"] and e["parameters"]["POINT"]["UNITS"][
        "value"
    ] == ["mm"]
    assert e["header"]["points"]["frame_rate"] == pytest.approx(float(result["mocap_framerate"]))
    assert np.nanmax(e["data"]["points"][2]) > 1000  # mm, Z-up: a head above a metre
    # AMASS file with smplx-style float32
    amass = np.load(run / "amass.npz")
    assert amass["poses"].dtype == np.float32 and amass["poses"].shape == (
        result["poses"].shape[0],
        156,
    )  # AMASS's SMPL-H layout
    # BVH: the bvh package
    import bvh

    mocap = bvh.Bvh((run / "body.bvh").read_text())
    assert mocap.nframes == result["poses"].shape[0] and "pelvis" in mocap.get_joints_names()
    # TRC in OpenSim
    osim = pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    t = osim.TimeSeriesTableVec3(str(run / "keypoints.trc"))
    assert "LHip" in list(t.getColumnLabels()) and t.getNumRows() == result["poses"].shape[0]


def _gltf_validator() -> tuple[str, dict] | None:
    node = shutil.which("node")
    if node is None:
        return None
    paths = [os.environ.get("MVCAP_NODE_MODULES", ""), str(Path.home() / ".cache" / "mvcap-node" / "node_modules")]
    if shutil.which("npm"):
        paths.append(subprocess.run(["npm", "root", "-g"], capture_output=True, text=True).stdout.strip())
    env = {**os.environ, "NODE_PATH": os.pathsep.join(p for p in paths if p)}
    ok = subprocess.run([node, "-e", "require.resolve('gltf-validator')"], env=env, capture_output=True).returncode == 0
    return (node, env) if ok else None


_VALIDATE_JS = """
const v = require('gltf-validator'); const fs = require('fs');
v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))
 .then(r => console.log(JSON.stringify({errors: r.issues.numErrors, warnings: r.issues.numWarnings, messages: r.issues.messages.slice(0, 10)})))
 .catch(e => { console.error(String(e)); process.exit(3); });
"""


def test_khronos_gltf_validator_reports_no_error(tmp_path):
    """The body.glb writer checked by the Khronos validator (npm gltf-validator; CI installs it into ~/.cache/mvcap-node)."""
    found = _gltf_validator()
    if found is None:
        pytest.skip(
            "node or the npm package gltf-validator is missing: npm install --prefix ~/.cache/mvcap-node gltf-validator"
        )
    node, env = found
    from motion_fixtures import toy_motion

    from mvcap.export.gltf import write_glb

    m = toy_motion(T=5, seed=1)
    path = write_glb(tmp_path / "body.glb", m.skeleton("+z"), m.vertices, m.faces, m.weights)
    done = subprocess.run([node, "-e", _VALIDATE_JS, str(path)], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["errors"] == 0, report["messages"]


@pytest.mark.slow
def test_opensim_ik_on_pose2sim_demo_keypoints_trc(tmp_path, capsys):
    """Pose2Sim's real demo clip (Z-up Qualisys lab): mvcap's keypoints.trc goes through OpenSim IK unchanged."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from realdata import pose2sim_demo

    from mvcap.export.mot import read_storage
    from mvcap.export.trc import read_trc

    demo = pose2sim_demo()
    out = tmp_path / "run"
    code, _, err = run_cli(
        [
            "run",
            *sorted((demo / "videos").glob("*.mp4")),
            "--calib",
            demo / "calibration" / "Calib.qca.txt",
            "-o",
            out,
            "--export",
            "npz,trc",
        ],
        capsys,
    )
    assert code == 0, err
    up = str(np.load(out / "smpl.npz")["up_axis"])
    args = [] if up != "unknown" else ["--up", "+z"]  # older runs did not find this rig's up axis
    if args:
        assert run_cli(["export", out, "--export", "trc", *args], capsys)[0] == 0
    trc = read_trc(out / "keypoints.trc")
    assert {"Nose", "LShoulder", "RHip", "LBigToe", "LHeel"} <= set(trc.marker_names)
    assert (
        np.nanmedian(trc.positions[:, trc.marker_names.index("Nose"), 1]) > 1.3
    )  # Y-up, metres: a standing person's nose
    code, stdout, err = run_cli(
        ["opensim", out, "--markers", "keypoints", "--trc", out / "keypoints.trc", *args, "--json"], capsys
    )
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["marker_error_rms_m"]["median"] < 0.05
    mot = read_storage(out / "opensim" / "joint_angles.mot")
    assert mot.time.size == trc.times.size and np.all(np.isfinite(mot.data))


@pytest.mark.slow
@pytest.mark.parametrize("keypoint_set", ["coco17", "body25"])
def test_mvcap_opensim_with_openpose_style_sets(keypoint_set, tmp_path, capsys):
    """Marker sets that name markers the keypoints lack (Pose2Sim's COCO-17 set has a Neck, its BODY_25 set
    has no eyes/ears) still scale and run IK: a run from imported 2D of a synthetic walk."""
    pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from mvcap.export.mot import read_storage

    out = _synthetic_run(tmp_path, capsys, 12, keypoint_set)
    code, stdout, err = run_cli(["opensim", out, "--markers", "keypoints", "--marker-filter", "none", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["keypoint_set"] == keypoint_set and summary["frames"] == 12
    assert summary["marker_error_rms_m"]["median"] < 0.05
    assert np.all(np.isfinite(read_storage(out / "opensim" / "joint_angles.mot").data))


def test_marker_placement_recovers_known_marker_offsets(tmp_path):
    """Known geometry: the generic model with the anatomical (LSTM) marker set, posed in three known poses; the
    "measured" markers sit at a known offset from the model's markers on their bodies. Placement from those poses
    moves each marker by exactly that offset (in its body's frame), whatever the pose."""
    osim = pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from mvcap.export.trc import write_trc
    from mvcap.opensim.assets import ANATOMICAL_MARKER_SET, ASSETS, MODEL
    from mvcap.opensim.placement import place_markers

    osim.Logger.removeFileSink()  # OpenSim's default log file opens in the folder of the first model it loads: the assets
    model = osim.Model(str(ASSETS / MODEL))
    model.set_MarkerSet(osim.MarkerSet(str(ASSETS / ANATOMICAL_MARKER_SET)))
    state = model.initSystem()
    model.printToXML(str(tmp_path / "generic.osim"))
    mset, coords = model.getMarkerSet(), model.getCoordinateSet()
    names = [mset.get(i).getName() for i in range(mset.getSize())]
    rng = np.random.default_rng(0)
    offsets = rng.uniform(-0.03, 0.03, (len(names), 3))  # metres, in each marker's body frame
    poses = [
        {"pelvis_ty": 0.9, "knee_angle_r": 40.0, "hip_flexion_r": 20.0},
        {"pelvis_ty": 0.95, "pelvis_rotation": 30.0, "knee_angle_l": 60.0, "arm_flex_r": 45.0, "elbow_flex_r": 80.0},
        {"pelvis_tx": 0.3, "pelvis_tilt": -10.0, "hip_adduction_l": 15.0, "ankle_angle_r": 10.0},
    ]
    labels = sorted({k for p in poses for k in p})
    X = np.zeros((len(poses), len(names), 3))
    for t, pose in enumerate(poses):
        for label in labels:
            c = coords.get(label)
            v = pose.get(label, 0.0)
            c.setValue(state, np.radians(v) if c.getMotionType() == 1 else v, False)
        model.realizePosition(state)
        for m, name in enumerate(names):
            marker = mset.get(name)
            local = marker.get_location().to_numpy() + offsets[m]
            X[t, m] = marker.getParentFrame().findStationLocationInGround(state, osim.Vec3(*local)).to_numpy()
    times = np.arange(len(poses)) / 30.0
    write_trc(tmp_path / "markers.trc", names, X, frame_times=times, fps=30.0, up_axis="+y")
    rows = "\n".join(
        "\t".join([f"{times[t]:.9f}"] + [f"{p.get(k, 0.0):.9f}" for k in labels]) for t, p in enumerate(poses)
    )
    (tmp_path / "poses.mot").write_text(
        f"Coordinates\nversion=1\nnRows={len(poses)}\nnColumns={len(labels) + 1}\ninDegrees=yes\nendheader\n"
        + "\t".join(["time", *labels])
        + "\n"
        + rows
        + "\n"
    )
    moved = place_markers(
        osim, tmp_path / "generic.osim", tmp_path / "poses.mot", tmp_path / "markers.trc", tmp_path / "placed.osim"
    )
    assert set(moved) == set(names)
    np.testing.assert_allclose([moved[n] for n in names], np.linalg.norm(offsets, axis=1), atol=2e-6)
    placed = osim.Model(str(tmp_path / "placed.osim"))
    for m, name in enumerate(names):
        want = mset.get(name).get_location().to_numpy() + offsets[m]
        np.testing.assert_allclose(placed.getMarkerSet().get(name).get_location().to_numpy(), want, atol=2e-6)
