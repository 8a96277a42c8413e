"""The C heap: hand its free memory back to the operating system.

Decoding 1080p video in one thread per camera allocates and frees a 6 MB RGB image per frame in each
decoder thread. glibc keeps the freed chunks in per-thread arenas (and raises its mmap threshold after
the first frees, so later images come from those arenas), so the resident memory of a long detection
crept up with the clip's length (Pose2Sim's two-person demo: 1.20 GB at 100 frames, 1.34 GB at 1000)
and stayed high for the fit that follows. :func:`release_free_memory` (glibc's ``malloc_trim``) returns
what is free in every arena; :func:`mvcap.io.timeline.iter_synced_frames` calls it every :data:`RELEASE_EVERY` frames
and when it ends.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

#: synced frames between two calls of :func:`release_free_memory` (one call took 0.01 ms after 120 MB were freed)
RELEASE_EVERY = 64


@functools.lru_cache(maxsize=1)
def _malloc_trim():
    """glibc's ``malloc_trim``, or None where the C library has none (macOS, musl, Windows)."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else ctypes.CDLL(None)
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


def release_free_memory() -> bool:
    """Return the free memory of every malloc arena to the operating system; False where that is not possible."""
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
