"""Damaged ``mvcap run --keypoints`` inputs end in exit 0 with a correct result or exit 2 with a message, never exit 1.

Like tests/calib/test_calib_fuzz.py for calibrations: a clean OpenPose BODY_25 capture
(4 views of a known body) is damaged at random: files truncated or replaced by
junk bytes, JSON values replaced by wrong types, keypoint lists cut or filled
with NaN, None, strings or absurd numbers, files and camera folders deleted,
stray files and folders added. Each damaged folder goes through the real CLI up
to the triangulation (``--until triangulate``; the fit is what it is for any
clean keypoints). Exit 0 must come with every triangulated keypoint where the
known body is; exit 2 with a message naming a path under the folder or the
option at fault.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mvcap.io.openpose import frame_name
from conftest import call, write_openpose

T = 6
CAMS = ["cam01", "cam02", "cam03", "cam04"]
SETTINGS = settings(
    max_examples=int(os.environ.get("MVCAP_FUZZ_EXAMPLES", 40)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,
)
JUNK = [
    None,
    True,
    "",
    "abc",
    -1,
    0,
    1e308,
    -1e308,
    10**400,
    [],
    {},
    [[1, 2], [3]],
    [None] * 75,
    ["x"] * 75,
    {"a": 1},
    float("nan"),
    float("inf"),
]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    from mvcap.calib.io import save_rig
    from mvcap.synth.keypoints import project_detections, walking_body
    from mvcap.synth.rigs import ring_rig

    root = tmp_path_factory.mktemp("kpfuzz")
    rig = ring_rig()
    save_rig(rig, root / "rig.yaml")
    P = walking_body(T, keypoint_set="body25")
    write_openpose(root / "kp", project_detections(rig, P, keypoint_set="body25"))
    return {"root": root, "calib": root / "rig.yaml", "kp": root / "kp", "points": P}


def _file(kp: Path, cam: str, t: int) -> Path:
    return kp / cam / frame_name(cam, t)


# one damage: (kind, camera, frame, fraction, junk value)
damage = st.tuples(
    st.sampled_from(
        [
            "truncate",
            "bytes",
            "people",
            "person",
            "values",
            "cut_list",
            "nan_point",
            "delete_file",
            "delete_camera",
            "stray_file",
            "stray_folder",
            "empty_person",
            "rename",
        ]
    ),
    st.sampled_from(CAMS),
    st.integers(0, T - 1),
    st.floats(0, 1),
    st.sampled_from(range(len(JUNK))),
    st.binary(max_size=200),
)


def _apply(kp: Path, dmg) -> None:
    kind, cam, t, frac, j, raw = dmg
    f = _file(kp, cam, t)
    if not f.exists() and kind not in ("delete_camera", "stray_file", "stray_folder"):
        return
    junk = JUNK[j]
    if kind == "truncate":
        text = f.read_text()
        f.write_text(text[: int(frac * len(text))])
    elif kind == "bytes":
        f.write_bytes(raw)
    elif kind in ("people", "person", "values", "cut_list", "nan_point", "empty_person"):
        try:
            doc = json.loads(f.read_text())
            people = doc["people"]
            vals = (
                people[0].get("pose_keypoints_2d")
                if isinstance(people, list) and people and isinstance(people[0], dict)
                else None
            )
        except (ValueError, UnicodeDecodeError, TypeError, KeyError):
            return  # an earlier damage already broke this file
        if not isinstance(vals, list):
            vals = None
        if kind == "people":
            doc["people"] = junk
        elif kind == "person":
            doc["people"] = [junk]
        elif kind == "empty_person":
            doc["people"] = [{}]
        elif vals is None:
            return
        elif kind == "values":
            doc["people"][0]["pose_keypoints_2d"] = junk
        elif kind == "cut_list":
            doc["people"][0]["pose_keypoints_2d"] = vals[: int(frac * len(vals))]
        else:  # one keypoint's x made unusable
            k = min(int(frac * 24), len(vals) // 3 - 1)
            if k < 0:
                return
            vals[3 * k] = junk if not isinstance(junk, (list, dict)) else None
        f.write_text(json.dumps(doc))
    elif kind == "delete_file":
        if not (cam == "cam01" and t in (0, T - 1)):  # keep the timeline's ends known
            f.unlink()
    elif kind == "delete_camera":
        shutil.rmtree(kp / cam, ignore_errors=True)
    elif kind == "stray_file":
        (kp / cam / f"notes_{t}.json").parent.mkdir(exist_ok=True)
        (kp / cam / f"notes_{t}.json").write_bytes(raw)
    elif kind == "stray_folder":
        (kp / "extra_json").mkdir(exist_ok=True)
        (kp / "extra_json" / "x.json").write_text("{}")
    elif kind == "rename":
        if not (cam == "cam01" and t in (0, T - 1)):
            f.rename(f.with_name(frame_name(cam, t + 1000)))


def _check(clean, kp: Path) -> None:
    from mvcap.geometry.triangulation import Triangulation

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"
        code, stdout, err = call(
            ["run", "--calib", clean["calib"], "--keypoints", kp, "--fps", "30", "--until", "triangulate", "-o", out]
        )
        text = " ".join(err.split())
        assert code in (0, 2), err
        assert "Traceback" not in err and "internal error" not in text, err
        if code == 2:
            assert "error:" in text and (str(kp) in text or kp.name in text or "--" in text), err
            return
        tri = Triangulation.load(out / "triangulation.npz")
        ok = tri.keypoints3d[..., 3] > 0
        P = clean["points"][: len(tri.keypoints3d)]
        assert len(tri.keypoints3d) == T, len(tri.keypoints3d)
        if ok.any():
            e = np.linalg.norm(tri.keypoints3d[..., :3] - P, axis=-1)[ok]
            assert np.median(e) < 0.01 and e.max() < 0.05, (np.median(e), e.max())


@pytest.mark.slow
@SETTINGS
@given(damages=st.lists(damage, min_size=1, max_size=3))
def test_damaged_openpose_folders(clean, damages):
    with tempfile.TemporaryDirectory() as d:
        kp = Path(d) / "kp"
        shutil.copytree(clean["kp"], kp)
        for dmg in damages:
            _apply(kp, dmg)
        _check(clean, kp)


def test_the_clean_capture_passes(clean):
    _check(clean, clean["kp"])
