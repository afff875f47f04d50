"""Operators with ``intrinsic=``: connections, torsion, Hodge decomposition, trivial connections,
face and vertex fields and the vertex connection Laplacian on the intrinsic Delaunay
triangulation, with their results on the input mesh (torsion.intrinsic.transfer)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import torsion
from torsion import dec, meshgen
from torsion.connection import unwrapped_holonomy
from torsion.intrinsic import IntrinsicForm
from torsion.intrinsic.transfer import triangulation_of

from conftest import CLEAN_SHARED, flat_jittered_disk, make, shared_mesh_path


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return fn(*a, **k)


def _jsphere(level=3, seed=1, jitter=0.3):
    return _quiet(torsion.Mesh, *meshgen.jittered_icosphere(level, jitter=jitter, seed=seed), name="jsphere")


# ------------------------------------------------------------------------------ a Delaunay mesh
def test_on_a_delaunay_mesh_intrinsic_equals_input():
    """A regular icosphere is intrinsically Delaunay: no flip, the identity correspondence, and
    every operator gives the input's result to 1e-12."""
    m = make("sphere")
    T = triangulation_of(m)
    assert T.n_flips == 0
    for dual in dec.DUALS:
        a = torsion.levi_civita(m, dual=dual, intrinsic=True)
        assert isinstance(a, IntrinsicForm) and a.triangulation is T
        assert np.abs(a.form - torsion.levi_civita(m, dual=dual)).max() < 1e-12
    sing = torsion.poincare_hopf_singularities(m, n=4)
    a_in = torsion.trivial_connection(m, sing, n=4)
    a_it = torsion.trivial_connection(m, sing, n=4, intrinsic=True)
    assert np.abs(a_it.form - a_in).max() < 1e-12
    X_in = torsion.parallel_field(m, a_in, n=4, seed_face=7, angle=0.3)
    X_it = torsion.parallel_field(m, a_it, n=4, seed_face=7, angle=0.3)
    assert np.abs(X_in - X_it).max() < 1e-10
    for on in ("faces", "vertices"):
        # n = 2 on the icosphere: a five-fold eigenvalue (exact symmetry); the field is the start's
        # projection onto it, which round-off of the operator moves by up to ~tol (the Krylov space
        # holds 4 of its 5 directions exactly, the fifth grows from round-off) — converged to
        # 1e-10 both have the whole space and agree to round-off
        f_in = torsion.optimal_field(m, n=2, on=on, intrinsic=False, tol=1e-10)
        f_it = torsion.optimal_field(m, n=2, on=on, intrinsic=True, tol=1e-10)
        assert np.allclose(f_in.eigenvalue, f_it.eigenvalue, rtol=1e-10)
        # the same field up to one global phase (the eigenvector's)
        c = np.vdot(f_in.u, f_it.u)
        assert np.abs(f_it.u - f_in.u * c / abs(c)).max() < 1e-8
    # the face look-ups are the identity without tracing; tracing agrees
    for loc in (T.locate(np.arange(m.nF), np.full((m.nF, 3), 1 / 3)),
                T.locate_on_input(np.arange(m.nF), np.full((m.nF, 3), 1 / 3))):
        assert np.array_equal(loc.face, np.arange(m.nF)) and np.abs(loc.rotation).max() < 1e-12
    g, rot = torsion.intrinsic.transfer.face_points_to_intrinsic(T, np.arange(m.nF))
    assert np.array_equal(g, np.arange(m.nF)) and not rot.any()
    L0, _ = torsion.connection_laplacian(m, on="vertices", n=3, intrinsic=False)
    L1, _ = torsion.connection_laplacian(m, on="vertices", n=3)
    assert abs(L0 - L1).max() < 1e-12 * abs(L0).max()


# ------------------------------------------------------------------------------ edge-based
@pytest.mark.parametrize("name", ["jsphere", "genus2", "disk", "annulus", "quadratic"])
def test_intrinsic_connections_gauss_bonnet_and_holonomy(name):
    m = _jsphere() if name == "jsphere" else make(name)
    for dual in dec.DUALS:
        lc = _quiet(torsion.levi_civita, m, dual=dual, intrinsic=True)
        T = lc.triangulation
        q = dec.dual_quantities(T.mesh, dual)
        inner = ~T.mesh.is_boundary_edge      # a boundary edge opposite an obtuse angle cannot be flipped
        assert (q.A_star[inner] <= 0).sum() == 0
        C = torsion.Connection(T.mesh, lc.form)
        total = np.nansum(C.curvature()) + C.boundary_turning().sum()
        assert abs(total - 2 * np.pi * m.euler_characteristic) < 1e-9
        # Eq. 10 moves curvature between vertices, never creates it (closed meshes)
        if m.is_closed:
            assert abs(unwrapped_holonomy(T.mesh, lc.form - torsion.hinge(T.mesh)).sum()) < 1e-10
    eta = torsion.hinge(m, intrinsic=True)
    assert eta.triangulation is T
    tau = torsion.torsion(m, None, eta)
    d = torsion.hodge_decomposition(m, tau)
    assert d.triangulation is T
    assert np.abs(d.exact + d.coexact + d.harmonic - tau.form).max() < 1e-10 * max(1.0, np.abs(tau.form).max())
    # vertex holonomy is unchanged by the exact part (d1ᵀ f keeps every holonomy)
    assert np.abs(unwrapped_holonomy(T.mesh, d.exact)).max() < 1e-10


@pytest.mark.shared
@pytest.mark.parametrize("name", sorted(CLEAN_SHARED))
def test_no_negative_circumcentric_area_and_gauss_bonnet_on_shared_meshes(name):
    m = torsion.load_mesh(shared_mesh_path(name))
    lc = torsion.levi_civita(m, dual="circumcentric", intrinsic=True)
    T = lc.triangulation
    inner = ~T.mesh.is_boundary_edge          # boundary edges are never flipped (airplane: 28 opposite
    q = dec.dual_quantities(T.mesh, "circumcentric")        # obtuse angles, mountain: 1)
    assert (q.A_star[inner] <= 0).sum() == 0
    assert np.all(dec.star1_diagonal(T.mesh, "cotan")[inner] >= -1e-12)
    C = torsion.Connection(T.mesh, lc.form)
    total = np.nansum(C.curvature()) + C.boundary_turning().sum()
    assert abs(total - 2 * np.pi * m.euler_characteristic) < 1e-8


@pytest.mark.parametrize("name", ["jsphere", "genus2", "torus"])
def test_intrinsic_trivial_connection_indices_on_the_input(name):
    """Solved on the intrinsic triangulation, read back on the input mesh: the connection's
    indices and those of the field moved to the input faces are the prescribed ones."""
    m = _jsphere(3, seed=2, jitter=0.25) if name == "jsphere" else make(name)
    sing = torsion.poincare_hopf_singularities(m, n=4)
    form = torsion.trivial_connection(m, sing, n=4, intrinsic=True)
    assert torsion.connection_indices(m, form, n=4) == sing
    X = torsion.parallel_field(m, form, n=4)
    assert X.shape == (m.nF, 3) and np.allclose(np.linalg.norm(X, axis=1), 1)
    assert np.allclose((X * m.face_normals).sum(1), 0, atol=1e-12)
    assert torsion.field_indices(m, X, n=4) == sing
    res = torsion.trivial_connection(m, sing, n=4, intrinsic=True, full_output=True)
    assert max(res.residuals().values()) < 1e-9
    assert np.abs(res.field() - X).max() < 1e-12


def test_intrinsic_trivial_connection_face_potential_rotates_the_field():
    """A torsion potential f (per input face, sampled at the intrinsic faces) rotates the
    intrinsic parallel field by exactly f_T − f_T(seed) on the intrinsic faces."""
    m = _jsphere(3, seed=4)
    sing = torsion.poincare_hopf_singularities(m, n=1)
    f = 1.5 * m.face_barycenters[:, 2]
    a0 = torsion.trivial_connection(m, sing, n=1, intrinsic=True)
    a1 = torsion.trivial_connection(m, sing, n=1, intrinsic=True, torsion_potential=f)
    T = a0.triangulation
    fT = torsion.intrinsic.transfer.face_values_from_input(T, f)
    th0 = torsion.parallel_field_angles(T.mesh, None, a0.form, seed_face=0)
    th1 = torsion.parallel_field_angles(T.mesh, None, a1.form, seed_face=0)
    d = np.angle(np.exp(1j * (th1 - th0 - (fT - fT[0]))))
    assert np.abs(d).max() < 1e-9


# ------------------------------------------------------------------------------ fields
def test_intrinsic_face_field_hard_constraints_hold_on_the_input():
    m = _jsphere(3, seed=5)
    rng = np.random.default_rng(0)
    faces = [3, 400, 900]
    cons = {f: np.cross(m.face_normals[f], rng.normal(size=3)) for f in faces}
    res = torsion.optimal_field(m, n=4, constraints=cons, hard=True, intrinsic=True)
    assert res.mesh is m and res.u.shape == (m.nF,)
    for f, v in cons.items():
        e1, e2 = m.frames
        z = np.dot(v, e1[f]) + 1j * np.dot(v, e2[f])
        assert abs(np.angle(res.u[f] / np.exp(4j * np.angle(z)))) < 1e-9
    assert isinstance(res, torsion.AlignedField) and res.info["intrinsic"] is triangulation_of(m)
    with pytest.raises(torsion.InputError, match="does not carry over"):
        torsion.optimal_field(m, n=4, torsion=np.zeros(m.nE), intrinsic=True)


@pytest.mark.parametrize("n", [1, 4])
def test_face_fields_move_between_the_frames_exactly_on_a_plane(n):
    """A constant direction of a planar mesh, in the power representation of each face frame
    (e1 along the face's first edge): moved to the intrinsic faces (targets) it is the same
    direction in the intrinsic frames, and moved back it is the input's, to round-off — in
    both directions (the rotation of locate_on_input is intrinsic → input, so it is subtracted)."""
    m = flat_jittered_disk()
    T = triangulation_of(m)
    assert T.n_flips > 5
    P = m.V[:, :2]

    def first_edge_angle(F):
        d = P[F[:, 1]] - P[F[:, 0]]
        return np.arctan2(d[:, 1], d[:, 0])

    a = 0.37
    u_in = np.exp(1j * n * (a - first_edge_angle(m.F)))
    u_it = np.exp(1j * n * (a - first_edge_angle(T.F)))
    moved = torsion.intrinsic.transfer.face_field_from_input(T, u_in, n)
    assert np.abs(moved - u_it).max() < 1e-12
    assert np.abs(torsion.intrinsic.transfer.face_field_to_input(T, u_it, n) - u_in).max() < 1e-12
    # a guidance field given per input face is followed exactly with an infinite weight
    g = np.tile([np.cos(a), np.sin(a), 0.0], (m.nF, 1))
    res = torsion.optimal_field(m, n=n, align=g, alignment_weight=np.inf, intrinsic=True)
    assert np.abs(res.u / np.abs(res.u) - u_in).max() < 1e-10


def test_intrinsic_face_field_smoothest_and_curvature_aligned():
    m = _quiet(torsion.Mesh, *meshgen.ellipsoid(4, 1.0, 0.8, 0.6, jitter=0.2, seed=3))
    res = torsion.optimal_field(m, n=2, intrinsic=True)
    assert np.all(np.isfinite(res.u)) and res.vectors.shape == (m.nF, 3)
    assert sum(res.singularities().values()) == 2 * m.euler_characteristic
    al = torsion.optimal_field(m, n=2, align="curvature", alignment_weight=np.inf, intrinsic=True)
    # with an infinite weight the field is the principal direction field sampled on the intrinsic faces
    q = torsion.principal_curvatures(m, on="faces").direction_field(2)
    ok = np.abs(q) > 1e-3 * np.abs(q).max()
    d = np.angle(al.u[ok] / q[ok]) / 2
    assert np.median(np.abs(d)) < np.radians(5)


def test_face_fields_default_to_the_intrinsic_triangulation():
    """FACE_FIELDS_INTRINSIC (measured, docs/intrinsic.md): smoothest and aligned face fields are
    solved on the intrinsic Delaunay triangulation unless a dual 1-form on the input's edges is
    given; the record's operator, eigenvalue and energy are those of the solve on the intrinsic
    faces (info["intrinsic_result"]), its field on the input faces."""
    from torsion.intrinsic.transfer import FACE_FIELDS_INTRINSIC, IntrinsicForm
    assert FACE_FIELDS_INTRINSIC is True
    m = _jsphere(3, seed=6)
    T = triangulation_of(m)
    res = torsion.optimal_field(m, n=4, tol=1e-10)
    assert res.info["intrinsic"] is T and res.mesh is m and res.u.shape == (m.nF,)
    inner = res.info["intrinsic_result"]
    assert inner.mesh is T.mesh and res.L is inner.L and np.allclose(res.eigenvalue, inner.eigenvalue)
    assert np.isclose(torsion.laplacian.field_energy(inner.L, inner.u), inner.energy[0], rtol=1e-10)
    assert res.unit_energy == inner.unit_energy
    np.testing.assert_allclose(res.u, torsion.intrinsic.transfer.face_field_to_input(T, inner.u, 4))
    # the input's own operator with intrinsic=False; the smooth λ on the unit sphere is n = 4
    ref = torsion.optimal_field(m, n=4, tol=1e-10, intrinsic=False)
    assert "intrinsic" not in ref.info and ref.L.shape == inner.L.shape
    assert abs(res.eigenvalue[0] - 4) < abs(ref.eigenvalue[0] - 4)
    # a torsion 1-form on the input's edges keeps the input; one on the intrinsic edges the iDT
    f = np.sin(2 * m.face_barycenters[:, 0])
    tw = torsion.optimal_field(m, n=4, torsion=torsion.exact_form(m, f), tol=1e-10)
    assert "intrinsic" not in tw.info
    fT = torsion.intrinsic.transfer.face_values_from_input(T, f)
    tT = torsion.optimal_field(m, n=4, torsion=IntrinsicForm(torsion.exact_form(T.mesh, fT), T), tol=1e-10)
    assert tT.info["intrinsic"] is T and np.isclose(tT.eigenvalue[0], res.eigenvalue[0], rtol=1e-8)
    al = torsion.optimal_field(m, n=4, align="curvature")
    assert al.info["intrinsic"] is T


def test_intrinsic_vertex_fields_are_in_the_input_bases():
    """Vertex fields default to the intrinsic triangulation; with a torsion potential u (β = d0 u)
    the twisted field is e^{inu} × the untwisted one (a gauge change) exactly as on the input."""
    m = make("genus2")
    f0 = torsion.optimal_field(m, n=2, on="vertices", tol=1e-12)
    T = triangulation_of(m)
    L, M = torsion.connection_laplacian(m, n=2, on="vertices")
    assert abs(L - f0.L).max() < 1e-13 * abs(L).max()
    u = 0.7 * np.sin(m.V[:, 1])
    beta = dec.d0(m) @ u
    f1 = torsion.optimal_field(m, n=2, on="vertices", torsion=beta, tol=1e-12)
    assert np.allclose(f1.eigenvalue, f0.eigenvalue, rtol=1e-8)
    g = f1.u * np.exp(-2j * u)
    c = np.vdot(f0.u, g)
    assert np.abs(g - f0.u * c / abs(c)).max() < 1e-8 * np.abs(f0.u).max()
    # the vertex transport of the intrinsic Laplacian, moved into the input bases, is a rotation
    assert T.n_flips > 0


def test_intrinsic_is_refused_where_it_cannot_apply():
    m = make("torus")
    with pytest.raises(torsion.InputError, match="T.mesh"):
        torsion.connection_laplacian(m, on="faces", intrinsic=True)
    with pytest.raises(torsion.InputError, match="intrinsic"):
        torsion.levi_civita(m, intrinsic="yes")
    other = triangulation_of(make("disk"))
    with pytest.raises(torsion.InputError, match="another mesh"):
        torsion.levi_civita(m, intrinsic=other)
