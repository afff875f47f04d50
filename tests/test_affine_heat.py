"""Affine heat method, local log map (torsion.affine_heat): potpourri3d's "AffineLocal" as the
peer (zero torsion, same mesh and heat time), the exact twist of a torsion potential, the
exactness of the development on a flat surface, components and bad input."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import torsion
from torsion import heat, meshgen
from torsion.affine_heat import AffineLogMap, affine_log_map

from conftest import DATA, shared_mesh_path

pp3d = pytest.importorskip("potpourri3d")


def _load(name):
    p = shared_mesh_path(name.split(":", 1)[1]) if name.startswith("shared:") else DATA / name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.load_mesh(p)


def _middle_vertex(mesh):
    s = int(np.argmin(np.linalg.norm(mesh.V - mesh.V.mean(0), axis=1)))
    return s if not mesh.is_boundary_vertex[s] else int(np.flatnonzero(~mesh.is_boundary_vertex)[0])


def _pp3d_x_angle(mesh, solver, s):
    """Polar angle, in our tangent coordinates of s, of potpourri3d's basis X (an edge s→j)."""
    bx, _, bn = solver.get_tangent_frames()
    th_ij, th_ji = torsion.laplacian.vertex_edge_angles(mesh)
    at_i, at_j = np.flatnonzero(mesh.E[:, 0] == s), np.flatnonzero(mesh.E[:, 1] == s)
    nbr = np.concatenate([mesh.E[at_i, 1], mesh.E[at_j, 0]])
    ang = np.concatenate([th_ij[at_i], th_ji[at_j]])
    d = mesh.V[nbr] - mesh.V[s]
    d -= np.outer(d @ bn[s], bn[s])
    cos = (d @ bx[s]) / np.linalg.norm(d, axis=1)
    k = int(np.argmax(cos))
    assert cos[k] > 0.999
    return ang[k]


@pytest.mark.parametrize("name", ["jittered_sphere.obj", "torus.obj", "disk.obj", "genus2.obj",
                                  "shared:spot.obj", "shared:lilium.obj", "shared:chassis-upright.off"])
def test_matches_potpourri3d_affine_local(name):
    mesh = _load(name)
    s = _middle_vertex(mesh)
    ours = affine_log_map(mesh, source=s, intrinsic=False)
    solver = pp3d.MeshVectorHeatSolver(mesh.V, mesh.F, use_intrinsic_delaunay=False)
    ref = solver.compute_log_map(s, strategy="AffineLocal")
    zo = (ours[:, 0] + 1j * ours[:, 1]) * np.exp(-1j * _pp3d_x_angle(mesh, solver, s))
    zp = ref[:, 0] + 1j * ref[:, 1]
    ok = np.abs(zp) > 1e-12
    ok[s] = False
    assert ok.mean() > 0.99
    rel = np.abs(zo[ok] - zp[ok]) / np.abs(zp[ok])
    assert np.median(rel) < 1e-10 and rel.max() < 1e-6, (np.median(rel), rel.max())


def test_torsion_potential_twists_by_minus_its_difference():
    mesh = _load("genus2.obj")
    s = 11
    u = 1.5 * mesh.V[:, 0] + np.sin(mesh.V[:, 1])
    base = AffineLogMap(mesh).log_map(s)
    tw = AffineLogMap(mesh, torsion_potential=u).log_map(s)
    zb, zt = base[:, 0] + 1j * base[:, 1], tw[:, 0] + 1j * tw[:, 1]
    np.testing.assert_allclose(np.abs(zt), np.abs(zb), rtol=1e-12, atol=1e-15)
    ok = np.abs(zb) > 0
    d = np.angle(zt[ok] * np.conj(zb[ok]) * np.exp(1j * (u[ok] - u[s])))
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    # the same torsion given as the 1-form β = d0 u (its own operator) agrees
    beta = torsion.d0(mesh) @ u
    tb = AffineLogMap(mesh, torsion=beta).log_map(s)
    np.testing.assert_allclose(tb, tw, atol=1e-9 * np.abs(base).max())
    # and the twist matches the vector heat method's convention
    vh = heat.VectorHeatSolver(mesh, torsion_potential=u).log_map(s)
    zv = vh[:, 0] + 1j * vh[:, 1]
    zvb = heat.VectorHeatSolver(mesh).log_map(s)
    zvb = zvb[:, 0] + 1j * zvb[:, 1]
    ok = ok & (np.abs(zv) > 0)
    np.testing.assert_allclose(np.angle(zv[ok] * np.conj(zvb[ok]) * np.conj(zt[ok]) * zb[ok]), 0.0, atol=1e-8)


def test_development_is_exact_on_a_flat_disk(flat_disk):
    """A planar mesh: the affine transport is exactly flat at interior vertices, so x − s is an
    affine-parallel section and heat flow returns it (the boundary's rescaled angles perturb it
    slightly); the vector heat method's integrated distance is off by a few % of a ring."""
    m = flat_disk
    s = int(np.argmin(np.linalg.norm(m.V, axis=1)))
    X, Y, _ = torsion.vertex_tangent_basis(m)
    exact = np.stack([(m.V - m.V[s]) @ X[s], (m.V - m.V[s]) @ Y[s]], axis=1)
    err = np.linalg.norm(affine_log_map(m, source=s) - exact, axis=1)
    err_vhm = np.linalg.norm(heat.log_map(m, source=s, strategy="vector_heat") - exact, axis=1)
    h = m.mean_edge_length
    assert np.median(err) < 1e-5 * h and err.max() < 1e-2 * h
    assert np.median(err_vhm) > 100 * np.median(err)


def test_components_and_bad_input():
    V1, F1 = meshgen.icosphere(2)
    V = np.concatenate([V1, V1 + 3.0])
    F = np.concatenate([F1, F1 + len(V1)])
    m = torsion.Mesh(V, F)
    with pytest.raises(torsion.InputError, match="not reachable"):
        AffineLogMap(m).log_map(5)
    lm = AffineLogMap(m).log_map(5, unreachable="nan")
    assert np.isfinite(lm[: len(V1)]).all() and np.isnan(lm[len(V1):]).all()
    E = torsion.InputError
    a = AffineLogMap(m)
    for bad in (len(V), -1, True, 2.0):
        with pytest.raises(E):
            a.log_map(bad)
    with pytest.raises(E, match="not both"):
        AffineLogMap(m, torsion_potential=np.zeros(m.nV), torsion=np.zeros(m.nE))
    with pytest.raises(E, match="heat time"):
        AffineLogMap(m, t=-1.0)
    with pytest.raises(E, match="torsion.potential"):
        AffineLogMap(m, torsion_potential=np.zeros(3))
