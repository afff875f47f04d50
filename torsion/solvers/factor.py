"""Factor once, solve many times: the front of the solver layer.

:class:`Analysis` — the symbolic analysis of one sparsity pattern (fill-reducing ordering,
predicted factor size), shared by every matrix with that pattern.  :class:`Factorization` —
one numeric factorisation; :meth:`Factorization.solve` takes a vector or the columns of a
matrix, real or complex, and checks its own residual.

Positive definiteness (``indefinite=``)
---------------------------------------
Every factorisation is first tried as Cholesky LLᴴ (CHOLMOD supernodal; cholespy).  A matrix
that is positive definite in exact arithmetic can fail that on real meshes (cotan weights of
1e10 beside 1 on slivers, a matrix that is only semidefinite up to round-off).  With
``indefinite="ldl"`` (default) such a matrix is then factored as LDLᴴ (CHOLMOD simplicial;
SciPy SuperLU on the permissive backend), which accepts indefinite matrices, and the residual
check below decides whether the result is good; ``indefinite="raise"`` raises
:class:`~torsion.solvers.NotPositiveDefinite` instead (the eigen-solvers use it to pick a
shift, :mod:`.semidefinite`).  A zero pivot or a residual that refinement cannot fix raises
:class:`~torsion.errors.SolverError` naming the matrix and the row — never a native crash,
never NaN.

Scaling (exact, powers of two)
------------------------------
The matrix is multiplied by 2^e so that its largest diagonal entry is about 2^300 before it is
factored, and each right-hand-side column by 2^f so that its largest entry is about 2^600
(any magnitude: no 2^f is formed when it would overflow).  Both are exact (no rounding), so a
matrix or a mesh scaled by a power of two gives bit-for-bit scaled results, matrices with
entries of 1e±200 work, and a solution that spans up to ~390 decades below its largest entry
(the far field of a heat kernel) stays in the normal range inside the solve; ``scale=`` folds
a further factor into the single unscaling step, so that callers who want *directions* of
such solutions get them above the subnormal range.  (PERF.md reported that subnormal entries
doubled the factorisation time at 1.3M faces; measured again here, one thread, the vector
heat operator at 1.3M faces factors in 8.0–9.6 s whatever the exponent, from 2^−300 to
2^600: the scaling is for range, not speed.)

Residual check and refinement
-----------------------------
The normwise backward error of every column, η = ‖b − A x‖∞ / (‖A‖∞ ‖x‖∞ + ‖b‖∞), is
computed with one sparse product (from the lower triangle the factor was made of, or from the
``full`` matrix a caller gives).  Above ``REFINE_ABOVE`` (1e-12) up to two steps of iterative
refinement are taken; above ``FAIL_ABOVE`` (1e-8) afterwards, or any non-finite value, raises
:class:`~torsion.errors.SolverError`.  *When* (``check=``):

* ``"auto"`` (default): the **first** solve of every factorisation is checked.  Cholesky is
  backward stable with a bound that does not depend on the right-hand side (the computed x
  solves (A + ΔA) x = b with ‖ΔA‖ ≤ c n u ‖A‖, Higham 2002, Thm. 10.4), so once a first solve of
  an LLᴴ factor passed *without* refinement, later solves check only that every entry of the
  solution is finite (one pass over it; η is not recomputed — ``last_checked`` says so).  An
  LDLᴴ factor (no such bound: no pivoting), or one whose check needed refinement, is checked on
  every solve.
* ``True``: every solve is checked (cost: one sparse product per solve, 5–10 % of the
  triangular solves on the meshes measured, 40 % on the smallest).
* ``False``: nothing is checked (internal callers whose iteration measures its own residual:
  the eigen-solvers, the preconditioners).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, SolverError
from .backend import NotPositiveDefinite, get_backend
from .checks import check_matrix, lower_triangle

__all__ = ["Analysis", "Factorization", "analyze", "factor", "REFINE_ABOVE", "FAIL_ABOVE"]

REFINE_ABOVE = 1e-12
FAIL_ABOVE = 1e-8
_MATRIX_EXP = 300          # the matrix is scaled so that max |diag| ≈ 2^300
_RHS_EXP = 600             # each right-hand-side column so that max |b| ≈ 2^600


def _pow2_exponent(x: float) -> int:
    """e with 2^(e−1) ≤ x < 2^e (x > 0)."""
    return int(np.frexp(x)[1])


class Analysis:
    """Symbolic analysis of one sparsity pattern (square, Hermitian pattern; the lower triangle
    and the full diagonal are what the backends read).

    ``Analysis(A, what=...)`` analyses the pattern of ``A`` (checked: square, non-empty, finite,
    symmetric/Hermitian).  Then :meth:`factor` factors ``A`` or any matrix with the same
    pattern, real or complex, reusing the ordering.  ``predicted_bytes(dtype)`` is the memory
    of one factor, known before any numeric work (:mod:`.policy`).

    Internal fast path: ``Analysis.from_lower(lower, what)`` takes a trusted lower-triangular
    CSC pattern (sorted, full diagonal) and :meth:`factor` then takes ``values=`` in that
    pattern's order (no pattern comparison, no sparse re-assembly).
    """

    def __init__(self, A=None, what: str = "matrix", backend: str | None = None, *, hermitian_check: bool = True,
                 dtype=None, _lower=None):
        self._source = None
        if _lower is None:
            src = A
            A = check_matrix(A, what, hermitian=hermitian_check, definite=False)
            _lower = lower_triangle(A)
            self._source = (src, _lower.data)               # factor(A) of this very matrix: no re-check
            if dtype is None:
                dtype = A.dtype
        self.what = what
        self.n = _lower.shape[0]
        self._indptr = _lower.indptr
        self._indices = _lower.indices
        self._diag_pos = None
        self.backend = backend or get_backend()
        dtype = np.dtype(np.float64 if dtype is None else dtype)
        if self.backend == "cholmod":
            from .cholmod import cholmod_symbolic
            self._sym = cholmod_symbolic(_lower.indptr, _lower.indices, self.n, dtype)
        else:
            from .permissive import ScipySymbolic
            pattern = sp.csc_matrix((np.ones(_lower.nnz), _lower.indices, _lower.indptr), shape=_lower.shape)
            self._sym = ScipySymbolic(pattern, dtype)
        #: True when CHOLMOD is called through the verified ctypes binding (:mod:`.libcholmod`),
        #: False through cvxopt's API or on the permissive backend
        self.native = bool(getattr(self._sym, "native", False))

    @classmethod
    def from_lower(cls, lower: sp.csc_matrix, what: str = "matrix", backend: str | None = None,
                   dtype=np.float64) -> "Analysis":
        """The analysis of an assembled lower-triangular pattern (sorted CSC with every diagonal
        entry); ``dtype``: that of the first matrix to be factored (its symbolic factor is reused)."""
        return cls(None, what, backend, dtype=dtype, _lower=lower)

    # -------------------------------------------------------------- what the analysis knows
    @property
    def nnz_factor(self) -> int:
        """Entries of the Cholesky factor L (exact with CHOLMOD, a model on the permissive backend)."""
        return self._sym.lnz

    @property
    def flops(self) -> float:
        """Σ_j c_j² over the column counts of L: the factorisation's multiply-adds, up to a constant."""
        return self._sym.flops

    @property
    def exact(self) -> bool:
        """Whether the sizes come from a symbolic factorisation (True) or a fill model."""
        return bool(self._sym.exact)

    @property
    def permutation(self):
        """The fill-reducing ordering (None when the backend does not expose it)."""
        return self._sym.perm

    def predicted_bytes(self, dtype=np.float64) -> int:
        """Memory of one numeric factor of this pattern with entries of ``dtype``."""
        return self._sym.predicted_bytes(np.dtype(dtype).kind == "c")

    @property
    def diagonal_positions(self) -> np.ndarray:
        """Index of each diagonal entry in the lower-triangle values (pattern order)."""
        if self._diag_pos is None:
            cols = np.repeat(np.arange(self.n), np.diff(self._indptr))
            self._diag_pos = np.flatnonzero(self._indices == cols)
        return self._diag_pos

    def lower_values(self, A) -> np.ndarray:
        """The lower-triangle values of ``A`` in this pattern's order; InputError when ``A``
        has another pattern (entries outside it)."""
        A = check_matrix(A, self.what, hermitian=True, definite=False)
        lower = lower_triangle(A)
        if lower.shape[0] != self.n or not (np.array_equal(lower.indptr, self._indptr)
                                            and np.array_equal(lower.indices, self._indices)):
            raise InputError(f"{self.what}: the matrix does not have the sparsity pattern this analysis was "
                             "made for")
        return lower.data

    def full_matrix(self, values: np.ndarray) -> sp.csr_matrix:
        """The full Hermitian matrix from lower-triangle values (for products)."""
        L = sp.csc_matrix((values, self._indices, self._indptr), shape=(self.n, self.n))
        d = values[self.diagonal_positions]
        return (L + L.conj().T - sp.diags(d)).tocsr()

    def lower_matrix(self, values: np.ndarray) -> sp.csc_matrix:
        """The lower triangle (CSC, this pattern) with these values — no copy of the arrays."""
        L = sp.csc_matrix((values, self._indices, self._indptr), shape=(self.n, self.n), copy=False)
        L.has_sorted_indices = True
        return L

    # -------------------------------------------------------------- numeric factorisation
    def factor(self, A=None, *, values=None, full=None, what: str | None = None, indefinite: str = "ldl",
               check="auto") -> "Factorization":
        """Factor ``A`` (same pattern) — or, internally, lower-triangle ``values`` in pattern order
        (``full``: a matrix to check residuals against instead of the one the values give).

        ``indefinite``: ``"ldl"`` (LLᴴ, then LDLᴴ if that fails) or ``"raise"`` (module docstring).
        ``check``: when solves check their residual by default (``"auto"``, ``True``, ``False``;
        module docstring).
        """
        what = what or self.what
        if indefinite not in ("ldl", "raise"):
            raise InputError(f"indefinite must be 'ldl' or 'raise', got {indefinite!r}")
        if check not in ("auto", True, False):
            raise InputError(f"check must be 'auto', True or False, got {check!r}")
        if values is None:
            if A is None:
                raise InputError("factor needs a matrix (or values in the pattern's order)")
            if self._source is not None and A is self._source[0]:
                _, values = self._source
            else:
                values = self.lower_values(A)
        self._source = None                                 # release the analysed matrix
        values = np.asarray(values)
        if values.shape != (self._indices.size,):
            raise InputError(f"{what}: expected {self._indices.size} lower-triangle values, got {values.shape}")
        d = values[self.diagonal_positions]
        if np.iscomplexobj(d):
            d = d.real
        if not np.all(np.isfinite(values)):
            raise InputError(f"{what} has NaN or infinite entries")
        dmax = float(np.abs(d).max()) if d.size else 0.0
        if not dmax > 0:
            raise InputError(f"{what} has an all-zero diagonal: not a definite matrix")
        e = _MATRIX_EXP - _pow2_exponent(dmax)
        scaled = values * np.ldexp(1.0, e) if abs(e) < 1000 else _times_pow2(values[:, None], np.array([e]))[:, 0]
        kind = None
        try:
            native = self._sym.numeric(scaled, ldl=False)
        except NotPositiveDefinite as exc:
            if indefinite == "raise":
                raise NotPositiveDefinite(exc.row, f"{what} is not positive definite (Cholesky pivot ≤ 0"
                                          + (f" at row {exc.row})" if exc.row is not None else ")")) from None
            try:
                native = self._sym.numeric(scaled, ldl=True)
            except SolverError as exc2:
                raise SolverError(f"{what} is singular" + (f" (zero pivot at row {exc2.row})" if exc2.row is not None
                                                            else "") + " and cannot be factored",
                                  kind="singular", row=exc2.row) from None
            kind = native.kind + " (not positive definite as LLᴴ)"
        if full is not None:
            full = sp.csr_matrix(full)
        return Factorization(native, values, full, e, what, kind or native.kind, check, self)


class Factorization:
    """One numeric factorisation: ``solve(B)`` = A⁻¹B for a vector or the columns of a matrix.

    Attributes: ``n``, ``dtype`` (of the factor), ``kind`` (e.g. "LLᴴ (CHOLMOD supernodal)"),
    ``backend``, ``analysis``, ``check`` (the residual policy, module docstring),
    ``last_backward_error`` (per column of the last checked solve), ``last_refinements``,
    ``last_checked`` (whether the last solve computed its backward error), ``A`` (the full
    matrix, assembled on first use).
    """

    def __init__(self, native, values: np.ndarray, full, exp: int, what: str, kind: str, check,
                 analysis: Analysis):
        self._native = native
        self._values = values
        self._full = full
        self._exp = exp
        self.what = what
        self.kind = kind
        self.check = check
        self.analysis = analysis
        self.n = analysis.n
        self.dtype = np.dtype(native.dtype)
        self.backend = native.backend
        self._norm = None
        self._lower = None
        self._trusted = False           # "auto": a first solve passed without refinement
        self.last_backward_error = None
        self.last_refinements = 0
        self.last_checked = False

    @property
    def A(self) -> sp.csr_matrix:
        """The matrix that was factored (or the ``full`` one residuals are checked against)."""
        if self._full is None:
            self._full = self.analysis.full_matrix(self._values)
        return self._full

    @property
    def is_complex(self) -> bool:
        return self.dtype.kind == "c"

    def _matvec(self, X: np.ndarray) -> np.ndarray:
        """A X, from the lower triangle (A = Lo + Loᴴ − diag) unless a full matrix was given."""
        if self._full is not None:
            return self._full @ X
        if self._lower is None:
            self._lower = self.analysis.lower_matrix(self._values)
        Lo = self._lower
        Y = Lo @ X
        if np.iscomplexobj(self._values):
            Y += (Lo.T @ X.conj()).conj()
        else:
            Y += Lo.T @ X
        Y -= self._values[self.analysis.diagonal_positions].reshape(-1, *([1] * (X.ndim - 1))) * X
        return Y

    def _inf_norm(self) -> float:
        """‖A‖∞ (computed once)."""
        if self._norm is None:
            if self._full is not None:
                self._norm = float(np.asarray(abs(self._full).sum(axis=1)).max()) if self._full.nnz else 0.0
            else:
                an = self.analysis
                a = np.abs(self._values)
                rows = (np.bincount(an._indices, weights=a, minlength=self.n) + np.add.reduceat(a, an._indptr[:-1])
                        - a[an.diagonal_positions])
                self._norm = float(rows.max())
        return self._norm

    def solve(self, B, *, scale: float = 1.0, check=None) -> np.ndarray:
        """``scale · A⁻¹ B`` for ``B`` of shape (n,) or (n, k), real or complex (a complex B with a
        real factor solves real and imaginary parts).  ``check``: this solve's residual policy
        (default: the factorisation's; module docstring)."""
        B = np.asarray(B)
        one = B.ndim == 1
        if B.shape[0] != self.n or B.ndim not in (1, 2):
            raise InputError(f"{self.what}: right-hand side must have {self.n} rows, got shape {B.shape}")
        if B.dtype.kind not in "fciu b":
            raise InputError(f"{self.what}: right-hand side must be numeric, got dtype {B.dtype}")
        B2 = B.reshape(self.n, -1)
        if B2.shape[1] == 0:
            return np.zeros(B.shape, np.result_type(B.dtype, self.dtype))
        check = self.check if check is None else check
        if check == "auto":
            check = not self._trusted
        cplx_in = np.iscomplexobj(B2)
        if cplx_in and not self.is_complex:
            R = np.ascontiguousarray(B2, dtype=np.complex128).view(np.float64)     # (n, 2k)
            X = self._solve(R, scale, check)
            X = np.ascontiguousarray(X).view(np.complex128)
        else:
            X = self._solve(B2.astype(self.dtype, copy=False), scale, check)
        return X[:, 0] if one else X

    def _solve(self, B: np.ndarray, scale: float, check: bool) -> np.ndarray:
        # column magnitudes (max |Re|, |Im| for complex: within √2 of max |b|, enough for a power of two)
        if B.dtype == np.complex128:
            # reduced along each column's contiguous float view: (k, 2n), not (n, 2k) along axis 0,
            # which took 1.8 ms instead of 0.1 ms for one column of 82k
            cmax = np.abs(np.asfortranarray(B).T.view(np.float64)).max(axis=1)
        else:
            cmax = np.abs(B).max(axis=0)
        if not np.isfinite(cmax).all():
            raise InputError(f"{self.what}: right-hand side has NaN or infinite values")
        # × 2^f per column (exact: a power of two; f may exceed the float range of 2^f itself)
        f = _RHS_EXP - np.frexp(np.where(cmax > 0, cmax, 1.0))[1]
        Bi = _times_pow2(B, f)
        Xi = self._native.solve(Bi)
        self.last_checked = bool(check)
        if check:
            Xi = self._checked(Bi, Xi)
            if self.check == "auto" and self.last_refinements == 0 and self.kind.startswith("LL"):
                self._trusted = True
        elif not np.isfinite(Xi).all():
            raise SolverError(f"{self.what}: the solve produced NaN or infinite values ({self.kind})",
                              kind="non_finite")
        # x = scale · 2^{e − f} x_int, with scale = m 2^k folded into the exponent first (so that a
        # large scale lifts a far field that 2^{e − f} alone would push below the normal range)
        if scale == 1.0:
            out = _times_pow2(Xi, self._exp - f)
        else:
            m, k = np.frexp(scale)
            out = _times_pow2(Xi, self._exp - f + int(k) - 1)
            if m != 0.5:
                out *= 2.0 * m
        return out if out.flags.c_contiguous else np.ascontiguousarray(out)

    def _checked(self, Bi, Xi):
        sA = 2.0 ** self._exp
        bmax = np.abs(Bi).max(axis=0)
        norm = self._inf_norm()
        for it in range(3):
            R = Bi - sA * self._matvec(Xi)
            den = (sA * norm) * np.abs(Xi).max(axis=0) + bmax
            eta = np.abs(R).max(axis=0) / np.where(den > 0, den, 1.0)
            self.last_refinements = it
            if np.all(eta <= REFINE_ABOVE):          # (False for NaN: refined, then refused)
                break
            if it == 2 or not np.isfinite(eta).all():
                break
            Xi = Xi + self._native.solve(R)
        eta = np.where(np.isfinite(eta), eta, np.inf)
        self.last_backward_error = eta
        if not np.all(eta <= FAIL_ABOVE):
            c = int(np.argmax(eta))
            if not np.isfinite(eta[c]):
                raise SolverError(f"{self.what}: the solve produced NaN or infinite values ({self.kind})",
                                  kind="non_finite")
            raise SolverError(f"{self.what}: the solution's backward error {eta[c]:.2e} exceeds {FAIL_ABOVE:g} "
                              f"after {self.last_refinements} refinement steps ({self.kind}); the matrix is too "
                              "ill-conditioned or not definite", kind="residual")
        return Xi


def _times_pow2(X: np.ndarray, e) -> np.ndarray:
    """X · 2^e, exact, for (n, k) X and one integer exponent per column (any size: no 2^e is
    formed when it would overflow; complex X through its float view)."""
    e = np.asarray(e, dtype=np.int64)
    if np.all(np.abs(e) < 1000):                  # the common case: one multiplication
        return X * np.ldexp(1.0, e)
    if np.iscomplexobj(X):
        R = np.ascontiguousarray(X).view(np.float64)
        return np.ldexp(R, np.repeat(e, 2)).view(np.complex128)
    return np.ldexp(X, e)


def analyze(A, what: str = "matrix", backend: str | None = None) -> Analysis:
    """The symbolic analysis of ``A``'s pattern (see :class:`Analysis`)."""
    return Analysis(A, what, backend)


def factor(A, what: str = "matrix", *, indefinite: str = "ldl", check="auto",
           backend: str | None = None) -> Factorization:
    """Analyse and factor a symmetric / Hermitian matrix ``A`` (checked first: square, non-empty,
    finite, Hermitian, positive diagonal).  See the module docstring for ``indefinite``."""
    A = check_matrix(A, what, hermitian=True, definite=True)
    an = Analysis(A, what, backend)
    return an.factor(A, what=what, indefinite=indefinite, check=check)
