"""The sections of a run's settings that :mod:`mvcap.run` states: :class:`SyncSettings`, :class:`FitSettings`
and :class:`EstimatorSettings` (the detect and triangulate sections are their stages' own
:class:`~mvcap.detect.stage.DetectConfig` and :class:`~mvcap.geometry.triangulation.TriangulationConfig`), and
the reader of a ``--config`` file's ``fit`` section (:func:`read_fit_section`).

:class:`mvcap.run.config.RunConfig` holds one of each. The class defaults here are the only statement of these
defaults; each section checks itself when it is made, so a bad value raises MvcapInputError naming the flag
and the config field. The command-line side of each setting is the :class:`~mvcap.run.flags.Flag` in its
field metadata.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Literal, get_type_hints

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.export.axes import normalize_up_axis
from mvcap.fit.filters import FILTERS
from mvcap.fit.refine import RefineConfig
from mvcap.io.config import section, short_names
from mvcap.run.flags import COMMANDS, Flag, check_choice
from mvcap.run.flags import setting as _setting


@dataclass(frozen=True)
class SyncSettings:
    """The sync stage's part of a run. offsets: CAM -> seconds, overriding the calibration's time offsets
    (``--offset``); fps: output frame rate (None: the slowest camera's, or the keypoint files' times; ``--fps``)."""

    offsets: dict[str, float] = _setting(
        factory=dict, flag=Flag(shared="offset", commands=COMMANDS, parse="assignments:float")
    )
    fps: float | None = _setting(None, flag=Flag(shared="fps", commands=COMMANDS))

    def __post_init__(self) -> None:
        fps = self.fps
        if fps is not None and (
            isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (np.isfinite(fps) and fps > 0)
        ):
            raise MvcapInputError(
                f"--fps {fps:g} (sync.fps): expected a positive frame rate (leave --fps out for the default: the slowest camera's rate, "
                "or the keypoint NPZ's times)"
                if isinstance(fps, (int, float))
                else f"sync.fps = {str(fps)[:60]}: expected a positive frame rate or null"
            )
        if not isinstance(self.offsets, dict):
            raise MvcapInputError(
                f"sync.offsets = {str(self.offsets)[:60]}: expected a mapping of camera names to seconds"
            )
        for cam, s in self.offsets.items():
            if isinstance(s, bool) or not isinstance(s, (int, float)) or not np.isfinite(s):
                raise MvcapInputError(
                    f"--offset {str(cam)[:40]}={str(s)[:40]} (sync.offsets): expected a finite number of seconds"
                )


@dataclass(frozen=True)
class EstimatorSettings:
    """The learned estimator's part of a run. weights: its weights file (``mvcap train``; "default", the
    default: the shipped ones), whose estimate starts the fit and anchors it where the 2D evidence is
    weak (:mod:`mvcap.fit.anchor`); None (``--estimator none``): the body placed on the triangulated
    keypoints and no anchor; batch_size
    frames per forward pass on ``device`` ("cpu" or "cuda"), under bfloat16 autocast when ``bf16``;
    only: report the estimate as it is (no fitting)."""

    weights: Path | None = _setting(Path("default"), flag=Flag(shared="estimator", none="none"))
    batch_size: int = _setting(16, flag=Flag(shared="batch_size"))
    device: str = _setting("cpu", flag=Flag(shared="device"))
    bf16: bool = _setting(
        False,
        flag=Flag("Run the estimator's CNNs under bfloat16 autocast (same accuracy, see bench/RESULTS.md).", "--bf16"),
    )
    only: bool = _setting(
        False,
        flag=Flag(
            "Report the estimator's output as the result, without fitting: the fast path, and the way to judge the estimator on your data.",
            "--estimator-only",
        ),
    )

    def __post_init__(self) -> None:
        weights = self.weights
        if weights is not None and (not isinstance(weights, Path) or str(weights).strip().lower() == "none"):
            object.__setattr__(self, "weights", None if str(weights).strip().lower() == "none" else Path(weights))
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise MvcapInputError(
                f"--batch-size {self.batch_size} (estimator.batch_size): expected a whole number of frames, at least 1"
            )


@dataclass(frozen=True)
class FitSettings:
    """The fit stage's part of a run. refine: the multi-view reprojection stage (``--refine/--no-refine``;
    off: the body fitted to the triangulated keypoints only); filter: temporal filter of the fitted body
    (:data:`mvcap.fit.filters.FILTERS`, ``--filter``); up: the world's up axis ("+z", "-y", ...; ``--up``),
    None: found from the data; body_model: SMPL-format model file (None: $MVCAP_BODY_MODEL, else the
    embedded one); pose_prior: SMPLify GMM prior (None: the built-in joint limits); solver: the weights
    and optimiser settings (:class:`mvcap.fit.refine.RefineConfig`; a ``--config`` file lists its keys in
    the ``fit`` section beside these)."""

    refine: bool = _setting(True, flag=Flag(shared="refine"))
    filter: Literal[FILTERS] = _setting("none", flag=Flag(shared="fit_filter"))
    up: str | None = _setting(
        None,
        flag=Flag(
            "The world's up axis (+x, -x, +y, -y, +z, -z); auto: found from the cameras, the person and the floor (run.json records the evidence).",
            "--up",
            none="auto",
        ),
    )
    body_model: Path | None = _setting(None, flag=Flag(shared="body_model"))
    pose_prior: Path | None = _setting(
        None, flag=Flag("SMPLify GMM pose prior (gmm_08.pkl); default: built-in joint limits.", "--pose-prior")
    )
    solver: RefineConfig = _setting(
        RefineConfig(),
        flags={
            "calibrate_keypoints": Flag(
                "Estimate per-keypoint offsets and segment scales of this detector on this subject (kept when they explain the 3D markedly better).",
                "--keypoint-calibration/--no-keypoint-calibration",
            )
        },
    )

    def __post_init__(self) -> None:
        check_choice(self.filter, get_type_hints(FitSettings)["filter"], "--filter", "fit.filter")
        if self.up is not None:
            try:
                known = normalize_up_axis(self.up) != "unknown"
            except MvcapInputError:
                known = False
            if not known:
                raise MvcapInputError(
                    f"--up {str(self.up)[:60]} (fit.up): expected +x, -x, +y, -y, +z or -z (or auto to find it from the data)"
                )
        for name in ("body_model", "pose_prior"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Path):
                object.__setattr__(self, name, Path(value))


#: the ``fit`` section of a ``--config`` file: FitSettings' own keys, then RefineConfig's (``solver``)
FIT_OWN_KEYS = tuple(f.name for f in fields(FitSettings) if f.name != "solver")


def read_fit_section(data, where: str) -> FitSettings:
    """The ``fit`` section of a config file (``data``, from the file at ``where``): FitSettings' keys and
    RefineConfig's side by side; an unknown key, or a bad value, names ``where`` and the key."""
    if not isinstance(data, dict):
        raise MvcapInputError(
            f"{where}: expected a mapping of keys to values (indented 'KEY: VALUE' lines, or {{KEY: VALUE}}), got {type(data).__name__}"
        )
    solver_keys = {f.name for f in fields(RefineConfig)}
    unknown = sorted(set(data) - solver_keys - set(FIT_OWN_KEYS), key=str)
    if unknown:
        raise MvcapInputError(
            f"{where}: unknown key(s) {short_names(unknown)} (expected some of: {', '.join(sorted({*solver_keys, *FIT_OWN_KEYS}))})"
        )
    own = {k: v for k, v in data.items() if k in FIT_OWN_KEYS}
    if own.get("up") == "auto":
        own["up"] = None
    solver = section(RefineConfig, {k: v for k, v in data.items() if k in solver_keys}, where)
    return section(FitSettings, own, where, build=lambda values: FitSettings(**values, solver=solver))
