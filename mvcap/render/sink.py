"""Encode several videos at once: one background thread per output, each running
:func:`mvcap.io.video.write_video` on the frames handed to it.

The renderer produces every output's frame for one time step together (all
views and the mosaic); each :class:`VideoSink` encodes its stream while the
renderer works on the next frame. Files appear atomically when a sink is
closed; a sink that is aborted, or whose encoder failed, leaves no file.
"""

from __future__ import annotations

import queue
import threading
from pathlib import Path

import numpy as np

from mvcap.io.video import write_video

_END = object()
_ABORT = object()


class _Aborted(Exception):
    pass


class VideoSink:
    """A video being written on a background thread.

    path: output file (.mp4 for h264). fps: frames per second. crf: x264 quality.
    ``put(image)`` hands over an (H, W, 3) uint8 RGB frame (all of one size);
    ``close()`` finishes the file and re-raises the encoder's error, if any;
    ``abort()`` stops without writing the file.
    """

    def __init__(self, path: str | Path, fps: float, crf: int = 20, queue_size: int = 4) -> None:
        self.path = Path(path)
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self._error: BaseException | None = None
        self.frames = 0
        self._thread = threading.Thread(
            target=self._work, args=(fps, crf), daemon=True, name=f"encode-{self.path.name}"
        )
        self._thread.start()

    def _frames(self):
        while True:
            item = self._queue.get()
            if item is _END:
                return
            if item is _ABORT:
                raise _Aborted()
            yield item

    def _work(self, fps: float, crf: int) -> None:
        try:
            write_video(self.path, self._frames(), fps, codec="libx264", crf=crf)
        except _Aborted:
            pass
        except BaseException as e:  # noqa: BLE001 - re-raised in put/close
            self._error = e

    def put(self, image: np.ndarray) -> None:
        """Queue one frame; blocks while the encoder is ``queue_size`` frames behind."""
        self._raise()
        while True:
            try:
                self._queue.put(image, timeout=0.1)
                break
            except queue.Full:
                self._raise()
                if not self._thread.is_alive():
                    raise RuntimeError(f"{self.path}: the encoder stopped")
        self.frames += 1

    def close(self) -> None:
        """Finish the file (flush the encoder, rename into place) and wait for it."""
        self._send(_END)
        self._thread.join()
        self._raise()

    def abort(self) -> None:
        """Stop encoding and leave no file."""
        self._send(_ABORT)
        self._thread.join()

    def _send(self, item) -> None:
        while self._thread.is_alive():
            try:
                self._queue.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error
