"""The cache keys of ``mvcap run``'s stages, and the fingerprints of what a run reads that they cover.

Each stage's key covers its settings and the key of the stage before it, so a change anywhere redoes
everything downstream and nothing upstream (:func:`cache_keys`). A setting enters a key only when it is
not at its default (``units``, a ``--person`` of imported keypoints, ``fit.up``, the estimator's ``bf16``
and ``only``): a setting added after runs were made leaves their keys as they were, so they stay cached.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path

from mvcap.body.model import BodyModel
from mvcap.fit.refine import RefineConfig
from mvcap.io.rundir import RunDir, key_of
from mvcap.run.config import RunConfig
from mvcap.run.inputs import Inputs


def folder_sha256(folder: Path) -> str:
    """The sha256 of a folder's files, names (relative) and contents, in sorted order: the keypoint folder's fingerprint."""
    h = hashlib.sha256()
    for p in sorted(q for q in folder.rglob("*") if q.is_file()):
        h.update(str(p.relative_to(folder)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


@dataclass(frozen=True)
class Fingerprints:
    """The sha256 of what a run reads besides its settings: the inputs by role ("calibration", "video:CAM",
    "keypoints"), and, when the run reaches the fit, the body model, the pose prior and the estimator weights
    (None: not used)."""

    inputs: dict[str, str]
    body: str | None = None
    prior: str | None = None
    estimator: str | None = None


@dataclass(frozen=True)
class CacheKeys:
    """Every stage's cache key (:func:`cache_keys`); None for a stage the run cannot key (the fit and later
    when the run stops before the fit). ``people``: the key of everyone's detections (people.npz), which a
    new ``--person`` reuses; ``sync`` is ``detect``'s key for imported keypoints (they make the timeline)."""

    inputs: str
    sync: str
    people: str | None
    detect: str
    triangulate: str
    fit: str | None
    export: str | None
    report: str | None


def input_records(config: RunConfig, run: RunDir, inputs: Inputs) -> dict[str, dict]:
    """The inputs' records by role (calibration, video:CAM: path, size, mtime and sha256, as run.json's ``inputs``
    holds them, the hash reused while size and mtime are unchanged; keypoints: the folder's path and
    :func:`folder_sha256`)."""
    records = {"calibration": run.fingerprint("calibration", config.calib)}
    for cam, video in zip(inputs.rig.names, inputs.videos):
        records[f"video:{cam}"] = run.fingerprint(f"video:{cam}", video)
    if config.keypoints is not None:
        kp = Path(config.keypoints)
        records["keypoints"] = {"path": str(kp.resolve()), "sha256": folder_sha256(kp)}
    return records


def fingerprints(
    config: RunConfig, run: RunDir, records: dict[str, dict], body: BodyModel | None, weights: Path | None
) -> Fingerprints:
    """The inputs' sha256 (``records``: :func:`input_records`) and, when the run reaches the fit, the body
    model's (``body``, loaded), the pose prior's and the estimator weights' (``weights``: resolved; None: none)."""
    inputs = {k: v["sha256"] for k, v in records.items()}
    if not config.wants("fit"):
        return Fingerprints(inputs)
    prior = run.fingerprint("pose_prior", config.fit.pose_prior)["sha256"] if config.fit.pose_prior else None
    estimator = run.fingerprint("estimator", weights)["sha256"] if weights is not None else None
    return Fingerprints(inputs, body.data.sha256, prior, estimator)


def cache_keys(config: RunConfig, prints: Fingerprints, detect_key: str | None = None) -> CacheKeys:
    """The stages' cache keys from the config and the inputs' fingerprints (``detect_key``: the detect stage's
    key as given, for one person of a ``--person all`` run, whose detections are cut from everyone's). Each key
    covers its stage's settings and the key of the stage before it, so a change anywhere redoes everything
    downstream and nothing upstream; a setting at its default enters no key (the module docstring)."""
    parts = dict(prints.inputs)
    if config.units is not None:
        parts["units"] = config.units
    inputs = key_of(parts)
    people = None
    if config.keypoints is not None:  # imported 2D: the keypoints define the timeline
        parts = {"up": inputs, "fps": config.sync.fps, "set": config.keypoint_set, "map": config.mapping}
        if config.person != "auto":
            parts["person"] = config.person
        sync = detect = key_of(parts)
    else:
        sync = key_of({"up": inputs, "settings": asdict(config.sync)})
        people = key_of({"up": sync, "settings": asdict(config.detect)})
        detect = key_of({"up": people, "person": config.person})
    if detect_key is not None:
        detect = detect_key
    triangulate = key_of({"up": detect, "settings": asdict(config.triangulate)})
    if prints.body is None:
        return CacheKeys(inputs, sync, people, detect, triangulate, None, None, None)
    fit_key = key_of(_fit_parts(config, prints, triangulate))
    export = key_of({"up": fit_key, "exports": [e for e in config.exports if e != "npz"], "markers": config.markers})
    return CacheKeys(inputs, sync, people, detect, triangulate, fit_key, export, key_of({"up": fit_key}))


def _solver_parts(solver: RefineConfig) -> dict:
    """The fit's solver settings in its key: every field, less those added after runs were made while at their
    default (``calibration_trial_frames``, issue 29), so that those runs stay cached."""
    parts = asdict(solver)
    if parts["calibration_trial_frames"] == RefineConfig.calibration_trial_frames:
        del parts["calibration_trial_frames"]
    return parts


def _fit_parts(config: RunConfig, prints: Fingerprints, triangulate: str) -> dict:
    """What the fit's key covers: the triangulation's key, the body model, prior and estimator weights (sha256), and the fit's settings."""
    fit = config.fit
    parts = {
        "up": triangulate,
        "body": prints.body,
        "prior": prints.prior,
        "refine": fit.refine,
        "fit": _solver_parts(fit.solver),
        "filter": fit.filter,
    }
    if fit.up is not None:
        parts["up_axis"] = fit.up
    if prints.estimator is not None:
        parts["estimator"] = prints.estimator
        parts["estimator_gate"] = 1  # issue 32: the start and anchor gated by agreement (a fit made before is redone)
        if config.estimator.bf16:
            parts["estimator_bf16"] = True
        if config.estimator.only:
            parts["estimator_only"] = True
    return parts
