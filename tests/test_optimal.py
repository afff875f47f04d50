"""Knöppel et al. 2013 smoothest fields (torsion.optimal): eigenvalue = energy, exact zero-energy
fields of flat/trivial connections, the exact rotation by a gradient torsion, components."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import torsion
from torsion import laplacian as lap
from torsion import optimal

from conftest import count_live_factors, make, shared_mesh_path, three_components


def _eigsh_smallest(L, M, k=2):
    return np.sort(spla.eigsh(sp.csc_matrix(L), k=k, M=sp.csc_matrix(M), sigma=-1e-6, which="LM")[0])


def _m_overlap(a, b, M):
    """|⟨a, b⟩_M| / (‖a‖_M ‖b‖_M): 1 iff a = e^{iφ} b."""
    d = M.diagonal()
    return abs(np.vdot(a, d * b)) / np.sqrt(np.vdot(a, d * a).real * np.vdot(b, d * b).real)


@pytest.mark.parametrize("name,on,n", [("torus", "faces", 1), ("genus2", "faces", 4), ("annulus", "faces", 2),
                                       ("disk", "vertices", 1), ("genus2", "vertices", 2),
                                       ("quadratic", "vertices", 4)])
def test_eigenvalue_is_energy_and_smallest(name, on, n):
    m = make(name)
    # the record's invariants on the triangulation solved on: the mesh as given (faces default to
    # the intrinsic Delaunay triangulation, whose L, M live on its own faces; checked below)
    res = optimal.optimal_field(m, n=n, on=on, tol=1e-8, intrinsic=False if on == "faces" else None)
    assert res.converged
    u = res.u
    d = res.M.diagonal()
    assert np.isclose(np.vdot(u, d * u).real, 1.0)
    assert np.isclose(res.eigenvalue[0], res.energy[0], rtol=1e-10, atol=1e-14)
    assert np.isclose(lap.field_energy(res.L, u), res.energy[0], rtol=1e-10, atol=1e-14)
    lam = _eigsh_smallest(res.L, res.M)
    assert np.isclose(res.eigenvalue[0], lam[0], rtol=1e-7, atol=1e-12)
    # the representative's n-th power has the phase of u; vectors are unit and tangent
    np.testing.assert_allclose(np.angle(res.z ** n * np.conj(u)), 0.0, atol=1e-8)
    X = res.vectors
    np.testing.assert_allclose(np.linalg.norm(X, axis=1), 1.0, atol=1e-12)
    Nrm = m.face_normals if on == "faces" else lap.vertex_tangent_basis(m)[2]
    np.testing.assert_allclose((X * Nrm).sum(1), 0.0, atol=1e-12)
    D = res.directions()
    assert D.shape == (res.u.shape[0], n, 3)


@pytest.mark.parametrize("solver", ["direct", "cholesky", "amg"])
def test_solvers_agree(solver):
    m = make("genus2")
    ref = _eigsh_smallest(*lap.connection_laplacian(m, on="faces", n=2))[0]      # the input's operator
    res = optimal.optimal_field(m, n=2, on="faces", solver=solver, tol=1e-8, intrinsic=False)
    assert res.converged
    assert np.isclose(res.eigenvalue[0], ref, rtol=1e-7)


def test_flat_disk_has_zero_energy_constant_field():
    """A planar disk: α^LC = η is flat and trivial, so the smoothest field is a constant vector
    (zero energy), whatever n."""
    V, F = torsion.meshgen.disk()
    V = V.copy()
    V[:, 2] = 0.0
    m = torsion.Mesh(V, F)
    for n in (1, 2, 4):
        res = optimal.optimal_field(m, n=n, on="faces")
        scale = res.L.diagonal().real.sum() / res.M.diagonal().sum()
        assert abs(res.eigenvalue[0]) < 1e-12 * scale
        # all representatives equal up to the n-fold symmetry: their n-th power is constant in 3D
        X = res.vectors
        ang = np.arctan2(X[:, 1], X[:, 0])
        np.testing.assert_allclose(np.abs(np.exp(1j * n * ang).mean()), 1.0, atol=1e-9)


def test_trivial_connection_recovers_its_parallel_field(meshes):
    """α_e = arg z_L − arg z_R for a random unit field z: its parallel field (z itself) has zero
    energy, so it is the optimal field up to a global rotation — torus, genus 2, annulus."""
    for name in ["torus", "genus2", "annulus"]:
        m = meshes(name)
        th = np.random.default_rng(7).uniform(0, 2 * np.pi, m.nF)
        fL, fR = m.edge_faces.T
        alpha = np.where(fR >= 0, th[fL] - th[np.maximum(fR, 0)], 0.0)
        res = optimal.optimal_field(m, alpha=alpha, on="faces")
        scale = res.L.diagonal().real.sum() / res.M.diagonal().sum()
        assert abs(res.eigenvalue[0]) < 1e-10 * scale
        assert _m_overlap(res.u, np.exp(1j * th), res.M) > 1 - 1e-9


@pytest.mark.parametrize("n", [1, 2])
def test_gradient_torsion_rotates_the_field_by_f(n):
    """τ = d1ᵀ f is a gauge change (Sec. 3.3, MATH.md §4): u' = e^{inf} u exactly, same λ."""
    m = make("genus2")
    f = 3.0 * m.face_barycenters[:, 2]
    tau = torsion.d1(m).T @ f
    r0 = optimal.optimal_field(m, n=n, on="faces", tol=1e-9, intrinsic=False)     # τ lives on these edges
    r1 = optimal.optimal_field(m, n=n, on="faces", torsion=tau, tol=1e-9, intrinsic=False)
    lam = _eigsh_smallest(r0.L, r0.M, k=2)
    assert lam[1] - lam[0] > 1e-3 * lam[1]          # simple eigenvalue: the field is unique
    assert np.isclose(r1.eigenvalue[0], r0.eigenvalue[0], rtol=1e-8)
    assert _m_overlap(r1.u, np.exp(1j * n * f) * r0.u, r0.M) > 1 - 1e-8
    # ... and the field did change: it is not a global rotation of the torsion-free one
    assert _m_overlap(r1.u, r0.u, r0.M) < 0.9


def test_primal_gradient_torsion_rotates_by_potential():
    """β = d0 g on vertices: z' = e^{ig} z (positive β rotates counter-clockwise)."""
    m = make("torus")
    g = 2.0 * m.V[:, 0]
    beta = torsion.d0(m) @ g
    r0 = optimal.optimal_field(m, on="vertices", tol=1e-9)
    r1 = optimal.optimal_field(m, on="vertices", torsion=beta, tol=1e-9)
    assert np.isclose(r1.eigenvalue[0], r0.eigenvalue[0], rtol=1e-8)
    # the torus of revolution has a degenerate λ: compare eigenspaces through the Rayleigh quotient
    assert np.isclose(lap.field_energy(r1.L, np.exp(1j * g) * r0.u, r1.M), r1.eigenvalue[0], rtol=1e-7)
    assert lap.field_energy(r1.L, r0.u, r1.M) > 2 * r1.eigenvalue[0]


def test_coexact_torsion_changes_the_energy():
    m = make("jsphere")
    p = np.random.default_rng(1).normal(size=m.nV)
    tau = torsion.coexact_form(m, p)
    tau = 0.5 * tau / np.abs(tau).max()
    r0 = optimal.optimal_field(m, on="faces")
    r1 = optimal.optimal_field(m, on="faces", torsion=tau)
    assert abs(r1.eigenvalue[0] - r0.eigenvalue[0]) > 1e-3 * r0.eigenvalue[0]


def test_components_are_solved_independently():
    V1, F1 = torsion.meshgen.torus()
    V2, F2 = torsion.meshgen.disk()
    V = np.vstack([V1, V2 + [5.0, 0, 0]])
    F = np.vstack([F1, F2 + len(V1)])
    m = torsion.Mesh(V, F)
    res = optimal.optimal_field(m, on="vertices", n=2, tol=1e-8)
    a = optimal.optimal_field(V1, F1, on="vertices", n=2, tol=1e-8)
    b = optimal.optimal_field(V2, F2, on="vertices", n=2, tol=1e-8)
    assert res.eigenvalue.shape == (2,)
    np.testing.assert_allclose(res.eigenvalue, [a.eigenvalue[0], b.eigenvalue[0]], rtol=1e-7)
    d = res.M.diagonal()
    c = m.vertex_components
    for k in range(2):
        assert np.isclose((d[c == k] * np.abs(res.u[c == k]) ** 2).sum(), 1.0)


def test_plain_array_api_and_errors():
    V, F = torsion.meshgen.torus()
    X = optimal.smoothest_field(V, F, n=1)
    assert X.shape == (len(F), 3)
    Xv = optimal.smoothest_field(V, F, n=2, on="vertices")
    assert Xv.shape == (len(V), 3)
    with pytest.raises(torsion.InputError, match="positive integer"):
        optimal.smoothest_field(V, F, n=-1)
    with pytest.raises(torsion.InputError, match="on must be"):
        optimal.smoothest_field(V, F, on="corners")
    with pytest.raises(torsion.InputError, match="one value per edge"):
        optimal.smoothest_field(V, F, torsion=np.zeros(5))
    with pytest.raises(torsion.InputError, match="unknown solver"):
        optimal.smoothest_field(V, F, solver="magic")


def test_not_converged_warns():
    m = make("jsphere")                 # nearly 6-fold smallest eigenvalue of the round sphere
    with pytest.warns(torsion.TorsionWarning, match="stopped after"):
        optimal.optimal_field(m, on="faces", tol=1e-14, maxiter=3)


@pytest.mark.parametrize("name", ["eight.off", "camelhead.off"])
def test_shared_meshes(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        m = torsion.load_mesh(shared_mesh_path(name))
        res = optimal.optimal_field(m, n=4, on="faces", tol=1e-7)
    lam = _eigsh_smallest(res.L, res.M, k=1)
    assert np.isclose(res.eigenvalue[0], lam[0], rtol=1e-6)


# ------------------------------------------------ the LOBPCG iteration (method="lobpcg") and its re-targeting
# (the multigrid path's iteration, and an option with a factorisation; the default there is the
# shift-invert Lanczos iteration of torsion.solvers.eigen: tests/test_eigen.py)
def _sphere_problem(level=3):
    """Face connection Laplacian of a round icosphere: a 3-fold cluster of width ~1e-4 λ at the
    bottom of the spectrum (then a gap to ~5 λ) — the case block iteration is for."""
    m = torsion.Mesh(*torsion.meshgen.icosphere(level))
    L, M = lap.connection_laplacian(m, on="faces", n=1)
    return m, L, M


@pytest.mark.parametrize("block,retarget", [(1, False), (1, True), (2, True), (3, False), (3, True), (5, True)])
def test_block_and_retarget_find_the_smallest_eigenpair(block, retarget, monkeypatch):
    m, L, M = _sphere_problem()
    monkeypatch.setattr(optimal, "_retarget_pays", lambda *a: True)     # exercise the shifted path
    ref = _eigsh_smallest(L, M, k=4)
    x, lam, info = optimal.smallest_eigenpairs(L, M, solver="direct", tol=1e-9, block=block, retarget=retarget,
                                               method="lobpcg")
    assert info["converged"] and info["method"] == "lobpcg"
    assert np.isclose(lam[0], ref[0], rtol=1e-10)                   # the bottom of the cluster, resolved
    assert np.isclose(np.vdot(x, M.diagonal() * x).real, 1.0)
    r = L @ x - lam[0] * (M @ x)
    assert np.linalg.norm(r) <= 1e-6 * np.linalg.norm(L @ x)
    if retarget:                      # the shift went below the smallest eigenvalue, close to it
        assert info["retarget"] is not None and ref[0] * 0.95 < info["retarget"] < ref[0]
    else:
        assert info["retarget"] is None


def test_retarget_above_the_spectrum_falls_back(monkeypatch):
    """σ above the smallest eigenvalue: L − σM is indefinite, the re-factorisation is refused and
    the iteration continues with the first factor — same eigenpair."""
    m, L, M = _sphere_problem(2)
    monkeypatch.setattr(optimal, "RETARGET_GAP", -0.5)              # σ = 1.5 θ > λ
    monkeypatch.setattr(optimal, "_retarget_pays", lambda *a: True)
    x, lam, info = optimal.smallest_eigenpairs(L, M, solver="direct", tol=1e-9, block=3, retarget=True,
                                               method="lobpcg")
    assert info["converged"] and np.isnan(info["retarget"])
    assert np.isclose(lam[0], _eigsh_smallest(L, M)[0], rtol=1e-10)


def test_block_iteration_on_components_and_tiny_components():
    """Per-component Rayleigh–Ritz with a block wider than a component (a lone triangle has one
    face: rank 1 < p) — each component still gets its own smallest eigenpair."""
    m = three_components()
    L, M = lap.connection_laplacian(m, on="faces", n=2)
    L, M = sp.csr_matrix(L), sp.csr_matrix(M)
    labels = m.face_components
    x, lam, info = optimal.smallest_eigenpairs(L, M, labels, solver="direct", tol=1e-9, block=3)
    assert info["converged"] and lam.shape == (3,)
    d = M.diagonal()
    for c in range(3):
        s = labels == c
        Lc, Mc = L[s][:, s], M[s][:, s]
        want = _eigsh_smallest(Lc, Mc, k=1)[0] if s.sum() > 2 else np.linalg.eigvalsh(
            np.linalg.solve(Mc.toarray(), Lc.toarray()))[0]
        assert np.isclose(lam[c], want, rtol=1e-9, atol=1e-12)
        assert np.isclose((d[s] * np.abs(x[s]) ** 2).sum(), 1.0)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_a_mesh_of_lone_faces_has_a_smoothest_field(n):
    """Every component one face: the face connection Laplacian is 0 and has no scale for the
    shift.  The old fallback, 1e-8 · 1e-300 / tr M, was subnormal once tr M > ~0.5 and the solve
    returned inf (fuzz seed 78177, two lone triangles of area 1.6 and 3.7).  Now ε = 1/mean(M),
    and every unit field is smoothest (energy 0)."""
    V = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [5, 0, 0], [8, 0, 1], [5, 2.5, 0.0]])
    m = torsion.Mesh(V, np.array([[0, 1, 2], [3, 4, 5]]))
    L, M = lap.connection_laplacian(m, on="faces", n=n)
    assert sp.csr_matrix(L).count_nonzero() == 0 and M.diagonal().sum() > 1.0
    eps = torsion.solvers.default_shift(sp.csr_matrix(L), M.diagonal())
    assert eps == pytest.approx(1.0 / M.diagonal().mean())
    X = np.asarray(torsion.smoothest_field(m, n=n, on="faces"))
    assert X.shape == (2, 3) and np.allclose(np.linalg.norm(X, axis=1), 1.0)
    assert np.allclose(np.einsum("fk,fk->f", X, m.face_normals), 0.0, atol=1e-12)


def test_block_must_be_a_positive_integer():
    m, L, M = _sphere_problem(1)
    for bad in (0, -2, 2.5, "3"):
        with pytest.raises(torsion.InputError, match="block must be"):
            optimal.smallest_eigenpairs(L, M, solver="direct", block=bad)


def test_retarget_above_the_spectrum_falls_back_block_one(monkeypatch):
    """The default block-one path: σ above the spectrum is refused (NaN), the original shift is
    factored again, and the first factor was freed before the second was made (one at a time)."""
    m, L, M = _sphere_problem(2)
    monkeypatch.setattr(optimal, "RETARGET_GAP", -0.5)              # σ = 1.5 θ > λ
    monkeypatch.setattr(optimal, "_retarget_pays", lambda *a: True)
    live = count_live_factors(monkeypatch)
    x, lam, info = optimal.smallest_eigenpairs(L, M, solver="direct", tol=1e-9, method="lobpcg")
    assert info["converged"] and np.isnan(info["retarget"])
    assert np.isclose(lam[0], _eigsh_smallest(L, M)[0], rtol=1e-10)
    assert live == [0, 0, 0]          # first factor; refused σ; the original shift again


def test_lobpcg_retargets_where_it_pays_and_no_clock_decides(monkeypatch):
    """genus-2 face field, method="lobpcg": the iteration re-targets (a shift just below λ) and
    still returns the smallest eigenpair; the decision reads no clock — with a clock that runs
    10⁶× faster or slower the result is the same, bit for bit."""
    m = make("genus2")
    L, M = lap.connection_laplacian(m, on="faces", n=1)
    ref = _eigsh_smallest(L, M)
    res = optimal.optimal_field(m, on="faces", method="lobpcg", intrinsic=False)  # the operator L, M above
    s = res.info["retarget"]
    assert isinstance(s, float) and np.isfinite(s) and 0.95 * ref[0] < s < ref[0]
    assert np.isclose(res.eigenvalue[0], ref[0], rtol=1e-9)
    import time as _time
    for speed in (1e-6, 1e6):
        t0 = _time.perf_counter()
        monkeypatch.setattr(optimal.time, "perf_counter", lambda: t0 + speed * (_time.process_time() + 1.0))
        again = optimal.optimal_field(m, on="faces", method="lobpcg", intrinsic=False)
        monkeypatch.undo()
        assert again.info["retarget"] == s and again.info["iterations"] == res.info["iterations"]
        np.testing.assert_array_equal(again.u, res.u)


def test_retarget_only_when_the_predicted_cost_says_it_pays():
    """The decision compares the steps left at the observed rate with one factorisation plus
    the steps at the predicted shifted rate (eta history, tol, θ, next Ritz value, ε, σ, and the
    predicted costs of a factorisation and of a step)."""
    th, nx = np.array([1.0]), np.array([1.3])                    # a gap of 30 %: slow unshifted
    assert optimal._retarget_pays([0.1, 0.025], 1e-6, th, nx, 1e-8, 0.99, 0.1, 0.05)
    assert not optimal._retarget_pays([0.1, 0.025], 1e-6, th, nx, 1e-8, 0.99, 5.0, 0.05)   # factor too dear
    nx = np.array([5.0])                                          # a big gap: already fast
    assert not optimal._retarget_pays([0.2, 0.003], 1e-6, th, nx, 1e-8, 0.99, 0.2, 0.05)
    assert not optimal._retarget_pays([0.1, 1e-7], 1e-6, th, nx, 1e-8, 0.99, 0.1, 0.05)    # converged


def test_block_resolves_the_cluster_the_default_mixes():
    """Round icosphere, vertex field: the 3-fold cluster is ~1e-7 λ wide; at the default tol the
    block-one LOBPCG iteration may return a mixture, block=3 the bottom eigenvector (module docstring)."""
    m = torsion.Mesh(*torsion.meshgen.icosphere(3))
    ref = _eigsh_smallest(*lap.connection_laplacian(m, on="vertices", n=1), k=3)
    res = optimal.optimal_field(m, on="vertices", n=1, block=3, method="lobpcg")
    assert res.converged
    assert res.eigenvalue[0] <= ref[0] * (1 + 1e-12)


def test_face_field_factors_the_complex_hermitian_matrix(monkeypatch):
    """Issue 11: the inverse iteration factors the complex Hermitian N × N connection Laplacian
    (CHOLMOD LLᴴ), never the real 2N × 2N block form."""
    from torsion.solvers import Analysis
    seen = []
    factor = Analysis.factor

    def recording(self, A=None, **kw):
        v = A.data if A is not None else kw.get("values")
        seen.append((self.n, np.iscomplexobj(v)))
        return factor(self, A, **kw)

    monkeypatch.setattr(Analysis, "factor", recording)
    m = make("genus2")
    res = optimal.optimal_field(m, on="faces", solver="direct")
    assert seen and all(n == m.nF and cplx for n, cplx in seen)
    assert "LL" in res.info["solver"]
