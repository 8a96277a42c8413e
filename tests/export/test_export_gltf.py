"""body.glb: read back with pygltflib and skinned from the file's own data; structure checked by trimesh too."""

from __future__ import annotations

import dataclasses
import json
import struct

import numpy as np
import pygltflib
import pytest
import trimesh

from mvcap.errors import MvcapInputError
from mvcap.export.axes import up_to_y_matrix
from mvcap.export.gltf import glb_bytes, top_weights, write_glb
from mvcap.export.motion import SkeletonMotion
from mvcap.skeletons import SMPL24
from motion_fixtures import lbs, toy_motion

_NP = {5126: np.float32, 5121: np.uint8, 5123: np.uint16, 5125: np.uint32}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def accessor(gltf, blob: bytes, index: int) -> np.ndarray:
    a = gltf.accessors[index]
    view = gltf.bufferViews[a.bufferView]
    width = _WIDTH[a.type]
    dtype = np.dtype(_NP[a.componentType]).newbyteorder("<")
    assert view.byteStride in (None, 0, width * dtype.itemsize)
    start = (view.byteOffset or 0) + (a.byteOffset or 0)
    arr = np.frombuffer(blob, dtype=dtype, count=a.count * width, offset=start)
    return arr.reshape(a.count, width) if width > 1 else arr


def quat_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(q_xyzw, dtype=np.float64) / np.linalg.norm(q_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def trs(translation, rotation, scale=None) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = quat_matrix(rotation if rotation is not None else [0, 0, 0, 1]) @ np.diag(
        scale if scale is not None else [1, 1, 1]
    )
    if translation is not None:
        M[:3, 3] = translation
    return M


def skin_from_file(gltf, blob: bytes, time: float) -> np.ndarray:
    """Skinned POSITIONs (N, 3) in glTF scene coordinates at ``time``, from nodes, skin and animation only."""
    anim = gltf.animations[0]
    overrides: dict[tuple[int, str], np.ndarray] = {}
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        assert s.interpolation == "LINEAR"
        times = accessor(gltf, blob, s.input).astype(np.float64)
        values = accessor(gltf, blob, s.output).astype(np.float64)
        k = int(np.argmin(np.abs(times - time)))
        assert abs(times[k] - time) < 1e-6, "this test samples at key times only"
        overrides[(ch.target.node, ch.target.path)] = values[k]
    local = {}
    for i, n in enumerate(gltf.nodes):
        if n.matrix is not None:
            local[i] = np.array(n.matrix, dtype=np.float64).reshape(4, 4).T
        else:
            local[i] = trs(
                overrides.get((i, "translation"), n.translation), overrides.get((i, "rotation"), n.rotation), n.scale
            )
    world: dict[int, np.ndarray] = {}

    def visit(i: int, parent: np.ndarray) -> None:
        world[i] = parent @ local[i]
        for c in gltf.nodes[i].children or []:
            visit(c, world[i])

    for root in gltf.scenes[gltf.scene].nodes:
        visit(root, np.eye(4))
    skin = gltf.skins[0]
    ibm = accessor(gltf, blob, skin.inverseBindMatrices).astype(np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
    joint_mats = np.stack([world[n] @ ibm[k] for k, n in enumerate(skin.joints)])
    prim = gltf.meshes[0].primitives[0]
    pos = accessor(gltf, blob, prim.attributes.POSITION).astype(np.float64)
    jnt = accessor(gltf, blob, prim.attributes.JOINTS_0).astype(np.int64)
    wgt = accessor(gltf, blob, prim.attributes.WEIGHTS_0).astype(np.float64)
    skin_mats = np.einsum("nk,nkab->nab", wgt, joint_mats[jnt])
    return np.einsum("nab,nb->na", skin_mats, np.concatenate([pos, np.ones((len(pos), 1))], 1))[:, :3]


@pytest.fixture(scope="module")
def motion():
    return toy_motion(T=6, seed=3)


@pytest.fixture(scope="module")
def glb_path(tmp_path_factory, motion):
    m = motion
    path = tmp_path_factory.mktemp("glb") / "body.glb"
    write_glb(path, m.skeleton("+z"), m.vertices, m.faces, m.weights)
    return path


def test_skinning_from_the_file_matches_numpy_lbs(glb_path, motion):
    gltf = pygltflib.GLTF2().load(str(glb_path))
    blob = gltf.binary_blob()
    C = up_to_y_matrix("+z")
    expected = lbs(motion) @ C.T  # world -> glTF's Y-up
    for t in (0, 2, 5):
        got = skin_from_file(gltf, blob, t / motion.fps)
        np.testing.assert_allclose(got, expected[t], atol=1e-5)


def test_armature_is_named_and_stands_upright_at_rest(glb_path, motion):
    """Issue 26: the armature's top node was 'mvcap_world_to_gltf' and carried the world rotation, so in Blender the
    armature lay on its side at rest. Now it is 'mvcap_body' with no transform and the bind pose is the model's T-pose."""
    gltf = pygltflib.GLTF2().load(str(glb_path))
    blob = gltf.binary_blob()
    roots = gltf.scenes[gltf.scene].nodes
    skin = gltf.skins[0]
    top = [i for i in roots if skin.joints[0] in (gltf.nodes[i].children or [])]
    assert len(top) == 1 and gltf.nodes[top[0]].name == "mvcap_body"
    node = gltf.nodes[top[0]]
    assert node.rotation is None and node.translation is None and node.scale is None and node.matrix is None
    assert not any(n.name == "mvcap_world_to_gltf" for n in gltf.nodes)
    assert any(gltf.nodes[i].skin == 0 for i in roots)  # the skinned mesh node sits at the scene root
    # the bind pose (what Blender makes the bones' rest from): joint j at inverse(IBM_j), under an untransformed armature
    ibm = accessor(gltf, blob, skin.inverseBindMatrices).astype(np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
    bind = {gltf.nodes[n].name: np.linalg.inv(ibm[k])[:3, 3] for k, n in enumerate(skin.joints)}
    head, pelvis, ankle = bind["head"], bind["pelvis"], bind["left_ankle"]
    assert (
        head[1] - pelvis[1] > 0.5 and np.hypot(head[0] - pelvis[0], head[2] - pelvis[2]) < 0.1
    )  # head above, along +Y
    assert pelvis[1] - ankle[1] > 0.7
    # the joints' own rest translations are the same upright offsets (every joint but the root, which the motion moves)
    for k, n in enumerate(skin.joints[1:], start=1):
        parent = next(p for p in skin.joints if n in (gltf.nodes[p].children or []))
        np.testing.assert_allclose(
            gltf.nodes[n].translation, bind[gltf.nodes[n].name] - bind[gltf.nodes[parent].name], atol=1e-6
        )


@pytest.mark.parametrize("up", ["+z", "-y", "+x", "unknown"])
def test_the_world_rotation_is_in_the_root_motion(tmp_path, motion, up):
    """The skinned body at every key is the world's turned Y-up: nothing moved by putting C into the root joint."""
    m = motion
    path = write_glb(tmp_path / "body.glb", m.skeleton(up), m.vertices, m.faces, m.weights)
    gltf = pygltflib.GLTF2().load(str(path))
    expected = lbs(m) @ up_to_y_matrix(up).T
    for t in (0, 3):
        np.testing.assert_allclose(skin_from_file(gltf, gltf.binary_blob(), t / m.fps), expected[t], atol=1e-5)


def test_frame_rate_is_recorded_and_keys_fall_on_whole_frames(tmp_path, motion):
    """Issue 26: the frame rate was recorded nowhere (Blender imported 60 fps as 24). glTF has no fps field:
    it is in the extras of the asset, the scene and the animation, and every key time is k / fps."""
    m = motion
    path = write_glb(tmp_path / "body.glb", dataclasses.replace(m, fps=60.0).skeleton(), m.vertices, m.faces, m.weights)
    gltf = pygltflib.GLTF2().load(str(path))
    for where in (gltf.asset.extras, gltf.scenes[gltf.scene].extras, gltf.animations[0].extras):
        assert where["fps"] == 60.0 and where["frames"] == 6
    blob = gltf.binary_blob()
    for sampler in gltf.animations[0].samplers:
        times = accessor(gltf, blob, sampler.input).astype(np.float64)
        np.testing.assert_allclose(times * 60.0, np.arange(6), rtol=0, atol=1e-5)


def test_animation_layout(glb_path, motion):
    gltf = pygltflib.GLTF2().load(str(glb_path))
    blob = gltf.binary_blob()
    anim = gltf.animations[0]
    paths = sorted((gltf.nodes[c.target.node].name, c.target.path) for c in anim.channels)
    assert ("pelvis", "translation") in paths and len(paths) == 25
    assert {p for _, p in paths} == {"rotation", "translation"}
    times = accessor(gltf, blob, anim.samplers[0].input)
    np.testing.assert_allclose(times, np.arange(6) / 30.0, atol=1e-7)
    a = gltf.accessors[anim.samplers[0].input]
    assert a.min == [0.0] and a.max[0] == pytest.approx(5 / 30.0)
    rot = next(c for c in anim.channels if c.target.path == "rotation")
    q = accessor(gltf, blob, anim.samplers[rot.sampler].output)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    prim = gltf.meshes[0].primitives[0]
    assert gltf.accessors[prim.attributes.JOINTS_0].componentType == 5121  # UNSIGNED_BYTE
    assert gltf.accessors[prim.attributes.WEIGHTS_0].componentType == 5126  # FLOAT
    pa = gltf.accessors[prim.attributes.POSITION]
    pos = accessor(gltf, blob, prim.attributes.POSITION)
    assert pa.min == pos.min(0).tolist() and pa.max == pos.max(0).tolist()
    assert [n.name for n in gltf.nodes if n.name][1:25] == list(SMPL24.names)


def test_glb_container_layout(glb_path):
    data = glb_path.read_bytes()
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    js_len, js_type = struct.unpack_from("<II", data, 12)
    assert js_type == 0x4E4F534A and js_len % 4 == 0
    js = data[20 : 20 + js_len]
    doc = json.loads(js.decode("ascii"))
    assert js.rstrip(b" ") == js.rstrip()  # padded with spaces only
    bin_len, bin_type = struct.unpack_from("<II", data, 20 + js_len)
    assert bin_type == 0x004E4942 and bin_len % 4 == 0
    assert 28 + js_len + bin_len == len(data)
    assert doc["buffers"][0]["byteLength"] <= bin_len < doc["buffers"][0]["byteLength"] + 4
    assert all(v["byteOffset"] % 4 == 0 for v in doc["bufferViews"])
    assert doc["asset"]["version"] == "2.0"


def test_trimesh_reads_the_mesh(glb_path, motion):
    scene = trimesh.load(str(glb_path), process=False)
    meshes = list(scene.geometry.values()) if hasattr(scene, "geometry") else [scene]
    assert len(meshes) == 1
    assert len(meshes[0].vertices) == len(motion.vertices)
    assert len(meshes[0].faces) == len(motion.faces)


def test_top_weights_keeps_four_and_renormalises():
    w = np.array([[0.1, 0.3, 0.05, 0.25, 0.2, 0.1], [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
    idx, w4 = top_weights(w)
    assert idx[0].tolist() == [1, 3, 4, 0]  # 0.1 at joint 0 wins the tie with joint 5 (first index)
    np.testing.assert_allclose(w4[0], np.array([0.3, 0.25, 0.2, 0.1]) / 0.85)
    assert idx[1].tolist() == [2, 0, 0, 0] and w4[1].tolist() == [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(MvcapInputError, match="vertex 0 has no positive weight"):
        top_weights(np.zeros((1, 3)))


def test_bad_inputs_are_reported(motion):
    m = motion
    with pytest.raises(MvcapInputError, match=r"skin_weights: expected shape \(72, 24\)"):
        glb_bytes(m.skeleton(), m.vertices, m.faces, m.weights[:, :23])
    with pytest.raises(MvcapInputError, match="rotvecs: expected shape"):  # rotation matrices where axis-angle belongs
        SkeletonMotion(m.joints, m.parents, m.rotations, m.transl, 30.0)
    with pytest.raises(MvcapInputError, match="up_axis 'w'"):
        m.skeleton(up_axis="w")
    with pytest.raises(MvcapInputError, match="at least one frame"):
        glb_bytes(
            SkeletonMotion(m.joints, m.parents, m.rotvecs[:0], m.transl[:0], 30.0), m.vertices, m.faces, m.weights
        )
