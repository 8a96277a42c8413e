"""The rig's run.json codec: one on the rig (``Rig.to_record`` / ``Rig.from_record``), replacing three."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mvcap.calib.camera import Rig
from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_json

GOLDEN = Path(__file__).parents[1] / "golden"


def _test_rig(rig: Rig) -> Rig:
    """conftest's ring, made less regular: distortion, a fisheye, a time offset, another format
    (tests/golden/rig_record.json is its record as ``mvcap.pipeline.rig_record`` wrote it before issue 27)."""
    cams = list(rig)
    cams[1] = cams[1].with_(dist=np.array([0.1, -0.02, 0.001, 0.002, 0.003]), time_offset=0.0125)
    cams[2] = cams[2].with_(dist=np.array([0.01, 0.002, -0.001, 0.0005]), fisheye=True)
    return Rig(tuple(cams), source="/data/rig.toml", format="anipose_toml")


def test_the_record_is_the_old_one_byte_for_byte_and_reads_back(rig, tmp_path):
    r = _test_rig(rig)
    rec = r.to_record()
    atomic_write_json(tmp_path / "calibration.json", rec)  # as RunDir.save writes run.json
    assert (tmp_path / "calibration.json").read_bytes() == (
        GOLDEN / "rig_record.json"
    ).read_bytes()  # run.json unchanged
    back = Rig.from_record(json.loads(json.dumps(rec)), "run.json")  # through JSON, as run.json stores it
    assert (back.source, back.format, back.names) == (r.source, r.format, r.names)
    for a, b in zip(back, r):
        assert (a.size, a.fisheye, a.time_offset) == (b.size, b.fisheye, b.time_offset)
        for f in ("K", "dist", "R", "t"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert back.to_record() == rec


def test_a_broken_record_names_the_run_and_the_fix(rig):
    rec = _test_rig(rig).to_record()
    del rec["cameras"][0]["K"]
    with pytest.raises(MvcapInputError, match=r"RUN: run.json has no usable 'calibration' section.*re-run 'mvcap run'"):
        Rig.from_record(rec, "RUN")
    with pytest.raises(MvcapInputError, match="no usable 'calibration'"):
        Rig.from_record(None, "RUN")
    rec = _test_rig(rig).to_record()
    rec["cameras"][1]["R"] = [[1, 0], [0, 1]]
    with pytest.raises(MvcapInputError, match=r"RUN: run.json.s .calibration.: camera 'cam\w*' field R"):
        Rig.from_record(rec, "RUN")
    rec = _test_rig(rig).to_record()
    rec.pop("source")
    assert Rig.from_record(rec, "RUN").source == "RUN"  # the run is named where the record names no file
