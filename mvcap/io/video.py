"""Video decoding with PyAV: probing, timestamps and streaming RGB frames.

This is the only module that talks to the decoder. Frames are streamed (never
all in memory) and decoded with FFmpeg's own threads. Times are seconds from
the stream's first frame: ``(pts - first_pts) * time_base``.

A damaged file does not stop a run: the frames before the fault are used and
the fault (file name and frame number) is kept in :attr:`VideoReader.fault`.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Iterator

import av
import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.io.planar import Yuv420Frame


@dataclass(frozen=True)
class VideoInfo:
    """What a video stream declares.

    fps: average frame rate (frames/s); n_frames: frames as counted from packet
    timestamps (exact, no decoding); duration: seconds from first to last frame
    plus one frame period.
    """

    path: str
    width: int
    height: int
    fps: float
    n_frames: int
    duration: float
    codec: str

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)


@dataclass(frozen=True)
class Frame:
    """One decoded frame. index: position in presentation order; time: seconds; image: (H, W, 3) uint8 RGB, or,
    from a planar :class:`VideoReader`, a :class:`mvcap.io.planar.Yuv420Frame` where the stream allows it."""

    index: int
    time: float
    image: np.ndarray | Yuv420Frame


#: AVColorSpace values read as BT.601 (unspecified, BT.470BG, SMPTE 170M) and AVColorRange values read as limited
#: range (unspecified, MPEG): the streams whose YUV :class:`mvcap.io.planar.Yuv420Frame` converts as FFmpeg does
_BT601_SPACES = (2, 5, 6)
_LIMITED_RANGES = (0, 1)


def planar_image(frame: av.VideoFrame) -> np.ndarray | Yuv420Frame:
    """``frame`` as a :class:`mvcap.io.planar.Yuv420Frame` when it is 8-bit limited-range BT.601 YUV 4:2:0 of even
    size (what cameras' H.264 gives), else as (H, W, 3) uint8 RGB (FFmpeg's conversion, as without ``planar``)."""
    if (
        frame.format.name == "yuv420p"
        and frame.colorspace in _BT601_SPACES
        and frame.color_range in _LIMITED_RANGES
        and frame.width % 2 == 0
        and frame.height % 2 == 0
    ):
        return Yuv420Frame(frame.to_ndarray(format="yuv420p"))
    return frame.to_ndarray(format="rgb24")


def _open(path: str | Path) -> av.container.InputContainer:
    p = Path(path)
    if not p.is_file():
        raise MvcapInputError(f"{p}: video file not found")
    try:
        container = av.open(str(p), mode="r")
    except av.error.FFmpegError as e:
        if _lacks_mp4_index(p):
            raise MvcapInputError(
                f"{p}: the file looks truncated: an MP4/MOV whose index ('moov' box), written at the end, is missing, as when a "
                "recording is interrupted; the frames cannot be located without it. Re-export the recording, or try a repair tool "
                "(e.g. untrunc with an intact file from the same camera)"
            ) from None
        raise MvcapInputError(
            f"{p}: cannot open as video ({e.__class__.__name__}: {e}); expected a video file PyAV/FFmpeg can read"
        ) from None
    if not container.streams.video:
        container.close()
        raise MvcapInputError(f"{p}: contains no video stream (expected one video stream)")
    return container


def _lacks_mp4_index(path: Path) -> bool:
    """True for an ISO-BMFF file (ftyp box first) whose top-level boxes hold media ('mdat') but no complete 'moov' (the index)."""
    import struct

    try:
        with open(path, "rb") as fh:
            size_total = path.stat().st_size
            pos, seen, complete = 0, [], []
            while pos + 8 <= size_total and len(seen) < 64:
                fh.seek(pos)
                head = fh.read(16)
                if len(head) < 8:
                    break
                size, kind = struct.unpack(">I4s", head[:8])
                if size == 1 and len(head) >= 16:
                    size = struct.unpack(">Q", head[8:16])[0]
                elif size == 0:
                    size = size_total - pos
                if size < 8:
                    break
                seen.append(kind)
                if pos + size <= size_total:
                    complete.append(kind)
                pos += size
    except OSError:
        return False
    return bool(seen) and seen[0] == b"ftyp" and b"mdat" in seen and b"moov" not in complete


def _packet_pts(path: str | Path) -> tuple[np.ndarray, Fraction]:
    """Sorted distinct packet pts (int64) of the video stream, and its time base."""
    with _open(path) as container:
        stream = container.streams.video[0]
        tb = stream.time_base or Fraction(1, 1)
        pts: list[int] = []
        try:
            for packet in container.demux(stream):
                if packet.pts is not None and packet.size > 0:
                    pts.append(packet.pts)
        except av.error.FFmpegError:
            pass  # truncated tail: keep the timestamps read so far; decoding reports the fault
    return np.unique(np.asarray(pts, dtype=np.int64)), tb


def packet_timestamps(path: str | Path) -> np.ndarray:
    """(N,) float64 presentation times, seconds from the first frame, sorted and
    de-duplicated, read from the packets without decoding them.

    Frame ``i`` of :class:`VideoReader` has time ``packet_timestamps(path)[i]``.
    """
    pts, tb = _packet_pts(path)
    if not len(pts):
        raise MvcapInputError(f"{path}: the video stream has no timestamped frames (expected at least one frame)")
    return ((pts - pts[0]) * float(tb)).astype(np.float64)


def probe(path: str | Path) -> VideoInfo:
    """Read a video's size, frame rate and frame count (from packet timestamps)."""
    with _open(path) as container:
        stream = container.streams.video[0]
        ctx = stream.codec_context
        width, height, codec = int(ctx.width), int(ctx.height), stream.codec_context.name
        rate = stream.average_rate or stream.guessed_rate
    times = packet_timestamps(path)
    if rate:
        fps = float(rate)
    elif len(times) > 1:
        fps = 1.0 / float(np.median(np.diff(times)))
    else:
        raise MvcapInputError(f"{path}: cannot tell the frame rate (one frame and no declared rate)")
    if width <= 0 or height <= 0:
        raise MvcapInputError(f"{path}: video stream has no frame size (got {width}x{height})")
    duration = float(times[-1] + 1.0 / fps) if len(times) else 0.0
    return VideoInfo(str(path), width, height, fps, int(len(times)), duration, codec)


def stream_length(stream, container) -> tuple[int, float | None]:
    """What the video stream itself declares: (frame count or 0, seconds or None).

    The stream's own duration, not the container's: an audio track longer than
    the video (a VP9 stream beside AAC) makes the container longer. The
    container's duration is used only when the file has no other stream.
    """
    declared = int(stream.frames or 0)
    seconds = None
    if stream.duration and stream.time_base:
        seconds = float(stream.duration * stream.time_base)
    elif container.duration and len(container.streams) == 1:
        seconds = container.duration / 1e6
    return declared, seconds


def declared_length(path: str | Path) -> tuple[int, float | None]:
    """What the video stream declares of its length: (frames its index lists, or 0; seconds, or None).

    More than :func:`packet_timestamps` finds means the file was cut short.
    """
    with _open(path) as container:
        return stream_length(container.streams.video[0], container)


def declared_frames(path: str | Path) -> int:
    """Frames the video stream's index declares (0: it declares none)."""
    return declared_length(path)[0]


class VideoReader:
    """Stream RGB frames from one video.

    Iterating yields :class:`Frame` in presentation order. ``index`` counts the
    distinct timestamps, as :func:`packet_timestamps` does, so indices agree with
    a sync table built from those timestamps. A packet that fails to decode
    (corruption in the middle of a file) is skipped and decoding carries on with
    the next; a file that ends early stops the stream. After iteration,
    :attr:`faults` lists the messages (file name and frame numbers) and
    :attr:`fault` joins them (None when the file decoded cleanly). With ``planar``,
    frames stay in the decoder's YUV where the stream allows it (:func:`planar_image`).
    """

    def __init__(self, path: str | Path, threads: int = 0, planar: bool = False) -> None:
        self.path = str(path)
        self.threads = threads
        self.planar = planar
        self.faults: list[str] = []

    @property
    def fault(self) -> str | None:
        return "; ".join(self.faults) if self.faults else None

    def __iter__(self) -> Iterator[Frame]:
        self.faults = []
        table, tb = _packet_pts(self.path)
        container = _open(self.path)
        bad_packets: list[int] = []  # frame indices (by pts) whose packets failed to decode
        first_error: str | None = None
        yielded: set[int] = set()
        try:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            if self.threads:
                stream.thread_count = self.threads
            declared, declared_s = stream_length(stream, container)
            rate = float(stream.average_rate or stream.guessed_rate or 0)
            last = -1

            def index_of(frame) -> int | None:
                if frame.pts is None:
                    return last + 1
                i = int(np.searchsorted(table, frame.pts))
                if i >= len(table) or table[i] != frame.pts:
                    return None  # a frame the packet table does not know (should not happen)
                return i

            def packets():
                try:
                    for packet in container.demux(stream):
                        yield packet
                except (av.error.FFmpegError, EOFError):
                    return  # a truncated tail: the count check below reports it

            for packet in packets():
                try:
                    decoded = packet.decode()
                except (av.error.FFmpegError, EOFError) as e:
                    if packet.pts is not None:
                        bad_packets.append(int(np.searchsorted(table, packet.pts)))
                    first_error = first_error or f"{e.__class__.__name__}: {e}"
                    continue
                for frame in decoded:
                    index = index_of(frame)
                    if index is None or index <= last:
                        continue  # unknown or duplicated timestamp: keep the first frame only
                    last = index
                    yielded.add(index)
                    image = planar_image(frame) if self.planar else frame.to_ndarray(format="rgb24")
                    yield Frame(index, float((table[index] - table[0]) * tb), image)
            lost = [i for i in range(last + 1) if i not in yielded]  # exact, whatever the decoder's frame delay
            if bad_packets or lost:
                lost = lost or sorted(set(bad_packets))
                self.faults.append(
                    f"{self.path}: {len(lost)} frame(s) could not be decoded (frames {frame_spans(lost)}; {first_error or 'no picture'}); "
                    "the frames around them are used"
                )
            expected = max(len(table), declared)
            end = float((table[last] - table[0]) * tb) + 1.0 / rate if last >= 0 and rate else 0.0
            short_time = declared_s is not None and rate and end < declared_s - 1.5 / rate
            if last + 1 < expected or short_time:
                if short_time and last + 1 >= expected:
                    expected = int(round(declared_s * rate))
                self.faults.append(
                    f"{self.path}: the file ends early, after frame {last} ({last + 1} of {expected} frames decoded); "
                    "it may be truncated or damaged; using the frames before the fault"
                )
        finally:
            container.close()


def frame_spans(frames: list[int]) -> str:
    """Frame numbers for messages: [3, 4, 5, 9] -> "3-5, 9" (the first five runs)."""
    runs: list[list[int]] = []
    for f in frames:
        if runs and f == runs[-1][1] + 1:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    text = ", ".join(f"{a}-{b}" if b > a else str(a) for a, b in runs[:5])
    return text + (" ..." if len(runs) > 5 else "")


def iter_frames(path: str | Path, threads: int = 0) -> Iterator[Frame]:
    """Yield the frames of ``path`` (see :class:`VideoReader`); faults end the stream quietly."""
    yield from VideoReader(path, threads)


def write_video(
    path: str | Path,
    frames,
    fps: float,
    codec: str = "libx264",
    crf: int = 20,
    pix_fmt: str = "yuv420p",
    timestamps=None,
) -> None:
    """Encode an iterable of (H, W, 3) uint8 RGB frames to ``path`` with PyAV.

    timestamps: optional seconds per frame (for variable frame rate / dropped
    frames); default is a constant ``fps``. Written atomically.
    """
    from mvcap.io.atomic import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        rate = Fraction(fps).limit_denominator(1001)
        fmt = _format_for(path)
        opts = {"movflags": "faststart"} if fmt in ("mp4", "mov") else {}
        with av.open(str(tmp), mode="w", format=fmt, options=opts) as out:
            stream = out.add_stream(codec, rate=rate)
            stream.pix_fmt = pix_fmt
            if codec in ("libx264", "h264"):
                stream.options = {"crf": str(crf), "preset": "veryfast"}
            tb = Fraction(1, 90000) if timestamps is not None else 1 / rate
            stream.time_base = tb
            opened = False
            for i, img in enumerate(frames):
                img = np.ascontiguousarray(img, dtype=np.uint8)
                if not opened:
                    stream.width, stream.height = img.shape[1], img.shape[0]
                    opened = True
                vf = av.VideoFrame.from_ndarray(img, format="rgb24")
                vf.pts = int(round(timestamps[i] / tb)) if timestamps is not None else i
                vf.time_base = tb
                for packet in stream.encode(vf):
                    out.mux(packet)
            for packet in stream.encode():
                out.mux(packet)


def _format_for(path: Path) -> str | None:
    return {".mp4": "mp4", ".mkv": "matroska", ".avi": "avi", ".mov": "mov", ".webm": "webm"}.get(path.suffix.lower())
