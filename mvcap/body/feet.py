"""The contact points of the feet: a heel point and a forefoot point under each foot, on any SMPL-format model.

Gait analysis (:mod:`mvcap.gait`) and the synthetic walks' truth (:mod:`mvcap.synth.walk`) need the points of the
sole that touch the floor, not the landmarks a detector marks (BlazePose's ``left_heel`` is the back of the heel,
several centimetres above the sole on the default model). They are chosen on the model's rest mesh (model frame:
+y up, the body facing +z), from the geometry only, so the same rule serves the default model and SMPL:

* the foot's vertices are those skinned mostly to its ankle or foot joint;
* the heel point is the lowest of them in the rear quarter of the foot's length;
* the forefoot point is the lowest of them between 65 % and 85 % of that length from the back (under the
  metatarsal heads, behind the toes).
"""

from __future__ import annotations

import numpy as np
import torch

from mvcap.skeletons import SMPL24

#: the contact points, in the order of :func:`contact_vertices` and of every (..., 4, 3) array of them
CONTACT_POINTS = ("left_heel", "left_forefoot", "right_heel", "right_forefoot")
#: the heel region's share of the foot's length from its back; the forefoot region's start and end
HEEL_SHARE, FOREFOOT_FROM, FOREFOOT_TO = 0.25, 0.65, 0.85


def contact_vertices(model) -> np.ndarray:
    """(4,) int64 vertex indices of :data:`CONTACT_POINTS` on ``model`` (a :class:`mvcap.body.BodyModel`), chosen
    on its mean-shape rest mesh as the module docstring says."""
    rest = model.rest_vertices(torch.zeros(1, model.num_betas))[0].double().cpu().numpy()  # (V, 3) metres
    part = model.lbs_weights.argmax(1).cpu().numpy()
    out = []
    for side in ("left", "right"):
        foot = np.flatnonzero(np.isin(part, [SMPL24.index(f"{side}_ankle"), SMPL24.index(f"{side}_foot")]))
        z = rest[foot, 2]
        share = (z - z.min()) / max(z.max() - z.min(), 1e-9)
        for region in (share <= HEEL_SHARE, (share >= FOREFOOT_FROM) & (share <= FOREFOOT_TO)):
            cand = foot[region]
            out.append(int(cand[np.argmin(rest[cand, 1])]))
    return np.asarray(out, np.int64)


def contact_points(model, global_orient, body_pose, betas, transl, chunk: int = 256) -> np.ndarray:
    """(T, 4, 3) float64 world metres: :data:`CONTACT_POINTS` of the body posed by (T, 3), (T, 23, 3) or (T, 69),
    (n,), (T, 3) parameters (:meth:`mvcap.body.BodyModel.posed`), ``chunk`` frames at a time."""
    idx = contact_vertices(model)
    T = len(global_orient)
    out = np.empty((T, len(idx), 3))
    for a in range(0, T, chunk):
        b = min(T, a + chunk)
        out[a:b] = model.posed(global_orient[a:b], body_pose[a:b], betas, transl[a:b])[0][:, idx]
    return out
