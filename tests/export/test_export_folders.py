"""Folder exports (obj -> meshes/, easymocap -> smpl/): written whole, never mixed with another trial's files."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mvcap.errors import MvcapInputError
from mvcap.export.folders import MARKER, read_marker, run_owner, write_folder_export
from conftest import run_cli
from run_fixtures import keypoint_run_args


def snapshot(folder):
    """{relative path: bytes} of every file under ``folder``."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def two_trials(keypoint_capture, tmp_path_factory):  # noqa: F811
    """Trial A, run with --export npz,obj,easymocap; trial B, a second trial folder (a copy of A's, so another run)."""
    cap = keypoint_capture
    root = tmp_path_factory.mktemp("trials")
    a = root / "trialA"
    with pytest.raises(SystemExit) as exc:
        from mvcap.cli.main import entry

        entry(keypoint_run_args(cap, a, "--export", "npz,obj,easymocap"))
    assert exc.value.code == 0
    b = root / "trialB"
    shutil.copytree(a, b)
    with pytest.raises(SystemExit) as exc:
        entry(["export", str(b), "--export", "obj"])  # B's own meshes/ (its run.json records it), now marked as B's
    assert exc.value.code == 0
    (b / "meshes" / "000000.obj").write_text("# trial B's own mesh\n")  # B's meshes differ from A's
    return a, b


def test_export_into_another_trials_meshes_is_refused_and_leaves_them_untouched(two_trials, capsys):
    a, b = two_trials
    before = snapshot(b / "meshes")
    code, _, err = run_cli(["export", a, "--export", "obj", "-o", b / "meshes"], capsys)
    assert code == 2, err
    assert "holds the obj export of another run" in err and "nothing was changed" in err
    assert snapshot(b / "meshes") == before
    assert sorted(p.name for p in b.iterdir() if p.name.startswith(".")) == []  # no temporary sibling left


def test_export_into_a_lab_folder_or_another_formats_folder_is_refused(two_trials, capsys, tmp_path):
    a, _ = two_trials
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "notes.txt").write_text("session notes")
    code, _, err = run_cli(["export", a, "--export", "obj", "-o", lab], capsys)
    assert code == 2 and "holds files that are not an mvcap export" in err
    assert snapshot(lab) == {"notes.txt": b"session notes"}
    code, _, err = run_cli(["export", a, "--export", "obj", "-o", a / "smpl"], capsys)
    assert code == 2 and "holds an mvcap 'easymocap' export, not a obj one" in err


def test_re_export_replaces_this_runs_own_folder_whole(two_trials, capsys, tmp_path):
    a, _ = two_trials
    target = tmp_path / "meshes_a"
    assert run_cli(["export", a, "--export", "obj", "-o", target], capsys)[0] == 0
    first = snapshot(target)
    assert MARKER in first and read_marker(target) == {
        "format": "obj",
        "owner": run_owner(a, json.loads((a / "run.json").read_text())["created"]),
    }
    assert sorted(first) == sorted(snapshot(a / "meshes"))  # the same frames as the run's own meshes/
    (target / "000099.obj").write_text("a stale frame of an earlier fit")
    assert run_cli(["export", a, "--export", "obj", "-o", target], capsys)[0] == 0
    assert snapshot(target) == first  # replaced whole: the stale frame is gone, nothing mixed
    assert [p.name for p in tmp_path.iterdir()] == ["meshes_a"]  # no .meshes_a.new-/.old- left


def test_the_runs_own_unmarked_meshes_folder_is_replaced(two_trials, capsys):
    """RUN/meshes written before markers existed: run.json records it as this run's export, so it is replaced."""
    a, _ = two_trials
    (a / "meshes" / MARKER).unlink()
    (a / "meshes" / "000099.obj").write_text("stale")
    assert run_cli(["export", a, "--export", "obj"], capsys)[0] == 0
    assert (a / "meshes" / MARKER).is_file() and not (a / "meshes" / "000099.obj").exists()


def test_a_failed_write_keeps_the_previous_export(tmp_path):
    owner = run_owner(tmp_path / "run", "2026-12-19T00:00:00+00:00")

    def frames(n):
        def write(folder):
            paths = [folder / f"{k:06d}.obj" for k in range(n)]
            for k, p in enumerate(paths):
                p.write_text(str(k))
            return paths

        return write

    target = tmp_path / "meshes"
    paths = write_folder_export(target, "obj", owner, frames(3))
    assert paths == [target / f"{k:06d}.obj" for k in range(3)]
    before = snapshot(target)

    def broken(folder):
        (folder / "000000.obj").write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_folder_export(target, "obj", owner, broken)
    assert snapshot(target) == before and [p.name for p in tmp_path.iterdir()] == ["meshes"]
    with pytest.raises(MvcapInputError, match="another run"):
        write_folder_export(target, "obj", run_owner(tmp_path / "other", "x"), frames(1))
    assert snapshot(target) == before


def test_cli_bvh_is_metres_upright_and_glb_records_the_runs_fps(two_trials, capsys, tmp_path):
    """mvcap export's defaults end to end (issue 26): BVH in metres starting with HIERARCHY, upright at rest;
    body.glb with the run's 30 fps in its extras and the armature named mvcap_body."""
    import bvh
    import pygltflib

    a, _ = two_trials
    code, _, err = run_cli(["export", a, "--export", "bvh", "-o", tmp_path / "body.bvh"], capsys)
    assert code == 0, err
    text = (tmp_path / "body.bvh").read_text()
    assert text.splitlines()[0] == "HIERARCHY"
    mocap = bvh.Bvh(text)
    rest_y = {}
    for name in mocap.get_joints_names():
        parent = mocap.joint_parent(name)
        rest_y[name] = mocap.joint_offset(name)[1] + (rest_y[parent.name] if parent is not None else 0.0)
    assert 0.4 < rest_y["head"] - rest_y["pelvis"] < 0.8  # metres, along +Y (centimetres would be 40-80)
    code, _, err = run_cli(["export", a, "--export", "bvh", "--bvh-units", "cm", "-o", tmp_path / "cm.bvh"], capsys)
    assert code == 0, err
    cm = bvh.Bvh((tmp_path / "cm.bvh").read_text())
    np.testing.assert_allclose(cm.joint_offset("left_knee"), 100 * np.array(mocap.joint_offset("left_knee")), atol=1e-4)
    code, _, err = run_cli(["export", a, "--export", "bvh", "--bvh-units", "inch"], capsys)
    assert code == 2 and "--bvh-units inch: expected m or cm" in err
    code, _, err = run_cli(["export", a, "--export", "glb", "-o", tmp_path / "body.glb"], capsys)
    assert code == 0, err
    gltf = pygltflib.GLTF2().load(str(tmp_path / "body.glb"))
    assert gltf.asset.extras["fps"] == 30.0 and gltf.animations[0].extras["fps"] == 30.0
    assert gltf.nodes[gltf.scenes[0].nodes[0]].name == "mvcap_body"
