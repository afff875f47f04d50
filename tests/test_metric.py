"""Metric-first geometry: meshes given by edge lengths alone (Mesh.from_lengths), Kahan's
stable angles and areas, Δ-complexes (parallel edges), and agreement with embedded meshes."""
from __future__ import annotations

import warnings

import igl
import numpy as np
import pytest

import torsion
from torsion import MeshError, dec, meshgen, metric
from torsion.connection import unwrapped_holonomy
from torsion.heat import VectorHeatSolver

from conftest import make, shared_mesh_path


def metric_twin(m: torsion.Mesh) -> torsion.Mesh:
    return torsion.Mesh.from_lengths(m.F, m.edge_lengths, name=f"{m.name} (lengths)")


def rel(a, b, floor: float = 1e-300) -> float:
    """max |a − b| relative to max |b| (or to ``floor`` when b is smaller: angles near 0)."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), floor))


# ------------------------------------------------------------------------------ Kahan's formulas
def test_kahan_angles_and_areas_on_needles_and_caps():
    """Against exact values where the law of cosines and Heron lose every digit."""
    for eps in (1e-4, 1e-8, 1e-12):
        # needle: sides 1, 1, ε — the small angle is 2 asin(ε/2), the area ε √(1 − ε²/4) / 2
        L = np.array([[1.0, 1.0, eps]])                     # halfedges 0, 1, 2; corner 2 faces halfedge 0
        th = metric.corner_angles(L)
        assert abs(th[0, 1] - 2 * np.arcsin(eps / 2)) <= 1e-15 * 2 * np.arcsin(eps / 2) * 4
        assert abs(metric.double_areas(L)[0] / 2 - eps * np.sqrt(1 - eps * eps / 4) / 2) <= 4e-16 * eps
    # cap: two unit sides and the base 2 − η (exact in binary): π − apex = 4 asin(√η / 2)
    for k in (20, 30, 50):
        eta = 2.0 ** -k
        L = np.array([[1.0, 2.0 - eta, 1.0]])                   # corner 0 (between halfedges 0, 2) faces 1
        th = metric.corner_angles(L)
        gap = 4 * np.arcsin(np.sqrt(eta) / 2)
        assert abs((np.pi - th[0, 0]) - gap) <= 1e-15 * gap + 4.5e-16     # π − θ only as good as π's rounding
        assert abs(th[0, 1] - gap / 2) <= 1e-15 * gap
    # degenerate: straight angle and zero area, not NaN
    L = np.array([[1.0, 2.0, 1.0]])
    th = metric.corner_angles(L)
    assert np.all(np.isfinite(th)) and abs(th.max() - np.pi) < 1e-12 and metric.double_areas(L)[0] == 0.0


def test_kahan_matches_the_vector_formula_on_meshes():
    for name in ("sphere", "jsphere", "torus", "disk", "quadratic"):
        m = make(name)
        th = metric.corner_angles(m.he_lengths)
        assert rel(th, m.corner_angles) < 1e-14
        assert rel(metric.double_areas(m.he_lengths) / 2, m.face_areas) < 1e-14


def test_mollify_gives_the_margin():
    L = np.array([[1.0, 1.0, 2.0], [1.0, 0.5, 0.5], [3.0, 4.0, 5.0]])     # two flat faces
    L2, delta = metric.mollify(L, mean_length=1.0)
    assert delta > 0 and np.all(metric.triangle_inequality_margin(L2) >= 1e-6 - 8 * np.spacing(5.0))  # ulps of L + δ
    assert np.allclose(L2 - L, delta)
    L3, d3 = metric.mollify(np.array([[3.0, 4.0, 5.0]]))
    assert d3 == 0.0 and np.array_equal(L3, [[3.0, 4.0, 5.0]])


# ------------------------------------------------------------------------------ from_lengths
def test_from_lengths_topology_and_refusals():
    m = make("torus")
    t = metric_twin(m)
    assert not t.has_positions and t.is_metric
    assert (t.nV, t.nE, t.nF, t.euler_characteristic, t.genus) == (m.nV, m.nE, m.nF, 0, 1)
    assert np.array_equal(t.E, m.E) and np.array_equal(t.edge_faces, m.edge_faces)
    with pytest.raises(MeshError) as e:
        t.V
    assert e.value.kind == "no_positions"
    # per-halfedge lengths are accepted when the two sides agree
    assert rel(torsion.Mesh.from_lengths(m.F, m.he_lengths).edge_lengths, m.edge_lengths) == 0
    bad = m.he_lengths.copy()
    bad[0, 0] *= 1.001
    with pytest.raises(MeshError, match="two different lengths"):
        torsion.Mesh.from_lengths(m.F, bad)
    L = m.edge_lengths.copy()
    L[0] = L.sum()
    with pytest.raises(MeshError, match="strict triangle inequality.*mollify") as e:
        torsion.Mesh.from_lengths(m.F, L)
    assert e.value.kind == "degenerate_face"
    with pytest.raises(MeshError, match="zero or negative"):
        torsion.Mesh.from_lengths(m.F, np.where(np.arange(m.nE) == 3, 0.0, m.edge_lengths))
    with pytest.raises(MeshError, match=r"shape \(%d,\)" % m.nE):
        torsion.Mesh.from_lengths(m.F, m.edge_lengths[:-1])
    with pytest.raises(MeshError, match="used by no face"):
        torsion.Mesh.from_lengths(m.F + 1, m.edge_lengths)
    with pytest.raises(MeshError, match="NaN"):
        torsion.Mesh.from_lengths(m.F, np.full(m.nE, np.nan))


@pytest.mark.parametrize("name", ["sphere", "jsphere", "torus", "genus2", "disk", "annulus", "quadratic"])
def test_lengths_only_equals_embedded(name):
    """Every intrinsic quantity and algorithm gives the same result from the lengths alone."""
    m = make(name)
    t = metric_twin(m)
    tol = 1e-12
    for a in ("corner_angles", "face_areas", "he_angles", "angle_sums", "angle_defect", "boundary_turning"):
        assert rel(getattr(t, a), getattr(m, a), floor=np.pi if "angle" in a or "turn" in a else 0) < tol, a
    for dual in dec.DUALS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", torsion.TorsionWarning)
            assert rel(torsion.levi_civita(t, dual=dual), torsion.levi_civita(m, dual=dual), np.pi) < tol, dual
    for star in ("cotan", "barycentric"):
        assert rel(dec.star1_diagonal(t, star), dec.star1_diagonal(m, star)) < tol
    assert rel(torsion.hinge(t), torsion.hinge(m), np.pi) < tol
    tau = torsion.hinge(m) - torsion.levi_civita(m)
    dm, dt = torsion.hodge_decomposition(m, tau), torsion.hodge_decomposition(t, tau)
    for part in ("exact", "coexact", "harmonic"):
        assert np.abs(getattr(dt, part) - getattr(dm, part)).max() < 1e-11 * np.abs(tau).max(), part
    sing = torsion.poincare_hopf_singularities(m, n=4) if m.is_closed else {}
    am = torsion.trivial_connection(m, None, sing, n=4)
    at = torsion.trivial_connection(t, None, sing, n=4)
    assert rel(at, am, np.pi) < 1e-10
    for on in ("faces", "vertices"):      # the same frames (reference halfedges): the same matrices
        Lm, Mm = torsion.connection_laplacian(m, n=2, on=on)
        Lt, Mt = torsion.connection_laplacian(t, n=2, on=on)
        assert abs(Lm - Lt).max() <= tol * abs(Lm).max()
        assert np.abs(Mm.diagonal() - Mt.diagonal()).max() <= tol * Mm.diagonal().max()
    if name in ("sphere", "torus"):
        # symmetric meshes: far from vertex 0 the vector heat kernel is ~1e-25 of its peak and its
        # direction (and the cut locus) is decided by round-off — a 1e-16 change of the operator
        # moves it by 1e-4..0.4; compared on the jittered and asymmetric meshes instead
        return
    Sm, St = VectorHeatSolver(m), VectorHeatSolver(t)
    for strategy in ("vector_heat", "hybrid", "affine_local"):
        assert rel(St.log_map(0, strategy=strategy), Sm.log_map(0, strategy=strategy)) < 1e-12, strategy
    assert rel(St.geodesic_distance([0]), Sm.geodesic_distance([0])) < 1e-12


@pytest.mark.shared
@pytest.mark.parametrize("name", ["spot.obj", "eight.off", "fertility.off", "camelhead.off", "chassis-upright.off"])
def test_lengths_only_equals_embedded_on_shared_meshes(name):
    m = torsion.load_mesh(shared_mesh_path(name))
    t = metric_twin(m)
    # Kahan's angles from the rounded lengths differ from the positions' by the angles' own
    # conditioning: up to ~4e-12 relative at the 0.01° caps of chassis-upright, 1e-13 normwise
    assert rel(t.corner_angles, m.corner_angles) < 1e-12
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        assert rel(torsion.levi_civita(t), torsion.levi_civita(m), np.pi) < 1e-12
        # the circumcentric dual's areas are cotangents, as ill-conditioned as the caps' angles:
        # measured 4.4e-12 on camelhead (0.55° caps, 4,881 negative dual areas), ≤ 3e-13 elsewhere
        assert rel(torsion.levi_civita(t, dual="circumcentric"), torsion.levi_civita(m, dual="circumcentric"),
                   np.pi) < 1e-11
    assert rel(torsion.hinge(t), torsion.hinge(m), np.pi) < 1e-12
    # on the input triangulation (intrinsic=False) the operators see the 1e-13 differences of the
    # angles above; the defaults (intrinsic Delaunay) are test_lengths_only_equals_embedded_by_default
    Sm, St = VectorHeatSolver(m, intrinsic=False), VectorHeatSolver(t, intrinsic=False)
    uv_m, uv_t = Sm.log_map(0, strategy="hybrid"), St.log_map(0, strategy="hybrid")
    # distances everywhere; the polar angle jumps across the cut locus, where the two differ at
    # a vertex or two (bumpy-cube: 3e-9 at its farthest vertex, ≤ 2e-13 at every other); the
    # slivers of chassis-upright (0.01°) amplify the 1.5e-13 angle differences to ~4e-12
    assert rel(np.linalg.norm(uv_t, axis=1), np.linalg.norm(uv_m, axis=1)) < 1e-11
    err = np.linalg.norm(uv_t - uv_m, axis=1) / np.linalg.norm(uv_m, axis=1).max()
    assert np.quantile(err, 0.999) < (1e-11 if name == "chassis-upright.off" else 1e-12)
    # the default (spread blend) amplifies the same input differences twice: its weight λ reads
    # the variance q/w − |p/w|² of the affine developments, a difference of nearly equal numbers
    # (relative condition 1/ς²: 1.8e-11 in the distance on chassis-upright), and its upwind
    # angle picks a corner per vertex and sweeps in the order of d, decisions that a 1e-13 change
    # can flip at near-ties (measured: 0.999-quantile 1.6e-11 on camelhead, max 5e-10)
    dm, dt = (np.linalg.norm(S.log_map(0), axis=1) for S in (Sm, St))
    assert rel(dt, dm) < 1e-10
    err = np.linalg.norm(St.log_map(0) - Sm.log_map(0), axis=1) / dm.max()
    assert np.quantile(err, 0.999) < 1e-10 and np.median(err) < 1e-12


@pytest.mark.shared
@pytest.mark.parametrize("name", ["spot.obj", "camelhead.off", "chassis-upright.off", "airplane.obj"])
def test_lengths_only_equals_embedded_by_default(name):
    """Issue 18's "lengths-only and embedded give the same results to ≤ 1e-12" for the defaults:
    the intrinsic Delaunay triangulation is built from the edge lengths alone (flips, signposts,
    boundary refinement on airplane), so the embedding's more accurate vector angles never reach
    an operator, and the input tangent bases are the lengths' too.  Measured: equal bit for bit
    (the 1e-12 is the issue's bound, not a measured scatter); the 1e-10 of the previous test is
    the input triangulation's conditioning, which the default never sees."""
    m = torsion.load_mesh(shared_mesh_path(name))
    t = metric_twin(m)
    Sm, St = VectorHeatSolver(m), VectorHeatSolver(t)
    assert Sm.intrinsic is not None and St.intrinsic is not None        # the defaults are intrinsic
    for strategy in ("spread_blend", "vector_heat", "hybrid", "affine_local"):
        assert rel(St.log_map(0, strategy=strategy), Sm.log_map(0, strategy=strategy)) <= 1e-12, strategy
    assert rel(St.geodesic_distance([0]), Sm.geodesic_distance([0])) <= 1e-12
    assert rel(St.transport([0], [1.0 + 0.5j]), Sm.transport([0], [1.0 + 0.5j])) <= 1e-12
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        for dual in dec.DUALS:
            at, am = (torsion.levi_civita(x, dual=dual, intrinsic=True) for x in (t, m))
            assert at.triangulation.mesh.nF == am.triangulation.mesh.nF
            assert rel(at.form, am.form, np.pi) <= 1e-12, dual


def test_a_discrete_conformal_scaling_changes_the_curvature_by_the_laplacian():
    """ℓ'_ij = e^{(u_i+u_j)/2} ℓ_ij (the paper's "alternative metrics"): a metric with no
    embedding.  Gauss–Bonnet holds for its α^LC, its trivial connections meet their
    constraints, and for small u the angle defects change by (L u)_i to first order."""
    m = make("genus2")
    u = 0.3 * np.sin(3 * m.V[:, 0]) * np.cos(2 * m.V[:, 1])
    i, j = m.E.T
    t = torsion.Mesh.from_lengths(m.F, np.exp(0.5 * (u[i] + u[j])) * m.edge_lengths)
    lc = torsion.Connection.levi_civita(t)
    assert abs(lc.curvature().sum() - 2 * np.pi * t.euler_characteristic) < 1e-9
    sing = torsion.poincare_hopf_singularities(t, n=4)
    alpha = torsion.trivial_connection(t, None, sing, n=4)
    assert torsion.connection_indices(t, None, alpha, n=4) == sing
    # first-order change of the angle defects: dK_i = +(L u)_i with L = d0ᵀ⋆1d0 the cotan
    # Laplacian (⋆1 = ½(cot θ_k + cot θ_l), positive semi-definite): the discrete conformal
    # curvature equation (scaling up the edges at i closes its corners: Θ_i falls, K_i rises)
    Lu = dec.laplacian(m) @ u
    for s in (1e-3, 1e-4):
        ts = torsion.Mesh.from_lengths(m.F, np.exp(0.5 * s * (u[i] + u[j])) * m.edge_lengths)
        dK = (ts.angle_defect - m.angle_defect) / s
        assert rel(dK, Lu) < 20 * s


# ------------------------------------------------------------------------------ Δ-complexes
def _subdivided_tetrahedron(levels=2):
    V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    for _ in range(levels):
        V, F = igl.upsample(V, F)
    return np.asarray(V), np.asarray(F, np.int64)


def intrinsic_flip(F, edges, L, e):
    """Flip interior edge e of the Δ-complex (F, edges, per-edge lengths L): the two faces
    (i, j, k) ∋ i→j and (j, i, l) ∋ j→i become (k, i, l) and (l, j, k); the new edge k–l keeps
    the id e and has the length of the segment between the two apexes laid out in the plane."""
    F, edges, L = F.copy(), edges.copy(), L.copy()
    (fL, cL), (fR, cR) = np.argwhere(edges == e)
    i, j, k = F[fL, cL], F[fL, (cL + 1) % 3], F[fL, (cL + 2) % 3]
    assert F[fR, cR] == j and F[fR, (cR + 1) % 3] == i
    l = F[fR, (cR + 2) % 3]
    e_jk, e_ki = edges[fL, (cL + 1) % 3], edges[fL, (cL + 2) % 3]
    e_il, e_lj = edges[fR, (cR + 1) % 3], edges[fR, (cR + 2) % 3]

    def apex(a, b, c):        # point at distances a from (0,0), b from (d,0), above the axis
        x = (a * a - b * b + c * c) / (2 * c)
        return np.array([x, np.sqrt(a * a - x * x)])
    d = L[e]
    pk = apex(L[e_ki], L[e_jk], d)
    pl = apex(L[e_il], L[e_lj], d) * [1, -1]
    L[e] = np.linalg.norm(pk - pl)
    F[fL], edges[fL] = (k, i, l), (e_ki, e_il, e)
    F[fR], edges[fR] = (l, j, k), (e_lj, e_jk, e)
    return F, edges, L


def delta_complex():
    """A subdivided regular tetrahedron with one edge at a corner (Θ = π) flipped: the corner's
    two other neighbours are then joined by two edges."""
    V, F = _subdivided_tetrahedron()
    m = torsion.Mesh(V, F)
    corner = 0
    e = int(np.flatnonzero((m.E == corner).any(axis=1))[0])
    F2, E2, L2 = intrinsic_flip(m.F, m.he_edge.reshape(-1, 3), m.edge_lengths, e)
    return m, torsion.Mesh.from_lengths(F2, L2, edges=E2, name="Δ-complex")


def test_delta_complex_with_parallel_edges():
    m, d = delta_complex()
    i, j = d.E.T
    key = np.minimum(i, j) * d.nV + np.maximum(i, j)
    assert len(np.unique(key)) == d.nE - 1, "one pair of parallel edges"
    assert d.euler_characteristic == 2 and d.n_components == 1 and d.is_closed
    assert rel(d.angle_sums, m.angle_sums) < 1e-13                     # a flip keeps every Θ_i
    assert abs(d.face_areas.sum() - m.face_areas.sum()) < 1e-13 * m.face_areas.sum()
    for dual in dec.DUALS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", torsion.TorsionWarning)
            lc = torsion.Connection.levi_civita(d, dual)
        assert abs(lc.curvature().sum() - 4 * np.pi) < 1e-10
        hol = unwrapped_holonomy(d, lc.alpha - torsion.hinge(d))
        # Eq. 10 moves curvature, never creates it: Σ_i hol_i(α^LC − η) = 0
        assert abs(hol.sum()) < 1e-11
    # the cotan Laplacian: symmetric, rows summing to 0, constant kernel only
    Lc = dec.laplacian(d).toarray()
    assert np.allclose(Lc, Lc.T) and np.abs(Lc.sum(1)).max() < 1e-12
    ev = np.linalg.eigvalsh(Lc)
    assert abs(ev[0]) < 1e-10 and ev[1] > 1e-6
    # a trivial connection: its holonomies are the prescribed ones
    sing = {0: 2, 1: 2, 2: 2, 3: 2}            # the tetrahedron's corners, index 1/2 each (n = 4): Σ = 2 = χ
    alpha = torsion.trivial_connection(d, None, sing, n=4)
    assert torsion.connection_indices(d, None, alpha, n=4) == sing
    parts = torsion.hodge_decomposition(d, alpha - torsion.levi_civita(d))
    assert rel(parts.exact + parts.coexact + parts.harmonic, alpha - torsion.levi_civita(d)) < 1e-10
    # the heat toolbox on the vertex graph with a doubled slot
    S = VectorHeatSolver(d)
    uv = S.log_map(0, strategy="vector_heat")
    dist = S.geodesic_distance([0])
    assert np.all(np.isfinite(uv)) and np.all(np.isfinite(dist)) and dist[0] == 0
    for on in ("faces", "vertices"):
        L, M = torsion.connection_laplacian(d, n=1, on=on)
        A = L.toarray()
        assert np.allclose(A, A.conj().T) and np.linalg.eigvalsh(A).min() > -1e-10


def test_delta_complex_refusals():
    m, d = delta_complex()
    F, E = d.F.copy(), d.he_edge.reshape(-1, 3).copy()
    E2 = E.copy()
    E2[0, 0] = E[1, 0]                        # one edge id on three halfedges
    with pytest.raises(MeshError, match="non-manifold edge|inconsistently"):
        torsion.Mesh.from_lengths(F, d.edge_lengths, edges=E2)
    with pytest.raises(MeshError, match="edges must be"):
        torsion.Mesh.from_lengths(F, d.edge_lengths, edges=E[:, :2])
    with pytest.raises(MeshError, match="self-loop"):
        F3 = F.copy()
        F3[0, 1] = F3[0, 0]
        torsion.Mesh.from_lengths(F3, d.edge_lengths, edges=E)
    with pytest.raises(MeshError, match="repeats a vertex.*edges="):
        F3 = F.copy()
        F3[0, 1] = F3[0, 0]
        torsion.Mesh.from_lengths(F3, d.he_lengths)


def test_embedded_mesh_with_a_zero_area_face_runs_intrinsic_algorithms():
    """The issue's construction: one vertex moved onto the midpoint of the opposite edge of one
    of its faces.  The mesh is kept (mollified), and connections, trivial connections, the heat
    toolbox and fields give finite, checked results."""
    V, F = meshgen.jittered_icosphere(3, jitter=0.2, seed=3)
    V = V.copy()
    f = 10
    V[F[f, 0]] = 0.5 * (V[F[f, 1]] + V[F[f, 2]])
    with pytest.warns(torsion.TorsionWarning, match="mollified"):
        m = torsion.Mesh(V, F)
    assert m.degenerate_faces.tolist() == [f]
    lc = torsion.Connection.levi_civita(m)
    assert abs(lc.curvature().sum() - 4 * np.pi) < 1e-9
    sing = torsion.poincare_hopf_singularities(m, n=4)
    alpha = torsion.trivial_connection(m, None, sing, n=4)
    assert torsion.connection_indices(m, None, alpha, n=4) == sing
    X = torsion.parallel_field(m, None, alpha, n=4)
    assert np.all(np.isfinite(X))
    uv = VectorHeatSolver(m).log_map(int(F[f, 0]))
    assert np.all(np.isfinite(uv))


def test_a_face_collapsed_to_a_point_has_finite_frames():
    """Fuzz seeds 485 and 1894: three coincident vertices (a face and its neighbours of zero
    area in 3-D).  The metric is mollified; normals, face frames and vertex tangent bases fall
    back to neighbouring directions and stay finite and orthonormal; vertex and face fields run."""
    V, F = meshgen.jittered_icosphere(2, jitter=0.2, seed=5)
    V = V.copy()
    f = 7
    V[F[f]] = V[F[f]].mean(axis=0)
    with pytest.warns(torsion.TorsionWarning, match="mollified"):
        m = torsion.Mesh(V, F)
    n = m.face_normals
    e1, e2 = m.frames
    X, Y, N = torsion.vertex_tangent_basis(m)
    for a in (n, e1, e2, X, Y, N):
        assert np.all(np.isfinite(a)) and np.allclose(np.linalg.norm(a, axis=1), 1)
    assert np.allclose((X * Y).sum(1), 0) and np.allclose((X * N).sum(1), 0)
    for on in ("faces", "vertices"):
        res = torsion.optimal_field(m, None, n=4, on=on)
        assert np.all(np.isfinite(res.vectors))
    sing = torsion.poincare_hopf_singularities(m, n=1)
    alpha = torsion.trivial_connection(m, None, sing, n=1)
    assert np.all(np.isfinite(torsion.parallel_field(m, None, alpha, n=1)))


def test_principal_curvatures_on_a_collapsed_face():
    """Fuzz seeds 42, 88, 114, 141 (parametrize): a face collapsed to a point made the shape
    operator's normal equations singular (a bare LinAlgError).  It now gives no curvature there
    and finite directions everywhere."""
    V, F = meshgen.jittered_icosphere(2, jitter=0.2, seed=5)
    V = V.copy()
    V[F[7]] = V[F[7]].mean(axis=0)
    with pytest.warns(torsion.TorsionWarning, match="mollified"):
        m = torsion.Mesh(V, F)
    for on in ("faces", "vertices"):
        pc = torsion.principal_curvatures(m, on=on)
        assert np.all(np.isfinite(pc.k1)) and np.all(np.isfinite(pc.k2)) and np.all(np.isfinite(pc.d1))
    assert np.all(np.isfinite(torsion.optimal_field(m, n=4, align="curvature").u))


def test_components_of_a_metric_mesh_with_unsorted_edges():
    """The vertex-graph component labelling assumed edges sorted by their lower vertex (true of
    Mesh(V, F), not of an intrinsic triangulation's Δ-complex): on the repaired ogre (45
    components) the iDT's mesh had 1 component, and the heat solver's reach check and Poisson
    grounding saw one surface (log maps refused as underflowing at the 36,166 vertices of the
    other components)."""
    from torsion import meshgen
    V, F = meshgen.icosphere(2)
    V2, F2 = np.vstack([V, V + 3.0, V - 3.0]), np.vstack([F, F + len(V), F + 2 * len(V)])
    m = torsion.Mesh(V2, F2)
    perm = np.random.default_rng(0).permutation(m.nE)             # edge e of m is edge perm[e]
    lengths = np.empty(m.nE)
    lengths[perm] = m.edge_lengths
    mm = torsion.Mesh.from_lengths(m.F, lengths, edges=perm[m.he_edge.reshape(-1, 3)])
    assert mm.n_components == 3
    np.testing.assert_array_equal(mm.vertex_components, m.vertex_components)
    T = torsion.intrinsic.triangulation_of(m)
    np.testing.assert_array_equal(T.mesh.vertex_components, m.vertex_components)


def test_triangle_inequality_margin_is_the_row_formula_bit_for_bit():
    """The per-column margin (ℓ0 + ℓ1) + ℓ2 − 2 max gives the bits of L.sum(axis=1) − 2 L.max(axis=1)
    (the δ of the mollification depends on them), for C- and Fortran-ordered lengths of very
    different magnitudes, and a face on the edge of validity has margin exactly 0."""
    rng = np.random.default_rng(5)
    L = rng.random((5000, 3)) * rng.choice([1.0, 1e-8, 1e8], (5000, 3))
    want = L.sum(axis=1) - 2.0 * L.max(axis=1)
    for X in (L, np.asfortranarray(L)):
        assert np.array_equal(metric.triangle_inequality_margin(X), want)
    assert metric.triangle_inequality_margin(np.array([[1.0, 2.0, 3.0]]))[0] == 0.0


def test_double_areas_sort_each_face_exactly():
    """Kahan's Heron takes the lengths sorted per face: the per-column selections give the bits
    of the formula on np.sort's rows, in any order of the three lengths (and 0 for a needle)."""
    rng = np.random.default_rng(6)
    L = 1.0 + rng.random((3000, 3))
    L[:10] = [1.0, 1.0, 2.0]                                        # degenerate: area 0
    S = np.sort(L, axis=1)
    c, b, a = S[:, 0], S[:, 1], S[:, 2]
    want = 0.5 * np.sqrt(np.maximum((a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c)), 0.0))
    for perm in ([0, 1, 2], [2, 0, 1], [1, 2, 0], [2, 1, 0]):
        assert np.array_equal(metric.double_areas(L[:, perm]), want)
    assert np.all(metric.double_areas(L[:10]) == 0.0)
