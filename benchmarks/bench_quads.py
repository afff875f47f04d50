"""Benchmark: quad extraction from an integer-grid map (issue 19 target: ≤ 5 s at 80k faces).

The inputs are built by hand with their analytic maps (torsion.param.reference_maps), about 80k
faces each:

* ``torus``  — ``meshgen.torus(400, 100)`` (80,000 faces), ``uv = (a θ, b φ)/2π``: pure
  translation seams, no cone;
* ``cube``   — the unit cube in 82 × 82 squares per side (80,688 faces), each side's chart its
  coordinates times ``n``, interior vertices jittered: quarter-turn seams, 8 cones of +1/4;
* ``cube-seams`` — the same with every face in its own chart (a random quarter turn and integer
  shift per face): every edge a seam.

The quad edge length is given in mean triangle edges (``--edges 1,2,4``; 2 is typical: a few
triangles per quad).  Per case, best of ``--repeat`` (one thread: ``OPENBLAS_NUM_THREADS=1`` and
threadpoolctl), after one warm-up, with the mesh's topology built first and not timed:

* ``extract`` — :func:`torsion.param.quads.extract_quads` (checks, exact charts, grid points,
  isoline traces, faces, stats);
* ``mesh``    — ``torsion.Mesh(V, F)`` plus its edges and boundary on the same arrays, measured in
  the same process: the reference for "how expensive is this compared with loading the mesh"
  (no Python peer extracts quads: libigl's Python bindings have no quad extraction, libQEx is C++);
* ``write``   — :func:`torsion.io.write_quad_obj` of the result.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_quads.py [--edges 1,2,4] [--repeat 3] [--json out/quads.json]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import best_of as best, load_average  # noqa: E402


def case(name: str, edges: float):
    """(V, F, uv) of a benchmark case with quads about ``edges`` triangle edges long."""
    from torsion.param.quad_charts import rotate
    from torsion.param.reference_maps import cube_grid_map, torus_grid_map

    if name == "torus":
        # ring spacing: 2π R / 400 around, 2π r / 100 around the tube (R = 1, r = 0.4)
        a, b = int(round(400 / edges)), int(round(100 / edges))
        return torus_grid_map(400, 100, a, b)
    m = 82
    V, F, uv = cube_grid_map(m, max(1, int(round(m / edges))), jitter=0.3, seed=0)
    if name == "cube-seams":
        rng = np.random.default_rng(0)
        k = rng.integers(0, 4, len(F))
        t = rng.integers(-9, 10, (len(F), 2))
        uv = rotate(uv, k[:, None]) + t[:, None, :]
    return V, F, uv


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="torus,cube,cube-seams")
    ap.add_argument("--edges", default="1,2,4", help="quad edge length in triangle edges")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the rows here")
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    import torsion
    from torsion import io
    from torsion.param.quads import extract_quads

    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="bench-quads-"))
    with threadpool_limits(1):
        for name in args.cases.split(","):
            for e in (float(x) for x in args.edges.split(",")):
                V, F, uv = case(name, e)

                def mesh_setup():
                    m = torsion.Mesh(V, F)
                    m.E, m.edge_faces, m.is_boundary_vertex
                    return m
                mesh = mesh_setup()
                q = extract_quads(mesh, uv)
                t_ext = best(lambda: extract_quads(mesh, uv), args.repeat)
                t_mesh = best(mesh_setup, args.repeat)
                t_write = best(lambda: io.write_quad_obj(tmp / "q.obj", q.V, q.Q), 1)
                s = q.stats
                rows.append(dict(case=name, edges=e, faces=int(mesh.nF), quads=len(q.Q), vertices=len(q.V),
                                 usable=bool(s["usable"]), irregular=int(s["n_irregular_vertices"]),
                                 extract=t_ext, mesh=t_mesh, ratio=t_ext / t_mesh, write=t_write))
                print(f"  {name} edges={e:g}: {t_ext:.3f} s", file=sys.stderr, flush=True)
    load = load_average()
    print(f"\nquad extraction, one thread, best of {args.repeat}; {load}\n")
    print("| case | quad edge (tri edges) | faces | quads | usable | irregular | extract (s) | Mesh set-up (s) "
          "| extract / set-up | write OBJ (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['edges']:g} | {r['faces']:,} | {r['quads']:,} | {r['usable']} | {r['irregular']} "
              f"| {r['extract']:.3f} | {r['mesh']:.3f} | {r['ratio']:.2f} | {r['write']:.3f} |")
    if args.json:
        p = Path(args.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        io.write_json(p, {"load": load, "repeat": args.repeat, "rows": rows})
    return rows


if __name__ == "__main__":
    main()
