"""Quad extraction from integer-grid maps (issue 19 item 2) and its writers, on maps built by hand
(torsion.param.reference_maps): lattices, seams with quarter turns, the cube's cones, the torus,
disks, refusals, and the OBJ files read back by libigl."""

from __future__ import annotations

import numpy as np
import pytest

import torsion
from torsion import io, meshgen
from torsion.io import param as param_io
from torsion.param.quad_charts import rotate
from torsion.param.quads import extract_quads, quad_mesh_stats
from torsion.param.reference_maps import cube_grid_map, plane_grid_map, square_fan_map, torus_grid_map

igl = pytest.importorskip("igl")


# ------------------------------------------------------------------------------ helpers
def cells(labels, Q):
    """Each quad as its cyclic sequence of integer labels, started at the smallest."""
    out = []
    for quad in Q:
        L = [tuple(int(x) for x in labels[i]) for i in quad]
        i0 = L.index(min(L))
        out.append(tuple(L[i0:] + L[:i0]))
    return out


def unit_cell(c, period=None):
    """Is the label cycle c a counter-clockwise unit square (i,j), (i+1,j), (i+1,j+1), (i,j+1)
    (labels modulo ``period`` on a torus)?"""
    P = period or (1 << 30, 1 << 30)
    c = [(a % P[0], b % P[1]) for a, b in c]
    for r in range(4):
        i, j = c[r]
        want = [((i + di) % P[0], (j + dj) % P[1]) for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1))]
        if c[r:] + c[:r] == want:
            return True
    return False


def seamed(uv, seed):
    """Every face in its own chart: a random quarter turn and integer translation per face."""
    rng = np.random.default_rng(seed)
    k = rng.integers(0, 4, len(uv))
    t = rng.integers(-7, 8, (len(uv), 2))
    return rotate(uv, k[:, None]) + t[:, None, :]


def check_provenance(mesh, q):
    """V is the barycentric interpolation in the home face; uv the home chart's integer point."""
    np.testing.assert_allclose(q.V, np.einsum("kc,kcx->kx", q.bary, mesh.V[mesh.F[q.face]]), atol=1e-12)
    assert (q.bary >= 0).all() and np.allclose(q.bary.sum(1), 1)


# ------------------------------------------------------------------------------ planar lattices
@pytest.mark.parametrize("h", [3.0, 2.4])
def test_planar_grid_gives_exactly_the_lattice(h):
    V, F, uv = plane_grid_map(12, h, jitter=0.3, seed=2)
    mesh = torsion.Mesh(V, F)
    q = extract_quads(mesh, uv)
    k = int(round(12 / h))
    assert len(q.V) == (k + 1) ** 2 and len(q.Q) == k * k
    lab = np.rint(q.V[:, :2] / h).astype(int)
    np.testing.assert_allclose(q.V[:, :2], lab * h, atol=1e-12, rtol=0)
    np.testing.assert_array_equal(q.V[:, 2], 0)
    assert len({tuple(x) for x in lab}) == len(lab) and lab.min() == 0 and lab.max() == k
    assert all(unit_cell(c) for c in cells(lab, q.Q))                  # CCW lattice cells
    s = q.stats
    assert s["usable"] and s["n_boundary_edges"] == 4 * k and s["n_non_manifold_edges"] == 0
    assert s["euler_characteristic"] == 1 == s["input_euler_characteristic"]
    assert s["interior_valences"] == {4: (k - 1) ** 2} and s["boundary_valences"] == {2: 4, 3: 4 * (k - 1)}
    check_provenance(mesh, q)
    # the home chart's integer point is the caller's uv interpolated at the barycentric coordinates
    np.testing.assert_allclose(np.einsum("kc,kcx->kx", q.bary, uv[q.face]), q.uv, atol=1e-9)
    kinds = np.bincount(q.kind, minlength=3)
    assert kinds[2] > 0 and (kinds[1] > 0) == (h == 2.4)           # h = 2.4: points on boundary edges


def test_isolines_follow_mesh_edges_and_vertices():
    """uv = xy on an unjittered grid: every mesh vertex is a grid point and every axis-parallel
    mesh edge lies on an isoline (the degenerate case of the perturbation)."""
    V, F, uv = plane_grid_map(6, 1.0, jitter=0.0)
    mesh = torsion.Mesh(V, F)
    q = extract_quads(mesh, uv)
    assert len(q.V) == 49 and len(q.Q) == 36 and q.stats["usable"]
    assert (q.kind == 0).all()                                    # all at mesh vertices
    assert all(unit_cell(c) for c in cells(np.rint(q.V[:, :2]).astype(int), q.Q))


@pytest.mark.parametrize("seed", range(4))
def test_lattice_count_for_shifted_scaled_maps_with_seams_everywhere(seed):
    """uv = (xy − o)/h with a random offset and scale, each face in its own rotated chart: the
    grid points are exactly the integer points of the square, the closed quads its cells; the
    isolines that reach the (non-isoline) boundary are reported, not faked."""
    rng = np.random.default_rng(seed)
    n, h = 10, rng.uniform(0.9, 2.2)
    o = rng.uniform(-0.9, 0.9, 2)
    V, F, xy = plane_grid_map(n, 1.0, jitter=0.35, seed=seed)
    mesh = torsion.Mesh(V, F)
    uv = (xy - o) / h
    q = extract_quads(mesh, seamed(uv, seed))
    ku = np.arange(np.ceil(-o[0] / h), np.floor((n - o[0]) / h) + 1)
    kv = np.arange(np.ceil(-o[1] / h), np.floor((n - o[1]) / h) + 1)
    assert len(q.V) == len(ku) * len(kv)
    assert len(q.Q) == (len(ku) - 1) * (len(kv) - 1)
    lab = np.rint((q.V[:, :2] - o) / h).astype(int)
    np.testing.assert_allclose(q.V[:, :2], lab * h + o, atol=1e-12)
    assert all(unit_cell(c) for c in cells(lab, q.Q))
    assert q.stats["n_open_isolines"] > 0 and not q.stats["usable"]
    assert q.stats["n_non_manifold_edges"] == 0 and q.stats["n_non_quad_faces"] == 0


# ------------------------------------------------------------------------------ seams
def test_seams_are_invisible():
    V, F, uv = plane_grid_map(12, 2.4, jitter=0.3, seed=5)
    mesh = torsion.Mesh(V, F)
    ref = extract_quads(mesh, uv)
    # a cut along mesh edges: the faces right of x = 6.5 (centroid) in a chart turned by 90°
    right = V[F][:, :, 0].mean(1) > 6.5
    uv_cut = uv.copy()
    uv_cut[right] = rotate(uv[right], 1) + np.array([7, -3])
    for u in (uv_cut, seamed(uv, 11)):
        q = extract_quads(mesh, u)
        assert len(q.V) == len(ref.V) and len(q.Q) == len(ref.Q) and q.stats["usable"]
        lab, lab_ref = np.rint(q.V[:, :2] / 2.4).astype(int), np.rint(ref.V[:, :2] / 2.4).astype(int)
        assert sorted(cells(lab, q.Q)) == sorted(cells(lab_ref, ref.Q))
        order, order_ref = np.lexsort(lab.T), np.lexsort(lab_ref.T)
        np.testing.assert_allclose(q.V[order], ref.V[order_ref], atol=1e-12)


# ------------------------------------------------------------------------------ closed surfaces
def test_torus_is_all_quads_without_irregular_vertices():
    a, b = 24, 8
    V, F, uv = torus_grid_map(48, 24, a, b)
    mesh = torsion.Mesh(V, F)
    q = extract_quads(mesh, uv)
    s = q.stats
    assert len(q.Q) == a * b == len(q.V)
    assert s["usable"] and s["euler_characteristic"] == 0 and s["n_boundary_edges"] == 0
    assert s["n_irregular_vertices"] == 0 and s["interior_valences"] == {4: a * b} and s["map_cones"] == {}
    lab = np.rint(q.uv).astype(int) % [a, b]                        # charts differ by (a, 0), (0, b)
    assert len({tuple(x) for x in lab}) == a * b
    assert all(unit_cell(c, period=(a, b)) for c in cells(lab, q.Q))
    # the vertices on the torus ring θ = 0 lie in the plane y = 0, x > 0
    ring = lab[:, 0] == 0
    np.testing.assert_allclose(q.V[ring, 1], 0, atol=1e-12)
    check_provenance(mesh, q)


@pytest.mark.parametrize("surface", ["cube", "torus"])
def test_random_charts_on_closed_surfaces_give_the_same_quads(surface):
    """Every face in its own chart (a random quarter turn and integer shift): every edge becomes a
    seam, cones and seams move between charts, the quad mesh does not change."""
    V, F, uv = cube_grid_map(6, 4, jitter=0.4, seed=9) if surface == "cube" else torus_grid_map(36, 18, 12, 6)
    mesh = torsion.Mesh(V, F)
    ref = extract_quads(mesh, uv)
    q = extract_quads(mesh, seamed(uv, 4))
    assert q.stats["usable"] and len(q.Q) == len(ref.Q) and len(q.V) == len(ref.V)
    key = lambda X: np.lexsort(np.round(X, 9).T)                       # noqa: E731
    a, b = key(ref.V), key(q.V)
    np.testing.assert_allclose(q.V[b], ref.V[a], atol=1e-12)
    new_of_old = np.empty(len(a), np.int64)
    new_of_old[a] = b
    assert sorted(cells(np.arange(len(q.V))[:, None], q.Q)) == sorted(cells(new_of_old[:, None], ref.Q))


def test_floating_point_noise_within_tol_changes_nothing():
    """Independent noise of 1e-7 on every corner (transitions hold to 1e-5 only): the integer
    decisions are the same as for the exact map; the positions move by the noise only."""
    V, F, uv = cube_grid_map(7, 4, jitter=0.4, seed=2)
    mesh = torsion.Mesh(V, F)
    ref = extract_quads(mesh, uv)
    noisy = seamed(uv, 8) + np.random.default_rng(1).normal(scale=1e-7, size=uv.shape)
    q = extract_quads(mesh, noisy, tol=1e-5)
    assert q.stats["usable"] and len(q.Q) == len(ref.Q) == 96
    np.testing.assert_allclose(q.V * 4, np.rint(q.V * 4), atol=1e-5)      # still the cube's 4-grid
    with pytest.raises(torsion.InputError, match="grid automorphism"):
        extract_quads(mesh, noisy)                                      # but not to 1e-9


def _cube_points(n):
    g = np.arange(n + 1) / n
    P = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return P[((P == 0) | (P == 1)).any(1)]


@pytest.mark.parametrize("m,n,jitter", [(8, 4, 0.3), (7, 5, 0.4), (4, 4, 0.0)])
def test_cube_has_the_grid_with_valence_three_at_its_corners(m, n, jitter):
    V, F, uv = cube_grid_map(m, n, jitter=jitter, seed=m)
    mesh = torsion.Mesh(V, F)
    q = extract_quads(mesh, uv)
    s = q.stats
    assert len(q.Q) == 6 * n * n and len(q.V) == 6 * n * n + 2
    assert s["usable"] and s["euler_characteristic"] == 2 and s["n_boundary_edges"] == 0
    assert s["interior_valences"] == {3: 8, 4: 6 * n * n - 6}
    # every quad vertex is a point of the cube's n-grid, each once
    np.testing.assert_allclose(q.V * n, np.rint(q.V * n), atol=1e-11)
    got = {tuple(x) for x in np.rint(q.V * n).astype(int)}
    assert got == {tuple(x) for x in np.rint(_cube_points(n) * n).astype(int)}
    # the valence-3 vertices are the cube's corners, found as the map's +1/4 cones
    corners = np.flatnonzero(((mesh.V == 0) | (mesh.V == 1)).all(1))
    assert len(corners) == 8
    assert sorted(s["map_cones"]) == sorted(int(v) for v in corners)
    assert all(r["ok"] and r["valence"] == 3 and r["index"] == "1/4" for r in s["cones"])
    assert sorted(v for v, _ in s["irregular_vertices"]) == sorted(r["quad_vertex"] for r in s["cones"])
    assert all(val == 3 for _, val in s["irregular_vertices"])
    # quads are oriented like the input: their normals point out of the cube
    P = q.V[q.Q]
    nrm = np.cross(P[:, 1] - P[:, 0], P[:, 3] - P[:, 0])
    assert (np.einsum("ij,ij->i", nrm, P.mean(1) - 0.5) > 0).all()
    check_provenance(mesh, q)


def test_cube_cones_given_by_the_caller_are_checked():
    V, F, uv = cube_grid_map(6, 3)
    mesh = torsion.Mesh(V, F)
    corners = [int(v) for v in np.flatnonzero(((mesh.V == 0) | (mesh.V == 1)).all(1))]
    ok = extract_quads(mesh, uv, cones={v: 1 for v in corners})
    assert ok.stats["cone_source"] == "given" and ok.stats["usable"] and ok.stats["cones_mismatch"] == []
    wrong = {v: 1 for v in corners[:7]}
    wrong[corners[7]] = -1                                          # valence 5 expected: found 3
    bad = extract_quads(mesh, uv, cones=wrong)
    assert bad.stats["n_cones_wrong"] == 1 and not bad.stats["usable"]
    assert bad.stats["cones_mismatch"] == [corners[7]]


@pytest.mark.parametrize("k", [3, 5, 6])
def test_cone_of_index_4_minus_k_over_4_has_valence_k(k):
    V, F, uv = square_fan_map(k, m=4, n=2, jitter=0.3, seed=k)
    mesh = torsion.Mesh(V, F)
    q = extract_quads(mesh, uv)
    s = q.stats
    assert len(q.Q) == 4 * k and s["usable"] and s["euler_characteristic"] == 1
    assert s["map_cones"] == {0: f"{4 - k}/4"}
    assert s["cones"][0]["valence"] == k and s["interior_valences"] == {4: len(q.V) - 1 - 4 * k, k: 1}
    assert s["n_boundary_edges"] == 4 * k                          # k squares of 2 × 2 quads
    np.testing.assert_allclose(q.V[s["cones"][0]["quad_vertex"]], [0, 0, 0], atol=1e-15)


# ------------------------------------------------------------------------------ disks
def test_disk_with_boundary_on_isolines():
    """An L-shaped region whose boundary lies on isolines (concave corner included)."""
    V, F, _ = plane_grid_map(12, 3.0, jitter=0.0)
    move = ((V[:, :2] > 0) & (V[:, :2] < 12) & (V[:, :2] != 6)).all(1)     # keep x, y = 6 straight
    V[move, :2] += np.random.default_rng(3).uniform(-0.15, 0.15, (int(move.sum()), 2))
    uv = V[F][:, :, :2] / 3.0
    c = V[F].mean(1)
    keep = ~((c[:, 0] > 6) & (c[:, 1] > 6))
    used, Fk = np.unique(F[keep], return_inverse=True)
    mesh = torsion.Mesh(V[used], Fk.reshape(-1, 3))
    q = extract_quads(mesh, uv[keep])
    s = q.stats
    assert len(q.Q) == 16 - 4 and s["usable"] and s["n_non_manifold_edges"] == 0
    assert s["n_boundary_edges"] == 16 and s["euler_characteristic"] == 1
    assert s["boundary_valences"] == {2: 5, 3: 10, 4: 1}            # 5 convex corners, 1 concave


def test_disk_with_boundary_off_isolines_is_reported():
    V, F = meshgen.disk(8, 6)
    mesh = torsion.Mesh(V, F)
    uv = mesh.V[mesh.F][:, :, :2] * 4.3 + 0.1
    q = extract_quads(mesh, uv)
    s = q.stats
    assert s["n_open_isolines"] > 0 and s["n_open_half_edges"] > 0 and not s["usable"]
    assert s["n_non_manifold_edges"] == 0 and s["n_non_quad_faces"] == 0 and len(q.Q) > 0
    check_provenance(mesh, q)


# ------------------------------------------------------------------------------ refusals
def test_refuses_a_transition_that_is_not_a_grid_automorphism():
    V, F, uv = plane_grid_map(8, 2.0, jitter=0.2)
    mesh = torsion.Mesh(V, F)
    right = V[F][:, :, 0].mean(1) > 4.5
    for move in (lambda x: x + [0.5, 0],                          # half-integer translation
                 lambda x: x @ np.array([[np.cos(0.3), np.sin(0.3)], [-np.sin(0.3), np.cos(0.3)]]),
                 lambda x: x * 1.01):                              # scaling
        bad = uv.copy()
        bad[right] = move(uv[right])
        with pytest.raises(torsion.InputError, match=r"edge \(\d+, \d+\) between face \d+ and face \d+.*grid automorphism"):
            extract_quads(mesh, bad)
    off = uv.copy()
    off[right] += [3 + 1e-6, 0]                                   # integer up to 1e-6
    with pytest.raises(torsion.InputError, match="residual 1e-06"):
        extract_quads(mesh, off)
    assert extract_quads(mesh, off, tol=1e-5).stats["usable"]       # within a looser tol


def test_refuses_flipped_and_degenerate_faces():
    V, F, uv = plane_grid_map(6, 2.0)
    mesh = torsion.Mesh(V, F)
    bad = uv.copy()
    bad[17] = uv[17][[0, 2, 1]]
    with pytest.raises(torsion.InputError, match="face 17 is flipped"):
        extract_quads(mesh, bad)
    bad = uv.copy()
    bad[5] = uv[5, 0]
    with pytest.raises(torsion.InputError, match="face 5 is degenerate"):
        extract_quads(mesh, bad)


def test_refuses_a_face_that_snapping_makes_degenerate():
    V = np.array([[0, 0, 0], [2, 0.05, 0], [1, 0.1, 0]], float)
    mesh = torsion.Mesh(V, np.array([[0, 1, 2]]))
    uv = V[None, :, :2]
    assert extract_quads(mesh, uv).stats["n_vertices"] == 1        # (0, 0) only
    with pytest.raises(torsion.InputError, match="face 0 becomes degenerate or flipped .* within tol 0.12"):
        extract_quads(mesh, uv, tol=0.12)                           # (2, .05), (1, .1) snap to the axis


def test_refuses_a_cone_off_the_grid():
    """Shifting every chart of the cube by (½, ½) keeps every transition a grid automorphism
    (R^k c − c is integer for c = (½, ½)) but moves the cones to cell centres."""
    V, F, uv = cube_grid_map(4, 2)
    mesh = torsion.Mesh(V, F)
    with pytest.raises(torsion.InputError, match=r"vertex \d+ is a cone .* not at an integer point"):
        extract_quads(mesh, uv + 0.5)


def test_refuses_bad_arguments():
    V, F, uv = plane_grid_map(4, 2.0)
    mesh = torsion.Mesh(V, F)
    bad = uv.copy()
    bad[3, 1, 0] = np.nan
    for args, match in (((mesh, bad), "face 3 is not finite"), ((mesh, uv[:-1]), "shape"),
                        ((mesh, "uv"), "numeric"), ((V, uv), "torsion.Mesh")):
        with pytest.raises(torsion.InputError, match=match):
            extract_quads(*args)
    for tol in (0, -1, np.nan, 0.5, "x"):
        with pytest.raises(torsion.InputError, match="tol"):
            extract_quads(mesh, uv, tol=tol)
    with pytest.raises(torsion.InputError, match="too fine"):
        extract_quads(mesh, uv * 1e8)


def test_too_coarse_maps_are_reported_empty():
    V, F, uv = plane_grid_map(6, 2.0)
    mesh = torsion.Mesh(V, F)
    for u in (uv / 100 + 0.3, uv / 10):        # no integer point; one (at a corner) and no cell
        q = extract_quads(mesh, u)
        assert len(q.Q) == 0 and q.stats["empty"] and not q.stats["usable"]
        assert "too coarse" in q.stats["note"] and q.stats["n_faces"] == 0
    assert len(extract_quads(mesh, uv / 10).V) == 1


# ------------------------------------------------------------------------------ curves, stats
def test_isoline_polylines_lie_on_the_isolines():
    V, F, uv = plane_grid_map(10, 2.5, jitter=0.35, seed=4)
    mesh = torsion.Mesh(V, F)
    q = extract_quads(mesh, seamed(uv, 3))
    nodes, seg = q.isolines()
    d = nodes[seg[:, 1]] - nodes[seg[:, 0]]
    # each segment runs along x or along y, on a lattice line
    along_x = np.abs(d[:, 1]) < 1e-12
    along_y = np.abs(d[:, 0]) < 1e-12
    assert (along_x | along_y).all()
    np.testing.assert_allclose(nodes[seg[along_x, 0], 1] / 2.5, np.rint(nodes[seg[along_x, 0], 1] / 2.5), atol=1e-12)
    np.testing.assert_allclose(nodes[seg[along_y, 0], 0] / 2.5, np.rint(nodes[seg[along_y, 0], 0] / 2.5), atol=1e-12)
    # total length: 2 · 5 lines of length 10 (one polyline per edge)
    assert np.isclose(np.linalg.norm(d, axis=1).sum(), 2 * 5 * 10)
    assert len(seg) > 2 * len(q.Q)                                  # they cross mesh edges


def test_stats_of_a_hand_made_polygon_mesh():
    """Counts on a known polygon mesh: two quads sharing an edge plus a triangle, a non-manifold
    fin, a flipped neighbour."""
    mesh = torsion.Mesh(*meshgen.disk(2, 6))
    Q = np.array([[0, 1, 2, 3], [1, 4, 5, 2]])
    s = quad_mesh_stats(mesh, 7, Q, polygons=[np.array([2, 5, 6])])
    assert s["n_faces"] == 3 and s["n_non_quad_faces"] == 1 and s["non_quad_face_sizes"] == {3: 1}
    assert s["n_edges"] == 9 and s["n_boundary_edges"] == 7 and s["euler_characteristic"] == 1
    assert s["n_non_manifold_edges"] == 0 and not s["usable"]
    fin = quad_mesh_stats(mesh, 7, np.vstack([Q, [[1, 2, 5, 6]]]))          # 1-2 in three faces
    assert fin["n_non_manifold_edges"] >= 1
    flipped = quad_mesh_stats(mesh, 6, np.array([[0, 1, 2, 3], [1, 2, 4, 5]]))   # 1→2 twice
    assert flipped["n_non_manifold_edges"] == 1
    for bad, match in ((np.array([[0, 1, 2, 9]]), "vertex ids"), (np.array([[0, 1, 2]]), r"\(m, 4\)"),
                       (np.array([[0.0, 1, 2, 3]]), "vertex ids")):
        with pytest.raises(torsion.InputError, match=match):
            quad_mesh_stats(mesh, 7, bad)


# ------------------------------------------------------------------------------ writers
def test_uv_obj_round_trip_through_libigl(tmp_path):
    V, F, uv = cube_grid_map(5, 3, jitter=0.3)
    path = tmp_path / "cube_uv.obj"
    with io.track_writes() as wrote:
        param_io.write_uv_obj(path, V, F, uv)
    assert wrote == [str(path)]
    V2, TC, _, F2, FTC, _ = igl.readOBJ(str(path))
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(F2, F)
    np.testing.assert_array_equal(TC[FTC], uv)                     # the same floats
    # one vt per distinct (vertex, uv): shared where the map is continuous
    distinct = {(int(v), float(a), float(b)) for v, (a, b) in zip(F.ravel(), uv.reshape(-1, 2))}
    assert len(TC) == len(distinct) < F.size
    assert len(TC) > len(V)                                          # seams: extra vt
    # corners of one vertex inside a side (one chart) share one vt
    mesh = torsion.Mesh(V, F)
    inner = ((V == 0) | (V == 1)).sum(1) == 1                      # inside one side of the cube
    assert all(len(set(FTC.ravel()[F.ravel() == v])) == 1 for v in np.flatnonzero(inner)[:50])
    assert mesh.nV == len(V)


def test_quad_obj_round_trip_through_libigl(tmp_path):
    V, F, uv = torus_grid_map(24, 12, 12, 4)
    q = extract_quads(torsion.Mesh(V, F), uv)
    path = param_io.write_quad_obj(tmp_path / "torus_quads.obj", q.V, q.Q)
    V2, _, _, Q2, _, _ = igl.readOBJ(str(path))
    np.testing.assert_array_equal(Q2, q.Q)
    np.testing.assert_array_equal(V2, q.V)
    assert q.write_obj(tmp_path / "same.obj").read_bytes() == path.read_bytes()
    text = param_io.write_quad_obj(tmp_path / "mixed.obj", q.V, q.Q[:2], polygons=[[0, 1, 2]]).read_text()
    assert text.count("\nf ") == 3 and "\nf 1 2 3\n" in text


def test_writers_are_atomic_and_check_their_input(tmp_path, monkeypatch):
    V, F, uv = plane_grid_map(4, 2.0)
    path = tmp_path / "a.obj"
    param_io.write_uv_obj(path, V, F, uv)
    before = path.read_bytes()
    calls = []

    def dying(fmt, a):
        calls.append(fmt)
        if len(calls) == 2:
            raise RuntimeError("killed mid-write")
        return "v 0 0 0\n"
    monkeypatch.setattr(param_io, "_rows", dying)
    with pytest.raises(RuntimeError):
        param_io.write_uv_obj(path, V, F, uv)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir() if io.is_temporary(p)] == []
    for args, match in (((V, F, uv[:-1]), "uv must have shape"), ((V, F + 100, uv), "refers to vertex"),
                        ((V[:, :2], F, uv), r"shape \(n, 3\)")):
        with pytest.raises(torsion.InputError, match=match):
            param_io.write_uv_obj(path, *args)
    with pytest.raises(torsion.InputError, match="Q must be"):
        param_io.write_quad_obj(path, V, F)
    assert path.read_bytes() == before



# ------------------------------------------------------------------------------ fuzz
def test_fuzz_meshes_give_a_quad_mesh_or_one_line_refusal():
    """The fuzz suite's seeded meshes (tests/fuzz.py) with projected, scaled, rotated and random
    uv: a finite QuadMesh whose stats describe it, or a one-line TorsionError; nothing else."""
    import fuzz

    outcomes = {"quads": 0, "refused": 0}
    for seed in range(120):
        V, F, _ = fuzz.make_case(seed)
        try:
            mesh = torsion.Mesh(V, F)
        except torsion.TorsionError:
            continue
        rng = np.random.default_rng(seed)
        P = (mesh.V - mesh.V.mean(0)) / max(mesh.extent, 1e-300)
        scale = 10 ** rng.uniform(-0.5, 1.5)
        for uv in (P[mesh.F][:, :, :2] * scale, seamed(P[mesh.F][:, :, 1:] * scale, seed),
                   rng.normal(size=(mesh.nF, 3, 2)) * scale):
            try:
                q = extract_quads(mesh, uv)
            except torsion.TorsionError as err:
                assert str(err) and "\n" not in str(err)
                outcomes["refused"] += 1
                continue
            outcomes["quads"] += 1
            assert np.isfinite(q.V).all() and len(q.V) == q.stats["n_vertices"]
            assert len(q.Q) == q.stats["n_quads"] and (q.Q.size == 0 or q.Q.max() < len(q.V))
            assert q.stats["n_lost_isolines"] == 0 and q.stats["n_non_manifold_edges"] == 0
            check_provenance(mesh, q)
    assert outcomes["quads"] > 10 and outcomes["refused"] > 10, outcomes
