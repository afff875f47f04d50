"""Benchmark: eigen-solvers for the optimal face field on one factorisation, against one cholespy
factor + solve — the alternatives issue 20 asked to measure, in one process per mesh.

Per mesh (α^LC, n = 1, faces; the same L, M and mesh-derived start for every variant), one thread,
each variant timed end to end from (L, M) — symbolic analysis, numeric factorisation(s) and the
iteration — best of ``--repeat``, alternated:

* ``lanczos p=q``: shift-invert block Lanczos (:mod:`torsion.solvers.eigen`) with the first q
  columns of :func:`torsion.optimal.smooth_start_block` (q = 4: the default), re-targeting by the
  cost model (``rt``) or off;
* ``lobpcg b=q``: the block LOBPCG inverse iteration (the previous default, b = 1, with its
  re-targeting);
* ``arpack k=q``: SciPy's ``eigsh`` (complex Hermitian: ARPACK's znaupd) in shift-invert mode with
  ``OPinv`` = the same factor's solve, ``M``, σ = −ε, v0 = the first start column (deterministic),
  tol = 1e-6 (ARPACK's relative Ritz residual, the δ of the Lanczos variants), ncv as given.

Columns: wall time and CPU time of the process (the ratio of CPU times is the one to read on a
loaded machine), time ÷ the reference (cholespy factor + solve of M + h²L_cot on the same mesh,
measured in the same process), factor solves (columns), block steps, re-targeting shift, and
λ − λ_min (λ_min: the smallest λ over all variants) relative to λ_min.

``--costs``: instead, the Lanczos re-targeting cost model (``torsion.optimal``'s
``factor_cost`` = a numeric factorisation and ``solve_cost(c)`` = a c-column solve, both in
one-column solves, predicted from the symbolic analysis and ``BLOCK_SOLVE_COST``) beside the
measured ratios (best of ``--repeat``).

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_optimal_eigen.py [--meshes ico6,genus5,ico7] [--costs]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_VARIANTS = ("lanczos:4:rt", "lanczos:4:off", "lanczos:3:rt", "lanczos:2:rt", "lanczos:1:rt",
                    "lobpcg:1:rt", "lobpcg:2:rt", "lobpcg:3:rt", "arpack:1:20", "arpack:1:6", "arpack:2:8",
                    "arpack:3:10")


def problem(mesh):
    from torsion import laplacian as lap, optimal
    a, b, w, r = lap.dual_edge_terms(mesh, None, 1, None, "barycentric", "auto")
    L = lap.assemble_energy(mesh.nF, a, b, w, r)
    M = lap.mass_matrix(mesh, "faces")
    return L, M, mesh.face_components, optimal.smooth_start_block(mesh, 1, "faces"), \
        (lambda: optimal.tree_parallel_field(mesh.nF, a, b, r))


def run_variant(spec, L, M, labels, Z, cand):
    """(λ, solves, steps, retarget) of one variant (``kind:q:option``)."""
    import numpy as np
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from torsion import optimal
    from torsion.solvers import Analysis, default_shift, shifted_factor

    kind, q, opt = spec.split(":")
    q = int(q)
    if kind == "lanczos":
        _, lam, info = optimal.smallest_eigenpairs(L, M, labels, solver="direct", start=Z[:, :q],
                                                   retarget=(opt == "rt"))
        return float(lam.min()), info["solves"], info["iterations"], info["retarget"]
    if kind == "lobpcg":
        _, lam, info = optimal.smallest_eigenpairs(L, M, labels, solver="direct", method="lobpcg", block=q,
                                                   candidate=cand, retarget=(opt == "rt"))
        return float(lam.min()), info["solves"], info["iterations"], info["retarget"]
    # ARPACK through eigsh on the same factor
    Md = M.diagonal()
    A0 = (L + sp.diags(default_shift(L, Md) * Md)).tocsr()
    an = Analysis(A0, "connection Laplacian", hermitian_check=False)
    F, sigma = shifted_factor(L, Md, analysis=an, A0=A0)
    count = [0]

    def solve(b):
        count[0] += 1
        return F.solve(b, check=False)

    N = L.shape[0]
    op = spla.LinearOperator((N, N), matvec=solve, dtype=complex)
    w = spla.eigsh(L, k=q, M=sp.diags(Md).tocsr(), sigma=sigma, OPinv=op, which="LM", tol=1e-6,
                   ncv=min(int(opt), N - 1), v0=np.ascontiguousarray(Z[:, 0]), return_eigenvectors=False)
    return float(np.min(w.real)), count[0], None, None


def costs(names, repeat):
    """Predicted against measured factorisation and c-column solve costs, in one-column solves."""
    import numpy as np
    import scipy.sparse as sp

    import torsion
    from torsion import optimal
    from torsion.solvers import Analysis, default_shift, shifted_factor

    rows = []
    for name in names:
        V, F = harness.mesh_arrays(name)
        L, M, _, Z, _ = problem(torsion.Mesh(V, F))
        Md = M.diagonal()
        A0 = (L + sp.diags(default_shift(L, Md) * Md)).tocsr()
        an = Analysis(A0, "connection Laplacian", hermitian_check=False)
        Fac, _ = shifted_factor(L, Md, analysis=an, A0=A0)
        factor_cost = optimal.FACTOR_SOLVES + an.flops / (optimal.FACTOR_SOLVES_FLOPS_PER_ENTRY * max(an.nnz_factor, 1))

        def D(B):
            return Fac.solve(B, check=False)
        t1 = harness.best_of(lambda: D(Z[:, :1]), repeat)
        t_fac = harness.best_of(lambda: an.factor(A0, what="connection Laplacian"), repeat)
        row = [name, f"{len(F):,}", f"{t1 * 1e3:.1f}", f"{factor_cost:.1f}", f"{t_fac / t1:.1f}"]
        for c in (2, 3, 4):
            row += [f"{optimal.BLOCK_SOLVE_COST[c]:.2f}",
                    f"{harness.best_of(lambda: D(np.asfortranarray(Z[:, :c])), repeat) / t1:.2f}"]
        rows.append(row)
        print("  " + " | ".join(row) + f"  [{harness.load_average()}]", flush=True)
    print()
    print(f"Lanczos cost model, in one-column solves: predicted / measured (best of {repeat}, one thread, "
          f"{harness.load_average()})")
    harness.print_table(["mesh", "faces", "1-column solve (ms)", "factor pred.", "factor meas.", "2 cols pred.",
                         "2 cols meas.", "3 cols pred.", "3 cols meas.", "4 cols pred.", "4 cols meas."], rows)


def main(argv=None):
    from threadpoolctl import threadpool_limits

    import torsion
    from bench_optimal import reference

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="ico6,genus5,ico7")
    ap.add_argument("--variants", default=",".join(DEFAULT_VARIANTS))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    ap.add_argument("--costs", action="store_true", help="measure the re-targeting cost model instead")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    if a.costs:
        with threadpool_limits(limits=1):
            costs(a.meshes.split(","), a.repeat)
        return
    variants = a.variants.split(",")
    print(f"variants: {variants}; {harness.load_average()}", flush=True)
    table, rows = [], []
    with threadpool_limits(limits=1):
        for name in a.meshes.split(","):
            V, F = harness.mesh_arrays(name)
            mesh = torsion.Mesh(V, F)
            L, M, labels, Z, cand = problem(mesh)
            best = {v: float("inf") for v in variants}
            best_cpu = dict(best)
            out = {}
            t_ref = c_ref = float("inf")
            for _ in range(a.repeat):
                tr, cr = reference(torsion.Mesh(V, F))
                t_ref, c_ref = min(t_ref, tr), min(c_ref, cr)
                for v in variants:
                    t, c = time.perf_counter(), time.process_time()
                    out[v] = run_variant(v, L, M, labels, Z, cand)
                    best[v] = min(best[v], time.perf_counter() - t)
                    best_cpu[v] = min(best_cpu[v], time.process_time() - c)
            lmin = min(o[0] for o in out.values())
            for v in variants:
                lam, solves, steps, rt = out[v]
                rtx = "–" if rt is None else ("refused" if rt != rt else f"{rt:.6g}")
                table.append([name, f"{len(F):,}", v, f"{best[v]:.3f}", f"{best[v] / t_ref:.2f}",
                              f"{best_cpu[v]:.3f}", f"**{best_cpu[v] / c_ref:.2f}**", solves,
                              "–" if steps is None else steps, rtx, f"{(lam - lmin) / abs(lmin):.1e}"])
                rows.append(dict(mesh=name, variant=v, time=best[v], ref=t_ref, cpu=best_cpu[v], ref_cpu=c_ref,
                                 solves=solves, steps=steps,
                                 retarget=None if rt is None else float(rt), lam=lam))
                print("  " + " | ".join(map(str, table[-1])), flush=True)
            print(f"  {name}: reference {t_ref:.3f} s, CPU {c_ref:.3f} s  [{harness.load_average()}]", flush=True)
            harness.save_json(a.json, rows)
    print()
    print(f"Eigen-solvers for the optimal face field (analysis + factorisation + iteration) ÷ one cholespy "
          f"factor + solve, one thread, best of {a.repeat} ({harness.load_average()})")
    harness.print_table(["mesh", "faces", "variant", "time (s)", "÷ ref", "CPU (s)", "CPU ÷ ref", "solves", "steps",
                         "re-target σ",
                         "λ − λ_min (rel.)"], table)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
