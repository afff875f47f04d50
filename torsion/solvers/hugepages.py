"""CHOLMOD's large blocks: pre-faulted in one call (default), or on transparent huge pages
(opt-in, ``TORSION_CHOLMOD_HUGEPAGES=1``).

Why.  A numeric factor is a few large blocks (the supernodal values ``L->x``: 67 MB for the
complex face Laplacian at 82k faces, 4.2M entries) written once, right after they are
allocated.  glibc serves blocks that size from fresh ``mmap`` pages, so every 4 KiB page of the
factor is first touched inside the factorisation, one page fault each — ~16,000–18,000 faults at
82k faces on *every* factorisation, several µs each in a virtual machine
(:mod:`torsion.allocator`).  NumPy asks for transparent huge pages for its own large arrays
(``madvise(MADV_HUGEPAGE)`` on every array of 4 MiB or more); the CHOLMOD of the cvxopt wheel
allocates through plain ``malloc``.

**Pre-faulting (the default, Linux ≥ 5.14).**  While CHOLMOD factors a matrix whose predicted
factor is at least :data:`MIN_BYTES`, or solves a block of at least that many bytes
(:func:`prefaulting`, called by :mod:`.libcholmod` under its lock), SuiteSparse's ``malloc_func``
is a function that hands every block of at least :data:`MIN_BYTES` to libc's ``malloc`` and then
populates its pages writable in one ``madvise(MADV_POPULATE_WRITE)`` call — the same pages the
factorisation would fault in one by one, without a trap per page (measured, ico6 face field,
one thread, fresh process: the numeric factorisation 172 → 154 ms, the two 4-column solves 76 →
71 ms).  Blocks are libc blocks as before (libc's ``free`` and ``realloc`` take them); outside
those calls the pointer is libc's ``malloc`` again, so small factorisations and solves pay
nothing.  ``TORSION_CHOLMOD_PREFAULT=0`` switches it off; on kernels without
``MADV_POPULATE_WRITE`` (checked once on a scratch mapping) it is not used.

Why huge pages are opt-in.  Measured here (one thread, fresh processes, load ~3–4; docs/speed.md, "How CHOLMOD is
called"): the second and later factorisations of a process get faster — 0.17–0.22 → 0.135–0.16 s
at 82k faces, 1.28 → 1.08–1.10 s at 328k (~300 / ~2,100 faults instead of 16,400 / 80,000) —
but the *first* one does not: at 82k it is unchanged within the noise (0.19–0.25 s against
0.20–0.21 s) and at 328k it is slower (1.57–1.72 s against 1.27–1.49 s, the system time
0.51–0.57 s against 0.22 s: in this virtual machine fresh 2 MiB pages cost more to hand out
than the 4 KiB ones they replace).  A process that factors once — most scripts, and the
benchmarks' first field — would lose; a long-running one that factors many times (a batch, the
viewer) gains.  So it is off unless ``TORSION_CHOLMOD_HUGEPAGES=1`` (and then pre-faulting is not
used: the huge-page function is SuiteSparse's ``malloc_func`` for the whole process).

What.  SuiteSparse (4.4, the wheel's ``libsuitesparseconfig``) allocates through the function
pointers of its global ``SuiteSparse_config`` (``malloc_func``, ``calloc_func``,
``realloc_func``, ``free_func``, ...).  :func:`install` replaces ``malloc_func`` by a function
that gives every block of at least :data:`MIN_BYTES` (4 MiB) from ``posix_memalign`` at a 2 MiB
boundary and ``madvise(MADV_HUGEPAGE)`` over the whole huge pages inside it, and smaller blocks
from libc's ``malloc`` unchanged.  Every block is still a libc block, so libc's ``free`` and
``realloc`` (left in place) take it, blocks allocated before or after the switch alike.  The
arithmetic does not change, in either mode: the same blocks at other addresses, or the same
pages faulted earlier (``tests/test_hugepages.py`` compares solutions with each on and off, bit
for bit).

Safety.  Installed (when the binding of :mod:`.libcholmod` has verified its library) only when
all of these hold: huge pages: ``TORSION_CHOLMOD_HUGEPAGES=1`` and transparent huge pages not
``[never]`` (``/sys/kernel/mm/transparent_hugepage/enabled``); pre-faulting: not switched off and
``MADV_POPULATE_WRITE`` accepted; both: Linux, one ``libsuitesparseconfig``
beside the verified library; the four allocation pointers of its ``SuiteSparse_config`` are
exactly libc's ``malloc``, ``calloc``, ``realloc`` and ``free`` (the layout is the one written
here, and nobody replaced them).  The function is a ctypes callback kept alive for the process's
life; any failure inside it falls back to libc's ``malloc``; at exit the original pointer is put
back before the interpreter goes away.  :func:`status` says whether either is installed and why not.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import glob
import mmap
import os
import sys

__all__ = ["install", "status", "prefaulting", "prefault_status", "MIN_BYTES", "HUGE_PAGE"]

HUGE_PAGE = 2 << 20           #: transparent huge page size on x86-64 and arm64 (4 KiB base pages)
MIN_BYTES = 2 * HUGE_PAGE      #: blocks from this size on go on huge pages (NumPy's threshold: 4 MiB)
MADV_HUGEPAGE = 14
MADV_POPULATE_WRITE = 23      #: Linux 5.14: populate (prefault) page tables writable
PAGE = mmap.PAGESIZE

_state = {"installed": False, "why": "not tried"}
_prefault = {"ready": False, "why": "not tried"}


class _Config(ctypes.Structure):
    """The leading fields of ``SuiteSparse_config`` (SuiteSparse_config.h, 4.x)."""

    _fields_ = [(name, ctypes.c_void_p) for name in ("malloc_func", "calloc_func", "realloc_func", "free_func")]


def _thp_available() -> bool:
    try:
        with open("/sys/kernel/mm/transparent_hugepage/enabled") as fh:
            return "[never]" not in fh.read()
    except OSError:
        return False


def _config(cholmod_path: str, state: dict):
    """(SuiteSparse_config, its library, libc, libc's malloc as a callable, madvise) for the CHOLMOD
    library at ``cholmod_path``, or None with ``state["why"]`` saying why not (module docstring,
    "Safety")."""
    got = _config_or_reason(cholmod_path)
    if isinstance(got, str):
        state["why"] = got
        return None
    return got


def _config_or_reason(cholmod_path: str):
    """:func:`_config`'s tuple, or the reason as a string."""
    if not sys.platform.startswith("linux"):
        return "not Linux"
    paths = sorted(glob.glob(os.path.join(os.path.dirname(cholmod_path), "libsuitesparseconfig*")))
    if len(paths) != 1:
        return f"{len(paths)} libsuitesparseconfig files beside {os.path.basename(cholmod_path)}"
    try:
        ssc = ctypes.CDLL(paths[0])                 # the instance CHOLMOD is linked to (same file)
        cfg = _Config.in_dll(ssc, "SuiteSparse_config")
        libc = ctypes.CDLL(None)
        addr = {name: ctypes.cast(getattr(libc, name), ctypes.c_void_p).value
                for name in ("malloc", "calloc", "realloc", "free")}
    except (OSError, ValueError, AttributeError) as exc:
        return f"SuiteSparse_config not readable: {exc}"
    have = (cfg.malloc_func, cfg.calloc_func, cfg.realloc_func, cfg.free_func)
    if have != (addr["malloc"], addr["calloc"], addr["realloc"], addr["free"]):
        return "SuiteSparse_config does not hold libc's allocator (another layout, or replaced)"
    malloc = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t)(addr["malloc"])
    madvise = libc.madvise
    madvise.restype, madvise.argtypes = ctypes.c_int, [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    return cfg, ssc, libc, malloc, madvise


def install(cholmod_path: str) -> bool:
    """Route SuiteSparse's large allocations to transparent huge pages (module docstring) for the
    CHOLMOD library at ``cholmod_path`` (its ``libsuitesparseconfig`` beside it); True if installed
    now or before.  Idempotent.  When huge pages are off, prepares pre-faulting instead
    (:func:`prefaulting`)."""
    if _state["installed"]:
        return True
    if os.environ.get("TORSION_CHOLMOD_HUGEPAGES", "0").strip().lower() not in ("1", "true", "yes", "on"):
        _state["why"] = "off (opt-in: TORSION_CHOLMOD_HUGEPAGES=1)"
        _prepare_prefault(cholmod_path)
        return False
    if not sys.platform.startswith("linux") or not _thp_available():
        _state["why"] = "no transparent huge pages (not Linux, or [never])"
        _prepare_prefault(cholmod_path)
        return False
    got = _config(cholmod_path, _state)
    if got is None:
        return False
    cfg, ssc, libc, malloc, madvise = got
    _prefault["why"] = "not used: huge pages are on (TORSION_CHOLMOD_HUGEPAGES=1)"
    memalign = libc.posix_memalign
    memalign.restype, memalign.argtypes = ctypes.c_int, [ctypes.POINTER(ctypes.c_void_p), ctypes.c_size_t,
                                                         ctypes.c_size_t]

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
    """``{"installed": bool, "why": str}`` of the huge-page allocator (module docstring)."""
    return {"installed": bool(_state["installed"]), "why": str(_state["why"])}


def prefault_status() -> dict:
    """``{"ready": bool, "why": str}`` of pre-faulting (module docstring)."""
    return {"ready": bool(_prefault["ready"]), "why": str(_prefault["why"])}


def _populate_works(madvise) -> bool:
    """Whether this kernel accepts ``MADV_POPULATE_WRITE`` (on a scratch anonymous mapping)."""
    try:
        m = mmap.mmap(-1, 2 * PAGE, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    except (OSError, ValueError):
        return False
    try:
        buf = (ctypes.c_char * (2 * PAGE)).from_buffer(m)
        ok = madvise(ctypes.addressof(buf), 2 * PAGE, MADV_POPULATE_WRITE) == 0
        del buf
        return ok
    finally:
        m.close()


def _prepare_prefault(cholmod_path: str) -> bool:
    """Build (not install) the pre-faulting ``malloc_func`` for the library at ``cholmod_path``."""
    if _prefault["ready"]:
        return True
    if os.environ.get("TORSION_CHOLMOD_PREFAULT", "1").strip().lower() in ("0", "false", "no", "off"):
        _prefault["why"] = "off (TORSION_CHOLMOD_PREFAULT=0)"
        return False
    got = _config(cholmod_path, _prefault)
    if got is None:
        return False
    cfg, ssc, _, malloc, madvise = got
    if not _populate_works(madvise):
        _prefault["why"] = "the kernel does not accept MADV_POPULATE_WRITE (Linux < 5.14)"
        return False
    mask = ~(PAGE - 1)

    def allocate(size):
        p = malloc(size)
        if p and size >= MIN_BYTES:
            try:
                lo = (p + PAGE - 1) & mask                   # whole pages inside the block
                madvise(lo, (p + size - lo) & mask, MADV_POPULATE_WRITE)
            except Exception:                            # never let a Python error reach CHOLMOD
                pass
        return p

    hook = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t)(allocate)
    _prefault.update(ready=True, why="ready", hook=ctypes.cast(hook, ctypes.c_void_p).value, callback=hook,
                     config=cfg, library=ssc, original=cfg.malloc_func)
    return True


@contextlib.contextmanager
def prefaulting(nbytes: int):
    """Inside: SuiteSparse's ``malloc_func`` pre-faults every block of at least :data:`MIN_BYTES`
    (module docstring) — when ``nbytes`` (the caller's estimate of its largest block) reaches
    MIN_BYTES and pre-faulting is ready; otherwise nothing changes.  The caller holds the lock of
    every CHOLMOD call (:class:`torsion.solvers.libcholmod.Library`)."""
    if not (_prefault["ready"] and nbytes >= MIN_BYTES):
        yield False
        return
    cfg, original = _prefault["config"], _prefault["original"]
    cfg.malloc_func = _prefault["hook"]
    try:
        yield True
    finally:
        cfg.malloc_func = original
