"""A ctypes binding to the CHOLMOD library that the cvxopt wheel ships: the native calls behind
:mod:`torsion.solvers.cholmod`, without cvxopt's Python objects in between.

Why: cvxopt's ``cholmod`` module takes its own ``spmatrix`` (built from triplets, sorted again on
every call), overwrites the symbolic factor it is given (so every numeric factorisation of a
pattern needs a new symbolic analysis) and copies every right-hand side into a ``cvxopt.matrix``.
Measured on the vector heat method's vertex graph (one thread): the second symbolic analysis
alone is 2 ms at 11k faces, 7 ms at 40k and ~1.4 s at 1.3M.  Calling CHOLMOD directly, one
analysis serves every matrix of the pattern (``cholmod_l_copy_factor`` of the symbolic factor
costs microseconds), the matrix is handed over as the caller's own CSC arrays (no copy), and a
solve is one call on the caller's Fortran-ordered array.

What is used (CHOLMOD 3.0, ``SuiteSparse_long`` indices): ``cholmod_l_start`` / ``_finish``,
``_analyze`` (AMD: ``nmethods = 0``, and the wheel has no METIS to try next), ``_analyze_p``
(the given ordering alone, ``nmethods = 1``: the simplicial analysis of the LDLᴴ fallback), ``_copy_factor``, ``_factorize``, ``_solve``, ``_free_factor``,
``_free_dense``.  The structs ``cholmod_sparse``, ``cholmod_dense`` and the leading fields of
``cholmod_factor`` / ``cholmod_common`` are declared below from ``cholmod_core.h`` (3.0).

Safety (a wrong struct layout would be a segfault, not an exception): the library is used only
when every one of these holds, else :mod:`torsion.solvers.cholmod` uses cvxopt's Python API:

1. it is the file cvxopt itself loads (``cvxopt.libs`` / ``.dylibs`` beside the package);
2. ``cholmod_l_version`` says 3.0.x (the headers the structs below were written from);
3. after ``cholmod_l_start`` every field of ``cholmod_common`` this module reads or writes holds
   its documented default (``dbound`` 0, ``grow0`` = ``grow1`` = 1.2, ``grow2`` 5, ``maxrank`` 8,
   ``supernodal_switch`` 40, ``supernodal`` AUTO, ``nrelax`` = (4, 16, 48), ``zrelax`` =
   (0.8, 0.1, 0.05), ``print`` 3, ``nmethods`` 0, ...) — a wheel with another layout fails here;
4. a **self-test in a child process** (:func:`selftest`: supernodal LLᴴ of a small real SPD and a
   complex HPD matrix from one symbolic analysis copied twice, one- and three-column solves
   against dense reference solutions, the failing pivot of an indefinite matrix, simplicial LDLᴴ
   with a given ordering) exits cleanly with the right numbers.  A crash there kills only the
   child.  The verdict is cached per library file (path, size, mtime, CHOLMOD version, Python
   version, this module's source) in ``$TORSION_CACHE_DIR`` (default
   ``$XDG_CACHE_HOME/torsion`` or ``~/.cache/torsion``), so the child (~0.2 s) runs once per
   machine and library, not per process; without a writable cache it runs once per process;
5. the same self-test, run again in this process (microseconds), gives the right numbers.

Switch: ``TORSION_CHOLMOD_NATIVE=0`` (read on first use) or :func:`use_native` (``with
use_native(False): ...``) make every new analysis use cvxopt's API; ``TORSION_SOLVER_BACKEND=
scipy`` avoids CHOLMOD altogether.  :func:`reason` says why the binding is not in use.
All calls go through one ``cholmod_common`` guarded by a lock (ctypes releases the GIL).
CHOLMOD's printing is switched off (``print = 0``); failures are read from the return values and
from ``L->minor`` (the column where LLᴴ met a non-positive pivot).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import os
import subprocess
import sys
import threading
import weakref

import numpy as np

try:
    from .hugepages import prefaulting
except ImportError:                      # loaded as a lone file by the self-test child: nothing to pre-fault
    def prefaulting(nbytes):
        return contextlib.nullcontext(False)

__all__ = ["available", "library", "reason", "use_native", "selftest", "SparseStruct", "DenseStruct", "FactorStruct"]

CHOLMOD_PATTERN, CHOLMOD_REAL, CHOLMOD_COMPLEX = 0, 1, 2
CHOLMOD_LONG = 2
CHOLMOD_SIMPLICIAL, CHOLMOD_AUTO, CHOLMOD_SUPERNODAL = 0, 1, 2
CHOLMOD_A = 0                      # solve A x = b

_COMMON_BYTES = 1 << 20           # sizeof(cholmod_common) is a few kB in 3.0: ample room


class SparseStruct(ctypes.Structure):
    """``cholmod_sparse`` (cholmod_core.h)."""

    _fields_ = [("nrow", ctypes.c_size_t), ("ncol", ctypes.c_size_t), ("nzmax", ctypes.c_size_t),
                ("p", ctypes.c_void_p), ("i", ctypes.c_void_p), ("nz", ctypes.c_void_p), ("x", ctypes.c_void_p),
                ("z", ctypes.c_void_p), ("stype", ctypes.c_int), ("itype", ctypes.c_int), ("xtype", ctypes.c_int),
                ("dtype", ctypes.c_int), ("sorted", ctypes.c_int), ("packed", ctypes.c_int)]


class DenseStruct(ctypes.Structure):
    """``cholmod_dense`` (cholmod_core.h)."""

    _fields_ = [("nrow", ctypes.c_size_t), ("ncol", ctypes.c_size_t), ("nzmax", ctypes.c_size_t),
                ("d", ctypes.c_size_t), ("x", ctypes.c_void_p), ("z", ctypes.c_void_p), ("xtype", ctypes.c_int),
                ("dtype", ctypes.c_int)]


class FactorStruct(ctypes.Structure):
    """Leading fields of ``cholmod_factor`` (CHOLMOD ≥ 2.1; cholmod_core.h)."""

    _fields_ = [("n", ctypes.c_size_t), ("minor", ctypes.c_size_t), ("Perm", ctypes.c_void_p),
                ("ColCount", ctypes.c_void_p), ("IPerm", ctypes.c_void_p), ("nzmax", ctypes.c_size_t),
                ("p", ctypes.c_void_p), ("i", ctypes.c_void_p), ("x", ctypes.c_void_p), ("z", ctypes.c_void_p),
                ("nz", ctypes.c_void_p), ("next", ctypes.c_void_p), ("prev", ctypes.c_void_p),
                ("nsuper", ctypes.c_size_t), ("ssize", ctypes.c_size_t), ("xsize", ctypes.c_size_t),
                ("maxcsize", ctypes.c_size_t), ("maxesize", ctypes.c_size_t),
                ("super_", ctypes.c_void_p), ("pi", ctypes.c_void_p), ("px", ctypes.c_void_p),
                ("s", ctypes.c_void_p), ("ordering", ctypes.c_int), ("is_ll", ctypes.c_int),
                ("is_super", ctypes.c_int), ("is_monotonic", ctypes.c_int), ("itype", ctypes.c_int),
                ("xtype", ctypes.c_int), ("dtype", ctypes.c_int)]


# byte offsets in cholmod_common (3.0, LP64): the fields set or checked here
_OFF = {"dbound": ("d", 0), "grow0": ("d", 8), "grow1": ("d", 16), "grow2": ("z", 24), "maxrank": ("z", 32),
        "supernodal_switch": ("d", 40), "supernodal": ("i", 48), "final_asis": ("i", 52),
        "final_super": ("i", 56), "final_ll": ("i", 60), "final_pack": ("i", 64), "final_monotonic": ("i", 68),
        "final_resymbol": ("i", 72), "zrelax0": ("d", 80), "zrelax1": ("d", 88), "zrelax2": ("d", 96),
        "nrelax0": ("z", 104), "nrelax1": ("z", 112), "nrelax2": ("z", 120), "prefer_zomplex": ("i", 128),
        "prefer_upper": ("i", 132), "quick_return_if_not_posdef": ("i", 136), "prefer_binary": ("i", 140),
        "print": ("i", 144), "precise": ("i", 148), "try_catch": ("i", 152), "error_handler": ("p", 160),
        "nmethods": ("i", 168)}
_DEFAULTS = {"dbound": 0.0, "grow0": 1.2, "grow1": 1.2, "grow2": 5, "maxrank": 8, "supernodal_switch": 40.0,
             "supernodal": CHOLMOD_AUTO, "final_asis": 1, "final_super": 1, "final_ll": 0, "final_pack": 1,
             "final_monotonic": 1, "final_resymbol": 0, "zrelax0": 0.8, "zrelax1": 0.1, "zrelax2": 0.05,
             "nrelax0": 4, "nrelax1": 16, "nrelax2": 48, "prefer_zomplex": 0, "prefer_upper": 1,
             "quick_return_if_not_posdef": 0, "prefer_binary": 0, "print": 3, "precise": 0, "try_catch": 0,
             "error_handler": None, "nmethods": 0}
_CTYPE = {"d": ctypes.c_double, "z": ctypes.c_size_t, "i": ctypes.c_int, "p": ctypes.c_void_p}


def _candidates():
    try:
        import cvxopt
        import cvxopt.cholmod  # noqa: F401  (loads the library and its dependencies)
    except Exception:
        return []
    pkg = os.path.dirname(os.path.abspath(cvxopt.__file__))
    dirs = [os.path.join(os.path.dirname(pkg), "cvxopt.libs"), os.path.join(pkg, ".dylibs"), pkg]
    out = []
    for d in dirs:
        if os.path.isdir(d):
            names = sorted(os.listdir(d))
            out.extend(os.path.join(d, f) for f in names if f.startswith(("libcholmod", "cholmod")) and
                       (".so" in f or f.endswith((".dylib", ".dll"))) and "cpython" not in f)
    return out


class Library:
    """The loaded CHOLMOD library with one ``cholmod_common`` (see the module docstring)."""

    def __init__(self, path: str):
        lib = ctypes.CDLL(path)
        P, I, Z = ctypes.c_void_p, ctypes.c_int, ctypes.c_size_t
        for name, res, args in (("cholmod_l_start", I, [P]), ("cholmod_l_finish", I, [P]),
                                ("cholmod_l_version", I, [P]),
                                ("cholmod_l_analyze", P, [P, P]), ("cholmod_l_analyze_p", P, [P, P, P, Z, P]),
                                ("cholmod_l_copy_factor", P, [P, P]), ("cholmod_l_factorize", I, [P, P, P]),
                                ("cholmod_l_solve", ctypes.POINTER(DenseStruct), [I, P, P, P]),
                                ("cholmod_l_free_factor", I, [P, P]), ("cholmod_l_free_dense", I, [P, P])):
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = res, args
        ver = (ctypes.c_int * 3)()
        lib.cholmod_l_version(ver)
        self.version = tuple(ver)
        if self.version[:2] != (3, 0):
            raise OSError(f"CHOLMOD {'.'.join(map(str, self.version))}: this binding is for CHOLMOD 3.0.x")
        self._buf = ctypes.create_string_buffer(_COMMON_BYTES)
        self.common = ctypes.cast(self._buf, ctypes.c_void_p)
        if not lib.cholmod_l_start(self.common):
            raise OSError("cholmod_l_start failed")
        for key, want in _DEFAULTS.items():
            got = self._get(key)
            if (want is None and got) or (want is not None and got != want):
                raise OSError(f"unexpected cholmod_common layout ({key} = {got!r}, expected {want!r})")
        self._set("print", 0)                         # no CHOLMOD output: errors are read from return values
        self._set("quick_return_if_not_posdef", 1)   # a failing LLᴴ stops at its first bad pivot
        self.lib = lib
        self.path = path
        self.lock = threading.RLock()

    def _get(self, key):
        kind, off = _OFF[key]
        return _CTYPE[kind].from_buffer(self._buf, off).value

    def _set(self, key, value):
        kind, off = _OFF[key]
        _CTYPE[kind].from_buffer(self._buf, off).value = value

    # ------------------------------------------------------------------ calls (under the lock)
    def analyze(self, A: SparseStruct, supernodal: int, perm: np.ndarray | None = None) -> int:
        """Symbolic factor (pointer) of the pattern of ``A``: AMD, or the given ordering ``perm``."""
        with self.lock:
            self._set("supernodal", supernodal)
            if perm is None:             # nmethods = 0: AMD (the wheel has no METIS to try next)
                L = self.lib.cholmod_l_analyze(ctypes.byref(A), self.common)
            else:                        # nmethods = 1: method 0 is the given ordering, alone
                self._set("nmethods", 1)
                L = self.lib.cholmod_l_analyze_p(ctypes.byref(A), perm.ctypes.data, None, 0, self.common)
                self._set("nmethods", 0)
            self._set("supernodal", CHOLMOD_AUTO)
        if not L:
            raise MemoryError("CHOLMOD's symbolic analysis failed (out of memory?)")
        return L

    def factorize(self, A: SparseStruct, symbolic: int, nbytes: int = 0) -> tuple[int, int]:
        """(numeric factor pointer, minor) from a copy of ``symbolic``: minor < n means the LLᴴ
        factorisation met a non-positive pivot at (permuted) column ``minor`` (LDLᴴ: a zero one).
        ``nbytes``: the predicted size of the factor's values (its large blocks are pre-faulted
        from 4 MiB on: :func:`torsion.solvers.hugepages.prefaulting`)."""
        with self.lock:
            L = self.lib.cholmod_l_copy_factor(symbolic, self.common)
            if not L:
                raise MemoryError("CHOLMOD could not copy the symbolic factor (out of memory)")
            with prefaulting(nbytes):
                ok = self.lib.cholmod_l_factorize(ctypes.byref(A), L, self.common)
        f = FactorStruct.from_address(L)
        if not ok and f.minor >= f.n:
            self.free_factor(L)
            raise MemoryError("CHOLMOD's numeric factorisation failed (out of memory?)")
        return L, int(f.minor)

    def solve(self, L: int, B: np.ndarray, mult=None, k_out: int | None = None, order: str = "F",
              rows: int | None = None) -> np.ndarray:
        """A⁻¹ B for a Fortran-ordered (n, k) float64 / complex128 array of the factor's type.
        ``mult`` (k_out,) float64: the first ``k_out`` columns of the solution times
        ``mult[c]`` each, written in memory ``order`` ("F" or "C") straight from CHOLMOD's
        buffer — the copy out of it and the caller's scaling in one pass (exact for powers of
        two); ``k_out`` defaults to k.  ``rows``: only the first ``rows`` rows of the solution
        (a factor padded with isolated rows, :class:`torsion.solvers.cholmod.NativeSymbolic`)."""
        if B.ndim != 2 or B.dtype not in (np.float64, np.complex128) or not B.flags.f_contiguous:
            raise ValueError("CHOLMOD solve: B must be a Fortran-ordered (n, k) float64 or complex128 array")
        cplx = B.dtype == np.complex128
        n, k = B.shape
        D = DenseStruct(n, k, n * k, n, B.ctypes.data, None, CHOLMOD_COMPLEX if cplx else CHOLMOD_REAL, 0)
        with self.lock, prefaulting(B.nbytes):     # the solution and workspace blocks: n × k each
            X = self.lib.cholmod_l_solve(CHOLMOD_A, L, ctypes.byref(D), self.common)
        if not X:
            raise MemoryError("CHOLMOD's solve failed")
        try:
            x = X.contents
            m = n * k * (2 if cplx else 1)
            buf = np.ctypeslib.as_array(ctypes.cast(x.x, ctypes.POINTER(ctypes.c_double)), shape=(m,))
            r = n if rows is None else int(rows)
            if mult is None and k_out is None and r == n:
                out = buf.copy()
                if cplx:
                    out = out.view(np.complex128)
                return out.reshape((n, k), order="F")
            kk = k if k_out is None else int(k_out)
            src = buf.view(np.complex128) if cplx else buf
            src = src.reshape((n, k), order="F")[:r, :kk]
            out = np.empty((r, kk), B.dtype, order=order)
            if mult is None:
                out[...] = src
            else:                                          # (complex × real: both parts scaled exactly)
                np.multiply(src, mult, out=out)
            return out
        finally:
            with self.lock:
                self.lib.cholmod_l_free_dense(ctypes.byref(ctypes.c_void_p(ctypes.addressof(X.contents))),
                                              self.common)

    def free_factor(self, L: int) -> None:
        with self.lock:
            self.lib.cholmod_l_free_factor(ctypes.byref(ctypes.c_void_p(L)), self.common)

    def finalizer(self, owner, L: int):
        """Free the factor ``L`` when ``owner`` is garbage-collected (or at exit)."""
        return weakref.finalize(owner, _free, self, L)


def _free(library: Library, L: int) -> None:
    try:
        library.free_factor(L)
    except Exception:                      # interpreter shutdown: nothing to do
        pass


def sparse_struct(indptr: np.ndarray, indices: np.ndarray, values, n: int) -> SparseStruct:
    """A ``cholmod_sparse`` view (lower triangle, ``stype = −1``) of int64 CSC arrays and
    float64 / complex128 values (``None``: the pattern only).  The arrays must stay alive."""
    if values is None:
        xtype, x = CHOLMOD_PATTERN, None
    else:
        xtype, x = (CHOLMOD_COMPLEX if values.dtype == np.complex128 else CHOLMOD_REAL), values.ctypes.data
    return SparseStruct(n, n, indices.size, indptr.ctypes.data, indices.ctypes.data, None, x, None, -1,
                        CHOLMOD_LONG, xtype, 0, 1, 1)


# ----------------------------------------------------------------------------------- self-test
def _csc_lower(A: np.ndarray):
    """int64 CSC arrays (indptr, indices, values) of the lower triangle of a dense matrix."""
    n = A.shape[0]
    indptr, indices, values = [0], [], []
    for j in range(n):
        rows = [i for i in range(j, n) if A[i, j] != 0 or i == j]
        indices.extend(rows)
        values.extend(A[rows, j])
        indptr.append(len(indices))
    return (np.array(indptr, np.int64), np.array(indices, np.int64), np.array(values, dtype=A.dtype))


def _test_matrices():
    """A 2D grid Laplacian + I (n = 36, several supernodes), its complex Hermitian twin (unit
    phases on the edges), an indefinite one (−3 on the diagonal at row 20)."""
    k = 6
    n = k * k
    A = np.zeros((n, n))
    rng = np.random.default_rng(7)
    for r in range(k):
        for c in range(k):
            i = r * k + c
            for j in ((i + 1) if c + 1 < k else None, (i + k) if r + 1 < k else None):
                if j is not None:
                    w = 1.0 + rng.random()
                    A[i, j] = A[j, i] = -w
                    A[i, i] += w
                    A[j, j] += w
    A += np.eye(n)
    Z = A.astype(np.complex128)
    ph = np.exp(1j * rng.uniform(0, 2 * np.pi, (n, n)))
    low = np.tril(np.ones((n, n), bool), -1) & (A != 0)
    Z[low] *= ph[low]
    Z.T[low] = np.conj(Z[low])
    S = A.copy()
    S[20, 20] = -3.0
    return A, Z, S


def selftest(lib: "Library") -> None:
    """Factor and solve small known matrices through every call this module makes; raise
    OSError on any wrong number (a layout mismatch that does not crash)."""
    A, Z, S = _test_matrices()
    n = A.shape[0]
    rng = np.random.default_rng(3)
    B = np.asfortranarray(rng.standard_normal((n, 3)) + 1j * rng.standard_normal((n, 3)))
    ip, ii, av = _csc_lower(A)
    sym = lib.analyze(sparse_struct(ip, ii, None, n), CHOLMOD_SUPERNODAL)
    try:
        info = FactorStruct.from_address(sym)
        perm = np.ctypeslib.as_array((ctypes.c_int64 * n).from_address(info.Perm)).copy()
        if info.n != n or info.itype != CHOLMOD_LONG or sorted(perm.tolist()) != list(range(n)):
            raise OSError("self-test: the symbolic factor does not read back (n, itype, Perm)")
        for M in (A, Z):
            vals = np.ascontiguousarray(_csc_lower(M)[2])
            L, minor = lib.factorize(sparse_struct(ip, ii, vals, n), sym)
            try:
                f = FactorStruct.from_address(L)
                if minor != n or f.n != n or not f.is_ll or not f.is_super:
                    raise OSError(f"self-test: unexpected factor (minor {minor}, is_ll {f.is_ll}, is_super {f.is_super})")
                for cols in (B[:, :1], B):
                    rhs = np.asfortranarray(cols if M is Z else cols.real)
                    X = lib.solve(L, rhs)
                    ref = np.linalg.solve(M, rhs)
                    if X.shape != ref.shape or not np.allclose(X, ref, rtol=0, atol=1e-11 * np.abs(ref).max()):
                        raise OSError("self-test: a CHOLMOD solve differs from the dense solution")
            finally:
                lib.free_factor(L)
        sv = np.ascontiguousarray(_csc_lower(S)[2])
        L, minor = lib.factorize(sparse_struct(ip, ii, sv, n), sym)
        lib.free_factor(L)
        if not 0 <= minor < n:
            raise OSError(f"self-test: an indefinite matrix factored as LLᴴ (minor {minor})")
    finally:
        lib.free_factor(sym)
    simp = lib.analyze(sparse_struct(ip, ii, None, n), CHOLMOD_SIMPLICIAL, perm=np.arange(n, dtype=np.int64)[::-1].copy())
    try:
        L, minor = lib.factorize(sparse_struct(ip, ii, np.ascontiguousarray(_csc_lower(S)[2]), n), simp)
        try:
            f = FactorStruct.from_address(L)
            if minor != n or f.is_ll or f.is_super:
                raise OSError(f"self-test: the simplicial LDLᴴ factor is not one (minor {minor})")
            X = lib.solve(L, np.asfortranarray(B.real))
            if not np.allclose(X, np.linalg.solve(S, B.real), rtol=0, atol=1e-10 * np.abs(X).max()):
                raise OSError("self-test: the LDLᴴ solve differs from the dense solution")
        finally:
            lib.free_factor(L)
    finally:
        lib.free_factor(simp)


_CHILD = ("import importlib.util, sys\n"
          "import cvxopt.cholmod  # loads the library's dependencies, as in the parent\n"
          "spec = importlib.util.spec_from_file_location('torsion_libcholmod_selftest', sys.argv[1])\n"
          "mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)\n"
          "lib = mod.Library(sys.argv[2])\n"
          "try:\n    mod.selftest(lib)\n"
          "except OSError as exc:\n    print('CHOLMOD-NATIVE-MISMATCH', exc, flush=True); sys.exit(3)\n"
          "print('CHOLMOD-NATIVE-OK', flush=True)\n")


def _cache_dir() -> str:
    d = os.environ.get("TORSION_CACHE_DIR")
    if not d:
        d = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "torsion")
    return d


def _cache_key(path: str, version) -> str:
    st = os.stat(path)
    with open(__file__, "rb") as fh:
        src = hashlib.sha256(fh.read()).hexdigest()[:16]
    raw = json.dumps([os.path.realpath(path), st.st_size, st.st_mtime_ns, list(version), sys.version, src])
    return hashlib.sha256(raw.encode()).hexdigest()[:24]


def verify_in_child(path: str, code: str = _CHILD, timeout: float = 120.0) -> tuple[bool, str]:
    """Run the self-test on ``path`` in a child Python; (passed, reason).  ``code`` is the
    child's program (tests pass one that crashes)."""
    try:
        p = subprocess.run([sys.executable, "-c", code, os.path.abspath(__file__), path], capture_output=True,
                           text=True, timeout=timeout, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    except (OSError, subprocess.SubprocessError) as exc:
        return False, f"the self-test child did not run ({type(exc).__name__}: {exc})"
    if p.returncode == 0 and "CHOLMOD-NATIVE-OK" in p.stdout:
        return True, ""
    if p.returncode < 0:
        return False, f"the self-test child crashed (signal {-p.returncode})"
    if "CHOLMOD-NATIVE-MISMATCH" in p.stdout:
        return False, "the self-test gave wrong numbers: " + p.stdout.split("CHOLMOD-NATIVE-MISMATCH", 1)[1].strip()
    last = (p.stderr.strip().splitlines() or ["no output"])[-1]
    return False, f"the self-test child failed (exit {p.returncode}: {last})"


def _verified(path: str, version) -> tuple[bool, str]:
    """The cached verdict of the child self-test for this library file, running it if needed."""
    try:
        key = _cache_key(path, version)
    except OSError as exc:
        return False, f"cannot identify {path}: {exc}"
    cache = os.path.join(_cache_dir(), f"cholmod-native-{key}.json")
    try:
        with open(cache) as fh:
            got = json.load(fh)
        return bool(got["ok"]), str(got.get("reason", ""))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    ok, why = verify_in_child(path)
    if ok or "crashed" in why or "wrong numbers" in why:    # a verdict on the library itself: keep it
        try:
            os.makedirs(os.path.dirname(cache), exist_ok=True)
            tmp = f"{cache}.{os.getpid()}.tmp"
            with open(tmp, "w") as fh:
                json.dump({"ok": ok, "reason": why, "library": path, "version": list(version)}, fh)
            os.replace(tmp, cache)
        except OSError:
            pass                                         # no cache: the child runs again next process
    return ok, why


# ----------------------------------------------------------------------------------- loading
_library: Library | None = None
_tried = False
_reason = ""
_switch: bool | None = None          # use_native(); None: TORSION_CHOLMOD_NATIVE decides
_selftest_failed = False             # a self-test (child or here) failed: no struct reads at all


def _env_enabled() -> bool:
    return os.environ.get("TORSION_CHOLMOD_NATIVE", "1").strip().lower() not in ("0", "false", "no", "off")


def _load() -> None:
    global _library, _tried, _reason, _selftest_failed
    _tried = True
    for path in _candidates():
        try:
            lib = Library(path)                # version and cholmod_common checks (no factorisation yet)
        except (OSError, AttributeError) as exc:
            _reason = f"{os.path.basename(path)}: {exc}"
            continue
        ok, why = _verified(path, lib.version)
        if not ok:
            _reason = f"{os.path.basename(path)}: {why}"
            _selftest_failed = _selftest_failed or "crashed" in why or "wrong numbers" in why
            continue
        try:
            selftest(lib)                      # safe now: the child survived the same calls
        except (OSError, MemoryError) as exc:
            _reason = f"{os.path.basename(path)}: {exc}"
            _selftest_failed = True
            continue
        _library = lib
        from .hugepages import install
        install(path)                          # opt-in huge pages, else pre-faulting of large blocks (hugepages.py)
        return
    if not _reason:
        _reason = "no CHOLMOD library found beside cvxopt"


def library() -> Library | None:
    """The verified CHOLMOD library of the cvxopt wheel, or None when it is switched off or
    cannot be used safely (then :mod:`torsion.solvers.cholmod` uses cvxopt's Python API);
    :func:`reason` says why."""
    on = _env_enabled() if _switch is None else _switch
    if not on:
        return None
    if not _tried:
        _load()
    return _library


def available() -> bool:
    return library() is not None


def reason() -> str:
    """Why the native binding is not used (empty when it is)."""
    if not (_env_enabled() if _switch is None else _switch):
        return "switched off (TORSION_CHOLMOD_NATIVE=0 or use_native(False))"
    library()
    return "" if _library is not None else _reason


_layout: bool | None = None


def layout_known() -> bool:
    """Whether reading ``cholmod_factor`` fields of cvxopt's factors is safe (what cvxopt's API
    path does to learn the ordering and the factor size): the binding loaded and passed its
    self-test, or — with the binding switched off — the library is CHOLMOD 3.0.x and its
    ``cholmod_common`` holds the expected defaults (checks 1–3 of the module docstring)."""
    global _layout
    if _tried and (_library is not None or _selftest_failed):
        return _library is not None
    if _layout is None:
        _layout = _layout_checks()
    return _layout


def _layout_checks() -> bool:
    for path in _candidates():
        try:
            Library(path)
            return True
        except (OSError, AttributeError):
            continue
    return False


@contextlib.contextmanager
def use_native(flag: bool = True):
    """``with use_native(False): ...`` — analyses made inside use cvxopt's API (``True``: the
    binding where it verifies).  Factorisations made before keep their path."""
    global _switch
    old = _switch
    _switch = bool(flag)
    try:
        yield
    finally:
        _switch = old
