"""Profile: where the CPU time of one default optimal face field goes, piece by piece.

Each run is a fresh process that does what ``bench_optimal.py``'s worker does — the cholespy
reference first, then ``optimal_field(mesh, on="faces")`` on a fresh mesh — with a CPU-time and
page-fault counter around each of the pieces listed in :data:`PIECES` (the intrinsic
triangulation, its metric mesh, the start block, α^LC and the weights, the assembly, the lower
triangle, CHOLMOD's analysis / factorisation / solves / free, threadpoolctl, the Lanczos
iteration's block work, the phase fix and the way back).  Nested pieces are indented; a piece
a tree does not have is left blank.  The trees are alternated run by run; per piece the best
of the runs is printed, with the load average.

    python benchmarks/profile_optimal.py [--mesh ico6] [--repeat 3] [--trees main=/work/main,new=.]

(threadpoolctl is imported here to time it, so the run always pays its scan; ``bench_optimal.py``'s
workers, with every thread variable at 1, do not: ``torsion.optimal`` then skips it.)
"""
from __future__ import annotations

import argparse
import functools
import importlib
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402

#: (module, function or Class.method) timed in the worker; those a tree lacks are skipped
PIECES = [
    ("torsion.intrinsic.transfer", "resolve_faces"),
    ("torsion.intrinsic.triangulation", "IntrinsicTriangulation.__init__"),
    ("torsion.intrinsic.triangulation", "IntrinsicTriangulation.mesh"),
    ("torsion.optimal", "smooth_start_block"),
    ("torsion.aligned", "intrinsic_face_field"),
    ("torsion.laplacian", "dual_edge_terms"),
    ("torsion.laplacian", "assemble_energy"),
    ("torsion.optimal", "smallest_eigenpairs"),
    ("torsion.solvers", "hermitian_lower"),
    ("torsion.solvers.factor", "Analysis.__init__"),
    ("torsion.solvers.libcholmod", "Library.analyze"),
    ("torsion.solvers.semidefinite", "shifted_factor"),
    ("torsion.solvers.factor", "Analysis.factor"),
    ("torsion.solvers.libcholmod", "Library.factorize"),
    ("torsion.solvers.libcholmod", "Library.free_factor"),
    ("threadpoolctl", "threadpool_limits.__init__"),
    ("threadpoolctl", "ThreadpoolController.__init__"),
    ("torsion.solvers.eigen", "block_lanczos"),
    ("torsion.solvers.factor", "Factorization.solve"),
    ("torsion.solvers.libcholmod", "Library.solve"),
    ("torsion.solvers.eigen", "Components.gram"),
    ("torsion.solvers.eigen", "Components.apply"),
    ("torsion.optimal", "_fix_phase"),
    ("torsion.intrinsic.transfer", "face_field_to_input"),
]


def _timed(f, label, times, order, depth):
    @functools.wraps(f)
    def g(*a, **k):
        d = depth[0]
        depth[0] += 1
        c, r = time.process_time(), resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        try:
            return f(*a, **k)
        finally:
            depth[0] -= 1
            if label not in times:
                order.append((label, d))
                times[label] = [0.0, 0, 0]
            t = times[label]
            t[0] += time.process_time() - c
            t[1] += 1
            t[2] += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r
    return g


def _patch(times, order):
    """Wrap every piece of :data:`PIECES` (in every module that holds the same function)."""
    depth = [0]
    for modname, attr in PIECES:
        mod = importlib.import_module(modname)
        owner, _, meth = attr.partition(".")
        if not hasattr(mod, owner):
            continue
        if meth:
            cls = getattr(mod, owner)
            orig = cls.__dict__.get(meth)
            if orig is None:
                continue
            if isinstance(orig, functools.cached_property):
                new = functools.cached_property(_timed(orig.func, attr, times, order, depth))
                new.attrname = orig.attrname
            elif isinstance(orig, property):
                new = property(_timed(orig.fget, attr, times, order, depth))
            else:
                new = _timed(orig, attr, times, order, depth)
            setattr(cls, meth, new)
            continue
        orig = getattr(mod, attr)
        new = _timed(orig, attr, times, order, depth)
        for m in list(sys.modules.values()):
            if getattr(m, "__name__", "").startswith(("torsion", "threadpoolctl")) and getattr(m, attr, None) is orig:
                setattr(m, attr, new)


def worker(res_file: str, name: str) -> None:
    import warnings

    import threadpoolctl  # noqa: F401  (imported to be timed; see the module docstring)

    import torsion
    from bench_optimal import reference
    from torsion import optimal
    warnings.simplefilter("ignore")
    harness.prepare_torsion()
    V, F = harness.mesh_arrays(name)
    _, ref_cpu = reference(torsion.Mesh(V, F))
    times, order = {}, []
    _patch(times, order)
    m = torsion.Mesh(V, F)
    c = time.process_time()
    optimal.optimal_field(m, on="faces")
    total = time.process_time() - c
    harness.write_result(res_file, dict(tree=str(Path(torsion.__file__).parent.parent), total=total, ref=ref_cpu,
                                        pieces=[[label, d, *times[label]] for label, d in order]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="ico6")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--trees", default=None, help="name=path,... torsion trees to compare (default: this one)")
    a = ap.parse_args(argv)
    trees = harness.parse_trees(a.trees)
    print(f"trees: {trees}; {harness.load_average()}", flush=True)
    runs = {tree: [] for tree in trees}
    for _ in range(a.repeat):                      # trees alternated run by run
        for tree, path in trees.items():
            runs[tree] += harness.run_worker(__file__, [a.mesh], 1, 1, tree=path)
    labels, depth = [], {}
    for rs in runs.values():
        for r in rs:
            for label, d, *_ in r.get("pieces", []):
                if label not in depth:
                    labels.append(label)
                depth[label] = d

    def best(tree, label, i):
        vals = [p[i] for r in runs[tree] for p in r.get("pieces", []) if p[0] == label]
        return min(vals) if vals else None

    def cell(tree, label):
        ms, faults = best(tree, label, 2), best(tree, label, 4)
        return "–" if ms is None else f"{1e3 * ms:.1f} ({faults:,})"

    rows = [["· " * depth[label] + label] + [cell(t, label) for t in trees] for label in labels]
    for what in ("total", "ref"):
        rows.append([f"**{'field' if what == 'total' else 'cholespy reference'}** (process CPU)"]
                    + [harness.fmt(1e3 * min(r[what] for r in runs[t] if what in r), ".1f") for t in trees])
    print()
    print(f"CPU ms per piece of the default face field on {a.mesh}, best of {a.repeat} processes per tree "
          f"({harness.load_average()})")
    harness.print_table(["piece"] + [f"{t}: ms (page faults)" for t in trees], rows)


if __name__ == "__main__":
    harness.entry(main, worker)
