"""Which native library factors the matrices: CHOLMOD through cvxopt, or the permissive pair
cholespy + SciPy SuperLU.

``"cholmod"`` (default when ``cvxopt`` imports): SuiteSparse CHOLMOD as bundled in the cvxopt
wheels — supernodal LLᴴ for real symmetric *and complex Hermitian* matrices, simplicial LDLᴴ
for numerically indefinite ones, AMD ordering, a symbolic analysis that tells the factor's size
before it is computed.  cvxopt is GPL-3.0-or-later (and CHOLMOD's Supernodal module is GPL):
it is an optional dependency of this MIT-licensed library (``pip install torsion[fast]``), never
imported unless installed.

``"scipy"`` (the fallback when cvxopt is not importable, or chosen): cholespy (BSD) for
positive-definite matrices — complex Hermitian ones through their real 2n × 2n form — and
SciPy's SuperLU (BSD) for indefinite ones.  Everything runs on either backend; the permissive
one is slower (PERF.md: a complex LU or the real 2n form costs 3–5× CHOLMOD's complex LLᴴ).

Choose with the environment variable ``TORSION_SOLVER_BACKEND`` (``auto``, ``cholmod``,
``scipy``; read on first use) or :func:`set_backend` / the :func:`use_backend` context manager.
"""

from __future__ import annotations

import contextlib
import importlib
import os

from ..errors import InputError, SolverError

__all__ = ["BACKENDS", "NotPositiveDefinite", "available_backends", "get_backend", "set_backend", "use_backend"]


class NotPositiveDefinite(SolverError):
    """A Cholesky (LLᴴ) factorisation met a non-positive pivot; ``row`` (the caller's row
    numbering, when the backend reports it) is where it failed.  Raised by the backends and
    handled by :meth:`torsion.solvers.Analysis.factor` according to its ``indefinite`` policy."""

    def __init__(self, row=None, message: str | None = None):
        where = f" at row {row}" if row is not None else ""
        super().__init__(message or f"the matrix is not positive definite (Cholesky pivot ≤ 0{where})",
                         kind="not_positive_definite", row=row)

BACKENDS = ("cholmod", "scipy")
_chosen: str | None = None
_available: dict = {}


def _importable(name: str) -> bool:
    if name not in _available:
        module = "cvxopt.cholmod" if name == "cholmod" else "cholespy"
        try:
            importlib.import_module(module)
            _available[name] = True
        except Exception:                          # not installed, or a broken wheel
            _available[name] = False
    return _available[name]


def available_backends() -> tuple:
    """The backends that can be used here, in order of preference."""
    return tuple(b for b in BACKENDS if _importable(b))


def _resolve(name: str) -> str:
    name = str(name).lower()
    if name == "auto":                     # the first that imports (the others stay unimported)
        for b in BACKENDS:
            if _importable(b):
                return b
        raise InputError("no sparse solver backend is installed: pip install cvxopt (CHOLMOD, GPL) "
                         "or cholespy (BSD)")
    if name not in BACKENDS:
        raise InputError(f"unknown solver backend {name!r}: choose 'auto', 'cholmod' or 'scipy'")
    if not _importable(name):
        pkg = "cvxopt" if name == "cholmod" else "cholespy"
        raise InputError(f"solver backend {name!r} is not available: {pkg} does not import")
    return name


def get_backend() -> str:
    """The backend in use (``TORSION_SOLVER_BACKEND`` or :func:`set_backend`; default: the
    first available of cholmod, scipy)."""
    global _chosen
    if _chosen is None:
        _chosen = _load(_resolve(os.environ.get("TORSION_SOLVER_BACKEND", "auto")))
    return _chosen


def _load(name: str) -> str:
    """Import backend ``name``'s module (and load CHOLMOD's native library) now, not inside the
    first factorisation: a set-up timed from the arrays on includes no import.  Returns ``name``."""
    importlib.import_module(".cholmod" if name == "cholmod" else ".permissive", __package__)
    if name == "cholmod":
        from . import libcholmod
        libcholmod.library()
    return name


def set_backend(name: str = "auto") -> str:
    """Use backend ``name`` (``"auto"``, ``"cholmod"``, ``"scipy"``) from now on; returns it.
    Factorisations made before keep their backend."""
    global _chosen
    _chosen = _load(_resolve(name))
    return _chosen


@contextlib.contextmanager
def use_backend(name: str):
    """``with use_backend("scipy"): ...`` — a backend for the enclosed code only."""
    global _chosen
    old = get_backend()
    set_backend(name)
    try:
        yield _chosen
    finally:
        _chosen = old
