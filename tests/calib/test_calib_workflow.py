"""The board workflow as the README gives it (issue 26): ``calib intrinsics`` writes a file of intrinsics only
that ``calib extrinsics`` and ``calib from-person`` take as ``--intrinsics``; symmetric boards; board units;
the bound on ``calib refine``; camera names printed as text. Through the real entry point."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from calib_fixtures import (
    board_capture_args,
    extrinsics_args,
    from_person_args,
    intrinsics_args,
    write_board_pictures,
)
from mvcap.calib.boards import Board, BoardDetection
from mvcap.rotations import rotation_angle_deg
from mvcap.calib.camera import Camera, Rig
from mvcap.calib.extrinsics import board_symmetries, calibrate_extrinsics
from mvcap.calib.io import load_rig, save_rig
from mvcap.detect.store import save_detections
from mvcap.errors import MvcapInputError
from mvcap.rotations import procrustes
from mvcap.synth.board import BoardRenderer, board_motion
from mvcap.selfcal.common import transform_rig
from mvcap.synth.keypoints import DetectorNoise, project_detections, walking_body
from mvcap.synth.rigs import ring_rig
from conftest import run_cli


def _aligned_errors(est: Rig, truth: Rig) -> tuple[float, float]:
    """Largest centre distance (m) and rotation (°) of ``est`` against ``truth`` after the best similarity."""
    s, R, t = procrustes(np.stack([c.center for c in est]), np.stack([c.center for c in truth]))
    al = transform_rig(list(est), float(s), R, t)
    return (
        max(float(np.linalg.norm(a.center - b.center)) for a, b in zip(al, truth)),
        max(rotation_angle_deg(a.R, b.R) for a, b in zip(al, truth)),
    )


# --------------------------------------------------------------------------- item 0: intrinsics -> extrinsics / from-person


def _small_ring(n: int = 3) -> Rig:
    """n cameras, 320x240, mildly distorted, focal lengths 250-280 px, on a 4 m circle."""
    rig = ring_rig(n, radius=4.0, size=(320, 240), f=260.0)
    return Rig(
        tuple(
            c.with_(K=c.K * np.array([[1 + 0.04 * i, 1, 1], [1, 1 + 0.04 * i, 1], [1, 1, 1]]))
            for i, c in enumerate(rig)
        )
    )


@pytest.mark.slow
def test_intrinsics_file_is_the_input_of_from_person_and_refused_as_a_rig(tmp_path, capsys):
    rig = _small_ring(3)
    board = Board.parse("checker:6x5:40mm")
    folders = [write_board_pictures(tmp_path / f"int_{c.name}_img", board, c, 8, seed=i) for i, c in enumerate(rig)]
    # step 1, as the README gives it
    code, out, err = run_cli(intrinsics_args(folders, board.spec, tmp_path / "intr.yaml", "--json"), capsys)
    assert code == 0, err
    assert "intrinsics_only: true" in (tmp_path / "intr.yaml").read_text()
    intr = load_rig(tmp_path / "intr.yaml", checks=False)
    assert intr.names == rig.names and intr.intrinsics_only and not intr.has_extrinsics
    for a, b in zip(intr, rig):
        assert abs(a.K[0, 0] / b.K[0, 0] - 1) < 0.03
    code, out, err = run_cli(["calib", "show", tmp_path / "intr.yaml"], capsys)
    assert code == 0, err
    assert "intrinsics only" in out and "distances between camera centres" not in out
    # step 2: from the person (the detections: a walk seen by the true rig)
    run_dir = tmp_path / "walk"
    save_detections(
        run_dir, project_detections(rig, walking_body(120, 30.0, seed=2), noise=DetectorNoise(px=0.3), fps=30.0, seed=3)
    )
    code, out, err = run_cli(
        from_person_args(["--run", run_dir], tmp_path / "intr.yaml", tmp_path / "fp.yaml", "--json"), capsys
    )
    assert code == 0, err
    moved, turned = _aligned_errors(load_rig(tmp_path / "fp.yaml"), rig)
    assert moved < 0.1 and turned < 1.5, (moved, turned)
    # the file of intrinsics only is not a rig: a run refuses it, saying what to do instead (and not --units)
    code, out, err = run_cli(
        [
            "run",
            "--calib",
            tmp_path / "intr.yaml",
            "--keypoints",
            run_dir / "detections",
            "--fps",
            "30",
            "-o",
            tmp_path / "trial",
        ],
        capsys,
    )
    assert code == 2 and "intrinsics only" in err and "mvcap calib extrinsics" in err and "--units m" not in err, err
    with pytest.raises(MvcapInputError, match="intrinsics only"):
        load_rig(tmp_path / "intr.yaml")


def test_an_intrinsics_file_in_another_format_is_recognised_by_its_cameras_at_the_origin(tmp_path, capsys):
    rig = _small_ring(2)
    save_rig(Rig(tuple(c.with_(R=np.eye(3), t=np.zeros(3)) for c in rig)), tmp_path / "intr.toml")
    code, out, err = run_cli(["calib", "show", tmp_path / "intr.toml"], capsys)
    assert code == 0 and "intrinsics only" in out, err
    code, out, err = run_cli(["calib", "show", tmp_path / "intr.toml", "--json"], capsys)
    assert code == 0 and json.loads(out)["intrinsics_only"] is True and json.loads(out)["problems"] == [], err
    code, out, err = run_cli(["calib", "convert", tmp_path / "intr.toml", tmp_path / "intr.yaml"], capsys)
    assert code == 0, err
    assert not load_rig(tmp_path / "intr.yaml", checks=False).has_extrinsics
    with pytest.raises(MvcapInputError) as e:
        load_rig(tmp_path / "intr.toml")
    assert (
        "R = I, t = 0" in str(e.value) and "calib extrinsics" in str(e.value) and "at most 0.0 mm" not in str(e.value)
    )


def test_from_person_checks_the_focal_lengths_of_its_intrinsics_and_names_the_override(tmp_path, capsys):
    rig = _small_ring(2)
    bad = Rig(
        tuple(
            c.with_(
                K=np.diag([5.0, 5.0, 1.0]) + np.array([[0, 0, 160], [0, 0, 120], [0, 0, 0]]), R=np.eye(3), t=np.zeros(3)
            )
            for c in rig
        ),
        intrinsics_only=True,
    )
    save_rig(bad, tmp_path / "intr.yaml")
    run_dir = tmp_path / "walk"
    save_detections(
        run_dir, project_detections(rig, walking_body(60, 30.0, seed=2), noise=DetectorNoise(px=0.3), fps=30.0, seed=3)
    )
    code, _, err = run_cli(from_person_args(["--run", run_dir], tmp_path / "intr.yaml", tmp_path / "fp.yaml"), capsys)
    assert code == 2 and "focal length" in err and "--no-calib-checks" in err and "--units" not in err, err
    code, out, _ = run_cli(["calib", "from-person", "--help"], capsys)
    assert code == 0 and "--no-calib-checks" in out
    code, out, _ = run_cli(["calib", "extrinsics", "--help"], capsys)
    assert code == 0 and "--no-calib-checks" in out


def test_load_intrinsics_takes_a_file_of_intrinsics_only_and_a_full_rig(tmp_path):
    from mvcap.calib.io import load_intrinsics

    rig = _small_ring(3)
    save_rig(Rig(tuple(c.with_(R=np.eye(3), t=np.zeros(3)) for c in rig), intrinsics_only=True), tmp_path / "intr.yaml")
    save_rig(rig, tmp_path / "rig.yaml")
    for name in ("intr.yaml", "rig.yaml"):
        got = load_intrinsics(tmp_path / name)
        assert got.names == rig.names and all(np.allclose(a.K, b.K) for a, b in zip(got, rig))
    assert load_rig(tmp_path / "rig.yaml").has_extrinsics


# --------------------------------------------------------------------------- item 6: symmetric boards, opaque boards


def _board_detections(
    board: Board, rig: Rig, T: int = 40, relabel=None, shift: dict | None = None
) -> dict[str, dict[int, BoardDetection]]:
    """Exact corners of the board moving as ``synth --board-capture`` moves it, per camera and frame (front face, whole
    board in the image). relabel(camera, frame, uv (N, 2)) -> uv renumbers a view; shift: camera -> frames late
    (a fraction: the corners between two frames', linearly)."""
    Rs, centres = board_motion(T, 10.0, seed=1)
    ex, ey = board.extent
    obj = board.object_points()

    def corners(k: int) -> np.ndarray:
        k = min(k, T - 1)
        return obj @ Rs[k].T + centres[k] - Rs[k] @ np.array([ex / 2, ey / 2, 0])

    out = {}
    for cam in rig:
        d = {}
        for k in range(T):
            late = (shift or {}).get(cam.name, 0)
            kk, w = k + int(np.floor(late)), late - np.floor(late)
            X = (1 - w) * corners(kk) + w * corners(kk + 1)
            kk = min(kk, T - 1)
            uv = cam.project(X)
            inside = (uv > 0).all() and (uv[:, 0] < cam.width).all() and (uv[:, 1] < cam.height).all()
            if (cam.center - centres[kk]) @ (-Rs[kk][:, 2]) <= 0 or not inside:
                continue
            d[k] = BoardDetection(np.arange(len(obj)), relabel(cam.name, k, uv) if relabel else uv)
        out[cam.name] = d
    return out


def _rig_errors(est: Rig, truth: Rig) -> tuple[float, float]:
    """Largest centre distance (m) and rotation (°) in cam01's frame (the world of --origin cam01)."""
    c0 = truth["cam01"]
    moved, turned = 0.0, 0.0
    for n in truth.names:
        R_rel = truth[n].R @ c0.R.T
        t_rel = truth[n].t - R_rel @ c0.t
        moved = max(moved, float(np.linalg.norm(est[n].center - (-R_rel.T @ t_rel))))
        turned = max(turned, rotation_angle_deg(est[n].R, R_rel))
    return moved, turned


def test_board_symmetries_are_found_for_symmetric_checkerboards_only():
    assert len(board_symmetries(Board.parse("checker:4x7:60mm"))) == 1  # COLS + ROWS odd: OpenCV numbers it one way
    assert len(board_symmetries(Board.parse("checker:7x5:60mm"))) == 2  # looks the same turned by 180°
    assert len(board_symmetries(Board.parse("checker:6x6:60mm"))) == 4  # and by 90°
    assert len(board_symmetries(Board.parse("charuco:5x4:50mm:37mm"))) == 1
    b = Board.parse("checker:7x5:60mm")
    R, t, perm = board_symmetries(b)[1]
    assert np.allclose(b.object_points()[perm], b.object_points() @ R.T + t) and (perm == np.arange(35)[::-1]).all()


def test_extrinsics_with_a_symmetric_checkerboard_numbered_from_either_end_recovers_the_rig():
    board = Board.parse("checker:7x5:150mm")
    rig = ring_rig(4, radius=3.0, size=(960, 540), f=600.0)
    rng = np.random.default_rng(0)
    flips = {}

    def relabel(cam, k, uv):  # OpenCV numbers a symmetric board from either end: half the views here
        flips[(cam, k)] = rng.random() < 0.5
        return uv[::-1] if flips[(cam, k)] else uv

    dets = _board_detections(board, rig, relabel=relabel)
    assert 0.3 < np.mean(list(flips.values())) < 0.7
    res = calibrate_extrinsics(board, list(rig), dets, origin="cam01")
    moved, turned = _rig_errors(res.rig, rig)
    assert moved < 1e-4 and turned < 0.01, (moved, turned)
    assert res.relabelled > 10 and res.warnings == ()
    assert max(p["median_px"] for p in res.per_camera.values()) < 1e-3


def test_extrinsics_warns_when_most_views_of_a_camera_disagree_with_the_others():
    board = Board.parse("checker:4x7:150mm")
    rig = ring_rig(3, radius=3.0, size=(960, 540), f=600.0)
    res = calibrate_extrinsics(
        board, list(rig), _board_detections(board, rig, T=20, shift={"cam02": 2}), origin="cam01"
    )
    assert any(w.startswith("camera cam02:") and "sync" in w for w in res.warnings), res.warnings
    assert not any(w.startswith(("camera cam01:", "camera cam03:")) for w in res.warnings), res.warnings


def test_extrinsics_warns_when_a_camera_error_is_far_above_its_corner_accuracy():
    board = Board.parse("charuco:7x5:150mm:110mm")
    rig = ring_rig(3, radius=3.0, size=(960, 540), f=600.0)
    res = calibrate_extrinsics(
        board, list(rig), _board_detections(board, rig, T=20, shift={"cam02": 0.3}), origin="cam01"
    )
    p = res.per_camera["cam02"]
    assert p["median_px"] > 3 * p["one_view_rms_px"] and p["median_px"] > 0.5
    assert any(
        w.startswith("camera cam02: median reprojection error") and "does not explain" in w for w in res.warnings
    ), res.warnings
    in_sync = calibrate_extrinsics(board, list(rig), _board_detections(board, rig, T=20), origin="cam01")
    assert in_sync.warnings == ()


def test_synth_board_is_opaque_a_camera_behind_it_sees_a_blank_back():
    board = Board.parse("checker:6x5:40mm")
    cam = Camera(
        "c", (320, 240), np.array([[260.0, 0, 160], [0, 260.0, 120], [0, 0, 1]]), np.zeros(5), np.eye(3), np.zeros(3)
    )
    r = BoardRenderer(board, cam, px_per_square=32, supersample=2)
    bg = np.full((240, 320, 3), 120, np.uint8)
    front = r.render(np.eye(3), np.array([0.0, 0.0, 0.45]), bg)
    turned = cv2.Rodrigues(np.array([0.0, np.pi, 0.0]))[0]  # the printed face away from the camera
    back = r.render(turned, np.array([0.0, 0.0, 0.45]), bg)
    assert board.detect(front) is not None
    assert board.detect(back) is None
    patch = back[100:140, 140:180].astype(float)
    assert patch.std() < 2 and abs(patch.mean() - 200 * 0.97) < 3  # blank, not the pattern seen through the board


# --------------------------------------------------------------------------- item 7: board lengths need a unit


def test_a_board_length_without_a_unit_is_refused_with_the_fix(tmp_path, capsys):
    with pytest.raises(MvcapInputError, match=r"square size 100 has no unit.*100mm"):
        Board.parse("checker:7x5:100")
    with pytest.raises(MvcapInputError, match=r"marker size 0\.03 has no unit"):
        Board.parse("charuco:7x5:40mm:0.03")
    assert Board.parse("checker:7x5:100mm").square == pytest.approx(0.1)
    rig = _small_ring(2)
    save_rig(rig, tmp_path / "rig.yaml")
    for n in rig.names:
        (tmp_path / n).mkdir()
    folders = [tmp_path / "cam01", tmp_path / "cam02"]
    code, _, err = run_cli(
        extrinsics_args(folders, "checker:7x5:100", tmp_path / "rig.yaml", tmp_path / "out.yaml"), capsys
    )
    assert code == 2 and "--board 'checker:7x5:100'" in err and "no unit" in err and "100mm" in err, err
    assert not (tmp_path / "out.yaml").exists()


def test_extrinsics_refuses_a_rig_kilometres_across_from_a_wrong_unit():
    board = Board.parse("checker:4x7:150mm")
    rig = ring_rig(3, radius=3.0, size=(960, 540), f=600.0)
    dets = _board_detections(board, rig, T=20)
    with pytest.raises(MvcapInputError, match=r"not written: check the square size and its unit in --board"):
        calibrate_extrinsics(Board.parse("checker:4x7:150m"), list(rig), dets, origin="cam01")
    assert calibrate_extrinsics(board, list(rig), dets, origin="cam01").rig.distances().max() < 10


# --------------------------------------------------------------------------- item 8: refine on detections of another rig


def _walk_run(tmp_path: Path, seen_by: Rig, recorded: Rig) -> Path:
    """A run folder: the walk's detections as ``seen_by`` saw it, run.json recording ``recorded``."""
    run_dir = tmp_path / "run"
    save_detections(
        run_dir,
        project_detections(seen_by, walking_body(120, 30.0, seed=4), noise=DetectorNoise(px=0.5), fps=30.0, seed=3),
    )
    (run_dir / "run.json").write_text(json.dumps({"calibration": recorded.to_record()}))
    return run_dir


def test_refine_refuses_a_correction_beyond_its_bound_and_writes_nothing(tmp_path, capsys):
    seen_by = ring_rig(4, radius=4.0, size=(960, 540), f=600.0)
    other = ring_rig(4, radius=4.0, size=(960, 540), f=600.0, phase=0.5, height=1.9)  # another rig
    run_dir = _walk_run(tmp_path, seen_by, other)
    code, out, err = run_cli(["calib", "refine", run_dir, "-o", tmp_path / "ref.yaml"], capsys)
    assert (
        code == 2
        and "refused, nothing written" in err
        and "another rig" in err
        and "--max-move" in err
        and "--max-turn" in err
    ), err
    assert "cam01 by" in err and "°" in err
    assert not (tmp_path / "ref.yaml").exists() and not (run_dir / "calib_refined.yaml").exists()
    code, out, err = run_cli(
        ["calib", "refine", run_dir, "-o", tmp_path / "ref.yaml", "--max-move", "1", "--max-turn", "20", "--json"],
        capsys,
    )
    assert code == 0, err
    moves = json.loads(out)["moves"]
    assert max(m["rotation_deg"] for m in moves.values()) > 2.0
    assert (tmp_path / "ref.yaml").is_file()


# --------------------------------------------------------------------------- names are text, never markup


def test_show_prints_camera_names_with_brackets_as_text(tmp_path, capsys):
    rig = _small_ring(3)
    names = ["cam[/]01", "[bold]cam02", "cam03[/red]"]
    save_rig(Rig(tuple(c.with_(name=n) for c, n in zip(rig, names))), tmp_path / "rig.yaml")
    code, out, err = run_cli(["calib", "show", tmp_path / "rig.yaml"], capsys)
    assert code == 0, err
    for n in names:
        assert n in out


# --------------------------------------------------------------------------- the README's workflow, end to end


@pytest.mark.slow
def test_board_workflow_as_the_readme_gives_it_on_synthetic_board_videos(tmp_path, capsys):
    """synth --board-capture (printed on one face) -> calib intrinsics on pictures of the board -> calib extrinsics
    --intrinsics (the file step 1 wrote) -> calib show. (Symmetric checkerboards: the tests above, on exact corners.)"""
    spec = "charuco:5x4:200mm:150mm:DICT_4X4_50"
    board = Board.parse(spec)
    cap = tmp_path / "cap"
    code, _, err = run_cli(board_capture_args(cap, spec), capsys)
    assert code == 0, err
    truth = load_rig(cap / "rig.yaml")
    folders = [write_board_pictures(tmp_path / f"int_{c.name}_img", board, c, 10, seed=i) for i, c in enumerate(truth)]
    code, _, err = run_cli(intrinsics_args(folders, spec, tmp_path / "intr.yaml"), capsys)
    assert code == 0, err
    videos = [cap / f"{n}.mp4" for n in truth.names]
    code, out, err = run_cli(
        extrinsics_args(videos, spec, tmp_path / "intr.yaml", tmp_path / "rig.yaml", "--origin", "cam01", "--json"),
        capsys,
    )
    assert code == 0, err
    summary = json.loads(out)
    assert summary["warnings"] == [], summary["warnings"]
    moved, turned = _rig_errors(load_rig(tmp_path / "rig.yaml"), truth)
    assert moved < 0.08 and turned < 1.5, (moved, turned)
    code, out, err = run_cli(["calib", "show", tmp_path / "rig.yaml"], capsys)
    assert code == 0 and "no warnings" in out, out + err


@pytest.mark.slow
def test_board_workflow_on_pose2sim_real_intrinsics_pictures(tmp_path, capsys):
    """Pose2Sim's checkerboard photos (3 per camera) -> calib intrinsics -> calib show -> calib from-person
    --intrinsics (the file step 1 wrote) on a walk projected through Pose2Sim's Qualisys rig."""
    from realdata import pose2sim_demo

    calib = pose2sim_demo() / "calibration"
    qualisys = load_rig(calib / "Calib.qca.txt")
    folders = []
    for n in qualisys.names:
        src = calib / "intrinsics" / f"int_{n}_img"
        dst = tmp_path / f"int_{n}_img"
        dst.mkdir()
        for k in ("01", "03", "07"):  # cam04_04 and cam02_06 show the board too obliquely to be found
            shutil.copy(src / f"{n}_{k}_int.jpg", dst)
        folders.append(dst)
    code, out, err = run_cli(intrinsics_args(folders, "checker:4x7:60mm", tmp_path / "intr.yaml", "--json"), capsys)
    assert code == 0, err
    for s in json.loads(out)["cameras"]:
        ref = qualisys[s["camera"]]
        assert abs(s["fx"] / ref.K[0, 0] - 1) < 0.05 and s["rms_px"] < 1.0, s
    code, out, err = run_cli(["calib", "show", tmp_path / "intr.yaml"], capsys)
    assert code == 0 and "intrinsics only" in out, out + err
    run_dir = tmp_path / "walk"
    save_detections(
        run_dir,
        project_detections(qualisys, walking_body(120, 30.0, seed=2), noise=DetectorNoise(px=0.5), fps=30.0, seed=3),
    )
    code, out, err = run_cli(
        from_person_args(["--run", run_dir], tmp_path / "intr.yaml", tmp_path / "rig.yaml"), capsys
    )
    assert code == 0, err
    moved, turned = _aligned_errors(load_rig(tmp_path / "rig.yaml"), qualisys)
    assert moved < 0.15 and turned < 3.0, (moved, turned)


# --------------------------------------------------------------------------- bad input names the flag and the fix


def test_calib_bad_input_names_the_flag_file_and_fix_before_any_work(tmp_path, capsys):
    rig = _small_ring(2)
    save_rig(rig, tmp_path / "rig.yaml")
    (tmp_path / "cam01").mkdir()
    (tmp_path / "pics").mkdir()
    cv2.imwrite(str(tmp_path / "pics" / "a.png"), np.full((240, 320, 3), 128, np.uint8))
    (tmp_path / "cam02").mkdir()
    board = "checker:4x7:60mm"
    intr = intrinsics_args([tmp_path / "pics"], board, tmp_path / "i.yaml")
    cam01, cam02 = tmp_path / "cam01", tmp_path / "cam02"

    def extr(inputs: list, *extra) -> list:
        return extrinsics_args(inputs, board, tmp_path / "rig.yaml", tmp_path / "e.yaml", *extra)

    cases = [
        (extr([cam01, tmp_path / "cam03.mp4"]), ["cam03.mp4: file or folder not found"]),
        (extr([cam01, cam02], "--origin", "nowhere"), ["--origin 'nowhere'", "board, frame:N"]),
        (extr([cam01, cam02], "--origin", "frame:²"), ["--origin 'frame:²'", "frame index"]),
        ([*intr, "--model", "weird"], ["--model 'weird'", "opencv5"]),
        ([*intr, "--name", "a/b"], ["--name 'a/b'", "without '/'"]),
    ]
    for argv, words in cases:
        code, _, err = run_cli([*argv], capsys)
        assert code == 2, (argv, err)
        for w in words:
            assert w in err, (w, err)
    assert not (tmp_path / "e.yaml").exists() and not (tmp_path / "i.yaml").exists()


def test_refine_bad_flags_name_the_flag_and_the_choices(tmp_path, capsys):
    rig = ring_rig(4, radius=4.0, size=(960, 540), f=600.0)
    run_dir = _walk_run(tmp_path, rig, rig)
    code, _, err = run_cli(["calib", "refine", run_dir, "--refine-intrinsics", "weird"], capsys)
    assert code == 2 and "--refine-intrinsics 'weird'" in err and "none, focal" in err
    code, _, err = run_cli(["calib", "refine", run_dir, "--joints", "nose,elbow"], capsys)
    assert code == 2 and "--joints: elbow" in err and "left_elbow" in err
    code, _, err = run_cli(["calib", "refine", run_dir, "--min-confidence", "1.5"], capsys)  # it blamed the motion
    assert code == 2 and "--min-confidence 1.5" in err and "[0, 1]" in err and "moves" not in err, err


@pytest.mark.slow
def test_from_person_on_videos_takes_a_file_of_intrinsics_only(tmp_path, capsys):
    """The videos path runs the detect stage with the intrinsics file as its calibration: it must not refuse it."""
    sample = Path(__file__).resolve().parents[2] / "samples" / "synth4"
    rig = load_rig(sample / "rig.yaml")
    save_rig(Rig(tuple(c.with_(R=np.eye(3), t=np.zeros(3)) for c in rig), intrinsics_only=True), tmp_path / "intr.yaml")
    videos = [sample / f"cam0{k}.mp4" for k in (1, 2, 3)]
    code, out, err = run_cli(
        from_person_args(videos, tmp_path / "intr.yaml", tmp_path / "fp.yaml", "--min-motion", "0.1", "--json"), capsys
    )
    assert "intrinsics only" not in err and "implausible" not in err, err
    assert (tmp_path / "fp.detect" / "detections" / "cam01.npz").is_file(), err
    assert code == 0, err
    moved, turned = _aligned_errors(load_rig(tmp_path / "fp.yaml"), rig.subset(["cam01", "cam02", "cam03"]))
    assert moved < 0.3 and turned < 5.0, (moved, turned)
