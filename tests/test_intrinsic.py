"""Intrinsic Delaunay triangulations (torsion.intrinsic): stable triangle geometry, mollification,
flips against libigl, invariants, signposts and the correspondence with the input surface.

Delaunay tolerance: an interior edge counts as Delaunay when
cot θ_k + cot θ_l ≥ −1e-12 (1 + |cot θ_k| + |cot θ_l|) (``torsion.intrinsic.DELAUNAY_TOL``).
"""
from __future__ import annotations

import warnings
from decimal import Decimal, getcontext
from fractions import Fraction

import igl
import numpy as np
import pytest

import torsion
from torsion import meshgen
from torsion.intrinsic import DELAUNAY_TOL, mollify_lengths
from torsion.metric import MOLLIFY_FACTOR as MOLLIFY_RELATIVE
from torsion.intrinsic.lengths import corner_tan_half, cot_from_tan_half, tan_half_angle

from conftest import CLEAN_SHARED, flat_jittered_disk, shared_mesh_path

SHARED = sorted(CLEAN_SHARED)


def _mesh(V, F, name="mesh"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.Mesh(V, F, name=name)


def _jsphere(level, seed, jitter=0.25):
    return _mesh(*meshgen.jittered_icosphere(level, jitter=jitter, seed=seed), name=f"jsphere{level}-{seed}")


_CACHE: dict = {}


def _shared(name):
    if name not in _CACHE:
        m = torsion.load_mesh(shared_mesh_path(name))
        _CACHE[name] = (m, torsion.intrinsic_delaunay(m))
    return _CACHE[name]


def _cot_weights(lengths, F, edges):
    """cot θ_k + cot θ_l per edge from the lengths alone (independent of the flip bookkeeping)."""
    L = lengths[edges]
    cot = cot_from_tan_half(corner_tan_half(L))            # at corner c; opposite slot (c+1) % 3
    cot_opp = cot[:, [2, 0, 1]].ravel()                     # slot c's opposite corner is (c+2) % 3
    w = np.bincount(edges.ravel(), weights=cot_opp, minlength=len(lengths))
    s = np.bincount(edges.ravel(), weights=np.abs(cot_opp), minlength=len(lengths))
    return w, 1.0 + s


def _interior(it):
    return np.bincount(it.edges.ravel(), minlength=it.nE) == 2


def _kahan_area(L):
    a, b, c = (np.sort(L, axis=1)[:, ::-1]).T
    return 0.25 * np.sqrt((a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c)))


# ------------------------------------------------------------------------------ Kahan
def _exact_tan_half(a, b, c):
    """tan(C/2) = √((s−a)(s−b)/(s(s−c))) from the exact binary values of the lengths (rational
    arithmetic, 40-digit square root)."""
    getcontext().prec = 40
    a, b, c = Fraction(a), Fraction(b), Fraction(c)
    s = (a + b + c) / 2
    q = (s - a) * (s - b) / (s * (s - c))
    return float(Decimal(q.numerator).sqrt() / Decimal(q.denominator).sqrt())


def test_kahan_half_angle_is_accurate_on_needles_and_slivers():
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(300):
        a, b = 1.0, rng.uniform(0.5, 1.0)
        kind = rng.integers(3)
        if kind == 0:                         # needle: a tiny third side
            c = (a - b) + 10.0 ** -rng.uniform(3, 12) * (a - b + 1e-3)
        elif kind == 1:                       # sliver: the third side nearly a + b
            c = (a + b) * (1 - 10.0 ** -rng.uniform(4, 14))
        else:
            c = rng.uniform(a - b, a + b)
        if not (c < a + b and a < b + c and b < a + c):
            continue
        rows.append((a, b, c))
    a, b, c = np.array(rows).T
    t = tan_half_angle(a, b, c)
    ref = np.array([_exact_tan_half(*r) for r in rows])
    rel = np.abs(t - ref) / ref
    assert rel.max() < 2e-14, rel.max()
    # the law of cosines on the same triangles is far off (the test can fail)
    C = np.arccos(np.clip((a * a + b * b - c * c) / (2 * a * b), -1, 1))
    rel_cos = np.abs(np.tan(C / 2) - ref) / ref
    assert rel_cos.max() > 1e-6


def test_corner_angles_from_lengths_match_the_embedded_mesh(meshes):
    m = meshes("jsphere")
    th = 2 * np.arctan(corner_tan_half(m.he_lengths))
    assert np.abs(th - m.corner_angles).max() < 1e-13


# ------------------------------------------------------------------------------ mollification
def test_mollification_gives_margin_eps_and_delta_is_minimal():
    # a zero-area face (a vertex on the midpoint of the opposite edge), a coincident-vertex face
    # (a zero-length edge) and a good face, as halfedge lengths of three faces of one edge set
    lengths = np.array([1.0, 0.5, 0.5, 0.0, 0.7, 0.7, 0.8, 0.9, 1.0])
    he_edge = np.arange(9)
    L, delta = mollify_lengths(lengths, he_edge)
    eps = MOLLIFY_RELATIVE * lengths.mean()
    margins = []
    for f in range(3):
        x = L[3 * f:3 * f + 3]
        margins += [x[0] + x[1] - x[2], x[1] + x[2] - x[0], x[2] + x[0] - x[1]]
    assert min(margins) >= eps * (1 - 1e-9)
    assert abs(min(margins) - eps) < 1e-12                   # δ is the smallest shift that does it
    np.testing.assert_allclose(L - lengths, delta)
    assert delta == pytest.approx(eps - 0.0, rel=1e-9)       # the worst corner had margin 0


def test_no_mollification_on_a_good_mesh(meshes):
    m = meshes("torus")
    L, delta = mollify_lengths(m.edge_lengths, m.he_edge)
    assert delta == 0.0 and np.array_equal(L, m.edge_lengths)
    it = torsion.intrinsic_delaunay(m)
    assert it.mollified_by == 0.0


def test_mollify_false_refuses_a_numerically_degenerate_face():
    # accepted by Mesh (double area 2e-11 ℓ² > 1e-12 ℓ²), but its lengths round to a + b = c
    V = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-11, 0], [0.5, -1, 0]], float)
    F = np.array([[0, 1, 2], [0, 3, 1]])
    m = _mesh(V, F)
    with pytest.raises(torsion.MeshError) as ei:
        torsion.intrinsic_delaunay(m, mollify=False)
    assert ei.value.kind == "degenerate_face" and "face 0" in str(ei.value) and "\n" not in str(ei.value)
    it = torsion.intrinsic_delaunay(m)                         # mollified: runs, δ > 0
    assert it.mollified_by > 0 and it.is_delaunay
    eps = MOLLIFY_RELATIVE * m.edge_lengths.mean()
    L = it.lengths[it.edges]
    assert (np.minimum.reduce([L[:, 0] + L[:, 1] - L[:, 2], L[:, 1] + L[:, 2] - L[:, 0],
                               L[:, 2] + L[:, 0] - L[:, 1]]) > 0.5 * eps).all()


# ------------------------------------------------------------------------------ Delaunay
def _check_delaunay_and_invariants(m, it):
    inner = _interior(it)
    w, scale = _cot_weights(it.lengths, it.F, it.edges)
    assert it.is_delaunay
    assert (w[inner] >= -DELAUNAY_TOL * scale[inner]).all(), w[inner].min()
    # angle sums Θ_i and the total area are the input's (flips are isometries)
    th = 2 * np.arctan(corner_tan_half(it.lengths[it.edges]))
    Theta = np.bincount(it.F.ravel(), weights=th.ravel(), minlength=m.nV)
    L0 = m.edge_lengths + it.mollified_by
    th0 = 2 * np.arctan(corner_tan_half(L0[m.he_edge].reshape(-1, 3)))
    Theta0 = np.bincount(m.F.ravel(), weights=th0.ravel(), minlength=m.nV)
    assert np.abs(Theta - Theta0).max() < 1e-12 * max(1.0, Theta0.max())
    A, A0 = _kahan_area(it.lengths[it.edges]).sum(), _kahan_area(L0[m.he_edge].reshape(-1, 3)).sum()
    assert abs(A - A0) <= 1e-12 * A0
    # a valid Δ-complex: every edge has 1 or 2 slots, twins run opposite ways
    slots = np.bincount(it.edges.ravel(), minlength=it.nE)
    assert set(np.unique(slots)) <= {1, 2} and (slots == 1).sum() == m.is_boundary_edge.sum()
    tri = it._tri
    tw = tri.twin()
    Ff = it.F.ravel()
    nxt = (np.arange(3 * it.nF).reshape(-1, 3)[:, [1, 2, 0]]).ravel()
    has = tw >= 0
    assert np.array_equal(Ff[tw[has]], Ff[nxt[has]]) and np.array_equal(tw[tw[has]], np.flatnonzero(has))
    assert it.nV - it.nE + it.nF == m.euler_characteristic


@pytest.mark.parametrize("name", ["jsphere", "torus", "disk", "annulus", "genus2", "quadratic"])
def test_delaunay_and_invariants_on_generated_meshes(meshes, name):
    m = meshes(name)
    _check_delaunay_and_invariants(m, torsion.intrinsic_delaunay(m))


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED)
def test_delaunay_and_invariants_on_shared_meshes(name):
    m, it = _shared(name)
    _check_delaunay_and_invariants(m, it)
    if it.n_flips == 0:                          # already Delaunay (eight, bumpy-cube): the identity
        assert np.array_equal(it.F, m.F) and np.array_equal(it.E, m.E)
        assert np.abs(it.vertex_rotation).max() < 1e-12 and len(it.trace_edges().crossing_edge) == 0


def _libigl_L(m, it):
    Li = igl.cotmatrix_intrinsic(it.lengths[it.edges][:, [1, 2, 0]], np.asarray(it.F)).tocsr()
    Lr, _, _ = igl.intrinsic_delaunay_cotmatrix(m.V, np.asarray(m.F))
    return Li, Lr.tocsr()


@pytest.mark.parametrize("level,seed", [(3, 1), (4, 2), (4, 3)])
def test_laplacian_equals_libigl_on_jittered_spheres(level, seed):
    m = _jsphere(level, seed)
    it = torsion.intrinsic_delaunay(m)
    assert it.n_flips > 0
    Li, Lr = _libigl_L(m, it)
    assert abs(Li - Lr).max() <= 1e-12 * abs(Lr).max()


#: shared meshes where libigl's own flips lose digits: flips of flips next to a vertex of degree
#: 2 (a 1e-10 relative difference in a length), where our lengths are checked against the 3-D
#: length of their traces instead
LIBIGL_LOSES_DIGITS = {"camelhead.off": 1e-8, "chassis-upright.off": 1e-8}


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED)
def test_laplacian_equals_libigl_on_shared_meshes(name):
    m, it = _shared(name)
    Li, Lr = _libigl_L(m, it)
    tol = LIBIGL_LOSES_DIGITS.get(name, 1e-12)
    assert abs(Li - Lr).max() <= tol * abs(Lr).max()


def test_a_delaunay_mesh_needs_no_flip_and_maps_to_itself():
    m = _mesh(*meshgen.icosphere(3))
    it = torsion.intrinsic_delaunay(m)
    assert it.n_flips == 0 and it.rounds == 0 and it.is_delaunay
    assert np.array_equal(it.F, m.F) and np.array_equal(it.E, m.E)
    np.testing.assert_allclose(it.lengths, m.edge_lengths, rtol=0, atol=0)
    np.testing.assert_allclose(it.vertex_rotation, 0.0, atol=1e-12)
    rng = np.random.default_rng(3)
    f = rng.integers(m.nF, size=500)
    b = rng.dirichlet([1, 1, 1], size=500)
    loc = it.locate(f, b)
    assert np.array_equal(loc.face, f)
    np.testing.assert_allclose(loc.bary, b, atol=1e-12)
    np.testing.assert_allclose(loc.rotation, 0.0, atol=1e-12)
    tr = it.trace_edges()
    assert len(tr.crossing_edge) == 0 and len(tr.traced) == 0
    beta = rng.normal(size=m.nE)
    np.testing.assert_array_equal(it.edge_form_from_input(beta), beta)


# ------------------------------------------------------------------------------ tracing
def _polyline_lengths(tr, nE):
    seg = np.linalg.norm(np.diff(tr.nodes, axis=0), axis=1)
    no = tr.node_offsets
    keep = np.ones(len(seg), bool)
    keep[no[1:-1] - 1] = False                            # the jumps between consecutive polylines
    owner = np.repeat(np.arange(nE), np.diff(no) - 1)
    return np.bincount(owner, weights=seg[keep], minlength=nE)


def _check_traces(m, it):
    tr = it.trace_edges()
    ml = m.mean_edge_length
    assert tr.end_error.max() <= 1e-8 * ml, tr.end_error.max() / ml
    assert tr.angle_error.max() <= 1e-8
    # an independent check of the flipped lengths: the 3-D length of each traced path (not on a
    # mollified mesh, whose metric is not the embedding's: a segment across a zero-area face is
    # ~√(δ ℓ) longer in the mollified metric than in 3-D)
    if it.mollified_by == 0:
        L3 = _polyline_lengths(tr, it.nE)
        assert np.abs(L3 - it.lengths).max() <= 1e-10 * it.lengths.max()
    t = tr.crossing_t
    assert ((t >= 0) & (t <= 1)).all()
    assert np.array_equal(tr.E, it.E)
    return tr


@pytest.mark.parametrize("name", ["jsphere", "genus2", "quadratic", "annulus"])
def test_traced_edges_end_at_their_heads(meshes, name):
    m = meshes(name)
    _check_traces(m, torsion.intrinsic_delaunay(m))


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED)
def test_traced_edges_end_at_their_heads_on_shared_meshes(name):
    m, it = _shared(name)
    tr = _check_traces(m, it)
    assert len(tr.traced) == int(it.flipped.sum())


@pytest.mark.shared
def test_multi_edges_of_a_delta_complex_are_traced():
    m, it = _shared("camelhead.off")
    key = np.sort(it.E, axis=1)
    _, counts = np.unique(key, axis=0, return_counts=True)
    assert (counts > 1).sum() >= 1                           # two edges between the same two vertices
    _check_traces(m, it)


# ------------------------------------------------------------------------------ points
def _points(m, bary, faces):
    return np.einsum("nk,nkd->nd", bary, m.V[m.F[faces]])


def _check_round_trip(m, it, n=3000, seed=0):
    rng = np.random.default_rng(seed)
    f = rng.integers(m.nF, size=n)
    b = rng.dirichlet([1, 1, 1], size=n)
    # plus every input vertex, as a corner of each of its faces
    f = np.concatenate([f, np.arange(m.nF).repeat(3)])
    b = np.concatenate([b, np.tile(np.eye(3), (m.nF, 1))])
    loc = it.locate(f, b)
    assert loc.ok.all()
    assert (loc.bary >= -1e-12).all() and np.abs(loc.bary.sum(1) - 1).max() < 1e-12
    back = it.locate_on_input(loc.face, loc.bary)
    assert back.ok.all()
    err = np.linalg.norm(_points(m, back.bary, back.face) - _points(m, b, f), axis=1)
    assert err.max() <= 1e-9 * m.mean_edge_length, err.max() / m.mean_edge_length
    # rotations compose to the identity where the point came back into the same face
    same = back.face == f
    same[n:] = False                                          # a vertex may come back in any of its faces
    d = np.mod(loc.rotation + back.rotation + np.pi, 2 * np.pi) - np.pi
    assert same[:n].mean() > 0.99 and np.abs(d[same]).max() < 1e-9
    np.testing.assert_allclose(it.input_points(loc.face, loc.bary), _points(m, b, f), atol=1e-9 * m.mean_edge_length)


@pytest.mark.parametrize("name", ["jsphere", "genus2", "disk"])
def test_locate_round_trips(meshes, name):
    m = meshes(name)
    _check_round_trip(m, torsion.intrinsic_delaunay(m))


@pytest.mark.shared
@pytest.mark.parametrize("name", ["spot.obj", "camelhead.off", "chassis-upright.off"])
def test_locate_round_trips_on_shared_meshes(name):
    m, it = _shared(name)
    _check_round_trip(m, it, n=2000)


def _check_unchanged_faces_shortcut(m, it, n=3000, seed=5):
    """Points in the faces a flip never touched are answered without tracing: the same as the
    traced answer (a second triangulation told that no face is unchanged traces them all)."""
    keep = it.unchanged_faces
    assert 0.5 < keep.mean() < 1.0                            # both paths are taken
    assert np.array_equal(it.F[keep], m.F[keep])
    traced = torsion.intrinsic_delaunay(m)
    traced.__dict__["unchanged_faces"] = np.zeros(it.nF, bool)
    rng = np.random.default_rng(seed)
    f = rng.integers(m.nF, size=n)
    b = rng.dirichlet([1, 1, 1], size=n)
    for fast, slow in ((it.locate, traced.locate), (it.locate_on_input, traced.locate_on_input)):
        a, c = fast(f, b), slow(f, b)
        assert a.ok.all() and c.ok.all()
        assert np.array_equal(a.face, c.face)
        np.testing.assert_allclose(a.bary, c.bary, rtol=0, atol=1e-12)
        d = np.mod(a.rotation - c.rotation + np.pi, 2 * np.pi) - np.pi
        assert np.abs(d).max() < 1e-12
        inside = keep[f]
        assert np.array_equal(a.face[inside], f[inside]) and not a.rotation[inside].any()


@pytest.mark.parametrize("name", ["jsphere", "genus2", "flat"])
def test_unchanged_faces_are_located_without_tracing(meshes, name):
    m = flat_jittered_disk() if name == "flat" else meshes(name)
    _check_unchanged_faces_shortcut(m, torsion.intrinsic_delaunay(m))


@pytest.mark.shared
def test_unchanged_faces_are_located_without_tracing_on_a_shared_mesh():
    m, it = _shared("spot.obj")
    _check_unchanged_faces_shortcut(m, it)


def test_locate_on_a_flat_mesh_matches_planar_geometry():
    """On a planar mesh intrinsic edges are straight segments: barycentric coordinates are the
    planar ones in the intrinsic triangle and the rotation is the angle between the face frames'
    first edges."""
    m = flat_jittered_disk()
    it = torsion.intrinsic_delaunay(m)
    assert it.n_flips > 5
    P = m.V[:, :2]
    rng = np.random.default_rng(1)
    f = rng.integers(m.nF, size=2000)
    b = rng.dirichlet([1, 1, 1], size=2000)
    loc = it.locate(f, b)
    x = np.einsum("nk,nkd->nd", b, P[m.F[f]])
    T = P[it.F[loc.face]]                                   # intrinsic triangles, straight in the plane
    np.testing.assert_allclose(np.einsum("nk,nkd->nd", loc.bary, T), x, atol=1e-12)

    def first_edge_angle(Q):
        d = Q[:, 1] - Q[:, 0]
        return np.arctan2(d[:, 1], d[:, 0])
    expected = first_edge_angle(P[m.F[f]]) - first_edge_angle(T)
    d = np.mod(loc.rotation - expected + np.pi, 2 * np.pi) - np.pi
    assert np.abs(d).max() < 1e-12
    # vertex tangent spaces: Θ = 2π inside, so the rotation is the angle between the reference edges
    ref_in = np.full(m.nV, 3 * m.nF)
    ref_it = np.full(m.nV, 3 * m.nF)
    np.minimum.at(ref_in, m.F.ravel(), np.arange(3 * m.nF))
    np.minimum.at(ref_it, it.F.ravel(), np.arange(3 * it.nF))
    inner = ~m.is_boundary_vertex

    def slot_dir(F, h):
        a, b = F.ravel()[h], F.reshape(-1, 3)[h // 3, (h % 3 + 1) % 3]
        d = P[b] - P[a]
        return np.arctan2(d[:, 1], d[:, 0])
    exp_rot = slot_dir(it.F, ref_it[inner]) - slot_dir(m.F, ref_in[inner])
    d = np.mod(it.vertex_rotation[inner] - exp_rot + np.pi, 2 * np.pi) - np.pi
    assert np.abs(d).max() < 1e-12
    assert np.abs(it.vertex_rotation[~inner]).max() < 1e-12   # boundary references never flip


def test_points_on_intrinsic_edges_lie_on_their_traces(meshes):
    m = meshes("jsphere")
    it = torsion.intrinsic_delaunay(m)
    tr = it.trace_edges()
    e = tr.traced[:200]
    slot = np.array([np.flatnonzero(it.edges.ravel() == x).min() for x in e])
    f, c = slot // 3, slot % 3
    s = 0.37
    b = np.zeros((len(e), 3))
    b[np.arange(len(e)), c] = 1 - s
    b[np.arange(len(e)), (c + 1) % 3] = s
    P = it.input_points(f, b)
    for k, x in enumerate(e):                                 # the point at arclength s ℓ along the polyline
        Q = tr.polyline(x)
        seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
        cs = np.r_[0, np.cumsum(seg)]
        j = np.searchsorted(cs, s * it.lengths[x]) - 1
        u = (s * it.lengths[x] - cs[j]) / seg[j]
        target = Q[j] + u * (Q[j + 1] - Q[j])
        assert np.linalg.norm(P[k] - target) < 1e-10


# ------------------------------------------------------------------------------ forms and vectors
@pytest.mark.parametrize("name", ["jsphere", "genus2", "annulus"])
def test_exact_forms_transfer_exactly(meshes, name):
    m = meshes(name)
    it = torsion.intrinsic_delaunay(m)
    u = np.random.default_rng(4).normal(size=m.nV)
    beta = u[m.E[:, 1]] - u[m.E[:, 0]]
    got = it.edge_form_from_input(beta)
    assert np.abs(got - (u[it.E[:, 1]] - u[it.E[:, 0]])).max() < 1e-12
    # never-flipped edges carry their own value, and the transfer is linear
    keep = ~it.flipped
    sign = np.where(it.E[keep, 0] == m.E[keep, 0], 1.0, -1.0)
    g = np.random.default_rng(5).normal(size=m.nE)
    np.testing.assert_allclose(it.edge_form_from_input(g)[keep], sign * g[keep], atol=1e-15)
    np.testing.assert_allclose(it.edge_form_from_input(2 * g + beta), 2 * it.edge_form_from_input(g) + got,
                               atol=1e-12)


def test_vertex_vectors_round_trip_exactly(meshes):
    m = meshes("genus2")
    it = torsion.intrinsic_delaunay(m)
    z = np.random.default_rng(6).normal(size=(m.nV, 3)) @ np.array([1, 1j, 0.5])
    back = it.vertex_vectors_from_input(it.vertex_vectors_to_input(z))
    assert np.abs(back - z).max() < 1e-15 * np.abs(z).max() * 4
    Z = np.stack([z, 2 * z], axis=1)
    np.testing.assert_allclose(it.vertex_vectors_to_input(Z)[:, 1], 2 * it.vertex_vectors_to_input(z))
    np.testing.assert_allclose(np.abs(it.vertex_vectors_to_input(z)), np.abs(z))


def test_locate_beyond_one_edge_matches_planar_geometry():
    """A point of a face's plane beyond one of its edges (one negative barycentric coordinate, e.g.
    the circumcentre of an obtuse face) is reached by the straight line from the opposite corner:
    on a planar mesh that is the planar point, in both directions, and the frame rotation is the
    angle between the two faces' first edges."""
    m = flat_jittered_disk()
    it = torsion.intrinsic_delaunay(m)
    P = m.V[:, :2]

    def first_edge_angle(Q):
        d = Q[:, 1] - Q[:, 0]
        return np.arctan2(d[:, 1], d[:, 0])

    for src_F, locate, dst_F in ((it.F, it.locate_on_input, m.F), (m.F, it.locate, it.F)):
        th = it.mesh.corner_angles if src_F is it.F else m.corner_angles
        w = np.sin(2 * th)
        w /= w.sum(1, keepdims=True)                          # circumcentres
        f = np.flatnonzero((w < -1e-6).any(1))               # obtuse faces: beyond one edge
        assert len(f) > 10
        x = np.einsum("nk,nkd->nd", w[f], P[src_F[f]])
        loc = locate(f, w[f])
        inside = np.linalg.norm(x, axis=1) < 0.9 * np.linalg.norm(P, axis=1).max()
        assert loc.ok[inside].all()
        ok = loc.ok
        y = np.einsum("nk,nkd->nd", loc.bary[ok], P[dst_F[loc.face[ok]]])
        np.testing.assert_allclose(y, x[ok], atol=1e-12)
        assert (loc.bary[ok] >= -1e-12).all()
        d = loc.rotation[ok] - (first_edge_angle(P[src_F[f[ok]]]) - first_edge_angle(P[dst_F[loc.face[ok]]]))
        assert np.abs(np.mod(d + np.pi, 2 * np.pi) - np.pi).max() < 1e-12
    with pytest.raises(torsion.InputError, match="at most one"):
        it.locate_on_input([0], [[1.5, -0.25, -0.25]])


# ------------------------------------------------------------------------------ bad input
def test_bad_arguments_are_input_errors(meshes):
    m = meshes("jsphere")
    it = torsion.intrinsic_delaunay(m)
    with pytest.raises(torsion.InputError):
        torsion.intrinsic_delaunay(m, m.F)
    with pytest.raises(torsion.InputError, match="out of range"):
        it.locate([m.nF], [[1, 0, 0]])
    with pytest.raises(torsion.InputError, match="sum to 1"):
        it.locate([0], [[1, 1, 0]])
    with pytest.raises(torsion.InputError):
        it.vertex_vectors_to_input(np.zeros(m.nV + 1))
    with pytest.raises(torsion.InputError):
        it.edge_form_from_input(np.zeros(m.nE - 1))


# ------------------------------------------------------------------------------ the metric-only mesh
def _check_mesh(m, it):
    im = it.mesh
    assert not im.has_positions and (im.nV, im.nE, im.nF) == (m.nV, m.nE, m.nF)
    assert im.euler_characteristic == m.euler_characteristic and im.genus == m.genus
    assert np.array_equal(im.E, it.E) and np.array_equal(im.he_edge.reshape(-1, 3), it.edges)
    np.testing.assert_allclose(im.angle_sums, m.angle_sums, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(im.face_areas.sum(), m.face_areas.sum(), rtol=1e-12)
    # every interior cotan weight ≥ 0: no negative circumcentric dual edge area (a cocircular tie
    # gives 0; a boundary edge opposite an obtuse angle keeps its negative half, as in any
    # intrinsic Delaunay triangulation without refinement)
    q = torsion.dec.dual_quantities(im, "circumcentric")
    scale = m.mean_edge_length ** 2
    inner = ~im.is_boundary_edge
    assert (q.A_star[inner] < -1e-12 * scale).sum() == 0
    return q


@pytest.mark.parametrize("name", ["jsphere", "torus", "annulus"])
def test_intrinsic_mesh_is_delaunay_and_metric(meshes, name):
    _check_mesh(meshes(name), torsion.intrinsic_delaunay(meshes(name)))


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED)
def test_no_negative_circumcentric_dual_areas_on_shared_meshes(name):
    m, it = _shared(name)
    _check_mesh(m, it)
    assert it.stats["self_loops"] == 0


def _transport_both_ways(m, it):
    """z at the tail of every never-flipped edge, moved to the head in the intrinsic tangent
    spaces then converted, against converted then moved in the input's (torsion.laplacian)."""
    from torsion import laplacian as lap
    keep = np.flatnonzero(~it.flipped)
    a_in, b_in = lap.vertex_edge_angles(m)
    a_it, b_it = lap.vertex_edge_angles(it.mesh)
    same = it.E[keep, 0] == m.E[keep, 0]
    # angles of i→j at i and of j→i at j, with (i, j) the input's orientation
    th_ij_it = np.where(same, a_it[keep], b_it[keep])
    th_ji_it = np.where(same, b_it[keep], a_it[keep])
    rho_it = th_ji_it + np.pi - th_ij_it
    rho_in = b_in[keep] + np.pi - a_in[keep]
    i, j = m.E[keep, 0], m.E[keep, 1]
    R = it.vertex_rotation
    d = np.mod(rho_it + R[j] - (R[i] + rho_in) + np.pi, 2 * np.pi) - np.pi
    return np.abs(d).max()


@pytest.mark.parametrize("name", ["jsphere", "genus2", "quadratic"])
def test_vertex_vectors_agree_with_transport_along_shared_edges(meshes, name):
    m = meshes(name)
    it = torsion.intrinsic_delaunay(m)
    assert it.n_flips > 0
    assert _transport_both_ways(m, it) < 1e-10


@pytest.mark.shared
@pytest.mark.parametrize("name", ["camelhead.off", "chassis-upright.off"])
def test_vertex_vectors_agree_with_transport_on_shared_meshes(name):
    m, it = _shared(name)
    assert _transport_both_ways(m, it) < 1e-9


def test_vertex_rotation_is_the_traced_direction_of_the_reference_edge(meshes):
    """The input's rescaled polar angle (torsion.laplacian) of the first segment of the trace of
    each vertex's intrinsic reference edge equals :attr:`vertex_rotation`."""
    from torsion import laplacian as lap
    m = meshes("jsphere")
    it = torsion.intrinsic_delaunay(m)
    tr = it.trace_edges()
    h = np.full(m.nV, 3 * m.nF)
    np.minimum.at(h, it.F.ravel(), np.arange(3 * it.nF))      # the intrinsic reference slots (interior)
    e = it.edges.ravel()[h]
    out = it.E[e, 0] == np.arange(m.nV)                          # the trace leaves the vertex (not a loop)
    v = np.flatnonzero(out & it.flipped[e])
    assert len(v) > 5
    psi0 = lap.vertex_corner_angles(m)
    Phi = m.angle_sums
    got = []
    for x in v:
        k = tr.piece_offsets[e[x]]
        f = tr.piece_face[k]
        c = int(np.argmax(tr.piece_from[k]))                     # the corner the trace leaves from
        assert m.F[f, c] == x
        P = tr.polyline(e[x])
        d = P[1] - P[0]
        u = m.V[m.F[f, (c + 1) % 3]] - m.V[x]
        ang = np.arctan2(np.linalg.norm(np.cross(u, d)), u @ d)
        got.append(psi0[f, c] + ang * 2 * np.pi / Phi[x])
    d = np.mod(np.array(got) - it.vertex_rotation[v] + np.pi, 2 * np.pi) - np.pi
    assert np.abs(d).max() < 1e-9


# ------------------------------------------------------------------------------ degenerate input
def _zero_area(V, F, f=0):
    """Move the third vertex of face f onto the midpoint of the opposite edge."""
    V = V.copy()
    a, b, c = F[f]
    V[c] = 0.5 * (V[a] + V[b])
    return V


@pytest.mark.parametrize("kind", ["zero_area", "coincident"])
def test_degenerate_faces_are_mollified_and_run(kind):
    V, F = meshgen.jittered_icosphere(3, jitter=0.2, seed=4)
    if kind == "zero_area":
        V = _zero_area(V, F, 17)
    else:
        V = V.copy()
        V[F[17, 1]] = V[F[17, 0]]                          # two vertices at one point
    with pytest.raises(torsion.MeshError):
        torsion.intrinsic_delaunay(V, F, mollify=False)
    it = torsion.intrinsic_delaunay(V, F)
    m = it.input
    assert it.mollified_by > 0 and it.is_delaunay
    eps = MOLLIFY_RELATIVE * (m.edge_lengths - it.mollified_by).mean()
    L = it.lengths[it.edges]
    margin = np.minimum.reduce([L[:, 0] + L[:, 1] - L[:, 2], L[:, 1] + L[:, 2] - L[:, 0], L[:, 2] + L[:, 0] - L[:, 1]])
    assert margin.min() >= eps * (1 - 1e-6)
    assert it.mesh.nF == len(F)                              # no face removed, no vertex moved
    _check_traces(m, it)
    _check_round_trip(m, it, n=500)
    u = np.random.default_rng(0).normal(size=m.nV)
    got = it.edge_form_from_input(u[m.E[:, 1]] - u[m.E[:, 0]])
    assert np.abs(got - (u[it.E[:, 1]] - u[it.E[:, 0]])).max() < 1e-12


@pytest.mark.shared
def test_a_shared_mesh_with_a_zero_area_face_runs():
    m0 = torsion.load_mesh(shared_mesh_path("spot.obj"))
    V = _zero_area(np.array(m0.V), np.array(m0.F), 100)
    it = torsion.intrinsic_delaunay(V, m0.F)
    assert it.mollified_by > 0 and it.is_delaunay and it.mesh.nF == m0.nF
    _check_traces(it.input, it)


# ------------------------------------------------------------------------------ self-loops
SPIKY_TETRAHEDRON = (np.array([[-0.2754976274451002, 0.3370358517868393, -1.359833897253821],
                               [-1.7777884013873713, -0.6006888073622082, 1.702365187789144],
                               [1.1170524040266419, 0.9217121420780312, -0.33982020217520253],
                               [-0.7614813496579871, 0.8604632281722979, -0.3729730831632957]]),
                     np.array([[0, 2, 1], [1, 2, 3], [3, 0, 1], [2, 0, 3]]))


def test_a_spiky_tetrahedron_needs_a_self_loop():
    """Its intrinsic Delaunay triangulation has an edge from a vertex to itself: refused by
    default (Mesh.from_lengths cannot hold it; the edge is left and reported), made with
    self_loops=True (then Delaunay, libigl's Laplacian, traces that close)."""
    m = _mesh(*SPIKY_TETRAHEDRON)
    it = torsion.intrinsic_delaunay(m)
    assert not it.is_delaunay and it.n_loops_refused >= 1 and len(it.unflipped) == 1
    assert it.mesh.nF == 4                                    # the metric mesh still builds
    w, scale = _cot_weights(it.lengths, it.F, it.edges)
    inner = _interior(it)
    inner[it.unflipped] = False
    assert (w[inner] >= -DELAUNAY_TOL * scale[inner]).all()
    loops = torsion.intrinsic_delaunay(m, self_loops=True)
    assert loops.is_delaunay and loops.stats["self_loops"] >= 1
    w, scale = _cot_weights(loops.lengths, loops.F, loops.edges)
    assert (w >= -DELAUNAY_TOL * scale).all()
    Li = igl.cotmatrix_intrinsic(loops.lengths[loops.edges][:, [1, 2, 0]], np.asarray(loops.F)).toarray()
    Lr = igl.intrinsic_delaunay_cotmatrix(m.V, np.asarray(m.F))[0].toarray()
    assert np.abs(Li - Lr).max() <= 1e-12 * np.abs(Lr).max()
    tr = loops.trace_edges()
    assert tr.end_error.max() <= 1e-10 * m.mean_edge_length and tr.angle_error.max() <= 1e-10
    with pytest.raises(torsion.MeshError):
        loops.mesh


def test_a_metric_only_input_gives_the_same_triangulation(meshes):
    m = meshes("jsphere")
    mm = torsion.Mesh.from_lengths(m.F, m.edge_lengths)
    a, b = torsion.intrinsic_delaunay(m), torsion.intrinsic_delaunay(mm)
    assert a.n_flips == b.n_flips > 0 and np.array_equal(a.F, b.F) and np.array_equal(a.edges, b.edges)
    np.testing.assert_allclose(b.lengths, a.lengths, rtol=1e-13)
    np.testing.assert_allclose(b.signposts, a.signposts, atol=1e-12)
    tr = b.trace_edges()
    assert tr.nodes is None and tr.end_error.max() < 1e-12
    with pytest.raises(torsion.MeshError):
        b.input_points([0], [[1, 0, 0]])
