"""Finding "up" on real-looking rigs: rolled phones, cameras at different heights, a rotated world."""

from __future__ import annotations

import numpy as np
import pytest

from mvcap.calib.camera import Camera
from mvcap.synth.rigs import look_at
from mvcap.skeletons import BLAZEPOSE33
from mvcap.synth.keypoints import walking_body
from mvcap.rotations import axis_angle_to_matrix_np
from mvcap.geometry.up_axis import find_up


def _phones(roll_deg, heights, world=np.eye(3)):
    """Portrait phones placed unevenly around a subject, each rolled about its optical axis; ``world``
    rotates the whole scene."""
    cams = []
    for i, (roll, h, a) in enumerate(zip(roll_deg, heights, (0.0, 1.2, 2.0, 4.0))):
        centre = np.array([3.5 * np.cos(a), 3.5 * np.sin(a), h])
        R, t = look_at(centre, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
        Rr = axis_angle_to_matrix_np(np.array([0.0, 0.0, np.radians(roll)]))
        R = Rr @ R @ world.T
        c = world @ centre
        K = np.array([[1600.0, 0, 539.5], [0, 1600.0, 959.5], [0, 0, 1]])
        cams.append(Camera(f"cam{i + 1:02d}", (1080, 1920), K, np.zeros(5), R, -R @ c))
    return cams


def test_rolled_phones_at_several_heights_still_name_the_axis():
    cams = _phones([15, 0, 0, -15], [1.7, 2.0, 1.9, 1.75])
    est = find_up(cams)
    assert est.up_axis == "+z" and "consensus" in est.evidence
    rec = est.record()
    assert rec["cues"]["horizon"]["angle_deg"] > 10 and rec["cues"]["camera_plane"]["angle_deg"] < 5


@pytest.mark.parametrize("axis,expected", [((1.0, 0, 0), "-y"), ((0, 1.0, 0), "+x")])
def test_rotated_world_gives_the_rotated_axis(axis, expected):
    Q = axis_angle_to_matrix_np(np.array(axis) * np.pi / 2)  # +z goes to Q @ +z
    cams = _phones([15, 0, 0, -15], [1.7, 2.0, 1.9, 1.75], world=Q)
    kp = walking_body(30) @ Q.T
    est = find_up(cams, kp, BLAZEPOSE33)
    assert est.up_axis == expected
    np.testing.assert_allclose(est.up, Q @ [0, 0, 1.0], atol=1e-9)


def test_the_floor_is_a_cue_when_the_feet_cover_it():
    kp = walking_body(300)  # 10 s around a circle: the lowest foot points span the floor
    cams = _phones([15, 0, 0, -15], [1.7, 2.0, 1.9, 1.75])
    est = find_up(cams, kp, BLAZEPOSE33)
    assert "floor" in est.cues and est.cues["floor"] @ np.array([0, 0, 1.0]) > np.cos(np.radians(5))
