"""One function per export format with one signature: ``export_<fmt>(result, body, out_path)``.

``result`` is a :class:`~mvcap.export.smpl_npz.SmplResult`. ``body`` is any
object with the SMPL-format arrays (numpy, or anything ``np.asarray`` takes):
``v_template`` (N, 3) metres, ``shapedirs`` (N, 3, n), ``J_regressor`` (24, N)
(dense or scipy.sparse), ``weights`` (N, 24), ``faces`` (F, 3) and ``parents``
(24,). Only those attributes are read; nothing else of ``mvcap.body`` is assumed.

The shaped rest pose is ``v_shaped = v_template + shapedirs[..., :B] @ betas``
and ``J = J_regressor @ v_shaped``. Pose blend shapes are not used: glTF and
BVH carry the skeleton's rigid motion. Per-frame OBJ meshes need the posed
mesh from the body model, so they are written with
:func:`mvcap.export.obj.write_obj_sequence` by the caller.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mvcap.skeletons import SMPL24
from mvcap.errors import MvcapInputError
from mvcap.export.axes import up_to_y_matrix
from mvcap.export.bvh import write_bvh
from mvcap.export.easymocap import write_easymocap
from mvcap.export.gltf import write_glb
from mvcap.export.obj import write_obj_sequence
from mvcap.export.opensim_names import opensim_marker_names
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import save_smpl_npz
from mvcap.export.trc import write_trc
from mvcap.geometry.rotations import axis_angle_to_matrix_np


def shaped_rest(body, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v_shaped (N, 3), joints (J, 3)) metres in the model frame, for shape ``betas`` (B,)."""
    v_template = np.asarray(body.v_template, dtype=np.float64)
    shapedirs = np.asarray(body.shapedirs, dtype=np.float64)
    betas = np.asarray(betas, dtype=np.float64).reshape(-1)
    if shapedirs.ndim != 3 or shapedirs.shape[:2] != v_template.shape:
        raise MvcapInputError(f"body.shapedirs: expected shape ({v_template.shape[0]}, 3, n), got {shapedirs.shape}")
    n = min(betas.size, shapedirs.shape[2])
    if np.any(betas[n:] != 0):
        raise MvcapInputError(f"betas has {betas.size} non-zero coefficients but the body model has {shapedirs.shape[2]} shape directions")
    v_shaped = v_template + shapedirs[..., :n] @ betas[:n]
    joints = np.asarray(body.J_regressor @ v_shaped, dtype=np.float64)
    return v_shaped, joints


def local_rotations(result: SmplResult) -> np.ndarray:
    """(T, 24, 3, 3) from ``poses`` (T, 72) axis-angle."""
    return axis_angle_to_matrix_np(result.poses.reshape(result.n_frames, 24, 3))


def export_npz(result: SmplResult, body, out_path: str | os.PathLike) -> Path:
    """OUT/smpl.npz (``body`` is not used)."""
    return save_smpl_npz(out_path, result)


def export_glb(result: SmplResult, body, out_path: str | os.PathLike) -> Path:
    """OUT/body.glb: the shaped body skinned to the 24 joints, animated by ``poses`` and ``trans``."""
    v_shaped, joints = shaped_rest(body, result.betas)
    return write_glb(
        out_path, v_shaped, np.asarray(body.faces), np.asarray(body.weights), joints, np.asarray(body.parents),
        local_rotations(result), result.trans, result.mocap_framerate, up_axis=result.up_axis,
    )


def export_bvh(result: SmplResult, body, out_path: str | os.PathLike, units: str = "m") -> Path:
    """OUT/body.bvh: the shaped skeleton (metres, or centimetres with ``units="cm"``; Y-up, upright at rest) and its motion."""
    _, joints = shaped_rest(body, result.betas)
    return write_bvh(
        out_path, joints, np.asarray(body.parents), local_rotations(result), result.trans, result.mocap_framerate, up_axis=result.up_axis, units=units
    )


def export_trc(result: SmplResult, body, out_path: str | os.PathLike, source: str = "model", up_axis: str | None = None) -> Path:
    """OUT/keypoints.trc (``body`` is not used).

    source "model": the fitted body's keypoints (``model_keypoints``), NaN on
    frames not ``valid``; "triangulated": ``keypoints3d``, NaN where its
    quality is not > 0; "joints": the 24 SMPL joints named as SMPL24.
    Markers are named in the OpenSim / Pose2Sim convention
    (:mod:`mvcap.export.opensim_names`: ``LHip``, ``RBigToe``, ...), metres, Y-up.
    """
    names, X = markers(result, source)
    return write_trc(out_path, names, X, frame_times=result.frame_times, fps=result.mocap_framerate, up_axis=up_axis or result.up_axis)


def markers(result: SmplResult, source: str = "model") -> tuple[list[str], np.ndarray]:
    """(OpenSim marker names (M,), positions (T, M, 3) metres, world frame, NaN where missing) for
    ``source`` "model", "triangulated" or "joints" (see :func:`export_trc`)."""
    if source == "model":
        names, X = result.keypoint_names, np.where(result.valid[:, None, None], result.model_keypoints, np.nan)
    elif source == "triangulated":
        q = result.keypoints3d[..., 3]
        names, X = result.keypoint_names, np.where((q > 0)[..., None], result.keypoints3d[..., :3], np.nan)
    elif source == "joints":
        names, X = np.array(SMPL24.names), np.where(result.valid[:, None, None], result.joints, np.nan)
    else:
        raise MvcapInputError(f"markers: source '{source}': expected model, triangulated or joints")
    return opensim_marker_names(names, "smpl24" if source == "joints" else result.keypoint_set), X


def export_c3d(result: SmplResult, body, out_path: str | os.PathLike, source: str = "model") -> Path:
    """OUT/keypoints.c3d (``body`` is not used): the markers of :func:`export_trc`, mm, Z-up, residual -1
    where a marker is missing (frames not ``valid``). See :mod:`mvcap.export.c3d`."""
    from mvcap.export.c3d import write_c3d

    names, X = markers(result, source)
    return write_c3d(out_path, names, X, result.mocap_framerate, up_axis=result.up_axis)


def export_amass(result: SmplResult, body, out_path: str | os.PathLike) -> Path:
    """OUT/amass.npz (``body`` is not used): the AMASS layout in float32, for AMASS and smplx readers.

    Keys: ``poses`` (T, 72) float32 axis-angle (global orientation first), ``trans`` (T, 3) float32 metres
    (world frame, as in smpl.npz), ``betas`` (B,) float32, ``gender`` (0-d str), ``mocap_framerate``
    (0-d float64, as AMASS stores it), and the smplx names ``root_orient``/``global_orient`` (T, 3),
    ``pose_body``/``body_pose`` (T, 69), ``transl`` (T, 3) float32, so that
    ``smplx.SMPL(...)(global_orient=torch.from_numpy(d["global_orient"]), ...)`` works as it is.
    Frames not ``valid`` keep the fit's (interpolated) values; ``valid`` (T,) bool says which.
    smpl.npz itself stays float64.
    """
    from mvcap.io.atomic import atomic_savez

    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    arrays = {
        "poses": f32(result.poses), "trans": f32(result.trans), "betas": f32(result.betas),
        "gender": np.array(result.gender, dtype=np.str_), "mocap_framerate": np.array(result.mocap_framerate, dtype=np.float64),
        "root_orient": f32(result.global_orient), "pose_body": f32(result.body_pose),
        "global_orient": f32(result.global_orient), "body_pose": f32(result.body_pose), "transl": f32(result.trans),
        "valid": np.asarray(result.valid, dtype=bool), "up_axis": np.array(result.up_axis, dtype=np.str_),
    }
    atomic_savez(out_path, compressed=True, **arrays)
    return Path(out_path)


def export_easymocap(result: SmplResult, body, out_path: str | os.PathLike) -> list[Path]:
    """``out_path/000000.json`` ... (EasyMocap's output/smpl layout); frames not ``valid`` are ``[]``."""
    _, joints = shaped_rest(body, result.betas)
    return write_easymocap(out_path, result.global_orient, result.body_pose, result.trans, result.betas, joints[0], valid=result.valid)


def write_posed_obj(result: SmplResult, model, out_dir: str | os.PathLike, chunk: int = 64) -> list[Path]:
    """``out_dir/NNNNNN.obj`` for every valid frame: the posed mesh from the body
    model ``model`` (a :class:`mvcap.body.BodyModel`, pose blend shapes included),
    in OBJ's Y-up convention: the world rotated by ``up_to_y_matrix(result.up_axis)``
    (Blender's and three.js's OBJ importers take +Y as up)."""
    C = up_to_y_matrix(result.up_axis)
    paths: list[Path] = []
    frames = np.flatnonzero(result.valid)
    faces = model.faces.cpu().numpy()
    for start in range(0, len(frames), chunk):
        idx = frames[start : start + chunk]
        verts = model.posed_vertices(result.global_orient[idx], result.body_pose[idx], result.betas, result.trans[idx])
        for i, t in enumerate(idx):
            paths += write_obj_sequence(out_dir, verts[i : i + 1] @ C.T, faces, start=int(t))
    return paths
