"""The volumetric estimator: e2D -> g -> B_c -> aggregation -> e3D -> f_reg.

Data flow (B samples, V views, K back-projected channels, D voxels per side):

    inputs (B, V, C_in, S, S)  heatmaps (C_in = J keypoints) or RGB crops (C_in = 3)
      e2D, g (1x1)          -> (B, V, K, h, w)
      B_c (back-projection) -> (B, V, K, D, D, D) + mask (B, V, D, D, D)
      aggregation           -> (B, K, D, D, D)
      e3D                   -> (B, W, 2, 2, 2)
      f_reg (3 iterations)  -> Θ in the cuboid frame
      to the world          -> global_orient, pelvis, transl in the calibration's world

The cuboid is centred on the triangulated pelvis and aligned with the
canonical frame (+y up; see :mod:`mvcap.estimator.canonical`), optionally
rotated about +y to the body's heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from mvcap.errors import MvcapInputError, check_shape
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.encoders import Encoder3D, HeatmapEncoder, ResNet50
from mvcap.estimator.regressor import IterativeRegressor, Theta
from mvcap.estimator.volume import aggregate, back_project, cuboid_points
from mvcap.rotations import matrix_to_axis_angle


@dataclass
class EstimatorOutput:
    """The estimate for B samples.

    body_pose: (B, 23, 3, 3) parent-relative joint rotations.
    global_orient: (B, 3, 3) body -> world rotation (the calibration's world frame).
    betas: (B, num_betas) shape coefficients.
    pelvis: (B, 3) pelvis joint, world frame, metres.
    transl: (B, 3) SMPL translation, world frame, metres (``pelvis - rest_pelvis(betas)``).
    theta: the last iteration's Θ in the cuboid frame (6D forms, the pelvis offset).
    thetas: (B, n) raw Θ after each iteration (for losses on every iteration).
    cuboid_to_world: (B, 3, 3); center: (B, 3) world metres.
    coverage: (B, D, D, D) number of views that saw each voxel.
    joint_sigma: (B, 24) the network's own expected error of each SMPL joint, metres (its confidence:
        a Laplace scale trained against the joints' 3D errors; meaningless for weights trained without it).
    """

    body_pose: torch.Tensor
    global_orient: torch.Tensor
    betas: torch.Tensor
    pelvis: torch.Tensor
    transl: torch.Tensor
    theta: Theta
    thetas: list[torch.Tensor]
    cuboid_to_world: torch.Tensor
    center: torch.Tensor
    coverage: torch.Tensor
    joint_sigma: torch.Tensor

    def poses_axis_angle(self) -> torch.Tensor:
        """(B, 72) axis-angle, global orientation (world frame) first: smpl.npz's ``poses``."""
        B = self.body_pose.shape[0]
        rots = torch.cat([self.global_orient[:, None], self.body_pose], 1)
        return matrix_to_axis_angle(rots).reshape(B, 72)


def yaw_matrix(yaw: torch.Tensor) -> torch.Tensor:
    """(B,) radians about +y -> (B, 3, 3)."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    o, z = torch.ones_like(c), torch.zeros_like(c)
    return torch.stack([torch.stack([c, z, s], -1), torch.stack([z, o, z], -1), torch.stack([-s, z, c], -1)], -2)


class VolumetricEstimator(nn.Module):
    """Learnable volumetric aggregation (Shin & Halilaj) for multi-view SMPL.

    Built from an :class:`~mvcap.estimator.config.EstimatorConfig` (the architecture; its fields' meanings there):
    ``mode`` "heatmaps" (e2D = :class:`HeatmapEncoder` on the config's ``input_channels`` heatmap channels, the last
    ``plane_channels`` of them constant planes) or "rgb" (e2D = :class:`ResNet50` on RGB crops: 3 channels);
    ``feature_channels`` K, back-projected per view into a cuboid of ``volume_size`` D voxels a side and
    ``cuboid_side_m`` metres, aggregated over the views by ``aggregation``; ``align_yaw``: the cuboid follows the
    body's heading (``yaw`` is then required). The state dict's names do not depend on the config (weights files
    saved before this constructor took the config load as they did).
    """

    def __init__(self, config: EstimatorConfig):
        super().__init__()
        self.mode = config.mode
        self.in_channels = 3 if config.mode == "rgb" else int(config.input_channels)
        if config.mode == "rgb":
            self.e2d = ResNet50()
        else:
            self.e2d = HeatmapEncoder(self.in_channels, tuple(config.encoder2d_widths), config.plane_channels)
        self.g = nn.Conv2d(self.e2d.out_channels, config.feature_channels, 1)
        self.volume_size = int(config.volume_size)
        self.cuboid_side_m = float(config.cuboid_side_m)
        self.aggregation = config.aggregation
        self.align_yaw = bool(config.align_yaw)
        self.e3d = Encoder3D(config.feature_channels, self.volume_size, tuple(config.encoder3d_widths))
        self.regressor = IterativeRegressor(
            self.e3d.out_channels * 8,
            config.regressor_hidden,
            config.regressor_iterations,
            config.regressor_dropout,
            config.num_betas,
        )
        self.num_betas = int(config.num_betas)
        # rest pelvis J0(betas) = rest_pelvis + rest_pelvis_dirs @ betas, from the body model (zeros until set)
        self.register_buffer("rest_pelvis", torch.zeros(3))
        self.register_buffer("rest_pelvis_dirs", torch.zeros(3, self.num_betas))

    def set_rest_pelvis(self, template: torch.Tensor, dirs: torch.Tensor) -> None:
        """The body model's rest pelvis is linear in betas: J0 = template (3,) + dirs (3, num_betas) @ betas, metres."""
        check_shape("template", template, (3,))
        check_shape("dirs", dirs, (3, self.num_betas))
        with torch.no_grad():
            self.rest_pelvis.copy_(template)
            self.rest_pelvis_dirs.copy_(dirs)

    def set_rest_pelvis_from_body_model(self, body_model: nn.Module) -> None:
        """Take J0(betas) from a body model with ``rest_joints(betas (B, n)) -> (B, J, 3)`` (mvcap.body.BodyModel)."""
        n = self.num_betas
        with torch.no_grad():
            eye = torch.cat([torch.zeros(1, n), torch.eye(n)]).to(body_model.rest_joints(torch.zeros(1, n)).dtype)
            pelvis = body_model.rest_joints(eye)[:, 0].to(self.rest_pelvis)  # (1 + n, 3)
        self.set_rest_pelvis(pelvis[0], (pelvis[1:] - pelvis[0]).T)

    def rest_pelvis_at(self, betas: torch.Tensor) -> torch.Tensor:
        """(..., num_betas) betas -> (..., 3) metres: the body model's rest pelvis
        J0(betas) = rest_pelvis + rest_pelvis_dirs @ betas, in the dtype and on the device of ``betas``."""
        return self.rest_pelvis.to(betas) + betas @ self.rest_pelvis_dirs.to(betas).T

    def features(self, images: torch.Tensor) -> torch.Tensor:
        """(B, V, C_in, H, W) -> (B, V, K, h, w): g(e2D(image)) per view."""
        B, V = images.shape[:2]
        f = self.g(self.e2d(images.reshape(B * V, *images.shape[2:])))
        return f.reshape(B, V, *f.shape[1:])

    def cuboid_frame(self, world_to_canonical: torch.Tensor, batch: int, yaw: torch.Tensor | None) -> torch.Tensor:
        """(B, 3, 3) cuboid -> world rotation."""
        w2c = world_to_canonical
        if w2c.dim() == 2:
            w2c = w2c.expand(batch, 3, 3)
        check_shape("world_to_canonical", w2c, (batch, 3, 3))
        c2w = w2c.transpose(1, 2)
        if self.align_yaw:
            if yaw is None:
                raise MvcapInputError("VolumetricEstimator: align_yaw is on but no yaw (B,) was given")
            c2w = c2w @ yaw_matrix(yaw.to(c2w))
        elif yaw is not None:
            raise MvcapInputError("VolumetricEstimator: a yaw was given but align_yaw is off")
        return c2w

    def forward(
        self,
        images: torch.Tensor,
        cameras: CameraBatch,
        center: torch.Tensor,
        world_to_canonical: torch.Tensor,
        view_valid: torch.Tensor | None = None,
        view_confidence: torch.Tensor | None = None,
        yaw: torch.Tensor | None = None,
        bf16: bool = False,
    ) -> EstimatorOutput:
        """Estimate SMPL parameters for B multi-view samples.

        images: (B, V, C_in, S, S) float32; heatmaps in [0, 1] (C_in = J) or RGB in [0, 1] (C_in = 3).
        cameras: B x V cameras with K in *input crop* pixels (world->camera R, t in metres).
        center: (B, 3) cuboid centre (triangulated pelvis), world frame, metres.
        world_to_canonical: (3, 3) or (B, 3, 3) rotation to the canonical frame (+y up).
        view_valid: (B, V) bool, views where the person was detected (others are masked).
        view_confidence: (B, V) weights for aggregation "confidence".
        yaw: (B,) body heading about canonical +y, radians (only with align_yaw).
        bf16: run the CNNs and the regressor under bfloat16 autocast; the geometry
            (projection, sampling positions, the cuboid and world frames) stays float32.
        """
        check_shape("images", images, (None, None, self.in_channels, None, None))
        B, V, _, H, W = images.shape
        if (cameras.batch_size, cameras.num_views) != (B, V):
            raise MvcapInputError(
                f"VolumetricEstimator: images have B={B}, V={V}, cameras B={cameras.batch_size}, V={cameras.num_views}"
            )
        check_shape("center", center, (B, 3))
        dtype = images.dtype
        cams = cameras.to(dtype=dtype)
        center = center.to(dtype)
        with torch.autocast(images.device.type, dtype=torch.bfloat16, enabled=bf16):
            feats = self.features(images).to(dtype)  # (B, V, K, h, w)
        h, w = feats.shape[-2:]
        cams_f = cams.resized((W, H), (w, h))
        c2w = self.cuboid_frame(world_to_canonical.to(dtype), B, yaw)
        points = cuboid_points(center, c2w, self.volume_size, self.cuboid_side_m)
        values, mask = back_project(feats, cams_f, points, view_valid)
        if self.aggregation == "confidence" and view_confidence is None:
            raise MvcapInputError("VolumetricEstimator: aggregation 'confidence' needs view_confidence (B, V)")
        conf = view_confidence if self.aggregation == "confidence" else None
        volume = aggregate(values, mask, self.aggregation, conf, masked_are_zero=True)
        with torch.autocast(images.device.type, dtype=torch.bfloat16, enabled=bf16):
            code = self.e3d(volume).flatten(1)
            thetas, sigma = self.regressor(code)
            thetas = [t.to(dtype) for t in thetas]
        th = Theta.split(thetas[-1], self.regressor.layout)
        global_orient = c2w @ th.global_orient
        pelvis = center + (c2w @ th.offset[..., None])[..., 0]
        rest = self.rest_pelvis_at(th.betas)
        return EstimatorOutput(
            body_pose=th.body_pose,
            global_orient=global_orient,
            betas=th.betas,
            pelvis=pelvis,
            transl=pelvis - rest,
            theta=th,
            thetas=thetas,
            cuboid_to_world=c2w,
            center=center,
            coverage=mask.sum(1),
            joint_sigma=sigma.to(dtype),
        )
