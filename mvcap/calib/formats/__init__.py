"""One reader (and writer) per calibration format.

Each module has ``NAME``, ``TITLE``, ``EXTENSIONS``, ``sniff(text) -> bool``,
``read(path, units=None) -> Rig`` and ``write(rig, path) -> list[str]`` (notes
about what the format could not carry). :mod:`mvcap.calib.io` picks one.
"""

from __future__ import annotations

import importlib

#: format name -> its module in this package, in the order formats are tried when recognising a file by
#: content. The modules are imported on first use of ``FORMATS`` (name -> module), so that naming the
#: formats (the CLI's help) loads none of them.
_MODULES = {
    "easymocap": "easymocap",
    "qualisys": "qualisys",
    "panoptic": "panoptic",
    "shelf": "shelf",
    "toml": "anipose_toml",
    "rig": "rig_yaml",
}
FORMAT_NAMES: tuple[str, ...] = tuple(_MODULES)
#: extra names accepted by --format / --from
ALIASES = {
    "yaml": "rig",
    "rig.yaml": "rig",
    "mvcap": "rig",
    "anipose": "toml",
    "pose2sim": "toml",
    "freemocap": "toml",
    "opencv": "easymocap",
    "intri": "easymocap",
    "qca": "qualisys",
    "qtm": "qualisys",
    "cmu": "panoptic",
    "json": "panoptic",
    "campus": "shelf",
    "voxelpose": "shelf",
}

__all__ = ["ALIASES", "FORMATS", "FORMAT_NAMES"]


def __getattr__(name: str):
    """``FORMATS``: format name -> module (each has ``NAME`` equal to its key), imported on first use."""
    if name == "FORMATS":
        formats = {n: importlib.import_module(f"{__name__}.{m}") for n, m in _MODULES.items()}
        globals()["FORMATS"] = formats
        return formats
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
