"""CHOLMOD's large blocks on transparent huge pages — opt-in (``TORSION_CHOLMOD_HUGEPAGES=1``).

Why.  A numeric factor is a few large blocks (the supernodal values ``L->x``: 67 MB for the
complex face Laplacian at 82k faces, 4.2M entries) written once, right after they are
allocated.  glibc serves blocks that size from fresh ``mmap`` pages, so every 4 KiB page of the
factor is first touched inside the factorisation, one page fault each — ~16,000–18,000 faults at
82k faces on *every* factorisation, several µs each in a virtual machine
(:mod:`torsion.allocator`).  NumPy asks for transparent huge pages for its own large arrays
(``madvise(MADV_HUGEPAGE)`` on every array of 4 MiB or more); the CHOLMOD of the cvxopt wheel
allocates through plain ``malloc``.

Why opt-in.  Measured here (one thread, fresh processes, load ~3–4; docs/speed.md, "How CHOLMOD is
called"): the second and later factorisations of a process get faster — 0.17–0.22 → 0.135–0.16 s
at 82k faces, 1.28 → 1.08–1.10 s at 328k (~300 / ~2,100 faults instead of 16,400 / 80,000) —
but the *first* one does not: at 82k it is unchanged within the noise (0.19–0.25 s against
0.20–0.21 s) and at 328k it is slower (1.57–1.72 s against 1.27–1.49 s, the system time
0.51–0.57 s against 0.22 s: in this virtual machine fresh 2 MiB pages cost more to hand out
than the 4 KiB ones they replace).  A process that factors once — most scripts, and the
benchmarks' first field — would lose; a long-running one that factors many times (a batch, the
viewer) gains.  So it is off unless ``TORSION_CHOLMOD_HUGEPAGES=1``.

What.  SuiteSparse (4.4, the wheel's ``libsuitesparseconfig``) allocates through the function
pointers of its global ``SuiteSparse_config`` (``malloc_func``, ``calloc_func``,
``realloc_func``, ``free_func``, ...).  :func:`install` replaces ``malloc_func`` by a function
that gives every block of at least :data:`MIN_BYTES` (4 MiB) from ``posix_memalign`` at a 2 MiB
boundary and ``madvise(MADV_HUGEPAGE)`` over the whole huge pages inside it, and smaller blocks
from libc's ``malloc`` unchanged.  Every block is still a libc block, so libc's ``free`` and
``realloc`` (left in place) take it, blocks allocated before or after the switch alike.  The
arithmetic does not change: the same blocks at other addresses (``tests/test_hugepages.py``
compares solutions with it on and off, bit for bit).

Safety.  Installed (when the binding of :mod:`.libcholmod` has verified its library) only when
all of these hold: ``TORSION_CHOLMOD_HUGEPAGES=1``; Linux with transparent huge pages not
``[never]`` (``/sys/kernel/mm/transparent_hugepage/enabled``); one ``libsuitesparseconfig``
beside the verified library; the four allocation pointers of its ``SuiteSparse_config`` are
exactly libc's ``malloc``, ``calloc``, ``realloc`` and ``free`` (the layout is the one written
here, and nobody replaced them).  The function is a ctypes callback kept alive for the process's
life; any failure inside it falls back to libc's ``malloc``; at exit the original pointer is put
back before the interpreter goes away.  :func:`status` says whether it is installed and why not.
"""

from __future__ import annotations

import atexit
import ctypes
import glob
import os
import sys

__all__ = ["install", "status", "MIN_BYTES", "HUGE_PAGE"]

HUGE_PAGE = 2 << 20           #: transparent huge page size on x86-64 and arm64 (4 KiB base pages)
MIN_BYTES = 2 * HUGE_PAGE      #: blocks from this size on go on huge pages (NumPy's threshold: 4 MiB)
MADV_HUGEPAGE = 14

_state = {"installed": False, "why": "not tried"}


class _Config(ctypes.Structure):
    """The leading fields of ``SuiteSparse_config`` (SuiteSparse_config.h, 4.x)."""

    _fields_ = [(name, ctypes.c_void_p) for name in ("malloc_func", "calloc_func", "realloc_func", "free_func")]


def _thp_available() -> bool:
    try:
        with open("/sys/kernel/mm/transparent_hugepage/enabled") as fh:
            return "[never]" not in fh.read()
    except OSError:
        return False


def install(cholmod_path: str) -> bool:
    """Route SuiteSparse's large allocations to transparent huge pages (module docstring) for the
    CHOLMOD library at ``cholmod_path`` (its ``libsuitesparseconfig`` beside it); True if installed
    now or before.  Idempotent."""
    if _state["installed"]:
        return True
    if os.environ.get("TORSION_CHOLMOD_HUGEPAGES", "0").strip().lower() not in ("1", "true", "yes", "on"):
        _state["why"] = "off (opt-in: TORSION_CHOLMOD_HUGEPAGES=1)"
        return False
    if not sys.platform.startswith("linux") or not _thp_available():
        _state["why"] = "no transparent huge pages (not Linux, or [never])"
        return False
    paths = sorted(glob.glob(os.path.join(os.path.dirname(cholmod_path), "libsuitesparseconfig*")))
    if len(paths) != 1:
        _state["why"] = f"{len(paths)} libsuitesparseconfig files beside {os.path.basename(cholmod_path)}"
        return False
    try:
        ssc = ctypes.CDLL(paths[0])                 # the instance CHOLMOD is linked to (same file)
        cfg = _Config.in_dll(ssc, "SuiteSparse_config")
        libc = ctypes.CDLL(None)
        addr = {name: ctypes.cast(getattr(libc, name), ctypes.c_void_p).value
                for name in ("malloc", "calloc", "realloc", "free")}
    except (OSError, ValueError, AttributeError) as exc:
        _state["why"] = f"SuiteSparse_config not readable: {exc}"
        return False
    have = (cfg.malloc_func, cfg.calloc_func, cfg.realloc_func, cfg.free_func)
    if have != (addr["malloc"], addr["calloc"], addr["realloc"], addr["free"]):
        _state["why"] = "SuiteSparse_config does not hold libc's allocator (another layout, or replaced)"
        return False
    malloc = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t)(addr["malloc"])
    memalign = libc.posix_memalign
    memalign.restype, memalign.argtypes = ctypes.c_int, [ctypes.POINTER(ctypes.c_void_p), ctypes.c_size_t,
                                                         ctypes.c_size_t]
    madvise = libc.madvise
    madvise.restype, madvise.argtypes = ctypes.c_int, [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]

    def allocate(size):
        if size >= MIN_BYTES:
            try:
                p = ctypes.c_void_p()
                if memalign(ctypes.byref(p), HUGE_PAGE, size) == 0 and p.value:
                    madvise(p.value, size // HUGE_PAGE * HUGE_PAGE, MADV_HUGEPAGE)   # whole pages inside
                    return p.value
            except Exception:                        # never let a Python error reach CHOLMOD
                pass
        return malloc(size)

    hook = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t)(allocate)
    original = cfg.malloc_func
    cfg.malloc_func = ctypes.cast(hook, ctypes.c_void_p).value
    _state.update(installed=True, why="installed", hook=hook, config=cfg, library=ssc, original=original)

    def restore():                                   # before the interpreter (and the callback) go away
        cfg.malloc_func = original
        _state["installed"] = False
        _state["why"] = "restored at exit"

    atexit.register(restore)
    return True


def status() -> dict:
    """``{"installed": bool, "why": str}`` (module docstring)."""
    return {"installed": bool(_state["installed"]), "why": str(_state["why"])}
