"""The canonical frame: "up" from the rig and the person, in any world."""

from __future__ import annotations

import numpy as np
import pytest

from mvcap.calib.camera import Camera
from mvcap.skeletons import BLAZEPOSE33
from mvcap.synth.rigs import look_at, ring_rig
from mvcap.synth.keypoints import walking_body
from mvcap.estimator.canonical import body_yaw, estimate_canonical_frame, yaw_rotation
from mvcap.geometry.up_axis import closest_axis, person_up
from mvcap.rotations import axis_angle_to_matrix_np


def _rotate_world(cams, Q: np.ndarray, offset=np.zeros(3)) -> list[Camera]:
    """The same rig in a world rotated by Q and shifted: X' = Q X + offset."""
    out = []
    for c in cams:
        R = c.R @ Q.T
        out.append(c.with_(R=R, t=c.t - R @ offset))
    return out


def _random_rotation(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = rng.normal(size=3)
    return axis_angle_to_matrix_np(v / np.linalg.norm(v) * rng.uniform(0.3, 3.0))


def test_plus_z_rig():
    fr = estimate_canonical_frame(ring_rig(4))
    assert fr.up_axis == "+z" and fr.snapped
    np.testing.assert_allclose(fr.world_to_canonical @ [0, 0, 1], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(fr.world_to_canonical @ fr.world_to_canonical.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(fr.world_to_canonical) == pytest.approx(1.0)


def test_panoptic_like_minus_y_rig_at_varied_heights():
    """CMU Panoptic: -y up, cameras on a dome at many heights (no camera plane)."""
    cams = []
    for i in range(10):
        a = 2 * np.pi * i / 10
        h = [0.3, 1.2, 2.4][i % 3]
        centre = np.array([3.0 * np.cos(a), -h, 3.0 * np.sin(a)])
        R, t = look_at(centre, [0.0, -1.0, 0.0], up=[0.0, -1.0, 0.0])
        cams.append(
            Camera(f"c{i}", (640, 480), np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]]), np.zeros(5), R, t)
        )
    fr = estimate_canonical_frame(cams)
    assert fr.up_axis == "-y"
    np.testing.assert_allclose(fr.up, [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(fr.world_to_canonical @ [0, -1, 0], [0, 1, 0], atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_arbitrarily_rotated_worlds_give_the_same_canonical_frame(seed):
    rig = list(ring_rig(5))
    Q = _random_rotation(seed)
    rotated = _rotate_world(rig, Q, offset=np.array([4.0, -2.0, 7.0]))
    a = estimate_canonical_frame(rig, snap=False)
    b = estimate_canonical_frame(rotated, snap=False)
    np.testing.assert_allclose(b.up, Q @ a.up, atol=1e-9)
    np.testing.assert_allclose(b.world_to_canonical, a.world_to_canonical @ Q.T, atol=1e-9)
    # canonical coordinates of the cameras are the same in both worlds (up to the shift)
    ca = np.stack([a.world_to_canonical @ c.center for c in rig])
    cb = np.stack([b.world_to_canonical @ c.center for c in rotated])
    np.testing.assert_allclose(cb - cb.mean(0), ca - ca.mean(0), atol=1e-9)
    # up is found to within a degree of the true up in the rotated world
    true_up = Q @ np.array([0.0, 0.0, 1.0])
    assert np.degrees(np.arccos(np.clip(b.up @ true_up, -1, 1))) < 1.0
    named = estimate_canonical_frame(rotated)
    expected = closest_axis(true_up, 10.0)[0]
    assert named.up_axis == expected


def test_tilted_cameras_without_a_plane_still_find_up():
    """Two cameras (no plane), both tilted down 25 degrees toward the subject."""
    cams = []
    for i, a in enumerate([0.0, 1.2]):
        centre = np.array([4 * np.cos(a), 4 * np.sin(a), 2.8])
        R, t = look_at(centre, [0.0, 0.0, 1.0])
        cams.append(
            Camera(f"c{i}", (640, 480), np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]]), np.zeros(5), R, t)
        )
    fr = estimate_canonical_frame(cams)
    assert fr.up_axis == "+z"
    assert fr.axis_angle_deg < 25.0


def test_person_settles_the_sign_when_cameras_are_upside_down():
    rig = list(ring_rig(4))
    flip = np.diag([-1.0, -1.0, 1.0])  # every camera rolled 180 degrees about its optical axis
    upside_down = [c.with_(R=flip @ c.R, t=flip @ c.t) for c in rig]
    assert estimate_canonical_frame(upside_down).up_axis == "-z"
    kp = walking_body(10)  # (T, 33, 3), +z up
    fr = estimate_canonical_frame(upside_down, kp, BLAZEPOSE33)
    assert fr.up_axis == "+z" and "person" in fr.evidence
    np.testing.assert_allclose(person_up(kp, BLAZEPOSE33), [0, 0, 1], atol=0.05)


def test_unknown_axis_and_no_snapping():
    up = np.array([0.0, np.sin(np.radians(20)), np.cos(np.radians(20))])
    assert closest_axis(up)[0] == "unknown"
    assert closest_axis(up, 25.0)[0] == "+z"
    Q = axis_angle_to_matrix_np(np.array([np.radians(5.0), 0.0, 0.0]))
    fr = estimate_canonical_frame(_rotate_world(ring_rig(4), Q), snap=False)
    assert fr.up_axis == "+z" and not fr.snapped and fr.axis_angle_deg == pytest.approx(5.0, abs=0.1)


def test_body_yaw_points_the_cuboid_x_axis_to_the_left_hip():
    kp = np.full((33, 3), np.nan)
    li, ri = BLAZEPOSE33.hip_indices
    left = np.array([np.cos(0.7), 0.0, -np.sin(0.7)]) * 0.1  # canonical frame, +y up
    kp[li], kp[ri] = left + [0, 1, 0], -left + [0, 1, 0]
    yaw = body_yaw(kp, BLAZEPOSE33)
    assert yaw == pytest.approx(0.7)
    np.testing.assert_allclose(yaw_rotation(yaw)[:, 0], left / 0.1, atol=1e-12)
