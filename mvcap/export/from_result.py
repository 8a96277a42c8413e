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
from mvcap.export.motion import SkeletonMotion
from mvcap.export.obj import write_obj_sequence
from mvcap.export.opensim_names import opensim_marker_names
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import save_smpl_npz
from mvcap.export.trc import write_trc


def shaped_rest(body, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v_shaped (N, 3), joints (J, 3)) metres in the model frame, for shape ``betas`` (B,)."""
    v_template = np.asarray(body.v_template, dtype=np.float64)
    shapedirs = np.asarray(body.shapedirs, dtype=np.float64)
    betas = np.asarray(betas, dtype=np.float64).reshape(-1)
    if shapedirs.ndim != 3 or shapedirs.shape[:2] != v_template.shape:
        raise MvcapInputError(f"body.shapedirs: expected shape ({v_template.shape[0]}, 3, n), got {shapedirs.shape}")
    n = min(betas.size, shapedirs.shape[2])
    if np.any(betas[n:] != 0):
        raise MvcapInputError(
            f"betas has {betas.size} non-zero coefficients but the body model has {shapedirs.shape[2]} shape directions"
        )
    v_shaped = v_template + shapedirs[..., :n] @ betas[:n]
    joints = np.asarray(body.J_regressor @ v_shaped, dtype=np.float64)
    return v_shaped, joints


def skeleton_motion(result: SmplResult, body) -> SkeletonMotion:
    """The fit's skeleton and motion, the one value the glTF, BVH and EasyMocap writers take: the rest joints
    shaped by ``result.betas`` (:func:`shaped_rest`), ``body.parents``, ``poses`` (T, 72) as (T, 24, 3) axis-angle,
    ``trans``, the frame rate, the up axis, SMPL24's joint names, the betas and ``valid``."""
    _, joints = shaped_rest(body, result.betas)
    return SkeletonMotion(
        rest_joints=joints,
        parents=np.asarray(body.parents),
        rotvecs=result.poses.reshape(result.n_frames, 24, 3),
        transl=result.trans,
        fps=result.mocap_framerate,
        up_axis=result.up_axis,
        betas=result.betas,
        valid=result.valid,
    )


def export_npz(result: SmplResult, body, out_path: str | os.PathLike) -> Path:
    """OUT/smpl.npz (``body`` is not used)."""
    return save_smpl_npz(out_path, result)


def export_glb(result: SmplResult, body, out_path: str | os.PathLike) -> Path:
    """OUT/body.glb: the shaped body skinned to the 24 joints, animated by ``poses`` and ``trans``."""
    v_shaped, _ = shaped_rest(body, result.betas)
    return write_glb(
        out_path, skeleton_motion(result, body), v_shaped, np.asarray(body.faces), np.asarray(body.weights)
    )


def export_bvh(result: SmplResult, body, out_path: str | os.PathLike, units: str = "m") -> Path:
    """OUT/body.bvh: the shaped skeleton (metres, or centimetres with ``units="cm"``; Y-up, upright at rest) and its motion."""
    return write_bvh(out_path, skeleton_motion(result, body), units=units)


def export_trc(
    result: SmplResult, body, out_path: str | os.PathLike, source: str = "model", up_axis: str | None = None
) -> Path:
    """OUT/keypoints.trc (``body`` is not used).

    source "model": the fitted body's keypoints (``model_keypoints``), NaN on
    frames not ``valid``; "triangulated": ``keypoints3d``, NaN where its
    quality is not > 0; "joints": the 24 SMPL joints named as SMPL24.
    Unseen markers (:func:`unseen_markers`: no 2D in two views for at least
    :data:`mvcap.fit.evidence.MIN_UNSEEN_FRAMES` frames) are missing (``NaN``
    cells, which OpenSim reads as missing) in those frames: their positions are
    guessed, not measured.
    Markers are named in the OpenSim / Pose2Sim convention
    (:mod:`mvcap.export.opensim_names`: ``LHip``, ``RBigToe``, ...), metres, Y-up.
    """
    return _result_trc(result, *markers(result, source), out_path, up_axis)


def markers(result: SmplResult, source: str = "model") -> tuple[list[str], np.ndarray]:
    """(OpenSim marker names (M,), positions (T, M, 3) metres, world frame, NaN where missing) for
    ``source`` "model", "triangulated" or "joints" (see :func:`export_trc`); unseen markers (:func:`unseen_markers`) are NaN."""
    if source == "model":
        names, X = result.keypoint_names, np.where(result.valid[:, None, None], result.model_keypoints, np.nan)
    elif source == "triangulated":
        q = result.keypoints3d[..., 3]
        names, X = result.keypoint_names, np.where((q > 0)[..., None], result.keypoints3d[..., :3], np.nan)
    elif source == "joints":
        names, X = np.array(SMPL24.names), np.where(result.valid[:, None, None], result.joints, np.nan)
    else:
        raise MvcapInputError(f"markers: source '{source}': expected model, triangulated or joints")
    X = np.where(unseen_markers(result, source)[..., None], np.nan, X)
    return opensim_marker_names(names, "smpl24" if source == "joints" else result.keypoint_set), X


def unseen_markers(result: SmplResult, source: str = "model") -> np.ndarray:
    """(T, M) bool: the markers of :func:`markers` that are unseen in a frame (issue 32): a keypoint without 2D in
    two views for a run of at least :data:`mvcap.fit.evidence.MIN_UNSEEN_FRAMES` fitted frames
    (:func:`mvcap.fit.evidence.unseen_keypoints`), or for source "joints" an SMPL joint all of whose keypoints are
    (:func:`mvcap.fit.evidence.unseen_joints`). quality.json's ``unseen`` lists the same frames."""
    from mvcap.fit.evidence import unseen_joints, unseen_keypoints

    unseen = unseen_keypoints(result.keypoints3d, result.valid)
    if source == "joints":
        return unseen_joints(unseen, result.keypoints3d, result.valid, result.keypoint_names)
    return unseen


def fit_errors(result: SmplResult, source: str = "model") -> np.ndarray:
    """(T, M) metres: the fit's error at each marker of :func:`markers`, NaN where there is none to give.

    The error is the distance from the fitted body's keypoint (``model_keypoints``) to the triangulated one
    (``keypoints3d``) on a fitted frame (``valid``) where that keypoint was triangulated (quality > 0): the
    3D residual of the fit at that point, for sources "model" and "triangulated". Source "joints" (SMPL's
    joints, which nothing measures) has none.
    """
    if source == "joints":
        return np.full((result.n_frames, 24), np.nan)
    seen = result.valid[:, None] & (result.keypoints3d[..., 3] > 0)  # (T, K)
    err = np.linalg.norm(result.model_keypoints - result.keypoints3d[..., :3], axis=-1)
    return np.where(seen, err, np.nan)


def export_c3d(result: SmplResult, body, out_path: str | os.PathLike, source: str = "model") -> Path:
    """OUT/keypoints.c3d (``body`` is not used): the markers of :func:`export_trc`, mm, Z-up; each point's
    residual is the fit's error there (:func:`fit_errors`, mm), 0 where it has none (a fitted keypoint with
    no triangulated one for fewer than :data:`mvcap.fit.evidence.MIN_UNSEEN_FRAMES` frames, a triangulated one on
    a frame without a fit, or a joint), -1 where the marker is missing: frames not ``valid``, and the frames in
    which it is unseen (:func:`unseen_markers`; its position there is a guess, left out). See :mod:`mvcap.export.c3d`."""
    from mvcap.export.c3d import write_c3d

    names, X = markers(result, source)
    return write_c3d(
        out_path, names, X, result.mocap_framerate, up_axis=result.up_axis, residuals=fit_errors(result, source)
    )


def anatomical_positions(model, result: SmplResult) -> tuple[list[str], np.ndarray]:
    """(OpenSim names (M,), positions (T, M, 3) metres, world frame) of the anatomical marker set on the fitted body
    (:func:`mvcap.body.anatomical.anatomical_markers`: NaN on frames not ``valid``), and NaN where a marker is unseen
    (:func:`unseen_anatomical`): what anatomical.trc and anatomical.c3d hold. ``model``: the fit's
    :class:`mvcap.body.BodyModel`."""
    from mvcap.body.anatomical import anatomical_markers

    names, X = anatomical_markers(model, result)
    return names, np.where(unseen_anatomical(model, result)[..., None], np.nan, X)


def unseen_anatomical(model, result: SmplResult) -> np.ndarray:
    """(T, M) bool: the anatomical markers whose place is a guess in a frame (issue 32): one of the SMPL joints its
    rule starts from or runs toward (``SurfaceMarkers.joints``) is unseen there (:func:`unseen_markers`' joints:
    all its keypoints without 2D in two views for at least :data:`mvcap.fit.evidence.MIN_UNSEEN_FRAMES` frames)."""
    from mvcap.body.anatomical import anatomical_marker_set
    from mvcap.fit.evidence import unseen_joints, unseen_keypoints

    unseen = unseen_keypoints(result.keypoints3d, result.valid)
    joints = unseen_joints(unseen, result.keypoints3d, result.valid, result.keypoint_names)  # (T, 24)
    rules = anatomical_marker_set(model).joints
    return np.stack([joints[:, list(js)].any(1) for js in rules], 1)


def export_anatomical_trc(result: SmplResult, model, out_path: str | os.PathLike, up_axis: str | None = None) -> Path:
    """OUT/anatomical.trc: the anatomical marker set on the fitted body's surface (:func:`anatomical_positions`:
    Pose2Sim's LSTM markers in OpenSim's names, NaN on frames not ``valid`` and where a marker is unseen); metres,
    Y-up, laid out as keypoints.trc (:func:`export_trc`). ``model``: the fit's :class:`mvcap.body.BodyModel`,
    which poses the mesh."""
    return _result_trc(result, *anatomical_positions(model, result), out_path, up_axis)


def _result_trc(result: SmplResult, names, X: np.ndarray, out_path, up_axis: str | None) -> Path:
    """Write markers ``names`` (M,), ``X`` (T, M, 3) metres of ``result``'s frames as a TRC (its times and frame rate;
    ``up_axis`` or the result's rotated to Y-up)."""
    return write_trc(
        out_path,
        names,
        X,
        frame_times=result.frame_times,
        fps=result.mocap_framerate,
        up_axis=up_axis or result.up_axis,
    )


def export_anatomical_c3d(result: SmplResult, model, out_path: str | os.PathLike) -> Path:
    """OUT/anatomical.c3d: the markers of :func:`export_anatomical_trc` as C3D (mm, Z-up, as keypoints.c3d:
    :func:`export_c3d`); residual 0 (modelled points: nothing measures them), -1 where a marker is missing."""
    from mvcap.export.c3d import write_c3d

    names, X = anatomical_positions(model, result)
    return write_c3d(out_path, names, X, result.mocap_framerate, up_axis=result.up_axis)


#: SMPL-H's 15 joints per hand (smplx's order): index1-3, middle1-3, pinky1-3, ring1-3, thumb1-3
SMPLH_HAND_JOINTS = 15
#: the hand joints that take SMPL's one hand joint: the first joint of the four fingers (not the thumb)
SMPLH_FINGER_BASES = (0, 3, 6, 9)
AMASS_NUM_BETAS = 16  # AMASS stores 16 shape coefficients; loaders slice betas[:16]
AMASS_NUM_DMPLS = 8


def amass_poses(poses: np.ndarray) -> np.ndarray:
    """(T, 72) SMPL axis-angle -> (T, 156) AMASS's SMPL-H layout: root (3), 21 body joints (63), left hand (45),
    right hand (45).

    SMPL's joints 0..21 are SMPL-H's joints 0..21 (same names, order and parents). SMPL's ``left_hand`` /
    ``right_hand`` (22, 23), one rigid block for the fingers relative to the wrist, go to the first joint of
    the index, middle, pinky and ring fingers of that hand (their parent is the wrist too, and SMPL-format
    joints carry no rest orientation, so the same axis-angle means the same rotation about the same axes);
    the thumb and the fingers' second and third joints stay at rest. Hand poses are relative to the flat hand
    (smplx: ``flat_hand_mean=True, use_pca=False``).
    """
    P = np.asarray(poses, dtype=np.float64).reshape(-1, 24, 3)
    hands = np.zeros((P.shape[0], 2, SMPLH_HAND_JOINTS, 3))
    for side in (0, 1):
        hands[:, side, list(SMPLH_FINGER_BASES)] = P[:, None, 22 + side]
    return np.concatenate([P[:, :22].reshape(-1, 66), hands.reshape(-1, 90)], axis=1)


def export_amass(result: SmplResult, body, out_path: str | os.PathLike) -> Path:
    """OUT/amass.npz (``body`` is not used): AMASS's SMPL-H layout in float32, for AMASS / human_body_prior
    and smplx readers.

    AMASS keys: ``poses`` (T, 156) axis-angle (:func:`amass_poses`: root, 21 body joints, 2 x 15 hand joints),
    ``trans`` (T, 3) metres (world frame, as in smpl.npz), ``betas`` (16,) (the fit's B coefficients, zero-padded
    to AMASS's 16; ``num_betas`` = B), ``dmpls`` (T, 8) zeros (no soft-tissue motion), ``gender`` (0-d str),
    ``mocap_framerate`` (0-d float64, AMASS's SMPL-H name) and ``mocap_frame_rate`` (its SMPL-X name), and the
    human_body_prior split ``root_orient`` (T, 3), ``pose_body`` (T, 63), ``pose_hand`` (T, 90).
    ``surface_model_type`` "smplh" names the layout; ``betas_body_model`` says that the betas are the SMPL-format
    model's the fit used (``body_model``, ``body_model_sha256``), not SMPL-H's own shape space, so an SMPL-H
    body with them is close to, not the same as, the fitted one.
    The fit's own SMPL layout, for ``smplx.SMPL`` with the fit's model: ``global_orient`` (T, 3), ``body_pose``
    (T, 69), ``transl`` (T, 3). Frames not ``valid`` keep the fit's (interpolated) values; ``valid`` (T,) bool
    says which. smpl.npz itself stays float64.
    """
    from mvcap.io.atomic import atomic_savez

    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    T, B = result.n_frames, result.betas.size
    poses = amass_poses(result.poses)
    betas = np.zeros(max(B, AMASS_NUM_BETAS))
    betas[:B] = result.betas
    model = (
        f"{result.body_model} (sha256 {result.body_model_sha256})" if result.body_model_sha256 else result.body_model
    )
    arrays = {
        "poses": f32(poses),
        "trans": f32(result.trans),
        "betas": f32(betas),
        "num_betas": np.array(B, dtype=np.int64),
        "dmpls": np.zeros((T, AMASS_NUM_DMPLS), dtype=np.float32),
        "gender": np.array(result.gender, dtype=np.str_),
        "mocap_framerate": np.array(result.mocap_framerate, dtype=np.float64),
        "mocap_frame_rate": np.array(result.mocap_framerate, dtype=np.float64),
        "root_orient": f32(poses[:, :3]),
        "pose_body": f32(poses[:, 3:66]),
        "pose_hand": f32(poses[:, 66:]),
        "surface_model_type": np.array("smplh", dtype=np.str_),
        "betas_body_model": np.array(
            f"smpl: the shape coefficients of the SMPL-format body model {model} that mvcap fitted, zero-padded to "
            f"{betas.size}; not fitted to SMPL-H's shape space",
            dtype=np.str_,
        ),
        "body_model": np.array(result.body_model, dtype=np.str_),
        "body_model_sha256": np.array(result.body_model_sha256, dtype=np.str_),
        "global_orient": f32(result.global_orient),
        "body_pose": f32(result.body_pose),
        "transl": f32(result.trans),
        "valid": np.asarray(result.valid, dtype=bool),
        "up_axis": np.array(result.up_axis, dtype=np.str_),
    }
    atomic_savez(out_path, compressed=True, **arrays)
    return Path(out_path)


def export_easymocap(result: SmplResult, body, out_path: str | os.PathLike) -> list[Path]:
    """``out_path/000000.json`` ... (EasyMocap's output/smpl layout); frames not ``valid`` are ``[]``."""
    return write_easymocap(out_path, skeleton_motion(result, body))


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
