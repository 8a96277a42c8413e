"""``--threads``: one cap for torch's and OpenCV's pools, in the io layer (run, detect and batch share it)."""

from __future__ import annotations

import cv2
import torch

from mvcap.io.threads import limit_threads


def test_limit_threads_caps_torch_and_opencv():
    before = torch.get_num_threads(), cv2.getNumThreads()
    try:
        limit_threads(1)
        assert (torch.get_num_threads(), cv2.getNumThreads()) == (1, 1)
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])


def test_openmp_threads_sleep_between_regions_unless_the_user_says_otherwise(monkeypatch):
    """Issue 29: the entry point sets OMP_WAIT_POLICY=PASSIVE (the fit's spinning threads were 7× slower beside a
    busy core) before any command imports torch; a policy the user set is kept; child processes inherit it."""
    import os
    import subprocess
    import sys

    from mvcap.cli.main import entry
    from mvcap.io.threads import set_openmp_wait_policy

    assert set_openmp_wait_policy({}) == "PASSIVE"
    assert set_openmp_wait_policy({"OMP_WAIT_POLICY": "ACTIVE"}) == "ACTIVE"
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    try:
        entry(["--version"])
    except SystemExit as e:
        assert e.code == 0
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"
    child = [sys.executable, "-c", "import os; print(os.environ['OMP_WAIT_POLICY'])"]
    assert subprocess.run(child, capture_output=True, text=True, check=True).stdout.strip() == "PASSIVE"
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    try:
        entry(["--version"])
    except SystemExit as e:
        assert e.code == 0
    assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"
