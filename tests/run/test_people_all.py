"""``mvcap run --person all``: one result per person under OUT/people/ID/, on a tiny capture of two synthetic
people (OpenPose BODY_25 JSON with both in every file, in a random order, beside plain videos of the same
length so that ``mvcap render`` can draw them); the other commands on such a run; and the rule that a
person's earlier result is replaced only by a finished one."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from mvcap.io.openpose import write_folder
from mvcap.synth.rigs import ring_rig
from mvcap.synth.keypoints import walking_body
from mvcap.skeletons import get_keypoint_set

from conftest import views_of
from run_fixtures import torso_pixel

FPS = 30.0
T = 20
SIZE = (640, 360)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def two_people_capture(tmp_path_factory):
    """(folder, rig, people3d (2, T, 25, 3)): keypoints/CAM/*.json, CAMxx.mp4 (grey frames) and rig.yaml."""
    from mvcap.calib.io import save_rig
    from mvcap.io.video import write_video

    root = tmp_path_factory.mktemp("two")
    rig = ring_rig(4, size=SIZE, f=400.0)
    people3d = np.stack([walking_body(T, FPS, keypoint_set="body25", seed=s) for s in (0, 1)])
    people3d[0, ..., :2] += np.array([-0.7, 0.0])
    people3d[1, ..., :2] += np.array([0.7, 0.0])
    cands, _ = views_of(rig, people3d, 0.5, {(1, 1): range(T // 2)}, seed=5)  # cam02 misses person 1 for a while
    for v, cam in enumerate(rig.names):
        write_folder(root / "kp" / cam, cands[v], "trial")
        write_video(root / f"{cam}.mp4", (np.full((SIZE[1], SIZE[0], 3), 60, np.uint8) for _ in range(T)), FPS)
    save_rig(rig, root / "rig.yaml")
    return root, rig, people3d


def _run(capture, out: Path, *extra: str, person: str = "all", code: int = 0):
    """``mvcap run`` of the two people's trial into ``out`` with ``--person PERSON`` (default all) and ``extra``."""
    from mvcap.cli.main import entry

    root, rig, _ = capture
    videos = [str(root / f"{c}.mp4") for c in rig.names]
    with pytest.raises(SystemExit) as exc:
        entry(
            [
                "run",
                *videos,
                "--keypoints",
                str(root / "kp"),
                "--calib",
                str(root / "rig.yaml"),
                "--fps",
                str(FPS),
                "-o",
                str(out),
                "--export",
                "npz,trc",
                "--no-refine",
                "--person",
                person,
                *extra,
            ]
        )
    assert exc.value.code == code


def _true_person(res, people3d) -> set:
    """The true people nearest the fitted hips over the frames."""
    names = list(res.keypoint_names)
    fitted = res.model_keypoints[:, [names.index("left_hip"), names.index("right_hip")]].mean(1)
    kset = get_keypoint_set("body25")
    true = people3d[:, :, [kset.index("left_hip"), kset.index("right_hip")]].mean(2)
    return set(np.argmin(np.linalg.norm(true - fitted[None], axis=-1), 0).tolist())


@pytest.fixture(scope="module")
def everyone(two_people_capture, tmp_path_factory):
    out = tmp_path_factory.mktemp("all") / "run"
    _run(two_people_capture, out)
    return out


def test_every_person_is_written_in_a_folder_of_their_own(two_people_capture, everyone, capsys):
    from mvcap.export.smpl_npz import load_smpl_npz

    _, _, people3d = two_people_capture
    manifest = json.loads((everyone / "run.json").read_text())
    assert manifest["people"]["written"] == [0, 1] and manifest["people"]["folders"] == {
        "0": "people/0",
        "1": "people/1",
    }
    assert manifest["stages"]["detect"]["person"]["requested"] == "all"
    assert sorted(p.name for p in (everyone / "people").iterdir()) == ["0", "1"]  # nothing half-written beside them
    found = set()
    for pid in (0, 1):
        folder = everyone / "people" / str(pid)
        for name in (
            "run.json",
            "sync.npz",
            "detections/cam01.npz",
            "triangulation.npz",
            "smpl.npz",
            "keypoints.trc",
            "quality.json",
            "report.html",
        ):
            assert (folder / name).is_file(), name
        res = load_smpl_npz(folder / "smpl.npz")
        who = _true_person(res, people3d)
        assert len(who) == 1  # one body, not two stitched
        found |= who
        assert res.valid.all() and np.nanmedian(res.reproj_error_px) < 5.0
        sub = json.loads((folder / "run.json").read_text())
        assert sub["config"]["person"] == str(pid) and sub["person"]["id"] == pid
        assert all(sub["stages"][s]["status"] == "done" for s in ("detect", "triangulate", "fit", "export", "report"))
        assert json.loads((folder / "quality.json").read_text())["status"] == "ok"
    assert found == {0, 1}
    # cam02 missed person 1 for half the clip: that person's detections say so, the other's do not
    present = {
        pid: json.loads((everyone / "people" / str(pid) / "run.json").read_text())["stages"]["detect"]["present"][
            "cam02"
        ]
        for pid in (0, 1)
    }
    assert sorted(present.values()) == [T // 2, T]


def test_a_second_run_reuses_every_persons_result(two_people_capture, everyone, capsys):
    before = {p: _sha(everyone / "people" / p / "smpl.npz") for p in ("0", "1")}
    capsys.readouterr()
    _run(two_people_capture, everyone)
    err = capsys.readouterr().err
    assert err.count("fit: unchanged") == 2, err
    assert {p: _sha(everyone / "people" / p / "smpl.npz") for p in ("0", "1")} == before


def test_export_loops_over_everyone_and_eval_and_opensim_ask_for_one(two_people_capture, everyone, capsys):
    from mvcap.cli.main import entry

    with pytest.raises(SystemExit) as exc:
        entry(["export", str(everyone), "--export", "bvh"])
    assert exc.value.code == 0
    assert (everyone / "people" / "0" / "body.bvh").is_file() and (everyone / "people" / "1" / "body.bvh").is_file()
    assert not (everyone / "body.bvh").exists()
    for cmd in (["eval", str(everyone), str(everyone / "people" / "0" / "smpl.npz")], ["opensim", str(everyone)]):
        capsys.readouterr()
        with pytest.raises(SystemExit) as exc:
            entry(cmd)
        err = capsys.readouterr().err
        assert exc.value.code == 2 and "people/0" in err.replace("\n", "") and "--person all" in err, err
    with pytest.raises(SystemExit) as exc:  # one person's folder is a run of its own
        entry(["eval", str(everyone / "people" / "1"), str(everyone / "people" / "1" / "smpl.npz"), "--json"])
    assert exc.value.code == 0 and json.loads(capsys.readouterr().out)["mpjpe_m"] == 0.0


def test_render_draws_every_person_in_their_own_colour(two_people_capture, everyone):
    from mvcap.cli.main import entry
    from mvcap.io.video import iter_frames
    from mvcap.render.shading import person_rgb

    _, rig, people3d = two_people_capture
    mid = people3d[:, 0].mean(1)  # (2, 3) the people at frame 0
    cam = max(rig, key=lambda c: np.linalg.norm(np.subtract(*c.project(mid))))  # the view where they are farthest apart
    with pytest.raises(SystemExit) as exc:
        entry(["render", str(everyone), "--views", cam.name])
    assert exc.value.code == 0
    frame = next(iter(iter_frames(everyone / "overlays" / f"{cam.name}.mp4"))).image.astype(float)
    for pid in (0, 1):
        u, v = torso_pixel(everyone / "people" / str(pid) / "smpl.npz", cam)
        patch = frame[v - 2 : v + 3, u - 2 : u + 3].reshape(-1, 3).mean(0)
        want = 0.4 * 60 + 0.6 * 255 * np.array(person_rgb(pid))  # alpha 0.6 over grey 60, before shading
        hue = lambda c: (c - c.mean()) / (np.linalg.norm(c - c.mean()) + 1e-9)  # noqa: E731
        assert hue(patch) @ hue(want) > 0.9, (pid, patch, want)  # that person's colour, shading aside


def test_a_person_whose_stages_fail_keeps_the_earlier_result(two_people_capture, everyone, monkeypatch, capsys):
    import mvcap.run.pipeline as driver  # the run's report stage calls the write_report it imports

    people = everyone / "people"
    before = {p: _sha(people / p / "smpl.npz") for p in ("0", "1")}
    write = driver.write_report

    def fail_for_person_1(run_path, warnings):
        if Path(run_path).name == ".1.partial":
            raise RuntimeError("killed while writing the report")
        return write(run_path, warnings)

    monkeypatch.setattr(driver, "write_report", fail_for_person_1)
    _run(two_people_capture, everyone, "--force", code=1)
    assert _sha(people / "1" / "smpl.npz") == before["1"] and (people / "1" / "report.html").is_file()  # as it was
    assert (people / ".1.partial" / "smpl.npz").is_file()  # the new fit, kept to resume from
    monkeypatch.setattr(driver, "write_report", write)
    capsys.readouterr()
    _run(two_people_capture, everyone)
    assert "person 1: fit: unchanged" in capsys.readouterr().err
    assert sorted(p.name for p in people.iterdir()) == ["0", "1"]


def test_person_all_needs_several_people_per_view(two_people_capture, tmp_path, capsys):
    from mvcap.cli.main import entry

    root, rig, _ = two_people_capture
    with pytest.raises(SystemExit) as exc:
        entry(
            [
                "run",
                *[str(root / f"{c}.mp4") for c in rig.names],
                "--calib",
                str(root / "rig.yaml"),
                "-o",
                str(tmp_path / "x"),
                "--person",
                "all",
                "--max-people",
                "1",
            ]
        )
    assert exc.value.code == 2 and "--person all" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_batch_runs_a_person_all_trial_one_row_per_person(two_people_capture, tmp_path):
    """`mvcap batch` with a manifest row `person=all`: the trial's people under TRIAL/people/ID/, one row each in
    study.csv; a second batch finds the trial finished and skips it; a bad --person is refused before any trial."""
    import csv

    from mvcap.cli.main import entry
    from mvcap.export.smpl_npz import load_smpl_npz

    root, rig, people3d = two_people_capture
    manifest = tmp_path / "study.csv"
    manifest.write_text(
        f"trial,keypoints,calib,fps,person\ntwo,{root / 'kp'},{root / 'rig.yaml'},{FPS},all\n"
        f"one,{root / 'kp'},{root / 'rig.yaml'},{FPS},\n"
    )
    out = tmp_path / "study"
    for status in ("done", "skipped"):
        with pytest.raises(SystemExit) as exc:
            entry(["batch", str(manifest), "-o", str(out), "--export", "npz", "--no-refine", "--threads", "1"])
        assert exc.value.code == 0
        rows = list(csv.DictReader((out / "study.csv").open()))
        assert [(r["trial"], r["person"], r["status"]) for r in rows[:2]] == [
            ("two", "0", status),
            ("two", "1", status),
        ]
        assert (
            rows[2]["trial"] == "one" and rows[2]["person"] in ("0", "1") and rows[2]["status"] == status
        )  # auto: the id it chose
        assert [r["run"] for r in rows] == ["two/people/0/", "two/people/1/", "one/"]
        fitted = {}
        for r in rows:
            res = load_smpl_npz(out / r["run"] / "smpl.npz")
            fitted[r["run"]] = _true_person(res, people3d)
            assert res.valid.all() and len(fitted[r["run"]]) == 1  # one true person, in every frame
            assert float(r["median_reproj_error_px"]) < 5
        assert fitted["two/people/0/"] != fitted["two/people/1/"]
        assert fitted["one/"] == fitted[f"two/people/{rows[2]['person']}/"]  # the same id is the same person
    assert "two / person 1" in (out / "index.html").read_text()
    with pytest.raises(SystemExit) as exc:
        entry(["batch", str(manifest), "-o", str(tmp_path / "x"), "--person", "her"])
    assert exc.value.code == 2 and not (tmp_path / "x").exists()


ROOT_RESULTS = ("triangulation.npz", "smpl.npz", "keypoints.trc", "quality.json", "report.html")


def test_person_all_into_a_run_of_one_person_removes_that_runs_root_results(two_people_capture, tmp_path, capsys):
    """issue 26: the single-person run's smpl.npz and exports stayed at the root, and run.json marked them done under
    the --person all settings. They are removed (mvcap made them, from the same inputs), and the log says so."""
    out = tmp_path / "run"
    _run(two_people_capture, out, person="auto")
    assert all((out / n).is_file() for n in ROOT_RESULTS)
    capsys.readouterr()
    _run(two_people_capture, out)
    err = " ".join(capsys.readouterr().err.split())
    assert [n for n in ROOT_RESULTS if (out / n).exists()] == []
    assert "the results of an earlier run of one person" in err and "smpl.npz" in err
    manifest = json.loads((out / "run.json").read_text())
    assert set(manifest["stages"]) == {"inputs", "detect"} and "exports" not in manifest
    assert manifest["people"]["written"] == [0, 1] and (out / "people" / "0" / "smpl.npz").is_file()


def test_a_run_of_one_person_into_a_person_all_folder_removes_people(two_people_capture, everyone, tmp_path, capsys):
    """issue 26, the reverse: people/ID/ and run.json's people record of the --person all run do not stay beside the new result."""
    import shutil

    out = tmp_path / "run"
    shutil.copytree(everyone, out, symlinks=True)
    capsys.readouterr()
    _run(two_people_capture, out, person="1")
    err = " ".join(capsys.readouterr().err.split())
    assert not (out / "people").exists() and not (out / "detections" / "people").exists()
    assert "the results of an earlier --person all run" in err
    manifest = json.loads((out / "run.json").read_text())
    assert "people" not in manifest and manifest["config"]["person"] == "1"
    assert (out / "smpl.npz").is_file() and manifest["stages"]["fit"]["status"] == "done"


def test_person_all_never_removes_or_writes_through_a_linked_people_folder(
    two_people_capture, everyone, tmp_path, capsys
):
    """issue 26: with OUT/people a symbolic link, the clean-up of people not found again rmtree'd a folder of the
    link's target, and the people were written there. Exit 2 naming the link; the target keeps what it held."""
    import shutil

    out, outside = tmp_path / "run", tmp_path / "lab" / "people"
    shutil.copytree(everyone, out, symlinks=True)
    shutil.move(out / "people", outside)
    (outside / "7").mkdir()
    (outside / "7" / "notes.txt").write_text("not mvcap's\n")
    before = {p.relative_to(outside): _sha(p) for p in outside.rglob("*") if p.is_file()}
    (out / "people").symlink_to(outside, target_is_directory=True)
    capsys.readouterr()
    _run(two_people_capture, out, "--force", code=2)
    err = " ".join(capsys.readouterr().err.split())
    assert f"{out / 'people'}: is a symbolic link" in err and "Traceback" not in err
    assert {p.relative_to(outside): _sha(p) for p in outside.rglob("*") if p.is_file()} == before
