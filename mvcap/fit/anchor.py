"""The learned estimator's estimate as a per-frame prior of the fit (an "anchor").

Triangulation and the multi-view reprojection term fix a joint's rotation where the keypoints below
it are seen by two or more views. Where they are not (an occluded limb, a hidden hip, two cameras
with one of them losing the person), the fit's own priors pull towards an average pose; the anchor
pulls towards the estimator's pose for that frame instead, with a weight per frame and joint

    w[t, j] = w_anchor · c[t, j] · (1 - e[t, j] + floor)

* e[t, j] in [0, 1], the 2D evidence of joint j's rotation: the mean over the keypoints that ride on
  the bones it turns (its children and grandchildren, :func:`informative_keypoints`) of
  min(views seeing the keypoint, 2) / 2, over the keypoints the capture gives at all
  (:func:`provided_keypoints`; 0 when it gives none of them);
* c[t, j] in (0, 4], the estimator's confidence in the joint: (sigma_ref / sigma)², with sigma the
  network's own expected error of the bones the rotation moves (:attr:`Estimate.joint_sigma`), clipped.

The loss term is w · ||R_fit - R_est||²_F summed over the 24 rotations (global orientation first)
and averaged over frames, plus w_betas · ||β - β_est||² scaled by how little the sequence shows.

The fit also *starts* from the estimate where the evidence is weak (:func:`blend_start`): a joint whose
rotation the triangulated keypoints fix starts from their inverse kinematics, as without the
estimator, since a start tens of millimetres off can leave the fit in a worse minimum.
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


def provided_keypoints(evidence: np.ndarray, min_share: float = 0.1) -> np.ndarray:
    """(T, K) keypoint evidence -> (K,) bool: the keypoints two views give in at least ``min_share`` of the frames.

    A keypoint the capture never gives (the source lacks it, or the data leave it out: Panoptic's
    feet) says nothing about the joints above it, rather than being evidence that they are unseen."""
    return (np.asarray(evidence) >= 1.0).mean(0) >= min_share if len(evidence) else np.zeros(np.shape(evidence)[1], bool)


def joint_evidence(evidence: np.ndarray, bones: np.ndarray, available: np.ndarray, parents=SMPL24_PARENTS,
                   provided: np.ndarray | None = None) -> np.ndarray:
    """(T, K) keypoint evidence (:func:`keypoint_evidence`) -> (T, 24) the evidence of each joint's rotation:
    the mean over its informative keypoints (:func:`informative_keypoints`) that the body model places
    (``available`` (K,) bool) and the capture gives (``provided`` (K,) bool, :func:`provided_keypoints`;
    None: all); 0 where the capture gives none of them (a limb never seen); a joint without informative
    keypoints in the set (the spine, the hands) takes the frame's mean."""
    available = np.asarray(available, bool)
    provided = available if provided is None else available & np.asarray(provided, bool)
    ev = np.where(provided[None], evidence, np.nan)
    frame = np.nan_to_num(np.nanmean(ev, axis=1)) if provided.any() else np.zeros(len(ev))
    out = np.empty((len(ev), len(parents)))
    for j, ks in enumerate(informative_keypoints(bones, parents)):
        ks = ks[available[ks]]
        given = ks[provided[ks]]
        out[:, j] = frame if not len(ks) else ev[:, given].mean(1) if len(given) else 0.0
    return out


def anchor_weights(
    evidence: np.ndarray, joint_sigma: np.ndarray, bones: np.ndarray, available: np.ndarray, weight: float,
    floor: float = 0.0, sigma_ref_m: float = 0.05, parents=SMPL24_PARENTS, provided: np.ndarray | None = None,
) -> np.ndarray:
    """(T, 24) weights of the anchor (see the module text).

    evidence: (T, K) from :func:`keypoint_evidence`; joint_sigma: (T, 24) metres; bones: (K,) each keypoint's
    nearest rest joint; available: (K,) bool, keypoints the body model places (others are no evidence);
    provided: (K,) bool, keypoints the capture gives at all (:func:`joint_evidence`).
    """
    parents = np.asarray(parents)
    e = joint_evidence(evidence, bones, available, parents, provided)
    sig = np.empty_like(e)
    for j in range(len(parents)):
        moved = np.flatnonzero(parents == j)  # the bones this rotation turns
        sig[:, j] = joint_sigma[:, moved].mean(1) if len(moved) else joint_sigma[:, j]
    conf = np.clip((sigma_ref_m / np.maximum(sig, 1e-3)) ** 2, 0.0, 4.0)
    return float(weight) * conf * ((1.0 - e) + float(floor))


def blend_start(ik: "BodyParams", estimate: "BodyParams", evidence: np.ndarray, pelvis_valid: np.ndarray, rest_shift: np.ndarray,
                threshold: float = 0.3) -> "BodyParams":
    """The fit's start: each rotation from the inverse kinematics ``ik`` where its joint evidence
    ((T, 24), :func:`joint_evidence`) reaches ``threshold``, else from the estimator's ``estimate``;
    the translation of ``ik`` (mean shape) where the triangulated pelvis is valid ((T,) bool), else the
    estimate's moved to the mean shape by ``rest_shift`` = J0(β_est) - J0(0) (3,) metres; β of ``ik``."""
    from mvcap.body.params import BodyParams

    strong = evidence >= threshold
    go = np.where(strong[:, :1], ik.global_orient, estimate.global_orient)
    pose = np.where(strong[:, 1:, None], ik.body_pose, estimate.body_pose)
    transl = np.where(np.asarray(pelvis_valid, bool)[:, None], ik.transl, estimate.transl + rest_shift)
    return BodyParams(go, pose, np.asarray(ik.betas, np.float64).copy(), transl)
