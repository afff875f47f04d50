"""Benchmark: the re-targeting cost model of ``torsion.optimal`` against measured times.

The optimal field's inverse iteration refactors at a shift near the smallest eigenvalue when a
cost model predicts a saving; the model reads no clock (so that the decision is deterministic):
one numeric factorisation costs ``REFACTOR_STEPS + flops / (REFACTOR_FLOPS_PER_ENTRY · nnz(factor))``
steps of the block-one iteration, from the symbolic analysis.  This script prints, per mesh, that
prediction beside the measured ratio (numeric factorisation, best of 3) / (one step of the
block-one iteration without re-targeting: its iteration time / its steps, best of 3), one thread.

    python benchmarks/bench_optimal_costmodel.py [--meshes ico4,ico5,genus5,ico6,ico7] [--on faces,vertices]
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="ico4,ico5,genus5,ico6,ico7")
    ap.add_argument("--on", default="faces,vertices")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    import scipy.sparse as sp

    import torsion
    from torsion import laplacian as lap, optimal
    from torsion.solvers import Analysis, default_shift
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    print(f"{harness.load_average()}", flush=True)
    rows = []
    for name in a.meshes.split(","):
        V, F = harness.mesh_arrays(name)
        m = torsion.Mesh(V, F)
        for on in a.on.split(","):
            L, M = lap.connection_laplacian(m, on=on, n=1)
            Md = M.diagonal()
            A0 = (L + sp.diags(default_shift(L, Md) * Md)).tocsr()
            an = Analysis(A0, "connection Laplacian", hermitian_check=False)
            t_f = []
            for _ in range(a.repeat):
                t = time.perf_counter()
                an.factor(A0, indefinite="raise")
                t_f.append(time.perf_counter() - t)
            labels = m.face_components if on == "faces" else m.vertex_components
            t_step, its = [], 0
            for _ in range(a.repeat):
                _, _, info = optimal.smallest_eigenpairs(L, M, labels, solver="direct", retarget=False)
                its = max(int(info["iterations"]), 1)
                t_step.append(info["solve_time"] / (its + 1))        # its + 1 solves (the last one tests η)
            pred = optimal.REFACTOR_STEPS + an.flops / (optimal.REFACTOR_FLOPS_PER_ENTRY * an.nnz_factor)
            meas = min(t_f) / min(t_step)
            rows.append([name, on, f"{L.shape[0]:,}", f"{an.nnz_factor:,}", f"{an.flops / an.nnz_factor:.0f}",
                         f"{min(t_f):.4f}", f"{min(t_step) * 1e3:.2f}", its, f"{meas:.2f}", f"{pred:.2f}",
                         f"{pred / meas:.2f}"])
            print("  " + " | ".join(map(str, rows[-1])), flush=True)
    print()
    print(f"Re-targeting cost model: numeric factorisation in steps of the block-one iteration, one thread "
          f"(best of {a.repeat}; {harness.load_average()})")
    harness.print_table(["mesh", "field", "rows", "nnz(factor)", "flops / nnz", "factor (s)", "step (ms)",
                         "steps", "measured factor/step", "predicted", "predicted / measured"], rows)


if __name__ == "__main__":
    main()
