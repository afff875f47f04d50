"""Benchmark: 64 log maps and 64 geodesic distances from one solver (issue 20), against 64 calls
on one potpourri3d solver.

Sides (each in a fresh process, one thread — ``--threads 2``: both cores — ``OPENBLAS_NUM_THREADS`` set by the harness and
threadpoolctl in the worker; libigl is single-threaded, ``import torsion`` sets it —, best of
``--repeat`` processes, the two sides alternating, set-up excluded on both):

* potpourri3d: ``MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False)`` (like for like) and
  64 × ``compute_log_map(s, strategy=...)`` for "VectorHeat" and "AffineLocal";
  ``MeshHeatMethodDistanceSolver(V, F, use_robust=False)`` and 64 × ``compute_distance(s)``.
  Its set-up (the factorisations, made on the first call) is excluded by one query from another
  vertex first.  Its defaults are timed too (``use_intrinsic_delaunay=True`` with its default
  strategy "AffineLocal"; ``use_robust=True``: intrinsic mollification + Delaunay).
* torsion: ``VectorHeatSolver(mesh).setup()`` and one query from another vertex first (the
  factorisations and the cached operators), then ``log_maps(sources, strategy=...)`` for
  "vector_heat", "hybrid", "affine_local" and "spread_blend" (the default, ``strategy=None``),
  and ``geodesic_distances(sources)``.

The 64 sources are spread evenly over the vertex indices.  Columns: best times, ratio ours /
potpourri3d measured in the same run (target ≤ 0.33), the load average when the row was
measured, and two checks: the batched rows against the one-source queries of the same solver
(max |difference| / max |value| over four of the sources, every strategy; must be ≤ 1e-12) and
the vector heat distances |log| against potpourri3d's VectorHeat (median relative difference).

    python benchmarks/bench_batched.py [--meshes ico3,spot.obj,...] [--repeat 3] [--sources 64]
        [--json benchmarks/results/batched.json] [--profile] [--baseline /work/main]

``--profile`` adds, per mesh, where our time goes: the CHOLMOD solves (timed inside the
binding) against the numpy work around them.  ``--baseline TREE`` runs our side a second time
from the torsion tree at TREE (first on PYTHONPATH), in the same alternation: a before → after
table in the same conditions (a loaded machine moves both sides alike).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_MESHES = ("ico3,chassis-upright.off,spot.obj,lilium.obj,fertility.off,eight.off,airplane.obj,ico5,"
                  "camelhead.off,bumpy-cube.obj,mountain.obj,ico6")
OURS = ("vector_heat", "hybrid", "affine_local", "distance", "spread_blend")
LOG_MAPS = ("vector_heat", "hybrid", "affine_local", "spread_blend")
PEER = ("VectorHeat", "AffineLocal", "distance", "default_logmap", "default_distance")


#: the potpourri3d query each of ours is compared with in the before → after table
PAIRED = {"vector_heat": "VectorHeat", "distance": "distance", "spread_blend": "AffineLocal",
          "hybrid": "AffineLocal", "affine_local": "AffineLocal"}
AB = ("vector_heat", "distance", "spread_blend", "hybrid", "affine_local")


def _before_after(name, faces, ob, o, p, profile, load) -> list:
    """One row of the before → after table: per query, before → after seconds, ratios to
    potpourri3d (wall, CPU) and, with ``profile``, the time outside CHOLMOD's solves."""
    row = [name, f"{faces:,}"]
    for k in AB:
        if k not in ob or k not in o:
            row.append("–")
            continue
        pk = PAIRED[k]
        cell = (f"{ob[k]:.3f} → {o[k]:.3f}: {ob[k] / p[pk]:.2f} → **{o[k] / p[pk]:.2f}** "
                f"(CPU {ob[k + '_cpu'] / p[pk + '_cpu']:.2f} → {o[k + '_cpu'] / p[pk + '_cpu']:.2f})")
        if profile:
            cell += f"; outside CHOLMOD {ob[k] - ob[k + '_solves']:.3f} → {o[k] - o[k + '_solves']:.3f}"
        row.append(cell)
    return row + [f"{load[0]:.1f}"]


def _sources(nV: int, k: int):
    import numpy as np
    src = np.linspace(0, nV - 1, k + 1).astype(int)
    return [int(v) for v in src[1:]], int(src[0])          # the measured sources, and a warm-up vertex


def _threads(n: int):
    from threadpoolctl import threadpool_limits
    return threadpool_limits(n)


def worker(res_file: str, tool: str, name: str, k: str, out_file: str, profile: str, threads: str = "1") -> None:
    import numpy as np

    V, F = harness.mesh_arrays(name)
    src, warm = _sources(len(V), int(k))
    res = {"tool": tool, "mesh": name, "nV": len(V), "nF": len(F), "sources": len(src)}
    _limits = _threads(int(threads))                          # noqa: F841 (kept for the worker's life)
    if tool == "pp3d":
        import potpourri3d as pp3d
        for label, make, call in (
                ("VectorHeat", lambda: pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False),
                 lambda S, s: S.compute_log_map(s, strategy="VectorHeat")),
                ("AffineLocal", lambda: pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False),
                 lambda S, s: S.compute_log_map(s, strategy="AffineLocal")),
                ("distance", lambda: pp3d.MeshHeatMethodDistanceSolver(V, F, use_robust=False),
                 lambda S, s: S.compute_distance(s)),
                ("default_logmap", lambda: pp3d.MeshVectorHeatSolver(V, F), lambda S, s: S.compute_log_map(s)),
                ("default_distance", lambda: pp3d.MeshHeatMethodDistanceSolver(V, F), lambda S, s: S.compute_distance(s))):
            S = make()
            call(S, warm)                                     # its factorisations: set-up, not timed
            t0, c0 = time.perf_counter(), time.process_time()
            rows = [call(S, s) for s in src]
            res[label], res[label + "_cpu"] = time.perf_counter() - t0, time.process_time() - c0
            if label == "VectorHeat":
                np.save(out_file, np.linalg.norm(rows[0], axis=1))
    else:
        import torsion
        from torsion.heat import VectorHeatSolver
        from torsion.heat import batched
        warnings.simplefilter("ignore")
        harness.prepare_torsion()
        S = VectorHeatSolver(torsion.Mesh(V, F), intrinsic=False).setup()
        clock = harness.CholmodClock(("solve",)) if profile == "1" else None   # time inside CHOLMOD's solves
        runs = {s: (lambda s=s: S.log_maps(src, strategy=s)) for s in LOG_MAPS}
        runs["distance"] = lambda: S.geodesic_distances(src)
        for label in OURS:
            (S.geodesic_distances([warm]) if label == "distance" else S.log_maps([warm], strategy=label))   # caches
            if clock is not None:
                clock.seconds = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            out = runs[label]()
            res[label], res[label + "_cpu"] = time.perf_counter() - t0, time.process_time() - c0
            res[label + "_solves"] = clock.seconds if clock is not None else 0.0
            if label == "vector_heat":
                np.save(out_file, np.linalg.norm(out[0], axis=1))
            # the check: rows equal the one-source queries (four of the sources)
            pick = [0, len(src) // 3, 2 * len(src) // 3, len(src) - 1]
            one = [S.geodesic_distance(src[i]) if label == "distance" else S.log_map(src[i], strategy=label)
                   for i in pick]
            ref = np.stack(one)
            res[label + "_vs_single"] = float(np.abs(out[pick] - ref).max() / np.abs(ref).max())
        tiles = getattr(batched, "CHUNK_TILE", {})            # (older trees: the complex tile for every query)
        res["chunk"] = {label: min(len(src), batched.chunk_size(len(V), batched.WORK_DOUBLES[label], None,
                                                                batched.CHUNK_CAP[label], *([tiles[label]] if label in tiles else [])))
                        for label in OURS}
    harness.write_result(res_file, res)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sources", type=int, default=64)
    ap.add_argument("--json", default=None)
    ap.add_argument("--profile", action="store_true", help="also time the CHOLMOD solves inside our queries")
    ap.add_argument("--baseline", default=None, help="also run our side from this torsion tree (before → after)")
    ap.add_argument("--threads", type=int, default=1, help="threads on both sides (BLAS through the environment "
                    "and threadpoolctl; potpourri3d's solves are single-threaded whatever this says)")
    ap.add_argument("--worker", nargs=7, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(*a.worker)
        return
    import numpy as np
    nth = "one thread" if a.threads == 1 else f"{a.threads} threads"
    print(f"{harness.load_average()}; {nth}; best of {a.repeat} processes; {a.sources} sources", flush=True)
    tmp = tempfile.mkdtemp(prefix="bench_batched_")
    rows, table, ptable, abtable = [], [], [], []
    for name in a.meshes.split(","):
        V, F = harness.mesh_arrays(name)
        runs = {"pp3d": [], "torsion": []} if a.baseline is None else {"pp3d": [], "torsion": [], "before": []}
        files = {t: os.path.join(tmp, f"{t}_{name}.npy") for t in runs}
        for _ in range(a.repeat):                           # the sides alternate: same conditions
            for tool in runs:
                runs[tool] += harness.run_worker(__file__, ["torsion" if tool == "before" else tool, name, a.sources,
                                                            files[tool], int(a.profile), a.threads], a.threads, 1,
                                                 tree=a.baseline if tool == "before" else None)
        p = harness.best(runs["pp3d"], list(PEER) + [k + "_cpu" for k in PEER])
        o = harness.best(runs["torsion"], list(OURS) + [k + "_cpu" for k in OURS] + [k + "_solves" for k in OURS])
        load = os.getloadavg()
        rel = None
        if "error" not in p and "error" not in o:
            da, db = np.load(files["torsion"]), np.load(files["pp3d"])
            ok = db > 1e-12 * db.max()
            rel = float(np.median(np.abs(da[ok] - db[ok]) / db[ok]))
        rows.append(dict(mesh=name, faces=len(F), vertices=len(V), pp3d=p, torsion=o, median_rel_vs_pp3d=rel,
                         load=load, **({} if a.baseline is None else
                                       {"before": harness.best(runs["before"], [k for k in OURS] +
                                                               [k + "_cpu" for k in OURS] +
                                                               [k + "_solves" for k in OURS])})))
        if "error" in p or "error" in o:
            print(f"  {name}: FAILED {p.get('error') or o.get('error')}", flush=True)
            continue

        def pair(ours, peer):
            return (f"{o[ours]:.3f} / {p[peer]:.3f} = **{o[ours] / p[peer]:.2f}** "
                    f"(CPU {o[ours + '_cpu'] / p[peer + '_cpu']:.2f})")
        line = [name, f"{len(F):,}", pair("vector_heat", "VectorHeat"), pair("spread_blend", "AffineLocal"),
                pair("hybrid", "VectorHeat"),
                pair("hybrid", "AffineLocal"), pair("affine_local", "AffineLocal"), pair("distance", "distance"),
                f"{p['default_logmap']:.3f} / {p['default_distance']:.3f}",
                " ".join(f"{o[k + '_vs_single']:.0e}" for k in OURS if k + "_vs_single" in o), harness.fmt(rel, ".0e"),
                "/".join(str(o.get("chunk", {}).get(k, "–")) for k in OURS), f"{load[0]:.1f}"]
        table.append(line)
        print("  " + " | ".join(line), flush=True)
        if a.baseline is not None and "error" not in runs["before"][0]:
            ob = harness.best(runs["before"], list(OURS) + [k + "_cpu" for k in OURS] + [k + "_solves" for k in OURS])
            abtable.append(_before_after(name, len(F), ob, o, p, a.profile, load))
            print("  before → after: " + " | ".join(abtable[-1][2:]), flush=True)
        if a.profile:
            ptable.append([name, f"{len(F):,}"] + [f"{o[k]:.3f} / {o[k + '_solves']:.3f} ({o[k + '_solves'] / o[k]:.0%})"
                                                   for k in OURS])
        harness.save_json(a.json, rows)
    print()
    print(f"{a.sources} log maps / distances from one solver, set-up excluded, {nth}, best of {a.repeat} "
          f"({harness.load_average()}); ours / potpourri3d's {a.sources} calls in wall time = ratio (target ≤ 0.33), "
          "and the ratio of the CPU times (each side single-threaded: less sensitive to the machine's load)")
    harness.print_table(["mesh", "faces", "vector_heat / VectorHeat (s)", "spread_blend (default) / AffineLocal (s)",
                         "hybrid / VectorHeat (s)",
                         "hybrid / AffineLocal (s)", "affine_local / AffineLocal (s)", "distances / distance (s)",
                         "pp3d defaults: log map (iDT, AffineLocal) / distance (robust) (s)",
                         "batched vs single (vh, hyb, aff, dist, blend)", "|log| vs pp3d (median rel.)",
                         "chunk (vh/hyb/aff/dist/blend)", "load"], table)
    if a.profile:
        print()
        print("Where our time goes: total / inside CHOLMOD's solves (share)")
        harness.print_table(["mesh", "faces"] + list(OURS), ptable)
    if abtable:
        print()
        print(f"Before ({a.baseline}) → after (this tree), measured in the same run (processes alternating "
              "with potpourri3d's): ours (s), ratio to potpourri3d in wall time, (CPU time)"
              + ("; and our time outside CHOLMOD's solves (s)" if a.profile else ""))
        harness.print_table(["mesh", "faces"] + [f"{k} / {PAIRED[k]}" for k in AB] + ["load"], abtable)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
