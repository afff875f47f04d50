"""Benchmark: ``torsion.parametrize`` — seamless map + integer-grid map — against one sparse
Cholesky factor + solve (cholespy) of the cotan Laplacian of the same mesh, and against libigl's
least-squares conformal map on disk-topology meshes.

Per mesh, in a fresh process (one and then two threads, best of ``--repeat``):

1. ``Mesh(V, F)`` (timed separately),
2. *first*: ``parametrize(mesh, singularities=cones)`` on the cold mesh with Poincaré–Hopf cones
   (|4χ| of index ±1/4; none with boundary): trivial connection, log-scale, cut, seamless system
   and map, integer-grid map — everything,
3. *default*: ``parametrize(mesh)`` on a second cold copy of the mesh: the same with the default
   cones (the smoothest cross field's, spaced for the grid: one eigen-solve more),
4. *drag*: ``parametrize`` again after one cone moved to a neighbouring vertex, the caches of (2)
   warm (what the viewer's re-solve after a singularity drag costs; best of 3 in-process),
5. the references in the same process: cholespy factor + one solve of −igl.cotmatrix with one
   vertex grounded (assembly not timed), and ``igl.lscm`` with two pinned vertices (disk meshes).

    python benchmarks/bench_param.py [--meshes ico5,ico6,genus5,camelhead.off] [--threads 1,2] [--repeat 3]

Targets (issue 19): first ≤ 10 s at 80k faces, drag ≤ 1 s at 20k faces (one thread).
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402
from bench_trivial import reference  # noqa: E402

DEFAULT_MESHES = "ico5,ico6,genus5,spot.obj,fertility.off,camelhead.off,mountain.obj"


def lscm_seconds(V, F):
    """Seconds of igl.lscm with two far-apart boundary vertices pinned (None without one loop)."""
    import igl
    import numpy as np

    loops = igl.boundary_loop_all(F)
    if len(loops) != 1:
        return None
    b = np.asarray(loops[0])
    pin = np.array([b[0], b[len(b) // 2]], np.int64)
    bc = np.array([[0.0, 0.0], [1.0, 0.0]])
    t = time.perf_counter()
    igl.lscm(V, F, pin, bc)
    return time.perf_counter() - t


def worker(res_file: str, name: str) -> None:
    import numpy as np

    import torsion
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    V, F = harness.mesh_arrays(name)
    t = time.perf_counter()
    mesh = torsion.Mesh(V, F)
    t_mesh = time.perf_counter() - t
    cones = torsion.poincare_hopf_singularities(torsion.Mesh(V, F), n=4)
    t = time.perf_counter()
    p = torsion.parametrize(mesh, singularities=cones)
    t_first = time.perf_counter() - t
    st = p.stats
    # a drag: the first cone to a neighbouring vertex (the caches of the first solve stay warm)
    t_drag = None
    if cones:
        v0 = next(iter(cones))
        nb = mesh.E[(mesh.E == v0).any(axis=1)].ravel()
        nb = int(nb[(nb != v0) & ~mesh.is_boundary_vertex[nb]][0])
        moved = dict(cones)
        moved[nb] = moved.pop(v0)
        runs = []
        for _ in range(3):
            t = time.perf_counter()
            torsion.parametrize(mesh, singularities=moved)
            runs.append(time.perf_counter() - t)
            moved, cones = cones, moved
        t_drag = min(runs)
    mesh2 = torsion.Mesh(V, F)
    t = time.perf_counter()
    pd = torsion.parametrize(mesh2)
    t_default = time.perf_counter() - t
    sd = pd.stats
    del p, pd, mesh, mesh2
    t_ref = reference(V, F)
    t_lscm = lscm_seconds(V, F)
    harness.write_result(res_file, dict(
        mesh=name, nF=len(F), mesh_s=t_mesh, first=t_first, drag=t_drag, default=t_default, ref=t_ref,
        lscm=t_lscm, first_ratio=t_first / t_ref, cones=st["singularities"], cones_default=sd["singularities"],
        flips_first=st["flipped"], flips_default=sd["flipped"], flips_seamless=sd["flipped_seamless"],
        seam=max(st["seam_residual"], sd["seam_residual"]), integer=max(st["integer_residual"], sd["integer_residual"]),
        stages={k: round(v, 3) for k, v in st["timings"].items()}, peak_gib=harness.peak_gib()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(*a.worker)
        return
    print(harness.load_average(), flush=True)
    rows, table = [], []
    keys = ["mesh_s", "first", "drag", "default", "ref", "lscm", "first_ratio", "peak_gib"]
    for name in a.meshes.split(","):
        V, F = harness.mesh_arrays(name)
        for th in map(int, a.threads.split(",")):
            r = harness.best(harness.run_worker(__file__, [name], th, a.repeat), keys)
            if not harness.keep_row(rows, a.json, r, f"{name} {th} thread(s)", threads=th, repeats=a.repeat):
                continue
            print(f"  {name} ({len(F):,} faces) {th} thread(s): first {r['first']:.2f} s, drag "
                  f"{harness.fmt(r['drag'], '.2f')} s, default {r['default']:.2f} s, ref {r['ref']:.3f} s "
                  f"{r['stages']}  [{harness.load_average()}]", flush=True)
            table.append([name, f"{len(F):,}", th, a.repeat, r["cones"], harness.fmt(r["first"], ".2f"),
                          harness.fmt(r["drag"], ".2f"), f"{r['cones_default']}", harness.fmt(r["default"], ".2f"),
                          harness.fmt(r["ref"]), harness.fmt(r["first_ratio"], ".1f"), harness.fmt(r["lscm"]),
                          f"{r['flips_first']} / {r['flips_seamless']} / {r['flips_default']}",
                          f"{max(r['seam'], r['integer']):.0e}", f"{r['peak_gib']:.2f}"])
    print()
    print(f"parametrize (seamless + integer-grid map) vs one cholespy factor+solve of the cotan Laplacian and "
          f"igl.lscm (best of the repeats; {harness.load_average()})")
    harness.print_table(["mesh", "faces", "threads", "best of", "PH cones", "first (s)", "drag (s)", "default cones",
                         "default (s)", "ref (s)", "first/ref", "lscm (s)",
                         "flips: PH IGM / default seamless / default IGM", "max residual", "peak (GiB)"], table)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
