"""Benchmark: building the intrinsic Delaunay triangulation against our log-map set-up and libigl.

Rows (each side in a fresh process, one thread, best of ``--repeat``, the same run):

* ``idt``: ``torsion.intrinsic_delaunay(mesh)`` on a ``Mesh`` already built from the arrays
  (mollification, flips, signposts: the build), then, timed apart, ``.mesh``
  (``Mesh.from_lengths``), ``trace_edges()`` (lazy) and ``locate`` of every input face's
  barycentre;
* ``logmap``: our log-map set-up on the same prebuilt ``Mesh``: ``VectorHeatSolver(mesh).setup()``
  and the first ``log_map`` (default strategy) — the denominator of the target ratio;
* ``igl``: libigl's ``intrinsic_delaunay_triangulation(l, F)`` (flips only, no correspondence),
  lengths from ``igl.edge_lengths`` not timed.

The ratio is idt build / logmap (target ≤ 0.3 from 20k to 1.3M faces, issue 18).  Peak memory
is each worker's peak resident set (``ru_maxrss``, the mesh arrays included).

    python benchmarks/bench_intrinsic.py [--meshes ico5,camelhead.off,...] [--repeat 3] [--json FILE]
    python benchmarks/bench_intrinsic.py --quality [--meshes ...]     # the quality table (no clocks)

The quality table, per mesh: flips, rounds, δ, two edges between the same vertices, interior
edges with a negative circumcentric dual area (input → intrinsic; boundary edges apart, they do
not flip), the agreement of the intrinsic Delaunay cotan Laplacian with libigl's
``intrinsic_delaunay_cotmatrix``, and the signpost checks of the traced edges (end point, end
direction, 3-D length of the trace against the intrinsic length).

Meshes: ``ico5`` … ``ico8`` (jittered icospheres, see ``harness.py``), files of ``../shared/meshes``,
and ``NAME+loopK`` — the shared mesh NAME after K Loop subdivisions (``igl.loop``; e.g.
``camelhead.off+loop2`` has 363k faces, ``+loop3`` 1.45M).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_MESHES = ("chassis-upright.off,spot.obj,ico5,camelhead.off,bumpy-cube.obj,mountain.obj,ico6,"
                  "camelhead.off+loop2,ico7,fertility.off+loop3,camelhead.off+loop3,ico8")


mesh_arrays = harness.mesh_arrays          # harness names and NAME+loopK


def worker(res_file: str, tool: str, name: str) -> None:
    import numpy as np

    V, F = mesh_arrays(name)
    res = {"tool": tool, "mesh": name, "nV": len(V), "nF": len(F)}
    warnings.simplefilter("ignore")
    if tool == "igl":
        import igl
        l = igl.edge_lengths(V, F)
        t0 = time.perf_counter()
        lo, Fo, *_ = igl.intrinsic_delaunay_triangulation(l, F)
        res["build"] = time.perf_counter() - t0
    else:
        import torsion
        harness.prepare_torsion()
        mesh = torsion.Mesh(V, F)
        if tool == "idt":
            t0 = time.perf_counter()
            it = torsion.intrinsic_delaunay(mesh)
            t1 = time.perf_counter()
            it.mesh
            t2 = time.perf_counter()
            tr = it.trace_edges()
            t3 = time.perf_counter()
            it.locate(np.arange(mesh.nF), np.full((mesh.nF, 3), 1.0 / 3.0))
            t4 = time.perf_counter()
            res.update(build=t1 - t0, mesh=t2 - t1, trace=t3 - t2, locate=t4 - t3, flips=it.n_flips,
                       rounds=it.rounds, mollified_by=it.mollified_by, delaunay=it.is_delaunay,
                       traced=int(len(tr.traced)), crossings=int(len(tr.crossing_edge)),
                       end_error=float(tr.end_error.max() / mesh.mean_edge_length))
        else:
            from torsion.heat import VectorHeatSolver
            s = int(np.argmin(np.linalg.norm(V - V.mean(0), axis=1)))
            t0 = time.perf_counter()
            solver = VectorHeatSolver(mesh, intrinsic=False).setup()
            solver.log_map(s)
            res["build"] = time.perf_counter() - t0
    res["peak_gib"] = harness.peak_gib()
    harness.write_result(res_file, res)


QUALITY_MESHES = ("chassis-upright.off,spot.obj,lilium.obj,fertility.off,eight.off,airplane.obj,ico5,"
                  "camelhead.off,bumpy-cube.obj,mountain.obj")


def quality(names, json_path=None) -> None:
    import igl
    import numpy as np

    import torsion
    from torsion import dec
    warnings.simplefilter("ignore")
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
    rows, table, rtable = [], [], []
    for name in names:
        V, F = mesh_arrays(name)
        m = torsion.Mesh(V, F, name=name)
        it = torsion.intrinsic_delaunay(m)
        im = it.mesh
        neg = []
        for mesh in (m, im):
            A = dec.dual_quantities(mesh, "circumcentric").A_star
            b = mesh.is_boundary_edge
            neg.append((int((A[~b] < 0).sum()), int((A[b] < 0).sum())))
        Li = igl.cotmatrix_intrinsic(it.lengths[it.edges][:, [1, 2, 0]], np.asarray(it.F))
        Lr = igl.intrinsic_delaunay_cotmatrix(V, F)[0]
        lib = float(abs(Li - Lr).max() / abs(Lr).max())
        tr = it.trace_edges()
        seg = np.linalg.norm(np.diff(tr.nodes, axis=0), axis=1)
        no = tr.node_offsets
        keep = np.ones(len(seg), bool)
        keep[no[1:-1] - 1] = False
        L3 = np.bincount(np.repeat(np.arange(it.nE), np.diff(no) - 1), weights=seg[keep], minlength=it.nE)
        len_err = float((np.abs(L3 - it.lengths) / it.lengths).max())
        st = it.stats
        # boundary refinement (refine_boundary=True): counts, and clocks against the flip-only iDT
        # in this process (one thread, best of 3)
        t_idt, t_ref = [], []
        for _ in range(3):
            t0 = time.perf_counter()
            torsion.intrinsic_delaunay(m)
            t1 = time.perf_counter()
            R = torsion.intrinsic_delaunay(m, refine_boundary=True)
            t_ref.append(time.perf_counter() - t1)
            t_idt.append(t1 - t0)
        Ar = dec.dual_quantities(R.mesh, "circumcentric").A_star
        br = R.mesh.is_boundary_edge
        neg_ref = (int((Ar[~br] < 0).sum()), int((Ar[br] < 0).sum()))
        trr = R.trace_edges()
        ref = dict(boundary_edges=int(m.is_boundary_edge.sum()), inserted=R.n_inserted, split_rounds=R.split_rounds,
                   neg_refined=neg_ref, idt_s=min(t_idt), refined_s=min(t_ref),
                   refined_end=float(trr.end_error.max() / m.mean_edge_length))
        r = dict(mesh=name, faces=m.nF, flips=it.n_flips, rounds=it.rounds, delta=it.mollified_by,
                 multi=st["multi_edges"], neg_in=neg[0], neg_idt=neg[1], libigl=lib,
                 end=float(tr.end_error.max() / m.mean_edge_length), angle=float(tr.angle_error.max()),
                 length=len_err, delaunay=it.is_delaunay, **ref)
        rows.append(r)
        table.append([name, f"{m.nF:,}", it.n_flips, it.rounds, f"{it.mollified_by:.2g}", st["multi_edges"],
                      f"{neg[0][0]} → {neg[1][0]}", f"{neg[0][1]} → {neg[1][1]}", f"{lib:.1e}",
                      f"{r['end']:.1e}", f"{r['angle']:.1e}", f"{len_err:.1e}"])
        rtable.append([name, f"{m.nF:,}", f"{ref['boundary_edges']:,}", ref["inserted"], ref["split_rounds"],
                       f"{neg[1][1]} → {neg_ref[1]}", f"{neg_ref[0]}", f"{ref['refined_end']:.1e}",
                       f"{ref['idt_s']:.3f}", f"{ref['refined_s']:.3f}", f"{ref['refined_s'] / ref['idt_s']:.2f}"])
        print(f"  {name}: done", flush=True)
    print()
    print("Intrinsic Delaunay triangulations: quality (no clocks)")
    harness.print_table(["mesh", "faces", "flips", "rounds", "δ", "multi-edges",
                         "negative circumcentric dual areas, interior (input → iDT)", "boundary (input → iDT)",
                         "‖L − L_libigl‖ / ‖L_libigl‖ (max)", "trace end error (mean edges)",
                         "trace end direction (rad)", "3-D trace length vs ℓ (rel.)"], table)
    print()
    print(f"Boundary refinement (refine_boundary=True; clocks: one thread, best of 3, this process; "
          f"load average {os.getloadavg()[0]:.1f})")
    harness.print_table(["mesh", "faces", "boundary edges", "inserted vertices", "split rounds",
                         "negative boundary dual areas (iDT → refined)", "negative interior (refined)",
                         "trace end error (refined)", "iDT (s)", "iDT + refinement (s)", "ratio"], rtable)
    harness.save_json(json_path, rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    ap.add_argument("--quality", action="store_true", help="the quality table instead of the clocks")
    ap.add_argument("--worker", nargs=3, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(*a.worker)
        return
    if a.quality:
        quality((a.meshes or QUALITY_MESHES).split(","), a.json)
        return
    a.meshes = a.meshes or DEFAULT_MESHES
    print(harness.load_average(), flush=True)
    rows, table = [], []
    for name in a.meshes.split(","):
        V, F = mesh_arrays(name)
        got = {}
        for tool in ("idt", "logmap", "igl"):
            runs = harness.run_worker(__file__, [tool, name], 1, a.repeat)
            got[tool] = harness.best(runs, ["build", "mesh", "trace", "locate", "peak_gib"])
            r = got[tool]
            print(f"  {name} ({len(F):,} faces) {tool:6s} " + (f"build {r['build']:.4f} s, peak {r['peak_gib']:.2f} GiB"
                                                                if "error" not in r else f"FAILED: {r['error']}")
                  + f"  [{harness.load_average()}]", flush=True)
        i, lm, ig = got["idt"], got["logmap"], got["igl"]
        rows.append(dict(mesh=name, faces=len(F), repeats=a.repeat, idt=i, logmap=lm, igl=ig, load=os.getloadavg()))
        if "error" not in i and "error" not in lm:
            table.append([name, f"{len(F):,}", i["flips"], i["rounds"], harness.fmt(i["build"], ".4f"),
                          harness.fmt(lm["build"], ".4f"), harness.fmt(i["build"] / lm["build"], ".2f"),
                          harness.fmt(ig.get("build"), ".4f"),
                          harness.fmt(i["build"] / ig["build"], ".2f") if "build" in ig else "–",
                          harness.fmt((i["build"] + i["mesh"]) / lm["build"], ".2f"),
                          harness.fmt(i["mesh"], ".4f"), harness.fmt(i["trace"], ".4f"), harness.fmt(i["locate"], ".4f"),
                          f"{i['peak_gib']:.2f} / {lm['peak_gib']:.2f}", f"{i['end_error']:.1e}"])
        harness.save_json(a.json, rows)
    print()
    print(f"Intrinsic Delaunay build vs our log-map set-up and libigl (one thread, best of {a.repeat}; "
          f"{harness.load_average()})")
    harness.print_table(["mesh", "faces", "flips", "rounds", "iDT build (s)", "log-map set-up (s)", "ratio",
                         "libigl iDT (s)", "ours / libigl", "ratio with .mesh", ".mesh (s)", "trace_edges (s)",
                         "locate nF (s)",
                         "peak iDT / log map (GiB)", "max trace end error (mean edges)"], table)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
