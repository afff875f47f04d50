"""Exact polyhedral geodesics from one source to many targets with one MMP propagation.

``source_paths(V, F, s, targets)`` → (exact distance at every vertex, the point of each target's
exact shortest path next to s, each path's length).  Kirsanov's MMP implementation (the C++
headers the ``pygeodesic`` package ships) propagates the windows over the whole mesh once and
traces every target's path back through them; pygeodesic's own ``geodesicDistance`` propagates
anew for every (source, target) pair (≈ 1.5 s a path on a 50k-face mesh), which made the exact
angle references of bench_logmap_accuracy.py cost one propagation per path.  The same algorithm,
the same paths (checked against pygeodesic in tests/test_mmp_paths.py).

``benchmarks/mmp_paths.cpp`` is compiled on first use with the system's C++ compiler into
``out/build/`` (git-ignored) and called through ctypes; ``available()`` says whether that worked
(the benchmark falls back to pygeodesic's per-path calls otherwise).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "mmp_paths.cpp"
BUILD = HERE.parent / "out" / "build"
_LIB = None


def _include_dir() -> Path:
    import pygeodesic
    return Path(pygeodesic.__file__).resolve().parent / "geodesic_kirsanov"


def _library():
    """The compiled helper (built when missing or older than its source), or None."""
    global _LIB
    if _LIB is not None:
        return _LIB
    so = BUILD / "mmp_paths.so"
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if not so.exists() or so.stat().st_mtime < SOURCE.stat().st_mtime:
        if cxx is None:
            return None
        BUILD.mkdir(parents=True, exist_ok=True)
        tmp = so.with_suffix(f".{os.getpid()}.so")
        r = subprocess.run([cxx, "-O2", "-shared", "-fPIC", "-std=c++14", "-w", f"-I{_include_dir()}",
                            str(SOURCE), "-o", str(tmp)], capture_output=True, text=True)
        if r.returncode != 0:
            return None
        tmp.replace(so)
    lib = ctypes.CDLL(str(so))
    dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
    lib.mmp_source_paths.argtypes = [dp, ctypes.c_int, ip, ctypes.c_int, ctypes.c_int, ip, ctypes.c_int, dp, dp, dp]
    lib.mmp_source_paths.restype = ctypes.c_int
    _LIB = lib
    return lib


def available() -> bool:
    try:
        return _library() is not None
    except (OSError, ImportError):
        return False


def source_paths(V, F, s: int, targets):
    """(dist (nV,), first (len(targets), 3), length (len(targets),)) from one MMP propagation at
    vertex ``s``: the exact polyhedral distance at every vertex (GEODESIC_INF ≈ 1e100 where not
    reached), the point next to s on each target's exact shortest path (NaN for a path of one
    point) and each path's length."""
    lib = _library()
    if lib is None:
        raise RuntimeError("the MMP helper could not be built (no C++ compiler?)")
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int32)
    t = np.ascontiguousarray(targets, np.int32)
    dist = np.empty(len(V))
    first = np.empty((len(t), 3))
    length = np.empty(len(t))

    def ptr(a, kind):
        return a.ctypes.data_as(ctypes.POINTER(kind))
    lib.mmp_source_paths(ptr(V, ctypes.c_double), len(V), ptr(F, ctypes.c_int), len(F), int(s),
                         ptr(t, ctypes.c_int), len(t), ptr(dist, ctypes.c_double), ptr(first, ctypes.c_double),
                         ptr(length, ctypes.c_double))
    dist[dist >= 1e99] = np.inf
    return dist, first, length
