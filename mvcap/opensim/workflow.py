"""``mvcap opensim RUN``: scale a full-body OpenSim model to the fitted subject, then inverse kinematics.

Two marker sets (``--markers``):

* ``anatomical`` (the default): the fitted body's anatomical markers (ASIS, PSIS, femoral epicondyles, malleoli,
  calcaneus, 5th metatarsal, toe, acromion, C7, humeral epicondyles, styloids, thigh and shank clusters, hip joint
  centres: :func:`mvcap.body.anatomical.anatomical_markers`, points on the posed surface in every frame), on
  Pose2Sim's copy of OpenCap's LSTM marker set, scaled with its scaling setup's marker pairs, the markers then placed
  on the scaled model from the fitted body (:mod:`mvcap.opensim.placement`), and IK with its IK setup's weights;
* ``keypoints``: the run's keypoint set (25-33 joint centres), the fitted body's (``--source model``) or the
  triangulated ones (``--source triangulated``), on mvcap's marker set for that keypoint set.

What it writes into ``RUN/opensim/`` (or ``out_dir``):

* ``markers.trc``: the markers IK follows, OpenSim names, metres, Y-up (as :func:`mvcap.export.trc.write_trc`);
* ``model_scaled.osim``: Pose2Sim's full-body model (Rajagopal et al. 2016, adapted; see
  ``mvcap/opensim/assets/README.md``) with the marker set, scaled to the subject (``model_generic.osim``: the same
  before scaling, which the scaling setup reads). Anatomical set: ``model_scaled_unplaced.osim`` is what the
  scaling setup writes, ``model_scaled.osim`` the same with its markers placed, and ``marker_placement/`` the
  first IK (on the unplaced model) that placement read;
* ``joint_angles.mot``: IK's generalised coordinates over the trial (degrees, OpenSim's names:
  ``hip_flexion_r``, ``knee_angle_l``, ...; pelvis translations in metres);
* ``marker_errors.sto``: IK's per-frame marker errors (total squared, RMS and max, metres);
* ``scaling_setup.xml``, ``ik_setup.xml``: the exact setups run, their paths relative to the setup file
  (the folder can be moved), and ``summary.json`` (``marker_set``, ``source``, with the sha256 of the smpl.npz it
  was made from, so that a report of a later fit does not show these angles, and the list of files mvcap wrote).

The folder is made under a hidden name beside it and renamed into place when IK has finished. An
existing ``out_dir`` is replaced only when it is empty or an earlier output of this command (its
summary.json says ``"tool": "mvcap opensim"`` and it holds no file that summary does not list);
anything else is refused: mvcap never deletes a folder it did not make.

Gaps (frames with fewer than 3 of the model's markers, :data:`MIN_MARKERS`: unfitted frames, or frames
no camera saw): gaps of up to ``max_gap_s``
inside the trial are interpolated linearly, per marker, before the filter; longer ones are left out.
IK then runs once per stretch of frames between them (each starts from a fresh assembly), and
``joint_angles.mot`` / ``marker_errors.sto`` hold the stretches one after the other, without rows for
the frames left out. With several stretches the per-stretch setups are in ``ik_segments/``.

Unseen markers (issue 32: no 2D in two views for :data:`mvcap.fit.evidence.MIN_UNSEEN_FRAMES` or more
frames, :func:`mvcap.export.from_result.unseen_markers`; an anatomical marker is unseen where a keypoint that
places it is, :func:`mvcap.export.from_result.unseen_anatomical`) are missing in ``markers.trc`` in those frames, after
the gap filling and the filter, so IK gives them no weight there; the log, a warning and summary.json's
``gaps.unseen_markers`` say which and when.

Scaling uses the fitted body, not the moving markers: every marker pair of the setup's measurements
(:mod:`mvcap.opensim.scaling`; shoulder-hip for the torso, hip-knee for the thigh, ...) is measured on the fitted
body's markers (its keypoints, or its anatomical markers: one shape for the whole sequence, so these lengths barely
change; the median over the valid frames is taken, so one fitted frame is enough), divided by the same distance on
the unscaled model in its default pose, and applied as OpenSim "manual" scale factors (averaged over a measurement's
pairs, both sides, as Pose2Sim does; per axis where the setup scales a body per axis). A segment whose markers the
keypoint set lacks gets the median factor; with the anatomical set every measurement must be measured (else
MvcapInputError: the markers are hidden in every frame). The subject's stature (the fitted body's rest-pose height)
and mass (``mass_kg``) go into the ScaleTool, which distributes the mass over the segments
(``preserve_mass_distribution``).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.export.axes import normalize_up_axis
from mvcap.export.opensim_names import opensim_marker_names
from mvcap.io.atomic import atomic_path, atomic_write_text
from mvcap.opensim import MAX_GAP_S
from mvcap.opensim.assets import (
    ANATOMICAL_IK_SETUP,
    ANATOMICAL_MARKER_SET,
    ANATOMICAL_SCALING_SETUP,
    ASSETS,
    IK_SETUPS,
    MODEL,
    SCALING_SETUPS,
    marker_set_file,
)
from mvcap.opensim.folder import check_output_folder, move_into_place
from mvcap.opensim.gaps import (
    MIN_MARKERS,
    fill_short_gaps,
    frames_with_markers,
    gap_record,
    interior_gaps,
    runs_of,
    unseen_record,
)
from mvcap.opensim.scaling import scale_factors, segment_lengths, unmeasured

MAIN_COORDINATES = (
    "pelvis_tilt",
    "hip_flexion_r",
    "hip_flexion_l",
    "hip_adduction_r",
    "hip_adduction_l",
    "knee_angle_r",
    "knee_angle_l",
    "ankle_angle_r",
    "ankle_angle_l",
    "arm_flex_r",
    "arm_flex_l",
    "elbow_flex_r",
    "elbow_flex_l",
)
#: ``--markers``: the marker set IK follows (anatomical: :mod:`mvcap.body.anatomical` on the fitted body's surface,
#: Pose2Sim's LSTM set on the model; keypoints: the run's keypoint set)
MARKER_SETS = ("anatomical", "keypoints")
#: ``--source``: which keypoints the keypoint set takes (the fitted body's, or the triangulated ones)
MARKER_SOURCES = ("model", "triangulated")


def import_opensim():
    """The ``opensim`` module, or MvcapInputError with the install hint."""
    try:
        import opensim  # noqa: PLC0415
    except ImportError as exc:
        raise MvcapInputError(
            f"mvcap opensim needs the OpenSim Python package ({exc}); install it with: pip install 'mvcap[opensim]'"
        ) from None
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


@contextmanager
def _in_folder(folder: Path):
    """Run an OpenSim tool from its setup file's folder (as ``opensim-cmd run-tool`` and the GUI do): the
    setup's relative paths are relative to it, and InverseKinematicsTool resolves them from the working directory."""
    before = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(before)


def _write_xml(tree: ET.ElementTree, path: Path) -> None:
    """An OpenSim setup file, atomically (a temporary name, then renamed)."""
    with atomic_path(path) as tmp:
        tree.write(tmp, encoding="utf-8", xml_declaration=True)


def _relative(path: Path, setup_dir: Path) -> str:
    """``path`` as OpenSim should find it from a setup file in ``setup_dir``: relative (OpenSim resolves a
    setup's paths from the setup file's folder), absolute only where no relative path exists (another drive)."""
    try:
        return os.path.relpath(Path(path).resolve(), Path(setup_dir).resolve())
    except ValueError:
        return str(Path(path).resolve())


def model_marker_names(kset: str, marker_set: str = "keypoints") -> frozenset[str]:
    """The names of the markers IK can follow: for ``marker_set`` "keypoints" those mvcap's marker set for keypoint set
    ``kset`` puts on the model; for "anatomical" those the anatomical IK setup weighs (its IKMarkerTasks applied with a
    weight above 0: OpenSim's IK ignores the model's other markers, here the keypoint markers scaling uses)."""
    if marker_set == "anatomical":
        tasks = ET.parse(ASSETS / ANATOMICAL_IK_SETUP).getroot().iter("IKMarkerTask")
        return frozenset(
            t.get("name")
            for t in tasks
            if (t.findtext("apply") or "true").strip().lower() != "false" and float(t.findtext("weight") or 0) > 0
        )
    return frozenset(m.get("name") for m in ET.parse(ASSETS / marker_set_file(kset)).getroot().iter("Marker"))


def setup_files(kset: str, marker_set: str) -> tuple[str, str, str]:
    """(marker set, ScaleTool setup, InverseKinematicsTool setup) file names in ``mvcap/opensim/assets/`` for
    ``marker_set`` ("anatomical" or "keypoints", then of keypoint set ``kset``)."""
    if marker_set == "anatomical":
        return ANATOMICAL_MARKER_SET, ANATOMICAL_SCALING_SETUP, ANATOMICAL_IK_SETUP
    return marker_set_file(kset), SCALING_SETUPS[kset], IK_SETUPS[kset]


@dataclass(frozen=True)
class OpensimSettings:
    """How :func:`run_opensim` scales the model and runs IK (``mvcap opensim``'s options).

    mass_kg: the subject's mass. markers: the marker set, "anatomical" (the default: the fitted body's anatomical
    markers, :func:`mvcap.body.anatomical.anatomical_markers`, on Pose2Sim's LSTM marker set, placed on the scaled
    model from the fitted body, :mod:`mvcap.opensim.placement`) or "keypoints" (the run's keypoint set). source: for
    the keypoint set, "model" (the fitted body's keypoints) or "triangulated" (the triangulated ones); the anatomical
    markers are the fitted body's. Scaling always uses the fitted body. up_axis: overrides the run's recorded up
    axis. trc_file: run IK on this TRC as it is (e.g. RUN/keypoints.trc with ``markers`` "keypoints"; copied into the
    output as markers.trc, its frames without a marker left out, never interpolated) instead.
    marker_filter: "butterworth" (zero-phase, 4th order, ``cutoff_hz``; Pose2Sim's default before IK)
    or "none", applied to the markers written for IK (not to ``trc_file``). max_gap_s: gaps (seconds
    without a marker) up to this are interpolated in the markers written for IK; longer ones are left out.
    """

    mass_kg: float = 70.0
    markers: str = "anatomical"
    source: str = "model"
    up_axis: str | None = None
    trc_file: str | os.PathLike | None = None
    marker_filter: str = "butterworth"
    cutoff_hz: float = 6.0
    max_gap_s: float = MAX_GAP_S


@dataclass(frozen=True)
class _FitMarkers:
    """The fit's markers for IK and scaling: OpenSim ``names`` (M,), ``X`` (T, M, 3) metres, run world frame, NaN where
    missing (unfitted; unseen too for the keypoint set), and ``unseen`` (T, M) bool (issue 32; for the anatomical set
    :func:`mvcap.export.from_result.unseen_anatomical`), which IK leaves out."""

    names: list[str]
    X: np.ndarray
    unseen: np.ndarray


@dataclass(frozen=True)
class _Job:
    """One ``mvcap opensim`` run, checked: where the fit comes from (a :class:`FitSource`), the fit (an SmplResult), the keypoint set, the
    capture world's up axis, the settings, the subject's stature (metres), the fit's markers of the marker set, the
    log, and the warnings so far (appended to)."""

    src: FitSource
    result: object
    kset: str
    up: str
    settings: OpensimSettings
    stature: float
    fit_markers: _FitMarkers
    log: Callable[[str], None]
    warnings: list[str]

    @property
    def anatomical(self) -> bool:
        return self.settings.markers == "anatomical"

    @property
    def files(self) -> tuple[str, str, str]:
        """(marker set, scaling setup, IK setup) file names in ``mvcap/opensim/assets/``."""
        return setup_files(self.kset, self.settings.markers)


@dataclass(frozen=True)
class _IkMarkers:
    """The markers IK follows: ``trc`` (out/markers.trc), its frame ``times`` (T,) seconds, ``have`` (T,) bool (frames with
    :data:`MIN_MARKERS` or more of the model's markers) and summary.json's ``gaps`` record."""

    trc: Path
    times: np.ndarray
    have: np.ndarray
    gaps: dict


@dataclass(frozen=True)
class FitSource:
    """Where the fit comes from: a finished run folder (``folder``, its ``smpl`` = smpl.npz, its report and the body
    model its run.json records), or a smpl.npz by itself (e.g. ``mvcap synth``'s gt_smpl.npz: ``folder`` is the file's
    folder, ``body_model`` the one given, else $MVCAP_BODY_MODEL or the embedded one)."""

    folder: Path
    smpl: Path
    body_model: str | None
    is_run: bool

    def file(self, name: str) -> Path:
        return self.folder / name

    @property
    def default_out(self) -> Path:
        """RUN/opensim, or FOLDER/STEM_opensim beside a smpl.npz given by itself."""
        return self.file("opensim") if self.is_run else self.file(f"{self.smpl.stem}_opensim")


def open_fit_source(path: Path, body_model: str | os.PathLike | None = None) -> FitSource:
    """The :class:`FitSource` at ``path``: a finished run folder (MvcapInputError naming the stage it lacks) or an .npz
    file (``body_model`` is for this case only)."""
    from mvcap.io.rundir import RunDir

    if path.is_file() and path.suffix == ".npz":
        return FitSource(path.parent, path, None if body_model is None else str(body_model), is_run=False)
    rd = RunDir.open_finished(path, "fit")
    return FitSource(rd.path, rd.file("smpl.npz"), rd.body_model_path(), is_run=True)


def run_opensim(
    run_dir: str | os.PathLike,
    settings: OpensimSettings = OpensimSettings(),
    out_dir: str | os.PathLike | None = None,
    log=lambda msg: None,
    body_model: str | os.PathLike | None = None,
) -> dict:
    """Scale + IK on a finished run, or on a smpl.npz given by itself (see :class:`FitSource`; ``body_model`` poses it),
    as the module docstring and :class:`OpensimSettings` say, into ``out_dir`` (default :attr:`FitSource.default_out`).
    Returns the summary (also in summary.json)."""
    from mvcap.export.smpl_npz import load_smpl_npz  # function-level: `mvcap opensim --help` loads no torch
    from mvcap.io.rundir import sha256_file

    import_opensim()
    _check_settings(settings)
    src = open_fit_source(Path(run_dir), body_model)
    result = load_smpl_npz(src.smpl)
    _check_run_for(src, result, settings)
    up = normalize_up_axis(settings.up_axis if settings.up_axis is not None else result.up_axis)
    warnings = []
    if up == "unknown":
        warnings.append(
            "the run's up axis is unknown: markers are written unrotated and the model may not stand upright; pass --up"
        )
    body, stature = _body_and_stature(src, result)
    fit_markers = _fit_markers(src, result, body, settings)
    job = _Job(src, result, result.keypoint_set, up, settings, stature, fit_markers, log, warnings)
    out = Path(os.path.abspath(out_dir if out_dir is not None else src.default_out))  # absolute, links not followed
    check_output_folder(out, src.folder, out_dir is not None)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MvcapInputError(
            f"-o {out}: cannot make the folder it goes in ({exc.strerror}); choose a folder you can write to"
        ) from None
    # Work in a hidden sibling folder and swap it in only when scaling and IK have both finished:
    # a failed or killed run leaves an earlier output folder as it was, never half of a new one.
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(work, 0o777 & ~mask)  # mkdtemp makes 0700: give the folder the usual permissions
        with _opensim_output_to_stderr(work / "opensim.log") as osim:
            summary = _scale_and_ik(osim, job, work)
        summary["smpl_sha256"] = sha256_file(src.smpl)
        return move_into_place(work, out, src.folder, out_dir is not None, summary)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise


def _check_settings(settings: OpensimSettings) -> None:
    """MvcapInputError naming the flag (``--markers``, ``--source``, ``--marker-filter``, ``--mass``, ``--max-gap``)
    whose value cannot be used, whatever the run."""
    markers, mass_kg, max_gap_s = settings.markers, settings.mass_kg, settings.max_gap_s
    if markers in MARKER_SOURCES:  # what --markers meant before the anatomical set
        raise MvcapInputError(
            f"--markers {markers}: --markers now picks the marker set, anatomical (the default) or keypoints; the "
            f"keypoints' source is --source: use --markers keypoints --source {markers}"
        )
    if markers not in MARKER_SETS:
        raise MvcapInputError(
            f"--markers {markers[:60]}: expected anatomical (markers on the fitted body's surface) or keypoints"
        )
    if settings.source not in MARKER_SOURCES:
        raise MvcapInputError(
            f"--source {settings.source[:60]}: expected model (the fitted body's keypoints) or triangulated"
        )
    if markers == "anatomical" and settings.source != "model":
        raise MvcapInputError(
            f"--source {settings.source}: the anatomical markers are read off the fitted body; the triangulated "
            "keypoints go with --markers keypoints --source triangulated"
        )
    if settings.marker_filter not in ("butterworth", "none"):
        raise MvcapInputError(f"--marker-filter {settings.marker_filter[:60]}: expected butterworth or none")
    if not np.isfinite(mass_kg) or not 10 <= mass_kg <= 500:
        raise MvcapInputError(f"--mass {mass_kg:g}: expected the subject's mass in kg, 10 to 500 (e.g. --mass 70)")
    if not np.isfinite(max_gap_s) or max_gap_s < 0:
        raise MvcapInputError(
            f"--max-gap {max_gap_s:g}: expected the longest gap to interpolate, in seconds (0 or more; 0 interpolates none)"
        )


def _check_run_for(src: FitSource, result, settings: OpensimSettings) -> None:
    """MvcapInputError unless the run's fit (``result``, the SmplResult of ``src``) can be scaled with ``settings``: a keypoint
    set with a marker set, a cutoff below half the run's frame rate, a ``--trc`` with the model's markers, an up axis."""
    kset, trc_file, cutoff_hz = result.keypoint_set, settings.trc_file, settings.cutoff_hz
    if settings.markers == "keypoints" and kset not in SCALING_SETUPS:
        raise MvcapInputError(
            f"{src.smpl}: keypoint set '{kset}' has no OpenSim marker set in mvcap (expected one of {', '.join(SCALING_SETUPS)})"
        )
    if (
        settings.marker_filter == "butterworth"
        and trc_file is None
        and not (np.isfinite(cutoff_hz) and 0 < cutoff_hz < result.mocap_framerate / 2)
    ):
        raise MvcapInputError(
            f"--cutoff {cutoff_hz:g}: expected a frequency in Hz between 0 and half the run's frame rate ({result.mocap_framerate / 2:g} Hz); "
            "or --marker-filter none"
        )
    if trc_file is not None and not Path(trc_file).is_file():
        raise MvcapInputError(
            f"--trc {trc_file}: no such file; give a TRC file such as {src.file('keypoints.trc')} (mvcap export RUN --export trc writes it)"
        )
    if trc_file is not None:
        from mvcap.export.trc import read_trc

        theirs = read_trc(trc_file).marker_names
        known = sorted(set(theirs) & model_marker_names(kset, settings.markers))
        if len(known) < MIN_MARKERS and settings.markers == "anatomical":
            raise MvcapInputError(
                f"--trc {trc_file}: {len(known)} of its {len(theirs)} markers ({', '.join(theirs[:4])[:60]}...) are markers of the "
                f"anatomical set IK follows (expected names such as r.ASIS_study, r_knee_study; at least {MIN_MARKERS}); for a "
                "keypoint TRC such as RUN/keypoints.trc add --markers keypoints"
            )
        if len(known) < MIN_MARKERS:
            raise MvcapInputError(
                f"--trc {trc_file}: {len(known)} of its {len(theirs)} markers ({', '.join(theirs[:4])[:60]}...) are markers of the model "
                f"(expected OpenSim names such as LHip, RKnee, LAnkle; at least {MIN_MARKERS}); write it with 'mvcap export RUN --export trc' "
                "or rename its markers"
            )
    if settings.up_axis is not None:
        try:
            normalize_up_axis(settings.up_axis)
        except MvcapInputError:
            raise MvcapInputError(
                f"--up {settings.up_axis[:60]}: expected the capture world's up axis, one of +x, -x, +y, -y, +z, -z"
            ) from None


def _body_and_stature(src: FitSource, result):
    """(the body model the run was fitted with, a :class:`mvcap.body.BodyModel`; the fitted subject's stature in metres:
    the rest pose's height, model frame +y up), checked: a fitted frame, the same body model, a person's height; else
    MvcapInputError."""
    from mvcap.body import STATURE_RANGE_M, load_body_model  # function-level: torch only once the inputs are checked
    from mvcap.export.from_result import shaped_rest

    valid = np.asarray(result.valid, bool)
    if valid.sum() < 1:
        raise MvcapInputError(
            f"{src.smpl}: no fitted frame to scale the model to; see {src.file('report.html')} for why the fit failed"
        )
    body = load_body_model(src.body_model)
    if result.body_model_sha256 and body.sha256 != result.body_model_sha256:
        raise MvcapInputError(
            f"{src.smpl}: was fitted with body model '{result.body_model}' but {body.source or 'the model found now'} differs "
            "(sha256); set --body-model/MVCAP_BODY_MODEL to the original model"
        )
    v_shaped, _ = shaped_rest(body, result.betas)
    stature = float(v_shaped[:, 1].max() - v_shaped[:, 1].min())  # rest pose, model frame (+y up)
    if not STATURE_RANGE_M[0] <= stature <= STATURE_RANGE_M[1]:
        raise MvcapInputError(
            f"{src.smpl}: the fitted body is {stature:.2f} m tall (expected a person's stature, "
            f"{STATURE_RANGE_M[0]:g}-{STATURE_RANGE_M[1]:g} m), so the model would be scaled to it; the rig's scale or units are "
            "probably wrong (check the calibration's units and 'mvcap calib show'), then run 'mvcap run' again"
        )
    return body, stature


def _fit_markers(src: FitSource, result, body, settings: OpensimSettings) -> _FitMarkers:
    """The fit's markers of ``settings.markers``: the anatomical markers on the fitted body's surface
    (:func:`mvcap.body.anatomical.anatomical_markers`; MvcapInputError from it where the body model has no rules for
    them), or the keypoints of ``settings.source`` (:func:`mvcap.export.from_result.markers`). MvcapInputError when
    the anatomical markers are missing in every frame."""
    from mvcap.export.from_result import markers as marker_positions, unseen_markers

    if settings.markers == "keypoints":
        names, X = marker_positions(result, settings.source)
        return _FitMarkers(list(names), X, unseen_markers(result, settings.source))
    from mvcap.body import BodyModel
    from mvcap.body.anatomical import anatomical_markers
    from mvcap.export.from_result import unseen_anatomical

    model = BodyModel(body)
    names, X = anatomical_markers(model, result)
    X = np.asarray(X, dtype=np.float64)
    unseen = unseen_anatomical(model, result)  # as anatomical.trc leaves them out
    if not np.isfinite(X).all(-1).any():
        raise MvcapInputError(
            f"{src.smpl}: the fitted body gives no anatomical marker in any frame, so there is nothing to "
            f"scale the model to or follow; see {src.file('report.html')} for why the fit failed, or try --markers keypoints"
        )
    return _FitMarkers(list(names), X, unseen)  # unseen left in X: scaling measures the shape, IK leaves them out


def _merge_storage(parts: list[Path], dest: Path) -> None:
    """Concatenate OpenSim storage files of the same columns (IK's .mot / .sto of consecutive stretches)
    into ``dest``, the first file's header with the total ``nRows``."""
    header, rows = None, []
    for part in parts:
        lines = part.read_text(encoding="utf-8").splitlines()
        end = next((i for i, line in enumerate(lines) if line.strip().lower() == "endheader"), None)
        if end is None or end + 1 >= len(lines):
            raise RuntimeError(f"{part}: OpenSim wrote a storage file without a header")
        if header is None:
            header = lines[: end + 2]
        rows += [line for line in lines[end + 2 :] if line.strip()]
    header = [f"nRows={len(rows)}" if line.startswith("nRows=") else line for line in header]
    atomic_write_text(dest, "\n".join(header + rows) + "\n")


def _scale_and_ik(osim, job: _Job, out: Path) -> dict:
    """Write the IK markers, scale the model to the subject (and, for the anatomical set, place its markers from the
    fitted body) and run IK into ``out``; returns the summary (less ``smpl_sha256``)."""
    from mvcap.opensim.placement import place_markers

    markers = _ik_markers(job, out)
    scaled, per_measurement = _scale_model(osim, job, out)
    stretches = runs_of(markers.have)
    _report_gaps(job, markers, stretches)
    placement = None
    if job.anatomical:  # a first IK with the generic model's markers poses the model; the markers are placed from it
        first = out / "marker_placement"
        first.mkdir()
        _inverse_kinematics(osim, job, first, scaled, markers, stretches)
        job.log("opensim: placing the anatomical markers on the scaled model from the fitted body (first IK's poses)")
        moved = place_markers(osim, scaled, first / "joint_angles.mot", markers.trc, out / "model_scaled.osim")
        placement = _placement_record(moved, first)
        scaled = out / "model_scaled.osim"
    ik_setups = _inverse_kinematics(osim, job, out, scaled, markers, stretches)
    return _summary(job, out, markers, per_measurement, stretches, ik_setups) | {"marker_placement": placement}


def _placement_record(moved: dict[str, float], first: Path) -> dict:
    """summary.json's ``marker_placement``: how far (mm) placement moved the markers ({marker: m}, from
    :func:`mvcap.opensim.placement.place_markers`) and the first IK's folder."""
    from mvcap.export.mot import read_storage

    mm = {k: round(1000 * v, 1) for k, v in moved.items()}
    return {
        "folder": first.name,
        "frames": int(read_storage(first / "joint_angles.mot").time.size),
        "moved_mm": {"median": float(np.median(list(mm.values()))), "max": max(mm.values()), "markers": mm},
    }


def _ik_markers(job: _Job, out: Path) -> _IkMarkers:
    """Step 1, markers for IK: ``out``/markers.trc written from the fit (short gaps interpolated, filtered, unseen markers
    left out), or the ``--trc`` given, copied as it is. MvcapInputError when no frame has enough of the model's markers."""
    from mvcap.export.trc import read_trc

    settings = job.settings
    trc = out / "markers.trc"
    model_markers = model_marker_names(job.kset, settings.markers)
    gaps: dict = {
        "max_interpolated_s": float(settings.max_gap_s),
        "interpolated": [],
        "left_out": [],
        "marker_gaps_interpolated": 0,
    }
    if settings.trc_file is not None:
        shutil.copyfile(settings.trc_file, trc)
        data = read_trc(trc)
        times, have = data.times, frames_with_markers(data.positions, data.marker_names, model_markers)
        gaps["max_interpolated_s"] = 0.0  # as it is
    else:
        times, have = _write_ik_markers(job, trc, model_markers, gaps)
    if not have.any():
        trc_file = settings.trc_file
        raise MvcapInputError(
            f"{trc_file if trc_file is not None else job.src.smpl}: no frame with {MIN_MARKERS} or more of the model's markers; nothing for "
            "inverse kinematics"
            + (
                " (give a TRC with marker rows, such as RUN/keypoints.trc)"
                if trc_file is not None
                else " (try --markers keypoints --source model)"
            )
        )
    gaps["left_out"] = [gap_record(times, s, e) for s, e in interior_gaps(have)]
    return _IkMarkers(trc, times, have, gaps)


def _write_ik_markers(job: _Job, trc: Path, model_markers: frozenset[str], gaps: dict) -> tuple[np.ndarray, np.ndarray]:
    """The fit's markers (``--markers``, ``--source``) as ``trc``: gaps up to ``--max-gap`` interpolated, the Butterworth filter, and
    unseen markers missing (issue 32: guessed positions stay out of IK, weight 0). Fills ``gaps``' "interpolated",
    "marker_gaps_interpolated" and "unseen_markers"; returns (times (T,) seconds, have (T,) bool: frames with markers)."""
    from mvcap.export.trc import write_trc
    from mvcap.fit.filters import butterworth

    result, settings = job.result, job.settings
    mnames, X, unseen = job.fit_markers.names, job.fit_markers.X, job.fit_markers.unseen
    times = np.asarray(result.frame_times, dtype=np.float64)
    had = frames_with_markers(X, mnames, model_markers)
    X, gaps["marker_gaps_interpolated"] = fill_short_gaps(
        X, times, int(np.floor(settings.max_gap_s * result.mocap_framerate + 1e-6))
    )
    if settings.marker_filter == "butterworth":
        X = butterworth(X, result.mocap_framerate, settings.cutoff_hz)
    X = np.where(unseen[..., None], np.nan, X)
    left_out = unseen_record(mnames, unseen, times, model_markers)
    if left_out["markers"]:
        gaps["unseen_markers"] = left_out
        what = ", ".join(f"{m['marker']} ({m['frames']} frames)" for m in left_out["markers"])
        msg = (
            f"markers unseen for {left_out['min_frames']} or more frames (no 2D in two views: their positions are guessed) are "
            f"left out of IK in those frames: {what}; summary.json's gaps.unseen_markers lists the frames"
        )
        job.log(f"opensim: {msg}")
        job.warnings.append(msg)
    have = frames_with_markers(X, mnames, model_markers)
    gaps["interpolated"] = [gap_record(times, s, e) for s, e in interior_gaps(had) if have[s:e].all()]
    write_trc(trc, mnames, X, frame_times=times, fps=result.mocap_framerate, up_axis=job.up)
    return times, have


def _scale_model(osim, job: _Job, out: Path) -> tuple[Path, dict[str, float]]:
    """Steps 2-4: the subject's segment lengths (from the fitted body) against the generic model's in its default pose
    (written as ``out``/model_generic.osim with the marker set), and OpenSim's ScaleTool with those manual factors.
    Returns (the scaled model: ``out``/model_scaled.osim, or for the anatomical set model_scaled_unplaced.osim, whose
    markers :mod:`mvcap.opensim.placement` places next; {measurement: factor})."""
    marker_file, scaling_file, _ = job.files
    scaling_tree = ET.parse(ASSETS / scaling_file)
    root = scaling_tree.getroot()
    pairs = [tuple(p.findtext("markers").split()) for p in root.iter("MarkerPair")]
    names, X = _scaling_markers(job)
    subject = segment_lengths(X, names, pairs)
    missing = unmeasured(root, subject) if job.anatomical else {}
    if missing:
        what = "; ".join(f"{m} ({', '.join(p)})" for m, p in missing.items())
        raise MvcapInputError(
            f"{job.src.smpl}: the fitted body's anatomical markers give no distance for the scaling measurement(s) {what} "
            "in any fitted frame, so those segments cannot be scaled; try --markers keypoints"
        )
    model = osim.Model(str(ASSETS / MODEL))
    model.set_MarkerSet(osim.MarkerSet(str(ASSETS / marker_file)))
    state = model.initSystem()
    mset = model.getMarkerSet()
    loc = {mset.get(i).getName(): mset.get(i).getLocationInGround(state).to_numpy() for i in range(mset.getSize())}
    generic = {(a, b): float(np.linalg.norm(loc[a] - loc[b])) for a, b in pairs if a in loc and b in loc}
    factors, per_measurement = scale_factors(root, subject, generic)
    generic_file = out / "model_generic.osim"
    scaled = out / ("model_scaled_unplaced.osim" if job.anatomical else "model_scaled.osim")
    model.printToXML(str(generic_file))  # the unscaled model with the marker set: the scaling setup reads it
    _set_manual_scaling(root.find("ScaleTool"), factors, job, generic_file, scaled, out)
    scaling_setup = out / "scaling_setup.xml"
    _write_xml(scaling_tree, scaling_setup)
    job.log(
        f"opensim: scaling {MODEL} to the fitted body (stature {job.stature:.3f} m, mass {job.settings.mass_kg:g} kg)"
    )
    with _in_folder(out):
        osim.ScaleTool(
            scaling_setup.name
        ).run()  # its return value is not a success flag in OpenSim 4.6: check the file
    if not scaled.is_file():
        raise RuntimeError(f"OpenSim's ScaleTool wrote no scaled model (setup: {scaling_setup})")
    return scaled, per_measurement


def _scaling_markers(job: _Job) -> tuple[list[str], np.ndarray]:
    """The fitted body's markers scaling measures, over its fitted frames: (OpenSim names (M,), (T', M, 3) metres, NaN
    where missing): the anatomical markers, or the fitted body's keypoints (whatever ``--source``)."""
    valid = np.asarray(job.result.valid, bool)
    if job.anatomical:
        return job.fit_markers.names, job.fit_markers.X[valid]
    names = opensim_marker_names(job.result.keypoint_names, job.kset)
    return names, np.asarray(job.result.model_keypoints)[valid]


def _set_manual_scaling(
    tool: ET.Element, factors: dict[str, float], job: _Job, generic_file: Path, scaled: Path, out: Path
) -> None:
    """Step 4: the setup's ScaleTool element made to apply ``factors`` ({body: (fx, fy, fz)}) as manual scales only, with the
    subject's mass and stature, reading ``generic_file`` and writing ``scaled`` (paths relative to ``out``); no marker
    placement, and no path of Pose2Sim's demo left in it."""
    tool.set("name", "mvcap_scaled")
    tool.find("mass").text = f"{job.settings.mass_kg:g}"
    tool.find("height").text = f"{1000 * job.stature:.1f}"  # OpenSim's ScaleTool height is in mm
    tool.find("GenericModelMaker/model_file").text = _relative(generic_file, out)
    tool.find("GenericModelMaker/marker_set_file").text = "Unassigned"
    scaler = tool.find("ModelScaler")
    scaler.find("scaling_order").text = " manualScale"
    for m in scaler.iter("Measurement"):
        m.find("apply").text = "false"
    scale_set = scaler.find("ScaleSet/objects")
    for s in list(scale_set):
        scale_set.remove(s)
    for body_name, (fx, fy, fz) in factors.items():
        s = ET.SubElement(scale_set, "Scale")
        ET.SubElement(s, "scales").text = f" {fx:.6f} {fy:.6f} {fz:.6f}"
        ET.SubElement(s, "segment").text = body_name
        ET.SubElement(s, "apply").text = "true"
    for mf in tool.iter("marker_file"):
        mf.text = "Unassigned"
    scaler.find("output_model_file").text = _relative(scaled, out)
    placer = tool.find("MarkerPlacer")
    if placer is not None:  # off; and no path of Pose2Sim's demo left in it
        placer.find("apply").text = "false"
        for tag in ("output_model_file", "output_motion_file", "output_marker_file"):
            if placer.find(tag) is not None:
                placer.find(tag).text = "Unassigned"


def _report_gaps(job: _Job, markers: _IkMarkers, stretches: list[tuple[int, int]]) -> None:
    """Log the gaps interpolated in the IK markers, and warn of those left out (IK then runs per stretch)."""
    gaps, max_gap_s = markers.gaps, job.settings.max_gap_s
    for g in gaps["interpolated"]:
        job.log(
            f"opensim: interpolated a gap of {g['frames']} frame(s) without markers ({g['from_s']:.3f} to {g['to_s']:.3f} s; --max-gap {max_gap_s:g} s)"
        )
    if gaps["left_out"]:
        left = gaps["left_out"]
        what = (
            f"1 gap without markers inside the trial ({left[0]['frames']} frames, {left[0]['from_s']:.3f} to {left[0]['to_s']:.3f} s)"
            if len(left) == 1
            else f"{len(left)} gaps without markers inside the trial ({sum(g['frames'] for g in left)} frames, the longest {max(g['frames'] for g in left)})"
        )
        why = (
            "--trc is used as it is" if job.settings.trc_file is not None else f"longer than --max-gap {max_gap_s:g} s"
        )
        job.warnings.append(
            f"{what} left out ({why}): IK ran on {len(stretches)} stretches and joint_angles.mot has no rows for those frames "
            "(summary.json lists the gaps)"
        )


def _inverse_kinematics(
    osim, job: _Job, out: Path, scaled: Path, markers: _IkMarkers, stretches: list[tuple[int, int]]
) -> list[Path]:
    """Step 5: IK over each stretch [start, stop) of frames with markers (one unless a gap was left out; several: their
    setups in ``out``/ik_segments/ and their .mot / .sto merged), into ``out``/joint_angles.mot and marker_errors.sto.
    Returns the IK setup files written."""
    times = markers.times
    setup_dir = out if len(stretches) == 1 else out / "ik_segments"
    setup_dir.mkdir(exist_ok=True)
    motions, errors, ik_setups = [], [], []
    for k, (s, e) in enumerate(stretches, 1):
        tag = "" if len(stretches) == 1 else f"_{k}"
        ik_setup = _write_ik_setup(job.files[2], setup_dir, tag, scaled, markers.trc, (times[s], times[e - 1]))
        ik_setups.append(ik_setup)
        job.log(
            f"opensim: inverse kinematics on {e - s} frames ({times[s]:.3f} to {times[e - 1]:.3f} s) of {markers.trc.name}"
        )
        motion = setup_dir / f"joint_angles{tag}.mot"
        motion.unlink(missing_ok=True)
        with _in_folder(setup_dir):
            osim.InverseKinematicsTool(ik_setup.name).run()
        if not motion.is_file():
            raise RuntimeError(f"OpenSim's InverseKinematicsTool wrote no motion (setup: {ik_setup})")
        errors_src = setup_dir / f"mvcap{tag}_ik_marker_errors.sto"
        if not errors_src.is_file():
            raise RuntimeError(f"OpenSim's InverseKinematicsTool wrote no marker errors (setup: {ik_setup})")
        os.replace(errors_src, setup_dir / f"marker_errors{tag}.sto")
        motions.append(motion)
        errors.append(setup_dir / f"marker_errors{tag}.sto")
    if len(stretches) > 1:
        _merge_storage(motions, out / "joint_angles.mot")
        _merge_storage(errors, out / "marker_errors.sto")
    return ik_setups


def _write_ik_setup(
    ik_file: str, setup_dir: Path, tag: str, scaled: Path, trc: Path, time_range: tuple[float, float]
) -> Path:
    """``setup_dir``/ik_setup{tag}.xml: the marker set's IK setup (``ik_file`` in the assets) following ``trc`` with the
    ``scaled`` model over ``time_range`` (first, last frame time in seconds), writing joint_angles{tag}.mot and its marker
    errors beside it."""
    ik_tree = ET.parse(ASSETS / ik_file)
    ik = ik_tree.getroot().find("InverseKinematicsTool")
    ik.set("name", f"mvcap{tag}")
    ik.find("results_directory").text = "."
    ik.find("model_file").text = _relative(scaled, setup_dir)
    ik.find("marker_file").text = _relative(trc, setup_dir)
    ik.find("time_range").text = f"{time_range[0]:.9g} {time_range[1]:.9g}"
    ik.find("output_motion_file").text = f"joint_angles{tag}.mot"
    ik.find("report_errors").text = "true"
    ik_setup = setup_dir / f"ik_setup{tag}.xml"
    _write_xml(ik_tree, ik_setup)
    return ik_setup


def _summary(
    job: _Job,
    out: Path,
    markers: _IkMarkers,
    per_measurement: dict[str, float],
    stretches: list[tuple[int, int]],
    ik_setups: list[Path],
) -> dict:
    """summary.json's record of the finished scaling and IK in ``out`` (less the fields :func:`_move_into_place` adds)."""
    from mvcap.export.mot import read_storage

    settings, times = job.settings, markers.times
    trc_file = settings.trc_file
    mot = read_storage(out / "joint_angles.mot")
    err = read_storage(out / "marker_errors.sto")
    rms, worst = err.column("marker_error_RMS"), err.column("marker_error_max")
    return {
        "run": str(job.src.folder.resolve()) if job.src.is_run else str(job.src.smpl.resolve()),
        "marker_set": settings.markers,
        "source": settings.source if trc_file is None else str(Path(trc_file).resolve()),
        "marker_filter": "none"
        if trc_file is not None
        else (f"butterworth {settings.cutoff_hz:g} Hz" if settings.marker_filter == "butterworth" else "none"),
        "keypoint_set": job.kset,
        "up_axis": job.up,
        "model": MODEL,
        "mass_kg": float(settings.mass_kg),
        "stature_m": job.stature,
        "scale_factors": {k: round(v, 6) for k, v in per_measurement.items()},
        "frames": int(mot.time.size),
        "in_degrees": mot.in_degrees,
        "gaps": markers.gaps,
        "ik_stretches_s": [[round(float(times[s]), 6), round(float(times[e - 1]), 6)] for s, e in stretches],
        # per frame, over the markers: the RMS, and the max (the largest marker error, the report's "max" curve)
        "marker_error_rms_m": {"median": float(np.median(rms)), "max": float(np.max(rms))},
        "marker_error_max_m": {"median": float(np.median(worst)), "max": float(np.max(worst))},
        # relative to this folder
        "files": {
            "trc": "markers.trc",
            "model": "model_scaled.osim",
            "generic_model": "model_generic.osim",
            **({"unplaced_model": "model_scaled_unplaced.osim"} if job.anatomical else {}),
            "mot": "joint_angles.mot",
            "marker_errors": "marker_errors.sto",
            "scaling_setup": "scaling_setup.xml",
            "ik_setups": [str(p.relative_to(out)) for p in ik_setups],
        },
        "warnings": job.warnings,
    }
