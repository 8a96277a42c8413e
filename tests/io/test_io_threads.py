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
