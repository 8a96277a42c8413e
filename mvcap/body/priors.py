"""Pose and shape priors (differentiable, torch). Lower is more plausible.

Pose prior, two kinds:

- :class:`GMMPosePrior`: SMPLify's 8-component Gaussian mixture over the 69
  body-pose axis-angle values (``gmm_08.pkl`` with ``means`` (8, 69),
  ``covars`` (8, 69, 69), ``weights`` (8,)), read with the restricted
  unpickler. Returns the negative log-likelihood (up to a constant).
- :class:`JointLimitPrior`, the built-in default: a squared hinge on each joint's
  axis-angle components outside anatomical ranges, plus a soft quadratic pull
  toward a mean pose.

The ranges (:data:`JOINT_LIMITS_DEG`) come from the AAOS normal range-of-motion
tables (American Academy of Orthopaedic Surgeons, "Joint Motion: Method of
Measuring and Recording", 1965; the values reproduced in e.g. Norkin & White,
"Measurement of Joint Motion", appendix A). They are written per SMPL joint as
bounds on the local axis-angle components (x, y, z) in the rest (T-pose) frame
(+x to the body's left, +y up, +z forward), for the body's left side; the right
side is the mirror image (y and z negated and swapped). Per-axis bounds on
axis-angle are a first-order approximation of Euler-angle limits, good for
moderate rotations. Mapping of motions to axes (left side):

- hip: flexion = -x (AAOS 120 deg), extension = +x (30), abduction = +z (45),
  adduction = -z (30), internal/external rotation = -/+ y (45 / 45);
- knee: flexion = +x (135), hyperextension -x (10, allowed slack);
- ankle: plantarflexion = +x (50), dorsiflexion = -x (20), inversion -z (35),
  eversion +z (15);
- toes (SMPL "foot"): flexion +x (40), extension -x (70);
- spine1..3: each a third of thoraco-lumbar flexion (80) / extension (25) on +/-x,
  lateral bending (35) on z, rotation (45) on y;
- neck, head: each half of cervical flexion/extension (45/45), lateral bending
  (45) and rotation (60);
- collar (shoulder girdle): elevation +z (40), depression -z (10), pro/retraction y (20);
- shoulder (from the T-pose, arm horizontal): up to 90 deg more abduction (+z) and 100 down
  (-z, arm at the side and a little across), horizontal flexion -y (135), horizontal
  extension +y (45), rotation about the arm x (+-90);
- elbow: flexion -y (150), hyperextension +y (10), pronation/supination x (80);
- wrist: flexion -z (80), extension +z (70), radial / ulnar deviation -/+ y (20 / 30);
- hand (finger base): flexion -z (90), extension +z (30).

Shape prior: :func:`shape_prior` = ||beta||^2 (betas are unit-variance by construction).
"""

from __future__ import annotations

import math
import os

import numpy as np
import torch

from mvcap.body.safe_pickle import load_pickle
from mvcap.errors import MvcapInputError
from mvcap.skeletons import SMPL24

# Left-side (and central) joints: (x_lo, x_hi, y_lo, y_hi, z_lo, z_hi) in degrees.
JOINT_LIMITS_DEG: dict[str, tuple[float, float, float, float, float, float]] = {
    "left_hip": (-120, 30, -45, 45, -30, 45),
    "left_knee": (-10, 135, -20, 20, -10, 10),
    "spine1": (-25 / 3, 80 / 3, -15, 15, -35 / 3, 35 / 3),
    "left_ankle": (-20, 50, -25, 25, -35, 15),
    "spine2": (-25 / 3, 80 / 3, -15, 15, -35 / 3, 35 / 3),
    "spine3": (-25 / 3, 80 / 3, -15, 15, -35 / 3, 35 / 3),
    "left_foot": (-70, 40, -10, 10, -10, 10),
    "neck": (-22.5, 22.5, -30, 30, -22.5, 22.5),
    "left_collar": (-15, 15, -20, 20, -10, 40),
    "head": (-22.5, 22.5, -30, 30, -22.5, 22.5),
    "left_shoulder": (-90, 90, -135, 45, -100, 90),
    "left_elbow": (-80, 80, -150, 10, -10, 10),
    "left_wrist": (-30, 30, -20, 30, -80, 70),
    "left_hand": (-15, 15, -15, 15, -90, 30),
}

#: Mean pose the default prior pulls toward (degrees, left side; right mirrored):
#: arms lowered 70 deg from the T-pose, elbows and knees a little flexed.
MEAN_POSE_DEG: dict[str, tuple[float, float, float]] = {
    "left_shoulder": (0.0, 0.0, -70.0),
    "left_elbow": (0.0, -15.0, 0.0),
    "left_knee": (5.0, 0.0, 0.0),
}

_BODY_JOINTS = SMPL24.names[1:]  # SMPL joints 1..23, the order of body_pose


def _limits_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo = np.zeros((23, 3))
    hi = np.zeros((23, 3))
    mean = np.zeros((23, 3))
    for i, name in enumerate(_BODY_JOINTS):
        right = name.startswith("right_")
        key = "left_" + name[6:] if right else name
        x0, x1, y0, y1, z0, z1 = JOINT_LIMITS_DEG[key]
        m = MEAN_POSE_DEG.get(key, (0.0, 0.0, 0.0))
        if right:  # mirror across x = 0: (x, y, z) -> (x, -y, -z)
            y0, y1, z0, z1 = -y1, -y0, -z1, -z0
            m = (m[0], -m[1], -m[2])
        lo[i], hi[i], mean[i] = (x0, y0, z0), (x1, y1, z1), m
    return np.radians(lo), np.radians(hi), np.radians(mean)


def _as_axis_angle(body_pose: torch.Tensor) -> torch.Tensor:
    if body_pose.ndim == 2 and body_pose.shape[1] == 69:
        body_pose = body_pose.reshape(-1, 23, 3)
    if body_pose.ndim != 3 or body_pose.shape[1:] != (23, 3):
        raise MvcapInputError(f"body_pose: expected (B, 23, 3) or (B, 69) axis-angle, got {tuple(body_pose.shape)}")
    return body_pose


class JointLimitPrior(torch.nn.Module):
    """Anatomical joint-limit prior with a pull toward a mean pose (the default pose prior).

    forward(body_pose (B, 23, 3) or (B, 69) axis-angle, radians) -> (B,)
    = sum over joints and axes of hinge^2 (radians^2) + pull_weight * ||theta - mean||^2.
    """

    def __init__(self, pull_weight: float = 0.01) -> None:
        super().__init__()
        lo, hi, mean = _limits_table()
        self.register_buffer("lower", torch.as_tensor(lo), persistent=False)
        self.register_buffer("upper", torch.as_tensor(hi), persistent=False)
        self.register_buffer("mean_pose", torch.as_tensor(mean), persistent=False)
        self.pull_weight = float(pull_weight)

    def forward(self, body_pose: torch.Tensor) -> torch.Tensor:
        x = _as_axis_angle(body_pose)
        lo, hi, mu = (t.to(x.dtype) for t in (self.lower, self.upper, self.mean_pose))
        hinge = torch.relu(lo - x) + torch.relu(x - hi)
        return (hinge**2).sum((1, 2)) + self.pull_weight * ((x - mu) ** 2).sum((1, 2))


class GMMPosePrior(torch.nn.Module):
    """SMPLify's Gaussian-mixture pose prior.

    means: (M, 69); covars: (M, 69, 69); weights: (M,). forward(body_pose (B, 69)
    or (B, 23, 3) axis-angle) -> (B,) negative log-likelihood of the mixture up to
    an additive constant (computed with logsumexp, smooth everywhere).
    """

    def __init__(self, means: np.ndarray, covars: np.ndarray, weights: np.ndarray) -> None:
        super().__init__()
        means, covars, weights = (np.asarray(a, np.float64) for a in (means, covars, weights))
        M, D = means.shape
        prec = np.linalg.inv(covars)
        _, logdet = np.linalg.slogdet(covars)
        log_w = np.log(weights / weights.sum()) - 0.5 * logdet - 0.5 * D * math.log(2 * math.pi)
        self.register_buffer("means", torch.as_tensor(means), persistent=False)
        self.register_buffer("precisions", torch.as_tensor(prec), persistent=False)
        self.register_buffer("log_coeffs", torch.as_tensor(log_w - log_w.max()), persistent=False)

    def forward(self, body_pose: torch.Tensor) -> torch.Tensor:
        x = _as_axis_angle(body_pose).reshape(-1, 69)
        d = x[:, None, :] - self.means.to(x.dtype)  # (B, M, 69)
        maha = torch.einsum("bmi,mij,bmj->bm", d, self.precisions.to(x.dtype), d)
        return -torch.logsumexp(self.log_coeffs.to(x.dtype) - 0.5 * maha, dim=1)


def load_gmm_prior(path: str | os.PathLike) -> GMMPosePrior:
    """Read SMPLify's ``gmm_08.pkl`` (a dict with means, covars, weights) with the restricted unpickler."""
    raw = load_pickle(path)
    if not isinstance(raw, dict):
        raise MvcapInputError(f"{path}: expected a pickled dict with means/covars/weights, got {type(raw).__name__}")
    for key in ("means", "covars", "weights"):
        if key not in raw:
            raise MvcapInputError(f"{path}: missing key '{key}' (a GMM pose prior needs means, covars, weights)")
    means, covars, weights = (np.asarray(raw[k], np.float64) for k in ("means", "covars", "weights"))
    M = len(weights)
    if means.shape != (M, 69) or covars.shape != (M, 69, 69):
        raise MvcapInputError(
            f"{path}: key 'means' / 'covars' have shapes {means.shape} / {covars.shape}, expected ({M}, 69) / ({M}, 69, 69)"
        )
    if np.any(weights <= 0) or np.any(np.linalg.eigvalsh(covars) <= 0):
        raise MvcapInputError(f"{path}: key 'weights' must be positive and 'covars' positive definite")
    return GMMPosePrior(means, covars, weights)


def load_pose_prior(path: str | os.PathLike | None = None) -> torch.nn.Module:
    """``--pose-prior PATH`` (a GMM pickle) or, with None, the built-in :class:`JointLimitPrior`."""
    return JointLimitPrior() if path is None else load_gmm_prior(path)


def shape_prior(betas: torch.Tensor) -> torch.Tensor:
    """(B, n) -> (B,) = ||beta||^2."""
    return (betas**2).sum(-1)
