"""The default log map (strategy "spread_blend", torsion/heat/spread_blend.py): each formula
against an exact reference — a flat mesh, where the log map is the identity of the plane; exact
sphere geodesics with a convergence order; the torsion's analytic twist; scale, components,
boundary sources — and the one-source query against the batched one.

(Ported from the prototype's tests, tests/test_logmap_candidates.py; the library strategy was
checked equal to the prototype benchmarks/logmap_candidates.py ``log_map_default`` to 2e-14
relative on a jittered sphere, a disk and spot before the prototype was removed.)"""
from __future__ import annotations

import numpy as np
import pytest

import torsion
from torsion import heat, meshgen
from torsion.heat import VectorHeatSolver
from torsion.heat import spread_blend as sb


def _exact_plane(m, s):
    """The exact log map of a flat mesh in the source frame, and x − s in each vertex's frame."""
    X, Y, _ = torsion.laplacian.vertex_tangent_basis(m)
    dv = m.V - m.V[s]
    return dv @ X[s] + 1j * (dv @ Y[s]), (dv * X).sum(1) + 1j * (dv * Y).sum(1)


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
    S = VectorHeatSolver(m, intrinsic=False)           # the internals below work in the solver mesh's frames
    s = int(np.argmin(np.linalg.norm(m.V[:, :2], axis=1)))
    return m, S, s, _exact_plane(m, s)[0]


def _parts(S, s):
    return S.log_map(s, return_parts=True)


def test_it_is_the_default_and_the_old_default_stays_by_name(flat):
    m, S, s, _ = flat
    assert heat.DEFAULT_LOG_MAP_STRATEGY == "spread_blend" and _parts(S, s)["strategy"] == "spread_blend"
    assert "hybrid" in heat.LOG_MAP_STRATEGIES and _parts(S, s)["strategy"] == "spread_blend"
    np.testing.assert_array_equal(S.log_map(s), S.log_map(s, strategy="spread_blend"))
    assert not np.array_equal(S.log_map(s), S.log_map(s, strategy="hybrid"))


def test_second_moment_is_exact_on_a_flat_mesh(flat):
    """(w x, w, w|x|²) solves the augmented affine heat system on a flat mesh: ς = 0, d₂ = |x|,
    p/w = x — away from the boundary, whose rescaled vertex tangent spaces (π/Θ) are not flat."""
    m, S, s, z = flat
    P = _parts(S, s)
    r = np.abs(z)
    near = (r > 0) & (r < 0.35)
    assert np.abs(P["spread"][near]).max() <= 1e-4          # ς = √|σ²|/d₂: √ of round-off
    assert np.abs(P["d2"][near] - r[near]).max() <= 1e-8
    assert np.all(P["lam"][near] > 0.999)
    # a curved mesh on its intrinsic Delaunay triangulation: the developments scatter, σ² ≥ 0
    ms = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=3))
    Ps = _parts(VectorHeatSolver(torsion.intrinsic.triangulation_of(ms).mesh), 11)
    assert np.median(Ps["spread"]) > 1e-2 and np.all((Ps["lam"] >= 0) & (Ps["lam"] <= 1))


def test_exact_on_a_flat_disk(flat):
    """Distance and polar angle against the plane's: exact near the source, where the affine
    development is trusted; beyond it the heat method's distance (first order) and the upwind
    angle, within 1% and 0.2° over the whole disk."""
    m, S, s, z = flat
    P = _parts(S, s)
    log = P["log"] @ np.array([1.0, 1j])
    r = np.abs(z)
    near = (r > 0) & (r < 0.35)
    assert np.abs(log[near] - z[near]).max() <= 1e-5
    assert P["distance"][s] == 0.0 and np.all(log[s] == 0)
    ok = r > 0
    rel = np.abs(np.abs(log[ok]) - r[ok]) / r[ok]
    ang = np.degrees(np.abs(np.angle(log[ok] * np.conj(z[ok]))))
    assert np.median(rel) < 2e-3 and rel.max() < 0.03
    assert np.median(ang) < 0.05 and ang.max() < 1.0


def test_a_source_on_a_straight_boundary_of_a_flat_square():
    """Boundary vertices of a straight side have Θ = π, so their rescaled tangent spaces are flat:
    a source there gets the plane's log map (half-disk of polar angles)."""
    n = 25
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    rng = np.random.default_rng(5)
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    inner = (V[:, 0] > 0) & (V[:, 0] < 1) & (V[:, 1] > 0) & (V[:, 1] < 1)
    V[inner, :2] += 0.004 * rng.standard_normal((inner.sum(), 2))
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    m = torsion.Mesh(V, F)
    s = int(idx[0, n // 2])                                # the middle of the side y = 0
    assert m.is_boundary_vertex[s]
    z = _exact_plane(m, s)[0]
    log = VectorHeatSolver(m).log_map(s) @ np.array([1.0, 1j])
    r = np.abs(z)
    ok = r > 0
    near = ok & (r < 0.2)
    assert np.abs(log[near] - z[near]).max() <= 1e-4
    rel = np.abs(np.abs(log[ok]) - r[ok]) / r[ok]
    ang = np.degrees(np.abs(np.angle(log[ok] * np.conj(z[ok]))))
    assert np.median(rel) < 5e-3 and np.median(ang) < 0.1 and np.isfinite(log).all()


def test_vertex_gradient_of_a_linear_function(flat):
    m, S, s, _ = flat
    a = np.array([0.7, -0.2, 0.4])
    g = sb.vertex_gradient(S, m.V @ a)
    X, Y, N = torsion.laplacian.vertex_tangent_basis(m)
    ga = a - (a @ N[0]) * N[0]                            # the plane's normal is constant
    exp = X @ ga + 1j * (Y @ ga)
    inner = ~m.is_boundary_vertex
    assert np.abs(np.angle(g[inner] / exp[inner])).max() <= 1e-12


def test_characteristic_gradient_drops_the_switch_term(flat):
    """Two radial distance estimates d₂ = 1.02 r, h = r blended by a trust λ that varies across
    the radial direction: the characteristic λ∇d₂ + (1 − λ)∇h is (1 + 0.02λ)∇r, radial to
    round-off, while the gradient of the blend, ∇d = that + (d₂ − h)∇λ, is turned by the
    disagreement times ∇λ (here ≈ 0.2–0.6°)."""
    m, S, s, z = flat
    r, phi = np.abs(z), np.angle(z)
    lam = 0.5 * (1.0 + np.cos(3.0 * phi))
    g = sb.characteristic_gradient(S, 1.02 * r, r, lam)
    gr = sb.vertex_gradient(S, r)
    gd = sb.vertex_gradient(S, lam * 1.02 * r + (1.0 - lam) * r)
    ok = (r > 0.2) & (r < 0.8) & ~m.is_boundary_vertex
    assert np.abs(np.angle(g[ok] / gr[ok])).max() < 1e-12
    np.testing.assert_allclose(np.abs(g[ok]), (1.0 + 0.02 * lam[ok]) * np.abs(gr[ok]), rtol=1e-12)
    turn = np.degrees(np.abs(np.angle(gd[ok] / gr[ok])))
    assert np.median(turn) > 0.1
    # λ = 0: the estimate d₂ is not looked at (NaN there is harmless)
    g0 = sb.characteristic_gradient(S, np.full(m.nV, np.nan), r, np.zeros(m.nV))
    np.testing.assert_array_equal(g0, gr)


def test_upwind_direction_is_exact_with_exact_characteristics(flat):
    """Exact distance and back-characteristics on a flat mesh, no affine help (λ = 0): the
    position-weighted upwind interpolation (U1) reproduces the polar angle of the plane."""
    m, S, s, _ = flat
    z, outward = _exact_plane(m, s)
    d = np.abs(z)
    back = -outward / np.maximum(d, 1e-300)
    E = sb.upwind_direction(S, s, d, np.zeros(m.nV), np.ones(m.nV, complex), back)
    ok = d > 0
    err = np.abs(np.angle(E[ok] * np.conj(z[ok])))
    assert np.median(err) <= 1e-4 and err.max() <= 2e-3
    # one sweep leaves the normalisation of (U1) at its first guess: visibly worse (the sweeps matter)
    E1 = sb.upwind_direction(S, s, d, np.zeros(m.nV), np.ones(m.nV, complex), back, sweeps=1)
    assert np.median(np.abs(np.angle(E1[ok] * np.conj(z[ok])))) > 10 * np.median(err)


def _captured_tail(S, sources, monkeypatch, reach=None):
    """The solves' columns the default log map hands to its compiled tail for ``sources``
    (one batch), and what the tail returned (with the upwind step's input rows)."""
    import torsion.heat.upwind as up
    seen = []
    real = up.spread_blend_tail

    def spy(*args, **kw):
        out = real(*args, **dict(kw, keep=True))
        seen.append((args, kw, out))
        return out
    monkeypatch.setattr(up, "spread_blend_tail", spy)
    sb.spread_blend_log_maps(S, np.asarray(sources, np.int64), reach)
    monkeypatch.setattr(up, "spread_blend_tail", real)
    return seen[0]


@pytest.mark.parametrize("case", ["jsphere", "torus", "disk", "genus2"])
def test_compiled_upwind_step_equals_the_numpy_reference(case, monkeypatch):
    """The compiled upwind step (torsion.heat.upwind) against the NumPy implementation it replaced
    (tests/upwind_reference.py: the same decisions, sweeps as SciPy triangular solves), on the
    inputs of real default log maps from 3 sources each: the same directions to round-off
    (measured ≤ 1.1e-14 here; the whole log maps ≤ 7e-12 on five shared meshes); each row of the batch
    equals its own one-source call bit for bit (no state is shared between rows)."""
    from conftest import make
    from upwind_reference import reference_upwind_direction
    m = make(case)
    S = VectorHeatSolver(m)
    src = np.array([0, m.nV // 3, (2 * m.nV) // 3])
    args, kw, out = _captured_tail(S, src, monkeypatch)
    s, sweeps = args[5], args[14]
    d, lam, near, back = out["rows"]
    E = sb.upwind_direction(S, s, d, lam, near, back, sweeps)
    assert E.shape == (3, S.mesh.nV)
    np.testing.assert_array_equal(E, out["E"].T)              # the tail's own upwind step: the same bits
    for r in range(3):
        ref = reference_upwind_direction(S, int(s[r]), d[r], lam[r], near[r], back[r], sweeps)
        fin = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(E[r]), fin)
        assert np.abs(E[r][fin] - ref[fin]).max() <= 1e-12
        np.testing.assert_array_equal(sb.upwind_direction(S, int(s[r]), d[r], lam[r], near[r], back[r], sweeps), E[r])


@pytest.mark.parametrize("case", ["jsphere", "torus", "disk", "genus2", "components"])
def test_compiled_blend_equals_the_numpy_reference(case, monkeypatch):
    """Steps (S2)–(S4) compiled (the spread, the trusts, the blended distance, the affine direction
    and the back-characteristic: :func:`torsion.heat.upwind.spread_blend_tail`) against the NumPy
    code they replaced (tests/upwind_reference.py), on the solves of real default log maps from 3
    sources, each restricted to its component on a mesh of three: the trusts and unit vectors to
    1e-12, the distances to 1e-12 of their largest value, NaN (off a component) in the same places
    (measured: distances ≤ 4.4e-16 of the largest, unit vectors ≤ 1.5e-15, λ_a ≤ 5.7e-14 — the
    variance q/w − |m|² under it cancels)."""
    from conftest import make
    from upwind_reference import reference_blend_rows
    m = make("jsphere") if case == "components" else make(case)
    if case == "components":
        V1, F1 = meshgen.icosphere(2)
        V2, F2 = meshgen.torus(12, 8)
        V = np.vstack([m.V, V1 + 5.0, V2 - 5.0])
        F = np.vstack([m.F, F1 + m.nV, F2 + m.nV + len(V1)])
        m = torsion.Mesh(V, F)
    S = VectorHeatSolver(m)
    src = np.array([0, m.nV // 3, m.nV - 1])
    reach = None
    if case == "components":
        comp = S.mesh.vertex_components
        reach = comp[:, None] == comp[src][None, :]
    args, kw, out = _captured_tail(S, src, monkeypatch, reach)
    _, _, _, _, _, s, w, pos, H, q, h, rch, unit, sigmas, sweeps = args
    dist, lam, rel, d2, rows = reference_blend_rows(S, s, w, pos, H, q, h, rch, sigmas)
    got = out
    scale = np.nanmax(np.abs(dist))
    both = np.isfinite(dist)
    np.testing.assert_array_equal(np.isfinite(got["distance"]), both)
    assert np.abs(got["distance"][both] - dist[both]).max() <= 1e-12 * scale
    for mine, ref, tol in zip(got["rows"], rows, (1e-12 * scale, 1e-12, 1e-12, 1e-12)):
        fin = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(mine), fin)
        assert np.abs(mine[fin] - ref[fin]).max() <= tol
    if reach is not None:
        assert np.isnan(got["rows"][0][~reach.T]).all() and not np.isnan(got["rows"][0][reach.T]).any()


def _sphere_errors(level):
    """Median relative distance error and median angle error (degrees) of the default log map on
    the intrinsic Delaunay triangulation of a jittered unit icosphere, against exact geodesics."""
    ms = torsion.Mesh(*meshgen.jittered_icosphere(level, jitter=0.25, seed=level))
    T = torsion.intrinsic.triangulation_of(ms)
    S = VectorHeatSolver(T.mesh)
    U = ms.V / np.linalg.norm(ms.V, axis=1)[:, None]
    X, Y, Nv = torsion.laplacian.vertex_tangent_basis(ms)
    ed, ea = [], []
    for src in (0, 17):
        z = (S.log_map(src) @ np.array([1.0, 1j])) * np.exp(1j * T.vertex_rotation[src])    # input frame
        dist = np.arccos(np.clip(U @ U[src], -1, 1))
        ok = (np.arange(ms.nV) != src) & (dist < 0.9 * np.pi)
        ed.append(np.abs(np.abs(z[ok]) - dist[ok]) / dist[ok])
        tt = U - (U @ U[src])[:, None] * U[src]
        tt -= (tt @ Nv[src])[:, None] * Nv[src]
        ex = np.arctan2(tt @ Y[src], tt @ X[src])
        ea.append(np.degrees(np.abs(np.angle(z[ok] * np.exp(-1j * ex[ok])))))
    return float(np.median(np.concatenate(ed))), float(np.median(np.concatenate(ea))), ms.mean_edge_length


def test_accuracy_and_convergence_on_intrinsic_delaunay_spheres():
    """Exact sphere geodesics on jittered icospheres, levels 3–5 (measured: distance median
    0.61%, 0.41%, 0.24% — order 0.67 in h, the heat method's far field at t = h²; angle median
    0.17°, 0.054°, 0.036° — order 1.1)."""
    e = [_sphere_errors(lv) for lv in (3, 4, 5)]
    (d3, a3, h3), (_, _, _), (d5, a5, h5) = e
    assert all(x[0] < 0.007 for x in e) and d5 < 0.003 and a5 < 0.05
    assert np.log(d3 / d5) / np.log(h3 / h5) > 0.5
    assert np.log(a3 / a5) / np.log(h3 / h5) > 0.8


def test_scale_invariance(flat):
    """Every rule is lengths over lengths: scaling the mesh by c scales the log map by c."""
    ms = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=3))
    a = VectorHeatSolver(ms).log_map(7)
    for c in (1e-3, 1e4):
        b = VectorHeatSolver(torsion.Mesh(c * ms.V, ms.F)).log_map(7)
        assert np.abs(b / c - a).max() <= 1e-9 * np.abs(a).max()


def test_components_unreachable_and_metric_only():
    """Two spheres: the log map from a vertex of one is NaN on the other (unreachable="nan") and
    equals the log map of its component alone; a metric-only mesh (its intrinsic Delaunay
    triangulation) gives finite values everywhere."""
    V1, F1 = meshgen.jittered_icosphere(2, jitter=0.25, seed=1)
    V2, F2 = meshgen.jittered_icosphere(2, jitter=0.25, seed=2)
    m = torsion.Mesh(np.concatenate([V1, V2 + 3.0]), np.concatenate([F1, F2 + len(V1)]))
    S = VectorHeatSolver(m)
    with pytest.raises(torsion.InputError):
        S.log_map(4)
    lm = S.log_map(4, unreachable="nan")
    assert np.isnan(lm[len(V1):]).all() and np.isfinite(lm[:len(V1)]).all()
    alone = VectorHeatSolver(torsion.Mesh(V1, F1), t=S.t).log_map(4)         # the same heat time
    assert np.abs(lm[:len(V1)] - alone).max() <= 1e-10
    many = S.log_maps([4, len(V1) + 3], unreachable="nan")
    np.testing.assert_allclose(many[0], lm, atol=1e-12, equal_nan=True)
    T = torsion.intrinsic.triangulation_of(torsion.Mesh(V1, F1))
    assert np.isfinite(VectorHeatSolver(T.mesh).log_map(4)).all()


@pytest.mark.shared
def test_a_negative_variance_is_not_trusted():
    """On a triangulation with negative cotan weights (the input chassis-upright) the heat solve
    is no positive path sum and q/w − |p/w|² can be negative: there ς = √|σ²|/d₂ is large and the
    distance is the heat method's, not the affine one (the clipped rule trusted d₂ = 14.6 where
    d = 0.71)."""
    import warnings
    from conftest import shared_mesh_path
    m = torsion.load_mesh(shared_mesh_path("chassis-upright.off"))
    S = VectorHeatSolver(m, intrinsic=False)                 # the input triangulation, as given
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        P = _parts(S, 0)
    qw = P["d2"] ** 2
    neg = qw - np.abs(P["position"]) ** 2 < -(2 * sb.SIGMA0) ** 2 * qw         # variance < −(2ς₀)² d₂²
    neg[0] = False                                                               # the source: d = 0
    assert neg.sum() > 10 and P["lam"][neg].max() < np.exp(-4.0)
    np.testing.assert_allclose(P["distance"], P["lam"] * P["d2"] + (1 - P["lam"]) * P["heat"], atol=1e-12)
    assert np.median(np.abs(P["distance"] - P["heat"])[neg] / P["heat"][neg]) < 0.05
