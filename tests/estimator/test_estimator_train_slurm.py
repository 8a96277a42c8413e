"""``mvcap train`` as a SLURM job (issue 31), on the local one-node cluster (``bash scripts/slurm_local.sh start``):
``srun`` + ``torchrun`` with 2 CPU processes (gloo; rendezvous and gloo on 127.0.0.1) train a tiny estimator
for 20 steps with checkpoints; the job, requeued (``scontrol requeue``) after its first checkpoint, resumes from
``last.pt`` instead of starting over."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from conftest import tiny_training
from slurm_fixtures import freeze_job

#: a tiny estimator and its training (as in test_estimator_distributed), 20 steps, a checkpoint every 5
OVERRIDES = tiny_training(steps=20, checkpoint_every=5)

#: the job: the README's training job on one node of 2 CPUs (gloo instead of NCCL, 2 processes instead of 4 GPUs)
SCRIPT = """#!/bin/bash
#SBATCH --job-name=mvcap-train
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=00:10:00
#SBATCH --requeue
#SBATCH --open-mode=append
set -euo pipefail
export GLOO_SOCKET_IFNAME=lo
srun {torchrun} --nnodes "$SLURM_NNODES" --nproc_per_node 2 \\
     --rdzv_id "$SLURM_JOB_ID" --rdzv_backend c10d --rdzv_endpoint 127.0.0.1:{port} \\
     -m mvcap.cli.main train - --device cpu -o {out} {overrides}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slurm
@pytest.mark.slow
def test_srun_torchrun_trains_two_processes_and_a_requeued_job_resumes_from_its_last_checkpoint(slurm, tmp_path):
    out = tmp_path / "run"
    script = tmp_path / "train.sh"
    script.write_text(
        SCRIPT.format(
            torchrun=Path(sys.executable).parent / "torchrun",
            port=_free_port(),
            out=out,
            overrides=" ".join(f"'{o}'" for o in OVERRIDES),
        )
    )
    log = tmp_path / "train.log"
    r = subprocess.run(
        ["sbatch", "--parsable", "--partition=debug", f"--output={log}", str(script)],
        capture_output=True,
        text=True,
        check=True,
    )
    job = r.stdout.strip().split(";")[0]
    # the first checkpoint (last.pt is written atomically): freeze the job there, then requeue it
    slurm.wait(lambda: (out / "last.pt").is_file() or slurm.state(job) not in ("PENDING", "RUNNING"), "last.pt")
    assert (out / "last.pt").is_file(), log.read_text()[-3000:]
    assert freeze_job(job) >= 3  # torchrun and its two trainers
    at = torch.load(out / "last.pt", weights_only=True)["step"]
    assert at in (5, 10, 15), at  # frozen before the end
    subprocess.run(["scontrol", "requeue", job], check=True)
    slurm.wait_state(job, "PENDING")
    subprocess.run(["scontrol", "update", f"JobId={job}", "StartTime=now"], check=True)  # not after 2 minutes
    assert slurm.wait_state(job, "COMPLETED", "FAILED", "CANCELLED", "TIMEOUT") == "COMPLETED", log.read_text()[-3000:]
    text = log.read_text()
    assert "DUE TO JOB REQUEUE" in text
    assert re.findall(r"resumed from \S+last\.pt at step (\d+)", text) == [str(at)], text[-3000:]
    assert "distributed: 2 processes, batch 2 per process, device cpu" in text
    assert torch.load(out / "last.pt", weights_only=True)["step"] == 20
    assert sorted(p.name for p in out.glob("step_*.pt")) == [f"step_{s:06d}.pt" for s in (5, 10, 15, 20)]
    steps = [json.loads(line)["step"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps.count(1) == 1 and steps[-(20 - at) :] == list(range(at + 1, 21)), steps  # not started over
    assert json.loads((out / "config.json").read_text())["world_size"] == 2
