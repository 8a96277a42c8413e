"""A restricted unpickler for SMPL-era model files: arrays only, never code.

Official SMPL ``.pkl`` files (and SMPLify's ``gmm_08.pkl``) are Python 2
pickles (protocol 2, byte strings decoded as latin1) holding numpy arrays,
``chumpy.ch.Ch`` objects and a ``scipy.sparse`` ``csc_matrix``. A plain
``pickle.load`` would import and call whatever the file names, so a crafted
file could run ``os.system``. :func:`load_pickle` admits only the few globals
these files use and refuses everything else with :class:`MvcapInputError`:

- numpy: ``ndarray``, ``dtype``, ``multiarray._reconstruct``, ``multiarray.scalar``;
- ``_codecs.encode(str, 'latin1')``, how Python 3 writes bytes at protocol 2;
- ``copy_reg._reconstructor`` with ``object`` as the base (how protocol 0/1
  pickles rebuild plain objects), resolved to a stub, never to a real class;
- ``scipy.sparse`` csc/csr/coo matrices and ``chumpy.ch.Ch``: resolved to inert
  stubs that only record their pickled state. Neither scipy's nor chumpy's code
  runs on that state; :func:`to_plain` turns the stubs into numpy arrays.

chumpy need not be installed.
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from mvcap.errors import MvcapInputError

try:  # numpy >= 2
    from numpy._core.multiarray import _reconstruct as _np_reconstruct
    from numpy._core.multiarray import scalar as _np_scalar
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core.multiarray import _reconstruct as _np_reconstruct
    from numpy.core.multiarray import scalar as _np_scalar


class _Stub:
    """An inert stand-in for a pickled object: it keeps the state, runs nothing."""

    pickled_class = "?"

    def __init__(self, *args: Any) -> None:
        self.args = args
        self.state: Any = None

    def __setstate__(self, state: Any) -> None:
        self.state = state


class ChumpyStub(_Stub):
    """Stand-in for ``chumpy.ch.Ch``; the array lives in ``state['x']``."""

    pickled_class = "chumpy.ch.Ch"


class SparseStub(_Stub):
    """Stand-in for a ``scipy.sparse`` matrix; ``fmt`` is 'csc', 'csr' or 'coo'."""

    fmt = "csc"


def _sparse_stub(fmt: str) -> type:
    return type(
        f"Sparse{fmt.capitalize()}Stub", (SparseStub,), {"fmt": fmt, "pickled_class": f"scipy.sparse.{fmt}_matrix"}
    )


_CSC, _CSR, _COO = _sparse_stub("csc"), _sparse_stub("csr"), _sparse_stub("coo")


def _reconstructor(cls: type, base: type, state: Any) -> Any:
    """Safe version of ``copyreg._reconstructor``: only stubs on ``object``."""
    if base is not object or not (isinstance(cls, type) and issubclass(cls, _Stub)):
        raise pickle.UnpicklingError(
            f"copy_reg._reconstructor({getattr(cls, '__name__', cls)!r}, {getattr(base, '__name__', base)!r}) is not allowed"
        )
    return cls()


def _latin1_bytes(text: Any, encoding: str = "latin1") -> bytes:
    """``_codecs.encode`` as Python 3 protocol-2 pickles use it for bytes: latin1 only."""
    if not isinstance(text, str) or encoding.lower().replace("-", "") not in ("latin1", "iso88591"):
        raise pickle.UnpicklingError("_codecs.encode is allowed only as str -> latin1 bytes")
    return text.encode("latin1")


_ALLOWED: dict[tuple[str, str], Any] = {("_codecs", "encode"): _latin1_bytes}
for _mod in ("numpy.core.multiarray", "numpy._core.multiarray"):
    _ALLOWED[(_mod, "_reconstruct")] = _np_reconstruct
    _ALLOWED[(_mod, "scalar")] = _np_scalar
for _mod in ("numpy", "numpy.core.multiarray", "numpy._core.multiarray"):
    _ALLOWED[(_mod, "ndarray")] = np.ndarray
    _ALLOWED[(_mod, "dtype")] = np.dtype
for _mod in ("copy_reg", "copyreg"):
    _ALLOWED[(_mod, "_reconstructor")] = _reconstructor
for _mod in ("__builtin__", "builtins"):
    _ALLOWED[(_mod, "object")] = object
_ALLOWED[("chumpy.ch", "Ch")] = ChumpyStub
_ALLOWED[("chumpy", "Ch")] = ChumpyStub
for _fmt, _stub in (("csc", _CSC), ("csr", _CSR), ("coo", _COO)):
    for _mod in (f"scipy.sparse.{_fmt}", f"scipy.sparse._{_fmt}", "scipy.sparse"):
        _ALLOWED[(_mod, f"{_fmt}_matrix")] = _stub


class _ForbiddenGlobal(pickle.UnpicklingError):
    def __init__(self, module: str, name: str) -> None:
        super().__init__(f"{module}.{name}")
        self.module, self.name = module, name


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        try:
            return _ALLOWED[(module, name)]
        except KeyError:
            raise _ForbiddenGlobal(module, name) from None


def loads(data: bytes, source: str = "<bytes>") -> Any:
    """Unpickle ``data`` with the restricted unpickler (latin1 for Python 2 strings).

    Raises MvcapInputError naming ``source`` for a forbidden global or a
    damaged pickle. The result may hold stubs; pass it through :func:`to_plain`.
    """
    try:
        return _RestrictedUnpickler(io.BytesIO(data), encoding="latin1", fix_imports=True).load()
    except _ForbiddenGlobal as e:
        raise MvcapInputError(
            f"{source}: refused to unpickle: it refers to '{e.module}.{e.name}', which is not an array type "
            "(only numpy arrays, scipy.sparse matrices and chumpy.ch.Ch are allowed; the file may be malicious or not a model file)"
        ) from None
    except MvcapInputError:
        raise
    except Exception as e:  # noqa: BLE001 - any failure of a damaged pickle is bad input
        raise MvcapInputError(f"{source}: not a readable pickle ({type(e).__name__}: {e})") from None


def load_pickle(path: str | os.PathLike) -> Any:
    """Read ``path`` with the restricted unpickler and convert stubs to arrays.

    Returns the unpickled object (for model files a dict of str -> ndarray or
    str); chumpy arrays become ndarrays, sparse matrices dense float64 ndarrays.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise MvcapInputError(f"{path}: cannot read ({e.strerror or e})") from None
    return to_plain(loads(data, str(path)), str(path))


def to_plain(obj: Any, source: str = "<pickle>", key: str = "") -> Any:
    """Replace stubs in ``obj`` (recursively through dicts, lists, tuples) by ndarrays."""
    where = f"{source}: key '{key}'" if key else source
    if isinstance(obj, ChumpyStub):
        state = obj.state
        if isinstance(state, tuple) and state and isinstance(state[0], dict):
            state = state[0]
        if not isinstance(state, dict) or "x" not in state:
            raise MvcapInputError(f"{where}: chumpy object without an array ('x') in its state")
        return np.asarray(state["x"])
    if isinstance(obj, SparseStub):
        return _sparse_to_dense(obj, where)
    if isinstance(obj, _Stub):  # pragma: no cover - all stubs are handled above
        raise MvcapInputError(f"{where}: unsupported pickled object {obj.pickled_class}")
    if isinstance(obj, np.ndarray) and obj.dtype.hasobject:
        if obj.ndim == 0:
            return to_plain(obj.item(), source, key)
        return np.array([to_plain(v, source, key) for v in obj.reshape(-1)], dtype=object).reshape(obj.shape)
    if isinstance(obj, dict):
        return {k: to_plain(v, source, str(k)) for k, v in obj.items()}
    if isinstance(obj, list):
        return [to_plain(v, source, key) for v in obj]
    if isinstance(obj, tuple):
        return tuple(to_plain(v, source, key) for v in obj)
    return obj


def _sparse_to_dense(stub: SparseStub, where: str) -> np.ndarray:
    import scipy.sparse as sp

    state = stub.state
    if isinstance(state, tuple) and state and isinstance(state[0], dict):
        state = state[0]
    if not isinstance(state, dict):
        raise MvcapInputError(f"{where}: sparse matrix without a state dict")
    shape = state.get("_shape", state.get("shape"))
    try:
        shape = tuple(int(s) for s in shape)
        if stub.fmt == "coo":
            rows, cols = np.asarray(state["row"]), np.asarray(state["col"])
            mat = sp.coo_matrix((np.asarray(state["data"], dtype=np.float64), (rows, cols)), shape=shape)
        else:
            cls = sp.csc_matrix if stub.fmt == "csc" else sp.csr_matrix
            mat = cls(
                (
                    np.asarray(state["data"], dtype=np.float64),
                    np.asarray(state["indices"]),
                    np.asarray(state["indptr"]),
                ),
                shape=shape,
            )
        return np.asarray(mat.toarray(), dtype=np.float64)
    except (KeyError, TypeError, ValueError) as e:
        raise MvcapInputError(f"{where}: damaged {stub.fmt} sparse matrix ({type(e).__name__}: {e})") from None
