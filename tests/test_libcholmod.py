"""The ctypes binding to CHOLMOD (torsion.solvers.libcholmod) and its safety net: the child
process self-test (a crash there is a fallback, not a crash of the caller), its cached verdict,
the in-process self-test catching wrong numbers, the switch, and the two CHOLMOD paths (binding
and cvxopt's API) giving the same solutions as a dense solve and as each other.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

import torsion
from torsion import meshgen, solvers
from torsion.solvers import cholmod as cholmod_backend, libcholmod

pytestmark = pytest.mark.skipif("cholmod" not in solvers.available_backends(), reason="cvxopt not installed")


def _run(code: str, **env):
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "TORSION_SOLVER_BACKEND": "cholmod",
                            "TORSION_CHOLMOD_NATIVE": "1", **env})
    assert p.returncode == 0, p.stderr
    return p.stdout


def _spd(n_level=2, complex_=False):
    m = torsion.Mesh(*meshgen.jittered_icosphere(n_level, jitter=0.2, seed=0))
    L = torsion.dec.laplacian(m, "cotan").tocoo()
    vals = L.data.astype(complex if complex_ else float)
    if complex_:
        off = L.row < L.col
        ph = np.exp(1j * np.random.default_rng(0).uniform(0, 2 * np.pi, off.sum()))
        vals[off] *= ph
        A = sp.csr_matrix((vals, (L.row, L.col)), shape=L.shape)
        A = sp.triu(A, 1) + sp.triu(A, 1).conj().T + sp.diags(L.diagonal())
    else:
        A = sp.csr_matrix((vals, (L.row, L.col)), shape=L.shape)
    return (A + sp.diags(np.full(m.nV, 0.5))).tocsr(), m


def test_the_binding_loads_here_and_passes_its_self_test_in_process():
    lib = libcholmod.library()
    if lib is None:
        pytest.skip(f"binding not in use here: {libcholmod.reason()}")
    assert lib.version[:2] == (3, 0) and libcholmod.reason() == "" and libcholmod.layout_known()
    libcholmod.selftest(lib)                       # raises OSError on a wrong number


def test_both_cholmod_paths_equal_a_dense_solve_and_each_other():
    rng = np.random.default_rng(1)
    for cplx in (False, True):
        A, m = _spd(2, cplx)
        B = rng.standard_normal((m.nV, 3)) + 1j * rng.standard_normal((m.nV, 3))
        ref = np.linalg.solve(A.toarray(), B)
        got = {}
        for native in (True, False):
            with solvers.use_backend("cholmod"), libcholmod.use_native(native):
                an = solvers.Analysis(A, "test")
                assert an.native == (native and libcholmod.available())
                got[native] = an.factor(A).solve(B)
            np.testing.assert_allclose(got[native], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        np.testing.assert_allclose(got[True], got[False], rtol=0, atol=1e-13 * np.abs(ref).max())


def test_switched_off_by_the_environment_everything_runs_through_cvxopts_api():
    code = ("import numpy as np, torsion\nfrom torsion import meshgen, solvers\n"
            "from torsion.solvers import libcholmod\n"
            "assert solvers.get_backend() == 'cholmod' and libcholmod.library() is None\n"
            "print('reason:', libcholmod.reason())\n"
            "m = torsion.Mesh(*meshgen.jittered_icosphere(2, jitter=0.2, seed=0))\n"
            "an = solvers.Analysis(torsion.dec.laplacian(m) + 0.1 * torsion.dec.star0(m))\n"
            "assert not an.native and an.exact\n"
            "np.save(__import__('sys').argv[1] if len(__import__('sys').argv) > 1 else '/dev/null', 0)\n"
            "print(repr(torsion.log_map(m, source=3).tolist()))\n")
    off = _run(code, TORSION_CHOLMOD_NATIVE="0")
    assert "reason: switched off" in off
    on = _run(code.replace("libcholmod.library() is None", "True").replace("not an.native and ", ""))
    a = np.array(eval(off.splitlines()[-1]))
    b = np.array(eval(on.splitlines()[-1]))
    assert np.isfinite(a).all() and np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


def test_a_crash_in_the_self_test_child_is_a_verdict_not_a_crash():
    ok, why = libcholmod.verify_in_child("/nonexistent", code="import ctypes; ctypes.string_at(0)")
    assert not ok and "crashed (signal" in why
    ok, why = libcholmod.verify_in_child("/nonexistent", code="raise SystemExit(2)")
    assert not ok and "failed (exit 2" in why


def test_a_failed_verdict_falls_back_to_cvxopts_api_without_reading_structs(tmp_path):
    """A library whose self-test child crashed: no binding, and not even the struct reads of
    the API path (ordering and size come from cvxopt.amd and the fill model); the verdict is
    cached, and the solutions are still right."""
    code = ("import numpy as np, scipy.sparse as sp, torsion\nfrom torsion import meshgen, solvers\n"
            "from torsion.solvers import libcholmod\n"
            "libcholmod.verify_in_child = lambda path, **k: (False, 'the self-test child crashed (signal 11)')\n"
            "assert libcholmod.library() is None and not libcholmod.layout_known()\n"
            "print('reason:', libcholmod.reason())\n"
            "m = torsion.Mesh(*meshgen.jittered_icosphere(2, jitter=0.2, seed=0))\n"
            "A = (torsion.dec.laplacian(m) + 0.1 * torsion.dec.star0(m)).tocsr()\n"
            "an = solvers.Analysis(A)\n"
            "assert not an.native and not an.exact\n"
            "b = np.arange(m.nV, dtype=float)\n"
            "x = an.factor(A).solve(b)\n"
            "assert np.abs(A @ x - b).max() < 1e-10 * np.abs(b).max()\n"
            "assert np.isfinite(torsion.log_map(m, source=3)).all()\n")
    out = _run(code, TORSION_CACHE_DIR=str(tmp_path))
    assert "crashed (signal 11)" in out
    (cached,) = tmp_path.glob("cholmod-native-*.json")
    assert json.loads(cached.read_text())["ok"] is False
    # the next process reads the verdict without running the child
    out = _run("from torsion.solvers import libcholmod\n"
               "libcholmod.verify_in_child = None\n"
               "assert libcholmod.library() is None and not libcholmod.layout_known()\n"
               "print(libcholmod.reason())\n", TORSION_CACHE_DIR=str(tmp_path))
    assert "crashed (signal 11)" in out


def test_a_passed_verdict_is_cached_and_reused(tmp_path):
    first = _run("from torsion.solvers import libcholmod\nprint(libcholmod.available(), libcholmod.reason())\n",
                 TORSION_CACHE_DIR=str(tmp_path))
    if not first.startswith("True"):
        pytest.skip(f"binding not in use here: {first}")
    (cached,) = tmp_path.glob("cholmod-native-*.json")
    assert json.loads(cached.read_text())["ok"] is True
    again = _run("from torsion.solvers import libcholmod\nlibcholmod.verify_in_child = None\n"
                 "print(libcholmod.available())\n", TORSION_CACHE_DIR=str(tmp_path))
    assert again.strip() == "True"


class _Wrong:
    """A library whose solves come back scaled: what a wrong dense-struct layout could do."""

    def __init__(self, lib):
        self._lib = lib

    def __getattr__(self, name):
        return getattr(self._lib, name)

    def solve(self, L, B):
        return 1.0000001 * self._lib.solve(L, B)


class _NoMinor(_Wrong):
    """A library that never reports a failed pivot (a wrong cholmod_factor layout)."""

    solve = property(lambda self: self._lib.solve)

    def factorize(self, A, sym):
        L, _ = self._lib.factorize(A, sym)
        return L, 10 ** 6


@pytest.mark.parametrize("fake", [_Wrong, _NoMinor])
def test_the_self_test_catches_wrong_numbers(fake):
    lib = libcholmod.library()
    if lib is None:
        pytest.skip(f"binding not in use here: {libcholmod.reason()}")
    with pytest.raises(OSError, match="self-test"):
        libcholmod.selftest(fake(lib))
