"""Named keypoint sets: names, left/right pairs and a drawing skeleton.

Each set is defined once here. Names are lower-case snake case and shared
across sets where they mean the same landmark (``left_hip`` in COCO-17 and in
BlazePose-33), so sets can be related by name. Note that a *SMPL joint* named
``left_hip`` is a joint centre, not the skin landmark a detector labels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from mvcap.errors import MvcapInputError


@dataclass(frozen=True)
class KeypointSet:
    """A named, ordered keypoint set.

    names: (K,) keypoint names. edges: pairs of names drawn as bones.
    Left/right pairs are found from the ``left_``/``right_`` prefixes.
    """

    name: str
    names: tuple[str, ...]
    edges_by_name: tuple[tuple[str, str], ...] = field(default=())
    description: str = ""

    def __post_init__(self) -> None:
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"keypoint set {self.name}: duplicate names")
        for a, b in self.edges_by_name:
            if a not in self.names or b not in self.names:
                raise ValueError(f"keypoint set {self.name}: edge ({a}, {b}) names an unknown keypoint")

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise MvcapInputError(
                f"keypoint set '{self.name}' has no keypoint '{name}' (it has: {', '.join(self.names)})"
            ) from None

    def has(self, name: str) -> bool:
        return name in self.names

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) int index pairs for drawing."""
        return np.array(
            [[self.names.index(a), self.names.index(b)] for a, b in self.edges_by_name], dtype=np.int64
        ).reshape(-1, 2)

    @cached_property
    def flip_pairs(self) -> np.ndarray:
        """(P, 2) int index pairs (left, right)."""
        pairs = []
        for i, n in enumerate(self.names):
            if n.startswith("left_"):
                other = "right_" + n[5:]
                if other in self.names:
                    pairs.append((i, self.names.index(other)))
        return np.array(pairs, dtype=np.int64).reshape(-1, 2)

    @cached_property
    def flip_permutation(self) -> np.ndarray:
        """(K,) index array that swaps every left keypoint with its right twin."""
        perm = np.arange(len(self.names))
        for l, r in self.flip_pairs:
            perm[l], perm[r] = r, l
        return perm

    @cached_property
    def flip_groups(self) -> dict[str, np.ndarray]:
        """{group: (P_g, 2) (left, right) index pairs} for the groups of :data:`SWAP_GROUPS`, in that order.

        A detector can swap left and right for the legs alone or the arms alone (seen from behind, or when
        the legs cross), as well as for the whole body; each group is tested on its own.
        """
        groups: dict[str, list] = {g: [] for g in SWAP_GROUPS}
        for l, r in self.flip_pairs:
            groups["legs" if any(w in self.names[l][5:] for w in _LEG_WORDS) else "upper_body"].append((l, r))
        return {g: np.array(p, dtype=np.int64).reshape(-1, 2) for g, p in groups.items()}

    def group_flip_permutation(self, groups: int) -> np.ndarray:
        """(K,) index array that swaps left and right within the groups whose bits are set in ``groups``
        (bit i: ``SWAP_GROUPS[i]``; all bits: :attr:`flip_permutation`)."""
        perm = np.arange(len(self.names))
        for bit, pairs in enumerate(self.flip_groups.values()):
            if groups >> bit & 1:
                perm[pairs[:, 0]], perm[pairs[:, 1]] = pairs[:, 1], pairs[:, 0]
        return perm

    @property
    def hip_indices(self) -> tuple[int, int]:
        """(left_hip, right_hip) indices; the pelvis is their midpoint."""
        return self.index("left_hip"), self.index("right_hip")


#: the body parts whose left/right labels are tested for swaps separately (bit i of a swap mask is group i):
#: the legs (hips down) and the upper body (arms and face: a face's left/right is too small to test alone)
SWAP_GROUPS = ("legs", "upper_body")
# words in a keypoint's name (after "left_") that put it in the legs; every other pair is upper body
_LEG_WORDS = ("hip", "knee", "ankle", "heel", "toe", "foot")


def _names(text: str) -> tuple[str, ...]:
    """The names of a keypoint set written a few to a line, separated by white space, as a tuple in that order."""
    return tuple(text.split())


def _limbs(prefixes=("left", "right")) -> list[tuple[str, str]]:
    out = []
    for s in prefixes:
        out += [
            (f"{s}_shoulder", f"{s}_elbow"),
            (f"{s}_elbow", f"{s}_wrist"),
            (f"{s}_hip", f"{s}_knee"),
            (f"{s}_knee", f"{s}_ankle"),
        ]
    return out


_COCO17_NAMES = _names(
    """
    nose left_eye right_eye left_ear right_ear
    left_shoulder right_shoulder left_elbow right_elbow left_wrist right_wrist
    left_hip right_hip left_knee right_knee left_ankle right_ankle
    """
)
# OpenPose's COCO-18 order: right before left, the neck second; BODY_25 puts mid_hip after the arms and adds feet
_OPENPOSE_ARMS = _names("nose neck right_shoulder right_elbow right_wrist left_shoulder left_elbow left_wrist")
_OPENPOSE_LEGS_FACE = _names(
    "right_hip right_knee right_ankle left_hip left_knee left_ankle right_eye left_eye right_ear left_ear"
)
_OPENPOSE_FEET = _names("left_big_toe left_small_toe left_heel right_big_toe right_small_toe right_heel")
_FACE_EDGES = [("nose", "left_eye"), ("nose", "right_eye"), ("left_eye", "left_ear"), ("right_eye", "right_ear")]
_TORSO4 = [
    ("left_shoulder", "right_shoulder"),
    ("left_hip", "right_hip"),
    ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"),
]
_FEET = [(f"{s}_ankle", f"{s}_{p}") for s in ("left", "right") for p in ("big_toe", "small_toe", "heel")]

COCO17 = KeypointSet("coco17", _COCO17_NAMES, tuple(_limbs() + _TORSO4 + _FACE_EDGES), "COCO-17 (MS COCO keypoints)")

OPENPOSE_COCO18 = KeypointSet(
    "openpose_coco18",
    _OPENPOSE_ARMS + _OPENPOSE_LEGS_FACE,
    tuple(
        _limbs()
        + [
            ("neck", "left_shoulder"),
            ("neck", "right_shoulder"),
            ("neck", "left_hip"),
            ("neck", "right_hip"),
            ("neck", "nose"),
        ]
        + _FACE_EDGES
    ),
    "OpenPose COCO (18 keypoints, with neck)",
)

BODY25 = KeypointSet(
    "body25",
    _OPENPOSE_ARMS + ("mid_hip",) + _OPENPOSE_LEGS_FACE + _OPENPOSE_FEET,
    tuple(
        _limbs()
        + [
            ("neck", "left_shoulder"),
            ("neck", "right_shoulder"),
            ("neck", "mid_hip"),
            ("mid_hip", "left_hip"),
            ("mid_hip", "right_hip"),
            ("neck", "nose"),
        ]
        + _FACE_EDGES
        + _FEET
    ),
    "OpenPose BODY_25",
)

BODY25B = KeypointSet(
    "body25b",
    _COCO17_NAMES + ("upper_neck", "head_top") + _OPENPOSE_FEET,
    tuple(
        _limbs()
        + _TORSO4
        + _FACE_EDGES
        + _FEET
        + [("upper_neck", "head_top"), ("upper_neck", "left_shoulder"), ("upper_neck", "right_shoulder")]
    ),
    "OpenPose BODY_25B (experimental, COCO-17 order first)",
)

HALPE26 = KeypointSet(
    "halpe26",
    _COCO17_NAMES
    + _names("head neck mid_hip left_big_toe right_big_toe left_small_toe right_small_toe left_heel right_heel"),
    tuple(
        _limbs()
        + _FACE_EDGES
        + _FEET
        + [
            ("head", "neck"),
            ("neck", "left_shoulder"),
            ("neck", "right_shoulder"),
            ("neck", "mid_hip"),
            ("mid_hip", "left_hip"),
            ("mid_hip", "right_hip"),
        ]
    ),
    "HALPE-26 (AlphaPose full body without face and hands)",
)

BLAZEPOSE33 = KeypointSet(
    "blazepose33",
    _names(
        """
        nose left_eye_inner left_eye left_eye_outer right_eye_inner right_eye right_eye_outer left_ear right_ear
        mouth_left mouth_right left_shoulder right_shoulder left_elbow right_elbow left_wrist right_wrist
        left_pinky right_pinky left_index right_index left_thumb right_thumb
        left_hip right_hip left_knee right_knee left_ankle right_ankle
        left_heel right_heel left_foot_index right_foot_index
        """
    ),
    tuple(
        _limbs()
        + _TORSO4
        + [
            ("nose", "left_eye"),
            ("nose", "right_eye"),
            ("left_eye", "left_ear"),
            ("right_eye", "right_ear"),
            ("mouth_left", "mouth_right"),
        ]
        + [(f"{s}_wrist", f"{s}_{p}") for s in ("left", "right") for p in ("pinky", "index", "thumb")]
        + [(f"{s}_ankle", f"{s}_heel") for s in ("left", "right")]
        + [(f"{s}_heel", f"{s}_foot_index") for s in ("left", "right")]
        + [(f"{s}_ankle", f"{s}_foot_index") for s in ("left", "right")]
    ),
    "BlazePose-33 (MediaPipe Pose)",
)

SMPL24_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
_SMPL24_NAMES = _names(
    """
    pelvis left_hip right_hip spine1 left_knee right_knee spine2 left_ankle right_ankle spine3
    left_foot right_foot neck left_collar right_collar head
    left_shoulder right_shoulder left_elbow right_elbow left_wrist right_wrist left_hand right_hand
    """
)
SMPL24 = KeypointSet(
    "smpl24",
    _SMPL24_NAMES,
    tuple((_SMPL24_NAMES[p], _SMPL24_NAMES[i]) for i, p in enumerate(SMPL24_PARENTS) if p >= 0),
    "SMPL's 24 joints (kinematic tree order)",
)

KEYPOINT_SETS: dict[str, KeypointSet] = {
    s.name: s for s in (COCO17, OPENPOSE_COCO18, BODY25, BODY25B, HALPE26, BLAZEPOSE33, SMPL24)
}
_ALIASES = {
    "coco": "coco17",
    "body_25": "body25",
    "body_25b": "body25b",
    "halpe": "halpe26",
    "blazepose": "blazepose33",
    "smpl": "smpl24",
    "coco18": "openpose_coco18",
}


def get_keypoint_set(name: str) -> KeypointSet:
    """Look a set up by name (case-insensitive; 'BODY_25', 'coco', 'blazepose' work too)."""
    key = name.lower().replace("-", "_")
    for candidate in (key, key.replace("_", "")):
        candidate = _ALIASES.get(candidate, candidate)
        if candidate in KEYPOINT_SETS:
            return KEYPOINT_SETS[candidate]
    raise MvcapInputError(f"unknown keypoint set '{name}' (expected one of: {', '.join(KEYPOINT_SETS)})")


def sets_with_count(k: int) -> list[KeypointSet]:
    """Keypoint sets with exactly ``k`` keypoints (to recognise a set from data)."""
    return [s for s in KEYPOINT_SETS.values() if len(s) == k]


# --------------------------------------------------------------------------- the estimator's canonical joints

#: the joints that the detectors' sets share, in one order: the learned estimator reads every source through
#: it, with a mask for the joints a source lacks. Not in :data:`KEYPOINT_SETS` (no detector writes it).
CANONICAL25 = KeypointSet(
    "canonical25",
    _COCO17_NAMES
    + _names("left_heel right_heel left_big_toe right_big_toe left_small_toe right_small_toe neck head_top"),
    tuple(
        _limbs()
        + _TORSO4
        + _FACE_EDGES
        + _FEET
        + [("neck", "head_top"), ("neck", "left_shoulder"), ("neck", "right_shoulder")]
    ),
    "the estimator's canonical joints (COCO-17, feet, neck, head top)",
)
# a source's landmark that stands in for a canonical joint of another name; the placement differs (an
# OpenPose "upper_neck" sits above a BODY_25 "neck"), which the estimator learns from the source's mask
_CANONICAL_ALIASES = {"foot_index": "big_toe", "head": "head_top", "upper_neck": "neck"}


def canonical_index(keypoint_set: KeypointSet) -> np.ndarray:
    """(len(CANONICAL25),) int: for each canonical joint, the index of ``keypoint_set``'s keypoint that gives
    it, or -1 where the set lacks it (matched by name, then through the aliases above)."""
    index = np.full(len(CANONICAL25), -1, dtype=np.int64)
    for i, name in enumerate(keypoint_set.names):
        side, _, rest = name.partition("_") if name.startswith(("left_", "right_")) else ("", "", name)
        canon = f"{side}_{_CANONICAL_ALIASES.get(rest, rest)}" if side else _CANONICAL_ALIASES.get(rest, rest)
        if canon in CANONICAL25.names and index[CANONICAL25.names.index(canon)] < 0:
            index[CANONICAL25.names.index(canon)] = i
    return index
