"""EasyMocap's intri.yml + extri.yml pair (OpenCV FileStorage YAML).

Layout (as easymocap/mytools/camera_utils.py reads and writes it)::

    intri.yml                          extri.yml
    %YAML:1.0                          %YAML:1.0
    ---                                ---
    names: ["01", "02"]                names: ["01", "02"]
    K_01: !!opencv-matrix (3x3)        R_01: !!opencv-matrix (3x1 Rodrigues)
    dist_01: !!opencv-matrix (1xn)     Rot_01: !!opencv-matrix (3x3)
    H_01: 1080                         T_01: !!opencv-matrix (3x1, metres)
    W_01: 1920

World->camera ``x = R X + T``, T in metres (EasyMocap requires metres). ``dist``
may also be called ``D_x``. When both ``R_x`` and ``Rot_x`` are present, ``R_x``
is used (as EasyMocap does) and the two must agree. When ``H_x``/``W_x`` are
missing the image size is taken as twice the principal point and a note says so.
The pair is loaded from either file or from the folder that holds them; a single
file holding both the intrinsic and extrinsic keys is accepted too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.calib.formats._common import (
    Where,
    check_spread,
    check_writable,
    dropped_notes,
    fnum,
    integer,
    make_camera,
    make_rig,
    numbers,
    read_mapping,
    scale_for,
    type_name,
)
from mvcap.calib.formats._yaml import OpenCVMatrix, load_yaml
from mvcap.errors import MvcapInputError
from mvcap.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np

NAME = "easymocap"
TITLE = "EasyMocap intri.yml + extri.yml"
EXTENSIONS = (".yml",)


def sniff(text: str) -> bool:
    s = text.lstrip()
    return s.startswith("%YAML:") or "!!opencv-matrix" in s


def pair_paths(path: Path) -> tuple[Path, Path]:
    """(intri, extri) for a folder, either file of the pair, or one combined file."""
    p = Path(path)
    if p.is_dir():
        return p / "intri.yml", p / "extri.yml"
    name = p.name
    if "intri" in name:
        return p, p.with_name(name.replace("intri", "extri"))
    if "extri" in name:
        return p.with_name(name.replace("extri", "intri")), p
    return p, p


def _load(path: Path) -> dict:
    where = Where(path)
    if not path.exists():
        raise where.error("file not found (EasyMocap calibrations are an intri.yml + extri.yml pair in one folder)")
    return read_mapping(path, load_yaml, "OpenCV FileStorage keys (names, K_x, ...)")[1]


def _names(doc: dict, where: Where) -> list[str]:
    if "names" not in doc:
        raise where.error("missing (expected the list of camera names)", "names")
    raw = doc["names"]
    if not isinstance(raw, list) or not raw:
        raise where.error(f"expected a non-empty list of camera names, got {type_name(raw)}", "names")
    out = []
    for n in raw:
        if isinstance(n, bool) or not isinstance(n, (str, int)) or (isinstance(n, str) and not n.strip()):
            raise where.error(f"expected camera names (strings), got {type_name(n)}", "names")
        out.append(str(n).strip())
    return out


def _mat(doc: dict, key: str, where: Where, expected: str, shape=None, sizes=None, required: bool = True):
    if key not in doc:
        if required:
            raise where.error(f"missing (expected {expected})", key)
        return None
    v = doc[key]
    if isinstance(v, OpenCVMatrix):
        a = v.to_array(where, key)
    elif isinstance(v, list):
        a = numbers(v, where, key)
    else:
        raise where.error(f"expected {expected} (an !!opencv-matrix), got {type_name(v)}", key)
    if shape is not None:
        if a.size != int(np.prod(shape)):
            raise where.error(f"expected {expected}, got {a.size} values", key)
        return a.reshape(shape)
    a = a.reshape(-1)
    if sizes is not None and a.size not in sizes:
        raise where.error(f"expected {expected}, got {a.size} values", key)
    return a


def read(path: Path, units: str | None = None) -> Rig:
    intri_p, extri_p = pair_paths(path)
    intri = _load(intri_p)
    extri = intri if extri_p == intri_p else _load(extri_p)
    if extri is intri and not any(str(k).startswith(("T_", "R_", "Rot_")) for k in intri):
        raise Where(path).error(
            "has intrinsics but no extrinsics (R_x, T_x); expected intri.yml and extri.yml in one folder"
        )
    wi, we = Where(intri_p), Where(extri_p)
    scale, u = scale_for(units, Where(path), "m")
    names = _names(intri, wi)
    cameras, notes, guessed = [], [], []
    for n in names:
        ci, ce = wi.cam(n), we.cam(n)
        K = _mat(intri, f"K_{n}", ci, "a 3x3 intrinsic matrix", shape=(3, 3))
        dkey = f"dist_{n}" if f"dist_{n}" in intri or f"D_{n}" not in intri else f"D_{n}"
        dist = _mat(
            intri, dkey, ci, "1xN OpenCV distortion coefficients (N = 0, 4, 5, 8, 12 or 14)", sizes=(0, 4, 5, 8, 12, 14)
        )
        size = []
        for key in (f"W_{n}", f"H_{n}"):
            v = intri.get(key)
            size.append(integer(v, ci, key) if v is not None else -1)
        if size[0] <= 0 or size[1] <= 0:
            size = [int(round(2 * K[0, 2])), int(round(2 * K[1, 2]))]
            guessed.append(n)
        rvec = _mat(extri, f"R_{n}", ce, "a 3x1 Rodrigues vector", shape=(3,), required=False)
        rot = _mat(extri, f"Rot_{n}", ce, "a 3x3 rotation matrix", shape=(3, 3), required=False)
        if rvec is None and rot is None:
            raise ce.error(f"missing R_{n} (Rodrigues vector) and Rot_{n} (3x3 matrix); expected at least one")
        R = axis_angle_to_matrix_np(rvec) if rvec is not None else rot
        if rvec is not None and rot is not None and np.abs(R - rot).max() > 1e-4:
            raise ce.error(
                f"R_{n} (Rodrigues) and Rot_{n} (matrix) disagree by {np.abs(R - rot).max():.3g}; expected the same rotation"
            )
        T = _mat(extri, f"T_{n}", ce, "a 3x1 translation in metres", shape=(3,))
        cameras.append(make_camera(wi, name=n, size=tuple(size), K=K, dist=dist, R=R, t=T * scale))
    if extri is not intri:
        missing = [n for n in _names(extri, we) if n not in names]
        if missing:
            notes.append(f"{extri_p.name} lists cameras {missing} that {intri_p.name} lacks; they were ignored")
    if guessed:
        notes.append(
            f"no H_x/W_x for {guessed}: image size taken as twice the principal point; check it against the videos"
        )
    if units is None:
        check_spread([c.center for c in cameras], Where(path), u, "EasyMocap files are in metres")
    return make_rig(Where(path), cameras, NAME, notes)


def _matrix_block(key: str, a: np.ndarray) -> list[str]:
    a = np.atleast_2d(a)
    return [
        f"{key}: !!opencv-matrix",
        f"  rows: {a.shape[0]}",
        f"  cols: {a.shape[1]}",
        "  dt: d",
        "  data: [" + ", ".join(fnum(v) for v in a.reshape(-1)) + "]",
    ]


def dumps(rig: Rig) -> tuple[str, str]:
    head = ["%YAML:1.0", "---", "names:"] + [f'  - "{c.name}"' for c in rig]
    intri, extri = list(head), list(head)
    for c in rig:
        intri += _matrix_block(f"K_{c.name}", c.K)
        intri += (
            _matrix_block(f"dist_{c.name}", c.dist.reshape(1, -1))
            if c.dist.size
            else [
                f"dist_{c.name}: !!opencv-matrix",
                "  rows: 1",
                "  cols: 5",
                "  dt: d",
                "  data: [0.0, 0.0, 0.0, 0.0, 0.0]",
            ]
        )
        intri += [f"H_{c.name}: {c.height}", f"W_{c.name}: {c.width}"]
        extri += _matrix_block(f"R_{c.name}", matrix_to_axis_angle_np(c.R).reshape(3, 1))
        extri += _matrix_block(f"Rot_{c.name}", c.R)
        extri += _matrix_block(f"T_{c.name}", c.t.reshape(3, 1))
    return "\n".join(intri) + "\n", "\n".join(extri) + "\n"


def write(rig: Rig, path: Path) -> list[str]:
    """Write intri.yml and extri.yml into the folder ``path`` (or beside ``path``
    when it names intri.yml/extri.yml). Both are finished before either is renamed."""
    from mvcap.io.atomic import atomic_path

    check_writable(rig, "EasyMocap intri.yml", fisheye=False)
    for c in rig:
        if not c.name.replace("_", "").replace("-", "").isalnum():
            raise MvcapInputError(
                f"EasyMocap keys are built from camera names; camera '{c.name}' has characters that cannot be used (letters, digits, _ and - only)"
            )
    p = Path(path)
    folder = p.parent if p.name in ("intri.yml", "extri.yml") else p
    if folder.exists() and not folder.is_dir():
        raise MvcapInputError(
            f"{folder}: exists and is not a folder (EasyMocap output is a folder with intri.yml and extri.yml)"
        )
    folder.mkdir(parents=True, exist_ok=True)
    intri_text, extri_text = dumps(rig)
    with atomic_path(folder / "intri.yml") as ti, atomic_path(folder / "extri.yml") as te:
        ti.write_text(intri_text, encoding="utf-8")
        te.write_text(extri_text, encoding="utf-8")
    return dropped_notes(rig, "EasyMocap")
