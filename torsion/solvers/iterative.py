"""Iterative fallbacks for matrices whose factors do not fit in memory (:mod:`.policy`):
smoothed-aggregation multigrid (pyamg) as a preconditioner, and conjugate gradients.

* :class:`AMGPreconditioner` — one V-cycle of a smoothed-aggregation hierarchy, real
  symmetric or complex Hermitian, with an optional near-null-space candidate (the optimal
  fields pass the field parallel-transported along a spanning tree, which is what a connection
  Laplacian nearly annihilates).
* :class:`AMGSolver` — CG preconditioned by that V-cycle for a real SPD matrix, stopping on
  the largest absolute residual entry (a constraint residual in radians for trivial
  connections); ``solve`` raises :class:`~torsion.errors.SolverError` if it does not converge.

Hierarchy choices (measured in benchmarks/bench_trivial.py before CHOLMOD made the direct
path the default): up to ``RICH_ROWS`` unknowns energy-minimising prolongation with Chebyshev
(degree 2) smoothing; above, Jacobi prolongation with 'local' weighting and symmetric
Gauss–Seidel, whose set-up stays cheap at 1M+ rows.  The V-cycle is called directly (pyamg's
``aspreconditioner`` also computes two residual norms per application, ~20 % of the cycle).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from .checks import check_matrix

__all__ = ["AMGPreconditioner", "AMGSolver", "RICH_ROWS", "pcg"]

RICH_ROWS = 200_000


class AMGPreconditioner:
    """``P(r)`` ≈ A⁻¹ r by one smoothed-aggregation V-cycle (set up once)."""

    def __init__(self, A, candidate=None, *, rich: bool | None = None, what: str = "matrix", check: bool = True):
        import pyamg

        if check:
            A = check_matrix(A, what, hermitian=True, definite=True)
        A = sp.csr_matrix(A)
        self.A = A
        n = A.shape[0]
        complex_ = np.iscomplexobj(A.data)
        kw = {}
        if candidate is not None:
            kw["B"] = np.asarray(candidate, dtype=A.dtype).reshape(n, -1)
        if rich is None:
            rich = not complex_ and n <= RICH_ROWS
        if rich:
            kw.update(smooth=("energy", {"degree": 1}), presmoother=("chebyshev", {"degree": 2}),
                      postsmoother=("chebyshev", {"degree": 2}))
        elif not complex_:
            kw.update(smooth=("jacobi", {"weighting": "local"}))
        self.ml = pyamg.smoothed_aggregation_solver(A, symmetry="hermitian" if complex_ else "symmetric",
                                                    max_coarse=500, **kw)
        cycle = getattr(self.ml, "_MultilevelSolver__solve", None)
        if cycle is not None and len(self.ml.levels) > 1:
            def vcycle(r):
                x = np.zeros_like(r)
                cycle(0, x, r, "V")
                return x
            self._apply = vcycle
        else:                                           # other pyamg versions / one level
            P = self.ml.aspreconditioner(cycle="V")
            self._apply = lambda r: P @ r

    def __call__(self, r):
        return self._apply(r)


class AMGSolver:
    """Conjugate gradients preconditioned by :class:`AMGPreconditioner` for a real SPD matrix.

    ``solve(b, tol, x0, maxiter)`` stops when max |b − A x| ≤ ``tol`` (confirmed on the true
    residual); ``last_iterations`` holds the count.  Columns of a 2-D ``b`` are solved in turn,
    each to its own ``tol`` when ``tol`` is one number per column.
    """

    def __init__(self, A, what: str = "matrix"):
        self.A = check_matrix(A, what, hermitian=True, definite=True).tocsr()
        self.what = what
        self.M = AMGPreconditioner(self.A, check=False)
        self.last_iterations = 0

    def solve(self, b, tol: float = 1e-10, x0=None, maxiter: int = 1000) -> np.ndarray:
        b = np.asarray(b, dtype=float)
        if b.ndim == 2:
            tols = np.broadcast_to(np.asarray(tol, dtype=float), (b.shape[1],))
            return np.stack([self.solve(b[:, j], float(tols[j])) for j in range(b.shape[1])], axis=1)
        A = self.A
        x, it, res = pcg(A, b, self.M, tol, maxiter, x0=x0)
        self.last_iterations = it
        if not (res <= 10 * tol):
            raise SolverError(f"{self.what}: multigrid-preconditioned CG did not converge (residual {res:.2e} "
                              f"after {it} iterations; tolerance {tol:g})", kind="not_converged")
        return x


def pcg(A, b, P, atol: float, maxiter: int, x0=None):
    """Preconditioned conjugate gradients for symmetric / Hermitian positive definite ``A``, real
    or complex (inner products ⟨r, z⟩ = Re(rᴴz)): ``(x, iterations, ‖b − Ax‖∞)``.  Stops when
    the recurred residual and then the true one are ≤ ``atol`` (max norm), after ``maxiter``
    steps, or when pᴴAp is not positive and finite (A not definite to round-off); the caller
    judges the returned residual."""
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=b.dtype)
    r = b - A @ x if x0 is not None else b.copy()
    it = 0
    if np.abs(r).max(initial=0.0) <= atol:
        return x, 0, float(np.abs(r).max(initial=0.0))
    z = P(r)
    p = z.copy()
    rz = np.vdot(r, z).real
    while it < maxiter:
        it += 1
        Ap = A @ p
        pAp = np.vdot(p, Ap).real
        if not (pAp > 0 and np.isfinite(pAp)):
            break
        a = rz / pAp
        x += a * p
        r -= a * Ap
        if np.abs(r).max() <= atol:
            r = b - A @ x                       # confirm with the true residual
            if np.abs(r).max() <= atol:
                break
        z = P(r)
        rz_new = np.vdot(r, z).real
        p = z + (rz_new / rz) * p
        rz = rz_new
    return x, it, float(np.abs(b - A @ x).max())
