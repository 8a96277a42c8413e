"""The settings of ``mvcap run``: one frozen section per stage and :class:`RunConfig`, which holds them.

The class defaults here and in the sections are the only statement of the defaults; each section checks
itself when it is made, so a bad value raises MvcapInputError naming the flag and the config field.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Literal, get_type_hints

import numpy as np

from mvcap.detect.stage import DetectConfig
from mvcap.errors import MvcapInputError
from mvcap.export.registry import DEFAULT_EXPORTS, EXPORTS
from mvcap.fit.filters import FILTERS
from mvcap.fit.refine import RefineConfig
from mvcap.geometry.triangulation import TriangulationConfig
from mvcap.calib.formats._common import UNITS
from mvcap.io.rundir import PERSON_ALL, STAGES, is_person_choice
from mvcap.run.flags import COMMANDS, Flag, check_choice, table_of
from mvcap.run.flags import setting as _setting

#: the fields of :class:`RunConfig` that say what one invocation does rather than how: a ``--config`` file
#: holds neither, and run.json's ``config`` record neither
ACTIONS = ("force", "until")
_ALL = COMMANDS
_RUN_BATCH = ("run", "batch")


@dataclass(frozen=True)
class SyncSettings:
    """The sync stage's part of a run. offsets: CAM -> seconds, overriding the calibration's time offsets
    (``--offset``); fps: output frame rate (None: the slowest camera's, or the keypoint files' times; ``--fps``)."""

    offsets: dict[str, float] = _setting(
        factory=dict, flag=Flag(shared="offset", commands=_ALL, parse="assignments:float")
    )
    fps: float | None = _setting(None, flag=Flag(shared="fps", commands=_ALL))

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
            from mvcap.export.axes import normalize_up_axis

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
_FIT_OWN_KEYS = tuple(f.name for f in fields(FitSettings) if f.name != "solver")


@dataclass(frozen=True)
class RunConfig:
    """Everything ``mvcap run`` needs, one frozen section per stage; each section checks itself when it is
    made (a bad value raises MvcapInputError naming the flag and the config field), and the class
    defaults here and in the sections are the only statement of the defaults. Paths as given.

    calib: the calibration file; out: the run directory.
    videos: one per camera (may be empty when ``keypoints`` is given).
    mapping: camera name -> video or keypoint folder (``--map``).
    keypoints: folder of precomputed 2D keypoints (``--keypoints``), or None to detect.
    keypoint_set: the set of imported keypoints (None: recognised from the data).
    units: the calibration's length unit, overriding the file's ("m", "cm", "mm"; ``--units``).
    calib_checks: refuse an implausible calibration (:mod:`mvcap.calib.sanity`; ``--no-calib-checks``).
    person: who is reconstructed when several people are in view: "auto" (the subject, see
      :data:`mvcap.geometry.association.PERSON_RULE`), a person's id as run.json lists them, or "all"
      (everyone, each into a run folder of its own, OUT/people/ID/; :func:`mvcap.run.people.run_people`).
    sync, detect, triangulate, fit, estimator: the stages' settings (:class:`SyncSettings`,
      :class:`mvcap.detect.stage.DetectConfig`, :class:`mvcap.geometry.triangulation.TriangulationConfig`,
      :class:`FitSettings`, :class:`EstimatorSettings`; weights None: no estimator).
    exports: the files written besides smpl.npz (:data:`mvcap.export.registry.EXPORTS`).
    force: redo every stage, and replace a run of other inputs in ``out``.
    until: the last stage to run (None: all).
    """

    calib: Path = _setting(flag=Flag(shared="calib", commands=("run", "detect")))
    out: Path  # each command's own -o (a run folder; a batch's study folder), no Flag
    videos: tuple[Path, ...] = ()  # each command's arguments, no Flag
    mapping: dict[str, str] = _setting(factory=dict, flag=Flag(shared="mapping", commands=_ALL, parse="assignments"))
    keypoints: Path | None = _setting(None, flag=Flag(shared="keypoints", commands=("run",)))
    keypoint_set: str | None = _setting(None, flag=Flag(shared="keypoint_set"))
    units: str | None = _setting(None, flag=Flag(shared="units", commands=_ALL))  # str, as every command's --units
    calib_checks: bool = _setting(True, flag=Flag(shared="calib_checks", commands=_ALL))
    person: str = _setting("auto", flag=Flag(shared="person", commands=_ALL))
    sync: SyncSettings = SyncSettings()
    detect: DetectConfig = _setting(
        DetectConfig(),
        flags={
            "tracking": Flag(shared="tracking", commands=_ALL),
            "num_threads": Flag(shared="threads", commands=_ALL),
            "max_people": Flag(shared="max_people", commands=_ALL),
        },
    )
    triangulate: TriangulationConfig = TriangulationConfig()
    fit: FitSettings = FitSettings()
    estimator: EstimatorSettings = EstimatorSettings()
    exports: tuple[str, ...] = _setting(DEFAULT_EXPORTS, flag=Flag(shared="export", parse="csv"))
    force: bool = _setting(
        False,
        flag=Flag(
            "Redo every stage even if its inputs are unchanged, and replace a run of other inputs in OUT.",
            "--force",
            commands=("run", "detect"),
        ),
    )
    until: Literal[STAGES] | None = _setting(
        None, flag=Flag("Stop after this stage (default: all).", "--until", commands=("run",))
    )

    def __post_init__(self) -> None:
        if self.calib is None:
            raise MvcapInputError("no calibration (give --calib FILE, or 'calib: FILE' in the --config file)")
        for name in ("calib", "out", "keypoints"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Path):
                object.__setattr__(self, name, Path(value))
        object.__setattr__(self, "videos", tuple(Path(v) for v in self.videos))
        object.__setattr__(self, "exports", tuple(self.exports))
        object.__setattr__(self, "person", str(self.person).strip().lower())
        if isinstance(self.units, str):
            object.__setattr__(self, "units", self.units.strip().lower())
        hints = get_type_hints(RunConfig)
        check_choice(self.until, hints["until"], "--until", "until")
        if self.units is not None and self.units not in UNITS:
            raise MvcapInputError(
                f"--units {self.units[:20]} (units): unknown unit (expected one of {', '.join(UNITS)})"
            )
        if not is_person_choice(self.person):
            raise MvcapInputError(
                f"--person {self.person[:60]} (person): expected auto, all or a person's id (a whole number, as run.json's detect stage lists the people)"
            )
        if self.person == PERSON_ALL and self.keypoints is None and self.detect.max_people < 2:
            raise MvcapInputError(
                "--person all reconstructs everyone in view: it needs --max-people 2 or more (--max-people 1 tracks one person per view)"
            )
        unknown = sorted(set(self.exports) - set(EXPORTS))
        if unknown:
            raise MvcapInputError(
                f"--export {','.join(unknown)[:60]} (exports): unknown format (expected a comma-separated list of {', '.join(EXPORTS)})"
            )
        est = self.estimator
        if est.only and est.weights is None:
            raise MvcapInputError(
                "--estimator-only (estimator.only) reports the estimator's output: it cannot go with --estimator none"
            )
        if not self.videos and self.keypoints is None:
            raise MvcapInputError("no videos given (expected one video per camera, or --keypoints DIR with --fps)")

    def wants(self, stage: str) -> bool:
        """True when the run reaches ``stage`` (one of :data:`mvcap.io.rundir.STAGES`)."""
        return self.until is None or STAGES.index(stage) <= STAGES.index(self.until)

    def to_mapping(self) -> dict:
        """The resolved config as plain JSON/YAML values, in the layout of a ``--config`` file
        (:meth:`from_mapping` reads it back); run.json records it as ``config``."""
        path = lambda p: str(p) if p is not None else None  # noqa: E731
        fit = self.fit
        return {
            "calib": path(self.calib),
            "out": path(self.out),
            "videos": [str(v) for v in self.videos],
            "keypoints": path(self.keypoints),
            "keypoint_set": self.keypoint_set,
            "mapping": dict(self.mapping),
            "units": self.units,
            "calib_checks": self.calib_checks,
            "person": self.person,
            "sync": {"offsets": dict(self.sync.offsets), "fps": self.sync.fps},
            "detect": asdict(self.detect),
            "triangulate": asdict(self.triangulate),
            "fit": {
                "refine": fit.refine,
                "filter": fit.filter,
                "up": fit.up or "auto",
                "body_model": path(fit.body_model),
                "pose_prior": path(fit.pose_prior),
                **asdict(fit.solver),
            },
            "estimator": {**asdict(self.estimator), "weights": path(self.estimator.weights)},
            "exports": list(self.exports),
        }

    @classmethod
    def from_mapping(cls, data: dict, source: str = "<config>") -> "RunConfig":
        """A RunConfig from a ``--config`` mapping (every key optional except ``calib``; defaults are this
        class's and its sections'); an unknown section or key, or a bad value, names the file, section and key.
        Paths are taken as written (relative ones from the working directory)."""
        from mvcap.io.config import check_sections, coerce, field_types, section

        nested = _SECTIONS
        top = {f.name: f for f in fields(cls) if f.name not in (*nested, "fit", *ACTIONS)}
        check_sections(data, (*top, *nested, "fit"), source)
        hints = field_types(cls)
        values: dict = {k: coerce(top[k], v, source, hints.get(k)) for k, v in data.items() if k in top}
        if values.get("calib") is None:
            raise MvcapInputError(f"{source}: no calibration (give 'calib: FILE' in the file or --calib)")
        if values.get("out") is None:
            raise MvcapInputError(f"{source}: no run folder (give 'out: FOLDER' in the file or -o)")
        for name, kind in nested.items():
            values[name] = section(kind, data.get(name) or {}, f"{source}, section '{name}'")
        values["fit"] = _fit_section(data.get("fit") or {}, f"{source}, section 'fit'")
        try:
            return cls(**values)
        except MvcapInputError as e:
            raise MvcapInputError(f"{source}: {e}") from None


def flag_table() -> list[dict]:
    """:func:`mvcap.run.flags.table_of` :class:`RunConfig`: every setting that ``mvcap run``, ``detect`` or ``batch``
    takes as an option."""
    return table_of(RunConfig)


#: the sections of a ``--config`` file (and of ``SECTION.KEY=VALUE`` overrides) and the dataclass that reads each
_SECTIONS = {
    "sync": SyncSettings,
    "detect": DetectConfig,
    "triangulate": TriangulationConfig,
    "estimator": EstimatorSettings,
}


def config_keys() -> dict[str, tuple[str, ...]]:
    """{section: its keys} of a ``--config`` file (``fit``: FitSettings' own keys and RefineConfig's)."""
    keys = {name: tuple(f.name for f in fields(cls)) for name, cls in _SECTIONS.items()}
    keys["fit"] = (*_FIT_OWN_KEYS, *(f.name for f in fields(RefineConfig)))
    return keys


def _fit_section(data, where: str) -> FitSettings:
    """The ``fit`` section of a config file: FitSettings' keys and RefineConfig's side by side."""
    from mvcap.io.config import section, short_names

    if not isinstance(data, dict):
        raise MvcapInputError(
            f"{where}: expected a mapping of keys to values (indented 'KEY: VALUE' lines, or {{KEY: VALUE}}), got {type(data).__name__}"
        )
    solver_keys = {f.name for f in fields(RefineConfig)}
    unknown = sorted(set(data) - solver_keys - set(_FIT_OWN_KEYS), key=str)
    if unknown:
        raise MvcapInputError(
            f"{where}: unknown key(s) {short_names(unknown)} (expected some of: {', '.join(sorted({*solver_keys, *_FIT_OWN_KEYS}))})"
        )
    own = {k: v for k, v in data.items() if k in _FIT_OWN_KEYS}
    if own.get("up") == "auto":
        own["up"] = None
    solver = section(RefineConfig, {k: v for k, v in data.items() if k in solver_keys}, where)
    return section(FitSettings, own, where, build=lambda values: FitSettings(**values, solver=solver))
