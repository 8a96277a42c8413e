"""Making calibrations (issue 18): boards, intrinsics, extrinsics, refine and from-person, end to end
through the real entry point on tiny synthetic captures with known answers, and the bad-input refusals."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from mvcap.calib.boards import Board
from mvcap.rotations import rotation_angle_deg
from mvcap.calib.camera import Camera, Rig
from mvcap.calib.io import load_rig, save_rig
from mvcap.synth.rigs import ring_rig
from mvcap.detect.store import save_detections
from mvcap.synth.keypoints import DetectorNoise, project_detections, walking_body
from mvcap.errors import MvcapInputError
from mvcap.rotations import procrustes
from mvcap.synth.board import BoardRenderer
from mvcap.selfcal.common import transform_rig
from calib_fixtures import board_capture_args, extrinsics_args, from_person_args, intrinsics_args
from conftest import run_cli


# --------------------------------------------------------------------------- boards


def test_board_specs_parse_and_bad_specs_say_the_syntax():
    b = Board.parse("checker:4x7:60mm")
    assert (b.cols, b.rows, b.square, b.n_corners) == (4, 7, 0.06, 28)
    c = Board.parse("charuco:7x5:4cm:0.03m:4X4_50")
    assert c.dictionary == "DICT_4X4_50" and c.n_corners == 24 and abs(c.marker - 0.03) < 1e-12
    assert Board.parse(c.spec) == c
    for bad, words in [
        ("checker:4x7", "fields"),
        ("checker:4-7:60mm", "COLSxROWS"),
        ("checker:4x7:sixty", "not a length"),
        ("charuco:7x5:40mm:50mm", "smaller"),
        ("charuco:7x5:40mm:30mm:DICT_NOPE", "dictionary"),
        ("dots:4x4:1", "unknown board"),
    ]:
        with pytest.raises(MvcapInputError, match=words):
            Board.parse(bad)


def _camera(size=(320, 240), f=260.0, dist=(-0.12, 0.04, 0.001, -0.0005, 0.0)) -> Camera:
    w, h = size
    K = np.array([[f, 0, (w - 1) / 2 + 3], [0, f, (h - 1) / 2 - 2], [0, 0, 1]])
    return Camera("camx", size, K, np.array(dist), np.eye(3), np.zeros(3))


def _views(
    board: Board, cam: Camera, n: int, seed: int = 0, distance: float = 1.2, spread: float = 1.0
) -> list[np.ndarray]:
    """n images of the board at varied poses in front of the camera."""
    rng = np.random.default_rng(seed)
    r = BoardRenderer(board, cam, px_per_square=32, supersample=2)
    bg = np.full((cam.height, cam.width, 3), 120, np.uint8)
    ex, ey = board.extent
    out = []
    for k in range(n):
        tilt = rng.uniform(-0.5, 0.5, 3)
        Rb = cv2.Rodrigues(tilt)[0]
        off = spread * np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.18, 0.18), 0.0]) * (ex + ey)
        centre = np.array([0, 0, distance * (ex + ey)]) + off
        out.append(r.render(Rb, centre, bg))
    return out


def test_board_detection_finds_corners_where_the_camera_model_puts_them():
    board = Board.parse("charuco:5x4:50mm:37mm")
    cam = _camera()
    r = BoardRenderer(board, cam, px_per_square=48, supersample=3)
    Rb, centre = np.eye(3), np.array([0.0, 0.0, 0.45])
    img = r.render(Rb, centre, np.full((240, 320, 3), 120, np.uint8))
    det = board.detect(img)
    assert det is not None and len(det) >= 10
    ex, ey = board.extent
    truth = cam.project(board.object_points()[det.ids] + centre - np.array([ex / 2, ey / 2, 0]))
    assert np.median(np.linalg.norm(det.corners - truth, axis=1)) < 0.15


# --------------------------------------------------------------------------- intrinsics


def test_intrinsics_cli_recovers_focal_length_from_images_and_lists_misses(tmp_path, capsys):
    board = Board.parse("checker:6x5:40mm")
    cam = _camera()
    folder = tmp_path / "int_cam07_img"
    folder.mkdir()
    for k, img in enumerate(_views(board, cam, 10)):
        cv2.imwrite(str(folder / f"v{k:02d}.png"), img)
    cv2.imwrite(str(folder / "blank.png"), np.full((240, 320, 3), 128, np.uint8))
    code, out, err = run_cli(intrinsics_args([folder], board.spec, tmp_path / "cam.yaml", "--json"), capsys)
    assert code == 0, err
    s = json.loads(out)["cameras"][0]
    assert s["camera"] == "cam07"
    assert abs(s["fx"] / cam.K[0, 0] - 1) < 0.02 and abs(s["fy"] / cam.K[1, 1] - 1) < 0.02
    assert s["rms_px"] < 0.5
    assert s["images_missed"] == ["blank.png"] and "board not found in 1 image" in err
    assert (tmp_path / "cam.cam07.coverage.png").is_file()
    got = load_rig(tmp_path / "cam.yaml")["cam07"]
    assert got.size == (320, 240) and got.dist.size == 5


def test_intrinsics_without_a_board_anywhere_or_a_wrong_spec_exit_2(tmp_path, capsys):
    board = Board.parse("checker:6x5:40mm")
    folder = tmp_path / "cam1"
    folder.mkdir()
    for k, img in enumerate(_views(board, _camera(), 4)):
        cv2.imwrite(str(folder / f"v{k}.png"), img)
    code, _, err = run_cli(intrinsics_args([folder], "checker:7x5:40mm", tmp_path / "c.yaml"), capsys)
    assert code == 2 and "found in 0 of 4 images" in err and "inner corners" in err
    code, _, err = run_cli(intrinsics_args([folder], "checker:6x5", tmp_path / "c.yaml"), capsys)
    assert code == 2 and "checker:COLSxROWS:SQUARE" in err


# --------------------------------------------------------------------------- extrinsics from a board (synth --board-capture)


@pytest.mark.slow
def test_synth_board_then_extrinsics_recovers_the_rig(tmp_path, capsys):
    d = tmp_path / "cap"
    spec = "charuco:5x4:200mm:150mm:DICT_4X4_50"
    code, out, err = run_cli(board_capture_args(d, spec, "--json"), capsys)
    assert code == 0, err
    truth = load_rig(d / "rig.yaml")
    videos = [d / f"{n}.mp4" for n in truth.names]
    code, out, err = run_cli(
        extrinsics_args(videos, spec, d / "rig.yaml", d / "est.yaml", "--origin", "cam01", "--json"), capsys
    )
    assert code == 0, err
    s = json.loads(out)
    assert s["world"] == "camera cam01" and "median px" in err
    est = load_rig(d / "est.yaml")
    # world = cam01's frame: bring the truth there and compare
    c0 = truth["cam01"]
    for n in truth.names:
        t, e = truth[n], est[n]
        R_rel = t.R @ c0.R.T
        t_rel = t.t - R_rel @ c0.t
        assert rotation_angle_deg(e.R, R_rel) < 1.0  # 12 frames at 640x360 (the bench: 4-8 cameras, 1280x720)
        assert np.linalg.norm(-e.R.T @ e.t - (-R_rel.T @ t_rel)) < 0.05
    # one camera only, and a board that is not there
    code, _, err = run_cli(extrinsics_args(videos[:1], spec, d / "rig.yaml", d / "x.yaml"), capsys)
    assert code == 2 and "at least 2 cameras" in err
    other = "charuco:5x4:200mm:150mm:DICT_5X5_50"
    code, _, err = run_cli(extrinsics_args(videos[:2], other, d / "rig.yaml", d / "x.yaml"), capsys)
    assert code == 2 and "not found in any frame" in err and "dictionary" in err


# --------------------------------------------------------------------------- on the person


def _person_capture(tmp_path: Path, rig: Rig, points: np.ndarray, noise: float = 0.5) -> Path:
    run_dir = tmp_path / "run"
    dets = project_detections(rig, points, noise=DetectorNoise(px=noise), fps=30.0, seed=3)
    save_detections(run_dir, dets)
    return run_dir


def test_from_person_cli_recovers_the_rig_up_to_a_similarity(tmp_path, capsys):
    rig = ring_rig(4, radius=4.0, size=(960, 540), f=600.0)
    run_dir = _person_capture(tmp_path, rig, walking_body(120, 30.0, seed=2))
    save_rig(rig, tmp_path / "intr.yaml")
    code, out, err = run_cli(
        from_person_args(["--run", run_dir], tmp_path / "intr.yaml", tmp_path / "fp.yaml", "--json"), capsys
    )
    assert code == 0, err
    est = list(load_rig(tmp_path / "fp.yaml"))
    s, R, t = procrustes(np.stack([c.center for c in est]), np.stack([c.center for c in rig]))
    al = transform_rig(est, float(s), R, t)
    for a, b in zip(al, rig):
        assert np.linalg.norm(a.center - b.center) < 0.03
        assert rotation_angle_deg(a.R, b.R) < 0.5
    assert abs(np.degrees(np.arccos((R @ [0, 0, 1.0])[2]))) < 3  # +z up, found from the person


def test_from_person_refuses_a_person_who_barely_moves_and_a_single_camera(tmp_path, capsys):
    rig = ring_rig(4, radius=4.0, size=(960, 540), f=600.0)
    still = np.repeat(walking_body(1, 30.0, seed=2), 90, axis=0) + np.random.default_rng(0).normal(
        0, 0.003, (90, 33, 3)
    )
    run_dir = _person_capture(tmp_path, rig, still)
    save_rig(rig, tmp_path / "intr.yaml")
    code, _, err = run_cli(from_person_args(["--run", run_dir], tmp_path / "intr.yaml", tmp_path / "fp.yaml"), capsys)
    assert code == 2 and "moves over only" in err and "walking through" in err
    code, _, err = run_cli(
        from_person_args([tmp_path / "cam01.mp4"], tmp_path / "intr.yaml", tmp_path / "fp.yaml"), capsys
    )
    assert code == 2 and "at least 2 cameras" in err


def _run_with_rig(run_dir: Path, rig: Rig) -> None:
    (run_dir / "run.json").write_text(json.dumps({"calibration": rig.to_record()}))


def test_refine_cli_lowers_the_held_out_error_of_a_perturbed_rig_and_keeps_its_frame(tmp_path, capsys):
    rig = ring_rig(4, radius=4.0, size=(960, 540), f=600.0)
    run_dir = _person_capture(tmp_path, rig, walking_body(120, 30.0, seed=4), noise=0.5)
    bumped = [
        c if i != 2 else c.with_(R=cv2.Rodrigues(np.array([0.0, 0.012, 0.0]))[0] @ c.R) for i, c in enumerate(rig)
    ]
    _run_with_rig(run_dir, Rig(tuple(bumped)))
    code, out, err = run_cli(["calib", "refine", run_dir, "-o", tmp_path / "ref.yaml", "--json"], capsys)
    assert code == 0, err
    s = json.loads(out)
    h = s["held_out_median_px"]
    assert h["after"] < h["before"], h
    c3 = s["held_out_per_camera_px"]["cam03"]
    assert c3["after"] < 0.7 * c3["before"], c3
    assert s["held_out_frames"] == [60, 120] and "held-out" in err
    ref = load_rig(tmp_path / "ref.yaml")
    assert rotation_angle_deg(ref["cam03"].R, rig["cam03"].R) < 0.25
    # the original world frame and scale are kept: centres stay where they were
    assert max(np.linalg.norm(a.center - b.center) for a, b in zip(ref, bumped)) < 0.1


def test_refine_refuses_a_person_who_barely_moves(tmp_path, capsys):
    rig = ring_rig(4, radius=4.0, size=(960, 540), f=600.0)
    still = np.repeat(walking_body(1, 30.0, seed=2), 60, axis=0) + np.random.default_rng(0).normal(
        0, 0.003, (60, 33, 3)
    )
    run_dir = _person_capture(tmp_path, rig, still)
    _run_with_rig(run_dir, rig)
    code, _, err = run_cli(["calib", "refine", run_dir], capsys)
    assert code == 2 and "moves over only" in err and "--min-motion" in err


def test_intrinsics_from_a_video_keeps_a_spread_of_views(tmp_path, capsys):
    from mvcap.io.video import write_video

    board = Board.parse("checker:6x5:40mm")
    cam = _camera()
    frames = _views(board, cam, 16, seed=5)
    write_video(tmp_path / "cam3.mp4", frames, 10.0, crf=12)
    code, out, err = run_cli(
        intrinsics_args([tmp_path / "cam3.mp4"], board.spec, tmp_path / "c.yaml", "--max-frames", "8", "--json"), capsys
    )
    assert code == 0, err
    s = json.loads(out)["cameras"][0]
    assert s["camera"] == "cam3" and s["images_used"] == 8
    assert all("cam3.mp4#" in r["image"] for r in s["per_image"])
    assert abs(s["fx"] / cam.K[0, 0] - 1) < 0.03


def test_fisheye_intrinsics_recover_the_focal_length(tmp_path, capsys):
    board = Board.parse("checker:6x5:40mm")
    cam = Camera(
        "fe",
        (320, 240),
        np.array([[150.0, 0, 160.5], [0, 150.0, 118.5], [0, 0, 1]]),
        np.array([0.05, -0.01, 0.002, 0.0]),
        np.eye(3),
        np.zeros(3),
        fisheye=True,
    )
    folder = tmp_path / "fe"
    folder.mkdir()
    for k, img in enumerate(_views(board, cam, 12, seed=2, distance=0.6, spread=0.8)):
        cv2.imwrite(str(folder / f"v{k:02d}.png"), img)
    code, out, err = run_cli(
        intrinsics_args([folder], board.spec, tmp_path / "fe.yaml", "--model", "fisheye", "--json"), capsys
    )
    assert code == 0, err
    s = json.loads(out)["cameras"][0]
    assert s["model"] == "fisheye" and len(s["dist"]) == 4
    assert abs(s["fx"] / 150.0 - 1) < 0.03 and s["rms_px"] < 0.5
    assert load_rig(tmp_path / "fe.yaml")["fe"].fisheye


@pytest.mark.slow
def test_intrinsics_on_pose2sim_checkerboard_photos_match_the_qualisys_calibration(tmp_path, capsys):
    from realdata import pose2sim_demo

    calib = pose2sim_demo() / "calibration"
    ref = load_rig(calib / "Calib.qca.txt")["cam01"]
    pictures = calib / "intrinsics" / "int_cam01_img"
    code, out, err = run_cli(intrinsics_args([pictures], "checker:4x7:60mm", tmp_path / "i.yaml", "--json"), capsys)
    assert code == 0, err
    s = json.loads(out)["cameras"][0]
    assert s["camera"] == "cam01" and s["rms_px"] <= 1.0
    assert abs(s["fx"] / ref.K[0, 0] - 1) < 0.02 and abs(s["fy"] / ref.K[1, 1] - 1) < 0.02
