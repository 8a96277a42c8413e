"""Malformed calibration files of every format end in a clean MvcapInputError, never another exception."""

from __future__ import annotations

import json
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calib_fixtures import EXAMPLE_FILES
from mvcap.calib.camera import Rig
from mvcap.calib.formats import FORMATS
from mvcap.calib.io import load_rig
from mvcap.errors import MvcapInputError

FMTS = sorted(EXAMPLE_FILES)
SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)

JUNK = [
    None,
    True,
    False,
    "",
    "abc",
    "1e-5",
    -1,
    0,
    3,
    1e308,
    -1e308,
    10**400,
    [],
    {},
    [[1, 2], [3]],
    [None] * 9,
    ["x"] * 3,
    {"a": 1},
    0.5,
]
JUNK_TEXT = [
    '"x"',
    "[]",
    "true",
    "-1",
    "0",
    "1e400",
    "nan",
    "[[1, 2], [3]]",
    "{a = 1}",
    "'",
    "[",
    "!!opencv-matrix",
    "{rows: 3}",
    "null",
    "~",
    "- 1",
    ": :",
]


def _check(path: Path, fmt: str) -> None:
    """Every way of loading ``path`` gives a Rig or an MvcapInputError naming the file."""
    for load in (lambda: FORMATS[fmt].read(path), lambda: load_rig(path), lambda: load_rig(path, format=fmt)):
        try:
            rig = load()
        except MvcapInputError as e:
            msg = str(e)
            assert msg and (path.name in msg or str(path) in msg), msg
        else:
            assert isinstance(rig, Rig)


def _write(dirpath: Path, fmt: str, text: str | bytes, which: str = "intri.yml") -> Path:
    """Write the example (with one part replaced) into ``dirpath``; returns what to load."""
    src = EXAMPLE_FILES[fmt]
    if src.is_dir():
        target = dirpath / "em"
        shutil.copytree(src, target)
        f = target / which
    else:
        target = f = dirpath / src.name
    if isinstance(text, bytes):
        f.write_bytes(text)
    else:
        f.write_text(text, encoding="utf-8")
    return target


def _example_text(fmt: str, which: str = "intri.yml") -> str:
    src = EXAMPLE_FILES[fmt]
    return (src / which if src.is_dir() else src).read_text()


@SETTINGS
@given(data=st.binary(max_size=600), fmt=st.sampled_from(FMTS))
def test_random_bytes(data, fmt):
    with tempfile.TemporaryDirectory() as d:
        _check(_write(Path(d), fmt, data), fmt)


@SETTINGS
@given(fmt=st.sampled_from(FMTS), cut=st.floats(0, 1), which=st.sampled_from(["intri.yml", "extri.yml"]))
def test_truncated_files(fmt, cut, which):
    text = _example_text(fmt, which)
    with tempfile.TemporaryDirectory() as d:
        _check(_write(Path(d), fmt, text[: int(cut * len(text))], which), fmt)


def _paths(obj, prefix=()):
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, prefix + (i,))
    return out


def _mutate(obj, path, value, delete: bool):
    parent = obj
    for k in path[:-1]:
        parent = parent[k]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value


@settings(max_examples=50, deadline=None, derandomize=True)
@given(fmt=st.sampled_from(["rig", "panoptic", "shelf"]), data=st.data())
def test_fields_deleted_or_given_wrong_types_structured(fmt, data):
    text = _example_text(fmt)
    obj = yaml.safe_load(text) if fmt == "rig" else json.loads(text)
    paths = _paths(obj)
    for _ in range(data.draw(st.integers(1, 3))):
        paths = _paths(obj)
        if not paths:
            break
        path = paths[data.draw(st.integers(0, len(paths) - 1))]
        _mutate(obj, path, data.draw(st.sampled_from(JUNK)), data.draw(st.booleans()))
    out = yaml.safe_dump(obj) if fmt == "rig" else json.dumps(obj)
    with tempfile.TemporaryDirectory() as d:
        _check(_write(Path(d), fmt, out), fmt)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    fmt=st.sampled_from(["easymocap", "toml", "rig"]), which=st.sampled_from(["intri.yml", "extri.yml"]), data=st.data()
)
def test_lines_deleted_or_values_replaced_text(fmt, which, data):
    lines = _example_text(fmt, which).splitlines()
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(lines) - 1))
        if data.draw(st.booleans()):
            del lines[i]
        else:
            sep = "=" if fmt == "toml" else ":"
            key = lines[i].split(sep)[0] if sep in lines[i] else lines[i]
            lines[i] = f"{key}{sep} {data.draw(st.sampled_from(JUNK_TEXT))}"
        if not lines:
            break
    with tempfile.TemporaryDirectory() as d:
        _check(_write(Path(d), fmt, "\n".join(lines) + "\n", which), fmt)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(data=st.data())
def test_qualisys_attributes_deleted_or_replaced(data):
    root = ET.fromstring(_example_text("qualisys"))
    elements = [e for e in root.iter()]
    for _ in range(data.draw(st.integers(1, 3))):
        el = elements[data.draw(st.integers(0, len(elements) - 1))]
        if el.attrib and data.draw(st.booleans()):
            key = data.draw(st.sampled_from(sorted(el.attrib)))
            if data.draw(st.booleans()):
                del el.attrib[key]
            else:
                el.attrib[key] = data.draw(
                    st.sampled_from(["", "abc", "nan", "inf", "-1", "0", "1e400", "90", "45", " "])
                )
        else:
            for parent in root.iter():
                if el in list(parent):
                    parent.remove(el)
                    break
        elements = [e for e in root.iter()]
    with tempfile.TemporaryDirectory() as d:
        _check(_write(Path(d), "qualisys", ET.tostring(root, encoding="unicode")), "qualisys")
