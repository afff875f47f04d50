"""Vector heat method (Sharp et al. 2019) with torsion (Sec. 4.2, Fig. 1): log map and transport.

Peer: potpourri3d's ``compute_log_map(v, strategy="VectorHeat")`` built with
``use_intrinsic_delaunay=False`` (same mesh, same heat time).  Identities: the twist of the log
map by a torsion potential u is exactly −(u(x) − u(source)) (gauge equivalence); transport on a
flat disk is the identity; the iterative and direct solvers agree in the far field; the
transport on the unit sphere approximates great-circle transport.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import torsion
from torsion import heat
from torsion import laplacian as lap
from torsion import meshgen

from conftest import DATA, shared_mesh_path

pp3d = pytest.importorskip("potpourri3d")


def _load(name):
    if name.startswith("shared:"):
        p = shared_mesh_path(name.split(":", 1)[1])
    else:
        p = DATA / name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.load_mesh(p)


def _one_ring(mesh, s):
    """Neighbours of vertex s and the polar angles of the edges s→j in s's tangent space."""
    E = mesh.E
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    at_i = np.flatnonzero(E[:, 0] == s)
    at_j = np.flatnonzero(E[:, 1] == s)
    return (np.concatenate([E[at_i, 1], E[at_j, 0]]),
            np.concatenate([th_ij[at_i], th_ji[at_j]]))


def _pp3d_frame_rotation(mesh, solver, s):
    """Angle of potpourri3d's basis X at vertex s in our (rescaled polar angle) tangent
    coordinates of s: pp3d's X runs along an outgoing edge s→j; return that edge's angle."""
    bx, _, bn = solver.get_tangent_frames()
    nbr, ang = _one_ring(mesh, s)
    d = mesh.V[nbr] - mesh.V[s]
    d -= np.outer(d @ bn[s], bn[s])
    cos = (d @ bx[s]) / np.linalg.norm(d, axis=1)
    k = int(np.argmax(cos))
    assert cos[k] > 0.999, "potpourri3d's tangent basis X no longer runs along an edge"
    return ang[k]


def _compare_with_pp3d(mesh, s):
    ours = heat.VectorHeatSolver(mesh).log_map(s, strategy="vector_heat")
    solver = pp3d.MeshVectorHeatSolver(mesh.V, mesh.F, use_intrinsic_delaunay=False)
    ref = solver.compute_log_map(s, strategy="VectorHeat")
    zo = ours[:, 0] + 1j * ours[:, 1]
    # a vector at angle a in our frame has angle a − φ in pp3d's (φ = angle of pp3d's X in ours)
    zo = zo * np.exp(-1j * _pp3d_frame_rotation(mesh, solver, s))
    zp = ref[:, 0] + 1j * ref[:, 1]
    ok = np.abs(zp) > 1e-12
    ok[s] = False
    rel = np.abs(np.abs(zo[ok]) - np.abs(zp[ok])) / np.abs(zp[ok])
    dang = np.abs(np.angle(zo[ok] * np.conj(zp[ok])))
    return np.median(rel), np.degrees(np.median(dang)), ok.mean()


PEER_MESHES = ["jittered_sphere.obj", "torus.obj", "disk.obj", "genus2.obj", "quadratic.obj",
               "shared:spot.obj", "shared:bumpy-cube.obj", "shared:lilium.obj", "shared:eight.off",
               "shared:fertility.off", "shared:airplane.obj", "shared:camelhead.off"]


@pytest.mark.parametrize("name", PEER_MESHES)
def test_log_map_matches_potpourri3d(name):
    mesh = _load(name)
    s = int(np.argmin(np.linalg.norm(mesh.V - mesh.V.mean(0), axis=1)))   # a vertex near the middle
    if mesh.is_boundary_vertex[s]:
        s = int(np.flatnonzero(~mesh.is_boundary_vertex)[0])
    med_rel, med_deg, frac = _compare_with_pp3d(mesh, s)
    assert frac > 0.99
    assert med_rel < 0.01, f"{name}: median relative distance difference {med_rel:.2e}"
    assert med_deg < 1.0, f"{name}: median angle difference {med_deg:.3f}°"


def test_log_map_basics_and_frame():
    mesh = _load("jittered_sphere.obj")
    s = 17
    out = heat.VectorHeatSolver(mesh).log_map(s, return_parts=True, strategy="vector_heat")
    log = out["log"]
    assert log.shape == (mesh.nV, 2) and np.all(np.isfinite(log))
    np.testing.assert_allclose(log[s], 0.0)
    np.testing.assert_allclose(np.linalg.norm(log, axis=1), out["distance"], rtol=1e-12, atol=1e-14)
    # the one-ring neighbours appear near their edge directions, at about their edge lengths
    nbr, ang = _one_ring(mesh, s)
    z = log[nbr, 0] + 1j * log[nbr, 1]
    assert np.max(np.abs(np.angle(z * np.exp(-1j * ang)))) < np.radians(10)
    # (their distances are too short: the vector heat method's distance is poor within the
    # first ring, where R_s = 0 — potpourri3d's are the same)
    ell = np.linalg.norm(mesh.V[nbr] - mesh.V[s], axis=1)
    assert np.all((np.abs(z) > 0.3 * ell) & (np.abs(z) < 1.2 * ell))


def test_log_map_distance_converges_on_the_sphere():
    errs = []
    for level in (3, 5):
        V, F = meshgen.jittered_icosphere(level, jitter=0.25, seed=0)
        mesh = torsion.Mesh(V, F)
        d = heat.VectorHeatSolver(mesh).distance(0)
        exact = np.arccos(np.clip(V @ V[0], -1, 1))                 # great-circle distance
        far = exact > 0.3
        errs.append(np.median(np.abs(d[far] - exact[far]) / exact[far]))
    assert errs[1] < 0.02 and errs[1] < 0.4 * errs[0], errs


def test_twisted_log_map_rotates_by_minus_torsion_potential():
    mesh = _load("jittered_sphere.obj")
    s = 3
    u = 2.0 * mesh.V[:, 2] + np.sin(3 * mesh.V[:, 0])            # a smooth torsion potential
    plain = heat.VectorHeatSolver(mesh).log_map(s, return_parts=True, strategy="vector_heat")
    twisted = heat.VectorHeatSolver(mesh, torsion_potential=u).log_map(s, return_parts=True, strategy="vector_heat")
    ok = np.arange(mesh.nV) != s
    np.testing.assert_allclose(twisted["distance"], plain["distance"], rtol=1e-9, atol=1e-12)
    z0 = plain["log"][:, 0] + 1j * plain["log"][:, 1]
    z1 = twisted["log"][:, 0] + 1j * twisted["log"][:, 1]
    twist = np.angle(z1[ok] * np.conj(z0[ok]))
    expected = -(u[ok] - u[s])
    err = np.abs(np.angle(np.exp(1j * (twist - expected))))
    assert np.median(err) < 1e-4 and np.max(err) < 1e-2
    # the same torsion given as the 1-form β = d0 u: its own (twisted) operator is factored
    # and solved, the potential is a gauge change of the untwisted solve — both exact here
    beta = torsion.d0(mesh) @ u
    S2 = heat.VectorHeatSolver(mesh, torsion=beta)
    assert S2.strategy == "direct" and True in S2._A
    tw2 = S2.log_map(s, strategy="vector_heat")
    np.testing.assert_allclose(tw2, twisted["log"], atol=1e-9)
    # ... and by the iterative strategies, which iterate on the twisted operator
    for k in ("cg", "gauge"):
        tw3 = heat.VectorHeatSolver(mesh, torsion=beta, solver=k).log_map(s, strategy="vector_heat")
        z3 = tw3[:, 0] + 1j * tw3[:, 1]
        assert np.median(np.abs(np.angle(z3[ok] * np.conj(z1[ok])))) < 1e-4, k
    zero = heat.VectorHeatSolver(mesh, torsion_potential=np.zeros(mesh.nV)).log_map(s, strategy="vector_heat")
    np.testing.assert_allclose(zero, plain["log"], atol=1e-8)
    # the twist is visible: the angle change is not a constant rotation
    assert np.std(expected) > 0.5


def test_functional_api_matches_solver():
    mesh = _load("torus.obj")
    u = mesh.V[:, 0]
    a = torsion.heat.log_map(mesh.V, mesh.F, 5, torsion_potential=u, strategy="vector_heat")
    b = heat.VectorHeatSolver(mesh, torsion_potential=u, solver="direct").log_map(5, strategy="vector_heat")
    np.testing.assert_allclose(a, b, atol=1e-12)                   # small mesh: "auto" = "direct"
    for k in ("gauge", "cg"):
        g = heat.VectorHeatSolver(mesh, torsion_potential=u, solver=k).log_map(5, strategy="vector_heat")
        np.testing.assert_allclose(a, g, atol=1e-2)
    assert heat._one_query_strategy(mesh, "auto") == "direct"
    t = 4.0 * mesh.edge_lengths.mean() ** 2
    c = torsion.heat.log_map(mesh, source=5, t=t, strategy="vector_heat")
    assert heat.VectorHeatSolver(mesh, t=t).t == t
    assert not np.allclose(c, heat.log_map(mesh, source=5, strategy="vector_heat"))


def test_transport_on_flat_disk_is_identity():
    V, F = meshgen.disk()
    V = V.copy()
    V[:, 2] = 0.0
    mesh = torsion.Mesh(V, F)
    s = int(np.argmin(np.linalg.norm(V, axis=1)))
    W = torsion.heat.transport_tangent_vector(mesh, source=s, vector=np.array([1.0, 2.0, 0.0]), as_3d=True)
    inner = ~mesh.is_boundary_vertex
    err = np.linalg.norm(W[inner] - np.array([1.0, 2.0, 0.0]), axis=1) / np.sqrt(5.0)
    assert np.median(err) < 1e-3 and np.max(err) < 2e-2
    # magnitude is kept everywhere, also at the boundary
    np.testing.assert_allclose(np.linalg.norm(W, axis=1), np.sqrt(5.0), rtol=1e-10)


def test_transport_on_sphere_approximates_great_circle_transport():
    V, F = meshgen.icosphere(4)
    mesh = torsion.Mesh(V, F)
    s = 0
    p = V[s]
    v0 = np.cross(p, [0.3, 0.5, 0.8])
    v0 /= np.linalg.norm(v0)
    W = torsion.heat.transport_tangent_vector(mesh, source=s, vector=v0, as_3d=True)
    # exact: rotate about the axis p × x by the angle between p and x
    d = np.arccos(np.clip(V @ p, -1, 1))
    ok = (d > 0.05) & (d < 2.6)
    ax = np.cross(p, V[ok])
    ax /= np.linalg.norm(ax, axis=1)[:, None]
    c, sn = np.cos(d[ok])[:, None], np.sin(d[ok])[:, None]
    ref = v0 * c + np.cross(ax, v0) * sn + ax * (ax @ v0)[:, None] * (1 - c)
    Wt = W[ok] - (W[ok] * V[ok]).sum(1)[:, None] * V[ok]       # compare in the exact tangent plane
    cosang = (Wt * ref).sum(1) / np.linalg.norm(Wt, axis=1)
    err = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
    assert np.median(err) < 1.0 and np.percentile(err, 90) < 3.0


def test_iterative_and_direct_solvers_agree_in_the_far_field():
    V, F = meshgen.jittered_icosphere(5, jitter=0.2, seed=3)        # 20k faces, ~100 rings
    mesh = torsion.Mesh(V, F)
    s = 11
    b = np.zeros(mesh.nV, complex)
    b[s] = 1.0
    B = np.stack([heat.outward_ball_rhs(mesh, s), b], axis=1)
    X = {k: heat.VectorHeatSolver(mesh, solver=k, tol=1e-10)._solve_heat(B, False, s)
         for k in ("direct", "cg", "gauge")}
    mag = np.abs(X["direct"])
    assert np.all(mag.min(0) < 1e-25 * mag.max(0))               # the far field is tiny ...
    for k in ("cg", "gauge"):
        err = np.abs(np.angle(X[k] / X["direct"]))              # ... and its direction is right
        assert np.max(err) < 1e-5, k
    # a normwise-converged CG (the usual residual test) is wrong far away: the reason for the
    # componentwise stopping test
    S = heat.VectorHeatSolver(mesh, solver="cg")
    dinv = 1.0 / S._diag
    x = S._cg(S._A[False].dot, B[:, 1] * S._scale, np.zeros(mesh.nV, complex), lambda r: dinv * r,
              10_000, 1, None, {}, rtol=1e-8)
    assert np.max(np.abs(np.angle(x / X["direct"][:, 1]))) > 0.5


def test_set_torsion_potential_keeps_the_factorisations():
    """Changing an exact torsion u (β = d0 u) keeps every factorisation (a gauge change of the
    untwisted operator) and gives the log map of a fresh solver with that potential."""
    mesh = _load("genus2.obj")
    s = 17
    u = np.sin(2.0 * mesh.V[:, 0]) + mesh.V[:, 1]
    for strategy in ("direct", "gauge"):
        S = heat.VectorHeatSolver(mesh, solver=strategy)
        plain = S.log_map(s, strategy="vector_heat")
        factors = (dict(S._lu), S._P, S._poisson)
        twisted = S.set_torsion_potential(u).log_map(s, strategy="vector_heat")
        assert (dict(S._lu), S._P, S._poisson) == factors and list(S._A) == [False]
        fresh = heat.VectorHeatSolver(mesh, solver=strategy, torsion_potential=u).log_map(s, strategy="vector_heat")
        atol = 1e-10 if strategy == "direct" else 1e-5      # iterative: stopped at tol = 1e-4
        np.testing.assert_allclose(twisted, fresh, atol=atol)
        assert np.abs(twisted - plain).max() > 0.1
        np.testing.assert_allclose(S.set_torsion_potential(None).log_map(s, strategy="vector_heat"), plain, atol=atol)
    S = heat.VectorHeatSolver(mesh, torsion=torsion.d0(mesh) @ u)
    with pytest.raises(torsion.InputError, match="general torsion"):
        S.set_torsion_potential(u)
    with pytest.raises(torsion.InputError):
        heat.VectorHeatSolver(mesh).set_torsion_potential(np.zeros(3))


def test_auto_strategy_by_memory_and_shared_analysis():
    """``"auto"``: the exact complex Cholesky whenever its factors fit the memory budget (the
    gauge iteration when they do not, or above an explicit ``direct_threshold``); the heat
    operator and the grounded Poisson matrix share the vertex graph's one symbolic analysis."""
    from torsion import solvers
    mesh = _load("torus.obj")
    S = heat.VectorHeatSolver(mesh)
    assert S.strategy == "direct"
    assert heat.VectorHeatSolver(mesh, direct_threshold=mesh.nV - 1).strategy == "gauge"
    try:
        solvers.set_memory_budget(1000)                      # nothing fits: iterate
        assert heat.VectorHeatSolver(mesh).strategy == "cg"
        an = S._vgraph.analysis()
        solvers.set_memory_budget(2 * an.predicted_bytes(float) + 1)   # the real factor only
        assert heat.VectorHeatSolver(mesh).strategy == "gauge"
    finally:
        solvers.set_memory_budget(None)
    a = S.log_map(3, strategy="vector_heat")
    assert S._poisson is not None and S._poisson.analysis is S._heat_factor(False).analysis
    assert S._poisson.factorization.kind.startswith("LL")
    b = heat.VectorHeatSolver(mesh, solver="gauge", tol=1e-8).log_map(3, strategy="vector_heat")
    np.testing.assert_allclose(a, b, atol=1e-5 * np.abs(a).max())


def test_solver_reuse_and_stats():
    mesh = _load("genus2.obj")
    assert heat.VectorHeatSolver(mesh).strategy == "direct"          # "auto" on a small mesh
    S = heat.VectorHeatSolver(mesh, solver="gauge")
    a = S.log_map(0, strategy="vector_heat")
    st = S.last_stats
    assert st["strategy"] == "gauge" and st["converged"] and st["backward_error"] <= S.tol
    b = S.log_map(100, strategy="vector_heat")
    assert not np.allclose(a, b)
    np.testing.assert_allclose(S.log_map(0, strategy="vector_heat"), a, atol=1e-12)
    np.testing.assert_allclose(S.distance(100), np.linalg.norm(b, axis=1), atol=1e-12)


def test_direct_stats_report_this_querys_backward_error():
    """The direct strategy's ``backward_error`` is that of the query's own solve: computed on a
    factor's first solve, ``None`` (with ``checked`` False) on the later, trusted ones — never
    the first query's value carried over."""
    S = heat.VectorHeatSolver(torsion.Mesh(*meshgen.jittered_icosphere(2)))
    S.log_map(0, strategy="vector_heat")
    st = S.last_stats
    assert st["strategy"] == "direct" and st["checked"] and st["backward_error"] < 1e-13
    S.log_map(7, strategy="vector_heat")
    assert S.last_stats["checked"] is False and S.last_stats["backward_error"] is None


def test_components_get_nan():
    V1, F1 = meshgen.disk(n_rings=6)
    V2 = V1 + np.array([5.0, 0, 0])
    V = np.vstack([V1, V2])
    F = np.vstack([F1, F1 + len(V1)])
    mesh = torsion.Mesh(V, F)
    S = heat.VectorHeatSolver(mesh)
    with pytest.raises(torsion.InputError, match="not reachable"):
        S.log_map(0)
    for strategy in ("vector_heat", "affine_local", "hybrid"):
        log = S.log_map(0, strategy=strategy, unreachable="nan")
        assert np.all(np.isfinite(log[: len(V1)]))
        assert np.all(np.isnan(log[len(V1):]))


def test_bad_input_is_refused():
    mesh = _load("jittered_sphere.obj")
    with pytest.raises(torsion.InputError, match="out of range"):
        heat.log_map(mesh, source=mesh.nV)
    with pytest.raises(torsion.InputError, match="integer"):
        heat.log_map(mesh, source=1.5)
    with pytest.raises(torsion.InputError, match="one value per vertex"):
        heat.VectorHeatSolver(mesh, torsion_potential=np.zeros(3))
    with pytest.raises(torsion.InputError, match="not both"):
        heat.VectorHeatSolver(mesh, torsion_potential=np.zeros(mesh.nV), torsion=np.zeros(mesh.nE))
    with pytest.raises(torsion.InputError, match="heat time"):
        heat.VectorHeatSolver(mesh, t=-1.0)
    with pytest.raises(torsion.InputError, match="unknown solver"):
        heat.VectorHeatSolver(mesh, solver="magic")
    with pytest.raises(torsion.InputError, match="zero"):
        heat.transport_tangent_vector(mesh, source=0, vector=0.0)
    with pytest.raises(torsion.InputError, match="NaN"):
        heat.VectorHeatSolver(mesh, torsion_potential=np.full(mesh.nV, np.nan))


def test_fig1_app_numbers(tmp_path):
    from torsion.apps import fig1
    res = fig1.run(DATA / "torus.obj", out=tmp_path, render=False, twist=0.5)
    assert res["median_twist_deviation_rad"] < 1e-6
    assert abs(res["max_twist_rad"] - 0.5 * np.pi) < 1e-9
    d = np.load(tmp_path / "fig1.npz")
    assert d["log_plain"].shape == d["log_twisted"].shape == (res["vertices"], 2)
    np.testing.assert_allclose(np.linalg.norm(d["log_plain"], axis=1), np.linalg.norm(d["log_twisted"], axis=1),
                               rtol=1e-8, atol=1e-12)
    res_h = fig1.run(DATA / "disk.obj", out=tmp_path / "h", render=False, potential="height")
    assert res_h["unreached_vertices"] == 0 and res_h["max_twist_rad"] > 0.5
    with pytest.raises(SystemExit, match="error: .*not found"):
        fig1.main([str(tmp_path / "missing.obj"), "--no-render"])
    with pytest.raises(SystemExit, match="error: .*out of range"):
        fig1.main([str(DATA / "torus.obj"), "--source", "99999", "--no-render", "--out", str(tmp_path)])


def test_gauge_local_polish_fixes_only_a_band_and_matches_direct():
    """The gauge strategy's band polish (defects near the cut locus only) gives the direct
    solve's directions everywhere, touches a minority of the vertices, and its result does not
    depend on whether the global Jacobi-CG fallback is used instead."""
    V, F = meshgen.jittered_icosphere(5, jitter=0.2, seed=5)        # 20k faces
    mesh = torsion.Mesh(V, F)
    s = 7
    b = np.zeros(mesh.nV, complex)
    b[s] = 1.0
    B = np.stack([heat.outward_ball_rhs(mesh, s), b], axis=1)
    Xd = heat.VectorHeatSolver(mesh, solver="direct")._solve_heat(B, False, s)
    S = heat.VectorHeatSolver(mesh, solver="gauge", tol=1e-6)
    Xg = S._solve_heat(B, False, s)
    st = S.last_stats
    assert st["converged"] and st["backward_error"] <= S.tol
    assert 0 < st["band_vertices"] < 0.5 * B.shape[1] * mesh.nV       # a band, not the mesh
    assert np.max(np.abs(np.angle(Xg / Xd))) < 1e-4
    # without the band polish (rounds=0) the global Jacobi-CG fallback reaches the same field
    S0 = heat.VectorHeatSolver(mesh, solver="gauge", tol=1e-6)
    S0._local_polish = lambda A, b, x, b_abs, reach, maxiter, stats, par: (x, 0, False)
    X0 = S0._solve_heat(B, False, s)
    assert S0.last_stats["converged"]
    assert np.max(np.abs(np.angle(Xg / X0))) < 1e-4


def test_gauge_query_helpers_match_their_plain_definitions():
    """The second-query shortcuts are exact rewrites: the band sub-matrix equals scipy's
    A[rows][:, cols], the frontier growth equals k products with the adjacency, the cached
    divergence operator equals :func:`heat.vector_divergence`, and the tree shared by the
    twisted and untwisted solves of one query equals a fresh one."""
    V, F = meshgen.jittered_icosphere(3, jitter=0.2, seed=2)
    mesh = torsion.Mesh(V, F)
    rng = np.random.default_rng(0)
    u = rng.normal(size=mesh.nV)
    S = heat.VectorHeatSolver(mesh, solver="gauge", torsion_potential=u)
    S.setup()
    A = S._A[False]
    rows = np.sort(rng.choice(mesh.nV, 200, replace=False))
    cols = np.sort(rng.choice(mesh.nV, 150, replace=False))
    assert abs(S._submatrix(A, rows, cols) - A[rows][:, cols]).max() == 0
    seeds = rng.choice(mesh.nV, 5, replace=False)
    inner, outer = S._grow(seeds, 3)
    band = np.zeros(mesh.nV, np.int8)
    band[seeds] = 1
    adj = S._adjacency()
    grown = []
    for _ in range(4):
        band = (adj @ band > 0).astype(np.int8)
        grown.append(np.flatnonzero(band))
    assert np.array_equal(inner, grown[2]) and np.array_equal(outer, grown[3])
    Z = rng.normal(size=mesh.nV) + 1j * rng.normal(size=mesh.nV)
    ref = heat.vector_divergence(mesh, Z)
    assert np.allclose(-np.real(S._divergence_operator() @ Z), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert np.allclose(S.divergence(Z), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    g_tw, depth, reach = S._tree_gauge(11, True)          # reuses the tree of this source
    S._tree_cache = None
    g_fresh, depth2, _ = S._tree_gauge(11, True)
    assert np.array_equal(g_tw, g_fresh) and depth == depth2 and reach.all()
    # the twisted gauge differs from the untwisted one by e^{i(u - u_s)} along the tree
    g0, _, _ = S._tree_gauge(11, False)
    assert np.allclose(g_tw / g0, np.exp(1j * (u - u[11])))


def test_heat_kernel_tree_and_downstream_bands():
    """The gauge strategy's tree is the steepest-ascent tree of the scalar heat kernel
    u = (M + tL)⁻¹ δ_s (its δ_s column comes with the first preconditioner solve): u increases
    along every tree edge and every path ends at the source; the source's neighbours hang from
    it.  ``_descendants`` marks exactly the vertices with a marked ancestor.  When the heat tree
    is unusable, Dijkstra's tree gives the same field."""
    V, F = meshgen.jittered_icosphere(4, jitter=0.2, seed=1)
    mesh = torsion.Mesh(V, F)
    s = 9
    S = heat.VectorHeatSolver(mesh, solver="gauge")
    x = S.log_map(s, strategy="vector_heat")
    src, par, k, reach, decades = S._tree_cache
    assert src == s and reach.all() and par[s] == s
    b = np.zeros(mesh.nV)
    b[s] = 1.0
    u = S._scalar_factor().solve(b)
    climbs = u[par] > u                                      # u increases towards the root
    assert not climbs[s] and climbs[np.arange(mesh.nV) != s].all()
    assert abs(decades - np.log10(u.max() / u.min())) < 1e-6
    ring = np.unique(mesh.E[(mesh.E == s).any(axis=1)])
    assert np.all(par[ring] == s)
    anc = par.copy()
    for _ in range(mesh.nV):                                  # plain pointer chasing
        if np.all(anc == s):
            break
        anc = par[anc]
    assert np.all(anc == s)
    # descendants against the plain definition: walk every vertex up to the root
    rng = np.random.default_rng(3)
    mask = np.zeros(mesh.nV, bool)
    mask[rng.choice(mesh.nV, 25, replace=False)] = True
    plain = mask.copy()
    a = par.copy()
    for _ in range(mesh.nV):
        plain |= mask[a]
        if np.all(a == s):
            break
        a = par[a]
    assert np.array_equal(S._descendants(mask, par), plain)
    # fallback: without the heat tree (Dijkstra's) the log map is the same to the tolerance
    S2 = heat.VectorHeatSolver(mesh, solver="gauge")
    S2._heat_tree = lambda source, u: None
    y = S2.log_map(s, strategy="vector_heat")
    assert S2._tree_cache is not None and S2.last_stats["converged"]
    np.testing.assert_allclose(x, y, atol=1e-4 * np.abs(x).max())


@pytest.mark.parametrize("name", ["shared:camelhead.off", "shared:bumpy-cube.obj", "shared:fertility.off",
                                  "shared:airplane.obj"])
def test_gauge_strategy_matches_direct_on_real_meshes(name):
    """The strategy used above ``direct_threshold`` vertices (gauge) reproduces the exact one
    on real meshes: obtuse triangles (camelhead 44 %), boundaries, genus 4."""
    mesh = _load(name)
    s = mesh.nV // 3
    d = heat.VectorHeatSolver(mesh, solver="direct").log_map(s, return_parts=True, strategy="vector_heat")
    G = heat.VectorHeatSolver(mesh, solver="gauge")
    g = G.log_map(s, return_parts=True, strategy="vector_heat")
    assert G.last_stats["converged"]
    ok = np.isfinite(d["angle"]) & (d["distance"] > 0)
    err = np.abs(np.angle(np.exp(1j * (g["angle"][ok] - d["angle"][ok]))))
    # measured: max 0.03° (camelhead) to 0.64° (bumpy cube, beside a zero of the fields)
    assert np.degrees(np.max(err)) < 1.0 and np.degrees(np.median(err)) < 0.01
    rel = np.abs(g["distance"][ok] - d["distance"][ok]) / d["distance"][ok]
    assert np.median(rel) < 1e-4


def test_toolbox_api_solves_the_documented_systems():
    """The internal API the heat toolbox builds on: (M + tL∇^β)⁻¹B for several sources,
    (M + tL)⁻¹B, the grounded Poisson solve and the divergence — each against a dense solve of
    the operator assembled independently (laplacian.connection_laplacian, dec.laplacian)."""
    mesh = _load("genus2.obj")
    rng = np.random.default_rng(0)
    u = rng.normal(size=mesh.nV)
    S = heat.VectorHeatSolver(mesh, torsion_potential=u)
    M = lap.mass_matrix(mesh, "vertices").toarray()
    Lc, _ = lap.connection_laplacian(mesh, n=1, on="vertices", torsion=torsion.d0(mesh) @ u, intrinsic=False)
    B = np.zeros((mesh.nV, 3), complex)
    B[[3, 40, 99], [0, 1, 2]] = [1.0, 1j, -2.0]                     # three sources at once
    ref = np.linalg.solve(M + S.t * Lc.toarray(), B)
    np.testing.assert_allclose(S.solve_vector_heat(B), ref, atol=1e-12 * np.abs(ref).max())
    L = torsion.dec.laplacian(mesh, "cotan").toarray()
    b = rng.normal(size=(mesh.nV, 2))
    ref = np.linalg.solve(M + S.t * L, b)
    np.testing.assert_allclose(S.solve_scalar_heat(b), ref, atol=1e-12 * np.abs(ref).max())
    f = rng.normal(size=mesh.nV)
    f -= f.mean()
    p = S.solve_poisson(f)
    assert p[0] == 0.0
    np.testing.assert_allclose(L @ p, f, atol=1e-10)
    Z = rng.normal(size=mesh.nV) + 1j * rng.normal(size=mesh.nV)
    np.testing.assert_allclose(S.divergence(Z), heat.vector_divergence(mesh, Z), atol=1e-12)
    with pytest.raises(torsion.InputError, match="sum to zero"):
        S.solve_poisson(f + 1.0)
