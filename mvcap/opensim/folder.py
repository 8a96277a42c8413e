"""The output folder of ``mvcap opensim``: which folders it may replace (only its own earlier outputs, or empty or new
ones), the finished work folder renamed into place with summary.json listing every file it holds, and whether a
folder was made from a given fit (:func:`opensim_is_stale`: the report, eval and the gait analysis ask it)."""

from __future__ import annotations

import json
from pathlib import Path

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_json, replace_dir

#: summary.json's signature of a folder this command made (the only kind of folder it replaces)
TOOL = "mvcap opensim"
#: what summary.json-less earlier versions of this command wrote (recognised as theirs to replace)
_EARLIER_FILES = frozenset(
    {
        "model_scaled.osim",
        "joint_angles.mot",
        "marker_errors.sto",
        "markers.trc",
        "scaling_setup.xml",
        "ik_setup.xml",
        "summary.json",
        "opensim.log",
    }
)


def output_folder_problem(out: Path, run: Path) -> str | None:
    """Why ``out`` must not be replaced by a new output of this command, or None when it may be (it does
    not exist, is an empty folder, or is an earlier output of this command: its summary.json names
    :data:`TOOL`, or it is the file set earlier versions wrote, and nothing else is in it)."""
    if out.is_symlink():
        return "is a symbolic link; mvcap does not write through links: give a real folder"
    if not out.exists():
        return None
    if not out.is_dir():
        return "is a file, not a folder"
    run_r, out_r = run.resolve(), out.resolve()
    if out_r == run_r or out_r in run_r.parents:
        where = "is the run folder itself" if out_r == run_r else f"holds the run folder {run}"
        return f"{where}; mvcap opensim writes a folder of its own: choose a new one such as {run / 'opensim'} (the default)"
    entries = sorted(p.name for p in out.iterdir())
    if not entries:
        return None
    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = None
    if isinstance(summary, dict) and summary.get("tool") == TOOL and isinstance(summary.get("written"), list):
        ours = set(summary["written"])
    elif isinstance(summary, dict) and {"smpl_sha256", "scale_factors", "marker_error_rms_m"} <= summary.keys():
        ours = _EARLIER_FILES  # written by an earlier mvcap opensim, before summary.json listed its files
    else:
        shown = ", ".join(entries[:3]) + (f" and {len(entries) - 3} more" if len(entries) > 3 else "")
        return (
            f"is not empty ({shown}) and is not an output of mvcap opensim (no summary.json of it); mvcap never deletes a folder "
            "it did not make: give a new or empty folder with -o"
        )
    foreign = [e for e in entries if e not in ours]
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        return (
            f"is an earlier output of mvcap opensim but also holds {shown}, which mvcap did not write; move those out "
            "or give another folder with -o (replacing the folder would delete them)"
        )
    return None


def check_output_folder(out: Path, run: Path, given: bool) -> None:
    """MvcapInputError unless ``out`` may be replaced; ``given``: it came from ``-o`` (else it is RUN/opensim)."""
    problem = output_folder_problem(out, run)
    if problem is not None:
        raise MvcapInputError(f"{'-o ' if given else ''}{out}: {problem}; nothing was changed")


def move_into_place(work: Path, out: Path, run: Path, given: bool, summary: dict) -> dict:
    """Write summary.json (listing every file written) into the finished ``work`` folder and rename it to
    ``out``: an earlier output there is replaced only now, and only if it is still one of this command's."""
    from mvcap import __version__

    written = sorted({p.name for p in work.iterdir()} | {"summary.json"})
    summary = {"tool": TOOL, "mvcap_version": __version__, **summary, "folder": str(out.resolve()), "written": written}
    atomic_write_json(work / "summary.json", summary)
    check_output_folder(out, run, given)  # again: it may have changed during IK
    replace_dir(work, out)
    return summary


def opensim_is_stale(opensim_dir, smpl_npz) -> bool:
    """Whether RUN/opensim/ was made from another fit than ``smpl_npz`` (its summary.json records the
    sha256 of the smpl.npz it scaled the model to; a folder without that record counts as stale)."""
    from mvcap.io.rundir import sha256_file

    summary = Path(opensim_dir) / "summary.json"
    try:
        made_from = json.loads(summary.read_text(encoding="utf-8")).get("smpl_sha256")
    except (OSError, ValueError):
        return True
    return made_from != sha256_file(smpl_npz)
