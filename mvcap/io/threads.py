"""The thread pools of this process: one cap for torch and OpenCV (``--threads`` of run, detect and batch)."""

from __future__ import annotations


def limit_threads(threads: int) -> None:
    """Cap torch's and OpenCV's thread pools for this process (the detector gets ``threads`` through its config)."""
    import cv2
    import torch

    torch.set_num_threads(threads)
    cv2.setNumThreads(threads)
