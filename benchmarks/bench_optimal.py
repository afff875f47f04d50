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
    t = time.perf_counter()
    s = CholeskySolverD(A.shape[0], A.indptr.astype(np.int32), A.indices.astype(np.int32),
                        np.ascontiguousarray(A.data), MatrixType.CSC)
    s.solve(b, x)
    return time.perf_counter() - t


def worker(res_file: str, name: str) -> None:
    import numpy as np

    import torsion
    from torsion import optimal
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    V, F = harness.mesh_arrays(name)
    mesh = torsion.Mesh(V, F)
    t_ref = reference(mesh)
    out = dict(mesh=name, nF=len(F), ref=t_ref)
    for on, kw in (("faces", {}), ("faces_ext", dict(intrinsic=False)), ("vertices", {})):
        m = torsion.Mesh(V, F)                           # cold caches
        t = time.perf_counter()
        res = optimal.optimal_field(m, on=on.split("_")[0], **kw)
        out[on] = time.perf_counter() - t
        out[on + "_ratio"] = out[on] / t_ref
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
                        t = time.perf_counter()
                        # cwd: a neutral folder, so that `python -m torsion` imports the tree on
                        # PYTHONPATH and not a torsion/ beside the current directory
                        p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=out)
                        times[tree, pictures].append(time.perf_counter() - t)
                        if p.returncode != 0:
                            print(f"  torsion optimal failed: {p.stderr.strip().splitlines()[-1:]}")
        for (tree, pictures), ts in times.items():
            rows.append([name, f"{len(F):,}", th, tree, "yes" if pictures else "no", repeat, f"{min(ts):.2f}"])
            print(f"  torsion optimal {name} {th} thread(s) {tree} pictures={pictures}: {min(ts):.2f} s "
                  f"(runs {', '.join(f'{t:.2f}' for t in ts)})  [{harness.load_average()}]", flush=True)
    print()
    print(f"`torsion optimal` end to end (wall, imports included; best of {repeat}; {harness.load_average()})")
    harness.print_table(["mesh", "faces", "threads", "tree", "pictures", "best of", "wall (s)"], rows)


def _row(a, name, F, th, tree, rep, runs, rows, table) -> None:
    """The best of one tree's runs on one mesh: a JSON row and a table row."""
    r = harness.best(runs, ["ref", "faces", "faces_ext", "vertices", "faces_ratio", "faces_ext_ratio",
                            "vertices_ratio", "peak_gib"])
    rows.append(dict(r, threads=th, tree=tree, repeats=rep, load=os.getloadavg()))
    harness.save_json(a.json, rows)
    if "error" in r:
        print(f"  {name} {th} thread(s) {tree}: FAILED {r['error']}", flush=True)
        return
    print(f"  {name} ({len(F):,} faces) {th} thread(s) {tree}: ref {r['ref']:.3f} s, faces {r['faces']:.3f} s, "
          f"faces ext. {r['faces_ext']:.3f} s, vertices {r['vertices']:.3f} s  [{harness.load_average()}]", flush=True)
    table.append([name, f"{len(F):,}", th, tree, rep, harness.fmt(r["ref"]), harness.fmt(r["faces"]),
                  harness.fmt(r["faces_ratio"], ".2f"), f"{r['faces_solver']}/{r['faces_its']}",
                  harness.fmt(r["faces_ext"]), harness.fmt(r["faces_ext_ratio"], ".2f"),
                  f"{r['faces_ext_solver']}/{r['faces_ext_its']}",
                  harness.fmt(r["vertices"]), harness.fmt(r["vertices_ratio"], ".2f"),
                  f"{r['vertices_solver']}/{r['vertices_its']}", f"{r['peak_gib']:.2f}"])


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
    print(f"Optimal fields vs one cholespy factor+solve of M + h²L (best of the repeats; ratios per run; "
          f"{harness.load_average()})")
    harness.print_table(["mesh", "faces", "threads", "tree", "best of", "ref (s)", "faces (s)", "faces/ref",
                         "solver/iterations", "faces ext. (s)", "faces ext./ref", "solver/iterations", "vertices (s)", "vertices/ref", "solver/iterations",
                         "peak (GiB)"], table)
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
