"""Trivial connections (Sec. 3.4, 4.1; MATH.md §4): constraints, KKT optimality, torsion edits,
zero connection-Laplacian energy, indices read back, LC vs hinge, input errors, shared meshes."""
from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
import pytest

import torsion
from torsion import dec, fields, meshgen
from torsion.connection import Connection, dual_loop_sum, hinge_angles, levi_civita_angles
from torsion.cycles import generators
from torsion.errors import InputError
from torsion.trivial import (REFERENCES, TrivialConnectionSolver, poincare_hopf_singularities,
                             trivial_connection, trivial_solver)

from conftest import CLEAN_SHARED, make, shared_mesh_path

TWO_PI = 2 * np.pi


@pytest.fixture
def quiet():
    """Silence TorsionWarnings (e.g. non-positive cotan weights on jittered meshes)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        yield


def interior(m):
    return np.flatnonzero(~m.is_boundary_vertex)


def sing_for(m, n):
    """Poincaré–Hopf singularities on closed meshes; three well-separated interior singularities
    (k = 1, −1, 1) away from the boundary on meshes with boundary (the boundary is free)."""
    if m.is_closed:
        s = poincare_hopf_singularities(m, n=n)
        if m.euler_characteristic == 0:          # torus: add a +/- pair so something happens
            iv = interior(m)
            s = {int(iv[5]): 1, int(iv[len(iv) // 2]): -1}
        return s
    iv = interior(m)
    from scipy.spatial import cKDTree

    dist_b = cKDTree(m.V[m.is_boundary_vertex]).query(m.V[iv])[0]
    cand = iv[dist_b >= np.quantile(dist_b, 0.5)]
    Q = m.V[cand]
    chosen = [int(np.argmin(np.linalg.norm(Q - Q.mean(0), axis=1)))]
    d = np.linalg.norm(Q - Q[chosen[0]], axis=1)
    for _ in range(2):
        chosen.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(Q - Q[chosen[-1]], axis=1))
    return {int(cand[i]): k for i, k in zip(chosen, (1, -1, 1))}


def wrap_n(x, n):
    return fields.wrap_n(x, n)


def check_constraints(m, res, tol=1e-9):
    n = res.n
    inner = ~m.is_boundary_vertex
    curv = Connection(m, res.alpha).curvature()
    assert np.abs(curv[inner] - TWO_PI * res.k[inner] / n).max() < tol
    assert np.all(res.alpha[m.is_boundary_edge] == 0)
    if m.genus:
        gens = generators(m)
        assert len(gens.handle) == 2 * m.genus
        for c, g in enumerate(gens.handle):
            hol = dual_loop_sum(m, gens.dual_loops[g], res.alpha)
            assert abs(hol - res.generator_targets[c]) < tol
            assert abs(wrap_n(hol, n)) < tol        # a multiple of 2π/n: the field closes up


# ------------------------------------------------------------------------------- constraints
@pytest.mark.parametrize("name", ["jsphere", "torus", "genus2", "disk", "quadratic", "annulus"])
@pytest.mark.parametrize("n", [1, 2, 4])
@pytest.mark.parametrize("reference", REFERENCES)
def test_every_constraint_met(name, n, reference, quiet):
    m = make(name)
    sing = sing_for(m, n)
    res = trivial_connection(m, None, sing, n=n, reference=reference, full_output=True)
    check_constraints(m, res)
    assert res.singularities == {v: k for v, k in sing.items() if k}
    r = res.residuals()
    assert max(r.values()) < 1e-9
    # the plain-array API gives the same numbers in the order of torsion.edges
    a = trivial_connection(m.V, m.F, sing, n=n, reference=reference)
    np.testing.assert_allclose(a, res.alpha, atol=1e-12)
    assert np.array_equal(torsion.edges(m.V, m.F), m.E)


def _dense_kkt(m, res, alpha_ref):
    """Minimal ⟨x, x⟩ = xᵀ⋆1⁻¹x solution of the same constraints, by dense linear algebra."""
    S = dec.star1_diagonal(m, res.star)
    ie = np.flatnonzero(~m.is_boundary_edge)
    D0 = dec.d0(m).toarray()[ie]
    rows = [D0[:, v] for v in interior(m)]
    if m.is_closed:
        rows = rows[1:]                          # one vertex row per closed component is dependent
    gens = generators(m)
    for g in gens.handle:
        e, s = torsion.connection.dual_loop_edges(m, gens.dual_loops[g])
        row = np.zeros(m.nE)
        np.add.at(row, e, s)
        rows.append(row[ie])
    for l in res.ring_loops:                     # rounded boundary loops: the ring d0 1_ℓ
        ind = np.zeros(m.nV)
        ind[m.boundary_loops[l]] = 1
        rows.append((dec.d0(m) @ ind)[ie])
    C = np.array(rows)
    x = (res.alpha - alpha_ref)[ie]
    b = C @ x
    Si = S[ie]
    lam = np.linalg.solve(C @ (Si[:, None] * C.T), b)
    return x, Si * (C.T @ lam)


@pytest.mark.parametrize("name", ["disk", "quadratic", "jsphere", "torus", "annulus"])
@pytest.mark.parametrize("reference", REFERENCES)
def test_kkt_minimal_norm_and_dirichlet_boundary(name, reference, quiet):
    """x = α − α_ref is the minimal-⟨·,·⟩ solution (dense KKT), p = 0 on free boundary vertices."""
    m = make(name)
    res = trivial_connection(m, None, sing_for(m, 2), n=2, reference=reference, star="barycentric",
                             full_output=True)
    aref = levi_civita_angles(m) if reference == "levi_civita" else hinge_angles(m)
    x, x_dense = _dense_kkt(m, res, aref)
    assert np.abs(x).max() > 1e-3
    np.testing.assert_allclose(x, x_dense, atol=1e-9)
    if not m.is_closed:
        assert np.all(res.potential[m.is_boundary_vertex] == 0.0)
    # stationarity: ⟨x, d⟩ = 0 for a random exact d1ᵀf (it satisfies every homogeneous constraint)
    f = np.random.default_rng(3).standard_normal(m.nF)
    d = dec.d1(m).T @ f
    d[m.is_boundary_edge] = 0
    S = dec.star1_diagonal(m, res.star)
    ie = ~m.is_boundary_edge
    xx = (res.alpha - aref)
    assert abs(np.sum(xx[ie] * d[ie] / S[ie])) < 1e-9 * np.sqrt(np.sum(xx[ie] ** 2 / S[ie]) * np.sum(d[ie] ** 2 / S[ie]))


def test_boundary_loop_prescribed(quiet):
    m = make("quadratic")
    sing = sing_for(m, 2)                        # Σ k = 1 − 1 + 1 = 1
    kl = 2 * m.euler_characteristic - sum(sing.values())
    res = trivial_connection(m, None, sing, n=2, boundary_holonomy={0: kl}, full_output=True)
    check_constraints(m, res)
    assert res.residuals()["boundary"] < 1e-9
    turning = Connection(m, res.alpha).boundary_turning()
    assert abs(turning[m.boundary_loops[0]].sum() - TWO_PI * kl / 2) < 1e-9
    # p is constant along the prescribed loop (one multiplier for the loop's summed row)
    p = res.potential[m.boundary_loops[0]]
    assert np.ptp(p) < 1e-12
    with pytest.raises(InputError, match="Poincaré–Hopf"):
        trivial_connection(m, None, sing, n=2, boundary_holonomy={0: kl + 1})


def test_annulus_one_loop_prescribed_needs_no_poincare_hopf(quiet):
    m = make("annulus")
    res = trivial_connection(m, None, {}, n=1, boundary_holonomy={1: 3}, full_output=True)
    assert res.residuals()["boundary"] < 1e-9
    l1 = m.boundary_loops[1]
    assert abs(Connection(m, res.alpha).boundary_turning()[l1].sum() - TWO_PI * 3) < 1e-9
    # both loops: Poincaré–Hopf (χ = 0) needs the two loop indices to cancel
    res = trivial_connection(m, None, {}, n=1, boundary_holonomy={0: 2, 1: -2}, full_output=True)
    assert res.residuals()["boundary"] < 1e-9
    with pytest.raises(InputError, match="χ = 0"):
        trivial_connection(m, None, {}, n=1, boundary_holonomy={0: 2, 1: -1})


def test_flat_disk_constant_field_has_boundary_index_one():
    m = make("disk")
    res = trivial_connection(m, None, {}, full_output=True)
    np.testing.assert_allclose(res.alpha, hinge_angles(m), atol=1e-12)   # flat: α^LC = η, nothing to do
    tot = Connection(m, res.alpha).boundary_turning()[m.boundary_loops[0]].sum()
    assert abs(tot - TWO_PI) < 1e-9


# ------------------------------------------------------------------------------ generators
def test_generator_holonomy_prescribed_and_default(quiet):
    m = make("torus")
    res = trivial_connection(m, None, {}, n=4, generator_holonomy=[np.pi / 2, -np.pi], full_output=True)
    check_constraints(m, res)
    gens = generators(m)
    hol = [dual_loop_sum(m, gens.dual_loops[g], res.alpha) for g in gens.handle]
    np.testing.assert_allclose(torsion.wrap_angle(np.array(hol) - [np.pi / 2, np.pi]), 0, atol=1e-9)
    # the default targets are multiples of 2π/n, chosen by the minimal-norm rule
    res0 = trivial_connection(m, None, {}, n=4, full_output=True)
    q = TWO_PI / 4
    assert res0.target_choice == "minimal"
    np.testing.assert_allclose(res0.generator_targets / q, np.round(res0.generator_targets / q), atol=1e-9)
    with pytest.warns(torsion.TorsionWarning, match="seam"):
        trivial_connection(m, None, {}, n=4, generator_holonomy=[0.3, 0.0])


@pytest.mark.parametrize("name, n", [("torus", 4), ("genus2", 1), ("genus2", 4)])
def test_default_generator_holonomies_have_the_least_torsion(name, n, quiet):
    """The default T is the admissible choice (multiples of 2π/n) of least ⟨τ, τ⟩: no target in a
    box of ±2 steps of 2π/n per loop around the old per-loop rounding of h0 does better, and the
    added norm is (T − h0)ᵀ S⁻¹ (T − h0) (module docstring, Default generator holonomies)."""
    import itertools

    m = make(name)
    sing = sing_for(m, n) if m.euler_characteristic else {}
    solver = TrivialConnectionSolver(m, n=n)
    res0 = solver.solve(sing)
    q = TWO_PI / n
    best = res0.torsion_norm2()
    free = solver.solve(sing, generator_holonomy=res0.generator_free)     # μ = 0: the free solution
    S = solver.system().schur
    dT = res0.generator_targets - res0.generator_free
    assert best - free.torsion_norm2() == pytest.approx(dT @ np.linalg.solve(S, dT), rel=1e-6, abs=1e-9)
    base = q * np.round(res0.generator_free / q)
    m2 = len(base)
    steps = range(-2, 3) if m2 <= 2 else range(-1, 2)
    for d in itertools.product(steps, repeat=m2):
        T = base + q * np.array(d)
        if np.allclose(T, res0.generator_targets):
            continue
        other = solver.solve(sing, generator_holonomy=T)
        assert other.torsion_norm2() > best - 1e-9 * max(best, 1.0)


def test_default_generator_holonomies_do_not_depend_on_the_loops(quiet):
    """Relabelling the vertices and faces changes the tree–cotree loops (and their free
    holonomies h0) but not the connection: the default targets are basis-independent."""
    m = make("genus2")
    rng = np.random.default_rng(5)
    pv, pf = rng.permutation(m.nV), rng.permutation(m.nF)
    inv = np.empty(m.nV, np.int64)
    inv[pv] = np.arange(m.nV)
    m2 = torsion.Mesh(m.V[pv], inv[m.F[pf]])
    iv = interior(m)
    sing = poincare_hopf_singularities(m, n=4)
    a = TrivialConnectionSolver(m, n=4).solve(sing)
    b = TrivialConnectionSolver(m2, n=4).solve({int(inv[v]): k for v, k in sing.items()})
    # the loops differ: the free holonomies of the generator loops are not the same numbers
    assert not np.allclose(np.sort(np.abs(a.generator_free)), np.sort(np.abs(b.generator_free)))
    # edge e2 = (x, y) of m2 is the edge (pv[x], pv[y]) of m, maybe reversed (α changes sign;
    # rotation angles, compared mod 2π: η is wrapped to (−π, π] in each orientation)
    key = {(int(i), int(j)): e for e, (i, j) in enumerate(m.E)}
    back = np.empty(m2.nE)
    for e2, (x, y) in enumerate(m2.E):
        i, j = int(pv[x]), int(pv[y])
        back[e2] = a.alpha[key[(i, j)]] if (i, j) in key else -a.alpha[key[(j, i)]]
    assert len(iv) and np.abs(torsion.wrap_angle(b.alpha - back)).max() < 1e-9


def test_harmonic_torsion_keeps_vertex_constraints(quiet):
    m = make("torus")
    sing = sing_for(m, 1)
    base = trivial_connection(m, None, sing, full_output=True)
    H = torsion.harmonic_basis(m)
    c = np.array([0.7, -1.3])
    res = trivial_connection(m, None, sing, harmonic=c, full_output=True)
    inner = ~m.is_boundary_vertex
    np.testing.assert_allclose(Connection(m, res.alpha).curvature()[inner],
                               Connection(m, base.alpha).curvature()[inner], atol=1e-9)
    gens = generators(m)
    for j, g in enumerate(gens.handle):
        d = dual_loop_sum(m, gens.dual_loops[g], res.alpha) - dual_loop_sum(m, gens.dual_loops[g], base.alpha)
        assert abs(d - dual_loop_sum(m, gens.dual_loops[g], H @ c)) < 1e-9
        assert abs(res.generator_targets[j] - base.generator_targets[j] - d) < 1e-9


# --------------------------------------------------------------------------- torsion edits
@pytest.mark.parametrize("name", ["jsphere", "torus", "quadratic"])
@pytest.mark.parametrize("n", [1, 4])
def test_torsion_potential_rotates_field_by_f_minus_f_seed(name, n, quiet):
    m = make(name)
    sing = sing_for(m, n)
    c = m.face_barycenters
    f = 1.3 * np.sin(2.0 * c[:, 0]) + 0.8 * c[:, 1] * c[:, 2] + 0.5 * c[:, 2]
    r0 = trivial_connection(m, None, sing, n=n, full_output=True)
    rf = trivial_connection(m, None, sing, n=n, torsion_potential=f, full_output=True)
    check_constraints(m, rf)
    seed = 7
    t0 = fields.parallel_field_angles(m, None, r0.alpha, seed_face=seed, angle=0.4, n=n)
    tf = fields.parallel_field_angles(m, None, rf.alpha, seed_face=seed, angle=0.4, n=n)
    rot = tf - t0 - (f - f[seed])
    assert np.abs(wrap_n(rot, n)).max() < 1e-9
    assert np.abs(wrap_n(f - f[seed], n)).max() > 0.3       # the rotation is not trivial


# ----------------------------------------------------------------- connection Laplacian energy
@pytest.mark.parametrize("name", ["jsphere", "genus2", "quadratic"])
@pytest.mark.parametrize("n", [1, 2, 4])
def test_parallel_field_has_zero_dual_connection_laplacian_energy(name, n, quiet):
    m = make(name)
    res = trivial_connection(m, None, sing_for(m, n), n=n, full_output=True)
    th = fields.parallel_field_angles(m, None, res.alpha, seed_face=3, angle=1.0, n=n)
    u = np.exp(1j * n * th)
    # directly: Σ_e w_e |u_L − e^{inα_e} u_R|²
    L_, R_ = m.edge_faces.T
    ie = R_ >= 0
    w = 1.0 / dec.star1_diagonal(m, "barycentric")[ie]
    E = np.sum(w * np.abs(u[L_[ie]] - np.exp(1j * n * res.alpha[ie]) * u[R_[ie]]) ** 2)
    assert E < 1e-20 * w.sum()
    # control: the same field under α^LC has clearly positive energy
    E_lc = np.sum(w * np.abs(u[L_[ie]] - np.exp(1j * n * levi_civita_angles(m)[ie]) * u[R_[ie]]) ** 2)
    assert E_lc > 1e-4 * w.sum() / m.nF
    try:
        from torsion.laplacian import connection_laplacian, field_energy
    except ImportError:
        return
    L, M = connection_laplacian(m, None, alpha=res.alpha, n=n, on="faces")
    tr = abs(L.diagonal()).sum()
    assert field_energy(L, u) < 1e-12 * tr          # uᴴLu sums O(w) terms: round-off ~ ε·trace
    assert np.abs(L @ u).max() < 1e-10 * abs(L.diagonal()).max()   # u is in the kernel
    assert field_energy(connection_laplacian(m, None, n=n, on="faces")[0], u) > 1e-6


# ---------------------------------------------------------------------------------- indices
@pytest.mark.parametrize("name", ["jsphere", "genus2", "quadratic", "torus"])
@pytest.mark.parametrize("n", [1, 2, 4])
def test_indices_read_back(name, n, quiet):
    m = make(name)
    sing = sing_for(m, n)
    res = trivial_connection(m, None, sing, n=n, full_output=True)
    want = {v: k for v, k in sing.items() if k}
    assert fields.connection_indices(m, None, res.alpha, n=n) == want
    th = fields.parallel_field_angles(m, None, res.alpha, seed_face=0, n=n)
    assert fields.field_indices(m, None, th, n=n) == want
    X = fields.parallel_field(m, None, res.alpha, seed_face=0, n=n)
    assert fields.field_indices(m, None, X, n=n) == want


def test_cross_field_index_plus_one_reads_back_from_connection_only(quiet):
    m = make("jsphere")
    iv = interior(m)
    far = poincare_hopf_singularities(m, n=1)
    a, b = sorted(far)
    sing = {a: 4, b: 5, int(iv[10]): -1}         # indices 1, 5/4, −1/4 (Σ = 2)
    res = trivial_connection(m, None, sing, n=4, full_output=True)
    assert fields.connection_indices(m, None, res.alpha, n=4) == sing
    X = res.field(seed_face=0)
    got = fields.field_indices(m, None, X, n=4)
    assert got != sing                           # face samples cannot resolve index +1 (MATH.md §4)
    assert sum(got.values()) == 4 * 2            # ... but the total is still right


def test_connection_indices_refuses_non_trivial():
    m = make("jsphere")
    with pytest.raises(InputError, match="not trivial"):
        fields.connection_indices(m, None, levi_civita_angles(m), n=1)


# ------------------------------------------------------------------------------ LC vs hinge
@pytest.mark.parametrize("name,star", [("sphere", "cotan"), ("jsphere", "barycentric"),
                                       ("torus", "barycentric"), ("genus2", "barycentric")])
@pytest.mark.parametrize("n", [1, 4])
def test_levi_civita_based_has_less_torsion_than_hinge_based(name, star, n, quiet):
    m = make(name)
    sing = sing_for(m, n)
    lc = trivial_connection(m, None, sing, n=n, star=star, full_output=True)
    kw = dict(generator_holonomy=lc.generator_targets) if m.genus else {}
    hg = trivial_connection(m, None, sing, n=n, star=star, reference="hinge", full_output=True, **kw)
    if m.genus:
        np.testing.assert_allclose(hg.generator_targets, lc.generator_targets, atol=1e-9)
    a, b = lc.torsion_norm2(), hg.torsion_norm2()
    assert a < b
    # Pythagoras (KKT): ⟨τ_h, τ_h⟩ = ⟨τ_lc, τ_lc⟩ + ⟨τ_h − τ_lc, τ_h − τ_lc⟩
    S = dec.star1_diagonal(m, star)
    ie = ~m.is_boundary_edge
    d = hg.torsion - lc.torsion
    assert abs(b - a - np.sum(d[ie] ** 2 / S[ie])) < 1e-9 * b


# --------------------------------------------------------------------------- solver reuse
def test_factorisation_reused_across_singularities_n_and_reference(quiet):
    m = make("genus2")
    s = trivial_solver(m, n=1)
    assert trivial_solver(m, n=1) is s
    r1 = s.solve(poincare_hopf_singularities(m, n=1))
    sysm = s.system()
    r2 = s.solve(poincare_hopf_singularities(m, n=1, seed_vertex=17))
    trivial_connection(m, None, poincare_hopf_singularities(m, n=4), n=4, reference="hinge")
    keys = [k for k in dec.mesh_cache(m) if isinstance(k, tuple) and k[0] == "trivial_system"]
    assert len(keys) == 1 and s.system() is sysm and sysm.n_factorizations == 1
    assert not np.allclose(r1.alpha, r2.alpha)


def test_amg_path_matches_cholesky(quiet):
    V, F = meshgen.jittered_icosphere(5, jitter=0.2, seed=4)
    m = torsion.Mesh(V, F)
    sing = poincare_hopf_singularities(m, n=4)
    ra = TrivialConnectionSolver(m, n=4, method="amg").solve(sing)
    rc = TrivialConnectionSolver(m, n=4, method="cholesky").solve(sing)
    assert ra.method == "amg" and rc.method == "cholesky" and ra.iterations > 0
    assert max(ra.residuals().values()) < 1e-9
    np.testing.assert_allclose(ra.alpha, rc.alpha, atol=1e-8)


def test_several_components_solved_per_component(quiet):
    V1, F1 = meshgen.icosphere(2)
    V2, F2 = meshgen.torus(24, 12)
    V = np.vstack([V1, V2 + [4.0, 0, 0]])
    F = np.vstack([F1, F2 + len(V1)])
    m = torsion.Mesh(V, F)
    sing = {0: 1, 5: 1}                          # sphere χ = 2; torus χ = 0 untouched
    res = trivial_connection(m, None, sing, n=1, full_output=True)
    check_constraints(m, res)
    th = fields.parallel_field_angles(m, None, res.alpha, seed_face=len(F1) + 3, angle=0.2)
    assert fields.field_indices(m, None, th) == sing
    with pytest.raises(InputError, match="component 0.*χ = 2"):
        trivial_connection(m, None, {0: 1}, n=1)
    with pytest.raises(InputError, match="component 1.*χ = 0"):
        trivial_connection(m, None, {0: 1, 5: 1, len(V1) + 3: 1}, n=1)


# ------------------------------------------------------------------------------ input errors
@pytest.mark.parametrize("kwargs,match", [
    (dict(singularities={0: 1, 1: 1, 2: 1}), r"sum to 3 .*χ = 2"),
    (dict(singularities={0: 3}, n=4), r"sum to 3/4 = 0\.75 .*χ = 2"),
    (dict(singularities={0: 2}, n=0), "n must be ≥ 1"),
    (dict(singularities={0: 2}, n=-2), "n must be ≥ 1"),
    (dict(singularities={0: 2}, n=2.5), "n must be an integer"),
    (dict(singularities={0: 2}, n="four"), "n must be an integer"),
    (dict(singularities={0: 2}, n=True), "n must be an integer"),
    (dict(singularities={0: 1.5, 1: 0.5}), "must be an integer k"),
    (dict(singularities={10 ** 6: 2}), "out of range"),
    (dict(singularities={-1: 2}), "out of range"),
    (dict(singularities={"a": 2}), "vertex must be an integer"),
    (dict(singularities=[(0, 1), (0, 1)]), "given twice"),
    (dict(singularities=[1, 2]), "pairs"),
    (dict(singularities={0: 2}, reference="crane"), "unknown reference"),
    (dict(singularities={0: 2}, star="voronoi"), "unknown Hodge star"),
    (dict(singularities={0: 2}, method="lu"), "unknown solver method"),
    (dict(singularities={0: 2}, torsion_potential=np.zeros(5)), "one value per face"),
    (dict(singularities={0: 2}, boundary_holonomy={0: 1}), "no boundary"),
    (dict(singularities={0: 2}, generator_holonomy=[0.0]), "this mesh has 0"),
])
def test_input_errors(kwargs, match):
    m = make("sphere")
    with pytest.raises(InputError, match=match) as ei:
        trivial_connection(m, None, **kwargs)
    assert "\n" not in str(ei.value)


def test_input_errors_topology(quiet):
    d = make("quadratic")
    bv = int(np.flatnonzero(d.is_boundary_vertex)[0])
    with pytest.raises(InputError, match=f"vertex {bv} lies on boundary loop 0"):
        trivial_connection(d, None, {bv: 1})
    with pytest.raises(InputError, match="boundary loop 3 is out of range"):
        trivial_connection(d, None, {}, boundary_holonomy={3: 1})
    with pytest.raises(InputError, match="integer"):
        trivial_connection(d, None, {}, boundary_holonomy={0: 0.5})
    t = make("torus")
    with pytest.raises(InputError, match="one angle per handle generator loop.*2"):
        trivial_connection(t, None, {}, generator_holonomy=[0.0])
    with pytest.raises(InputError, match="harmonic needs 2 coefficients"):
        trivial_connection(t, None, {}, harmonic=[1.0])
    with pytest.raises(InputError, match="Poincaré–Hopf.*sum to 1 .*χ = 0"):
        trivial_connection(t, None, {0: 1})


def test_poincare_hopf_singularities_sum_to_chi(quiet):
    for name in ["sphere", "genus2", "torus"]:
        m = make(name)
        for n in (1, 4):
            s = poincare_hopf_singularities(m, n=n)
            assert sum(s.values()) == n * m.euler_characteristic
            assert len(s) == abs(n * m.euler_characteristic)


# ------------------------------------------------------------------------------ Fig. 6
def test_fig6_errors_decrease_with_refinement():
    from torsion.apps import fig6

    rows = fig6.convergence(levels=(2, 3, 4, 5), variants=(("cotan", "dual"), ("cotan", "barycenter")))
    for variant in ("dual", "barycenter"):
        rs = [r for r in rows if r["variant"].endswith("circumcentres" if variant == "dual" else "barycentres")]
        assert len(rs) == 4
        for key in ("levi_civita", "hinge", "levi_civita+f", "hinge+f", "conn_levi_civita", "conn_hinge"):
            e = [r[key] for r in rs]
            assert all(b < a for a, b in zip(e, e[1:])), (variant, key, e)
        # the torsion potential is captured almost exactly: same error with and without it
        for r in rs:
            assert abs(r["levi_civita+f"] - r["levi_civita"]) < 0.2 * r["levi_civita"]
    # sampled at the cotan star's dual vertices the fields converge at second order
    rs = [r for r in rows if r["variant"].endswith("circumcentres")]
    assert fig6._rate(rs[-2], rs[-1], "levi_civita") > 1.7


def test_fig6_on_the_intrinsic_delaunay_triangulation():
    """Issue 18: on jittered spheres the trivial connection solved on the intrinsic Delaunay
    triangulation, compared at the intrinsic circumcentres, converges at second order (as the
    input's at its circumcentres); the drop-in field on the input faces, compared at their
    barycentres, at first order at best (it is read at a point O(h) from where it sits)."""
    from torsion.apps import fig6

    V = fig6.Variant
    variants = (V("cotan", "dual"), V("cotan", "dual", "barycentric", "intrinsic"),
                V("cotan", "barycenter", "circumcentric", "intrinsic"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        rows = fig6.convergence(levels=(3, 4, 5), variants=variants, jitter=0.3)
    by = {v: [r for r in rows if r["variant"] == fig6.variant_name(*v)] for v in variants}
    at_dual, drop_in = by[variants[1]], by[variants[2]]
    assert all(r["flips"] > 0 for r in at_dual)
    assert fig6.least_squares_order(at_dual, "levi_civita") > 1.5
    assert fig6.least_squares_order(at_dual, "levi_civita+f") > 1.5
    assert fig6.least_squares_order(at_dual, "conn_levi_civita") > 1.5
    assert at_dual[-1]["levi_civita"] < 1.2 * by[variants[0]][-1]["levi_civita"]
    assert 0.5 < fig6.least_squares_order(drop_in, "levi_civita") < 1.5
    assert at_dual[-1]["levi_civita"] < 0.05 * drop_in[-1]["levi_civita"]


# ------------------------------------------------------------------------------ shared meshes
@pytest.mark.shared
@pytest.mark.parametrize("name", sorted(CLEAN_SHARED))
def test_clean_shared_meshes(name):
    chi, genus, loops = CLEAN_SHARED[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        m = torsion.load_mesh(shared_mesh_path(name))
    for n in (1, 4):
        sing = poincare_hopf_singularities(m, n=n)
        if not m.is_closed:                      # boundary free: put a ± pair inside anyway
            sing = sing_for(m, n)
        res = trivial_connection(m, None, sing, n=n, full_output=True)
        assert max(res.residuals().values()) < 1e-9, res.residuals()
        check_constraints(m, res)
        assert fields.connection_indices(m, None, res.alpha, n=n) == {v: k for v, k in sing.items() if k}
        th = fields.parallel_field_angles(m, None, res.alpha, n=n)
        L_, R_ = m.edge_faces.T
        ie = R_ >= 0
        assert np.abs(wrap_n(th[L_[ie]] - th[R_[ie]] - res.alpha[ie], n)).max() < 1e-8
    if loops:                                    # prescribe every loop: Poincaré–Hopf closes up
        bh = {l: 0 for l in range(loops)}
        bh[0] = chi - sum(sing_for(m, 1).values())
        res = trivial_connection(m, None, sing_for(m, 1), boundary_holonomy=bh, full_output=True)
        assert max(res.residuals().values()) < 1e-9


# ------------------------------------------------------------------------------ apps
def test_fig3_app_numbers(tmp_path):
    from torsion.apps import fig3

    res = fig3.run(mesh_path=str(make_path("torus.obj")), out=tmp_path, pictures=False)
    for name, s in res["stats"].items():
        assert s["residual_vertex"] < 1e-9 and s["residual_generator"] < 1e-9
        assert s["indices_from_connection_ok"]
        if "rotation_error" in s:
            assert s["rotation_error"] < 1e-9
    z = np.load(tmp_path / "fig3.npz")
    assert z["field_minimal"].shape == (len(z["F"]), 3) and "alpha_cross_global" in z


def test_fig3_app_bad_input_is_one_line(tmp_path, capsys):
    from torsion.apps import fig3

    with pytest.raises(SystemExit) as ei:
        fig3.main([str(make_path("icosphere3.obj")), "--out", str(tmp_path), "--singularities", "0:1",
                   "--no-pictures"])
    msg = str(ei.value.code)
    assert msg.startswith("error: ") and "Poincaré–Hopf" in msg and "\n" not in msg
    with pytest.raises(SystemExit):
        fig3.main([str(tmp_path / "missing.obj"), "--out", str(tmp_path)])


def test_fig6_app_writes_table_and_plot(tmp_path):
    from torsion.apps import fig6

    res = fig6.run(out=tmp_path, levels=(1, 2), stars=("cotan",), samples=("dual",))
    assert (tmp_path / "fig6.png").exists() and (tmp_path / "fig6.npz").exists()
    assert "observed order" in res["table"]
    res = fig6.run(out=tmp_path, levels=(1, 2), stars=("cotan",), duals=("barycentric", "circumcentric"),
                   intrinsic=True, pictures=True, progress=False)
    assert (tmp_path / "fig6_intrinsic.png").exists() and "least-squares order" in res["table"]
    assert {r["triangulation"] for r in res["rows"]} == {"input", "intrinsic"}
    assert len(res["connection_rows"]) == 2 * 2 * 2          # levels × triangulations × duals
    with pytest.raises(InputError, match="sphere"):
        fig6.run(mesh_path=str(make_path("torus.obj")), out=tmp_path, levels=(1,), stars=("cotan",))


def make_path(name):
    from conftest import DATA

    return DATA / name


@pytest.mark.parametrize("level", [6, pytest.param(8, marks=pytest.mark.slow)])
def test_gauss_bonnet_rounding_is_spread_not_grounded(level):
    """The vertex rows of a closed mesh sum to zero exactly, but Σ g rounds over nV terms; with
    one vertex grounded that whole defect landed on it (82k faces: 9.9e-12 rad, 1.3M: 1.6e-10 >
    tol, SolverError).  Spread evenly, every vertex is off by ~δ/nV."""
    V, F = meshgen.icosphere(level)
    m = torsion.Mesh(V, F)
    sing = poincare_hopf_singularities(m, n=4)
    tc = TrivialConnectionSolver(m, n=4).solve(sing)
    assert tc.residuals()["vertex"] <= 1e-12


@pytest.mark.parametrize("name, loops", [("genus2", ()), ("annulus", ()), ("annulus", (0,)), ("quadratic", (0,))])
def test_poisson_system_assembled_from_edges_matches_the_operator_product(name, loops):
    """The constraint system's Poisson matrix (lower triangle assembled from the edges, in CSC
    order when the unknowns number the vertices in order, else through COO) and its d0R
    products against Rᵀ d0ᵀ ⋆1 d0 R formed with scipy from dec.d0."""
    from torsion.trivial_system import ConstraintSystem

    m = make(name)
    sysm = ConstraintSystem(m, "cotan", loops, "cholesky")
    D0R = (dec.d0(m) @ sysm.R).tocsr()
    A = (D0R.T @ sp.diags(sysm.S) @ D0R).toarray()
    scale = np.abs(A).max()
    assert np.abs(sysm.A.toarray() - A).max() <= 1e-13 * scale
    assert np.abs((sysm.D0R - D0R).toarray()).max() == 0
    rng = np.random.default_rng(1)
    z, x = rng.standard_normal(sysm.nz), rng.standard_normal(m.nE)
    assert np.allclose(sysm.d0r(z), D0R @ z, rtol=0, atol=1e-14)
    assert np.allclose(sysm.d0r_t(x), D0R.T @ x, rtol=0, atol=1e-12)
    if sysm.n_extra:
        SG = (sp.diags(sysm.S) @ sysm.gamma)
        assert np.allclose(sysm.B, (D0R.T @ SG).toarray(), rtol=0, atol=1e-13 * scale)


def test_closest_lattice_point_against_brute_force():
    """LLL + enumeration finds the closest integer point (no box point is closer), also for a
    skewed basis where rounding the coordinates is far off; an indefinite Schur complement
    falls back to rounding each loop."""
    import itertools

    from torsion.trivial_system import closest_lattice_point, minimal_norm_targets

    rng = np.random.default_rng(1)
    for trial in range(40):
        m = int(rng.integers(1, 5))
        B = rng.standard_normal((m, m)) @ np.diag(rng.uniform(0.2, 3.0, m))
        if trial % 4 == 0 and m > 1:
            B[:, 1] = B[:, 0] * 7 + 0.05 * B[:, 1]          # nearly dependent columns
        y = 3.0 * rng.standard_normal(m)
        k, exact = closest_lattice_point(B, y)
        assert exact and k.dtype.kind == "i"
        c = np.round(np.linalg.solve(B, y))
        best = min(np.linalg.norm(B @ (c + np.array(d)) - y) for d in itertools.product(range(-4, 5), repeat=m))
        assert np.linalg.norm(B @ k - y) <= best + 1e-9
    q = np.pi / 2
    T, how = minimal_norm_targets(np.array([0.3, 2.0]), np.array([[1.0, 0.0], [0.0, -1.0]]), q)
    assert how == "rounded" and np.allclose(T, q * np.round(np.array([0.3, 2.0]) / q))
    T, how = minimal_norm_targets(np.array([0.3, 2.0]), np.eye(2), q, prescribed=[0.7, np.nan])
    assert how == "minimal" and T[0] == 0.7 and T[1] == pytest.approx(q)
