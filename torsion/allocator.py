"""The process's memory allocator: keep freed blocks for reuse instead of handing them back to the
operating system after every NumPy temporary.

Why.  glibc's ``malloc`` serves a block above ``M_MMAP_THRESHOLD`` (128 KiB, rising with the
blocks freed) from fresh ``mmap`` pages, and returns the heap's top to the system once more
than ``M_TRIM_THRESHOLD`` of it is free.  The batched queries, the heat method and the
eigen-solves make (nV, k) and (nF, k) temporaries of a few MiB on every call, so each call
faults in new pages — and a page fault is expensive in a virtual machine: measured here, ~3–6 µs
per 4 KiB page.  ``s = re * re; s += im * im`` on two 9,000 × 36 arrays (the modulus of the heat
method's face gradients, 64 distances on a 9k-face mesh) took 4–8 ms with glibc's defaults and
0.24 ms with the settings below, and 64 batched distances on that mesh take about half the time
(benchmarks/bench_allocator.py).

What.  At ``import torsion``, once, on glibc only (Linux; elsewhere nothing happens):

* ``mallopt(M_MMAP_THRESHOLD, 32 MiB)`` — glibc's largest value: blocks up to 32 MiB come from
  the heap and are reused; larger ones still come from ``mmap`` and go back at ``free``;
* ``mallopt(M_TRIM_THRESHOLD, 512 MiB)`` — the heap's free top is returned only above 512 MiB;
* ``mallopt(M_TOP_PAD, 16 MiB)`` — the heap grows in steps of at least 16 MiB.

Cost: up to 512 MiB of freed heap stays in the process after a large computation (it is reused
by the next one; peak resident memory is what ``benchmarks/bench_logmap.py`` measures).  Not
done when ``TORSION_MALLOC_TUNING=0`` or when the user tunes malloc already (any of
``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_``, ``MALLOC_TOP_PAD_``, ``GLIBC_TUNABLES``
set).  :func:`settings` says what was applied.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["tune", "settings", "M_MMAP_THRESHOLD", "M_TRIM_THRESHOLD", "M_TOP_PAD"]

#: glibc's mallopt parameter numbers (malloc.h)
M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
#: what :func:`tune` sets (bytes)
VALUES = {M_MMAP_THRESHOLD: 32 * 2 ** 20, M_TRIM_THRESHOLD: 512 * 2 ** 20, M_TOP_PAD: 16 * 2 ** 20}
_USER_VARS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_", "GLIBC_TUNABLES")
_applied: dict = {}
_why = "not tried"


def tune() -> bool:
    """Apply :data:`VALUES` with glibc's ``mallopt`` (module docstring); True if applied.  Idempotent."""
    global _why
    if _applied:
        return True
    if os.environ.get("TORSION_MALLOC_TUNING", "1").strip().lower() in ("0", "false", "no", "off"):
        _why = "TORSION_MALLOC_TUNING=0"
        return False
    user = [v for v in _USER_VARS if os.environ.get(v)]
    if user:
        _why = f"the user's {user[0]} is kept"
        return False
    if not sys.platform.startswith("linux"):
        _why = f"not glibc ({sys.platform})"
        return False
    try:
        libc = ctypes.CDLL(None)                    # the process's own symbols: libc is loaded already
        mallopt = libc.mallopt
        gnu = libc.gnu_get_libc_version            # glibc only (musl has no mallopt parameters)
    except (OSError, AttributeError):
        _why = "not glibc"
        return False
    gnu.restype = ctypes.c_char_p
    mallopt.restype, mallopt.argtypes = ctypes.c_int, [ctypes.c_int, ctypes.c_int]
    for param, value in VALUES.items():
        if mallopt(param, value) != 1:              # mallopt returns 1 on success
            _why = f"mallopt({param}, {value}) refused"
            return False
        _applied[param] = value
    _why = f"glibc {gnu().decode()}"
    return True


def settings() -> dict:
    """What :func:`tune` applied ({parameter: bytes}, empty if nothing) and why, as
    ``{"applied": {...}, "why": str}``."""
    names = {M_MMAP_THRESHOLD: "M_MMAP_THRESHOLD", M_TRIM_THRESHOLD: "M_TRIM_THRESHOLD", M_TOP_PAD: "M_TOP_PAD"}
    return {"applied": {names[k]: v for k, v in _applied.items()}, "why": _why}
