"""Boundary-aligned integer-grid maps (torsion.param.boundary; issue 19 on meshes with boundary):
every boundary edge on an integer isoline, boundary cones at the corners, closed quad meshes."""

import warnings

import numpy as np
import pytest

import torsion
from torsion import meshgen
from torsion.errors import InputError
from torsion.param.boundary import boundary_indices
from torsion.param.grid import ROT
from torsion.param.parametrization import TOL

from conftest import shared_mesh_path


def planar(shape="square", n=12, seed=0):
    """A jittered n × n grid of the unit square with random diagonals (boundary vertices on the
    boundary, interior ones moved by up to 0.3 cells); ``"L"``: without the cells of (1/2, 1)²."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n + 1)
    g = np.stack(np.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)
    i, j = (x.ravel() for x in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
    if shape == "L":
        keep = ~((i >= n // 2) & (j >= n // 2))
        i, j = i[keep], j[keep]
    a, b, c, d = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
    flip = rng.random(i.size) < 0.5
    F = np.concatenate([np.where(flip[:, None], np.c_[a, b, c], np.c_[a, b, d]),
                        np.where(flip[:, None], np.c_[a, c, d], np.c_[b, c, d])])
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    ue, cnt = np.unique(E, axis=0, return_counts=True)
    inner = np.ones(len(g), bool)
    inner[ue[cnt == 1].ravel()] = False
    g[inner] += rng.uniform(-0.3, 0.3, (int(inner.sum()), 2)) / n
    used = np.unique(F)
    new = np.full(len(g), -1)
    new[used] = np.arange(used.size)
    return np.c_[g[used], np.zeros(used.size)], new[F]


def cylinder(n=48, k=12):
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    z = np.linspace(0, 1, k + 1)
    P = np.stack([np.repeat(np.cos(th)[None], k + 1, 0), np.repeat(np.sin(th)[None], k + 1, 0),
                  np.repeat(z[:, None], n, 1)], -1).reshape(-1, 3)
    i, j = (x.ravel() for x in np.meshgrid(np.arange(k), np.arange(n), indexing="ij"))
    a, b, c, d = i * n + j, i * n + (j + 1) % n, (i + 1) * n + (j + 1) % n, (i + 1) * n + j
    return P, np.concatenate([np.c_[a, b, c], np.c_[a, c, d]])


def hemisphere():
    V, F = meshgen.icosphere(4)
    Fk = F[V[F].mean(1)[:, 2] > 0.0]
    u = np.unique(Fk)
    new = np.full(len(V), -1)
    new[u] = np.arange(u.size)
    return V[u], new[Fk]


def _check_closed(m, p):
    """The map is a valid boundary-aligned integer-grid map and its quad mesh is usable."""
    st = p.stats
    assert p.boundary == "aligned" and st["boundary"] == "aligned"
    assert st["valid"], st["problems"]
    assert st["flipped"] == 0 and st["seam_residual"] <= TOL and st["integer_residual"] <= TOL
    assert st["boundary_residual"] <= TOL
    # Poincaré–Hopf with boundary: interior and boundary cones together
    assert sum(p.singularities.values()) + sum(p.boundary_cones.values()) == 4 * m.euler_characteristic
    # every boundary edge on an integer isoline, checked on the corners directly
    from torsion.param.boundary import boundary_isolines

    iso = boundary_isolines(m, p.theta, np.arange(3 * m.nF).reshape(-1, 3))
    f, ci = iso.halfedge // 3, iso.halfedge % 3
    cj = (ci + 1) % 3
    xi, xj = p.uv[f, ci, iso.axis], p.uv[f, cj, iso.axis]
    assert np.abs(xi - xj).max() <= 1e-9 and np.abs(xi - np.round(xi)).max() <= 1e-9
    q = p.quad_mesh()
    qs = q.stats
    assert qs["usable"], {k: qs[k] for k in ("n_open_half_edges", "n_non_quad_faces", "euler_characteristic",
                                             "n_unexpected_irregular", "n_unexpected_boundary_irregular")}
    assert qs["n_open_half_edges"] == 0 and qs["n_non_quad_faces"] == 0 and qs["n_non_manifold_edges"] == 0
    assert qs["euler_characteristic"] == m.euler_characteristic and qs["n_isolated_vertices"] == 0
    return q


@pytest.mark.parametrize("shape", ["square", "L"])
def test_planar_domains_give_the_exact_grid(shape):
    """An irregularly meshed square (an L) with a boundary-aligned map at h = 1/8: the map is a
    rigid motion scaled by 1/h (zero distortion), the quads are the grid's 8 × 8 (minus a
    quarter), their vertices at multiples of h, the convex corners of valence 2, the L's reflex
    corner of valence 4, every other boundary vertex of valence 3."""
    V, F = planar(shape)
    m = torsion.Mesh(V, F)
    h = 0.125
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        p = torsion.parametrize(m, edge_length=h)
    q = _check_closed(m, p)
    assert p.stats["area_distortion_max"] < 1e-9 and p.stats["angle_distortion_max"] - 1 < 1e-9
    # the map is x ↦ R^k x / h + t in the plane: fit the affine map over all corners
    X = np.c_[V[m.F.ravel(), :2], np.ones(3 * m.nF)]
    A, *_ = np.linalg.lstsq(X, p.uv.reshape(-1, 2), rcond=None)
    assert np.abs(X @ A - p.uv.reshape(-1, 2)).max() < 1e-9
    L = A[:2].T * h
    assert min(np.abs(L - R).max() for R in ROT) < 1e-9
    corners = {"square": [(0, 0), (1, 0), (1, 1), (0, 1)],
               "L": [(0, 0), (1, 0), (1, 0.5), (0.5, 1), (0, 1)]}[shape]
    reflex = [(0.5, 0.5)] if shape == "L" else []
    assert q.n_quads == (64 if shape == "square" else 48)
    assert np.abs(q.V[:, :2] / h - np.round(q.V[:, :2] / h)).max() < 1e-9
    at = lambda xy: int(np.argmin(np.linalg.norm(V[:, :2] - xy, axis=1)))       # noqa: E731
    want = {at(c): 1 for c in corners} | {at(c): -1 for c in reflex}
    assert p.boundary_cones == want
    val = q.stats["boundary_valences"]
    assert val == ({2: 4, 3: 28} if shape == "square" else {2: 5, 3: 26, 4: 1})
    rows = {r["vertex"]: r for r in q.stats["boundary_cones"]}
    for v, k in want.items():
        assert rows[v]["valence"] == 3 - k and rows[v]["expected_valence"] == (2 if k == 1 else 4)


@pytest.mark.parametrize("case", ["disk", "annulus", "cylinder", "hemisphere"])
def test_curved_and_multiply_connected_boundaries_close(case):
    """A disk and a hemisphere (one loop, interior cones), an annulus and a cylinder (two loops):
    closed quad meshes with the input's χ, every boundary vertex of valence 3 (the boundary never
    turns a quarter turn against the field there), irregular vertices only at the cones."""
    V, F = {"disk": meshgen.disk, "annulus": meshgen.annulus, "cylinder": cylinder, "hemisphere": hemisphere}[case]()
    m = torsion.Mesh(V, F)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        p = torsion.parametrize(m)
    q = _check_closed(m, p)
    assert p.boundary_cones == {}
    assert set(q.stats["boundary_valences"]) == {3}
    if case in ("annulus", "cylinder"):
        assert p.singularities == {}


def test_boundary_indices_sum_to_the_turning():
    """Σ of the boundary indices over a loop is (2/π) × the summed boundary turning of the field's
    connection (Poincaré–Hopf with boundary), here on the square: 4 corners of +1/4."""
    V, F = planar("square")
    m = torsion.Mesh(V, F)
    p = torsion.parametrize(m, edge_length=0.125)
    k = boundary_indices(m, p.field.alpha, p.theta)
    assert k.sum() == 4 and set(np.unique(k)) == {0, 1}
    assert k[~m.is_boundary_vertex].sum() == 0


def test_free_boundary_still_available(meshes=None):
    """boundary="free" keeps the natural boundary (no boundary constraint: the boundary vertices
    are off the integer isolines) and the quad mesh is open along it; the trivial-connection
    options imply it, and asking for "aligned" with them is refused in one line."""
    V, F = planar("square")
    m = torsion.Mesh(V, F)
    p = torsion.parametrize(m, edge_length=0.125, boundary="free", field="optimal")
    assert p.boundary == "free" and "boundary_residual" not in p.stats
    p2 = torsion.parametrize(m, edge_length=0.125, singularities={})
    assert p2.boundary == "free"
    with pytest.raises(InputError, match="boundary='aligned'"):
        torsion.parametrize(m, edge_length=0.125, singularities={}, boundary="aligned")
    with pytest.raises(InputError, match="unknown boundary"):
        torsion.parametrize(m, edge_length=0.125, boundary="fixed")


@pytest.mark.parametrize("name", ["lilium.obj", "camelhead.off", "mountain.obj", "airplane.obj"])
def test_shared_boundary_meshes(name):
    """The shared meshes with boundary: every boundary edge on an integer isoline (boundary
    residual ≤ 1e-9) with Poincaré–Hopf kept.  The disks (lilium, camelhead, mountain: the
    boundary-aligned trivial connection with spaced cones) give valid integer-grid maps whose quad
    meshes are closed and usable; airplane (27 loops, the smoothest field's ~180 cones) folds
    near its cones and says so (docs/parametrize.md)."""
    m = torsion.load_mesh(shared_mesh_path(name))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        p = torsion.parametrize(m)
    st = p.stats
    assert st["boundary"] == "aligned" and st["boundary_residual"] <= TOL and st["poincare_hopf"] == 0
    assert st["seam_residual"] <= TOL and st["integer_residual"] <= TOL
    if name == "airplane.obj":
        assert st["valid"] == (st["flipped"] == 0)
        if not st["valid"]:
            assert any("flipped" in x for x in st["problems"])
        return
    assert st["field"] == "boundary trivial" and st["flipped_seamless"] == 0
    _check_closed(m, p)


@pytest.mark.parametrize("case", ["L", "annulus"])
def test_boundary_trivial_connection_is_tangent_to_every_loop(case):
    """The boundary-aligned trivial connection: its parallel field makes angle 0 (mod π/2) with
    every boundary edge — on the L with its 6 corner cones, on the annulus with both loops (one
    alignment constraint along a dual path) — and meets every vertex constraint; a cone set that
    breaks Poincaré–Hopf with boundary, or a handle, is refused in one line."""
    from torsion.connection import Connection
    from torsion.param.boundary import edge_misalignment
    from torsion.param.crossfield import boundary_trivial_cross_field

    if case == "L":
        m = torsion.Mesh(*planar("L"))
        corners = [(0, 0), (1, 0), (1, 0.5), (0.5, 1), (0, 1)]
        kb = np.zeros(m.nV, np.int64)
        for c in corners:
            kb[int(np.argmin(np.linalg.norm(m.V[:, :2] - c, axis=1)))] = 1
        kb[int(np.argmin(np.linalg.norm(m.V[:, :2] - (0.5, 0.5), axis=1)))] = -1
    else:
        m = torsion.Mesh(*meshgen.annulus())
        kb = np.zeros(m.nV, np.int64)
    cf = boundary_trivial_cross_field(m, {}, kb)
    h = m.edge_halfedges[m.is_boundary_edge, 0]
    _, eps = edge_misalignment(m, cf.angles(), h)
    assert np.abs(eps).max() < 1e-8
    con = Connection(m, cf.alpha)
    b = m.is_boundary_vertex
    assert np.abs(con.boundary_turning()[b] - np.pi / 2 * kb[b]).max() < 1e-8
    assert np.abs(con.curvature()[~b]).max() < 1e-8
    with pytest.raises(InputError, match="Poincaré–Hopf"):
        boundary_trivial_cross_field(m, {}, kb + np.eye(1, m.nV, int(np.flatnonzero(b)[0]), dtype=np.int64)[0])
    with pytest.raises(InputError, match="genus 0"):
        boundary_trivial_cross_field(torsion.Mesh(*meshgen.torus(24, 12)), {}, np.zeros(288, np.int64))


def test_mixed_closed_and_bounded_components_default_to_free_boundaries():
    """The repaired ogre (45 components, some closed) was refused: the boundary-aligned default
    asked the aligned field for a target on a closed component.  A mesh with a closed component
    defaults to free boundaries; asking for 'aligned' there is one line naming the component."""
    from torsion import meshgen
    Vs, Fs = meshgen.icosphere(2)
    Vd, Fd = meshgen.disk(n_rings=8, n_sectors=6)
    V = np.vstack([Vs, Vd + [3.0, 0.0, 0.0]])
    F = np.vstack([Fs, Fd + len(Vs)])
    m = torsion.Mesh(V, F)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        p = torsion.parametrize(m)
    assert p.boundary == "free" and np.isfinite(p.uv).all()
    with pytest.raises(torsion.InputError, match="component 0 is closed"):
        torsion.parametrize(m, boundary="aligned")
