"""Semidefinite systems, handled in one place: grounding (Poisson problems) and a positive shift
(eigenproblems).

Grounding — :class:`GroundedLaplacian`
--------------------------------------
A Laplacian L (cotan, DEC, dual) is positive semidefinite with the constants of each connected
component as its null space.  Instead of deleting a row and a column per component (which
changes the sparsity pattern), one diagonal entry per singular component is doubled:

    A = L + Σ_c L_gg e_g e_gᵀ        (g = the component's first row),

which keeps the pattern — so the factorisation can share the symbolic analysis of the other
operators on the same graph — and is positive definite (the quadratic form xᵀLx vanishes only
on constants, and the added term is positive on them).  When b sums to zero on the component,
the solution of A p = b is *exactly* the grounded solution: summing the rows gives
L_gg p_g = Σ b = 0, so p_g = 0 and L p = b.  When b does not sum to zero, p − p_g (the
constant shift applied by :meth:`GroundedLaplacian.solve`) is exactly what deleting row g gives:
L p = b everywhere except at g.

Positive shift — :func:`shifted_factor`
---------------------------------------
The smallest eigenpair of L u = λ M u (connection Laplacians, the stripe energy) is found by
inverse iteration on A = L − σM with σ below the smallest eigenvalue (A positive definite).
σ = −ε, ε = 1e-8 · tr L / tr M, suffices for a positive semidefinite L.  Connection Laplacians
with cotan weights are *not* always semidefinite: on obtuse meshes (camelhead: 44 % obtuse
triangles, min angle 0.55°; random convex hulls) a negative weight can make the smallest
eigenvalue negative, and Cholesky of L + εM fails ("Matrix is not positive definite", issue
10).  Then σ is the Gershgorin bound of M^{-1/2} L M^{-1/2},

    σ = min_i (L_ii − Σ_{j≠i} |L_ij| √(M_i / M_j)) / M_i,

lowered by a margin: A is then strictly diagonally dominant after scaling, hence positive
definite in exact arithmetic and safely so in floating point.  The eigenvalue the iteration
returns is still that of L (it works with L and M; A only preconditions it).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, SolverError
from .backend import NotPositiveDefinite
from .factor import Analysis

__all__ = ["GroundedLaplacian", "shifted_factor", "shifted_values", "default_shift", "gershgorin_lower_bound"]


class GroundedLaplacian:
    """Solve ``L p = b`` for a positive semidefinite Laplacian with constant null space on each
    connected component (``labels``: the component of each row), grounded as in the module
    docstring: p = 0 at the first row of every component (``singular``, one flag per component,
    limits this to the components where L is singular).

    ``analysis``: an :class:`~torsion.solvers.Analysis` of L's pattern to reuse (e.g. the vertex
    graph's, shared with the heat operators); ``what`` names the matrix in errors.
    :meth:`solve` checks that b sums to zero on each grounded component (``check=True``).
    ``method="amg"``: multigrid-preconditioned CG on the same grounded matrix instead of a
    factorisation (the fallback when the factor does not fit in memory).
    """

    def __init__(self, L, labels, singular=None, analysis: Analysis | None = None, what: str = "Laplacian",
                 values=None, method: str = "direct", full=None):
        labels = np.asarray(labels, dtype=np.int64)
        if values is not None and L is None:
            # internal fast path: L given only as lower-triangle values in the analysis's pattern
            # order (``full``: a callable giving L as a matrix, for ``.L`` / ``.A`` when asked)
            if analysis is None:
                raise InputError(f"{what}: values need the analysis they are ordered for")
            n = analysis.n
            d = np.asarray(values, dtype=np.float64)[analysis.diagonal_positions]
            self._L, self._full = None, full
        else:
            L = sp.csr_matrix(L)
            n = L.shape[0]
            d = np.real(L.diagonal())
            self._L, self._full = L, None
        if labels.shape != (n,):
            raise InputError(f"{what}: need one component label per row ({n}), got {labels.shape}")
        k = int(labels.max()) + 1 if n else 0
        if k == 1:
            first = np.zeros(1, np.int64)
        else:
            first = np.full(k, n, np.int64)
            np.minimum.at(first, labels, np.arange(n))
        self.singular = np.ones(k, bool) if singular is None else np.asarray(singular, bool)
        if self.singular.shape != (k,):
            raise InputError(f"{what}: need one singular flag per component ({k})")
        self.grounded = g = first[self.singular]
        self.labels, self.n, self.what = labels, n, what
        scale = float(np.abs(d).mean()) if n else 1.0
        self._add = add = np.where(d[g] > 0, d[g], scale if scale > 0 else 1.0)
        self._A = None
        self.method = method
        if method == "amg":                           # the iterative fallback (no factor)
            from .iterative import AMGSolver
            self.factorization = None
            self._amg = AMGSolver(self.A, what)
        elif method != "direct":
            raise InputError(f"{what}: method must be 'direct' or 'amg', got {method!r}")
        elif values is not None:
            if analysis is None:
                raise InputError(f"{what}: values need the analysis they are ordered for")
            vals = np.array(values, dtype=np.float64)
            vals[analysis.diagonal_positions[g]] += add
            self.factorization = analysis.factor(values=vals, what=what)
        else:
            if analysis is None:
                analysis = Analysis(self.A, what)
            self.factorization = analysis.factor(self.A, what=what)
        self.analysis = analysis
        self._ground_of_row = None
        if g.size:
            if k == 1 and self.singular[0]:
                self._ground_of_row = np.zeros(n, np.int64)
                self._grounded_rows = slice(None)
            else:
                gr = np.full(k, -1, np.int64)
                gr[self.singular] = g
                self._ground_of_row = gr[labels]
                self._grounded_rows = np.flatnonzero(self._ground_of_row >= 0)

    @property
    def L(self) -> sp.csr_matrix:
        """The Laplacian (CSR)."""
        if self._L is None:
            self._L = sp.csr_matrix(self._full()) if self._full is not None else \
                self.analysis.full_matrix(np.asarray(self.factorization._values)) - \
                sp.csr_matrix((self._add, (self.grounded, self.grounded)), shape=(self.n, self.n))
        return self._L

    @property
    def A(self) -> sp.csr_matrix:
        """The grounded matrix L + Σ L_gg e_g e_gᵀ that is factored."""
        if self._A is None:
            self._A = _add_to_diagonal(self.L, self.grounded, self._add)
        return self._A

    def solve(self, b, check: bool = True, atol: float = 1e-8, tile: bool = False, order: str = "C",
              overwrite_b: bool = False, ground: bool = True) -> np.ndarray:
        """The grounded solution for b (n,) or (n, k) (each column on its own: its AMG tolerance;
        ``tile``, ``order`` and ``overwrite_b`` as in :meth:`~torsion.solvers.Factorization.solve`);
        ``check``: every column must sum to zero (to ``atol``) on each component.  ``ground=False``:
        a solution up to a constant per component (the factored one, without the pass that makes
        it exactly 0 at the grounded vertices — for callers that subtract their own reference
        value on a connected mesh)."""
        b = np.asarray(b, dtype=np.float64)
        if check:
            k = self.singular.size
            bb = b if b.ndim == 2 else b[:, None]
            sums = np.stack([np.bincount(self.labels, weights=bb[:, c], minlength=k)
                             for c in range(bb.shape[1])], axis=1)[self.singular]
            scale = np.abs(bb).sum(axis=0) + 1e-300
            if np.any(np.abs(sums) > atol * np.maximum(scale, 1.0)):
                raise InputError(f"{self.what}: right-hand side does not sum to zero on every component; "
                                 f"the Poisson problem has no solution (sums {sums.ravel()[:4]})")
        if self.method == "amg":
            # each column to 1e-10 of its own largest entry (a column's result does not depend on
            # the other columns of the block)
            x = self._amg.solve(b, tol=1e-10 * np.maximum(np.abs(b).max(axis=0, initial=0.0), 1e-300))
            x = np.asarray(x, order=order)
        else:
            x = self.factorization.solve(b, tile=tile, order=order, overwrite_b=overwrite_b)
        if self._ground_of_row is not None and (ground or self.singular.size > 1):   # p = 0 at the grounded rows
            rows = self._grounded_rows
            if isinstance(rows, slice):              # one grounded component: a constant shift
                x -= x[self.grounded[0]] if x.ndim == 1 else x[self.grounded[0]][None, :]
            else:
                x[rows] -= x[self._ground_of_row[rows]]
        return x


def _add_to_diagonal(L: sp.csr_matrix, rows: np.ndarray, vals: np.ndarray) -> sp.csr_matrix:
    """L + Σ vals_k e_r e_rᵀ (r = rows_k) keeping L's pattern when its diagonal entries are stored."""
    A = L.copy()
    if not A.has_sorted_indices:
        A.sort_indices()
    pos = np.empty(rows.size, np.int64)
    for k, r in enumerate(rows):                      # one entry per grounded component: few
        lo, hi = A.indptr[r], A.indptr[r + 1]
        pos[k] = lo + np.searchsorted(A.indices[lo:hi], r)
    ok = (pos < A.indptr[rows + 1]) & (A.indices[np.minimum(pos, A.indices.size - 1)] == rows) if rows.size else pos
    if rows.size and not np.all(ok):
        return (L + sp.csr_matrix((vals, (rows, rows)), shape=L.shape)).tocsr()
    A.data = A.data.astype(np.result_type(A.data, vals))
    A.data[pos] += vals
    return A


def gershgorin_lower_bound(L, Md) -> float:
    """A lower bound of the smallest eigenvalue of L u = λ M u (L Hermitian, M = diag(Md) > 0):
    Gershgorin's theorem applied to M^{-1/2} L M^{-1/2}."""
    L = sp.csr_matrix(L)
    Md = np.asarray(Md, dtype=np.float64)
    s = 1.0 / np.sqrt(Md)
    C = L.tocoo()
    off = C.row != C.col
    radius = np.bincount(C.row[off], weights=np.abs(C.data[off]) * s[C.row[off]] * s[C.col[off]],
                         minlength=L.shape[0])
    d = np.real(L.diagonal()) / Md
    return float(np.min(d - radius))


def default_shift(L, Md, eps_rel: float = 1e-8) -> float:
    """ε = eps_rel · tr L / tr M (> 0; a scale-free tiny shift); eps_rel · Σ|L_ij| / tr M where the
    trace is not positive.  L = 0 (no coupling at all: every component a single face) has no scale
    of its own: ε = 1 / mean(M), which makes A = L + εM = M / mean(M) (any ε > 0 is exact there)."""
    trM = float(np.sum(Md))
    trL = float(np.real(L.diagonal()).sum())
    eps = eps_rel * max(trL, 0.0) / trM
    if not eps > 0:
        eps = eps_rel * float(abs(L).sum()) / trM
    if not eps > 0:
        eps = len(Md) / trM
    return eps if (eps > 0 and np.isfinite(eps)) else eps_rel


def shifted_values(analysis: Analysis, lower: np.ndarray, Md, sigma: float) -> np.ndarray:
    """The lower-triangle values of L − σM in ``analysis``'s pattern, from those of L (``lower``,
    :meth:`Analysis.from_lower` order) and the diagonal Md of M: L_ii − σ M_i on the diagonal,
    the other entries as they are — the same floating-point operations, hence the same bits, as
    assembling ``L − sp.diags(σ Md)`` and taking its lower triangle."""
    v = np.array(lower, dtype=np.result_type(lower, np.float64))
    v[analysis.diagonal_positions] -= sigma * np.asarray(Md, np.float64)
    return v


def shifted_factor(L, Md, *, what: str = "eigenproblem", eps_rel: float = 1e-8, analysis: Analysis | None = None,
                   A0=None, lower=None):
    """(factorisation of A = L − σM, σ) with A positive definite and σ below the smallest
    eigenvalue of L u = λ M u (module docstring).  ``Md``: the diagonal of M (> 0); ``A0``: the
    matrix L + εM (ε = :func:`default_shift`) when the caller has formed (and analysed) it;
    ``lower``: instead, the lower-triangle values of L in ``analysis``'s pattern (an analysis
    made by :meth:`Analysis.from_lower` of :func:`.checks.hermitian_lower` (L)): every L − σM is then
    formed on those values (:func:`shifted_values`), no sparse matrix is assembled."""
    L = sp.csr_matrix(L)
    Md = np.asarray(Md, dtype=np.float64)
    if Md.shape != (L.shape[0],) or not np.all(Md > 0) or not np.all(np.isfinite(Md)):
        bad = np.flatnonzero(~(Md > 0) | ~np.isfinite(Md))
        raise InputError(f"{what}: the mass matrix must be positive" +
                         (f" (row {int(bad[0])} is {Md[bad[0]]:.3g})" if bad.size else ""))
    if lower is not None and analysis is None:
        raise InputError(f"{what}: lower-triangle values need the analysis of their pattern")
    eps = default_shift(L, Md, eps_rel)
    sigma = -eps

    def attempt(s, A=None):
        if lower is not None:
            return analysis.factor(values=shifted_values(analysis, lower, Md, s), what=what, indefinite="raise")
        return analysis.factor((L - sp.diags(s * Md)).tocsr() if A is None else A, what=what, indefinite="raise")

    if lower is None:
        A0 = (L + sp.diags(eps * Md)).tocsr() if A0 is None else A0
        if analysis is None:
            analysis = Analysis(A0, what, hermitian_check=False)
    try:
        return attempt(sigma, A0), sigma
    except NotPositiveDefinite:
        pass
    lb = gershgorin_lower_bound(L, Md)
    sigma = min(lb, -eps) - max(abs(lb), eps) * 1e-6
    try:
        return attempt(sigma), sigma
    except NotPositiveDefinite as exc:
        raise SolverError(f"{what}: L − σM is not positive definite even below the Gershgorin bound "
                          f"(σ = {sigma:.3g}); the matrix is not Hermitian or has non-finite entries",
                          kind="not_positive_definite", row=exc.row) from None
