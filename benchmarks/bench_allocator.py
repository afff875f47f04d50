"""Benchmark: glibc malloc tuned at ``import torsion`` (:mod:`torsion.allocator`) against glibc's
defaults (``TORSION_MALLOC_TUNING=0``), on the workloads that make many-MiB NumPy temporaries.

Each (workload, mesh, setting) runs in fresh processes, one thread (``OPENBLAS_NUM_THREADS=1``
from the harness, threadpoolctl in the worker), the two settings alternating, best of
``--repeat`` processes; in each process the workload runs three times and the best call counts
(the later calls reuse — or, with glibc's defaults, fault in again — what the first one freed).
Columns: wall and CPU seconds, the minor page faults of the best call, the process's peak
resident memory, and the ratios tuned / default.  Workloads:

* ``distances``: ``VectorHeatSolver(mesh, intrinsic=False).setup()``, then 64
  ``geodesic_distances`` (set-up excluded, as ``bench_batched.py``);
* ``logmaps``: the same with 64 ``log_maps(..., strategy="vector_heat")``;
* ``first``: ``VectorHeatSolver(Mesh(V, F)).log_map(0, strategy="vector_heat")`` from the arrays
  (iDT on, as ``bench_logmap.py --intrinsic``);
* ``optimal``: ``optimal_field(Mesh(V, F), on="faces")`` (as ``bench_optimal.py``).

    python benchmarks/bench_allocator.py [--meshes fertility.off,ico5,ico6] [--work distances,logmaps,first,optimal]
        [--repeat 3] [--json benchmarks/results/allocator.json]
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

WORK = ("distances", "logmaps", "first", "optimal")


def worker(res_file: str, work: str, name: str) -> None:
    import numpy as np
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
    warnings.simplefilter("ignore")
    import torsion
    from torsion import allocator, optimal
    from torsion.heat import VectorHeatSolver
    harness.prepare_torsion()
    V, F = harness.mesh_arrays(name)
    src = [int(v) for v in np.linspace(0, len(V) - 1, 65).astype(int)[1:]]
    if work in ("distances", "logmaps"):
        S = VectorHeatSolver(torsion.Mesh(V, F), intrinsic=False).setup()
        S.geodesic_distances([0]) if work == "distances" else S.log_maps([0], strategy="vector_heat")
        f = (lambda: S.geodesic_distances(src)) if work == "distances" else \
            (lambda: S.log_maps(src, strategy="vector_heat"))
    elif work == "first":
        def f():
            return VectorHeatSolver(torsion.Mesh(V, F)).log_map(0, strategy="vector_heat")
    else:
        def f():
            return optimal.optimal_field(torsion.Mesh(V, F), on="faces")
    best = None
    for _ in range(3):
        r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        t, c = time.perf_counter(), time.process_time()
        f()
        run = (time.perf_counter() - t, time.process_time() - c,
               resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0)
        best = run if best is None or run[0] < best[0] else best
    harness.write_result(res_file, dict(work=work, mesh=name, nF=len(F), wall=best[0], cpu=best[1], faults=best[2],
                                        peak_gib=harness.peak_gib(), tuned=bool(allocator.settings()["applied"]),
                                        load=harness.load_average()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--meshes", default="fertility.off,ico5,ico6")
    ap.add_argument("--work", default=",".join(WORK))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows, payload = [], []
    for work in a.work.split(","):
        for name in a.meshes.split(","):
            res = {}
            for _ in range(a.repeat):
                for setting in ("1", "0"):
                    os.environ["TORSION_MALLOC_TUNING"] = setting
                    r = harness.run_worker(__file__, [work, name], 1, 1)[0]
                    if "error" in r:
                        raise SystemExit(f"{work} {name}: {r['error']}")
                    if setting not in res or r["wall"] < res[setting]["wall"]:
                        res[setting] = r
            os.environ.pop("TORSION_MALLOC_TUNING", None)
            t, d = res["1"], res["0"]
            assert t["tuned"] and not d["tuned"]
            payload.append(dict(tuned=t, default=d))
            rows.append([work, name, f"{t['nF']:,}", f"{t['wall']:.3f} / {d['wall']:.3f} = **{t['wall'] / d['wall']:.2f}**",
                         f"{t['cpu']:.3f} / {d['cpu']:.3f} = **{t['cpu'] / d['cpu']:.2f}**",
                         f"{t['faults']:,} / {d['faults']:,}", f"{t['peak_gib']:.2f} / {d['peak_gib']:.2f}",
                         t["load"].split(" (")[0].replace("load average ", "")])
            print("  " + " | ".join(rows[-1]), flush=True)
    print(f"\nglibc malloc tuned (torsion.allocator) / glibc's defaults (TORSION_MALLOC_TUNING=0): one thread, "
          f"fresh processes, best of {a.repeat}; {harness.load_average()}")
    harness.print_table(["workload", "mesh", "faces", "wall (s)", "CPU (s)", "minor page faults", "peak (GiB)",
                         "load"], rows)
    harness.save_json(a.json, payload)


if __name__ == "__main__":
    harness.entry(main, worker)
