"""Accuracy of the log-map strategies against exact geodesics (issue 13).

For every mesh and a few source vertices this compares, per vertex,

* ``torsion vector_heat``, ``torsion affine_local``, ``torsion hybrid`` —
  ``VectorHeatSolver.log_map(s, strategy=...)`` (:mod:`torsion.heat.toolbox`: Sharp et al. 2019;
  the affine heat method's local map; the heat-method distance with the affine polar angle,
  d_heat · e^{i arg log_affine}, the default), each on its own solver (set-up + first query);
* ``candidate: vector heat distance, affine angle`` — |log_VH| · e^{i arg log_affine}, the
  candidate phase 1 measured (combined from the rows above, not timed);
* ``torsion geodesic_distance`` — the heat method (Crane et al. 2013) on the same factorisations
  (distances only),
* ``pp3d VectorHeat`` / ``pp3d AffineLocal`` — potpourri3d on the same mesh
  (``use_intrinsic_delaunay=False``: the like-for-like peer), ``pp3d AffineLocal iDT``
  (potpourri3d's recommended intrinsic Delaunay triangulation; distances only) and
  ``pp3d HeatMethod`` (``MeshHeatMethodDistanceSolver``, ``use_robust=False``; distances only),

with exact references:

* **spheres** (jittered icospheres, unit radius, 1k–80k faces): the exact smooth geodesic
  distance arccos⟨x, s⟩ and the exact initial direction of the great circle s → x, expressed in
  each method's source frame (vertices beyond 0.9π, near the antipodal cut point, are left out
  of the angle statistics);
* **real meshes** (``../shared/meshes``): the exact *polyhedral* geodesic distance (MMP, the
  ``pygeodesic`` package, one propagation per source) and, for ``--paths`` sampled targets,
  the exact polyhedral direction of the shortest path at the source, converted into the
  rescaled polar angle of the source's tangent space (the vertex frames of
  :mod:`torsion.laplacian`, which potpourri3d shares).

Errors: relative distance error |d − d*| / d* (the source excluded), the absolute one in units of
the mean edge length, and the angle error (degrees);
the table prints medians, 95th percentiles and maxima over all vertices of all sources, and
the time of set-up + one query (best of one; context only — speed is bench_logmap.py's job).

Usage: ``python benchmarks/bench_logmap_accuracy.py [--levels 3,4,5,6] [--meshes spot.obj,...]
[--sources 2] [--paths 40] [--json out.json]`` after ``pip install -e ".[bench]"`` (potpourri3d,
pygeodesic).  OPENBLAS_NUM_THREADS is set to 1.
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
SHARED = REPO.parent / "shared" / "meshes"
DEFAULT_MESHES = ["spot.obj", "bumpy-cube.obj", "eight.off", "fertility.off", "camelhead.off",
                  "lilium.obj", "mountain.obj", "airplane.obj", "chassis-upright.off"]
METHODS = ["torsion vector_heat", "torsion affine_local", "torsion hybrid", "torsion geodesic_distance",
           "pp3d VectorHeat", "pp3d AffineLocal", "pp3d AffineLocal iDT", "pp3d HeatMethod"]
OURS = {"torsion vector_heat": "vector_heat", "torsion affine_local": "affine_local", "torsion hybrid": "hybrid"}
DISTANCE_ONLY = ("torsion geodesic_distance", "pp3d AffineLocal iDT", "pp3d HeatMethod")
#: candidates combined from the rows above (distance of one, polar angle of another): not timed
COMBINED = {"candidate: vector heat distance, affine angle": ("torsion vector_heat", "torsion affine_local")}
METHODS += list(COMBINED)


def _sources(mesh, k, seed=0):
    """The interior vertex nearest the centroid, then random interior vertices."""
    interior = np.flatnonzero(~mesh.is_boundary_vertex)
    s0 = int(interior[np.argmin(np.linalg.norm(mesh.V[interior] - mesh.V.mean(0), axis=1))])
    rng = np.random.default_rng(seed)
    rest = [int(v) for v in rng.choice(interior, size=min(k - 1, len(interior) - 1), replace=False) if v != s0]
    return [s0] + rest[: k - 1]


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


def run_mesh(mesh, label, sphere: bool, n_sources: int, n_paths: int, seed: int = 0):
    import potpourri3d as pp3d
    import torsion
    from torsion.heat import VectorHeatSolver

    V, F = mesh.V, mesh.F
    X, Y, Nv = torsion.laplacian.vertex_tangent_basis(mesh)
    srcs = _sources(mesh, n_sources, seed)
    stats = {m: {"dist": [], "abs": [], "ang": [], "time": []} for m in METHODS}
    solvers, t_setup = {}, {}
    for name in list(OURS) + ["torsion geodesic_distance"]:
        t0 = time.perf_counter()
        solvers[name] = VectorHeatSolver(mesh)
        t_setup[name] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pps = pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False)
    t_pp = time.perf_counter() - t0
    t0 = time.perf_counter()
    ppi = pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=True)
    t_pi = time.perf_counter() - t0
    t0 = time.perf_counter()
    pph = pp3d.MeshHeatMethodDistanceSolver(V, F, use_robust=False)
    t_ph = time.perf_counter() - t0
    bx, _, bn = pps.get_tangent_frames()
    geo = None
    if not sphere:
        import pygeodesic.geodesic as pg
        geo = pg.PyGeodesicAlgorithmExact(V, F)
    rng = np.random.default_rng(seed + 1)
    for q, s in enumerate(srcs):
        # exact reference
        if sphere:
            U = V / np.linalg.norm(V, axis=1)[:, None]
            dist = np.arccos(np.clip(U @ U[s], -1.0, 1.0))
            tang = U - (U @ U[s])[:, None] * U[s]
            targets = np.flatnonzero((dist > 0) & (dist < 0.9 * np.pi))
        else:
            dist, _ = geo.geodesicDistances(np.array([s]), None)
            cand = np.flatnonzero(np.isfinite(dist) & (dist > 3 * mesh.mean_edge_length))
            targets = rng.choice(cand, size=min(n_paths, len(cand)), replace=False) if n_paths else np.array([], int)
        ok = np.isfinite(dist) & (dist > 0)
        runs, times = {}, {}
        for name, strategy in OURS.items():
            t0 = time.perf_counter()
            runs[name] = solvers[name].log_map(s, strategy=strategy, unreachable="nan")
            times[name] = time.perf_counter() - t0 + (t_setup[name] if q == 0 else 0.0)
        name = "torsion geodesic_distance"
        t0 = time.perf_counter()
        runs[name] = solvers[name].geodesic_distance(s, unreachable="nan")
        times[name] = time.perf_counter() - t0 + (t_setup[name] if q == 0 else 0.0)
        for name, call, setup in (("pp3d VectorHeat", lambda: pps.compute_log_map(s, strategy="VectorHeat"), t_pp),
                                  ("pp3d AffineLocal", lambda: pps.compute_log_map(s, strategy="AffineLocal"), 0.0),
                                  ("pp3d AffineLocal iDT", lambda: ppi.compute_log_map(s, strategy="AffineLocal"), t_pi),
                                  ("pp3d HeatMethod", lambda: pph.compute_distance(s), t_ph)):
            t0 = time.perf_counter()
            runs[name] = call()
            times[name] = time.perf_counter() - t0 + (setup if q == 0 else 0.0)
        # exact direction at the source, as a polar angle in our tangent coordinates of s
        if sphere:
            nrm = Nv[s]
            tt = tang - (tang @ nrm)[:, None] * nrm
            exact_ang = np.arctan2(tt @ Y[s], tt @ X[s])[targets]
        else:
            exact_ang = np.full(len(targets), np.nan)
            for k, tgt in enumerate(targets):
                _, path = geo.geodesicDistance(int(tgt), int(s))       # points from s (last) ... check both ends
                path = np.asarray(path)
                if np.linalg.norm(path[0] - V[s]) < np.linalg.norm(path[-1] - V[s]):
                    path = path[::-1]
                if len(path) >= 2:
                    exact_ang[k] = _polyhedral_angle(mesh, s, path[-2])
        xa = _pp3d_x_angle(mesh, bx, bn, s)
        for name, (dname, aname) in COMBINED.items():
            za = runs[aname] @ np.array([1.0, 1j])
            dd = np.asarray(runs[dname])
            dd = np.linalg.norm(dd, axis=1) if dd.ndim == 2 else dd
            zc = dd * np.exp(1j * np.angle(za))
            runs[name] = np.stack([zc.real, zc.imag], axis=1)
            times[name] = np.nan
        for name, lm in runs.items():
            lm = np.asarray(lm)
            z = lm[:, 0] + 1j * lm[:, 1] if lm.ndim == 2 else lm.astype(complex)
            d = np.abs(z)
            rel = np.abs(d[ok] - dist[ok]) / dist[ok]
            stats[name]["dist"].append(np.where(np.isfinite(rel), rel, np.inf))
            ab = np.abs(d[ok] - dist[ok]) / mesh.mean_edge_length
            stats[name]["abs"].append(np.where(np.isfinite(ab), ab, np.inf))
            stats[name]["time"].append(times[name])
            if name in DISTANCE_ONLY:
                continue
            a = np.angle(z[targets])
            if name.startswith("pp3d"):
                a = a + xa
            e = np.degrees(np.abs(_wrap(a - exact_ang)))
            stats[name]["ang"].append(e[np.isfinite(exact_ang)])
    rows = []
    for name in METHODS:
        dd = np.concatenate(stats[name]["dist"])
        aa = np.concatenate(stats[name]["ang"]) if stats[name]["ang"] else np.array([])
        rows.append(dict(mesh=label, faces=int(mesh.nF), reference="sphere" if sphere else "polyhedral (MMP)",
                         method=name, sources=len(srcs), dist_median=float(np.median(dd)),
                         dist_p95=float(np.percentile(dd, 95)), dist_max=float(dd.max()),
                         abs_median=float(np.median(np.concatenate(stats[name]["abs"]))),
                         ang_median=float(np.median(aa)) if aa.size else float("nan"),
                         ang_p95=float(np.percentile(aa, 95)) if aa.size else float("nan"),
                         ang_n=int(aa.size), time=float(np.mean(stats[name]["time"]))))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--levels", default="3,4,5,6", help="jittered icosphere levels (3..6: 1k..80k faces)")
    ap.add_argument("--meshes", default=",".join(DEFAULT_MESHES), help="names in ../shared/meshes ('' for none)")
    ap.add_argument("--sources", type=int, default=2, help="source vertices per mesh")
    ap.add_argument("--paths", type=int, default=40, help="exact shortest paths per source for the angle error (real meshes)")
    ap.add_argument("--json", default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    import torsion
    from torsion import meshgen
    from tqdm import tqdm

    jobs = []
    for lv in [int(x) for x in args.levels.split(",") if x]:
        jobs.append((f"sphere L{lv}", lambda lv=lv: torsion.Mesh(*meshgen.jittered_icosphere(lv, jitter=0.2, seed=lv)), True))
    for name in [x for x in args.meshes.split(",") if x]:
        p = SHARED / name
        if not p.exists():
            print(f"skipping {name}: {SHARED} not found", file=sys.stderr)
            continue
        jobs.append((name, lambda p=p: torsion.load_mesh(p), False))
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for label, make, sphere in tqdm(jobs, desc="meshes", file=sys.stderr):
            rows += run_mesh(make(), label, sphere, args.sources, args.paths)
    la = os.getloadavg()
    print(f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    print("| mesh | faces | reference | method | dist. err. median | p95 | max | median abs. err. / edge | "
          "angle err. median | p95 | time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ang = "–" if np.isnan(r["ang_median"]) else f"{r['ang_median']:.3g}°"
        ang95 = "–" if np.isnan(r["ang_p95"]) else f"{r['ang_p95']:.3g}°"
        print(f"| {r['mesh']} | {r['faces']:,} | {r['reference']} | {r['method']} | {100 * r['dist_median']:.3g}% | "
              f"{100 * r['dist_p95']:.3g}% | {100 * r['dist_max']:.3g}% | {r['abs_median']:.3g} | {ang} | {ang95} | "
              f"{r['time']:.3f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
