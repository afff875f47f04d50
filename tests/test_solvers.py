"""The solver layer (torsion.solvers): factorisations real and complex on both backends, shared
symbolic analysis, the grounding identity, residual checks, refusal of bad matrices, the
positive shift of eigenproblems, exact scaling, the memory policy and the backend switch.

References: dense numpy/scipy solves and eigenvalues of the same small matrices.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

import torsion
from torsion import dec, laplacian as lap, meshgen, solvers
from torsion.solvers import use_backend
from torsion.solvers import cholmod as cholmod_backend, libcholmod
from torsion.errors import InputError, SolverError, TorsionError
from torsion.solvers.factor import REFINE_ABOVE

BACKENDS = list(solvers.available_backends())
#: CHOLMOD through the ctypes binding and through cvxopt's API are two paths to test
PATHS = [p for b in BACKENDS for p in ((["cholmod-native"] if libcholmod.available() else []) + ["cholmod-api"]
                                        if b == "cholmod" else [b])]


@pytest.fixture(params=PATHS)
def backend(request):
    name = request.param.split("-")[0]
    with solvers.use_backend(name), libcholmod.use_native(request.param != "cholmod-api"):
        yield name


def _mesh(level=2):
    return torsion.Mesh(*meshgen.jittered_icosphere(level, jitter=0.2, seed=0))


def _heat_like(mesh, complex_=True, seed=0):
    """M + L∇ with random unit phases (complex Hermitian PD) or M + L (real SPD)."""
    rng = np.random.default_rng(seed)
    L = dec.laplacian(mesh, "cotan").tocoo()
    off = L.row != L.col
    ph = np.exp(1j * rng.uniform(0, 2 * np.pi, off.sum())) if complex_ else np.ones(off.sum())
    vals = L.data.astype(complex if complex_ else float)
    vals[off] = vals[off] * ph
    A = sp.csr_matrix((vals, (L.row, L.col)), shape=L.shape)
    A = 0.5 * (A + A.conj().T)                          # exactly Hermitian
    return (A + sp.diags(np.full(mesh.nV, 0.3))).tocsr()


def test_complex_and_real_factorisations_match_dense(backend):
    m = _mesh()
    rng = np.random.default_rng(1)
    for cplx in (True, False):
        A = _heat_like(m, cplx)
        F = solvers.factor(A, "test matrix")
        assert F.backend == backend and F.kind.startswith("LL")
        B = rng.standard_normal((m.nV, 3)) + 1j * rng.standard_normal((m.nV, 3))   # complex B, real factor too
        X = F.solve(B)
        ref = np.linalg.solve(A.toarray(), B)
        np.testing.assert_allclose(X, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        x1 = F.solve(B[:, 0].real)                       # a vector gives a vector
        assert x1.shape == (m.nV,)
        np.testing.assert_allclose(x1, np.linalg.solve(A.toarray(), B[:, 0].real), atol=1e-12 * np.abs(ref).max())
        assert np.all(F.last_backward_error < 1e-14)


def test_one_analysis_serves_every_matrix_of_its_pattern(backend):
    m = _mesh()
    A, P = _heat_like(m, True, seed=2), _heat_like(m, False)
    an = solvers.Analysis(A, "heat")
    assert an.nnz_factor >= sp.tril(A).nnz and an.predicted_bytes(complex) > an.predicted_bytes(float) > 0
    if backend == "cholmod":
        assert an.exact and np.array_equal(np.sort(an.permutation), np.arange(m.nV))
    b = np.ones(m.nV)
    for M in (A, P, _heat_like(m, True, seed=5)):
        np.testing.assert_allclose(an.factor(M).solve(b), np.linalg.solve(M.toarray(), b), atol=1e-11)
    other = (A + sp.csr_matrix(([1.0, 1.0], ([0, 40], [40, 0])), shape=A.shape)).tocsr()
    with pytest.raises(InputError, match="sparsity pattern"):
        an.factor(other)


def test_grounding_by_a_doubled_diagonal_is_exactly_the_grounded_solution(backend):
    """L + L_gg e_g e_gᵀ gives p_g = 0 and L p = b for Σb = 0, and equals deleting row and column
    g for any b (module docstring of torsion.solvers.semidefinite), per component."""
    V1, F1 = meshgen.jittered_icosphere(2, seed=1)
    V2, F2 = meshgen.torus(n_major=12, n_minor=8)
    mesh = torsion.Mesh(np.vstack([V1, V2 + 5.0]), np.vstack([F1, F2 + len(V1)]))
    L = dec.laplacian(mesh, "cotan")
    lab = mesh.vertex_components
    G = solvers.GroundedLaplacian(L, lab)
    rng = np.random.default_rng(0)
    b = rng.standard_normal(mesh.nV)
    for c in range(2):
        b[lab == c] -= b[lab == c].mean()
    p = G.solve(b)
    assert np.all(p[G.grounded] == 0.0)
    np.testing.assert_allclose(L @ p, b, atol=1e-11)
    keep = np.setdiff1d(np.arange(mesh.nV), G.grounded)
    for rhs in (b, rng.standard_normal(mesh.nV)):            # compatible, then not
        ref = np.zeros(mesh.nV)
        ref[keep] = np.linalg.solve(L.toarray()[np.ix_(keep, keep)], rhs[keep])
        np.testing.assert_allclose(G.solve(rhs, check=False), ref, atol=1e-10 * np.abs(ref).max())
    with pytest.raises(InputError, match="does not sum to zero"):
        G.solve(rng.standard_normal(mesh.nV))


BAD = [
    (sp.csc_matrix(np.zeros((4, 4))), "zero diagonal entry at row 0"),
    (np.ones((2, 3)), "must be square"),
    (np.zeros((0, 0)), "empty"),
    (np.array([[1.0, np.nan], [np.nan, 1.0]]), "NaN or infinite entry at row 1"),
    (np.array([[2.0, 1.0], [0.0, 2.0]]), "not symmetric"),
    (np.array([[2.0, 1j], [1j, 2.0]]), "not Hermitian"),
    (np.array([[1.0, 0.0], [0.0, -3.0]]), "negative diagonal entry at row 1"),
    (np.array([["a", "b"], ["c", "d"]]), "numeric"),
    (None, "got None"),
]


@pytest.mark.parametrize("A, match", BAD)
def test_a_native_solver_never_sees_a_matrix_it_cannot_take(backend, A, match, capfd):
    with pytest.raises(InputError, match=match):
        solvers.factor(A, "matrix")
    with pytest.raises(InputError, match=match):
        solvers.SPDSolver(A)
    assert capfd.readouterr().err == ""


def test_indefinite_and_singular_matrices(backend, capfd):
    A = sp.csr_matrix(np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 3.0]]))
    F = solvers.factor(A, "indefinite matrix")                 # LLᴴ fails, then LDLᴴ / LU
    assert "not positive definite" in F.kind
    np.testing.assert_allclose(F.solve(np.array([1.0, 2.0, 3.0])), [1.0, 0.0, 1.0], atol=1e-14)
    with pytest.raises(solvers.NotPositiveDefinite, match="indefinite matrix is not positive definite"):
        solvers.factor(A, "indefinite matrix", indefinite="raise")
    S = sp.csr_matrix(np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 3.0]]))
    with pytest.raises(SolverError, match="singular"):
        solvers.factor(S, "singular matrix").solve(np.ones(3))
    out = capfd.readouterr()
    assert "CHOLMOD" not in out.err + out.out                  # no raw native warning (issue 10)


def test_residual_check_refuses_a_wrong_factor(backend):
    """The residual is checked against the matrix given as ``full``: a factor of another matrix
    (here: a corrupted one) cannot pass silently."""
    m = _mesh()
    A = _heat_like(m, False)
    an = solvers.Analysis(A, "A")
    vals = an.lower_values(A)
    good = an.factor(values=vals, full=A)
    b = np.random.default_rng(3).standard_normal(m.nV)
    good.solve(b)
    assert good.last_backward_error[0] < 1e-14 and good.last_refinements == 0
    bad = an.factor(values=vals * 1.5, full=A)                  # the factor of 1.5 A, checked against A
    with pytest.raises(SolverError, match="backward error"):
        bad.solve(b)
    mild = an.factor(values=vals * (1 + 1e-9), full=A)          # refinement repairs a close factor
    x = mild.solve(b)
    assert mild.last_refinements >= 1
    np.testing.assert_allclose(A @ x, b, atol=1e-10)


@pytest.mark.parametrize("scale", [2.0 ** 300, 2.0 ** -300, 1e100, 1e-100])
def test_scaled_matrices_give_scaled_solutions(backend, scale):
    """Power-of-two scaling inside the layer is exact: A·2^k gives x·2^−k bit for bit, and
    decimal scalings agree to round-off; right-hand sides of any magnitude work."""
    m = _mesh()
    A = _heat_like(m, True)
    b = np.random.default_rng(4).standard_normal(m.nV) + 0j
    x = solvers.factor(A).solve(b)
    xs = solvers.factor(A * scale).solve(b * scale)
    if np.log2(scale) == round(np.log2(scale)):
        assert np.array_equal(x, xs)
    else:
        np.testing.assert_allclose(xs, x, rtol=1e-12, atol=0)
    np.testing.assert_allclose(solvers.factor(A).solve(b * 1e-250) * 1e250, x, rtol=1e-12)


def test_far_field_beyond_the_subnormal_range_is_kept_by_scale():
    """A screened chain whose solution falls by ~10^-360: the plain solve underflows, the
    scaled solve (``scale``) returns the whole field (what the vector heat method needs)."""
    n, a = 140, 0.003                                    # decay per node ≈ a: ~2.5 decades per node
    A = sp.diags([np.full(n - 1, -a), np.full(n, 1 + 2 * a), np.full(n - 1, -a)], [-1, 0, 1]).tocsr()
    b = np.zeros(n)
    b[0] = 1.0
    F = solvers.factor(A)
    x = F.solve(b)
    assert np.count_nonzero(x == 0) > 0                  # underflow without scaling
    xs = F.solve(b, scale=1e280)
    assert np.all(np.isfinite(xs)) and np.all(xs > 0) and xs[0] < 1e300
    ratio = xs[1:] / xs[:-1]
    np.testing.assert_allclose(ratio[:-1], ratio[50], rtol=1e-6)  # geometric decay (up to the free end)


def test_shifted_factor_is_below_the_spectrum_for_indefinite_matrices(backend):
    """σ = −ε for a semidefinite L; for an indefinite one the Gershgorin bound, which is below
    the smallest eigenvalue (dense reference), with L − σM positive definite."""
    m = _mesh()
    Md = np.random.default_rng(5).uniform(0.5, 2.0, m.nV)
    L = dec.laplacian(m, "cotan")
    F, sig = solvers.shifted_factor(L, Md)
    assert -1e-6 < sig < 0
    Lind = (L - sp.diags(0.3 * Md)).tocsr()                   # smallest eigenvalue −0.3
    F, sig = solvers.shifted_factor(Lind, Md)
    lam = sla.eigh(Lind.toarray(), np.diag(Md), eigvals_only=True)[0]
    assert sig < lam and np.isclose(lam, -0.3, atol=1e-9)
    assert F.kind.startswith("LL")
    assert sig >= solvers.gershgorin_lower_bound(Lind, Md) - 1e-6 * abs(sig) - 1e-12


def test_memory_policy_parsing_and_override(monkeypatch):
    solvers.set_memory_budget("2G")
    try:
        assert solvers.memory_budget() == 2 * 2**30
        assert solvers.fits_in_memory(2**30) and not solvers.fits_in_memory(3 * 2**30)
    finally:
        solvers.set_memory_budget(None)
    monkeypatch.setenv("TORSION_MEMORY_BUDGET", "512M")
    assert solvers.memory_budget() == 512 * 2**20 and not solvers.fits_in_memory(600 * 2**20)
    monkeypatch.setenv("TORSION_MEMORY_BUDGET", "lots")
    with pytest.raises(InputError, match="TORSION_MEMORY_BUDGET"):
        solvers.memory_budget()
    monkeypatch.delenv("TORSION_MEMORY_BUDGET")
    assert solvers.memory_budget() > 0


def test_predicted_factor_size_from_the_symbolic_analysis():
    """CHOLMOD's symbolic factor gives nnz(L) exactly (the dense factor of the permuted matrix
    has at least that many non-zeros, and no more than the symbolic count)."""
    if "cholmod" not in BACKENDS:
        pytest.skip("cvxopt not installed")
    m = _mesh(2)
    A = _heat_like(m, False)
    with solvers.use_backend("cholmod"):
        an = solvers.Analysis(A)
    p = an.permutation
    Ld = np.linalg.cholesky(A.toarray()[np.ix_(p, p)])
    assert np.count_nonzero(np.abs(Ld) > 1e-300) <= an.nnz_factor <= 1.05 * np.count_nonzero(np.abs(Ld) > 1e-300) + m.nV


def test_backend_switch_and_fallback_without_cvxopt():
    """``TORSION_SOLVER_BACKEND=scipy`` selects the permissive backend; with cvxopt not importable
    "auto" falls back to it and everything still runs (a log map, a trivial connection)."""
    code = ("import sys; sys.modules['cvxopt'] = None\n"
            "import torsion\nfrom torsion import solvers, meshgen\n"
            "assert solvers.get_backend() == 'scipy', solvers.get_backend()\n"
            "m = torsion.Mesh(*meshgen.jittered_icosphere(2))\n"
            "import numpy as np\n"
            "assert np.isfinite(torsion.log_map(m, source=0)).all()\n"
            "assert np.isfinite(torsion.trivial_connection(m, {0: 1, 5: 1})).all()\n"
            "try:\n    solvers.set_backend('cholmod')\nexcept torsion.InputError as e:\n    print('refused:', e)\n")
    env = dict(os.environ, TORSION_SOLVER_BACKEND="auto")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    assert "not available" in p.stdout
    env["TORSION_SOLVER_BACKEND"] = "scipy"
    p = subprocess.run([sys.executable, "-c", "from torsion import solvers; print(solvers.get_backend())"],
                       capture_output=True, text=True, env=env)
    assert p.stdout.strip() == "scipy"
    env["TORSION_SOLVER_BACKEND"] = "magic"
    p = subprocess.run([sys.executable, "-c", "from torsion import solvers\ntry:\n solvers.get_backend()\n"
                        "except Exception as e: print(type(e).__name__, e)"], capture_output=True, text=True, env=env)
    assert "InputError" in p.stdout and "unknown solver backend" in p.stdout


def test_choosing_the_backend_loads_it_so_a_set_up_imports_nothing():
    """``get_backend()`` imports the chosen backend's module (a set-up timed from the arrays on
    — the log-map benchmark, a viewer's first edit — must not compile a module on the way)."""
    code = ("import sys\nfrom torsion import solvers, meshgen\nimport torsion\nb = solvers.get_backend()\n"
            "before = set(sys.modules)\n"
            "torsion.log_map(torsion.Mesh(*meshgen.jittered_icosphere(2)), source=0)\n"
            "new = sorted(m for m in set(sys.modules) - before if m.startswith('torsion.solvers'))\n"
            "print(b, new)\n")
    for backend in solvers.available_backends():
        env = dict(os.environ, TORSION_SOLVER_BACKEND=backend)
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        assert p.returncode == 0, p.stderr
        assert p.stdout.split() == [backend, "[]"], p.stdout
    # set_backend loads the backend it switches to just the same
    switch = ("import sys\nfrom torsion import solvers, meshgen\nimport torsion\n"
              f"b = solvers.set_backend({solvers.available_backends()[-1]!r})\nbefore = set(sys.modules)\n"
              "torsion.log_map(torsion.Mesh(*meshgen.jittered_icosphere(2)), source=0)\n"
              "print(b, sorted(m for m in set(sys.modules) - before if m.startswith('torsion.solvers')))\n")
    env = dict(os.environ, TORSION_SOLVER_BACKEND=solvers.available_backends()[0])
    p = subprocess.run([sys.executable, "-c", switch], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == [solvers.available_backends()[-1], "[]"], p.stdout


def test_libigl_runs_on_one_thread_unless_the_user_says_otherwise():
    """Importing torsion sets IGL_NUM_THREADS=1 (libigl starts threads per call otherwise) and
    keeps a value the user has set."""
    code = "import os, torsion; print(os.environ.get('IGL_NUM_THREADS'))"
    env = {k: v for k, v in os.environ.items() if k != "IGL_NUM_THREADS"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert p.stdout.strip() == "1", p.stderr
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(env, IGL_NUM_THREADS="2"))
    assert p.stdout.strip() == "2", p.stderr


def test_amg_fallback_converges_and_reports_failure():
    m = _mesh(3)
    A = _heat_like(m, False)
    b = np.random.default_rng(6).standard_normal(m.nV)
    S = solvers.AMGSolver(A)
    x = S.solve(b, tol=1e-10)
    assert np.abs(A @ x - b).max() <= 1e-9 and S.last_iterations > 0
    with pytest.raises(SolverError, match="did not converge"):
        S.solve(b, tol=1e-14, maxiter=1)


def test_errors_are_torsion_errors():
    assert issubclass(SolverError, TorsionError) and issubclass(solvers.NotPositiveDefinite, SolverError)
    assert torsion.SolverError is SolverError


def test_compat_complex_solver_hermitian_and_general(backend):
    """The 0.1 ``ComplexSolver`` (used by code built on 0.1): Hermitian matrices through the
    Cholesky layer, general ones through LU; both equal a dense solve."""
    m = _mesh()
    A = _heat_like(m, True)
    G = (A + sp.diags(np.full(m.nV, 0.2j))).tocsr()          # not Hermitian
    b = np.random.default_rng(7).standard_normal(m.nV) + 1j
    for M in (A, G):
        np.testing.assert_allclose(solvers.ComplexSolver(M).solve(b), np.linalg.solve(M.toarray(), b), atol=1e-11)


# --------------------------------------------------------------------------------------------
# blocks of right-hand sides (the batched heat queries): every column on its own terms
# --------------------------------------------------------------------------------------------
def _two_components(level=2):
    V, F = meshgen.jittered_icosphere(level, jitter=0.2, seed=0)
    return torsion.Mesh(np.vstack([V, V + 3.0]), np.vstack([F, F + len(V)]))


def test_block_columns_get_their_own_scale_and_with_tiles_their_own_bits(backend):
    """``scale`` per column equals one solve per column; with ``tile=True`` a column's
    result is bit for bit the same whatever else is in the block (the BLAS kernels tile the
    columns: torsion/solvers/factor.py, "Blocks of right-hand sides")."""
    m = _mesh(3)
    rng = np.random.default_rng(5)
    for cplx in (True, False):
        F = solvers.factor(_heat_like(m, cplx))
        B = rng.standard_normal((m.nV, 7)) + (1j * rng.standard_normal((m.nV, 7)) if cplx else 0)
        s = 10.0 ** rng.uniform(-200, 200, 7)
        X = F.solve(B, scale=s)
        for c in range(7):
            one = F.solve(B[:, c], scale=s[c])
            np.testing.assert_allclose(X[:, c], one, rtol=0, atol=1e-14 * np.abs(one).max())
        T = True
        Xt = F.solve(B, scale=s, tile=T)
        part = F.solve(B[:, 2:5], scale=s[2:5], tile=T)
        assert np.array_equal(Xt[:, 2:5], part)
        other = B.copy()
        other[:, [0, 1, 5, 6]] = rng.standard_normal((m.nV, 4))
        assert np.array_equal(F.solve(other, scale=s, tile=T)[:, 2:5], part)
        assert np.array_equal(F.solve(B[:, 3], scale=s[3], tile=T), Xt[:, 3])
        np.testing.assert_allclose(Xt / s, X / s, rtol=0, atol=1e-14 * np.abs(X / s).max())


def test_refinement_refines_only_the_columns_that_need_it(backend):
    """A factor that is wrong on one connected component only: the column living on the other
    component passes its check unrefined and keeps its bits; the wrong component's column is
    refined to the residual test (per-column semantics of the residual check)."""
    m = _two_components()
    A = _heat_like(m, False)
    an = solvers.Analysis(A, "A")
    vals = an.lower_values(A).copy()
    n1 = m.nV // 2
    rows = np.repeat(np.arange(m.nV), np.diff(sp.csc_matrix(sp.tril(A)).indptr))   # column of each lower entry
    vals[rows >= n1] *= 1 + 1e-9                        # the second component's factor is slightly off
    T = True
    good = an.factor(values=an.lower_values(A), full=A)
    bad = an.factor(values=vals, full=A, check=True)
    rng = np.random.default_rng(6)
    B = np.zeros((m.nV, 2))
    B[:n1, 0] = rng.standard_normal(n1)
    B[n1:, 1] = rng.standard_normal(m.nV - n1)
    X = bad.solve(B, tile=T)
    assert bad.last_refinements >= 1
    assert bad.last_backward_error[0] < 1e-14 and bad.last_backward_error[1] <= REFINE_ABOVE
    assert np.array_equal(X[:, 0], bad.solve(B[:, :1], tile=T)[:, 0])            # not refined
    assert np.array_equal(X[:, 0], good.solve(B[:, :1], tile=T)[:, 0])           # the same factor there
    np.testing.assert_allclose(A @ X, B, rtol=0, atol=1e-10 * np.abs(B).max())


def test_block_arguments_are_checked():
    F = solvers.factor(_heat_like(_mesh(), False))
    b = np.ones((F.n, 2))
    for kw, msg in ((dict(scale=-1.0), "positive"), (dict(scale=[1.0, 2.0, 3.0]), "one per column"),
                    (dict(scale=[1.0, np.nan]), "positive finite"), (dict(tile=12), "tile"),
                    (dict(tile="yes"), "True or False")):
        with pytest.raises(InputError, match=msg):
            F.solve(b, **kw)


def test_grounded_amg_solves_each_column_to_its_own_tolerance():
    """The multigrid Poisson solve of a block: each column to 1e-10 of its own size, so a small
    column beside a large one is solved as well as alone."""
    m = _mesh(3)
    L = dec.laplacian(m, "cotan").tocsr()
    G = solvers.GroundedLaplacian(L, m.vertex_components, what="L", method="amg")
    rng = np.random.default_rng(7)
    b = rng.standard_normal((m.nV, 2))
    b -= b.mean(axis=0)
    b[:, 1] *= 1e6
    X = G.solve(b)
    np.testing.assert_array_equal(X[:, 0], G.solve(b[:, 0]))
    for c in range(2):
        np.testing.assert_allclose(L @ X[:, c], b[:, c], rtol=0, atol=1e-8 * np.abs(b[:, c]).max())


@pytest.mark.parametrize("complex_", [False, True])
def test_solve_in_column_major_order_is_the_same_solution(complex_):
    """``order="F"`` (what the eigen-solver's BLAS products read without a copy) returns the same
    numbers as the default C order, bit for bit, for real and complex factors and right-hand
    sides, with and without a scale; a bad order is an InputError."""
    V, F = meshgen.icosphere(3)
    m = torsion.Mesh(V, F)
    L = dec.laplacian(m, "cotan") + sp.diags(np.full(m.nV, 0.1))
    rng = np.random.default_rng(2)
    if complex_:
        L = L + 1j * (sp.triu(L, 1) * 0.1 - sp.tril(L, -1) * 0.1)
    fac = solvers.factor(sp.csc_matrix(L), "test matrix")
    B = rng.normal(size=(m.nV, 3)) + (1j * rng.normal(size=(m.nV, 3)) if complex_ else 0.0)
    for scale in (1.0, 0.75):
        c = fac.solve(B, scale=scale, check=False)
        f = fac.solve(B, scale=scale, check=False, order="F")
        assert f.flags.f_contiguous and c.flags.c_contiguous
        assert np.array_equal(c, f)
    np.testing.assert_allclose(L @ fac.solve(B, order="F"), B, atol=1e-10 * np.abs(B).max())
    with pytest.raises(InputError, match="order"):
        fac.solve(B, order="X")


@pytest.mark.parametrize("complex_", [False, True])
def test_in_place_and_support_rows_solves_are_the_same_solution(complex_):
    """``overwrite_b`` (the caller's temporary scaled in place) and ``rows`` (B is zero outside
    them: the column maxima and the scaling read those rows only) give the plain solve's result
    bit for bit — trusted or checked, with a scale per column, in C and F order — and a solve
    whose trusted (unchecked) result is not finite is a SolverError, not NaN."""
    V, F = meshgen.icosphere(3)
    m = torsion.Mesh(V, F)
    L = dec.laplacian(m, "cotan") + sp.diags(np.full(m.nV, 0.1))
    if complex_:
        L = L + 1j * (sp.triu(L, 1) * 0.1 - sp.tril(L, -1) * 0.1)
    rng = np.random.default_rng(5)
    rows = np.array([3, 40, 41, 200])
    B = np.zeros((m.nV, 5), complex if complex_ else float, order="F")
    B[rows] = rng.normal(size=(4, 5)) * np.array([1.0, 1e-200, 3.0, 1e200, 7.0])
    scale = np.array([1.0, 2.0 ** 40, 0.3, 1.0, 1e100])
    for check in (True, False):
        fac = solvers.factor(sp.csc_matrix(L), "test matrix", check=check)
        for order in ("C", "F"):
            for unit in (False, True):
                ref = fac.solve(B, scale=scale, order=order, unit_rhs=unit)
                for kw in (dict(overwrite_b=True), dict(overwrite_b=True, rows=rows)):
                    X = fac.solve(B.copy(order="F"), scale=scale, order=order, unit_rhs=unit, **kw)
                    assert np.array_equal(X, ref)
    fac = solvers.factor(sp.csc_matrix(L), "test matrix")
    fac.solve(B)                                              # the first solve is checked; later ones trusted
    native = fac._native
    if hasattr(native, "solve_scaled"):
        orig = native.solve_scaled
        native.solve_scaled = lambda *a: np.full_like(orig(*a), np.nan)
        with pytest.raises(torsion.SolverError, match="NaN or infinite"):
            fac.solve(B)
        native.solve_scaled = orig


def test_grounded_solve_without_the_grounding_pass_differs_by_a_constant():
    """``ground=False`` on a connected mesh: the factored solution, which differs from the
    grounded one (0 at the grounded vertex) by one constant per column."""
    m = _mesh(3)
    L = dec.laplacian(m, "cotan").tocsr()
    G = solvers.GroundedLaplacian(L, m.vertex_components, what="L")
    b = np.random.default_rng(1).standard_normal((m.nV, 3))
    b -= b.mean(axis=0)
    x, y = G.solve(b), G.solve(b, ground=False)
    assert np.all(x[0] == 0) and not np.all(y[0] == 0)
    np.testing.assert_allclose(y - x, np.broadcast_to(y[0], x.shape), rtol=0, atol=1e-12 * np.abs(x).max())


@pytest.mark.parametrize("layout", ["C", "F", "strided"])
@pytest.mark.parametrize("dtype", [float, complex])
def test_all_finite_agrees_with_isfinite_in_every_layout(layout, dtype):
    """torsion._checks.all_finite (the solver layer's and the heat toolbox's fast check): the
    verdict of np.isfinite(...).all() for C, Fortran and strided arrays, a NaN or an infinite
    real or imaginary part anywhere."""
    from torsion._checks import all_finite
    rng = np.random.default_rng(1)
    base = rng.normal(size=(8, 6)) + (1j * rng.normal(size=(8, 6)) if dtype is complex else 0)
    view = {"C": lambda a: a, "F": np.asfortranarray, "strided": lambda a: a[::2, 1::2]}[layout]
    assert all_finite(view(base.copy())) and all_finite(np.zeros((0, 3), dtype))
    bad = [np.nan, np.inf] + ([complex(0, np.nan), complex(1, -np.inf)] if dtype is complex else [])
    for value in bad:
        for pos in range(0, 48, 5):
            a = base.copy()
            a.flat[pos] = value
            v = view(a)
            assert all_finite(v) == bool(np.isfinite(v).all()), (value, pos)


@pytest.mark.parametrize("backend", solvers.available_backends())
def test_shared_analyses_analyse_each_pattern_once_and_change_no_bit(backend, monkeypatch):
    """Inside ``shared_analyses()`` a second analysis of the same pattern (another matrix on it,
    another dtype's key aside) reuses the first's symbolic analysis — one call of the backend's
    analysis per pattern — and the factors and solves are bit for bit those of separate
    analyses; a different pattern, or the same one outside the scope, is analysed afresh; the
    two optimal fields of ``torsion optimal`` (one triangulation) analyse their pattern once."""
    fmod = sys.modules["torsion.solvers.factor"]
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.2, seed=0))
    L, M = lap.connection_laplacian(m, on="faces", n=1)
    L2, _ = lap.connection_laplacian(m, on="faces", n=2)             # same pattern, other values
    Lv, _ = lap.connection_laplacian(m, on="vertices", n=1)         # another pattern
    calls = []
    real = fmod._new_symbolic

    def counting(*a, **k):
        calls.append(a[2])
        return real(*a, **k)

    monkeypatch.setattr(fmod, "_new_symbolic", counting)

    def solve(A):
        A = (A + sp.diags(np.full(A.shape[0], 1e-2))).tocsr()
        an = solvers.Analysis(A, "A", backend=backend)
        return an, an.factor(A).solve(np.exp(1j * np.arange(A.shape[0]) * 0.3))

    with use_backend(backend):
        fresh = [solve(A)[1] for A in (L, L2, Lv)]
        del calls[:]
        with solvers.shared_analyses():
            got = [solve(A) for A in (L, L2, Lv, L)]
    assert calls == [m.nF, m.nV]                                     # one analysis per pattern
    for (an, x), y in zip(got, fresh + fresh[:1]):
        assert np.array_equal(x.view(np.uint64), y.view(np.uint64))
    syms = [an._sym for an, _ in got]
    assert syms[0] is syms[1] is syms[3] and syms[2] is not syms[0]
    with use_backend(backend):
        assert solve(L)[0]._sym is not syms[0]                        # the scope closed: analysed afresh


def test_torsion_optimal_analyses_its_field_pattern_once(monkeypatch):
    """``torsion optimal``'s two fields (α^LC and α^LC + d1ᵀf on one intrinsic triangulation)
    and two stripe patterns (one vertex graph): two distinct patterns, each analysed once."""
    from torsion.apps import fig4
    fmod = sys.modules["torsion.solvers.factor"]
    seen = []
    real = fmod._new_symbolic

    def counting(indptr, indices, n, dtype, backend):
        seen.append((n, indices.size))
        return real(indptr, indices, n, dtype, backend)

    monkeypatch.setattr(fmod, "_new_symbolic", counting)
    res = fig4.compute(torsion.Mesh(*meshgen.genus2()))
    assert len(seen) == len(set(seen)) == 2, seen
    assert res["stats"]["torsion"]["gauge_overlap"] > 1 - 1e-8
