"""Benchmark the bundled detector at 1080p.

    python bench/bench_detect.py [--frames 60] [--threads N]

1. Per-view latency on a 1920x1080 frame: full detection (person detector +
   landmarks) vs tracking (landmarks only), medians of several runs.
2. Four-view throughput of the detection stage (mvcap detect's code path:
   iter_synced_frames decoding in threads + batched BlazePose) on 4 x 1080p
   H.264 streams made here with PyAV: the scikit-image astronaut photo (NASA,
   public domain) moving over a textured background. Tracking and no-tracking.
Needs the model files (mvcap models fetch) and the photo (scikit-image, or the
test cache that tests/detect/test_detect.py fills).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import median_ms  # noqa: E402

from mvcap.detect.blazepose import BlazePose  # noqa: E402
from mvcap.detect.models import ensure_models  # noqa: E402
from mvcap.detect.stage import detect_videos  # noqa: E402
from mvcap.io.timeline import build_sync_table  # noqa: E402
from mvcap.io.video import packet_timestamps, write_video  # noqa: E402


def photo() -> np.ndarray:
    try:
        from skimage import data  # type: ignore

        return data.astronaut()
    except ImportError:
        p = (
            Path(os.environ.get("MVCAP_TEST_HOME", Path(tempfile.gettempdir()) / "mvcap-test-home"))
            / "images"
            / "astronaut.png"
        )
        if not p.exists():
            raise SystemExit(f"no test photo: install scikit-image or run tests/detect/test_detect.py once (fills {p})")
        return cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB)


def frame(person: np.ndarray, t: int, view: int) -> np.ndarray:
    H, W = 1080, 1920
    yy, xx = np.mgrid[0:H, 0:W]
    bg = (60 + 40 * np.sin(xx / 37.0 + view) * np.cos(yy / 53.0)).astype(np.uint8)
    img = np.repeat(bg[..., None], 3, 2)
    p = cv2.resize(person, (768, 768))
    x0 = 300 + 6 * t + 100 * view
    img[200:968, x0 : x0 + 768] = p
    return img


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    person = photo()
    det = BlazePose(ensure_models(print), num_threads=args.threads)
    img = frame(person, 0, 0)
    full = median_ms(lambda: det.process([img]))
    first = det.process([img])[0]
    track = median_ms(lambda: det.process([img], [first.next_roi]))
    imgs4 = [frame(person, 0, v) for v in range(4)]
    r4 = det.process(imgs4)
    track4 = median_ms(lambda: det.process(imgs4, [r.next_roi for r in r4]))
    print(
        f"per-view latency at 1080p: full detection {full:.1f} ms, tracking {track:.1f} ms ({full / track:.2f}x); 4 views tracked in one batch {track4:.1f} ms ({track4 / 4:.1f} ms/view)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for v in range(4):
            p = Path(tmp) / f"cam{v + 1}.mp4"
            write_video(p, [frame(person, t, v) for t in range(args.frames)], fps=30)
            paths.append(p)
        table = build_sync_table([packet_timestamps(p) for p in paths], [p.stem for p in paths])
        from mvcap.io.timeline import iter_synced_frames

        t0 = time.perf_counter()
        for _ in iter_synced_frames(paths, table):
            pass
        dec = table.n_frames / (time.perf_counter() - t0)
        print(f"decoding alone (4 x 1080p, threads): {dec:.1f} four-view frames/s")
        for tracking in (True, False):
            t0 = time.perf_counter()
            dets = detect_videos(paths, table, detector=det, tracking=tracking)
            fps = table.n_frames / (time.perf_counter() - t0)
            found = np.mean([d.present.mean() for d in dets.values()])
            print(
                f"mvcap detect, 4 x 1080p, tracking={tracking}: {fps:.1f} four-view frames/s over {table.n_frames} frames (person found in {100 * found:.0f}% of views)"
            )


if __name__ == "__main__":
    main()
