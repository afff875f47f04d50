"""The log-map prototypes of benchmarks/logmap_candidates.py (issue 18's default log map on the
intrinsic Delaunay triangulation): each formula against an exact reference — a flat mesh, where
the log map is the identity of the plane — or against the toolbox it re-derives."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import torsion
from torsion import meshgen
from torsion.heat import VectorHeatSolver

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("logmap_candidates", REPO / "benchmarks" / "logmap_candidates.py")
lc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lc)


@pytest.fixture(scope="module")
def flat():
    """A jittered flat disk (tilted in space), its solver, the centre vertex and the exact log map."""
    V, F = meshgen.disk(n_rings=24, n_sectors=6)
    V = V.copy()
    rng = np.random.default_rng(3)
    inner = np.linalg.norm(V[:, :2], axis=1) < 0.95
    V[:, :2] += 0.003 * rng.standard_normal((len(V), 2)) * inner[:, None]
    V[:, 2] = 0.3 * V[:, 0] - 0.2 * V[:, 1]
    m = torsion.Mesh(V, F)
    S = VectorHeatSolver(m)
    s = int(np.argmin(np.linalg.norm(m.V[:, :2], axis=1)))
    X, Y, _ = torsion.laplacian.vertex_tangent_basis(m)
    dv = m.V - m.V[s]
    z = dv @ X[s] + 1j * (dv @ Y[s])                       # exact log map in the source frame
    return m, S, s, z


def test_heat_method_distance_is_the_toolbox_one():
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=3))
    S = VectorHeatSolver(m)
    u = S.solve_scalar_heat(np.eye(1, m.nV, 7).ravel())
    d = lc.heat_method_distance(S, u, 7)
    ref = S.geodesic_distance(7)
    assert np.abs(d - ref).max() <= 1e-12 * ref.max()


def test_dirichlet_heat_solves_the_interior_block(flat):
    m, S, s, _ = flat
    u = lc.dirichlet_heat(S, s)
    B = m.is_boundary_vertex
    assert np.all(u[B] == 0.0) and np.all(u[~B] > 0.0)
    r = (sp.diags(S.mass) + S.t * S.L) @ u
    r[s] -= 1.0
    assert np.abs(r[~B]).max() <= 1e-12 * S.mass.max()
    nd = lc.nd_heat(S, s)
    uN = S.solve_scalar_heat(np.eye(1, m.nV, s).ravel())
    np.testing.assert_allclose(nd, 0.5 * (uN + u), rtol=1e-13, atol=0)


def test_affine_moments_are_exact_on_a_flat_mesh(flat):
    """(w x, w, w|x|²) solves the augmented affine heat system on a flat mesh: σ² = 0, d₂ = |x|,
    p/w = x — away from the boundary, whose rescaled vertex tangent spaces (π/Θ) are not flat."""
    m, S, s, z = flat
    mo = lc.affine_moments(S, s)
    r = np.abs(z)
    near = (r > 0) & (r < 0.35)
    assert np.abs(mo["sigma2"][near]).max() <= 1e-8 * 0.35 ** 2
    assert np.abs(mo["d2"][near] - r[near]).max() <= 1e-8
    assert np.abs(np.exp(1j * mo["angle"][near]) - z[near] / r[near]).max() <= 1e-8
    # a curved mesh: the developments scatter, σ² ≥ 0 (positive path sum on a Delaunay mesh)
    ms = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=3))
    Ts, Ss = lc.intrinsic_solver(ms)
    mos = lc.affine_moments(Ss, 11)
    rel = mos["sigma2"] / np.maximum(mos["q_over_w"], 1e-300)
    assert rel.min() >= -1e-10 and np.median(rel) > 1e-4


def test_spread_blend_is_the_affine_distance_where_the_developments_agree(flat):
    m, S, s, z = flat
    r = lc.spread_blend(S, s)
    near = (np.abs(z) > 0) & (np.abs(z) < 0.35)
    assert np.all(r["lam"][near] > 0.999)
    assert np.abs(r["distance"][near] - np.abs(z[near])).max() <= 1e-6
    assert r["distance"][s] == 0.0 and np.all((r["lam"] >= 0) & (r["lam"] <= 1))


def test_vertex_gradient_of_a_linear_function(flat):
    m, S, s, _ = flat
    a = np.array([0.7, -0.2, 0.4])
    g = lc.vertex_gradient(S, m.V @ a)
    X, Y, N = torsion.laplacian.vertex_tangent_basis(m)
    ga = a - (a @ N[0]) * N[0]                            # the plane's normal is constant
    exp = X @ ga + 1j * (Y @ ga)
    inner = ~m.is_boundary_vertex
    assert np.abs(np.angle(g[inner] / exp[inner])).max() <= 1e-12


def test_upwind_direction_is_exact_with_exact_characteristics(flat):
    """Exact distance and back-characteristics on a flat mesh, no affine help (λ = 0): the
    position-weighted upwind interpolation (U1) reproduces the polar angle of the plane."""
    m, S, s, z = flat
    X, Y, _ = torsion.laplacian.vertex_tangent_basis(m)
    dv = m.V - m.V[s]
    outward = (dv * X).sum(1) + 1j * (dv * Y).sum(1)      # x − s in x's own frame
    d = np.abs(z)
    E = lc.upwind_direction(S, s, d, np.zeros(m.nV), np.ones(m.nV, complex), -outward / np.maximum(d, 1e-300))
    ok = d > 0
    err = np.abs(np.angle(E[ok] * np.conj(z[ok])))
    assert np.median(err) <= 1e-4 and err.max() <= 2e-3
    # one sweep leaves the normalisation of (U1) at its first guess: visibly worse (the sweeps matter)
    E1 = lc.upwind_direction(S, s, d, np.zeros(m.nV), np.ones(m.nV, complex), -outward / np.maximum(d, 1e-300),
                             iters=1)
    assert np.median(np.abs(np.angle(E1[ok] * np.conj(z[ok])))) > 10 * np.median(err)


def test_log_map_default_on_the_plane_and_on_the_idt(flat):
    m, S, s, z = flat
    r = lc.log_map_default(S, s)
    near = (np.abs(z) > 0) & (np.abs(z) < 0.35)
    assert np.abs(r["log"][near] - z[near]).max() <= 1e-5
    # on an intrinsic Delaunay triangulation, rotated into the input frame, against the exact sphere
    ms = torsion.Mesh(*meshgen.jittered_icosphere(4, jitter=0.25, seed=4))
    T, Si = lc.intrinsic_solver(ms)
    src = 17
    zi = lc.to_input_frame(T, src, lc.log_map_default(Si, src)["log"])
    U = ms.V / np.linalg.norm(ms.V, axis=1)[:, None]
    dist = np.arccos(np.clip(U @ U[src], -1, 1))
    ok = (dist > 0) & (dist < 0.9 * np.pi)
    rel = np.abs(np.abs(zi[ok]) - dist[ok]) / dist[ok]
    assert np.median(rel) < 0.005
    X, Y, Nv = torsion.laplacian.vertex_tangent_basis(ms)
    tt = U - (U @ U[src])[:, None] * U[src]
    tt -= (tt @ Nv[src])[:, None] * Nv[src]
    ex = np.arctan2(tt @ Y[src], tt @ X[src])
    err = np.degrees(np.abs(np.angle(zi[ok] * np.exp(-1j * ex[ok]))))
    assert np.median(err) < 0.1
