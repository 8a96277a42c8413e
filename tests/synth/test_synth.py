"""mvcap synth: a rendered capture with ground truth, and the whole pipeline on the bundled sample."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mvcap.body.anatomical import ANATOMICAL_MARKERS
from mvcap.calib.io import load_rig
from mvcap.export.mot import read_storage
from mvcap.export.trc import read_trc
from mvcap.export.smpl_npz import load_smpl_npz
from mvcap.io.video import VideoReader, probe
from conftest import run_cli
from run_fixtures import synth_keypoints_run_args

SAMPLE = Path(__file__).resolve().parents[2] / "samples" / "synth4"


def test_synth_writes_videos_rig_and_ground_truth(tmp_path, capsys):
    out = tmp_path / "cap"
    code, stdout, err = run_cli(
        ["synth", out, "--cameras", "3", "--seconds", "0.4", "--size", "192x128", "--seed", "2", "--json"], capsys
    )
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
    # the true joint angles in OpenSim's coordinates: the true body's anatomical markers through mvcap opensim
    assert summary["gt_angles"] == str(out / "gt_joint_angles.mot")
    angles = read_storage(out / "gt_joint_angles.mot")
    assert angles.time.size == 10 and angles.in_degrees and np.isfinite(angles.data).all()
    assert (out / "gt_joint_angles.mot").read_bytes() == (out / "gt_opensim" / "joint_angles.mot").read_bytes()
    assert set(read_trc(out / "gt_opensim" / "markers.trc").marker_names) == set(ANATOMICAL_MARKERS)
    osim_summary = json.loads((out / "gt_opensim" / "summary.json").read_text())
    assert osim_summary["marker_set"] == "anatomical" and osim_summary["run"] == str((out / "gt_smpl.npz").resolve())


def test_synth_without_the_true_angles(tmp_path, capsys):
    out = tmp_path / "cap"
    code, stdout, err = run_cli(
        ["synth", out, "--cameras", "2", "--seconds", "0.2", "--size", "128x96", "--no-gt-angles", "--json"], capsys
    )
    assert code == 0, err
    assert json.loads(stdout).get("gt_angles") is None
    assert not (out / "gt_joint_angles.mot").exists() and not (out / "gt_opensim").exists()


def test_synth_bad_options_exit_2(tmp_path, capsys):
    code, _, err = run_cli(["synth", tmp_path / "x", "--size", "big"], capsys)
    assert code == 2 and "WIDTHxHEIGHT" in err
    code, _, err = run_cli(
        ["synth", tmp_path / "x", "--motion", "dance", "--seconds", "0.4", "--size", "128x96"], capsys
    )
    assert code == 2 and "dance" in err


@pytest.mark.slow
def test_bundled_sample_end_to_end_with_the_real_detector(tmp_path, capsys):
    """The README's main job: run on samples/synth4, then eval against its ground truth."""
    out = tmp_path / "trial"
    code, stdout, err = run_cli(
        ["run", *sorted(SAMPLE.glob("*.mp4")), "--calib", SAMPLE / "rig.yaml", "-o", out, "--json"], capsys
    )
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
    # the figures the README states for this very run come from the current code (issue 26: they had gone stale)
    stated = readme_sample_figures()
    measured = {"mpjpe": report["mpjpe_m"], "pa_mpjpe": report["pa_mpjpe_m"], "pve": report["pve_m"]}
    for name, mm in stated.items():
        assert abs(1000 * measured[name] - mm) <= 0.5, (
            f"README.md states {name} {mm} mm for the bundled sample; this code gives {1000 * measured[name]:.1f} mm: "
            "update the README's figures and their date"
        )


def readme_sample_figures() -> dict[str, float]:
    """{mpjpe, pa_mpjpe, pve: mm} as README.md states them for `mvcap eval trial01 samples/synth4/gt_smpl.npz`."""
    import re

    text = " ".join((Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8").split())
    m = re.search(
        r"`mvcap eval trial01 samples/synth4/gt_smpl\.npz` gives MPJPE ([\d.]+) mm, PA-MPJPE ([\d.]+) mm and PVE ([\d.]+) mm "
        r"\(measured (\d{4}-\d{2}-\d{2})",
        text,
    )
    assert m, "README.md no longer states the bundled sample's MPJPE / PA-MPJPE / PVE in the form this test reads"
    return {"mpjpe": float(m[1]), "pa_mpjpe": float(m[2]), "pve": float(m[3])}


def test_readme_states_the_bundled_sample_figures_with_a_date():
    """The figures the slow end-to-end test checks are where it reads them (a rewording must not skip the check)."""
    figures = readme_sample_figures()
    assert all(10 < v < 100 for v in figures.values()), figures


@pytest.mark.slow
def test_synth_people_crossing_paths_are_told_apart_through_the_cli(tmp_path, capsys):
    """`mvcap synth --people 2`: two walkers whose paths cross in the room's centre, everyone's 2D in OpenPose
    JSON (shuffled, no identities); `mvcap run --keypoints` associates them across views, keeps each one's
    identity through the crossing, and --person reconstructs either (checked against each one's ground truth)."""
    from mvcap.geometry.triangulation import Triangulation

    cap = tmp_path / "cap"
    code, stdout, err = run_cli(
        ["synth", cap, "--people", "2", "--seconds", "3", "--fps", "10", "--size", "160x96", "--no-offsets", "--json"],
        capsys,
    )
    assert code == 0, err
    assert json.loads(stdout)["people"] == 2
    truth = np.stack(
        [load_smpl_npz(cap / "people" / str(p) / "gt_smpl.npz").joints[:, 0] for p in (0, 1)]
    )  # (2, T, 3) pelvis
    T = truth.shape[1]
    apart = np.linalg.norm(truth[0] - truth[1], axis=-1)
    assert apart.min() < 0.6 and apart[0] > 1.5 and apart[-1] > 1.5  # the paths cross: 0.4 m apart at the closest
    np.testing.assert_array_equal(
        load_smpl_npz(cap / "gt_smpl.npz").joints, load_smpl_npz(cap / "people" / "0" / "gt_smpl.npz").joints
    )

    def run(out, *extra):
        code, _, err = run_cli(synth_keypoints_run_args(cap, "10", "-o", out, "--until", "triangulate", *extra), capsys)
        assert code == 0, err
        detect = json.loads((out / "run.json").read_text())["stages"]["detect"]
        pelvis = Triangulation.load(out / "triangulation.npz").pelvis  # (T, 3)
        who = np.argmin(np.linalg.norm(truth - pelvis[None], axis=-1), 0)  # the true person nearest, every frame
        return detect, who, np.linalg.norm(truth[who, np.arange(T)] - pelvis, axis=-1)

    detect, who, error = run(tmp_path / "auto")
    assert sorted(p["frames"] for p in detect["people"]) == [T, T]  # two people, each in every frame
    chosen = detect["person"]["chosen"]
    assert len(set(who.tolist())) == 1 and error.max() < 0.1  # one person all along: no switch at the crossing
    other = [p["id"] for p in detect["people"] if p["id"] != chosen][0]
    detect, who_other, error = run(tmp_path / "other", "--person", str(other))
    assert detect["person"]["chosen"] == other
    assert len(set(who_other.tolist())) == 1 and who_other[0] != who[0] and error.max() < 0.1


def test_the_true_angles_skip_the_marker_filter_where_its_cutoff_is_not_below_half_the_frame_rate():
    from mvcap.synth.truth import truth_settings

    assert truth_settings(25.0).marker_filter == "butterworth" and truth_settings(25.0).cutoff_hz == 6.0
    assert truth_settings(12.0).marker_filter == "none" and truth_settings(10.0).marker_filter == "none"
