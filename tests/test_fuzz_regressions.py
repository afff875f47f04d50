"""Regression tests for the failures the long fuzz run (tests/fuzz.py, 10,000 seeds) found after
the solver layer landed, one per input class (the seed that found it in the comment).  Each
input once gave NaN, a silent violation or a generic exception; each must now give a correct
finite result or a one-line TorsionError."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import torsion
from torsion import laplacian as lap


def _quiet_mesh(V, F, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.Mesh(np.asarray(V, float), np.asarray(F), **kw)


CORNER_TET = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float),
              np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))


@pytest.mark.parametrize("scale", [1.0, 1e36, 1e-44])
def test_corner_tetrahedron_vertex_frames_and_vertex_fields(scale):
    """Fuzz seeds 6, 47: at (1,0,0) of the unit-corner tetrahedron the area-weighted normal is
    (1,0,0), parallel to the reference edge to (0,0,0): its projection was zero and the vertex
    frame NaN, so smoothest_field(on="vertices") returned NaN at 2 of 4 vertices."""
    m = _quiet_mesh(CORNER_TET[0] * scale, CORNER_TET[1])
    X, Y, N = lap.vertex_tangent_basis(m)
    for A in (X, Y, N):
        assert np.isfinite(A).all()
        np.testing.assert_allclose(np.linalg.norm(A, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.einsum("ij,ij->i", X, N), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.cross(N, X), Y, atol=1e-14)
    # the degenerate vertex's axis is turned back from its best-projected outgoing edge: that edge
    # (polar angle θ) projects exactly onto cos θ X + sin θ Y
    th = lap.vertex_corner_angles(m).ravel()
    errs = []
    for h in np.flatnonzero(m.he_tail == 1):
        d = m.V[m.he_head[h]] - m.V[1]
        d -= (d @ N[1]) * N[1]
        if np.linalg.norm(d) > 1e-3 * np.linalg.norm(m.V[m.he_head[h]] - m.V[1]):
            errs.append(abs(np.angle(np.exp(1j * (np.arctan2(d @ Y[1], d @ X[1]) - th[h])))))
    assert len(errs) == 2 and min(errs) < 1e-12
    for n in (1, 2, 4):
        v = torsion.smoothest_field(m, n=n, on="vertices")
        assert np.isfinite(v).all()
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.einsum("ij,ij->i", v, N), 0.0, atol=1e-12)


def test_regular_vertices_keep_their_frames():
    """The fallback touches only degenerate vertices: elsewhere X is the projected reference edge."""
    from torsion import meshgen
    m = _quiet_mesh(*meshgen.jittered_icosphere(2, jitter=0.2, seed=1))
    X, _, N = lap.vertex_tangent_basis(m)
    start = np.array([np.flatnonzero(m.he_tail == v)[np.argmin(np.abs(
        lap.vertex_corner_angles(m).ravel()[m.he_tail == v]))] for v in range(m.nV)])
    d = m.V[m.he_head[start]] - m.V[m.he_tail[start]]
    d -= np.einsum("ij,ij->i", d, N)[:, None] * N
    np.testing.assert_allclose(X, d / np.linalg.norm(d, axis=1)[:, None], atol=1e-15)


def _hull_with_sliver(seed=0, points=22, t=0.3, expo=9):
    """Convex hull of ``points`` normal points with the third vertex of face 0 moved to
    10^-expo·|e| off its opposite edge (the fuzz generator's "hull + sliver")."""
    import scipy.spatial
    P = np.random.default_rng(seed).normal(size=(points, 3))
    F = scipy.spatial.ConvexHull(P).simplices.copy()
    c = P.mean(0)
    for i, f in enumerate(F):
        if np.cross(P[f[1]] - P[f[0]], P[f[2]] - P[f[0]]) @ (P[f].mean(0) - c) < 0:
            F[i] = f[[0, 2, 1]]
    a, b, v = F[0]
    foot = P[a] + t * (P[b] - P[a])
    d = P[v] - foot
    P[v] = foot + d / np.linalg.norm(d) * np.linalg.norm(P[b] - P[a]) * 10.0 ** -expo
    return _quiet_mesh(P, F)


@pytest.mark.parametrize("n", [1, 4])
def test_sliver_hull_trivial_connection_meets_its_tolerance(n):
    """Fuzz seeds 7, 397, 2986 (~1 % of the meshes; hull + sliver): on the cotan star the
    sliver's weight (~1e9) puts ~1e6 rad of torsion on its edges, whose round-off alone breaks
    the 1e-10 rad constraints: the returned α had residuals up to 1.3e-9 rad (10× the documented
    tolerance, unchecked on α itself) or was refused.  Now the returned α is checked; the default
    star="auto" solves such meshes on the barycentric star (with a warning), star="cotan" refuses
    in one line."""
    from torsion import trivial
    m = _hull_with_sliver()
    sing = trivial.poincare_hopf_singularities(m, n=n)
    with pytest.raises(torsion.SolverError) as ei:
        trivial.TrivialConnectionSolver(m, n=n, star="cotan").solve(sing)
    assert ei.value.kind == "residual" and "\n" not in str(ei.value) and "cotan star" in str(ei.value)
    S = trivial.TrivialConnectionSolver(m, n=n)
    with pytest.warns(torsion.TorsionWarning, match="using the barycentric Hodge star"):
        tc = S.solve(sing)
    assert S.star == tc.star == "barycentric"
    assert max(tc.residuals().values()) <= 1e-10
    assert torsion.connection_indices(m, alpha=tc.alpha, n=n) == {int(k): int(v) for k, v in sing.items() if v}
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # the solver keeps the star: no second warning
        again = S.solve(sing)
    np.testing.assert_array_equal(again.alpha, tc.alpha)
    # the one-shot function takes the same path
    with pytest.warns(torsion.TorsionWarning, match="barycentric"):
        a = torsion.trivial_connection(m, sing, n=n)
    np.testing.assert_allclose(a, tc.alpha, atol=1e-12)


@pytest.mark.parametrize("name,n", [("tetrahedron", 4), ("octahedron", 4), ("octahedron", 6)])
def test_coarse_closed_mesh_cross_field_poincare_hopf(name, n):
    """Fuzz seeds 47, 85 (591 of the refusals): a cross field (n = 4) on a tetrahedron needs 8
    quarter-turns of index but has 4 vertices — poincare_hopf_singularities refused
    ("only 4 interior vertices for 8 singularities").  Now the units are dealt out over every
    vertex (index 2/4 at each of the tetrahedron's), the trivial connection takes them and the
    indices read back."""
    from torsion import meshgen
    V, F = (CORNER_TET if name == "tetrahedron" else meshgen.octahedron())
    m = _quiet_mesh(V, F)
    sing = torsion.poincare_hopf_singularities(m, n=n)
    assert sum(sing.values()) == n * m.euler_characteristic and len(sing) == m.nV
    assert max(sing.values()) - min(sing.values()) <= 1                    # dealt out evenly
    tc = torsion.trivial.TrivialConnectionSolver(m, n=n).solve(sing)
    assert max(tc.residuals().values()) <= 1e-10
    assert torsion.connection_indices(m, alpha=tc.alpha, n=n) == sing
    X = torsion.parallel_field(m, alpha=tc.alpha, n=n)
    assert np.isfinite(X).all() and np.allclose(np.linalg.norm(X, axis=1), 1.0)
    # meshes with enough vertices keep one unit per vertex
    big = _quiet_mesh(*meshgen.icosphere(1))
    assert set(torsion.poincare_hopf_singularities(big, n=4).values()) == {1}


def test_singular_generator_system_refuses_every_time():
    """Fuzz seed 9910 (genus 2 with slivers and holes): the generator-loop Schur complement is
    singular on the cotan star.  The first trivial connection refused it (MeshError
    singular_generators), but the cached system kept the rejected W, so the next one (n = 4, the
    same cached system) hit a bare numpy LinAlgError.  Every call must refuse the same way."""
    from tests.fuzz import make_case
    from torsion.singularities import poincare_hopf_singularities
    from torsion.trivial import TrivialConnectionSolver

    V, F, _ = make_case(9910)
    m = _quiet_mesh(V, F, repair=True)                 # as the fuzz harness builds it (seed % 5 == 0)
    for n in (1, 4, 1):
        sing = poincare_hopf_singularities(m, n=n)
        with pytest.raises(torsion.MeshError, match="generator-loop system is singular"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", torsion.TorsionWarning)
                TrivialConnectionSolver(m, n=n).solve(sing)


def test_poincare_hopf_with_coincident_vertices_chooses_each_vertex_once():
    """Fuzz seeds 260, 390, 604 (31 refusals of the 10,000-seed run after zero-area faces were
    accepted): a tetrahedron whose edge collapsed has two vertices at one point; the farthest-point
    sampling's distance to both is 0, argmax picked an already chosen vertex again, its units were
    overwritten in the dict, and the indices summed to 6/4 instead of 8/4 = χ — refused by the
    trivial connection as a Poincaré–Hopf violation."""
    V, F = CORNER_TET
    V = V.copy()
    V[3] = V[0]                                        # vertex 3 collapsed onto vertex 0: two zero-area faces
    m = _quiet_mesh(V, F)
    assert m.mollified_by > 0
    for n in (1, 4, 6):
        sing = torsion.poincare_hopf_singularities(m, n=n)
        assert sum(sing.values()) == n * m.euler_characteristic, (n, sing)
        assert max(sing.values()) - min(sing.values()) <= 1
    tc = torsion.trivial.TrivialConnectionSolver(m, n=4).solve(torsion.poincare_hopf_singularities(m, n=4))
    assert max(tc.residuals().values()) <= 1e-10
