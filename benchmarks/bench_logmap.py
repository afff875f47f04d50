"""Benchmark: vector heat log map (set-up + first query, second query) against potpourri3d.

For jittered icospheres of levels 5..``--max-level`` (20k, 80k, 327k, 1.3M faces) this runs, each
in its own process (so that peak memory is per run):

* potpourri3d ``MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False)`` +
  ``compute_log_map(v, strategy="VectorHeat")`` (first call includes its set-up), then a second
  call from another vertex;
* ``torsion.heat.VectorHeatSolver(Mesh(V, F), solver=...)`` + ``log_map(v)``, then a second query,
  for each ``--solvers`` strategy (default: auto — "direct" up to 200k vertices, "gauge" above —
  and gauge);

and prints one table: times, ratios to potpourri3d measured in the same run, peak resident
memory, iterations, and the agreement of the two log maps (median relative distance difference,
median angle difference after aligning the tangent bases at the source).

Usage: ``python benchmarks/bench_logmap.py [--max-level 8] [--min-level 5] [--solvers auto,gauge,cg,direct]``.
OPENBLAS_NUM_THREADS is set to 1 for the workers (PERF.md) unless already set.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _mesh(level):
    from torsion import meshgen
    return meshgen.jittered_icosphere(level, jitter=0.2, seed=0)


def _sources(nV):
    return 0, nV // 2


def worker(tool: str, level: int, out: str) -> None:
    V, F = _mesh(level)
    s1, s2 = _sources(len(V))
    res = {"tool": tool, "level": level, "nV": len(V), "nF": len(F)}
    if tool == "pp3d":
        import potpourri3d as pp3d
        t0 = time.perf_counter()
        solver = pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False)
        log1 = solver.compute_log_map(s1, strategy="VectorHeat")
        t1 = time.perf_counter()
        solver.compute_log_map(s2, strategy="VectorHeat")
        t2 = time.perf_counter()
        bx, _, bn = solver.get_tangent_frames()
        np.save(out + ".bx.npy", np.stack([bx[s1], bn[s1]]))
    else:
        import torsion
        from torsion.heat import VectorHeatSolver
        t0 = time.perf_counter()
        mesh = torsion.Mesh(V, F)
        solver = VectorHeatSolver(mesh, solver=tool)
        log1 = solver.log_map(s1)
        t1 = time.perf_counter()
        res["iterations_first"] = solver.last_stats.get("iterations")
        res["gauge_iterations_first"] = solver.last_stats.get("gauge_iterations")
        solver.log_map(s2)
        t2 = time.perf_counter()
        res["iterations_second"] = solver.last_stats.get("iterations")
        res["strategy"] = solver.strategy
        res["band_second"] = solver.last_stats.get("band_vertices")
    res["first"] = t1 - t0
    res["second"] = t2 - t1
    res["peak_gib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    np.save(out + ".npy", log1)
    Path(out + ".json").write_text(json.dumps(res))


def _compare(level, ours_file, pp_file):
    """Median relative distance and angle (°) differences, bases aligned at the source."""
    import torsion
    from torsion import laplacian as lap
    V, F = _mesh(level)
    mesh = torsion.Mesh(V, F)
    s = _sources(len(V))[0]
    a = np.load(ours_file)
    b = np.load(pp_file)
    bx, bn = np.load(pp_file.replace(".npy", ".bx.npy"))
    E = mesh.E
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    at_i, at_j = np.flatnonzero(E[:, 0] == s), np.flatnonzero(E[:, 1] == s)
    nbr = np.concatenate([E[at_i, 1], E[at_j, 0]])
    ang = np.concatenate([th_ij[at_i], th_ji[at_j]])
    d = V[nbr] - V[s]
    d -= np.outer(d @ bn, bn)
    phi = ang[np.argmax((d @ bx) / np.linalg.norm(d, axis=1))]
    za = (a[:, 0] + 1j * a[:, 1]) * np.exp(-1j * phi)
    zb = b[:, 0] + 1j * b[:, 1]
    ok = np.abs(zb) > 1e-12
    rel = np.median(np.abs(np.abs(za[ok]) - np.abs(zb[ok])) / np.abs(zb[ok]))
    dang = np.degrees(np.median(np.abs(np.angle(za[ok] * np.conj(zb[ok])))))
    return rel, dang


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--min-level", type=int, default=5)
    ap.add_argument("--max-level", type=int, default=8)
    ap.add_argument("--solvers", default="auto,gauge", help="comma-separated torsion strategies")
    ap.add_argument("--worker", nargs=3, metavar=("TOOL", "LEVEL", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker[0], int(args.worker[1]), args.worker[2])
        return
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    print(f"OPENBLAS_NUM_THREADS={env['OPENBLAS_NUM_THREADS']}; times in seconds; ratio = ours / potpourri3d "
          f"(same run); peak = max resident memory of the process", flush=True)
    tools = ["pp3d"] + [s.strip() for s in args.solvers.split(",") if s.strip()]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for level in range(args.min_level, args.max_level + 1):
            res = {}
            for tool in tools:
                out = os.path.join(tmp, f"{tool}_{level}")
                t0 = time.perf_counter()
                p = subprocess.run([sys.executable, __file__, "--worker", tool, str(level), out], env=env,
                                   capture_output=True, text=True)
                if p.returncode != 0:
                    print(f"  {tool} level {level} failed: {p.stderr.strip().splitlines()[-1:]}", flush=True)
                    continue
                res[tool] = json.loads(Path(out + ".json").read_text())
                print(f"  level {level} {tool:6s} first {res[tool]['first']:8.3f}  second {res[tool]['second']:8.3f}  "
                      f"peak {res[tool]['peak_gib']:.2f} GiB  (wall {time.perf_counter() - t0:.0f} s)"
                      + (f"  second query: {res[tool]['iterations_second']} Jacobi-CG iterations on "
                         f"{res[tool]['band_second']} band vertices" if res[tool].get("band_second") else ""),
                      flush=True)
            for tool in tools[1:]:
                if tool in res and "pp3d" in res:
                    r = res[tool]
                    rel, dang = _compare(level, os.path.join(tmp, f"{tool}_{level}.npy"),
                                         os.path.join(tmp, f"pp3d_{level}.npy"))
                    name = tool if tool != "auto" else f"auto ({r.get('strategy')})"
                    rows.append((r["nF"], name, res["pp3d"]["first"], r["first"], r["first"] / res["pp3d"]["first"],
                                 res["pp3d"]["second"], r["second"], r["second"] / r["first"], r["peak_gib"],
                                 res["pp3d"]["peak_gib"], r.get("iterations_first"), rel, dang))
    print()
    print("| faces | solver | pp3d first | ours first | ratio | pp3d second | ours second | second/first "
          "| peak ours (GiB) | peak pp3d (GiB) | CG iterations | median rel. dist. diff | median angle diff (°) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]:,} | {r[1]} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.2f} | {r[5]:.3f} | {r[6]:.3f} | {r[7]:.2f} "
              f"| {r[8]:.2f} | {r[9]:.2f} | {r[10]} | {r[11]:.1e} | {r[12]:.1e} |")


if __name__ == "__main__":
    main()
