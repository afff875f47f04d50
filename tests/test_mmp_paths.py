"""The benchmark's one-propagation MMP helper (benchmarks/mmp_paths.py) against pygeodesic's own
per-pair calls: the same exact distances and the same shortest paths' first segments."""
from __future__ import annotations

import numpy as np
import pytest

import torsion
from conftest import load_benchmark
from torsion import meshgen

pg = pytest.importorskip("pygeodesic.geodesic")
mp = load_benchmark("mmp_paths")


@pytest.mark.parametrize("case", ["sphere", "annulus"])
def test_one_propagation_gives_pygeodesics_distances_and_paths(case):
    if not mp.available():
        pytest.skip("no C++ compiler for the MMP helper")
    if case == "sphere":
        V, F = meshgen.jittered_icosphere(2, jitter=0.25, seed=3)
    else:                                   # not convex: paths that wrap round the inner boundary
        V, F = meshgen.annulus(8, 48)
    m = torsion.Mesh(V, F)
    s = 5
    targets = np.array([0, 17, 40, len(V) - 1, 63 % len(V)])
    dist, first, length = mp.source_paths(m.V, m.F, s, targets)
    geo = pg.PyGeodesicAlgorithmExact(m.V, m.F)
    want, _ = geo.geodesicDistances(np.array([s]), None)
    np.testing.assert_allclose(dist, want, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(length, dist[targets], rtol=1e-9)
    for k, t in enumerate(targets):
        _, path = geo.geodesicDistance(int(t), s)
        path = np.asarray(path)
        if np.linalg.norm(path[0] - m.V[s]) < np.linalg.norm(path[-1] - m.V[s]):
            path = path[::-1]
        # the point next to s on the path: the same direction (the segment may be cut at another
        # edge crossing only if the path is the same line, so compare unit directions)
        a, b = first[k] - m.V[s], path[-2] - m.V[s]
        assert np.linalg.norm(np.cross(a / np.linalg.norm(a), b / np.linalg.norm(b))) < 1e-8
        assert a @ b > 0
