"""The heat toolbox (torsion.heat.toolbox): extend_scalar, multi-source transport, heat-method
geodesic distance and the log-map strategies, all on one solver's factorisations.

Peer: potpourri3d (zero torsion) on the same mesh and heat time, built with
``use_intrinsic_delaunay=False`` / ``use_robust=False`` — ``MeshVectorHeatSolver.extend_scalar``,
``transport_tangent_vector(s)``, ``compute_log_map(v, strategy="VectorHeat" | "AffineLocal")`` and
``MeshHeatMethodDistanceSolver.compute_distance(_multisource)`` — on closed, genus > 0 and boundary
meshes (generated, and the shared meshes where present).  Exact identities: the torsion of a
potential u turns transported vectors by exactly e^{i(u(x) − u(s))} (also for many sources, with
the sources' vectors turned back), the log map by −(u(x) − u(s)) for every strategy; a distance
and a scalar extension do not see torsion; extend_scalar is affine in the values; the hybrid log
map is the heat-method distance with the affine angle; no query factors a matrix twice.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import torsion
from torsion import heat, meshgen
from torsion import laplacian as lap

from conftest import DATA, shared_mesh_path

pp3d = pytest.importorskip("potpourri3d")

MESHES = ["jittered_sphere.obj", "torus.obj", "genus2.obj", "disk.obj",
          "shared:spot.obj", "shared:eight.off", "shared:lilium.obj", "shared:camelhead.off"]


def _load(name):
    p = shared_mesh_path(name.split(":", 1)[1]) if name.startswith("shared:") else DATA / name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.load_mesh(p)


def _pp3d_frame_angles(mesh, solver):
    """Per vertex, the polar angle φ (our rescaled tangent coordinates) of potpourri3d's basis X:
    a vector at angle a in our frame has angle a − φ in its.

    The frames are read off the two connection Laplacians, which must agree up to that change of
    frames, L_pp[i, j] = e^{−iφ_i} L[i, j] e^{iφ_j}: φ is integrated along a spanning tree from
    the vertex where potpourri3d's X most clearly runs along an edge (its definition), and every
    other edge checks the result (so the Laplacians themselves are compared)."""
    import scipy.sparse.csgraph as csg

    Lp = sp.csr_matrix(solver.get_connection_laplacian())
    Lo = sp.csr_matrix(lap.connection_laplacian(mesh, n=1, on="vertices", intrinsic=False)[0])
    i, j = mesh.E[:, 0], mesh.E[:, 1]
    lp, lo = np.asarray(Lp[i, j]).ravel(), np.asarray(Lo[i, j]).ravel()
    np.testing.assert_allclose(np.abs(lp), np.abs(lo), rtol=1e-9)                   # the same weights
    np.testing.assert_allclose(Lp.diagonal(), Lo.diagonal(), rtol=1e-9)
    d = np.angle(lp / lo)                                                           # φ_j − φ_i
    # the anchor: the edge (either orientation) that potpourri3d's X follows most closely
    bx, _, bn = solver.get_tangent_frames()
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    tail, head, th = np.r_[i, j], np.r_[j, i], np.r_[th_ij, th_ji]
    e = mesh.V[head] - mesh.V[tail]
    e -= (e * bn[tail]).sum(1)[:, None] * bn[tail]
    cos = (e * bx[tail]).sum(1) / np.linalg.norm(e, axis=1)
    phi = np.full(mesh.nV, np.nan)
    G = sp.csr_matrix((np.ones(2 * mesh.nE), (tail, head)), shape=(mesh.nV, mesh.nV))
    ncomp, comp = csg.connected_components(G, directed=False)
    sgn = sp.csr_matrix((np.r_[d, -d], (tail, head)), shape=(mesh.nV, mesh.nV))
    for c in range(ncomp):
        on = comp[tail] == c
        k = np.flatnonzero(on)[np.argmax(cos[on])]
        assert cos[k] > 0.9999
        root = int(tail[k])
        order, pred = csg.breadth_first_order(G, root, directed=False, return_predecessors=True)
        phi[root] = th[k]
        for v in order[1:]:                                        # φ_v = φ_pred + (φ_v − φ_pred)
            phi[v] = phi[pred[v]] + sgn[pred[v], v]
    closing = np.angle(np.exp(1j * (phi[j] - phi[i] - d)))
    assert np.abs(closing).max() < 1e-8, "potpourri3d's connection Laplacian differs from ours beyond a change of frames"
    return phi


@pytest.fixture(scope="module", params=MESHES)
def case(request):
    mesh = _load(request.param)
    pps = pp3d.MeshVectorHeatSolver(mesh.V, mesh.F, use_intrinsic_delaunay=False)
    phi = _pp3d_frame_angles(mesh, pps)
    interior = np.flatnonzero(~mesh.is_boundary_vertex)
    src = np.random.default_rng(3).choice(interior, 4, replace=False)
    return request.param, mesh, heat.VectorHeatSolver(mesh), pps, phi, src


def test_extend_scalar_matches_potpourri3d(case):
    name, mesh, S, pps, phi, src = case
    vals = np.array([1.0, -2.0, 0.5, 3.0])
    ours, ref = S.extend_scalar(src, vals), pps.extend_scalar(src, vals)
    np.testing.assert_allclose(ours, ref, atol=1e-11 * np.abs(vals).max(), err_msg=name)
    if (S._w > 0).all():            # M + tL an M-matrix: its inverse is positive, a / b a weighted mean
        assert ours.min() >= vals.min() - 1e-9 and ours.max() <= vals.max() + 1e-9


@pytest.mark.parametrize("k", [1, 4])
def test_transport_matches_potpourri3d(case, k):
    name, mesh, S, pps, phi, src = case
    rng = np.random.default_rng(k)
    vv = rng.standard_normal((k, 2))
    z_src = (vv[:, 0] + 1j * vv[:, 1]) * np.exp(1j * phi[src[:k]])          # pp3d's vectors in our frames
    if k == 1:
        ours = S.transport(int(src[0]), z_src[0])
        ref = pps.transport_tangent_vector(int(src[0]), vv[0])
    else:
        ours = S.transport(src[:k], z_src)
        ref = pps.transport_tangent_vectors(src[:k], vv)
    zr = ref[:, 0] + 1j * ref[:, 1]
    zo = ours * np.exp(-1j * phi)
    np.testing.assert_allclose(zo, zr, atol=1e-9 * np.abs(zr).max(), err_msg=name)


def test_geodesic_distance_matches_potpourri3d(case):
    """Ours grounds the Poisson solve exactly; potpourri3d factors L + 1e-6·I instead, which
    moves its distances by ~1e-4 relative.  Solving that same shifted system with our divergence
    reproduces potpourri3d to round-off (gradient, divergence and shift are the same)."""
    name, mesh, S, pps, phi, src = case
    hm = pp3d.MeshHeatMethodDistanceSolver(mesh.V, mesh.F, use_robust=False)
    for sources, ref in ((src[:1], hm.compute_distance(int(src[0]))), (src, hm.compute_distance_multisource(src))):
        parts = S.geodesic_distance(sources if len(sources) > 1 else int(sources[0]), return_parts=True)
        d = parts["distance"]
        assert np.abs(d - ref).max() < 2e-3 * ref.max(), name
        np.testing.assert_allclose(d[sources].mean(), 0.0, atol=1e-12 * ref.max())
        shifted = spla.spsolve((S.L + 1e-6 * sp.identity(mesh.nV)).tocsc(), parts["divergence"])
        shifted -= shifted[sources].mean()
        np.testing.assert_allclose(shifted, ref, atol=1e-9 * ref.max(), err_msg=name)


@pytest.mark.parametrize("strategy,peer", [("vector_heat", "VectorHeat"), ("affine_local", "AffineLocal")])
def test_log_map_strategies_match_potpourri3d(case, strategy, peer):
    name, mesh, S, pps, phi, src = case
    s = int(src[0])
    lm = S.log_map(s, strategy=strategy)
    zo = (lm[:, 0] + 1j * lm[:, 1]) * np.exp(-1j * phi[s])
    ref = pps.compute_log_map(s, strategy=peer)
    zr = ref[:, 0] + 1j * ref[:, 1]
    ok = np.abs(zr) > 1e-12
    ok[s] = False
    rel = np.abs(zo[ok] - zr[ok]) / np.abs(zr[ok])
    assert np.median(rel) < 1e-10 and rel.max() < 1e-5, (name, np.median(rel), rel.max())


def test_hybrid_is_heat_method_distance_with_affine_angle(case):
    name, mesh, S, pps, phi, src = case
    s = int(src[1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)          # camelhead: negative heat kernel
        h = S.log_map(s, return_parts=True)                               # the default strategy
        d = S.geodesic_distance(s)
    assert h["strategy"] == heat.DEFAULT_LOG_MAP_STRATEGY == "hybrid"
    af = S.log_map(s, strategy="affine_local")
    zh, za = (x[:, 0] + 1j * x[:, 1] for x in (h["log"], af))
    np.testing.assert_allclose(np.abs(zh), np.abs(d), rtol=1e-10, atol=1e-12 * np.abs(d).max())
    ok = (np.abs(za) > 0) & (np.abs(zh) > 0)
    np.testing.assert_allclose(np.angle(zh[ok] * np.conj(za[ok])), 0.0, atol=1e-12)


def test_default_log_map_on_an_iterating_solver_is_vector_heat():
    """The affine strategies factor; a solver that iterates (a mesh too large to factor) takes
    the vector heat strategy by default instead of factoring behind the user's back."""
    mesh = _load("genus2.obj")
    S = heat.VectorHeatSolver(mesh, solver="cg")
    h = S.log_map(5, return_parts=True)
    assert h["strategy"] == "vector_heat" and S._P is None and not S._lu
    ref = heat.VectorHeatSolver(mesh).log_map(5, strategy="vector_heat")
    hyb = heat.VectorHeatSolver(mesh).log_map(5)
    err = np.abs(h["log"] - ref).max()                 # the iteration's tolerance, not another method
    assert err < 1e-2 * np.abs(ref).max() and err < 0.2 * np.abs(hyb - ref).max()
    np.testing.assert_allclose(torsion.log_map(mesh, source=5, solver="cg"), h["log"], atol=1e-12)
    assert heat.VectorHeatSolver(mesh).log_map(5, return_parts=True)["strategy"] == "hybrid"
    np.testing.assert_allclose(torsion.log_map(mesh, source=5), heat.VectorHeatSolver(mesh).log_map(5), atol=1e-12)


def test_torsion_potential_twists_transport_and_log_map_exactly():
    mesh = _load("genus2.obj")
    u = 1.3 * mesh.V[:, 0] + np.sin(2 * mesh.V[:, 1])
    plain, tw = heat.VectorHeatSolver(mesh), heat.VectorHeatSolver(mesh, torsion_potential=u)
    src = np.array([3, 120, 401])
    z = np.array([1.0 + 0.5j, -0.3 + 1j, 2.0])
    # many sources: twisted = e^{iu(x)} × untwisted with the sources' vectors turned by e^{−iu_s}
    a = tw.transport(src, z)
    b = np.exp(1j * u) * plain.transport(src, z * np.exp(-1j * u[src]))
    np.testing.assert_allclose(a, b, atol=1e-10 * np.abs(b).max())
    one = tw.transport(7, 1.0)
    np.testing.assert_allclose(one, np.exp(1j * (u - u[7])) * plain.transport(7, 1.0), atol=1e-10)
    # the log map, every strategy: angle −(u(x) − u(s)), norms unchanged
    s = 11
    for strategy in heat.LOG_MAP_STRATEGIES:
        z0 = plain.log_map(s, strategy=strategy) @ np.array([1.0, 1j])
        z1 = tw.log_map(s, strategy=strategy) @ np.array([1.0, 1j])
        np.testing.assert_allclose(np.abs(z1), np.abs(z0), rtol=1e-9, atol=1e-12)
        ok = np.abs(z0) > 0
        d = np.angle(z1[ok] * np.conj(z0[ok]) * np.exp(1j * (u[ok] - u[s])))
        assert np.abs(d).max() < 1e-8, strategy
    # the same torsion as a general 1-form β = d0 u (its own twisted factor)
    beta = torsion.d0(mesh) @ u
    gb = heat.VectorHeatSolver(mesh, torsion=beta)
    np.testing.assert_allclose(gb.transport(src, z), a, atol=1e-9 * np.abs(a).max())
    np.testing.assert_allclose(gb.log_map(s), tw.log_map(s), atol=1e-9)
    # torsion-free by definition: distance and scalar extension ignore it
    np.testing.assert_array_equal(tw.geodesic_distance(src), plain.geodesic_distance(src))
    np.testing.assert_array_equal(tw.extend_scalar(src, [1.0, 2.0, 3.0]), plain.extend_scalar(src, [1.0, 2.0, 3.0]))


def test_extend_scalar_is_affine_in_the_values_and_exact_for_constants():
    mesh = _load("disk.obj")
    S = heat.VectorHeatSolver(mesh)
    src = [0, 50, 90]
    v = np.array([0.2, -1.0, 4.0])
    np.testing.assert_allclose(S.extend_scalar(src, np.full(3, 2.5)), 2.5, rtol=1e-13)
    np.testing.assert_allclose(S.extend_scalar(src, 3 * v - 1), 3 * S.extend_scalar(src, v) - 1, atol=1e-12)


def test_geodesic_distance_against_the_exact_sphere():
    """Heat-method distance on jittered unit spheres against the great-circle distance: a few
    percent, improving under refinement; many sources give the distance to the nearest one."""
    errs = []
    for level in (3, 5):
        V, F = meshgen.jittered_icosphere(level, jitter=0.25, seed=1)
        m = torsion.Mesh(V, F)
        U = V / np.linalg.norm(V, axis=1)[:, None]
        d = heat.VectorHeatSolver(m).geodesic_distance(0)
        exact = np.arccos(np.clip(U @ U[0], -1, 1))
        far = exact > 0.2
        errs.append(np.median(np.abs(d[far] - exact[far]) / exact[far]))
    assert errs[1] < 0.01 and errs[1] < 0.5 * errs[0], errs
    src = [0, 100, 2000]
    dk = heat.VectorHeatSolver(m).geodesic_distance(src)
    exact = np.arccos(np.clip(U @ U[src].T, -1, 1)).min(axis=1)
    far = exact > 0.2
    assert np.median(np.abs(dk[far] - exact[far]) / exact[far]) < 0.02


def test_queries_share_the_factorisations():
    """Every query after the first reuses the same factor objects: nothing is factored twice,
    and the affine log map needs no factorisation of its own (0.1 phase 1 built two)."""
    mesh = _load("torus.obj")
    S = heat.VectorHeatSolver(mesh)
    S.log_map(5)                                   # hybrid: complex + scalar heat + Poisson
    fac = (id(S._lu[False]), id(S._P), id(S._poisson))
    S.geodesic_distance([1, 2])
    S.extend_scalar([1, 2], [0.0, 1.0])
    S.transport([1, 2], [1.0, 1j])
    S.log_map(9, strategy="affine_local")
    S.log_map(9, strategy="vector_heat")
    assert (id(S._lu[False]), id(S._P), id(S._poisson)) == fac and list(S._lu) == [False]
    from torsion.affine_heat import AffineLogMap
    A = AffineLogMap(mesh)
    np.testing.assert_allclose(A.log_map(5), S.log_map(5, strategy="affine_local"), atol=1e-14)


def test_one_shot_functions_match_the_solver():
    mesh = _load("genus2.obj")
    S = heat.VectorHeatSolver(mesh)
    np.testing.assert_allclose(torsion.geodesic_distance(mesh, sources=[3, 9]), S.geodesic_distance([3, 9]))
    np.testing.assert_allclose(torsion.extend_scalar(mesh, None, [3, 9], [1.0, 2.0]), S.extend_scalar([3, 9], [1.0, 2.0]))
    np.testing.assert_allclose(torsion.transport_tangent_vectors(mesh, None, [3, 9], [1.0, 1j]),
                               S.transport([3, 9], [1.0, 1j]))
    for strategy in (None, "vector_heat", "affine_local", "AffineLocal"):
        np.testing.assert_allclose(torsion.log_map(mesh, source=3, strategy=strategy),
                                   S.log_map(3, strategy=strategy), atol=1e-12)
    X3 = torsion.transport_tangent_vectors(mesh, None, [3, 9], [1.0, 1j], as_3d=True)
    assert X3.shape == (mesh.nV, 3)


def test_components_and_bad_input():
    V1, F1 = meshgen.icosphere(2)
    m = torsion.Mesh(np.vstack([V1, V1 + 3.0]), np.vstack([F1, F1 + len(V1)]))
    S = heat.VectorHeatSolver(m)
    n1 = len(V1)
    for call in (lambda **k: S.geodesic_distance(0, **k), lambda **k: S.extend_scalar([0, 1], [1.0, 2.0], **k),
                 lambda **k: S.transport([0, 1], [1.0, 1j], **k), lambda **k: S.log_map(0, **k)):
        with pytest.raises(torsion.InputError, match="not reachable"):
            call()
        out = np.asarray(call(unreachable="nan"))
        assert np.isfinite(out[:n1]).all() and np.isnan(out[n1:]).all()
    both = S.geodesic_distance([0, n1 + 4])                      # a source on each component: all reached
    assert np.isfinite(both).all() and both[0] == pytest.approx(0.0, abs=1e-12)
    E = torsion.InputError
    bad = [lambda: S.extend_scalar([], []), lambda: S.extend_scalar([0, 0], [1, 2]),
           lambda: S.extend_scalar([0, 1], [1.0]), lambda: S.extend_scalar([0], [np.nan]),
           lambda: S.extend_scalar([0], [1j]), lambda: S.geodesic_distance([m.nV]),
           lambda: S.geodesic_distance(1.5), lambda: S.transport([0, 1], [1.0, 0.0]),
           lambda: S.transport([0, 1], np.ones((2, 4))), lambda: S.transport([0, 1], [1.0]),
           lambda: S.transport([0, 1], [np.nan, 1.0]), lambda: S.log_map(0, strategy="geodesic"),
           lambda: S.log_map(0, strategy=["x"]), lambda: S.log_map(0, unreachable="ignore"),
           lambda: torsion.log_map(m, source=0, strategy="nope")]
    for call in bad:
        with pytest.raises(E):
            call()
