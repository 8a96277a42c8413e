"""One batch at a time in a study's output folder: an OS lock on ``OUT/.mvcap-batch.lock``.

Two batches into one folder would resume each other's live attempts and remove them in their clean-up.
The lock is the kernel's (``flock`` on POSIX, ``msvcrt.locking`` on Windows), held on an open file for the
batch's life: a batch that crashes or is killed loses it with its process, so no stale lock ever blocks
the next batch. The file holds the holder's host, PID and start time, for the refusal's message; a batch
that ends removes it. Over NFS, ``flock`` is the server's lock on Linux 2.6.12 and later, so two machines of
a cluster exclude each other too (an NFS mounted with ``nolock`` or ``local_lock=flock`` would not).
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from mvcap.errors import MvcapInputError

#: the lock file, in the output folder (:func:`mvcap.batch.driver.check_out_folder` admits ``.mvcap-*``)
LOCK_NAME = ".mvcap-batch.lock"
#: Windows locks a byte range: one byte far past the holder's record, so that the refused batch can read it
_WINDOWS_LOCK_OFFSET = 1 << 20


def _try_lock(fd: int) -> bool:
    """Take the lock on the open file ``fd`` without waiting; False when another process holds it."""
    if sys.platform == "win32":
        import msvcrt

        os.lseek(fd, _WINDOWS_LOCK_OFFSET, os.SEEK_SET)
        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        finally:
            os.lseek(fd, 0, os.SEEK_SET)
        return True
    import fcntl

    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _holder(path: Path) -> str:
    """Who holds the lock, from the lock file's record ("PID 123 on host lab-7, since 2026-12-19 21:40:02 UTC")."""
    try:
        r = json.loads(path.read_text(encoding="utf-8"))
        since = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(r["started"]))
        return f"PID {int(r['pid'])} on host {str(r['host'])[:60]}, since {since}"
    except (OSError, ValueError, KeyError, TypeError):  # written a moment ago, not yet filled in
        return "another process (its record is not readable yet)"


@contextmanager
def batch_lock(out: Path) -> Iterator[Path]:
    """Hold the lock of the output folder ``out`` (which exists) for the ``with`` block; yields the lock file.

    Raises MvcapInputError naming ``out`` and the holder (host, PID) when another batch holds it.
    """
    path = out / LOCK_NAME
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as e:
            raise MvcapInputError(
                f"{out}: cannot write into the study's output folder ({e.strerror or e}); choose another -o"
            ) from None
        if not _try_lock(fd):
            os.close(fd)
            raise MvcapInputError(
                f"{out}: another mvcap batch is writing into this folder ({_holder(path)}; lock file {path}); nothing was changed. "
                "Wait for it to end, or give this batch another -o"
            )
        try:  # the holder before us may have removed the file between our open and our lock: lock the file that is there
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}).encode()
        os.ftruncate(fd, 0)
        os.write(fd, record)
        os.fsync(fd)
        yield path
    finally:
        if sys.platform == "win32":  # Windows removes no open file: close, then remove unless another batch opened it
            os.close(fd)
            try:
                path.unlink(missing_ok=True)
            except PermissionError:
                pass
        else:
            path.unlink(missing_ok=True)  # while still locked: a batch that opened this file finds it gone and retries
            os.close(fd)
