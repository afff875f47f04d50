"""The shift-invert block Lanczos eigen-solver (torsion.solvers.eigen) behind the optimal fields.

Against SciPy's ``eigsh`` (shift-invert, tol 1e-13) on spheres round and jittered, a torus of
revolution (exactly repeated eigenvalues), genus 2, a disk with boundary and the shared meshes,
for face and vertex fields, n = 1, 2, 4, with and without torsion, on both solver backends:

* the stopping rule holds: δ = ‖(L − σM)⁻¹(L u − λ M u)‖_M ≤ tol, recomputed outside the
  iteration;
* the field lies in eigsh's eigenspace of the bottom eigenvalue (or of the bottom cluster,
  eigenvalues within 1e-3 (λ₁ − σ) of it): sin∠_M(u, E) ≤ δ (λ_out − σ)/(λ_out − λ), the sin Θ
  bound of the shift-inverted operator, λ_out the first eigenvalue outside E (where ARPACK missed
  a copy of an exactly repeated eigenvalue, what u has outside its space is checked to be one);
* the eigenvalue is eigsh's to 1e-9 of λ₁ − σ (the Rayleigh quotient's error is of second order
  in the field's), and with tol = 1e-12 the field is eigsh's eigenvector to 1e-8 wherever λ₁ is
  separated (by ≥ 1e-3).

Then the iteration's own promises: no random numbers and no clocks (bit-for-bit repeatable), the
re-targeted shift (taken, refused, one factor at a time), thick restarts, components, exactly
repeated eigenvalues, and the cost model's decisions.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from threadpoolctl import threadpool_limits

import torsion
from torsion import laplacian as lap
from torsion import optimal, solvers
from torsion.solvers import eigen

from conftest import count_live_factors, make, shared_mesh_path, three_components

GENERATED = ["sphere", "jsphere", "torus", "genus2", "disk"]


def _torsion(m, on):
    """A fixed torsion: a co-exact dual 1-form on faces, a primal 1-form on vertices."""
    if on == "faces":
        tau = torsion.coexact_form(m, np.random.default_rng(3).normal(size=m.nV))
        return 0.5 * tau / np.abs(tau).max()
    return 0.3 * np.sin(0.7 * np.arange(m.nE))


def _reference(L, M, sigma, k=12):
    """eigsh's smallest eigenpairs (ARPACK, shift-invert at σ, tol 1e-12) — at least k, and more
    until the bottom cluster (eigenvalues within 1e-3 (λ₁ − σ) of λ₁) and the first eigenvalue
    after it are all in: (λ ascending, U, ``solve`` = (L − σM)⁻¹).  The shift-inverted operator is
    applied through one factorisation of the solver layer (tested against dense solves in
    test_solvers.py), so that ARPACK's iteration, not the factorisation, is the independent part."""
    Md = M.diagonal() if sp.issparse(M) else np.asarray(M)
    F = solvers.factor(sp.csr_matrix(L - sigma * sp.diags(Md)), "reference")

    def solve(b):
        return F.solve(b, check=True)

    op = spla.LinearOperator(L.shape, matvec=solve, dtype=np.result_type(L.dtype, np.float64))
    while True:
        kk = min(k, L.shape[0] - 2)
        with threadpool_limits(limits=1):           # ARPACK's many small BLAS calls: 10× slower on two threads
            w, U = spla.eigsh(sp.csc_matrix(L), k=kk, M=sp.csc_matrix(sp.diags(Md)), sigma=sigma, OPinv=op,
                              which="LM", tol=1e-12)
        o = np.argsort(w)
        w, U = w[o], U[:, o]
        if np.sum(w <= w[0] + 1e-3 * (w[0] - sigma)) < kk - 1 or kk == L.shape[0] - 2:
            return w, U, solve
        k *= 2


def _check(res, tol, tight=False):
    """The three properties of the module docstring for an OptimalField ``res`` (for a face
    field on the intrinsic triangulation, the default, those of the solve on its faces)."""
    res = res.info.get("intrinsic_result", res)
    L, M = res.L, res.M
    Md = M.diagonal()
    sigma = -res.info["shift"]                       # the first factor's shift, below the spectrum
    w, U, solve = _reference(L, M, sigma)
    lam, u = float(res.eigenvalue[0]), res.u
    scale = w[0] - sigma
    atol = 1e-13 * float(L.diagonal().real.sum() / Md.sum())     # round-off of λ ≈ 0 (a flat disk)
    q = int(np.sum(w <= w[0] + 1e-3 * scale))        # the bottom eigenvalue, or its cluster
    assert q < len(w), "cluster wider than the reference"
    lout = w[q]

    def delta_of(v, mu):
        Ar = solve(L @ v - mu * (Md * v))
        return np.sqrt(np.vdot(Ar, Md * Ar).real)

    delta = delta_of(u, lam)
    assert delta <= 1.5 * tol, (delta, tol)
    # the eigenspace: an M-orthonormal basis of eigsh's cluster (eigsh's vectors of a repeated
    # eigenvalue need not be orthogonal)
    sq = np.sqrt(Md)[:, None]
    Q = np.linalg.qr(sq * U[:, :q])[0] / sq
    c = np.conj(Q).T @ (Md * u)
    sin_e = np.sqrt(max(1.0 - float(np.sum(np.abs(c) ** 2)), 0.0))
    bound = delta * (lout - sigma) / (lout - lam)
    if sin_e > bound * (1 + 1e-6) + 1e-7:
        # ARPACK can miss copies of an exactly repeated eigenvalue (the round sphere's five-fold
        # one for n = 4 with k = 12): then what u has outside eigsh's space must be such a copy,
        # an eigenvector of the cluster itself
        v = u - Q @ c
        v = v / np.sqrt(np.vdot(v, Md * v).real)
        mu = np.vdot(v, L @ v).real
        assert mu <= w[q - 1] + 1e-9 * scale + atol, ("outside the cluster", sin_e, bound, mu)
        assert delta_of(v, mu) <= 10 * bound / sin_e + 1e-7, ("not an eigenvector", sin_e, bound)
    # the eigenvalue
    assert w[0] - 1e-12 * scale - atol <= lam <= w[0] + 1e-9 * scale + atol, (lam, w[0], scale)
    if tight and q == 1:
        u1 = U[:, 0] / np.sqrt(np.vdot(U[:, 0], Md * U[:, 0]).real)
        v = u - u1 * np.vdot(u1, Md * u)             # sin∠ as ‖u − ⟨u₁, u⟩ u₁‖_M: √(1 − c²) is ≥ 1.5e-8 in round-off
        assert np.sqrt(np.vdot(v, Md * v).real) <= 1e-8
        assert abs(lam - w[0]) <= 1e-12 * scale + atol
    return dict(delta=delta, sin=sin_e, q=q)


@pytest.mark.parametrize("name", GENERATED)
@pytest.mark.parametrize("on", ["faces", "vertices"])
@pytest.mark.parametrize("n", [1, 2, 4])
@pytest.mark.parametrize("twisted", [False, True])
def test_matches_eigsh_on_generated_meshes(meshes, name, on, n, twisted):
    m = meshes(name)
    res = optimal.optimal_field(m, n=n, on=on, torsion=_torsion(m, on) if twisted else None)
    assert res.converged and res.info["method"] == "lanczos"
    _check(res, res.info["tol"])


@pytest.mark.parametrize("name", ["spot.obj", "chassis-upright.off", "lilium.obj", "fertility.off"])
@pytest.mark.parametrize("on", ["faces", "vertices"])
@pytest.mark.parametrize("n,twisted", [(1, False), (4, False), (2, True)])
def test_matches_eigsh_on_shared_meshes(name, on, n, twisted):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        m = torsion.load_mesh(shared_mesh_path(name))
        res = optimal.optimal_field(m, n=n, on=on, torsion=_torsion(m, on) if twisted else None)
    assert res.converged
    _check(res, res.info["tol"])


@pytest.mark.parametrize("name,on,n,twisted", [("jsphere", "faces", 1, False), ("genus2", "faces", 2, True),
                                               ("torus", "vertices", 4, False), ("disk", "vertices", 2, True)])
def test_tight_tolerance_gives_eigsh_eigenvector(meshes, name, on, n, twisted):
    m = meshes(name)
    res = optimal.optimal_field(m, n=n, on=on, tol=1e-12, torsion=_torsion(m, on) if twisted else None)
    assert res.converged
    _check(res, 1e-12, tight=True)


@pytest.mark.parametrize("name,on,n,twisted", [("jsphere", "faces", 1, False), ("sphere", "vertices", 2, False),
                                               ("torus", "faces", 4, False), ("genus2", "faces", 1, True)])
def test_permissive_backend_matches_eigsh(meshes, name, on, n, twisted):
    """cholespy + SuperLU (``TORSION_SOLVER_BACKEND=scipy``): the same guarantees."""
    m = make(name)                                   # fresh caches: every factor on this backend
    with solvers.use_backend("scipy"):
        res = optimal.optimal_field(m, n=n, on=on, torsion=_torsion(m, on) if twisted else None)
    assert res.converged and "cholespy" in res.info["solver"].lower()
    _check(res, res.info["tol"])


# ------------------------------------------------------------------ the iteration's own promises
def test_no_random_numbers_and_no_clock(monkeypatch):
    """The Lanczos path draws no random number and reads no clock for a decision: with NumPy's
    generators disabled and a clock running 10⁶× faster, the field is the same, bit for bit,
    and the same again on a second run."""
    m = make("genus2")
    ref = optimal.optimal_field(m, n=2, on="faces")

    def no_rng(*a, **k):
        raise AssertionError("random numbers drawn")

    import time as _time
    t0 = _time.perf_counter()
    monkeypatch.setattr(np.random, "default_rng", no_rng)
    monkeypatch.setattr(np.random, "standard_normal", no_rng)
    monkeypatch.setattr(optimal.time, "perf_counter", lambda: t0 + 1e6 * (_time.process_time() + 1.0))
    again = optimal.optimal_field(make("genus2"), n=2, on="faces")
    monkeypatch.undo()
    np.testing.assert_array_equal(again.u, ref.u)
    assert again.info["widths"] == ref.info["widths"]


def test_block_of_four_finds_what_a_symmetric_start_misses(meshes):
    """Torus of revolution, n = 4: the three axis fields are orthogonal to the bottom eigenspace
    (by the rotational symmetry), so a block of them alone converges to the next eigenvalue; the
    fourth, phase-modulated start field is not, and the iteration finds λ₁."""
    m = meshes("torus")
    L, M = lap.connection_laplacian(m, on="faces", n=4)
    w = _reference(L, M, -1e-6)[0]
    Z = optimal.smooth_start_block(m, 4, "faces")
    x3, lam3, _ = optimal.smallest_eigenpairs(L, M, solver="direct", start=Z[:, :3])
    x4, lam4, info = optimal.smallest_eigenpairs(L, M, solver="direct", start=Z)
    assert lam3[0] > w[0] * (1 + 1e-3)               # the symmetric block misses λ₁ (the test can fail)
    assert info["converged"] and np.isclose(lam4[0], w[0], rtol=1e-10)


def _sphere_problem(level=3):
    m = torsion.Mesh(*torsion.meshgen.icosphere(level))
    L, M = lap.connection_laplacian(m, on="faces", n=1)
    return m, L, M


def test_retarget_taken_when_it_pays(monkeypatch):
    """Forced (the cost model says yes): the shift moves to just below λ₁, one factor is held at a
    time, and the eigenpair is eigsh's."""
    m, L, M = _sphere_problem()
    monkeypatch.setattr(eigen, "lanczos_retarget_pays", lambda *a: True)
    w = _reference(L, M, -1e-6, k=4)[0]                # (its own factor, before the count)
    live = count_live_factors(monkeypatch)
    x, lam, info = optimal.smallest_eigenpairs(L, M, solver="direct", tol=1e-9,
                                               start=optimal.smooth_start_block(m, 1, "faces"))
    assert info["converged"] and info["restarts"] == 1
    s = info["retarget"]
    assert 0.95 * w[0] < s < w[0]
    assert np.isclose(lam[0], w[0], rtol=1e-10)
    assert live == [0, 0]                            # the first factor was freed before the second


def test_retarget_refused_above_the_spectrum(monkeypatch):
    """σ' above λ₁ (a negative gap): L − σ'M is indefinite, the factorisation refuses it, the
    original shift is factored again, info["retarget"] is NaN, and the eigenpair is still eigsh's."""
    m, L, M = _sphere_problem(2)
    monkeypatch.setattr(eigen, "lanczos_retarget_pays", lambda *a: True)
    monkeypatch.setattr(eigen, "RETARGET_GAP", -0.5)
    monkeypatch.setattr(eigen, "RETARGET_DELTA_MULT", 0.0)
    x, lam, info = optimal.smallest_eigenpairs(L, M, solver="direct", tol=1e-9,
                                               start=optimal.smooth_start_block(m, 1, "faces"))
    assert info["converged"] and np.isnan(info["retarget"]) and info["restarts"] == 0
    assert np.isclose(lam[0], _reference(L, M, -1e-6, k=4)[0][0], rtol=1e-10)


def test_thick_restart_keeps_converging():
    """A basis of at most 12 columns on a slowly converging problem (jittered sphere, n = 2, a
    block of two: ~30 columns without restarts): thick restarts (the best Ritz vectors and the last
    block, with their projections) and still eigsh's λ₁."""
    m = make("jsphere")
    L, M = lap.connection_laplacian(m, on="vertices", n=2)
    Md = M.diagonal()
    F, sigma = solvers.shifted_factor(L, Md)

    class Op:
        shift = sigma

        def __call__(self, B):
            return F.solve(B, check=False)

    X0 = optimal.smooth_start_block(m, 2, "vertices")[:, :2]
    res = eigen.block_lanczos(Op(), sp.csr_matrix(L), Md, np.zeros(m.nV, np.int64), 1, X0, 1e-8, 100, max_basis=12)
    assert res.restarts > 0 and np.all(res.residual <= 1e-8)
    w = _reference(L, M, sigma, k=6)[0]
    assert np.isclose(res.lam[0], w[0], rtol=1e-10)
    assert np.isclose(np.vdot(res.x, Md * res.x).real, 1.0)


def test_components_and_tiny_components():
    """Per-component Rayleigh–Ritz with a block wider than a component (a lone triangle: one face,
    rank 1 < 4): each component gets its own smallest eigenpair, M-normalised."""
    m = three_components()
    res = optimal.optimal_field(m, on="faces", n=2, tol=1e-9)
    assert res.converged and res.eigenvalue.shape == (3,)
    res = res.info.get("intrinsic_result", res)                       # u, L, M on the same faces
    labels, d = res.mesh.face_components, res.M.diagonal()
    L, M = sp.csr_matrix(res.L), sp.csr_matrix(res.M)
    for c in range(3):
        s = labels == c
        Lc, Mc = L[s][:, s], M[s][:, s]
        want = _reference(Lc, Mc, -1e-6, k=2)[0][0] if s.sum() > 4 else \
            np.linalg.eigvalsh(np.linalg.solve(Mc.toarray(), Lc.toarray()))[0]
        assert np.isclose(res.eigenvalue[c], want, rtol=1e-9, atol=1e-12)
        assert np.isclose((d[s] * np.abs(res.u[s]) ** 2).sum(), 1.0)


def test_many_components_segment_sums():
    """70 disjoint icosahedra (more components than the per-component loop serves: segment sums),
    numbered out of order: every component gets the dense smallest eigenpair of its own block."""
    V0, F0 = torsion.meshgen.regular_icosahedron()
    V = np.vstack([V0 * (1 + 0.01 * c) + [3.0 * c, 0, 0] for c in range(70)])
    F = np.vstack([F0 + len(V0) * c for c in range(70)])
    perm = np.random.default_rng(0).permutation(len(F))              # interleave the components' faces
    m = torsion.Mesh(V, F[perm])
    assert eigen.Components.LOOP_BELOW < 70
    res = optimal.optimal_field(m, on="faces", n=1, tol=1e-10)
    assert res.converged
    res = res.info.get("intrinsic_result", res)                       # u, L, M on the same faces
    L, M = sp.csr_matrix(res.L), sp.csr_matrix(res.M)
    labels = res.mesh.face_components
    for c in (0, 17, 69):
        s = labels == c
        want = np.linalg.eigvalsh(np.linalg.solve(M[s][:, s].toarray(), L[s][:, s].toarray()))[0]
        assert np.isclose(res.eigenvalue[c], want, rtol=1e-9, atol=1e-12)
        assert np.isclose((M.diagonal()[s] * np.abs(res.u[s]) ** 2).sum(), 1.0)


def test_repeated_eigenvalue_gives_a_round_off_free_choice(meshes):
    """The torus of revolution's face field (n = 2) has an exactly repeated λ₁; the returned field,
    a projection of the first start field onto the Ritz space of the repeated value, does not
    depend on round-off: a perturbation of L at 1e-15 changes it by ≪ 1e-6."""
    m = meshes("torus")
    L, M = lap.connection_laplacian(m, on="faces", n=2)
    Z = optimal.smooth_start_block(m, 2, "faces")
    x, lam, info = optimal.smallest_eigenpairs(L, M, solver="direct", start=Z, tol=1e-10)
    Lp = sp.csr_matrix(L, copy=True)
    Lp.data = Lp.data * (1.0 + 1e-15 * np.cos(np.arange(Lp.nnz)))
    Lp = 0.5 * (Lp + Lp.conj().T)
    y, lam2, _ = optimal.smallest_eigenpairs(Lp, M, solver="direct", start=Z, tol=1e-10)
    d = M.diagonal()
    ph = np.vdot(y, d * x)
    assert abs(ph) > 1 - 1e-9
    assert np.max(np.abs(y * ph / abs(ph) - x)) < 1e-6 * np.max(np.abs(x))


def test_chebyshev_rate_and_the_retarget_decision():
    """ρ = 1/(r + √(r² − 1)) with r = 1 + 2(λ_next − λ₁)/(λ₁ − σ): the growth of the Chebyshev
    polynomial per degree, T_k(r)^(1/k) → 1/ρ; the decision compares the predicted costs both ways."""
    for g in (1e-3, 0.3, 4.0, 1e6):
        r = 1 + 2 * g
        k = 4000
        log_tk = k * np.arccosh(r) + np.log1p(np.exp(-2 * k * np.arccosh(r))) - np.log(2)   # log cosh(k acosh r)
        assert np.isclose(eigen.chebyshev_rate(1.0, 1.0 + g, 0.0), np.exp(-log_tk / k), rtol=1e-3)
    assert eigen.chebyshev_rate(1.0, 1.0, 0.0) == 1.0                   # no gap: no convergence
    # a 30 % gap: ~9 steps at σ = 0, ~3 at σ' = 0.99 — with a factor of 2 solves re-target; with a
    # dear one, a big gap or δ already below tol: do not
    args = dict(delta=1e-2, tol=1e-6, lam1=np.array([1.0]), next_now=np.array([1.3]),
                next_new=np.array([1.3]), sigma=0.0, sigma_new=0.99)
    assert eigen.lanczos_retarget_pays(**args, factor_cost=2.0, step_now=1.0, step_new=1.0)
    assert not eigen.lanczos_retarget_pays(**args, factor_cost=50.0, step_now=1.0, step_new=1.0)
    assert not eigen.lanczos_retarget_pays(**dict(args, next_now=np.array([5.0])), factor_cost=5.0,
                                           step_now=1.0, step_new=1.0)
    assert not eigen.lanczos_retarget_pays(**dict(args, delta=1e-7), factor_cost=0.0, step_now=1.0, step_new=1.0)


def test_start_block_and_method_errors(meshes):
    m = meshes("torus")
    L, M = lap.connection_laplacian(m, on="faces", n=1)
    with pytest.raises(torsion.InputError, match="start block must have shape"):
        optimal.smallest_eigenpairs(L, M, solver="direct", start=np.ones((3, 2)))
    with pytest.raises(torsion.InputError, match="NaN"):
        optimal.smallest_eigenpairs(L, M, solver="direct", start=np.full(m.nF, np.nan))
    with pytest.raises(torsion.InputError, match="unknown method"):
        optimal.smallest_eigenpairs(L, M, solver="direct", method="arnoldi")
    with pytest.raises(torsion.InputError, match="needs a factorisation"):
        optimal.smallest_eigenpairs(L, M, solver="amg", method="lanczos")
    # a start block that misses a component, or fewer columns than the block: still the eigenpair
    x, lam, info = optimal.smallest_eigenpairs(L, M, solver="direct", start=np.zeros(m.nF), block=2)
    assert info["converged"] and np.isclose(lam[0], _reference(L, M, -1e-6, k=3)[0][0], rtol=1e-9)


def test_chord_start_block_on_the_intrinsic_triangulation():
    """The start block of a face field on the intrinsic triangulation (no positions of its own)
    is built from the input's vertex positions and T's chord triangles: on a mesh that is already
    Delaunay (T = the input) it is the embedded mesh's block to round-off, and it is the same bit
    for bit for positions scaled by 2^±300 (taken to unit size exactly; 2^300 once overflowed the
    squared norms to a rank-one start)."""
    from torsion.intrinsic.transfer import triangulation_of
    m = make("sphere")
    T = triangulation_of(m)
    assert T.n_flips == 0 and not T.mesh.has_positions
    for n in (1, 4):
        Z = optimal.smooth_start_block(T.mesh, n, "faces", positions=m.V)
        np.testing.assert_allclose(Z, optimal.smooth_start_block(m, n, "faces"), atol=1e-12)
        for k in (300, -300):
            np.testing.assert_array_equal(optimal.smooth_start_block(T.mesh, n, "faces",
                                                                     positions=np.ldexp(m.V, k)), Z)
    # a flipped triangulation: the chord start spans (nearly) the round sphere's bottom space
    j = make("jsphere")
    Tj = triangulation_of(j)
    assert Tj.n_flips > 0
    res = optimal.optimal_field(j, n=1)
    assert res.converged and res.info["iterations"] <= 6
    _check(res, res.info["tol"])


def test_block_narrows_where_the_bottom_eigenvalue_is_separated(monkeypatch):
    """spot's face field (λ₂/λ₁ ≈ 1.5, no cluster): once the Ritz pairs are roughly converged the
    cost model narrows the block from 4 columns to 1 (a thick restart onto the Ritz vector and its
    residual, an exact Krylov relation), fewer columns are solved than with the 4-column block to
    the end, and the result still meets eigsh."""
    m = torsion.load_mesh(shared_mesh_path("spot.obj"))
    res = optimal.optimal_field(m, intrinsic=False)
    w = res.info["widths"]
    assert w[0] == 4 and w[-1] == 1 and res.info["restarts"] == 1
    _check(res, res.info["tol"])
    monkeypatch.setattr(eigen, "NARROW_MARGIN", 0.0)                 # never narrow
    wide = optimal.optimal_field(m, intrinsic=False)
    assert set(wide.info["widths"]) == {4} and wide.info["solves"] > res.info["solves"]
    _check(wide, wide.info["tol"])


def test_eigen_solves_run_blas_on_one_thread_from_one_controller():
    """The eigen-solves limit every BLAS library to one thread (their rounding is then that of one
    thread whatever the machine's load), through one threadpoolctl controller per process: inside
    the limit every BLAS library reports one thread, and a second call reuses the first's scan."""
    from threadpoolctl import threadpool_info
    with optimal._one_blas_thread():
        blas = [lib for lib in threadpool_info() if lib["user_api"] == "blas"]
        assert blas and all(lib["num_threads"] == 1 for lib in blas)
    first = optimal._BLAS_CONTROLLER[0]
    with optimal._one_blas_thread():
        pass
    assert optimal._BLAS_CONTROLLER == [first]


def _chord_block_reference(mesh, n, P):
    """The chord start block by its (nF, 3) formulas (smooth_start_block's docstring), for comparison."""
    P = np.ldexp(np.asarray(P, float), -int(np.frexp(np.max(np.abs(P)))[1]))
    A, B, C = (P[mesh.F[:, c]] for c in range(3))
    a, b = B - A, C - A
    nn = np.cross(a, b)
    l1, ln = np.linalg.norm(a, axis=1), np.linalg.norm(nn, axis=1)
    ok = (l1 > 0) & (ln > 0)
    e1 = np.where(ok[:, None], a / np.where(ok, l1, 1.0)[:, None], 0.0)
    nhat = np.where(ok[:, None], nn / np.where(ok, ln, 1.0)[:, None], 0.0)
    e2 = np.cross(nhat, e1)
    Z = np.empty((mesh.nF, 4), complex)
    Z[:, :3] = e1 + 1j * e2
    if n > 1:
        mag = np.abs(Z[:, :3])
        Z[:, :3] = Z[:, :3] ** n / np.where(mag > 0, mag, 1.0) ** (n - 1)
    X = (A + B + C) / 3.0
    lo, hi = X.min(axis=0), X.max(axis=0)
    phase = ((X - 0.5 * (lo + hi)) / float(np.max(hi - lo))) @ optimal.START_DIRECTION
    Z[:, 3] = Z[:, 0] * np.exp(2j * np.pi * phase)
    return Z


def test_chord_start_block_is_its_formula_bit_for_bit():
    """The per-coordinate, in-place chord start block gives the bits of the (nF, 3) formulas — with
    coordinates of −0 and ±1 (zero chord components, signed zeros in e₂) and flat chord triangles
    (a start column of 0 there) as well as on a jittered sphere."""
    rng = np.random.default_rng(3)
    m = make("lattice")
    positions = [make("jsphere").V, m.V]
    for _ in range(6):
        P = rng.choice([0.0, -0.0, 1.0, -1.0, 0.5], size=m.V.shape)
        positions.append(np.where(rng.random(m.V.shape) < 0.5, P, rng.standard_normal(m.V.shape)))
    flat = m.V.copy()
    flat[:, 2] = -0.0
    positions.append(flat)
    for k, P in enumerate(positions):
        mesh = make("jsphere") if k == 0 else m
        for n in (1, 2, 4):
            got = optimal.smooth_start_block(mesh, n, "faces", positions=P)
            want = _chord_block_reference(mesh, n, P)
            assert np.array_equal(np.ascontiguousarray(got).view(np.uint64),
                                  np.ascontiguousarray(want).view(np.uint64)), (k, n)


_PINNED = """
import sys, numpy as np, torsion
from torsion import meshgen, optimal
m = torsion.Mesh(*meshgen.jittered_icosphere(4, jitter=0.2, seed=0))
res = optimal.optimal_field(m, n=1, on="faces")
np.save(sys.argv[1], res.u)
print("threadpoolctl" in sys.modules)
"""


def test_environment_pinned_blas_skips_the_limit_with_the_same_bits(tmp_path):
    """With OMP_NUM_THREADS = OPENBLAS_NUM_THREADS = MKL_NUM_THREADS = 1 (and threadpoolctl not
    imported) the eigen-solve does not load threadpoolctl — every pool is one thread already; without
    them (the default pools: one thread per core) it limits them through threadpoolctl; the field
    is the same bit for bit."""
    import os
    import subprocess
    import sys
    base = {k: v for k, v in os.environ.items() if k not in optimal._ONE_THREAD_VARS}
    out = {}
    for name, extra in (("pinned", {v: "1" for v in optimal._ONE_THREAD_VARS}), ("default", {})):
        p = subprocess.run([sys.executable, "-c", _PINNED, str(tmp_path / f"{name}.npy")], capture_output=True,
                           text=True, env={**base, **extra})
        assert p.returncode == 0, p.stderr
        out[name] = p.stdout.split()[-1]
    assert out == {"pinned": "False", "default": "True"}
    a, b = np.load(tmp_path / "pinned.npy"), np.load(tmp_path / "default.npy")
    assert np.array_equal(a.view(np.uint64), b.view(np.uint64))
