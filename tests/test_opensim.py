"""mvcap opensim (scale + IK with the real OpenSim package) and the lab-tool exports of real runs, read by
independent readers: OpenSim (TRC, MOT, .osim), ezc3d and c3d (C3D), trimesh (glTF, root up), the Khronos glTF
validator (node), the bvh package. The OpenSim tests skip, saying why, without the ``opensim`` extra."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from mvcap.cli.main import entry
from mvcap.opensim.workflow import scale_factors, segment_lengths

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "synth4"
NEEDS_OPENSIM = "OpenSim is not installed: pip install 'mvcap[opensim]'"


def run_cli(args, capsys):
    with pytest.raises(SystemExit) as exc:
        entry([str(a) for a in args])
    out, err = capsys.readouterr()
    return exc.value.code, out, err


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
    assert bodies == {"femur_r": per["thigh"], "femur_l": per["thigh"], "head": per["thigh"]}  # no Nose/Neck: the median factor


def test_without_opensim_the_command_says_how_to_install(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "opensim", None)  # as if not installed: `import opensim` raises ImportError
    code, _, err = run_cli(["opensim", tmp_path], capsys)
    assert code == 2 and "pip install 'mvcap[opensim]'" in err


def test_report_leaves_out_opensim_angles_of_an_earlier_fit(tmp_path):
    from mvcap.eval.report import opensim_is_stale, opensim_section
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
    p.write_text("Coordinates\nversion=1\nnRows=2\nnColumns=3\ninDegrees=yes\nendheader\ntime\tknee_angle_r\tpelvis_tx\n0\t10.5\t0.1\n0.1\t12\t0.2\n")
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
        entry(["run", *map(str, sorted(SAMPLE.glob("*.mp4"))), "--calib", str(SAMPLE / "rig.yaml"), "-o", str(out),
               "--export", "npz,glb,trc,bvh,c3d,amass"])
    assert exc.value.code == 0
    return out


@pytest.mark.slow
def test_mvcap_opensim_on_the_bundled_sample(sample_run, capsys):
    osim = pytest.importorskip("opensim", reason=NEEDS_OPENSIM)
    from mvcap.export.mot import read_storage

    run = sample_run
    assert json.loads((run / "quality.json").read_text())["status"] == "ok"
    stray_log = Path.cwd() / "opensim.log"
    had_log = stray_log.exists()
    code, stdout, err = run_cli(["opensim", run, "--mass", "65", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)  # stdout holds only the JSON, although OpenSim logs to stdout
    assert summary["warnings"] == [] and summary["mass_kg"] == 65.0 and 1.4 < summary["stature_m"] < 2.1
    assert all(0.7 < f < 1.4 for f in summary["scale_factors"].values())
    out = run / "opensim"
    for name in ("model_scaled.osim", "joint_angles.mot", "marker_errors.sto", "markers.trc", "scaling_setup.xml", "ik_setup.xml", "summary.json"):
        assert (out / name).is_file(), name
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
    assert (out / "opensim.log").is_file() and (had_log or not stray_log.exists())  # OpenSim's log goes to RUN/opensim/, not ./

    # the folder was made under a hidden name and renamed: its setups and summary name the final folder
    assert str(out.resolve()) in (out / "ik_setup.xml").read_text() and ".partial" not in (out / "ik_setup.xml").read_text()
    assert summary["files"]["mot"] == str(out / "joint_angles.mot")
    assert not [p.name for p in run.iterdir() if p.name.startswith(".opensim")]
    from mvcap.io.rundir import sha256_file

    assert json.loads((out / "summary.json").read_text())["smpl_sha256"] == sha256_file(run / "smpl.npz")

    # a run that fails half-way (a TRC without a frame of markers, after scaling) leaves the finished folder as it was
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    empty = run / "empty.trc"
    lines = (run / "keypoints.trc").read_text().splitlines()
    empty.write_text("\n".join(lines[:5]) + "\n")
    code, _, err = run_cli(["opensim", run, "--trc", empty], capsys)
    empty.unlink()
    assert code == 2 and "empty.trc" in err, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p.name for p in run.iterdir() if p.name.startswith(".opensim")]

    # IK on the run's own keypoints.trc, unchanged (OpenSim names, Y-up, metres)
    code, _, err = run_cli(["opensim", run, "--trc", run / "keypoints.trc", "-o", run / "opensim_trc"], capsys)
    assert code == 0, err
    assert read_storage(run / "opensim_trc" / "joint_angles.mot").time.size == summary["frames"]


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
        done = subprocess.run([found[0], "-e", _VALIDATE_JS, str(run / "body.glb")], env=found[1], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0 and json.loads(done.stdout)["errors"] == 0, done.stdout + done.stderr
    # mvcap export --up: another up axis turns the glTF's top node; smpl.npz is never rewritten with it
    code = subprocess.run([sys.executable, "-m", "mvcap.cli.main", "export", str(run), "--format", "glb", "--up", "+x", "-o", str(run / "x_up.glb")],
                          capture_output=True, text=True)
    assert code.returncode == 0, code.stderr
    gx = trimesh.load(run / "x_up.glb").graph
    assert abs(gx.get(frame_to="head")[0][1, 3] - gx.get(frame_to="pelvis")[0][1, 3]) < 0.3  # a +z body declared +x no longer stands on Y
    refused = subprocess.run([sys.executable, "-m", "mvcap.cli.main", "export", str(run), "--format", "npz", "--up", "+x"], capture_output=True, text=True)
    assert refused.returncode == 2 and "not smpl.npz" in refused.stderr
    # C3D in both readers
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d is not installed (pip install 'mvcap[c3d]')")
    e = ezc3d.c3d(str(run / "keypoints.c3d"))
    assert "LShoulder" in e["parameters"]["POINT"]["LABELS"]["value"] and e["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert e["header"]["points"]["frame_rate"] == pytest.approx(float(result["mocap_framerate"]))
    assert np.nanmax(e["data"]["points"][2]) > 1000  # mm, Z-up: a head above a metre
    # AMASS file with smplx-style float32
    amass = np.load(run / "amass.npz")
    assert amass["poses"].dtype == np.float32 and amass["poses"].shape == (result["poses"].shape[0], 156)  # AMASS's SMPL-H layout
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
        pytest.skip("node or the npm package gltf-validator is missing: npm install --prefix ~/.cache/mvcap-node gltf-validator")
    node, env = found
    from test_export_fixtures import toy_motion

    from mvcap.export.gltf import write_glb

    m = toy_motion(T=5, seed=1)
    path = write_glb(tmp_path / "body.glb", m.vertices, m.faces, m.weights, m.joints, m.parents, m.rotations, m.transl, 30.0, up_axis="+z")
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
    code, _, err = run_cli(["run", *sorted((demo / "videos").glob("*.mp4")), "--calib", demo / "calibration" / "Calib.qca.txt",
                            "-o", out, "--export", "npz,trc"], capsys)
    assert code == 0, err
    up = str(np.load(out / "smpl.npz")["up_axis"])
    args = [] if up != "unknown" else ["--up", "+z"]  # older runs did not find this rig's up axis
    if args:
        assert run_cli(["export", out, "--format", "trc", *args], capsys)[0] == 0
    trc = read_trc(out / "keypoints.trc")
    assert {"Nose", "LShoulder", "RHip", "LBigToe", "LHeel"} <= set(trc.marker_names)
    assert np.nanmedian(trc.positions[:, trc.marker_names.index("Nose"), 1]) > 1.3  # Y-up, metres: a standing person's nose
    code, stdout, err = run_cli(["opensim", out, "--trc", out / "keypoints.trc", *args, "--json"], capsys)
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
    from mvcap.body import BodyModel, load_body_model
    from mvcap.calib.io import save_rig
    from mvcap.synth.rigs import ring_rig
    from mvcap.export.mot import read_storage
    from mvcap.synth.bodies import make_capture

    rig = ring_rig()
    cap = make_capture(BodyModel(load_body_model()), rig, T=12, keypoint_set=keypoint_set, noise_px=1.0, seed=5)
    for name, det in cap.detections.items():
        det.save(tmp_path / "keypoints" / f"{name}.npz")
    save_rig(rig, tmp_path / "rig.yaml")
    out = tmp_path / "run"
    code, _, err = run_cli(["run", "--calib", tmp_path / "rig.yaml", "--keypoints", tmp_path / "keypoints", "--fps", "30",
                            "-o", out, "--export", "npz,trc"], capsys)
    assert code == 0, err
    code, stdout, err = run_cli(["opensim", out, "--filter", "none", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["keypoint_set"] == keypoint_set and summary["frames"] == 12
    assert summary["marker_error_rms_m"]["median"] < 0.05
    assert np.all(np.isfinite(read_storage(out / "opensim" / "joint_angles.mot").data))
