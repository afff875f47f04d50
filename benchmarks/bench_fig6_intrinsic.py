"""Benchmark (accuracy): Fig. 6 on intrinsic Delaunay jittered spheres (issue 18).

On jittered icospheres (``--jitters``, ``--seeds``, ``--levels``) the minimal-torsion trivial
connection with reference α^LC (barycentric and circumcentric dual, cotan ⋆1, with and without the
torsion potential) is solved on the input triangulation and on its intrinsic Delaunay
triangulation (``torsion.apps.fig6``, ``--intrinsic``), and its parallel field compared with the
analytic sphere field on the 30° patch (L∞ angle error):

* input, at circumcentres / at barycentres (the paper's study);
* iDT, at the intrinsic faces' circumcentres located on the input surface;
* iDT drop-in: the field moved onto the input faces, at their barycentres.

Orders are least-squares slopes of log(error) against log(h) over every (seed, level) point
(all levels, and the finest three); the per-dual-edge α^LC errors against the exact transport
come with them.  Writes ``benchmarks/results/fig6_intrinsic.{txt,json}`` and the picture
``docs/figures/fig6_intrinsic.png`` (median over seeds, min–max band).

    python benchmarks/bench_fig6_intrinsic.py [--levels 2 3 4 5 6] [--jitters 0.25 0.3] [--seeds 0 1 2]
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
import numpy as np  # noqa: E402

KEYS = ("levi_civita", "levi_civita+f", "hinge", "hinge+f")


def summary(rows, conn_rows, levels) -> tuple[str, list]:
    from torsion.apps.fig6 import least_squares_order

    fine = sorted(levels)[-3:]
    out, lines = [], []
    groups = dict.fromkeys((r["jitter"], r["variant"]) for r in rows)
    lines.append("L∞ angle error (rad) on the 30° patch, median over seeds per level; orders: least-squares slope "
                 "over all (seed, level) points (all levels | finest three), and the range of per-seed slopes")
    w = max(len(v) for _, v in groups)
    head = " ".join(f"{'L' + str(l):>9}" for l in sorted(levels))
    for key in ("levi_civita", "levi_civita+f"):
        lines.append("")
        lines.append(f"{'jitter':>6} {'variant (' + key + ')':>{w}} {head} {'order':>6} {'fine':>6} {'seeds':>11}")
        for jit, v in groups:
            rs = [r for r in rows if r["jitter"] == jit and r["variant"] == v]
            med = {l: float(np.median([r[key] for r in rs if r["level"] == l])) for l in sorted(levels)}
            o_all = least_squares_order(rs, key)
            o_fine = least_squares_order([r for r in rs if r["level"] in fine], key)
            per_seed = [least_squares_order([r for r in rs if r["seed"] == s], key)
                        for s in sorted(set(r["seed"] for r in rs))]
            lines.append(f"{jit:6.2f} {v:>{w}} " + " ".join(f"{med[l]:9.2e}" for l in sorted(levels))
                         + f" {o_all:6.2f} {o_fine:6.2f} {min(per_seed):5.2f}–{max(per_seed):4.2f}")
            out.append({"jitter": jit, "variant": v, "key": key, "median_per_level": med, "order": o_all,
                        "order_finest3": o_fine, "order_per_seed": per_seed,
                        "star": rs[0]["star"], "dual": rs[0]["dual"], "triangulation": rs[0]["triangulation"],
                        "sample": rs[0]["sample"]})
    lines.append("")
    lines.append("per-dual-edge error of α^LC against the exact Levi-Civita transport along the lifted dual edges "
                 "(all interior edges), median over seeds; order: least-squares slope")
    lines.append(f"{'jitter':>6} {'triangulation':>13} {'dual':>13} {'error':>8} {head} {'order':>6}")
    for jit, tri, dual in dict.fromkeys((r["jitter"], r["triangulation"], r["dual"]) for r in conn_rows):
        rs = [r for r in conn_rows if (r["jitter"], r["triangulation"], r["dual"]) == (jit, tri, dual)]
        for key in ("lc_rms", "lc_max", "hinge_rms"):
            med = {l: float(np.median([r[key] for r in rs if r["level"] == l])) for l in sorted(levels)}
            o = least_squares_order(rs, key)
            lines.append(f"{jit:6.2f} {tri:>13} {dual:>13} {key:>8} " + " ".join(f"{med[l]:9.2e}" for l in sorted(levels))
                         + f" {o:6.2f}")
            out.append({"jitter": jit, "triangulation": tri, "dual": dual, "key": key, "median_per_level": med,
                        "order": o})
    return "\n".join(lines), out


def _plot(fig6, rows, conn_rows, jitters, seeds, path):
    jit = max(jitters)
    fig6.plot_intrinsic([r for r in rows if r["jitter"] == jit], path, [r for r in conn_rows if r["jitter"] == jit],
                        title=f"Fig. 6 on jittered icospheres (jitter {jit:g}, seeds {seeds}; median, min–max band): "
                              "input vs intrinsic Delaunay, cotan ⋆1, LC-based")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    harness.sweep_arguments(ap, "fig6_intrinsic.png")
    a = ap.parse_args(argv)
    if a.replot:
        import json

        from torsion.apps import fig6
        d = json.loads((Path(a.out) / "fig6_intrinsic.json").read_text(encoding="utf-8"))
        _plot(fig6, d["rows"], d["connection_rows"], d["jitters"], d["seeds"], a.figure)
        return
    from tqdm import tqdm

    from torsion.apps import fig6
    from torsion.mesh import TorsionWarning
    warnings.simplefilter("ignore", TorsionWarning)
    harness.prepare_torsion()
    load0 = harness.load_average()
    print(load0, flush=True)
    variants = [fig6.Variant("cotan", sample, dual, tri) for dual in ("barycentric", "circumcentric")
                for sample in ("dual", "barycenter") for tri in ("input", "intrinsic")]
    rows, conn_rows = [], []
    t0 = time.perf_counter()
    for jit in tqdm(a.jitters, desc="jitter"):
        for seed in tqdm(a.seeds, desc="seed", leave=False):
            rows += fig6.convergence(tuple(a.levels), variants, jitter=jit, seed=seed)
            conn_rows += fig6.connection_convergence(tuple(a.levels), jitter=jit, seed=seed)
    seconds = time.perf_counter() - t0
    text, agg = summary(rows, conn_rows, a.levels)
    load1 = harness.load_average()
    header = (f"Fig. 6 on intrinsic Delaunay jittered spheres: jitters {a.jitters}, seeds {a.seeds}, levels {a.levels}; "
              f"{seconds:.0f} s\n{load0} (start), {load1} (end)\n{harness.sweep_command('bench_fig6_intrinsic.py', a)}\n")
    files = harness.write_results(a.out, "fig6_intrinsic", header, text,
                                  {"levels": a.levels, "jitters": a.jitters, "seeds": a.seeds,
                                   "load_average": [load0, load1], "seconds": seconds,
                                   "summary": agg, "rows": rows, "connection_rows": conn_rows})
    _plot(fig6, rows, conn_rows, a.jitters, a.seeds, a.figure)
    print(header + "\n" + text)
    print(f"wrote {files[0]}, {files[1]}, {a.figure}")


if __name__ == "__main__":
    main()
