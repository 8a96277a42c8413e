"""mvcap synth: a rendered capture with ground truth, and the whole pipeline on the bundled sample."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mvcap.calib.io import load_rig
from mvcap.cli.main import entry
from mvcap.export.smpl_npz import load_smpl_npz
from mvcap.io.video import VideoReader, probe

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "synth4"


def run_cli(args, capsys):
    with pytest.raises(SystemExit) as exc:
        entry([str(a) for a in args])
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def test_synth_writes_videos_rig_and_ground_truth(tmp_path, capsys):
    out = tmp_path / "cap"
    code, stdout, err = run_cli(["synth", out, "--cameras", "3", "--seconds", "0.4", "--size", "192x128", "--seed", "2", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    rig = load_rig(out / "rig.yaml")
    assert rig.names == ["cam01", "cam02", "cam03"]
    assert [c.time_offset for c in rig] == pytest.approx(summary["offsets_s"])
    gt = load_smpl_npz(out / "gt_smpl.npz")
    assert gt.n_frames == 10 and gt.up_axis == "+z" and gt.valid.all()
    assert gt.keypoint_set == "blazepose33" and np.isfinite(gt.joints).all()
    for cam in rig:
        info = probe(out / f"{cam.name}.mp4")
        assert (info.width, info.height, info.n_frames) == (192, 128, 10)
        frame = next(iter(VideoReader(out / f"{cam.name}.mp4"))).image
        # the body is drawn where the camera sees its pelvis (its colours differ from the room's greys)
        u, v = np.round(cam.project(gt.joints[0, 0])).astype(int)
        patch = frame[max(v - 3, 0) : v + 4, max(u - 3, 0) : u + 4].astype(float)
        assert np.abs(patch[..., 2] - patch[..., 0]).mean() > 10 or patch.mean() < 90  # blue shirt or dark trousers


def test_synth_bad_options_exit_2(tmp_path, capsys):
    code, _, err = run_cli(["synth", tmp_path / "x", "--size", "big"], capsys)
    assert code == 2 and "WIDTHxHEIGHT" in err
    code, _, err = run_cli(["synth", tmp_path / "x", "--motion", "dance", "--seconds", "0.4", "--size", "128x96"], capsys)
    assert code == 2 and "dance" in err


@pytest.mark.slow
def test_bundled_sample_end_to_end_with_the_real_detector(tmp_path, capsys):
    """The README's main job: run on samples/synth4, then eval against its ground truth."""
    out = tmp_path / "trial"
    code, stdout, err = run_cli(["run", *sorted(SAMPLE.glob("*.mp4")), "--calib", SAMPLE / "rig.yaml", "-o", out, "--json"], capsys)
    assert code == 0, err
    for name in ("smpl.npz", "body.glb", "report.html", "quality.json"):
        assert (out / name).is_file()
    quality = json.loads((out / "quality.json").read_text())
    rate = [c["frames_with_person"] / quality["frames"] for c in quality["cameras"].values()]
    assert min(rate) > 0.95  # the bundled detector finds the rendered person in (nearly) every view
    code, stdout, err = run_cli(["eval", out, SAMPLE / "gt_smpl.npz", "--json"], capsys)
    assert code == 0, err
    report = json.loads(stdout)
    assert report["frames_compared"] >= 0.9 * quality["frames"]
    assert report["mpjpe_m"] < 0.040 and report["pa_mpjpe_m"] < 0.030
