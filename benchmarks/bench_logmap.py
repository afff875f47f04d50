"""Benchmark: vector heat log map against potpourri3d, set-up + first query and a second query.

Sides (each in a fresh process, one and then two threads, best of ``--repeat``):

* potpourri3d ``MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False)`` +
  ``compute_log_map(s, strategy="VectorHeat")`` (its set-up happens in the constructor and the
  first call), then ``compute_log_map(s2, ...)`` from another vertex;
* torsion: ``VectorHeatSolver(Mesh(V, F))`` + ``log_map(s, strategy="vector_heat")`` (validation, topology, assembly,
  factorisations, first query), then ``log_map(s2)``.

Both clocks start from the arrays (V, F); imports are done before.  The table gives the best
times, the ratios ours / potpourri3d measured in the same run, both processes' peak resident
memory, and the agreement of the two log maps (median relative distance difference, median
angle difference after aligning the tangent bases at the source; target ≤ 1e-9).

    OPENBLAS_NUM_THREADS is set by the harness: python benchmarks/bench_logmap.py \
        [--meshes ico3,ico5,spot.obj] [--threads 1,2] [--repeat 3] [--repeat-large 1] [--json FILE]

The first query's columns also give, from the process's own counters, the minor page faults and
the system CPU time of each side's first query (fresh memory faulted in: ~3 µs a page in this
virtual machine) and our time inside CHOLMOD's analyse / factorise / solve calls — the parts a
faster pipeline around the solves cannot remove.

Targets (issue 11): first ≤ 1.0× potpourri3d below 10k faces, ≤ 0.5× from 10k to 1.3M faces;
second ≤ 1.0× potpourri3d's second; peak memory ≤ potpourri3d's.

``--intrinsic`` (issue 18): both sides on the intrinsic Delaunay triangulation — potpourri3d's
default ``MeshVectorHeatSolver(V, F)`` (``use_intrinsic_delaunay=True``) against ours,
``VectorHeatSolver(Mesh(V, F))`` (``intrinsic=True``: mollification, flips with signposts, the
input frames' rotation, assembly, factorisations, first query; results in the input's frames) —
and a third side, ours with ``intrinsic=False`` (today's), for the peak-memory ratio.  Every
run is its own process (the peak resident memory is that process's ``ru_maxrss``).  Targets:
first ≤ 0.5× potpourri3d's from 10k faces, ≤ 1.0× below; peak memory at 1.3M faces ≤ 1.3× the
``intrinsic=False`` run's.  ``NAME+loopK`` names a shared mesh after K Loop subdivisions.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_MESHES = ("ico3,chassis-upright.off,ico4,spot.obj,lilium.obj,fertility.off,eight.off,airplane.obj,"
                  "ico5,camelhead.off,bumpy-cube.obj,mountain.obj,ico6,ico7,ico8")


def _sources(V):
    import numpy as np
    s1 = int(np.argmin(np.linalg.norm(V - V.mean(0), axis=1)))
    return s1, (s1 + len(V) // 2) % len(V)


def worker(res_file: str, tool: str, name: str, log_file: str) -> None:
    import numpy as np

    V, F = harness.mesh_arrays(name)
    s1, s2 = _sources(V)
    res = {"tool": tool, "mesh": name, "nV": len(V), "nF": len(F)}
    import resource

    def usage():
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_minflt, r.ru_stime

    clock = None
    if tool.startswith("pp3d"):
        import potpourri3d as pp3d
        u0 = usage()
        t0 = time.perf_counter()
        solver = pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=tool == "pp3d-idt")
        log1 = solver.compute_log_map(s1, strategy="VectorHeat")
        t1 = time.perf_counter()
        u1 = usage()
        solver.compute_log_map(s2, strategy="VectorHeat")
        t2 = time.perf_counter()
        bx, _, bn = solver.get_tangent_frames()
        np.save(log_file + ".frame.npy", np.stack([bx[s1], bn[s1]]))
    else:
        import torsion
        from torsion.heat import VectorHeatSolver
        warnings.simplefilter("ignore")
        harness.prepare_torsion()
        clock = harness.CholmodClock()
        u0 = usage()
        t0 = time.perf_counter()
        mesh = torsion.Mesh(V, F)
        solver = VectorHeatSolver(mesh, intrinsic=tool == "torsion-idt")
        log1 = solver.log_map(s1, strategy="vector_heat")       # like for like with pp3d's VectorHeat
        t1 = time.perf_counter()
        u1 = usage()
        solver.log_map(s2, strategy="vector_heat")
        t2 = time.perf_counter()
        res["strategy"] = getattr(solver, "strategy", None)
    res.update(first=t1 - t0, second=t2 - t1, peak_gib=harness.peak_gib(),
               first_faults=u1[0] - u0[0], first_sys=u1[1] - u0[1],      # minor page faults, system CPU s
               first_cholmod=clock.seconds if clock is not None and clock.available else None,
               first_cholmod_faults=clock.faults if clock is not None and clock.available else None)
    np.save(log_file, log1)
    harness.write_result(res_file, res)


def compare(name: str, ours_file: str, pp_file: str):
    """(median relative distance difference, median angle difference in degrees)."""
    import numpy as np

    import torsion
    from torsion import laplacian as lap
    warnings.simplefilter("ignore")
    V, F = harness.mesh_arrays(name)
    mesh = torsion.Mesh(V, F)
    s = _sources(V)[0]
    a, b = np.load(ours_file), np.load(pp_file)
    bx, bn = np.load(pp_file + ".frame.npy")
    E = mesh.E
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    at_i, at_j = np.flatnonzero(E[:, 0] == s), np.flatnonzero(E[:, 1] == s)
    nbr = np.concatenate([E[at_i, 1], E[at_j, 0]])
    ang = np.concatenate([th_ij[at_i], th_ji[at_j]])
    d = mesh.V[nbr] - mesh.V[s]
    d -= np.outer(d @ bn, bn)
    phi = ang[np.argmax((d @ bx) / np.linalg.norm(d, axis=1))]
    za = (a[:, 0] + 1j * a[:, 1]) * np.exp(-1j * phi)
    zb = b[:, 0] + 1j * b[:, 1]
    ok = (np.abs(zb) > 1e-12 * np.abs(zb).max()) & np.isfinite(za)
    rel = float(np.median(np.abs(np.abs(za[ok]) - np.abs(zb[ok])) / np.abs(zb[ok])))
    dang = float(np.degrees(np.median(np.abs(np.angle(za[ok] * np.conj(zb[ok]))))))
    return rel, dang


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--repeat-large", type=int, default=1, help="repeats for meshes over 1M faces")
    ap.add_argument("--trees", default=None, help="name=path,... torsion trees to compare (default: this one)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--intrinsic", action="store_true",
                    help="both sides on the intrinsic Delaunay triangulation (potpourri3d's default), and ours "
                         "with intrinsic=False for the memory ratio")
    ap.add_argument("--worker", nargs=4, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(*a.worker)
        return
    trees = harness.parse_trees(a.trees)
    print(f"trees: {trees}; {harness.load_average()}", flush=True)
    tools = ["pp3d"] + list(trees) + (["input"] if a.intrinsic else [])
    rows, table = [], []
    tmp = tempfile.mkdtemp(prefix="bench_logmap_")
    for name in a.meshes.split(","):
        V, F = harness.mesh_arrays(name)
        rep = a.repeat_large if len(F) > 1_000_000 else a.repeat
        for th in map(int, a.threads.split(",")):
            got = {}
            for tool in tools:
                log = os.path.join(tmp, f"{tool}_{name}_{th}.npy")
                kind = ("pp3d" if tool == "pp3d" else "torsion") + ("-idt" if a.intrinsic and tool != "input" else "")
                runs = harness.run_worker(__file__, [kind, name, log], th, rep, tree=trees.get(tool))
                got[tool] = harness.best(runs, ["first", "second", "peak_gib", "first_faults", "first_sys", "first_cholmod",
                                                   "first_cholmod_faults"])
                got[tool]["log"] = log
                r = got[tool]
                print(f"  {name} ({len(F):,} faces) {th} thread(s) {tool:8s} "
                      + (f"first {r['first']:.4f} s, second {r['second']:.4f} s, peak {r['peak_gib']:.2f} GiB"
                         if "error" not in r else f"FAILED: {r['error']}")
                      + f"  [{harness.load_average()}]", flush=True)
            p = got["pp3d"]
            for tree in trees:
                o = got[tree]
                ok = "error" not in p and "error" not in o
                rel = dang = None
                if ok:
                    try:
                        rel, dang = compare(name, o["log"], p["log"])
                    except Exception as exc:                     # accuracy is reported, not fatal
                        print(f"  compare failed: {exc}")
                base = got.get("input", {})
                mem = o["peak_gib"] / base["peak_gib"] if ok and base.get("peak_gib") else None
                rows.append(dict(mesh=name, faces=len(F), threads=th, repeats=rep, tree=tree, pp3d=p, torsion=o,
                                 rel=rel, angle=dang, load=os.getloadavg(), input=base or None, memory_ratio=mem))
                if ok:
                    table.append([name, f"{len(F):,}", th, tree, rep, harness.fmt(p["first"]),
                                  harness.fmt(o["first"]), harness.fmt(o["first"] / p["first"], ".2f"),
                                  harness.fmt(p["second"], ".4f"), harness.fmt(o["second"], ".4f"),
                                  harness.fmt(o["second"] / p["second"], ".2f"),
                                  f"{p['peak_gib']:.2f} / {o['peak_gib']:.2f}", harness.fmt(rel, ".1e"),
                                  harness.fmt(dang, ".1e"), o.get("strategy") or "–",
                                  f"{p.get('first_faults', '–')} / {o.get('first_faults', '–')}",
                                  f"{harness.fmt(p.get('first_sys'), '.3f')} / {harness.fmt(o.get('first_sys'), '.3f')}",
                                  harness.fmt(o.get("first_cholmod"), ".3f"),
                                  f"{o.get('first_cholmod_faults', '–')}"]
                                 + ([f"{base.get('peak_gib', float('nan')):.2f}", harness.fmt(mem, ".2f")]
                                    if a.intrinsic else []))
            harness.save_json(a.json, rows)
    print()
    what = "both on the intrinsic Delaunay triangulation" if a.intrinsic else "both on the input triangulation"
    print(f"Log map, torsion vs potpourri3d VectorHeat, {what} (best of the repeats; {harness.load_average()})")
    harness.print_table(["mesh", "faces", "threads", "tree", "best of", "pp3d first (s)", "ours first (s)", "ratio",
                         "pp3d second (s)", "ours second (s)", "ratio", "peak pp3d / ours (GiB)",
                         "median rel. dist. diff", "median angle diff (°)", "strategy",
                         "first: page faults pp3d / ours", "first: system CPU pp3d / ours (s)",
                         "first: ours in CHOLMOD (s)", "first: our page faults inside CHOLMOD"]
                        + (["peak intrinsic=False (GiB)", "peak ratio iDT / input"] if a.intrinsic else []), table)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
