"""keypoints.trc: golden text (Pose2Sim's header, OpenSim's numbering, no trailing tab), read back by mvcap,
pandas and OpenSim itself, OpenSim marker names, up-axis mapping."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mvcap.errors import MvcapInputError
from mvcap.export.axes import UP_AXES, up_to_y_matrix
from mvcap.export.trc import read_trc, trc_text, write_trc

GOLDEN = Path(__file__).parents[1] / "golden"
NAMES = ["RHip", "RKnee"]
WORLD = np.array(  # (T=3, M=2, 3) metres, +z up
    [
        [[0.1, 0.2, 0.9], [0.1, 0.25, 0.5]],
        [[0.2, 0.2, 0.9], [np.nan, np.nan, np.nan]],
        [[0.3, 0.2, 0.9], [0.3, 0.25, 0.5]],
    ]
)


def opensim_tokens(line: str) -> list[str]:
    """OpenSim 4's FileAdapter::tokenize on tabs: a field per tab, trailing empty fields dropped."""
    parts = line.split("\t")
    while parts and parts[-1] == "":
        parts = parts[:-1]
    return parts


def test_two_markers_match_golden_text(tmp_path):
    path = write_trc(tmp_path / "keypoints.trc", NAMES, WORLD, fps=30, up_axis="+z")
    assert path.read_text() == (GOLDEN / "two_markers.trc").read_text()


def test_rows_have_the_width_opensim_expects():
    lines = trc_text(NAMES, WORLD, fps=30, up_axis="+z").splitlines()
    assert lines[5] == ""  # blank line between header and data
    for row in lines[6:]:
        assert len(opensim_tokens(row)) == 2 + 3 * len(NAMES)  # also the row whose last marker is missing
    assert not any(
        line.endswith("\t") for line in lines[4:]
    )  # Pose2Sim's TRC-to-C3D converter chokes on a trailing tab
    assert lines[7].split("\t")[-3:] == ["NaN", "NaN", "NaN"]
    labels = [t for t in lines[3].split("\t") if t]
    assert labels == ["Frame#", "Time", *NAMES]
    assert lines[3].split("\t")[2::3][: len(NAMES)] == NAMES  # Pose2Sim's reader: names every third column


def test_read_back_gives_the_y_up_positions(tmp_path):
    path = write_trc(tmp_path / "k.trc", NAMES, WORLD, frame_times=np.array([0.5, 0.55, 0.6]), up_axis="+z")
    trc = read_trc(path)
    assert trc.marker_names == tuple(NAMES)
    assert trc.units == "m" and trc.data_rate == pytest.approx(20.0)
    np.testing.assert_allclose(trc.times, [0.5, 0.55, 0.6])
    assert trc.frame_numbers.tolist() == [1, 2, 3]
    expected = WORLD[..., [1, 2, 0]]  # Pose2Sim's zup2yup: (X, Y, Z) = (y, z, x)
    np.testing.assert_allclose(trc.positions, expected, atol=1e-6)
    assert np.isnan(trc.positions[1, 1]).all() and not np.isnan(trc.positions[1, 0]).any()


def test_pandas_reads_it_like_pose2sim(tmp_path):
    path = write_trc(tmp_path / "k.trc", NAMES, WORLD, fps=30, up_axis="+z")
    df = pd.read_csv(path, sep="\t", skiprows=4)
    assert df.iloc[:, 0].tolist() == [1, 2, 3]  # Frame# stays the first column
    coords = df.drop(df.columns[[0, 1]], axis=1)
    coords = coords.loc[:, ~coords.columns.str.startswith("Unnamed")]
    np.testing.assert_allclose(coords.to_numpy().reshape(3, 2, 3), WORLD[..., [1, 2, 0]], atol=1e-6)


@pytest.mark.parametrize("up", [u for u in UP_AXES if u != "unknown"])
def test_every_up_axis_becomes_y(up, tmp_path):
    C = up_to_y_matrix(up)
    axis = np.zeros(3)
    axis["xyz".index(up[1])] = 1.0 if up[0] == "+" else -1.0
    np.testing.assert_array_equal(C @ axis, [0, 1, 0])
    assert np.allclose(C @ C.T, np.eye(3)) and np.linalg.det(C) == pytest.approx(1.0)
    path = write_trc(tmp_path / "up.trc", ["a"], axis[None, None] * 1.7, fps=10, up_axis=up)
    np.testing.assert_allclose(read_trc(path).positions[0, 0], [0, 1.7, 0], atol=1e-6)


def test_bad_inputs(tmp_path):
    with pytest.raises(MvcapInputError, match="give frame_times"):
        trc_text(NAMES, WORLD)
    with pytest.raises(MvcapInputError, match="tab"):
        trc_text(["a\tb", "c"], WORLD, fps=30)
    with pytest.raises(MvcapInputError, match="duplicate"):
        trc_text(["a", "a"], WORLD, fps=30)
    with pytest.raises(MvcapInputError, match=r"positions: expected shape \(\*, 3, 3\)"):
        trc_text(["a", "b", "c"], WORLD, fps=30)
    bad = tmp_path / "bad.trc"
    bad.write_text((GOLDEN / "two_markers.trc").read_text().replace("0.300000\t0.250000\t", "0.300000\t", 1))
    assert bad.read_text() != (GOLDEN / "two_markers.trc").read_text()
    with pytest.raises(MvcapInputError, match=r"bad.trc: line 9: expected 8 tab-separated fields"):
        read_trc(bad)


def test_opensim_reads_it(tmp_path):
    osim = pytest.importorskip("opensim", reason="OpenSim is not installed (pip install 'mvcap[opensim]')")
    path = write_trc(tmp_path / "k.trc", NAMES, WORLD, frame_times=np.array([0.5, 0.55, 0.6]), up_axis="+z")
    table = osim.TimeSeriesTableVec3(str(path))
    assert list(table.getColumnLabels()) == NAMES and table.getNumRows() == 3
    np.testing.assert_allclose(list(table.getIndependentColumn()), [0.5, 0.55, 0.6])
    got = np.array([[[table.getRowAtIndex(t)[m][i] for i in range(3)] for m in range(2)] for t in range(3)])
    np.testing.assert_allclose(got, WORLD[..., [1, 2, 0]], atol=1e-6, equal_nan=True)
    assert np.isnan(got[1, 1]).all()


def test_opensim_marker_names_per_set():
    from mvcap.skeletons import BLAZEPOSE33, BODY25, BODY25B, COCO17, HALPE26
    from mvcap.export.opensim_names import opensim_marker_names

    blaze = dict(zip(BLAZEPOSE33.names, opensim_marker_names(BLAZEPOSE33.names, "blazepose33")))
    assert blaze["nose"] == "Nose" and blaze["left_shoulder"] == "LShoulder" and blaze["right_hip"] == "RHip"
    assert (
        blaze["left_foot_index"] == "LBigToe"
        and blaze["left_heel"] == "LHeel"
        and blaze["left_eye_inner"] == "LEyeInner"
    )
    assert blaze["mouth_left"] == "LMouth" and blaze["right_thumb"] == "RThumb"
    b25 = dict(zip(BODY25.names, opensim_marker_names(BODY25.names, "body25")))
    assert (
        b25["mid_hip"] == "CHip"
        and b25["neck"] == "Neck"
        and b25["left_small_toe"] == "LSmallToe"
        and b25["right_big_toe"] == "RBigToe"
    )
    b25b = dict(zip(BODY25B.names, opensim_marker_names(BODY25B.names, "body25b")))
    assert b25b["upper_neck"] == "Neck" and b25b["head_top"] == "Head"
    assert dict(zip(HALPE26.names, opensim_marker_names(HALPE26.names, "halpe26")))["mid_hip"] == "Hip"
    assert opensim_marker_names(COCO17.names, "coco17")[:2] == ["Nose", "LEye"]


@pytest.mark.parametrize(
    "marker_file",
    ["Markers_BlazePose.xml", "Markers_Body25.xml", "Markers_Body25b.xml", "Markers_Halpe26.xml", "Markers_Coco17.xml"],
)
def test_every_shipped_marker_is_a_keypoint_name(marker_file):
    """Each marker of mvcap's shipped OpenSim marker sets is named as the TRC names the keypoint it sits on."""
    import xml.etree.ElementTree as ET

    from mvcap.skeletons import get_keypoint_set
    from mvcap.export.opensim_names import opensim_marker_names
    from mvcap.opensim.assets import ASSETS, MARKER_SETS

    kset = {v: k for k, v in MARKER_SETS.items()}[marker_file]
    names = set(opensim_marker_names(get_keypoint_set(kset).names, kset))
    markers = [m.get("name") for m in ET.parse(ASSETS / marker_file).iter("Marker")]
    computed = {"Neck", "Hip", "CHip"}  # Pose2Sim computes these (mid-shoulder, mid-hip) for sets that lack them
    assert markers and set(markers) - computed <= names


@pytest.mark.parametrize(
    "marker_file",
    ["Markers_BlazePose.xml", "Markers_Body25.xml", "Markers_Body25b.xml", "Markers_Halpe26.xml", "Markers_Coco17.xml"],
)
def test_shipped_marker_sets_are_left_right_mirrors(marker_file):
    """Every L marker has its R twin on the mirrored body at the mirrored place (z flipped), which caught
    Pose2Sim's Markers_Coco17.xml putting RHip at the knee's location."""
    import xml.etree.ElementTree as ET

    from mvcap.opensim.assets import ASSETS

    markers = {
        m.get("name"): (
            m.findtext("socket_parent_frame").strip(),
            np.array(m.findtext("location").split(), dtype=float),
        )
        for m in ET.parse(ASSETS / marker_file).iter("Marker")
    }
    twins = [(n, "R" + n[1:]) for n in markers if n.startswith("L") and "R" + n[1:] in markers]
    assert len(twins) >= 6
    for left, right in twins:
        (fl, pl), (fr, pr) = markers[left], markers[right]
        assert fl.replace("_l", "_r").replace("_lv", "_rv") == fr, (left, fl, fr)
        np.testing.assert_allclose(pl * [1, 1, -1], pr, atol=0.03, err_msg=f"{marker_file}: {left} vs {right}")
