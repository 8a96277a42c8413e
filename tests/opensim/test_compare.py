"""mvcap.opensim.compare: OpenSim joint angles against the truth, rows paired by time (issue 28)."""

from __future__ import annotations

import numpy as np
import pytest

from mvcap.errors import MvcapInputError
from mvcap.export.mot import read_storage
from mvcap.opensim.compare import compare_angle_files, coordinate_errors, paired_rows

LABELS = ("pelvis_tilt", "pelvis_tx", "knee_angle_r", "knee_angle_l", "arm_rot_r")


def _write_mot(path, time, data, labels=LABELS, degrees=True):
    """An IK .mot file as OpenSim writes it (header, endheader, tab-separated labels and rows)."""
    head = [path.stem, "version=1", f"nRows={len(time)}", f"nColumns={len(labels) + 1}"]
    head += [f"inDegrees={'yes' if degrees else 'no'}", "endheader", "\t".join(("time", *labels))]
    rows = ["\t".join(f"{v:.8f}" for v in (t, *row)) for t, row in zip(time, data)]
    path.write_text("\n".join(head + rows) + "\n")
    return read_storage(path)


def test_rmse_per_coordinate_with_rows_paired_by_time(tmp_path):
    t = np.arange(20) / 25.0
    truth = np.random.default_rng(0).normal(0, 20, (20, len(LABELS)))
    gt = _write_mot(tmp_path / "gt.mot", t, truth)
    off = truth.copy()
    off[:, 2] += 3.0  # knee_angle_r 3° off everywhere
    off[:, 4] += np.where(np.arange(20) % 2, 4.0, -4.0)  # arm_rot_r ±4°: RMSE 4
    off[:, 1] += 0.5  # pelvis_tx, metres: not an angle, left out
    keep = np.r_[0:5, 8:20]  # the prediction lacks rows 5-7 (IK left a gap out) and is 4 ms late
    pred = _write_mot(tmp_path / "pred.mot", t[keep] + 0.004, off[keep])
    ip, ig = paired_rows(pred, gt)
    np.testing.assert_array_equal(ig, keep)
    r = coordinate_errors(pred, gt)
    assert r["rows_compared"] == 17 and set(r["rmse_deg"]) == {
        "pelvis_tilt",
        "knee_angle_r",
        "knee_angle_l",
        "arm_rot_r",
    }
    assert r["rmse_deg"]["knee_angle_r"] == pytest.approx(3.0, abs=1e-6)
    assert r["rmse_deg"]["arm_rot_r"] == pytest.approx(4.0, abs=1e-6)
    assert r["rmse_deg"]["pelvis_tilt"] == pytest.approx(0.0, abs=1e-6)
    assert r["median_rmse_deg"] == pytest.approx(1.5, abs=1e-6)  # median of 0, 0, 3, 4
    assert r["main_coordinates"] == ["pelvis_tilt", "knee_angle_r", "knee_angle_l"]
    assert r["median_rmse_main_deg"] == pytest.approx(0.0, abs=1e-6)  # median of 0, 3, 0
    assert compare_angle_files(tmp_path / "pred.mot", tmp_path / "gt.mot")["rmse_deg"] == r["rmse_deg"]


def test_rows_that_never_meet_in_time_radians_or_other_models_are_refused(tmp_path):
    t = np.arange(10) / 25.0
    data = np.zeros((10, len(LABELS)))
    gt = _write_mot(tmp_path / "gt.mot", t, data)
    later = _write_mot(tmp_path / "later.mot", t + 5.0, data)
    with pytest.raises(MvcapInputError, match="same capture"):
        coordinate_errors(later, gt)
    radians = _write_mot(tmp_path / "rad.mot", t, data, degrees=False)
    with pytest.raises(MvcapInputError, match="not in degrees"):
        coordinate_errors(radians, gt)
    other = _write_mot(tmp_path / "other.mot", t, data[:, :1], labels=("lumbar_bending",))
    with pytest.raises(MvcapInputError, match="share no rotational coordinate"):
        coordinate_errors(other, gt)
