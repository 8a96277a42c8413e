"""The anatomical marker set (mvcap.body.anatomical) by known geometry on the default template in its rest pose
(SMPL's T-pose: +y up, facing +z, the body's left at +x), on a posed body, and on a mesh of another topology."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
import trimesh

from mvcap.body import BodyModel, BodyModelData
from mvcap.body.anatomical import (
    ANATOMICAL_MARKERS,
    RULES,
    anatomical_marker_set,
    build_marker_set,
    ray_mesh_exit,
)
from mvcap.body.regressors import LandmarkTable
from mvcap.errors import MvcapInputError
from mvcap.skeletons import SMPL24

J = SMPL24.names.index

#: the markers of Pose2Sim's LSTM set that its IK (without hands) and scaling setups use
EXPECTED = {
    *("r.ASIS_study", "L.ASIS_study", "r.PSIS_study", "L.PSIS_study", "C7_study", "RHJC_study", "LHJC_study"),
    *(f"{s}_{m}_study" for s in "rL" for m in ("knee", "mknee", "ankle", "mankle", "toe", "5meta", "calc")),
    *(f"{s}_{m}_study" for s in "rL" for m in ("shoulder", "lelbow", "melbow", "lwrist", "mwrist")),
    *(f"{s}_{m}{i}_study" for s in "rL" for m in ("thigh", "sh") for i in (1, 2, 3)),
    *("RShoulder", "LShoulder", "RElbow", "LElbow"),
}


@pytest.fixture(scope="module")
def rest(body_model):
    """(marker set, rest markers {name: (3,)}, rest joints (24, 3)) of the default model."""
    d = body_model.data
    joints = d.J_regressor @ d.v_template
    markers = anatomical_marker_set(body_model)
    X = markers.place(d.v_template, joints)
    return markers, dict(zip(markers.names, X)), joints


def test_the_set_is_pose2sims_lstm_markers_in_opensims_names():
    assert set(ANATOMICAL_MARKERS) == EXPECTED and len(ANATOMICAL_MARKERS) == len(EXPECTED) == 47
    assert all(rule.note for rule in RULES)


def test_knee_and_ankle_markers_lie_either_side_of_the_joint(rest):
    _, X, joints = rest
    for side, sign in (("r", -1), ("L", 1)):  # lateral is -x on the right, +x on the left
        full = "right" if side == "r" else "left"
        for joint, lateral, medial in (("knee", "knee", "mknee"), ("ankle", "ankle", "mankle")):
            c = joints[J(f"{full}_{joint}")]
            lat, med = X[f"{side}_{lateral}_study"] - c, X[f"{side}_{medial}_study"] - c
            assert sign * lat[0] > 0.02 and sign * med[0] < -0.02, (side, joint, lat, med)
            for offset in (lat, med):
                assert 0.02 < np.linalg.norm(offset) < 0.08, (side, joint, offset)
                assert abs(offset[1]) < 0.01 and abs(offset[2]) < 0.015, (side, joint, offset)
        knee = joints[J(f"{full}_knee")]
        for m in ("knee", "mknee"):
            assert 0.03 < np.linalg.norm(X[f"{side}_{m}_study"] - knee) < 0.07


def test_pelvis_foot_and_trunk_markers_sit_where_anatomy_puts_them(rest):
    _, X, joints = rest
    for side, full in (("r", "right"), ("L", "left")):
        hip, ankle = joints[J(f"{full}_hip")], joints[J(f"{full}_ankle")]
        asis, psis = X[f"{side}.ASIS_study"], X[f"{side}.PSIS_study"]
        assert asis[2] > hip[2] + 0.04 and asis[1] > hip[1] + 0.05, asis - hip  # in front of and above the hip
        assert psis[2] < hip[2] - 0.04 and psis[1] > hip[1] + 0.05, psis - hip  # behind and above
        calc, toe = X[f"{side}_calc_study"], X[f"{side}_toe_study"]
        assert calc[2] < ankle[2] - 0.03 and calc[1] < ankle[1] - 0.03, calc - ankle  # behind and below the ankle
        assert toe[2] > ankle[2] + 0.1 and toe[1] < ankle[1], toe - ankle  # in front (the forefoot)
        shoulder = joints[J(f"{full}_shoulder")]
        acromion = X[f"{side}_shoulder_study"]
        assert 0.02 < acromion[1] - shoulder[1] < 0.08 and abs(acromion[2] - shoulder[2]) < 0.02
        elbow, wrist = joints[J(f"{full}_elbow")], joints[J(f"{full}_wrist")]
        assert X[f"{side}_lelbow_study"][1] > elbow[1] + 0.02 > elbow[1] - 0.02 > X[f"{side}_melbow_study"][1]
        assert X[f"{side}_lwrist_study"][2] > wrist[2] + 0.01 > wrist[2] - 0.01 > X[f"{side}_mwrist_study"][2]
        np.testing.assert_array_equal(X[f"{'R' if side == 'r' else 'L'}HJC_study"], hip)
    neck = joints[J("neck")]
    c7 = X["C7_study"]
    assert c7[2] < neck[2] - 0.04 and abs(c7[0]) < 0.005 and c7[1] < neck[1]


def test_keypoint_landmarks_are_the_points_mvcaps_keypoints_use(body_model, rest):
    _, X, _ = rest
    with torch.no_grad():
        out = body_model(torch.zeros(1, 3), torch.zeros(1, 69), keypoint_set="coco17")
    kp = dict(zip(("LShoulder", "RShoulder", "LElbow", "RElbow"), out.keypoints[0, 5:9].double().numpy()))
    for name, x in kp.items():
        np.testing.assert_allclose(X[name], x, atol=1e-5)


def test_every_surface_marker_lies_on_the_surface(body_model, rest):
    markers, X, _ = rest
    d = body_model.data
    tris = d.v_template[d.faces]
    surface = [m for m, k in zip(markers.names, markers.kinds) if k == "surface"]
    assert len(surface) == 41
    for m in surface:  # the distance from the marker to the nearest point of any triangle
        nearest = trimesh.triangles.closest_point(tris, np.repeat(X[m][None], len(tris), 0))
        assert np.linalg.norm(nearest - X[m], axis=1).min() < 1e-6, m
    w = markers.barycentric[np.array(markers.kinds) == "surface"]
    assert np.all(w >= -1e-12) and np.allclose(w.sum(1), 1.0)


def test_left_and_right_markers_mirror_each_other(rest):
    _, X, _ = rest
    flip = np.array([-1.0, 1.0, 1.0])
    for name in X:
        if name.startswith(("r_", "r.", "R")):
            other = {"r_": "L_", "r.": "L.", "R": "L"}
            mirror = next(other[p] + name[len(p) :] for p in other if name.startswith(p))
            assert np.linalg.norm(X[mirror] - X[name] * flip) < 0.005, (name, X[name], X[mirror])


def test_markers_follow_a_posed_body(body_model, rest):
    """Bend the right knee 90 deg (SMPL flexes it about +x): the knee markers stay at the knee, the shank ones ride
    with the shank, the foot ones with the foot."""
    markers, X, _ = rest
    pose = np.zeros((1, 23, 3))
    pose[0, J("right_knee") - 1, 0] = np.pi / 2
    betas = np.zeros(10)
    verts, joints, _ = body_model.posed(np.zeros((1, 3)), pose.reshape(1, 69), betas, np.array([[0.3, 1.0, -2.0]]))
    P = dict(zip(markers.names, markers.place(verts, joints)[0]))
    knee, ankle = joints[0, J("right_knee")], joints[0, J("right_ankle")]
    rest_joints = rest[2]
    for m in ("r_knee_study", "r_mknee_study"):
        before = np.linalg.norm(X[m] - rest_joints[J("right_knee")])
        assert abs(np.linalg.norm(P[m] - knee) - before) < 0.01, m
    assert P["r_knee_study"][0] < knee[0] < P["r_mknee_study"][0]  # still lateral / medial
    shank = (ankle - knee) / np.linalg.norm(ankle - knee)
    assert shank[2] < -0.9  # the shank now points backward
    for m in ("r_sh1_study", "r_sh2_study", "r_sh3_study", "r_ankle_study", "r_calc_study"):
        along = lambda x, k, a: (x - k) @ (a - k) / np.linalg.norm(a - k) ** 2  # noqa: E731
        np.testing.assert_allclose(
            along(P[m], knee, ankle),
            along(X[m], rest_joints[J("right_knee")], rest_joints[J("right_ankle")]),
            atol=0.05,
        )
    assert P["r_calc_study"][1] > ankle[1] + 0.03  # the heel, behind the ankle at rest, is now above it
    for m in ("L_knee_study", "L_sh2_study", "r.ASIS_study"):  # the rest of the body did not move
        np.testing.assert_allclose(P[m] - joints[0, 0] + rest_joints[0], X[m], atol=1e-5)


def _subdivided_shuffled(data: BodyModelData, seed: int = 0) -> BodyModelData:
    """Another topology of the same surface: every triangle split into four at its edge midpoints (the midpoints
    carry the mean shape directions and skinning weights of their edge), then the vertices shuffled."""
    V = data.num_vertices
    f = np.asarray(data.faces)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    mid = V + inverse.reshape(3, -1).T  # (F, 3) the midpoints of edges 01, 12, 20
    faces = np.concatenate(
        [
            np.stack([f[:, 0], mid[:, 0], mid[:, 2]], 1),
            np.stack([mid[:, 0], f[:, 1], mid[:, 1]], 1),
            np.stack([mid[:, 2], mid[:, 1], f[:, 2]], 1),
            mid,
        ]
    )
    grow = lambda a: np.concatenate([a, 0.5 * (a[unique[:, 0]] + a[unique[:, 1]])])  # noqa: E731
    perm = np.random.default_rng(seed).permutation(V + len(unique))  # new vertex i is old vertex perm[i]
    new_id = np.argsort(perm)
    table = data.landmarks
    landmarks = LandmarkTable(
        table.names, table.vertex_row, new_id[table.vertex_index], table.vertex_weight, table.joint_weights
    )
    jreg = np.concatenate([data.J_regressor, np.zeros((data.num_joints, len(unique)))], 1)
    return dataclasses.replace(
        data,
        name="subdivided",
        source="subdivided_test_model.npz",
        v_template=grow(data.v_template)[perm],
        shapedirs=grow(data.shapedirs)[perm],
        posedirs=None,
        J_regressor=jreg[:, perm],
        weights=grow(data.weights)[perm],
        faces=new_id[faces],
        landmarks=landmarks,
    )


def test_the_rules_do_not_depend_on_vertex_ids(body_model, rest):
    """On a mesh of another topology (4x the triangles, shuffled vertex ids) the markers land on the same points;
    posed, they agree within a few mm (blending the skinning of an edge's midpoint is not exactly linear)."""
    _, X, _ = rest
    other = BodyModel(_subdivided_shuffled(body_model.data))
    assert other.num_vertices > 2 * body_model.num_vertices
    moved = anatomical_marker_set(other)
    d = other.data
    Y = moved.place(d.v_template, d.J_regressor @ d.v_template)
    np.testing.assert_allclose(Y, np.array([X[m] for m in moved.names]), atol=1e-6)
    pose = np.random.default_rng(1).normal(scale=0.3, size=(2, 69))
    orient, betas, transl = np.zeros((2, 3)), np.random.default_rng(2).normal(size=10), np.zeros((2, 3))
    a = anatomical_marker_set(body_model).place(*body_model.posed(orient, pose, betas, transl)[:2])
    b = moved.place(*other.posed(orient, pose, betas, transl)[:2])
    assert np.abs(a - b).max() < 0.005


def test_the_set_is_built_once_per_model(body_model):
    assert anatomical_marker_set(body_model) is anatomical_marker_set(body_model)
    assert anatomical_marker_set(body_model.data) is anatomical_marker_set(body_model)


def test_a_ray_that_misses_names_the_marker_and_the_model_file(body_model):
    d = body_model.data
    below_knee = (d.v_template[:, 1] < -0.3)[d.faces].any(1) & (d.v_template[:, 0] < 0)[d.faces].all(1)
    legless = dataclasses.replace(d, faces=d.faces[~below_knee], source="/data/legless_smpl.npz")
    with pytest.raises(MvcapInputError, match=r"/data/legless_smpl.npz: anatomical marker r_knee_study: .*leaves no"):
        build_marker_set(legless)


def test_ray_mesh_exit_on_a_cube():
    """From the centre of a unit cube (outward faces) a ray along +x leaves through the face x = 0.5; from outside,
    it enters first."""
    box = trimesh.creation.box(extents=(1, 1, 1))
    tris = box.vertices[box.faces]
    face, bary, dist, leaving = ray_mesh_exit(np.array([0.0, 0.1, 0.2]), np.array([2.0, 0, 0]), tris)
    hit = bary @ tris[face]
    np.testing.assert_allclose(hit, [0.5, 0.1, 0.2], atol=1e-12)
    assert leaving and dist == pytest.approx(0.5)
    assert ray_mesh_exit(np.array([-2.0, 0.1, 0.2]), np.array([1.0, 0, 0]), tris)[3] is False
    assert ray_mesh_exit(np.array([-2.0, 0.1, 0.2]), np.array([-1.0, 0, 0]), tris)[0] == -1
