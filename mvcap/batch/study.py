"""Finding the trials of a study: Pose2Sim's session layout, or a CSV manifest.

Pose2Sim's layout (its ``Demo_Batch``)::

    SESSION/calibration/Calib.qca.txt          one calibration for the session (any format mvcap reads)
    SESSION/Trial_1/videos/cam01.mp4 ...        a trial: its videos ...
    SESSION/P01/Trial_2/pose/cam01_json/ ...    ... or OpenPose JSON per camera; participants optional in between

A trial takes the calibration of its nearest folder that has a ``calibration/`` folder (its own,
its participant's or the session's): its one calibration file, the ``Calib*`` one among several,
or EasyMocap's intri.yml (with extri.yml).

A CSV manifest has one row per trial; paths are relative to the manifest's folder::

    trial,videos,calib,fps,export
    P01_walk,P01/walk/*.mp4,rig.yaml,,
    P01_squat,,rig.yaml,50,"npz,trc"      <- with a keypoints column: keypoints=P01/squat/pose

Columns: ``trial`` (the id, also the run folder's name) and ``calib`` are required; ``videos``
(a glob; several separated by ``;``) or ``keypoints`` (a folder of OpenPose JSON or CAM.npz per
camera); optional per-trial overrides of ``mvcap run``: ``fps``, ``export``, ``keypoint_set``, ``person``
(``auto``, ``all`` or an id, as ``mvcap run --person``), and any setting of the run config as a ``SECTION.KEY``
column (``fit.iterations``: the cell parsed as YAML; an empty cell keeps the batch's).
"""

from __future__ import annotations

import csv
import glob
import re
from dataclasses import dataclass
from pathlib import Path

from mvcap.batch.summary import SUMMARY_FILES
from mvcap.errors import MvcapInputError
from mvcap.io.config import apply_overrides
from mvcap.run.config import config_keys

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v")
CALIB_SUFFIXES = (".toml", ".txt", ".yaml", ".yml", ".json")
MANIFEST_COLUMNS = ("trial", "videos", "keypoints", "calib", "fps", "export", "keypoint_set", "person")
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


@dataclass(frozen=True)
class Trial:
    """One trial of a study. Paths are absolute.

    id: the trial's name, also its run folder ``OUT/<id>/``.
    videos: one video per camera (empty with ``keypoints``).
    keypoints: a folder of precomputed 2D keypoints, or None to detect.
    calib: the calibration file (or EasyMocap folder).
    fps, exports, keypoint_set, person: per-trial overrides of ``mvcap run``'s ``--fps``, ``--export``,
      ``--keypoint-set`` and ``--person`` (None: the batch's setting), as the cells read; they are checked
      where every run's settings are, when the trial's RunConfig is made (:func:`mvcap.batch.trial.trial_config`):
      fps is a number, or the cell's text when it is none.
    overrides: (SECTION.KEY, cell) of the manifest's setting columns (``fit.iterations``) that the row fills, the cells
      parsed as YAML as ``SECTION.KEY=VALUE`` overrides are.
    source: where the trial was found (a folder, or ``manifest.csv:LINE``), for messages.
    """

    id: str
    calib: Path
    videos: tuple[Path, ...] = ()
    keypoints: Path | None = None
    fps: float | str | None = None
    exports: tuple[str, ...] | None = None
    keypoint_set: str | None = None
    person: str | None = None
    overrides: tuple[tuple[str, str], ...] = ()
    source: str = ""

    def settings(self) -> dict:
        """The trial's own settings (its manifest cells) in a ``--config`` file's layout, to go over the batch's;
        its inputs too (calib, videos, keypoints), which replace any a batch's ``--config`` file names."""
        own: dict = {
            "calib": str(self.calib),
            "videos": [str(v) for v in self.videos],
            "keypoints": str(self.keypoints) if self.keypoints else None,
        }
        if self.fps is not None:
            own["sync"] = {"fps": self.fps}
        for key, value in (
            ("exports", list(self.exports) if self.exports else None),
            ("keypoint_set", self.keypoint_set),
            ("person", self.person),
        ):
            if value is not None:
                own[key] = value
        try:
            return apply_overrides(
                own, [f"{c}={v}" for c, v in self.overrides], config_keys(), "fit.iterations=50", check_keys=True
            )
        except MvcapInputError as e:
            raise MvcapInputError(f"{self.source}: {e}") from None

    def input_paths(self) -> list[Path]:
        """Every input path of the trial (for the shared-filesystem check)."""
        return [self.calib, *self.videos] + ([self.keypoints] if self.keypoints is not None else [])


def find_trials(study: str | Path, exclude: Path | None = None) -> list[Trial]:
    """The trials of ``study``: a session folder (Pose2Sim's layout) or a ``.csv`` manifest.

    exclude: a folder not to look into (the batch's own output, when it lies inside the session).
    Raises MvcapInputError naming the folder, the manifest line or the field at fault.
    """
    p = Path(study).expanduser()
    if not p.exists():
        raise MvcapInputError(
            f"{p}: no such study (expected a session folder with calibration/ and trial folders, or a .csv manifest)"
        )
    trials = read_manifest(p) if p.is_file() else find_session_trials(p, exclude)
    seen: dict[str, str] = {}
    for t in trials:
        if t.id.lower() in SUMMARY_FILES:  # lower: a case-insensitive filesystem (macOS, Windows) holds one of the two
            raise MvcapInputError(
                f"{t.source}: trial {t.id!r}: the batch writes its own {t.id.lower()} into the output folder, where this trial's run "
                "folder would go; rename the trial"
            )
        if t.id in seen:
            raise MvcapInputError(
                f"trial id {t.id!r} appears twice ({seen[t.id]} and {t.source}); each trial needs its own id (its run folder's name)"
            )
        seen[t.id] = t.source
    if not trials:
        raise MvcapInputError(
            f"{p}: no trials found (expected trial folders holding videos/ or pose/ beside a calibration/ folder, "
            "or manifest rows)"
        )
    return trials


# --- Pose2Sim's session layout ---------------------------------------------------------------
def find_session_trials(session: Path, exclude: Path | None = None) -> list[Trial]:
    """Trials under a session folder: folders holding ``videos/`` (video files) or ``pose/``, one or two levels down."""
    session = session.resolve()
    skip = exclude.resolve() if exclude is not None else None
    trials = []
    for folder in _candidate_folders(session, skip):
        videos = _videos_in(folder / "videos")
        pose = folder / "pose"
        if not videos and not pose.is_dir():
            continue
        rel = folder.relative_to(session)
        calib = _calibration_for(folder, session)
        trials.append(
            Trial(
                id="_".join(rel.parts),
                calib=calib,
                videos=tuple(videos),
                keypoints=None if videos else pose,
                source=str(folder),
            )
        )
    return trials


def _candidate_folders(session: Path, skip: Path | None) -> list[Path]:
    def children(p: Path) -> list[Path]:
        return sorted(
            c
            for c in p.iterdir()
            if c.is_dir()
            and not c.name.startswith(".")
            and c.name not in ("calibration", "videos", "pose")
            and c != skip
        )

    out = []
    for child in children(session):
        out.append(child)
        out.extend(children(child))  # participant/trial
    return out


def _videos_in(folder: Path) -> list[Path]:
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES)


def _calibration_for(trial: Path, session: Path) -> Path:
    """The calibration file of the nearest ``calibration/`` folder from the trial up to the session."""
    for folder in [trial, *trial.parents]:
        cal = folder / "calibration"
        if cal.is_dir():
            return _calibration_file(cal)
        if folder == session:
            break
    raise MvcapInputError(
        f"{trial}: no calibration/ folder in it or above it up to {session} (Pose2Sim's layout puts one in the session folder)"
    )


def _calibration_file(folder: Path) -> Path:
    if (folder / "intri.yml").is_file():  # EasyMocap: intri.yml with extri.yml beside it
        return folder / "intri.yml"
    files = sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and p.name.lower().endswith(CALIB_SUFFIXES) and not p.name.startswith(".")
    )
    if len(files) > 1:  # Pose2Sim writes Calib*.toml beside its inputs
        calib = [p for p in files if p.name.lower().startswith("calib")]
        files = calib if len(calib) == 1 else files
    if len(files) != 1:
        found = ", ".join(p.name for p in files) or "no calibration file"
        raise MvcapInputError(
            f"{folder}: expected one calibration file (found {found}); keep one, or list the trials in a CSV manifest"
        )
    return files[0]


# --- CSV manifest ----------------------------------------------------------------------------
def read_manifest(path: Path) -> list[Trial]:
    """Trials from a CSV manifest (see the module docstring); paths relative to its folder.

    Blank lines and lines starting with ``#`` are skipped; messages give the file's own line numbers.
    A row with more cells than the header is refused (an unquoted ``npz,trc`` would lose cells);
    missing trailing cells are empty.
    """
    base = path.resolve().parent
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise MvcapInputError(
            f"{path}: cannot read the manifest ({e}); expected a CSV file in UTF-8 (save it as 'CSV UTF-8')"
        ) from None
    kept = [
        (n, ln) for n, ln in enumerate(text.splitlines(), start=1) if ln.strip() and not ln.lstrip().startswith("#")
    ]
    # strict: a quote left open is an error, not a cell that swallows the rest; skipinitialspace: ', "npz,trc"' is quoted too
    reader = csv.reader((ln for _, ln in kept), strict=True, skipinitialspace=True)
    try:
        rows = []
        consumed = 0
        for cells in reader:
            rows.append((kept[consumed][0], cells))  # a quoted cell may span lines: the row's first line
            consumed = reader.line_num
    except csv.Error as e:
        raise MvcapInputError(
            f"{path}:{kept[consumed][0]}: not a CSV row ({e}); check the quotes of this line"
        ) from None
    if not rows:
        raise MvcapInputError(
            f"{path}: empty manifest (expected a header line such as 'trial,videos,calib' and one row per trial)"
        )
    header_line, header = rows[0]
    columns = [c.strip() for c in header]
    unknown = [c for c in columns if c not in MANIFEST_COLUMNS and not _is_setting(c)]
    if unknown:
        named = ", ".join(repr(_shown(c)) for c in unknown[:5]) + (" ..." if len(unknown) > 5 else "")
        raise MvcapInputError(
            f"{path}:{header_line}: unknown column(s) {named} in the header (expected some of {', '.join(MANIFEST_COLUMNS)}, "
            "or a setting of the run config as SECTION.KEY, e.g. fit.iterations)"
            + ("; an empty name comes from a trailing comma or two commas in a row" if "" in unknown else "")
            + (
                "; the header looks separated by ';' or tabs: mvcap reads comma-separated manifests (save as 'CSV (comma delimited)')"
                if any(";" in c or "\t" in c for c in unknown)
                else ""
            )
        )
    twice = sorted({c for c in columns if columns.count(c) > 1})
    if twice:
        raise MvcapInputError(
            f"{path}:{header_line}: column(s) {', '.join(twice)} appear twice in the header; keep one of each"
        )
    for need in ("trial", "calib"):
        if need not in columns:
            raise MvcapInputError(
                f"{path}:{header_line}: no '{need}' column (the header needs trial, calib and videos or keypoints)"
            )
    trials = []
    for n, cells in rows[1:]:
        where = f"{path}:{n}"
        if len(cells) > len(columns):
            extra = ",".join(_shown(c, 20) for c in cells[len(columns) :][:3])
            raise MvcapInputError(
                f"{where}: {len(cells)} cells where the header has {len(columns)} ({', '.join(columns)}); the cells past "
                f"'{columns[-1]}' ({_shown(extra)}) would be lost. Quote a cell that holds commas, "
                "e.g. \"npz,trc,c3d\" for export (videos take several globs separated by ';')"
            )
        row = {c: v.strip() for c, v in zip(columns, cells)}
        trials.append(_manifest_trial(row, base, where))
    return trials


def _is_setting(column: str) -> bool:
    """A manifest column that is a setting of the run config, ``SECTION.KEY`` (``fit.iterations``)."""
    section, dot, key = column.partition(".")
    return bool(dot) and key in config_keys().get(section, ())


def _shown(text: str, limit: int = 60) -> str:
    """``text`` for a message: at most ``limit`` characters (a cell can be anything)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _manifest_trial(row: dict[str, str], base: Path, where: str) -> Trial:
    tid = row.get("trial", "")
    if not _ID.match(tid):
        raise MvcapInputError(
            f"{where}: trial {_shown(tid)!r}: expected an id of letters, digits, '.', '_' or '-' starting with a letter or digit (it names the run folder)"
        )
    if not row.get("calib"):
        raise MvcapInputError(
            f"{where}: calib is empty; give the trial's calibration file (relative paths are from the manifest's folder)"
        )
    calib = _path(row["calib"], base)
    if not calib.exists():
        raise MvcapInputError(
            f"{where}: calib {_shown(row['calib'])!r}: no such file (relative paths are from the manifest's folder {base})"
        )
    videos: list[Path] = []
    for pattern in filter(None, (s.strip() for s in row.get("videos", "").split(";"))):
        hits = sorted(Path(h) for h in glob.glob(str(_path(pattern, base))) if Path(h).is_file())
        if not hits:
            raise MvcapInputError(
                f"{where}: videos {_shown(pattern)!r} matches no file (relative paths are from the manifest's folder {base})"
            )
        videos.extend(hits)
    keypoints = None
    if row.get("keypoints"):
        keypoints = _path(row["keypoints"], base)
        if not keypoints.is_dir():
            raise MvcapInputError(
                f"{where}: keypoints {_shown(row['keypoints'])!r}: not a folder (expected a folder of OpenPose JSON or CAM.npz per camera, "
                f"relative to the manifest's folder {base})"
            )
    if not videos and keypoints is None:
        raise MvcapInputError(
            f"{where}: trial {tid!r} has neither videos nor keypoints; fill its videos (a glob) or keypoints (a folder) cell"
        )
    fps = _number(row["fps"]) if row.get("fps") else None
    exports = split_exports(row["export"]) if row.get("export") else None
    person = (row.get("person") or "").strip().lower() or None
    overrides = tuple((c, v) for c, v in row.items() if _is_setting(c) and v)
    return Trial(
        id=tid,
        calib=calib,
        videos=tuple(v.resolve() for v in videos),
        keypoints=keypoints,
        fps=fps,
        exports=exports,
        keypoint_set=row.get("keypoint_set") or None,
        person=person,
        overrides=overrides,
        source=where,
    )


def _number(text: str) -> float | str:
    """A cell's number, or its text when it is none (the setting's check names it)."""
    try:
        return float(text)
    except ValueError:
        return text


def split_exports(text: str) -> tuple[str, ...]:
    """``npz,trc`` -> ("npz", "trc") (the names are checked where every run's are: :class:`mvcap.run.config.RunConfig`)."""
    return tuple(e.strip() for e in text.split(",") if e.strip())


def _path(text: str, base: Path) -> Path:
    p = Path(text).expanduser()
    return (p if p.is_absolute() else base / p).resolve()
