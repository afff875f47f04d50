"""Benchmark: trivial cross fields (n = 4, 8 singularities of index +1/4) against one sparse
Cholesky factor + solve (cholespy) of the cotan Laplacian of the same mesh.

Per mesh, in a fresh process (one and then two threads, best of ``--repeat``):

1. ``Mesh(V, F)`` (timed separately, not part of the solve),
2. *first solve* on the cold mesh: α^LC, the Hodge star, the Poisson matrix, its factorisation
   (or multigrid set-up), the 2g generator solves and the Poisson solve — all
   ``TrivialConnectionSolver(mesh, n=4).solve(singularities)`` does,
3. *re-solve* with 8 other singularities (the cached system is reused; best of 3 in-process),
4. the reference: ``cholespy.CholeskySolverD`` factor + one solve of −igl.cotmatrix with one
   vertex grounded (assembly not timed), in the same process.

    python benchmarks/bench_trivial.py [--meshes ico6,ico7,ico8] [--threads 1,2] [--repeat 3]

Targets (issue 11): first ≤ 0.5× the reference and re-solve ≤ 0.1× at 82k–1.3M faces.
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_MESHES = "ico5,fertility.off,bumpy-cube.obj,ico6,genus5,ico7,ico8"


def reference(V, F):
    """Seconds for one cholespy factor + solve of the grounded cotan Laplacian."""
    import igl
    import numpy as np
    import scipy.sparse as sp
    from cholespy import CholeskySolverD, MatrixType

    L = -igl.cotmatrix(V, F)
    A = sp.tril(L[1:, 1:], format="csc")
    A.sort_indices()
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    x = np.empty_like(b)
    t = time.perf_counter()
    s = CholeskySolverD(A.shape[0], A.indptr.astype(np.int32), A.indices.astype(np.int32),
                        np.ascontiguousarray(A.data), MatrixType.CSC)
    s.solve(b, x)
    return time.perf_counter() - t


def worker(res_file: str, name: str) -> None:
    import numpy as np

    import torsion
    from torsion.trivial import TrivialConnectionSolver, poincare_hopf_singularities
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    V, F = harness.mesh_arrays(name)
    t = time.perf_counter()
    mesh = torsion.Mesh(V, F)
    t_mesh = time.perf_counter() - t
    probe = torsion.Mesh(V, F)                       # its caches stay separate
    sing1 = poincare_hopf_singularities(probe, n=4)
    sing2 = poincare_hopf_singularities(probe, n=4, seed_vertex=int(np.argmin(V[:, 2])))
    del probe
    t = time.perf_counter()
    solver = TrivialConnectionSolver(mesh, n=4)
    r1 = solver.solve(sing1)
    t_first = time.perf_counter() - t
    t_re = []
    for _ in range(3):
        t = time.perf_counter()
        r2 = solver.solve(sing2)
        t_re.append(time.perf_counter() - t)
        sing1, sing2 = sing2, sing1
    resid = max(max(r1.residuals().values()), max(r2.residuals().values()))
    method = r1.method
    del r1, r2, solver, mesh
    t_ref = reference(V, F)
    harness.write_result(res_file, dict(mesh=name, nF=len(F), mesh_s=t_mesh, first=t_first, resolve=min(t_re),
                                        ref=t_ref, first_ratio=t_first / t_ref, resolve_ratio=min(t_re) / t_ref,
                                        residual=resid, method=method, peak_gib=harness.peak_gib()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--repeat-large", type=int, default=2, help="repeats for meshes over 1M faces")
    ap.add_argument("--trees", default=None, help="name=path,... torsion trees to compare (default: this one)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(*a.worker)
        return
    trees = harness.parse_trees(a.trees)
    print(f"trees: {trees}; {harness.load_average()}", flush=True)
    rows, table = [], []
    for name in a.meshes.split(","):
        V, F = harness.mesh_arrays(name)
        rep = a.repeat_large if len(F) > 1_000_000 else a.repeat
        for th, tree in [(th, tree) for th in map(int, a.threads.split(",")) for tree in trees]:
            r = harness.best(harness.run_worker(__file__, [name], th, rep, tree=trees[tree]),
                             ["mesh_s", "first", "resolve", "ref", "first_ratio", "resolve_ratio", "peak_gib"])
            if not harness.keep_row(rows, a.json, r, f"{name} {th} thread(s) {tree}", threads=th, tree=tree,
                                    repeats=rep):
                continue
            print(f"  {name} ({len(F):,} faces) {th} thread(s) {tree}: first {r['first']:.3f} s, re-solve "
                  f"{r['resolve']:.4f} s, ref {r['ref']:.3f} s  [{harness.load_average()}]", flush=True)
            table.append([name, f"{len(F):,}", th, tree, rep, harness.fmt(r["ref"]), harness.fmt(r["first"]),
                          harness.fmt(r["first_ratio"], ".2f"), harness.fmt(r["resolve"], ".4f"),
                          harness.fmt(r["resolve_ratio"], ".3f"), f"{r['residual']:.1e}", r["method"],
                          f"{r['peak_gib']:.2f}"])
    print()
    print(f"Trivial cross field (n = 4, 8 singularities) vs one cholespy factor+solve of the cotan Laplacian "
          f"(best of the repeats; ratios per run; {harness.load_average()})")
    harness.print_table(["mesh", "faces", "threads", "tree", "best of", "ref (s)", "first (s)", "first/ref",
                         "re-solve (s)", "re/ref", "max constraint residual", "method", "peak (GiB)"], table)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
