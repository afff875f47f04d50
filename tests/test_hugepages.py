"""CHOLMOD's large blocks on transparent huge pages (torsion.solvers.hugepages) and the
lower-triangle fast path of the shifted eigen-factorisations (hermitian_lower, shifted_values).

The huge-page allocator must change where CHOLMOD's blocks live and nothing else: the same
solutions, bit for bit, as with libc's malloc (a child process with it switched off), the same
as a dense solve; switched off by the environment; refused where the library's allocator is not
the expected one.  The fast path must give exactly the arrays the general path gives.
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


def _child(code, *args, **env):
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "TORSION_SOLVER_BACKEND": "cholmod", **env})
    assert p.returncode == 0, p.stderr
    return p.stdout.split()


@needs_binding
def test_huge_pages_change_no_bit_of_a_solution(tmp_path):
    """The complex face Laplacian of a 20k-face icosphere (a factor of ~9 MB: its value block is
    above MIN_BYTES): with and without the huge-page allocator the same solution bit for bit, and
    the solution of the dense system."""
    on, off = tmp_path / "on.npy", tmp_path / "off.npy"
    got_on = _child(_SOLVE, str(on))
    got_off = _child(_SOLVE, str(off), TORSION_CHOLMOD_HUGEPAGES="0")
    assert got_off[0] == "False"
    assert int(got_on[1]) > 2 * hugepages.MIN_BYTES                 # the factor does use the hook
    if hugepages._thp_available():
        assert got_on[0] == "True"
    x_on, x_off = np.load(on), np.load(off)
    assert np.array_equal(x_on, x_off)
    m = torsion.Mesh(*meshgen.jittered_icosphere(5, jitter=0.2, seed=0))
    L, M = lap.dual_connection_laplacian(m)
    A = (L + 1e-3 * M).tocsr()
    B = np.exp(1j * np.arange(A.shape[0] * 3).reshape(-1, 3) * 0.37)
    r = A @ x_on - B
    assert np.abs(r).max() <= 1e-10 * np.abs(B).max()


@needs_binding
def test_installed_here_the_library_allocates_through_the_hook():
    st = hugepages.status()
    if not hugepages._thp_available():
        assert not st["installed"]
        return
    assert st["installed"], st["why"]
    cfg = hugepages._state["config"]
    import ctypes
    assert cfg.malloc_func == ctypes.cast(hugepages._state["hook"], ctypes.c_void_p).value
    libc = ctypes.CDLL(None)
    assert cfg.free_func == ctypes.cast(libc.free, ctypes.c_void_p).value      # libc frees every block


@needs_binding
def test_a_large_block_lands_on_huge_pages():
    """While a factor of ≥ 40 MB is held, the process's anonymous huge pages grow (the kernel may
    refuse huge pages when memory is fragmented: then the test is skipped, not failed)."""
    if not hugepages.status()["installed"] or not os.path.exists("/proc/self/smaps_rollup"):
        pytest.skip("huge pages not in use here")

    def huge_kib():
        with open("/proc/self/smaps_rollup") as fh:
            for line in fh:
                if line.startswith("AnonHugePages:"):
                    return int(line.split()[1])
        return None

    m = torsion.Mesh(*meshgen.jittered_icosphere(6, jitter=0.2, seed=0))
    L, M = lap.dual_connection_laplacian(m)
    A = (L + 1e-3 * M).tocsr()
    an = solvers.Analysis(A, "A")
    before = huge_kib()
    if before is None:
        pytest.skip("no AnonHugePages in smaps_rollup")
    F = an.factor(A)
    grown = huge_kib() - before
    del F
    if grown <= 0:
        pytest.skip("the kernel gave no huge pages (fragmented memory?)")
    assert grown >= 8 * 1024                     # ≥ 8 MiB of the ~67 MB factor on huge pages


def test_refused_without_its_library_or_when_switched_off(tmp_path):
    """In fresh processes (nothing installed yet): no libsuitesparseconfig beside the given
    library, or TORSION_CHOLMOD_HUGEPAGES=0 — not installed, and status() says why."""
    out = _child("from torsion.solvers import hugepages as h; import sys; "
                 "print(h.install(sys.argv[1]), h.status()['why'].replace(' ', '_'))",
                 str(tmp_path / "libcholmod.so"))
    assert out[0] == "False" and ("libsuitesparseconfig" in out[1] or "huge_pages" in out[1])
    out = _child("from torsion.solvers import hugepages as h; print(h.install('x'), h.status()['why'])",
                 TORSION_CHOLMOD_HUGEPAGES="0")
    assert out[0] == "False" and "TORSION_CHOLMOD_HUGEPAGES=0" in " ".join(out)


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
