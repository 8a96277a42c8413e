"""Exports that are a folder of files (``obj`` → ``meshes/``, ``easymocap`` → ``smpl/``): written whole, never mixed.

A folder export is written into a temporary sibling (``.NAME.new-XXXX``), a marker file
``.mvcap-export`` (JSON) is added to it, and only then does it take the target's place: an earlier
folder at the target is renamed aside (``.NAME.old-XXXX``), the new one renamed in, the old one
deleted. So the target holds either the previous export or the new one, never a mix of two trials'
frames or stale frames of an earlier fit.

The marker records the format and the run that wrote it (``owner``: the run folder's resolved path
and run.json's ``created`` time). A target that already holds files is replaced only when its
marker names the same format and the same run, or when ``own_folder`` says the caller knows
it is this run's own earlier export (``RUN/meshes`` recorded in run.json: written before markers
existed, or in a run folder copied from another) and the marker, if any, names the same format;
anything else (another trial's meshes, a lab folder) is refused with MvcapInputError and left as it is.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import replace_dir

MARKER = ".mvcap-export"  # JSON; no .json/.obj suffix, so no reader globbing *.json or *.obj picks it up


def run_owner(run_path: str | os.PathLike, created: str | None) -> dict:
    """The identity a run writes into its folder exports' markers: {"run": resolved path, "created": run.json's time}."""
    return {"run": str(Path(run_path).resolve()), "created": created}


def read_marker(folder: str | os.PathLike) -> dict | None:
    """The marker of a folder export (``{"format", "owner"}``), or None when there is none or it is unreadable."""
    try:
        marker = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return marker if isinstance(marker, dict) else None


def check_replaceable(target: Path, fmt: str, owner: dict | None, own_folder: bool = False) -> None:
    """Raise MvcapInputError unless ``target`` may be replaced by a ``fmt`` export of ``owner`` (see the module doc)."""
    if target.is_symlink() or not target.exists():
        if target.is_symlink():
            raise MvcapInputError(
                f"{target}: is a symbolic link; mvcap writes the {fmt} export only into a real folder. Remove the link or choose another -o"
            )
        return
    if not target.is_dir():
        raise MvcapInputError(
            f"{target}: exists and is not a folder (the {fmt} export is a folder of files); choose another -o"
        )
    if not any(target.iterdir()):
        return
    marker = read_marker(target)
    if marker is not None and marker.get("format") == fmt and (own_folder or marker.get("owner") == owner):
        return
    if marker is None and own_folder:
        return
    if marker is None:
        why = "holds files that are not an mvcap export"
    elif marker.get("format") != fmt:
        why = f"holds an mvcap '{str(marker.get('format'))[:20]}' export, not a {fmt} one"
    else:
        run = str((marker.get("owner") or {}).get("run"))
        why = f"holds the {fmt} export of another run ({run[-60:]})"
    raise MvcapInputError(
        f"{target}: {why}; nothing was changed. mvcap replaces a folder only with a new export of the same run. "
        "Choose an empty or new folder for -o, or delete that folder yourself first"
    )


def write_folder_export(
    target: str | os.PathLike,
    fmt: str,
    owner: dict | None,
    write: Callable[[Path], list[Path]],
    own_folder: bool = False,
) -> list[Path]:
    """Write a folder export whole: ``write(tmp)`` fills a temporary sibling, which then replaces ``target``.

    target: the export's folder. fmt: the format name ("obj", "easymocap"). owner: the run's identity
    (:func:`run_owner`; None for a caller outside a run). write: writes the files into the folder it is
    given and returns their paths. Returns the paths as they lie in ``target``.
    """
    target = Path(target)
    check_replaceable(target, fmt, owner, own_folder)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    try:
        paths = write(tmp)
        (tmp / MARKER).write_text(json.dumps({"format": fmt, "owner": owner}, indent=1) + "\n", encoding="utf-8")
        replace_dir(tmp, target)  # the previous export is put back if the swap fails
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [target / Path(p).relative_to(tmp) for p in paths]
