"""A result dataclass's fields as the arrays of its .npz file, the one layout its ``save()`` and ``load()`` share."""

from __future__ import annotations

from dataclasses import fields

import numpy as np


def field_arrays(obj, names: str | None = None) -> dict[str, np.ndarray]:
    """{name: array} of ``obj``'s attributes, for ``atomic_savez(path, **field_arrays(obj))``.

    names: the attribute names separated by white space, in the file's key order (a property may be one);
    default: all of the dataclass's fields, in their order. An array is kept as it is; a str becomes a
    0-d unicode array and a tuple of str a (N,) one (``np.asarray``, as ``np.savez`` would store them).
    """
    keys = names.split() if names is not None else [f.name for f in fields(obj)]
    return {k: np.asarray(getattr(obj, k)) for k in keys}
