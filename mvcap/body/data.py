"""The arrays of a SMPL-format body model, as read from its file (see :mod:`mvcap.body.loading`)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from mvcap.body.regressors import LandmarkTable


@dataclass(frozen=True)
class BodyModelData:
    """SMPL-format model data (numpy, float64 unless noted).

    v_template: (V, 3) rest (T-pose) mesh of the mean shape, metres.
    shapedirs: (V, 3, n) shape directions (metres per unit beta).
    posedirs: (V, 3, 9 * (J - 1)) pose-corrective directions, or None when the model has none.
    J_regressor: (J, V) joint regressor (dense).
    weights: (V, J) skinning weights, rows summing to 1.
    parents: (J,) parent joint, -1 for the root (from kintree_table[0]).
    faces: (F, 3) int64 triangle vertex indices.
    landmarks: named keypoint landmarks (see :mod:`mvcap.body.regressors`), or None.
    name: display name; source: the file it came from; sha256: of that file.
    """

    name: str
    v_template: np.ndarray
    shapedirs: np.ndarray
    posedirs: np.ndarray | None
    J_regressor: np.ndarray
    weights: np.ndarray
    parents: tuple[int, ...]
    faces: np.ndarray
    gender: str = "neutral"
    sha256: str = ""
    source: str = ""
    landmarks: LandmarkTable | None = field(default=None, repr=False)

    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    @property
    def num_joints(self) -> int:
        return len(self.parents)

    @property
    def num_betas(self) -> int:
        return int(self.shapedirs.shape[2])


def sha256_of(path) -> str:
    """The hex SHA-256 of the file at ``path`` (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
