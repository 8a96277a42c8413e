"""The fit stage's work in ``mvcap run``: the body over the whole sequence (smpl.npz) and run.json's record of it.

The fit itself is :mod:`mvcap.fit.stage`'s (the sequence fit, the estimator's start, the up-axis choice); here
are the run's sides of it: the settings of :class:`~mvcap.run.config.RunConfig`, the body model and estimator
that :func:`mvcap.run.inputs.validate_run` loaded, the checks of the result (:func:`mvcap.report.suspect.check_fit`)
and the facts run.json's fit stage records. The driver (:meth:`mvcap.run.pipeline.Pipeline.stage_fit`) decides
when it runs and logs its summary.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from mvcap.body.priors import load_pose_prior
from mvcap.detect.store import Detections
from mvcap.errors import MvcapInputError
from mvcap.export.axes import normalize_up_axis
from mvcap.export.smpl_npz import save_smpl_npz
from mvcap.fit.evidence import unseen_record, unseen_warnings
from mvcap.fit.refine import evaluation_budget
from mvcap.fit.stage import (
    FitStart,
    SequenceFitSettings,
    choose_up_axis,
    estimator_frames,
    estimator_start,
    fit_sequence,
    gate_warning,
    make_result,
)
from mvcap.geometry.triangulation import Triangulation
from mvcap.io.rundir import RunDir
from mvcap.report.suspect import check_fit
from mvcap.run.config import RunConfig
from mvcap.run.inputs import Validated
from mvcap.sync.stage import Progress

Log = Callable[[str], None]


def fit_stage(
    run: RunDir,
    config: RunConfig,
    checked: Validated,
    dets: dict[str, Detections],
    tri: Triangulation,
    fps: float,
    log: Log,
    progress: Progress,
) -> dict:
    """The fit stage's work: the body fitted to ``dets`` (CAM -> the subject's 2D keypoints) and ``tri`` (their
    triangulation) at ``fps`` (frames/s), with ``checked``'s body model and estimator (None: the body starts on
    the triangulated keypoints), its up axis chosen, and run.json's fit-stage record returned (frames fitted,
    median reprojection error in pixels, up axis and its evidence, the estimator's part, warnings, the result's
    check). smpl.npz is written into ``run``. Raises MvcapInputError (nothing written) when no frame is fitted."""
    fs, only = config.fit, config.estimator.only
    solver, refine_2d = (replace(fs.solver, iterations_3d=0), False) if only else (fs.solver, fs.refine)
    prior = load_pose_prior(fs.pose_prior)
    start, skipped, estimated = (
        _estimator_start(config, checked, dets, tri, fps, log) if checked.estimator is not None else (None, None, None)
    )
    with progress("fitting", evaluation_budget(solver, refine_2d, tri.n_frames), "evaluations") as bar:
        fit = fit_sequence(
            checked.body,
            checked.inputs.rig,
            dets,
            tri,
            prior,
            SequenceFitSettings(solver, refine_2d, fs.filter, fps),
            start,
            bar.advance,
        )
    valid, reproj = fit.valid, fit.reproj_error_px
    if not np.asarray(valid).any():
        s = tri.summary()
        raise MvcapInputError(
            f"{run.path}: the fit found no frame that at least two views agree on (the pelvis was triangulated in "
            f"{s['pelvis_valid']}/{s['frames']} frames with a median reprojection error of "
            f"{s['median_reproj_error_px'] or float('nan'):.1f} px); the calibration may not belong to these views. "
            "No smpl.npz was written; the detections and triangulation are kept in the run folder"
        )
    up = choose_up_axis(checked.inputs.rig, tri, normalize_up_axis(fs.up) if fs.up is not None else None)
    if up.warning:
        log(f"warning: {up.warning}")
    result = make_result(checked.body, fit.params, valid, reproj, tri, fps, up.up_axis, fit.calibration)
    save_smpl_npz(run.file("smpl.npz"), result)
    record = {
        "valid": int(valid.sum()),
        "frames": int(len(valid)),
        "median_reproj_error_px": float(np.nanmedian(reproj)) if np.isfinite(reproj).any() else None,
        "up_axis": up.up_axis,
        "up": up.record,
        "keypoint_calibration": fit.calibration.record(),
        "refined": refine_2d,
        "filter": fs.filter,
        "jitter_m_s2": fit.jitter,
        "body_model": checked.body.data.name,
        "init": "estimator" if start is not None else "keypoints3d",
        "fitted": not only,
    }
    if estimated is not None:  # issue 29: the frames the estimator ran on (0: its output would have had no weight)
        record["estimator_frames"] = estimated
    if skipped:
        record["estimator_skipped"] = skipped
    if fit.estimator_gate is not None:  # issue 32: where the estimate disagreed with what was seen, the fit's prior
        record["estimator_gate"] = fit.estimator_gate
        if gate_warning(fit.estimator_gate):
            record.setdefault("warnings", []).append(gate_warning(fit.estimator_gate))
    unseen = unseen_warnings(unseen_record(result, record))  # issue 32: a guessed limb is said, not hidden
    if unseen:
        record.setdefault("warnings", []).extend(unseen)
    check = check_fit(reproj, tri.reproj_error_px, tri.camera_names, valid)
    record["fit_status"] = check.status
    if check.suspect:
        record["fit_check"] = check.record()
        record["warnings"] = [check.warning(), *record.get("warnings", [])]
    return record


def _estimator_start(
    config: RunConfig, checked: Validated, dets: dict[str, Detections], tri: Triangulation, fps: float, log: Log
) -> tuple[FitStart | None, str | None, int]:
    """The learned estimator's start (and anchor) of the fit (:func:`mvcap.fit.stage.estimator_start`), logged, run
    only on the frames where its output has weight (:func:`mvcap.fit.stage.estimator_frames`; every frame with
    ``--estimator-only``); the second value says why the shipped weights were skipped (None: not skipped), the
    third on how many frames the estimator ran."""
    # function-level: a run without the estimator loads none of it (tests/test_layers.py)
    from mvcap.estimator.inference import InferenceSettings, estimate_sequence
    from mvcap.estimator.weights import check_keypoint_set

    est = config.estimator
    net, est_cfg = checked.estimator
    if (
        str(est.weights) != "default"
    ):  # weights asked for by name must read these keypoints; the shipped ones are skipped
        check_keypoint_set(checked.weights, est_cfg, tri.keypoint_set)

    rig = checked.inputs.rig
    frames = None if est.only else estimator_frames(checked.body, rig, dets, tri, config.fit.solver, fps)
    if frames is not None and not frames.any() and est_cfg.reads(tri.keypoint_set):
        log(
            "fit: every keypoint is seen by two views in every frame, where the estimator's output has no weight: "
            "it was not run (the fit starts from the triangulated keypoints)"
        )
        return None, None, 0

    def estimate() -> FitStart:
        e = estimate_sequence(
            net, est_cfg, rig, dets, tri, InferenceSettings(est.batch_size, est.device, est.bf16), frames
        )
        return FitStart(e.params, e.joint_sigma, e.estimated)

    start, skipped = estimator_start(est_cfg.accepted, tri.keypoint_set, est.only, estimate)
    if start is not None:
        n = int(np.sum(start.estimated))
        log(
            f"fit: starting from the estimator {est.weights}"
            + ("" if est.only else ", which anchors the fit")
            + (f" (run on the {n}/{tri.n_frames} frames where its output has weight)" if n < tri.n_frames else "")
        )
        return start, skipped, n
    log(f"warning: {skipped}")  # the shipped weights, not asked for by name: say so and fit without them
    return start, skipped, 0
