"""Procrustes alignment (Umeyama 1991): rigid or similarity, batched.

Finds s, R, t minimising ``sum_i w_i |s R x_i + t - y_i|²`` for each batch
item, with R a proper rotation (det +1).
"""

from __future__ import annotations

import numpy as np


def procrustes(x: np.ndarray, y: np.ndarray, scale: bool = True, weights: np.ndarray | None = None):
    """Align ``x`` to ``y``.

    x, y: (..., N, 3) point sets (same units). weights: (..., N) >= 0, optional.
    Returns (s (...,), R (..., 3, 3), t (..., 3)) with ``s * x @ R.T + t ≈ y``.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    w = np.ones(x.shape[:-1]) if weights is None else np.asarray(weights, dtype=np.float64)
    wsum = np.maximum(w.sum(-1, keepdims=True), 1e-12)  # (..., 1)
    mx = (w[..., None] * x).sum(-2) / wsum
    my = (w[..., None] * y).sum(-2) / wsum
    xc, yc = x - mx[..., None, :], y - my[..., None, :]
    cov = np.einsum("...n,...ni,...nj->...ij", w, yc, xc) / wsum[..., None]  # (..., 3, 3)
    U, S, Vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.ones(S.shape)
    D[..., 2] = d
    R = U @ (D[..., :, None] * Vt)
    if scale:
        var_x = (w * (xc**2).sum(-1)).sum(-1) / wsum[..., 0]
        s = (S * D).sum(-1) / np.maximum(var_x, 1e-300)
    else:
        s = np.ones(x.shape[:-2])
    t = my - s[..., None] * np.einsum("...ij,...j->...i", R, mx)
    return s, R, t


def apply_similarity(x: np.ndarray, s: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``s * x @ R.T + t`` for x (..., N, 3)."""
    return s[..., None, None] * np.einsum("...ij,...nj->...ni", R, x) + t[..., None, :]
