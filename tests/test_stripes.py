"""Stripe patterns (Knöppel et al. 2015): exact linear stripes on a flat disk, stripe gradients
aligned with the field on curved meshes, phases consistent across edges, field indices."""
from __future__ import annotations

import numpy as np
import pytest

import torsion
from torsion import laplacian as lap
from torsion import optimal, stripes
from torsion.connection import wrap_angle

from conftest import make, shared_mesh_path


def _face_gradients(m, a):
    """Gradient (nF, 3) of the linear interpolant of corner values a (nF, 3) in each face."""
    P = m.V[m.F]
    N = m.face_normals
    g = np.zeros((m.nF, 3))
    for k in range(3):
        opp = P[:, (k + 2) % 3] - P[:, (k + 1) % 3]
        g += a[:, k, None] * np.cross(N, opp) / (2 * m.face_areas)[:, None]
    return g




@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.parametrize("direction", ["across", "along"])
def test_flat_disk_constant_field_gives_linear_stripes(flat_disk, n, direction):
    m = flat_disk
    c = np.array([0.8, 0.6, 0.0])
    nu = 2.5
    pat = stripes.stripe_pattern(m, field=np.tile(c, (m.nF, 1)), frequency=nu, n=n, direction=direction)
    assert not pat.singular.any()
    g = _face_gradients(m, pat.phase)
    want = 2 * np.pi * nu * (c if direction == "across" else np.cross([0, 0, 1.0], c))
    err = np.linalg.norm(g - want, axis=1) / np.linalg.norm(want)
    if n == 2:      # a line field: the stripes may run either way
        err = np.minimum(err, np.linalg.norm(g + want, axis=1) / np.linalg.norm(want))
    assert np.median(err) < 1e-3
    assert np.percentile(err, 95) < 2e-2         # the rescaled boundary angles distort a little


def test_frequency_scales_the_gradient(flat_disk):
    m = flat_disk
    c = np.tile([1.0, 0.0, 0.0], (m.nF, 1))
    g1 = np.linalg.norm(_face_gradients(m, stripes.stripe_pattern(m, field=c, frequency=1.5).phase), axis=1)
    g2 = np.linalg.norm(_face_gradients(m, stripes.stripe_pattern(m, field=c, frequency=3.0).phase), axis=1)
    assert np.isclose(np.median(g2 / g1), 2.0, rtol=1e-3)


def _check_consistency(m, pat):
    """At a vertex shared by two non-singular faces the corner phases agree mod 2π (line fields:
    up to the sign of the sheet, which cos α does not see)."""
    L, R = m.edge_faces.T
    inner = (R >= 0)
    ok = inner & ~pat.singular[L] & ~pat.singular[np.maximum(R, 0)]
    L, R = L[ok], R[ok]
    worst = 0.0
    for v in m.E[ok].T:                                   # both endpoints of each edge
        kL = np.argmax(m.F[L] == v[:, None], axis=1)
        kR = np.argmax(m.F[R] == v[:, None], axis=1)
        aL = pat.phase[L, kL]
        aR = pat.phase[R, kR]
        d = np.abs(wrap_angle(aL - aR))
        if pat.n == 2:
            d = np.minimum(d, np.abs(wrap_angle(aL + aR)))
        worst = max(worst, float(d.max()))
        np.testing.assert_allclose(np.cos(aL), np.cos(aR), atol=1e-9)
    return worst, int(ok.sum())


@pytest.mark.parametrize("name,n", [("torus", 1), ("torus", 2), ("genus2", 1), ("genus2", 2),
                                    ("annulus", 2), ("jsphere", 2)])
def test_curved_meshes_phase_consistency_and_alignment(name, n):
    m = make(name)
    of = optimal.optimal_field(m, n=n, on="faces")
    pat = stripes.stripe_pattern(m, field=of, direction="across")
    assert pat.n == n
    worst, count = _check_consistency(m, pat)
    assert worst < 1e-9 and count > 0.8 * m.nE
    # away from singular faces the stripe gradient follows the (face) field
    g = _face_gradients(m, pat.phase)
    ok = ~pat.singular
    cosang = np.abs((g * of.vectors).sum(1)) / np.linalg.norm(g, axis=1)
    assert np.degrees(np.arccos(np.median(cosang[ok]))) < 5.0
    ratio = np.linalg.norm(g, axis=1)[ok] / (2 * np.pi * pat.frequency[0])
    assert 0.8 < np.median(ratio) < 1.35
    # phase and singular unpack; the singular faces are few
    phase, singular = pat
    assert phase.shape == (m.nF, 3) and singular.shape == (m.nF,)
    assert singular.mean() < 0.05
    assert pat.uv.shape == (3 * m.nF, 2) and pat.values.shape == (3 * m.nF,)


def test_along_is_across_rotated(meshes):
    m = meshes("genus2")
    of = optimal.optimal_field(m, n=2, on="faces")
    g_along = _face_gradients(m, stripes.stripe_pattern(m, field=of, direction="along").phase)
    ok = np.linalg.norm(g_along, axis=1) > 0
    cosang = np.abs((g_along * of.vectors).sum(1))[ok] / np.linalg.norm(g_along, axis=1)[ok]
    assert np.median(cosang) < np.sin(np.radians(5.0))       # perpendicular to the field


@pytest.mark.parametrize("name", ["jsphere", "torus", "genus2"])
def test_field_indices_sum_to_euler_characteristic(name):
    m = make(name)
    for n in (1, 2):
        of = optimal.optimal_field(m, n=n, on="faces")
        X = stripes.vertex_field_from_faces(m, of.z, n)
        idx = stripes.face_field_index(m, X, n)
        assert np.isclose(idx.sum(), m.euler_characteristic)
        assert np.allclose(idx * n, np.round(idx * n))


def test_radial_field_index_on_flat_disk(flat_disk):
    m = flat_disk
    c0 = m.face_barycenters[np.argmin(np.linalg.norm(m.face_barycenters, axis=1))]
    W = m.V - c0
    W[:, 2] = 0.0
    z = lap.vertex_vectors_from_3d(m, W)
    idx = stripes.face_field_index(m, z, 1)
    assert idx.sum() == 1 and np.count_nonzero(idx) == 1
    f = int(np.flatnonzero(idx)[0])
    assert np.allclose(m.face_barycenters[f], c0)
    assert stripes.stripe_pattern(m, field=W, n=1, on="vertices").singular[f]
    # as a line field (power 2) the turn across the centre face's edges exceeds π/2, so the
    # index +1 may read as nearby ±1/2 pairs (MATH.md §4): only the total and the place are sure
    idx2 = stripes.face_field_index(m, z, 2)
    assert idx2.sum() == 1
    d = np.linalg.norm(m.face_barycenters[idx2 != 0] - c0, axis=1)
    assert d.max() < 3 * m.mean_edge_length


def test_vertex_and_complex_inputs_agree(meshes):
    m = meshes("torus")
    of = optimal.optimal_field(m, n=1, on="vertices")
    a = stripes.stripe_pattern(m, field=of.vectors, n=1)
    b = stripes.stripe_pattern(m, field=of.z, n=1, on="vertices")
    c = stripes.stripe_pattern(m, field=of)
    np.testing.assert_allclose(np.cos(a.phase), np.cos(b.phase), atol=1e-8)
    np.testing.assert_allclose(np.cos(a.phase), np.cos(c.phase), atol=1e-8)


def test_bad_input(meshes):
    m = meshes("torus")
    X = np.tile([1.0, 0, 0], (m.nF, 1))
    with pytest.raises(torsion.InputError, match="n=4"):
        stripes.stripe_pattern(m, field=X, n=4)
    with pytest.raises(torsion.InputError, match="direction"):
        stripes.stripe_pattern(m, field=X, direction="sideways")
    with pytest.raises(torsion.InputError, match="rows"):
        stripes.stripe_pattern(m, field=X[:10])
    with pytest.raises(torsion.InputError, match="frequency"):
        stripes.stripe_pattern(m, field=X, frequency=-1.0)
    with pytest.raises(torsion.InputError, match="NaN"):
        stripes.stripe_pattern(m, field=np.full((m.nF, 3), np.nan))
    with pytest.raises(torsion.InputError, match="needs a direction field"):
        stripes.stripe_pattern(m)


def test_shared_mesh_with_boundary():
    m = torsion.load_mesh(shared_mesh_path("lilium.obj"))
    of = optimal.optimal_field(m, n=2, on="faces")
    pat = stripes.stripe_pattern(m, field=of)
    worst, _ = _check_consistency(m, pat)
    assert worst < 1e-9
    assert pat.singular.mean() < 0.05


def test_a_mesh_whose_faces_are_all_singular_keeps_its_start_phase_flagged_singular():
    """A unit square of two triangles with its optimal line field: both faces hold a singularity of
    the field, so the stripe energy keeps no edge (the zero matrix: every ψ is a smallest
    eigenvector, eigenvalue 0).  The shift of a zero matrix is 1/mean(M)
    (:func:`torsion.solvers.default_shift`; it was subnormal, and the solve divided by zero: fuzz
    seeds 60014, 60075, ... were refused), so the solve returns the start phase and every face is
    flagged singular, with a TorsionWarning naming the cause.  A solve that still fails on such a
    component is refused with an error naming it (``_naming_an_empty_energy``)."""
    import warnings
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    m = torsion.Mesh(V, F)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        of = torsion.optimal_field(m, n=2)
        assert np.all(torsion.stripes.face_field_index(m, torsion.stripes._as_vertex_field(m, of, 2, None)[0], 2) != 0)
    with pytest.warns(torsion.TorsionWarning, match="every face of component 0 .2 faces. holds a singularity"):
        pat = torsion.stripe_pattern(m, field=of, n=2)
    assert np.all(np.isfinite(pat.phase)) and pat.phase.shape == (2, 3)
    assert np.all(pat.singular)
    assert pat.eigenvalue == 0.0 and pat.info["converged"]
    assert np.allclose(np.abs(pat.psi), np.abs(pat.psi[0]))          # the start's unit modulus, scaled


def test_an_empty_stripe_energy_whose_solve_fails_is_refused_naming_the_cause(monkeypatch):
    """Where the eigen-solve fails on a component that keeps no edge of the stripe energy, the
    refusal names that component and the cause, not the solve."""
    import warnings
    from torsion import optimal
    from torsion.errors import SolverError
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.]])
    m = torsion.Mesh(V, np.array([[0, 1, 2], [0, 2, 3]]))

    def failing(*a, **k):
        raise SolverError("stripe energy: the solve produced NaN or infinite values")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        of = torsion.optimal_field(m, n=2)
        monkeypatch.setattr(optimal, "smallest_eigenpairs", failing)   # imported by stripe_pattern at its call
        with pytest.raises(torsion.InputError, match="every face of component 0 .2 faces. holds a singularity"):
            torsion.stripe_pattern(m, field=of, n=2)
