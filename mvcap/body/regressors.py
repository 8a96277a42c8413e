"""Keypoint regressors: each named keypoint set as a linear map of mesh vertices and joints.

A body model carries a :class:`LandmarkTable`: named landmarks, each a sparse
weighted sum of vertices and/or model joints (metres, like the mesh). Keypoint
sets of :mod:`mvcap.skeletons` share names (``left_hip`` in COCO-17 and
BlazePose-33), so a set's regressor is assembled by name; a few points that a
set defines from others (OpenPose's ``neck`` is the shoulders' midpoint) are
derived here. A name the model cannot place is reported as unavailable (mask
False, output zero) rather than invented.

For the official SMPL topology (6,890 vertices) the face and foot points are the
vertex indices the SMPL community uses (smplx's ``vertex_ids['smplh']``, also
used by EasyMocap and SPIN), the head top is vertex 412 (SMPL-Anthropometry's
``HEAD_TOP``), and the limb points are SMPL joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from mvcap.skeletons import SMPL24, KeypointSet, get_keypoint_set
from mvcap.errors import MvcapInputError

SMPL_VERTEX_COUNT = 6890

#: SMPL-topology vertex per landmark (smplx vertex_ids['smplh']; head top: SMPL-Anthropometry).
SMPL_LANDMARK_VERTICES: dict[str, int] = {
    "nose": 332,
    "right_eye": 6260,
    "left_eye": 2800,
    "right_ear": 4071,
    "left_ear": 583,
    "left_big_toe": 3216,
    "left_small_toe": 3226,
    "left_heel": 3387,
    "right_big_toe": 6617,
    "right_small_toe": 6624,
    "right_heel": 6787,
    "head_top": 412,
    # Finger tips (smplx vertex_ids): BlazePose marks knuckles, so these are approximations.
    "left_thumb": 2746,
    "left_index": 2319,
    "left_pinky": 2673,
    "right_thumb": 6191,
    "right_index": 5782,
    "right_pinky": 6133,
}

#: Landmarks that are SMPL joints on any SMPL-format model (joint centres).
SMPL_LANDMARK_JOINTS: dict[str, int] = {
    "left_shoulder": 16,
    "right_shoulder": 17,
    "left_elbow": 18,
    "right_elbow": 19,
    "left_wrist": 20,
    "right_wrist": 21,
    "left_hip": 1,
    "right_hip": 2,
    "left_knee": 4,
    "right_knee": 5,
    "left_ankle": 7,
    "right_ankle": 8,
    "upper_neck": 12,
}

#: Points some sets define from others: name -> ((source, weight), ...).
DERIVED_LANDMARKS: dict[str, tuple[tuple[str, float], ...]] = {
    "neck": (("left_shoulder", 0.5), ("right_shoulder", 0.5)),
    "mid_hip": (("left_hip", 0.5), ("right_hip", 0.5)),
    "head": (("head_top", 1.0),),  # HALPE-26 "head" is the top of the head
    "left_foot_index": (("left_big_toe", 1.0),),
    "right_foot_index": (("right_big_toe", 1.0),),
}


@dataclass(frozen=True)
class LandmarkTable:
    """Named landmarks as sparse vertex weights plus dense joint weights.

    names: (L,) landmark names. vertex_row, vertex_index, vertex_weight: (E,)
    triplets (landmark row, vertex index, weight). joint_weights: (L, J).
    A landmark's position is sum_e weight_e * vertex[index_e] + joint_weights[row] @ joints.
    """

    names: tuple[str, ...]
    vertex_row: np.ndarray
    vertex_index: np.ndarray
    vertex_weight: np.ndarray
    joint_weights: np.ndarray

    def __post_init__(self) -> None:
        L = len(self.names)
        if self.joint_weights.shape[0] != L or not (
            len(self.vertex_row) == len(self.vertex_index) == len(self.vertex_weight)
        ):
            raise MvcapInputError("landmark table: inconsistent array sizes")
        if len(self.vertex_row) and (self.vertex_row.min() < 0 or self.vertex_row.max() >= L):
            raise MvcapInputError("landmark table: vertex_row out of range")

    @staticmethod
    def from_dict(landmarks: dict[str, tuple[dict[int, float], dict[int, float]]], num_joints: int) -> "LandmarkTable":
        """Build from ``{name: ({vertex: weight}, {joint: weight})}``."""
        names = tuple(landmarks)
        rows, idx, w = [], [], []
        jw = np.zeros((len(names), num_joints))
        for r, name in enumerate(names):
            verts, joints = landmarks[name]
            for v, wt in verts.items():
                rows.append(r), idx.append(int(v)), w.append(float(wt))
            for j, wt in joints.items():
                jw[r, j] = wt
        return LandmarkTable(
            names, np.asarray(rows, np.int64), np.asarray(idx, np.int64), np.asarray(w, np.float64), jw
        )

    def dense(self, num_vertices: int) -> tuple[np.ndarray, np.ndarray]:
        """(L, V) vertex weights and (L, J) joint weights."""
        vw = np.zeros((len(self.names), num_vertices))
        np.add.at(vw, (self.vertex_row, self.vertex_index), self.vertex_weight)
        return vw, self.joint_weights


def smpl_topology_landmarks(num_joints: int = 24) -> LandmarkTable:
    """Landmarks of the official SMPL mesh (6,890 vertices, 24 joints)."""
    table: dict[str, tuple[dict[int, float], dict[int, float]]] = {}
    for name, v in SMPL_LANDMARK_VERTICES.items():
        table[name] = ({v: 1.0}, {})
    for name, j in SMPL_LANDMARK_JOINTS.items():
        table[name] = ({}, {j: 1.0})
    return LandmarkTable.from_dict(table, num_joints)


@dataclass(frozen=True)
class KeypointRegressor:
    """One keypoint set's linear regressor for one body model.

    vertex_index: (S,) the vertices it reads. vertex_weights: (K, S).
    joint_weights: (K, J). available: (K,) bool, False where the model cannot
    place the point (its row is zero). keypoints = vertex_weights @ verts[S] + joint_weights @ joints.
    """

    keypoint_set: KeypointSet
    vertex_index: np.ndarray
    vertex_weights: np.ndarray
    joint_weights: np.ndarray
    available: np.ndarray = field(repr=False)

    def apply(self, vertices_subset: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        """vertices_subset: (B, S, 3) = vertices[:, vertex_index]; joints (B, J, 3) -> (B, K, 3)."""
        vw = torch.as_tensor(self.vertex_weights, dtype=joints.dtype, device=joints.device)
        jw = torch.as_tensor(self.joint_weights, dtype=joints.dtype, device=joints.device)
        out = torch.einsum("kj,bjc->bkc", jw, joints)
        if vw.shape[1]:
            out = out + torch.einsum("ks,bsc->bkc", vw, vertices_subset)
        return out


def build_regressor(
    table: LandmarkTable | None,
    keypoint_set: KeypointSet | str,
    num_vertices: int,
    num_joints: int,
    model_name: str = "body model",
) -> KeypointRegressor:
    """Assemble the regressor of ``keypoint_set`` from a model's landmarks.

    SMPL-24 is always the model's joints. Any other name is looked up in
    ``table``, then in :data:`DERIVED_LANDMARKS`; names found nowhere are
    marked unavailable. Raises MvcapInputError if no point at all can be placed.
    """
    kset = get_keypoint_set(keypoint_set) if isinstance(keypoint_set, str) else keypoint_set
    K = len(kset)
    if kset.name == SMPL24.name:
        if num_joints != len(SMPL24):
            raise MvcapInputError(f"{model_name}: has {num_joints} joints, SMPL-24 keypoints need 24")
        return KeypointRegressor(kset, np.zeros(0, np.int64), np.zeros((K, 0)), np.eye(K), np.ones(K, bool))
    rows: dict[str, int] = {n: i for i, n in enumerate(table.names)} if table is not None else {}
    vw_full = {}  # keypoint row -> {vertex: weight}
    jw = np.zeros((K, num_joints))
    available = np.zeros(K, bool)

    def add(k: int, name: str, scale: float, depth: int = 0) -> bool:
        if name in rows:
            r = rows[name]
            sel = table.vertex_row == r
            d = vw_full.setdefault(k, {})
            for v, w in zip(table.vertex_index[sel], table.vertex_weight[sel]):
                d[int(v)] = d.get(int(v), 0.0) + scale * float(w)
            jw[k] += scale * table.joint_weights[r]
            return True
        if name in DERIVED_LANDMARKS and depth < 3:
            parts = DERIVED_LANDMARKS[name]
            if all(_resolvable(p, rows, depth + 1) for p, _ in parts):
                for p, w in parts:
                    add(k, p, scale * w, depth + 1)
                return True
        return False

    for k, name in enumerate(kset.names):
        available[k] = add(k, name, 1.0)
    if not available.any():
        raise MvcapInputError(
            f"{model_name}: has no landmarks for keypoint set '{kset.name}' (it provides smpl24 only)"
        )
    used = sorted({v for d in vw_full.values() for v in d})
    if used and (used[0] < 0 or used[-1] >= num_vertices):
        raise MvcapInputError(
            f"{model_name}: a landmark refers to vertex {used[-1]}, but the mesh has {num_vertices} vertices"
        )
    col = {v: i for i, v in enumerate(used)}
    vw = np.zeros((K, len(used)))
    for k, d in vw_full.items():
        for v, w in d.items():
            vw[k, col[v]] = w
    return KeypointRegressor(kset, np.asarray(used, np.int64), vw, jw, available)


def _resolvable(name: str, rows: dict[str, int], depth: int) -> bool:
    if name in rows:
        return True
    if name in DERIVED_LANDMARKS and depth < 3:
        return all(_resolvable(p, rows, depth + 1) for p, _ in DERIVED_LANDMARKS[name])
    return False
