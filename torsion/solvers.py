"""Sparse linear solvers, factored once and reused.

* :class:`SPDSolver` — sparse Cholesky (cholespy) of a symmetric positive-definite matrix;
  factor once, then ``solve`` any number of right-hand sides (vectors or columns of a matrix).
* :class:`LUSolver` — sparse LU (scipy ``splu``, SuperLU) of a square matrix: slower than
  cholespy for an SPD matrix (1.5× to factor, 2× per solve here), but scipy releases the GIL
  while SuperLU factors, so two factorisations can run in parallel threads (cholespy holds it).
* :class:`AMGSolver` — smoothed-aggregation algebraic multigrid (pyamg) as a preconditioner for
  conjugate gradients: near-linear cost on large Poisson problems where a factorisation grows
  super-linearly (PERF.md).  Set up once, reused across solves.
* :class:`GroundedLaplacian` — the Poisson problem ``L p = b`` for a Laplacian whose null space
  is the constants on each connected component: one vertex per component is grounded
  (``p = 0`` there), which is exact when ``b`` sums to zero on each component.
* :class:`ComplexSolver` — LU (scipy ``splu``) of a complex sparse matrix (connection
  Laplacians kept complex n×n are cheaper than their real 2n×2n form, PERF.md).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import InputError

__all__ = ["SPDSolver", "LUSolver", "AMGSolver", "GroundedLaplacian", "ComplexSolver", "spd_solver"]


class SPDSolver:
    """Sparse Cholesky factorisation of a symmetric positive-definite matrix (cholespy)."""

    def __init__(self, A):
        from cholespy import CholeskySolverD, MatrixType

        A = sp.csc_matrix(A, dtype=np.float64)
        if A.shape[0] != A.shape[1]:
            raise InputError(f"matrix must be square, got {A.shape}")
        self.n = A.shape[0]
        lower = sp.tril(A, format="csc")          # cholespy reads only the lower triangle
        lower.sort_indices()
        self._solver = CholeskySolverD(self.n, lower.indptr.astype(np.int32),
                                       lower.indices.astype(np.int32),
                                       np.ascontiguousarray(lower.data), MatrixType.CSC)

    def solve(self, b) -> np.ndarray:
        b = np.ascontiguousarray(b, dtype=np.float64)
        x = np.empty_like(b)
        self._solver.solve(b, x)
        return x


class LUSolver:
    """Sparse LU factorisation (scipy ``splu``, default column ordering) of a square matrix,
    real or complex; ``solve`` takes vectors or columns of a matrix.  Factorising releases the
    GIL (parallel threads work; cholespy's :class:`SPDSolver` does not release it)."""

    def __init__(self, A):
        A = sp.csc_matrix(A)
        if A.shape[0] != A.shape[1]:
            raise InputError(f"matrix must be square, got {A.shape}")
        self.n = A.shape[0]
        self._lu = spla.splu(A)

    def solve(self, b) -> np.ndarray:
        return self._lu.solve(np.asarray(b))


class AMGSolver:
    """Conjugate gradients preconditioned by pyamg smoothed aggregation (set up once)."""

    def __init__(self, A, rtol: float = 1e-10, maxiter: int = 500):
        import pyamg

        self.A = sp.csr_matrix(A, dtype=np.float64)
        self.n = self.A.shape[0]
        self.ml = pyamg.smoothed_aggregation_solver(self.A, symmetry="symmetric", max_coarse=500)
        self.M = self.ml.aspreconditioner(cycle="V")
        self.rtol = rtol
        self.maxiter = maxiter
        self.last_iterations = 0

    def solve(self, b, x0=None) -> np.ndarray:
        b = np.asarray(b, dtype=np.float64)
        if b.ndim == 2:
            return np.stack([self.solve(b[:, k]) for k in range(b.shape[1])], axis=1)
        it = [0]

        def cb(_):
            it[0] += 1

        x, info = spla.cg(self.A, b, x0=x0, rtol=self.rtol, atol=0.0, maxiter=self.maxiter,
                          M=self.M, callback=cb)
        self.last_iterations = it[0]
        if info != 0:
            r = np.linalg.norm(b - self.A @ x) / max(np.linalg.norm(b), 1e-300)
            if r > 1e3 * self.rtol:
                raise RuntimeError(f"AMG-preconditioned CG did not converge (relative residual {r:.2e} "
                                   f"after {it[0]} iterations)")
        return x


def spd_solver(A, method: str = "auto"):
    """Factor/set up an SPD solver: ``"cholesky"``, ``"lu"``, ``"amg"``, or ``"auto"`` (AMG above 500k rows)."""
    if method == "auto":
        method = "amg" if A.shape[0] > 500_000 else "cholesky"
    if method == "cholesky":
        return SPDSolver(A)
    if method == "lu":
        return LUSolver(A)
    if method == "amg":
        return AMGSolver(A)
    raise InputError(f"unknown solver method {method!r}: choose 'auto', 'cholesky', 'lu' or 'amg'")


class GroundedLaplacian:
    """Solve ``L p = b`` for a PSD Laplacian with constant null space on each component.

    ``labels`` gives the component of each row.  The first row of every component is grounded
    (its unknown fixed to 0), making the reduced matrix SPD; ``singular`` (one flag per
    component) limits the grounding to the components where the matrix is singular; the factorisation is reused for
    every right-hand side.  ``b`` must sum to zero on each component for an exact solution —
    :meth:`solve` checks this and raises otherwise (``check=True``).
    """

    def __init__(self, L, labels, method: str = "auto", singular=None):
        L = sp.csr_matrix(L)
        labels = np.asarray(labels, dtype=np.int64)
        n = L.shape[0]
        k = int(labels.max()) + 1
        first = np.full(k, n, np.int64)
        np.minimum.at(first, labels, np.arange(n))
        if singular is not None:                       # ground only the singular components
            first = first[np.asarray(singular, bool)]
        self.singular = np.ones(k, bool) if singular is None else np.asarray(singular, bool)
        keep = np.ones(n, bool)
        keep[first] = False
        self.keep = np.flatnonzero(keep)
        self.labels = labels
        self.n = n
        self.L = L
        self.solver = spd_solver(L[self.keep][:, self.keep], method)

    def solve(self, b, check: bool = True, atol: float = 1e-8) -> np.ndarray:
        b = np.asarray(b, dtype=np.float64)
        if check:
            k = self.labels.max() + 1
            bb = b if b.ndim == 2 else b[:, None]
            sums = np.stack([np.bincount(self.labels, weights=bb[:, c], minlength=k)
                             for c in range(bb.shape[1])], axis=1)[self.singular]
            scale = np.abs(bb).sum(axis=0) + 1e-300
            if np.any(np.abs(sums) > atol * np.maximum(scale, 1.0)):
                raise InputError("right-hand side does not sum to zero on every component; "
                                 f"the Poisson problem has no solution (sums {sums.ravel()[:4]})")
        x = np.zeros(b.shape)
        x[self.keep] = self.solver.solve(b[self.keep])
        return x


class ComplexSolver:
    """LU factorisation (scipy ``splu``, default ordering) of a complex square sparse matrix."""

    def __init__(self, A):
        self.lu = spla.splu(sp.csc_matrix(A, dtype=np.complex128))

    def solve(self, b) -> np.ndarray:
        return self.lu.solve(np.asarray(b, dtype=np.complex128))
