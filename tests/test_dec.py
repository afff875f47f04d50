"""DEC operators and the dual quantities of Eq. 10 on the three duals."""
from __future__ import annotations

import igl
import numpy as np
import pytest

from torsion import dec


@pytest.mark.parametrize("name", ["jsphere", "disk", "genus2"])
def test_d1_d0_is_zero_and_laplacian_is_cotan(meshes, name):
    m = meshes(name)
    assert abs(dec.d1(m) @ dec.d0(m)).max() == 0
    L = dec.laplacian(m, "cotan")
    assert abs(L + igl.cotmatrix(m.V, m.F)).max() < 1e-12
    # barycentric star is positive everywhere
    assert (dec.star1_diagonal(m, "barycentric") > 0).all()


@pytest.mark.parametrize("dual", dec.DUALS)
@pytest.mark.parametrize("name", ["jsphere", "disk", "quadratic"])
def test_dual_cells_partition_area_and_angles(meshes, dual, name):
    m = meshes(name)
    q = dec.dual_quantities(m, dual)
    assert np.isclose(q.A_vertex.sum(), m.face_areas.sum(), rtol=1e-12)
    i, j = m.E.T
    phi = np.bincount(i, q.phi_tail, m.nV) + np.bincount(j, q.phi_head, m.nV)
    assert np.allclose(phi, m.angle_sums, atol=1e-12)
    # A_i = Σ_j A*ij
    A = np.bincount(i, q.A_star, m.nV) + np.bincount(j, q.A_star, m.nV)
    assert np.allclose(A, q.A_vertex, atol=1e-15)


def test_barycentric_and_mixed_areas_match_libigl(meshes):
    m = meshes("jsphere")
    Mb = igl.massmatrix(m.V, m.F, igl.MASSMATRIX_TYPE_BARYCENTRIC).diagonal()
    Mv = igl.massmatrix(m.V, m.F, igl.MASSMATRIX_TYPE_VORONOI).diagonal()   # Meyer's mixed areas
    assert np.allclose(dec.dual_quantities(m, "barycentric").A_vertex, Mb, rtol=1e-12)
    assert np.allclose(dec.dual_quantities(m, "mixed").A_vertex, Mv, rtol=1e-10)
    q = dec.dual_quantities(m, "barycentric")
    L, R = m.edge_faces.T
    assert np.allclose(q.A_star, (m.face_areas[L] + m.face_areas[R]) / 6)


def test_circumcentric_closed_forms(meshes):
    m = meshes("jsphere")
    q = dec.dual_quantities(m, "circumcentric")
    th = m.corner_angles.ravel()
    opp = np.arange(3 * m.nF) // 3 * 3 + (np.arange(3 * m.nF) % 3 + 2) % 3
    hL, hR = m.edge_halfedges.T
    tk, tl = th[opp[hL]], th[opp[hR]]
    ell = m.edge_lengths
    assert np.allclose(q.A_star, ell ** 2 * (1 / np.tan(tk) + 1 / np.tan(tl)) / 8, atol=1e-15)
    assert np.allclose(q.phi_tail, np.pi - tk - tl) and np.allclose(q.phi_head, np.pi - tk - tl)
    assert np.allclose(dec.star1_diagonal(m, "cotan"), 0.5 * (1 / np.tan(tk) + 1 / np.tan(tl)))
    # a jittered sphere has flipped dual edges on the circumcentric dual (Sec. 4.4), none on the barycentric one
    assert q.n_negative_areas > 0 and dec.dual_quantities(m, "barycentric").n_negative_areas == 0


def test_stars_and_bad_options(meshes):
    m = meshes("disk")
    assert np.allclose(dec.star0(m).diagonal(), dec.dual_quantities(m).A_vertex)
    assert np.allclose(dec.star2(m).diagonal() * m.face_areas, 1)
    from torsion import InputError
    with pytest.raises(InputError, match="unknown dual"):
        dec.dual_quantities(m, "voronoi")
    with pytest.raises(InputError, match="unknown Hodge star"):
        dec.star1(m, "diamond")


@pytest.mark.parametrize("name", ["jsphere", "disk"])
def test_barycentric_dual_geometry_against_3d_barycentres(meshes, name):
    """The dual quantities and barycentric star (computed per coordinate in the face frames)
    against the barycentre projected onto each halfedge in 3D: position, distance, angles."""
    m = meshes(name)
    q = dec.dual_quantities(m, "barycentric")
    V, F = m.V, m.F
    c = V[F].mean(axis=1)                                     # (nF, 3)
    tail, head = V[F], V[np.roll(F, -1, axis=1)]              # halfedge k: F[f, k] → F[f, k + 1]
    d = head - tail
    ell = np.linalg.norm(d, axis=2)
    rel = c[:, None, :] - tail
    x = (rel * d).sum(-1) / ell
    y = np.linalg.norm(np.cross(d, rel), axis=2) / ell
    at, ah = np.arctan2(y, x).ravel(), np.arctan2(y, ell - x).ravel()
    hL, hR = m.edge_halfedges.T
    inner = hR >= 0
    hRs = np.where(inner, hR, 0)
    phi_tail = at[hL] + np.where(inner, ah[hRs], 0.0)
    phi_head = ah[hL] + np.where(inner, at[hRs], 0.0)
    assert np.allclose(q.phi_tail, phi_tail, rtol=0, atol=1e-13)
    assert np.allclose(q.phi_head, phi_head, rtol=0, atol=1e-13)
    a = (0.25 * ell * y).ravel()
    A_star = a[hL] + np.where(inner, a[hRs], 0.0)
    assert np.allclose(q.A_star, A_star, rtol=1e-13, atol=0)
    # the barycentric star reads x and y too: |c − m| per face summed over the edge's faces
    seg = np.hypot(x - 0.5 * ell, y).ravel()
    s = (seg[hL] + np.where(inner, seg[hRs], 0.0)) / m.edge_lengths
    assert np.allclose(dec.star1_diagonal(m, "barycentric"), s, rtol=1e-13, atol=0)
