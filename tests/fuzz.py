"""Fuzzing every public entry point (issue 10): seeded meshes, each run in a child process.

Every seed gives one mesh (a random soup, a convex hull, a perturbed generated mesh, a tiny
mesh, a rescaled mesh; :func:`make_case`) and runs every public entry point on it in a child
process with a timeout.  The invariant: each call returns finite arrays that pass their own
checks (constraint residuals, unit tangent vectors, indices read back, parts that sum to the
whole) or raises a :class:`torsion.TorsionError` whose message is one non-empty line; never
another exception, NaN, a hang or a crash.

Outcomes, from best to worst: ``ok``, ``refused`` (a TorsionError), ``violation`` (a silent
constraint violation), ``nonfinite``, ``generic`` (another exception), ``hang`` (past the
timeout), ``crash`` (the process died).  A mesh's outcome is the worst of its calls; a mesh is
*accepted* if ``Mesh(V, F)`` accepted it.

    python -m tests.fuzz --n 10000 [--start 0] [--workers 2] [--timeout 60]   # counts by outcome
    python -m tests.fuzz --seed 1234                                          # one seed, in-process, verbose

The fast slice runs in the default tests (tests/test_fuzz.py); the long run with ``-m slow``.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
import traceback
import warnings
from collections import Counter
from multiprocessing.connection import wait

import numpy as np

OUTCOMES = ("ok", "refused", "violation", "nonfinite", "generic", "hang", "crash")
RANK = {o: i for i, o in enumerate(OUTCOMES)}


# --------------------------------------------------------------------------------------------
# meshes
# --------------------------------------------------------------------------------------------

def _hull(rng, k):
    from scipy.spatial import ConvexHull
    P = rng.normal(size=(k, 3))
    if rng.random() < 0.3:
        P *= rng.uniform(0.05, 3.0, size=3)                 # flattened / stretched hulls
    h = ConvexHull(P)
    F = h.simplices.copy()
    c = P.mean(0)
    n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    flip = np.einsum("ij,ij->i", n, P[F].mean(1) - c) < 0
    F[flip] = F[flip][:, ::-1]
    return P, F


def _generated(rng):
    from torsion import meshgen
    kind = rng.choice(["icosphere", "jsphere", "torus", "disk", "annulus", "genus2", "quadratic", "lattice"])
    if kind == "icosphere":
        V, F = meshgen.icosphere(int(rng.integers(0, 3)))
    elif kind == "jsphere":
        lv, jit, sd = int(rng.integers(1, 3)), float(rng.uniform(0, 0.3)), int(rng.integers(1 << 30))
        try:          # documented: jitter ≤ 0.3, RuntimeError if a face flips anyway
            V, F = meshgen.jittered_icosphere(lv, jitter=jit, seed=sd)
        except RuntimeError:
            V, F = meshgen.jittered_icosphere(lv, jitter=jit / 4, seed=sd)
    elif kind == "torus":
        V, F = meshgen.torus(int(rng.integers(6, 16)), int(rng.integers(4, 10)))
    elif kind == "disk":
        V, F = meshgen.disk(n_rings=int(rng.integers(1, 5)))
    elif kind == "annulus":
        V, F = meshgen.annulus()
    elif kind == "genus2":
        V, F = meshgen.genus2()
    elif kind == "quadratic":
        V, F = meshgen.quadratic_patch(float(rng.normal()), float(rng.normal()), n=int(rng.integers(4, 10)),
                                       jitter=float(rng.uniform(0, 0.4)), seed=int(rng.integers(1 << 30)))
    else:
        V, F = meshgen.equilateral_lattice(int(rng.integers(2, 6)))
    return kind, np.array(V, float), np.array(F, np.int64)


def _perturb(rng, V, F, ops):
    """Apply 0-3 random edits; ``ops`` records them (the case's recipe)."""
    for _ in range(int(rng.integers(0, 4))):
        op = rng.choice(["jitter", "merge", "sliver", "needle", "flip", "holes", "duplicate",
                         "unreferenced", "rotate", "collapse_edge"],
                        p=[0.2, 0.07, 0.2, 0.1, 0.05, 0.1, 0.05, 0.05, 0.13, 0.05])
        nV, nF = len(V), len(F)
        if op == "jitter":
            V = V + rng.normal(scale=float(rng.uniform(1e-4, 0.1)), size=V.shape) * _mean_edge(V, F)
        elif op == "merge":                                  # a vertex moved onto a neighbour
            f = F[rng.integers(nF)]
            V = V.copy()
            V[f[0]] = V[f[1]] + (rng.normal(size=3) * 10.0 ** -rng.uniform(8, 16)) * _mean_edge(V, F)
        elif op == "sliver":                                 # a vertex moved to 10^-k |e| off an edge
            f = F[rng.integers(nF)]
            a, b, c = V[f[0]], V[f[1]], V[f[2]]
            t = rng.uniform(0.1, 0.9)
            foot = a + t * (b - a)
            d = c - foot
            k = rng.uniform(2, 12)
            V = V.copy()
            V[f[2]] = foot + d / max(np.linalg.norm(d), 1e-300) * np.linalg.norm(b - a) * 10.0 ** -k
        elif op == "needle":                                 # a vertex pulled far out
            v = rng.integers(nV)
            V = V.copy()
            V[v] = V[v] + rng.normal(size=3) * _mean_edge(V, F) * 10.0 ** rng.uniform(0.5, 3)
        elif op == "flip":
            F = F.copy()
            g = rng.integers(nF)
            F[g] = F[g][::-1]
        elif op == "holes" and nF > 4:
            keep = rng.random(nF) > rng.uniform(0.01, 0.3)
            if keep.any():
                F = F[keep]
        elif op == "duplicate":
            g = rng.integers(nF)
            F = np.vstack([F, F[g][::-1] if rng.random() < 0.5 else F[g]])
        elif op == "unreferenced":
            V = np.vstack([V, rng.normal(size=(int(rng.integers(1, 4)), 3))])
        elif op == "rotate":
            Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            V = V @ Q
        elif op == "collapse_edge":                          # two vertices exactly coincide
            f = F[rng.integers(nF)]
            V = V.copy()
            V[f[1]] = V[f[0]]
        ops.append(str(op))
    return V, F


def _mean_edge(V, F):
    return float(np.mean(np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1))) or 1.0


def _tiny(rng):
    which = rng.choice(["single_triangle", "two_triangles", "pentagon_fan", "tetrahedron", "octahedron"])
    if which == "single_triangle":
        return which, np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 1, 2]])
    if which == "two_triangles":
        return which, np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float), np.array([[0, 1, 2], [1, 3, 2]])
    if which == "pentagon_fan":
        a = np.linspace(0, 2 * np.pi, 6)[:-1]
        V = np.vstack([[0, 0, 0], np.c_[np.cos(a), np.sin(a), 0 * a]])
        return which, V, np.array([[0, 1 + i, 1 + (i + 1) % 5] for i in range(5)])
    if which == "tetrahedron":
        return which, np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float), \
            np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    from torsion import meshgen
    V, F = meshgen.octahedron()
    return which, np.array(V, float), np.array(F, np.int64)


def make_case(seed: int):
    """(V, F, recipe) of seed ``seed`` (deterministic)."""
    rng = np.random.default_rng([seed, 20261215])
    r = rng.random()
    ops: list = []
    if r < 0.08:                                             # random soups: mostly refused
        nV = int(rng.integers(3, 30))
        V = rng.normal(size=(nV, 3))
        F = rng.integers(0, nV + int(rng.integers(0, 2)), size=(int(rng.integers(1, 30)), 3))
        recipe = f"soup(nV={nV}, nF={len(F)})"
    elif r < 0.33:
        k = int(rng.integers(4, 40))
        V, F = _hull(rng, k)
        recipe = f"hull({k})"
        V, F = _perturb(rng, V, F, ops)
    elif r < 0.43:
        name, V, F = _tiny(rng)
        recipe = name
        if rng.random() < 0.3:
            V, F = _perturb(rng, V, F, ops)
    else:
        name, V, F = _generated(rng)
        recipe = name
        V, F = _perturb(rng, V, F, ops)
    if rng.random() < 0.2:                                   # scale 1e±150 (some outside the range)
        e = float(rng.uniform(-150, 150))
        V = V * 10.0 ** e
        ops.append(f"scale 1e{e:+.0f}")
    if ops:
        recipe += " + " + ", ".join(ops)
    return np.ascontiguousarray(V), np.ascontiguousarray(F), recipe


# --------------------------------------------------------------------------------------------
# the calls and their own checks
# --------------------------------------------------------------------------------------------

class Violation(Exception):
    """A result that does not pass its own check (a silent wrong answer)."""


class NonFinite(Exception):
    pass


def _finite(name, *arrays):
    for a in arrays:
        a = np.asarray(a)
        if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            raise NonFinite(f"{name}: {int((~np.isfinite(a)).sum())} non-finite values")


def _check(cond, msg):
    if not cond:
        raise Violation(msg)


def _unit_tangent(name, X, m=None):
    """Unit vectors, tangent to the faces of ``m`` if given.  A face's normal is only known to
    ~ε ℓmax² / (2 area) (a sliver's normal is ill-conditioned), so the tangency tolerance is that."""
    _finite(name, X)
    nr = np.linalg.norm(X, axis=1)
    _check(np.all(np.abs(nr - 1) < 1e-8), f"{name}: not unit vectors (|X| in [{nr.min():.3g}, {nr.max():.3g}])")
    if m is not None:
        d = np.abs(np.einsum("ij,ij->i", X, m.face_normals))
        lmax = m.he_lengths.max(axis=1)
        tol = 1e-9 + 1e-13 * lmax * lmax / (2 * m.face_areas)
        worst = int(np.argmax(d / tol))
        _check(np.all(d <= tol), f"{name}: not tangent (|X·n| = {d[worst]:.3g} at face {worst}, tolerance {tol[worst]:.3g})")


N_CALLS = 13


def calls(m, seed: int):
    """(name, thunk) of every public entry point on the accepted mesh ``m`` (each thunk draws
    from its own generator, so a call's inputs do not depend on which calls ran before it)."""
    import torsion
    from torsion.fields import connection_index_values
    from torsion.trivial import TrivialConnectionSolver

    out = []

    def lc():
        a = torsion.levi_civita(m)
        h = torsion.hinge(m)
        _finite("levi_civita", a, h)
        _check(a.shape == (m.nE,), "levi_civita: wrong shape")
        if m.is_closed:     # Gauss–Bonnet: Σ K_i = 2πχ
            gb = abs(m.angle_defect.sum() - 2 * np.pi * m.euler_characteristic)
            _check(gb < 1e-7 * max(1, m.nV), f"Gauss-Bonnet residual {gb:.3g}")
    out.append(("levi_civita", lc))

    for n in (1, 4):
        def trivial(n=n):
            sing = torsion.poincare_hopf_singularities(m, n=n)
            tc = TrivialConnectionSolver(m, n=n).solve(singularities=sing)
            _finite("trivial_connection", tc.alpha)
            res = tc.residuals()
            worst = max(res.values())
            _check(worst <= 1e-10, f"trivial n={n}: constraint residual {worst:.3g} rad ({res})")   # its tol
            got = torsion.connection_indices(m, alpha=tc.alpha, n=n)
            _check(got == {int(k): int(v) for k, v in sing.items() if v}, f"trivial n={n}: indices read back "
                   f"{dict(list(got.items())[:4])} != prescribed {dict(list(sing.items())[:4])}")
            vals = connection_index_values(m, alpha=tc.alpha, n=n)[~m.is_boundary_vertex]   # NaN on the boundary
            _finite("connection_index_values", vals)
            off = np.abs(vals - np.round(vals)).max() if vals.size else 0.0
            _check(off < 1e-6, f"trivial n={n}: index values {off:.3g} away from integers")
            rng = np.random.default_rng([seed, 7, n])
            X = torsion.parallel_field(m, alpha=tc.alpha, n=n, seed_face=int(rng.integers(m.nF)))
            _unit_tangent("parallel_field", X, m)
        out.append((f"trivial_connection_n{n}", trivial))

    def logmap():
        # called both ways: the default refuses a mesh with vertices off the source's component
        # (an InputError saying so); unreachable="nan" gives NaN on exactly those vertices and
        # finite values everywhere else — the only NaN the library returns
        s = int(np.random.default_rng([seed, 7, 2]).integers(m.nV))
        comp = m.vertex_components
        on = comp == comp[s]
        try:
            L = np.asarray(torsion.log_map(m, source=s))
        except torsion.InputError as exc:
            if on.all() or "not reachable" not in str(exc):
                raise
            L = None
        else:
            _check(on.all(), f"log_map: returned on a mesh with {int((~on).sum())} unreachable vertices "
                             "instead of refusing (unreachable='raise')")
            _finite("log_map", L)
        Ln = np.asarray(torsion.log_map(m, source=s, unreachable="nan"))
        _check(Ln.shape == (m.nV, 2), "log_map: wrong shape")
        off = ~np.isfinite(Ln).all(axis=1)
        _finite("log_map(unreachable='nan') on the source's component", Ln[on])
        _check(np.array_equal(off, ~on), f"log_map(unreachable='nan'): {int((off & on).sum())} non-finite rows on "
                                         f"the source's component, {int((~off & ~on).sum())} finite rows off it")
        if L is not None:
            _check(np.array_equal(L, Ln), "log_map: unreachable='nan' changed a connected mesh's result")
        _check(np.linalg.norm(Ln[s]) <= 1e-6 * m.extent, f"log_map: source at distance {np.linalg.norm(Ln[s]):.3g}")
        u = np.sin(3 * m.V[:, 0] / m.extent) * 2.0
        Lt = np.asarray(torsion.log_map(m, source=s, torsion_potential=u, unreachable="nan"))
        _finite("log_map(torsion)", Lt[on])
        _check(np.array_equal(~np.isfinite(Lt).all(axis=1), ~on), "log_map(torsion): NaN rows differ from unreachable")
        r, rt = np.linalg.norm(Ln[on], axis=1), np.linalg.norm(Lt[on], axis=1)
        _check(np.allclose(r, rt, rtol=1e-6, atol=1e-9 * m.extent),
               f"log_map: torsion changed distances by up to {np.abs(r - rt).max() / m.extent:.3g} · extent")
    out.append(("log_map", logmap))

    def batched():
        # three sources at once (a repeated one among them), every batched query: NaN exactly off
        # each source's component, finite on it, the repeated source's rows equal
        rng = np.random.default_rng([seed, 7, 4])
        src = [int(v) for v in rng.integers(m.nV, size=2)]
        src.append(src[0])
        comp = m.vertex_components
        on = comp[None, :] == comp[src][:, None]
        S = torsion.VectorHeatSolver(m, torsion_potential=np.cos(2 * m.V[:, 1] / m.extent))
        for name, q in (("log_maps", lambda: S.log_maps(src, unreachable="nan")),
                        ("log_maps(vector_heat)", lambda: S.log_maps(src, strategy="vector_heat", unreachable="nan")),
                        ("geodesic_distances", lambda: S.geodesic_distances(src, unreachable="nan")),
                        ("transports", lambda: S.transports(src, unreachable="nan"))):
            R = np.asarray(q())
            _check(R.shape[:2] == (3, m.nV), f"{name}: wrong shape {R.shape}")
            fin = np.isfinite(R).all(axis=2) if R.ndim == 3 else np.isfinite(R)
            _check(np.array_equal(fin, on), f"{name}: {int((~fin & on).sum())} non-finite values on the sources' "
                                            f"components, {int((fin & ~on).sum())} finite off them")
            _check(np.array_equal(R[0], R[2], equal_nan=True), f"{name}: a repeated source gave another row")
    out.append(("batched_queries", batched))

    for on in ("faces", "vertices"):
        def smooth(on=on):
            X = np.asarray(torsion.smoothest_field(m, n=4, on=on))
            _unit_tangent(f"smoothest_field({on})", X, m if on == "faces" else None)
            if on == "vertices":     # tangent to the vertex normals of the library's own frames
                N = torsion.vertex_tangent_basis(m)[2]
                _finite("vertex normals", N)
                d = np.abs(np.einsum("ij,ij->i", X, N))
                _check(np.all(d <= 1e-9), f"smoothest_field(vertices): not tangent (|X·N| = {d.max():.3g} "
                                          f"at vertex {int(np.argmax(d))})")
        out.append((f"smoothest_field_{on}", smooth))

    def conn_lap():
        L, M = torsion.connection_laplacian(m, n=2)
        _finite("connection_laplacian", L.data, M.diagonal())
        herm = abs(L - L.getH()).max() if L.nnz else 0.0
        _check(herm <= 1e-12 * max(abs(L).max() if L.nnz else 1, 1e-300), f"connection_laplacian: not Hermitian ({herm:.3g})")
        _check(np.all(M.diagonal() > 0), "connection_laplacian: mass not positive")
    out.append(("connection_laplacian", conn_lap))

    def optimal_stripes():
        of = torsion.optimal_field(m, n=2)
        _finite("optimal_field", of.u, of.eigenvalue)
        scale = abs(of.L).max() / of.M.diagonal().min()          # the spectrum's natural size
        _check(np.all(np.asarray(of.eigenvalue) >= -1e-9 * scale),
               f"optimal_field: negative eigenvalue {np.min(of.eigenvalue):.3g} (‖L‖/min M = {scale:.3g})")
        sp = torsion.stripe_pattern(m, field=of, n=2)
        _finite("stripe_pattern", sp.phase)
        _check(sp.phase.shape == (m.nF, 3), "stripe_pattern: wrong shape")
    out.append(("optimal_field+stripe_pattern", optimal_stripes))

    def hodge():
        tau = np.random.default_rng([seed, 7, 3]).normal(size=m.nE)
        h = torsion.hodge_decomposition(m, tau)
        _finite("hodge_decomposition", h.exact, h.coexact, h.harmonic)
        r = np.abs(h.exact + h.coexact + h.harmonic - tau).max()
        _check(r <= 1e-8 * max(1.0, np.abs(tau).max()), f"hodge: parts do not sum to τ ({r:.3g})")
    out.append(("hodge_decomposition", hodge))

    def intrinsic():
        it = torsion.intrinsic_delaunay(m)
        _finite("intrinsic_delaunay", it.lengths, it.signposts, it.angle_sums)
        # not Delaunay only where a flip would have made a self-loop (Mesh.from_lengths refuses those)
        _check(it.is_delaunay or it.n_loops_refused > 0,
               f"intrinsic_delaunay: not Delaunay after {it.n_flips} flips ({it.n_stuck} left)")
        _check(it.mesh.nF == m.nF, "intrinsic_delaunay: the intrinsic mesh lost faces")
        from torsion.intrinsic.lengths import corner_tan_half, cot_from_tan_half
        L = it.lengths[it.edges]
        _check(bool(np.all(np.minimum.reduce([L[:, 0] + L[:, 1] - L[:, 2], L[:, 1] + L[:, 2] - L[:, 0],
                                               L[:, 2] + L[:, 0] - L[:, 1]]) > 0)),
               "intrinsic_delaunay: a face fails the strict triangle inequality")
        t = corner_tan_half(L)
        th = 2 * np.arctan(t)
        Theta = np.bincount(it.F.ravel(), weights=th.ravel(), minlength=m.nV)
        gap = np.abs(Theta - it.angle_sums).max()
        _check(gap <= 1e-9 * max(1.0, it.angle_sums.max()), f"intrinsic_delaunay: angle sums changed by {gap:.3g}")
        cot = cot_from_tan_half(t)[:, [2, 0, 1]].ravel()            # opposite each slot
        w = np.bincount(it.edges.ravel(), weights=cot, minlength=it.nE)
        sc = 1 + np.bincount(it.edges.ravel(), weights=np.abs(cot), minlength=it.nE)
        inner = np.bincount(it.edges.ravel(), minlength=it.nE) == 2
        inner[it.unflipped] = False
        worst = (w / sc)[inner].min(initial=0.0)
        _check(worst >= -1e-12, f"intrinsic_delaunay: cotan weight {worst:.3g} (relative) after the flips")
        tr = it.trace_edges()
        ml = float(it.lengths.mean())
        _finite("trace_edges", tr.crossing_t, tr.end_error[np.isfinite(tr.end_error)])
        # a straight walk's end error scales with its length (seed 7177: a trace 29 mean edges long
        # through 3e-9° needles ends 4e-8 mean edges = 1.4e-9 of its own length from its head)
        rel = tr.end_error / np.maximum(ml, it.lengths)
        _check(np.nan_to_num(rel).max(initial=0.0) <= 1e-8,
               f"trace_edges: a trace ends {np.nanmax(rel, initial=0.0):.3g} of its length from its head")
        rng = np.random.default_rng([seed, 7, 4])
        u = rng.normal(size=m.nV)
        got = it.edge_form_from_input(u[m.E[:, 1]] - u[m.E[:, 0]])
        off = np.abs(got - (u[it.E[:, 1]] - u[it.E[:, 0]])).max(initial=0.0)
        _check(off <= 1e-9, f"edge_form_from_input: d0 u off by {off:.3g}")
        f = rng.integers(m.nF, size=64)
        b = rng.dirichlet([1, 1, 1], size=64)
        loc = it.locate(f, b)
        _finite("locate", loc.bary, loc.rotation)
        back = it.locate_on_input(loc.face, loc.bary)
        o = m.V[m.F[f, 0]][:, None]                 # positions relative to the face (no cancellation
        P0 = np.einsum("nk,nkd->nd", b, m.V[m.F[f]] - o)            # when |V| ≫ the edge lengths)
        P1 = np.einsum("nk,nkd->nd", back.bary, m.V[m.F[back.face]] - o)
        diam = m.edge_lengths[m.he_edge.reshape(-1, 3)[f]].max(axis=1)    # relative to the face size, as the
        err = (np.linalg.norm(P0 - P1, axis=1) / np.maximum(m.mean_edge_length, diam)).max()   # traces
        _check(loc.ok.all() and back.ok.all() and err <= 1e-8, f"locate: round trip off by {err:.3g} face sizes "
                                                               f"(ok {loc.ok.all()}, {back.ok.all()})")
        z = rng.normal(size=m.nV) + 1j * rng.normal(size=m.nV)
        zz = it.vertex_vectors_from_input(it.vertex_vectors_to_input(z))
        _check(np.abs(zz - z).max() <= 1e-12 * np.abs(z).max(), "vertex vectors: the round trip is not exact")
    out.append(("intrinsic_delaunay", intrinsic))

    def intrinsic_refined():
        # boundary refinement: every boundary edge's opposite angle ≤ 90° unless the cap stopped it
        # (then a TorsionWarning); the same surface; inserted vertices on input boundary edges;
        # traces, d0 u and the point round trip as on the unrefined triangulation
        from torsion.intrinsic.transfer import vertex_values_from_input
        it = torsion.intrinsic_delaunay(m, refine_boundary=True)
        _finite("intrinsic_delaunay(refine_boundary)", it.lengths, it.signposts, it.angle_sums, it.inserted_t)
        im = it.mesh
        _check(im.nV == m.nV + it.n_inserted, "refine_boundary: vertex count")
        A = torsion.dec.dual_quantities(im, "circumcentric").A_star
        b = im.is_boundary_edge
        _check(it.n_encroached > 0 or A[b].min(initial=0.0) >= -1e-9 * max(1e-300, np.abs(A).max()),
               f"refine_boundary: boundary dual edge area {A[b].min(initial=0.0):.3g} with none encroached")
        a0 = torsion.intrinsic_delaunay(m).mesh.face_areas.sum()          # the (mollified) input's area
        ga = abs(im.face_areas.sum() - a0)
        _check(ga <= 1e-9 * max(1e-300, a0), f"refine_boundary: the area changed by {ga:.3g}")
        _check(bool(np.all(m.is_boundary_edge[it.inserted_edge])), "refine_boundary: a vertex off the boundary")
        ins = np.arange(m.nV, it.nV)
        _check(bool(np.all(np.abs(im.angle_sums[ins] - np.pi) <= 1e-9)), "refine_boundary: an inserted angle sum ≠ π")
        tr = it.trace_edges()
        rel = tr.end_error / np.maximum(float(it.lengths.mean()), it.lengths)
        _check(np.nan_to_num(rel).max(initial=0.0) <= 1e-8, "refine_boundary: a trace misses its head")
        rng = np.random.default_rng([seed, 7, 5])
        u = rng.normal(size=m.nV)
        ut = vertex_values_from_input(it, u)
        off = np.abs(it.edge_form_from_input(u[m.E[:, 1]] - u[m.E[:, 0]]) - (ut[it.E[:, 1]] - ut[it.E[:, 0]]))
        _check(off.max(initial=0.0) <= 1e-9, f"refine_boundary: d0 u off by {off.max(initial=0.0):.3g}")
        f = rng.integers(m.nF, size=32)
        bb = rng.dirichlet([1, 1, 1], size=32)
        loc = it.locate(f, bb)
        _finite("refine_boundary locate", loc.bary, loc.rotation)
        back = it.locate_on_input(loc.face, loc.bary)
        o = m.V[m.F[f, 0]][:, None]
        P0 = np.einsum("nk,nkd->nd", bb, m.V[m.F[f]] - o)
        P1 = np.einsum("nk,nkd->nd", back.bary, m.V[m.F[back.face]] - o)
        diam = m.edge_lengths[m.he_edge.reshape(-1, 3)[f]].max(axis=1)
        err = (np.linalg.norm(P0 - P1, axis=1) / np.maximum(m.mean_edge_length, diam)).max()
        _check(loc.ok.all() and back.ok.all() and err <= 1e-8, f"refine_boundary locate: round trip off by {err:.3g}")
    out.append(("intrinsic_delaunay_refined", intrinsic_refined))
    def param():
        # Poincaré–Hopf cones (the default's smoothest field is fuzzed above); the map is finite,
        # its seams are R^k + t and its cones and translations integer to 1e-9 by construction,
        # and "valid" says exactly whether it also has no flipped triangle
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", torsion.TorsionWarning)
            p = torsion.parametrize(m, singularities="poincare_hopf")
        _finite("parametrize", p.uv, p.log_scale, p.transitions.t)
        st = p.stats
        scale = max(1.0, float(np.abs(p.uv).max()))
        _check(st["seam_residual"] <= 1e-9 * scale, f"parametrize: seam residual {st['seam_residual']:.3g}")
        _check(st["integer_residual"] <= 1e-9 * scale, f"parametrize: integer residual {st['integer_residual']:.3g}")
        _check(st["valid"] == (st["flipped"] == 0), f"parametrize: valid={st['valid']} with {st['flipped']} flips")
    out.append(("parametrize", param))
    assert len(out) == N_CALLS
    return out


def _classify(exc) -> tuple[str, str]:
    import torsion
    if isinstance(exc, Violation):
        return "violation", str(exc)
    if isinstance(exc, NonFinite):
        return "nonfinite", str(exc)
    if isinstance(exc, torsion.TorsionError):
        msg = str(exc)
        if not msg.strip() or "\n" in msg.strip():
            return "generic", f"{type(exc).__name__} without a one-line message: {msg!r}"[:300]
        kind = getattr(exc, "kind", None) or type(exc).__name__
        return "refused", f"[{kind}] {msg}"[:300]
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno}" if tb else ""
    first = (str(exc).strip().splitlines() or [""])[0]
    return "generic", f"{type(exc).__name__}: {first}{where}"[:300]


def run_case(seed: int, report=None, skip: int = 0):
    """Run every call on seed ``seed`` here; ``report(event)`` gets ("mesh", outcome, msg, recipe)
    then one ("call", name, outcome, msg) per call, each preceded by ("start", name).  ``skip``:
    leave out the first calls (a re-run after a call crashed the process)."""
    import torsion
    report = report or (lambda ev: None)
    report(("start", "Mesh"))
    try:
        V, F, recipe = make_case(seed)
    except Exception as exc:  # noqa: BLE001  (a harness fault, shown as such)
        report(("mesh", "generic", f"the fuzz generator failed: {_classify(exc)[1]}", f"seed {seed}"))
        return
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = torsion.Mesh(V, F, repair=bool(seed % 5 == 0))
        _finite("Mesh", m.face_areas, m.corner_angles, m.edge_lengths)
        mesh_out = ("ok", "")
    except Exception as exc:  # noqa: BLE001
        mesh_out = _classify(exc)
    report(("mesh", *mesh_out, recipe))
    if mesh_out[0] != "ok":
        return
    for i, (name, thunk) in enumerate(calls(m, seed)):
        if i < skip:
            continue
        report(("start", name))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                with np.errstate(all="ignore"):
                    thunk()
            res = ("ok", "")
        except Exception as exc:  # noqa: BLE001
            res = _classify(exc)
        report(("call", name, *res))


# --------------------------------------------------------------------------------------------
# child processes
# --------------------------------------------------------------------------------------------

def _child(conn):
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        seed, skip = msg
        run_case(seed, conn.send, skip=skip)
        conn.send(("end",))


class _Worker:
    def __init__(self, ctx):
        self.ctx = ctx
        self.start()

    def start(self):
        a, b = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_child, args=(b,), daemon=True)
        self.proc.start()
        b.close()
        self.conn = a
        self.seed = None

    def kill(self):
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5)
        self.conn.close()


def fuzz(seeds, workers: int = 2, timeout: float = 60.0, progress: bool = False):
    """Run ``seeds`` in ``workers`` child processes; returns a list of per-seed records
    ``{"seed", "recipe", "mesh", "outcome", "calls": {name: (outcome, msg)}}``."""
    ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
    try:
        ctx.set_forkserver_preload(["torsion"])
    except (AttributeError, ValueError):
        pass
    todo = [(s, 0) for s in seeds][::-1]
    pool = [_Worker(ctx) for _ in range(max(1, min(workers, len(todo))))]
    recs, deadline, current_call = {}, {}, {}
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(todo), desc="fuzz", dynamic_ncols=True)

    def feed(w):
        if todo:
            s, skip = todo.pop()
            w.seed = s
            if s not in recs:
                recs[s] = {"seed": s, "recipe": "", "mesh": None, "calls": {}}
            deadline[w] = time.monotonic() + timeout
            current_call[w] = "Mesh"
            w.conn.send((s, skip))
        else:
            w.seed = None

    def resume_after_failure(w):
        """The child died or hung in a call: run the calls after it in a new child."""
        r = recs[w.seed]
        if r["mesh"] and r["mesh"][0] == "ok" and len(r["calls"]) < N_CALLS:
            todo.append((w.seed, len(r["calls"])))

    def finish(w, outcome=None, msg=""):
        r = recs[w.seed]
        if outcome is not None:              # the child died or hung during current_call[w]
            name = current_call[w]
            if name == "Mesh":
                r["mesh"] = (outcome, msg)
            else:
                r["calls"][name] = (outcome, msg)
                resume_after_failure(w)
                if todo and todo[-1][0] == w.seed:
                    return                   # not finished: the rest of its calls come next
        outs = [r["mesh"][0] if r["mesh"] else "crash"] + [o for o, _ in r["calls"].values()]
        r["outcome"] = max(outs, key=RANK.get)
        if bar:
            bar.update(1)

    for w in pool:
        feed(w)
    while any(w.seed is not None for w in pool):
        live = [w for w in pool if w.seed is not None]
        ready = wait([w.conn for w in live] + [w.proc.sentinel for w in live], timeout=0.5)
        now = time.monotonic()
        for w in live:
            died = False
            while w.conn in ready or w.conn.poll(0):
                ready = [x for x in ready if x is not w.conn]
                try:
                    ev = w.conn.recv()
                except (EOFError, OSError):
                    died = True
                    break
                r = recs[w.seed]
                if ev[0] == "start":
                    current_call[w] = ev[1]
                elif ev[0] == "mesh":
                    r["mesh"] = (ev[1], ev[2])
                    r["recipe"] = ev[3]
                elif ev[0] == "call":
                    r["calls"][ev[1]] = (ev[2], ev[3])
                elif ev[0] == "end":
                    finish(w)
                    deadline[w] = now + timeout
                    feed(w)
                    break
            if w.seed is None:
                continue
            if died or (not w.proc.is_alive() and not w.conn.poll(0)):
                w.proc.join(1)
                code = w.proc.exitcode
                finish(w, "crash", f"process died (exit {code}) during {current_call[w]}")
                w.kill()
                w.start()
                feed(w)
            elif now > deadline[w]:
                finish(w, "hang", f"no answer in {timeout:g} s during {current_call[w]}")
                w.kill()
                w.start()
                feed(w)
    for w in pool:
        try:
            w.conn.send(None)
        except (OSError, BrokenPipeError):
            pass
        w.proc.join(2)
        w.kill()
    if bar:
        bar.close()
    return [recs[s] for s in sorted(recs)]


def summarise(records) -> dict:
    """Counts by outcome (per mesh), accepted meshes, per-call counts and the failures."""
    by = Counter(r["outcome"] for r in records)
    accepted = sum(1 for r in records if r["mesh"] and r["mesh"][0] == "ok")
    per_call: dict = {}
    fails = []
    for r in records:
        for name, (o, msg) in r["calls"].items():
            per_call.setdefault(name, Counter())[o] += 1
            if RANK[o] >= RANK["violation"]:
                fails.append((r["seed"], name, o, msg, r["recipe"]))
        if r["mesh"] and RANK.get(r["mesh"][0], 0) >= RANK["violation"]:
            fails.append((r["seed"], "Mesh", r["mesh"][0], r["mesh"][1], r["recipe"]))
    sig: dict = {}
    for seed, name, o, msg, recipe in fails:
        key = (name, o, _signature(msg))
        sig.setdefault(key, [0, seed, recipe])[0] += 1
    refused_kinds = Counter(r["mesh"][1].split("]")[0].lstrip("[") for r in records
                            if r["mesh"] and r["mesh"][0] == "refused")
    call_refusals = Counter((name, _signature(msg)) for r in records for name, (o, msg) in r["calls"].items()
                            if o == "refused")
    return {"n": len(records), "accepted": accepted, "by_outcome": {o: by.get(o, 0) for o in OUTCOMES},
            "per_call": {k: dict(v) for k, v in sorted(per_call.items())}, "failures": fails,
            "signatures": sorted(((c, k, s0, r0) for k, (c, s0, r0) in sig.items()), key=lambda t: -t[0]),
            "mesh_refusals": dict(refused_kinds.most_common()),
            "call_refusals": call_refusals.most_common(12)}


def _signature(msg: str) -> str:
    """A failure message with its numbers and element names taken out (to group failures)."""
    import re
    msg = re.sub(r"\(\{.*\}\)", "", msg)
    return re.sub(r"[-+]?\d[\d.eE+-]*", "#", msg)[:120]


def print_report(summary, file=sys.stdout, max_failures: int = 40):
    s = summary
    print(f"fuzz: {s['n']} meshes, {s['accepted']} accepted ({100 * s['accepted'] / max(1, s['n']):.1f}%)", file=file)
    print("  outcome (worst call per mesh): " + ", ".join(f"{o} {c}" for o, c in s["by_outcome"].items()), file=file)
    w = max([len(k) for k in s["per_call"]] + [4])
    print(f"  {'call':{w}s} " + " ".join(f"{o:>9s}" for o in OUTCOMES), file=file)
    for k, c in s["per_call"].items():
        print(f"  {k:{w}s} " + " ".join(f"{c.get(o, 0):9d}" for o in OUTCOMES), file=file)
    if s["mesh_refusals"]:
        print("  meshes refused, by kind: " + ", ".join(f"{k} {c}" for k, c in s["mesh_refusals"].items()),
              file=file)
    if s["call_refusals"]:
        print("  calls refused (accepted meshes), most common:", file=file)
        for (name, msg), c in s["call_refusals"]:
            print(f"    {c:6d}  {name}: {msg}", file=file)
    if s["signatures"]:
        print(f"  failures by kind ({len(s['failures'])} in all; reproduce with python -m tests.fuzz --seed SEED):",
              file=file)
        for c, (name, o, msg), seed, recipe in s["signatures"][:max_failures]:
            print(f"    {c:6d}  {o:9s} {name}: {msg}   e.g. seed {seed} [{recipe}]", file=file)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="number of seeds")
    ap.add_argument("--start", type=int, default=0, help="first seed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per mesh")
    ap.add_argument("--seed", type=int, default=None, help="run one seed in this process and print every call")
    ap.add_argument("--max-failures", type=int, default=40, help="failure kinds to print")
    ap.add_argument("--json", default=None, help="also write every record to this JSON file")
    a = ap.parse_args(argv)
    if a.seed is not None:
        V, F, recipe = make_case(a.seed)
        print(f"seed {a.seed}: {recipe}: V {V.shape}, F {F.shape}")
        run_case(a.seed, lambda ev: print("  ", *ev[1:]) if ev[0] != "start" else None)
        return 0
    t0 = time.time()
    recs = fuzz(range(a.start, a.start + a.n), workers=a.workers, timeout=a.timeout, progress=True)
    summary = summarise(recs)
    print_report(summary, max_failures=a.max_failures)
    if a.json:
        import json
        with open(a.json, "w") as fh:
            json.dump(recs, fh)
    print(f"  {time.time() - t0:.0f} s, load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    # run under the module's own name, so that child processes find _child by it
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from tests import fuzz as _fuzz
    sys.exit(_fuzz.main())
