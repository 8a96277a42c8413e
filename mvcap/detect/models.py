"""The bundled detector's model files: where they live, how they are fetched and checked.

BlazePose (Google MediaPipe, Apache-2.0) ships its person detector and its
"full" landmark model inside the PyPI wheel ``mediapipe==0.10.21``. mvcap does
not depend on mediapipe: ``mvcap models fetch`` downloads that wheel with pip
(no dependencies, any platform: the model files are the same in every wheel),
extracts the two ``.tflite`` files into the cache, checks their sha256 and
records the licence beside them. ``mvcap models import FILE`` does the same from
a wheel or the ``.tflite`` files (offline machines).

Cache: ``$MVCAP_HOME`` if set, else ``$XDG_CACHE_HOME/mvcap``, else
``~/.cache/mvcap``; the models go to ``CACHE/models/blazepose/``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text

MEDIAPIPE_VERSION = "0.10.21"
LICENSE_NAME = "Apache-2.0"
LICENSE_URL = "https://www.apache.org/licenses/LICENSE-2.0"
SOURCE_URL = "https://github.com/google-ai-edge/mediapipe"


@dataclass(frozen=True)
class ModelFile:
    name: str  # file name in the cache
    wheel_path: str  # member inside the mediapipe wheel
    sha256: str
    role: str


MODELS: tuple[ModelFile, ...] = (
    ModelFile(
        "pose_detection.tflite",
        "mediapipe/modules/pose_detection/pose_detection.tflite",
        "9ba9dd3d42efaaba86b4ff0122b06f29c4122e756b329d89dca1e297fd8f866c",
        "BlazePose person detector (224x224)",
    ),
    ModelFile(
        "pose_landmark_full.tflite",
        "mediapipe/modules/pose_landmark/pose_landmark_full.tflite",
        "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f",
        "BlazePose full landmark model (256x256, 33 keypoints)",
    ),
)
_BY_SHA = {m.sha256: m for m in MODELS}

Log = Callable[[str], None]


def cache_root() -> Path:
    """mvcap's cache folder: $MVCAP_HOME, else $XDG_CACHE_HOME/mvcap, else ~/.cache/mvcap."""
    home = os.environ.get("MVCAP_HOME")
    if home:
        return Path(home).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "mvcap"


def model_dir() -> Path:
    return cache_root() / "models" / "blazepose"


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def status() -> list[dict]:
    """One row per model file: name, role, path, installed, ok (sha256 matches), sha256."""
    rows = []
    for m in MODELS:
        p = model_dir() / m.name
        have = p.is_file()
        digest = sha256_of(p) if have else None
        rows.append(
            {
                "name": m.name,
                "role": m.role,
                "path": str(p),
                "installed": have,
                "ok": digest == m.sha256,
                "sha256": digest,
                "expected_sha256": m.sha256,
            }
        )
    return rows


def installed_paths() -> dict[str, Path] | None:
    """{file name: path} when every model file is present with the right sha256, else None."""
    rows = status()
    if all(r["ok"] for r in rows):
        return {r["name"]: Path(r["path"]) for r in rows}
    return None


def _write_provenance(source: str, license_text: str | None) -> None:
    d = model_dir()
    if license_text is None:
        license_text = (
            "The BlazePose model files in this folder are part of Google MediaPipe\n"
            f"(mediapipe=={MEDIAPIPE_VERSION}, {SOURCE_URL}) and are licensed under the\n"
            f"Apache License, Version 2.0: {LICENSE_URL}\n"
        )
    atomic_write_text(d / "LICENSE", license_text)
    atomic_write_json(
        d / "PROVENANCE.json",
        {
            "models": [{"file": m.name, "from": m.wheel_path, "sha256": m.sha256, "role": m.role} for m in MODELS],
            "package": f"mediapipe=={MEDIAPIPE_VERSION}",
            "license": LICENSE_NAME,
            "license_url": LICENSE_URL,
            "source": SOURCE_URL,
            "imported_from": source,
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        },
    )


def _install_bytes(m: ModelFile, data: bytes, origin: str) -> Path:
    digest = hashlib.sha256(data).hexdigest()
    if digest != m.sha256:
        raise MvcapInputError(
            f"{origin}: {m.name} has sha256 {digest} (expected {m.sha256}); the file is corrupt or from another mediapipe version (need {MEDIAPIPE_VERSION})"
        )
    path = model_dir() / m.name
    atomic_write_bytes(path, data)
    return path


def import_wheel(wheel: str | Path, log: Log = lambda s: None) -> dict[str, Path]:
    """Extract and check both model files (and the licence) from a mediapipe wheel."""
    wheel = Path(wheel)
    try:
        zf = zipfile.ZipFile(wheel)
    except (OSError, zipfile.BadZipFile) as e:
        raise MvcapInputError(
            f"{wheel}: not a readable wheel/zip ({e}); expected mediapipe-{MEDIAPIPE_VERSION}-*.whl"
        ) from None
    with zf:
        names = set(zf.namelist())
        missing = [m.wheel_path for m in MODELS if m.wheel_path not in names]
        if missing:
            raise MvcapInputError(
                f"{wheel}: does not contain {', '.join(missing)}; expected the mediapipe=={MEDIAPIPE_VERSION} wheel"
            )
        out = {}
        for m in MODELS:
            out[m.name] = _install_bytes(m, zf.read(m.wheel_path), str(wheel))
            log(f"installed {m.name} ({m.role}) -> {out[m.name]}")
        lic = next((n for n in names if n.endswith(".dist-info/LICENSE")), None)
        license_text = zf.read(lic).decode("utf-8", "replace") if lic else None
    _write_provenance(str(wheel), license_text)
    return out


def import_files(paths: list[str | Path], log: Log = lambda s: None) -> dict[str, Path]:
    """Install model files from wheels, .tflite files or folders holding them (by sha256)."""
    out: dict[str, Path] = {}
    sources: list[str] = []
    for raw in paths:
        p = Path(raw)
        if not p.exists():
            raise MvcapInputError(
                f"{p}: no such file or folder (expected a mediapipe wheel or the .tflite model files)"
            )
        if p.is_dir():
            files = sorted(p.rglob("*.tflite")) + sorted(p.glob("*.whl"))
            if not files:
                raise MvcapInputError(f"{p}: no .tflite or .whl files found inside")
            out.update(import_files(files, log))
            continue
        if p.suffix in (".whl", ".zip"):
            out.update(import_wheel(p, log))
            sources.append(str(p))
            continue
        data = p.read_bytes()
        m = _BY_SHA.get(hashlib.sha256(data).hexdigest())
        if m is None:
            if p.name in {mm.name for mm in MODELS}:
                raise MvcapInputError(
                    f"{p}: sha256 does not match the mediapipe=={MEDIAPIPE_VERSION} {p.name}; use the file from that wheel"
                )
            raise MvcapInputError(
                f"{p}: not one of the BlazePose model files ({', '.join(mm.name for mm in MODELS)}) from mediapipe=={MEDIAPIPE_VERSION}"
            )
        out[m.name] = _install_bytes(m, data, str(p))
        sources.append(str(p))
        log(f"installed {m.name} ({m.role}) -> {out[m.name]}")
    loose = [s for s in sources if not s.endswith((".whl", ".zip"))]
    if loose:
        lic = model_dir() / "LICENSE"
        _write_provenance(", ".join(loose), lic.read_text() if lic.exists() else None)
    return out


def _pip_download(dest: Path, extra: list[str]) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "download",
        "--no-deps",
        f"mediapipe=={MEDIAPIPE_VERSION}",
        "--only-binary=:all:",
        "-d",
        str(dest),
        *extra,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


def fetch(log: Log = lambda s: None) -> dict[str, Path]:
    """Download the mediapipe wheel with pip into a temporary folder and import it."""
    with tempfile.TemporaryDirectory(prefix="mvcap-models-") as tmp:
        dest = Path(tmp)
        log(f"downloading mediapipe=={MEDIAPIPE_VERSION} (wheel only, ~35 MB) with pip to extract the BlazePose models")
        r = _pip_download(dest, [])
        if r.returncode != 0 or not list(dest.glob("*.whl")):
            # No wheel for this interpreter/platform: the models are the same in every wheel.
            r = _pip_download(
                dest,
                [
                    "--platform",
                    "manylinux_2_28_x86_64",
                    "--python-version",
                    "311",
                    "--implementation",
                    "cp",
                    "--abi",
                    "cp311",
                ],
            )
        wheels = list(dest.glob("*.whl"))
        if r.returncode != 0 or not wheels:
            tail = (r.stderr or r.stdout or "").strip().splitlines()[-3:]
            raise MvcapInputError(
                f"could not download mediapipe=={MEDIAPIPE_VERSION} with pip ({' / '.join(tail) or 'no wheel'}); "
                "on a machine without network, copy the wheel (pip download --no-deps mediapipe==0.10.21) or the two "
                f".tflite files here and run 'mvcap models import FILE'"
            )
        out = import_wheel(wheels[0], log)
    return out


def ensure_models(log: Log = lambda s: None) -> dict[str, Path]:
    """The model paths, fetching them first (and saying so) when they are missing."""
    paths = installed_paths()
    if paths is not None:
        return paths
    bad = [r["name"] for r in status() if r["installed"] and not r["ok"]]
    why = f"{', '.join(bad)} failed the sha256 check" if bad else "not installed yet"
    log(f"BlazePose models {why} in {model_dir()}; fetching them once (mvcap models fetch)")
    fetch(log)
    paths = installed_paths()
    if paths is None:  # pragma: no cover - fetch checks every file
        raise MvcapInputError(f"{model_dir()}: model files still missing after fetch")
    return paths


def provenance() -> dict | None:
    p = model_dir() / "PROVENANCE.json"
    return json.loads(p.read_text()) if p.exists() else None
