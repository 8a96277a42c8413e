"""Held-out synthetic validation of estimator weights, and the paper's baselines.

:func:`validate` draws multi-view samples with :class:`SyntheticSampler` from a
seed that training never uses (poses, motion phases and amplitudes, bodies and
rigs are continuous random draws, so none of them was seen in training), runs
the network and scores the 24 SMPL joints of the posed body model against the
truth: MPJPE and PA-MPJPE in mm, overall and per pose source ("limits" =
random poses within the joint limits, or the name of a procedural motion).

``method`` selects what is scored:

* ``"multiview"``: the network sees all V views at once (its own aggregation).
* ``"per_view_average"``: the averaging baseline of the paper (its SPIN⁴): the
  same network fed one view at a time, the V per-view parameter sets averaged
  (rotations by the chordal mean, betas and pelvis arithmetically).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch

from mvcap.skeletons import CANONICAL25, get_keypoint_set
from mvcap.errors import MvcapInputError
from mvcap.estimator.canonical import body_yaw
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import estimator_inputs
from mvcap.estimator.network import EstimatorOutput, VolumetricEstimator
from mvcap.estimator.batch import SyntheticBatch
from mvcap.synth.sampler import SyntheticConfig, SyntheticSampler

METHODS = ("multiview", "per_view_average")
VALIDATION_SEED = 20_261_213  # training draws with train.seed (+ rank, step); never this one


def synthetic_yaw(batch: SyntheticBatch, noise_m: float, generator: torch.Generator) -> torch.Tensor:
    """(B,) body heading for the yaw-aligned cuboid, from the true 3D keypoints plus
    triangulation-like Gaussian noise of ``noise_m`` metres (the pipeline uses the
    triangulated keypoints)."""
    keypoint_set = CANONICAL25 if batch.keypoint_set == CANONICAL25.name else get_keypoint_set(batch.keypoint_set)
    noise = torch.randn(batch.keypoints3d.shape, generator=generator, dtype=torch.float64) * noise_m
    kp_can = (batch.keypoints3d.double() + noise) @ batch.world_to_canonical.double().transpose(1, 2)
    return torch.as_tensor(body_yaw(kp_can.numpy(), keypoint_set), dtype=batch.keypoints2d.dtype)


def select_views(batch: SyntheticBatch, views: list[int]) -> SyntheticBatch:
    """The same samples seen by a subset of their views (indices into V)."""
    idx = torch.as_tensor(views, dtype=torch.long)
    sub = replace(
        batch,
        keypoints2d=batch.keypoints2d[:, idx],
        cameras=batch.cameras.views(views),
        image_size=batch.image_size[:, idx],
        view_valid=batch.view_valid[:, idx],
    )
    if batch.images is not None:
        sub = replace(sub, images=batch.images[:, idx], image_cameras=batch.image_cameras.views(views))
    return sub


def network_forward(
    model: torch.nn.Module,
    config: EstimatorConfig,
    batch: SyntheticBatch,
    yaw: torch.Tensor | None = None,
    bf16: bool = False,
) -> tuple[EstimatorOutput, torch.Tensor]:
    """Heatmaps from the batch's 2D detections -> the network's estimate.

    model: a :class:`VolumetricEstimator` (or its DistributedDataParallel wrapper);
    yaw: (B,) headings when ``config.align_yaw``; bf16: bfloat16 autocast of the CNNs. Returns the output and the views
    used (B, V) bool (detected and with a crop).
    In "rgb" mode the batch must carry its crops (``images``, ``image_cameras``).
    """
    conf = torch.nan_to_num(batch.keypoints2d[..., 2]).mean(-1)
    if config.mode == "rgb":
        if batch.images is None or batch.image_cameras is None:
            raise MvcapInputError("the rgb-mode estimator needs person crops (images) with their cameras in the batch")
        valid = batch.view_valid
        return model(
            batch.images, batch.image_cameras, batch.center, batch.world_to_canonical, valid, conf, yaw, bf16
        ), valid
    heat, crop_cams, present = estimator_inputs(
        config, batch.keypoints2d, batch.keypoint_set, batch.cameras, batch.image_size, batch.sources
    )
    valid = present & batch.view_valid
    return model(heat, crop_cams, batch.center, batch.world_to_canonical, valid, conf, yaw, bf16), valid


def chordal_mean(rotations: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Weighted chordal L2 mean of rotations: (V, ..., 3, 3), weights (V, ...) -> (..., 3, 3).

    The weighted mean matrix projected onto SO(3) with an SVD (determinant +1).
    """
    w = weights.to(rotations.dtype)[..., None, None]
    M = (rotations * w).sum(0) / w.sum(0).clamp_min(1e-9)
    U, _, Vh = torch.linalg.svd(M)
    d = torch.sign(torch.linalg.det(U @ Vh))
    D = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], -1))
    return U @ D @ Vh


@dataclass
class ValidationResult:
    """Scores of one validation run (mm; the 24 SMPL joints).

    mpjpe_mm: the joints' absolute error (the estimated pelvis position's error included).
    root_mpjpe_mm: the error after moving the estimate's pelvis onto the truth's (the paper's and Human3.6M
        protocol 1's MPJPE); pa_mpjpe_mm: after a similarity Procrustes per sample.
    per_source: pose source -> {"samples", "mpjpe_mm", "root_mpjpe_mm", "pa_mpjpe_mm"}.
    source: the detector's keypoint set the 2D were drawn for.
    motions_mpjpe_mm, motions_pa_mpjpe_mm: over the procedural everyday motions only
        (every source but "limits"; NaN when the draw has none).
    """

    method: str
    precision: str
    samples: int
    views: int
    seed: int
    mpjpe_mm: float
    pa_mpjpe_mm: float
    pelvis_mm: float
    motions_mpjpe_mm: float
    motions_pa_mpjpe_mm: float
    per_source: dict[str, dict[str, float]] = field(default_factory=dict)
    source: str = ""
    root_mpjpe_mm: float = float("nan")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class ValidationSettings:
    """What :func:`validate` scores: ``samples`` held-out samples of ``views`` views each, drawn from ``seed``;
    ``method`` (:data:`METHODS`); ``batch_size`` samples per forward pass; ``bf16``: the network's CNNs under bfloat16
    autocast; ``source``: the detector's keypoint set the 2D are drawn for (None: the first the weights read)."""

    samples: int = 512
    views: int = 4
    seed: int = VALIDATION_SEED
    method: str = "multiview"
    batch_size: int = 32
    bf16: bool = False
    source: str | None = None


@torch.no_grad()
def validate(
    network: VolumetricEstimator,
    config: EstimatorConfig,
    settings: ValidationSettings = ValidationSettings(),
    synthetic: SyntheticConfig | None = None,
    body_model: torch.nn.Module | None = None,
    progress=None,
) -> ValidationResult:
    """Score ``network`` on held-out synthetic samples (:class:`ValidationSettings`).

    synthetic: how samples are drawn (default: the training defaults for the
    keypoint set ``settings.source``). body_model: an mvcap BodyModel (default: mvcap's).
    progress: called with the number of samples of each finished batch.
    """
    from mvcap.body import BodyModel
    from mvcap.body.priors import JointLimitPrior
    from mvcap.eval.metrics import joint_errors, pa_aligned, root_aligned

    s = settings
    _check_settings(config, s)
    body = body_model if body_model is not None else BodyModel.load()
    prior = JointLimitPrior()
    limits = (prior.lower.numpy(), prior.upper.numpy(), prior.mean_pose.numpy())
    source = config.accepted[0] if s.source is None else get_keypoint_set(s.source).name
    if not config.reads(source):
        raise MvcapInputError(
            f"validation: samples drawn for keypoint set '{source}', the weights read {', '.join(config.accepted)}"
        )
    synthetic = synthetic if synthetic is not None else SyntheticConfig()
    synthetic = replace(synthetic, keypoint_set=source, sources=(source,) if config.canonical else ())
    sampler = SyntheticSampler(body, limits, synthetic, config.num_betas, seed=s.seed)
    yaw_noise = torch.Generator().manual_seed(s.seed + 1)
    network = network.eval()
    errors, root_errors, pa_errors, pelvis_errors, sources = [], [], [], [], []
    done = 0
    while done < s.samples:
        n = min(s.batch_size, s.samples - done)
        batch = sampler.sample(n, s.views)
        yaw = synthetic_yaw(batch, synthetic.centre_noise_m, yaw_noise) if config.align_yaw else None
        go, pose, betas, pelvis = _estimate(network, config, batch, yaw, s)
        rest = network.rest_pelvis_at(betas)
        joints = body(go, pose, betas, pelvis - rest).joints
        pred, gt = joints.double().numpy(), batch.joints3d.double().numpy()
        errors.append(joint_errors(pred, gt).mean(1) * 1000)
        pa_errors.append(joint_errors(pa_aligned(pred, gt), gt).mean(1) * 1000)
        root_errors.append(joint_errors(root_aligned(pred, gt), gt).mean(1) * 1000)
        pelvis_errors.append(np.linalg.norm(pelvis.double().numpy() - gt[:, 0], axis=-1) * 1000)
        sources += batch.motion
        done += n
        if progress is not None:
            progress(n)
    scores = (
        np.concatenate(errors),
        np.concatenate(root_errors),
        np.concatenate(pa_errors),
        np.concatenate(pelvis_errors),
    )
    return _result(s, source, sources, *scores)


def _check_settings(config: EstimatorConfig, s: ValidationSettings) -> None:
    """MvcapInputError unless weights of ``config`` can be scored with ``s`` (a method of :data:`METHODS`, the heatmap
    mode, counts of at least 1, two views for the multi-view estimate)."""
    if s.method not in METHODS:
        raise MvcapInputError(f"validation method '{s.method}' (expected one of {', '.join(METHODS)})")
    if config.mode != "heatmaps":
        raise MvcapInputError(
            f"validation draws 2D keypoints; the weights are for mode '{config.mode}' (expected 'heatmaps')"
        )
    if s.samples < 1 or s.views < 1 or s.batch_size < 1:
        raise MvcapInputError(
            f"validation: samples {s.samples}, views {s.views}, batch size {s.batch_size} (expected >= 1 each)"
        )
    if s.views < 2 and s.method == "multiview":
        raise MvcapInputError(
            "validation: the multi-view estimate needs at least 2 views (the cuboid centre is triangulated)"
        )


def _estimate(network, config: EstimatorConfig, batch: SyntheticBatch, yaw: torch.Tensor | None, s: ValidationSettings):
    """The B samples' estimate by ``s.method``: (global_orient (B, 3, 3) world, body_pose (B, 23, 3, 3), betas (B, n),
    pelvis (B, 3) metres); "per_view_average" averages the per-view estimates over the views that saw the person."""
    if s.method == "multiview":
        out, _ = network_forward(network, config, batch, yaw, s.bf16)
        return out.global_orient, out.body_pose, out.betas, out.pelvis
    per = [network_forward(network, config, select_views(batch, [v]), yaw, s.bf16) for v in range(s.views)]
    used = torch.stack([valid[:, 0] for _, valid in per])  # (V, B)
    used = torch.where(used.any(0, keepdim=True), used, torch.ones_like(used))  # nobody seen: plain mean
    w = used.to(batch.center.dtype)
    go = chordal_mean(torch.stack([o.global_orient for o, _ in per]), w)
    pose = chordal_mean(torch.stack([o.body_pose for o, _ in per]), w[..., None].expand(-1, -1, 23))
    betas = (torch.stack([o.betas for o, _ in per]) * w[..., None]).sum(0) / w.sum(0)[:, None]
    pelvis = (torch.stack([o.pelvis for o, _ in per]) * w[..., None]).sum(0) / w.sum(0)[:, None]
    return go, pose, betas, pelvis


def _result(
    s: ValidationSettings,
    source: str,
    sources: list[str],
    e: np.ndarray,
    root: np.ndarray,
    pa: np.ndarray,
    pe: np.ndarray,
) -> ValidationResult:
    """The scores of per-sample errors (mm, (N,) each: MPJPE ``e``, root-aligned, PA-aligned, pelvis ``pe``) of the N
    samples of pose sources ``sources``."""
    groups: dict[str, list[int]] = defaultdict(list)
    for i, name in enumerate(sources):
        groups[name].append(i)
    per_source = {
        name: {
            "samples": len(ix),
            "mpjpe_mm": float(e[ix].mean()),
            "root_mpjpe_mm": float(root[ix].mean()),
            "pa_mpjpe_mm": float(pa[ix].mean()),
        }
        for name, ix in sorted(groups.items())
    }
    motion = np.array([name != "limits" for name in sources])
    m_e = float(e[motion].mean()) if motion.any() else float("nan")
    m_pa = float(pa[motion].mean()) if motion.any() else float("nan")
    return ValidationResult(
        s.method,
        "bf16" if s.bf16 else "fp32",
        s.samples,
        s.views,
        s.seed,
        float(e.mean()),
        float(pa.mean()),
        float(pe.mean()),
        m_e,
        m_pa,
        per_source,
        source,
        float(root.mean()),
    )
