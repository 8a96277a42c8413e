"""mvcap.estimator: learnable volumetric aggregation (Shin & Halilaj) for multi-view SMPL.

- :mod:`~mvcap.estimator.config`: :class:`EstimatorConfig`, the one frozen config.
- :class:`~mvcap.calib.camera_batch.CameraBatch` (B x V cameras as tensors, shared with the fit) and the
  intrinsics of crops and resizes (:func:`crop_intrinsics`, :func:`crop_affine`) are in :mod:`mvcap.calib`.
- :mod:`~mvcap.estimator.canonical`: "up" from the rig and the person (:func:`estimate_canonical_frame`).
- :mod:`~mvcap.estimator.heatmaps`: person crops and keypoint heatmaps (:func:`heatmap_inputs`).
- :mod:`~mvcap.estimator.volume`: the cuboid, :func:`back_project` and :func:`aggregate`.
- :mod:`~mvcap.estimator.encoders`, :mod:`~mvcap.estimator.regressor`, :mod:`~mvcap.estimator.network`:
  e2D (heatmap CNN / ResNet-50), e3D, the iterative regressor and :class:`VolumetricEstimator`.
- :mod:`~mvcap.estimator.losses`: L3D, L2D, LΘ and the priors.
- :mod:`~mvcap.estimator.batch`: the input batch (:class:`SyntheticBatch`); synthetic training data is drawn by
  :mod:`mvcap.synth.sampler`, and the training loop and validation are in :mod:`mvcap.training`
  (``configs/heatmaps_cpu.yaml`` then ``configs/heatmaps_multi_cpu.yaml`` is the shipped weights' recipe).
- :mod:`~mvcap.estimator.weights`: weights files (:func:`load_estimator`, :func:`save_estimator`).
- :mod:`~mvcap.estimator.inference`: :func:`~mvcap.estimator.inference.estimate_sequence`, the
  estimator over a synchronised sequence (the fit's optional starting point).
"""

from mvcap.calib.camera_batch import CameraBatch, crop_affine, crop_intrinsics, resize_intrinsics
from mvcap.estimator.canonical import CanonicalFrame, estimate_canonical_frame
from mvcap.estimator.config import EstimatorConfig
from mvcap.estimator.heatmaps import heatmap_inputs, person_boxes, render_heatmaps
from mvcap.estimator.network import EstimatorOutput, VolumetricEstimator
from mvcap.estimator.volume import aggregate, back_project, cuboid_points
from mvcap.estimator.weights import load_estimator, save_estimator

__all__ = [
    "CameraBatch",
    "CanonicalFrame",
    "EstimatorConfig",
    "EstimatorOutput",
    "VolumetricEstimator",
    "aggregate",
    "back_project",
    "crop_affine",
    "crop_intrinsics",
    "cuboid_points",
    "estimate_canonical_frame",
    "heatmap_inputs",
    "load_estimator",
    "person_boxes",
    "render_heatmaps",
    "resize_intrinsics",
    "save_estimator",
]
