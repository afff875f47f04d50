"""Speed of the default log map (``strategy="spread_blend"``) against the hybrid and potpourri3d's
default log map, on the intrinsic Delaunay triangulation, in one process.

Sides (same process, one thread through threadpoolctl and ``OPENBLAS_NUM_THREADS=1``, best of
``--repeat`` per side; the clocks start from the arrays (V, F), imports done before):

* **ours default**: ``T = torsion.intrinsic.IntrinsicTriangulation(Mesh(V, F))``,
  ``S = VectorHeatSolver(T.mesh)``, ``S.log_map(s1)`` (set-up + first query), then
  ``S.log_map(s2)`` (second query);
* **ours hybrid**: the same with ``strategy="hybrid"`` (the previous default);
* **potpourri3d default**: ``MeshVectorHeatSolver(V, F)`` (intrinsic Delaunay on) +
  ``compute_log_map(s1)`` (its default strategy, ``"AffineLocal"``), then ``compute_log_map(s2)``;
  and, for context, the same with ``strategy="VectorHeat"``.

A side whose first run takes more than ``--slow`` seconds (60) runs once.  Ratios are ours / potpourri3d's default measured in the same run; the load average is printed
with the table.

    python benchmarks/bench_logmap_default.py [--meshes ico3,spot.obj,...] [--repeat 3] [--out DIR]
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
sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_MESHES = "ico3,chassis-upright.off,spot.obj,fertility.off,ico5,camelhead.off,mountain.obj,ico6,ico7"


def _sources(V):
    import numpy as np
    s1 = int(np.argmin(np.linalg.norm(V - V.mean(0), axis=1)))
    return s1, (s1 + len(V) // 2) % len(V)


def _ours(strategy):
    def run(V, F, s1, s2):
        import torsion
        from torsion.heat import VectorHeatSolver
        t0 = time.perf_counter()
        T = torsion.intrinsic.IntrinsicTriangulation(torsion.Mesh(V, F))
        S = VectorHeatSolver(T.mesh, intrinsic=False)
        S.log_map(s1, strategy=strategy)
        t1 = time.perf_counter()
        S.log_map(s2, strategy=strategy)
        return t1 - t0, time.perf_counter() - t1
    return run


def _pp3d(strategy):
    def run(V, F, s1, s2):
        import potpourri3d as pp3d
        t0 = time.perf_counter()
        P = pp3d.MeshVectorHeatSolver(V, F)
        (P.compute_log_map(s1) if strategy is None else P.compute_log_map(s1, strategy=strategy))
        t1 = time.perf_counter()
        (P.compute_log_map(s2) if strategy is None else P.compute_log_map(s2, strategy=strategy))
        return t1 - t0, time.perf_counter() - t1
    return run


SIDES = {"ours default (spread_blend)": _ours(None), "ours hybrid": _ours("hybrid"),
         "pp3d default (AffineLocal)": _pp3d(None), "pp3d VectorHeat": _pp3d("VectorHeat")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--slow", type=float, default=60.0, help="a side whose first run exceeds this many seconds "
                    "runs once (potpourri3d's AffineLocal from ~300k faces)")
    ap.add_argument("--out", default=None, help="write logmap_default.txt/.json there")
    ap.add_argument("--sides", default=",".join(SIDES), help="comma-separated sides (default: all)")
    ap.add_argument("--threads", type=int, default=1, help="threads on both sides (threadpoolctl; run with "
                    "OPENBLAS_NUM_THREADS set to the same number)")
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm
    harness.prepare_torsion()
    warnings.simplefilter("ignore")
    rows = []
    names = [x for x in args.meshes.split(",") if x]
    sides = {k: SIDES[k] for k in args.sides.split(",")}
    with threadpool_limits(args.threads):
        for name in tqdm(names, desc="meshes", file=sys.stderr):
            V, F = harness.mesh_arrays(name)
            s1, s2 = _sources(V)
            best = {}
            for rep in range(args.repeat):
                for side, run in sides.items():
                    if rep and best[side][0] > args.slow:
                        continue                      # one run of a side that takes minutes (stated)
                    a, b = run(V, F, s1, s2)
                    f0, f1 = best.get(side, (float("inf"), float("inf")))
                    best[side] = (min(f0, a), min(f1, b))
            rows.append({"mesh": name, "faces": int(len(F)), "load": os.getloadavg()[0],
                         **{f"{k} first": v[0] for k, v in best.items()},
                         **{f"{k} second": v[1] for k, v in best.items()}})
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)          # progress: one line per mesh
    pp = "pp3d default (AffineLocal)"
    if set(sides) != set(SIDES):
        print("\n".join(json.dumps(r) for r in rows))
        return
    head = ("| mesh | faces | " + " | ".join(f"{k}: first / second (s)" for k in SIDES) +
            " | default / pp3d default: first, second | default / hybrid: first, second | load |")
    nth = ("one thread" if args.threads == 1 else f"{args.threads} threads") + \
        f" (threadpoolctl, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')})"
    lines = [harness.load_average() + f"; {nth}, best of "
             f"{args.repeat} (once for a side whose first run took > {args.slow:g} s), same process", head, "|---|---|" + "---|" * (len(SIDES) + 3)]
    for r in rows:
        d = "ours default (spread_blend)"
        cells = " | ".join(f"{r[k + ' first']:.3f} / {r[k + ' second']:.3f}" for k in SIDES)
        lines.append(f"| {r['mesh']} | {r['faces']:,} | {cells} | "
                     f"{r[d + ' first'] / r[pp + ' first']:.2f}, {r[d + ' second'] / r[pp + ' second']:.2f} | "
                     f"{r[d + ' first'] / r['ours hybrid first']:.2f}, {r[d + ' second'] / r['ours hybrid second']:.2f} | "
                     f"{r['load']:.1f} |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        harness.write_results(args.out, "logmap_default", "", text, {"rows": rows})


if __name__ == "__main__":
    main()
