"""Per-subject keypoint calibration: where this detector puts its keypoints on this body.

Every detector places its keypoints a little differently from a body model's landmarks (OpenPose's hips
sit higher and wider than SMPL's hip joints; BlazePose's shoulder is on the skin, not the joint centre).
Rather than bending the body to fit them, the fit estimates, once per sequence and jointly with β:

* an offset δ_k for each keypoint, metres, fixed in the frame of the bone it rides on (the SMPL joint
  nearest to it in the rest pose), so it turns with that bone;
* a length scale per segment (thigh, shank, upper arm, ...; left and right share one), on top of β: a
  scale s of a segment moves every keypoint below it by (s - 1) times the posed segment vector.

Both are regularised towards zero offset and unit scale (:func:`calibration_prior`) and apply to the
model's *keypoints* only; the mesh and the SMPL joints stay those of the body model. This is what
OpenSim's marker registration does when it scales a model. The result is recorded in smpl.npz
(``keypoint_offsets``, ``keypoint_bones``, ``segment_scales``, ``segment_names``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mvcap.skeletons import SMPL24

#: segments whose lengths are scaled: name -> the SMPL-24 (parent, child) joint pairs it covers
SEGMENTS: dict[str, tuple[tuple[int, int], ...]] = {
    "pelvis_width": ((0, 1), (0, 2)),
    "thigh": ((1, 4), (2, 5)),
    "shank": ((4, 7), (5, 8)),
    "foot": ((7, 10), (8, 11)),
    "trunk": ((0, 3), (3, 6), (6, 9)),
    "neck_head": ((9, 12), (12, 15)),
    "shoulder_girdle": ((9, 13), (9, 14), (13, 16), (14, 17)),
    "upper_arm": ((16, 18), (17, 19)),
    "forearm": ((18, 20), (19, 21)),
    "hand": ((20, 22), (21, 23)),
}
SEGMENT_NAMES = tuple(SEGMENTS)


@dataclass(frozen=True)
class KeypointCalibration:
    """A subject's keypoint calibration for K keypoints.

    offsets: (K, 3) float64 metres, in the rest-pose frame of each keypoint's bone.
    bones: (K,) int SMPL-24 joint each keypoint rides on. segment_scales: (S,) float64, S = len(SEGMENT_NAMES).
    applied: False when the fit kept the body model's own keypoints (offsets 0, scales 1).
    residual_mm: RMS residual (mm) of the first stage's fit to the triangulated keypoints without and with
    the calibration (NaN: not tried).
    """

    offsets: np.ndarray
    bones: np.ndarray
    segment_scales: np.ndarray
    applied: bool = False
    residual_mm: tuple[float, float] = (float("nan"), float("nan"))

    @property
    def bone_names(self) -> np.ndarray:
        return np.array([SMPL24.names[b] for b in self.bones])

    @staticmethod
    def identity(
        bones: np.ndarray, residual_mm: tuple[float, float] = (float("nan"), float("nan"))
    ) -> "KeypointCalibration":
        return KeypointCalibration(
            np.zeros((len(bones), 3)), np.asarray(bones, np.int64), np.ones(len(SEGMENT_NAMES)), False, residual_mm
        )

    def record(self) -> dict:
        """For run.json: whether it was applied and the residuals that decided it."""
        rms = [None if np.isnan(r) else round(float(r), 2) for r in self.residual_mm]
        return {"applied": self.applied, "residual_3d_rms_mm": {"without": rms[0], "with": rms[1]}}


def keypoint_bones(rest_keypoints: np.ndarray, rest_joints: np.ndarray) -> np.ndarray:
    """(K, 3) rest-pose keypoints, (24, 3) rest joints (metres) -> (K,) the nearest joint of each keypoint."""
    d = np.linalg.norm(np.asarray(rest_keypoints)[:, None] - np.asarray(rest_joints)[None], axis=-1)
    return np.argmin(np.nan_to_num(d, nan=np.inf), axis=1).astype(np.int64)


def model_keypoint_bones(model, kset, device=None) -> np.ndarray:
    """(K,) the rest joint nearest to each of ``kset``'s keypoints as the body ``model`` places them
    (:func:`keypoint_bones` of the rest pose, mean shape)."""
    zeros = torch.zeros(1, 3, dtype=model.dtype, device=device)
    rest_kp, rest_j = model.keypoints_and_joints(
        zeros, torch.zeros(1, 69, dtype=model.dtype, device=device), None, None, kset
    )
    return keypoint_bones(rest_kp[0].cpu().double().numpy(), rest_j[0].cpu().double().numpy())


def chain_matrix(bones: np.ndarray, parents) -> np.ndarray:
    """(K, 24) float: 1 where joint c lies on the path from the root to keypoint k's bone (c itself included,
    the root excluded): scaling the segment that ends at c moves keypoint k."""
    A = np.zeros((len(bones), len(parents)))
    for k, b in enumerate(bones):
        c = int(b)
        while c > 0:
            A[k, c] = 1.0
            c = int(parents[c])
    return A


def segment_of_joint(num_joints: int = 24) -> np.ndarray:
    """(J,) index into SEGMENT_NAMES of the segment ending at each joint (-1 for the root)."""
    out = np.full(num_joints, -1, np.int64)
    for s, pairs in enumerate(SEGMENTS.values()):
        for _, child in pairs:
            out[child] = s
    return out


@dataclass(frozen=True)
class KeypointChains:
    """Where K keypoints ride on the skeleton, as the tensors :func:`apply_calibration` reads.

    bones: (K,) long, each keypoint's bone (its nearest rest joint); chain: (K, J) float, :func:`chain_matrix`;
    seg_of_joint: (J,) long, :func:`segment_of_joint`; parents: the J joints' parents.
    """

    bones: torch.Tensor
    chain: torch.Tensor
    seg_of_joint: torch.Tensor
    parents: tuple[int, ...]

    @staticmethod
    def of(bones: np.ndarray, parents, dtype: torch.dtype, device=None) -> "KeypointChains":
        """The tensors of (K,) int ``bones`` in the joint tree ``parents`` (J,), ``chain`` in ``dtype``, on ``device``."""
        return KeypointChains(
            torch.as_tensor(bones, device=device),
            torch.as_tensor(chain_matrix(bones, parents), dtype=dtype, device=device),
            torch.as_tensor(segment_of_joint(len(parents)), device=device),
            tuple(int(p) for p in parents),
        )


def apply_calibration(
    keypoints: torch.Tensor,
    joints: torch.Tensor,
    rotations: torch.Tensor,
    offsets: torch.Tensor,
    log_scales: torch.Tensor,
    chains: KeypointChains,
) -> torch.Tensor:
    """Calibrated keypoints (B, K, 3).

    keypoints: (B, K, 3), joints: (B, 24, 3) metres; rotations: (B, 24, 3, 3) joint frames in the world;
    offsets: (K, 3) metres; log_scales: (S,) natural log of each segment's scale; chains: where the keypoints
    ride on the skeleton (:class:`KeypointChains`).
    """
    bones, seg_of_joint = chains.bones, chains.seg_of_joint
    par = torch.as_tensor([max(int(p), 0) for p in chains.parents], device=joints.device)
    seg_vec = joints - joints[:, par]  # (B, 24, 3) posed segment ending at each joint; root: 0
    grow = torch.where(
        seg_of_joint >= 0,
        torch.exp(log_scales)[seg_of_joint.clamp_min(0)] - 1.0,
        torch.zeros_like(seg_of_joint, dtype=joints.dtype),
    )
    moved = torch.einsum("kc,bcx->bkx", chains.chain.to(joints.dtype), seg_vec * grow[None, :, None])
    turned = torch.einsum("bkxy,ky->bkx", rotations[:, bones], offsets)
    return keypoints + moved + turned


def calibration_prior(
    offsets: torch.Tensor, log_scales: torch.Tensor, offset_sd_m: float, scale_sd: float, available: torch.Tensor
) -> torch.Tensor:
    """Mean squared standardised offset over the available keypoints plus mean squared standardised log-scale."""
    off = ((offsets / offset_sd_m) ** 2).sum(-1)
    return (off * available).sum() / available.sum().clamp_min(1.0) + ((log_scales / scale_sd) ** 2).mean()
