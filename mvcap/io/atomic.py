"""Atomic file writes: write to a temporary name in the same folder, then rename.

A reader never sees a half-written file at the final path, and an earlier
finished file stays intact until the new one is complete.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it into place on success.

    On an exception the temporary file is removed and ``path`` is untouched.
    ``suffix`` defaults to the final file's suffix (some writers need it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=(path.suffix if suffix is None else suffix) + ".part", dir=path.parent
    )
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():
            os.chmod(tmp_path, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_json(path: str | os.PathLike, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, default=_json_default) + "\n")


def atomic_savez(path: str | os.PathLike, compressed: bool = True, **arrays) -> None:
    """``np.savez(_compressed)`` to ``path`` atomically (``path`` should end in .npz)."""
    import numpy as np  # here, not at import: the CLI's start-up reads this module without numpy

    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            (np.savez_compressed if compressed else np.savez)(fh, **arrays)


def _json_default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def seed_dir(final: str | os.PathLike, work: str | os.PathLike) -> None:
    """Start ``work`` (a hidden folder beside ``final``) as a copy of a finished ``final``, to be changed
    there and swapped in with :func:`replace_dir`. Files are hard links where the file system allows
    (mvcap replaces files by rename and never writes into one, so ``final`` stays as it was); an
    interrupted earlier swap (``final`` gone, its ``.previous`` left) is undone first."""
    import shutil

    final, work = Path(final), Path(work)
    previous = final.with_name(f".{final.name}.previous")
    if not final.exists() and previous.is_dir():
        os.replace(previous, final)
    if work.exists() or not final.is_dir():
        return

    def link(src, dst):
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)

    shutil.copytree(final, work, copy_function=link, ignore=shutil.ignore_patterns("*.part"), symlinks=True)


def replace_dir(work: str | os.PathLike, final: str | os.PathLike) -> None:
    """Rename the finished folder ``work`` to ``final``; an earlier ``final`` is set aside as
    ``.NAME.previous`` only now and removed once ``work`` is in place (a reader sees the old folder or
    the new one, never half of one; the earlier folder is put back when the second rename fails, and
    :func:`seed_dir` undoes a swap cut short between the renames)."""
    import shutil

    work, final = Path(work), Path(final)
    previous = final.with_name(f".{final.name}.previous")
    if final.exists():
        shutil.rmtree(previous, ignore_errors=True)
        os.replace(final, previous)
    try:
        os.replace(work, final)
    except BaseException:
        if previous.exists() and not final.exists():
            os.replace(previous, final)
        raise
    shutil.rmtree(previous, ignore_errors=True)
