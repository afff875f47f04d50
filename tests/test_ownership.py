"""Ownership: letting go of a mesh, its solvers and its triangulations frees them at once, by
reference counting, without waiting for Python's cycle collector (which may not run for many
iterations of a loop over large meshes: before, a loop building one 82k-face solver after another
grew by ~180 MiB an iteration until it did).  The caches that make a sequence of calls on one
mesh cheap still work."""
from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

import torsion
from torsion import heat, meshgen
from torsion.intrinsic.transfer import triangulation_of


@pytest.fixture
def no_cycle_collector():
    was = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _sphere(level=2):
    return meshgen.jittered_icosphere(level, jitter=0.25, seed=1)


def _torus():
    return meshgen.torus(12, 8)


@pytest.mark.parametrize("work", ["vector_heat", "default", "distance", "levi_civita", "face_field",
                                  "trivial_connection", "parametrize"])
def test_a_mesh_and_what_was_built_on_it_are_freed_when_let_go(no_cycle_collector, work):
    V, F = _torus() if work in ("trivial_connection", "parametrize") else _sphere()

    def make():
        m = torsion.Mesh(V, F)
        if work in ("vector_heat", "default", "distance"):
            s = heat.VectorHeatSolver(m)
            if work == "distance":
                s.geodesic_distance(0)
            else:
                s.log_map(0, **({} if work == "default" else {"strategy": "vector_heat"}))
            return [m, s, s.intrinsic, s.mesh]
        if work == "levi_civita":
            f = torsion.levi_civita(m, intrinsic=True)
            return [m, f.triangulation, f.triangulation.mesh]
        if work == "trivial_connection":
            from torsion.trivial import trivial_solver
            torsion.trivial_connection(m)
            return [m, trivial_solver(m), trivial_solver(m).system()]
        if work == "parametrize":
            torsion.parametrize(m)
            return [m]
        torsion.optimal_field(m)
        return [m, triangulation_of(m, refine_boundary=True)]

    objs = make()
    refs = [weakref.ref(o) for o in objs]
    del objs
    torsion.intrinsic.transfer._LAST.clear()          # the one triangulation kept for a next call
    assert [type(r()).__name__ for r in refs if r() is not None] == []


def test_only_the_last_triangulated_mesh_is_kept(no_cycle_collector):
    V, F = _sphere()
    a = torsion.Mesh(V, F)
    Ta = triangulation_of(a)
    assert triangulation_of(a) is Ta                      # reused while it lives
    ra, rTa = weakref.ref(a), weakref.ref(Ta)
    del a, Ta
    assert ra() is not None and rTa() is not None          # the last one: kept for the next call
    b = torsion.Mesh(V * 2.0, F)
    triangulation_of(b)
    assert ra() is None and rTa() is None                  # a newer mesh triangulated: let go
    rb = weakref.ref(b)
    torsion.intrinsic.transfer._LAST.clear()
    del b
    assert rb() is None


def test_a_sequence_of_calls_on_one_mesh_triangulates_it_once():
    V, F = _sphere()
    m = torsion.Mesh(V, F)
    T = triangulation_of(m)
    d1 = heat.geodesic_distance(m, 0)
    s = heat.VectorHeatSolver(m)
    assert s.intrinsic is T
    np.testing.assert_allclose(s.geodesic_distance(0), d1, rtol=0, atol=1e-14)


def test_plain_array_calls_reuse_one_mesh_and_keep_only_it(no_cycle_collector):
    V, F = _sphere()
    m1 = torsion.mesh.as_mesh(V, F)
    assert torsion.mesh.as_mesh(V.copy(), F.copy()) is m1     # equal arrays: the same mesh
    m = torsion.Mesh(V * 3.0, F)
    assert torsion.mesh.as_mesh(m.V, m.F) is m                  # a living mesh's own arrays
    r = weakref.ref(m)
    del m
    assert r() is None                                          # ... without keeping it alive


def test_a_cached_trivial_solver_outliving_its_mesh_says_so():
    from torsion.trivial import trivial_solver
    s = trivial_solver(torsion.Mesh(*_torus()))
    gc.collect()
    with pytest.raises(torsion.InputError, match="no longer exists"):
        s.solve()
