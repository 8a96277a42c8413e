"""Decoding 4 x 1080p h264 streams into RGB arrays through the sync layer,
against bare PyAV decoding of the same streams in the same run.

Usage: python bench/bench_decode.py [--frames 90] [--repeats 3] [--out bench/RESULTS.md]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import av
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import emit, header, median_time  # noqa: E402

from mvcap.io.timeline import build_sync_table, iter_synced_frames  # noqa: E402
from mvcap.io.video import packet_timestamps, write_video  # noqa: E402


def make_streams(folder: Path, n_cams: int, frames: int) -> list[Path]:
    """1080p h264 clips with moving texture (so decoding does real work)."""
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (1080 + 64, 1920 + 64, 3), dtype=np.uint8)
    paths = []
    for c in range(n_cams):
        imgs = (
            base[(2 * i) % 64 : (2 * i) % 64 + 1080, (3 * i + c) % 64 : (3 * i + c) % 64 + 1920] for i in range(frames)
        )
        p = folder / f"cam{c + 1}.mp4"
        write_video(p, imgs, fps=30, crf=23)
        paths.append(p)
    return paths


def bare_pyav(paths: list[Path]) -> int:
    n = 0
    for p in paths:
        with av.open(str(p)) as c:
            s = c.streams.video[0]
            s.thread_type = "AUTO"
            for f in c.decode(s):
                f.to_ndarray(format="rgb24")
                n += 1
    return n


def through_sync(paths: list[Path]) -> int:
    table = build_sync_table([packet_timestamps(p) for p in paths], [p.stem for p in paths])
    n = 0
    for _, images in iter_synced_frames(paths, table):
        n += sum(im is not None for im in images)
    return n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None, help="append the result section to this markdown file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        paths = make_streams(Path(tmp), 4, args.frames)
        assert bare_pyav(paths) == through_sync(paths) == 4 * args.frames
        t_bare, _ = median_time(lambda: bare_pyav(paths), args.repeats)
        t_sync, _ = median_time(lambda: through_sync(paths), args.repeats)
    n = 4 * args.frames
    overhead = t_sync / t_bare - 1
    text = (
        header(
            "Decoding 4 x 1080p h264 through the sync layer",
            f"python bench/bench_decode.py --frames {args.frames} --repeats {args.repeats}",
        )
        + f"- bare PyAV (sequential, threaded codec, to RGB): median {t_bare:.2f} s = {n / t_bare:.1f} frames/s\n"
        + f"- mvcap sync layer (packet-timestamp table + iter_synced_frames): median {t_sync:.2f} s = {n / t_sync:.1f} frames/s\n"
        + f"- overhead vs bare: {100 * overhead:+.1f}% (target: at most +10%)\n"
    )
    emit(text, args.out)


if __name__ == "__main__":
    main()
