"""The learned estimator's estimate as a per-frame prior of the fit (an "anchor").

Triangulation and the multi-view reprojection term fix a joint's rotation where the keypoints below
it are seen by two or more views. Where they are not (an occluded limb, a hidden hip, two cameras
with one of them losing the person), the fit's own priors pull towards an average pose; the anchor
pulls towards the estimator's pose for that frame instead, with a weight per frame and joint

    w[t, j] = w_anchor · c[t, j] · (1 - e[t, j]) + w_anchor · floor · c[t, j]

* e[t, j] in [0, 1], the 2D evidence of joint j's rotation: the mean over the keypoints that ride on
  the bones it turns (its children and grandchildren, :func:`informative_keypoints`) of
  min(views seeing the keypoint, 2) / 2;
* c[t, j] in (0, 4], the estimator's confidence in the joint: (sigma_ref / sigma)², with sigma the
  network's own expected error of the bones the rotation moves (:attr:`Estimate.joint_sigma`), clipped.

The loss term is w · ||R_fit - R_est||²_F summed over the 24 rotations (global orientation first)
and averaged over frames, plus w_betas · ||β - β_est||² scaled by how little the sequence shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvcap.skeletons import SMPL24_PARENTS


@dataclass(frozen=True)
class PoseAnchor:
    """The target and weights of the anchor term for T frames.

    rotations: (T, 24, 3, 3) the estimator's global orientation (world) and 23 parent-relative rotations.
    weights: (T, 24) the weight of each rotation's squared Frobenius distance.
    betas: (n,) the estimator's shape; betas_weight: the weight of ||β - betas||².
    """

    rotations: np.ndarray
    weights: np.ndarray
    betas: np.ndarray
    betas_weight: float


def informative_keypoints(bones: np.ndarray, parents=SMPL24_PARENTS) -> list[np.ndarray]:
    """For each of the 24 joints, the keypoints whose bone (nearest rest joint, (K,) ints) is a child or a
    grandchild of it: their positions fix the joint's rotation. The root's are the hips' and the spine's."""
    parents = np.asarray(parents)
    out = []
    for j in range(len(parents)):
        children = np.flatnonzero(parents == j)
        grandchildren = np.flatnonzero(np.isin(parents, children))
        near = np.concatenate([children, grandchildren])
        out.append(np.flatnonzero(np.isin(bones, near)))
    return out


def keypoint_evidence(keypoints2d: np.ndarray, min_confidence: float) -> np.ndarray:
    """(T, V, K, 3) detections -> (T, K) in [0, 1]: min(views with confidence >= min_confidence, 2) / 2."""
    conf = np.nan_to_num(np.asarray(keypoints2d)[..., 2], nan=0.0)
    return np.minimum((conf >= min_confidence).sum(1), 2) / 2.0


def anchor_weights(
    evidence: np.ndarray, joint_sigma: np.ndarray, bones: np.ndarray, available: np.ndarray, weight: float,
    floor: float = 0.05, sigma_ref_m: float = 0.05, parents=SMPL24_PARENTS,
) -> np.ndarray:
    """(T, 24) weights of the anchor (see the module text).

    evidence: (T, K) from :func:`keypoint_evidence`; joint_sigma: (T, 24) metres; bones: (K,) each keypoint's
    nearest rest joint; available: (K,) bool, keypoints the body model places (others are no evidence).
    A joint with no informative keypoint (the spine, the hands) takes the frame's mean evidence.
    """
    parents = np.asarray(parents)
    ev = np.where(np.asarray(available, bool)[None], evidence, np.nan)
    with np.errstate(invalid="ignore"):
        frame = np.nanmean(ev, axis=1) if np.isfinite(ev).any() else np.zeros(len(ev))
    frame = np.nan_to_num(frame)
    e = np.empty((len(ev), len(parents)))
    sig = np.empty_like(e)
    for j, ks in enumerate(informative_keypoints(bones, parents)):
        ks = ks[np.asarray(available, bool)[ks]]
        e[:, j] = ev[:, ks].mean(1) if len(ks) else frame
        moved = np.flatnonzero(parents == j)
        sig[:, j] = joint_sigma[:, moved].mean(1) if len(moved) else joint_sigma[:, j]
    conf = np.clip((sigma_ref_m / np.maximum(sig, 1e-3)) ** 2, 0.0, 4.0)
    return float(weight) * conf * ((1.0 - e) + float(floor))
