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

from calib_fixtures import write_board_pictures
from mvcap.calib.boards import Board, BoardDetection
from mvcap.calib.bundle import rotation_angle_deg
from mvcap.calib.camera import Camera, Rig
from mvcap.calib.extrinsics import board_symmetries, calibrate_extrinsics
from mvcap.calib.io import load_rig, save_rig
from mvcap.cli.main import entry
from mvcap.detect.store import save_detections
from mvcap.errors import MvcapInputError
from mvcap.geometry.procrustes import procrustes
from mvcap.render.board import BoardRenderer, board_motion
from mvcap.selfcal.common import transform_rig
from mvcap.synth.keypoints import project_detections, walking_body
from mvcap.synth.rigs import ring_rig


def run(capsys, *argv) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as e:
        entry(list(map(str, argv)))
    out, err = capsys.readouterr()
    return e.value.code, out, err


def _aligned_errors(est: Rig, truth: Rig) -> tuple[float, float]:
    """Largest centre distance (m) and rotation (°) of ``est`` against ``truth`` after the best similarity."""
    s, R, t = procrustes(np.stack([c.center for c in est]), np.stack([c.center for c in truth]))
    al = transform_rig(list(est), float(s), R, t)
    return (max(float(np.linalg.norm(a.center - b.center)) for a, b in zip(al, truth)),
            max(rotation_angle_deg(a.R, b.R) for a, b in zip(al, truth)))


# --------------------------------------------------------------------------- item 0: intrinsics -> extrinsics / from-person


def _small_ring(n: int = 3) -> Rig:
    """n cameras, 320x240, mildly distorted, focal lengths 250-280 px, on a 4 m circle."""
    rig = ring_rig(n, radius=4.0, size=(320, 240), f=260.0)
    return Rig(tuple(c.with_(K=c.K * np.array([[1 + 0.04 * i, 1, 1], [1, 1 + 0.04 * i, 1], [1, 1, 1]])) for i, c in enumerate(rig)))


@pytest.mark.slow
def test_intrinsics_file_is_the_input_of_from_person_and_refused_as_a_rig(tmp_path, capsys):
    rig = _small_ring(3)
    board = Board.parse("checker:6x5:40mm")
    folders = [write_board_pictures(tmp_path / f"int_{c.name}_img", board, c, 8, seed=i) for i, c in enumerate(rig)]
    # step 1, as the README gives it
    code, out, err = run(capsys, "calib", "intrinsics", *folders, "--board", board.spec, "-o", tmp_path / "intr.yaml", "--json")
    assert code == 0, err
    assert "intrinsics_only: true" in (tmp_path / "intr.yaml").read_text()
    intr = load_rig(tmp_path / "intr.yaml", checks=False)
    assert intr.names == rig.names and intr.intrinsics_only and not intr.has_extrinsics
    for a, b in zip(intr, rig):
        assert abs(a.K[0, 0] / b.K[0, 0] - 1) < 0.03
    code, out, err = run(capsys, "calib", "show", tmp_path / "intr.yaml")
    assert code == 0, err
    assert "intrinsics only" in out and "distances between camera centres" not in out
    # step 2: from the person (the detections: a walk seen by the true rig)
    run_dir = tmp_path / "walk"
    save_detections(run_dir, project_detections(rig, walking_body(120, 30.0, seed=2), noise_px=0.3, fps=30.0, seed=3))
    code, out, err = run(capsys, "calib", "from-person", "--run", run_dir, "--intrinsics", tmp_path / "intr.yaml", "-o", tmp_path / "fp.yaml", "--json")
    assert code == 0, err
    moved, turned = _aligned_errors(load_rig(tmp_path / "fp.yaml"), rig)
    assert moved < 0.1 and turned < 1.5, (moved, turned)
    # the file of intrinsics only is not a rig: a run refuses it, saying what to do instead (and not --units)
    code, out, err = run(capsys, "run", "--calib", tmp_path / "intr.yaml", "--keypoints", run_dir / "detections", "--fps", "30", "-o", tmp_path / "trial")
    assert code == 2 and "intrinsics only" in err and "mvcap calib extrinsics" in err and "--units m" not in err, err
    with pytest.raises(MvcapInputError, match="intrinsics only"):
        load_rig(tmp_path / "intr.yaml")


def test_an_intrinsics_file_in_another_format_is_recognised_by_its_cameras_at_the_origin(tmp_path, capsys):
    rig = _small_ring(2)
    save_rig(Rig(tuple(c.with_(R=np.eye(3), t=np.zeros(3)) for c in rig)), tmp_path / "intr.toml")
    code, out, err = run(capsys, "calib", "show", tmp_path / "intr.toml")
    assert code == 0 and "intrinsics only" in out, err
    with pytest.raises(MvcapInputError) as e:
        load_rig(tmp_path / "intr.toml")
    assert "R = I, t = 0" in str(e.value) and "calib extrinsics" in str(e.value) and "at most 0.0 mm" not in str(e.value)


def test_from_person_checks_the_focal_lengths_of_its_intrinsics_and_names_the_override(tmp_path, capsys):
    rig = _small_ring(2)
    bad = Rig(tuple(c.with_(K=np.diag([5.0, 5.0, 1.0]) + np.array([[0, 0, 160], [0, 0, 120], [0, 0, 0]]), R=np.eye(3), t=np.zeros(3)) for c in rig),
              intrinsics_only=True)
    save_rig(bad, tmp_path / "intr.yaml")
    run_dir = tmp_path / "walk"
    save_detections(run_dir, project_detections(rig, walking_body(60, 30.0, seed=2), noise_px=0.3, fps=30.0, seed=3))
    code, _, err = run(capsys, "calib", "from-person", "--run", run_dir, "--intrinsics", tmp_path / "intr.yaml", "-o", tmp_path / "fp.yaml")
    assert code == 2 and "focal length" in err and "--no-calib-checks" in err and "--units" not in err, err
    code, out, _ = run(capsys, "calib", "from-person", "--help")
    assert code == 0 and "--no-calib-checks" in out
    code, out, _ = run(capsys, "calib", "extrinsics", "--help")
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
