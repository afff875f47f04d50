"""Accuracy of the log maps and geodesic distances against exact geodesics (issues 13 and 18).

For every mesh and a few source vertices this compares, per vertex, against an exact reference:

* **ours on the input** (``intrinsic=False``): ``VectorHeatSolver(mesh).log_map(s, strategy=…)``
  for ``vector_heat``, ``affine_local``, ``hybrid`` and the heat-method ``geodesic_distance``;
* **ours on the intrinsic Delaunay triangulation** (iDT, issue 18): the same four queries on
  ``VectorHeatSolver(T.mesh)``, ``T = torsion.intrinsic.triangulation_of(mesh)``, the log map
  rotated into the input's tangent coordinates at the source (uv · e^{iψ_s},
  ``T.vertex_rotation``); heat time t = t_coef × the mean *iDT* edge length² (geometry-central's
  convention on a ``SignpostIntrinsicTriangulation``);
  the default strategy ``spread_blend`` (:mod:`torsion.heat.spread_blend`: the affine and
  heat-method distances blended by the spread of the affine developments, the polar angle
  carried outward along the distance's characteristics) is a row of each;
* **potpourri3d's defaults**: ``MeshVectorHeatSolver(V, F)`` (``use_intrinsic_delaunay=True``)
  ``compute_log_map(s, "VectorHeat")`` and ``(s, "AffineLocal")``, and
  ``MeshHeatMethodDistanceSolver(V, F)`` (``use_robust=True``: intrinsic mollification 1e-5,
  tufted cover, intrinsic Delaunay flips) — and its non-intrinsic settings
  (``use_intrinsic_delaunay=False``, ``use_robust=False``);

with exact references:

* **spheres** (jittered icospheres, unit radius, levels 3–6: 1k–80k faces, ``--jitter``): the
  exact smooth geodesic distance arccos⟨x, s⟩ and the exact initial direction of the great
  circle s → x, expressed in each method's source frame (vertices beyond 0.9π, near the
  antipodal cut point, are left out of the angle statistics);
* **real meshes** (``../shared/meshes``, all but ogre, which is not a manifold): the exact
  *polyhedral* geodesic distance (MMP, the ``pygeodesic`` package, one propagation per source)
  and, for ``--paths`` sampled targets, the exact polyhedral direction of the shortest path at
  the source, converted into the rescaled polar angle of the input's tangent space at the
  source (the vertex frames of :mod:`torsion.laplacian`, which potpourri3d shares).
  ``--ref-cache DIR`` keeps these references between runs (they depend on the mesh only).

Errors: relative distance error |d − d*| / d* (the source excluded), the absolute one in units of
the input's mean edge length, and the angle error (degrees); the table prints medians, 95th
percentiles and maxima over all vertices of all sources, and the time of set-up + first query
(one run, one thread; context only — speed is bench_logmap_default.py's job).  After the table,
a verdict per mesh: does each of our iDT rows reach the best of potpourri3d's three defaults (distance median and p95: the
minimum of each over VectorHeat iDT, AffineLocal iDT and the robust heat method; angle median
and p95: the minimum over the two log maps)?

With ``--boot N`` (default 2000) every ratio of the default and of our other iDT rows to the best
peer gets its paired two-stage bootstrap 90 % interval (benchmarks/paired_bootstrap.py: the
sources, then the paths — for distances the vertices — within each source, resampled with
replacement, the same draws for every method), printed in a last table with what it decides
(docs/heat.md "How precise the angle verdict is"); ``--save-errors DIR`` keeps the per-path
angle errors.

``--heldout`` scores, instead, surfaces that played no part in choosing the default's thresholds
(:func:`heldout_jobs`: generated surfaces, components of the repaired ogre, anisotropically
scaled shared meshes, jittered spheres with new seeds; docs/heat.md "Held-out validation").

Usage: ``python benchmarks/bench_logmap_accuracy.py [--levels 3,4,5,6] [--jitter 0.25]
[--meshes spot.obj,...] [--heldout] [--sources 2] [--paths 40] [--ref-cache DIR] [--json out.json]
[--boot 2000] [--save-errors DIR]`` after
``pip install -e ".[bench]"`` (potpourri3d, pygeodesic).  OPENBLAS_NUM_THREADS is set to 1.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))      # paired_bootstrap, mmp_paths: siblings
import mmp_paths  # noqa: E402
SHARED = REPO.parent / "shared" / "meshes"
#: every shared mesh but ogre (44 components, non-manifold vertices: no MMP reference, no log map);
#: the largest last
DEFAULT_MESHES = ["chassis-upright.off", "spot.obj", "lilium.obj", "fertility.off", "eight.off", "airplane.obj",
                  "camelhead.off", "bumpy-cube.obj", "mountain.obj"]
STRATEGIES = ("vector_heat", "affine_local", "hybrid", "spread_blend")
PP3D_DEFAULTS = ("pp3d VectorHeat (iDT, default)", "pp3d AffineLocal (iDT, default)",
                 "pp3d HeatMethod (robust, default)")
PP3D_LOGMAPS = PP3D_DEFAULTS[:2]
#: the default strategy on the intrinsic Delaunay triangulation: the row of the verdict
DEFAULT_ROW = "ours spread_blend (iDT)"


# ------------------------------------------------------------------------------ held-out meshes
def _scaled(name, factors):
    """A shared mesh scaled by ``factors`` along x, y, z (an anisotropic scaling: another metric)."""
    def make():
        import torsion
        m = torsion.load_mesh(SHARED / name)
        return torsion.Mesh(m.V * np.asarray(factors, float), m.F)
    return make


def _ogre_component(rank):
    """The ``rank``-th largest connected component (by faces) of the repaired ogre.obj."""
    def make():
        import torsion
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = torsion.load_mesh(SHARED / "ogre.obj", repair=True)
        i = int(np.argsort(-np.bincount(m.face_components), kind="stable")[rank])
        faces = np.flatnonzero(m.face_components == i)       # the embedded component (the repaired
        vertices = np.unique(m.F[faces])                     # mesh is mollified, metric-first)
        new = np.full(m.nV, -1, np.int64)
        new[vertices] = np.arange(len(vertices))
        return torsion.Mesh(m.V[vertices], new[m.F[faces]])
    return make


def heldout_jobs():
    """(label, make mesh, analytic sphere reference?) of the held-out set: surfaces that played no
    part in choosing the default's thresholds ς₀, ς_a, ς_b (chosen on the 13 meshes of the
    default run).  Generated surfaces of :mod:`torsion.meshgen` (a regular torus grid, genus 2, a
    jittered ellipsoid, a jittered peanut), the four largest components of the repaired
    ogre.obj, two shared meshes under an anisotropic scaling (another metric on the same
    connectivity), and jittered spheres with other seeds; references: MMP, the spheres
    arccos⟨x, s⟩."""
    import torsion
    from torsion import meshgen

    def gen(f, *a, **kw):
        return lambda: torsion.Mesh(*f(*a, **kw))
    return [
        ("torus 96×48", gen(meshgen.torus, 96, 48), False),
        ("genus-2", gen(meshgen.genus2), False),
        ("ellipsoid 1.6:1:0.5 L5 (jitter 0.25)", gen(meshgen.ellipsoid, 5, 1.6, 1.0, 0.5, jitter=0.25, seed=11), False),
        ("peanut L5 (jitter 0.2)", gen(meshgen.surface_of_revolution, 5, jitter=0.2, seed=5), False),
        ("ogre repaired, component 1", _ogre_component(0), False),
        ("ogre repaired, component 2", _ogre_component(1), False),
        ("ogre repaired, component 3", _ogre_component(2), False),
        ("ogre repaired, component 5", _ogre_component(4), False),
        ("spot.obj, x × 3", _scaled("spot.obj", (3.0, 1.0, 1.0)), False),
        ("fertility.off, z × 2.5", _scaled("fertility.off", (1.0, 1.0, 2.5)), False),
        ("sphere L4 seed 101", gen(meshgen.jittered_icosphere, 4, jitter=0.25, seed=101), True),
        ("sphere L4 seed 202", gen(meshgen.jittered_icosphere, 4, jitter=0.25, seed=202), True),
        ("sphere L5 seed 303", gen(meshgen.jittered_icosphere, 5, jitter=0.25, seed=303), True),
    ]


def as_complex(uv) -> np.ndarray:
    uv = np.asarray(uv)
    return uv[:, 0] + 1j * uv[:, 1] if uv.ndim == 2 else uv.astype(complex)


def to_input_frame(T, s: int, uv) -> np.ndarray:
    """Log-map coordinates of source ``s`` computed on ``T.mesh`` in the input mesh's tangent
    coordinates at s: uv · e^{iψ_s} (``T.vertex_rotation``)."""
    return as_complex(uv) * np.exp(1j * T.vertex_rotation[s])


def pick_sources(mesh, k, seed=0, more=0):
    """The interior vertex nearest the centroid, then random interior vertices; ``more``: that
    many further random interior vertices (seed + 100) not among the first k (the precise
    protocol's second stage: the first k, and every draw made for them, stay as they were)."""
    interior = np.flatnonzero(~mesh.is_boundary_vertex)
    s0 = int(interior[np.argmin(np.linalg.norm(mesh.V[interior] - mesh.V.mean(0), axis=1))])
    rng = np.random.default_rng(seed)
    rest = [int(v) for v in rng.choice(interior, size=min(k - 1, len(interior) - 1), replace=False) if v != s0]
    first = [s0] + rest[: k - 1]
    if more <= 0:
        return first
    left = np.setdiff1d(interior, first)
    extra = np.random.default_rng(seed + 100).choice(left, size=min(more, len(left)), replace=False)
    return first + [int(v) for v in extra]


def _pp3d_x_angle(mesh, bx, bn, s):
    """Polar angle (our rescaled tangent coordinates of s) of potpourri3d's basis X at s."""
    import torsion
    th_ij, th_ji = torsion.laplacian.vertex_edge_angles(mesh)
    at_i, at_j = np.flatnonzero(mesh.E[:, 0] == s), np.flatnonzero(mesh.E[:, 1] == s)
    nbr = np.concatenate([mesh.E[at_i, 1], mesh.E[at_j, 0]])
    ang = np.concatenate([th_ij[at_i], th_ji[at_j]])
    d = mesh.V[nbr] - mesh.V[s]
    d -= np.outer(d @ bn[s], bn[s])
    cos = (d @ bx[s]) / np.linalg.norm(d, axis=1)
    k = int(np.argmax(cos))
    return ang[k] if cos[k] > 0.999 else np.nan


def _polyhedral_angle(mesh, s, P1):
    """Rescaled polar angle at s of the direction s → P1 (P1 on the star of s: the first point of
    an exact shortest path), measured inside the face of s's star that contains it."""
    import torsion
    F = mesh.F
    rows, cols = np.nonzero(F == s)
    a = mesh.V[F[rows, (cols + 1) % 3]] - mesh.V[s]
    b = mesh.V[F[rows, (cols + 2) % 3]] - mesh.V[s]
    d = P1 - mesh.V[s]

    def ang(x, y):
        return np.arctan2(np.linalg.norm(np.cross(x, y), axis=-1), (x * y).sum(-1))

    corner = mesh.corner_angles[rows, cols]
    ta, tb = ang(a, d[None]), ang(d[None], b)
    k = int(np.argmin(np.abs(ta + tb - corner)))
    if abs(ta[k] + tb[k] - corner[k]) > 1e-6:
        return np.nan
    psi = torsion.laplacian.vertex_corner_angles(mesh)[rows[k], cols[k]]
    scale = 2.0 * np.pi / mesh.angle_sums[s]
    return psi + scale * ta[k]


def _wrap(x):
    return np.angle(np.exp(1j * x))


# ------------------------------------------------------------------------------ exact references
def reference(mesh, label: str, sphere: bool, s: int, n_paths: int, rng, cache: Path | None):
    """(distance (nV,), targets, exact polar angle at s of each target (input coordinates))."""
    import torsion
    X, Y, Nv = torsion.laplacian.vertex_tangent_basis(mesh)
    V = mesh.V
    if sphere:
        U = V / np.linalg.norm(V, axis=1)[:, None]
        dist = np.arccos(np.clip(U @ U[s], -1.0, 1.0))
        dist[s] = 0.0                                   # arccos of a rounded 1 is 1.5e-8, not 0
        targets = np.flatnonzero((dist > 0) & (dist < 0.9 * np.pi))
        tt = U - (U @ U[s])[:, None] * U[s]
        tt = tt - (tt @ Nv[s])[:, None] * Nv[s]
        return dist, targets, np.arctan2(tt @ Y[s], tt @ X[s])[targets]
    f = None if cache is None else cache / f"{label}-s{s}-p{n_paths}.npz"

    def draw(dist):      # the targets; drawn (rng advanced) whether cached or not, so that the
        cand = np.flatnonzero(np.isfinite(dist) & (dist > 3 * mesh.mean_edge_length))   # next
        return rng.choice(cand, size=min(n_paths, len(cand)), replace=False) if n_paths else np.array([], int)
    if f is not None and f.exists():          # source's targets do not depend on the cache's state
        z = np.load(f)
        draw(z["dist"])
        return z["dist"], z["targets"], z["angle"]
    angle = None
    if mmp_paths.available():                 # one propagation per source, every path traced back
        dist, _, _ = mmp_paths.source_paths(V, mesh.F, s, [])
        targets = draw(dist)
        _, first, _ = mmp_paths.source_paths(V, mesh.F, s, targets)
        angle = np.array([_polyhedral_angle(mesh, s, p) if np.isfinite(p).all() else np.nan for p in first])
    else:                                     # pygeodesic: one propagation per path
        import pygeodesic.geodesic as pg
        geo = pg.PyGeodesicAlgorithmExact(V, mesh.F)
        dist, _ = geo.geodesicDistances(np.array([s]), None)
        targets = draw(dist)
        angle = np.full(len(targets), np.nan)
        for k, tgt in enumerate(targets):
            _, path = geo.geodesicDistance(int(tgt), int(s))
            path = np.asarray(path)
            if np.linalg.norm(path[0] - V[s]) < np.linalg.norm(path[-1] - V[s]):
                path = path[::-1]
            if len(path) >= 2:
                angle[k] = _polyhedral_angle(mesh, s, path[-2])
    if f is not None:
        f.parent.mkdir(parents=True, exist_ok=True)
        np.savez(f, dist=dist, targets=targets, angle=angle)
    return dist, targets, angle


# ------------------------------------------------------------------------------ the rows
class Row:
    """One method: ``setup(mesh)`` → state (timed), ``query(state, s)`` → complex log map in the
    input's coordinates at s, or a real distance (``angle=False``); ``group`` for the table."""

    def __init__(self, name, group, setup, query, angle=True):
        self.name, self.group, self.setup, self.query, self.angle = name, group, setup, query, angle


def _ours_input(strategy):
    from torsion.heat import VectorHeatSolver

    def query(S, s):
        if strategy == "geodesic_distance":
            return S.geodesic_distance(s, unreachable="nan")
        return as_complex(S.log_map(s, strategy=strategy, unreachable="nan"))
    return Row(f"ours {strategy} (input)", "ours, intrinsic=False", lambda m: VectorHeatSolver(m, intrinsic=False), query,
               angle=strategy != "geodesic_distance")


def _idt_setup(mesh):
    import torsion
    from torsion.heat import VectorHeatSolver
    T = torsion.intrinsic.IntrinsicTriangulation(mesh)
    return T, VectorHeatSolver(T.mesh, intrinsic=False)


def _ours_idt(strategy):
    def query(state, s):
        T, S = state
        if strategy == "geodesic_distance":
            return S.geodesic_distance(s, unreachable="nan")
        return to_input_frame(T, s, S.log_map(s, strategy=strategy, unreachable="nan"))
    return Row(f"ours {strategy} (iDT)", "ours, iDT", _idt_setup, query, angle=strategy != "geodesic_distance")


def make_rows():
    import potpourri3d as pp3d
    rows = [_ours_input(k) for k in STRATEGIES + ("geodesic_distance",)]
    rows += [_ours_idt(k) for k in STRATEGIES + ("geodesic_distance",)]
    rows += [
        Row(PP3D_DEFAULTS[0], "potpourri3d defaults", lambda m: pp3d.MeshVectorHeatSolver(m.V, m.F),
            lambda P, s: as_complex(P.compute_log_map(s, strategy="VectorHeat"))),
        Row(PP3D_DEFAULTS[1], "potpourri3d defaults", lambda m: pp3d.MeshVectorHeatSolver(m.V, m.F),
            lambda P, s: as_complex(P.compute_log_map(s, strategy="AffineLocal"))),
        Row(PP3D_DEFAULTS[2], "potpourri3d defaults", lambda m: pp3d.MeshHeatMethodDistanceSolver(m.V, m.F),
            lambda P, s: P.compute_distance(s), angle=False),
        Row("pp3d VectorHeat (no iDT)", "potpourri3d, non-intrinsic",
            lambda m: pp3d.MeshVectorHeatSolver(m.V, m.F, use_intrinsic_delaunay=False),
            lambda P, s: as_complex(P.compute_log_map(s, strategy="VectorHeat"))),
        Row("pp3d AffineLocal (no iDT)", "potpourri3d, non-intrinsic",
            lambda m: pp3d.MeshVectorHeatSolver(m.V, m.F, use_intrinsic_delaunay=False),
            lambda P, s: as_complex(P.compute_log_map(s, strategy="AffineLocal"))),
        Row("pp3d HeatMethod (no robust)", "potpourri3d, non-intrinsic",
            lambda m: pp3d.MeshHeatMethodDistanceSolver(m.V, m.F, use_robust=False),
            lambda P, s: P.compute_distance(s), angle=False),
    ]
    return rows


# ------------------------------------------------------------------------------ one mesh
def run_mesh(mesh, label, sphere: bool, n_sources: int, n_paths: int, seed: int = 0, ref_cache=None,
             only=None, n_boot: int = 2000, save_errors: Path | None = None, more_sources: int = 0):
    import potpourri3d as pp3d
    from threadpoolctl import threadpool_limits

    rows = [r for r in make_rows() if only is None or r.name in only or r.name in PP3D_DEFAULTS or r.name == DEFAULT_ROW]
    srcs = pick_sources(mesh, n_sources, seed, more_sources)
    rng = np.random.default_rng(seed + 1)
    refs = [reference(mesh, label, sphere, s, n_paths, rng, ref_cache) for s in srcs]
    bx, _, bn = pp3d.MeshVectorHeatSolver(mesh.V, mesh.F, use_intrinsic_delaunay=False).get_tangent_frames()
    stats = {r.name: {"dist": [], "abs": [], "ang": [], "time": np.nan} for r in rows}
    h = mesh.mean_edge_length
    with threadpool_limits(1):
        for r in rows:
            st = stats[r.name]
            t0 = time.perf_counter()
            state = r.setup(mesh)
            for q, (s, (dist, targets, exact_ang)) in enumerate(zip(srcs, refs)):
                out = r.query(state, s)
                if q == 0:
                    st["time"] = time.perf_counter() - t0
                out = np.asarray(out)
                d = np.abs(out)
                ok = np.isfinite(dist) & (dist > 0)
                rel = np.abs(d[ok] - dist[ok]) / dist[ok]
                st["dist"].append(np.where(np.isfinite(rel), rel, np.inf))
                ab = np.abs(d[ok] - dist[ok]) / h
                st["abs"].append(np.where(np.isfinite(ab), ab, np.inf))
                if r.angle:
                    a = np.angle(out[targets])
                    if r.name.startswith("pp3d"):
                        a = a + _pp3d_x_angle(mesh, bx, bn, s)
                    e = np.degrees(np.abs(_wrap(a - exact_ang)))
                    st["ang"].append(np.where(np.isfinite(e), e, 180.0)[np.isfinite(exact_ang)])
    cis = ratio_cells(stats, rows, n_boot, seed)
    if save_errors is not None:
        save_errors.mkdir(parents=True, exist_ok=True)
        np.savez(save_errors / f"{label}.npz", sources=np.array(srcs),
                 **{f"{r.name} | source {q}": a for r in rows for q, a in enumerate(stats[r.name]["ang"])})
    out_rows = []
    for r in rows:
        st = stats[r.name]
        dd = np.concatenate(st["dist"])
        aa = np.concatenate(st["ang"]) if st["ang"] else np.array([])
        out_rows.append(dict(mesh=label, faces=int(mesh.nF), reference="sphere" if sphere else "polyhedral (MMP)",
                             method=r.name, group=r.group, sources=len(srcs), dist_median=float(np.median(dd)),
                             dist_p95=float(np.percentile(dd, 95)), dist_max=float(dd.max()),
                             abs_median=float(np.median(np.concatenate(st["abs"]))),
                             ang_median=float(np.median(aa)) if aa.size else float("nan"),
                             ang_p95=float(np.percentile(aa, 95)) if aa.size else float("nan"),
                             ang_n=int(aa.size), time=float(st["time"]), **cis.get(r.name, {})))
    return out_rows


def ratio_cells(stats, rows, n_boot: int, seed: int = 0) -> dict:
    """Per iDT row of ours, the paired two-stage bootstrap 90 % intervals (benchmarks/
    paired_bootstrap.py: sources, then samples within each source, resampled with replacement,
    the same draws for ours and every peer) of the verdict's four ratios: angle median and p95
    over the exact paths against min(VectorHeat, AffineLocal), distance median and p95 over all
    vertices against min of potpourri3d's three defaults:
    ``{name: {"ang_median_ratio": …, "ang_median_ci": [lo, hi], …, "dist_p95_ci": …}}``.
    Sources without samples (every exact angle failed) are left out of every method alike; a
    failed distance (inf) counts as an error of 1e300 (it can only raise a percentile)."""
    from paired_bootstrap import ratio_intervals
    if n_boot <= 0 or any(n not in stats for n in PP3D_DEFAULTS):
        return {}
    out = {}
    for kind, peers_of in (("ang", PP3D_LOGMAPS), ("dist", PP3D_DEFAULTS)):
        keep = [q for q, a in enumerate(stats[peers_of[0]][kind]) if a.size]

        def errors(name):
            return [np.minimum(stats[name][kind][q], 1e300) for q in keep]
        peers = [errors(n) for n in peers_of]
        for r in rows:
            if r.group != "ours, iDT" or (kind == "ang" and not r.angle) or not keep:
                continue
            ci = ratio_intervals(errors(r.name), peers, n_boot=n_boot, seed=seed)
            cell = out.setdefault(r.name, {"n_boot": n_boot})
            cell.update({f"{kind}_{k}_ratio": v[0] for k, v in ci.items()})
            cell.update({f"{kind}_{k}_ci": [v[1], v[2]] for k, v in ci.items()})
            cell[f"{kind}_sources"] = len(keep)
    return out


# ------------------------------------------------------------------------------ verdict
def best_pp3d(rows, mesh):
    """Per statistic, the best of potpourri3d's three defaults on ``mesh`` (angles: two log maps)."""
    pp = [r for r in rows if r["mesh"] == mesh and r["method"] in PP3D_DEFAULTS]
    lm = [r for r in pp if r["method"] in PP3D_LOGMAPS]
    return {"dist_median": min(r["dist_median"] for r in pp), "dist_p95": min(r["dist_p95"] for r in pp),
            "ang_median": min(r["ang_median"] for r in lm), "ang_p95": min(r["ang_p95"] for r in lm)}


VERDICT_STATS = ("dist_median", "dist_p95", "ang_median", "ang_p95")


def verdict(rows):
    """{method: {mesh: {stat: ours / best pp3d default}}} for our iDT rows."""
    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    out = {}
    for r in rows:
        if r["group"] != "ours, iDT":
            continue
        b = best_pp3d(rows, r["mesh"])
        out.setdefault(r["method"], {})[r["mesh"]] = {k: (r[k] / b[k] if b[k] > 0 else np.inf) for k in VERDICT_STATS}
    return out, meshes


def _fmt_pct(x):
    return "–" if not np.isfinite(x) else f"{100 * x:.3g}%"


def _fmt_deg(x):
    return "–" if not np.isfinite(x) else f"{x:.3g}°"


def print_table(rows, file=sys.stdout):
    la = os.getloadavg()
    print(f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}; OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS')}, threadpoolctl 1 thread", file=file)
    print("| mesh | faces | method | dist. err. median | p95 | max | median abs. err. / edge | "
          "angle err. median | p95 | set-up + 1st query (s) |", file=file)
    print("|---|---|---|---|---|---|---|---|---|---|", file=file)
    for r in rows:
        tm = "–" if not np.isfinite(r["time"]) else f"{r['time']:.3f}"
        print(f"| {r['mesh']} | {r['faces']:,} | {r['method']} | {_fmt_pct(r['dist_median'])} | "
              f"{_fmt_pct(r['dist_p95'])} | {_fmt_pct(r['dist_max'])} | {r['abs_median']:.3g} | "
              f"{_fmt_deg(r['ang_median'])} | {_fmt_deg(r['ang_p95'])} | {tm} |", file=file)
    v, meshes = verdict(rows)
    print("\nVerdict: ours / best of potpourri3d's defaults per mesh (distance median, p95; angle median, "
          "p95); ≤ 1 everywhere = at least as accurate (W = wins on all four, count of meshes)", file=file)
    print("| method | " + " | ".join(meshes) + " | W |", file=file)
    print("|---|" + "---|" * (len(meshes) + 1), file=file)
    for name, per in v.items():
        cells, wins = [], 0
        for m in meshes:
            x = per.get(m)
            if x is None:
                cells.append("")
                continue
            ok = all(x[k] <= 1.0 for k in VERDICT_STATS if np.isfinite(x[k]))
            wins += ok
            cells.append(("**" if ok else "") + " ".join(f"{x[k]:.2f}" for k in VERDICT_STATS) + ("**" if ok else ""))
        print(f"| {name} | " + " | ".join(cells) + f" | {wins}/{len(meshes)} |", file=file)


def print_docs_table(rows, file=sys.stdout):
    """The docs/heat.md table: per mesh the best of potpourri3d's defaults per column (which one),
    the hybrid and the default on the iDT, the default on the input, and the default's ratios."""
    short = dict(zip(PP3D_DEFAULTS, ("VH", "AL", "HM")))
    print("\n| mesh | faces | potpourri3d default, best per column: distance median / p95 | angle median / p95 | "
          "ours hybrid (iDT) | angle | **default** spread_blend (iDT) | angle | default on the input | angle | "
          "ratio to best (d med, d p95, a med, a p95) |", file=file)
    print("|---|" * 1 + "---|" * 10, file=file)
    for mesh in dict.fromkeys(r["mesh"] for r in rows):
        by = {r["method"]: r for r in rows if r["mesh"] == mesh}
        b = best_pp3d(rows, mesh)

        def who(stat, names):
            return short[min(names, key=lambda n: by[n][stat])]
        missing = dict.fromkeys(("dist_median", "dist_p95", "dist_max", "ang_median", "ang_p95"), float("nan"))
        hy, de, di = (by.get(k, missing) for k in ("ours hybrid (iDT)", DEFAULT_ROW, "ours spread_blend (input)"))
        rat = [de[k] / b[k] for k in VERDICT_STATS]
        cells = " ".join(("**%.2f**" if x > 1.0 else "%.2f") % x for x in rat)
        print(f"| {mesh} | {de['faces']:,} | {_fmt_pct(b['dist_median'])} ({who('dist_median', PP3D_DEFAULTS)}) / "
              f"{_fmt_pct(b['dist_p95'])} ({who('dist_p95', PP3D_DEFAULTS)}) | {_fmt_deg(b['ang_median'])} "
              f"({who('ang_median', PP3D_LOGMAPS)}) / {_fmt_deg(b['ang_p95'])} ({who('ang_p95', PP3D_LOGMAPS)}) | "
              f"{_fmt_pct(hy['dist_median'])} / {_fmt_pct(hy['dist_p95'])} | {_fmt_deg(hy['ang_median'])} / "
              f"{_fmt_deg(hy['ang_p95'])} | {_fmt_pct(de['dist_median'])} / {_fmt_pct(de['dist_p95'])} (max "
              f"{_fmt_pct(de['dist_max'])}) | {_fmt_deg(de['ang_median'])} / {_fmt_deg(de['ang_p95'])} | "
              f"{_fmt_pct(di['dist_median'])} / {_fmt_pct(di['dist_p95'])} | {_fmt_deg(di['ang_median'])} / "
              f"{_fmt_deg(di['ang_p95'])} | {cells} |", file=file)


def print_interval_table(rows, file=sys.stdout):
    """The default's four ratios to the best of potpourri3d's defaults with their paired
    two-stage bootstrap 90 % intervals and what they decide (≤ 1: at least as accurate; > 1:
    behind; undecided: the interval contains 1)."""
    from paired_bootstrap import decision
    short = dict(zip(PP3D_DEFAULTS, ("VH", "AL", "HM")))
    de = [r for r in rows if r["method"] == DEFAULT_ROW and "ang_median_ci" in r]
    if not de:
        return
    print(f"\nThe default ({DEFAULT_ROW}) / best of potpourri3d's defaults with paired two-stage bootstrap 90 % "
          "intervals (sources, then paths — distances: vertices — within a source, resampled with replacement; "
          f"{de[0]['n_boot']} replicates)", file=file)
    print("| mesh | faces | sources, angles | distance median: ratio [90 % interval] | decides | "
          "distance p95: ratio [90 % interval] | decides | angle median: ours / best | ratio [90 % interval] | decides | "
          "angle p95: ours / best | ratio [90 % interval] | decides |", file=file)
    print("|---|" + "---|" * 12, file=file)
    count = {}

    def cell(r, k):
        lo, hi = r[f"{k}_ci"]
        d = decision(lo, hi)
        count[k, d] = count.get((k, d), 0) + 1
        return f"{r[f'{k}_ratio']:.3f} [{lo:.3f}, {hi:.3f}] | " + (d if d == "≤ 1" else f"**{d}**")
    for r in de:
        by = {x["method"]: x for x in rows if x["mesh"] == r["mesh"]}
        b = best_pp3d(rows, r["mesh"])
        ang = []
        for k in ("ang_median", "ang_p95"):
            who = short[min(PP3D_LOGMAPS, key=lambda n: by[n][k])]
            ang.append(f"{_fmt_deg(r[k])} / {_fmt_deg(b[k])} ({who}) | {cell(r, k)}")
        dist = [cell(r, k) if f"{k}_ci" in r else "– | –" for k in ("dist_median", "dist_p95")]
        print(f"| {r['mesh']} | {r['faces']:,} | {r['ang_sources']}, {r['ang_n']:,} | "
              + " | ".join(dist + ang) + " |", file=file)
    for k in VERDICT_STATS:
        got = {d: n for (kk, d), n in count.items() if kk == k}
        print(f"{k}: " + ", ".join(f"{n} {d}" for d, n in sorted(got.items())), file=file)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--levels", default="3,4,5,6", help="jittered icosphere levels (3..6: 1k..80k faces)")
    ap.add_argument("--jitter", type=float, default=0.25, help="icosphere jitter (fraction of the edge length)")
    ap.add_argument("--meshes", default=",".join(DEFAULT_MESHES), help="names in ../shared/meshes ('' for none)")
    ap.add_argument("--sources", type=int, default=2, help="source vertices per mesh")
    ap.add_argument("--more-sources", type=int, default=0,
                    help="that many further sources after the --sources ones (the precise protocol's stage 2)")
    ap.add_argument("--paths", type=int, default=40,
                    help="exact shortest paths per source for the angle error (real meshes)")
    ap.add_argument("--ref-cache", default=None, help="directory keeping the MMP references between runs")
    ap.add_argument("--only", default=None, help="comma-separated method names (potpourri3d's defaults and the "
                    "default row always run)")
    ap.add_argument("--json", default=None, help="also write the rows as JSON")
    ap.add_argument("--boot", type=int, default=2000, help="bootstrap replicates of the paired angle-ratio "
                    "intervals (0: none)")
    ap.add_argument("--save-errors", default=None, help="directory for the per-path angle errors (one .npz per mesh)")
    ap.add_argument("--heldout", action="store_true", help="the held-out set (heldout_jobs: surfaces not used to "
                    "choose the default's thresholds) instead of --levels and --meshes")
    args = ap.parse_args(argv)
    import torsion
    from torsion import meshgen
    from tqdm import tqdm

    jobs = heldout_jobs() if args.heldout else []
    for lv in [] if args.heldout else [int(x) for x in args.levels.split(",") if x]:
        jobs.append((f"sphere L{lv}", lambda lv=lv: torsion.Mesh(*meshgen.jittered_icosphere(
            lv, jitter=args.jitter, seed=lv)), True))
    for name in [] if args.heldout else [x for x in args.meshes.split(",") if x]:
        p = SHARED / name
        if not p.exists():
            print(f"skipping {name}: {SHARED} not found", file=sys.stderr)
            continue
        jobs.append((name, lambda p=p: torsion.load_mesh(p), False))
    only = None if args.only is None else set(args.only.split(","))
    cache = None if args.ref_cache is None else Path(args.ref_cache)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for label, make, sphere in tqdm(jobs, desc="meshes", file=sys.stderr):
            rows += run_mesh(make(), label, sphere, args.sources, args.paths, ref_cache=cache, only=only,
                             n_boot=args.boot, save_errors=None if args.save_errors is None else Path(args.save_errors),
                             more_sources=args.more_sources)
            if args.json:
                Path(args.json).write_text(json.dumps(rows, indent=1))
    print_table(rows)
    print_docs_table(rows)
    print_interval_table(rows)


if __name__ == "__main__":
    main()
