"""Synthetic multi-view 2D evidence from a known body motion (for tests and benchmarks).

Ground truth comes from the body model itself: a procedural motion
(:mod:`mvcap.synth.motions`) placed in a +z-up world, projected into a rig, with
optional detector-like corruption (:func:`mvcap.synth.keypoints.project_detections`): pixel noise,
missed joints and left/right swaps.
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
from mvcap.synth.keypoints import DetectorNoise, project_detections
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


def place_motion(
    model: BodyModel,
    global_orient: np.ndarray,
    body_pose: np.ndarray,
    root: np.ndarray,
    betas: np.ndarray,
    origin: np.ndarray,
) -> BodyParams:
    """A model-frame motion (:mod:`mvcap.synth.motions`: (T, 3), (T, 23, 3), root path (T, 3) metres) of a
    subject of shape ``betas`` (n,) placed in the +z-up world, its root joint at ``origin + Y_UP_TO_Z_UP @ root``;
    returns the true world-frame parameters."""
    J0 = model.rest_joints(torch.as_tensor(np.asarray(betas)[None], dtype=model.dtype))[0, 0].double().cpu().numpy()
    go_w, transl = to_world(global_orient, root, Y_UP_TO_Z_UP, np.asarray(origin, np.float64), J0)
    return BodyParams(go_w, body_pose, betas, transl)


def make_capture(
    model: BodyModel,
    rig: Rig,
    T: int,
    fps: float = 30.0,
    motion: str = "gait",
    keypoint_set: str = "blazepose33",
    noise: DetectorNoise = DetectorNoise(),
    seed: int = 0,
) -> SyntheticCapture:
    """A body doing ``motion`` near the rig's centre, seen by every camera.

    noise: the detector's errors (:class:`~mvcap.synth.keypoints.DetectorNoise`: pixel noise, missed joints,
    left/right swaps; none by default); every point seen has confidence 1.
    """
    rng = np.random.default_rng(seed)
    kset = get_keypoint_set(keypoint_set)
    betas = rng.normal(0, 1, 10)
    go, bp, root = SEQUENCES[motion](T, fps, **({"radius": 1.5} if motion == "gait" else {}))
    params = place_motion(model, go, bp, root, betas, np.array([-0.7, 0.0, 0.0]) if motion == "gait" else np.zeros(3))
    _, joints, kp = model.posed(params.global_orient, params.body_pose, betas, params.transl, kset)
    dets = project_detections(rig, kp, kset.name, noise, fps, rng, confidence=1.0)
    return SyntheticCapture(params, joints, kp, dets)
