"""Anatomical markers on the body model's surface: the markers of Pose2Sim's LSTM set (OpenCap's augmenter's) that
Pose2Sim's LSTM IK and scaling setups use, 47 in OpenSim's names, read off the mesh instead of guessed by an augmenter.

Every marker is one of three kinds:

* a **surface** point: a triangle of the model's mesh and barycentric weights (3,), so that it moves with the skin
  (shape, pose and pose blend shapes) in every frame;
* a **joint**: an SMPL joint (the hip joint centres ``RHJC_study`` / ``LHJC_study`` are the body's hip joints);
* a **landmark**: the point mvcap's keypoints use (``RShoulder`` ... are the model's ``right_shoulder`` ...
  keypoint landmarks, :mod:`mvcap.body.regressors`; the joint itself on a model without landmarks).

The surface points are found once per model by the written rules of :data:`RULES` on the template in its rest pose
(SMPL's T-pose: metres, +y up, the body faces +z, its left side at +x; arms along +-x, palms down, thumbs
forward; elbow flexion about the vertical axis, so the humeral epicondyles point up (lateral) and down (medial)).
A rule is a ray: its origin is a joint (or a point a fraction of the way to a second joint) plus an offset, its
direction a fixed vector; the marker is where the ray leaves the mesh (Moller-Trumbore ray-triangle
intersection). Offsets and directions are written for the right side as (lateral, up, anterior) and mirrored for
the left (x -> -x). A ray that leaves no surface, or enters it first (its origin is outside the body), raises
MvcapInputError naming the marker and the model file.

The rules use the joints and the mesh only, never vertex ids, so the same set is built on any SMPL-format model:
the embedded default body (13,492 vertices) and official SMPL (6,890 vertices) alike. (Issue 28 asked for the
vertex ids of a published marker set on SMPL's topology; SMPL's files cannot be fetched or checked here, so SMPL
gets the same rules, and tests/body/test_anatomical.py shows on a re-triangulated mesh that the rules do not
depend on the topology.) Offsets are in metres on the template (an average adult; markers then follow each
subject's shape through the mesh).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from mvcap.body.regressors import SMPL_LANDMARK_JOINTS
from mvcap.errors import MvcapInputError
from mvcap.skeletons import SMPL24

_EPS = 1e-9


@dataclass(frozen=True)
class MarkerRule:
    """How one marker (or a right/left pair) is placed on the rest-pose template.

    names: (right, left) OpenSim names, or (name,) for a midline marker. kind: "surface", "joint" or "landmark".
    joint: the SMPL joint the rule starts at, with ``{s}`` for the side (``"{s}_knee"`` -> right_knee / left_knee);
    for a landmark, the landmark's name. toward, fraction: the origin is ``fraction`` of the way from ``joint`` to
    ``toward`` (None: at ``joint``); the ray's direction is then made perpendicular to that segment (rays around
    a segment). offset: (lateral, up, anterior) metres added to the origin. direction: (lateral, up, anterior).
    note: the anatomical rule in words.
    """

    names: tuple[str, ...]
    kind: str
    joint: str
    note: str
    toward: str | None = None
    fraction: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _ray(names, joint, note, direction, offset=(0.0, 0.0, 0.0), toward=None, fraction=0.0) -> MarkerRule:
    return MarkerRule(tuple(names), "surface", joint, note, toward, fraction, offset, direction)


def _around(deg: float) -> tuple[float, float, float]:
    """(lateral, up, anterior) of the direction ``deg`` degrees from anterior toward lateral, about a vertical axis."""
    a = np.radians(deg)
    return (float(np.sin(a)), 0.0, float(np.cos(a)))


_R_L = lambda stem: (f"r{stem}", f"L{stem}")  # noqa: E731  Pose2Sim's pair spelling: r_knee_study / L_knee_study
LAT, MED, UP, DOWN, ANT, POST = (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)

#: The anatomical rules, one row per marker (pair): the set's order is this table's, right before left.
RULES: tuple[MarkerRule, ...] = (
    # pelvis
    _ray(
        ("r.ASIS_study", "L.ASIS_study"),
        "{s}_hip",
        "ASIS: the front of the iliac crest, forward from 2.5 cm lateral of and 8.5 cm above the hip joint",
        ANT,
        (0.025, 0.085, 0.0),
    ),
    _ray(
        ("r.PSIS_study", "L.PSIS_study"),
        "{s}_hip",
        "PSIS: the sacral dimples, backward from 5.5 cm medial of and 10 cm above the hip joint",
        POST,
        (-0.055, 0.10, 0.0),
    ),
    # knee: femoral epicondyles
    _ray(_R_L("_knee_study"), "{s}_knee", "lateral femoral epicondyle: lateral from the knee joint centre", LAT),
    _ray(_R_L("_mknee_study"), "{s}_knee", "medial femoral epicondyle: medial from the knee joint centre", MED),
    # ankle: malleoli (the lateral one a little lower and further back)
    _ray(
        _R_L("_ankle_study"),
        "{s}_ankle",
        "lateral malleolus: lateral from just below and behind the ankle joint",
        LAT,
        (0.0, -0.005, -0.005),
    ),
    _ray(
        _R_L("_mankle_study"),
        "{s}_ankle",
        "medial malleolus: medial from the ankle joint, a little forward",
        MED,
        (0.0, 0.0, 0.005),
    ),
    # foot
    _ray(
        _R_L("_toe_study"),
        "{s}_foot",
        "toe: the top of the forefoot over the 2nd metatarsal head (SMPL's foot joint, the toe base)",
        UP,
        (0.0, 0.0, 0.01),
    ),
    _ray(
        _R_L("_5meta_study"),
        "{s}_ankle",
        "5th metatarsal: the lateral side of the foot, 3/4 of the way from ankle to toe base, low",
        LAT,
        (0.0, -0.015, 0.0),
        "{s}_foot",
        0.75,
    ),
    _ray(
        _R_L("_calc_study"),
        "{s}_ankle",
        "calcaneus: the back of the heel, 4.5 cm below the ankle joint",
        POST,
        (0.0, -0.045, 0.0),
    ),
    # trunk
    _ray(
        ("r_shoulder_study", "L_shoulder_study"),
        "{s}_shoulder",
        "acromion: the top of the shoulder, up from 2 cm medial of the shoulder joint",
        UP,
        (-0.02, 0.0, 0.0),
    ),
    _ray(
        ("C7_study",),
        "spine3",
        "C7: the back of the neck base, at the acromion's height",
        POST,
        toward="neck",
        fraction=0.73,
    ),
    # arm (T-pose: palms down, the elbow flexes about the vertical axis)
    _ray(
        _R_L("_lelbow_study"),
        "{s}_elbow",
        "lateral humeral epicondyle: up from the elbow joint (the lateral side in the T-pose)",
        UP,
    ),
    _ray(_R_L("_melbow_study"), "{s}_elbow", "medial humeral epicondyle: down from the elbow joint", DOWN),
    _ray(_R_L("_lwrist_study"), "{s}_wrist", "radial styloid: the thumb side of the wrist, forward in the T-pose", ANT),
    _ray(
        _R_L("_mwrist_study"),
        "{s}_wrist",
        "ulnar styloid: the little-finger side of the wrist, back and up",
        (0.0, 0.5, -1.0),
    ),
    # thigh and shank clusters: fractions of the segment, angles from anterior toward lateral (Pose2Sim's places)
    _ray(
        _R_L("_thigh1_study"),
        "{s}_hip",
        "thigh cluster 1: 37% down the thigh, 38 deg anterolateral",
        _around(38),
        toward="{s}_knee",
        fraction=0.37,
    ),
    _ray(
        _R_L("_thigh2_study"),
        "{s}_hip",
        "thigh cluster 2: 62% down the thigh, 57 deg anterolateral",
        _around(57),
        toward="{s}_knee",
        fraction=0.62,
    ),
    _ray(
        _R_L("_thigh3_study"),
        "{s}_hip",
        "thigh cluster 3: 35% down the thigh, lateral, a little behind (101 deg)",
        _around(101),
        toward="{s}_knee",
        fraction=0.35,
    ),
    _ray(
        _R_L("_sh1_study"),
        "{s}_knee",
        "shank cluster 1: 27% down the shank, lateral (90 deg)",
        _around(90),
        toward="{s}_ankle",
        fraction=0.27,
    ),
    _ray(
        _R_L("_sh2_study"),
        "{s}_knee",
        "shank cluster 2: 53% down the shank, 72 deg anterolateral",
        _around(72),
        toward="{s}_ankle",
        fraction=0.53,
    ),
    _ray(
        _R_L("_sh3_study"),
        "{s}_knee",
        "shank cluster 3: 51% down the shank, posterolateral (122 deg)",
        _around(122),
        toward="{s}_ankle",
        fraction=0.51,
    ),
    # joint centres and keypoint landmarks (the scaling setup's measurements use these)
    MarkerRule(("RHJC_study", "LHJC_study"), "joint", "{s}_hip", "hip joint centre: the body's hip joint"),
    MarkerRule(
        ("RShoulder", "LShoulder"), "landmark", "{s}_shoulder", "shoulder keypoint: the point mvcap's keypoints use"
    ),
    MarkerRule(("RElbow", "LElbow"), "landmark", "{s}_elbow", "elbow keypoint: the point mvcap's keypoints use"),
)


def _expand() -> tuple[tuple[str, MarkerRule, int], ...]:
    """(name, rule, side) per marker in the set's order; side -1 right (lateral = -x), +1 left, 0 midline."""
    out = []
    for rule in RULES:
        if len(rule.names) == 1:
            out.append((rule.names[0], rule, 0))
        else:
            out += [(rule.names[0], rule, -1), (rule.names[1], rule, 1)]
    return tuple(out)


_MARKERS = _expand()

#: OpenSim names of the anatomical set (Pose2Sim's LSTM markers that its IK and scaling setups use), in order.
ANATOMICAL_MARKERS: tuple[str, ...] = tuple(name for name, _, _ in _MARKERS)


@dataclass(frozen=True, eq=False)
class SurfaceMarkers:
    """An anatomical marker set on one body model: M markers, each a surface point, a joint or a landmark.

    names: (M,) OpenSim names. kinds: (M,) "surface", "joint" or "landmark". rules: (M,) the rule in words.
    triangle: (M,) int64 face index into the model's faces (-1 where not a surface point).
    triangle_vertices: (M, 3) int64 the vertices of that face (0 where not). barycentric: (M, 3) float64
    weights of those vertices, summing to 1 on surface points (0 elsewhere).
    extra_row, extra_vertex, extra_weight: (E,) the landmarks' sparse vertex terms (marker row, vertex, weight).
    joint_weights: (M, J) float64: a joint marker's one-hot row, a landmark's joint terms, 0 for surface points.
    joints: (M,) the SMPL joints (indices) each marker's rule starts from and runs toward: where they are unseen,
    the marker's place is a guess (:func:`mvcap.export.from_result.unseen_anatomical`).
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    rules: tuple[str, ...]
    triangle: np.ndarray
    triangle_vertices: np.ndarray
    barycentric: np.ndarray
    extra_row: np.ndarray
    extra_vertex: np.ndarray
    extra_weight: np.ndarray
    joint_weights: np.ndarray
    joints: tuple[tuple[int, ...], ...]

    def place(self, vertices: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """The markers on a posed body: vertices (..., V, 3) and joints (..., J, 3) metres (any frame) ->
        (..., M, 3) metres in the same frame (barycentric on the posed mesh; joints and landmarks as given)."""
        v = np.asarray(vertices, dtype=np.float64)
        j = np.asarray(joints, dtype=np.float64)
        if v.ndim < 2 or v.shape[-1] != 3 or j.shape[-2:] != (self.joint_weights.shape[1], 3):
            raise MvcapInputError(
                f"SurfaceMarkers.place: expected vertices (..., V, 3) and joints (..., {self.joint_weights.shape[1]}, 3), "
                f"got {v.shape} and {j.shape}"
            )
        out = np.einsum("mk,...mkc->...mc", self.barycentric, v[..., self.triangle_vertices, :])
        out = out + np.einsum("mj,...jc->...mc", self.joint_weights, j)
        if len(self.extra_row):
            terms = self.extra_weight[:, None] * v[..., self.extra_vertex, :]  # (..., E, 3)
            rows = np.zeros((len(self.names), len(self.extra_row)))
            rows[self.extra_row, np.arange(len(self.extra_row))] = 1.0
            out = out + np.einsum("me,...ec->...mc", rows, terms)
        return out


def ray_mesh_exit(
    origin: np.ndarray, direction: np.ndarray, triangles: np.ndarray
) -> tuple[int, np.ndarray, float, bool]:
    """The first triangle a ray crosses (Moller-Trumbore, vectorised over the triangles).

    origin, direction: (3,) metres (direction need not be unit). triangles: (F, 3, 3) vertices, wound outward.
    Returns (face index, barycentric weights (3,) of its vertices, distance along the unit direction in metres,
    whether the ray leaves the mesh there (crosses from inside to outside)); face index -1 where nothing is hit.
    """
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("fc,fc->f", e1, p)
    ok = np.abs(det) > _EPS
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - a
    u = np.einsum("fc,fc->f", s, p) * inv
    q = np.cross(s, e1)
    w = (q @ d) * inv
    t = np.einsum("fc,fc->f", e2, q) * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > _EPS)
    if not hit.any():
        return -1, np.zeros(3), np.inf, False
    f = int(np.flatnonzero(hit)[np.argmin(t[hit])])
    leaving = bool(det[f] < 0)  # outward winding: the ray and the face normal e1 x e2 point the same way
    return f, np.array([1.0 - u[f] - w[f], u[f], w[f]]), float(t[f]), leaving


def _side_joint(name: str, side: int) -> str:
    return name.replace("{s}", "right" if side < 0 else "left")


def _frame_vector(v, side: int) -> np.ndarray:
    """(lateral, up, anterior) -> model (x, y, z): lateral is -x on the right (side -1), +x on the left."""
    return np.array([v[0] * (side if side else 1), v[1], v[2]], dtype=np.float64)


def _ray_of(rule: MarkerRule, side: int, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), direction (3,)) of a surface rule on the rest joints (J, 3)."""
    idx = SMPL24.names.index
    origin = joints[idx(_side_joint(rule.joint, side))].copy()
    direction = _frame_vector(rule.direction, side)
    if rule.toward is not None:
        axis = joints[idx(_side_joint(rule.toward, side))] - origin
        origin = origin + rule.fraction * axis
        axis = axis / np.linalg.norm(axis)
        direction = direction - (direction @ axis) * axis
    return origin + _frame_vector(rule.offset, side), direction


def _place_surface(name, rule, side, joints, triangles, model_name) -> tuple[int, np.ndarray]:
    origin, direction = _ray_of(rule, side, joints)
    face, bary, dist, leaving = ray_mesh_exit(origin, direction, triangles)
    if face < 0 or not leaving:
        why = (
            "leaves no surface"
            if face < 0
            else f"enters the mesh first ({dist * 100:.1f} cm out): its origin is outside the body"
        )
        raise MvcapInputError(
            f"{model_name}: anatomical marker {name}: the ray of its rule ({rule.note}) {why}; "
            "the body model must be a closed SMPL-format mesh in SMPL's T-pose (+y up, facing +z)"
        )
    return face, bary


def _landmark_terms(data, name: str, joint_rows: np.ndarray) -> tuple[list[int], list[float]]:
    """(vertex ids, weights) of landmark ``name`` of the model's table; sets ``joint_rows`` (J,) to its joint terms.
    Without the landmark: the SMPL joint of that name (:data:`mvcap.body.regressors.SMPL_LANDMARK_JOINTS`)."""
    table = data.landmarks
    if table is not None and name in table.names:
        r = table.names.index(name)
        sel = table.vertex_row == r
        joint_rows[:] = table.joint_weights[r]
        return [int(v) for v in table.vertex_index[sel]], [float(w) for w in table.vertex_weight[sel]]
    joint_rows[SMPL_LANDMARK_JOINTS[name]] = 1.0
    return [], []


def build_marker_set(data) -> SurfaceMarkers:
    """:class:`SurfaceMarkers` of :data:`RULES` on a model's rest template (a :class:`mvcap.body.BodyModelData`).

    Raises MvcapInputError naming the marker and the model file when a rule's ray misses the mesh, or when the
    model has not SMPL's 24 joints."""
    model_name = data.source or data.name
    if data.num_joints != len(SMPL24):
        raise MvcapInputError(f"{model_name}: has {data.num_joints} joints; the anatomical markers need SMPL's 24")
    v = np.asarray(data.v_template, dtype=np.float64)
    faces = np.asarray(data.faces, dtype=np.int64)
    joints = np.asarray(data.J_regressor, dtype=np.float64) @ v
    triangles = v[faces]
    M, J = len(_MARKERS), data.num_joints
    tri, bary = np.full(M, -1, np.int64), np.zeros((M, 3))
    jw = np.zeros((M, J))
    rows, verts, weights = [], [], []
    for m, (name, rule, side) in enumerate(_MARKERS):
        if rule.kind == "surface":
            tri[m], bary[m] = _place_surface(name, rule, side, joints, triangles, model_name)
        elif rule.kind == "joint":
            jw[m, SMPL24.names.index(_side_joint(rule.joint, side))] = 1.0
        else:
            vs, ws = _landmark_terms(data, _side_joint(rule.joint, side), jw[m])
            rows += [m] * len(vs)
            verts += vs
            weights += ws
    return SurfaceMarkers(
        names=ANATOMICAL_MARKERS,
        kinds=tuple(rule.kind for _, rule, _ in _MARKERS),
        rules=tuple(rule.note for _, rule, _ in _MARKERS),
        triangle=tri,
        triangle_vertices=np.where(tri[:, None] >= 0, faces[np.maximum(tri, 0)], 0),
        barycentric=bary,
        extra_row=np.asarray(rows, np.int64),
        extra_vertex=np.asarray(verts, np.int64),
        extra_weight=np.asarray(weights, np.float64),
        joint_weights=jw,
        joints=tuple(_rule_joints(rule, side) for _, rule, side in _MARKERS),
    )


def _rule_joints(rule: MarkerRule, side: int) -> tuple[int, ...]:
    """The SMPL joints (indices) a rule starts from and runs toward (a landmark's: the SMPL joint of its name)."""
    names = [_side_joint(n, side) for n in (rule.joint, rule.toward) if n is not None]
    return tuple(SMPL24.names.index(n) if n in SMPL24.names else SMPL_LANDMARK_JOINTS[n] for n in names)


_CACHE: dict[int, SurfaceMarkers] = {}


def anatomical_marker_set(model) -> SurfaceMarkers:
    """The anatomical :class:`SurfaceMarkers` of a :class:`mvcap.body.BodyModel` (or its
    :class:`~mvcap.body.BodyModelData`), built by :func:`build_marker_set` once per model data and then reused."""
    data = getattr(model, "data", model)
    key = id(data)
    if key not in _CACHE:
        _CACHE[key] = build_marker_set(data)
        weakref.finalize(data, _CACHE.pop, key, None)
    return _CACHE[key]


def anatomical_markers(model, result, chunk: int = 64) -> tuple[list[str], np.ndarray]:
    """(OpenSim names (M,), positions (T, M, 3) metres) of the anatomical set on a fit, in the run's world frame
    (the frame of ``result.keypoints3d``), NaN in frames without a fit (not ``result.valid``).

    model: the :class:`mvcap.body.BodyModel` the fit used. result: a :class:`mvcap.fit.result.SmplResult`. The
    body is posed by :meth:`mvcap.body.BodyModel.posed` (shape, pose, pose blend shapes, translation), ``chunk``
    frames at a time, so the markers follow the subject's shape and pose in every frame.
    """
    markers = anatomical_marker_set(model)
    X = np.full((result.n_frames, len(markers.names), 3), np.nan)
    frames = np.flatnonzero(result.valid)
    for start in range(0, len(frames), chunk):
        idx = frames[start : start + chunk]
        verts, joints, _ = model.posed(
            result.global_orient[idx], result.body_pose[idx], result.betas, result.trans[idx]
        )
        X[idx] = markers.place(verts, joints)
    return list(markers.names), X
