"""Accuracy studies: smooth reference geometry, the two Fig. 5 metrics, and small versions of the
Fig. 5, dual-sensitivity and curvature studies (invariants, not recorded numbers)."""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import torsion
from torsion import dec, meshgen
from torsion.connection import hinge_angles, levi_civita_angles, wrap_angle
from torsion.studies import curvature as cs
from torsion.studies import dual_sensitivity as ds
from torsion.studies import fig5, onering, smooth


def mesh_of(V, F):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.Mesh(V, F)


# ----------------------------------------------------------------------------- smooth geometry
def _loop_holonomy(surface, pts, steps=4):
    P = [surface.lift(np.asarray(p, float)[None]) for p in pts]
    n0 = surface.normal(P[0])
    v = np.cross(n0, [[0.3, 1.0, 0.2]])
    v /= np.linalg.norm(v)
    w = smooth.transport_polyline(surface, v, P, steps=steps)
    return float(np.arctan2((w * np.cross(n0, v)).sum(), (w * v).sum()))


@pytest.mark.parametrize("lam", [(1.3, -0.7), (2.0, 1.5), (-0.4, -2.2)])
def test_quadratic_small_loop_holonomy_is_integrated_curvature(lam):
    """Transport around a small counter-clockwise circle rotates by ∫K dA (Gauss–Bonnet)."""
    s = smooth.QuadraticSurface(*lam)
    c, r = np.array([0.3, -0.2]), 0.01
    t = np.linspace(0, 2 * np.pi, 129)
    pts = [c + r * np.array([np.cos(a), np.sin(a)]) for a in t]
    hol = _loop_holonomy(s, pts)
    W = np.sqrt(1 + 4 * lam[0] ** 2 * c[0] ** 2 + 4 * lam[1] ** 2 * c[1] ** 2)
    area = 0.5 * 128 * np.sin(2 * np.pi / 128) * r * r * W        # inscribed polygon, lifted
    expect = s.gaussian_curvature(c[None])[0] * area
    assert abs(hol - expect) < 2e-3 * abs(expect)


def test_quadratic_transport_converges_in_steps_and_plane_is_trivial():
    V, F = meshgen.quadratic_patch(2.0, -1.5, n=8, jitter=0.3, seed=1)
    m = mesh_of(V, F)
    s = smooth.QuadraticSurface(2.0, -1.5)
    a = smooth.dual_edge_transport_angles(m, s, steps=4)
    b = smooth.dual_edge_transport_angles(m, s, steps=64)
    assert np.nanmax(np.abs(a - b)) < 1e-6
    assert np.nanmax(np.abs(a)) > 1e-2
    # a flat patch: the smooth transport is the hinge map exactly
    V0, F0 = meshgen.quadratic_patch(0.0, 0.0, n=8, jitter=0.3, seed=1)
    m0 = mesh_of(V0, F0)
    psi = smooth.dual_edge_transport_angles(m0, smooth.QuadraticSurface(0, 0))
    inner = ~m0.is_boundary_edge
    assert np.abs(wrap_angle(psi[inner] - hinge_angles(m0)[inner])).max() < 1e-12


def test_quadratic_symmetry_line_is_geodesic():
    """Along y = 0 the curve (x, 0, λ1 x²) is a geodesic: its tangent stays parallel."""
    s = smooth.QuadraticSurface(1.7, -0.9)
    A, B = np.array([[-0.6, 0.0]]), np.array([[0.8, 0.0]])
    tangent = lambda x: np.array([[1.0, 0.0, 2 * 1.7 * x]]) / np.hypot(1.0, 2 * 1.7 * x)
    w = s.transport(tangent(-0.6), A, B, steps=64)
    assert np.allclose(w, tangent(0.8), atol=1e-9)


def test_sphere_transport_octant_holonomy():
    """Around the geodesic octant triangle the holonomy is its area π/2."""
    S = smooth.Sphere()
    pts = [np.eye(3)[0], np.eye(3)[1], np.eye(3)[2], np.eye(3)[0]]
    P = [p[None] for p in pts]
    v = np.array([[0.0, 0.0, 1.0]])
    w = smooth.transport_polyline(S, v, P)
    n0 = P[0]
    ang = np.arctan2((w * np.cross(n0, v)).sum(), (w * v).sum())
    assert abs(ang - np.pi / 2) < 1e-12


def test_lc_beats_hinge_on_jittered_sphere():
    """MATH.md §2: against the exact sphere transport α^LC (barycentric) is clearly better."""
    m = mesh_of(*meshgen.jittered_icosphere(4, 0.25, seed=1))
    psi = smooth.dual_edge_transport_angles(m, smooth.Sphere())
    e_h = fig5.transport_error(m, hinge_angles(m), psi)
    e_lc = fig5.transport_error(m, levi_civita_angles(m), psi)
    assert e_lc["rms"] < 0.85 * e_h["rms"]
    assert fig5.transport_error(m, psi, psi)["rms"] == 0.0


def test_ellipsoid_principal_curvatures_and_umbilics():
    """At the axis points the principal curvatures are a/b², a/c² (and cyclic); everywhere
    κ1 κ2 is the closed-form Gaussian curvature, d1 ⟂ d2 are tangent; at the four umbilics of
    meshgen.ellipsoid_umbilics κ1 = κ2."""
    a, b, c = 1.0, 0.8, 0.6
    E = smooth.Ellipsoid(a, b, c)
    d1, d2, k1, k2 = E.principal_directions(np.eye(3) * [a, b, c])
    np.testing.assert_allclose(np.c_[k1, k2], [[a / c**2, a / b**2], [b / c**2, b / a**2], [c / b**2, c / a**2]],
                               rtol=1e-12)
    np.testing.assert_allclose(np.abs(d1), [[0, 0, 1], [0, 0, 1], [0, 1, 0]], atol=1e-12)
    P = np.random.default_rng(0).normal(size=(500, 3))
    d1, d2, k1, k2 = E.principal_directions(P)
    n = E.normal(P)
    np.testing.assert_allclose(k1 * k2, E.gaussian_curvature(P), rtol=1e-10)
    assert np.abs((d1 * n).sum(1)).max() < 1e-12 and np.abs((d1 * d2).sum(1)).max() < 1e-12
    assert (k1 >= k2).all()
    X = E.lift(P)
    np.testing.assert_allclose(((X / E.axes) ** 2).sum(1), 1.0, rtol=1e-12)
    _, _, u1, u2 = E.principal_directions(meshgen.ellipsoid_umbilics(a, b, c))
    np.testing.assert_allclose(u1, u2, rtol=1e-7)


@pytest.mark.parametrize("dual", dec.DUALS)
def test_intrinsic_dual_edge_transport(dual):
    """The exact transport across the dual edges of an intrinsic Delaunay triangulation: the
    input's on a Delaunay mesh (no flip), and on a jittered sphere the lifted dual cells tile the
    sphere — Σ_i hol_i(ψ) (each wrapped: the area of vertex i's lifted cell) is 4π to round-off;
    α^LC of the intrinsic mesh converges to it at second order."""
    from torsion.connection import unwrapped_holonomy
    from torsion.intrinsic import triangulation_of
    S = smooth.Sphere()
    m = mesh_of(*meshgen.icosphere(3))
    T = triangulation_of(m)
    assert T.n_flips == 0
    d = wrap_angle(smooth.intrinsic_dual_edge_transport_angles(T, S, dual=dual)
                   - smooth.dual_edge_transport_angles(m, S, dual=dual))
    assert np.nanmax(np.abs(d)) < 1e-12
    err = []
    for level in (3, 4):
        m = mesh_of(*meshgen.jittered_icosphere(level, 0.3, seed=1))
        T = triangulation_of(m)
        assert T.n_flips > 50
        psi = smooth.intrinsic_dual_edge_transport_angles(T, S, dual=dual)
        hol = wrap_angle(unwrapped_holonomy(T.mesh, psi))
        assert hol.min() > 0 and abs(hol.sum() - 4 * np.pi) < 1e-10
        err.append(np.sqrt(np.mean(wrap_angle(torsion.levi_civita(T.mesh, dual=dual) - psi) ** 2)))
    assert err[1] < err[0] / 3.0, err


# ----------------------------------------------------------------------------- one-ring metric
@pytest.mark.parametrize("dual", dec.DUALS)
def test_one_ring_fit_recovers_linear_forms(dual):
    """The ring stencil determines a linear 1-form: exact data are fitted exactly, and data that
    are the integrals of the reference ½K(u dv − v du) give zero error."""
    m = mesh_of(*meshgen.quadratic_patch(1.0, 0.5, n=10, jitter=0.3, seed=3))
    fit = onering.one_ring_fit(m, dual, np.arange(m.nV), "ring")
    rng = np.random.default_rng(0)
    c = rng.standard_normal((len(fit.vertices), 6))
    b = np.einsum("vrk,vk->vr", fit.A, c)
    assert np.allclose(np.einsum("vkr,vr->vk", fit.pinv, b), c, atol=1e-8)
    assert np.max(fit.cond) < 1e6
    # the reference's own integrals score zero
    K = 0.7
    ref = np.zeros(6)
    ref[2], ref[4] = -0.5 * K, 0.5 * K
    c_ref = ref[None] * (fit.scale ** 2)[:, None]
    b_ref = np.einsum("vrk,vk->vr", fit.A, c_ref)
    c_fit = np.einsum("vkr,vr->vk", fit.pinv, b_ref)
    assert np.allclose(c_fit, c_ref, atol=1e-10)


def test_one_ring_hinge_values_sum_to_angle_defect():
    """(†) for the hinge: the spoke values (counter-clockwise) of each vertex sum to K_i."""
    m = mesh_of(*meshgen.jittered_icosphere(3, 0.3, seed=2))
    fit = onering.one_ring_fit(m, "barycentric", np.arange(m.nV), "ring")
    s = np.bincount(fit.vloc, weights=fit.kphi_sp, minlength=len(fit.vertices))
    assert np.allclose(s, m.angle_defect[fit.vertices], atol=1e-13)
    # and the LC values sum to the curvature of α^LC
    delta = levi_civita_angles(m) - hinge_angles(m)
    s_lc = np.bincount(fit.vloc, weights=fit.kphi_sp + fit.s_sp * delta[fit.e_sp], minlength=len(fit.vertices))
    curv = torsion.Connection.levi_civita(m).curvature()
    assert np.allclose(s_lc, curv[fit.vertices], atol=1e-12)


def test_one_ring_exact_reference_and_spokes_singularity():
    V, F = meshgen.quadratic_patch(1.2, -0.8, n=16, jitter=0.25, seed=4)
    m = mesh_of(V, F)
    s = smooth.QuadraticSurface(1.2, -0.8)
    verts = fig5.central_vertices(m, 0.5)
    psi = smooth.dual_edge_transport_angles(m, s)
    r = fig5.one_ring_error(m, np.nan_to_num(psi), dual="barycentric", vertices=verts,
                            reference="exact", psi=psi)
    assert r["l2"] == 0.0
    rh = fig5.one_ring_error(m, hinge_angles(m), dual="barycentric", vertices=verts,
                             reference="exact", psi=psi)
    assert rh["l2"] > 0
    # spokes alone: singular on the flat regular grid (the six barycentres lie on a conic),
    # while the ring stencil is well conditioned
    m0 = mesh_of(*meshgen.quadratic_patch(0.0, 0.0, n=8, jitter=0.0))
    sp = onering.one_ring_fit(m0, "barycentric", np.arange(m0.nV), "spokes")
    assert np.median(sp.cond) > 1e12
    ring = onering.one_ring_fit(m0, "barycentric", np.arange(m0.nV), "ring")
    assert np.max(ring.cond) < 100


# ----------------------------------------------------------------------------- Fig. 5 study
def test_fig5_small_study(tmp_path):
    res = (32, 64)
    r = fig5.run_study(n_surfaces=3, resolutions=res, out=tmp_path, parallel=False,
                       progress=False, verbose=False)
    t = r["table"]
    assert len(t) == 3 * len(res) and (t["status"] == "ok").all()
    assert set(t["surface"]) == {0, 1, 2} and set(t["n"]) == set(res)
    s = r["summary"]
    for metric in ("onering", "onering_exact", "edge"):
        for m in ("hinge", "lc_barycentric", "lc_mixed"):
            rows = s[(s.metric == metric) & (s.method == m)].sort_values("n")
            assert len(rows) == len(res)
            assert rows["mean"].is_monotonic_decreasing, (metric, m)
            # first order: slope of the mean in [0.7, 1.5]
            assert 0.7 < rows["slope_of_mean"].iloc[0] < 1.5, (metric, m, rows["slope_of_mean"].iloc[0])
    # the curvature density error does not converge pointwise on irregular meshes (slope ≈ 0)
    hol = s[(s.metric == "holonomy") & (s.method == "hinge")]
    assert abs(hol["slope_of_mean"].iloc[0]) < 0.5
    for p in ("rows_csv", "rows_parquet", "summary_csv", "plot"):
        assert r["paths"][p].exists()
    # a re-run computes nothing
    r2 = fig5.run_study(n_surfaces=3, resolutions=res, out=tmp_path, parallel=False,
                        progress=False, verbose=False, plot=False)
    assert r2["timing"]["surfaces_computed"] == 0 and len(r2["table"]) == len(t)


def test_fig5_rejects_bad_settings(tmp_path):
    with pytest.raises(torsion.InputError, match="resolutions"):
        fig5.run_study(n_surfaces=2, resolutions=(16,), out=tmp_path, parallel=False)
    with pytest.raises(torsion.InputError, match="stencil"):
        fig5.one_ring_error(mesh_of(*meshgen.icosphere(2)), np.zeros(1), 1.0, stencil="x")


# ----------------------------------------------------------------------------- dual sensitivity
def test_dual_sensitivity_meshes():
    V, F = ds.flipped_icosphere(3, fraction=1.0, rounds=3, seed=0)
    m = mesh_of(V, F)
    assert m.euler_characteristic == 2 and ds.sphere_radius(m) == pytest.approx(1.0)
    V0, F0 = meshgen.icosphere(3)
    assert (np.sort(np.sort(F, 1), 0) != np.sort(np.sort(F0, 1), 0)).any()
    assert dec.dual_quantities(m, "circumcentric").n_negative_areas > 0
    u = mesh_of(*ds.uv_sphere(8, 40))
    assert u.euler_characteristic == 2 and u.is_closed and ds.sphere_radius(u) == pytest.approx(1.0)


def test_dual_sensitivity_small_study(tmp_path):
    specs = [("jit", ("gen", "jittered_icosphere", dict(level=3, jitter=0.3, seed=1))),
             ("flips", ("gen", "flipped_icosphere", dict(level=3, fraction=1.0, rounds=3, seed=0))),
             ("uv", ("gen", "uv_sphere", dict(n_lat=10, n_lon=60)))]
    r = ds.run_study(meshes=specs, out=tmp_path, progress=False, verbose=False)
    t = r["table"]
    assert len(t) == 3 * 3 and (t["status"] == "ok").all()
    bary = t[t.dual == "barycentric"]
    assert (bary["n_flipped"] == 0).all() and (bary["n_negative_cells"] == 0).all()
    assert t[(t.dual == "circumcentric") & (t.mesh == "flips")]["n_flipped"].iloc[0] > 0
    assert (t[t.dual == "mixed"]["n_negative_cells"] == 0).all()
    jb = t[(t.mesh == "jit") & (t.dual == "barycentric")].iloc[0]
    assert jb["edge_ratio"] < 0.9          # α^LC beats the hinge on the sphere
    assert r["paths"]["plot"].exists()


# ----------------------------------------------------------------------------- curvature
@pytest.mark.parametrize("dual", dec.DUALS)
def test_curvature_stats_gauss_bonnet(dual):
    m = mesh_of(*meshgen.jittered_icosphere(3, 0.3, seed=5))
    r = cs.mesh_stats(m, dual)
    assert r["sum_K"] == pytest.approx(4 * np.pi, abs=1e-9)
    assert r["sum_curv"] == pytest.approx(4 * np.pi, abs=1e-9)
    assert 0 < r["rel_L1"] < 0.5 and r["corr"] > 0.5
    assert "sphere_rel_L1_K" in r


def test_curvature_small_study(tmp_path):
    specs = [("ico", ("gen", "icosphere", dict(level=3))),
             ("jit", ("gen", "jittered_icosphere", dict(level=3, jitter=0.3, seed=1)))]
    r = cs.run_study(meshes=specs, out=tmp_path, progress=False, verbose=False)
    t = r["table"]
    assert len(t) == 2 * 3
    for _, row in t.iterrows():
        assert sum(json.loads(row["hist"])) == row["vertices"]
    # irregularity makes the two curvatures differ more
    rb = t[t.dual == "barycentric"].set_index("mesh")
    assert rb.loc["jit", "rel_L1"] > rb.loc["ico", "rel_L1"]
    assert r["paths"]["plot"].exists()


# ----------------------------------------------------------------------------- apps
def test_apps_run_and_fail_in_one_line(tmp_path, capsys):
    from torsion.apps import curvature as app_c
    from torsion.apps import dual_sensitivity as app_d
    from torsion.apps import fig5 as app_f
    res = app_f.main(["--out", str(tmp_path / "f5"), "--surfaces", "2", "--resolutions", "16,32",
                      "--serial"])
    assert (tmp_path / "f5" / "fig5.png").exists() and (tmp_path / "f5" / "fig5.npz").exists()
    assert res["surfaces"] == 2
    with pytest.raises(SystemExit, match="error: fig5 generates its own"):
        app_f.run_main(app_f.run, "some.obj", out=str(tmp_path / "x"))
    mesh = str(torsion.apps._common.data_path("jittered_sphere.obj"))
    r = app_c.run(mesh, out=tmp_path / "c", plot=False)
    assert r["sum_curv"] == pytest.approx(4 * np.pi, abs=1e-8)
    r = app_d.run(mesh, out=tmp_path / "d", plot=False)
    assert r["n_flipped_barycentric"] == 0 and r["edge_ratio_barycentric"] < 1
    with pytest.raises(SystemExit, match="^error: mesh file not found"):
        app_c.main([str(tmp_path / "missing.obj"), "--out", str(tmp_path / "c2")])
