"""The suspect-result check (mvcap/report/suspect.py): the rule on known arrays, and `mvcap run` on the
two-person 2D that used to be fitted as one body, where it must warn, mark quality.json and, with
--strict, exit 3."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mvcap.cli.main import entry
from mvcap.report.suspect import check_fit, frame_ranges

TWO_PEOPLE = Path(__file__).resolve().parents[1] / "fixtures" / "two_people"
NAMES = ("cam01", "cam02", "cam03", "cam04")


def errors(fit_px, tri_px, T=20):
    rng = np.random.default_rng(0)
    fit = np.asarray(fit_px, float)[None] * rng.uniform(0.9, 1.1, (T, len(fit_px)))
    tri = np.asarray(tri_px, float)[None] * rng.uniform(0.9, 1.1, (T, len(tri_px)))
    return fit, tri


def test_frame_ranges():
    assert frame_ranges(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)) == [(1, 2), (4, 4), (7, 7)]
    assert frame_ranges(np.zeros(5, bool)) == []


def test_a_fit_near_the_triangulation_is_ok():
    fit, tri = errors([14, 13, 17, 11], [10, 9, 11, 9])  # Pose2Sim's single-person demo
    assert check_fit(fit, tri, NAMES, np.ones(20, bool)).status == "ok"
    fit, tri = errors([3.5, 3, 3, 3], [1, 1, 1, 1])  # synthetic: 3.5x the triangulation but within a detector's noise
    assert check_fit(fit, tri, NAMES, np.ones(20, bool)).status == "ok"


def test_a_stitched_body_is_suspect_and_the_cameras_are_named():
    fit, tri = errors([70, 20, 21, 250], [55, 8, 9, 300])
    fit[:5, 3] = 20.0  # cam04 fits in the first five frames
    check = check_fit(fit, tri, NAMES, np.ones(20, bool))
    assert check.suspect and list(check.cameras) == ["cam04", "cam01"]  # worst first; cam02/03 under 3x and 50 px
    assert check.cameras["cam04"]["frames"] == [[5, 19]]
    w = check.warning()
    assert w.index("cam04") < w.index("cam01") and "frames 5-19" in w and "cam02" not in w


def test_one_camera_at_fault_makes_the_run_suspect():
    fit, tri = errors([12, 12, 12, 90], [10, 10, 10, 12])  # overall median 12 px: only cam04 is wrong
    check = check_fit(fit, tri, NAMES, np.ones(20, bool))
    assert check.suspect and list(check.cameras) == ["cam04"]


def test_ratio_rule_above_the_floor():
    fit, tri = errors([40, 40, 40, 40], [10, 10, 10, 10])  # 4x and above 10 px, under 50 px
    assert check_fit(fit, tri, NAMES, np.ones(20, bool)).suspect


@pytest.mark.slow
def test_mvcap_run_says_a_two_person_fit_is_suspect(tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        "run",
        "--keypoints",
        str(TWO_PEOPLE),
        "--calib",
        str(TWO_PEOPLE / "rig.yaml"),
        "-o",
        str(out),
        "--export",
        "npz",
    ]
    with pytest.raises(SystemExit) as exc:
        entry(args)
    err = capsys.readouterr().err
    assert exc.value.code == 0  # without --strict: a warning, the results written
    assert "suspect result" in err and "cam04" in err
    q = json.loads((out / "quality.json").read_text())
    assert q["status"] == "suspect" and "cam04" in q["fit_check"]["cameras"]
    assert q["fit_check"]["fit_median_reproj_error_px"] > 3 * q["fit_check"]["triangulation_median_reproj_error_px"]
    assert any("suspect result" in w for w in q["warnings"])
    html = (out / "report.html").read_text()
    assert html.index("Status: suspect") < html.index("<h2>Cameras</h2>")  # at the top of the report
    # --strict: the same run (every stage reused) exits 3, and the results stay
    with pytest.raises(SystemExit) as exc:
        entry(args + ["--strict", "--json"])
    captured = capsys.readouterr()
    assert exc.value.code == 3
    assert json.loads(captured.out)["status"] == "suspect" and "--strict: exit 3" in captured.err
    assert (out / "smpl.npz").is_file()
