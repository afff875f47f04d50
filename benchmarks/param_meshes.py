"""Measurement: ``torsion.parametrize`` with its defaults on every shared mesh of genus 0–5 and the
boundary ones, and on generated genus-g torus chains (issue 19, "Done when").

Per mesh: faces, genus, boundary loops, cones (default: the smoothest field's, spaced for the
grid), flipped triangles of the seamless and of the integer-grid map, seam and integer residuals,
whether the integer-grid map is valid (and why not), the least-squares residual with the
torsion's log-scale and with s = 0, and the wall time (one thread).

    python benchmarks/param_meshes.py [--json benchmarks/results/param_meshes.json]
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

SHARED = ("spot.obj", "bumpy-cube.obj", "eight.off", "fertility.off", "chassis-upright.off",
          "lilium.obj", "camelhead.off", "mountain.obj", "airplane.obj")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--chains", default="1,2,3,4,5", help="genera of the generated torus chains")
    a = ap.parse_args(argv)
    import torsion
    from torsion import meshgen

    warnings.simplefilter("ignore", torsion.TorsionWarning)
    cases = [(n, lambda n=n: torsion.load_mesh(harness.SHARED / n)) for n in SHARED if (harness.SHARED / n).exists()]
    cases += [(f"torus_chain({g})", lambda g=g: torsion.Mesh(*meshgen.torus_chain(g))) for g in map(int, a.chains.split(","))]
    print(harness.load_average(), flush=True)
    rows = []
    print("| mesh | faces | genus | boundary loops | cones | flipped (seamless) | flipped (integer) | seam residual | "
          "integer residual | valid | LS residual (s torsion / s = 0) | time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, make in cases:
        m = make()
        t = time.perf_counter()
        p = torsion.parametrize(m)
        dt = time.perf_counter() - t
        st = p.stats
        why = "" if st["valid"] else f" ({'; '.join(st['problems'])})"
        rows.append(dict(mesh=name, faces=m.nF, genus=m.genus, loops=len(m.boundary_loops), seconds=dt,
                         **{k: st[k] for k in ("singularities", "flipped_seamless", "flipped", "seam_residual",
                                               "integer_residual", "valid", "ls_residual", "ls_residual_zero_scale",
                                               "cone_spacing", "cones_moved", "cone_pairs_removed")}))
        print(f"| {name} | {m.nF:,} | {m.genus} | {len(m.boundary_loops)} | {st['singularities']} | "
              f"{st['flipped_seamless']} | {st['flipped']} | {st['seam_residual']:.0e} | {st['integer_residual']:.0e} | "
              f"{'yes' if st['valid'] else 'no'}{why} | {st['ls_residual']:.1e} / {st['ls_residual_zero_scale']:.1e} | "
              f"{dt:.1f} |", flush=True)
    print(f"\n({harness.load_average()}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')})")
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
