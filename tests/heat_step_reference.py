"""A NumPy reference of the heat method's per-face step — the implementation that
:mod:`torsion.heat.face_step` (compiled) replaced, kept to test it against: the gradient and the
integrated divergence as two sparse products (P is 2nF × nV, G is nV × 2nF, real and imaginary
parts stacked), the normalisation in between as whole-block array operations."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def reference_operators(F: np.ndarray, perp: np.ndarray, g: np.ndarray, nV: int):
    """(P, G): (P u)_f = Σ_c u_{F[f,c]} perp_{f,c} (rows f and nF + f: real and imaginary part)
    and (G y)_v = Σ over the corners (f, c) at v of Re(conj(g_{f,c}) Y_f) for y = (Re Y; Im Y)."""
    nF = len(F)
    cols = np.asarray(F).ravel().astype(np.int64)
    P = sp.csr_matrix((np.concatenate([perp.real.ravel(), perp.imag.ravel()]), np.concatenate([cols, cols]),
                       np.arange(0, 6 * nF + 1, 3)), shape=(2 * nF, nV))
    faces = np.repeat(np.arange(nF, dtype=np.int64), 3)
    G = sp.csr_matrix((np.concatenate([g.real.ravel(), g.imag.ravel()]),
                       (np.concatenate([cols, cols]), np.concatenate([faces, faces + nF]))), shape=(nV, 2 * nF))
    G.sort_indices()
    return P, G


def reference_step(F, perp, g, U: np.ndarray):
    """(div (nV, k), Re Y (nF, k), Im Y (nF, k)) of the heat method's step for the heat U (nV, k):
    Y = X/|X| with X = P U per face — |X| by the plain formula where |X|² is in 1e-290 … 1e290,
    ``np.hypot`` elsewhere, Y = 0 where X = 0 — and div = G Y."""
    U = np.asarray(U, float)
    P, G = reference_operators(F, perp, g, U.shape[0])
    nF = len(F)
    X = P @ U
    xr, xi = X[:nF], X[nF:]
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        s = xr * xr + xi * xi
        plain = (s >= 1e-290) & (s <= 1e290)
        mod = np.where(plain, np.sqrt(s), np.hypot(xr, xi))
        inv = np.where(mod > 0, 1.0 / mod, 0.0)
    yr, yi = xr * inv, xi * inv
    return G @ np.concatenate([yr, yi]), yr, yi
