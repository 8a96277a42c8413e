"""One reader (and writer) per calibration format.

Each module has ``NAME``, ``TITLE``, ``EXTENSIONS``, ``sniff(text) -> bool``,
``read(path, units=None) -> Rig`` and ``write(rig, path) -> list[str]`` (notes
about what the format could not carry). :mod:`mvcap.calib.io` picks one.
"""

from __future__ import annotations

from mvcap.calib.formats import anipose_toml, easymocap, panoptic, qualisys, rig_yaml, shelf

#: name -> module, in the order formats are tried when recognising a file by content.
FORMATS = {m.NAME: m for m in (easymocap, qualisys, panoptic, shelf, anipose_toml, rig_yaml)}
#: extra names accepted by --format / --from
ALIASES = {
    "yaml": "rig", "rig.yaml": "rig", "mvcap": "rig",
    "anipose": "toml", "pose2sim": "toml", "freemocap": "toml",
    "opencv": "easymocap", "intri": "easymocap",
    "qca": "qualisys", "qtm": "qualisys",
    "cmu": "panoptic", "json": "panoptic",
    "campus": "shelf", "voxelpose": "shelf",
}

__all__ = ["FORMATS", "ALIASES"]
