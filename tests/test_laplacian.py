"""Connection Laplacians (Sec. 4.2): vertex tangent spaces, transport, Hermitian PSD operators,
exactly parallel fields, and the spectrum against potpourri3d (MATH.md §6)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import torsion
from torsion import laplacian as lap
from torsion.connection import hinge_angles, levi_civita_angles, wrap_angle

from conftest import DATA, make, shared_mesh_path


def _smallest_eigs(L, M, k=10):
    w = spla.eigsh(sp.csc_matrix(L), k=k, M=sp.csc_matrix(M), sigma=-1e-6, which="LM")[0]
    return np.sort(w)




# ------------------------------------------------------------------ vertex tangent spaces
@pytest.mark.parametrize("name", ["jsphere", "disk", "annulus", "torus", "quadratic"])
def test_vertex_angles_are_rescaled_prefix_sums(name):
    m = make(name)
    A = lap.vertex_corner_angles(m).ravel()
    th = m.corner_angles.ravel()
    v = m.F.ravel()
    scale = np.where(m.is_boundary_vertex, np.pi, 2 * np.pi) / m.angle_sums
    # successor of corner k counter-clockwise: the corner of twin(prev(k)); its angle = A[k] + s θ_k
    h = np.arange(3 * m.nF)
    prev = (h // 3) * 3 + (h % 3 + 2) % 3
    tw = lap._twin(m)[prev]
    ok = tw >= 0
    np.testing.assert_allclose(A[tw[ok]], A[ok] + scale[v[ok]] * th[ok] - np.where(
        A[tw[ok]] < A[ok], 2 * np.pi, 0.0), atol=1e-10)
    # the last corner of a boundary vertex closes the half-turn: A + sθ = π
    np.testing.assert_allclose(A[~ok] + scale[v[~ok]] * th[~ok], np.pi, atol=1e-10)
    assert A.min() >= -1e-12 and A.max() < 2 * np.pi
    # each vertex has exactly one direction at angle 0
    zero = np.bincount(v[np.abs(A) < 1e-12], minlength=m.nV)
    assert np.all(zero == 1)


def test_edge_angles_boundary_and_basis(flat_disk):
    m = flat_disk
    a, b = lap.vertex_edge_angles(m)
    bd = m.is_boundary_edge
    np.testing.assert_allclose(a[bd], 0.0, atol=1e-12)      # i→j with the face on its left: angle 0
    np.testing.assert_allclose(b[bd], np.pi, atol=1e-12)    # seen from j it is the last edge
    X, Y, N = lap.vertex_tangent_basis(m)
    np.testing.assert_allclose(np.abs(N[:, 2]), 1.0, atol=1e-12)
    np.testing.assert_allclose((X * Y).sum(1), 0.0, atol=1e-12)
    # at interior vertices of a flat mesh the rescaled polar angle is the true angle in (X, Y)
    i, j = m.E.T
    d = m.V[j] - m.V[i]
    d /= np.linalg.norm(d, axis=1)[:, None]
    inner = ~m.is_boundary_vertex[i]
    got = np.cos(a)[:, None] * X[i] + np.sin(a)[:, None] * Y[i]
    np.testing.assert_allclose(got[inner], d[inner], atol=1e-10)


def test_transport_face_curvature_sums_to_euler(meshes):
    """Around a face, the vertex transport rotates by Σ (scaled corner angles) − π; over a closed
    mesh these sum to 2πχ (Gauss–Bonnet for the rescaled-angle connection)."""
    for name in ["jsphere", "torus", "genus2"]:
        m = meshes(name)
        rho = lap.vertex_transport(m)
        s = m.he_sign.reshape(-1, 3)
        e = m.he_edge.reshape(-1, 3)
        # transport around a→b→c→a: along an edge against its orientation the rotation is −ρ
        tot = (s * rho[e]).sum(1)
        scale = 2 * np.pi / m.angle_sums
        curv = (m.corner_angles * scale[m.F]).sum(1) - np.pi
        np.testing.assert_allclose(wrap_angle(tot - curv), 0.0, atol=1e-9)
        assert np.isclose(curv.sum(), 2 * np.pi * m.euler_characteristic)


# ------------------------------------------------------------------ operator properties
@pytest.mark.parametrize("on", ["faces", "vertices"])
@pytest.mark.parametrize("n", [1, 2, 4])
def test_hermitian_psd_and_real_block(on, n):
    m = make("jsphere")
    rng = np.random.default_rng(0)
    tors = rng.normal(scale=0.3, size=m.nE)
    L, M = torsion.laplacian.connection_laplacian(m, n=n, on=on, torsion=tors)
    assert np.abs(L - L.conj().T).max() < 1e-12
    assert np.all(M.diagonal() > 0)
    N = L.shape[0]
    assert N == (m.nF if on == "faces" else m.nV)
    lam = _smallest_eigs(L, M, k=4)
    assert lam[0] > -1e-9
    R = lap.to_real_block(L)
    assert abs(R - R.T).max() < 1e-12
    z = rng.normal(size=N) + 1j * rng.normal(size=N)
    x = lap.to_real_vector(z)
    assert np.isclose(x @ (R @ x), lap.field_energy(L, z))
    np.testing.assert_allclose(lap.from_real_vector(x), z)
    Rb = lap.to_real_block(L, layout="blocked")
    xb = lap.to_real_vector(z, layout="blocked")
    assert np.isclose(xb @ (Rb @ xb), lap.field_energy(L, z))
    # every eigenvalue of the complex operator appears twice in the real form
    Mr = sp.diags(np.repeat(M.diagonal(), 2))
    lam_r = _smallest_eigs(R, Mr, k=8)
    np.testing.assert_allclose(lam_r[0::2], lam, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(lam_r[1::2], lam, rtol=1e-7, atol=1e-10)


def test_energy_formula_dual():
    m = make("torus")
    rng = np.random.default_rng(1)
    alpha = rng.normal(size=m.nE)
    u = rng.normal(size=m.nF) + 1j * rng.normal(size=m.nF)
    L, M = lap.connection_laplacian(m, alpha=alpha, n=3, on="faces", star="barycentric")
    w = 1.0 / torsion.dec.star1_diagonal(m, "barycentric")
    fL, fR = m.edge_faces.T
    E = (w * np.abs(u[fL] - np.exp(3j * alpha) * u[fR]) ** 2).sum()
    assert np.isclose(lap.field_energy(L, u), E)
    np.testing.assert_allclose(M.diagonal(), m.face_areas)


def test_energy_formula_primal_and_torsion_sign():
    m = make("disk")
    rng = np.random.default_rng(2)
    beta = rng.normal(size=m.nE)
    z = rng.normal(size=m.nV) + 1j * rng.normal(size=m.nV)
    L, M = lap.connection_laplacian(m, n=2, on="vertices", torsion=beta)
    rho = lap.vertex_transport(m)
    w = torsion.dec.star1_diagonal(m, "cotan")
    i, j = m.E.T
    E = (w * np.abs(z[j] - np.exp(2j * (rho + beta)) * z[i]) ** 2).sum()
    assert np.isclose(lap.field_energy(L, z), E)
    # mass = barycentric lumped areas (Σ A_f / 3)
    A = np.bincount(m.F.ravel(), np.repeat(m.face_areas / 3, 3), minlength=m.nV)
    np.testing.assert_allclose(M.diagonal(), A)


def test_parallel_fields_have_zero_energy(flat_disk):
    m = flat_disk
    # faces: on a flat mesh α^LC = η and a constant vector is parallel for η
    np.testing.assert_allclose(levi_civita_angles(m), hinge_angles(m), atol=1e-12)
    c = np.array([0.6, -0.8, 0.0])
    for n in (1, 2, 4):
        z = lap.face_vectors_from_3d(m, np.tile(c, (m.nF, 1)))
        L, M = lap.connection_laplacian(m, n=n, on="faces")
        u = lap.to_power(z, n)
        assert lap.field_energy(L, u, M) < 1e-11
        # a random field is far from parallel
        rnd = np.exp(1j * np.random.default_rng(n).uniform(0, 2 * np.pi, m.nF))
        assert lap.field_energy(L, rnd, M) > 1.0
    # vertices: the constant field is carried by the transport along interior edges
    z = lap.vertex_vectors_from_3d(m, np.tile(c, (m.nV, 1)))
    rho = lap.vertex_transport(m)
    i, j = m.E.T
    inner = ~(m.is_boundary_vertex[i] | m.is_boundary_vertex[j])
    np.testing.assert_allclose((z[j] - np.exp(1j * rho) * z[i])[inner], 0.0, atol=1e-12)


def test_trivial_connection_parallel_field_zero_energy(meshes):
    """Any unit face field is parallel for the connection α_e = arg u_L − arg u_R; with the
    same α the dual Laplacian (power n) annihilates it — on meshes of every topology."""
    for name in ["torus", "genus2", "annulus"]:
        m = meshes(name)
        rng = np.random.default_rng(3)
        th = rng.uniform(0, 2 * np.pi, m.nF)
        fL, fR = m.edge_faces.T
        alpha = np.where(fR >= 0, th[fL] - th[np.maximum(fR, 0)], 0.0)
        L, M = lap.connection_laplacian(m, alpha=alpha, n=1, on="faces")
        assert lap.field_energy(L, np.exp(1j * th), M) < 1e-11
        L3, M3 = lap.connection_laplacian(m, alpha=alpha / 3, n=3, on="faces")
        assert lap.field_energy(L3, np.exp(1j * th), M3) < 1e-11


def test_torsion_equals_alpha_shift():
    m = make("genus2")
    tau = np.random.default_rng(4).normal(scale=0.1, size=m.nE)
    L1, _ = lap.connection_laplacian(m, on="faces", torsion=tau)
    L2, _ = lap.connection_laplacian(m, on="faces", alpha=levi_civita_angles(m) + tau)
    assert abs(L1 - L2).max() < 1e-12
    Lv1, _ = lap.connection_laplacian(m, on="vertices", torsion=tau, intrinsic=False)
    Lv2, _ = lap.connection_laplacian(m, on="vertices", alpha=lap.vertex_transport(m) + tau)
    assert abs(Lv1 - Lv2).max() < 1e-12


def test_gauge_invariance_of_primal_torsion():
    """β = d0 u is a pure gauge: the spectrum does not change (L_β = D L D* with D = e^{iu})."""
    m = make("torus")
    u = np.random.default_rng(5).normal(size=m.nV)
    beta = torsion.d0(m) @ u
    L0, M = lap.connection_laplacian(m, on="vertices")
    L1, _ = lap.connection_laplacian(m, on="vertices", torsion=beta)
    D = sp.diags(np.exp(1j * u))
    assert abs(L1 - D @ L0 @ D.conj()).max() < 1e-12
    np.testing.assert_allclose(_smallest_eigs(L1, M, 6), _smallest_eigs(L0, M, 6), rtol=1e-8)


def test_bad_input():
    m = make("disk")
    with pytest.raises(torsion.InputError, match="one value per edge"):
        lap.connection_laplacian(m, alpha=np.zeros(3))
    with pytest.raises(torsion.InputError, match="positive integer"):
        lap.connection_laplacian(m, n=0)
    with pytest.raises(torsion.InputError, match="on must be"):
        lap.connection_laplacian(m, on="edges")
    with pytest.raises(torsion.InputError, match="NaN"):
        lap.connection_laplacian(m, on="vertices", torsion=np.full(m.nE, np.nan))


# ------------------------------------------------------------------ peer test: potpourri3d
def _peer_meshes():
    return [DATA / "torus.obj", DATA / "disk.obj", DATA / "genus2.obj", "shared:spot.obj",
            "shared:camelhead.off"]


@pytest.mark.parametrize("intrinsic", [False, True], ids=["input", "intrinsic"])
@pytest.mark.parametrize("path", _peer_meshes(), ids=lambda p: str(p).split("/")[-1].replace("shared:", ""))
def test_spectrum_matches_potpourri3d(path, intrinsic):
    """Ours on the input triangulation against potpourri3d's with use_intrinsic_delaunay=False,
    and our default (the intrinsic Delaunay triangulation) against potpourri3d's default."""
    pp3d = pytest.importorskip("potpourri3d")
    if str(path).startswith("shared:"):
        path = shared_mesh_path(str(path)[7:])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        m = torsion.load_mesh(path)
    L, M = lap.connection_laplacian(m, on="vertices", **({} if intrinsic else {"intrinsic": False}))
    solver = pp3d.MeshVectorHeatSolver(m.V, m.F, use_intrinsic_delaunay=intrinsic)
    Lp = solver.get_connection_laplacian()
    if intrinsic:           # potpourri3d does not expose the intrinsic triangulation's vertex areas
        Mp = M
    else:
        Mp = sp.diags(pp3d.vertex_areas(m.V, m.F))
        np.testing.assert_allclose(M.diagonal(), Mp.diagonal(), rtol=1e-12)
    # same weights entry by entry (only the phases depend on the frames)
    assert abs(abs(L) - abs(Lp)).max() < 1e-9 * abs(L).max()
    lam = _smallest_eigs(L, M, 10)
    lam_p = _smallest_eigs(Lp, Mp, 10)
    np.testing.assert_allclose(lam, lam_p, rtol=1e-6)


def test_connection_argument_forms():
    m = make("torus")
    L_lc, _ = lap.connection_laplacian(m, on="faces")
    L_lc2, _ = lap.connection_laplacian(m, alpha="levi_civita", on="faces")
    L_c, _ = lap.connection_laplacian(m, alpha=torsion.Connection.levi_civita(m), on="faces")
    assert abs(L_lc - L_lc2).max() == 0 and abs(L_lc - L_c).max() == 0
    L_h, _ = lap.connection_laplacian(m, alpha="hinge", on="faces")
    L_h2, _ = lap.connection_laplacian(m, alpha=hinge_angles(m), on="faces")
    assert abs(L_h - L_h2).max() == 0 and abs(L_h - L_lc).max() > 1e-6
    with pytest.raises(torsion.InputError, match="unknown connection"):
        lap.connection_laplacian(m, alpha="flat", on="faces")
