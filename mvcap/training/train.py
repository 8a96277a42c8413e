"""A minimal training loop for the estimator on synthetic data, run by ``mvcap train CONFIG.yaml [KEY=VALUE ...]``
(:mod:`mvcap.cli.train`, the one entry point).

CONFIG is YAML with up to four sections, each mapping onto one frozen
dataclass: ``estimator`` (:class:`~mvcap.estimator.config.EstimatorConfig`),
``synthetic`` (:class:`~mvcap.synth.sampler.SyntheticConfig`), ``loss``
(:class:`~mvcap.estimator.losses.LossWeights`) and ``train``
(:class:`TrainConfig`). Overrides use dotted keys (``train.lr=3e-4``,
``estimator.aggregation=mean``); values are parsed as YAML. An unknown section
or key is an error that names it.

Outputs in ``train.out``: ``config.json`` (the resolved configuration),
``metrics.jsonl`` (one JSON object per logged step), ``last.pt`` (model,
optimiser, step, random states; written atomically) and ``step_NNNNNN.pt``
every ``checkpoint_every`` steps. A run whose ``last.pt`` exists resumes from
it (``train.resume=false`` starts afresh). Checkpoints carry the weights-file
header of :mod:`mvcap.estimator.weights` (format version, mode, keypoint set,
estimator config), so ``last.pt`` loads with
:func:`~mvcap.estimator.weights.load_estimator`.

Several processes: ``torchrun --nproc_per_node N -m mvcap.cli.main train ...``
trains with DistributedDataParallel (gloo on CPU, NCCL with
``train.device=cuda``, one GPU per process). Each rank draws its own synthetic
samples (seed + rank), ``train.batch_size`` is per rank, gradients are averaged
and only rank 0 validates and writes checkpoints and ``metrics.jsonl``.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import pickle
import re
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mvcap.errors import MvcapInputError
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import canonical_points
from mvcap.estimator.losses import LossTargets, LossWeights, estimator_loss
from mvcap.estimator.network import VolumetricEstimator
from mvcap.estimator.batch import SyntheticBatch
from mvcap.synth.sampler import SyntheticConfig, SyntheticSampler
from mvcap.training.validation import network_forward, synthetic_yaw
from mvcap.estimator.weights import weights_header
from mvcap.rotations import axis_angle_to_matrix, matrix_to_rot6d
from mvcap.io.atomic import atomic_path, atomic_write_json
from mvcap.io.config import apply_overrides, check_sections, read_yaml_mapping, section


@dataclass(frozen=True)
class TrainConfig:
    """out: run directory. steps: optimiser steps in total. batch_size: samples per step.
    views: V per batch (None: drawn per batch from the synthetic config's range).
    lr: Adam learning rate (the paper's 1e-4); e2d_lr_factor: multiplier for e2D's rate.
    lr_final_factor: the rate follows a cosine from ``lr`` at step 0 to ``lr * lr_final_factor``
        at ``steps`` (1.0: constant).
    warmup_steps: the rate rises linearly from 0 over the first steps (Adam's first steps move every
        weight by about ``lr`` whatever its gradient, which undoes much of a network being fine-tuned).
    dataset: "rgb" mode only: a Human3.6M-style folder (:class:`mvcap.estimator.rgb.MultiViewDataset`);
        None renders the synthetic samples' bodies into the crops instead.
    init_weights: a weights file or checkpoint whose network starts a fresh run (fine-tuning;
        ignored when the run resumes from its own last.pt). The estimator configs must agree.
    log_every, checkpoint_every: in steps. val_size: samples in the fixed validation batch.
    threads: torch CPU threads. seed: for the model, sampler and validation batch.
    body_model: path to a body model (None: mvcap's default). resume: continue from out/last.pt.
    device: "cpu", "cuda" or "cuda:N" (with torchrun, each rank uses cuda:LOCAL_RANK).
    """

    out: str = "runs/estimator"
    steps: int = 20000
    batch_size: int = 16
    views: int | None = None
    lr: float = 1e-4
    e2d_lr_factor: float = 1.0
    lr_final_factor: float = 1.0
    warmup_steps: int = 0
    dataset: str | None = None
    init_weights: str | None = None
    log_every: int = 10
    checkpoint_every: int = 500
    val_size: int = 32
    threads: int = 1
    seed: int = 0
    body_model: str | None = None
    resume: bool = True
    device: str = "cpu"

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "log_every", "checkpoint_every", "val_size", "threads", "warmup_steps"):
            low = 0 if name in ("steps", "warmup_steps") else 1
            if getattr(self, name) < low:
                raise MvcapInputError(f"train config: key '{name}' = {getattr(self, name)} (expected >= {low})")
        if self.views is not None and (
            not isinstance(self.views, int) or isinstance(self.views, bool) or self.views < 1
        ):
            raise MvcapInputError(
                f"train config: key 'views' = {self.views!r} (expected a number of views >= 1, or null)"
            )
        if self.lr <= 0:
            raise MvcapInputError(f"train config: key 'lr' = {self.lr} (expected > 0)")
        if not 0 <= self.lr_final_factor <= 1:
            raise MvcapInputError(f"train config: key 'lr_final_factor' = {self.lr_final_factor} (expected 0 to 1)")
        if not isinstance(self.device, str) or not (self.device == "cpu" or re.fullmatch(r"cuda(:\d+)?", self.device)):
            raise MvcapInputError(f"train config: key 'device' = {self.device!r} (expected cpu, cuda or cuda:N)")


@dataclass(frozen=True)
class TrainingConfig:
    """The four sections of a training config (:func:`load_run_config`)."""

    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)
    loss: LossWeights = field(default_factory=LossWeights)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: dataclasses.asdict(getattr(self, f.name)) for f in fields(self)}


def load_run_config(path: str | Path | None, overrides: list[str] = ()) -> TrainingConfig:
    """Read the YAML config (None: defaults) and apply ``section.key=value`` overrides."""
    data: dict[str, Any] = {}
    source = "<defaults>"
    if path is not None:
        source = str(path)
        data = read_yaml_mapping(path, "training config")
    classes = {"estimator": EstimatorConfig, "synthetic": SyntheticConfig, "loss": LossWeights, "train": TrainConfig}
    apply_overrides(data, overrides, classes, "train.lr=3e-4")
    check_sections(data, classes, source)
    parts = {}
    for name, cls in classes.items():
        build = (
            (lambda values, where=f"{source}, section '{name}'": EstimatorConfig.from_dict(values, where))
            if cls is EstimatorConfig
            else None
        )
        parts[name] = section(cls, data.get(name, {}), f"{source}, section '{name}'", build)
    return TrainingConfig(**parts)


@dataclass(frozen=True)
class DistInfo:
    """Where this process stands in a torchrun job (rank 0 of 1 without one)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @classmethod
    def from_env(cls) -> "DistInfo":
        """Read torchrun's RANK, WORLD_SIZE and LOCAL_RANK."""
        try:
            world = int(os.environ.get("WORLD_SIZE", "1"))
            rank = int(os.environ.get("RANK", "0"))
            local = int(os.environ.get("LOCAL_RANK", str(rank)))
        except ValueError:
            raise MvcapInputError("WORLD_SIZE, RANK and LOCAL_RANK must be integers (as torchrun sets them)") from None
        if world < 1 or not 0 <= rank < world:
            raise MvcapInputError(f"RANK {rank} / WORLD_SIZE {world}: expected 0 <= RANK < WORLD_SIZE")
        return cls(rank, world, local)


def _batch_to(batch: SyntheticBatch, device: torch.device) -> SyntheticBatch:
    if device.type == "cpu":
        return batch
    moved = {
        f.name: (
            getattr(batch, f.name).to(device)
            if isinstance(getattr(batch, f.name), torch.Tensor)
            else getattr(batch, f.name)
        )
        for f in fields(batch)
    }
    moved["cameras"] = batch.cameras.to(device=device)
    if batch.image_cameras is not None:
        moved["image_cameras"] = batch.image_cameras.to(device=device)
    return SyntheticBatch(**moved)


class Trainer:
    """Holds the model, body model, sampler and optimiser of one run (one rank of a distributed run).

    dist: this process's rank (samples are drawn with seed + rank; the model starts
    from the same seed on every rank and DDP keeps the ranks identical).
    device: where the network and the losses run; samples are drawn on the CPU.
    """

    def __init__(self, config: TrainingConfig, dist: DistInfo = DistInfo(), device: str | torch.device = "cpu"):
        from mvcap.body import BodyModel
        from mvcap.body.priors import JointLimitPrior

        self.config = config
        self.dist = dist
        self.device = torch.device(device)
        tc = config.train
        torch.manual_seed(tc.seed)
        self.body = BodyModel.load(tc.body_model)
        self.prior = JointLimitPrior()
        limits = (self.prior.lower.numpy(), self.prior.upper.numpy(), self.prior.mean_pose.numpy())
        ec = config.estimator
        self.net = VolumetricEstimator(ec)
        self.net.set_rest_pelvis_from_body_model(self.body)
        # start the regressor from the prior's mean pose (arms down) rather than the T-pose
        self.net.regressor.set_initial(body_pose_6d=matrix_to_rot6d(axis_angle_to_matrix(self.prior.mean_pose.float())))
        self.net.to(self.device)
        # the sampler keeps the CPU body model; the losses use a copy on the device
        self.body_dev = copy.deepcopy(self.body).to(self.device) if self.device.type != "cpu" else self.body
        self.prior_dev = copy.deepcopy(self.prior).to(self.device) if self.device.type != "cpu" else self.prior
        if config.synthetic.sources and tuple(config.synthetic.sources) != ec.sources:
            raise MvcapInputError(
                f"train config: synthetic.sources {list(config.synthetic.sources)} differ from estimator.sources {list(ec.sources)}"
            )
        synthetic = dataclasses.replace(config.synthetic, sources=ec.sources)
        self.sampler = SyntheticSampler(self.body, limits, synthetic, ec.num_betas, seed=self._sampler_seed(0))
        self.model = self.net
        if dist.world_size > 1:
            from torch.nn.parallel import DistributedDataParallel

            ids = [self.device.index] if self.device.type == "cuda" else None
            self.model = DistributedDataParallel(self.net, device_ids=ids)  # broadcasts rank 0's parameters
        e2d = list(self.net.e2d.parameters())
        e2d_ids = {id(p) for p in e2d}
        rest = [p for p in self.net.parameters() if id(p) not in e2d_ids]
        self.opt = torch.optim.Adam([{"params": e2d, "lr": tc.lr * tc.e2d_lr_factor}, {"params": rest, "lr": tc.lr}])
        self.step = 0
        self.yaw_noise = torch.Generator().manual_seed(tc.seed + 7 + 7919 * dist.rank)
        self.dataset = None
        if tc.dataset is not None:
            if ec.mode != "rgb":
                raise MvcapInputError(
                    f"train config: dataset '{tc.dataset}' is for the rgb mode (the heatmap mode trains on synthetic samples)"
                )
            from mvcap.estimator.rgb import MultiViewDataset

            self.dataset = MultiViewDataset(
                tc.dataset,
                self.body,
                ec.keypoint_set,
                ec.num_betas,
                ec.rgb_size,
                ec.crop_scale,
                config.synthetic.centre_noise_m,
                seed=tc.seed + dist.rank,
            )
        self.val: list[SyntheticBatch] = []  # one fixed batch per keypoint set the weights read
        if dist.is_main:
            if self.dataset is not None:  # an even spread of the dataset's samples
                self.val = [
                    self.dataset.batch(
                        np.linspace(0, len(self.dataset) - 1, min(tc.val_size, len(self.dataset))).round()
                    )
                ]
            else:
                for source in ec.accepted:
                    one = dataclasses.replace(synthetic, sources=(source,) if ec.canonical else (), keypoint_set=source)
                    val_sampler = SyntheticSampler(self.body, limits, one, ec.num_betas, seed=tc.seed + 1_000_003)
                    self.val.append(
                        self._rendered(val_sampler.sample(tc.val_size, tc.views if tc.views else 4), val_sampler.rng)
                    )

    def _rendered(self, batch: SyntheticBatch, rng: np.random.Generator) -> SyntheticBatch:
        """Synthetic samples get their bodies rendered into crops in rgb mode."""
        if self.config.estimator.mode != "rgb":
            return batch
        from mvcap.training.rendered import render_crops

        return render_crops(self.body, batch, self.config.estimator.rgb_size, rng, self.config.estimator.crop_scale)

    def draw(self) -> SyntheticBatch:
        """One training batch: synthetic (rendered in rgb mode) or from the dataset."""
        tc = self.config.train
        if self.dataset is not None:
            return self.dataset.sample(tc.batch_size)
        return self._rendered(self.sampler.sample(tc.batch_size, tc.views), self.sampler.rng)

    def _sampler_seed(self, step: int):
        """Rank 0 of a fresh run keeps the single-process seed; other ranks (and resumed ranks > 0) get their own."""
        seed = self.config.train.seed
        if self.dist.rank == 0 and step == 0:
            return seed
        return [seed, self.dist.rank, step]

    # --- one batch ------------------------------------------------------------------

    def forward(self, batch: SyntheticBatch, model: torch.nn.Module | None = None):
        ec = self.config.estimator
        model = self.model if model is None else model
        yaw = None
        if ec.align_yaw:  # the pipeline uses the triangulated hips; the truth + triangulation-like noise stands in
            yaw = synthetic_yaw(batch, self.config.synthetic.centre_noise_m, self.yaw_noise).to(self.device)
        batch = _batch_to(batch, self.device)
        out, valid = network_forward(model, ec, batch, yaw)
        if batch.sources is not None:  # a batch that mixes keypoint sets: each sample's own, in the canonical order
            posed = self.body_dev(out.global_orient, out.body_pose, out.betas, out.transl)
            posed.keypoints = canonical_points(
                self.body_dev, posed.vertices, posed.joints, batch.sources, fill=posed.joints[:, 0]
            )
        else:
            posed = self.body_dev(
                out.global_orient, out.body_pose, out.betas, out.transl, keypoint_set=batch.keypoint_set
            )
        # each target is the batch's field of its name, but view_valid: the views the network used
        known = {f.name: getattr(batch, f.name) for f in fields(LossTargets) if f.name != "view_valid"}
        targets = LossTargets(**known, view_valid=valid)
        terms = estimator_loss(out, posed.joints, posed.keypoints, targets, self.config.loss, self.prior_dev)
        mpjpe = torch.linalg.norm(posed.joints - batch.joints3d, dim=-1).mean().detach()
        pelvis = torch.linalg.norm(out.pelvis - batch.joints3d[:, 0], dim=-1).mean().detach()
        return terms, {"mpjpe_mm": mpjpe.item() * 1000, "pelvis_mm": pelvis.item() * 1000}, posed.joints.detach()

    def learning_rate(self, step: int) -> float:
        """The rate of the step after ``step`` steps: a cosine from lr to lr * lr_final_factor."""
        tc = self.config.train
        frac = min(step / tc.steps, 1.0) if tc.steps else 1.0
        warm = min(1.0, (step + 1) / tc.warmup_steps) if tc.warmup_steps else 1.0
        return warm * tc.lr * (tc.lr_final_factor + (1 - tc.lr_final_factor) * 0.5 * (1 + math.cos(math.pi * frac)))

    def init_from(self, path: str) -> None:
        """Start from the network of a weights file or checkpoint: the same estimator config, or weights
        for one keypoint set when this run reads several through the canonical joints (the first
        convolution's filters are carried over to the joints of the same name, see :func:`canonical_state`).
        The aggregation over views has no parameters, so the weights may come from a network with another
        one (the softmax-vs-mean comparison trains its mean network from the same start as the softmax's)."""
        from mvcap.estimator.weights import canonical_state, load_estimator

        net, config = load_estimator(path)
        ours = self.config.estimator
        config = dataclasses.replace(config, aggregation=ours.aggregation)
        if config == ours:
            self.net.load_state_dict(net.state_dict())
            return
        if not (
            ours.canonical
            and not config.canonical
            and dataclasses.replace(config, keypoint_set=ours.keypoint_set, sources=ours.sources) == ours
        ):
            raise MvcapInputError(f"{path}: train.init_weights has another estimator config than this run's")
        self.net.load_state_dict({**self.net.state_dict(), **canonical_state(net.state_dict(), config, ours)})

    def train_step(self) -> dict[str, float]:
        tc = self.config.train
        self.model.train()
        batch = self.draw()
        terms, metrics, _ = self.forward(batch)
        self.opt.zero_grad(set_to_none=True)
        terms["total"].backward()  # DDP averages the gradients over the ranks here
        torch.nn.utils.clip_grad_norm_(self.net.parameters(), 10.0)
        lr = self.learning_rate(self.step)
        for group, factor in zip(self.opt.param_groups, (tc.e2d_lr_factor, 1.0)):
            group["lr"] = lr * factor
        self.opt.step()
        self.step += 1
        return {
            **{k: float(v.detach()) for k, v in terms.items()},
            **metrics,
            "views": batch.cameras.num_views,
            "lr": lr,
        }

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """Losses, MPJPE and PA-MPJPE (mm, the 24 SMPL joints) on the fixed validation batches (rank 0 only):
        the mean over the keypoint sets, and MPJPE per set (``val_mpjpe_mm_<set>``) when there are several."""
        from mvcap.eval.metrics import joint_errors, pa_aligned

        self.net.eval()
        per: list[dict[str, float]] = []
        for val in self.val:
            terms, metrics, joints = self.forward(val, self.net)  # the bare module: no collective calls
            pred = joints.double().cpu().numpy()
            gt = val.joints3d.double().numpy()
            metrics["pa_mpjpe_mm"] = float(joint_errors(pa_aligned(pred, gt), gt).mean() * 1000)
            per.append({**{k: float(v) for k, v in terms.items()}, **metrics})
        out = {"val_" + k: float(np.mean([p[k] for p in per])) for k in per[0]}
        if len(self.val) > 1:
            out.update({f"val_mpjpe_mm_{v.sources[0]}": p["mpjpe_mm"] for v, p in zip(self.val, per)})
        return out

    # --- checkpoints ------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        return {
            **weights_header(self.config.estimator),
            "step": self.step,
            "model": self.net.state_dict(),
            "optimizer": self.opt.state_dict(),
            "config": self.config.to_dict(),
            "sampler_rng": self.sampler.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        }

    def save(self, path: Path) -> None:
        with atomic_path(path) as tmp:
            torch.save(self.state(), tmp)

    def load(self, path: Path) -> None:
        # weights_only: a checkpoint is tensors and plain data; anything else in the pickle
        # (a crafted __reduce__, say) is refused instead of being run
        try:
            ckpt = torch.load(path, map_location="cpu", weights_only=True)
        except pickle.UnpicklingError:
            raise MvcapInputError(
                f"{path}: refused: the checkpoint holds objects other than tensors and plain data, which mvcap never writes "
                "(it may have been crafted to run code); nothing in it was run. Start afresh with train.resume=false (--no-resume)"
            ) from None
        except Exception as e:  # noqa: BLE001 - any unreadable file is bad input here
            raise MvcapInputError(
                f"{path}: cannot read the checkpoint ({type(e).__name__}: {e}); start afresh with train.resume=false"
            ) from None
        if not isinstance(ckpt, dict) or "model" not in ckpt or "config" not in ckpt:
            raise MvcapInputError(f"{path}: not an mvcap training checkpoint (start afresh with train.resume=false)")
        if dict(ckpt["config"]["estimator"]) != self.config.to_dict()["estimator"]:
            raise MvcapInputError(
                f"{path}: the checkpoint's estimator config differs from this run's (start afresh with train.resume=false)"
            )
        self.net.load_state_dict(ckpt["model"])
        self.opt.load_state_dict(
            ckpt["optimizer"]
        )  # each step sets this run's rate (learning_rate), not the checkpoint's
        self.step = int(ckpt["step"])
        if self.dist.is_main:
            self.sampler.rng.bit_generator.state = ckpt["sampler_rng"]
            torch.set_rng_state(ckpt["torch_rng"])
        else:
            self.sampler.rng = np.random.default_rng(self._sampler_seed(self.step))


def resolve_device(device: str, dist: DistInfo = DistInfo()) -> torch.device:
    """ "cpu" / "cuda" / "cuda:N" -> a torch device; under torchrun "cuda" is cuda:LOCAL_RANK."""
    if device == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise MvcapInputError(f"train device '{device}': CUDA is not available on this machine (use --device cpu)")
    index = (
        dist.local_rank
        if device == "cuda" and dist.world_size > 1
        else (int(device.split(":")[1]) if ":" in device else 0)
    )
    if index >= torch.cuda.device_count():
        raise MvcapInputError(
            f"train device '{device}': cuda:{index} requested but only {torch.cuda.device_count()} GPU(s) are visible"
        )
    return torch.device("cuda", index)


def train(config: TrainingConfig, log=lambda s: print(s, file=sys.stderr)) -> Path:
    """Run (or resume) training; returns the run directory.

    Under torchrun (WORLD_SIZE > 1) this joins the process group (gloo for
    ``device="cpu"``, NCCL for CUDA) unless the caller already did, and leaves
    it again at the end if it joined it.
    """
    import torch.distributed as tdist

    dist = DistInfo.from_env()
    if tdist.is_available() and tdist.is_initialized():
        dist = DistInfo(
            tdist.get_rank(), tdist.get_world_size(), dist.local_rank if dist.world_size > 1 else tdist.get_rank()
        )
    device = resolve_device(config.train.device, dist)
    joined = False
    if dist.world_size > 1 and not tdist.is_initialized():
        if device.type == "cuda":
            torch.cuda.set_device(device)
        tdist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
        joined = True
    threads = torch.get_num_threads()
    torch.set_num_threads(config.train.threads)
    try:
        _train(config, log if dist.is_main else (lambda s: None), dist, device)
        return Path(config.train.out)
    finally:
        torch.set_num_threads(threads)
        if joined:
            tdist.destroy_process_group()


def _train(config: TrainingConfig, log, dist: DistInfo, device: torch.device) -> Trainer:
    """The loop of :func:`train` in a process that has joined its process group; returns the trainer."""
    tc = config.train
    out = Path(tc.out)
    if dist.is_main:
        out.mkdir(parents=True, exist_ok=True)
    trainer = Trainer(config, dist, device)
    last = out / "last.pt"
    if tc.resume and last.exists():
        trainer.load(last)
        log(f"resumed from {last} at step {trainer.step}")
    elif tc.init_weights:
        trainer.init_from(tc.init_weights)
        log(f"started from the weights in {tc.init_weights}")
    if dist.world_size > 1:
        log(f"distributed: {dist.world_size} processes, batch {tc.batch_size} per process, device {device.type}")
    if dist.is_main:
        atomic_write_json(out / "config.json", {**config.to_dict(), "world_size": dist.world_size})
    metrics_path = out / "metrics.jsonl"
    t0 = time.perf_counter()
    while trainer.step < tc.steps:
        m = trainer.train_step()
        s = trainer.step
        at_checkpoint = s % tc.checkpoint_every == 0 or s == tc.steps
        if dist.is_main and (s % tc.log_every == 0 or at_checkpoint):  # every checkpoint gets its validation line
            rec = {"step": s, "time_s": round(time.perf_counter() - t0, 2), **{k: round(v, 6) for k, v in m.items()}}
            if at_checkpoint:
                rec.update({k: round(v, 6) for k, v in trainer.validate().items()})
            with open(metrics_path, "a", encoding="utf-8") as fh:
                fh.write(json.dumps(rec) + "\n")
            log(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in rec.items()))
        if dist.is_main and at_checkpoint:
            trainer.save(last)
            trainer.save(out / f"step_{s:06d}.pt")
    if dist.world_size > 1:
        import torch.distributed as tdist

        # parameters agree already (averaged gradients); batch-norm statistics are per rank: take rank 0's,
        # so every rank ends with the model of the checkpoint
        for buf in trainer.net.buffers():
            tdist.broadcast(buf, src=0)
        tdist.barrier()  # rank 0's last checkpoint is on disk before anyone returns
    return trainer
