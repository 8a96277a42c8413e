"""The inputs of ``mvcap run``: loaded, matched to the cameras and checked once, before any stage writes.

:func:`validate_run` checks everything the run reads from disk (:func:`load_inputs`: the calibration, the
videos or keypoint folder; the body model, prior and estimator weights when the run reaches the fit);
:func:`check_same_trial` refuses a run folder of other inputs; :func:`record_inputs` is the inputs stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from mvcap.body.model import BodyModel
from mvcap.body.priors import load_pose_prior
from mvcap.calib.camera import Rig
from mvcap.calib.io import load_rig
from mvcap.calib.matching import check_image_size, match_videos
from mvcap.detect.importers import match_keypoint_entries
from mvcap.errors import MvcapInputError
from mvcap.io.rundir import RunDir
from mvcap.io.video import probe
from mvcap.run.config import RunConfig
from mvcap.sync.stage import camera_offsets

Log = Callable[[str], None]


@dataclass(frozen=True)
class Inputs:
    """The matched inputs of a run: the rig (cameras in order) and one video per camera (or none)."""

    rig: Rig
    videos: tuple[Path, ...]
    warnings: tuple[str, ...] = ()


def load_inputs(
    video_paths: list[str | Path],
    calib_path: str | Path,
    mapping: dict[str, str] | None = None,
    units: str | None = None,
    calib_checks: bool = True,
) -> Inputs:
    """Load the calibration, match videos to cameras and check image sizes.

    units, calib_checks: as for :func:`mvcap.calib.io.load_rig` (``--units``, ``--no-calib-checks``).
    Returns the rig restricted to, and ordered like, the matched cameras.
    Raises MvcapInputError for missing videos, unmatched videos/cameras or sizes that disagree.
    """
    missing = [str(v) for v in video_paths if not Path(v).is_file()]
    if missing:
        what = "video file not found" if len(missing) == 1 else f"{len(missing)} video files not found"
        raise MvcapInputError(f"{what}: {', '.join(missing)} (check the path; nothing was written)")
    rig = load_rig(calib_path, units=units, checks=calib_checks)
    if not video_paths:
        return Inputs(rig, (), tuple(rig.warnings()))
    matched = match_videos(rig, [Path(v) for v in video_paths], mapping or {})
    rig = rig.subset([name for name, _ in matched])
    warnings = list(rig.warnings())
    for name, path in matched:
        info = probe(path)
        msg = check_image_size(rig[name], info.size, path)
        if msg:
            warnings.append(msg)
    return Inputs(rig, tuple(Path(p) for _, p in matched), tuple(warnings))


@dataclass
class Validated:
    """What :func:`validate_run` checked and loaded: the matched inputs, the body model (None when the run
    stops before the fit), the estimator weights' path and the estimator loaded from them once (network in eval
    mode, its EstimatorConfig; None without ``--estimator``), which the fit then uses."""

    inputs: Inputs
    body: BodyModel | None = None
    weights: Path | None = None
    estimator: tuple | None = None


def validate_run(config: RunConfig) -> Validated:
    """Every check of what the run reads from disk, in one place, before any stage runs (the settings
    checked themselves when ``config`` was made).

    The calibration (loaded with ``units`` and its sanity checks), the videos (exist, match the cameras,
    frame sizes) or the keypoint folder (exists, its entries match the cameras), the cameras of
    ``--offset``, at least two cameras when the run triangulates, and, when the run reaches the fit, the
    body model (loaded: a missing or malicious file is refused here), the pose prior and the estimator
    weights. Nothing is written. Raises MvcapInputError.
    """
    if config.keypoints is not None and not Path(config.keypoints).is_dir():
        raise MvcapInputError(
            f"--keypoints {config.keypoints}: not a folder (expected one OpenPose JSON folder or CAM.npz per camera)"
        )
    inputs = load_inputs(list(config.videos), config.calib, config.mapping, config.units, config.calib_checks)
    camera_offsets(inputs.rig, config.sync.offsets)
    if config.keypoints is not None:
        match_keypoint_entries(config.keypoints, inputs.rig, config.mapping)
    if config.wants("triangulate") and len(inputs.rig) < 2:
        raise MvcapInputError(
            f"{config.calib}: the run has {len(inputs.rig)} camera ({', '.join(inputs.rig.names)}); at least two calibrated views "
            "are needed to triangulate a body (add the other cameras' videos, or stop earlier with 'mvcap detect')"
        )
    out = Validated(inputs)
    if config.wants("fit"):
        out.body = BodyModel.load(config.fit.body_model)
        if config.fit.pose_prior is not None:
            load_pose_prior(config.fit.pose_prior)
        if config.estimator.weights is not None:
            out.weights, out.estimator = _checked_weights(config.estimator.weights)
    return out


def _checked_weights(given: Path) -> tuple[Path, tuple]:
    """The estimator weights file ``given`` (``--estimator``; "default": the shipped one), resolved and loaded:
    (its path, (network, EstimatorConfig)). Raises MvcapInputError when there is no such file or it is not one."""
    # function-level: a run without the estimator loads none of it (tests/test_layers.py)
    from mvcap.estimator.inference import load_estimator
    from mvcap.estimator.weights import resolve_weights

    weights = resolve_weights(given)
    if not weights.is_file():
        raise MvcapInputError(f"{given}: no such estimator weights file (--estimator)")
    return weights, load_estimator(weights, mode="heatmaps")


def trial_print(config: RunConfig, records: dict[str, dict]) -> dict[str, str]:
    """What makes a trial (run.json's ``trial``): each input's sha256 by role (``records``:
    :func:`mvcap.run.keys.input_records`), and ``units`` when given."""
    trial = {k: v["sha256"] for k, v in records.items()}
    if config.units is not None:
        trial["units"] = config.units
    return trial


def check_same_trial(config: RunConfig, run: RunDir, records: dict[str, dict]) -> None:
    """Refuse to replace a run of other inputs (unless ``config.force``): its results would be lost.
    records: the inputs now (:func:`mvcap.run.keys.input_records`). Raises MvcapInputError naming what differs."""
    old = run.recorded_trial()
    if config.force or old is None:
        return
    new = trial_print(config, records)
    diff = []
    for role in sorted(set(old) | set(new)):
        if old.get(role) != new.get(role):
            what = role.replace("video:", "the video of camera ")
            diff.append(
                f"{what} {'differs' if role in old and role in new else ('is new' if role in new else 'is gone')}"
            )
    if diff:
        raise MvcapInputError(
            f"{run.path}: holds a run of other inputs ({'; '.join(diff)}); nothing was changed. "
            "Choose another -o for this trial, or pass --force to replace that run"
        )


def record_inputs(run: RunDir, config: RunConfig, inputs: Inputs, records: dict[str, dict], key: str, log: Log) -> None:
    """The inputs stage: run.json's trial (the keypoint folder's record among its inputs), calibration as loaded,
    settings and the inputs' warnings (logged), and the stage's record (the cameras; cache ``key``)."""
    run.record_trial(trial_print(config, records), records.get("keypoints"))
    run.record_calibration(inputs.rig.to_record())
    run.record_config(config.to_mapping())
    run.record_warnings(list(inputs.warnings))
    for w in inputs.warnings:
        log(f"warning: {w}")
    with run.running("inputs", key, []) as info:
        info["cameras"] = inputs.rig.names
