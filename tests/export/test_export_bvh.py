"""body.bvh: parsed back (own parser, and the `bvh` package) and posed by FK from the Euler angles."""

from __future__ import annotations

import bvh
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mvcap.skeletons import SMPL24
from mvcap.errors import MvcapInputError
from mvcap.export.axes import up_to_y_matrix
from mvcap.export.bvh import bvh_text, write_bvh
from mvcap.export.motion import SkeletonMotion
from mvcap.rotations import axis_angle_to_matrix_np
from motion_fixtures import posed_joints, toy_motion


def rot(axis: str, deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def parse_bvh(text: str):
    """Minimal BVH reader: joints (name, parent, offset, channels) in file order, End Sites, motion rows.
    A '#' starts a comment to the end of its line."""
    tokens = " ".join(line.split("#", 1)[0] for line in text.splitlines()).split()
    i = 0
    joints: list[dict] = []
    stack: list[int] = []
    end_sites: dict[int, np.ndarray] = {}
    assert tokens[0] == "HIERARCHY"
    i = 1
    pending = None
    while tokens[i] != "MOTION":
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            pending = {"name": tokens[i + 1], "parent": stack[-1] if stack else -1}
            i += 2
        elif tok == "End":
            assert tokens[i + 1] == "Site"
            pending = {"end_of": stack[-1]}
            i += 2
        elif tok == "{":
            if "end_of" in pending:
                stack.append(-1 - pending["end_of"])  # marker for an End Site block
            else:
                joints.append(pending)
                stack.append(len(joints) - 1)
            i += 1
        elif tok == "}":
            stack.pop()
            i += 1
        elif tok == "OFFSET":
            off = np.array([float(x) for x in tokens[i + 1 : i + 4]])
            if stack[-1] < 0:
                end_sites[-1 - stack[-1]] = off
            else:
                joints[stack[-1]]["offset"] = off
            i += 4
        elif tok == "CHANNELS":
            n = int(tokens[i + 1])
            joints[stack[-1]]["channels"] = tokens[i + 2 : i + 2 + n]
            i += 2 + n
        else:
            raise AssertionError(f"unexpected token {tok}")
    assert tokens[i + 1] == "Frames:" and tokens[i + 3 : i + 5] == ["Frame", "Time:"]
    n_frames, frame_time = int(tokens[i + 2]), float(tokens[i + 5])
    values = np.array([float(x) for x in tokens[i + 6 :]])
    n_ch = sum(len(j["channels"]) for j in joints)
    return joints, end_sites, values.reshape(n_frames, n_ch), frame_time


def bvh_fk(joints, motion: np.ndarray) -> np.ndarray:
    """(T, J, 3) joint positions in the file's frame and units: parent @ T(offset [+ position]) @ R(channels in order)."""
    T = motion.shape[0]
    out = np.zeros((T, len(joints), 3))
    for t in range(T):
        col = 0
        world = []
        for j, jt in enumerate(joints):
            pos = jt["offset"].copy()
            R = np.eye(3)
            for ch in jt["channels"]:
                v = motion[t, col]
                col += 1
                if ch.endswith("position"):
                    pos[" XYZ".index(ch[0]) - 1] += v
                else:
                    R = R @ rot(ch[0], v)
            M = np.eye(4)
            M[:3, :3], M[:3, 3] = R, pos
            if jt["parent"] >= 0:
                M = world[jt["parent"]] @ M
            world.append(M)
            out[t, j] = M[:3, 3]
    return out


@pytest.fixture(scope="module")
def motion():
    m = toy_motion(T=4, seed=5)
    # frame 1, left knee: x = 90 deg (gimbal lock of Z-X-Y Euler angles); a joint's local rotation is written as it is
    m.rotvecs[1, 4] = Rotation.from_matrix(rot("Z", 30) @ rot("X", 90) @ rot("Y", -40)).as_rotvec()
    m.rotations[1, 4] = axis_angle_to_matrix_np(m.rotvecs[1, 4])
    return m


@pytest.mark.parametrize("up,units", [("+z", "m"), ("-y", "m"), ("unknown", "m"), ("+z", "cm"), ("+x", "m")])
def test_fk_of_parsed_euler_angles_matches_numpy_fk(motion, up, units):
    m = motion
    text = bvh_text(m.skeleton(up), units=units)
    assert text.splitlines()[0] == "HIERARCHY"
    joints, _, values, frame_time = parse_bvh(text)
    names = [j["name"] for j in joints]
    assert sorted(names) == sorted(SMPL24.names) and names[0] == "pelvis"
    order = [SMPL24.names.index(n) for n in names]
    assert [names.index(SMPL24.names[m.parents[k]]) if m.parents[k] >= 0 else -1 for k in order] == [
        j["parent"] for j in joints
    ]
    assert frame_time == pytest.approx(1 / 30, abs=1e-8)
    got_m = bvh_fk(joints, values) / (100.0 if units == "cm" else 1.0)  # file units -> m, file (Y-up) frame
    expected = posed_joints(m)[:, order] @ up_to_y_matrix(up).T
    np.testing.assert_allclose(got_m, expected, atol=1e-6)


def test_layout_channels_and_end_sites(motion):
    m = motion
    text = bvh_text(m.skeleton("+z"), units="cm")
    joints, end_sites, values, _ = parse_bvh(text)
    assert joints[0]["channels"] == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    assert all(j["channels"] == ["Zrotation", "Xrotation", "Yrotation"] for j in joints[1:])
    np.testing.assert_array_equal(joints[0]["offset"], [0, 0, 0])
    leaves = sorted(joints[k]["name"] for k in end_sites)
    assert leaves == sorted(["head", "left_foot", "right_foot", "left_hand", "right_hand"])
    C = up_to_y_matrix("+z")
    knee = next(j for j in joints if j["name"] == "left_knee")
    np.testing.assert_allclose(
        knee["offset"], 100 * (m.joints[4] - m.joints[1]), atol=1e-6
    )  # centimetres, the model's Y-up rest
    np.testing.assert_allclose(values[:, :3], 100 * (m.joints[0] + m.transl) @ C.T, atol=1e-6)
    # BVH starts with the keyword alone; 'Frames: n' and 'Frame Time: dt' exactly 2 and 3 tokens; then only rows
    lines = text.splitlines()
    assert lines[0] == "HIERARCHY"
    assert "MOTION\nFrames: 4\nFrame Time: 0.03333333\n" in text
    assert all("#" not in line for line in lines)


def test_bvh_package_reads_it(tmp_path, motion):
    m = motion
    path = write_bvh(tmp_path / "body.bvh", m.skeleton("+z"))
    mocap = bvh.Bvh(path.read_text())
    assert mocap.nframes == 4 and len(mocap.frames) == 4 and mocap.frame_time == pytest.approx(1 / 30, abs=1e-8)
    assert sorted(mocap.get_joints_names()) == sorted(SMPL24.names)
    assert mocap.joint_parent("left_knee").name == "left_hip"
    assert mocap.joint_channels("left_knee") == ["Zrotation", "Xrotation", "Yrotation"]
    angles = np.array(mocap.frames_joint_channels("left_elbow", ["Zrotation", "Xrotation", "Yrotation"]), dtype=float)
    C = up_to_y_matrix("+z")
    R = np.stack([rot("Z", a) @ rot("X", b) @ rot("Y", c) for a, b, c in angles])
    np.testing.assert_allclose(R, m.rotations[:, 18], atol=1e-7)
    angles = np.array(mocap.frames_joint_channels("pelvis", ["Zrotation", "Xrotation", "Yrotation"]), dtype=float)
    R = np.stack([rot("Z", a) @ rot("X", b) @ rot("Y", c) for a, b, c in angles])
    np.testing.assert_allclose(R, C @ m.rotations[:, 0], atol=1e-7)  # the world's rotation is in the root's channels


def bvh_package_fk(mocap) -> tuple[list[str], np.ndarray]:
    """(joint names, (T, J, 3) positions in the file's frame and units) by forward kinematics from what the
    `bvh` package reads: each joint's OFFSET, channels and per-frame values, parent @ T(offset + position) @ R."""
    names = mocap.get_joints_names()
    T = mocap.nframes
    out = np.zeros((T, len(names), 3))
    world: dict[str, np.ndarray] = {}
    for t in range(T):
        for j, name in enumerate(names):
            channels = mocap.joint_channels(name)
            values = [float(v) for v in mocap.frame_joint_channels(t, name, channels)]
            M = np.eye(4)
            M[:3, 3] = mocap.joint_offset(name)
            R = np.eye(3)
            for ch, v in zip(channels, values):
                if ch.endswith("position"):
                    M[" XYZ".index(ch[0]) - 1, 3] += v
                else:
                    R = R @ rot(ch[0], v)
            M[:3, :3] = R
            parent = mocap.joint_parent(name)
            world[name] = world[parent.name] @ M if parent is not None else M
            out[t, j] = world[name][:3, 3]
    return names, out


@pytest.mark.parametrize("up", ["+z", "-y", "+x"])
def test_rest_pose_is_upright_and_the_motion_unchanged_in_the_world(tmp_path, motion, up):
    """Issue 26: the rest offsets lay on their side (the capture's axes); now the rest is the model's Y-up T-pose
    and the world rotation sits in the root's channels, so the animated joints are where they were."""
    m = motion
    path = write_bvh(tmp_path / "body.bvh", m.skeleton(up))
    mocap = bvh.Bvh(path.read_text())
    names, got = bvh_package_fk(mocap)
    order = [SMPL24.names.index(n) for n in names]
    C = up_to_y_matrix(up)
    np.testing.assert_allclose(
        got, posed_joints(m)[:, order] @ C.T, atol=1e-4
    )  # metres (the default), world turned Y-up
    # rest pose (every channel zero): the sum of OFFSETs from the pelvis
    rest = {}
    for name in names:
        parent = mocap.joint_parent(name)
        rest[name] = np.array(mocap.joint_offset(name)) + (rest[parent.name] if parent is not None else 0.0)
    head, pelvis, ankle = rest["head"], rest["pelvis"], rest["left_ankle"]
    assert (
        head[1] - pelvis[1] > 0.5 and abs(head[0] - pelvis[0]) < 0.1 and abs(head[2] - pelvis[2]) < 0.1
    )  # head above, along +Y
    assert pelvis[1] - ankle[1] > 0.7
    assert (
        abs(rest["left_wrist"][1] - rest["left_shoulder"][1]) < 0.1
        and rest["left_wrist"][0] - rest["left_shoulder"][0] > 0.4
    )  # T-pose arms


def test_default_units_are_metres(tmp_path, motion):
    """Issue 26: centimetres gave a 160 m figure in Blender at scale 1; metres are the default now."""
    m = motion
    text = bvh_text(m.skeleton("+z"))
    joints, _, _, _ = parse_bvh(text)
    knee = next(j for j in joints if j["name"] == "left_knee")
    np.testing.assert_allclose(knee["offset"], m.joints[4] - m.joints[1], atol=1e-8)


def test_bad_inputs(motion):
    m = motion
    with pytest.raises(MvcapInputError, match=r"joint 3 has parent 5"):
        SkeletonMotion(m.joints, [-1, 0, 0, 5] + list(m.parents[4:]), m.rotvecs, m.transl, 30)
    with pytest.raises(MvcapInputError, match="not a valid BVH joint name"):
        bvh_text(SkeletonMotion(m.joints, m.parents, m.rotvecs, m.transl, 30, joint_names=["left hip"] * 24))
    with pytest.raises(MvcapInputError, match="fps"):
        SkeletonMotion(m.joints, m.parents, m.rotvecs, m.transl, 0)
    with pytest.raises(MvcapInputError, match="BVH units 'mm'"):
        bvh_text(m.skeleton(), units="mm")
