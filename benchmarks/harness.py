"""Shared machinery of the comparison benchmarks (bench_logmap.py, bench_trivial.py, bench_optimal.py).

Every measurement runs in a fresh worker process (no mesh cache, per-run peak memory), with the
thread count of *both* sides set through the environment before anything is imported
(``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``): once with one thread, once
with two.  Each configuration is run ``repeat`` times and the *best* time of each timed field is
kept (best of 3 by default; the largest meshes may use fewer repeats, printed in the table).
Ratios are taken between the two sides' best times **measured in the same run**; the load
average is printed with every table because the machine is shared.

Meshes: ``ico3`` … ``ico8`` are jittered icospheres (1,280 … 1,310,720 faces,
``meshgen.jittered_icosphere(level, jitter=0.2, seed=0)``), ``genus5`` the procedural
genus-5 test mesh of :func:`genus5` (82k faces, a stand-in for botijo), and any file name in
``../shared/meshes`` (e.g. ``spot.obj``), optionally Loop-subdivided k times (``spot.obj@loop2``:
``igl.loop``, 4^k × the faces — a scan-like mesh at icosphere sizes).  Arrays are cached as ``.npz`` in ``$TMPDIR``;
workers start their clocks from the arrays (V, F), never from files.

Trees: ``--trees before=/path/to/old/tree,after=.`` measures several versions of torsion in the
same run, interleaved mesh by mesh (each worker gets its tree first on ``PYTHONPATH``), so that
"before" and "after" numbers share the machine's conditions; the default is this tree alone.
"""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SHARED = HERE.parent.parent / "shared" / "meshes"
CACHE = Path(os.environ.get("TORSION_BENCH_CACHE", Path(tempfile.gettempdir()) / "torsion-bench-meshes"))
ICO_LEVELS = {"ico3": 3, "ico4": 4, "ico5": 5, "ico6": 6, "ico7": 7, "ico8": 8}
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def load_average() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} ({os.cpu_count()} cores)"


def peak_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20          # KiB -> GiB (Linux)


def genus5(resolution: int = 65):
    """Closed genus-5 surface (χ = −8), ~84k faces: :func:`torsion.meshgen.torus_chain` (5 tori).

    A procedural stand-in for botijo (82k faces, genus 5), which is not available offline:
    same genus, about the same size, smooth and organic."""
    from torsion import meshgen

    return meshgen.torus_chain(5, resolution)


def mesh_arrays(name: str):
    """(V, F) of a benchmark mesh name (cached .npz): ``ico3``…``ico8``, ``genus5``, a shared
    mesh file name, or ``NAME+loopK`` — that mesh after K Loop subdivisions (``igl.loop``;
    ``camelhead.off+loop2`` has 363k faces, ``+loop3`` 1.45M)."""
    import numpy as np

    CACHE.mkdir(parents=True, exist_ok=True)
    path = CACHE / f"{name.replace('/', '_')}.npz"
    if path.exists():
        d = np.load(path)
        return d["V"], d["F"]
    if "+loop" in name:
        import igl
        base, k = name.split("+loop")
        V, F = igl.loop(*mesh_arrays(base), int(k))
    elif name in ICO_LEVELS:
        from torsion import meshgen
        V, F = meshgen.jittered_icosphere(ICO_LEVELS[name], jitter=0.2, seed=0)
    elif name == "genus5":
        V, F = genus5()
    elif "@loop" in name:
        import igl
        base, k = name.split("@loop")
        V, F = mesh_arrays(base)
        V, F = igl.loop(V, F, int(k))
    else:
        import igl
        p = SHARED / name
        if not p.exists():
            raise SystemExit(f"mesh {name!r} not found (looked for {p})")
        V, F = igl.read_triangle_mesh(str(p))
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    np.savez(path, V=V, F=F)
    return V, F


def mesh_path(name: str) -> str:
    """A mesh file for command-line runs (written once beside the cache)."""
    import igl

    V, F = mesh_arrays(name)
    p = CACHE / f"{name}.obj"
    if not p.exists():
        igl.write_triangle_mesh(str(p), V, F)
    return str(p)


def parse_trees(spec: str | None) -> dict:
    """{name: absolute tree path} from ``name=path,name=path`` (default: this tree as "after")."""
    if not spec:
        return {"after": str(HERE.parent)}
    out = {}
    for item in spec.split(","):
        name, _, path = item.partition("=")
        out[name.strip()] = str(Path(path.strip() or ".").resolve())
    return out


def sweep_arguments(ap, figure: str) -> None:
    """The arguments of the accuracy sweeps over jittered icospheres (bench_fig6_intrinsic.py,
    bench_face_default.py): ``--levels``, ``--jitters``, ``--seeds``, ``--out`` (results folder),
    ``--figure`` (default ``docs/figures/FIGURE``) and ``--replot`` (redraw from the results' JSON)."""
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4, 5, 6])
    ap.add_argument("--jitters", type=float, nargs="+", default=[0.25, 0.3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument("--figure", default=str(HERE.parent / "docs" / "figures" / figure))
    ap.add_argument("--replot", action="store_true", help="only redraw the picture from the results' JSON")


def sweep_command(script: str, a) -> str:
    """The command line that reproduces a sweep of :func:`sweep_arguments`."""
    return (f"python benchmarks/{script} --levels {' '.join(map(str, a.levels))} "
            f"--jitters {' '.join(map(str, a.jitters))} --seeds {' '.join(map(str, a.seeds))}")


def write_results(out, stem: str, header: str, text: str, payload: dict):
    """``OUT/STEM.txt`` (header and table) and ``OUT/STEM.json`` (payload); returns both paths."""
    from torsion.io import write_json
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.txt").write_text(header + "\n" + text + "\n", encoding="utf-8")
    write_json(out / f"{stem}.json", payload)
    return out / f"{stem}.txt", out / f"{stem}.json"


def prepare_torsion() -> None:
    """Import what the library imports lazily (the solver backend) before any clock starts."""
    try:
        from torsion import solvers
        solvers.get_backend()                  # what a user's first call loads (not the other backends)
    except (ImportError, AttributeError):
        pass                                   # an older tree without the solver layer


def run_worker(script: str, args: list, threads: int, repeat: int, timeout: float = 7200, tree: str | None = None):
    """Run ``script --worker ARGS`` ``repeat`` times with ``threads`` threads (and ``tree`` first on
    PYTHONPATH); return the list of result dicts (one per run; a failed run gives {"error": ...})."""
    env = dict(os.environ)
    for v in THREAD_VARS:
        env[v] = str(threads)
    if tree:
        env["PYTHONPATH"] = tree + os.pathsep + env.get("PYTHONPATH", "")
    out = []
    for _ in range(repeat):
        with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as fh:
            res_file = fh.name
        t0 = time.perf_counter()
        try:
            p = subprocess.run([sys.executable, script, "--worker", res_file, *map(str, args)], env=env,
                               capture_output=True, text=True, timeout=timeout)
            if p.returncode != 0:
                tail = (p.stderr.strip().splitlines() or ["?"])[-1]
                out.append({"error": tail})
            else:
                out.append(json.loads(Path(res_file).read_text()))
        except subprocess.TimeoutExpired:
            out.append({"error": f"timeout after {timeout:.0f} s"})
        finally:
            Path(res_file).unlink(missing_ok=True)
        out[-1]["wall_s"] = time.perf_counter() - t0
    return out


def best_of(f, repeat: int) -> float:
    """Best wall time of ``repeat`` calls of f() in this process, after one untimed warm-up call."""
    f()
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def best(runs: list, keys) -> dict:
    """Minimum over the successful runs of each key in ``keys``; other fields from the first run."""
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return {"error": runs[0].get("error", "failed") if runs else "not run"}
    res = dict(ok[0])
    for k in keys:
        vals = [r[k] for r in ok if r.get(k) is not None]
        if vals:
            res[k] = min(vals)
    res["runs"] = len(ok)
    return res


class CholmodClock:
    """Wall time spent inside the CHOLMOD binding's ``calls`` (of analyze / factorize / solve),
    accumulated in ``seconds`` (and the minor page faults taken inside them in ``faults``) by
    wrapping the binding's methods for the rest of the process; ``available`` False (and
    nothing wrapped) when the binding is not in use."""

    def __init__(self, calls=("analyze", "factorize", "solve")):
        from torsion.solvers import libcholmod
        self.lib = libcholmod.library()
        self.available = self.lib is not None
        self.why = "" if self.available else libcholmod.reason()
        self.seconds = 0.0
        self.faults = 0
        if not self.available:
            return
        import resource
        cls = type(self.lib)
        for name in calls:
            orig = getattr(cls, name)

            def timed(this, *args, _orig=orig, **kw):
                f = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
                t = time.perf_counter()
                try:
                    return _orig(this, *args, **kw)
                finally:
                    self.seconds += time.perf_counter() - t
                    self.faults += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f
            setattr(cls, name, timed)

    def measure(self, f, repeat: int):
        """(best wall time of ``repeat`` calls of f(), the CHOLMOD time of that call)."""
        best = (float("inf"), 0.0)
        for _ in range(repeat):
            self.seconds = 0.0
            t = time.perf_counter()
            f()
            best = min(best, (time.perf_counter() - t, self.seconds))
        return best


def keep_row(rows: list, json_path, r: dict, label: str, **meta) -> bool:
    """Append the best row ``r`` with ``meta`` (threads, tree, repeats...) and the load average to
    ``rows`` and save them to ``json_path``; print ``label: FAILED ...`` and return False if the
    row is an error (every run failed), else True."""
    rows.append(dict(r, **meta, load=os.getloadavg()))
    save_json(json_path, rows)
    if "error" in r:
        print(f"  {label}: FAILED {r['error']}", flush=True)
        return False
    return True


def write_result(path: str, res: dict) -> None:
    Path(path).write_text(json.dumps(res))


def fmt(x, spec=".3f", none="–"):
    if x is None:
        return none
    if isinstance(x, str):
        return x
    return format(x, spec)


def print_table(header: list, rows: list) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |", flush=True)


def save_json(path, payload) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(payload, indent=1))


def entry(main, worker) -> None:
    """A benchmark script's ``__main__``: ``script --worker ARGS`` runs ``worker(*ARGS)`` (one
    measured process, started by :func:`run_worker`), anything else ``main()``."""
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(*sys.argv[2:])
    else:
        main()
