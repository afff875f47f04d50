"""Benchmark: how much of potpourri3d's time our sparse solves alone take — the floor under the
log-map and batched-query speed targets (issues 18 and 20).

One process per mesh, one thread (``OPENBLAS_NUM_THREADS=1`` from the harness, threadpoolctl in
the worker), best of ``--repeat``, both sides in the same process, alternating:

* **first query** on the intrinsic Delaunay triangulation (issue 18: ≤ 0.5× potpourri3d's
  default from 10k faces): potpourri3d ``MeshVectorHeatSolver(V, F)`` (iDT on) +
  ``compute_log_map(s, strategy="VectorHeat")`` against ours ``VectorHeatSolver(Mesh(V, F))``
  (iDT on) + ``log_map(s, strategy="vector_heat")``, the like-for-like pair; and the two
  defaults (theirs "AffineLocal", ours ``spread_blend``) up to ``--defaults-up-to`` faces
  (potpourri3d's AffineLocal set-up is seconds beyond);
* **64 queries** from one solver, set-up excluded (issue 20: ≤ 0.33×): 64 ×
  ``compute_log_map(s, "VectorHeat")`` and 64 × ``compute_distance(s)`` on potpourri3d solvers
  without iDT / robustness, against ours ``log_maps(sources, "vector_heat")`` and
  ``geodesic_distances(sources)`` with ``intrinsic=False`` (like for like, as
  ``bench_batched.py``).

For each of ours the time spent *inside CHOLMOD* (analysis, numeric factorisation and solves,
timed around the binding's calls) is reported, and the **floor** = CHOLMOD time ÷ potpourri3d's
time: the ratio we would reach if every line of ours outside the solver cost nothing.  A floor
above the target means the target needs a faster sparse solver than the CHOLMOD we ship, not
less Python.  The multi-column gain is measured directly too: one K-column solve on the factor
of the scalar heat operator ÷ K one-column solves (K = 24, the batched chunk).

    python benchmarks/bench_solver_floor.py [--meshes ico3,spot.obj,...] [--repeat 3]
        [--json benchmarks/results/solver_floor.json]
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_MESHES = "ico3,spot.obj,fertility.off,eight.off,ico5,camelhead.off,bumpy-cube.obj,mountain.obj,ico6"


def best(f, repeat: int) -> float:
    return min(_timed(f) for _ in range(repeat))


def _timed(f) -> float:
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def worker(res_file: str, name: str, repeat: str, k: str, defaults_up_to: str) -> None:
    import numpy as np
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
    warnings.simplefilter("ignore")
    import potpourri3d as pp3d

    import torsion
    from torsion.heat import VectorHeatSolver
    harness.prepare_torsion()
    repeat, k = int(repeat), int(k)
    V, F = harness.mesh_arrays(name)
    clock = harness.CholmodClock()
    if not clock.available:
        raise SystemExit("the CHOLMOD binding is not available: " + clock.why)
    s = 0
    out = dict(mesh=name, nF=len(F), load=harness.load_average())

    # first query, iDT on both sides
    out["pp3d_first"] = best(lambda: pp3d.MeshVectorHeatSolver(V, F).compute_log_map(s, strategy="VectorHeat"),
                             repeat)
    out["ours_first"], out["ours_first_cholmod"] = clock.measure(
        lambda: VectorHeatSolver(torsion.Mesh(V, F)).log_map(s, strategy="vector_heat"), repeat)
    if len(F) <= int(defaults_up_to):
        out["pp3d_default"] = best(lambda: pp3d.MeshVectorHeatSolver(V, F).compute_log_map(s), repeat)
        out["ours_default"], out["ours_default_cholmod"] = clock.measure(
            lambda: VectorHeatSolver(torsion.Mesh(V, F)).log_map(s), repeat)

    # 64 queries from one solver, set-up excluded, no iDT on either side
    src = [int(v) for v in np.linspace(0, len(V) - 1, k + 1).astype(int)[1:]]
    P = pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False)
    P.compute_log_map(0, strategy="VectorHeat")
    D = pp3d.MeshHeatMethodDistanceSolver(V, F, use_robust=False)
    D.compute_distance(0)
    S = VectorHeatSolver(torsion.Mesh(V, F), intrinsic=False).setup()
    S.log_maps([0], strategy="vector_heat")
    S.geodesic_distances([0])
    out["pp3d_batch_vh"] = best(lambda: [P.compute_log_map(v, strategy="VectorHeat") for v in src], repeat)
    out["ours_batch_vh"], out["ours_batch_vh_cholmod"] = clock.measure(
        lambda: S.log_maps(src, strategy="vector_heat"), repeat)
    out["pp3d_batch_dist"] = best(lambda: [D.compute_distance(v) for v in src], repeat)
    out["ours_batch_dist"], out["ours_batch_dist_cholmod"] = clock.measure(lambda: S.geodesic_distances(src), repeat)

    # the multi-column gain on one factor: a K-column solve against K one-column solves
    fac = S._scalar_factor()                              # M + tL, the factor the distances use
    B = np.asfortranarray(np.random.default_rng(0).standard_normal((len(V), 24)))
    one = best(lambda: [fac.solve(B[:, [j]]) for j in range(24)], repeat)
    block = best(lambda: fac.solve(B), repeat)
    out["column_gain"] = one / block
    out["load_end"] = harness.load_average()
    harness.write_result(res_file, out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sources", type=int, default=64)
    ap.add_argument("--defaults-up-to", type=int, default=25000)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows, payload = [], []
    r = lambda x, y: f"{x:.3f} / {y:.3f} = **{x / y:.2f}**"           # noqa: E731
    fl = lambda c, y: f"{c:.3f} s → **{c / y:.2f}**"                   # noqa: E731
    for name in a.meshes.split(","):
        res = harness.run_worker(__file__, [name, a.repeat, a.sources, a.defaults_up_to], 1, 1)[0]
        payload.append(res)
        defaults = (r(res["ours_default"], res["pp3d_default"]) + f" (floor {res['ours_default_cholmod'] / res['pp3d_default']:.2f})"
                    if "ours_default" in res else "–")
        rows.append([name, f"{res['nF']:,}",
                     r(res["ours_first"], res["pp3d_first"]), fl(res["ours_first_cholmod"], res["pp3d_first"]), defaults,
                     r(res["ours_batch_vh"], res["pp3d_batch_vh"]), fl(res["ours_batch_vh_cholmod"], res["pp3d_batch_vh"]),
                     r(res["ours_batch_dist"], res["pp3d_batch_dist"]),
                     fl(res["ours_batch_dist_cholmod"], res["pp3d_batch_dist"]),
                     harness.fmt(res.get("column_gain"), ".2f"), res["load"].split(" (")[0]])
        print("  " + " | ".join(rows[-1]), flush=True)
    print(f"\nThe solver floor: ours / potpourri3d (s) = ratio, and the time inside CHOLMOD → its ratio to "
          f"potpourri3d's time (the floor: our ratio if everything outside the solver were free); one thread, "
          f"best of {a.repeat}, both sides in one process; {a.sources} sources; {harness.load_average()}")
    harness.print_table(["mesh", "faces", "first query, iDT: vector_heat / VectorHeat", "inside CHOLMOD → floor",
                         "defaults: spread_blend / AffineLocal (iDT)", f"{a.sources} log maps: vector_heat / VectorHeat",
                         "inside CHOLMOD → floor", f"{a.sources} distances", "inside CHOLMOD → floor",
                         "24-column solve gain", "load"], rows)
    harness.save_json(a.json, payload)


if __name__ == "__main__":
    harness.entry(main, worker)
