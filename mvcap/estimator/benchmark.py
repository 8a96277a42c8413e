"""Forward-pass timing of the estimator network on synthetic inputs.

    python -m mvcap.estimator.benchmark [--batch 1 64] [--views 4] [--threads 2] [--repeats 10] [KEY=VALUE ...]

KEY=VALUE pairs override :class:`~mvcap.estimator.config.EstimatorConfig`
fields (values parsed as Python literals). Prints one JSON line per batch size
with the best and median milliseconds per batch and per frame (a frame is one
sample of V views), the parameter count and the machine's load average: the
minimum over repeats is the figure to quote on a shared machine.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import platform
import statistics
import time

import torch

from mvcap.calib.synthetic import ring_rig
from mvcap.estimator.cameras import CameraBatch
from mvcap.estimator.canonical import estimate_canonical_frame
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.network import VolumetricEstimator


def time_forward(config: EstimatorConfig, batch: int, views: int = 4, repeats: int = 10, seed: int = 0) -> dict:
    """Time ``repeats`` eval-mode forward passes (after one warm-up) on random inputs."""
    torch.manual_seed(seed)
    net = VolumetricEstimator.from_config(config).eval()
    rig = list(ring_rig(views))
    size = config.rgb_size if config.mode == "rgb" else config.heatmap_size
    boxes = torch.tensor([660.0, 240.0, 1260.0, 840.0]).expand(batch, views, 4)
    cams = CameraBatch.from_cameras(rig, batch).cropped(boxes, (size, size))
    images = torch.rand(batch, views, net.in_channels, size, size)
    centre = torch.tensor([[0.0, 0.0, 1.0]]).expand(batch, 3)
    M = torch.tensor(estimate_canonical_frame(rig).world_to_canonical, dtype=torch.float32)
    times = []
    with torch.inference_mode():
        net(images, cams, centre, M)
        for _ in range(repeats):
            t = time.perf_counter()
            net(images, cams, centre, M)
            times.append(time.perf_counter() - t)
    best, med = min(times) * 1000, statistics.median(times) * 1000
    return {
        "batch": batch, "views": views, "mode": config.mode,
        "best_ms": round(best, 2), "median_ms": round(med, 2),
        "best_ms_per_frame": round(best / batch, 3), "median_ms_per_frame": round(med / batch, 3),
        "parameters": sum(p.numel() for p in net.parameters()),
        "threads": torch.get_num_threads(), "loadavg": [round(x, 2) for x in os.getloadavg()],
        "cpu": platform.processor() or platform.machine(), "torch": torch.__version__,
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 64])
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    fields = {}
    for item in args.overrides:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"override '{item}': expected KEY=VALUE")
        try:
            fields[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            fields[key] = value
    config = EstimatorConfig.from_dict(fields, source="benchmark overrides")
    for b in args.batch:
        print(json.dumps(time_forward(config, b, args.views, args.repeats)), flush=True)


if __name__ == "__main__":
    main()
