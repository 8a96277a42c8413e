"""SMPL parameters of one subject over a sequence: the type the estimator and the fit both produce.

Axis-angle in radians, metres, world frame. SMPL's rest pose faces +z with +y up and the body's left at
+x; ``global_orient`` rotates that frame into the world about the root joint, and the root joint ends at
``J_0(β) + transl``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyParams:
    """SMPL parameters of one subject over T frames.

    global_orient: (T, 3) axis-angle, world frame. body_pose: (T, 23, 3) axis-angle, local.
    betas: (n,) one shape for the subject. transl: (T, 3) metres.
    """

    global_orient: np.ndarray
    body_pose: np.ndarray
    betas: np.ndarray
    transl: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.global_orient.shape[0])

    @property
    def poses(self) -> np.ndarray:
        """(T, 72) axis-angle, global orientation first (the AMASS layout)."""
        return np.concatenate([self.global_orient, self.body_pose.reshape(self.n_frames, -1)], axis=1)
