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
such solutions get them above the subnormal range (one factor for the whole block, or one per
column: a block of right-hand sides from different sources whose far fields need different
lifts).  (PERF.md reported that subnormal entries
doubled the factorisation time at 1.3M faces; measured again here, one thread, the vector
heat operator at 1.3M faces factors in 8.0–9.6 s whatever the exponent, from 2^−300 to
2^600: the scaling is for range, not speed.)

Blocks of right-hand sides
--------------------------
A block of k columns is one native call (BLAS-3 triangular solves: at 11k faces a complex
column costs 0.40 ms in a block of 128 and 0.93 ms alone).  The BLAS kernels tile the columns,
and a column's rounding depends on its tile: measured on the vertex-graph factors, CHOLMOD's
(OpenBLAS, Zen kernels) complex solves give every column the same bits in any call whose width is a multiple
of 6 (a width-8 call computes its last 2 columns differently), its real solves in any even
width, cholespy in any multiple of 4 (real, and complex through its real 2n form).
``solve(B, tile=True)`` pads each native call (and each refinement) with zero columns to a
multiple of :data:`COLUMN_TILES` (12 for a complex factor, 4 for a real one: multiples of every
tile measured), so that a column's result is bit-for-bit the same whatever else is in the block
— what the batched heat queries use, so that a chunked run equals an unchunked one exactly.

Residual check and refinement
-----------------------------
The normwise backward error of every column, η = ‖b − A x‖∞ / (‖A‖∞ ‖x‖∞ + ‖b‖∞), is
computed with one sparse product (from the lower triangle the factor was made of, or from the
``full`` matrix a caller gives).  A column whose η is above ``REFINE_ABOVE`` (1e-12) gets up to
two steps of iterative refinement — that column alone: the other columns of the block are left
as they are, so a column's result does not depend on which columns are solved with it (a block
of K right-hand sides gives, column by column, what K one-column solves give, up to the BLAS
kernels' rounding); above ``FAIL_ABOVE`` (1e-8) afterwards, or any non-finite value, raises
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

import contextlib

import numpy as np
import scipy.sparse as sp

from .._checks import all_finite
from ..errors import InputError, SolverError
from .backend import NotPositiveDefinite, get_backend
from .checks import check_matrix, lower_triangle

__all__ = ["Analysis", "Factorization", "analyze", "factor", "shared_analyses", "REFINE_ABOVE", "FAIL_ABOVE",
           "COLUMN_TILES"]

REFINE_ABOVE = 1e-12
FAIL_ABOVE = 1e-8
#: ``solve(B, tile=True)`` pads native calls to a multiple of these many columns (complex, real
#: factor), which makes every column's result bit-for-bit independent of the other columns of
#: the block (module docstring, "Blocks of right-hand sides")
COLUMN_TILES = {"complex": 12, "real": 4}
_MATRIX_EXP = 300          # the matrix is scaled so that max |diag| ≈ 2^300
_RHS_EXP = 600             # each right-hand-side column so that max |b| ≈ 2^600


#: the open :func:`shared_analyses` scopes, innermost last: {(backend, n, nnz, dtype): [(indptr, indices, symbolic)]}
_SHARED: list = []


@contextlib.contextmanager
def shared_analyses():
    """Inside ``with shared_analyses():`` an :class:`Analysis` of a pattern already analysed in
    the scope (same backend, dtype, and the same lower-triangle ``indptr`` / ``indices``, compared
    exactly) reuses that symbolic analysis — the fill-reducing ordering and the symbolic factor,
    the deterministic result of the same computation on the same pattern, so every factor and
    solve is bit for bit what a fresh analysis gives — instead of computing it again (AMD and
    CHOLMOD's symbolic factorisation: ~60 ms at 82k rows).  For a sequence of solves on one mesh
    whose matrices share a pattern (``torsion optimal``: two fields on one intrinsic
    triangulation, two stripe patterns on one vertex graph).  The analyses are held until the
    scope closes (nested scopes: until the outermost closes, each level its own)."""
    _SHARED.append({})
    try:
        yield
    finally:
        _SHARED.pop()


def _symbolic(indptr, indices, n: int, dtype, backend: str):
    """The symbolic analysis of a lower-triangular CSC pattern on ``backend`` (reused from an open
    :func:`shared_analyses` scope when that pattern is there)."""
    key = (backend, n, int(indices.size), np.dtype(dtype).str)
    if _SHARED:
        for scope in _SHARED:
            for ip, ix, sym in scope.get(key, ()):
                if np.array_equal(ip, indptr) and np.array_equal(ix, indices):
                    return sym
    sym = _new_symbolic(indptr, indices, n, dtype, backend)
    if _SHARED:
        _SHARED[-1].setdefault(key, []).append((indptr, indices, sym))
    return sym


def _new_symbolic(indptr, indices, n: int, dtype, backend: str):
    """The backend's symbolic analysis of a lower-triangular CSC pattern (ordering + symbolic factor)."""
    if backend == "cholmod":
        from .cholmod import cholmod_symbolic
        return cholmod_symbolic(indptr, indices, n, dtype)
    from .permissive import ScipySymbolic
    pattern = sp.csc_matrix((np.ones(indices.size), indices, indptr), shape=(n, n))
    return ScipySymbolic(pattern, dtype)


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
        self._sym = _symbolic(_lower.indptr, _lower.indices, self.n, dtype, self.backend)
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

    @property
    def column_tile(self) -> int:
        """Columns per tile of ``solve(B, tile=True)`` (:data:`COLUMN_TILES`)."""
        return COLUMN_TILES["complex" if self.is_complex else "real"]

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

    def solve(self, B, *, scale=1.0, check=None, tile: bool = False, unit_rhs: bool = False,
              order: str = "C", overwrite_b: bool = False, rows=None) -> np.ndarray:
        """``scale · A⁻¹ B`` for ``B`` of shape (n,) or (n, k), real or complex (a complex B with a
        real factor solves real and imaginary parts).  ``scale``: one positive number, or one per
        column ((k,): a block whose columns need different far-field lifts).  ``check``: this
        solve's residual policy (default: the factorisation's; module docstring).  Every column
        is scaled, checked and refined on its own; with ``tile`` its bits do not depend on the other
        columns either (native calls padded to :attr:`column_tile` columns; module docstring).  ``unit_rhs``: solve
        for each column divided by the power of two 2^⌈log2 max|b|⌉ instead (exact: the solution
        of a right-hand side of unit size, for callers that use directions only — no pass over B
        is spent on it).  ``order``: the memory order of the result, "C" (default) or "F" (what a
        column-major caller — BLAS products over the columns — reads without a copy).
        ``overwrite_b``: B (a caller's temporary) may be scaled in place instead of copied.
        ``rows`` (with ``overwrite_b``): the caller's promise that B is zero outside these rows
        (impulses, one-ring right-hand sides): the column maxima and the scaling then touch
        those rows only — the same result, without two passes over a block of zeros."""
        if order not in ("C", "F"):
            raise InputError(f"{self.what}: order must be 'C' or 'F', got {order!r}")
        B = np.asarray(B)
        one = B.ndim == 1
        if B.shape[0] != self.n or B.ndim not in (1, 2):
            raise InputError(f"{self.what}: right-hand side must have {self.n} rows, got shape {B.shape}")
        if B.dtype.kind not in "fciu b":
            raise InputError(f"{self.what}: right-hand side must be numeric, got dtype {B.dtype}")
        B2 = B.reshape(self.n, -1)
        scale = _column_scales(scale, B2.shape[1], self.what)
        if B2.shape[1] == 0:
            return np.zeros(B.shape, np.result_type(B.dtype, self.dtype))
        check = self.check if check is None else check
        if check == "auto":
            check = not self._trusted
        cplx_in = np.iscomplexobj(B2)
        if not isinstance(tile, (bool, np.bool_)):
            raise InputError(f"{self.what}: tile must be True or False, got {tile!r}")
        tile = self.column_tile if tile else None
        if cplx_in and not self.is_complex:
            R = np.ascontiguousarray(B2, dtype=np.complex128).view(np.float64)     # (n, 2k)
            if unit_rhs:                       # both halves of a column at the column's own size
                raise InputError(f"{self.what}: unit_rhs needs a factor of the right-hand side's type")
            X = self._solve(R, scale if np.ndim(scale) == 0 else np.repeat(scale, 2), check, tile)
            X = np.ascontiguousarray(X).view(np.complex128)
            X = np.asfortranarray(X) if order == "F" else X
        else:
            X = self._solve(B2.astype(self.dtype, copy=False), scale, check, tile, unit_rhs, order, overwrite_b,
                            rows)
        return X[:, 0] if one else X

    def _native_solve(self, B: np.ndarray, tile: int | None) -> np.ndarray:
        """The native solve of the (n, k) block B, padded with zero columns to a multiple of
        ``tile`` (module docstring, "Blocks of right-hand sides")."""
        k = B.shape[1]
        pad = (-k) % tile if tile else 0
        if not pad:
            return self._native.solve(B)
        Bp = np.zeros((B.shape[0], k + pad), B.dtype, order="F")
        Bp[:, :k] = B
        return self._native.solve(Bp)[:, :k]

    def _solve(self, B: np.ndarray, scale, check: bool, tile: int | None = None, unit_rhs: bool = False,
               order: str = "C", overwrite: bool = False, rows=None) -> np.ndarray:
        k = B.shape[1]
        inplace = overwrite and B.flags.f_contiguous
        if rows is not None and inplace:
            rows = np.asarray(rows, dtype=np.int64)
            sub = B[rows]
            cmax = _column_max(sub)
        else:
            rows = None
            cmax = _column_max(B)
        if not np.isfinite(cmax).all():
            raise InputError(f"{self.what}: right-hand side has NaN or infinite values")
        # × 2^f per column (exact: a power of two; f may exceed the float range of 2^f itself),
        # written straight into the column-major block the native solve reads (in place when
        # the caller allows it)
        f = _RHS_EXP - np.frexp(np.where(cmax > 0, cmax, 1.0))[1]
        if rows is not None:
            B[rows] = _times_pow2(sub, f, order="C")
            Bi = B
        else:
            Bi = _times_pow2(B, f, order="F", out=B if inplace else None)
        # x = scale · 2^{e − f} x_int, with scale = m 2^k folded into the exponent first (so that a
        # large scale lifts a far field that 2^{e − f} alone would push below the normal range);
        # the unit right-hand side B·2^{f − _RHS_EXP} has the solution 2^{e − _RHS_EXP} x_int
        back = np.broadcast_to(self._exp - (_RHS_EXP if unit_rhs else f), (k,))
        if np.ndim(scale) == 0 and scale == 1.0:
            expo, m2 = back, 1.0
        else:
            m, e = np.frexp(scale)
            expo, m2 = back + np.asarray(e, np.int64) - 1, 2.0 * m
        mult = np.ldexp(m2 * np.ones(k), expo) if np.all(np.abs(expo) < 1000) else None
        self.last_checked = bool(check)
        solve_scaled = getattr(self._native, "solve_scaled", None)
        if not check and mult is not None and solve_scaled is not None:
            # the trusted path: one pass out of the native buffer, scaled and in ``order``
            pad = (-k) % tile if tile else 0
            if pad:
                Bp = np.zeros((Bi.shape[0], k + pad), Bi.dtype, order="F")
                Bp[:, :k] = Bi
                Bi = Bp
            out = solve_scaled(Bi, mult, k, order)
            if not all_finite(out):
                raise SolverError(f"{self.what}: the solve produced NaN or infinite values ({self.kind})",
                                  kind="non_finite")
            return out
        Xi = self._native_solve(Bi, tile)
        if check:
            Xi = self._checked(Bi, Xi, tile)
            if self.check == "auto" and self.last_refinements == 0 and self.kind.startswith("LL"):
                self._trusted = True
        elif not all_finite(Xi):
            raise SolverError(f"{self.what}: the solve produced NaN or infinite values ({self.kind})",
                              kind="non_finite")
        if mult is not None:                         # 2m · 2^expo in one exact multiplier per column
            out = np.empty(Xi.shape, Xi.dtype, order=order)
            return np.multiply(Xi, mult, out=out)
        out = _times_pow2(Xi, expo, order=order)
        if np.any(m2 != 1.0):
            out *= m2
        return out

    def _checked(self, Bi, Xi, tile: int | None = None):
        """Xi with every column's backward error η ≤ ``REFINE_ABOVE`` after at most two refinement
        steps of that column alone (module docstring), or SolverError."""
        sA = 2.0 ** self._exp
        norm = self._inf_norm()
        bmax = np.abs(Bi).max(axis=0)

        def backward_error(cols):
            Xc = Xi[:, cols]
            R = Bi[:, cols] - sA * self._matvec(Xc)
            den = (sA * norm) * np.abs(Xc).max(axis=0) + bmax[cols]
            return R, np.abs(R).max(axis=0) / np.where(den > 0, den, 1.0)

        active = np.arange(Bi.shape[1])
        R, eta = backward_error(active)
        refinements = np.zeros(active.size, np.int64)
        for _ in range(2):
            if not np.isfinite(eta).all():            # refused below: no refinement of NaN
                break
            need = ~(eta[active] <= REFINE_ABOVE)
            if not need.any():
                break
            active, R = active[need], R[:, need]
            Xi[:, active] += self._native_solve(np.asfortranarray(R), tile)
            refinements[active] += 1
            R, eta[active] = backward_error(active)
        self.last_refinements = int(refinements.max())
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


def _column_scales(scale, k: int, what: str):
    """``scale`` of :meth:`Factorization.solve` checked: a positive finite float, or a (k,) array
    of them (one per column)."""
    if np.ndim(scale) == 0:
        s = float(scale)
        if not (np.isfinite(s) and s > 0):
            raise InputError(f"{what}: scale must be a positive finite number, got {scale!r}")
        return s
    s = np.asarray(scale, dtype=np.float64)
    if s.shape != (k,):
        raise InputError(f"{what}: scale must be one number or one per column ({k}), got shape {s.shape}")
    if not (np.isfinite(s).all() and (s > 0).all()):
        raise InputError(f"{what}: every column's scale must be a positive finite number")
    return s


def _times_pow2(X: np.ndarray, e, order: str = "K", out: np.ndarray | None = None) -> np.ndarray:
    """X · 2^e, exact, for (n, k) X and one integer exponent per column (any size: no 2^e is
    formed when it would overflow; complex X through its float view), as a new array in memory
    ``order`` ("C", "F" or "K": X's own) — one pass over X, no further copy; ``out=X``: in place."""
    e = np.asarray(e, dtype=np.int64)
    if np.all(np.abs(e) < 1000):                  # the common case: one multiplication
        if out is None:
            out = np.empty_like(X) if order == "K" else np.empty(X.shape, X.dtype, order=order)
        return np.multiply(X, np.ldexp(1.0, e), out=out)
    if np.iscomplexobj(X):
        R = np.ascontiguousarray(X).view(np.float64)
        res = np.ldexp(R, np.repeat(e, 2)).view(np.complex128)
    else:
        res = np.ldexp(X, e)
    return np.asarray(res, order=order) if order != "K" else res


def _column_max(B: np.ndarray) -> np.ndarray:
    """(k,) max |b| per column of (n, k) B (for a complex B: max(|Re|, |Im|), within √2 of it —
    enough for a power of two), by max and min reductions along each column's contiguous run
    (no |B| temporary); NaN when a column holds NaN."""
    k = B.shape[1]
    cplx = B.dtype == np.complex128
    if B.flags.f_contiguous or k == 1:
        T = np.asfortranarray(B).T                       # (k, n), rows contiguous
        if cplx:
            T = T.view(np.float64)
        return np.maximum(T.max(axis=1), -T.min(axis=1))
    R = np.ascontiguousarray(B)
    if cplx:
        R = R.view(np.float64)
    c = np.maximum(R.max(axis=0), -R.min(axis=0))
    return c.reshape(k, 2).max(axis=1) if cplx else c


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
