"""Benchmark: the eigen-solver variants of :func:`torsion.optimal.smallest_eigenpairs` against
its default (block size one, no re-targeting) and one cholespy factor + solve, in one process.

Per mesh and field (α^LC, n = 1, faces and vertices): the same L, M, candidate and start for
every variant; set-up (analysis + factorisation) and iteration timed together, alternated,
best of ``--repeat``; the table gives the time, its ratio to the reference and to the
default, the iterations, the re-targeting shift, λ and the M-overlap with the default's field.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_optimal_block.py [--meshes ico6,genus5] \\
        [--variants 'b2r:{"block": 2, "retarget": true}', ...] [--threads 1,2]

(issue 11: whether a block LOBPCG with multi-column solves and/or a re-targeted shift beats
the block-size-one iteration; it did not — module docstring of torsion.optimal.)
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_VARIANTS = ('b2:{"block": 2}', 'b3:{"block": 3}', 'b2r:{"block": 2, "retarget": true}',
                    'b3r:{"block": 3, "retarget": true}')


def problem(mesh, on):
    from torsion import laplacian as lap, optimal
    if on == "faces":
        a, b, w, r = lap.dual_edge_terms(mesh, None, 1, None, "barycentric", "auto")
        N, labels, M = mesh.nF, mesh.face_components, lap.mass_matrix(mesh, "faces")
    else:
        a, b, w, r = lap.primal_edge_terms(mesh, 1, None, None)
        N, labels, M = mesh.nV, mesh.vertex_components, lap.mass_matrix(mesh, "vertices", "barycentric")
    L = lap.assemble_energy(N, a, b, w, r)
    return L, M, labels, optimal.tree_parallel_field(N, a, b, r)


def main(argv=None):
    import numpy as np
    from threadpoolctl import threadpool_limits

    import torsion
    from torsion import optimal
    from bench_optimal import reference

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="ico6,genus5")
    ap.add_argument("--variants", nargs="*", default=list(DEFAULT_VARIANTS))
    ap.add_argument("--threads", default="1")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    variants = [("default", {})] + [(s.split(":", 1)[0], json.loads(s.split(":", 1)[1])) for s in a.variants]
    print(f"variants: {variants}; {harness.load_average()}", flush=True)
    rows = []
    for name in a.meshes.split(","):
        V, F = harness.mesh_arrays(name)
        mesh = torsion.Mesh(V, F)
        for th in map(int, a.threads.split(",")):
            with threadpool_limits(limits=th):
                for on in ("faces", "vertices"):
                    L, M, labels, cand = problem(mesh, on)
                    times = {key: [] for key, _ in variants}
                    t_ref, out = [], {}
                    for _ in range(a.repeat):
                        t_ref.append(reference(mesh)[0])
                        for key, kw in variants:
                            t = time.perf_counter()
                            out[key] = optimal.smallest_eigenpairs(L, M, labels, candidate=cand, **kw)
                            times[key].append(time.perf_counter() - t)
                    ref, d = min(t_ref), M.diagonal()
                    x0 = out["default"][0]
                    for key, _ in variants:
                        x, lam, info = out[key]
                        s = info["retarget"]
                        rows.append([name, on, f"{len(x):,}", th, key, harness.fmt(ref), harness.fmt(min(times[key])),
                                     f"{min(times[key]) / ref:.2f}", f"{min(times[key]) / min(times['default']):.2f}",
                                     info["iterations"], "—" if s is None else f"{s:.4g}", f"{lam[0]:.12f}",
                                     f"{abs(np.vdot(x0, d * x)):.9f}"])
                        print("  " + " | ".join(map(str, rows[-1])) + f"  [{harness.load_average()}]", flush=True)
    print()
    print(f"Eigen-solver variants, set-up + iteration, best of {a.repeat} ({harness.load_average()})")
    harness.print_table(["mesh", "field", "rows", "threads", "variant", "cholespy ref (s)", "time (s)", "× ref",
                         "× default", "iterations", "σ (re-target)", "λ", "overlap with default"], rows)


if __name__ == "__main__":
    main()
