"""YAML loading for calibration files: safe, YAML-1.2 floats, OpenCV matrices.

PyYAML follows YAML 1.1, where ``1e-5`` is a string; calibration files written by
hand or by other tools use it as a number, so a 1.2-style float rule is added.
OpenCV FileStorage files (``%YAML:1.0`` header, ``!!opencv-matrix`` blocks) are
read by stripping the header and building matrices from rows/cols/data.
"""

from __future__ import annotations

import re

import numpy as np
import yaml

from mvcap.calib.formats._common import Where, type_name

_FLOAT_12 = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?
    |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class _Loader(yaml.SafeLoader):
    """SafeLoader + YAML 1.2 floats + ``!!opencv-matrix``."""


# replace the float resolver (ints keep theirs: int resolution is tried first for plain digits)
_Loader.yaml_implicit_resolvers = {
    k: [r for r in v if r[0] != "tag:yaml.org,2002:float"] for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))
# ints must still win for plain digit strings: re-add the int resolver after the float one
for _first, _resolvers in list(_Loader.yaml_implicit_resolvers.items()):
    ints = [r for r in _resolvers if r[0] == "tag:yaml.org,2002:int"]
    others = [r for r in _resolvers if r[0] != "tag:yaml.org,2002:int"]
    _Loader.yaml_implicit_resolvers[_first] = ints + others


class OpenCVMatrix:
    """An ``!!opencv-matrix`` node as parsed: rows, cols, dt, data (unchecked)."""

    def __init__(self, fields) -> None:
        self.fields = fields

    def to_array(self, where: Where, field: str) -> np.ndarray:
        from mvcap.calib.formats._common import integer, numbers, require

        f = self.fields
        if not isinstance(f, dict):
            raise where.error(f"expected an !!opencv-matrix with rows, cols and data, got {type_name(f)}", field)
        sub = Where(where.source, where.camera)
        rows = integer(require(f, "rows", sub, "the number of rows"), sub, f"{field}.rows")
        cols = integer(require(f, "cols", sub, "the number of columns"), sub, f"{field}.cols")
        if rows < 0 or cols < 0 or rows * cols > 10_000:
            raise where.error(f"implausible matrix size {rows}x{cols}", field)
        data = require(f, "data", sub, "the list of matrix values")
        if rows * cols == 0:
            return np.zeros((rows, cols))
        return numbers(data, where, field, shape=(rows, cols))


def _construct_matrix(loader, node):
    if isinstance(node, yaml.MappingNode):
        return OpenCVMatrix(loader.construct_mapping(node, deep=True))
    return OpenCVMatrix(None)


_Loader.add_constructor("tag:yaml.org,2002:opencv-matrix", _construct_matrix)
_Loader.add_constructor("tag:yaml.org,2002:opencv-nd-matrix", _construct_matrix)

_OPENCV_HEADER = re.compile(r"\A\s*%YAML[: ]\s*1\.\d+[^\n]*\n")


def load_yaml(text: str, where: Where):
    """Parse YAML (an OpenCV ``%YAML:1.0`` header allowed) or raise a clean error."""
    body = _OPENCV_HEADER.sub("", text, count=1)
    try:
        return yaml.load(body, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise where.error(f"not valid YAML{at}: {problem}") from None
    except (RecursionError, ValueError, TypeError, OverflowError) as e:
        raise where.error(f"not valid YAML: {type(e).__name__}") from None
