"""Benchmark: every ``torsion`` subcommand on a 1k-face mesh, without pictures, wall time with
the interpreter start-up and every import included (issue 11: under 1.5 s each).

Each command runs as a user runs it (``python -m torsion SUB MESH --out TMP --no-pictures``),
best of ``--repeat``, once with ``OPENBLAS_NUM_THREADS=1`` and once with 2.  The reference in
the same run: the bare interpreter (``python -c pass``) and the imports no command can avoid
(``python -c "import numpy, scipy.sparse, igl"``).  The table also names the heavy optional
modules a command imported (``-X importtime``): polyscope, matplotlib, dask, pandas and
potpourri3d must not appear where no picture, table or peer is asked for.

    python benchmarks/bench_cli.py [--mesh data/icosphere3.obj] [--repeat 3]
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("polyscope", "matplotlib", "dask", "distributed", "pandas", "pyarrow", "potpourri3d")


def commands(mesh: str, folder: str) -> list:
    """(label, argv) of every subcommand on ``mesh`` (``folder`` holds a copy for ``batch``)."""
    return [
        ("info", ["info", mesh, "--no-pictures"]),
        ("connections", ["connections", mesh, "--no-pictures"]),
        ("trivial", ["trivial", mesh, "--no-pictures"]),
        ("optimal", ["optimal", mesh, "--no-pictures"]),
        ("stripes", ["stripes", mesh, "--no-pictures"]),
        ("logmap", ["logmap", mesh, "--no-pictures"]),
        ("distance", ["distance", mesh, "--no-pictures"]),
        ("transport (twisted)", ["transport", mesh, "--twist", "1", "--no-pictures"]),
        ("accuracy curvature", ["accuracy", "curvature", mesh, "--no-pictures"]),
        ("accuracy dual", ["accuracy", "dual", mesh, "--no-pictures", "--no-progress"]),
        ("accuracy fig6 (1 level)", ["accuracy", "fig6", mesh, "--levels", "2", "--no-pictures", "--no-progress"]),
        ("batch (serial)", ["batch", "connections", folder, "--serial", "--no-resume", "--no-progress",
                            "--set", "pictures=false"]),
        # the viewer always draws (a window, or --screenshot): timed with its picture, for information
        ("view --screenshot (draws: not in the target)", ["view", mesh, "--screenshot", "{out}/v.png"]),
    ]


def wall(argv, env, repeat: int, out: str) -> float:
    best = float("inf")
    for _ in range(repeat):
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.perf_counter()
        p = subprocess.run(argv, env=env, cwd=REPO, capture_output=True, text=True)
        dt = time.perf_counter() - t0
        if p.returncode != 0:
            raise SystemExit(f"{' '.join(argv)} failed:\n{p.stderr[-2000:]}")
        best = min(best, dt)
    return best


def heavy_imports(argv, env) -> list:
    p = subprocess.run([argv[0], "-X", "importtime"] + argv[1:], env=env, cwd=REPO, capture_output=True, text=True)
    names = set(re.findall(r"\|\s+(\S+)\s*$", p.stderr, flags=re.M))
    return [h for h in HEAVY if h in names]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default=str(REPO / "data" / "icosphere3.obj"))
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    py = sys.executable
    tmp = Path(tempfile.mkdtemp(prefix="bench_cli_"))
    folder = tmp / "meshes"
    folder.mkdir()
    shutil.copy(a.mesh, folder / Path(a.mesh).name)
    out = str(tmp / "out")
    import igl
    nF = len(igl.read_triangle_mesh(a.mesh)[1])
    print(f"mesh {a.mesh} ({nF} faces); best of {a.repeat}; load average "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f"; {os.cpu_count()} cores")
    rows = []
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
        env.pop("TORSION_DEBUG", None)
        t_py = wall([py, "-c", "pass"], env, a.repeat, out)
        t_imp = wall([py, "-c", "import numpy, scipy.sparse, igl"], env, a.repeat, out)
        rows.append((threads, "python -c pass (reference)", t_py, []))
        rows.append((threads, "import numpy, scipy.sparse, igl (reference)", t_imp, []))
        for label, args in commands(a.mesh, str(folder)):
            args = [x.format(out=out) for x in args]
            argv_ = [py, "-m", "torsion"] + args + (["--out", out] if args[0] != "view" else [])
            t = wall(argv_, env, a.repeat, out)
            rows.append((threads, label, t, heavy_imports(argv_, env) if threads == "1" else None))
    print("\n| threads | command | wall s | × import reference | ≤ 1.5 s | heavy modules imported |")
    print("|---|---|---|---|---|---|")
    ref = {th: t for th, label, t, _ in rows if label.startswith("import numpy")}
    for th, label, t, heavy in rows:
        ok = "" if ("reference" in label or "not in the target" in label) else ("yes" if t <= 1.5 else "**no**")
        h = "" if heavy is None else (", ".join(heavy) or "none")
        print(f"| {th} | {label} | {t:.2f} | {t / ref[th]:.1f} | {ok} | {h} |")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
