"""The 2D observations of a sequence: every view's keypoints of every frame, in one array with one rule.

Built once from per-camera detections (:meth:`Observations.from_detections`) and read by the triangulation,
the fit, the estimator, the time sync and the self-calibration, all in one axis order, (T, V, K, 3), each
through the accessor with the missing-value rule it needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from mvcap.errors import MvcapInputError


@dataclass(frozen=True, eq=False)
class Observations:
    """2D keypoints of T frames seen by V views.

    keypoints: (T, V, K, 3) float64, u, v in pixels (distorted, as detected) and confidence in [0, 1].
        The missing-value rule: where a view did not see the person in a frame, u, v and the
        confidence are NaN. A keypoint the detector did not place in a frame it saw keeps what the
        detector gave (confidence 0, or NaN).
    present: (T, V) bool, the view saw the person (False exactly where the rule above applies).
    camera_names: (V,) the views, in this order. keypoint_set: the set's name (K keypoints).
    """

    keypoints: np.ndarray
    present: np.ndarray
    camera_names: tuple[str, ...]
    keypoint_set: str

    @classmethod
    def from_detections(cls, detections: Mapping, names: Sequence[str]) -> "Observations":
        """Stack ``detections`` ({camera: :class:`mvcap.detect.store.Detections`}) of the views ``names``, in
        that order; they must share the frame count and the keypoint set (callers check, naming their stage)."""
        dets = [detections[n] for n in names]
        if len({len(d.keypoints) for d in dets}) != 1 or len({d.keypoint_set for d in dets}) != 1:
            raise MvcapInputError(
                "observations: cameras differ in frame count or keypoint set ("
                + ", ".join(f"{n}: {len(d.keypoints)} frames of {d.keypoint_set}" for n, d in zip(names, dets))
                + ")"
            )
        kp = np.stack([np.asarray(d.keypoints, np.float64) for d in dets], 1)  # (T, V, K, 3)
        present = np.stack([np.asarray(d.present, bool) for d in dets], 1)  # (T, V)
        kp[~present] = np.nan
        kp.setflags(write=False)
        present.setflags(write=False)
        return cls(kp, present, tuple(names), dets[0].keypoint_set)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(T, V, K)."""
        return self.keypoints.shape[:3]

    def zero_filled(self) -> np.ndarray:
        """(T, V, K, 3) float64 copy with u, v and the confidence 0 where a view did not see the person
        (a zero weight: the form the fit and the time sync weigh residuals with)."""
        kp = np.array(self.keypoints)
        kp[~self.present] = 0.0
        return kp

    def weighted(self) -> np.ndarray:
        """(T, V, K, 3) float64 copy for a bundle adjustment (the self-calibration's form): u, v as
        :meth:`zero_filled` (0 where the view did not see the person), and the confidence as a weight: 0 there,
        0 where u or v is not finite, NaN confidences 0."""
        kp = self.zero_filled()
        kp[..., 2] = np.where(
            self.present[..., None] & np.isfinite(kp[..., :2]).all(-1), np.nan_to_num(kp[..., 2]), 0.0
        )
        return kp
