"""``mvcap opensim RUN``: scale a full-body OpenSim model to the fitted subject, then inverse kinematics.

What it writes into ``RUN/opensim/`` (or ``out_dir``):

* ``markers.trc``: the markers IK follows (the fitted body's keypoints by default,
  or the triangulated ones), OpenSim names, metres, Y-up (:func:`mvcap.export.from_result.export_trc`);
* ``model_scaled.osim``: Pose2Sim's full-body model (Rajagopal et al. 2016, adapted; see
  ``mvcap/opensim/assets/README.md``) with the keypoint set's marker set, scaled to the subject;
* ``joint_angles.mot``: IK's generalised coordinates over the trial (degrees, OpenSim's names:
  ``hip_flexion_r``, ``knee_angle_l``, ...; pelvis translations in metres);
* ``marker_errors.sto``: IK's per-frame marker errors (total squared, RMS and max, metres);
* ``scaling_setup.xml``, ``ik_setup.xml``: the exact setups run, and ``summary.json`` (with the sha256
  of the smpl.npz it was made from, so that a report of a later fit does not show these angles).

The folder is made under a hidden name beside it and renamed into place when IK has finished.

Scaling uses the fitted body, not the moving markers: every marker pair of the setup's
measurements (shoulder-hip for the torso, hip-knee for the thigh, ...) is measured on the fitted
body's keypoints (one shape for the whole sequence, so these lengths barely change; the median over
the valid frames is taken), divided by the same distance on the unscaled model in its default pose, and
applied as OpenSim "manual" scale factors (averaged over a measurement's pairs, both sides, as
Pose2Sim does). A segment whose markers the keypoint set lacks gets the median factor. The subject's
stature (the fitted body's rest-pose height) and mass (``mass_kg``) go into the ScaleTool, which
distributes the mass over the segments (``preserve_mass_distribution``).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.export.axes import normalize_up_axis
from mvcap.export.opensim_names import opensim_marker_names
from mvcap.opensim.assets import ASSETS, IK_SETUPS, MODEL, SCALING_SETUPS, marker_set_file

MAIN_COORDINATES = (
    "pelvis_tilt", "hip_flexion_r", "hip_flexion_l", "hip_adduction_r", "hip_adduction_l", "knee_angle_r", "knee_angle_l",
    "ankle_angle_r", "ankle_angle_l", "arm_flex_r", "arm_flex_l", "elbow_flex_r", "elbow_flex_l",
)
MARKER_SOURCES = ("model", "triangulated")


def import_opensim():
    """The ``opensim`` module, or MvcapInputError with the install hint."""
    try:
        import opensim  # noqa: PLC0415
    except ImportError as exc:
        raise MvcapInputError(f"mvcap opensim needs the OpenSim Python package ({exc}); install it with: pip install 'mvcap[opensim]'") from None
    return opensim


@contextmanager
def _opensim_output_to_stderr(log_file: Path):
    """OpenSim logs to stdout (which ``--json`` keeps for its one object): send file descriptor 1 to stderr
    meanwhile, and keep OpenSim's full log in ``log_file``."""
    osim = import_opensim()
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        osim.Logger.removeFileSink()  # OpenSim's default sink is ./opensim.log, wherever the user happens to be
        osim.Logger.addFileSink(str(log_file))
        osim.Logger.setLevelString("Info")
        yield osim
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        osim.Logger.removeFileSink()


def _write_xml(tree: ET.ElementTree, path: Path) -> None:
    """An OpenSim setup file, atomically (a temporary name, then renamed)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tree.write(tmp, encoding="utf-8", xml_declaration=True)
    os.replace(tmp, path)


def segment_lengths(positions: np.ndarray, names: list[str], pairs: list[tuple[str, str]]) -> dict[tuple[str, str], float]:
    """Median distance (metres) over frames of each marker pair found in ``names``.

    positions: (T, M, 3) metres, NaN for missing; frames where a pair is missing are skipped.
    """
    out = {}
    for a, b in pairs:
        if a in names and b in names:
            d = np.linalg.norm(positions[:, names.index(a)] - positions[:, names.index(b)], axis=-1)
            d = d[np.isfinite(d)]
            if d.size:
                out[(a, b)] = float(np.median(d))
    return out


def scale_factors(scaling_root: ET.Element, subject: dict, generic: dict) -> tuple[dict[str, float], dict[str, float]]:
    """Per body (and per measurement) scale factor from the setup's measurements.

    subject / generic: {(marker, marker): metres}. Returns ({body: factor}, {measurement: factor});
    a measurement with no usable pair gets the median factor of the others.
    """
    per_measurement: dict[str, float | None] = {}
    bodies: dict[str, str] = {}
    for m in scaling_root.iter("Measurement"):
        name = m.get("name")
        ratios = []
        for pair in m.iter("MarkerPair"):
            a, b = pair.findtext("markers").split()
            key = (a, b) if (a, b) in subject else (b, a)
            if key in subject and key in generic and generic[key] > 1e-6:
                ratios.append(subject[key] / generic[key])
        per_measurement[name] = float(np.mean(ratios)) if ratios else None
        for bs in m.iter("BodyScale"):
            bodies[bs.get("name")] = name
    known = [v for v in per_measurement.values() if v is not None]
    if not known:
        raise MvcapInputError("OpenSim scaling: no measurement of the setup has both markers in the run's keypoints")
    fallback = float(np.median(known))
    per_measurement = {k: (v if v is not None else fallback) for k, v in per_measurement.items()}
    return {b: per_measurement[m] for b, m in bodies.items()}, per_measurement


def run_opensim(
    run_dir: str | os.PathLike,
    mass_kg: float = 70.0,
    markers: str = "model",
    up_axis: str | None = None,
    out_dir: str | os.PathLike | None = None,
    trc_file: str | os.PathLike | None = None,
    marker_filter: str = "butterworth",
    cutoff_hz: float = 6.0,
    log=lambda msg: None,
) -> dict:
    """Scale + IK on a finished run (see the module docstring). Returns the summary (also in summary.json).

    mass_kg: the subject's mass. markers: "model" (the fitted body's keypoints) or "triangulated"
    (the triangulated keypoints) for IK; scaling always uses the fitted body. up_axis: overrides the
    run's recorded up axis. trc_file: run IK on this TRC as it is (e.g. RUN/keypoints.trc) instead.
    marker_filter: "butterworth" (zero-phase, 4th order, ``cutoff_hz``; Pose2Sim's default before IK)
    or "none", applied to the markers written for IK (not to ``trc_file``).
    """
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.io.rundir import RunDir, sha256_file

    import_opensim()
    if markers not in MARKER_SOURCES:
        raise MvcapInputError(f"--markers {markers}: expected one of {', '.join(MARKER_SOURCES)}")
    if marker_filter not in ("butterworth", "none"):
        raise MvcapInputError(f"--filter {marker_filter}: expected butterworth or none")
    if not np.isfinite(mass_kg) or not 10 <= mass_kg <= 500:
        raise MvcapInputError(f"--mass {mass_kg}: expected the subject's mass in kg (10 to 500)")
    rd = RunDir.open_finished(Path(run_dir), "fit")
    result = load_smpl_npz(rd.file("smpl.npz"))
    kset = result.keypoint_set
    if kset not in SCALING_SETUPS:
        raise MvcapInputError(f"{rd.file('smpl.npz')}: keypoint set '{kset}' has no OpenSim marker set in mvcap (expected one of {', '.join(SCALING_SETUPS)})")
    up = normalize_up_axis(up_axis if up_axis is not None else result.up_axis)
    warnings = []
    if up == "unknown":
        warnings.append("the run's up axis is unknown: markers are written unrotated and the model may not stand upright; pass --up")
    valid = np.asarray(result.valid, bool)
    if valid.sum() < 1:
        raise MvcapInputError(f"{rd.file('smpl.npz')}: no valid frame to scale the model to")
    out = Path(out_dir) if out_dir is not None else rd.file("opensim")
    out.parent.mkdir(parents=True, exist_ok=True)
    # Work in a hidden sibling folder and swap it in only when scaling and IK have both finished:
    # a failed or killed run leaves an earlier RUN/opensim/ as it was, never half of a new one.
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        with _opensim_output_to_stderr(work / "opensim.log") as osim:
            summary = _scale_and_ik(osim, rd, result, kset, up, markers, mass_kg, work, trc_file, (marker_filter, cutoff_hz), warnings, log)
        summary["smpl_sha256"] = sha256_file(rd.file("smpl.npz"))
        return _move_into_place(work, out, summary)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise


def _move_into_place(work: Path, out: Path, summary: dict) -> dict:
    """Rename the finished ``work`` folder to ``out`` (an earlier ``out`` is replaced only now), with the
    paths written into the setups and the summary changed from ``work`` to ``out``."""
    from mvcap.io.atomic import atomic_write_json, replace_dir

    old, new = str(work.resolve()), str(out.resolve())
    for setup in work.glob("*.xml"):
        setup.write_text(setup.read_text(encoding="utf-8").replace(old, new), encoding="utf-8")
    summary = json.loads(json.dumps(summary).replace(json.dumps(old)[1:-1], json.dumps(new)[1:-1]))
    atomic_write_json(work / "summary.json", summary)
    replace_dir(work, out)
    return summary


def _scale_and_ik(osim, rd, result, kset, up, markers, mass_kg, out: Path, trc_file, filt, warnings, log) -> dict:
    from mvcap.body import load_body_model
    from mvcap.export.from_result import markers as marker_positions
    from mvcap.export.from_result import shaped_rest
    from mvcap.export.mot import read_storage
    from mvcap.export.trc import write_trc
    from mvcap.fit.filters import butterworth
    valid = np.asarray(result.valid, bool)

    # 1. markers for IK: written here, or a TRC given as it is
    if trc_file is not None:
        trc = Path(trc_file)
    else:
        mnames, X = marker_positions(result, markers)
        if filt[0] == "butterworth":
            X = butterworth(X, result.mocap_framerate, filt[1])
        trc = write_trc(out / "markers.trc", mnames, X, frame_times=result.frame_times, fps=result.mocap_framerate, up_axis=up)
    names = opensim_marker_names(result.keypoint_names, kset)

    # 2. the subject's stature and segment lengths, from the fitted body
    body = load_body_model(rd.body_model_path())
    if result.body_model_sha256 and body.sha256 != result.body_model_sha256:
        raise MvcapInputError(
            f"{rd.file('smpl.npz')}: was fitted with body model '{result.body_model}' but {body.source or 'the model found now'} differs "
            "(sha256); set --body-model/MVCAP_BODY_MODEL to the original model"
        )
    v_shaped, _ = shaped_rest(body, result.betas)
    stature = float(v_shaped[:, 1].max() - v_shaped[:, 1].min())  # rest pose, model frame (+y up)
    scaling_tree = ET.parse(ASSETS / SCALING_SETUPS[kset])
    root = scaling_tree.getroot()
    pairs = [tuple(p.findtext("markers").split()) for p in root.iter("MarkerPair")]
    subject = segment_lengths(np.asarray(result.model_keypoints)[valid], names, pairs)

    # 3. the generic model with mvcap's marker set, and its own lengths in the default pose
    model = osim.Model(str(ASSETS / MODEL))
    model.set_MarkerSet(osim.MarkerSet(str(ASSETS / marker_set_file(kset))))
    state = model.initSystem()
    mset = model.getMarkerSet()
    loc = {mset.get(i).getName(): mset.get(i).getLocationInGround(state).to_numpy() for i in range(mset.getSize())}
    generic = {(a, b): float(np.linalg.norm(loc[a] - loc[b])) for a, b in pairs if a in loc and b in loc}
    factors, per_measurement = scale_factors(root, subject, generic)
    scaled = out / "model_scaled.osim"
    model.printToXML(str(scaled))

    # 4. ScaleTool: manual factors only
    tool = root.find("ScaleTool")
    tool.set("name", "mvcap_scaled")
    tool.find("mass").text = f"{mass_kg:g}"
    tool.find("height").text = f"{1000 * stature:.1f}"  # OpenSim's ScaleTool height is in mm
    tool.find("GenericModelMaker/model_file").text = str(scaled.resolve())
    tool.find("GenericModelMaker/marker_set_file").text = "Unassigned"
    scaler = tool.find("ModelScaler")
    scaler.find("scaling_order").text = " manualScale"
    for m in scaler.iter("Measurement"):
        m.find("apply").text = "false"
    scale_set = scaler.find("ScaleSet/objects")
    for s in list(scale_set):
        scale_set.remove(s)
    for body_name, f in factors.items():
        s = ET.SubElement(scale_set, "Scale")
        ET.SubElement(s, "scales").text = f" {f:.6f} {f:.6f} {f:.6f}"
        ET.SubElement(s, "segment").text = body_name
        ET.SubElement(s, "apply").text = "true"
    for mf in tool.iter("marker_file"):
        mf.text = "Unassigned"
    scaler.find("output_model_file").text = str(scaled.resolve())
    placer = tool.find("MarkerPlacer")
    if placer is not None:
        placer.find("apply").text = "false"
    scaling_setup = out / "scaling_setup.xml"
    _write_xml(scaling_tree, scaling_setup)
    log(f"opensim: scaling {MODEL} to the fitted body (stature {stature:.3f} m, mass {mass_kg:g} kg)")
    before = scaled.stat().st_mtime_ns
    osim.ScaleTool(str(scaling_setup)).run()  # its return value is not a success flag in OpenSim 4.6: check the file
    if scaled.stat().st_mtime_ns == before:
        raise RuntimeError(f"OpenSim's ScaleTool wrote no scaled model (setup: {scaling_setup})")

    # 5. IK over the frames that have markers
    if trc_file is not None:
        from mvcap.export.trc import read_trc

        data = read_trc(trc)
        times, have = data.times, np.isfinite(data.positions).all(-1).any(-1)
    else:
        times = np.asarray(result.frame_times, dtype=np.float64)
        have = valid if markers == "model" else (np.asarray(result.keypoints3d)[..., 3] > 0).any(axis=1)
    if not have.any():
        raise MvcapInputError(f"{trc}: no frame with a marker; nothing for inverse kinematics")
    t0, t1 = float(times[have][0]), float(times[have][-1])
    ik_tree = ET.parse(ASSETS / IK_SETUPS[kset])
    ik = ik_tree.getroot().find("InverseKinematicsTool")
    ik.set("name", "mvcap")
    ik.find("results_directory").text = str(out.resolve())
    ik.find("model_file").text = str(scaled.resolve())
    ik.find("marker_file").text = str(Path(trc).resolve())
    ik.find("time_range").text = f"{t0:.9g} {t1:.9g}"
    ik.find("output_motion_file").text = str((out / "joint_angles.mot").resolve())
    ik.find("report_errors").text = "true"
    ik_setup = out / "ik_setup.xml"
    _write_xml(ik_tree, ik_setup)
    log(f"opensim: inverse kinematics on {int(have.sum())} frames ({t0:.3f} to {t1:.3f} s) of {Path(trc).name}")
    (out / "joint_angles.mot").unlink(missing_ok=True)
    osim.InverseKinematicsTool(str(ik_setup)).run()
    if not (out / "joint_angles.mot").is_file():
        raise RuntimeError(f"OpenSim's InverseKinematicsTool wrote no motion (setup: {ik_setup})")
    errors_src = out / "mvcap_ik_marker_errors.sto"
    if errors_src.is_file():
        shutil.move(errors_src, out / "marker_errors.sto")

    mot = read_storage(out / "joint_angles.mot")
    err = read_storage(out / "marker_errors.sto")
    rms = err.column("marker_error_RMS")
    summary = {
        "run": str(rd.path),
        "markers": markers if trc_file is None else str(trc),
        "marker_filter": "none" if trc_file is not None else (f"butterworth {filt[1]:g} Hz" if filt[0] == "butterworth" else "none"),
        "keypoint_set": kset,
        "up_axis": up,
        "model": MODEL,
        "mass_kg": float(mass_kg),
        "stature_m": stature,
        "scale_factors": {k: round(v, 6) for k, v in per_measurement.items()},
        "frames": int(mot.time.size),
        "in_degrees": mot.in_degrees,
        "marker_error_rms_m": {"median": float(np.median(rms)), "max": float(np.max(rms))},
        "files": {"trc": str(trc), **{k: str(out / f) for k, f in ( ("model", "model_scaled.osim"), ("mot", "joint_angles.mot"), ("marker_errors", "marker_errors.sto"))}},
        "warnings": warnings,
    }
    return summary
