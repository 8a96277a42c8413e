"""EasyMocap-style SMPL parameters: one JSON file per frame, ``folder/000000.json``.

Each file is a list with one person (an empty list for a frame without a fit)::

    [{"id": 0, "Rh": [[rx, ry, rz]], "Th": [[tx, ty, tz]],
      "poses": [[0, 0, 0, p3, ..., p71]], "shapes": [[b0, ..., b9]]}]

EasyMocap keeps the global orientation out of ``poses``: its body model poses
the body with ``poses`` (first three zero) at the origin of the model frame,
then applies ``X' = R(Rh) @ X_body + Th`` about that origin. SMPL (and smplx,
and smpl.npz) rotate about the pelvis joint instead:
``X' = R0 @ (X_body - J0) + J0 + transl``, with J0 the shaped rest pelvis.
The two agree when

    Rh = global_orient,        Th = transl + J0 - R(Rh) @ J0,

which is what :func:`write_easymocap` writes (and :func:`read_easymocap`
inverts). Positions are metres in mvcap's world frame (no axis change);
EasyMocap uses its calibration's world, which is the same when the capture
was calibrated with EasyMocap's files.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.export._checks import as_float
from mvcap.export.motion import SkeletonMotion
from mvcap.rotations import axis_angle_to_matrix_np
from mvcap.io.atomic import atomic_write_text
from mvcap.skeletons import SMPL24


def smpl_to_easymocap_th(global_orient: np.ndarray, transl: np.ndarray, rest_pelvis: np.ndarray) -> np.ndarray:
    """(T, 3) EasyMocap ``Th`` = transl + J0 - R(global_orient) @ J0; all metres, world frame."""
    R = axis_angle_to_matrix_np(global_orient)  # (T, 3, 3)
    J0 = np.asarray(rest_pelvis, dtype=np.float64)
    return np.asarray(transl, dtype=np.float64) + J0 - R @ J0


def easymocap_th_to_smpl(Rh: np.ndarray, Th: np.ndarray, rest_pelvis: np.ndarray) -> np.ndarray:
    """(T, 3) SMPL ``transl`` = Th - J0 + R(Rh) @ J0 (the inverse of :func:`smpl_to_easymocap_th`)."""
    R = axis_angle_to_matrix_np(Rh)
    J0 = np.asarray(rest_pelvis, dtype=np.float64)
    return np.asarray(Th, dtype=np.float64) - J0 + R @ J0


def write_easymocap(
    folder: str | os.PathLike, motion: SkeletonMotion, pose_size: int = 72, person_id: int = 0, start: int = 0
) -> list[Path]:
    """Write ``folder/{start + t:06d}.json`` for every frame t.

    motion: SMPL's 24 joints: ``rotvecs[:, 0]`` (the global orientation) is written as ``Rh``, ``rotvecs[:, 1:]``
        as ``poses``, ``transl`` and the rest pelvis ``rest_joints[0]`` give ``Th``, ``betas`` (needed) are
        written as ``shapes``; frames not ``valid`` are written as ``[]``.
    pose_size: 72 (EasyMocap's SMPL layout: three zeros, then the 69 body joint values) or 69 (those only).
    """
    if motion.n_joints != len(SMPL24):
        raise MvcapInputError(f"EasyMocap: expected SMPL's {len(SMPL24)} joints, got {motion.n_joints}")
    if motion.betas is None:
        raise MvcapInputError(
            "EasyMocap: the motion has no betas (its shape coefficients); EasyMocap's 'shapes' needs them"
        )
    if pose_size not in (69, 72):
        raise MvcapInputError(
            f"pose_size: expected 72 (EasyMocap's SMPL poses, zero global orientation first) or 69, got {pose_size}"
        )
    T = motion.n_frames
    go = motion.rotvecs[:, 0]
    bp = motion.rotvecs[:, 1:].reshape(T, 69)
    Th = smpl_to_easymocap_th(go, motion.transl, motion.rest_joints[0])
    poses = np.concatenate([np.zeros((T, 3)), bp], axis=1) if pose_size == 72 else bp
    shapes = motion.betas.tolist()
    folder = Path(folder)
    paths = []
    for t in range(T):
        people = []
        if motion.valid[t]:
            people.append(
                {
                    "id": int(person_id),
                    "Rh": [go[t].tolist()],
                    "Th": [Th[t].tolist()],
                    "poses": [poses[t].tolist()],
                    "shapes": [shapes],
                }
            )
        path = folder / f"{start + t:06d}.json"
        atomic_write_text(path, json.dumps(people) + "\n")
        paths.append(path)
    return paths


def read_easymocap(folder: str | os.PathLike, rest_pelvis: np.ndarray, person_id: int = 0) -> dict[str, np.ndarray]:
    """Read ``folder/*.json`` (sorted by name) back to SMPL's convention.

    Returns global_orient (T, 3), body_pose (T, 69), transl (T, 3) (metres,
    SMPL's, i.e. ``Th`` converted with ``rest_pelvis``), betas (T, B) and valid
    (T,) bool (False where the file has no person ``person_id``; NaN there).
    A 72-value ``poses`` must start with three zeros (EasyMocap keeps the root in Rh).
    """
    files = sorted(Path(folder).glob("*.json"))
    if not files:
        raise MvcapInputError(f"{folder}: no EasyMocap .json files found")
    J0 = as_float("rest_pelvis", rest_pelvis, (3,))
    rows = []
    for f in files:
        try:
            people = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise MvcapInputError(f"{f}: not readable JSON ({exc})") from None
        if not isinstance(people, list):
            raise MvcapInputError(f"{f}: expected a list of people, got {type(people).__name__}")
        person = next((p for p in people if isinstance(p, dict) and p.get("id") == person_id), None)
        if person is None:
            rows.append(None)
            continue
        try:
            Rh = np.asarray(person["Rh"], dtype=np.float64).reshape(3)
            Th = np.asarray(person["Th"], dtype=np.float64).reshape(3)
            poses = np.asarray(person["poses"], dtype=np.float64).reshape(-1)
            shapes = np.asarray(person["shapes"], dtype=np.float64).reshape(-1)
        except (KeyError, ValueError) as exc:
            raise MvcapInputError(
                f"{f}: person {person_id}: expected Rh [[3]], Th [[3]], poses [[69 or 72]], shapes [[B]] ({exc})"
            ) from None
        if poses.size == 72:
            if np.any(np.abs(poses[:3]) > 1e-12):
                raise MvcapInputError(
                    f"{f}: poses[0:3] = {poses[:3].tolist()}; expected zeros (the global orientation belongs in Rh)"
                )
            poses = poses[3:]
        if poses.size != 69:
            raise MvcapInputError(f"{f}: poses has {poses.size} values; expected 69 or 72 (SMPL)")
        rows.append((Rh, Th, poses, shapes))
    T = len(rows)
    B = max((r[3].size for r in rows if r is not None), default=0)
    out = {
        k: np.full((T, n), np.nan) for k, n in (("global_orient", 3), ("body_pose", 69), ("transl", 3), ("betas", B))
    }
    valid = np.array([r is not None for r in rows])
    for t, r in enumerate(rows):
        if r is None:
            continue
        out["global_orient"][t], out["body_pose"][t] = r[0], r[2]
        out["transl"][t] = easymocap_th_to_smpl(r[0], r[1], J0)
        out["betas"][t, : r[3].size] = r[3]
    out["valid"] = valid
    return out
