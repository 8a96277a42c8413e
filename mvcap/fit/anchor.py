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
estimator, since a start tens of millimetres off can leave the fit in a worse minimum. A weak joint
under a strong one takes the *world* direction of the estimate's bone (the estimate rigidly aligned to
the triangulated keypoints), not its parent-relative rotation: composed with a parent orientation
that differs from the estimate's by 20°, a hidden leg's relative rotation swings the foot 0.4 m
(issue 32: onto the other leg).

The estimate is trusted only where it agrees (:func:`gate_estimate`, issue 32): with the visible
keypoints of its frame (after a rigid alignment), with the body's left/right structure (a hidden
keypoint placed on the other side's seen one), and with the neighbouring frames where the keypoint
was seen (its distance from the seen track may grow only as fast as a limb moves). Where it does not,
that joint and those below it get no anchor and start from the triangulated keypoints' inverse
kinematics (the ``--estimator none`` behaviour there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mvcap.rotations import apply_similarity, procrustes
from mvcap.skeletons import SMPL24_PARENTS

if TYPE_CHECKING:  # for the annotations (the functions import it where they use it)
    from mvcap.body.params import BodyParams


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
    return (
        (np.asarray(evidence) >= 1.0).mean(0) >= min_share if len(evidence) else np.zeros(np.shape(evidence)[1], bool)
    )


def joint_evidence(
    evidence: np.ndarray,
    bones: np.ndarray,
    available: np.ndarray,
    parents=SMPL24_PARENTS,
    provided: np.ndarray | None = None,
) -> np.ndarray:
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


@dataclass(frozen=True)
class AnchorEvidence:
    """What the 2D shows of K keypoints over T frames, and where they ride on the body: what the anchor's weights
    (:func:`anchor_weights`) and the gate (:func:`gate_estimate`) read.

    keypoints: (T, K) in [0, 1], :func:`keypoint_evidence`. bones: (K,) each keypoint's nearest rest joint.
    available: (K,) bool, keypoints the body model places (others are no evidence). provided: (K,) bool, keypoints
    the capture gives at all (:func:`provided_keypoints`; None: all). parents: the 24 joints' parents.
    """

    keypoints: np.ndarray
    bones: np.ndarray
    available: np.ndarray
    provided: np.ndarray | None = None
    parents: tuple[int, ...] = SMPL24_PARENTS

    @property
    def given(self) -> np.ndarray:
        """(K,) bool: the keypoints the body model places and the capture gives."""
        available = np.asarray(self.available, bool)
        return available if self.provided is None else available & np.asarray(self.provided, bool)

    def joints(self) -> np.ndarray:
        """(T, 24) in [0, 1]: the evidence of each joint's rotation (:func:`joint_evidence`)."""
        return joint_evidence(self.keypoints, self.bones, self.available, self.parents, self.provided)


def anchor_weights(
    evidence: AnchorEvidence, joint_sigma: np.ndarray, weight: float, floor: float = 0.0, sigma_ref_m: float = 0.05
) -> np.ndarray:
    """(T, 24) weights of the anchor (see the module text).

    evidence: the keypoints' 2D evidence and bones (the joints' evidence, :meth:`AnchorEvidence.joints`);
    joint_sigma: (T, 24) the estimator's expected joint errors, metres; weight, floor, sigma_ref_m: ``w_anchor``,
    ``anchor_floor`` and ``anchor_sigma_ref_m`` of :class:`mvcap.fit.refine.RefineConfig`.
    """
    parents = np.asarray(evidence.parents)
    e = evidence.joints()
    sig = np.empty_like(e)
    for j in range(len(parents)):
        moved = np.flatnonzero(parents == j)  # the bones this rotation turns
        sig[:, j] = joint_sigma[:, moved].mean(1) if len(moved) else joint_sigma[:, j]
    conf = np.clip((sigma_ref_m / np.maximum(sig, 1e-3)) ** 2, 0.0, 4.0)
    return float(weight) * conf * ((1.0 - e) + float(floor))


def blend_start(
    ik: "BodyParams",
    estimate: "BodyParams",
    evidence: np.ndarray,
    pelvis_valid: np.ndarray,
    rest_shift: np.ndarray,
    threshold: float = 0.3,
    keep: np.ndarray | None = None,
    align: np.ndarray | None = None,
) -> tuple["BodyParams", np.ndarray]:
    """The fit's start and the rotations it took from the estimate.

    Each rotation comes from the inverse kinematics ``ik`` where its joint evidence ((T, 24),
    :func:`joint_evidence`) reaches ``threshold`` or the gate rejects the estimate (``keep`` (T, 24) bool,
    :func:`gate_estimate`; None: all kept), else from the estimator's ``estimate``, re-parented
    (:func:`reparented`, with ``align`` (T, 3, 3), None: identity) so that its bone points where the aligned
    estimate's does; the translation of ``ik`` (mean shape) where the triangulated pelvis is valid ((T,) bool),
    else the estimate's moved to the mean shape by ``rest_shift`` = J0(β_est) - J0(0) (3,) metres; β of ``ik``.
    Returns (the start, (T, 24, 3, 3) its rotations: global orientation and parent-relative).
    """
    from mvcap.body.params import BodyParams
    from mvcap.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np

    T = ik.n_frames
    take = evidence < threshold
    if keep is not None:
        take &= np.asarray(keep, bool)

    def mats(p: BodyParams) -> np.ndarray:  # (T, 24, 3, 3) the local rotations of ``p``
        return axis_angle_to_matrix_np(
            np.concatenate([p.global_orient[:, None], p.body_pose], 1).reshape(-1, 3)
        ).reshape(T, 24, 3, 3)

    align = np.broadcast_to(np.eye(3), (T, 3, 3)) if align is None else np.asarray(align, np.float64)
    rot = reparented(mats(ik), mats(estimate), take, align)
    aa = matrix_to_axis_angle_np(rot.reshape(-1, 3, 3)).reshape(T, 24, 3)
    aa = np.where(
        take[..., None], aa, np.concatenate([ik.global_orient[:, None], ik.body_pose], 1)
    )  # ik's untouched, bit for bit
    transl = np.where(np.asarray(pelvis_valid, bool)[:, None], ik.transl, estimate.transl + rest_shift)
    return BodyParams(aa[:, 0].copy(), aa[:, 1:].copy(), np.asarray(ik.betas, np.float64).copy(), transl), rot


@dataclass(frozen=True)
class AnchorGate:
    """Where the estimate is trusted, for T frames and K keypoints (:func:`gate_estimate`).

    keep: (T, 24) bool, the joints whose rotation may come from the estimate (start and anchor).
    align: (T, 3, 3) rotations (world -> world) that best align the estimate's seen keypoints with the
    triangulated ones (identity where fewer than 3 are seen).
    visible_rms_m: (T,) the aligned estimate's RMS distance from the seen triangulated keypoints, metres (NaN: unchecked).
    disagree: (T,) bool, frames whose visible keypoints the estimate does not explain (every joint gated).
    mirrored: (T, K) bool, hidden keypoints the estimate places on the other side's seen keypoint.
    jumped: (T, K) bool, hidden keypoints off their seen track, or in a run of frames the estimate lost them in.
    hidden: (T, K) bool, keypoints the capture gives but not two views see in that frame.
    """

    keep: np.ndarray
    align: np.ndarray
    visible_rms_m: np.ndarray
    disagree: np.ndarray
    mirrored: np.ndarray
    jumped: np.ndarray
    hidden: np.ndarray

    def shape_trust(self) -> float:
        """In [0, 1]: the share of the checked frames whose visible keypoints the estimate explains, times the share of
        the hidden keypoint-frames it was not refused for; 0 when either is not most of them (its shape is worth no
        more than its pose)."""
        checked = np.isfinite(self.visible_rms_m)
        agree = 1.0 - float(self.disagree[checked].mean()) if checked.any() else 1.0
        trusted = 1.0 - float((self.mirrored | self.jumped)[self.hidden].mean()) if self.hidden.any() else 1.0
        return agree * trusted if agree > 0.5 and trusted > 0.5 else 0.0

    def restricted(self, frames: np.ndarray) -> "AnchorGate":
        """This gate with the frames outside ``frames`` ((T,) bool) unchecked: kept, unaligned, no test failed."""
        on = np.asarray(frames, bool)
        return AnchorGate(
            self.keep | ~on[:, None],
            np.where(on[:, None, None], self.align, np.eye(3)),
            np.where(on, self.visible_rms_m, np.nan),
            self.disagree & on,
            self.mirrored & on[:, None],
            self.jumped & on[:, None],
            self.hidden & on[:, None],
        )

    def record(self, weak: np.ndarray | None = None) -> dict:
        """Counts for run.json: frames checked and failing each test; with ``weak`` ((T, 24) bool, the joints the
        estimate would have posed), the joint-frames gated among them."""
        checked = np.isfinite(self.visible_rms_m)
        out = {
            "frames_checked": int(checked.sum()),
            "visible_rms_mm_median": round(1000 * float(np.median(self.visible_rms_m[checked])), 1)
            if checked.any()
            else None,
            "frames_disagreeing": int(self.disagree.sum()),
            "keypoint_frames_hidden": int(self.hidden.sum()),
            "keypoint_frames_on_other_side": int(self.mirrored.sum()),
            "keypoint_frames_off_track": int(self.jumped.sum()),
        }
        if weak is not None:
            w = np.asarray(weak, bool)
            out["joint_frames_weak"] = int(w.sum())
            out["joint_frames_gated"] = int((w & ~self.keep).sum())
            out["frames_gated"] = int((w & ~self.keep).any(1).sum())
        return out


@dataclass(frozen=True)
class GateSettings:
    """The tolerances of :func:`gate_estimate` (what each one checks is told there).

    max_visible_rms_m: metres, the aligned estimate's RMS distance from the seen keypoints; side_margin_m: metres,
    the least distance of a hidden keypoint from its seen mirror; track_tolerance_m (metres) and track_speed_m_s
    (m/s): how far a hidden keypoint may leave its seen track; max_sigma_rise: the rise of the network's own expected
    error over a hidden run that says it lost the limb; neighbours_s: seconds around a hidden run its seen frames
    are taken from.
    """

    max_visible_rms_m: float = 0.06
    side_margin_m: float = 0.05
    track_tolerance_m: float = 0.1
    track_speed_m_s: float = 1.5
    max_sigma_rise: float = 1.25
    neighbours_s: float = 0.5


def gate_estimate(
    estimate_keypoints: np.ndarray,
    keypoints3d: np.ndarray,
    evidence: AnchorEvidence,
    flip: np.ndarray,
    fps: float,
    joint_sigma: np.ndarray | None = None,
    settings: GateSettings = GateSettings(),
) -> AnchorGate:
    """Check the estimate against what was seen, per frame and keypoint (see the module text).

    estimate_keypoints: (T, K, 3) the estimate's keypoints, metres, world; keypoints3d: (T, K, 4) triangulated
    + quality (NaN where missing); evidence: the keypoints' 2D evidence, bones, and which of them the body model
    places and the capture gives (:class:`AnchorEvidence`, ``provided`` set); flip: (K,) the keypoint set's
    left/right permutation; fps: frames per second; joint_sigma: (T, 24) the estimator's expected joint errors,
    metres (None: no confidence check); settings: the tolerances below.

    * visible: after a rigid alignment (rotation + translation) of the estimate's seen keypoints (two
      views, triangulated) onto the triangulation, their RMS distance must be <= ``max_visible_rms_m``;
    * left/right: a hidden keypoint whose mirror is seen is rejected when it lies nearer that seen
      mirror than ``max(side_margin_m, the estimate's own mirror keypoint's distance from it)``;
    * the neighbouring frames, per run of frames a keypoint is hidden in, when it is seen within
      ``neighbours_s`` of the run (a keypoint never seen near it is not checked): the whole run is
      rejected when the estimate leaves the seen track at the run's ends (further than
      ``track_tolerance_m`` + one frame at ``track_speed_m_s``), or when the estimator's own expected error
      of the keypoint's bone rises more than ``max_sigma_rise`` times over the run against those seen
      frames (the network says it lost the limb); inside the run, a frame is rejected where the estimate
      lies further than ``track_tolerance_m + track_speed_m_s · Δt`` from the linear interpolation of the
      seen positions (Δt seconds to the nearer seen frame).

    A joint is kept where its frame agrees, none of the keypoints on the bones it turns (its children's) failed,
    and its parent is kept (a gated joint takes those below it along); and none of the keypoints its evidence
    counts (:func:`informative_keypoints`; every keypoint of the frame for a joint without any, the spine's)
    failed, since a joint made weak only by a refused keypoint would be anchored to the same wrong estimate.
    """
    est = np.asarray(estimate_keypoints, np.float64)
    tri = np.asarray(keypoints3d, np.float64)[..., :3]
    given = evidence.given
    seen = (np.asarray(evidence.keypoints) >= 1.0) & np.isfinite(tri).all(-1) & np.isfinite(est).all(-1) & given[None]
    hidden = given[None] & ~seen
    R, aligned, rms = _aligned_estimate(est, tri, seen)
    disagree = np.isfinite(rms) & (rms > settings.max_visible_rms_m)
    mirrored = _on_other_side(aligned, np.nan_to_num(tri), seen, hidden, given, flip, settings.side_margin_m)
    jumped = _off_track(aligned, tri, seen, given, evidence.bones, fps, joint_sigma, settings)
    keep = _kept_joints(mirrored | jumped, disagree, evidence)
    return AnchorGate(keep, R, rms, disagree, mirrored, jumped, hidden)


def _aligned_estimate(est: np.ndarray, tri: np.ndarray, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The estimate rigidly aligned onto the seen triangulated keypoints, frame by frame.

    est, tri: (T, K, 3) metres (NaN where missing); seen: (T, K) bool, the keypoints the alignment uses. Returns
    ((T, 3, 3) rotations, identity where fewer than 3 are seen; (T, K, 3) the aligned estimate, metres; (T,) RMS
    distance of its seen keypoints from the triangulated ones, metres, NaN where fewer than 3 are seen).
    """
    T = len(est)
    w = seen.astype(np.float64)
    x, y = np.nan_to_num(est), np.nan_to_num(tri)
    _, R, t = procrustes(x, y, scale=False, weights=w)
    enough = seen.sum(1) >= 3
    R = np.where(enough[:, None, None], R, np.eye(3))
    aligned = apply_similarity(x, np.ones(T), R, np.where(enough[:, None], t, 0.0))
    d2 = ((aligned - y) ** 2).sum(-1)
    rms = np.where(enough, np.sqrt((w * d2).sum(1) / np.maximum(w.sum(1), 1.0)), np.nan)
    return R, aligned, rms


def _on_other_side(
    aligned: np.ndarray,
    tri: np.ndarray,
    seen: np.ndarray,
    hidden: np.ndarray,
    given: np.ndarray,
    flip: np.ndarray,
    side_margin_m: float,
) -> np.ndarray:
    """(T, K) bool: hidden keypoints the aligned estimate ((T, K, 3) metres) places on their seen mirror in ``tri``
    ((T, K, 3) metres, 0 where missing), nearer it than ``max(side_margin_m, its own mirror's distance from it)``."""
    T, K = seen.shape
    flip = np.asarray(flip)
    mirrored = np.zeros((T, K), bool)
    for k in np.flatnonzero(given & (flip != np.arange(K))):
        m = flip[k]
        other = np.linalg.norm(aligned[:, k] - tri[:, m], axis=-1)
        own = np.linalg.norm(aligned[:, m] - tri[:, m], axis=-1)
        mirrored[:, k] = hidden[:, k] & seen[:, m] & (other < np.maximum(side_margin_m, own))
    return mirrored


def _off_track(
    aligned: np.ndarray,
    tri: np.ndarray,
    seen: np.ndarray,
    given: np.ndarray,
    bones: np.ndarray,
    fps: float,
    joint_sigma: np.ndarray | None,
    settings: GateSettings,
) -> np.ndarray:
    """(T, K) bool: hidden keypoints (``given`` (K,) bool, not ``seen`` (T, K) bool) of the aligned estimate ((T, K, 3)
    metres) off the track the triangulation (``tri`` (T, K, 3) metres) saw them on, or in a run of hidden frames the
    estimate lost them in (the neighbouring frames' checks of :func:`gate_estimate`; ``bones`` (K,) the keypoints'
    nearest rest joints, whose ``joint_sigma`` (T, 24) metres is checked)."""
    T, K = seen.shape
    hidden = given[None] & ~seen
    jumped = np.zeros((T, K), bool)
    unsure = np.zeros((T, K), bool)
    frames = np.arange(T)
    near = max(int(round(settings.neighbours_s * fps)), 1)
    edge = settings.track_tolerance_m + settings.track_speed_m_s / float(fps)
    for k in np.flatnonzero(given):
        ok = seen[:, k]
        if not ok.any() or ok.all():
            continue
        good = np.flatnonzero(ok)
        before = np.maximum.accumulate(np.where(ok, frames, -1))
        after = np.minimum.accumulate(np.where(ok, frames, T)[::-1])[::-1]
        gap = np.minimum(np.where(before >= 0, frames - before, T), np.where(after < T, after - frames, T)) / float(fps)
        track = np.stack([np.interp(frames, good, tri[good, k, c]) for c in range(3)], -1)
        off = np.linalg.norm(aligned[:, k] - track, axis=-1)
        jumped[:, k] = hidden[:, k] & (off > settings.track_tolerance_m + settings.track_speed_m_s * gap)
        runs = np.flatnonzero(
            np.diff(np.concatenate([[0], (~ok).astype(int), [0]]))
        )  # starts and ends of the unseen runs
        for a, b in zip(runs[::2], runs[1::2]):
            nb = good[(good >= a - near) & (good < b + near)]
            if not len(nb):
                continue
            ends = [f for f, has in ((a, a > 0), (b - 1, b < T)) if has]
            lost = any(off[f] > edge for f in ends)
            if joint_sigma is not None:
                sig = np.asarray(joint_sigma, np.float64)[:, bones[k]]
                lost |= bool(np.median(sig[a:b]) > settings.max_sigma_rise * np.median(sig[nb]))
            if lost:
                unsure[a:b, k] = hidden[a:b, k]
    return jumped | unsure


def _kept_joints(bad: np.ndarray, disagree: np.ndarray, evidence: AnchorEvidence) -> np.ndarray:
    """(T, 24) bool, the joints whose rotation may come from the estimate, from the refused keypoints (``bad``
    (T, K) bool) and the frames whose visible keypoints disagree ((T,) bool); the rule is :func:`gate_estimate`'s."""
    T = len(bad)
    bones, given = evidence.bones, evidence.given
    parents = np.asarray(evidence.parents)
    keep = np.ones((T, len(parents)), bool)
    for j in range(len(parents)):
        ks = np.flatnonzero(np.isin(bones, np.flatnonzero(parents == j)))  # the keypoints on the bones j turns
        keep[:, j] = ~disagree & ~bad[:, ks].any(1)
        if parents[j] >= 0:
            keep[:, j] &= keep[:, parents[j]]
    refused = bad.any(1)
    for j, ks in enumerate(
        informative_keypoints(bones, parents)
    ):  # a joint made weak by a refused keypoint: no anchor either
        ks = ks[given[ks]]
        keep[:, j] &= ~(bad[:, ks].any(1) if len(ks) else refused)  # (the spine, the hands: weak by the frame's mean)
    return keep


def chain_rotations(rotations: np.ndarray, parents=SMPL24_PARENTS) -> np.ndarray:
    """(T, 24, 3, 3) global orientation and parent-relative rotations -> (T, 24, 3, 3) world rotations."""
    out = np.empty_like(rotations)
    for j, p in enumerate(parents):
        out[:, j] = rotations[:, j] if p < 0 else out[:, p] @ rotations[:, j]
    return out


def reparented(
    start: np.ndarray, estimate: np.ndarray, take: np.ndarray, align: np.ndarray, parents=SMPL24_PARENTS
) -> np.ndarray:
    """Rotations that take the estimate's world bone directions where ``take`` ((T, 24) bool) and ``start``'s elsewhere.

    start, estimate: (T, 24, 3, 3) global orientation + parent-relative rotations; align: (T, 3, 3) the
    rotation that aligns the estimate with the triangulation (:class:`AnchorGate`). Returns (T, 24, 3, 3): a
    taken joint's world rotation is ``align @`` the estimate's; the others keep ``start``'s relative rotation.
    """
    take = np.asarray(take, bool)
    G_est = align[:, None] @ chain_rotations(estimate, parents)
    out = start.copy()
    G = np.empty_like(start)
    for j, p in enumerate(parents):
        if p < 0:
            out[:, j] = np.where(take[:, j, None, None], G_est[:, j], start[:, j])
            G[:, j] = out[:, j]
            continue
        rel = np.swapaxes(G[:, p], -1, -2) @ G_est[:, j]
        out[:, j] = np.where(take[:, j, None, None], rel, start[:, j])
        G[:, j] = G[:, p] @ out[:, j]
    return out
