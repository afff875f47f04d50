"""CHOLMOD's large blocks pre-faulted (torsion.solvers.hugepages, the default; off with
TORSION_CHOLMOD_PREFAULT=0) or on transparent huge pages (opt-in with TORSION_CHOLMOD_HUGEPAGES=1)
and the lower-triangle fast path of the shifted eigen-factorisations (hermitian_lower, shifted_values).

Pre-faulting must change when CHOLMOD's pages are faulted in and nothing else: the same solutions
bit for bit with it on and off; SuiteSparse's malloc_func is the pre-faulting one only inside a
large factorisation or solve, libc's everywhere else; a block it hands out is resident at once.

The huge-page allocator must change where CHOLMOD's blocks live and nothing else: the same
solutions, bit for bit, as with libc's malloc (child processes with it on and off), the same as
a dense solve; off by default; refused where its library is not found.  The fast path must give exactly the arrays the general path gives.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

import torsion
from torsion import laplacian as lap, meshgen, solvers
from torsion.solvers import hugepages, libcholmod
from torsion.solvers.checks import check_matrix, lower_triangle

needs_binding = pytest.mark.skipif("cholmod" not in solvers.available_backends() or libcholmod.library() is None,
                                   reason="CHOLMOD binding not in use here")

_SOLVE = """
import numpy as np, sys, torsion
from torsion import laplacian as lap, meshgen, solvers
from torsion.solvers import hugepages, libcholmod
m = torsion.Mesh(*meshgen.jittered_icosphere(5, jitter=0.2, seed=0))
L, M = lap.dual_connection_laplacian(m)
A = (L + 1e-3 * M).tocsr()
F = solvers.Analysis(A, "A").factor(A)
B = np.exp(1j * np.arange(A.shape[0] * 3).reshape(-1, 3) * 0.37)
np.save(sys.argv[1], F.solve(B))
print(hugepages.status()["installed"], F.analysis.predicted_bytes(np.complex128))
"""

#: the start of the child programs that look at the allocators: the binding loaded
_CHILD_HEAD = """
import ctypes, sys, numpy as np, torsion
from torsion import laplacian as lap, meshgen, solvers
from torsion.solvers import hugepages, libcholmod
libcholmod.library()
"""

_HELD = _CHILD_HEAD + """
st = hugepages.status()
if not st["installed"]:
    print("off", st["why"].replace(" ", "_")); sys.exit()
cfg = hugepages._state["config"]
libc = ctypes.CDLL(None)
hooked = cfg.malloc_func == ctypes.cast(hugepages._state["hook"], ctypes.c_void_p).value
libc_free = cfg.free_func == ctypes.cast(libc.free, ctypes.c_void_p).value

def huge_kib():
    with open("/proc/self/smaps_rollup") as fh:
        for line in fh:
            if line.startswith("AnonHugePages:"):
                return int(line.split()[1])
    return -1

m = torsion.Mesh(*meshgen.jittered_icosphere(6, jitter=0.2, seed=0))
L, M = lap.dual_connection_laplacian(m)
A = (L + 1e-3 * M).tocsr()
an = solvers.Analysis(A, "A")
before = huge_kib()
F = an.factor(A)
print("on", hooked, libc_free, huge_kib() - before)
"""


def _child(code, *args, **env):
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "TORSION_SOLVER_BACKEND": "cholmod", **env})
    assert p.returncode == 0, p.stderr
    return p.stdout.split()


@needs_binding
def test_huge_pages_change_no_bit_of_a_solution(tmp_path):
    """The complex face Laplacian of a 20k-face icosphere (a factor of ~9 MB: its value block is
    above MIN_BYTES): with and without the huge-page allocator the same solution bit for bit, and
    the solution of the dense system; without the variable it is off."""
    on, off, default = tmp_path / "on.npy", tmp_path / "off.npy", tmp_path / "default.npy"
    got_on = _child(_SOLVE, str(on), TORSION_CHOLMOD_HUGEPAGES="1")
    got_off = _child(_SOLVE, str(off), TORSION_CHOLMOD_HUGEPAGES="0")
    env = {k: v for k, v in os.environ.items() if k != "TORSION_CHOLMOD_HUGEPAGES"}
    p = subprocess.run([sys.executable, "-c", _SOLVE, str(default)], capture_output=True, text=True,
                       env={**env, "OPENBLAS_NUM_THREADS": "1", "TORSION_SOLVER_BACKEND": "cholmod"})
    assert p.returncode == 0, p.stderr
    assert got_off[0] == "False" and p.stdout.split()[0] == "False"          # opt-in
    assert int(got_on[1]) > 2 * hugepages.MIN_BYTES                 # the factor does use the hook
    if hugepages._thp_available():
        assert got_on[0] == "True"
    x_on, x_off = np.load(on), np.load(off)
    assert np.array_equal(x_on, x_off) and np.array_equal(x_on, np.load(default))
    m = torsion.Mesh(*meshgen.jittered_icosphere(5, jitter=0.2, seed=0))
    L, M = lap.dual_connection_laplacian(m)
    A = (L + 1e-3 * M).tocsr()
    B = np.exp(1j * np.arange(A.shape[0] * 3).reshape(-1, 3) * 0.37)
    r = A @ x_on - B
    assert np.abs(r).max() <= 1e-10 * np.abs(B).max()


_PREFAULT = _CHILD_HEAD + """
st = hugepages.prefault_status()
if not st["ready"]:
    print("off", st["why"].replace(" ", "_")); sys.exit()
cfg = hugepages._prefault["config"]
libc = ctypes.CDLL(None)
malloc_addr = ctypes.cast(libc.malloc, ctypes.c_void_p).value
outside = cfg.malloc_func == malloc_addr
size = 64 << 20

def resident_kib():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("RssAnon:"):
                return int(line.split()[1])

with hugepages.prefaulting(hugepages.MIN_BYTES - 1) as on_small:
    small = cfg.malloc_func == malloc_addr
with hugepages.prefaulting(size) as on:
    hooked = cfg.malloc_func == hugepages._prefault["hook"]
    alloc = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t)(cfg.malloc_func)
    before = resident_kib()
    p = alloc(size)
    grown = resident_kib() - before
after = cfg.malloc_func == malloc_addr
libc.free.argtypes = [ctypes.c_void_p]
libc.free(p)                                 # a libc block: libc's free takes it
print("on", outside, on_small, small, on, hooked, after, grown)
"""


@needs_binding
def test_prefaulting_changes_no_bit_of_a_solution(tmp_path):
    """The same 20k-face solve as above with pre-faulting on (the default) and off
    (TORSION_CHOLMOD_PREFAULT=0): the same solution bit for bit."""
    on, off = tmp_path / "on.npy", tmp_path / "off.npy"
    _child(_SOLVE, str(on), TORSION_CHOLMOD_HUGEPAGES="0")
    _child(_SOLVE, str(off), TORSION_CHOLMOD_HUGEPAGES="0", TORSION_CHOLMOD_PREFAULT="0")
    assert np.array_equal(np.load(on), np.load(off))


@needs_binding
def test_prefaulting_hooks_only_large_calls_and_makes_blocks_resident():
    """In a child (default settings): SuiteSparse's malloc_func is libc's outside a
    ``prefaulting`` scope and inside one for less than MIN_BYTES, the hook inside one for a large
    block and libc's again after it; a 64 MiB block from the hook is resident at once (RssAnon
    grows by ≥ 60 MiB before anything is written) and libc's free takes it.  Where the kernel
    refuses MADV_POPULATE_WRITE, pre-faulting says so and is not used."""
    out = _child(_PREFAULT, TORSION_CHOLMOD_HUGEPAGES="0")
    if out[0] == "off":
        assert "MADV_POPULATE_WRITE" in out[1] or "libsuitesparseconfig" in out[1], out
        return
    # outside, inside a small scope (not switched, still libc's), inside a large one (switched, hooked), after
    assert out[1:7] == ["True", "False", "True", "True", "True", "True"], out
    assert int(out[7]) >= 60 * 1024, out


def test_prefaulting_off_when_switched_off_or_huge_pages_are_on():
    """TORSION_CHOLMOD_PREFAULT=0: not ready, and status says why; with huge pages installed the
    pre-faulting function is not used (one malloc_func at a time)."""
    out = _child("from torsion.solvers import hugepages as h, libcholmod; libcholmod.library(); "
                 "print(h.prefault_status()['ready'], h.prefault_status()['why'].replace(' ', '_'))",
                 TORSION_CHOLMOD_PREFAULT="0")
    assert out[0] == "False" and "TORSION_CHOLMOD_PREFAULT=0" in out[1]
    out = _child("from torsion.solvers import hugepages as h, libcholmod; libcholmod.library(); "
                 "print(h.status()['installed'], h.prefault_status()['ready'])", TORSION_CHOLMOD_HUGEPAGES="1")
    assert not (out[0] == "True" and out[1] == "True")


@needs_binding
def test_switched_on_the_library_allocates_through_the_hook_onto_huge_pages():
    """In a child with TORSION_CHOLMOD_HUGEPAGES=1: SuiteSparse's malloc_func is the hook, its
    free_func still libc's, and while a factor of ~67 MB is held the process's anonymous huge
    pages grow by ≥ 8 MiB (the kernel may refuse huge pages when memory is fragmented, and THP may
    be off: then the growth is not asserted)."""
    out = _child(_HELD, TORSION_CHOLMOD_HUGEPAGES="1")
    if out[0] == "off":
        assert not hugepages._thp_available(), out
        return
    assert out[1] == "True" and out[2] == "True"
    grown = int(out[3])
    if grown > 0:
        assert grown >= 8 * 1024


def test_refused_without_its_library_or_when_off(tmp_path):
    """In fresh processes (nothing installed yet): no libsuitesparseconfig beside the given
    library, or the variable unset / 0 — not installed, and status() says why."""
    out = _child("from torsion.solvers import hugepages as h; import sys; "
                 "print(h.install(sys.argv[1]), h.status()['why'].replace(' ', '_'))",
                 str(tmp_path / "libcholmod.so"), TORSION_CHOLMOD_HUGEPAGES="1")
    assert out[0] == "False" and ("libsuitesparseconfig" in out[1] or "huge_pages" in out[1])
    out = _child("from torsion.solvers import hugepages as h; print(h.install('x'), h.status()['why'])",
                 TORSION_CHOLMOD_HUGEPAGES="0")
    assert out[0] == "False" and "opt-in" in " ".join(out)


# ---------------------------------------------------------------------------- the lower triangle
def _hermitian(n=60, seed=0, duplicates=True, complex_=True, drop_diagonal=()):
    rng = np.random.default_rng(seed)
    i = rng.integers(0, n, 4 * n)
    j = rng.integers(0, n, 4 * n)
    off = i != j
    i, j = i[off], j[off]
    v = rng.standard_normal(i.size) + (1j * rng.standard_normal(i.size) if complex_ else 0.0)
    if duplicates:                                # two edges between the same elements (a Δ-complex)
        i, j, v = np.r_[i, i[:5]], np.r_[j, j[:5]], np.r_[v, 0.5 * v[:5]]
    d = np.full(n, 10.0)
    keep = np.setdiff1d(np.arange(n), drop_diagonal)
    rows = np.r_[i, j, keep]
    cols = np.r_[j, i, keep]
    vals = np.r_[v, np.conj(v), d[keep]]
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


@pytest.mark.parametrize("complex_", [True, False])
@pytest.mark.parametrize("drop", [(), (0, 7, 59)])
def test_hermitian_lower_is_the_general_paths_lower_triangle_bit_for_bit(complex_, drop):
    L = _hermitian(complex_=complex_, drop_diagonal=drop)
    a = solvers.hermitian_lower(L)
    b = lower_triangle(check_matrix(L, "L", hermitian=True, definite=False))
    assert a.dtype == b.dtype
    assert np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
    assert np.array_equal(a.data, b.data)
    assert np.array_equal((a + sp.tril(a, -1).conj().T).toarray(), L.toarray())


def test_shifted_values_are_those_of_the_assembled_shift_bit_for_bit():
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.2, seed=1))
    L, M = lap.dual_connection_laplacian(m)
    Md = M.diagonal()
    lower = solvers.hermitian_lower(L)
    an = solvers.Analysis.from_lower(lower, "L", dtype=lower.dtype)
    for sigma in (-1e-6, 0.37, -2.5):
        got = solvers.shifted_values(an, lower.data, Md, sigma)
        want = lower_triangle(check_matrix((L - sp.diags(sigma * Md)).tocsr(), "A", hermitian=False,
                                           definite=False)).data
        assert np.array_equal(got, want)
    assert np.array_equal(lower.data, solvers.hermitian_lower(L).data)            # not modified in place
