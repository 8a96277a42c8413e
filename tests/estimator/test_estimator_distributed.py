"""Training with torch.distributed: two CPU processes (gloo) stay in lock-step."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from conftest import tiny_training
from mvcap.training.train import DistInfo, _train, load_run_config

OVERRIDES = tiny_training(steps=3, checkpoint_every=3)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(rank: int, world: int, port: int, out: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    dist.init_process_group("gloo", rank=rank, world_size=world)
    try:
        config = load_run_config(None, [*OVERRIDES, f"train.out={out}"])
        trainer = _train(config, lambda s: None, DistInfo(rank, world, rank), torch.device("cpu"))
        first = trainer.sampler.sample(1, 2).betas  # what this rank would draw next
        torch.save(
            {"params": trainer.net.state_dict(), "step": trainer.step, "next_betas": first},
            Path(out) / f"rank{rank}.pt",
        )
    finally:
        dist.destroy_process_group()


@pytest.mark.skipif(not dist.is_available(), reason="torch built without torch.distributed")
def test_two_cpu_ranks_end_identical(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    mp.spawn(_worker, args=(2, _free_port(), str(out)), nprocs=2, join=True)
    r0 = torch.load(out / "rank0.pt", weights_only=True)
    r1 = torch.load(out / "rank1.pt", weights_only=True)
    assert r0["step"] == r1["step"] == 3
    assert r0["params"].keys() == r1["params"].keys()
    for k in r0["params"]:
        assert torch.equal(r0["params"][k], r1["params"][k]), k
    # each rank drew its own synthetic samples
    assert not torch.equal(r0["next_betas"], r1["next_betas"])
    # only rank 0 wrote the run's files: one log line per step, one checkpoint
    lines = (out / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in lines] == [1, 2, 3]
    assert json.loads((out / "config.json").read_text())["world_size"] == 2
    ckpt = torch.load(out / "last.pt", weights_only=True)
    assert ckpt["step"] == 3
    for k in r0["params"]:
        assert torch.equal(ckpt["model"][k], r0["params"][k]), k
    assert "val_mpjpe_mm" in json.loads(lines[-1])
    # three optimiser steps were taken on the averaged gradients
    assert all(int(st["step"]) == 3 for st in ckpt["optimizer"]["state"].values())


def test_dist_info_from_env(monkeypatch):
    from mvcap.errors import MvcapInputError

    monkeypatch.setenv("WORLD_SIZE", "4")
    monkeypatch.setenv("RANK", "3")
    monkeypatch.setenv("LOCAL_RANK", "1")
    info = DistInfo.from_env()
    assert (info.rank, info.world_size, info.local_rank, info.is_main) == (3, 4, 1, False)
    monkeypatch.setenv("RANK", "4")
    with pytest.raises(MvcapInputError, match="RANK"):
        DistInfo.from_env()
