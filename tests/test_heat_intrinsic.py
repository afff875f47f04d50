"""The heat toolbox on the intrinsic Delaunay triangulation (``VectorHeatSolver(intrinsic=True)``,
the default; torsion.heat.frames).

Peer: potpourri3d's defaults (``MeshVectorHeatSolver(V, F)``: use_intrinsic_delaunay=True) on
shared meshes with obtuse triangles — the same algorithm on the same triangulation wherever the
intrinsic Delaunay triangulation is unique.  Analytic references: transport on a flat disk is a
constant vector, transport on the unit sphere along great circles.  Identities: a Delaunay mesh
gives the input's results; batched rows equal one-source queries; the torsion twists; the
parts of a log map are consistent in the input's frames.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import torsion
from torsion import heat, meshgen
from torsion.heat import VectorHeatSolver

from conftest import flat_jittered_disk, pp3d_frame_angles, shared_mesh_path

pp3d = pytest.importorskip("potpourri3d")


def _shared(name):
    p = shared_mesh_path(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.load_mesh(p)


def _zero_area_sphere():
    """A jittered icosphere with one zero-area face (a vertex moved onto the midpoint of the
    opposite edge of face 10): mollified by Mesh(V, F)."""
    V, F = meshgen.jittered_icosphere(3, jitter=0.2, seed=4)
    V = V.copy()
    a, b, c = F[10]
    V[a] = 0.5 * (V[b] + V[c])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.Mesh(V, F)


def _middle(mesh):
    s = int(np.argmin(np.linalg.norm(mesh.V - mesh.V.mean(0), axis=1)))
    return s if not mesh.is_boundary_vertex[s] else int(np.flatnonzero(~mesh.is_boundary_vertex)[0])


def _z(a):
    return a[:, 0] + 1j * a[:, 1]


@pytest.fixture(scope="module", params=["spot.obj", "camelhead.off", "chassis-upright.off"])
def peer(request):
    mesh = _shared(request.param)
    phi = pp3d_frame_angles(mesh, pp3d.MeshVectorHeatSolver(mesh.V, mesh.F, use_intrinsic_delaunay=False))
    return request.param, mesh, VectorHeatSolver(mesh), pp3d.MeshVectorHeatSolver(mesh.V, mesh.F), phi


def _tolerance(name):
    """chassis-upright has nearly cocircular quads whose two diagonals are both Delaunay within
    the flip tolerances (ours 1e-12 relative, geometry-central's looser): the two libraries keep
    different diagonals there (cotan weights within 2e-6 of each other, but the lumped vertex
    areas of the four corners move), so the results differ at the 1e-3 level; elsewhere the
    intrinsic Delaunay triangulation is unique and the algorithms are the same."""
    return 2e-2 if name == "chassis-upright.off" else 1e-9


def test_log_maps_match_potpourri3d_defaults(peer):
    name, mesh, S, P, phi = peer
    assert S.intrinsic is not None and S.intrinsic.n_flips > 0 and S.mesh is not mesh and S.input_mesh is mesh
    s = _middle(mesh)
    for ours, theirs in (("vector_heat", "VectorHeat"), ("affine_local", "AffineLocal")):
        zo = _z(S.log_map(s, strategy=ours)) * np.exp(-1j * phi[s])        # into potpourri3d's source frame
        zp = _z(P.compute_log_map(s, strategy=theirs))
        zp[s] = 0.0                                                          # potpourri3d's is round-off there
        tol = _tolerance(name)
        if tol < 1e-6:
            np.testing.assert_allclose(zo, zp, atol=tol * np.abs(zp).max(), err_msg=f"{name} {ours}")
        else:
            ok = np.abs(zp) > 0.05 * np.abs(zp).max()
            assert np.median(np.abs(zo[ok] - zp[ok]) / np.abs(zp[ok])) < 1e-2, (name, ours)
    # the input triangulation is measurably different (what intrinsic=False gives)
    zi = _z(VectorHeatSolver(mesh, intrinsic=False).log_map(s, strategy="vector_heat")) * np.exp(-1j * phi[s])
    zp = _z(P.compute_log_map(s, strategy="VectorHeat"))
    assert np.abs(zi - zp).max() > 1e3 * _tolerance(name) * np.abs(zp).max() or name == "chassis-upright.off"


@pytest.mark.parametrize("k", [1, 3])
def test_transport_and_extension_match_potpourri3d_defaults(peer, k):
    name, mesh, S, P, phi = peer
    rng = np.random.default_rng(k)
    src = rng.choice(np.flatnonzero(~mesh.is_boundary_vertex), k, replace=False)
    vv = rng.standard_normal((k, 2))
    z_src = (vv[:, 0] + 1j * vv[:, 1]) * np.exp(1j * phi[src])               # potpourri3d's vectors in ours
    if k == 1:
        ours, ref = S.transport(int(src[0]), z_src[0]), P.transport_tangent_vector(int(src[0]), vv[0])
    else:
        ours, ref = S.transport(src, z_src), P.transport_tangent_vectors(src, vv)
    zr = _z(ref)
    zo = ours * np.exp(-1j * phi)                                             # every vertex into its frame
    tol = _tolerance(name)
    if tol < 1e-6:
        np.testing.assert_allclose(zo, zr, atol=tol * np.abs(zr).max(), err_msg=name)
        vals = rng.standard_normal(k)
        np.testing.assert_allclose(S.extend_scalar(src, vals), P.extend_scalar(src, vals), atol=1e-10, err_msg=name)
    else:
        assert np.median(np.abs(np.angle(zo * np.conj(zr)))) < 1e-2, name


def test_heat_method_distance_near_potpourri3d_robust(peer):
    """potpourri3d's robust heat method factors heat and Poisson on its intrinsic (tufted)
    triangulation but takes the gradient and divergence on the input faces; ours takes every
    step on the intrinsic Delaunay triangulation: not the same discretisation, so a few
    per mille, not round-off (and on the iDT the heat kernel is positive: no warning)."""
    name, mesh, S, P, phi = peer
    s = _middle(mesh)
    with warnings.catch_warnings():
        warnings.simplefilter("error", torsion.TorsionWarning)
        d = S.geodesic_distance(s)
    ref = pp3d.MeshHeatMethodDistanceSolver(mesh.V, mesh.F, use_robust=True).compute_distance(s)
    far = ref > 0.1 * ref.max()
    assert np.median(np.abs(d[far] - ref[far]) / ref[far]) < 0.02, name
    parts = S.geodesic_distance(s, return_parts=True)
    assert parts["intrinsic"] is S.intrinsic and parts["gradient"].shape == (mesh.nF,)
    np.testing.assert_allclose(np.abs(parts["gradient"][np.isfinite(parts["gradient"])]), 1.0, atol=1e-9)


def test_a_delaunay_mesh_gives_the_input_results():
    """An icosphere is intrinsic Delaunay: no flip, T's frames are the input's, and every query
    equals the intrinsic=False one to 1e-12 (sources off the icosahedron's twelve vertices,
    whose symmetry makes the radial field's direction near the antipode a round-off tie)."""
    mesh = torsion.Mesh(*meshgen.icosphere(3))
    A, B = VectorHeatSolver(mesh), VectorHeatSolver(mesh, intrinsic=False)
    assert A.intrinsic.n_flips == 0 and np.all(A.intrinsic.vertex_rotation == 0)
    src = [137, 200, 211]
    rng = np.random.default_rng(1)
    vec3 = rng.standard_normal((3, 3))

    U = mesh.V / np.linalg.norm(mesh.V, axis=1)[:, None]
    cap = U @ U.T < -0.9            # around a source's antipode its log map's direction is a tie (symmetry)

    def close(a, b, src=None):
        a, b = np.array(a), np.array(b)
        if src is not None:
            for k, v in enumerate(np.atleast_1d(src)):
                (a[k] if a.ndim == 3 else a)[cap[v]] = 0.0
                (b[k] if b.ndim == 3 else b)[cap[v]] = 0.0
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(np.abs(b).max(), 1.0))

    for strategy in heat.LOG_MAP_STRATEGIES:
        close(A.log_map(137, strategy=strategy), B.log_map(137, strategy=strategy), 137)
        close(A.log_maps(src, strategy=strategy), B.log_maps(src, strategy=strategy), src)
    close(A.transport(137, vec3[0]), B.transport(137, vec3[0]))
    close(A.transport(src, vec3), B.transport(src, vec3))
    close(A.transports(src, vec3), B.transports(src, vec3))
    close(A.geodesic_distance(src), B.geodesic_distance(src))
    close(A.geodesic_distances(src), B.geodesic_distances(src))
    close(A.extend_scalar(src, [1.0, 2.0, -1.0]), B.extend_scalar(src, [1.0, 2.0, -1.0]))
    close(heat.log_map(mesh, source=211), heat.log_map(mesh, source=211, intrinsic=False), 211)


def test_transport_on_a_flat_disk_is_constant_in_the_input_frames():
    """A flat surface: the transported vector is the source's, the same 3-D vector at every
    vertex, up to the discretisation (the rescaled angles of the boundary vertices, whose angle
    sums are not π, bend it: measured 4e-5 rad median, 4e-3 max inside, as on the input
    triangulation).  Where the intrinsic frames are turned against the input's by more than
    0.01 rad the result is as good, so the per-vertex rotation back is right.  Not Delaunay."""
    mesh = flat_jittered_disk()
    S = VectorHeatSolver(mesh)
    psi = np.abs(np.angle(np.exp(1j * S.intrinsic.vertex_rotation)))
    assert S.intrinsic.n_flips > 0 and psi.max() > 0.1
    s = _middle(mesh)
    v = np.array([0.3, -0.8, 0.0])
    inner = ~mesh.is_boundary_vertex
    X, Y, _ = torsion.laplacian.vertex_tangent_basis(mesh)
    exact = v @ X.T + 1j * (v @ Y.T)
    for z in (S.transport(s, v), S.transports([s], v[None])[0], S.transport([s], v[None])):
        err = np.abs(np.angle(z * np.conj(exact)))
        assert np.median(err[inner]) < 1e-4 and err[inner].max() < 1e-2 and err[psi > 0.01].max() < 1e-2
    g = heat.transport_tangent_vector(mesh, source=s, vector=v, as_3d=True)
    np.testing.assert_allclose(g[inner], np.tile(v, (inner.sum(), 1)), atol=1e-2)
    # the log map's directions in the source's input frame: x − s, to within the method's error
    X, Y, _ = torsion.laplacian.vertex_tangent_basis(mesh)
    exact = (mesh.V - mesh.V[s]) @ X[s] + 1j * ((mesh.V - mesh.V[s]) @ Y[s])
    ok = np.abs(exact) > 0.2 * np.abs(exact).max()
    B = VectorHeatSolver(mesh, intrinsic=False)
    for strategy in heat.LOG_MAP_STRATEGIES:       # measured (median rad): affine 3.8e-5, vector heat 0.038
        err = [np.median(np.abs(np.angle(_z(X.log_map(s, strategy=strategy))[ok] * np.conj(exact[ok]))))
               for X in (S, B)]
        assert err[0] < (0.05 if strategy == "vector_heat" else 1e-3) and err[0] < 1.2 * err[1], (strategy, err)


def test_transport_on_the_sphere_against_great_circles():
    """Unit sphere (jittered icosphere, flipped): the transport of a 3-D vector from p along the
    great circle to q is v − (v·q)/(1 + p·q) (p + q); ours, returned in the input frames and put
    in space, within a degree in the median, as on the input triangulation."""
    V, F = meshgen.jittered_icosphere(4, jitter=0.25, seed=2)
    mesh = torsion.Mesh(V / np.linalg.norm(V, axis=1)[:, None], F)
    s = 11
    p = mesh.V[s]
    v = np.cross(p, [0.3, 0.5, 0.8])
    q = mesh.V
    exact = v - (q @ v)[:, None] / (1.0 + q @ p)[:, None] * (p + q)
    ok = q @ p > -0.5
    errs = {}
    for intrinsic in (True, False):
        got = heat.transport_tangent_vector(mesh, source=s, vector=v, as_3d=True, intrinsic=intrinsic)
        cos = (got * exact).sum(1) / np.linalg.norm(got, axis=1) / np.linalg.norm(exact, axis=1)
        errs[intrinsic] = np.degrees(np.median(np.arccos(np.clip(cos[ok], -1, 1))))
    assert torsion.intrinsic_delaunay(mesh).n_flips > 0
    assert errs[True] < 1.0 and errs[False] < 1.0, errs


@pytest.mark.parametrize("strategy", heat.LOG_MAP_STRATEGIES)
def test_batched_rows_equal_one_source_queries_on_the_idt(strategy):
    mesh = _shared("camelhead.off")
    S = VectorHeatSolver(mesh)
    src = [5, 900, 5, 4000]
    rows = S.log_maps(src, strategy=strategy, chunk=3)
    # spread_blend: the batched solves differ from one-source ones in the last bit (1e-16), and
    # the upwind angle amplifies that where two upstream directions nearly cancel (the cut locus,
    # spread ς > 0.5 on camelhead: c_x = 1/|Σ A Ê| large): 3e-12 rad at one vertex of 11k
    tol = 1e-11 if strategy == "spread_blend" else 1e-12
    for k, s in enumerate(src):
        one = S.log_map(s, strategy=strategy)
        np.testing.assert_allclose(rows[k], one, rtol=0, atol=tol * np.abs(one).max())
    if strategy == "hybrid":
        D = S.geodesic_distances(src)
        vec = np.exp(1j * np.arange(4.0))
        Z = S.transports(src, vec)
        for k, s in enumerate(src):
            d = S.geodesic_distance(s)
            np.testing.assert_allclose(D[k], d, rtol=0, atol=1e-12 * d.max())
            np.testing.assert_allclose(Z[k], S.transport(s, vec[k]), rtol=0, atol=1e-12)


def test_log_map_parts_are_consistent_in_the_input_frames():
    """log = φ · R H̄ · H(s) (H(s) is the source's X axis in its input frame, e^{iψ_s}·1), the
    polar angle is arg log, and the parallel section H is the transport of 1."""
    mesh = _shared("spot.obj")
    S = VectorHeatSolver(mesh)
    s = _middle(mesh)
    out = S.log_map(s, strategy="vector_heat", return_parts=True)
    z = _z(out["log"])
    R, H = out["radial"], out["horizontal"]
    np.testing.assert_allclose(z, out["distance"] * R * np.conj(H) * H[s], atol=1e-12 * np.abs(z).max())
    ok = np.abs(z) > 0
    np.testing.assert_allclose(np.exp(1j * out["angle"][ok]), z[ok] / np.abs(z[ok]), atol=1e-9)
    np.testing.assert_allclose(H, S.transport(s, 1.0), atol=1e-12)
    aff = S.log_map(s, strategy="affine_local", return_parts=True)
    za = _z(aff["log"])
    np.testing.assert_allclose(za[ok], (aff["position"] * np.conj(aff["horizontal"]) * aff["horizontal"][s])[ok]
                               / np.abs(aff["horizontal"][ok]), atol=1e-9 * np.abs(za).max())


def test_torsion_on_the_idt():
    """A torsion potential u carries over exactly: the log map's polar angle turns by
    −(u(x) − u(s)), the transport by e^{i(u(x) − u(s))}; β = d0 u given as a 1-form on the
    input edges is carried along the traced edges exactly (the same results); a general β is
    integrated along them (:meth:`IntrinsicTriangulation.edge_form_from_input`)."""
    mesh = _shared("spot.obj")
    u = mesh.V[:, 0] * 3.0 - mesh.V[:, 2]
    s = _middle(mesh)
    plain, tw = VectorHeatSolver(mesh), VectorHeatSolver(mesh, torsion_potential=u)
    assert plain.intrinsic is tw.intrinsic                    # one triangulation, cached on the mesh
    z0, z1 = _z(plain.log_map(s, strategy="vector_heat")), _z(tw.log_map(s, strategy="vector_heat"))
    ok = np.abs(z0) > 0
    np.testing.assert_allclose(z1[ok], (z0 * np.exp(-1j * (u - u[s])))[ok], atol=1e-9 * np.abs(z0).max())
    np.testing.assert_allclose(tw.transport(s, 1j), plain.transport(s, 1j) * np.exp(1j * (u - u[s])), atol=1e-10)
    beta = torsion.d0(mesh) @ u
    form = VectorHeatSolver(mesh, torsion=beta)
    np.testing.assert_allclose(form.beta, torsion.d0(form.mesh) @ u, atol=1e-12 * np.abs(beta).max())
    np.testing.assert_allclose(_z(form.log_map(s, strategy="vector_heat")), z1, atol=1e-8 * np.abs(z1).max())
    g = np.random.default_rng(0).standard_normal(mesh.nE) * 0.1             # not closed
    G = VectorHeatSolver(mesh, torsion=g)
    np.testing.assert_allclose(G.beta, G.intrinsic.edge_form_from_input(g))
    assert np.isfinite(G.log_map(s, strategy="vector_heat")).all()
    same = VectorHeatSolver(mesh, torsion=torsion.IntrinsicForm(G.beta, G.intrinsic))
    np.testing.assert_array_equal(same.beta, G.beta)
    with pytest.raises(torsion.InputError):
        VectorHeatSolver(mesh, torsion=torsion.IntrinsicForm(G.beta, G.intrinsic), intrinsic=False)


def test_degenerate_and_metric_only_input():
    """A zero-area face (a vertex moved onto the midpoint of the opposite edge) is mollified and
    the log map runs, finite; a metric-only mesh (Mesh.from_lengths) is flipped intrinsically like
    an embedded one, with the same results (its input frames are built the same way)."""
    deg = _zero_area_sphere()
    S = VectorHeatSolver(deg)
    assert S.intrinsic.mollified_by > 0 or deg.mollified_by > 0
    for strategy in heat.LOG_MAP_STRATEGIES:
        lm = S.log_map(0, strategy=strategy)
        assert np.isfinite(lm).all() and lm.shape == (deg.nV, 2)
    assert np.isfinite(S.geodesic_distance(0)).all() and np.isfinite(S.transport(0, 1.0)).all()
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=5))
    ml = torsion.Mesh.from_lengths(m.F, m.edge_lengths)
    A, B = VectorHeatSolver(m), VectorHeatSolver(ml)
    assert B.intrinsic.input is ml and B.intrinsic.n_flips == A.intrinsic.n_flips > 0
    for strategy in heat.LOG_MAP_STRATEGIES:
        a, b = A.log_map(3, strategy=strategy), B.log_map(3, strategy=strategy)
        np.testing.assert_allclose(b, a, atol=1e-9 * np.abs(a).max(), err_msg=strategy)
    np.testing.assert_allclose(B.transport(3, 1.0 + 1j), A.transport(3, 1.0 + 1j), atol=1e-9)
    with pytest.raises(torsion.TorsionError):
        B.transport(3, [1.0, 0.0, 0.0])                        # a 3-D vector needs positions


def test_geodesic_distance_on_the_idt_against_the_exact_sphere():
    """Heat-method distance on jittered unit spheres, on the intrinsic Delaunay triangulation:
    below 1% median at level 5 and improving under refinement (measured 1.6%, 1.1%, 0.94% at
    levels 3–5; the input triangulation 1.8%, 1.2%, 0.88%)."""
    errs = []
    for level in (3, 5):
        V, F = meshgen.jittered_icosphere(level, jitter=0.25, seed=1)
        m = torsion.Mesh(V, F)
        U = V / np.linalg.norm(V, axis=1)[:, None]
        d = heat.geodesic_distance(m, sources=0)
        exact = np.arccos(np.clip(U @ U[0], -1, 1))
        far = exact > 0.2
        errs.append(np.median(np.abs(d[far] - exact[far]) / exact[far]))
    assert errs[1] < 0.01 and errs[1] < 0.7 * errs[0], errs


def test_vertex_rotation_at_a_few_vertices_equals_the_full_one():
    """The log map's shortcut (ψ at its sources only) gives the full per-vertex rotation bit
    for bit — on the first call from the vertices' fans alone, on later calls from per-mesh
    tables — on a closed mesh, a boundary mesh, a mollified one and a metric-only one, and with
    the input's tables already filled."""
    disk = flat_jittered_disk()
    meshes = [_shared("camelhead.off"), disk, _zero_area_sphere(),
              torsion.Mesh.from_lengths(disk.F, disk.edge_lengths)]
    for m in meshes:
        v = np.r_[np.arange(m.nV), 3, 3]
        T = torsion.intrinsic_delaunay(m)
        first, later = T.vertex_rotation_at(v), T.vertex_rotation_at(v[::-1])
        full = torsion.intrinsic_delaunay(m).vertex_rotation
        np.testing.assert_array_equal(first, full[v])
        np.testing.assert_array_equal(later, full[v[::-1]])
        np.testing.assert_array_equal(torsion.intrinsic_delaunay(m).vertex_rotation_at(v[::-1]), full[v[::-1]])
