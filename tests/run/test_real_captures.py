"""The fit on real captures: CMU Panoptic real 3D and Pose2Sim's real demo clip (issue 11).

Both skip, saying why, when their data are absent (Panoptic: ../shared/data/panoptic beside the checkout;
Pose2Sim: ``python scripts/fetch_pose2sim_demo.py``, which CI runs). The figures they guard are measured in
full by ``bench/bench_real_fit.py`` (bench/RESULTS.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from realdata import panoptic, pose2sim_demo
from run_fixtures import torso_pixel

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

#: ``mvcap run``: its summary as JSON on stdout, and exit 3 where the result is suspect
STRICT = ("--json", "--strict")


def _mvcap(*args: str) -> subprocess.CompletedProcess:
    """``mvcap ARGS`` as a child process, its stdout and stderr captured as text."""
    return subprocess.run([sys.executable, "-m", "mvcap.cli.main", *args], capture_output=True, text=True)


def _run(videos: list[str], calib: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    """``mvcap run VIDEOS --calib CALIB -o OUT --export npz EXTRA`` as a child process (:func:`_mvcap`)."""
    return _mvcap("run", *videos, "--calib", str(calib), "-o", str(out), "--export", "npz", *extra)


@pytest.mark.slow
def test_panoptic_body_fitted_within_8_mm_and_no_frame_lost(tmp_path):
    panoptic()  # skips when the data are absent
    from bench_real_fit import PANOPTIC_TO_BODY25B, limb_indices, panoptic_capture, run_panoptic

    from mvcap.skeletons import BODY25B
    from mvcap.export.smpl_npz import load_smpl_npz

    rig_path, kp_dir, gt, conf, fps = panoptic_capture(tmp_path, seed=0)
    run_panoptic(rig_path, kp_dir, fps, tmp_path / "run")
    res = load_smpl_npz(tmp_path / "run" / "smpl.npz")
    names = list(PANOPTIC_TO_BODY25B.values())
    limbs = limb_indices(names)
    err = np.linalg.norm(res.model_keypoints[:, [BODY25B.index(n) for n in names]] - gt, axis=-1)[:, limbs]
    assert res.valid.all()  # 3 frames have a hip unseen in every view; 5 cameras see the rest of the body
    assert np.mean(err[conf[:, limbs] > 0.1]) < 0.008
    assert res.segment_scales is not None and not np.allclose(res.keypoint_offsets, 0)  # the calibration was applied


@pytest.mark.slow
def test_pose2sim_demo_upright_smooth_and_steady(tmp_path):
    demo = pose2sim_demo("Demo_SinglePerson")
    from bench_real_fit import bone_length_std_mm, jitter, limb_indices

    from mvcap.export.smpl_npz import load_smpl_npz

    videos = sorted(str(p) for p in (demo / "videos").glob("*.mp4"))
    out = _run(videos, demo / "calibration" / "Calib.qca.txt", tmp_path / "run", *STRICT)
    assert out.returncode == 0, out.stderr[-2000:]  # --strict: exit 3 if the result were suspect
    assert json.loads(out.stdout)["status"] == "ok" and "suspect" not in out.stderr
    assert "ends early" not in out.stderr  # cam02's audio track is longer than its video: not a fault
    res = load_smpl_npz(tmp_path / "run" / "smpl.npz")
    assert res.up_axis == "+z" and res.valid.all()
    limbs = limb_indices(res.keypoint_names)
    assert jitter(res.model_keypoints[:, limbs], res.mocap_framerate) < 10.0
    assert bone_length_std_mm(res.model_keypoints, res.keypoint_names) < 5.0
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["stages"]["fit"]["up"]["up_axis"] == "+z" and "cues" in manifest["stages"]["fit"]["up"]
    assert (
        np.nanmedian(res.reproj_error_px[:, 1]) < 20.0
    )  # cam02's swapped frames are fitted with their labels repaired


BOXES = Path(__file__).resolve().parents[1] / "fixtures" / "pose2sim_multi" / "boxes.json"


def _who(detections, frames_boxes) -> dict:
    """{(frame, camera): the labelled person whose box holds the detected torso} (nearest box centre when both do)."""
    out = {}
    for t, cams in frames_boxes.items():
        for cam, boxes in cams.items():
            d = detections[cam]
            if not d.present[int(t)]:
                continue
            kp = d.keypoints[int(t)]
            torso = np.median(
                kp[[11, 12, 23, 24], :2][kp[[11, 12, 23, 24], 2] > 0.3], 0
            )  # BlazePose shoulders and hips
            inside = {w: b for w, b in boxes.items() if b[0] <= torso[0] <= b[2] and b[1] <= torso[1] <= b[3]}
            out[(t, cam)] = (
                min(
                    inside,
                    key=lambda w: np.hypot(
                        *(torso - [(inside[w][0] + inside[w][2]) / 2, (inside[w][1] + inside[w][3]) / 2])
                    ),
                )
                if inside
                else None
            )
    return out


@pytest.mark.slow
def test_pose2sim_multi_person_demo_each_participant_on_their_own(tmp_path):
    """Two participants on a treadmill and an experimenter behind them: each participant reconstructed in
    >= 95 % of frames, found in the hand-labelled boxes (no identity switch), and the fit not suspect."""
    demo = pose2sim_demo("Demo_MultiPerson")
    from mvcap.detect.store import load_detections

    videos = sorted(str(p) for p in (demo / "videos").glob("*.mp4"))
    run, calib = tmp_path / "run", demo / "calibration" / "Calib.qca.txt"
    out = _run(videos, calib, run, *STRICT)
    assert out.returncode == 0, out.stderr[-2000:]  # --strict: 3 if the fit were suspect (it was: 55-180 px, stitched)
    summary = json.loads(out.stdout)
    assert summary["status"] == "ok"
    detect = json.loads((run / "run.json").read_text())["stages"]["detect"]
    people = {p["id"]: p for p in detect["people"]}
    participants = [p for p in people.values() if p["frames"] >= 95]
    assert len(participants) == 2, detect["people"]
    labels = json.loads(BOXES.read_text())["frames"]
    chosen = detect["person"]["chosen"]
    seen = _who(load_detections(run, ["cam01", "cam02", "cam03", "cam04"]), labels)
    # auto: the man in the cap in every labelled view-frame he is detected in (no identity switch), and detected in
    # 9 or more of the 12: cam03 loses him behind the other participant for a stretch whose length moves by a few
    # frames with the pixels (10 with FFmpeg's RGB, 9 with the planar decoding; the two-person slots of cam03 are
    # 93 / 91 / 95-96 with RGB / planar / RGB with ±1 level of noise, issue 29)
    assert len(seen) >= 9 and set(seen.values()) == {"capped"}, seen
    q = json.loads((run / "quality.json").read_text())
    assert q["median_reproj_error_px"] < 2.0 * q["triangulation"]["median_reproj_error_px"]
    # the other participant, from the same detections (people.npz is reused: only the choice is redone)
    other = next(p["id"] for p in participants if p["id"] != chosen)
    out = _run(videos, calib, run, "--person", str(other), "--until", "triangulate")
    assert out.returncode == 0, out.stderr[-2000:]
    assert "reusing people.npz" in out.stderr
    seen = _who(load_detections(run, ["cam01", "cam02", "cam03", "cam04"]), labels)
    assert len(seen) >= 8 and set(seen.values()) == {"white_top"}, seen


@pytest.mark.slow
def test_pose2sim_multi_person_demo_everyone_in_their_own_folder_and_colour(tmp_path):
    """--person all on 30 frames of the multi-person demo: both participants written under people/ID/ (each
    fitted on their own, not suspect), and the overlay draws each in their own colour."""
    demo = pose2sim_demo("Demo_MultiPerson")
    from mvcap.calib.io import load_rig
    from mvcap.io.video import iter_frames, probe, write_video
    from mvcap.render.shading import person_rgb

    T = 30
    videos = []
    for src in sorted((demo / "videos").glob("*.mp4")):
        dst = tmp_path / src.name
        frames = (f.image for f, _ in zip(iter_frames(src), range(T)))
        write_video(dst, frames, probe(src).fps, crf=18)
        videos.append(str(dst))
    calib = demo / "calibration" / "Calib.qca.txt"
    run = tmp_path / "run"
    out = _run(videos, calib, run, "--person", "all", *STRICT)
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    manifest = json.loads((run / "run.json").read_text())
    written = manifest["people"]["written"]
    participants = [p["id"] for p in manifest["stages"]["detect"]["people"] if p["frames"] >= 0.95 * T]
    assert len(participants) == 2 and set(participants) <= set(written), manifest["people"]
    for pid in participants:
        q = json.loads((run / "people" / str(pid) / "quality.json").read_text())
        assert q["status"] == "ok" and summary["people"][str(pid)]["status"] == "ok"
        assert q["median_reproj_error_px"] < 2.0 * q["triangulation"]["median_reproj_error_px"]
    out = _mvcap("render", str(run), "--views", "cam01")
    assert out.returncode == 0, out.stderr[-2000:]
    frame = next(iter(iter_frames(run / "overlays" / "cam01.mp4"))).image.astype(float)
    original = next(iter(iter_frames(videos[0]))).image.astype(float)
    cam = load_rig(calib)["cam01"]
    for pid in participants:
        u, v = torso_pixel(run / "people" / str(pid) / "smpl.npz", cam)
        tint = (
            (frame[v - 3 : v + 4, u - 3 : u + 4] - 0.4 * original[v - 3 : v + 4, u - 3 : u + 4]).reshape(-1, 3).mean(0)
        )  # the mesh's share
        want = np.array(person_rgb(pid))
        assert (tint - tint.mean()) @ (want - want.mean()) > 0, (pid, tint, want)  # leaning to that person's colour
