"""Synthetic multi-view training samples, generated on the fly from the body model.

Each batch: one SMPL-format body per sample (a pose drawn within anatomical
limits or from a procedural everyday motion, betas ~ N(0, I), a random heading
and position, feet on the floor), a random rig of V cameras (V drawn per
batch, 2-8), and 2D evidence that looks like a detector's: pixel noise that
grows with the person's size in the image, per-keypoint confidences, missed,
out-of-frame and occluded keypoints, occasional left/right swaps of a whole
view and whole views dropped. The world is rotated and shifted at random, so
the canonical-frame estimation is exercised too.

Everything is built in a +y-up "scene" frame first (SMPL's rest frame; floor
at y = 0) and then mapped to the world by ``X_world = Q X_scene + o``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mvcap.calib.camera import Camera
from mvcap.synth.rigs import look_at
from mvcap.skeletons import CANONICAL25, KeypointSet, get_keypoint_set
from mvcap.errors import MvcapInputError, bounded, check_fields
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.batch import SyntheticBatch
from mvcap.estimator.canonical import estimate_canonical_frame
from mvcap.estimator.heatmaps import canonical_points
from mvcap.rotations import axis_angle_to_matrix, axis_angle_to_matrix_np
from mvcap.synth.motions import MOTIONS, motion_pose

_IMAGE_SIZES = ((1920, 1080), (1280, 720), (640, 480), (1080, 1920), (2048, 1536))


@dataclass(frozen=True)
class SyntheticConfig:
    """How synthetic samples are drawn (the shares and rates are checked to lie in [0, 1], the centre errors to be >= 0).

    min_views, max_views: V per batch, uniform in [min, max].
    motion_fraction: share of poses from procedural motions (the rest within joint limits).
    fov_deg: horizontal field of view range, degrees. camera_distance_m, camera_height_m: ranges, metres.
    k1_range: radial distortion k1 range (k2 ~ U(-0.05, 0.05), tangential ~ N(0, 5e-4)).
    noise_frac: 2D noise std as a fraction of the person's height in pixels (range).
    occlusion_rate: keypoints seen but occluded (lower confidence, 4x the noise).
    miss_rate: keypoints not reported (confidence 0, NaN position).
    swap_rate: views whose left/right keypoints are swapped (as BlazePose does on back views).
    drop_view_rate: views where the person was not detected at all (at least 2 are kept).
    centre_noise_m: std of the error of the triangulated pelvis used as the cuboid centre.
    centre_outlier_rate, centre_outlier_m: share of samples whose centre is off by a larger error of
        this std (a pelvis rebuilt from one hip and the trunk, or from neighbouring frames).
    hard_rate: share of samples corrupted as the hard cases are: ``hard_miss_rate`` of the keypoints
        missed in every view, and one hip hidden in every view for half of them.
    random_world: rotate and shift the world at random (else it is the +y-up scene frame).
    keypoint_set: the detector's keypoint set.
    sources: when given, each sample is drawn for one of these keypoint sets at random (each with its
        own landmark placement on the body), and the batch holds them in the canonical order
        (keypoint set "canonical25", ``SyntheticBatch.sources`` naming each sample's); ``keypoint_set`` is
        then not used.
    """

    min_views: int = 2
    max_views: int = 8
    motion_fraction: float = bounded(0.5, minimum=0, maximum=1)
    fov_deg: tuple[float, float] = (40.0, 90.0)
    camera_distance_m: tuple[float, float] = (2.5, 7.0)
    camera_height_m: tuple[float, float] = (0.3, 3.0)
    k1_range: tuple[float, float] = (-0.3, 0.05)
    noise_frac: tuple[float, float] = (0.002, 0.012)
    occlusion_rate: float = bounded(0.1, minimum=0, maximum=1)
    miss_rate: float = bounded(0.05, minimum=0, maximum=1)
    swap_rate: float = bounded(0.03, minimum=0, maximum=1)
    drop_view_rate: float = bounded(0.05, minimum=0, maximum=1)
    centre_noise_m: float = bounded(0.03, minimum=0)
    centre_outlier_rate: float = bounded(0.0, minimum=0, maximum=1)
    centre_outlier_m: float = bounded(0.1, minimum=0)
    hard_rate: float = bounded(0.0, minimum=0, maximum=1)
    hard_miss_rate: float = bounded(0.3, minimum=0, maximum=1)
    random_world: bool = True
    keypoint_set: str = "blazepose33"
    sources: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_fields(self, "synthetic")
        object.__setattr__(self, "sources", tuple(str(v) for v in self.sources))
        for name in self.sources:
            get_keypoint_set(name)  # an unknown name is an error that lists the sets
        if not 1 <= self.min_views <= self.max_views:
            raise MvcapInputError(
                f"synthetic config: views {self.min_views}..{self.max_views} (expected 1 <= min <= max)"
            )


class SyntheticSampler:
    """Draws :class:`SyntheticBatch` es from a body model (mvcap.body.BodyModel).

    body_model: the torch body model (forward(global_orient, body_pose, betas, transl, keypoint_set)).
    pose_limits: (lower (23, 3), upper (23, 3), mean (23, 3)) axis-angle radians, e.g. the buffers
        of mvcap.body.priors.JointLimitPrior.
    """

    def __init__(
        self,
        body_model: torch.nn.Module,
        pose_limits: tuple[np.ndarray, np.ndarray, np.ndarray],
        config: SyntheticConfig = SyntheticConfig(),
        num_betas: int = 10,
        seed: int = 0,
    ):
        self.body = body_model
        self.lower, self.upper, self.mean = (np.asarray(a, dtype=np.float64) for a in pose_limits)
        self.config = config
        self.num_betas = int(num_betas)
        self.kset = get_keypoint_set(config.keypoint_set)
        self.sources = [get_keypoint_set(n) for n in config.sources]
        self.rng = np.random.default_rng(seed)

    # --- bodies -----------------------------------------------------------------

    def _pose(self) -> tuple[np.ndarray, str]:
        rng = self.rng
        if rng.random() < self.config.motion_fraction:
            motion = MOTIONS[rng.integers(len(MOTIONS))]
            pose = motion_pose(motion, rng.random(), rng) + rng.normal(0, 0.05, (23, 3))
        else:
            motion = "limits"
            spread = (self.upper - self.lower) / 4
            pose = self.mean + rng.normal(0, 1, (23, 3)) * spread * rng.uniform(0.3, 1.0)
        return np.clip(pose, self.lower, self.upper), motion

    def _world(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.config.random_world:
            return np.eye(3), np.zeros(3)
        rng = self.rng
        if rng.random() < 0.5:  # a lab-like world: some axis is up (+z Qualisys, -y Panoptic, ...)
            perms = [np.eye(3)[list(p)] for p in ((0, 1, 2), (1, 2, 0), (2, 0, 1))]
            Q = perms[rng.integers(3)] @ np.diag([1.0, rng.choice([-1.0, 1.0]), 1.0])
            if np.linalg.det(Q) < 0:
                Q = Q @ np.diag([-1.0, 1.0, 1.0])
        else:
            v = rng.normal(size=3)
            Q = axis_angle_to_matrix_np(v / np.linalg.norm(v) * rng.uniform(0, math.pi))
        return Q, rng.uniform(-3, 3, 3)

    def _rig(self, V: int, target: np.ndarray) -> list[Camera]:
        """V cameras in the scene frame (+y up) around ``target``."""
        rng, cfg = self.rng, self.config
        base = rng.uniform(0, 2 * math.pi)
        cams = []
        for i in range(V):
            a = base + 2 * math.pi * i / V + rng.normal(0, 0.25)
            r = rng.uniform(*cfg.camera_distance_m)
            centre = target * [1, 0, 1] + np.array(
                [r * math.cos(a), rng.uniform(*cfg.camera_height_m), r * math.sin(a)]
            )
            R, _ = look_at(centre, target + rng.normal(0, 0.15, 3), up=(0.0, 1.0, 0.0))
            roll = rng.normal(0, math.radians(2))
            Rz = np.array([[math.cos(roll), -math.sin(roll), 0], [math.sin(roll), math.cos(roll), 0], [0, 0, 1]])
            R = Rz @ R
            w, h = _IMAGE_SIZES[rng.integers(len(_IMAGE_SIZES))]
            fov = math.radians(rng.uniform(*cfg.fov_deg))
            f = (max(w, h) / 2) / math.tan(fov / 2)
            K = np.array(
                [
                    [f, 0, (w - 1) / 2 + rng.normal(0, 0.01 * w)],
                    [0, f * (1 + rng.normal(0, 0.002)), (h - 1) / 2 + rng.normal(0, 0.01 * h)],
                    [0, 0, 1],
                ]
            )
            dist = np.array(
                [rng.uniform(*cfg.k1_range), rng.uniform(-0.05, 0.05), rng.normal(0, 5e-4), rng.normal(0, 5e-4), 0.0]
            )
            cams.append(Camera(f"cam{i}", (w, h), K, dist, R, -R @ centre))
        return cams

    # --- batches ----------------------------------------------------------------

    def sample(self, batch: int, views: int | None = None) -> SyntheticBatch:
        rng, cfg = self.rng, self.config
        V = int(views if views is not None else rng.integers(cfg.min_views, cfg.max_views + 1))
        kset = CANONICAL25 if self.sources else self.kset
        picks = [self.sources[i].name for i in rng.integers(len(self.sources), size=batch)] if self.sources else None
        dt = self.body.dtype if hasattr(self.body, "dtype") else torch.float32
        poses, motions = zip(*[self._pose() for _ in range(batch)])
        body_pose = torch.tensor(np.stack(poses), dtype=dt)
        betas = torch.tensor(np.clip(rng.normal(0, 1, (batch, self.num_betas)), -3, 3), dtype=dt)
        yaw = rng.uniform(0, 2 * math.pi, batch)
        tilt = rng.normal(0, math.radians(4), (batch, 2))
        go_scene = axis_angle_to_matrix_np(
            np.stack([tilt[:, 0], np.zeros(batch), tilt[:, 1]], -1)
        ) @ axis_angle_to_matrix_np(np.stack([np.zeros(batch), yaw, np.zeros(batch)], -1))
        go = torch.tensor(go_scene, dtype=dt)
        with torch.no_grad():
            if picks is None:
                out = self.body(go, body_pose, betas, None, keypoint_set=kset)
                kp, joints = out.keypoints, out.joints
            else:  # each sample its own source, in the canonical order (NaN where its set lacks a joint)
                out = self.body(go, body_pose, betas, None)
                kp, joints = canonical_points(self.body, out.vertices, out.joints, picks), out.joints
        floor = torch.nan_to_num(kp[..., 1], nan=float("inf")).amin(1)  # lowest keypoint (a heel or toe) on the floor
        shift = torch.tensor(
            np.stack([rng.uniform(-1, 1, batch), np.zeros(batch), rng.uniform(-1, 1, batch)], -1), dtype=dt
        )
        shift[:, 1] = -floor
        kp_s, joints_s = kp + shift[:, None], joints + shift[:, None]
        rest_pelvis = self.body.rest_joints(betas)[:, 0]
        cams_all, w2c, names = [], [], []
        Qs, offs = [], []
        for b in range(batch):
            Q, o = self._world()
            Qs.append(Q)
            offs.append(o)
            pelvis_s = joints_s[b, 0].double().numpy()
            scene_cams = self._rig(V, pelvis_s)
            world_cams = [c.with_(R=c.R @ Q.T, t=c.t - c.R @ Q.T @ o) for c in scene_cams]
            cams_all.append(world_cams)
            fr = estimate_canonical_frame(world_cams, tolerance_deg=10.0)
            w2c.append(fr.world_to_canonical)
            names.append(fr.up_axis)
        Qt = torch.tensor(np.stack(Qs), dtype=dt)
        ot = torch.tensor(np.stack(offs), dtype=dt)
        kp_w = kp_s @ Qt.transpose(1, 2) + ot[:, None]
        joints_w = joints_s @ Qt.transpose(1, 2) + ot[:, None]
        cams = CameraBatch.stack([CameraBatch.from_cameras(c, 1, dtype=dt) for c in cams_all])
        uv, infront = cams.project(kp_w)  # (B, V, K, 2)
        size = torch.tensor([[c.size for c in cs] for cs in cams_all], dtype=dt)  # (B, V, 2)
        kp2 = self._detections(uv, infront, size, kset)
        hips = list(kset.hip_indices)
        error = rng.normal(0, cfg.centre_noise_m, (batch, 3))
        if cfg.centre_outlier_rate > 0:
            far = rng.random(batch) < cfg.centre_outlier_rate
            error[far] = rng.normal(0, cfg.centre_outlier_m, (int(far.sum()), 3))
        centre = kp_w[:, hips].mean(1) + torch.tensor(error, dtype=dt)
        view_valid = torch.isfinite(kp2[..., 0]).sum(-1) >= 2
        return SyntheticBatch(
            keypoints2d=kp2,
            cameras=cams,
            image_size=size,
            view_valid=view_valid,
            center=centre,
            world_to_canonical=torch.tensor(np.stack(w2c), dtype=dt),
            up_axis=names,
            global_orient=Qt @ go,
            body_pose=axis_angle_to_matrix(body_pose),
            betas=betas,
            transl=joints_w[:, 0] - rest_pelvis,
            joints3d=joints_w,
            keypoints3d=kp_w,
            motion=list(motions),
            scene_to_world=Qt,
            keypoint_set=kset.name,
            sources=picks,
        )

    def _detections(
        self, uv: torch.Tensor, infront: torch.Tensor, size: torch.Tensor, kset: KeypointSet
    ) -> torch.Tensor:
        """Ideal projections (B, V, K, 2) of ``kset``'s keypoints -> detector-like (B, V, K, 3)."""
        rng, cfg = self.rng, self.config
        B, V, K, _ = uv.shape
        inside = (
            infront
            & (uv[..., 0] >= 0)
            & (uv[..., 0] <= size[..., None, 0] - 1)
            & (uv[..., 1] >= 0)
            & (uv[..., 1] <= size[..., None, 1] - 1)
        )
        extent = torch.where(inside[..., None], uv, torch.nan)
        span = (
            (torch.nan_to_num(extent, nan=-1e9).amax(2) - torch.nan_to_num(extent, nan=1e9).amin(2))
            .amax(-1)
            .clamp(10, 5000)
        )  # (B, V)
        sigma = span * torch.tensor(rng.uniform(*cfg.noise_frac, (B, V)), dtype=uv.dtype)
        occluded = torch.tensor(rng.random((B, V, K)) < cfg.occlusion_rate)
        if cfg.hard_rate > 0:  # (no extra draws otherwise: the samples of earlier configs stay the same)
            hard = rng.random(B) < cfg.hard_rate
            missed = rng.random((B, V, K)) < np.where(hard, cfg.hard_miss_rate, cfg.miss_rate)[:, None, None]
            hip = np.asarray(kset.hip_indices)[rng.integers(2, size=B)]
            hide = hard & (rng.random(B) < 0.5)  # one hip unseen by every camera
            missed[np.flatnonzero(hide), :, hip[hide]] = True
        else:
            missed = rng.random((B, V, K)) < cfg.miss_rate
        missed = torch.tensor(missed)
        noise = torch.tensor(rng.normal(0, 1, (B, V, K, 2)), dtype=uv.dtype) * sigma[..., None, None]
        noise = torch.where(occluded[..., None], 4 * noise, noise)
        conf = torch.tensor(rng.uniform(0.6, 1.0, (B, V, K)), dtype=uv.dtype)
        conf = torch.where(occluded, conf * 0.4, conf)
        seen = inside & ~missed
        xy = torch.where(seen[..., None], uv + noise, torch.nan)
        conf = torch.where(seen, conf, torch.zeros_like(conf))
        out = torch.cat([xy, conf[..., None]], -1)
        perm = torch.as_tensor(kset.flip_permutation)
        swap = torch.tensor(rng.random((B, V)) < cfg.swap_rate)
        out = torch.where(swap[..., None, None], out[:, :, perm], out)
        drop = torch.tensor(rng.random((B, V)) < cfg.drop_view_rate)
        for b in range(B):  # keep at least two views with the person
            if int((~drop[b]).sum()) < 2:
                drop[b] = False
        gone = torch.tensor([torch.nan, torch.nan, 0.0], dtype=out.dtype)  # not detected: no position, confidence 0
        return torch.where(drop[..., None, None], gone, out)
