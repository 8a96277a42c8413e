"""The settings of ``mvcap run``: :class:`RunConfig`, which holds one frozen section per stage, and the layout of
a ``--config`` file (:meth:`RunConfig.from_mapping`, :meth:`RunConfig.to_mapping`, :func:`config_keys`).

The sections are :mod:`mvcap.run.sections`' (sync, fit, estimator) and the stages' own (detect, triangulate).
The class defaults here and in the sections are the only statement of the defaults; each section checks
itself when it is made, so a bad value raises MvcapInputError naming the flag and the config field.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Literal, get_type_hints

from mvcap.calib.formats._common import UNITS
from mvcap.detect.stage import DetectConfig
from mvcap.errors import MvcapInputError
from mvcap.export.registry import DEFAULT_EXPORTS, DEFAULT_MARKERS, EXPORTS, MARKER_SETS
from mvcap.fit.refine import RefineConfig
from mvcap.geometry.triangulation import TriangulationConfig
from mvcap.io.config import check_sections, coerce, field_types, section
from mvcap.io.rundir import PERSON_ALL, STAGES, is_person_choice
from mvcap.run.flags import COMMANDS, Flag, check_choice, table_of
from mvcap.run.flags import setting as _setting
from mvcap.run.sections import FIT_OWN_KEYS, EstimatorSettings, FitSettings, SyncSettings, read_fit_section

#: the fields of :class:`RunConfig` that say what one invocation does rather than how: a ``--config`` file
#: holds neither, and run.json's ``config`` record neither
ACTIONS = ("force", "until")
_ALL = COMMANDS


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
    markers: the marker sets of the trc and c3d exports (:data:`mvcap.export.registry.MARKER_SETS`): "anatomical"
      (anatomical.trc/.c3d: the anatomical markers on the body's surface, :mod:`mvcap.body.anatomical`), "keypoints"
      (keypoints.trc/.c3d) or "both" (each in its own file).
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
    markers: str = _setting(
        DEFAULT_MARKERS,
        flag=Flag(
            "Marker sets of the trc and c3d exports: anatomical (anatomical.trc/.c3d: OpenSim's LSTM markers on the body's "
            "surface), keypoints (keypoints.trc/.c3d) or both, each in its own file.",
            "--markers",
        ),
    )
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
        if self.markers not in MARKER_SETS:
            raise MvcapInputError(
                f"--markers {str(self.markers)[:40]} (markers): expected one of {', '.join(MARKER_SETS)}"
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
            "markers": self.markers,
        }

    @classmethod
    def from_mapping(cls, data: dict, source: str = "<config>") -> "RunConfig":
        """A RunConfig from a ``--config`` mapping (every key optional except ``calib``; defaults are this
        class's and its sections'); an unknown section or key, or a bad value, names the file, section and key.
        Paths are taken as written (relative ones from the working directory)."""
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
        values["fit"] = read_fit_section(data.get("fit") or {}, f"{source}, section 'fit'")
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
    keys["fit"] = (*FIT_OWN_KEYS, *(f.name for f in fields(RefineConfig)))
    return keys
