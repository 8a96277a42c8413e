#!/usr/bin/env python3
"""Fetch Pose2Sim's real demo captures (BSD-3, in its PyPI wheel) into a cache outside the repository.

    python scripts/fetch_pose2sim_demo.py            # prints the folder holding Demo_SinglePerson, ...
    python scripts/fetch_pose2sim_demo.py --where    # prints where they are (or would be), fetches nothing

The wheel is fetched with ``pip download --no-deps pose2sim==0.10.49`` and only the ``Pose2Sim/Demo_*``
folders are unpacked, into ``$MVCAP_DATA/pose2sim-0.10.49/`` (default ``~/.cache/mvcap-data``). Nothing is
written into the repository; the data are never committed. Tests and benchmarks that need the clips call
``demo_root()`` (tests: ``tests/realdata.py``) and skip, saying why, when the folder is absent.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

VERSION = "0.10.49"
DEMOS = ("Demo_SinglePerson", "Demo_MultiPerson", "Demo_Batch")


def cache_root() -> Path:
    """The folder that holds ``Pose2Sim/Demo_*`` once fetched."""
    base = Path(os.environ.get("MVCAP_DATA", Path.home() / ".cache" / "mvcap-data"))
    return base / f"pose2sim-{VERSION}"


def demo_root() -> Path | None:
    """``.../Pose2Sim`` when every demo folder is present, else None."""
    root = cache_root() / "Pose2Sim"
    return root if all((root / d).is_dir() for d in DEMOS) else None


def fetch() -> Path:
    """The folder holding the demos (see :func:`demo_root`), fetched first with ``pip download`` when absent."""
    root = demo_root()
    if root is not None:
        return root
    dest = cache_root()
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [sys.executable, "-m", "pip", "download", "--no-deps", "-q", f"pose2sim=={VERSION}", "-d", tmp], check=True
        )
        wheel = next(Path(tmp).glob("pose2sim-*.whl"))
        with zipfile.ZipFile(wheel) as zf:
            members = [m for m in zf.namelist() if any(m.startswith(f"Pose2Sim/{d}/") for d in DEMOS)]
            zf.extractall(dest, members)
    root = demo_root()
    if root is None:
        raise SystemExit(f"the wheel did not hold {', '.join(DEMOS)} under Pose2Sim/")
    return root


def main(argv: list[str] | None = None) -> None:
    """The command line: fetch (once) and print the folder; ``--help`` says what it does and fetches nothing."""
    parser = argparse.ArgumentParser(
        prog="fetch_pose2sim_demo.py",
        description=f"Fetch Pose2Sim {VERSION}'s demo captures ({', '.join(DEMOS)}) from its PyPI wheel into {cache_root()} "
        "(set MVCAP_DATA to change the cache) and print the folder that holds them. Nothing is written into the repository.",
    )
    parser.add_argument(
        "--where", action="store_true", help="print the cache folder and whether the demos are in it; fetch nothing"
    )
    args = parser.parse_args(argv)
    if args.where:
        root = demo_root()
        print(root if root is not None else f"{cache_root() / 'Pose2Sim'} (not fetched yet)")
        return
    print(fetch())


if __name__ == "__main__":
    main()
