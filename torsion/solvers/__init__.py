"""The solver layer: every sparse factorisation and iterative solve of the library goes through
here; no other module imports CHOLMOD (cvxopt), cholespy, SuperLU or pyamg.

Pieces (one idea per module)
----------------------------
* :mod:`.checks` — a native solver never sees a matrix it cannot take: square, non-empty,
  finite, symmetric/Hermitian, positive diagonal — refused with an :class:`InputError` naming
  the row otherwise.
* :mod:`.backend` — CHOLMOD through cvxopt (default) or the permissive cholespy + SuperLU
  pair; ``TORSION_SOLVER_BACKEND=scipy`` or :func:`set_backend` / :func:`use_backend`.
* :mod:`.cholmod` / :mod:`.libcholmod` — CHOLMOD reached through a ctypes binding to the
  wheel's own library (one symbolic analysis copied per factorisation, no conversions), used
  only after a self-test in a child process proved it safe (cached verdict), else through
  cvxopt's Python API; ``TORSION_CHOLMOD_NATIVE=0`` or ``libcholmod.use_native(False)``
  switch the binding off.  :mod:`.permissive` — the cholespy + SuperLU backend.
* :mod:`.factor` — :class:`Analysis` (ordering + predicted factor size of one sparsity
  pattern, shared by all matrices with that pattern, real or complex) and
  :class:`Factorization` (``solve(B)`` for many columns; exact power-of-two scaling; residual
  check with iterative refinement; :class:`~torsion.errors.SolverError` on failure).
* :mod:`.semidefinite` — :class:`GroundedLaplacian` (Poisson problems: L + L_gg e_g e_gᵀ keeps
  the pattern and gives exactly the grounded solution) and :func:`shifted_factor` (eigenproblems:
  L − σM with σ below the spectrum, Gershgorin when L is numerically indefinite).
* :mod:`.policy` — direct whenever the predicted factors fit the memory budget, else iterate.
* :mod:`.iterative` — multigrid (pyamg) preconditioners and CG for the iterative fallbacks.
* :mod:`.eigen` — shift-invert block Lanczos for the smallest eigenpair of every component of
  ``L u = λ M u`` on a factor of L − σM (the optimal fields' eigen-solve; deterministic, exact
  power-of-two units).

Why CHOLMOD, and the licence
----------------------------
The candidates were compared on the vector heat operator M + tL∇ (complex Hermitian) and the
scalar M + tL, factor + one solve, one thread (coordinator's measurements and PERF.md):

=================  ===================  =============  =====================  ========================
faces              cvxopt.cholmod (z)   cvxopt (real)  cholespy (real)        pypardiso (real, MKL)
=================  ===================  =============  =====================  ========================
20k                0.024 s              0.015 s        0.058 s                0.21 s
82k                0.18 s               0.097 s        0.32 s                 0.38 s
328k               1.17 s               0.58 s         2.13 s                 1.30 s
=================  ===================  =============  =====================  ========================

SciPy's complex SuperLU took 0.41 / 2.98 / 39.4 s.  Only CHOLMOD factors complex Hermitian
matrices directly (pypardiso's wrapper is real-only, ~200 MB of MKL, x86-64 only;
scikit-sparse and python-mumps do not build here).  cvxopt 1.3 installs from wheels with
SuiteSparse inside (no compiler, no system library); kvxopt carries the same CHOLMOD 3.0.6.
Its ordering is AMD (no METIS in the wheel).  Its BLAS is single-threaded: no threads, no
reliance on a second core.

Measured on the way (one thread, jittered icospheres): a METIS nested-dissection ordering
(pymetis, passed to CHOLMOD as the given permutation) makes the vector heat operator's factor
40 % smaller and its factorisation 4× cheaper in flops at 1.3M faces, but the ordering itself
takes 5 s there (1.2 s at 328k) and the solves are not faster, on the face graph either — so
AMD stays, and pymetis is not a dependency.  No subnormal numbers are stored in the factors at
1.3M faces, and the factorisation time does not depend on the matrix's power-of-two scale
(8.0–9.6 s from 2^−300 to 2^600); PERF.md's doubling did not reproduce.

cvxopt is **GPL-3.0-or-later** and CHOLMOD's Supernodal module is GPL; this library is MIT.
So cvxopt is an *optional* dependency (extra ``fast``): a user who cannot accept the GPL
uninstalls it (or never installs it) and every function still runs on the permissive backend
(cholespy BSD-3, SciPy BSD-3), selected automatically when cvxopt does not import and
selectable with ``TORSION_SOLVER_BACKEND=scipy``.  The test suite runs on both.

Internal API for the algorithms built on this layer (heat toolbox, aligned fields)
--------------------------------------------------------------------------------------
``an = Analysis(A, what)`` once per sparsity pattern (or ``Analysis.from_lower(lower, what)``
for an assembled pattern); ``F = an.factor(A)`` / ``an.factor(values=v, full=A)`` for each
matrix on it; ``F.solve(B)`` for any number of columns (complex B with a real factor is fine);
``an.predicted_bytes(dtype)`` + :func:`fits_in_memory` to choose direct vs iterative;
``with shared_analyses(): ...`` around a sequence of solves whose matrices share patterns (each
pattern analysed once; bit-identical);
``GroundedLaplacian(L, labels, analysis=an)`` for Poisson problems; ``shifted_factor(L, Md)``
for the inverse iteration of a smallest eigenpair.  :class:`torsion.heat.VectorHeatSolver`
shows the pattern: the complex vector heat operator, the scalar heat operator and the
grounded Poisson matrix on the vertex graph share one :class:`Analysis`.
"""

from __future__ import annotations

from ..errors import SolverError
from .backend import (BACKENDS, NotPositiveDefinite, available_backends, get_backend, set_backend,
                      use_backend)
from .checks import check_matrix, hermitian_lower
from .factor import COLUMN_TILES, Analysis, Factorization, analyze, factor, shared_analyses
from .iterative import AMGPreconditioner, AMGSolver, pcg
from .policy import fits_in_memory, memory_budget, set_memory_budget
from .semidefinite import GroundedLaplacian, default_shift, gershgorin_lower_bound, shifted_factor, shifted_values

__all__ = ["Analysis", "Factorization", "analyze", "factor", "shared_analyses", "COLUMN_TILES", "check_matrix", "hermitian_lower",
           "GroundedLaplacian", "shifted_factor", "shifted_values", "default_shift", "gershgorin_lower_bound", "AMGPreconditioner", "AMGSolver", "pcg", "SPDSolver",
           "memory_budget", "set_memory_budget", "fits_in_memory", "BACKENDS", "available_backends",
           "get_backend", "set_backend", "use_backend", "NotPositiveDefinite", "SolverError", "ComplexSolver"]


class SPDSolver:
    """``SPDSolver(A).solve(b)``: factor a symmetric positive-definite matrix once, solve many
    right-hand sides (kept for the 0.1 API; :func:`factor` is the same with more options).
    The matrix is checked first (:func:`check_matrix`: a zero matrix is refused, issue 10)."""

    def __init__(self, A):
        self._f = factor(A, "matrix")
        self.n = self._f.n

    def solve(self, b):
        return self._f.solve(b)


class ComplexSolver:
    """``ComplexSolver(A).solve(b)`` (the 0.1 API): a complex sparse matrix factored once.  A
    Hermitian matrix goes through :func:`factor` (Cholesky, LDLᴴ if indefinite; residual
    checked); any other square matrix through SuperLU's LU (:mod:`.permissive`).  New code:
    call :func:`factor` directly."""

    def __init__(self, A, what: str = "complex matrix"):
        import numpy as np
        import scipy.sparse as sp

        A = check_matrix(A, what, hermitian=False, definite=False).astype(np.complex128)
        asym = abs(A - A.conj().T)
        scale = float(abs(A).max()) if A.nnz else 0.0
        self.n = A.shape[0]
        if (asym.max() if asym.nnz else 0.0) <= 1e-12 * scale and np.all(A.diagonal().real > 0):
            self._f = factor(A, what)
            self._solve = self._f.solve
        else:
            from .permissive import SuperLUFactor
            lu = SuperLUFactor.general(sp.csc_matrix(A))
            self._solve = lu.solve

    def solve(self, b):
        import numpy as np
        return self._solve(np.asarray(b, dtype=np.complex128))
