"""Helpers shared by the benchmark scripts: timing, machine facts, result lines."""

from __future__ import annotations

import os
import platform
import statistics
import time
from datetime import date


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def median_time(fn, repeats: int = 5, warmup: int = 1) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` in seconds over ``repeats`` runs (after warm-up)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def header(title: str, command: str) -> str:
    return f"## {title}\n\n- machine: {machine()}\n- date: {date.today().isoformat()}\n- command: `{command}`\n"


def median_ms(fn, runs: int = 15, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in milliseconds."""
    return 1000 * median_time(fn, runs, warmup)[0]


def emit(text: str, out) -> None:
    """Print a result section and append it to the markdown file ``out`` (if given)."""
    print(text)
    if out:
        with open(out, "a", encoding="utf-8") as fh:
            fh.write("\n" + text)
