"""The estimator's held-out synthetic accuracy and the paper's comparison, as a markdown table.

    python bench/bench_estimator_accuracy.py [--samples 512] [--views 4] [--threads 2] NAME=WEIGHTS [NAME=WEIGHTS ...]

Each NAME=WEIGHTS (a weights file or training checkpoint; "default" is the
shipped file) is scored with :func:`mvcap.training.validation.validate` on the
same held-out draw (mvcap's validation seed: poses, motion phases and
amplitudes, bodies and rigs that training never drew): all views at once, and,
with ``NAME+avg=WEIGHTS``, as the paper's averaging baseline (the same network
fed one view at a time, the per-view parameters averaged). ``NAME+bf16``
scores under bfloat16 autocast. MPJPE and PA-MPJPE of the 24 SMPL joints, mm.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import header  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--per-source",
        default=None,
        metavar="VIEWS",
        help="instead of the comparison table: each entry on every keypoint set it reads, for these view counts (e.g. 2,3,4)",
    )
    ap.add_argument("entries", nargs="+", metavar="NAME=WEIGHTS")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from mvcap.training.validation import ValidationSettings, validate
    from mvcap.estimator.weights import load_estimator

    print(
        header(
            "Estimator accuracy on held-out synthetic data",
            " ".join(["python bench/bench_estimator_accuracy.py"] + sys.argv[1:]),
        )
    )
    if args.per_source:
        per_source(args)
        return
    print(f"- {args.samples} samples, {args.views} views each, the 24 SMPL joints\n")
    rows = []
    sources: list[str] = []
    for entry in args.entries:
        name, sep, path = entry.partition("=")
        if not sep:
            raise SystemExit(f"'{entry}': expected NAME=WEIGHTS")
        net, config = load_estimator(path)
        method = "per_view_average" if "+avg" in name else "multiview"
        r = validate(
            net, config, ValidationSettings(samples=args.samples, views=args.views, method=method, bf16="+bf16" in name)
        )
        rows.append((name, path, config, r))
        sources = sorted(set(sources) | set(r.per_source))
        print(f"  {name}: {r.mpjpe_mm:.1f} / {r.pa_mpjpe_mm:.1f} mm", file=sys.stderr, flush=True)
    print(
        "| estimator | weights | aggregation | yaw-aligned cuboid | method | MPJPE mm | PA-MPJPE mm | pelvis mm | motions MPJPE / PA | "
        + " | ".join(f"{s} MPJPE / PA" for s in sources)
        + " |"
    )
    print("|" + "---|" * (9 + len(sources)))
    for name, path, config, r in rows:
        per = " | ".join(
            f"{r.per_source[s]['mpjpe_mm']:.0f} / {r.per_source[s]['pa_mpjpe_mm']:.0f}" if s in r.per_source else "-"
            for s in sources
        )
        method = r.method + (" (bf16)" if r.precision == "bf16" else "")
        print(
            f"| {name} | {path} | {config.aggregation} | {'yes' if config.align_yaw else 'no'} | {method} | "
            f"{r.mpjpe_mm:.1f} | {r.pa_mpjpe_mm:.1f} | {r.pelvis_mm:.1f} | {r.motions_mpjpe_mm:.1f} / {r.motions_pa_mpjpe_mm:.1f} | {per} |"
        )
    counts = ", ".join(f"{s} {v['samples']}" for s, v in rows[0][3].per_source.items())
    print(f"\nSamples per pose source (the same draw for every row): {counts}.")


def per_source(args) -> None:
    """MPJPE / PA-MPJPE per keypoint source and view count (the same held-out draw for every source)."""
    from mvcap.training.validation import ValidationSettings, validate
    from mvcap.estimator.weights import load_estimator

    views = [int(v) for v in args.per_source.split(",")]
    print(
        f"- {args.samples} samples per keypoint source and view count, the 24 SMPL joints; MPJPE / root-aligned MPJPE "
        "(the paper's) / PA-MPJPE mm\n"
    )
    print("| estimator | keypoint source | " + " | ".join(f"{v} views" for v in views) + " |")
    print("|" + "---|" * (2 + len(views)))
    for entry in args.entries:
        name, _, path = entry.partition("=")
        net, config = load_estimator(path)
        for source in config.accepted:
            cells = []
            for v in views:
                r = validate(net, config, ValidationSettings(samples=args.samples, views=v, source=source))
                cells.append(f"{r.mpjpe_mm:.1f} / {r.root_mpjpe_mm:.1f} / {r.pa_mpjpe_mm:.1f}")
                print(f"  {name} {source} {v} views: {cells[-1]}", file=sys.stderr, flush=True)
            print(f"| {name} | {source} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
