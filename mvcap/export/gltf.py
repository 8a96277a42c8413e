"""OUT/body.glb: one animated, skinned glTF 2.0 binary (GLB) of the fitted body.

What the file holds
-------------------
* a mesh with POSITION (the shaped rest pose, metres), NORMAL, JOINTS_0
  (UNSIGNED_BYTE, or UNSIGNED_SHORT past 256 joints), WEIGHTS_0 (float; the 4
  largest skin weights per vertex, renormalised to sum 1) and triangle indices;
* a skin over the J joint nodes (SMPL's 24, named as ``mvcap.skeletons.SMPL24``),
  with inverse bind matrices ``translate(-J_j)``;
* one animation: per joint a rotation channel (quaternions x, y, z, w), and for
  the root a translation channel; LINEAR interpolation; key times are
  ``frame index / fps`` seconds (float32 of the exact quotient, so ``time * fps``
  is the frame index to 1e-6);
* the frame rate, which glTF has no field for, in ``extras`` of the asset, the
  scene and the animation: ``{"fps": 60.0, "frames": T}``. Blender's importer
  maps a key at ``t`` seconds to frame ``t * scene fps`` of the scene it imports
  into (it reads no rate from the file); with "Import Scene Extras" (on by
  default) the scene's extras become custom properties of Blender's scene.

This is SMPL's forward kinematics, without pose blend shapes:
``G_0 = [R_0 | J_0 + transl]``, ``G_j = G_parent(j) [R_j | J_j - J_parent(j)]`` and
``v' = sum_j w_j G_j (v - J_j)``. So a joint node's translation is
``J_j - J_parent`` (the root's is ``J_0 + transl_t``) and its rotation is
``R_j``; glTF's skinning ``jointMatrix_j = globalTransform_j @ inverseBind_j``
then reproduces SMPL's vertices exactly.

Axes and units
--------------
glTF is Y-up and metres. The rest (bind) pose is the body model's own frame,
which is Y-up for SMPL-format models: the inverse bind matrices are
``translate(-J_j)``, the joint offsets ``J_j - J_parent`` are the model's, and
the armature's top node ``mvcap_body`` has no transform, so the armature stands
upright at rest (a T-pose along +Y), as retargeting tools expect. The capture
world enters only through the root joint's animated transform: its rotation is
``C R_0`` and its translation ``C (J_0 + transl)`` with
``C = up_to_y_matrix(up_axis)`` of :mod:`mvcap.export.axes` (for a +z world:
glTF (X, Y, Z) = world (y, z, x)); the other joints keep SMPL's local ``R_j``.
So the skinned body is the world's rotated upright, ``x_gltf = C x_world``.
This file is the only place that converts to glTF's axes. The skinned mesh node
sits at the scene root, as the glTF spec asks (its own transform is ignored by
skinning).
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np

from mvcap import __version__
from mvcap.errors import MvcapInputError
from mvcap.export._checks import as_faces, as_float
from mvcap.export.axes import up_to_y_matrix
from mvcap.export.motion import SkeletonMotion
from mvcap.geometry.mesh import vertex_normals
from mvcap.rotations import matrix_to_quaternion_np
from mvcap.io.atomic import atomic_write_bytes

GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A  # b"JSON"
CHUNK_BIN = 0x004E4942  # b"BIN\0"

_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TYPES = {1: "SCALAR", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
ARMATURE_NAME = "mvcap_body"  # the armature's top node (Blender names its armature object after it)


def write_glb(
    path: str | os.PathLike,
    motion: SkeletonMotion,
    rest_vertices: np.ndarray,
    faces: np.ndarray,
    skin_weights: np.ndarray,
    max_influences: int = 4,
) -> Path:
    """Write the animated skinned body to ``path`` (atomically). See :func:`glb_bytes` for the arguments."""
    atomic_write_bytes(path, glb_bytes(motion, rest_vertices, faces, skin_weights, max_influences))
    return Path(path)


def glb_bytes(
    motion: SkeletonMotion,
    rest_vertices: np.ndarray,
    faces: np.ndarray,
    skin_weights: np.ndarray,
    max_influences: int = 4,
) -> bytes:
    """Build the GLB file in memory.

    motion: the skeleton (its ``rest_joints`` are the bind pose), the motion (every frame, ``valid`` or
        not; frame t keyed at ``t / fps`` seconds), the world's up axis and the joint node names.
    rest_vertices: (N, 3) metres, the body model's own frame: the shaped
        T-pose (``v_template + shapedirs @ betas``, the betas of ``motion.rest_joints``), not posed.
        Posing with joint 0's rotation and ``transl`` puts the body in the world.
    faces: (F, 3) 0-based vertex indices.
    skin_weights: (N, J) non-negative; the ``max_influences`` (<= 4) largest are
        kept per vertex and renormalised.
    """
    v = as_float("rest_vertices", rest_vertices, (None, 3))
    N, J, T = v.shape[0], motion.n_joints, motion.n_frames
    f = as_faces("faces", faces, N)
    w = as_float("skin_weights", skin_weights, (N, J))
    if T == 0:
        raise MvcapInputError("rotvecs: expected at least one frame, got T = 0")
    joints_idx, weights4 = top_weights(w, max_influences)

    buf = _BinBuilder()
    # mesh
    a_pos = buf.add(v.astype(np.float32), "VEC3", _ARRAY_BUFFER, minmax=True)
    a_nrm = buf.add(vertex_normals(v, f, unused=(0.0, 1.0, 0.0)), "VEC3", _ARRAY_BUFFER)
    a_jnt = buf.add(joints_idx.astype(np.uint8 if J <= 256 else np.uint16), "VEC4", _ARRAY_BUFFER)
    a_wgt = buf.add(weights4.astype(np.float32), "VEC4", _ARRAY_BUFFER)
    a_idx = buf.add(f.reshape(-1).astype(np.uint16 if N <= 65535 else np.uint32), "SCALAR", _ELEMENT_ARRAY_BUFFER)
    primitive = {
        "attributes": {"POSITION": a_pos, "NORMAL": a_nrm, "JOINTS_0": a_jnt, "WEIGHTS_0": a_wgt},
        "indices": a_idx,
        "material": 0,
        "mode": 4,
    }
    # skin: inverse bind matrices translate(-J_j), column-major
    ibm = np.tile(np.eye(4), (J, 1, 1))
    ibm[:, :3, 3] = -motion.rest_joints
    a_ibm = buf.add(np.ascontiguousarray(np.swapaxes(ibm, 1, 2)).reshape(J, 16).astype(np.float32), "MAT4", None)
    root_t, quats, samplers, channels = _animation(buf, motion)
    doc = _document(
        motion, primitive, _nodes(motion, root_t, quats), a_ibm, {"samplers": samplers, "channels": channels}
    )
    bin_data = buf.data()
    doc["accessors"], doc["bufferViews"], doc["buffers"] = buf.accessors, buf.views, [{"byteLength": len(bin_data)}]
    return pack_glb(doc, bin_data)


def _animation(buf: _BinBuilder, motion: SkeletonMotion) -> tuple[np.ndarray, np.ndarray, list[dict], list[dict]]:
    """Add the key times, the root's translations and every joint's rotations to ``buf``.

    Returns the root joint's translations (T, 3) and all joints' quaternions (T, J, 4) in glTF's
    Y-up frame, and the animation's samplers and channels (joint j is node 1 + j).
    """
    T, J = motion.n_frames, motion.n_joints
    times = (np.arange(T, dtype=np.float64) / motion.fps).astype(np.float32)
    a_time = buf.add(times, "SCALAR", None, minmax=True)
    C = up_to_y_matrix(motion.up_axis)
    root_t = (motion.rest_joints[0] + motion.transl) @ C.T  # (T, 3) glTF's Y-up frame
    a_root = buf.add(root_t.astype(np.float32), "VEC3", None)
    R = motion.local_rotations
    R_gltf = R.copy()  # the world's rotation goes into the root joint only; the rest stays the model's
    R_gltf[:, 0] = C @ R[:, 0]
    quats = continuous_quaternions_xyzw(R_gltf)  # (T, J, 4)
    a_rot = [buf.add(np.ascontiguousarray(quats[:, j]).astype(np.float32), "VEC4", None) for j in range(J)]
    samplers = [{"input": a_time, "output": a_root, "interpolation": "LINEAR"}]
    channels = [{"sampler": 0, "target": {"node": 1, "path": "translation"}}]
    for j in range(J):
        samplers.append({"input": a_time, "output": a_rot[j], "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": 1 + j, "path": "rotation"}})
    return root_t, quats, samplers, channels


def _nodes(motion: SkeletonMotion, root_t: np.ndarray, quats: np.ndarray) -> list[dict]:
    """The scene's nodes: 0 = the armature (no transform), 1..J = the joints (at frame 0), J+1 = the skinned mesh."""
    J, par = motion.n_joints, motion.parents
    offsets = motion.rest_offsets()
    nodes: list[dict] = [{"name": ARMATURE_NAME, "children": [1]}]
    for j in range(J):
        node = {
            "name": motion.joint_names[j],
            "translation": _floats(root_t[0] if j == 0 else offsets[j]),
            "rotation": _floats(quats[0, j]),
        }
        kids = [1 + c for c in range(J) if par[c] == j]
        if kids:
            node["children"] = kids
        nodes.append(node)
    nodes.append({"name": "body", "mesh": 0, "skin": 0})
    return nodes


def _document(motion: SkeletonMotion, primitive: dict, nodes: list[dict], a_ibm: int, animation: dict) -> dict:
    """The glTF JSON without its accessors and buffers (the caller adds them once the buffer is complete)."""
    rate = {"fps": motion.fps, "frames": motion.n_frames}
    joint_nodes = [1 + j for j in range(motion.n_joints)]
    return {
        "asset": {
            "version": "2.0",
            "generator": f"mvcap {__version__}",
            "extras": {
                **rate,
                "units": "m",
                "world_up_axis": motion.up_axis,
                "note": "rest pose: the body model's upright T-pose; the root joint's animation carries the capture world rotated to Y-up",
            },
        },
        "scene": 0,
        "scenes": [{"name": "mvcap", "nodes": [0, len(nodes) - 1], "extras": dict(rate)}],
        "nodes": nodes,
        "meshes": [{"name": "body", "primitives": [primitive]}],
        "materials": [
            {
                "name": "skin",
                "pbrMetallicRoughness": {
                    "baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.7,
                },
            }
        ],
        "skins": [{"name": "smpl", "joints": joint_nodes, "inverseBindMatrices": a_ibm, "skeleton": joint_nodes[0]}],
        "animations": [{"name": "motion", **animation, "extras": dict(rate)}],
    }


def pack_glb(doc: dict, bin_data: bytes) -> bytes:
    """The GLB container: 12-byte header, JSON chunk (padded with spaces), BIN chunk (padded with zeros)."""
    js = json.dumps(doc, separators=(",", ":"), ensure_ascii=True).encode("ascii")
    js += b" " * (-len(js) % 4)
    bn = bin_data + b"\x00" * (-len(bin_data) % 4)
    total = 12 + 8 + len(js) + 8 + len(bn)
    return b"".join(
        [
            struct.pack("<III", GLB_MAGIC, 2, total),
            struct.pack("<II", len(js), CHUNK_JSON),
            js,
            struct.pack("<II", len(bn), CHUNK_BIN),
            bn,
        ]
    )


def top_weights(weights: np.ndarray, k: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(N, J) skin weights -> (N, 4) joint indices, (N, 4) weights summing to 1.

    Keeps the ``k`` (<= 4) largest weights per vertex; unused slots get joint 0
    and weight 0. Raises MvcapInputError for negative weights or a vertex whose
    weights are all zero.
    """
    w = np.asarray(weights, dtype=np.float64)
    if not 1 <= k <= 4:
        raise MvcapInputError(f"max_influences: expected 1..4 joints per vertex, got {k}")
    if w.size and w.min() < -1e-6:
        raise MvcapInputError(f"skin_weights: expected non-negative weights, smallest is {w.min():.3g}")
    w = np.clip(w, 0.0, None)
    N, J = w.shape
    kk = min(k, J)
    idx = np.argsort(-w, axis=1, kind="stable")[:, :kk]
    top = np.take_along_axis(w, idx, axis=1)
    total = top.sum(axis=1, keepdims=True)
    if N and total.min() <= 0:
        bad = int(np.argmin(total[:, 0]))
        raise MvcapInputError(
            f"skin_weights: vertex {bad} has no positive weight; every vertex needs at least one joint"
        )
    top = top / total
    idx = np.where(top > 0, idx, 0)
    out_idx = np.zeros((N, 4), dtype=np.int64)
    out_w = np.zeros((N, 4), dtype=np.float64)
    out_idx[:, :kk] = idx
    out_w[:, :kk] = top
    return out_idx, out_w


def continuous_quaternions_xyzw(R: np.ndarray) -> np.ndarray:
    """(T, J, 3, 3) rotations -> (T, J, 4) unit quaternions (x, y, z, w), signs chosen so consecutive keys are within 180 deg."""
    q = _xyzw(matrix_to_quaternion_np(R))
    if q.shape[0] > 1:
        dots = np.sum(q[1:] * q[:-1], axis=-1)  # (T-1, J)
        flips = np.concatenate(
            [np.ones((1,) + dots.shape[1:]), np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)], axis=0
        )
        q = q * flips[..., None]
    return q


# --- helpers ------------------------------------------------------------------


class _BinBuilder:
    """Collects arrays into one little-endian buffer; one bufferView + accessor per array, 4-byte aligned."""

    def __init__(self) -> None:
        self._chunks: list[bytes] = []
        self._length = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, type_: str, target: int | None, minmax: bool = False) -> int:
        arr = np.ascontiguousarray(array)
        comp = {
            np.dtype(np.float32): _FLOAT,
            np.dtype(np.uint8): _UBYTE,
            np.dtype(np.uint16): _USHORT,
            np.dtype(np.uint32): _UINT,
        }[arr.dtype]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[type_]
        count = arr.shape[0]
        if arr.size != count * width:
            raise ValueError(f"array of shape {arr.shape} is not {count} x {type_}")
        pad = -self._length % 4
        if pad:
            self._chunks.append(b"\x00" * pad)
            self._length += pad
        raw = arr.astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
        view = {"buffer": 0, "byteOffset": self._length, "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self._chunks.append(raw)
        self._length += len(raw)
        self.views.append(view)
        accessor = {"bufferView": len(self.views) - 1, "componentType": comp, "count": count, "type": type_}
        if minmax:
            flat = arr.reshape(count, width)
            accessor["min"] = _floats(flat.min(axis=0))
            accessor["max"] = _floats(flat.max(axis=0))
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def data(self) -> bytes:
        return b"".join(self._chunks)


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    return np.concatenate([q_wxyz[..., 1:], q_wxyz[..., :1]], axis=-1)


def _floats(a) -> list[float]:
    # exact: a float32 input (accessor min/max) gives the float64 of that very float32 value
    return [float(x) for x in np.asarray(a).reshape(-1)]
