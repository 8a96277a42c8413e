"""OpenSim storage files (.mot / .sto): read the tables OpenSim's tools write.

Layout: header lines (``name=value``, e.g. ``inDegrees=yes``) up to ``endheader``,
then one tab-separated line of column labels (``time`` first) and one line of
numbers per row. Used for ``opensim/joint_angles.mot`` (coordinates, degrees)
and ``opensim/marker_errors.sto`` (IK marker errors, metres).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.export._checks import read_lines


@dataclass(frozen=True, eq=False)
class Storage:
    """An OpenSim table. labels: (C,) column names without ``time``; time: (T,) seconds;
    data: (T, C) float64; header: the ``name=value`` lines (``inDegrees`` etc.)."""

    labels: tuple[str, ...]
    time: np.ndarray
    data: np.ndarray
    header: dict[str, str]

    @property
    def in_degrees(self) -> bool:
        return self.header.get("inDegrees", "no").strip().lower() == "yes"

    def column(self, name: str) -> np.ndarray:
        if name not in self.labels:
            raise MvcapInputError(f"no column '{name}' (columns: {', '.join(self.labels)})")
        return self.data[:, self.labels.index(name)]


def read_storage(path: str | os.PathLike) -> Storage:
    """Read a .mot/.sto file; MvcapInputError names the file and line at fault."""
    path = Path(path)
    lines = read_lines(path, "OpenSim storage file")
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise MvcapInputError(f"{path}: no 'endheader' line; expected an OpenSim .mot/.sto file") from None
    header = {}
    for line in lines[:end]:
        if "=" in line:
            k, v = line.split("=", 1)
            header[k.strip()] = v.strip()
    if end + 1 >= len(lines):
        raise MvcapInputError(f"{path}: no column labels after 'endheader'")
    labels = [c.strip() for c in lines[end + 1].split("\t")]
    if not labels or labels[0].lower() != "time":
        raise MvcapInputError(f"{path}: line {end + 2}: expected 'time' as the first column label")
    rows = []
    for lineno, line in enumerate(lines[end + 2 :], start=end + 3):
        if not line.strip():
            continue
        fields = line.split()
        if len(fields) != len(labels):
            raise MvcapInputError(f"{path}: line {lineno}: expected {len(labels)} columns, got {len(fields)}")
        try:
            rows.append([float(f) for f in fields])
        except ValueError as exc:
            raise MvcapInputError(f"{path}: line {lineno}: {exc}") from None
    arr = np.array(rows, dtype=np.float64).reshape(len(rows), len(labels))
    return Storage(tuple(labels[1:]), arr[:, 0], arr[:, 1:], header)
