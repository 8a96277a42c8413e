"""The thread pools of this process: one cap for torch and OpenCV (``--threads`` of run, detect and batch)."""

from __future__ import annotations

import os

#: OpenMP's wait policy for mvcap's processes unless the user sets OMP_WAIT_POLICY (issue 29): "PASSIVE" threads
#: sleep between parallel regions instead of spinning. The fit runs some 200 small evaluations of a few ms each;
#: with spinning threads, a second core busy with anything else made the fit stage of Pose2Sim's 100-frame demo
#: take 38.5 s instead of 5.2 s (bench/RESULTS.md, bench/bench_fit_threads.py).
OPENMP_WAIT_POLICY = "PASSIVE"


def set_openmp_wait_policy(environ: dict | None = None) -> str:
    """Set OMP_WAIT_POLICY to :data:`OPENMP_WAIT_POLICY` in ``environ`` (default: this process's environment,
    inherited by its workers) unless it is set already, and return the policy in force. OpenMP reads it when it
    loads, so this must run before torch is imported (the ``mvcap`` entry point calls it first)."""
    env = os.environ if environ is None else environ
    return env.setdefault("OMP_WAIT_POLICY", OPENMP_WAIT_POLICY)


def limit_threads(threads: int) -> None:
    """Cap torch's and OpenCV's thread pools for this process (the detector gets ``threads`` through its config)."""
    import cv2
    import torch

    torch.set_num_threads(threads)
    cv2.setNumThreads(threads)
