"""Boundary refinement of the intrinsic Delaunay triangulation (torsion.intrinsic.refine):
boundary edges opposite an obtuse angle split at their midpoints, re-flipped, until none is left."""

import warnings

import numpy as np
import pytest

import torsion
from torsion import dec, meshgen
from torsion.apps import connections
from torsion.connection import Connection
from torsion.intrinsic.transfer import (IntrinsicForm, triangulation_of, vertex_field_from_input,
                                        vertex_values_from_input)

from conftest import shared_mesh_path


def obtuse_strip(n: int = 6, angle: float = 120.0, z: float = 0.0) -> torsion.Mesh:
    """A flat strip of 4n + 2 triangles whose 2n boundary triangles have the angle ``angle``
    opposite their boundary edge (bottom row at y = 0, top row at y = 2h); ``z`` bends it:
    the top row is lifted by z (a non-flat surface with the same combinatorics)."""
    h = 0.5 / np.tan(np.radians(angle / 2))
    V = np.array([(i, 0, 0) for i in range(n + 1)] + [(i + 0.5, h, 0) for i in range(n)]
                 + [(i, 2 * h, z) for i in range(n + 1)], float)
    b, m, t = (lambda i: i), (lambda i: n + 1 + i), (lambda i: 2 * n + 1 + i)
    F = []
    for i in range(n):
        F += [(b(i), b(i + 1), m(i)), (m(i), t(i + 1), t(i))]
    for i in range(n - 1):
        F += [(b(i + 1), m(i + 1), m(i)), (m(i), m(i + 1), t(i + 1))]
    F += [(b(0), m(0), t(0)), (b(n), t(n), m(n - 1))]
    return torsion.Mesh(V, np.array(F), name=f"obtuse strip {angle}")


def _opposite_boundary_angles(m: torsion.Mesh) -> np.ndarray:
    h = np.arange(3 * m.nF)
    opp = 3 * (h // 3) + (h % 3 + 2) % 3
    return m.corner_angles.ravel()[opp][m.is_boundary_edge[m.he_edge]]


def _check_refined(mesh: torsion.Mesh, T) -> None:
    """Every invariant of a boundary-refined triangulation T of ``mesh``."""
    m = T.mesh
    nv = mesh.nV
    assert m.nV == T.nV == nv + T.n_inserted and T.n_encroached == 0 and T.is_delaunay
    # every boundary edge's opposite angle ≤ 90°; no circumcentric dual edge area < 0 anywhere
    assert _opposite_boundary_angles(m).max() <= np.pi / 2 + 1e-9
    A = dec.dual_quantities(m, "circumcentric").A_star
    assert A.min() >= -1e-12 * np.abs(A).max()
    # same surface: area, boundary length, χ, Gauss–Bonnet Σ K_i + Σ (π − Θ_i) = 2πχ
    assert m.face_areas.sum() == pytest.approx(mesh.face_areas.sum(), rel=1e-12)
    Lb = lambda x: x.edge_lengths[x.is_boundary_edge].sum()
    assert Lb(m) == pytest.approx(Lb(mesh), rel=1e-12)
    assert m.euler_characteristic == mesh.euler_characteristic
    assert len(m.boundary_loops) == len(mesh.boundary_loops)
    gb = m.angle_defect.sum() + m.boundary_turning.sum()
    assert gb == pytest.approx(2 * np.pi * mesh.euler_characteristic, abs=1e-9 * max(1, m.nV))
    # inserted vertices: boundary vertices of angle sum π on input boundary edges
    ins = np.arange(nv, T.nV)
    assert m.is_boundary_vertex[ins].all()
    np.testing.assert_allclose(m.angle_sums[ins], np.pi, atol=1e-12)
    assert mesh.is_boundary_edge[T.inserted_edge].all()
    assert np.all((T.inserted_t > 0) & (T.inserted_t < 1))
    E = mesh.E[T.inserted_edge]
    a, b = mesh.V[E[:, 0]], mesh.V[E[:, 1]]
    p = T.vertex_points[ins]
    s = np.einsum("nd,nd->n", p - a, b - a) / np.einsum("nd,nd->n", b - a, b - a)
    np.testing.assert_allclose(s, T.inserted_t, atol=1e-12)
    assert np.abs(p - (a + s[:, None] * (b - a))).max() <= 1e-12 * np.abs(mesh.V).max()
    # input_points of every corner is its vertex's point; inserted_location agrees
    fi = np.repeat(np.arange(T.nF), 3)
    bi = np.tile(np.eye(3), (T.nF, 1))
    scale = float(mesh.edge_lengths.mean())
    assert np.abs(T.input_points(fi, bi) - T.vertex_points[T.F.ravel()]).max() <= 1e-9 * scale
    f, bary = T.inserted_location
    q = np.einsum("nk,nkd->nd", bary, mesh.V[mesh.F[f]])
    assert np.abs(q - p).max() <= 1e-12 * np.abs(mesh.V).max()
    # traces end on their head vertex, in the twin's direction, as long in 3-D as ℓ
    tr = T.trace_edges()
    assert tr.end_error.max() <= 1e-10 * scale and tr.angle_error.max() <= 1e-9
    for e in range(0, T.nE, max(1, T.nE // 400)):
        P = tr.polyline(e)
        assert np.linalg.norm(P[0] - T.vertex_points[T.E[e, 0]]) <= 1e-12 * scale
        assert np.linalg.norm(P[-1] - T.vertex_points[T.E[e, 1]]) <= 1e-9 * scale
    seg = np.linalg.norm(np.diff(tr.nodes, axis=0), axis=1)
    no = tr.node_offsets
    keep = np.ones(len(seg), bool)
    keep[no[1:-1] - 1] = False
    L3 = np.bincount(np.repeat(np.arange(T.nE), np.diff(no) - 1), weights=seg[keep], minlength=T.nE)
    assert np.abs(L3 - T.lengths).max() <= 1e-9 * T.lengths.max()
    assert np.all(np.diff(tr.piece_offsets) == np.diff(tr.offsets) + 1)
    # d0 u on the input → d0 of its interpolant on T (exact)
    rng = np.random.default_rng(3)
    u = rng.normal(size=nv)
    ut = vertex_values_from_input(T, u)
    d0u = T.edge_form_from_input(u[mesh.E[:, 1]] - u[mesh.E[:, 0]])
    np.testing.assert_allclose(d0u, ut[T.E[:, 1]] - ut[T.E[:, 0]], atol=1e-12 * (1 + np.abs(u).max()))
    # points: input → T → input is the identity, the rotations opposite
    f = rng.integers(0, mesh.nF, 300)
    bb = rng.dirichlet([2, 2, 2], 300)
    loc = T.locate(f, bb)
    back = T.locate_on_input(loc.face, loc.bary)
    assert loc.ok.all() and back.ok.all()
    p0 = np.einsum("nk,nkd->nd", bb, mesh.V[mesh.F[f]])
    p1 = np.einsum("nk,nkd->nd", back.bary, mesh.V[mesh.F[back.face]])
    assert np.abs(p0 - p1).max() <= 1e-9 * scale
    assert np.abs(np.angle(np.exp(1j * (loc.rotation + back.rotation)))).max() <= 1e-9


def test_obtuse_strip_is_refined_to_right_angles():
    mesh = obtuse_strip()
    assert np.degrees(_opposite_boundary_angles(mesh)).max() == pytest.approx(120.0)
    T0 = torsion.intrinsic_delaunay(mesh)
    assert T0.needs_boundary_refinement and T0.n_encroached == 12      # flips never touch them
    T = torsion.intrinsic_delaunay(mesh, refine_boundary=True)
    assert T.n_inserted >= 12 and T.refined
    _check_refined(mesh, T)


@pytest.mark.parametrize("angle,z", [(100.0, 0.0), (150.0, 0.0), (170.0, 0.0), (120.0, 0.4)])
def test_obtuse_strips_of_other_angles_and_a_bent_one(angle, z):
    mesh = obtuse_strip(5, angle, z)
    T = torsion.intrinsic_delaunay(mesh, refine_boundary=True)
    assert T.n_inserted > 0
    _check_refined(mesh, T)


def test_flat_rotation_is_the_frame_difference():
    """On a flat mesh the rotation between the face frames is the difference of the frames'
    first-edge directions in the plane (inserted vertices at their input points)."""
    mesh = obtuse_strip()
    T = torsion.intrinsic_delaunay(mesh, refine_boundary=True)
    rng = np.random.default_rng(1)
    f = rng.integers(0, mesh.nF, 200)
    loc = T.locate(f, rng.dirichlet([1, 1, 1], 200))

    def frame(V, F):
        d = V[F[:, 1]] - V[F[:, 0]]
        return np.arctan2(d[:, 1], d[:, 0])
    r = frame(mesh.V, mesh.F)[f] - frame(T.vertex_points, T.F)[loc.face] - loc.rotation
    assert np.abs(np.angle(np.exp(1j * r))).max() <= 1e-12


def test_no_split_needed_gives_the_unrefined_triangulation(flat_disk):
    for mesh in (flat_disk, torsion.Mesh(*torsion.meshgen.icosphere(2))):
        T0 = torsion.intrinsic_delaunay(mesh)
        T = torsion.intrinsic_delaunay(mesh, refine_boundary=True)
        assert T.n_inserted == 0 and not T.refined and not T0.needs_boundary_refinement
        for a in ("F", "edges", "lengths", "signposts", "flipped"):
            np.testing.assert_array_equal(getattr(T, a), getattr(T0, a))
        assert triangulation_of(mesh, refine_boundary=True) is triangulation_of(mesh)


def test_cache_keeps_the_two_apart():
    mesh = obtuse_strip()
    T0, T = triangulation_of(mesh), triangulation_of(mesh, refine_boundary=True)
    assert T is not T0 and T.refined and not T0.refined
    assert triangulation_of(mesh, refine_boundary=True) is T and triangulation_of(mesh) is T0


def test_levi_civita_holonomy_identities_on_the_refined_triangulation():
    mesh = obtuse_strip(6, 130.0, 0.3)
    lc = torsion.levi_civita(mesh, dual="circumcentric", intrinsic=True)
    eta = torsion.hinge(mesh, intrinsic=True)
    assert isinstance(lc, IntrinsicForm) and lc.triangulation.refined
    assert eta.triangulation is lc.triangulation                # τ = η − α^LC on one triangulation
    m = lc.triangulation.mesh
    for d in dec.DUALS:
        st = connections.connection_statistics(m, d)
        assert st["negative_dual_edge_areas"] == 0 or d != "circumcentric"
        assert st["negative_boundary_dual_edge_areas"] == 0 or d != "circumcentric"
        assert abs(st["gauss_bonnet_residual"]) < 1e-10
        assert st["hinge_holonomy_residual"] < 1e-12
        assert st["curvature_identity_residual"] < 1e-12
    np.testing.assert_allclose(Connection(m, lc.form).curvature()[~m.is_boundary_vertex],
                               m.angle_defect[~m.is_boundary_vertex], atol=1e-12)


def test_a_face_field_on_the_refined_triangulation_comes_back_on_the_input():
    mesh = obtuse_strip(6, 130.0, 0.3)
    lc = torsion.levi_civita(mesh, dual="circumcentric", intrinsic=True)
    th = torsion.fields.parallel_field_angles(mesh, None, lc, seed_face=0, angle=0.3)
    assert th.shape == (mesh.nF,) and np.all(np.isfinite(th))
    # flat strip: Levi-Civita transport keeps a direction constant in the plane
    flat = obtuse_strip(6, 130.0)
    lcf = torsion.levi_civita(flat, dual="circumcentric", intrinsic=True)
    thf = torsion.fields.parallel_field_angles(flat, None, lcf, seed_face=0, angle=0.3)
    d = flat.V[flat.F[:, 1]] - flat.V[flat.F[:, 0]]
    world = thf + np.arctan2(d[:, 1], d[:, 0])
    assert np.abs(np.angle(np.exp(1j * (world - world[0])))).max() <= 1e-10


def test_hodge_decomposition_of_the_torsion_on_the_refined_triangulation():
    mesh = obtuse_strip(6, 130.0, 0.3)
    lc = torsion.levi_civita(mesh, dual="circumcentric", intrinsic=True)
    eta = torsion.hinge(mesh, intrinsic=True)
    T = lc.triangulation
    tau = eta.form - lc.form
    tau[T.mesh.is_boundary_edge] = 0.0
    hd = torsion.hodge.hodge_decomposition(mesh, IntrinsicForm(tau, T))
    np.testing.assert_allclose(hd.exact + hd.coexact + hd.harmonic, tau, atol=1e-10)


def test_vertex_fields_refuse_a_refined_triangulation():
    T = torsion.intrinsic_delaunay(obtuse_strip(), refine_boundary=True)
    with pytest.raises(torsion.InputError, match="inserted"):
        T.vertex_vectors_from_input(np.ones(T.input.nV))
    with pytest.raises(torsion.InputError, match="refined"):
        vertex_field_from_input(T, np.ones(T.input.nV))
    z = np.exp(1j * np.arange(T.nV))
    assert T.vertex_vectors_to_input(z).shape == (T.input.nV,)


def test_cap_warns_and_leaves_the_rest():
    mesh = obtuse_strip(8, 170.0)
    with pytest.warns(torsion.TorsionWarning, match="boundary refinement stopped"):
        T = torsion.intrinsic_delaunay(mesh, refine_boundary=True, max_inserted=3)
    assert T.n_inserted <= 3 and T.n_encroached > 0 and T.stats["encroached_left"] == T.n_encroached
    T.mesh  # still a valid triangulation


def test_connections_app_reports_no_negative_boundary_areas(tmp_path):
    mesh = obtuse_strip(6, 130.0, 0.3)
    path = tmp_path / "strip.obj"
    _write_obj(path, mesh)
    r = connections.run(str(path), out=tmp_path / "out", pictures=False, intrinsic=True)
    it = r["intrinsic_delaunay"]
    assert it["negative_boundary_dual_edge_areas_input"] == 12
    assert it["negative_boundary_dual_edge_areas_intrinsic"] == 12
    assert it["negative_boundary_dual_edge_areas_refined"] == 0 and it["refined_inserted_vertices"] > 0
    c = r["duals"]["circumcentric"]
    assert c["negative_dual_edge_areas"] == 0 and c["negative_boundary_dual_edge_areas"] == 0
    assert abs(c["gauss_bonnet_residual"]) < 1e-10


def _write_obj(path, mesh):
    with open(path, "w") as fh:
        fh.writelines(f"v {x} {y} {z}\n" for x, y, z in mesh.V)
        fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.F)


@pytest.mark.shared
@pytest.mark.parametrize("name", ["airplane.obj", "mountain.obj"])
def test_shared_meshes_with_obtuse_boundary_angles(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        mesh = torsion.load_mesh(shared_mesh_path(name))
    T0 = triangulation_of(mesh)
    assert T0.n_encroached > 0
    T = triangulation_of(mesh, refine_boundary=True)
    _check_refined(mesh, T)
    lc = torsion.levi_civita(mesh, dual="circumcentric", intrinsic=True)
    st = connections.connection_statistics(lc.triangulation.mesh, "circumcentric")
    assert st["negative_dual_edge_areas"] == 0 and st["negative_boundary_dual_edge_areas"] == 0
    assert st["hinge_holonomy_residual"] < 1e-10 and st["curvature_identity_residual"] < 1e-10


def test_face_fields_default_to_the_refined_triangulation_and_keep_the_cotan_star():
    """On the unrefined iDT the boundary edges opposite 130° angles have negative cotan weights,
    so star='auto' falls back to the barycentric ⋆1 for the whole face Laplacian; on the refined
    one the cotan star is positive and the default face field uses it."""
    mesh = obtuse_strip(6, 130.0, 0.3)
    assert torsion.hodge.resolve_star(triangulation_of(mesh, refine_boundary=True).mesh) == "cotan"
    with pytest.warns(torsion.TorsionWarning, match="negative cotan weights"):
        assert torsion.hodge.resolve_star(triangulation_of(mesh).mesh) == "barycentric"
    with warnings.catch_warnings():
        warnings.simplefilter("error", torsion.TorsionWarning)
        f = torsion.optimal_field(mesh, n=4, on="faces")
    T = f.info["intrinsic"]
    assert T is triangulation_of(mesh, refine_boundary=True) and T.refined
    assert f.u.shape == (mesh.nF,) and np.all(np.isfinite(f.u)) and np.abs(f.u).min() > 0
    # the eigenvalue is the Rayleigh quotient of the solve on T
    r = f.info["intrinsic_result"]
    assert f.eigenvalue == pytest.approx(np.real(np.vdot(r.u, r.L @ r.u) / np.vdot(r.u, r.M @ r.u)), rel=1e-6)


def test_a_face_field_with_an_unrefined_intrinsic_form_stays_on_its_triangulation():
    mesh = obtuse_strip(6, 130.0, 0.3)
    T0 = triangulation_of(mesh)
    a = IntrinsicForm(torsion.levi_civita(mesh, dual="barycentric", intrinsic=T0).form, T0)
    f = torsion.optimal_field(mesh, n=1, on="faces", alpha=a)
    assert f.info["intrinsic"] is T0 and np.all(np.isfinite(f.u))


def _fuzz_mesh(seed):
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from tests.fuzz import make_case

    V, F, _ = make_case(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)          # the mollification
        return torsion.Mesh(V, F)


@pytest.mark.parametrize("seed", [30342, 50227])
def test_a_corner_that_keeps_encroaching_is_not_refined(seed):
    """Fuzz seeds 30342 (a lattice with two needles and an edge collapsed: 24 boundary edges next
    to a mollified zero-area face) and 50227 (a jittered patch with a 5e-9° corner): every split
    asks for more.  With no cap 991 vertices went in over 11 rounds (30342); stopped at the
    default cap max(64, 4 × boundary edges) what it had inserted left 21 traces that never reach
    their heads (50227).  A refinement the default cap stops is abandoned with a warning: the
    unrefined triangulation, every trace at its head, the obtuse boundary angles left."""
    m = _fuzz_mesh(seed)
    with pytest.warns(torsion.TorsionWarning, match="boundary refinement abandoned: the boundary kept asking"):
        T = torsion.intrinsic_delaunay(m, refine_boundary=True)
    assert T.n_inserted == 0 and T.n_encroached > 0 and T.nV == m.nV
    tr = T.trace_edges()
    assert np.isfinite(tr.end_error).all()
    assert (tr.end_error / np.maximum(T.lengths.mean(), T.lengths)).max() <= 1e-8
    T0 = torsion.intrinsic_delaunay(m)
    np.testing.assert_array_equal(T.lengths, T0.lengths)


def test_a_refinement_that_moves_the_area_is_not_kept():
    """Fuzz seed 50387: one collinear triangle, mollified to a 4e-5° needle.  Refining its
    boundary inserted 26 vertices whose near-flat triangles' lengths no longer fix their shape:
    the total area moved by 7e-6 of itself (splits and flips preserve it exactly).  Abandoned
    with a warning (REFINE_AREA_TOL = 1e-9): the unrefined triangulation, area unchanged."""
    from torsion.intrinsic.triangulation import REFINE_AREA_TOL
    m = _fuzz_mesh(50387)
    with pytest.warns(torsion.TorsionWarning, match="boundary refinement abandoned: the refined triangles' total area"):
        T = torsion.intrinsic_delaunay(m, refine_boundary=True)
    assert T.n_inserted == 0
    a0 = torsion.intrinsic_delaunay(m).mesh.face_areas.sum()
    assert abs(T.mesh.face_areas.sum() - a0) <= REFINE_AREA_TOL * a0


def test_a_refinement_whose_traces_miss_their_heads_is_not_kept():
    """Fuzz seed 70964 (a quadratic patch with two vertices merged: a 1e-8° corner by the
    boundary): the refinement inserted 8 vertices and two edges between them, traced over the
    input, never reached their heads — within the cap, with the area kept.  The refinement
    checks the traces of the edges around what it inserted (``_refinement_failure``, with the cap
    and the area); here it is abandoned with a warning: the unrefined triangulation, every trace
    at its head."""
    from torsion.intrinsic.triangulation import TRACE_TOL
    m = _fuzz_mesh(70964)
    with pytest.warns(torsion.TorsionWarning, match="boundary refinement abandoned: 2 of the edges at its 8"):
        T = torsion.intrinsic_delaunay(m, refine_boundary=True)
    assert T.n_inserted == 0 and T.nV == m.nV
    tr = T.trace_edges()
    assert (tr.end_error / np.maximum(T.lengths.mean(), T.lengths)).max() <= TRACE_TOL
    np.testing.assert_array_equal(T.lengths, torsion.intrinsic_delaunay(m).lengths)


def test_a_kept_refinement_traces_every_edge_to_its_head():
    """The check behind the previous test passes where the refinement is sound (a jittered disk
    with obtuse boundary angles: vertices inserted, no warning, every trace at its head)."""
    from torsion.intrinsic.triangulation import TRACE_TOL
    V, F = meshgen.disk(n_rings=4)
    rng = np.random.default_rng(3)
    V = V + 0.08 * rng.normal(size=V.shape) * np.r_[1, 1, 0]
    m = torsion.Mesh(V, F)
    with warnings.catch_warnings():
        warnings.simplefilter("error", torsion.TorsionWarning)
        T = torsion.intrinsic_delaunay(m, refine_boundary=True)
    assert T.n_inserted > 0
    tr = T.trace_edges()
    assert (tr.end_error / np.maximum(T.lengths.mean(), T.lengths)).max() <= TRACE_TOL


def test_a_sliver_next_to_a_split_boundary_edge_traces_to_its_head():
    """Fuzz seed 31752: after one boundary split beside a 5e-5° sliver, the trace to the inserted
    vertex runs along the boundary edge it lies on and crossed that edge's line in round-off — a
    failed trace (end_error inf) at most scales.  A ray that grazes the boundary now slides the
    rest of its length along the edge when that misses its straight continuation by ≤ 1e-9 of
    its length (torsion.intrinsic.trace), and every trace ends at its head, at every scale."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from tests.fuzz import make_case

    V, F, _ = make_case(31752)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        for scale in (1.0, 1e-20, 1e20):
            T = torsion.intrinsic_delaunay(torsion.Mesh(V / np.abs(V).max() * scale, F), refine_boundary=True)
            assert T.n_inserted == 1
            tr = T.trace_edges()
            assert np.isfinite(tr.end_error).all()
            assert (tr.end_error / np.maximum(T.lengths.mean(), T.lengths)).max() <= 1e-8
