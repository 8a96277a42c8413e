"""The one world-to-Y-up rotation shared by the exports whose formats are Y-up.

glTF, BVH and OpenSim's TRC are Y-up; mvcap's world is whatever the
calibration defines, with its up axis recorded as ``up_axis`` ("+z", "-y", ...
or "unknown"). Each Y-up writer rotates the world by ``C = up_to_y_matrix(up)``
(``x_yup = C @ x_world``), a proper rotation (det +1, no mirroring) with
``C @ up = (0, 1, 0)``:

======== ==================================== ====================================
up_axis  (X, Y, Z) in the Y-up file           note
======== ==================================== ====================================
+y       ( x,  y,  z)                          unchanged
-y       ( x, -y, -z)                          180 deg about x (CMU Panoptic)
+z       ( y,  z,  x)                          Pose2Sim's ``zup2yup`` column order
-z       ( y, -z, -x)
+x       ( z,  x,  y)
-x       ( z, -x, -y)
unknown  ( x,  y,  z)                          written unchanged; the file may not be upright
======== ==================================== ====================================

The positive cases are cyclic permutations of the axes (Pose2Sim's convention
for +z); each negative case is its positive one followed by 180 degrees about
the new X axis.
"""

from __future__ import annotations

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.geometry.up_axis import UP_AXES


_ROWS = {
    "+y": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    "-y": ((1, 0, 0), (0, -1, 0), (0, 0, -1)),
    "+z": ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
    "-z": ((0, 1, 0), (0, 0, -1), (-1, 0, 0)),
    "+x": ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    "-x": ((0, 0, 1), (-1, 0, 0), (0, -1, 0)),
    "unknown": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
}


def normalize_up_axis(up_axis: str) -> str:
    """'+Z', 'z', ' -y ' -> '+z', '-y'; raise MvcapInputError for anything else."""
    key = str(up_axis).strip().lower()
    if key in ("x", "y", "z"):
        key = "+" + key
    if key not in _ROWS:
        raise MvcapInputError(f"up_axis '{up_axis}': expected one of {', '.join(UP_AXES)}")
    return key


def up_to_y_matrix(up_axis: str) -> np.ndarray:
    """(3, 3) float64 rotation C with ``x_yup = C @ x_world`` and ``C @ up = +y`` (see the table above)."""
    return np.array(_ROWS[normalize_up_axis(up_axis)], dtype=np.float64)
