"""Argument checks shared by the public functions (one rule and one message format everywhere).

Integers follow Python's :func:`operator.index` rule, the one sequence indexing uses: ``int``
and NumPy integers (anything with ``__index__``) are accepted; ``bool`` is refused (``True``
is not a vertex), and so are floats — even ``4.0`` — and strings.  A refusal is an
:class:`~torsion.errors.InputError` naming the argument and what was given.  The command line
parses its own strings into ints before it calls the library.
"""

from __future__ import annotations

import operator

import numpy as np

from .errors import InputError

__all__ = ["as_int", "check_n", "check_index", "per_element", "all_finite"]


def _shown(x) -> str:
    text = repr(x)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(x).__name__})"


def as_int(x, what: str) -> int:
    """``x`` as a Python int under :func:`operator.index` semantics; :class:`InputError` naming
    ``what`` for a bool, a float (even ``4.0``), a string or anything else."""
    if isinstance(x, (bool, np.bool_)):
        raise InputError(f"{what} must be an integer, got the boolean {x!r}")
    try:
        return operator.index(x)
    except TypeError:
        hint = ""
        if isinstance(x, (float, np.floating)) and np.isfinite(x) and float(x) == round(float(x)):
            hint = f" (pass the integer {int(round(float(x)))}, not a float)"
        elif isinstance(x, str):
            hint = " (pass an int, not a string)"
        raise InputError(f"{what} must be an integer, got {_shown(x)}{hint}") from None


def check_n(n) -> int:
    """The symmetry order n as an int ≥ 1 (1 vector, 2 line, 4 cross field); InputError otherwise."""
    what = "a positive integer: 1 vector, 2 line, 4 cross field"
    try:
        v = as_int(n, "symmetry order n")
    except InputError as exc:
        raise InputError(f"{exc} ({what})") from None
    if v < 1:
        raise InputError(f"symmetry order n must be ≥ 1, got {v} ({what})")
    return v


def check_index(i, count: int, what: str, element: str = "vertex") -> int:
    """``i`` as an int in ``[0, count)`` (no negative indexing from the end); :class:`InputError`
    naming ``what`` and the valid range otherwise.  ``element`` is "vertex", "face", "edge", ...;
    the message says "the mesh has <count> <element>s"."""
    v = as_int(i, what)
    if not 0 <= v < count:
        plural = {"vertex": "vertices"}.get(element, element + "s")
        rng = f"0..{count - 1}" if count else "none"
        raise InputError(f"{what} {v} is out of range: the mesh has {count} {plural} ({rng})")
    return v


def per_element(a, n: int, what: str, element: str) -> np.ndarray:
    """``a`` as a float array with one finite value per ``element`` ("vertex", "edge", "face").

    Raises :class:`InputError` naming ``what``, the expected shape, or the first non-finite entry.
    """
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be numeric, one value per {element}") from None
    if arr.shape != (n,):
        raise InputError(f"{what} must have one value per {element}: expected shape ({n},), got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise InputError(f"{what} has NaN or infinite values (first at {element} {int(np.flatnonzero(bad)[0])})")
    return arr


def all_finite(values: np.ndarray) -> bool:
    """Whether every entry of the real or complex array ``values`` is finite: its smallest and
    largest (real and imaginary) entries are — NaN propagates through min and max; two
    reductions, no boolean temporary, and no copy (a contiguous complex array is read as its
    float view, any other through its real and imaginary parts)."""
    if values.size == 0:
        return True
    X = values.T if values.flags.f_contiguous and not values.flags.c_contiguous else values
    if np.iscomplexobj(X):
        parts = (X.view(np.float64),) if X.flags.c_contiguous else (X.real, X.imag)
    else:
        parts = (X,)
    return all(bool(np.isfinite(p.min()) and np.isfinite(p.max())) for p in parts)
