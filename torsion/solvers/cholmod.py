"""CHOLMOD (SuiteSparse) through cvxopt's wheel: the default backend (licence: :mod:`.backend`).

:func:`cholmod_symbolic` analyses one sparsity pattern once — fill-reducing ordering (AMD; the
cvxopt wheels carry no METIS), supernodal symbolic factor — and reads from it, before any
numeric work, the permutation, the column counts of L (→ nnz(L) and the flop count Σ_j c_j²)
and the size of the supernodal factor (→ its memory in bytes): the numbers the
direct-vs-iterative policy (:mod:`.policy`) decides on.  Every numeric factorisation of a
matrix with that pattern — real or complex, e.g. the scalar and the vector heat operators and
the grounded Poisson matrix on a mesh's vertex graph — reuses it.

Two ways to reach the same library:

* **native** (:class:`NativeSymbolic`, the default where it loads): CHOLMOD's C functions
  called through ctypes (:mod:`.libcholmod`): the symbolic factor is analysed once and
  *copied* for each numeric factorisation, the matrix is handed over as the caller's CSC arrays
  and a solve is one call.  Measured (one thread, vector heat set-up on the vertex graph): no
  second symbolic analysis (2 ms at 11k faces, 7 ms at 40k, ~1.4 s at 1.3M) and no triplet
  conversions (1–4 ms per factorisation at 11k–40k faces).
* **cvxopt's API** (:class:`CvxoptSymbolic`, the fallback when the library cannot be verified,
  or with ``TORSION_CHOLMOD_NATIVE=0``): ``cvxopt.cholmod.symbolic / numeric / solve`` on
  cvxopt's ``spmatrix``; a new symbolic analysis with the stored ordering (``nmethods = 1``)
  for every numeric factorisation, since ``numeric`` overwrites its symbolic factor.

Factor types: LLᴴ is supernodal (CHOLMOD's BLAS-3 kernels); the LDLᴴ fallback for numerically
indefinite matrices (:mod:`.factor`) is simplicial, on a simplicial analysis with the same
ordering.  Measured here (one thread, jittered icospheres, PERF.md): the vector heat operator
factors in 0.15 s at 82k faces and ~7–10 s at 1.3M (1.3 GiB); the real operators in about half
that.  CHOLMOD's BLAS in the cvxopt wheel: its ``libcholmod`` names ``libsatlas`` (ATLAS), but the
cvxopt extension that loads it names the wheel's OpenBLAS first, and the dynamic linker binds
``dgemm_``, ``dsyrk_``, ``dtrsm_``, ``dpotrf_`` to that (``LD_DEBUG=bindings``): OpenBLAS 0.3.15,
``DYNAMIC_ARCH`` (Zen kernels here), ``SINGLE_THREADED`` — factorisations use one core whatever
``OPENBLAS_NUM_THREADS`` says (CPU time / wall time = 0.99 measured).

Reading the symbolic factor: the leading fields of ``cholmod_factor`` are read with ctypes
(layout of CHOLMOD ≥ 2.1, ``SuiteSparse_long`` indices as cvxopt builds it on 64-bit
platforms; through cvxopt's API, from the capsule it keeps the factor in) — only when
:func:`.libcholmod.layout_known` (the binding's self-test passed, or with the binding switched
off: CHOLMOD 3.0.x with the expected ``cholmod_common`` defaults).  Each value is
validated (n, index type, a true permutation, column counts between 1 and n); if any check
fails the ordering comes from ``cvxopt.amd.order`` and the size from a fill model instead —
slower and approximate, never wrong.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..errors import SolverError
from . import libcholmod
from .backend import NotPositiveDefinite

__all__ = ["cholmod_symbolic", "NativeSymbolic", "NativeFactor", "CvxoptSymbolic", "CvxoptFactor", "fill_model"]

_CHOLMOD_LONG = 2
_LL_KIND = "LLᴴ (CHOLMOD supernodal)"
_LDL_KIND = "LDLᴴ (CHOLMOD simplicial)"


def fill_model(n: int, nnz_lower: int) -> int:
    """nnz(L) of an AMD-ordered Cholesky factor of a triangle mesh's vertex graph, fitted to
    CHOLMOD's symbolic counts on icospheres of 2.5k–655k vertices (within 15 %); used only
    when no symbolic factor can be read."""
    lg = np.log2(max(n, 2))
    return int(max(nnz_lower, (0.32 * lg - 0.8) * lg * n))


def _symbolic_info(address: int, n: int):
    """(perm, column counts, xsize, is_super) of the symbolic CHOLMOD factor at ``address``, or
    None when the struct does not look like the expected layout (module docstring)."""
    try:
        f = libcholmod.FactorStruct.from_address(address)
        if f.n != n or f.itype != _CHOLMOD_LONG or not f.Perm or not f.ColCount or not 0 <= f.ordering <= 8:
            return None
        perm = np.ctypeslib.as_array((ctypes.c_int64 * n).from_address(f.Perm)).copy()
        cc = np.ctypeslib.as_array((ctypes.c_int64 * n).from_address(f.ColCount)).copy()
    except Exception:                                   # any surprise: use the safe path
        return None
    if perm.min() != 0 or perm.max() != n - 1 or np.bincount(perm, minlength=n).max() != 1:
        return None
    if cc.min() < 1 or cc.max() > n:
        return None
    xsize = int(f.xsize) if f.is_super else 0
    return perm, cc, xsize, bool(f.is_super)


class _SymbolicSizes:
    """What every symbolic analysis tells the policy: ``perm``, ``lnz``, ``flops``, ``exact``,
    ``predicted_bytes``."""

    backend = "cholmod"

    def _set_sizes(self, perm, cc, xsize, is_super, exact):
        self.perm = perm
        self.exact = exact
        self.lnz = int(cc.sum())
        self.flops = float(np.dot(cc.astype(np.float64), cc.astype(np.float64)))
        # supernodal storage pads the columns to dense blocks: xsize ≥ lnz entries
        self.entries = max(xsize, self.lnz) if is_super else self.lnz

    def predicted_bytes(self, complex_: bool) -> int:
        """Memory of one numeric factor (values + row indices), from the symbolic analysis."""
        return int(self.entries * (16 if complex_ else 8) + self.lnz * 8 + 64 * self.n)


def cholmod_symbolic(indptr: np.ndarray, indices: np.ndarray, n: int, dtype=np.float64):
    """The symbolic analysis of a lower-triangular CSC pattern (sorted, full diagonal): native
    when :mod:`.libcholmod` loads and verifies, else through cvxopt's API."""
    lib = libcholmod.library()
    if lib is not None:
        sym = NativeSymbolic(lib, indptr, indices, n)
        if sym.exact:
            return sym
    return CvxoptSymbolic(indptr, indices, n, dtype)


# ----------------------------------------------------------------------------------- native
class NativeSymbolic(_SymbolicSizes):
    """One analysed pattern, factored any number of times by copying its symbolic factor."""

    native = True

    def __init__(self, lib, indptr, indices, n: int):
        self._lib = lib
        self.n = n
        indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        indices = np.ascontiguousarray(indices, dtype=np.int64)
        self.nnz = int(indices.size)
        # the factor CHOLMOD sees has N = n + pad rows (isolated unit rows after the matrix's;
        # pad = 0 but for the sizes whose dense blocks alias in the caches: :func:`padding_rows`)
        self.pad = padding_rows(n)
        self.N = N = n + self.pad
        if self.pad:
            indptr = np.concatenate([indptr, indptr[-1] + np.arange(1, self.pad + 1, dtype=np.int64)])
            indices = np.concatenate([indices, np.arange(n, N, dtype=np.int64)])
        self._indptr, self._indices = indptr, indices
        A = libcholmod.sparse_struct(self._indptr, self._indices, None, N)
        self._L = lib.analyze(A, libcholmod.CHOLMOD_SUPERNODAL)
        self._free = lib.finalizer(self, self._L)
        self._simplicial = None
        got = _symbolic_info(self._L, N)
        if got is None:                                 # unexpected struct: let cvxopt's API do it
            self.exact = False
            return
        perm, cc, xsize, is_super = got
        self._perm_all = perm                           # with the padding rows (pivot rows of errors)
        keep = perm < n                                 # the matrix's own rows and columns of L
        self._set_sizes(perm[keep], cc[keep], max(xsize - self.pad, 0), is_super, True)

    def _simplicial_symbolic(self):
        """The simplicial analysis with the same ordering (for LDLᴴ), made on first use."""
        if self._simplicial is None:
            A = libcholmod.sparse_struct(self._indptr, self._indices, None, self.N)
            L = self._lib.analyze(A, libcholmod.CHOLMOD_SIMPLICIAL, perm=np.ascontiguousarray(self._perm_all, np.int64))
            got = _symbolic_info(L, self.N)
            self._simplicial = (L, self._lib.finalizer(self, L), got[0] if got else self._perm_all)
        return self._simplicial

    def numeric(self, data: np.ndarray, ldl: bool = False) -> "NativeFactor":
        """Factor the matrix with these lower-triangle values (in the pattern's CSC order):
        supernodal LLᴴ, or simplicial LDLᴴ with ``ldl`` (accepts indefinite matrices).
        Raises :class:`NotPositiveDefinite` (LLᴴ) or :class:`SolverError` (a zero pivot)."""
        dtype = np.complex128 if np.iscomplexobj(data) else np.float64
        data = np.ascontiguousarray(data, dtype=dtype)
        if self.pad:                                    # the padding rows: unit diagonal, isolated
            data = np.concatenate([data, np.ones(self.pad, dtype)])
        A = libcholmod.sparse_struct(self._indptr, self._indices, data, self.N)
        if ldl:
            sym, _, perm = self._simplicial_symbolic()
        else:
            sym, perm = self._L, self._perm_all
        L, minor = self._lib.factorize(A, sym, self.entries * data.itemsize)
        if minor < self.N:
            self._lib.free_factor(L)
            row = int(perm[minor])
            if ldl:
                raise SolverError(f"the LDLᴴ factorisation met a zero pivot at row {row}: the matrix is singular",
                                  kind="singular", row=row)
            raise NotPositiveDefinite(row)
        return NativeFactor(self._lib, L, dtype, _LDL_KIND if ldl else _LL_KIND, self.n, self.N)


def _cache_sets(N: int, itemsize: int, sets: int, k: int = 64, line: int = 64) -> int:
    """How many of a cache's ``sets`` (64-byte lines, set = line index mod ``sets``) the k entries
    of one row of a column-major (N, k) block fall into."""
    return len({(j * N * itemsize // line) % sets for j in range(k)})


def _spread(N: int) -> int:
    """The fewest cache sets one row of a 64-column real or complex (N, 64) block falls into,
    for an L1 of 64 sets and an L2 of 1024 (the 8-way caches of the machines measured)."""
    return min(_cache_sets(N, b, s) for b in (8, 16) for s in (64, 1024))


def padding_rows(n: int) -> int:
    """Rows to add to an n-row factor so that a row of CHOLMOD's dense (N, k) solution and work
    blocks (columns N × 8 or N × 16 bytes apart) spreads over at least 16 cache sets: 0 for
    about 95 % of sizes; else the pad < 16 that spreads it most (the smallest of ties).  With n
    a multiple of 512 — mountain's 160 × 160 = 25,600 vertices: 200 KiB, exactly 50 pages,
    between columns — a row's k entries all fell into one set of the 8-way L1 cache and evicted
    each other: 64-column solves were slower per column than 8-column ones (docs/speed.md,
    "Padded factors").  Padding only where needed: a padded factor copies each right-hand side
    into its taller block (at 51k faces, 20 MB per 48-column complex solve)."""
    if _spread(n) >= 16:
        return 0
    return max(range(1, 16), key=lambda p: (_spread(n + p), -p))


class NativeFactor:
    """A numeric CHOLMOD factor: ``solve(B)`` for (n, k) right-hand sides of its dtype (CHOLMOD
    factors N ≥ n rows: the matrix and ``N − n`` isolated unit rows, :func:`padding_rows`)."""

    backend = "cholmod"

    def __init__(self, lib, L: int, dtype, kind: str, n: int | None = None, N: int | None = None):
        self._lib, self._L, self.dtype, self.kind = lib, L, dtype, kind
        self.n, self.N = n, N if N is not None else n
        self._free = lib.finalizer(self, L)

    def _padded(self, B: np.ndarray) -> np.ndarray:
        """B as the Fortran-ordered (N, k) block CHOLMOD reads (zero padding rows)."""
        if self.N == self.n or self.n is None:
            return np.asfortranarray(B, dtype=self.dtype)
        Bp = np.empty((self.N, B.shape[1]), self.dtype, order="F")
        Bp[:self.n] = B
        Bp[self.n:] = 0.0
        return Bp

    def solve(self, B: np.ndarray) -> np.ndarray:
        """A⁻¹ B, (n, k) Fortran-ordered."""
        return self._lib.solve(self._L, self._padded(B), rows=self.n)

    def solve_scaled(self, B: np.ndarray, mult: np.ndarray, k_out: int, order: str) -> np.ndarray:
        """The first ``k_out`` columns of A⁻¹ B, column c times ``mult[c]``, in memory ``order``
        (one pass out of CHOLMOD's buffer: :meth:`torsion.solvers.libcholmod.Library.solve`)."""
        return self._lib.solve(self._L, self._padded(B), mult, k_out, order, rows=self.n)


# ----------------------------------------------------------------------------------- cvxopt's API
def _modules():
    import cvxopt
    import cvxopt.cholmod
    return cvxopt, cvxopt.cholmod


def _capsule_pointer(capsule) -> int:
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_ptr = ctypes.pythonapi.PyCapsule_GetPointer
    get_ptr.restype, get_ptr.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    return get_ptr(capsule, get_name(capsule))


class _Options:
    """Set CHOLMOD's options (a module-global dict in cvxopt) for one call, then restore them."""

    def __init__(self, chol, **kw):
        self.chol, self.kw = chol, kw

    def __enter__(self):
        self.old = dict(self.chol.options)
        self.chol.options.update(self.kw)

    def __exit__(self, *exc):
        self.chol.options.clear()
        self.chol.options.update(self.old)


class CvxoptSymbolic(_SymbolicSizes):
    """Ordering and symbolic analysis of one lower-triangular CSC pattern through cvxopt's API."""

    native = False

    def __init__(self, indptr, indices, n: int, dtype=np.float64):
        cvxopt, chol = _modules()
        self.n = n
        self.nnz = int(len(indices))
        self._I = cvxopt.matrix(np.ascontiguousarray(indices, dtype="l"))
        self._J = cvxopt.matrix(np.repeat(np.arange(n, dtype="l"), np.diff(indptr)))
        self._S = {}
        self._spare = None
        self._spare_dtype = np.dtype(dtype)
        S = self._pattern_matrix(self._spare_dtype, np.ones(self.nnz, self._spare_dtype))
        with _Options(chol, supernodal=2):
            F = chol.symbolic(S, uplo="L")
        got = None
        if libcholmod.layout_known():             # the struct layout is verified (libcholmod's checks)
            try:
                got = _symbolic_info(_capsule_pointer(F), n)
            except Exception:
                got = None
        if got is not None:
            perm, cc, xsize, is_super = got
            self._spare = F                        # reused by the first LLᴴ factorisation of this dtype
            self._set_sizes(perm, cc, xsize, is_super, True)
        else:
            import cvxopt.amd
            perm = np.asarray(cvxopt.amd.order(S, uplo="L"), dtype=np.int64).ravel()
            lnz = fill_model(n, self.nnz)
            self._set_sizes(perm, np.full(n, max(lnz // n, 1), np.int64), int(1.4 * lnz), True, False)
        self._p = cvxopt.matrix(np.ascontiguousarray(self.perm, dtype="l"))

    def _pattern_matrix(self, dtype, data):
        cvxopt, _ = _modules()
        tc = "z" if dtype == np.complex128 else "d"
        S = self._S.get(tc)
        vals = cvxopt.matrix(np.ascontiguousarray(data, dtype=dtype))
        if S is None:
            S = cvxopt.spmatrix(vals, self._I, self._J, (self.n, self.n), tc)
            self._S[tc] = S
        S.V = vals
        return S

    def numeric(self, data: np.ndarray, ldl: bool = False) -> "CvxoptFactor":
        """As :meth:`NativeSymbolic.numeric`."""
        _, chol = _modules()
        dtype = np.complex128 if np.iscomplexobj(data) else np.float64
        S = self._pattern_matrix(dtype, data)
        with _Options(chol, supernodal=0 if ldl else 2, nmethods=1):
            if self._spare is not None and dtype == self._spare_dtype and not ldl:
                F, self._spare = self._spare, None
            else:
                F = chol.symbolic(S, p=self._p, uplo="L")
            try:
                chol.numeric(S, F)
            except ArithmeticError as exc:
                k = int(exc.args[0]) if exc.args and isinstance(exc.args[0], (int, np.integer)) else -1
                row = int(self.perm[k]) if 0 <= k < self.n else None
                if ldl:
                    raise SolverError("the LDLᴴ factorisation met a zero pivot" +
                                      (f" at row {row}" if row is not None else "") + ": the matrix is singular",
                                      kind="singular", row=row) from None
                raise NotPositiveDefinite(row) from None
            except (ValueError, MemoryError) as exc:
                raise SolverError(f"CHOLMOD could not factor the matrix ({type(exc).__name__}: {exc})",
                                  kind="factorization") from None
        self._S.clear()                 # the values are in the factor now: keep only the pattern (I, J)
        return CvxoptFactor(F, dtype, _LDL_KIND if ldl else _LL_KIND)


class CvxoptFactor:
    """A numeric CHOLMOD factor held by cvxopt: ``solve(B)`` for (n, k) right-hand sides of its dtype."""

    backend = "cholmod"

    def __init__(self, F, dtype, kind: str):
        self._F, self.dtype, self.kind = F, dtype, kind

    def solve(self, B: np.ndarray) -> np.ndarray:
        cvxopt, chol = _modules()
        X = cvxopt.matrix(np.asarray(B, dtype=self.dtype))
        try:
            chol.solve(self._F, X)
        except (ArithmeticError, ValueError) as exc:
            raise SolverError(f"CHOLMOD solve failed ({exc})", kind="solve") from None
        return np.asarray(X)
