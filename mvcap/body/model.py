"""The body model M(theta, beta) -> vertices, joints, keypoints, as a torch module.

Convention (SMPL's): metres; right-handed model frame with +y up, the rest
body facing +z and its left side at +x; joint 1 is the left hip. Rotations are
local (relative to the parent joint), axis-angle in radians unless given as 6D
or matrices. ``transl`` is added to every output point after posing, so the
root joint ends up at ``J_0(beta) + transl`` (as in smplx).

The module holds only constant model data (buffers); every call takes the
full pose and shape and returns new tensors.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch

from mvcap.body.data import BodyModelData
from mvcap.body.lbs import forward_kinematics, kinematic_levels, lbs, pose_feature, shape_blend, skin
from mvcap.body.loading import load_body_model
from mvcap.body.regressors import KeypointRegressor, build_regressor
from mvcap.skeletons import KeypointSet, get_keypoint_set
from mvcap.errors import MvcapInputError
from mvcap.rotations import axis_angle_to_matrix, rot6d_to_matrix


@dataclass
class BodyOutput:
    """What :meth:`BodyModel.forward` returns (model dtype and device).

    vertices: (B, V, 3) posed mesh, metres. joints: (B, J, 3) posed joints.
    keypoints: (B, K, 3) in the requested keypoint set, or None.
    keypoint_mask: (K,) bool, False for points this model cannot place (zeros there).
    """

    vertices: torch.Tensor | None
    joints: torch.Tensor
    keypoints: torch.Tensor | None = None
    keypoint_mask: torch.Tensor | None = None


def rotations_to_matrices(x: torch.Tensor, num: int, name: str) -> torch.Tensor:
    """(B, num, 3) axis-angle, (B, num*3) flat axis-angle, (B, num, 6) 6D or
    (B, num, 3, 3) matrices -> (B, num, 3, 3). For num == 1 the joint axis may be
    left out: (B, 3), (B, 6), (B, 3, 3)."""
    shape = tuple(x.shape)
    if num == 1 and len(shape) in (2, 3) and shape[1:] in ((3,), (6,), (3, 3)):
        x = x.unsqueeze(1)
        shape = tuple(x.shape)
    if len(shape) == 2 and shape[1] == 3 * num:
        x = x.reshape(shape[0], num, 3)
        shape = tuple(x.shape)
    if len(shape) == 3 and shape[1] == num and shape[2] == 3:
        return axis_angle_to_matrix(x)
    if len(shape) == 3 and shape[1] == num and shape[2] == 6:
        return rot6d_to_matrix(x)
    if len(shape) == 4 and shape[1] == num and shape[2:] == (3, 3):
        return x
    forms = f"(B, {num}, 3) or (B, {3 * num}) axis-angle, (B, {num}, 6) 6D, or (B, {num}, 3, 3) matrices"
    if num == 1:
        forms = "(B, 3) axis-angle, (B, 6) 6D or (B, 3, 3) matrix (a joint axis of 1 may be added)"
    raise MvcapInputError(f"{name}: expected {forms}, got shape {shape}")


class BodyModel(torch.nn.Module):
    """A differentiable SMPL-format body model.

    ``BodyModel(data)`` keeps the arrays of ``data`` as float32 buffers on the
    CPU; move and cast it like any module (``.to('cuda', torch.float64)``).
    Inputs are cast to the model's dtype and must be on its device.
    """

    def __init__(self, data: BodyModelData, dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        self.data = data
        self.parents = tuple(int(p) for p in data.parents)
        kinematic_levels(self.parents)  # checks the tree here (a parent after its child raises), not at the first pose
        J, V, n = data.num_joints, data.num_vertices, data.num_betas

        def buf(name: str, a: np.ndarray) -> None:
            self.register_buffer(name, torch.as_tensor(np.ascontiguousarray(a), dtype=dtype), persistent=False)

        buf("v_template", data.v_template)
        buf("shapedirs", data.shapedirs)
        buf("J_template", data.J_regressor @ data.v_template)
        buf("J_shapedirs", np.einsum("jv,vck->jck", data.J_regressor, data.shapedirs))
        buf("lbs_weights", data.weights)
        self.register_buffer("faces", torch.as_tensor(data.faces.astype(np.int64)), persistent=False)
        self.posedirs: torch.Tensor | None
        if data.posedirs is not None:
            P = data.posedirs.shape[2]
            buf("posedirs", data.posedirs.reshape(V * 3, P).T)  # (P, V*3)
        else:
            self.posedirs = None
        self._regressors: dict[str, KeypointRegressor] = {}
        self._subsets: dict[tuple, dict] = {}
        self._num = (J, V, n)

    @classmethod
    def load(cls, path: str | os.PathLike | None = None, dtype: torch.dtype = torch.float32) -> BodyModel:
        """The body model read from ``path``, as :func:`mvcap.body.loading.load_body_model` reads it.

        ``path``: an official SMPL ``.pkl``, an ``.npz`` with the same keys, or a folder holding
        SMPL_NEUTRAL.pkl/.npz. None (or "") means $MVCAP_BODY_MODEL when set, else the embedded
        default model, exactly as ``load_body_model(None)``. ``dtype``: of the buffers, as for
        ``BodyModel(data, dtype)``. Bad files raise MvcapInputError naming the file.
        """
        return cls(load_body_model(path), dtype=dtype)

    # --- sizes -------------------------------------------------------------

    @property
    def num_joints(self) -> int:
        return self._num[0]

    @property
    def num_vertices(self) -> int:
        return self._num[1]

    @property
    def num_betas(self) -> int:
        return self._num[2]

    @property
    def dtype(self) -> torch.dtype:
        return self.v_template.dtype

    @property
    def device(self) -> torch.device:
        return self.v_template.device

    # --- inputs ------------------------------------------------------------

    def _inputs(
        self, global_orient, body_pose, betas, transl
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        dt, dev = self.dtype, self.device
        go = rotations_to_matrices(torch.as_tensor(global_orient).to(dtype=dt), 1, "global_orient")
        bp = rotations_to_matrices(torch.as_tensor(body_pose).to(dtype=dt), self.num_joints - 1, "body_pose")
        B = go.shape[0]
        if bp.shape[0] != B:
            raise MvcapInputError(f"body_pose: batch size {bp.shape[0]} differs from global_orient's {B}")
        rot = torch.cat([go, bp], dim=1)
        if betas is None:
            betas = torch.zeros(B, 0, dtype=dt, device=dev)
        betas = torch.as_tensor(betas).to(dtype=dt)
        if betas.ndim != 2 or betas.shape[0] != B or betas.shape[1] > self.num_betas:
            raise MvcapInputError(
                f"betas: expected shape (B={B}, n) with n <= {self.num_betas} for {self.data.name}, got {tuple(betas.shape)}"
            )
        if transl is not None:
            transl = torch.as_tensor(transl).to(dtype=dt)
            if tuple(transl.shape) != (B, 3):
                raise MvcapInputError(f"transl: expected shape ({B}, 3), got {tuple(transl.shape)}")
        if rot.device != dev or betas.device != dev or (transl is not None and transl.device != dev):
            raise MvcapInputError(f"inputs must be on the body model's device ({dev})")
        return rot, betas, transl

    # --- forward -----------------------------------------------------------

    def forward(
        self,
        global_orient: torch.Tensor,
        body_pose: torch.Tensor,
        betas: torch.Tensor | None = None,
        transl: torch.Tensor | None = None,
        keypoint_set: KeypointSet | str | None = None,
    ) -> BodyOutput:
        """Pose the model.

        global_orient: (B, 3) axis-angle | (B, 6) | (B, 3, 3). body_pose: (B, 23, 3)
        | (B, 69) | (B, 23, 6) | (B, 23, 3, 3). betas: (B, n), n <= num_betas, or None
        (mean shape). transl: (B, 3) metres or None. keypoint_set: a name or
        KeypointSet to also regress keypoints. Returns :class:`BodyOutput`.
        """
        rot, betas, transl = self._inputs(global_orient, body_pose, betas, transl)
        verts, joints = lbs(betas, rot, self)
        if transl is not None:
            verts = verts + transl[:, None]
            joints = joints + transl[:, None]
        out = BodyOutput(verts, joints)
        if keypoint_set is not None:
            reg = self.regressor(keypoint_set)
            idx = torch.as_tensor(reg.vertex_index, device=self.device)
            out.keypoints = reg.apply(verts[:, idx], joints)
            out.keypoint_mask = torch.as_tensor(reg.available, device=self.device)
        return out

    def keypoints(self, global_orient, body_pose, betas, transl, keypoint_set: KeypointSet | str) -> torch.Tensor:
        """(B, K, 3) keypoints only: shapes, pose-corrects and skins just the vertices the regressor reads.

        Same inputs (those of :meth:`keypoints_joints_rotations`) and result as ``forward(...).keypoints``, much faster.
        """
        return self.keypoints_joints_rotations(global_orient, body_pose, betas, transl, keypoint_set)[0]

    def keypoints_and_joints(
        self, global_orient, body_pose, betas, transl, keypoint_set: KeypointSet | str
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """((B, K, 3) keypoints, (B, J, 3) joints) of :meth:`keypoints_joints_rotations` (no full mesh)."""
        return self.keypoints_joints_rotations(global_orient, body_pose, betas, transl, keypoint_set)[:2]

    def keypoints_joints_rotations(
        self,
        global_orient: torch.Tensor,
        body_pose: torch.Tensor,
        betas: torch.Tensor | None,
        transl: torch.Tensor | None,
        keypoint_set: KeypointSet | str,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """((B, K, 3) keypoints, (B, J, 3) joints, (B, J, 3, 3) world rotations of the joints' frames),
        from one forward-kinematics pass (no full mesh). Rotation j maps a direction fixed to joint j's
        bone in the rest pose to the world."""
        rot, betas, transl = self._inputs(global_orient, body_pose, betas, transl)
        reg = self.regressor(keypoint_set)
        joints_rest = shape_blend(self.J_template, self.J_shapedirs, betas)
        joints, transforms = forward_kinematics(rot, joints_rest, self.parents)
        if len(reg.vertex_index):
            idx = torch.as_tensor(reg.vertex_index, device=self.device)
            v = shape_blend(self.v_template[idx], self.shapedirs[idx], betas)
            if self.posedirs is not None:
                cols = (idx[:, None] * 3 + torch.arange(3, device=self.device)).reshape(-1)
                v = v + (pose_feature(rot) @ self.posedirs[:, cols]).reshape(rot.shape[0], -1, 3)
            v = skin(v, self.lbs_weights[idx], transforms)
        else:
            v = joints[:, :0]
        if transl is not None:  # translate before regressing, exactly as forward() does
            v = v + transl[:, None]
            joints = joints + transl[:, None]
        return reg.apply(v, joints), joints, transforms[..., :3]

    # --- helpers -----------------------------------------------------------

    def regressor(self, keypoint_set: KeypointSet | str) -> KeypointRegressor:
        """The :class:`KeypointRegressor` of a keypoint set for this model (built once, then reused)."""
        kset = get_keypoint_set(keypoint_set) if isinstance(keypoint_set, str) else keypoint_set
        key = kset.name
        if key not in self._regressors:
            self._regressors[key] = build_regressor(
                self.data.landmarks, kset, self.num_vertices, self.num_joints, self.data.name
            )
        return self._regressors[key]

    def posed(
        self,
        global_orient: np.ndarray,
        body_pose: np.ndarray,
        betas: np.ndarray,
        transl: np.ndarray,
        keypoint_set: KeypointSet | str | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """One subject posed over N frames, as plain arrays (no gradient): the one way results and synthetic
        motions become meshes.

        global_orient: (N, 3) axis-angle radians, world frame; body_pose: (N, 69) or (N, 23, 3) axis-angle;
        betas: (n,) one shape for every frame; transl: (N, 3) metres. Returns float64 world metres:
        vertices (N, V, 3) (pose blend shapes included), joints (N, J, 3) and the keypoints of
        ``keypoint_set`` (N, K, 3) (None without one).
        """
        f = lambda a: torch.tensor(np.asarray(a), dtype=self.dtype, device=self.device)  # noqa: E731 (a copy: results are read-only)
        with torch.no_grad():
            shape = f(np.repeat(np.asarray(betas)[None], len(global_orient), 0))
            out = self(f(global_orient), f(body_pose), shape, f(transl), keypoint_set=keypoint_set)
        kp = out.keypoints.double().cpu().numpy() if keypoint_set is not None else None
        return out.vertices.double().cpu().numpy(), out.joints.double().cpu().numpy(), kp

    def posed_vertices(
        self, global_orient: np.ndarray, body_pose: np.ndarray, betas: np.ndarray, transl: np.ndarray
    ) -> np.ndarray:
        """(N, V, 3) float64 vertices of :meth:`posed`."""
        return self.posed(global_orient, body_pose, betas, transl)[0]

    def rest_vertices(self, betas: torch.Tensor) -> torch.Tensor:
        """(B, n) betas -> (B, V, 3) shaped mesh in the rest (T) pose, metres."""
        betas = torch.as_tensor(betas).to(dtype=self.dtype, device=self.device)
        return shape_blend(self.v_template, self.shapedirs, betas)

    def rest_joints(self, betas: torch.Tensor) -> torch.Tensor:
        """(B, n) betas -> (B, J, 3) rest joints, metres."""
        betas = torch.as_tensor(betas).to(dtype=self.dtype, device=self.device)
        return shape_blend(self.J_template, self.J_shapedirs, betas)

    def stature(self, betas: torch.Tensor) -> torch.Tensor:
        """(B, n) betas -> (B,) standing height in the rest pose (mesh extent along +y), metres."""
        y = self.rest_vertices(betas)[..., 1]
        return y.amax(dim=1) - y.amin(dim=1)
