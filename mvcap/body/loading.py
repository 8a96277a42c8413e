"""Finding and reading body model files.

:func:`load_body_model` resolves, in order: the ``path`` argument (the CLI's
``--body-model``), the ``MVCAP_BODY_MODEL`` environment variable, then the
embedded default model (built from Anny, see ``mvcap/body/assets/README.md``).

Accepted files: official SMPL ``.pkl`` (SMPL_NEUTRAL / SMPL_MALE / SMPL_FEMALE,
read with the restricted unpickler of :mod:`mvcap.body.safe_pickle`), or an
``.npz`` with the same keys. A folder is searched for SMPL_NEUTRAL.pkl/.npz.
Required keys: v_template, shapedirs, posedirs, J_regressor, weights,
kintree_table, f. Every problem raises MvcapInputError naming file and key.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np

from mvcap.body import safe_pickle
from mvcap.body.data import BodyModelData, sha256_of
from mvcap.body.regressors import SMPL_VERTEX_COUNT, LandmarkTable, smpl_topology_landmarks
from mvcap.errors import MvcapInputError

ENV_VAR = "MVCAP_BODY_MODEL"
ASSET_DIR = Path(__file__).resolve().parent / "assets"
DEFAULT_MODEL_FILE = ASSET_DIR / "anny_smpl_neutral.npz"
REQUIRED_KEYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f")
_LANDMARK_KEYS = (
    "landmark_names",
    "landmark_vertex_row",
    "landmark_vertex_index",
    "landmark_vertex_weight",
    "landmark_joint_weights",
)


def resolve_body_model_path(path: str | os.PathLike | None = None) -> Path:
    """The model file to use: ``path``, else $MVCAP_BODY_MODEL, else the embedded default."""
    origin = ""
    if path is None or str(path) == "":
        path = os.environ.get(ENV_VAR, "")
        if not path:
            return DEFAULT_MODEL_FILE
        origin = f" (from ${ENV_VAR})"
    p = Path(path).expanduser()
    if p.is_dir():
        for name in ("SMPL_NEUTRAL.pkl", "SMPL_NEUTRAL.npz", "smpl_neutral.pkl", "smpl_neutral.npz"):
            if (p / name).is_file():
                return p / name
        found = sorted(x.name for x in p.iterdir() if x.suffix in (".pkl", ".npz"))
        raise MvcapInputError(
            f"{p}{origin}: folder has no SMPL_NEUTRAL.pkl or .npz (found: {', '.join(found) or 'no .pkl/.npz files'}); pass the file itself"
        )
    if not p.exists():
        raise MvcapInputError(
            f"{p}{origin}: body model file not found (use --body-model PATH or ${ENV_VAR}, or leave both unset for the embedded default)"
        )
    return p


def load_body_model(path: str | os.PathLike | None = None) -> BodyModelData:
    """Read a SMPL-format body model (see the module docstring for the search order)."""
    p = resolve_body_model_path(path)
    if p == DEFAULT_MODEL_FILE and not p.is_file():
        raise MvcapInputError(
            f"{p}: the embedded default body model is missing (reinstall mvcap, or rebuild it with scripts/build_default_body.py)"
        )
    suffix = p.suffix.lower()
    if suffix == ".pkl":
        raw = safe_pickle.load_pickle(p)
        if not isinstance(raw, dict):
            raise MvcapInputError(f"{p}: expected a pickled dict of model arrays, got {type(raw).__name__}")
    elif suffix == ".npz":
        raw = read_npz(p)
    else:
        raise MvcapInputError(f"{p}: unsupported body model format '{p.suffix}' (expected a SMPL .pkl or .npz)")
    return model_data_from_arrays(
        raw, str(p), sha256_of(p), default_name="mvcap default (Anny)" if p == DEFAULT_MODEL_FILE else p.stem
    )


def read_npz(path: Path) -> dict:
    """Read an .npz without ever running pickle code: object arrays go through the restricted unpickler."""
    out: dict = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                data = zf.read(info)
                fh = io.BytesIO(data)
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    _, _, dtype = np.lib.format.read_array_header_1_0(fh)
                else:
                    _, _, dtype = np.lib.format.read_array_header_2_0(fh)
                if dtype.hasobject:
                    out[key] = safe_pickle.to_plain(safe_pickle.loads(fh.read(), f"{path} [{key}]"), str(path), key)
                else:
                    fh.seek(0)
                    out[key] = np.lib.format.read_array(fh, allow_pickle=False)
    except MvcapInputError:
        raise
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise MvcapInputError(f"{path}: not a readable .npz file ({type(e).__name__}: {e})") from None
    return out


def _get(raw: dict, key: str, source: str, ndim: int) -> np.ndarray:
    if key not in raw:
        raise MvcapInputError(
            f"{source}: missing key '{key}' (a SMPL-format model needs {', '.join(REQUIRED_KEYS)}; found: {', '.join(sorted(map(str, raw)))})"
        )
    try:
        a = np.asarray(raw[key])
        if a.dtype.kind not in "biuf":
            raise TypeError(f"dtype {a.dtype}")
    except (TypeError, ValueError) as e:
        raise MvcapInputError(f"{source}: key '{key}' is not a numeric array ({e})") from None
    if a.ndim != ndim:
        raise MvcapInputError(f"{source}: key '{key}' has shape {a.shape}, expected {ndim} dimensions")
    return a


def model_data_from_arrays(raw: dict, source: str, sha256: str = "", default_name: str = "") -> BodyModelData:
    """Validate SMPL-format arrays (as read from a file) and build :class:`BodyModelData`."""
    v = _get(raw, "v_template", source, 2).astype(np.float64)
    V = v.shape[0]
    if v.shape[1] != 3 or V < 4:
        raise MvcapInputError(f"{source}: key 'v_template' has shape {v.shape}, expected (V, 3)")
    kt = _get(raw, "kintree_table", source, 2)
    if kt.shape[0] != 2:
        raise MvcapInputError(f"{source}: key 'kintree_table' has shape {kt.shape}, expected (2, J)")
    parents = kt[0].astype(np.int64)
    parents[0] = -1
    parents = np.where(parents >= kt.shape[1], -1, parents)
    J = len(parents)
    if any(p >= j or (p < 0 and j) for j, p in enumerate(parents)):
        raise MvcapInputError(
            f"{source}: key 'kintree_table' is not a tree with parents before children: {parents.tolist()}"
        )
    sd = _get(raw, "shapedirs", source, 3).astype(np.float64)
    if sd.shape[:2] != (V, 3):
        raise MvcapInputError(f"{source}: key 'shapedirs' has shape {sd.shape}, expected ({V}, 3, n)")
    pd = _get(raw, "posedirs", source, 3)
    if pd.shape[:2] != (V, 3) or pd.shape[2] not in (0, 9 * (J - 1)):
        raise MvcapInputError(f"{source}: key 'posedirs' has shape {pd.shape}, expected ({V}, 3, {9 * (J - 1)})")
    posedirs = pd.astype(np.float64) if pd.shape[2] and np.any(pd != 0) else None
    jr = _get(raw, "J_regressor", source, 2).astype(np.float64)
    if jr.shape != (J, V):
        raise MvcapInputError(f"{source}: key 'J_regressor' has shape {jr.shape}, expected ({J}, {V})")
    w = _get(raw, "weights", source, 2).astype(np.float64)
    if w.shape != (V, J):
        raise MvcapInputError(f"{source}: key 'weights' has shape {w.shape}, expected ({V}, {J})")
    f = _get(raw, "f", source, 2)
    if f.shape[1] != 3 or f.size == 0 or f.min() < 0 or f.max() >= V:
        raise MvcapInputError(f"{source}: key 'f' must be (F, 3) vertex indices in [0, {V}), got shape {f.shape}")
    for name, a in (("v_template", v), ("shapedirs", sd), ("J_regressor", jr), ("weights", w)):
        if not np.all(np.isfinite(a)):
            raise MvcapInputError(f"{source}: key '{name}' holds NaN or infinite values")
    landmarks = _landmarks(raw, source, V, J)
    if landmarks is None and V == SMPL_VERTEX_COUNT and J == 24:
        landmarks = smpl_topology_landmarks(J)
    return BodyModelData(
        name=str(raw.get("model_name", default_name or Path(source).stem)),
        v_template=v,
        shapedirs=sd,
        posedirs=posedirs,
        J_regressor=jr,
        weights=w,
        parents=tuple(int(p) for p in parents),
        faces=f.astype(np.int64),
        gender=_gender(raw, source),
        sha256=sha256,
        source=source,
        landmarks=landmarks,
    )


def _gender(raw: dict, source: str) -> str:
    g = raw.get("gender")
    if g is not None:
        g = str(np.asarray(g).item() if np.ndim(g) == 0 else g).lower()
        if g in ("neutral", "male", "female"):
            return g
    stem = Path(source).stem.lower()
    if "female" in stem or stem.endswith("_f") or "_f_" in stem:
        return "female"
    if "male" in stem or stem.endswith("_m") or "_m_" in stem:
        return "male"
    return "neutral"


def _landmarks(raw: dict, source: str, V: int, J: int) -> LandmarkTable | None:
    present = [k for k in _LANDMARK_KEYS if k in raw]
    if not present:
        return None
    if len(present) != len(_LANDMARK_KEYS):
        missing = sorted(set(_LANDMARK_KEYS) - set(present))
        raise MvcapInputError(f"{source}: landmark keys incomplete, missing '{missing[0]}'")
    idx = np.asarray(raw["landmark_vertex_index"], np.int64)
    if len(idx) and (idx.min() < 0 or idx.max() >= V):
        raise MvcapInputError(f"{source}: key 'landmark_vertex_index' out of range [0, {V})")
    jw = np.asarray(raw["landmark_joint_weights"], np.float64)
    names = tuple(str(n) for n in np.asarray(raw["landmark_names"]).tolist())
    if jw.shape != (len(names), J):
        raise MvcapInputError(
            f"{source}: key 'landmark_joint_weights' has shape {jw.shape}, expected ({len(names)}, {J})"
        )
    return LandmarkTable(
        names,
        np.asarray(raw["landmark_vertex_row"], np.int64),
        idx,
        np.asarray(raw["landmark_vertex_weight"], np.float64),
        jw,
    )


def landmark_arrays(table: LandmarkTable) -> dict[str, np.ndarray]:
    """The .npz keys that store ``table`` (inverse of what the loader reads)."""
    return {
        "landmark_names": np.asarray(table.names),
        "landmark_vertex_row": table.vertex_row.astype(np.int32),
        "landmark_vertex_index": table.vertex_index.astype(np.int32),
        "landmark_vertex_weight": table.vertex_weight.astype(np.float32),
        "landmark_joint_weights": table.joint_weights.astype(np.float32),
    }
