"""Scale invariance: a mesh in millimetres or light years gives the same answers.

The mesh is first normalised to unit extent (bounding-box diagonal 1), then scaled by s ∈
{2e-100, 1e-8, 1e8, 5e99} (inside the supported range ``validation.EXTENT_RANGE``).
Angles, connections, indices and fields must agree with the unit mesh to round-off; lengths scale
by s, areas by s², distances (log map) by s.  Outside the range the mesh is refused in one line.
"""
from __future__ import annotations

import numpy as np
import pytest

import torsion
from torsion import meshgen
from torsion.validation import EXTENT_RANGE, extent_of

SCALES = [2e-100, 1e-8, 1e8, 0.5e100]


def unit_mesh(V, F):
    V = np.asarray(V, float)
    V = (V - V.mean(0)) / extent_of(V)
    return V, np.asarray(F)


@pytest.fixture(scope="module")
def base():
    V, F = unit_mesh(*meshgen.jittered_icosphere(2, jitter=0.25, seed=3))
    return V, F, torsion.Mesh(V, F)


@pytest.fixture(scope="module")
def base_disk():
    V, F = unit_mesh(*meshgen.disk(n_rings=4))
    return V, F, torsion.Mesh(V, F)


def close(a, b, rtol=1e-9, atol=1e-11):
    a, b = np.asarray(a), np.asarray(b)
    assert np.all(np.isfinite(a)), "non-finite output"
    np.testing.assert_allclose(a, b, rtol=rtol, atol=atol)


@pytest.mark.parametrize("s", SCALES)
def test_mesh_geometry_scales(base, s):
    V, F, m1 = base
    m = torsion.Mesh(V * s, F)
    close(m.corner_angles, m1.corner_angles)
    close(m.angle_defect, m1.angle_defect)
    close(m.face_areas / s ** 2, m1.face_areas)
    close(m.edge_lengths / s, m1.edge_lengths)
    close(m.face_normals, m1.face_normals)
    close(m.frames[0], m1.frames[0])


@pytest.mark.parametrize("s", SCALES)
def test_dec_and_connections_scale(base, s):
    V, F, m1 = base
    m = torsion.Mesh(V * s, F)
    for star in ("cotan", "barycentric"):
        close(torsion.dec.star1_diagonal(m, star), torsion.dec.star1_diagonal(m1, star))
    close(torsion.dec.star0(m).diagonal() / s ** 2, torsion.dec.star0(m1).diagonal())
    close(torsion.hinge(m), torsion.hinge(m1))
    close(torsion.levi_civita(m), torsion.levi_civita(m1))
    close(torsion.levi_civita(m, dual="circumcentric"), torsion.levi_civita(m1, dual="circumcentric"))


@pytest.mark.parametrize("s", SCALES)
def test_trivial_connection_and_fields_scale(base, s):
    V, F, m1 = base
    m = torsion.Mesh(V * s, F)
    sing = torsion.poincare_hopf_singularities(m1, n=4)
    assert torsion.poincare_hopf_singularities(m, n=4) == sing
    a = torsion.trivial_connection(m, singularities=sing, n=4)
    a1 = torsion.trivial_connection(m1, singularities=sing, n=4)
    close(a, a1, atol=1e-9)
    assert torsion.connection_indices(m, alpha=a, n=4) == sing
    close(torsion.parallel_field(m, alpha=a, n=4), torsion.parallel_field(m1, alpha=a1, n=4), atol=1e-8)


@pytest.mark.parametrize("s", SCALES)
def test_hodge_scales(base_disk, s):
    V, F, m1 = base_disk
    m = torsion.Mesh(V * s, F)
    tau = np.sin(np.arange(m.nE) * 0.37)
    h, h1 = torsion.hodge_decomposition(m, tau), torsion.hodge_decomposition(m1, tau)
    for k in ("exact", "coexact", "harmonic"):
        close(getattr(h, k), getattr(h1, k), atol=1e-9)
    close(h.exact + h.coexact + h.harmonic, tau, atol=1e-9)


@pytest.mark.parametrize("s", SCALES)
def test_log_map_scales(base, s):
    V, F, m1 = base
    m = torsion.Mesh(V * s, F)
    L = torsion.log_map(m, source=0)
    L1 = torsion.log_map(m1, source=0)
    close(np.asarray(L) / s, L1, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("s", SCALES)
def test_smoothest_field_scales(base, s):
    V, F, m1 = base
    m = torsion.Mesh(V * s, F)
    for on in ("faces", "vertices"):
        u = np.asarray(torsion.smoothest_field(m, n=4, on=on))
        u1 = np.asarray(torsion.smoothest_field(m1, n=4, on=on))
        assert np.all(np.isfinite(u))
        # same field up to a global phase (an eigenvector): compare the unit power representatives
        w, w1 = (u / np.abs(u)) ** 4, (u1 / np.abs(u1)) ** 4
        ph = np.vdot(w1, w)
        close(w * np.conj(ph) / abs(ph), w1, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("s", [1e-150, 1e-101 * 0.5, 2.5e100, 1e150, 1e200])
def test_extent_outside_range_is_refused(base, s):
    V, F, _ = base
    with pytest.raises(torsion.MeshError) as ei:
        torsion.Mesh(V * s, F)
    msg = str(ei.value)
    assert ei.value.kind == "scale" and "extent" in msg and f"{EXTENT_RANGE[1]:g}" in msg and "\n" not in msg


@pytest.mark.parametrize("s", SCALES)
def test_optimal_field_stripes_and_laplacian_scale(base_disk, s):
    V, F, m1 = base_disk
    m = torsion.Mesh(V * s, F)
    of, of1 = torsion.optimal_field(m, n=2), torsion.optimal_field(m1, n=2)
    # eigenvalue of L u = λ M u scales like 1/length²; the field is the same up to a phase
    close(of.eigenvalue * s ** 2, of1.eigenvalue, rtol=1e-6)
    (L, M), (L1, M1) = torsion.connection_laplacian(m, n=2), torsion.connection_laplacian(m1, n=2)
    close(L.toarray(), L1.toarray(), atol=1e-9)             # the weights |e|/|*e| are scale-free
    close(M.diagonal() / s ** 2, M1.diagonal())
    sp, sp1 = torsion.stripe_pattern(m, field=of, n=2), torsion.stripe_pattern(m1, field=of1, n=2)
    assert np.all(np.isfinite(sp.phase)) and np.array_equal(sp.singular, sp1.singular)


def test_log_map_far_field_lift_at_large_extent():
    """Fuzz seed 3855 (genus 2 scaled by 1e98): the far-field lift of the heat solve multiplied a
    solution of size ~1e-195 by 10^495 = inf, and every row came back NaN.  The right-hand side
    is now brought to unit size first (directions only), and the lift is capped at 10^300."""
    V, F = meshgen.torus_chain(2)
    m = torsion.Mesh(V * 1e98, F)
    L = np.asarray(torsion.log_map(m, source=7))
    assert np.isfinite(L).all()
    ref = np.asarray(torsion.log_map(torsion.Mesh(V, F), source=7))
    np.testing.assert_allclose(L / 1e98, ref, rtol=1e-9, atol=1e-9)
