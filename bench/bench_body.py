#!/usr/bin/env python
"""Benchmark the body model's forward pass on the CPU.

Measures (median of several runs, float32, no autograd):
- full forward (vertices + joints + BODY_25 keypoints) at batch 1 and 64;
- the keypoints-only forward at batch 1 and 64;
- baselines in the same run: a naive per-sample loop of the full forward, and
  smplx's SMPL layer on the same model arrays (if smplx is installed; test-only).

Usage: python bench/bench_body.py [--runs 20] [--body-model PATH] [--threads N] [--markdown]
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from functools import partial  # noqa: E402

import common  # noqa: E402

median_ms = partial(common.median_ms, warmup=3)

from mvcap.body.loading import load_body_model, read_npz, resolve_body_model_path  # noqa: E402
from mvcap.body.model import BodyModel  # noqa: E402


def inputs(B: int, n: int):
    g = torch.Generator().manual_seed(B)
    return (
        torch.randn(B, 3, generator=g) * 0.3,
        torch.randn(B, 23, 3, generator=g) * 0.3,
        torch.randn(B, n, generator=g),
        torch.randn(B, 3, generator=g),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--body-model", default=None)
    ap.add_argument("--keypoint-set", default="body25")
    ap.add_argument("--markdown", action="store_true", help="print a markdown table")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    data = load_body_model(args.body_model)
    model = BodyModel(data)
    n = min(10, model.num_betas)
    rows = []  # (what, batch, ms total, ms per body, baseline name, baseline ms per body)

    smpl = None
    try:
        import smplx
        from smplx.utils import Struct

        path = resolve_body_model_path(args.body_model)
        if path.suffix == ".npz":
            smpl = smplx.SMPL(model_path=str(path), data_struct=Struct(**read_npz(path)), num_betas=n)
    except ImportError:
        pass

    with torch.inference_mode():
        for B in (1, 64):
            go, bp, be, tr = inputs(B, n)
            full = median_ms(lambda: model(go, bp, be, tr, keypoint_set=args.keypoint_set), args.runs)
            kp = median_ms(lambda: model.keypoints(go, bp, be, tr, args.keypoint_set), args.runs)
            loop = median_ms(
                lambda: [
                    model(go[i : i + 1], bp[i : i + 1], be[i : i + 1], tr[i : i + 1], keypoint_set=args.keypoint_set)
                    for i in range(B)
                ],
                max(3, args.runs // 4),
            )
            ref = None
            if smpl is not None:
                bp69 = bp.reshape(B, 69)
                ref = median_ms(lambda: smpl(global_orient=go, body_pose=bp69, betas=be, transl=tr), args.runs)
            rows.append(("full forward", B, full, loop, ref))
            rows.append(("keypoints only", B, kp, full, None))

    threads = torch.get_num_threads()
    print(
        f"# body model: {data.name}, {data.num_vertices} vertices, {data.num_joints} joints; torch {torch.__version__}, {threads} threads, {platform.processor() or platform.machine()}"
    )
    if args.markdown:
        print("| pass | batch | median ms (batch) | ms / body | baseline | baseline ms / body | speed-up |")
        print("|---|---|---|---|---|---|---|")
    for what, B, ms, base, ref in rows:
        base_name = "per-sample loop" if what == "full forward" else "full forward"
        cells = [what, str(B), f"{ms:.2f}", f"{ms / B:.3f}", base_name, f"{base / B:.3f}", f"{base / ms:.1f}x"]
        if args.markdown:
            print("| " + " | ".join(cells) + " |")
            if ref is not None:
                print(
                    "| "
                    + " | ".join(
                        [
                            what,
                            str(B),
                            f"{ms:.2f}",
                            f"{ms / B:.3f}",
                            "smplx SMPL layer",
                            f"{ref / B:.3f}",
                            f"{ref / ms:.1f}x",
                        ]
                    )
                    + " |"
                )
        else:
            extra = f"; smplx SMPL {ref / B:.3f} ms/body ({ref / ms:.1f}x)" if ref is not None else ""
            print(
                f"{what:15s} B={B:3d}: {ms:8.2f} ms = {ms / B:.3f} ms/body; {base_name} {base / B:.3f} ms/body ({base / ms:.1f}x){extra}"
            )


if __name__ == "__main__":
    main()
