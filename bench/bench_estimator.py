"""Estimator cost: ms per 4-view frame, parameters and peak memory, heatmaps and rgb modes, fp32 and bf16.

    python bench/bench_estimator.py [--threads 2] [--repeats 10] [--rgb-batch 1 4] [--heatmap-batch 1 64]

The heatmaps network is the shipped one's configuration; the rgb network is
the default configuration with mode "rgb" (ResNet-50 on 224 x 224 crops; no
weights are shipped, so random weights are timed: the cost does not depend on
them). Inputs are random crops of a 4-camera ring rig. Each figure is the
median of ``--repeats`` eval-mode forward passes after a warm-up. Peak memory
at batch 1 is measured in a fresh process (Linux): its peak resident set (VmHWM, reset
through /proc/self/clear_refs) during one forward pass minus its resident set
just before it (activations and
workspace), beside the parameters' size.
Baselines in the same run: batch 1 for the larger batches, fp32 for bf16.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import header  # noqa: E402

PAPER = "paper (RTX 2080Ti, ResNet-50, 4 views): 72 M parameters, 1.98 GB GPU memory, 14 ms per sample"


def _config(mode: str):
    from mvcap.estimator.config import EstimatorConfig
    from mvcap.estimator.weights import load_estimator

    if mode == "heatmaps":
        return load_estimator("default")[1]
    return EstimatorConfig(mode="rgb")


def _inputs(config, batch: int, views: int = 4):
    from mvcap.synth.rigs import ring_rig
    from mvcap.calib.camera_batch import CameraBatch
    from mvcap.estimator.canonical import estimate_canonical_frame

    rig = list(ring_rig(views))
    size = config.rgb_size if config.mode == "rgb" else config.heatmap_size
    channels = (
        3 if config.mode == "rgb" else config.input_channels
    )  # heatmaps, and the mask and source planes of canonical weights
    boxes = torch.tensor([660.0, 240.0, 1260.0, 840.0]).expand(batch, views, 4)
    cams = CameraBatch.from_cameras(rig, batch).cropped(boxes, (size, size))
    images = torch.rand(batch, views, channels, size, size)
    centre = torch.tensor([[0.0, 0.0, 1.0]]).expand(batch, 3)
    M = torch.tensor(estimate_canonical_frame(rig).world_to_canonical, dtype=torch.float32)
    yaw = torch.zeros(batch) if config.align_yaw else None
    return images, cams, centre, M, yaw


def _network(config):
    from mvcap.estimator.network import VolumetricEstimator

    torch.manual_seed(0)
    return VolumetricEstimator(config).eval()


def time_forward(mode: str, batch: int, bf16: bool, repeats: int) -> float:
    """Median ms per batch."""
    config = _config(mode)
    net = _network(config)
    images, cams, centre, M, yaw = _inputs(config, batch)
    times = []
    with torch.inference_mode():
        net(images, cams, centre, M, None, None, yaw, bf16)
        for _ in range(repeats):
            t = time.perf_counter()
            net(images, cams, centre, M, None, None, yaw, bf16)
            times.append(time.perf_counter() - t)
    return statistics.median(times) * 1000


def _peak_child(mode: str, bf16: bool) -> None:
    config = _config(mode)
    net = _network(config)
    images, cams, centre, M, yaw = _inputs(config, 1)
    params = sum(p.numel() * p.element_size() for p in net.parameters())

    def status_kb(key: str) -> int:
        with open("/proc/self/status") as fh:
            return next(int(line.split()[1]) for line in fh if line.startswith(key + ":"))

    with open("/proc/self/clear_refs", "w") as fh:  # reset the peak resident set (VmHWM) to the current one
        fh.write("5")
    before = status_kb("VmRSS")
    with torch.inference_mode():
        net(images, cams, centre, M, None, None, yaw, bf16)
    after = status_kb("VmHWM")
    print(
        json.dumps(
            {
                "parameters": sum(p.numel() for p in net.parameters()),
                "param_mb": params / 2**20,
                "forward_mb": (after - before) / 1024,
            }
        )
    )


def peak_memory(mode: str, bf16: bool, threads: int) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--peak-child", mode, "--threads", str(threads)] + (["--bf16"] if bf16 else []),
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--heatmap-batch", type=int, nargs="+", default=[1, 64])
    ap.add_argument("--rgb-batch", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--peak-child", choices=("heatmaps", "rgb"), help=argparse.SUPPRESS)
    ap.add_argument("--bf16", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.peak_child:
        _peak_child(args.peak_child, args.bf16)
        return
    print(header("Estimator cost (issue 5)", " ".join(["python bench/bench_estimator.py"] + sys.argv[1:])))
    print(f"- torch {torch.__version__}, {args.threads} threads, median of {args.repeats} forward passes; {PAPER}\n")
    print("| mode | precision | batch | ms / batch | ms / 4-view frame | vs batch 1 | vs fp32 |")
    print("|---|---|---|---|---|---|---|")
    for mode, batches in (("heatmaps", args.heatmap_batch), ("rgb", args.rgb_batch)):
        per_frame = {}
        for batch in batches:
            for bf16 in (False, True):
                ms = time_forward(mode, batch, bf16, args.repeats)
                per_frame[batch, bf16] = ms / batch
                base1 = per_frame.get((batches[0], bf16))
                vs1 = f"{base1 / (ms / batch):.1f}x" if batch != batches[0] else "-"
                vs32 = f"{per_frame[batch, False] / (ms / batch):.2f}x" if bf16 else "-"
                print(
                    f"| {mode} | {'bf16' if bf16 else 'fp32'} | {batch} | {ms:.1f} | {ms / batch:.2f} | {vs1} | {vs32} |",
                    flush=True,
                )
    print("\n| mode | parameters | parameters MB | peak forward memory at batch 1, fp32 | bf16 |")
    print("|---|---|---|---|---|")
    for mode in ("heatmaps", "rgb"):
        fp32, bf16 = peak_memory(mode, False, args.threads), peak_memory(mode, True, args.threads)
        print(
            f"| {mode} | {fp32['parameters'] / 1e6:.2f} M | {fp32['param_mb']:.1f} | {fp32['forward_mb']:.0f} MB | {bf16['forward_mb']:.0f} MB |"
        )


if __name__ == "__main__":
    main()
