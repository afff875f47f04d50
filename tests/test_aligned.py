"""Aligned and constrained optimal fields (torsion.aligned): exact answers on surfaces of
revolution, ellipsoid umbilics, hard constraints, boundary tangency and the gauge argument
for gradient torsion; the solve minimises its stated energy; bad input is refused."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

import torsion
from torsion import aligned, meshgen
from torsion import laplacian as lap

from conftest import make, shared_mesh_path

ON = ["faces", "vertices"]


def _frame_normals(m, on):
    return m.face_normals if on == "faces" else lap.vertex_tangent_basis(m)[2]


def _deviation_from_parallels(m, res):
    """Angle (degrees, modulo 2π/n) between the field and the parallels of a surface of
    revolution about z, at every element."""
    on = res.on
    P = m.face_barycenters if on == "faces" else m.V
    Nrm = _frame_normals(m, on)
    th = np.arctan2(P[:, 1], P[:, 0])
    par = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    par -= (par * Nrm).sum(1)[:, None] * Nrm
    par /= np.linalg.norm(par, axis=1)[:, None]
    X = res.vectors
    ang = np.arctan2((np.cross(par, X) * Nrm).sum(1), (X * par).sum(1))
    return np.degrees(np.abs(np.angle(np.exp(1j * res.n * ang)) / res.n)), P


@pytest.fixture(scope="module")
def peanut():
    return torsion.Mesh(*meshgen.surface_of_revolution(4, jitter=0.2, seed=0), name="peanut")


@pytest.mark.parametrize("on", ON)
def test_curvature_aligned_cross_field_follows_meridians_and_parallels(peanut, on):
    """On a surface of revolution the principal directions are its meridians and parallels; the
    triangulation (a mapped jittered icosphere) follows neither.  The aligned cross field finds
    them (median ≤ 1°); the smoothest field leaves its global rotation free."""
    res = torsion.optimal_field(peanut, n=4, on=on, align="curvature")
    assert isinstance(res, aligned.AlignedField)
    dev, P = _deviation_from_parallels(peanut, res)
    assert np.median(dev) <= 1.0
    assert np.percentile(dev[np.abs(P[:, 2]) < 1.0], 95) <= 1.0       # away from the umbilic poles
    assert sum(res.singularities().values()) == 4 * peanut.euler_characteristic   # Poincaré–Hopf
    # the smoothest field is one only up to a global phase e^{iφ} (every direction turned by φ/n),
    # which the geometry does not fix (its convention, optimal._fix_phase, does): turned by 22.5°
    # it is as smooth and follows neither family; the alignment is what pins the directions
    smooth = torsion.optimal_field(peanut, n=4, on=on, tol=1e-3, intrinsic=False)
    turned = np.exp(1j * np.pi / 2) * smooth.u                   # e^{iπ/2} = 22.5° for n = 4
    assert np.isclose(np.vdot(turned, smooth.L @ turned).real, smooth.energy[0], rtol=1e-12)
    assert np.median(_deviation_from_parallels(peanut, dataclasses.replace(smooth, u=turned))[0]) > 10.0


@pytest.mark.parametrize("on", ON)
def test_torus_cross_field_has_no_singularity_and_follows_the_tube(on):
    m = torsion.Mesh(*meshgen.torus(48, 24))
    res = aligned.aligned_field(m, n=4, on=on, align="curvature", alignment_weight=10.0)
    assert res.singularities() == {}
    assert np.median(_deviation_from_parallels(m, res)[0]) <= 1.0


@pytest.mark.parametrize("on", ON)
@pytest.mark.parametrize("level", [4, 5])
def test_pure_curvature_line_field_on_an_ellipsoid_has_four_half_singularities_at_the_umbilics(on, level):
    """alignment_weight = inf is the pure principal line field (n = 2): its singularities are the
    umbilics, (±a√((a²−b²)/(a²−c²)), 0, ±c√((b²−c²)/(a²−c²))), each of index +½."""
    m = torsion.Mesh(*meshgen.ellipsoid(level, 1.0, 0.8, 0.6, jitter=0.2, seed=3))
    res = aligned.aligned_field(m, n=2, on=on, align="curvature", alignment_weight=np.inf)
    sing = res.singularities()
    assert sorted(sing.values()) == [1, 1, 1, 1]
    P = m.V if on == "faces" else m.face_barycenters     # face fields: vertex singularities, and back
    D = np.linalg.norm(P[list(sing)][:, None] - meshgen.ellipsoid_umbilics(1.0, 0.8, 0.6)[None], axis=2)
    assert sorted(np.argmin(D, axis=1)) == [0, 1, 2, 3]  # one at each umbilic
    assert D.min(axis=1).max() < 2.0 * m.mean_edge_length


@pytest.mark.parametrize("on", ON)
def test_solution_minimises_the_stated_energy(on):
    m = make("genus2")
    N = m.nF if on == "faces" else m.nV
    rng = np.random.default_rng(0)
    cons = {int(k): rng.standard_normal(3) for k in rng.choice(N, 5, replace=False)}
    kw = dict(n=2, on=on, align="curvature", alignment_weight=3.0, constraints=cons, constraint_weight=2.0)
    results = [aligned.aligned_field(m, **kw, intrinsic=False)]
    if on == "faces":                    # the energy of a face field on the iDT is the one on its faces
        results.append(aligned.aligned_field(m, **kw, intrinsic=True).info["intrinsic_result"])
    else:
        results.append(aligned.aligned_field(m, **kw))          # vertices: iDT, in the input's bases
    for res in results:
        L, om, g, u = res.L, res.weight, res.target, res.u
        N = len(u)

        def E(x):
            return float(np.real(np.vdot(x, L @ x)) + np.sum(om * np.abs(x - g) ** 2))

        r = (L + sp.diags(om)) @ u - om * g                   # stationarity of Eq. (1)
        assert np.linalg.norm(r) < 1e-10 * np.linalg.norm(om * g)
        assert np.isclose(res.energy.sum() + res.target_energy.sum(), E(u), rtol=1e-12)
        for _ in range(3):
            d = 1e-3 * (rng.standard_normal(N) + 1j * rng.standard_normal(N))
            assert E(u + d) > E(u)


@pytest.mark.parametrize("on", ON)
def test_hard_constraints_hold_to_round_off_with_torsion_and_alignment(on):
    m = make("torus")
    N = m.nF if on == "faces" else m.nV
    rng = np.random.default_rng(1)
    idx = rng.choice(N, 6, replace=False)
    W = rng.standard_normal((6, 3))
    tau = rng.standard_normal(m.nE) * 0.3                 # any (non-exact) torsion
    res = torsion.optimal_field(m, n=4, on=on, torsion=tau, align="curvature",
                                constraints=(idx, W), hard=True)
    assert res.fixed[idx].all() and res.fixed.sum() == 6
    Nrm = _frame_normals(m, on)[idx]
    Wt = W - (W * Nrm).sum(1)[:, None] * Nrm             # the constraint's tangent direction
    X = res.vectors[idx]
    ang = np.arctan2((np.cross(Wt, X) * Nrm).sum(1), (X * Wt).sum(1))
    np.testing.assert_allclose(np.angle(np.exp(4j * ang)), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(res.u[idx]), 1.0, atol=1e-14)
    # soft constraints approach the hard ones as the weight grows
    soft = aligned.aligned_field(m, n=4, on=on, torsion=tau, align="curvature",
                                 constraints=(idx, W), constraint_weight=1e8)
    assert np.abs(soft.u - res.u).max() < 1e-5


def _gauge(m, on, rng):
    if on == "faces":
        f = np.sin(2.0 * m.face_barycenters[:, 0]) + m.face_barycenters[:, 1]
        return f, torsion.exact_form(m, f)
    g = np.sin(2.0 * m.V[:, 0]) + m.V[:, 1]
    return g, torsion.d0(m) @ g


@pytest.mark.parametrize("on", ON)
@pytest.mark.parametrize("hard", [True, False])
def test_gradient_torsion_is_a_gauge_that_rotates_the_constraints_too(on, hard):
    """Paper Sec. 3.3: with τ = d1ᵀf (faces) or β = d0 g (vertices) the twisted problem with
    targets e^{inf} c is e^{inf} × the untwisted problem with targets c, exactly; with the same
    targets c it is a different field."""
    m = make("genus2")
    n = 2
    N = m.nF if on == "faces" else m.nV
    rng = np.random.default_rng(2)
    f, tau = _gauge(m, on, rng)
    idx = rng.choice(N, 4, replace=False)
    X, Y = m.frames if on == "faces" else lap.vertex_tangent_basis(m)[:2]
    th = rng.uniform(0, 2 * np.pi, 4)
    W = np.cos(th)[:, None] * X[idx] + np.sin(th)[:, None] * Y[idx]
    # a user guidance field must turn with the gauge as well (a geometric one does not)
    G = rng.standard_normal((N, 3))
    zG = (G * X).sum(1) + 1j * (G * Y).sum(1)
    rot = np.exp(1j * f)                                   # the gauge on one direction: e^{if}
    WG = (rot * zG).real[:, None] * X + (rot * zG).imag[:, None] * Y
    Wr = (rot[idx] * np.exp(1j * th)).real[:, None] * X[idx] + (rot[idx] * np.exp(1j * th)).imag[:, None] * Y[idx]
    kw = dict(n=n, on=on, hard=hard, alignment_weight=0.5, intrinsic=False if on == "faces" else None)
    base = aligned.aligned_field(m, align=G, constraints=(idx, W), **kw)       # τ lives on the input's edges
    twisted = aligned.aligned_field(m, torsion=tau, align=WG, constraints=(idx, Wr), **kw)
    expect = np.exp(1j * n * f) * base.u
    assert np.abs(twisted.u - expect).max() < 1e-9 * np.abs(base.u).max()
    np.testing.assert_allclose(twisted.energy, base.energy, rtol=1e-9)
    # not rotating the targets gives another field
    naive = aligned.aligned_field(m, torsion=tau, align=G, constraints=(idx, W), **kw)
    assert np.abs(naive.u - expect).max() > 1e-2 * np.abs(base.u).max()


@pytest.mark.parametrize("on", ON)
@pytest.mark.parametrize("n", [1, 2, 4])
def test_boundary_aligned_field_is_tangent_to_the_boundary(on, n):
    m = make("annulus")
    idx, g = aligned.boundary_target(m, n, on)
    exact = aligned.aligned_field(m, n=n, on=on, align="boundary", alignment_weight=np.inf)
    np.testing.assert_allclose(np.angle(exact.u[idx] * np.conj(g)), 0.0, atol=1e-12)
    soft = aligned.aligned_field(m, n=n, on=on, align="boundary", alignment_weight=100.0)
    assert np.degrees(np.abs(np.angle(soft.u[idx] * np.conj(g)))).max() / n < 0.05
    # the target is the boundary edge direction itself (faces) / angle 0 (vertices)
    if on == "faces":
        e = np.flatnonzero(m.is_boundary_edge)
        f = m.edge_faces[e, 0]
        t = m.V[m.E[e, 1]] - m.V[m.E[e, 0]]
        X = exact.vectors[f]
        c = np.abs((X * t).sum(1)) / np.linalg.norm(t, axis=1)
        if n == 1:
            assert np.all((X * t).sum(1) > 0)            # along the boundary orientation
        assert np.all(np.isclose(c, 1.0, atol=1e-12) | (n > 1))
    # Poincaré–Hopf with a tangent boundary: the interior indices sum to χ
    assert sum(exact.singularities().values()) == n * m.euler_characteristic


def test_vertex_field_indices_satisfy_poincare_hopf():
    for name in ("genus2", "jsphere"):
        m = make(name)
        rng = np.random.default_rng(5)
        u = rng.standard_normal(m.nV) + 1j * rng.standard_normal(m.nV)   # a rough field: many singularities
        for n in (1, 2, 4):
            k = aligned.vertex_field_index_values(m, u, n)
            np.testing.assert_allclose(k, np.round(k), atol=1e-9)
            assert round(k.sum()) == n * m.euler_characteristic


def test_smoothest_field_takes_the_same_keywords():
    m = make("disk")
    X = torsion.smoothest_field(m, n=4, align="boundary")
    ref = aligned.aligned_field(m, n=4, align="boundary")
    np.testing.assert_allclose(X, ref.vectors)
    assert X.shape == (m.nF, 3)


def test_bad_input_is_refused(flat_disk):
    m = make("genus2")
    E = torsion.InputError
    with pytest.raises(E, match="even n"):
        aligned.aligned_field(m, n=3, align="curvature")
    with pytest.raises(E, match="unknown alignment"):
        aligned.aligned_field(m, n=2, align="curvy")
    with pytest.raises(E, match="is closed"):
        aligned.aligned_field(m, n=2, align="boundary")
    with pytest.raises(E, match="out of range"):
        aligned.aligned_field(m, n=2, constraints={m.nF: [1, 0, 0]})
    with pytest.raises(E, match="integers"):
        aligned.aligned_field(m, n=2, constraints={1.5: [1, 0, 0]})
    with pytest.raises(E, match="no\ntangent|no tangent"):
        aligned.aligned_field(m, n=2, constraints={3: m.face_normals[3]})
    with pytest.raises(E, match="NaN"):
        aligned.aligned_field(m, n=2, constraints={3: [np.nan, 0, 0]})
    with pytest.raises(E, match="3D vector"):
        aligned.aligned_field(m, n=2, constraints={3: [1, 0]})
    with pytest.raises(E, match="positive"):
        aligned.aligned_field(m, n=2, align="curvature", alignment_weight=-1)
    with pytest.raises(E, match="needs constraints"):
        aligned.aligned_field(m, n=2, align="curvature", hard=True)
    with pytest.raises(E, match="without align"):
        aligned.aligned_field(m, n=2, constraints={0: [1, 0, 0]}, alignment_weight=2)
    with pytest.raises(E, match="guidance field"):
        aligned.aligned_field(m, n=2, align=np.ones((3, 3)))
    with pytest.raises(E, match="is zero on connected component 0"):          # a plane has no principal directions
        aligned.aligned_field(flat_disk, n=2, align="curvature")
    with pytest.raises(E, match="on must be"):
        aligned.aligned_field(m, n=2, align="curvature", on="edges")
    # two components, a constraint on one of them only
    V1, F1 = meshgen.icosphere(1)
    V = np.concatenate([V1, V1 + 3.0])
    F = np.concatenate([F1, F1 + len(V1)])
    two = torsion.Mesh(V, F)
    with pytest.raises(E, match="connected component 1 has no alignment target"):
        aligned.aligned_field(two, n=1, constraints={0: two.frames[0][0]})


@pytest.mark.shared
@pytest.mark.parametrize("name", ["spot.obj", "eight.off", "lilium.obj", "camelhead.off"])
def test_shared_meshes_aligned_fields(name):
    m = torsion.load_mesh(shared_mesh_path(name))
    res = torsion.optimal_field(m, n=4, align="curvature")
    assert np.isfinite(res.u).all() and np.abs(res.u).max() > 0
    if m.is_closed:
        assert sum(res.singularities().values()) == 4 * m.euler_characteristic
    else:
        b = torsion.optimal_field(m, n=4, on="vertices", align="boundary", alignment_weight=np.inf)
        idx, g = aligned.boundary_target(m, 4, "vertices")
        np.testing.assert_allclose(np.angle(b.u[idx] * np.conj(g)), 0.0, atol=1e-10)


@pytest.mark.parametrize("on", ON)
def test_aligned_result_is_an_optimal_field_and_the_solvers_agree(on):
    """optimal_field returns one result type: an AlignedField is an OptimalField (vectors,
    singularities, unit_energy, stripes accept it); solver='amg' (complex multigrid CG) and the
    direct Cholesky give the same field to the requested relative residual; tol is honoured by
    both; an unknown solver and a bad tol / maxiter are refused."""
    from torsion.optimal import OptimalField

    m = make("genus2")
    kw = dict(n=2, on=on, align="curvature", constraints={0: (1.0, 0.3, 0.0)} if on == "faces" else {5: (0, 1.0, 0)})
    if on == "faces":                    # the record's invariants on the triangulation solved on
        kw["intrinsic"] = False
    d = torsion.optimal_field(m, solver="direct", **kw)
    a = torsion.optimal_field(m, solver="amg", tol=1e-10, **kw)
    assert isinstance(d, OptimalField) and isinstance(d, aligned.AlignedField)
    assert d.info["solver"].startswith("direct") and a.info["solver"] == "amg" and a.info["iterations"] > 0
    assert d.info["residual"] < 1e-12 and a.info["residual"] <= 1e-10
    np.testing.assert_allclose(a.u, d.u, atol=1e-8 * np.abs(d.u).max())
    # Rayleigh quotient as the eigenvalue, energy = uᴴ L u per component
    uLu = np.real(np.vdot(d.u, d.L @ d.u))
    assert d.energy[0] == pytest.approx(uLu, rel=1e-10)
    assert d.eigenvalue[0] == pytest.approx(uLu / np.real(np.vdot(d.u, d.M @ d.u)), rel=1e-10)
    assert np.isfinite(d.unit_energy) and isinstance(d.singularities(), dict)
    # a tolerance the multigrid iteration cannot reach in one step is an error, not a silent result
    with pytest.raises(torsion.SolverError, match="did not reach"):
        torsion.optimal_field(m, solver="amg", tol=1e-12, maxiter=1, **kw)
    for bad in (dict(solver="magic"), dict(tol=-1.0), dict(tol=float("nan")), dict(maxiter=0), dict(maxiter=2.5)):
        with pytest.raises(torsion.InputError):
            torsion.optimal_field(m, **kw, **bad)
    if on == "faces":                        # stripes take the aligned field like any optimal field
        pat = torsion.stripe_pattern(m, field=d, n=2)
        assert np.isfinite(pat.phase).all()


def test_vertex_optimal_field_singularities_with_torsion():
    """OptimalField.singularities (now on the shared result class) reads the vertex field's own
    torsion: with a gradient torsion d0 g the count still satisfies Poincaré–Hopf."""
    m = make("jsphere")
    g = 2.0 * m.V[:, 2]
    res = torsion.optimal_field(m, n=1, on="vertices", torsion=torsion.d0(m) @ g)
    assert "torsion" in res.info
    assert sum(res.singularities().values()) == m.euler_characteristic
