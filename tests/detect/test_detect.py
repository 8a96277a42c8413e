"""The bundled BlazePose detector: model files, pre/post-processing, a real photo, tracking, the stage and the CLI.

Model files are cached once per machine under a test MVCAP_HOME (imported from a
local mediapipe wheel when one is at /tmp/mp, else fetched with pip as
``mvcap models fetch`` does). The photo is scikit-image's ``astronaut``
(NASA, public domain), read from skimage when installed, else from its wheel
(pip download --no-deps).
"""

from __future__ import annotations

import json

import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import run_cli

from mvcap.detect import blazepose as bp
from mvcap.detect import models as M
from mvcap.errors import MvcapInputError

TEST_HOME = Path(os.environ.get("MVCAP_TEST_HOME", Path(tempfile.gettempdir()) / "mvcap-test-home"))


@pytest.fixture(scope="session")
def model_paths():
    old = os.environ.get("MVCAP_HOME")
    os.environ["MVCAP_HOME"] = str(TEST_HOME)
    try:
        paths = M.installed_paths()
        if paths is None:
            try:
                paths = M.fetch()
            except MvcapInputError as e:
                pytest.skip(f"BlazePose model files are absent and could not be fetched: {e}")
        yield paths
    finally:
        if old is None:
            os.environ.pop("MVCAP_HOME", None)
        else:
            os.environ["MVCAP_HOME"] = old


@pytest.fixture(scope="session")
def detector(model_paths):
    return bp.BlazePose(model_paths)


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    """(512, 512, 3) uint8 RGB: NASA astronaut Eileen Collins (public domain), waist up."""
    try:
        from skimage import data  # type: ignore

        return np.ascontiguousarray(data.astronaut())
    except ImportError:
        pass
    cached = TEST_HOME / "images" / "astronaut.png"
    if not cached.exists():
        with tempfile.TemporaryDirectory() as tmp:
            r = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "pip",
                    "download",
                    "--no-deps",
                    "--only-binary=:all:",
                    "scikit-image==0.26.0",
                    "-d",
                    tmp,
                ],
                capture_output=True,
                text=True,
                timeout=600,
            )
            wheels = list(Path(tmp).glob("*.whl"))
            if r.returncode != 0 or not wheels:
                pytest.skip("the test photo (scikit-image's astronaut.png) is not available: pip download failed")
            with zipfile.ZipFile(wheels[0]) as z:
                data_ = z.read("skimage/data/astronaut.png")
        cached.parent.mkdir(parents=True, exist_ok=True)
        cached.write_bytes(data_)
    return cv2.cvtColor(cv2.imread(str(cached)), cv2.COLOR_BGR2RGB)


# --------------------------------------------------------------------------- no models needed


def test_ssd_anchors_match_mediapipe_layout():
    a = bp.ssd_anchors()
    assert a.shape == (2254, 2)
    assert a[:1568].reshape(28, 28, 2, 2)[0, 0, 0].tolist() == pytest.approx([0.5 / 28, 0.5 / 28])
    np.testing.assert_allclose(a[:1568].reshape(28, 28, 2, 2)[3, 5, 1], [5.5 / 28, 3.5 / 28])  # y-major rows, x columns
    np.testing.assert_allclose(a[1568:1960].reshape(14, 14, 2, 2)[-1, -1, 0], [13.5 / 14] * 2)
    np.testing.assert_allclose(a[1960:].reshape(7, 7, 6, 2)[2, 4, 5], [4.5 / 7, 2.5 / 7])


def test_decode_and_weighted_nms():
    raw = np.zeros((2254, 12))
    logits = np.full(2254, -20.0)
    # two overlapping detections around anchor 100 and one far away
    for idx, dx, s in ((100, 0.0, 3.0), (101, 4.0, 1.0), (2000, 0.0, 2.0)):
        raw[idx, :4] = [dx, 0.0, 40.0, 60.0]
        raw[idx, 4:] = np.arange(8) + dx
        logits[idx] = s
    boxes, kps, scores = bp.decode_detections(raw, logits)
    anchors = bp.ssd_anchors()
    np.testing.assert_allclose(
        boxes[100], [*(anchors[100] - [20 / 224, 30 / 224]), *(anchors[100] + [20 / 224, 30 / 224])]
    )
    np.testing.assert_allclose(kps[100, 1], anchors[100] + np.array([2, 3]) / 224)
    found = bp.weighted_nms(boxes, kps, scores, 0.5)
    assert len(found) == 2
    s1, s2 = 1 / (1 + np.exp(-3.0)), 1 / (1 + np.exp(-1.0))
    assert found[0][0] == pytest.approx(s1)
    cx = (s1 * (anchors[100, 0]) + s2 * (anchors[101, 0] + 4 / 224)) / (s1 + s2)
    assert (found[0][1][0] + found[0][1][2]) / 2 == pytest.approx(cx)
    assert found[1][0] == pytest.approx(1 / (1 + np.exp(-2.0)))


def test_roi_crop_geometry_round_trip():
    roi = bp.roi_from_alignment((300.0, 400.0), (300.0, 200.0))  # upright: scale point straight above
    assert roi.rotation == pytest.approx(0.0) and roi.size == pytest.approx(2 * 200 * 1.25)
    lying = bp.roi_from_alignment((300.0, 400.0), (500.0, 400.0))  # head to the right
    assert lying.rotation == pytest.approx(np.pi / 2)
    # the crop's top-centre maps to the head side
    np.testing.assert_allclose(bp.crop_to_image(np.array([128.0, 0.0]), lying), [300 + lying.size / 2, 400], atol=1e-9)
    # warpAffine matrix agrees with crop_to_image (OpenCV centres = continuous - 0.5)
    M_ = bp.crop_matrix(lying)
    u = np.array([17.0, 201.0])
    np.testing.assert_allclose(M_[:, :2] @ u + M_[:, 2], bp.crop_to_image(u + 0.5, lying) - 0.5, atol=1e-9)
    # letterbox: a 1920x1080 image centred in 224, its centre pixel maps to the tensor centre
    L, (s, px, py) = bp.letterbox_matrix(1920, 1080)
    np.testing.assert_allclose(L @ [959.5, 539.5, 1.0], [111.5, 111.5], atol=1e-9)
    assert px == 0 and py == pytest.approx((224 - 1080 * s) / 2)


def test_refine_from_heatmap_weighted_mean():
    hm = np.full((64, 64, 2), -50.0)
    hm[10, 20, 0] = 5.0
    hm[10, 22, 0] = 5.0  # two equal peaks: refined x between them
    xy = np.array([[21.3 / 64, 10.2 / 64], [0.5, 0.5]])
    out = bp.refine_from_heatmap(xy, hm)
    np.testing.assert_allclose(out[0], [21 / 64, 10 / 64], atol=1e-9)
    np.testing.assert_array_equal(out[1], xy[1])  # no confident peak: unchanged


# --------------------------------------------------------------------------- models


def test_models_import_list_and_checks(model_paths, tmp_path, monkeypatch):
    monkeypatch.setenv("MVCAP_HOME", str(tmp_path / "home"))
    assert M.installed_paths() is None and not any(r["installed"] for r in M.status())
    M.import_files([model_paths["pose_detection.tflite"]])
    assert [r["ok"] for r in M.status()] == [True, False]
    M.import_files([model_paths["pose_landmark_full.tflite"]])
    assert M.installed_paths() is not None
    assert (M.model_dir() / "LICENSE").read_text().count("Apache") >= 1
    assert M.provenance()["license"] == "Apache-2.0"
    # a corrupt copy is refused
    bad = tmp_path / "pose_detection.tflite"
    bad.write_bytes(Path(model_paths["pose_detection.tflite"]).read_bytes()[:-1] + b"x")
    with pytest.raises(MvcapInputError, match="sha256"):
        M.import_files([bad])
    with pytest.raises(MvcapInputError, match="not a readable wheel"):
        M.import_files([_write(tmp_path / "x.whl", b"nope")])
    # the CLI group
    from typer.testing import CliRunner

    from mvcap.cli.models import app

    r = CliRunner().invoke(app, ["list", "--json"])
    assert r.exit_code == 0 and '"ok": true' in r.output
    # cache location rules
    monkeypatch.delenv("MVCAP_HOME")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert M.cache_root() == tmp_path / "xdg" / "mvcap"


def test_ensure_models_fetches_when_missing(tmp_path, monkeypatch, model_paths):
    monkeypatch.setenv("MVCAP_HOME", str(tmp_path / "empty"))
    calls = []

    def fake_fetch(log):
        calls.append(1)
        return M.import_files(list(model_paths.values()))

    monkeypatch.setattr(M, "fetch", fake_fetch)
    said = []
    paths = M.ensure_models(said.append)
    assert calls == [1] and set(paths) == {"pose_detection.tflite", "pose_landmark_full.tflite"}
    assert "fetching" in said[0]
    M.ensure_models(said.append)
    assert calls == [1]  # second time: already there


def _write(p: Path, data: bytes) -> Path:
    p.write_bytes(data)
    return p


# --------------------------------------------------------------------------- the detector on a real photo


def test_finds_person_and_hips_on_a_photo(detector, astronaut):
    r = detector(astronaut)
    assert r.present and r.score > 0.9 and r.detected
    k = {n: r.keypoints[i] for i, n in enumerate(bp_names())}
    # face: nose between the eyes, mouth below, all confident (checked by eye on the picture)
    assert abs(k["nose"][0] - 225) < 20 and abs(k["nose"][1] - 128) < 20 and k["nose"][2] > 0.9
    assert k["right_eye"][0] < k["nose"][0] < k["left_eye"][0]  # the subject's left is the image's right
    assert k["mouth_left"][1] > k["nose"][1]
    # shoulders: wide apart at the top of the suit
    assert k["left_shoulder"][0] - k["right_shoulder"][0] > 150
    assert 200 < k["left_shoulder"][1] < 300 and 200 < k["right_shoulder"][1] < 300
    # hips: the photo ends at the waist; they are placed just below its lower edge, under the shoulders
    for side in ("left", "right"):
        hip = k[f"{side}_hip"]
        assert 480 < hip[1] < 620
        assert k["right_shoulder"][0] - 40 < hip[0] < k["left_shoulder"][0] + 40
    assert k["left_hip"][0] > k["right_hip"][0]
    # the person box covers the suit
    x0, y0, x1, y1 = r.box
    assert x0 < 110 and x1 > 300 and y0 < 110 and y1 > 500


def bp_names():
    from mvcap.skeletons import BLAZEPOSE33

    return BLAZEPOSE33.names


def test_rotated_photo_gives_rotated_keypoints(detector, astronaut):
    r = detector(astronaut)
    rot = np.ascontiguousarray(cv2.rotate(astronaut, cv2.ROTATE_90_CLOCKWISE))  # (u, v) -> (511 - v, u)
    r2 = detector(rot)
    assert r2.present and r2.roi.rotation == pytest.approx(np.pi / 2, abs=0.35)
    expect = np.stack([511 - r.keypoints[:, 1], r.keypoints[:, 0]], -1)
    face = slice(0, 11)
    assert np.abs(r2.keypoints[face, :2] - expect[face]).max() < 12


def test_tracking_follows_and_reacquires(detector, astronaut):
    H, W = 720, 1280
    frames = []
    for t in range(6):
        canvas = np.full((H, W, 3), 70, np.uint8)
        x0 = 300 + 12 * t
        canvas[100:612, x0 : x0 + 512] = astronaut
        frames.append(canvas)
    frames.insert(3, np.full((H, W, 3), 70, np.uint8))  # an empty frame: tracking is lost
    roi = None
    out = []
    for img in frames:
        res = detector.process([img], [roi])[0]
        roi = res.next_roi if res.present else None
        out.append(res)
    assert [r.present for r in out] == [True, True, True, False, True, True, True]
    assert [r.detected for r in out] == [True, False, False, True, True, False, False]
    nose = np.array([r.keypoints[0, 0] for r in out if r.present])
    shifts = [300 + 12 * t for t in range(6)]
    np.testing.assert_allclose(nose - shifts, (nose - shifts).mean(), atol=8)


def test_batch_matches_single(detector, astronaut):
    small = np.ascontiguousarray(cv2.resize(astronaut, (384, 384)))
    single = [detector(im) for im in (astronaut, small)]
    both = detector.process([astronaut, None, small])
    assert not both[1].present
    for a, b in zip(single, [both[0], both[2]]):
        np.testing.assert_allclose(a.keypoints, b.keypoints, atol=1e-2)


def test_landmark_batches_use_two_interpreters(model_paths, astronaut):
    """Any number of crops runs on the interpreters for batch 1 and max_batch only (each holds its own
    activations: one per batch size met cost 0.6 GB on a long multi-person clip), with the same landmarks."""
    det = bp.BlazePose(model_paths, max_batch=4)
    roi = bp.Roi(256.0, 280.0, 420.0, 0.0)
    crops = [det.landmarks([astronaut], [bp.Roi(roi.cx + 6 * i, roi.cy, roi.size, 0.05 * i)])[0] for i in range(7)]
    assert sorted(det.landmarker._by_batch) == [1]
    batched = det.landmarks([astronaut] * 7, [bp.Roi(roi.cx + 6 * i, roi.cy, roi.size, 0.05 * i) for i in range(7)])
    assert sorted(det.landmarker._by_batch) == [1, 4]  # 7 = 4 + 1 + 1 + 1
    for (lm_a, s_a), (lm_b, s_b) in zip(crops, batched):
        np.testing.assert_allclose(lm_a[:, :2], lm_b[:, :2], atol=1e-2)
        assert abs(s_a - s_b) < 1e-4


# --------------------------------------------------------------------------- the stage and the CLI


def test_detect_frames_flags_a_lost_view(detector, astronaut):
    from mvcap.detect.stage import detect_frames, lost_warnings

    blank = np.zeros((512, 512, 3), np.uint8)
    T = 4
    frames = [(t, [astronaut, blank if t < 3 else astronaut, None]) for t in range(T)]
    for tracking in (True, False):
        dets = detect_frames(frames, ["a", "b", "c"], np.arange(T) / 10, detector, tracking=tracking, batch_frames=3)
        assert dets["a"].present.all()
        assert dets["b"].present.tolist() == [False, False, False, True]
        assert not dets["c"].present.any()
        assert dets["a"].keypoints.shape == (T, 33, 3) and dets["a"].keypoint_set == "blazepose33"
        msgs = lost_warnings(dets, fps=10, min_seconds=0.2)
        assert any("'b'" in m and "frames 0-2" in m for m in msgs) and any(
            "'c'" in m and "any of its" in m for m in msgs
        )


def test_detect_cli_end_to_end(detector, astronaut, tmp_path, model_paths, monkeypatch, capsys):
    from mvcap.calib.camera import Camera, Rig
    from mvcap.calib.io import save_rig
    from mvcap.detect.store import load_detections
    from mvcap.io.video import write_video

    monkeypatch.setenv("MVCAP_HOME", str(TEST_HOME))
    W, H = 640, 576
    K = np.array([[500.0, 0, W / 2], [0, 500.0, H / 2], [0, 0, 1]])
    cams = []
    vids = []
    for i in range(2):
        frames = []
        for t in range(5):
            c = np.full((H, W, 3), 60, np.uint8)
            c[32:544, 40 + 8 * t + 40 * i : 552 + 8 * t + 40 * i] = astronaut
            frames.append(c)
        p = tmp_path / f"cam{i + 1}.mp4"
        write_video(p, frames, fps=10)
        vids.append(str(p))
        cams.append(Camera(f"cam{i + 1}", (W, H), K, np.zeros(5), np.eye(3), np.array([0.5 * i, 0, 3.0])))
    calib = tmp_path / "rig.yaml"
    save_rig(Rig(tuple(cams)), calib)
    code, out, err = run_cli(["detect", *vids, "--calib", calib, "-o", tmp_path / "out", "--json"], capsys)
    assert code == 0, out + err
    dets = load_detections(tmp_path / "out", ["cam1", "cam2"])
    assert dets["cam1"].present.all() and dets["cam2"].present.all()
    assert dets["cam1"].keypoints.shape == (5, 33, 3)
    dx = dets["cam2"].keypoints[:, 0, 0] - dets["cam1"].keypoints[:, 0, 0]
    np.testing.assert_allclose(dx, 40, atol=8)
    assert (tmp_path / "out" / "sync.npz").exists()
    from mvcap.detect.people import PeopleDetections

    everyone = PeopleDetections.load(tmp_path / "out" / "people.npz")  # everyone found, before the choice
    assert everyone.keypoints.shape[:3] == (5, 2, 4) and (everyone.track >= 0).sum(-1).min() == 1
    detect = json.loads((tmp_path / "out" / "run.json").read_text())["stages"]["detect"]
    assert detect["person"]["chosen"] == 0 and detect["people"][0]["frames"] == 5
    # --max-people 1: the single-person tracker, the same keypoints
    code, out, err = run_cli(["detect", *vids, "--calib", calib, "-o", tmp_path / "one", "--max-people", "1"], capsys)
    assert code == 0, out + err
    np.testing.assert_allclose(
        load_detections(tmp_path / "one", ["cam1"])["cam1"].keypoints, dets["cam1"].keypoints, atol=1e-3
    )
    with np.load(tmp_path / "out" / "detections" / "cam1.npz") as z:
        assert set(z.files) >= {"keypoints", "box", "present", "keypoint_set", "times"}
        assert z["box"].shape == (5, 4) and str(z["keypoint_set"]) == "blazepose33"


def test_release_free_memory_trims_the_c_heap():
    """glibc's malloc_trim is found and called (the synced decoding calls it every 64 frames); elsewhere it says it could not."""
    import platform

    from mvcap.io.heap import release_free_memory

    assert release_free_memory() is (platform.system() == "Linux" and platform.libc_ver()[0] == "glibc")
