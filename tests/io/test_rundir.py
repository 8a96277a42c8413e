"""Run directory: manifest, stage cache, resume, refusal to clobber, atomic writes."""

from __future__ import annotations

import json

import pytest

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_text
from mvcap.io.rundir import MANIFEST, RunDir, key_of


def test_new_run_records_versions_and_stage_status(tmp_path):
    run = RunDir.open(tmp_path / "out")
    m = json.loads((tmp_path / "out" / MANIFEST).read_text())
    assert m["format_version"] == 1 and "numpy" in m["versions"] and "torch" in m["versions"]
    with run.running("a", key_of({"x": 1}), ["a.txt"]) as info:
        atomic_write_text(run.file("a.txt"), "hello")
        info["count"] = 3
    m = json.loads((tmp_path / "out" / MANIFEST).read_text())
    assert m["stages"]["a"]["status"] == "done" and m["stages"]["a"]["count"] == 3
    assert m["stages"]["a"]["seconds"] >= 0
    assert run.is_fresh("a", key_of({"x": 1}), ["a.txt"])
    assert not run.is_fresh("a", key_of({"x": 2}), ["a.txt"])
    run.file("a.txt").unlink()
    assert not run.is_fresh("a", key_of({"x": 1}), ["a.txt"])


def test_failed_stage_is_recorded_and_not_fresh(tmp_path):
    run = RunDir.open(tmp_path)
    with pytest.raises(RuntimeError):
        with run.running("b", "k", []):
            raise RuntimeError("boom")
    reopened = RunDir.open(tmp_path)
    assert reopened.manifest["stages"]["b"]["status"] == "failed"
    assert "boom" in reopened.manifest["stages"]["b"]["error"]
    assert not reopened.is_fresh("b", "k", [])


def test_killed_stage_stays_running_and_is_redone(tmp_path):
    run = RunDir.open(tmp_path)
    run.manifest["stages"]["c"] = {"status": "running", "key": "k", "outputs": []}
    run.save()
    assert not RunDir.open(tmp_path).is_fresh("c", "k", [])


def test_refuses_foreign_folder_and_incompatible_manifest(tmp_path):
    (tmp_path / "precious.txt").write_text("keep me")
    with pytest.raises(MvcapInputError, match="not empty"):
        RunDir.open(tmp_path)
    assert (tmp_path / "precious.txt").read_text() == "keep me"
    other = tmp_path / "old"
    other.mkdir()
    (other / MANIFEST).write_text(json.dumps({"format_version": 999}))
    with pytest.raises(MvcapInputError, match="incompatible"):
        RunDir.open(other)
    assert json.loads((other / MANIFEST).read_text()) == {"format_version": 999}


def test_atomic_write_keeps_old_file_on_error(tmp_path):
    from mvcap.io.atomic import atomic_path

    p = tmp_path / "x.txt"
    p.write_text("old")
    with pytest.raises(ValueError):
        with atomic_path(p) as tmp:
            tmp.write_text("half")
            raise ValueError("writer crashed")
    assert p.read_text() == "old"
    assert [q.name for q in tmp_path.iterdir()] == ["x.txt"]


def test_fingerprint_reuses_hash_until_file_changes(tmp_path):
    run = RunDir.open(tmp_path / "run")
    f = tmp_path / "in.bin"
    f.write_bytes(b"abc")
    r1 = run.fingerprint("video:a", f)
    assert r1["sha256"] == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    f.write_bytes(b"abcd")
    r2 = run.fingerprint("video:a", f)
    assert r2["sha256"] != r1["sha256"] and r2["size"] == 4


@pytest.mark.parametrize(
    "text, ok", [("0", True), ("12", True), ("²", False), ("٣", False), ("1²", False), ("", False), ("-1", False)]
)
def test_a_person_id_is_ascii_digits(text, ok):
    """issue 26: str.isdigit took '²' (and Arabic-Indic digits), which then failed int() inside the run."""
    from mvcap.io.rundir import is_person_choice, is_person_id

    assert is_person_id(text) is ok and is_person_choice(text) is ok


def test_person_superscript_exits_2(tmp_path, capsys):
    from conftest import run_cli

    code, _, err = run_cli(
        ["run", "--calib", tmp_path / "rig.yaml", "--keypoints", tmp_path, "--person", "²", "-o", tmp_path / "o"],
        capsys,
    )
    assert code == 2 and "--person ²" in err and "a whole number" in err and not (tmp_path / "o").exists()


def test_a_path_through_a_link_is_refused_and_nothing_is_written_outside(tmp_path):
    """issue 26: every write or removal under a run folder goes through RunDir.inside, which refuses a link on the way."""
    run = RunDir.open(tmp_path / "run")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "keep.txt").write_text("x")
    (run.path / "meshes").symlink_to(outside, target_is_directory=True)
    (run.path / "smpl.npz").symlink_to(outside / "keep.txt")
    for name in ("meshes", "meshes/frame_000000.obj", "smpl.npz", "../elsewhere/keep.txt"):
        with pytest.raises(MvcapInputError, match="symbolic link|not a path inside the run folder"):
            run.file(name)
    assert run.file("report.html") == run.path / "report.html"
    assert sorted(p.name for p in outside.iterdir()) == ["keep.txt"]


def test_export_bookkeeping_is_the_run_dirs(tmp_path):
    """issue 27: run.json's export records through RunDir (record_export, remove_stale_exports): an export made from
    the current fit stays, one with no record or from another fit is removed (file and record), smpl.npz never is."""
    run = RunDir.open(tmp_path / "r")
    for name in ("smpl.npz", "keypoints.trc", "body.glb"):
        (run.path / name).write_text(name)
    run.record_export("keypoints.trc", "fit-1")
    names = ["smpl.npz", "keypoints.trc", "body.glb"]
    assert run.remove_stale_exports("fit-1", names, keep=[]) == ["body.glb"]
    assert (
        (run.path / "keypoints.trc").is_file()
        and (run.path / "smpl.npz").is_file()
        and not (run.path / "body.glb").exists()
    )
    assert json.loads((run.path / "run.json").read_text())["exports"] == {"keypoints.trc": {"fit_key": "fit-1"}}
    assert run.remove_stale_exports("fit-2", names, keep=[]) == ["keypoints.trc"]
    assert json.loads((run.path / "run.json").read_text())["exports"] == {} and run.export_names() == []
