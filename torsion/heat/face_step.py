"""The heat method's per-face step (Crane, Weischedel & Wardetzky 2013, Alg. 1, steps II–III),
compiled: from the scalar heat u of k fields to the Poisson right-hand side, in one pass over
the faces.

Per face f with corners c = 0, 1, 2 at the vertices F[f, c] and for every column j:

1. **gradient direction**: X_f = Σ_c u_{F[f,c], j} · J e_{c+1} (J e_{c+1} the halfedge opposite
   corner c turned by +90° in the face frame; ∝ ∇u, the face area drops out with the
   normalisation), as its real and imaginary parts ``pr``, ``pi``;
2. **normalise**: Y_f = X_f / |X_f|, with |X_f| = √(x² + y²) by the plain formula while the
   square is in the normal range (1e-290 … 1e290) and ``hypot`` otherwise, decided per element;
   Y_f = 0 where X_f = 0 (a face on which u is constant: off the source's component);
3. **integrated divergence**: (div Y)_v += Re(conj(g_{f,c}) Y_f) = g^re Y^re + g^im Y^im at
   v = F[f, c], with g_{f,c} = ½ cot θ_c e_c − ½ cot θ_{c−1} e_{c−1} (+ at the tail of halfedge
   e, − at its head, θ the angle opposite e; a zero angle contributes 0).

The face data (``perp``, ``g`` per corner) come from
:meth:`~torsion.heat.toolbox.HeatToolbox._heat_face_data`; the NumPy implementation this step
replaced (Y = P U, the modulus, div = G Y with P, G the same numbers as sparse matrices: two
sparse products, the modulus and two scalings, each a pass over an (nF, k) block) is kept as
``tests/heat_step_reference.py`` and tested equal to ≤ 1e-12 (measured ≤ 3.2e-16).

Why compiled: the step reads each corner's u once and never stores Y (nF × k × 2 values) —
the NumPy version made five passes over (nF, k) blocks and two sparse products.  Columns are
contiguous (row-major U (nV, k)), so the inner loops over the k columns are SIMD loops.  Every
operation on a column uses that column's values only, and the accumulation into a vertex
follows the face order whatever k is, so a column's result is bit-for-bit the same in any
block (the batched queries' "chunked equals unchunked").  numba (``@njit(cache=True)``),
compiled on first use and cached on disk, like :mod:`.upwind`.
"""

from __future__ import annotations

import numba
import numpy as np

from .operators import SQUARE_HI as _SQ_HI, SQUARE_LO as _SQ_LO   # |X|² of the plain formula (else hypot)

__all__ = ["unit_gradient_divergence", "face_step_data", "heat_signs"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")     # IEEE division (0/0 → NaN) as in NumPy


@numba.njit(**_JIT)
def _step(F, pr, pi, gr, gi, fid, U, div, yre, yim):
    nF = F.shape[0]
    k = U.shape[1]
    keep = yre.shape[0] == nF                     # also write Y (the one-source query's parts)
    div[:, :] = 0.0
    x = np.empty(k)
    y = np.empty(k)
    q = np.empty(k)
    for f in range(nF):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        ua, ub, uc = U[a], U[b], U[c]
        p0, p1, p2 = pr[f, 0], pr[f, 1], pr[f, 2]
        r0, r1, r2 = pi[f, 0], pi[f, 1], pi[f, 2]
        for j in range(k):                        # X = Σ_c u_c J e_{c+1}
            xr = p0 * ua[j] + p1 * ub[j] + p2 * uc[j]
            xi = r0 * ua[j] + r1 * ub[j] + r2 * uc[j]
            x[j] = xr
            y[j] = xi
            q[j] = xr * xr + xi * xi
        odd = 0
        for j in range(k):                        # the squares outside the plain formula's range
            odd += (q[j] < _SQ_LO) | (q[j] > _SQ_HI)
        if odd == 0:
            for j in range(k):                    # Y = X / |X|
                inv = 1.0 / np.sqrt(q[j])
                x[j] *= inv
                y[j] *= inv
        else:
            for j in range(k):
                s = q[j]
                if s >= _SQ_LO and s <= _SQ_HI:
                    inv = 1.0 / np.sqrt(s)
                elif x[j] == 0.0 and y[j] == 0.0:
                    inv = 0.0                     # u constant on the face: no direction
                else:
                    inv = 1.0 / np.hypot(x[j], y[j])
                x[j] *= inv
                y[j] *= inv
        if keep:
            for j in range(k):
                yre[fid[f], j] = x[j]
                yim[fid[f], j] = y[j]
        g0, g1, g2 = gr[f, 0], gr[f, 1], gr[f, 2]
        h0, h1, h2 = gi[f, 0], gi[f, 1], gi[f, 2]
        da, db, dc = div[a], div[b], div[c]
        for j in range(k):                        # div at the three corners
            da[j] += g0 * x[j] + h0 * y[j]
        for j in range(k):
            db[j] += g1 * x[j] + h1 * y[j]
        for j in range(k):
            dc[j] += g2 * x[j] + h2 * y[j]


@numba.njit(**_JIT)
def _signs(U, reach, tiny, vanish, neg_col):
    k = U.shape[1]
    masked = reach.shape[0] == U.shape[0]
    neg_rows = 0
    for v in range(U.shape[0]):
        row = U[v]
        low = 0
        for j in range(k):                        # values not ≥ tiny in the row (NaN counts): SIMD
            low += not row[j] >= tiny
        if low == 0:
            continue
        neg = False
        for j in range(k):
            if masked and not reach[v, j]:
                continue
            x = row[j]
            if not abs(x) >= tiny:
                vanish[j] = True
            if x < 0:
                neg_col[j] = True
                neg = True
        neg_rows += neg
    return neg_rows


def heat_signs(U: np.ndarray, reach=None) -> tuple:
    """The checks of the heat u (nV, k) before the step, in one pass: (``vanish`` (k,) — a column
    with a value that underflows or vanishes (|u| < the smallest normal number, or NaN),
    ``negative_rows`` — how many vertices have a negative value in some column, ``negative``
    (k,) — the columns with one), on the vertices of ``reach`` ((nV, k) bool) only if given."""
    U = np.ascontiguousarray(U, np.float64)
    k = U.shape[1]
    R = np.zeros((0, k), np.bool_) if reach is None else np.ascontiguousarray(reach, np.bool_)
    vanish, neg = np.zeros(k, np.bool_), np.zeros(k, np.bool_)
    rows = _signs(U, R, np.finfo(float).tiny, vanish, neg)
    return vanish, int(rows), neg


@numba.njit(**_JIT)
def _transpose(A, out):
    n, k = A.shape                                # out (k, n): A in column-major order
    for v0 in range(0, n, 64):                    # blocks of 64 rows: both sides stay in cache
        v1 = min(v0 + 64, n)
        for j in range(k):
            oj = out[j]
            for v in range(v0, v1):
                oj[v] = A[v, j]


def face_step_data(F: np.ndarray, perp: np.ndarray, g: np.ndarray) -> tuple:
    """The per-corner arrays of :func:`unit_gradient_divergence` from the faces F (nF, 3), the
    turned opposite halfedges ``perp`` = J e_{c+1} and the divergence weights ``g`` (both (nF, 3)
    complex, module docstring): contiguous int64 / float64 copies in the order the step visits
    the faces — by their smallest vertex index (stable), so that the rows of U and div a face
    touches were mostly touched just before (measured, 64 columns: 2× faster at 82k faces,
    where the blocks no longer fit the caches; the same elsewhere) — and that order."""
    o = np.argsort(np.asarray(F).min(axis=1), kind="stable")
    f64 = lambda z: np.ascontiguousarray(z[o], np.float64)                                # noqa: E731
    return (np.ascontiguousarray(np.asarray(F)[o], np.int64), f64(perp.real), f64(perp.imag), f64(g.real),
            f64(g.imag), o.astype(np.int64))


def unit_gradient_divergence(data: tuple, U: np.ndarray, nV: int, gradient: bool = False, order: str = "C"):
    """(nV, k) the integrated divergence of the unit gradient directions of the k columns of
    ``U`` (nV, k) (module docstring), in memory ``order`` ("C", or "F": what a column-major
    solve reads without a transposed copy, transposed in cache-sized blocks); with ``gradient``
    also (Re Y, Im Y), each (nF, k).  ``data``: :func:`face_step_data`."""
    F = data[0]
    U = np.ascontiguousarray(U, np.float64)
    k = U.shape[1]
    div = np.empty((nV, k))
    if gradient:
        yre, yim = np.empty((F.shape[0], k)), np.empty((F.shape[0], k))
    else:
        yre = yim = np.empty((0, k))
    _step(*data, U, div, yre, yim)
    if order == "F":                              # (k = 1 too: every query loads the same kernels)
        t = np.empty((k, nV))
        _transpose(div, t)
        div = t.T
    return (div, yre, yim) if gradient else div
