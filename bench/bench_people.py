"""Speed and memory of the whole `mvcap run` on real 4 x 1080p clips, one person and two (issue 12).

    python bench/bench_people.py [--frames 600] [--memory-frames 100 1000] [--runs 3]

Pose2Sim's demo clips (`python scripts/fetch_pose2sim_demo.py`) are 100 frames long; each camera's clip is
looped back and forth (so the motion has no jump) into an N-frame H.264 video, cached under
~/.cache/mvcap-data/loops/. For Demo_SinglePerson (one person) and Demo_MultiPerson (two participants and an
experimenter) it prints, on the same machine in the same run:

- the decode-only rate of the four streams (mvcap's synced decoding, no detection): the baseline;
- the whole `mvcap run` (sync, detection of every person, association, triangulation, fit, exports, report),
  median wall time over ``--runs`` runs in fresh output folders, as four-view frames per second, and its ratio
  to the decode-only rate;
- the peak resident memory of `mvcap run` at each of ``--memory-frames`` lengths.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
from common import header  # noqa: E402
from fetch_pose2sim_demo import demo_root  # noqa: E402

LOOPS = Path.home() / ".cache" / "mvcap-data" / "loops"
POSE2SIM_ROOT: Path | None = None


def looped(demo: str, frames: int) -> Path:
    """Folder with cam01..cam04.mp4: the demo's clips looped back and forth to ``frames`` frames (cached)."""
    from mvcap.io.video import iter_frames, probe, write_video

    out = LOOPS / f"{demo}_{frames}"
    src = POSE2SIM_ROOT / demo / "videos"
    if (out / "done").is_file():
        return out
    out.mkdir(parents=True, exist_ok=True)
    for video in sorted(src.glob("cam*.mp4")):
        clip = [f.image for f in iter_frames(video)]
        order = list(range(len(clip))) + list(range(len(clip) - 2, 0, -1))  # 0..99..1: no jump at the seam
        picks = [clip[order[i % len(order)]] for i in range(frames)]
        write_video(out / video.name, picks, fps=probe(video).fps)
    (out / "done").write_text("ok")
    return out


def decode_rate(folder: Path, calib: Path) -> float:
    """Four-view frames per second of mvcap's synced decoding alone."""
    from mvcap.calib.io import load_rig
    from mvcap.io.timeline import build_sync_table, iter_synced_frames
    from mvcap.io.video import packet_timestamps

    videos = sorted(folder.glob("cam*.mp4"))
    rig = load_rig(calib)
    table = build_sync_table([packet_timestamps(v) for v in videos], [rig[v.stem].name for v in videos])
    t0 = time.perf_counter()
    n = sum(1 for _ in iter_synced_frames([str(v) for v in videos], table))
    return n / (time.perf_counter() - t0)


def run_once(folder: Path, calib: Path, out: Path) -> tuple[float, float, dict]:
    """(seconds, peak RSS in GB, summary) of one `mvcap run` in a child process."""
    videos = sorted(str(v) for v in folder.glob("cam*.mp4"))
    # VmHWM, the peak of this process's own memory (ru_maxrss would also count the parent's at the fork)
    cmd = [
        sys.executable,
        "-c",
        "import sys; from mvcap.cli.main import entry\n"
        "try:\n    entry(sys.argv[1:])\nfinally:\n"
        "    hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]\n"
        "    sys.stderr.write('MAXRSS %s\\n' % hwm)",
        "run",
        *videos,
        "--calib",
        str(calib),
        "-o",
        str(out),
        "--json",
    ]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    secs = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"mvcap run failed ({p.returncode}): {p.stderr[-2000:]}")
    rss_kb = max(int(line.split()[1]) for line in p.stderr.splitlines() if line.startswith("MAXRSS"))
    return secs, rss_kb / 1024**2, json.loads(p.stdout)


def main() -> None:
    global POSE2SIM_ROOT
    POSE2SIM_ROOT = demo_root()
    if POSE2SIM_ROOT is None:
        raise SystemExit("Pose2Sim's demo clips are not fetched: run `python scripts/fetch_pose2sim_demo.py`")
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--memory-frames", type=int, nargs="*", default=[100, 1000])
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    print(
        header(
            "Whole `mvcap run` on looped real 4 x 1080p clips: speed and memory (issue 12)",
            f"python bench/bench_people.py --frames {a.frames} --memory-frames {' '.join(map(str, a.memory_frames))} --runs {a.runs}",
        )
    )
    print(f"- load average at the start: {' '.join(f'{x:.2f}' for x in __import__('os').getloadavg())}\n")
    print(
        "| clip | frames | decode only (frames/s) | whole run, median (s) | whole run (frames/s) | ratio to decode | people found | runs (s) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for demo in ("Demo_SinglePerson", "Demo_MultiPerson"):
            calib = POSE2SIM_ROOT / demo / "calibration" / "Calib.qca.txt"
            folder = looped(demo, a.frames)
            dec = decode_rate(folder, calib)
            times = []
            for r in range(a.runs):
                secs, _, summary = run_once(folder, calib, Path(tmp) / f"{demo}_{r}")
                times.append(secs)
            people = json.loads((Path(tmp) / f"{demo}_0" / "run.json").read_text())["stages"]["detect"].get(
                "people", []
            )
            med = float(np.median(times))
            fps = a.frames / med
            print(
                f"| {demo} | {a.frames} | {dec:.1f} | {med:.1f} | {fps:.1f} | {fps / dec:.3f} | {len(people)} | {', '.join(f'{t:.1f}' for t in times)} |"
            )
        print("\n| clip | frames | peak RSS of `mvcap run` (GB) |\n|---|---|---|")
        for demo in ("Demo_SinglePerson", "Demo_MultiPerson"):
            calib = POSE2SIM_ROOT / demo / "calibration" / "Calib.qca.txt"
            for n in a.memory_frames:
                _, gb, _ = run_once(looped(demo, n), calib, Path(tmp) / f"mem_{demo}_{n}")
                print(f"| {demo} | {n} | {gb:.2f} |")


if __name__ == "__main__":
    main()
