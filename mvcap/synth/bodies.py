"""Synthetic multi-view 2D evidence from a known body motion (for tests and benchmarks).

Ground truth comes from the body model itself: a procedural motion
(:mod:`mvcap.synth.motions`) placed in a +z-up world, projected into a rig, with
optional detector-like corruption: pixel noise, missed joints and left/right swaps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mvcap.body.model import BodyModel
from mvcap.synth.motions import SEQUENCES, to_world
from mvcap.calib.camera import Rig
from mvcap.skeletons import get_keypoint_set
from mvcap.detect.store import Detections
from mvcap.body.params import BodyParams

#: model frame (+y up, facing +z) -> a +z-up world (facing -y)
Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


@dataclass(frozen=True)
class SyntheticCapture:
    """params: the true body; joints (T, 24, 3) and keypoints (T, K, 3) metres;
    detections: {camera: Detections} of the corrupted projections."""

    params: BodyParams
    joints: np.ndarray
    keypoints: np.ndarray
    detections: dict[str, Detections]


def make_capture(
    model: BodyModel,
    rig: Rig,
    T: int,
    fps: float = 30.0,
    motion: str = "gait",
    keypoint_set: str = "blazepose33",
    noise_px: float = 0.0,
    miss_rate: float = 0.0,
    swap_rate: float = 0.0,
    seed: int = 0,
) -> SyntheticCapture:
    """A body doing ``motion`` near the rig's centre, seen by every camera.

    noise_px: Gaussian pixel noise (σ). miss_rate: fraction of joints dropped
    (confidence 0) per view and frame. swap_rate: fraction of frames per view
    whose left/right labels are swapped.
    """
    rng = np.random.default_rng(seed)
    kset = get_keypoint_set(keypoint_set)
    betas = rng.normal(0, 1, 10)
    go, bp, root = SEQUENCES[motion](T, fps, **({"radius": 1.5} if motion == "gait" else {}))
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=model.dtype)  # noqa: E731
    J0 = model.rest_joints(f(betas[None]))[0, 0].double().numpy()
    origin = np.array([-0.7, 0.0, 0.0]) if motion == "gait" else np.zeros(3)
    go_w, transl = to_world(go, root, Y_UP_TO_Z_UP, origin, J0)
    params = BodyParams(go_w, bp, betas, transl)
    with torch.no_grad():
        out = model(f(go_w), f(bp), f(np.repeat(betas[None], T, 0)), f(transl), keypoint_set=kset)
    joints, kp = out.joints.double().numpy(), out.keypoints.double().numpy()
    times = np.arange(T) / fps
    dets = {}
    for cam in rig:
        uv = cam.project(kp) + rng.normal(0, noise_px, (T, len(kset), 2))
        obs = np.concatenate([uv, np.ones((T, len(kset), 1))], -1)
        obs[..., 2] *= rng.random((T, len(kset))) >= miss_rate
        swap = rng.random(T) < swap_rate
        obs[swap] = obs[swap][:, kset.flip_permutation]
        w, h = cam.size
        inside = (uv[..., 0] >= 0) & (uv[..., 0] < w) & (uv[..., 1] >= 0) & (uv[..., 1] < h) & (cam.depth(kp) > 0)
        obs[..., 2] *= inside
        box = np.stack([uv[..., 0].min(1), uv[..., 1].min(1), uv[..., 0].max(1), uv[..., 1].max(1)], -1)
        dets[cam.name] = Detections(cam.name, obs.astype(np.float32), box, np.ones(T, bool), kset.name, times)
    return SyntheticCapture(params, joints, kp, dets)
