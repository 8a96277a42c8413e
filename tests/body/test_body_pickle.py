"""Safe loading of SMPL-era pickles and model files: official layout accepted, code never run."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest
import scipy.sparse as sp
import torch

from pickle_fixtures import py2_dumps
from mvcap.body import safe_pickle
from mvcap.body.loading import load_body_model, resolve_body_model_path
from mvcap.body.model import BodyModel
from mvcap.body.priors import GMMPosePrior, load_gmm_prior, load_pose_prior
from mvcap.skeletons import SMPL24_PARENTS
from mvcap.errors import MvcapInputError

# --- writing pickles the way Python 2 did --------------------------------------


class FakeCh:
    """Pickles like chumpy.ch.Ch: class chumpy.ch.Ch, state dict holding the array in 'x'."""

    def __init__(self, x):
        self.x = np.asarray(x)

    def __reduce_ex__(self, proto):
        return (_newobj, (FakeCh,), {"x": self.x, "_dirty_vars": [], "_itr": None})


FakeCh.__module__, FakeCh.__qualname__ = "chumpy.ch", "Ch"


class OldCsc:
    """Pickles like an old scipy.sparse.csc.csc_matrix (module name of scipy < 1.8)."""

    def __init__(self, m: sp.csc_matrix):
        self.m = m

    def __reduce_ex__(self, proto):
        m = self.m
        return (
            _newobj,
            (OldCsc,),
            {"data": m.data, "indices": m.indices, "indptr": m.indptr, "_shape": m.shape, "maxprint": 50},
        )


OldCsc.__module__, OldCsc.__qualname__ = "scipy.sparse.csc", "csc_matrix"


def _newobj(cls, *args):  # pickled under copy_reg's name, like Python 2 did
    return cls.__new__(cls, *args)


_newobj.__module__, _newobj.__name__, _newobj.__qualname__ = "copyreg", "__newobj__", "__newobj__"  # -> NEWOBJ opcode


def tiny_smpl_dict(V=20, seed=0):
    rng = np.random.default_rng(seed)
    w = rng.random((V, 24))
    w /= w.sum(1, keepdims=True)
    jr = np.zeros((24, V))
    for j in range(24):
        idx = rng.choice(V, 3, replace=False)
        jr[j, idx] = 1 / 3
    kt = np.stack([np.array([4294967295] + list(SMPL24_PARENTS[1:]), dtype=np.int64), np.arange(24)])
    return {
        "v_template": rng.normal(size=(V, 3)),
        "shapedirs": rng.normal(size=(V, 3, 10)) * 0.01,
        "posedirs": rng.normal(size=(V, 3, 207)) * 0.001,
        "J_regressor": sp.csc_matrix(jr),
        "weights": w,
        "kintree_table": kt,
        "f": rng.integers(0, V, size=(10, 3)).astype(np.uint32),
        "bs_type": "lrotmin",
        "bs_style": "lbs",
    }


def official_layout_pickle(d: dict) -> bytes:
    """The layout of SMPL's own .pkl: chumpy arrays for some keys, a csc J_regressor, py2 strings."""
    obj = dict(d)
    obj["shapedirs"] = FakeCh(d["shapedirs"])
    obj["v_template"] = FakeCh(d["v_template"])
    obj["J_regressor"] = OldCsc(d["J_regressor"])
    return py2_dumps(obj)


def test_official_layout_loads_without_chumpy(tmp_path):
    d = tiny_smpl_dict()
    data = official_layout_pickle(d)
    assert (
        pickle.NEWOBJ in data
        and b"chumpy.ch\nCh" in data
        and b"scipy.sparse.csc\ncsc_matrix" in data
        and b"numpy.core.multiarray" in data
    )
    p = tmp_path / "SMPL_NEUTRAL.pkl"
    p.write_bytes(data)
    m = load_body_model(p)
    np.testing.assert_array_equal(m.v_template, d["v_template"])
    np.testing.assert_array_equal(m.shapedirs, d["shapedirs"])
    np.testing.assert_array_equal(m.J_regressor, d["J_regressor"].toarray())
    assert m.parents == tuple(SMPL24_PARENTS) and m.gender == "neutral" and len(m.sha256) == 64
    assert load_body_model(tmp_path).source == str(p)  # a folder resolves to SMPL_NEUTRAL.pkl
    out = BodyModel(m)(torch.zeros(1, 3), torch.zeros(1, 23, 3))
    np.testing.assert_allclose(out.vertices[0].numpy(), d["v_template"], atol=1e-6)


def test_modern_scipy_pickle_and_npz_equivalent(tmp_path):
    d = tiny_smpl_dict(seed=3)
    (tmp_path / "SMPL_MALE.pkl").write_bytes(pickle.dumps(d, protocol=2))
    a = load_body_model(tmp_path / "SMPL_MALE.pkl")
    assert a.gender == "male"
    # An .npz whose J_regressor is a pickled sparse object array goes through the safe unpickler too.
    np.savez(tmp_path / "m.npz", **{**d, "J_regressor": np.array(d["J_regressor"], dtype=object)})
    b = load_body_model(tmp_path / "m.npz")
    np.testing.assert_array_equal(a.J_regressor, b.J_regressor)
    np.testing.assert_array_equal(a.posedirs, b.posedirs)


class Evil:
    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_malicious_pickle_refused_not_run(tmp_path):
    marker = tmp_path / "pwned"
    evil = Evil()
    evil.marker = marker
    p = tmp_path / "SMPL_NEUTRAL.pkl"
    p.write_bytes(pickle.dumps({"v_template": evil}, protocol=2))
    with pytest.raises(
        MvcapInputError, match=r"SMPL_NEUTRAL\.pkl: refused to unpickle: it refers to '(posix|os|nt)\.system'"
    ):
        load_body_model(p)
    assert not marker.exists()
    # Forbidden callables hidden behind allowed ones are refused too.
    p2 = tmp_path / "sneaky.pkl"
    p2.write_bytes(b"\x80\x02ccopy_reg\n_reconstructor\nq\x00cbuiltins\neval\nq\x01\x85q\x02R.")
    with pytest.raises(MvcapInputError, match="builtins.eval"):
        safe_pickle.load_pickle(p2)
    # An allowed callable applied to a forbidden class is refused.
    with pytest.raises(MvcapInputError, match="_reconstructor|not a readable pickle"):
        safe_pickle.loads(b"\x80\x02ccopy_reg\n_reconstructor\ncnumpy\nndarray\ncnumpy\nndarray\nN\x87R.", "x.pkl")


def test_malicious_npz_object_array_refused(tmp_path):
    marker = tmp_path / "pwned"
    evil = Evil()
    evil.marker = marker
    d = tiny_smpl_dict()
    d["J_regressor"] = np.array([evil], dtype=object)
    np.savez(tmp_path / "bad.npz", **d)
    with pytest.raises(MvcapInputError, match="refused to unpickle"):
        load_body_model(tmp_path / "bad.npz")
    assert not marker.exists()


def test_missing_key_wrong_shape_wrong_format(tmp_path):
    d = tiny_smpl_dict()
    del d["weights"]
    p = tmp_path / "m.pkl"
    p.write_bytes(pickle.dumps(d, protocol=2))
    with pytest.raises(MvcapInputError, match=r"m\.pkl: missing key 'weights'"):
        load_body_model(p)
    d = tiny_smpl_dict()
    d["shapedirs"] = d["shapedirs"][:5]
    np.savez(tmp_path / "s.npz", **{k: (v.toarray() if sp.issparse(v) else v) for k, v in d.items()})
    with pytest.raises(MvcapInputError, match=r"s\.npz: key 'shapedirs' has shape \(5, 3, 10\)"):
        load_body_model(tmp_path / "s.npz")
    (tmp_path / "model.obj").write_text("v 0 0 0\n")
    with pytest.raises(MvcapInputError, match="unsupported body model format '.obj'"):
        load_body_model(tmp_path / "model.obj")
    (tmp_path / "junk.pkl").write_bytes(b"not a pickle at all")
    with pytest.raises(MvcapInputError, match=r"junk\.pkl: not a readable pickle"):
        load_body_model(tmp_path / "junk.pkl")
    with pytest.raises(MvcapInputError, match="not found"):
        load_body_model(tmp_path / "nope.pkl")


def test_environment_variable_resolution(tmp_path, monkeypatch):
    p = tmp_path / "SMPL_FEMALE.pkl"
    p.write_bytes(official_layout_pickle(tiny_smpl_dict()))
    monkeypatch.setenv("MVCAP_BODY_MODEL", str(p))
    assert resolve_body_model_path(None) == p
    assert load_body_model().gender == "female"
    monkeypatch.setenv("MVCAP_BODY_MODEL", str(tmp_path / "missing.pkl"))
    with pytest.raises(MvcapInputError, match=r"\$MVCAP_BODY_MODEL"):
        load_body_model()
    monkeypatch.delenv("MVCAP_BODY_MODEL")
    assert resolve_body_model_path(None).name == "anny_smpl_neutral.npz"


def test_gmm_prior_pickle_matches_mixture_density(tmp_path):
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(0)
    M, D = 8, 69
    means = rng.normal(size=(M, D)) * 0.2
    A = rng.normal(size=(M, D, D)) * 0.05
    covars = A @ A.transpose(0, 2, 1) + 0.05 * np.eye(D)
    weights = rng.random(M) + 0.1
    weights /= weights.sum()
    p = tmp_path / "gmm_08.pkl"
    p.write_bytes(py2_dumps({"means": means, "covars": covars, "weights": weights}))
    prior = load_pose_prior(p)
    assert isinstance(prior, GMMPosePrior)
    x = rng.normal(size=(3, D)) * 0.2
    nll = prior(torch.as_tensor(x)).numpy()
    dens = sum(weights[k] * multivariate_normal(means[k], covars[k]).pdf(x) for k in range(M))
    # Equal up to one constant: differences between samples must match.
    np.testing.assert_allclose(nll - nll[0], -np.log(dens) + np.log(dens[0]), atol=1e-8)
    xt = torch.as_tensor(x, dtype=torch.float64).requires_grad_()
    assert torch.autograd.gradcheck(prior, (xt,))
    bad = tmp_path / "gmm_bad.pkl"
    bad.write_bytes(py2_dumps({"means": means, "weights": weights}))
    with pytest.raises(MvcapInputError, match=r"gmm_bad\.pkl: missing key 'covars'"):
        load_gmm_prior(bad)
