"""anatomical.trc / anatomical.c3d (``--markers anatomical|keypoints|both``) end to end on a tiny capture: mvcap run
and mvcap export write them, and OpenSim's, mvcap's and ezc3d's readers read back anatomical_markers()."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mvcap.body import BodyModel
from mvcap.body.anatomical import ANATOMICAL_MARKERS, anatomical_markers
from mvcap.export.axes import up_to_y_matrix
from mvcap.export.c3d import up_to_z_matrix
from mvcap.export.smpl_npz import load_smpl_npz
from mvcap.export.trc import read_trc
from conftest import call, run_cli

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run(keypoint_capture, tmp_path_factory):
    """A finished run of the keypoint capture with the default --markers (both), trc and c3d exported, and the
    anatomical markers of its fit ((names, (T, M, 3) world metres), from the run's own body model)."""
    cap = keypoint_capture
    out = tmp_path_factory.mktemp("anat") / "run"
    args = ["run", "--calib", cap["calib"], "--keypoints", cap["keypoints"], "--fps", "30", "-o", out]
    code, _, err = call([*args, "--no-refine", "--export", "npz,trc,c3d"])
    assert code == 0, err
    result = load_smpl_npz(out / "smpl.npz")
    return out, result, anatomical_markers(BodyModel.load(), result)


def test_run_writes_both_sets_and_the_trc_reads_back(run):
    out, result, (names, X) = run
    assert names == list(ANATOMICAL_MARKERS)
    assert {"keypoints.trc", "anatomical.trc", "keypoints.c3d", "anatomical.c3d"} <= {p.name for p in out.iterdir()}
    recorded = json.loads((out / "run.json").read_text())["exports"]
    assert {"anatomical.trc", "anatomical.c3d"} <= set(recorded)
    trc = read_trc(out / "anatomical.trc")
    assert trc.marker_names == ANATOMICAL_MARKERS and trc.units == "m"
    Y = X @ up_to_y_matrix(result.up_axis).T
    np.testing.assert_allclose(trc.positions, Y, atol=2e-6)  # 6 decimals
    assert np.isfinite(trc.positions).all() and result.valid.all()
    # Y-up, metres: the acromions are ~1.4 m above the heels
    assert (
        1.1
        < np.median(
            trc.positions[:, names.index("r_shoulder_study"), 1] - trc.positions[:, names.index("r_calc_study"), 1]
        )
        < 1.7
    )
    opensim = pytest.importorskip("opensim", reason="OpenSim is not installed")
    table = opensim.TimeSeriesTableVec3(str(out / "anatomical.trc"))
    assert list(table.getColumnLabels()) == list(ANATOMICAL_MARKERS) and table.getNumRows() == result.n_frames
    row = table.getRowAtIndex(3)
    np.testing.assert_allclose([[row[m][i] for i in range(3)] for m in range(len(names))], Y[3], atol=2e-6)


def test_frames_without_a_fit_are_nan_and_the_others_unchanged(run):
    import dataclasses

    _, result, (_, X) = run
    valid = result.valid.copy()
    valid[[2, 5]] = False
    _, Y = anatomical_markers(BodyModel.load(), dataclasses.replace(result, valid=valid))
    assert np.isnan(Y[[2, 5]]).all() and np.isfinite(Y[valid]).all()
    np.testing.assert_allclose(Y[valid], X[valid], atol=1e-5)  # float32 posing, other batches


def test_markers_of_an_unseen_joint_are_missing_in_the_trc(run, tmp_path):
    """issue 32: the left ankle keypoint without 2D in two views for 7 frames: the markers whose rule starts at or
    runs toward the left ankle (malleoli, heel, 5th metatarsal, shank cluster) are missing there, the others not."""
    import dataclasses

    from mvcap.export.from_result import export_anatomical_trc, unseen_anatomical

    _, result, (names, X) = run
    kp = result.keypoints3d.copy()
    kp[1:8, list(result.keypoint_names).index("left_ankle"), 3] = 0.0
    hidden = dataclasses.replace(result, keypoints3d=kp)
    model = BodyModel.load()
    unseen = unseen_anatomical(model, hidden)
    expected = {
        "L_ankle_study",
        "L_mankle_study",
        "L_5meta_study",
        "L_calc_study",
        *(f"L_sh{i}_study" for i in (1, 2, 3)),
    }
    assert {names[m] for m in np.flatnonzero(unseen.any(0))} == expected
    assert unseen[1:8, [names.index(n) for n in expected]].all() and not unseen[[0]].any()
    trc = read_trc(export_anatomical_trc(hidden, model, tmp_path / "anatomical.trc"))
    np.testing.assert_array_equal(np.isnan(trc.positions).any(-1), unseen)


def test_the_anatomical_c3d_reads_back_with_ezc3d(run):
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d is not installed (pip install 'mvcap[c3d]')")
    out, result, (names, X) = run
    e = ezc3d.c3d(str(out / "anatomical.c3d"))
    point = e["parameters"]["POINT"]
    assert list(point["LABELS"]["value"]) == names and point["UNITS"]["value"] == ["mm"]
    assert point["RATE"]["value"][0] == pytest.approx(30.0)
    mm = 1000.0 * X @ up_to_z_matrix(result.up_axis).T  # (T, M, 3) Z-up
    np.testing.assert_allclose(e["data"]["points"][:3].transpose(2, 1, 0), mm, atol=1e-2)


def test_export_markers_picks_the_sets_and_keeps_keypoints_trc_as_it_was(run, capsys, tmp_path):
    out, _, _ = run
    before = (out / "keypoints.trc").read_bytes()
    code, stdout, err = run_cli(["export", out, "--export", "trc,c3d", "--markers", "keypoints", "--json"], capsys)
    assert code == 0, err
    assert json.loads(stdout)["written"] == [str(out / "keypoints.trc"), str(out / "keypoints.c3d")]
    assert (out / "keypoints.trc").read_bytes() == before  # the keypoint file does not change with --markers
    code, stdout, err = run_cli(["export", out, "--export", "trc", "--markers", "anatomical", "--json"], capsys)
    assert code == 0 and json.loads(stdout)["written"] == [str(out / "anatomical.trc")], err
    code, stdout, _ = run_cli(["export", out, "--export", "trc,bvh", "--json"], capsys)  # default: both
    assert json.loads(stdout)["written"] == [str(out / n) for n in ("keypoints.trc", "anatomical.trc", "body.bvh")]
    code, _, err = run_cli(
        ["export", out, "--export", "trc", "--markers", "anatomical", "-o", tmp_path / "a.trc"], capsys
    )
    assert code == 0 and read_trc(tmp_path / "a.trc").marker_names == ANATOMICAL_MARKERS, err


def test_bad_markers_choices_exit_2_naming_the_flag(run, capsys, tmp_path, keypoint_capture):
    out, _, _ = run
    code, _, err = run_cli(["export", out, "--export", "trc", "--markers", "joints"], capsys)
    assert code == 2 and "--markers joints: expected one of anatomical, keypoints, both" in err, err
    code, _, err = run_cli(["export", out, "--export", "trc", "-o", tmp_path / "x.trc"], capsys)
    assert code == 2 and "--markers both writes 2 (keypoints.trc, anatomical.trc)" in err, err
    cap = keypoint_capture
    args = ["run", "--calib", cap["calib"], "--keypoints", cap["keypoints"], "--fps", "30", "-o", tmp_path / "r"]
    code, _, err = run_cli([*args, "--markers", "all"], capsys)
    assert code == 2 and "--markers all (markers): expected one of anatomical, keypoints, both" in err, err
