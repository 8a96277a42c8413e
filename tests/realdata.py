"""Where the real captures are, for the tests that need them (they skip, saying why, when absent).

- Pose2Sim's demo clips: fetched by ``python scripts/fetch_pose2sim_demo.py`` into a cache outside the repository
  (``$MVCAP_DATA``, default ``~/.cache/mvcap-data``); CI fetches them when the registry is reachable.
- CMU Panoptic 3D: ``../shared/data/panoptic/`` beside the checkout (research use only: read in place, never copied).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_REPO = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("fetch_pose2sim_demo", _REPO / "scripts" / "fetch_pose2sim_demo.py")
_fetch = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_fetch)

PANOPTIC = _REPO.parent / "shared" / "data" / "panoptic" / "160906_band1"


def pose2sim_demo(name: str = "Demo_SinglePerson") -> Path:
    """The folder of one Pose2Sim demo, or a pytest skip that says how to fetch it."""
    root = _fetch.demo_root()
    if root is None:
        pytest.skip(
            f"Pose2Sim's demo clips are not in {_fetch.cache_root()}: run "
            "`python scripts/fetch_pose2sim_demo.py` (needs PyPI) to fetch them"
        )
    return root / name


def panoptic() -> Path:
    """The Panoptic 160906_band1 folder, or a pytest skip naming where it was looked for."""
    if not (PANOPTIC / "calibration_160906_band1.json").is_file():
        pytest.skip(f"CMU Panoptic data not found at {PANOPTIC} (../shared/data/panoptic beside the checkout)")
    return PANOPTIC
