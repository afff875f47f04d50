"""Batched heat queries (torsion.heat.batched, issue 20): ``log_maps``, ``geodesic_distances`` and
``transports`` of K sources on one VectorHeatSolver, in chunks of multi-column solves.

References: the one-source queries of the same solver (``log_map``, ``geodesic_distance``,
``transport``), which the batched ones must equal row by row to 1e-12 of the largest value, for
every strategy, with and without torsion, on the bundled meshes, generated ones (sphere, torus,
genus 2, disk), a mesh of three components (``unreachable="nan"``) and a metric-only mesh (an
intrinsic Delaunay triangulation: no vertex positions are used); the iterative fallback
(``solver="gauge"`` / ``"cg"``) likewise.  A chunked run must equal an unchunked one bit for
bit (every solve in column tiles: torsion/solvers/factor.py), on both solver backends.

The sources are chosen away from exact symmetries: on a mesh with an exact point symmetry (the
bundled icosphere, the grid torus from some of its vertices) the radial field or the affine
development of a source vanishes at its mirror vertex (|R| ~ 1e-24 of its maximum), its direction
there is round-off, and both the one-source and the batched query return round-off there (which
differs between a one-column and a many-column BLAS kernel) — a property of the methods, not of
the batching.
"""
from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

import torsion
from torsion import heat, meshgen, solvers
from torsion.heat.batched import BATCH_BYTES, WORK_DOUBLES, chunk_size

from conftest import DATA

STRATEGIES = ("spread_blend", "hybrid", "vector_heat", "affine_local")


def _jitter(V, F, scale=0.02, seed=3):
    """Vertices moved by a small random offset (breaks the exact symmetries of generated meshes)."""
    h = np.linalg.norm(V.max(0) - V.min(0)) / np.sqrt(len(V))
    return V + scale * h * np.random.default_rng(seed).standard_normal(V.shape), F


def _three_components():
    A = meshgen.jittered_icosphere(2, jitter=0.25, seed=2)
    B = _jitter(*meshgen.torus(24, 12))
    C = meshgen.disk(6, 6)
    parts = [A, (B[0] + [4.0, 0, 0], B[1]), (np.c_[C[0][:, :2], C[0][:, 2]] + [0, 4.0, 0], C[1])]
    V, F, off = [], [], 0
    for Vi, Fi in parts:
        V.append(Vi)
        F.append(Fi + off)
        off += len(Vi)
    return np.vstack(V), np.vstack(F)


MESHES = {
    "jittered_sphere.obj": lambda: torsion.load_mesh(DATA / "jittered_sphere.obj"),
    "torus.obj": lambda: torsion.load_mesh(DATA / "torus.obj"),
    "genus2.obj": lambda: torsion.load_mesh(DATA / "genus2.obj"),
    "disk.obj": lambda: torsion.load_mesh(DATA / "disk.obj"),
    "quadratic.obj": lambda: torsion.load_mesh(DATA / "quadratic.obj"),
    "sphere": lambda: torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=1)),
    "torus": lambda: torsion.Mesh(*_jitter(*meshgen.torus())),
    "genus2": lambda: torsion.Mesh(*meshgen.genus2(resolution=18)),
    "disk": lambda: torsion.Mesh(*_jitter(*meshgen.disk())),
    "three components": lambda: torsion.Mesh(*_three_components()),
    # a metric-only mesh (edge lengths, no vertex positions): the intrinsic Delaunay triangulation
    "intrinsic Delaunay of a jittered genus 2": lambda: torsion.intrinsic_delaunay(
        torsion.Mesh(*_jitter(*meshgen.genus2(resolution=18), scale=0.3))).mesh,
}


def _sources(m, k=6):
    """k sources spread over the mesh (every component of the multi-component mesh), away from
    the symmetric positions of the grid torus (vertex 0 and its ring)."""
    return [int(v) for v in np.linspace(17, m.nV - 3, k).astype(int)]


@pytest.fixture(scope="module", params=sorted(MESHES))
def case(request):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        m = MESHES[request.param]()
        return request.param, m, heat.VectorHeatSolver(m)


def _close(batched, rows, rel=1e-12):
    ref = np.stack(rows)
    assert batched.shape == ref.shape
    assert np.array_equal(np.isnan(batched), np.isnan(ref))
    big = np.nanmax(np.abs(ref))
    assert np.nanmax(np.abs(batched - ref)) <= rel * big, np.nanmax(np.abs(batched - ref)) / big


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_log_maps_equal_the_one_source_log_maps(case, strategy):
    name, m, S = case
    src = _sources(m)
    unreach = "nan" if m.n_components > 1 else "raise"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        L = S.log_maps(src, strategy=strategy, unreachable=unreach)
        # the default's upwind sweeps amplify round-off where they converge slowly: the grid
        # torus (552 near-ties in d, a step of 0.02 after 32 sweeps) turns the 1e-15 of a batched
        # solve into 3.4e-12 at 7 of its vertices (1.2e-11 at 10 vertices from source 922 with
        # the compiled sweeps and the one-product heat-method divergence: the amplified
        # round-off lands elsewhere); every other mesh ≤ 3e-13
        rel = 2e-11 if strategy == "spread_blend" and name == "torus.obj" else 1e-12
        _close(L, [S.log_map(s, strategy=strategy, unreachable=unreach) for s in src], rel)
    if m.n_components > 1:                                   # NaN exactly off each source's component
        comp = m.vertex_components
        for k, s in enumerate(src):
            assert np.array_equal(np.isnan(L[k, :, 0]), comp != comp[s])


def test_distances_and_transports_equal_the_one_source_queries(case):
    name, m, S = case
    src = _sources(m)
    unreach = "nan" if m.n_components > 1 else "raise"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        _close(S.geodesic_distances(src, unreachable=unreach),
               [S.geodesic_distance(s, unreachable=unreach) for s in src])
    Z = np.exp(1j * np.linspace(0, 5, len(src))) * np.linspace(0.5, 2, len(src))
    _close(S.transports(src, Z, unreachable=unreach), [S.transport(s, z, unreachable=unreach) for s, z in zip(src, Z)])
    if m.has_positions:                                          # vectors in space need an embedding
        X, Y, _ = torsion.laplacian.vertex_tangent_basis(m)
        W = np.stack([X[s] + 0.3 * Y[s] for s in src])          # (K, 3) in space, projected
        _close(S.transports(src, W, unreachable=unreach),
               [S.transport(s, w, unreachable=unreach) for s, w in zip(src, W)])


def test_rows_are_distances_from_each_source_not_to_the_nearest():
    m = torsion.load_mesh(DATA / "genus2.obj")
    S = heat.VectorHeatSolver(m)
    src = [5, 900, 2000]
    D = S.geodesic_distances(src)
    near = S.geodesic_distance(src)
    for k, s in enumerate(src):
        others = [v for v in src if v != s]
        assert abs(D[k, s]) < 1e-12 * D[k].max() and D[k, others].min() > 0.2 * D[k].max()
    assert np.abs(near[src]).max() < 0.02 * near.max()          # the nearest-source distance: ~0 at every source
    # the nearest-source distance is close to the lower envelope of the rows (the heat method's
    # multi-source solve is not exactly the minimum)
    assert np.median(np.abs(D.min(axis=0) - near)) < 0.05 * near.max()


@pytest.mark.parametrize("kind", ["potential", "one-form"])
def test_torsion_twists_the_batched_queries_as_the_single_ones(kind):
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=4))
    u = 2.0 * np.pi * (m.V[:, 2] - m.V[:, 2].min())
    S = heat.VectorHeatSolver(m, torsion_potential=u) if kind == "potential" else \
        heat.VectorHeatSolver(m, torsion=torsion.dec.d0(m) @ u)
    src = _sources(m, 5)
    for strategy in STRATEGIES:
        L = S.log_maps(src, strategy=strategy)
        _close(L, [S.log_map(s, strategy=strategy) for s in src])
    T = S.transports(src)
    _close(T, [S.transport(s) for s in src])
    # and the twist is there: the batched transport turns by e^{i(u(x) − u(s))} against the plain one
    plain = heat.VectorHeatSolver(m).transports(src)
    turn = np.angle(T * np.conj(plain)) - (u[None, :] - u[src][:, None])
    assert np.abs(np.angle(np.exp(1j * turn))).max() < 1e-8
    _close(S.transports(src, twisted=False), [plain[k] for k in range(len(src))])


@pytest.mark.parametrize("backend", solvers.available_backends())
def test_chunked_runs_equal_unchunked_ones_bit_for_bit(backend):
    with solvers.use_backend(backend), warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        for m in (torsion.load_mesh(DATA / "genus2.obj"), torsion.Mesh(*_three_components())):
            S = heat.VectorHeatSolver(m, torsion_potential=np.linspace(0, 3, m.nV))
            src = _sources(m, 14) + [17]                          # a repeated source gives its row again
            kw = dict(unreachable="nan")
            for strategy in STRATEGIES:
                whole = S.log_maps(src, strategy=strategy, chunk=len(src), **kw)
                for chunk in (1, 5, 12):
                    assert np.array_equal(S.log_maps(src, strategy=strategy, chunk=chunk, **kw), whole, equal_nan=True)
                assert np.array_equal(whole[-1], whole[0], equal_nan=True)
            for q in (S.geodesic_distances, S.transports):
                whole = q(src, chunk=len(src), **kw)
                for chunk in (1, 4):
                    assert np.array_equal(q(src, chunk=chunk, **kw), whole, equal_nan=True)


@pytest.mark.parametrize("solver", ["gauge", "cg"])
def test_the_iterative_fallback_answers_each_source_as_its_single_query(solver):
    """On a solver that iterates the default log map is the vector heat one, solved source after
    source in the gauge of each (torsion.heat.gauge), the Poisson step on all columns; the
    affine strategies factor, as for one source."""
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=1))
    S = heat.VectorHeatSolver(m, solver=solver, tol=1e-8)
    src = _sources(m, 4)
    L = S.log_maps(src)
    _close(L, [S.log_map(s) for s in src])
    _close(S.log_maps(src, strategy="hybrid"), [S.log_map(s, strategy="hybrid") for s in src])
    assert S.last_stats["strategy"] == solver
    direct = heat.VectorHeatSolver(m).log_maps(src, strategy="vector_heat")
    ang = np.angle((L[..., 0] + 1j * L[..., 1]) * np.conj(direct[..., 0] + 1j * direct[..., 1]))
    assert np.median(np.abs(ang)) < 1e-4                       # the iteration's own tolerance


def test_bad_sources_and_arguments_are_named():
    m = torsion.load_mesh(DATA / "disk.obj")
    S = heat.VectorHeatSolver(m)
    n = m.nV
    for bad, words in (([0, 5, n], ["sources[2]", f"source vertex {n}", "out of range"]),
                       ([0, -1], ["sources[1]", "out of range"]),
                       ([0, 2.0], ["sources[1]", "integer", "not a float"]),
                       ([True, 3], ["sources[0]", "boolean"]),
                       ([0, "7"], ["sources[1]", "string"]),
                       ([], ["empty"]), (None, ["must be an integer", "None"]), ({1: 2}, ["must be an integer", "dict"]), ([[0, 1], [2, 3]], ["sources[0]", "list"]), (n + 3, ["out of range"])):
        for q in (S.log_maps, S.geodesic_distances, S.transports):
            with pytest.raises(torsion.InputError) as exc:
                q(bad)
            for w in words:
                assert w in str(exc.value), (w, str(exc.value))
    with pytest.raises(torsion.InputError, match="chunk"):
        S.log_maps([0, 1], chunk=0)
    with pytest.raises(torsion.InputError, match="unreachable"):
        S.log_maps([0, 1], unreachable="skip")
    with pytest.raises(torsion.InputError, match="log-map strategy"):
        S.log_maps([0, 1], strategy="exact")
    with pytest.raises(torsion.InputError, match="tangent vectors"):
        S.transports([0, 1], [1, 1j, 1])
    with pytest.raises(torsion.InputError, match="zero"):
        S.transports([0, 1], [1, 0])
    assert S.log_maps(3).shape == (1, n, 2) and S.geodesic_distances(np.int64(3)).shape == (1, n)


def test_components_and_heat_time_are_refused_before_any_solve():
    m = torsion.Mesh(*_three_components())
    S = heat.VectorHeatSolver(m)
    for q in (S.log_maps, S.geodesic_distances, S.transports):
        with pytest.raises(torsion.InputError, match="not reachable"):
            q([0, 5])
    assert S._lu == {} and S._P is None                          # refused before any factorisation
    small = heat.VectorHeatSolver(torsion.Mesh(*meshgen.jittered_icosphere(4, jitter=0.2, seed=0)), t=1e-20)
    for q in (small.log_maps, small.geodesic_distances, small.transports):
        with pytest.raises(torsion.InputError, match="heat time"):
            q([0, 5])
    assert small._lu == {} and small._P is None


def test_the_chunk_rule_bounds_the_working_memory():
    """K_chunk = max(1, ⌊budget / (c · 8 · nV)⌋) (a multiple of the column tile from 12 on), and
    each query's working memory per vertex and source stays below its stated c (numpy's
    allocations, measured with tracemalloc; the result itself excluded)."""
    assert chunk_size(10_000, 64) == (BATCH_BYTES // (64 * 8 * 10_000)) // 12 * 12 and chunk_size(10_000, 64, cap=24) == 24
    assert chunk_size(10 ** 7, 64) == 1 and chunk_size(100, 64, budget=64 * 8 * 100 * 7) == 7
    m = torsion.Mesh(*meshgen.jittered_icosphere(4, jitter=0.25, seed=1))
    S = heat.VectorHeatSolver(m).setup()
    S._scalar_factor()
    k = 12
    src = _sources(m, k)
    runs = {s: (lambda s=s: S.log_maps(src, strategy=s, chunk=k)) for s in STRATEGIES}
    runs.update(distance=lambda: S.geodesic_distances(src, chunk=k), transport=lambda: S.transports(src, chunk=k))
    for what, run in runs.items():
        run()                                                    # caches built outside the measurement
        tracemalloc.start()
        out = run()
        peak = tracemalloc.get_traced_memory()[1] - out.nbytes
        tracemalloc.stop()
        per = peak / (k * m.nV * 8)
        assert per <= WORK_DOUBLES[what], (what, per)
        assert per >= 0.4 * WORK_DOUBLES[what], (what, per)       # and the stated c is not far too large
    # a budget of two sources' working memory gives chunks of two
    assert len(S._chunks(7, "hybrid", None, 2 * WORK_DOUBLES["hybrid"] * 8 * m.nV)) == 4


def test_connected_chunks_equal_unchunked_ones_bit_for_bit():
    """On a connected mesh the batched queries take their fast paths (no reach masks, range and
    finiteness checks by reductions over the whole block, the distances written straight into
    the result, the one-ring right-hand sides scaled on their rows only): a row is still the same
    bits whatever else is in its chunk, and equals the one-source query to 1e-12."""
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.25, seed=4))
    S = heat.VectorHeatSolver(m)
    src = _sources(m, 13)
    for strategy in ("vector_heat", None):
        whole = S.log_maps(src, strategy=strategy, chunk=len(src))
        for chunk in (1, 5, 12):
            assert np.array_equal(S.log_maps(src, strategy=strategy, chunk=chunk), whole)
        _close(whole, [S.log_map(s, strategy=strategy) for s in src])
    whole = S.geodesic_distances(src, chunk=len(src))
    for chunk in (1, 4, 8):
        assert np.array_equal(S.geodesic_distances(src, chunk=chunk), whole)
    _close(whole, [S.geodesic_distance(s) for s in src])
    assert np.all(whole[np.arange(len(src)), src] == 0)


def test_the_modulus_of_a_column_does_not_depend_on_the_others():
    """operators._modulus takes np.hypot for a column whose squares leave the normal range and
    the plain formula elsewhere: a column's result is the same bits beside a far-field column, a
    column of zeros or a lifted one as alone, and its reciprocal is 0 where it is 0."""
    from torsion.heat.operators import _modulus
    rng = np.random.default_rng(3)
    re, im = rng.normal(size=(50, 4)), rng.normal(size=(50, 4))
    re[:, 1] *= 1e-160                                  # squares below the normal range
    im[:, 1] *= 1e-160
    re[:, 2] = im[:, 2] = 0.0                           # a zero column (no direction)
    re[:, 3] *= 1e160                                   # squares that overflow
    for inverse in (False, True):
        block = _modulus(re, im, inverse=inverse)
        for c in range(4):
            alone = _modulus(re[:, c:c + 1].copy(), im[:, c:c + 1].copy(), inverse=inverse)
            assert np.array_equal(block[:, c:c + 1], alone)
        ref = np.hypot(re, im)
        np.testing.assert_allclose(block, np.divide(1.0, ref, out=np.zeros_like(ref), where=ref > 0) if inverse
                                   else ref, rtol=1e-15)
    assert np.all(_modulus(re, im, inverse=True)[:, 2] == 0)
