"""Every calibration format: round trips, the examples, units, recognition and clean errors."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from calib_fixtures import EXAMPLE_FILES, example_rig, look_at, without_extras
from mvcap.calib.camera import Rig
from mvcap.calib.formats.qualisys import rotate_image
from mvcap.calib.io import detect_format, load_rig, output_format_for, save_rig
from mvcap.errors import MvcapInputError

#: output name per format, and whether it carries time offsets / video names
OUT = {
    "rig": "rig.yaml",
    "easymocap": "em",
    "toml": "calibration.toml",
    "qualisys": "c.qca.txt",
    "panoptic": "p.json",
    "shelf": "s.json",
}
CARRIES_EXTRAS = {"rig"}


def _same(a: Rig, b: Rig, extras: bool) -> bool:
    f = (lambda c: c) if extras else without_extras
    return a.names == b.names and all(f(x).allclose(f(y), atol=1e-9) for x, y in zip(a, b))


@pytest.mark.parametrize("fmt", sorted(OUT))
def test_round_trip_in_every_format(tmp_path, fmt):
    rig = example_rig()
    notes = save_rig(rig, tmp_path / OUT[fmt], format=fmt)
    back = load_rig(tmp_path / OUT[fmt])  # format recognised from the content
    assert back.format == fmt
    assert _same(rig, back, extras=fmt in CARRIES_EXTRAS)
    if fmt not in CARRIES_EXTRAS:
        assert any("time offsets" in n for n in notes) and any("video" in n for n in notes)
    else:
        assert [c.video for c in back] == [c.video for c in rig]


@pytest.mark.parametrize("fmt", sorted(EXAMPLE_FILES))
def test_examples_describe_the_same_rig(fmt):
    rig = load_rig(EXAMPLE_FILES[fmt])
    assert rig.format == fmt
    assert _same(example_rig(), rig, extras=fmt in CARRIES_EXTRAS)
    assert rig.warnings() == []


@pytest.mark.parametrize("fmt", sorted(EXAMPLE_FILES))
def test_format_is_recognised_by_content_not_extension(tmp_path, fmt):
    src = EXAMPLE_FILES[fmt]
    if src.is_dir():
        dst = tmp_path / "calib_folder"
        shutil.copytree(src, dst)
        assert detect_format(dst) == fmt
        for name in ("intri.yml", "extri.yml"):
            assert _same(load_rig(src), load_rig(dst / name), extras=False)
        shutil.copy(dst / "intri.yml", tmp_path / "cams.txt")  # a single file without the partner
        with pytest.raises(MvcapInputError, match="no extrinsics"):
            load_rig(tmp_path / "cams.txt")
        return
    dst = tmp_path / "calibration.data"
    shutil.copy(src, dst)
    assert detect_format(dst) == fmt
    assert _same(load_rig(src), load_rig(dst), extras=True)


def test_output_format_from_the_name(tmp_path):
    assert output_format_for(tmp_path / "a.yaml") == "rig"
    assert output_format_for(tmp_path / "a.yml") == "rig"
    assert output_format_for(tmp_path / "intri.yml") == "easymocap"
    assert output_format_for(tmp_path) == "easymocap"
    assert output_format_for(tmp_path / "new_folder") == "easymocap"
    assert output_format_for(tmp_path / "a.toml") == "toml"
    assert output_format_for(tmp_path / "a.json") == "panoptic"
    assert output_format_for(tmp_path / "a.qca.txt") == "qualisys"
    with pytest.raises(MvcapInputError, match="--format"):
        output_format_for(tmp_path / "a.bin")


# --- what each format can and cannot carry --------------------------------------


def _special_rig(**changes) -> Rig:
    cams = [c.with_(**changes) for c in example_rig(time_offsets=False)]
    return Rig(tuple(cams))


#: what a format may keep or must refuse: feature -> (the change to every camera, a word of the refusal, the
#: formats that keep it)
FEATURES = {
    "fisheye": ({"fisheye": True, "dist": np.array([0.03, -0.01, 0.002, -0.0004])}, "fisheye", {"rig", "toml"}),
    "fourteen_coefficients": (
        {
            "dist": np.array(
                [-0.1, 0.05, 0.001, -0.0007, -0.01, 0.02, -0.01, 0.003, 0.0008, -0.0004, 0.0006, 0.0002, 0.004, -0.003]
            )
        },
        "distortion",
        {"rig", "toml", "easymocap", "panoptic"},
    ),
}


@pytest.mark.parametrize("fmt", sorted(OUT))
@pytest.mark.parametrize("feature", sorted(FEATURES))
def test_a_feature_is_kept_or_refused(tmp_path, feature, fmt):
    changes, refusal, keepers = FEATURES[feature]
    rig = _special_rig(**changes)
    target = tmp_path / OUT[fmt]
    if fmt in keepers:
        save_rig(rig, target, format=fmt)
        assert _same(rig, load_rig(target, format=fmt), extras=False)
    else:
        with pytest.raises(MvcapInputError, match=refusal):
            save_rig(rig, target, format=fmt)
        assert not target.exists() or fmt == "easymocap" and not (target / "intri.yml").exists()


def test_skew_is_refused_by_shelf_kept_by_qualisys(tmp_path):
    cams = [c.with_(K=c.K + np.array([[0, 0.5, 0], [0, 0, 0], [0, 0, 0]])) for c in example_rig(time_offsets=False)]
    rig = Rig(tuple(cams))
    with pytest.raises(MvcapInputError, match="skew"):
        save_rig(rig, tmp_path / "s.json", format="shelf")
    save_rig(rig, tmp_path / "q.qca.txt")
    assert _same(rig, load_rig(tmp_path / "q.qca.txt"), extras=False)


def test_rig_yaml_rodrigues_and_millimetres(tmp_path):
    cam = example_rig()[1]
    rvec = cv_rvec(cam.R)
    text = f"""units: mm
cameras:
  - name: "a"
    width: 1920
    height: 1080
    K: {cam.K.tolist()}
    dist: []
    rvec: {rvec.tolist()}
    t: {(cam.t * 1000).tolist()}
    time_offset: 0.5
    video: a.mp4
"""
    (tmp_path / "r.yaml").write_text(text)
    got = load_rig(tmp_path / "r.yaml")[0]
    np.testing.assert_allclose(got.R, cam.R, atol=1e-12)
    np.testing.assert_allclose(got.t, cam.t, atol=1e-12)
    assert (got.time_offset, got.video, got.dist.size) == (0.5, "a.mp4", 0)


def cv_rvec(R):
    import cv2

    return cv2.Rodrigues(np.asarray(R))[0].ravel()


# --- units ---------------------------------------------------------------------


def _toml_text(scale: float, metadata: str = "") -> str:
    from mvcap.calib.formats.anipose_toml import dumps

    rig = example_rig(time_offsets=False)
    text = dumps(Rig(tuple(c.with_(t=c.t * scale) for c in rig)))
    head, _, _ = text.partition("[metadata]")
    return head + metadata


def test_toml_units_rule(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(_toml_text(1.0))  # no [metadata]: metres
    assert _same(example_rig(), load_rig(p), extras=False)
    p.write_text(_toml_text(1000.0))  # mm without saying so: refused with the reason
    with pytest.raises(MvcapInputError, match=r"implausible.*units='mm'"):
        load_rig(p)
    assert _same(example_rig(), load_rig(p, units="mm"), extras=False)
    p.write_text(_toml_text(1000.0, "[metadata]\ncharuco_square_size = 39\n"))  # FreeMoCap
    rig = load_rig(p)
    assert _same(example_rig(), rig, extras=False) and "FreeMoCap" in rig.notes[0]
    p.write_text(_toml_text(100.0, '[metadata]\nunits = "cm"\n'))
    assert _same(example_rig(), load_rig(p), extras=False)


def test_rig_yaml_units_are_required_and_checked(tmp_path):
    text = (EXAMPLE_FILES["rig"]).read_text()
    p = tmp_path / "r.yaml"
    p.write_text(text.replace("units: m\n", ""))
    with pytest.raises(MvcapInputError, match="'units': missing"):
        load_rig(p)
    p.write_text(text.replace("units: m\n", "units: feet\n"))
    with pytest.raises(MvcapInputError, match="units"):
        load_rig(p)
    p.write_text(text)  # an explicit --units overrides the file's (a file in mm that says m), with a note
    rig_m, rig_mm = load_rig(p), load_rig(p, units="mm", checks=False)  # 7 mm across: refused by the checks
    assert np.allclose(rig_mm[0].t, rig_m[0].t / 1000) and any("read as mm" in n for n in rig_mm.notes)
    with pytest.raises(MvcapInputError, match="units"):
        load_rig(p, units="feet")


def test_panoptic_keeps_hd_cameras_and_converts_cm(tmp_path):
    doc = json.loads(EXAMPLE_FILES["panoptic"].read_text())
    vga = dict(doc["cameras"][0], name="01_01", type="vga", resolution=[640, 480])
    doc["cameras"].insert(1, vga)
    (tmp_path / "p.json").write_text(json.dumps(doc))
    rig = load_rig(tmp_path / "p.json")
    assert rig.names == ["cam01", "cam02", "cam03", "cam04"] and "dropped 1" in rig.notes[0]
    np.testing.assert_allclose(rig[0].t * 100, np.ravel(doc["cameras"][0]["t"]))


def test_shelf_voxelpose_layout_projects_like_voxelpose(tmp_path):
    """VoxelPose projects with R @ (X - T), T in mm, and its own radial/tangential formula."""
    doc = json.loads(EXAMPLE_FILES["shelf"].read_text())
    for c in doc.values():
        del c["width"], c["height"]
    (tmp_path / "s.json").write_text(json.dumps(doc))
    rig = load_rig(tmp_path / "s.json")
    assert "twice the principal point" in rig.notes[0]
    X = np.array([[0.3, -0.2, 1.1], [-0.5, 0.4, 0.2]]) * 1000  # mm
    for key, cam in zip(doc, rig):
        c = {k: np.array(v, dtype=float) for k, v in doc[key].items()}
        xc = c["R"] @ (X.T - c["T"])
        y = xc[:2] / xc[2]
        r2 = (y**2).sum(0)
        k, p = c["k"].ravel(), c["p"].ravel()
        radial = 1 + k[0] * r2 + k[1] * r2**2 + k[2] * r2**3
        tan = p[0] * y[1] + p[1] * y[0]
        y = y * (radial + 2 * tan) + np.outer([p[1], p[0]], r2)
        ref = np.stack([c["fx"] * y[0] + c["cx"], c["fy"] * y[1] + c["cy"]], -1)
        np.testing.assert_allclose(cam.project(X / 1000), ref, atol=1e-9)


# --- Qualisys specifics -----------------------------------------------------------


def test_qualisys_frame_and_units_on_a_real_layout(tmp_path):
    """One camera laid out as QTM exports it: the camera must look into the capture volume."""
    xml = """<?xml version="1.0"?><calibration><cameras>
<camera active="1" serial="26580" model="Miqus Video" viewrotation="0">
<fov_video left="0" top="0" right="1919" bottom="1087"/>
<transform x="1460.23" y="-1909.16" z="1896.51" r11="0.553638" r12="0.804672" r13="0.214448"
 r21="-0.434530" r22="0.059465" r23="0.898692" r31="0.710400" r32="-0.590734" r33="0.382576"/>
<intrinsic focallength="9.3" sensorMinU="0" sensorMaxU="122879" sensorMinV="0" sensorMaxV="69631"
 focalLengthU="107599.67" focalLengthV="107588.83" centerPointU="61327.3" centerPointV="34880.8" skew="0"
 radialDistortion1="-0.046" radialDistortion2="0.14" radialDistortion3="0.0" tangentalDistortion1="0.0006" tangentalDistortion2="0.0007"/>
</camera>
<camera active="1" serial="111" model="Miqus M3" viewrotation="0"><fov_video left="0" top="0" right="1" bottom="1"/></camera>
</cameras></calibration>"""
    (tmp_path / "q.qca.txt").write_text(xml)
    rig = load_rig(tmp_path / "q.qca.txt")
    assert rig.names == ["26580"] and "marker cameras" in rig.notes[0]
    cam = rig[0]
    assert cam.size == (1920, 1088)
    np.testing.assert_allclose(cam.center, [1.46023, -1.90916, 1.89651], atol=1e-5)  # R has 6 decimals
    to_origin = -cam.center / np.linalg.norm(cam.center)
    assert cam.view_direction @ to_origin > 0.9
    assert cam.project([0.0, 0.0, 0.0])[1] > 0  # in the image, right way up: z (up) projects above the origin
    assert cam.project([0.0, 0.0, 1.0])[1] < cam.project([0.0, 0.0, 0.0])[1]
    np.testing.assert_allclose(cam.K[0, 0], 107599.67 / 64)
    np.testing.assert_allclose(cam.dist, [-0.046, 0.14, 0.0006, 0.0007, 0.0])


@pytest.mark.parametrize("degrees", [90, 180, 270])
def test_qualisys_portrait_camera_sees_the_turned_image(tmp_path, degrees):
    rig = Rig((example_rig(time_offsets=False)[0],))
    save_rig(rig, tmp_path / "q.qca.txt")
    p = tmp_path / "q.qca.txt"
    p.write_text(p.read_text().replace('viewrotation="0"', f'viewrotation="{degrees}"'))
    turned = load_rig(p)[0]
    sensor = rig[0]
    W, H = sensor.size
    assert turned.size == ((H, W) if degrees != 180 else (W, H))
    R, t = look_at([3.5, 0, 1.8], [0.0, 0.0, 1.0])
    X = np.random.default_rng(1).uniform([-0.8, -0.8, 0.2], [0.8, 0.8, 2.0], (50, 3))
    u, v = sensor.project(X).T
    expect = {90: (H - 1 - v, u), 180: (W - 1 - u, H - 1 - v), 270: (v, W - 1 - u)}[degrees]
    np.testing.assert_allclose(turned.project(X), np.stack(expect, -1), atol=1e-9)
    np.testing.assert_allclose(turned.center, sensor.center, atol=1e-12)


def test_rotate_image_four_turns_is_identity():
    cam = example_rig()[2]
    c4 = rotate_image(rotate_image(rotate_image(rotate_image(cam, 1), 1), 1), 1)
    assert c4.allclose(cam, atol=1e-12)
    assert rotate_image(rotate_image(cam, 1), 3).allclose(cam, atol=1e-12)


# --- validation errors -----------------------------------------------------------


@pytest.mark.parametrize(
    "edit,pattern",
    [
        (
            lambda s: s.replace("K: [[1452.3", "K: [[-1452.3", 1),
            r"rig\.yaml: camera 'cam01' has K with focal lengths fx=-1452.3",
        ),
        (
            lambda s: s.replace("R: [[0.0, 1.0, 0.0]", "R: [[0.0, 1.2, 0.0]", 1),
            r"rig\.yaml: camera 'cam01' has R with det \+1\.20 \(expected \+1\)",
        ),
        (
            lambda s: re.sub(
                r"    R: .*\n", "    R: [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n", s, count=1
            ),
            r"rig\.yaml: camera 'cam01' has R that is not orthonormal",
        ),
        (
            lambda s: s.replace("R: [[0.0, 1.0, 0.0]", "R: [[0.0, -1.0, 0.0]", 1),
            r"camera 'cam01' has R with det -1\.00.*transposed or mirrored",
        ),
        (lambda s: s.replace('name: "cam02"', 'name: "cam01"', 1), r"rig\.yaml: duplicate camera name 'cam01'"),
        (lambda s: s.replace("    width: 1920\n", "", 1), r"rig\.yaml: camera 'cam01': field 'width': missing"),
        (
            lambda s: s.replace("    width: 1920\n", "    width: wide\n", 1),
            r"camera 'cam01': field 'width': expected a number, got the string 'wide'",
        ),
        (
            lambda s: s.replace("    width: 1920\n", "    width: 1920\n    colour: red\n", 1),
            r"camera 'cam01': unknown key 'colour'",
        ),
        (
            lambda s: s.replace("units: m\n", "units: m\nframerate: 30\n", 1),
            r"unknown key 'framerate' at the top level",
        ),
        (
            lambda s: s.replace(
                "dist: [-0.112, 0.0871, 0.00031, -0.00042, -0.0213]", "dist: [-0.112, 0.0871, 0.00031]", 1
            ),
            r"camera 'cam01' has 3 distortion coefficients",
        ),
        (lambda s: s.replace("t: [0.0, 0.97", "t: [0.97", 1), r"field 't': expected 3 numbers, got 2"),
        (lambda s: s[: len(s) // 3] + "\n  - [", r"rig\.yaml: not valid YAML"),
    ],
)
def test_rig_yaml_errors_name_file_camera_and_field(tmp_path, edit, pattern):
    p = tmp_path / "rig.yaml"
    p.write_text(edit(EXAMPLE_FILES["rig"].read_text()))
    with pytest.raises(MvcapInputError, match=pattern):
        load_rig(p)


def _replace_once(path, old: str, new: str) -> None:
    path.write_text(path.read_text().replace(old, new, 1))


def _drop_panoptic_field(path, camera: int, key: str) -> None:
    doc = json.loads(path.read_text())
    del doc["cameras"][camera][key]
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    "fmt,name,edit,pattern",
    [
        (
            "panoptic",
            "p.json",
            lambda p: _drop_panoptic_field(p, 2, "distCoef"),
            r"p\.json: camera 'cam03': field 'distCoef': missing",
        ),
        (
            "toml",
            "c.toml",
            lambda p: _replace_once(p, "rotation = [", 'rotation = ["x", '),
            r"camera 'cam01': field 'rotation': expected a number, got the string 'x'",
        ),
        ("easymocap", "em", lambda p: (p / "extri.yml").unlink(), r"extri\.yml: file not found"),
        (
            "qualisys",
            "q.qca.txt",
            lambda p: _replace_once(p, 'r11="0.0"', 'r11="zero"'),
            r"camera 'cam01': field 'transform.r11': expected a number, got 'zero'",
        ),
    ],
)
def test_other_formats_name_the_field(tmp_path, fmt, name, edit, pattern):
    copy = tmp_path / name  # the format's example, edited
    (shutil.copytree if EXAMPLE_FILES[fmt].is_dir() else shutil.copy)(EXAMPLE_FILES[fmt], copy)
    edit(copy)
    with pytest.raises(MvcapInputError, match=pattern):
        load_rig(copy)


def test_easymocap_rodrigues_and_matrix_must_agree(tmp_path):
    shutil.copytree(EXAMPLE_FILES["easymocap"], tmp_path / "em")
    p = tmp_path / "em" / "extri.yml"
    lines = p.read_text().splitlines()
    i = lines.index("Rot_cam02: !!opencv-matrix")
    lines[i] = "Rot_unused: !!opencv-matrix"  # Rot missing: R_ (Rodrigues) is enough
    p.write_text("\n".join(lines) + "\n")
    assert _same(example_rig(), load_rig(tmp_path / "em"), extras=False)
    j = lines.index("R_cam03: !!opencv-matrix")
    lines[j + 4] = "  data: [0.1, 0.2, 0.3]"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(MvcapInputError, match=r"R_cam03 \(Rodrigues\) and Rot_cam03 \(matrix\) disagree"):
        load_rig(tmp_path / "em")


def test_missing_and_unrecognised_files(tmp_path):
    with pytest.raises(MvcapInputError, match="file not found"):
        load_rig(tmp_path / "nope.yaml")
    (tmp_path / "x.bin").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(MvcapInputError, match="not a text file|NUL"):
        load_rig(tmp_path / "x.bin")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(MvcapInputError, match="cannot tell which calibration format"):
        load_rig(tmp_path / "x.txt")
    with pytest.raises(MvcapInputError, match="unknown calibration format"):
        load_rig(EXAMPLE_FILES["rig"], format="colmap")
    with pytest.raises(MvcapInputError, match="folder without intri.yml"):
        load_rig(tmp_path)


def test_camera_constructor_errors_are_prefixed_with_the_file(tmp_path):
    doc = json.loads(EXAMPLE_FILES["shelf"].read_text())
    doc["cam02"]["fy"] = 0
    (tmp_path / "s.json").write_text(json.dumps(doc))
    with pytest.raises(MvcapInputError, match=r"^.*s\.json: camera 'cam02' has K with focal lengths fx=1498.7, fy=0"):
        load_rig(tmp_path / "s.json")


def test_the_format_table_names_each_module_by_its_own_name():
    from mvcap.calib.formats import FORMAT_NAMES, FORMATS

    assert tuple(FORMATS) == FORMAT_NAMES
    assert all(mod.NAME == name for name, mod in FORMATS.items())
