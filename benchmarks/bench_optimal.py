"""Benchmark: Knöppel et al. 2013 optimal fields against one sparse Cholesky factor + solve, and
``torsion optimal`` end to end.

Per mesh, in a fresh process (one and then two threads, best of ``--repeat``):

* the reference: ``cholespy.CholeskySolverD`` factor + one solve of the scalar M + h²L_cot
  (h the mean edge length; assembly not timed) — "one Poisson solve" on that mesh;
* ``optimal_field(mesh, on="faces")`` end to end (α^LC, the dual connection Laplacian, the
  solver set-up, the eigen-solve; default tolerance; face fields default to the intrinsic
  Delaunay triangulation, whose construction and transfers are included), the same with
  ``intrinsic=False`` (the input's own faces: "faces (ext.)") and ``on="vertices"``.

``--cli MESH``: the wall time of ``python -m torsion optimal MESH --no-pictures`` (imports,
loading, two optimal fields and two stripe patterns; ``fig4``), and the same with pictures.

    python benchmarks/bench_optimal.py [--meshes ico6,genus5,ico7,ico8] [--threads 1,2] [--cli genus5]

Targets (issue 11): the face field ≤ 1.5× the reference at 82k–1.3M faces; ``torsion optimal``
on an 82k-face genus-5 mesh under 15 s.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

DEFAULT_MESHES = "ico5,fertility.off,camelhead.off,bumpy-cube.obj,ico6,genus5,ico7,ico8"


def reference(mesh):
    import numpy as np
    import scipy.sparse as sp
    from cholespy import CholeskySolverD, MatrixType

    from torsion import dec, laplacian as lap
    A = sp.tril(lap.mass_matrix(mesh, "vertices") + mesh.mean_edge_length ** 2 * dec.laplacian(mesh, "cotan"),
                format="csc")
    A.sort_indices()
    b = np.ones(A.shape[0])
    x = np.empty_like(b)
    t, c = time.perf_counter(), time.process_time()
    s = CholeskySolverD(A.shape[0], A.indptr.astype(np.int32), A.indices.astype(np.int32),
                        np.ascontiguousarray(A.data), MatrixType.CSC)
    s.solve(b, x)
    return time.perf_counter() - t, time.process_time() - c


def worker(res_file: str, name: str) -> None:
    import numpy as np

    import torsion
    from torsion import optimal
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    V, F = harness.mesh_arrays(name)
    mesh = torsion.Mesh(V, F)
    t_ref, c_ref = reference(mesh)
    out = dict(mesh=name, nF=len(F), ref=t_ref, ref_cpu=c_ref)
    for on, kw in (("faces", {}), ("faces_ext", dict(intrinsic=False)), ("vertices", {})):
        m = torsion.Mesh(V, F)                           # cold caches
        t, c = time.perf_counter(), time.process_time()
        res = optimal.optimal_field(m, on=on.split("_")[0], **kw)
        out[on] = time.perf_counter() - t
        out[on + "_cpu"] = time.process_time() - c
        out[on + "_ratio"] = out[on] / t_ref
        out[on + "_cpu_ratio"] = out[on + "_cpu"] / c_ref
        out[on + "_its"] = int(res.info["iterations"])
        out[on + "_solver"] = str(res.info["solver"]).split(" (")[0]
        out[on + "_eta"] = float(np.max(res.info["residual"]))
    out["peak_gib"] = harness.peak_gib()
    harness.write_result(res_file, out)


def cli(name: str, repeat: int, trees: dict, threads) -> None:
    path = harness.mesh_path(name)
    V, F = harness.mesh_arrays(name)
    rows = []
    for th in threads:
        times = {(tree, pictures): [] for tree in trees for pictures in (False, True)}
        cpu = {key: [] for key in times}
        for _ in range(repeat):                  # trees interleaved run by run: the same load for both
            for tree, tpath in trees.items():
                env = dict(os.environ, PYTHONPATH=tpath + os.pathsep + os.environ.get("PYTHONPATH", ""))
                for v in harness.THREAD_VARS:
                    env[v] = str(th)
                for pictures in (False, True):
                    with tempfile.TemporaryDirectory() as out:
                        cmd = [sys.executable, "-m", "torsion", "optimal", path, "--out", out]
                        if not pictures:
                            cmd.append("--no-pictures")
                        t, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
                        # cwd: a neutral folder, so that `python -m torsion` imports the tree on
                        # PYTHONPATH and not a torsion/ beside the current directory
                        p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=out)
                        times[tree, pictures].append(time.perf_counter() - t)
                        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                        cpu[tree, pictures].append(c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime)
                        if p.returncode != 0:
                            print(f"  torsion optimal failed: {p.stderr.strip().splitlines()[-1:]}")
        for (tree, pictures), ts in times.items():
            rows.append([name, f"{len(F):,}", th, tree, "yes" if pictures else "no", repeat, f"{min(ts):.2f}",
                         f"{min(cpu[tree, pictures]):.2f}"])
            print(f"  torsion optimal {name} {th} thread(s) {tree} pictures={pictures}: {min(ts):.2f} s "
                  f"(runs {', '.join(f'{t:.2f}' for t in ts)})  [{harness.load_average()}]", flush=True)
    print()
    print(f"`torsion optimal` end to end (wall and CPU time of the child, imports included; best of {repeat}; "
          f"{harness.load_average()})")
    harness.print_table(["mesh", "faces", "threads", "tree", "pictures", "best of", "wall (s)", "CPU (s)"], rows)


FIELDS = (("faces", "faces"), ("faces_ext", "faces ext."), ("vertices", "vertices"))


def _row(a, name, F, th, tree, rep, runs, rows, table) -> None:
    """The best of one tree's runs on one mesh: a JSON row and a table row."""
    keys = ["ref", "ref_cpu", "peak_gib"] + [f + x for f, _ in FIELDS for x in ("", "_cpu", "_ratio", "_cpu_ratio")]
    r = harness.best(runs, keys)
    if not harness.keep_row(rows, a.json, r, f"{name} {th} thread(s) {tree}", threads=th, tree=tree, repeats=rep):
        return
    print(f"  {name} ({len(F):,} faces) {th} thread(s) {tree}: ref {r['ref']:.3f} s (CPU {r['ref_cpu']:.3f} s), "
          + ", ".join(f"{t} {r[f]:.3f} s (CPU {r[f + '_cpu']:.3f} s)" for f, t in FIELDS)
          + f"  [{harness.load_average()}]", flush=True)
    row = [name, f"{len(F):,}", th, tree, rep, f"{harness.fmt(r['ref'])} / {harness.fmt(r['ref_cpu'])}"]
    for f, _ in FIELDS:
        row += [f"{harness.fmt(r[f])} / {harness.fmt(r[f + '_cpu'])}",
                f"{harness.fmt(r[f + '_ratio'], '.2f')} / **{harness.fmt(r[f + '_cpu_ratio'], '.2f')}**",
                f"{r[f + '_solver']}/{r[f + '_its']}"]
    table.append(row + [f"{r['peak_gib']:.2f}"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--repeat-large", type=int, default=1, help="repeats for meshes over 1M faces")
    ap.add_argument("--cli", default=None, help="time `torsion optimal` on this mesh instead")
    ap.add_argument("--trees", default=None, help="name=path,... torsion trees to compare (default: this one)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(*a.worker)
        return
    trees = harness.parse_trees(a.trees)
    print(f"trees: {trees}; {harness.load_average()}", flush=True)
    if a.cli:
        cli(a.cli, a.repeat, trees, list(map(int, a.threads.split(","))))
        return
    rows, table = [], []
    for name in a.meshes.split(","):
        V, F = harness.mesh_arrays(name)
        rep = a.repeat_large if len(F) > 1_000_000 else a.repeat
        for th in map(int, a.threads.split(",")):
            runs = {tree: [] for tree in trees}
            for _ in range(rep):                 # trees interleaved run by run: the same load for both
                for tree in trees:
                    runs[tree] += harness.run_worker(__file__, [name], th, 1, tree=trees[tree])
            for tree in trees:
                _row(a, name, F, th, tree, rep, runs[tree], rows, table)
    print()
    print(f"Optimal fields vs one cholespy factor+solve of M + h²L (wall / CPU time of the process, best "
          f"of the repeats; ratios per run, the CPU ratio in bold; {harness.load_average()})")
    harness.print_table(["mesh", "faces", "threads", "tree", "best of", "ref (s)"]
                        + [h for _, t in FIELDS for h in (f"{t} (s)", f"{t} ÷ ref", "solver/steps")]
                        + ["peak (GiB)"], table)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
