"""The estimator's input batch: B samples of multi-view 2D evidence with their cameras and ground truth.

Filled by the synthetic sampler (:class:`mvcap.synth.sampler.SyntheticSampler`) and by a real
dataset (:class:`mvcap.estimator.rgb.MultiViewDataset`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mvcap.calib.camera_batch import CameraBatch


@dataclass
class SyntheticBatch:
    """B samples seen by V cameras each (world frame, metres, pixels).

    keypoints2d: (B, V, K, 3) u, v image pixels + confidence (NaN / 0 = not seen).
    cameras: B x V image cameras; image_size: (B, V, 2) (w, h) pixels.
    view_valid: (B, V) bool, views with the person detected.
    center: (B, 3) cuboid centre (a noisy "triangulated" pelvis).
    world_to_canonical: (B, 3, 3); up_axis: B names.
    Ground truth: global_orient (B, 3, 3) world, body_pose (B, 23, 3, 3), betas (B, n),
    transl (B, 3), joints3d (B, 24, 3), keypoints3d (B, K, 3), motion: B names ("limits" or a motion),
    scene_to_world: (B, 3, 3) Q of ``X_world = Q X_scene + o`` (its second column is the true up).
    images: (B, V, 3, S, S) RGB person crops in [0, 1] for the "rgb" mode, or None;
    image_cameras: their crops' cameras (see :mod:`mvcap.estimator.rgb`).
    keypoint_set: the name of the set of keypoints2d / keypoints3d; "canonical25" for a batch that mixes
    keypoint sets, whose samples are each from the set ``sources[b]`` (NaN where that set lacks a joint).
    A real dataset (:class:`mvcap.estimator.rgb.MultiViewDataset`) fills the same fields.
    """

    keypoints2d: torch.Tensor
    cameras: CameraBatch
    image_size: torch.Tensor
    view_valid: torch.Tensor
    center: torch.Tensor
    world_to_canonical: torch.Tensor
    up_axis: list[str]
    global_orient: torch.Tensor
    body_pose: torch.Tensor
    betas: torch.Tensor
    transl: torch.Tensor
    joints3d: torch.Tensor
    keypoints3d: torch.Tensor
    motion: list[str]
    scene_to_world: torch.Tensor
    images: torch.Tensor | None = None
    image_cameras: CameraBatch | None = None
    keypoint_set: str = "blazepose33"
    sources: list[str] | None = None
