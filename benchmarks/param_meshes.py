"""Measurement: ``torsion.parametrize`` with its defaults on every shared mesh of genus 0–5 and the
boundary ones, and on generated genus-g torus chains (issue 19, "Done when").

Per mesh: faces, genus, boundary loops, cones (default: the smoothest field's, spaced for the
grid; on a mesh with boundary the boundary-aligned map: its interior cones / boundary cones and
the boundary residual — every boundary edge on an integer isoline), flipped triangles of the seamless and of the integer-grid map, seam and integer residuals,
whether the integer-grid map is valid (and why not), the least-squares residual with the
torsion's log-scale and with s = 0, the wall time (one thread); then the quad mesh of the
integer-grid map (``Parametrization.quad_mesh()``): quads, other faces, non-manifold edges,
whether χ is the input's, irregular vertices away from the cones (interior / boundary), cones of
the wrong valence (interior / boundary), ``usable``, and the extraction time.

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
#: meshes measured again at a finer grid (factor × mean edge length): where the default folds
FINER = (("airplane.obj", 0.5),)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--chains", default="1,2,3,4,5", help="genera of the generated torus chains")
    a = ap.parse_args(argv)
    import torsion
    from torsion import meshgen

    warnings.simplefilter("ignore", torsion.TorsionWarning)
    cases = [(n, lambda n=n: torsion.load_mesh(harness.SHARED / n), None) for n in SHARED
             if (harness.SHARED / n).exists()]
    cases += [(f"{n} (h = {f:g} × mean edge)", lambda n=n: torsion.load_mesh(harness.SHARED / n), f) for n, f in FINER
              if (harness.SHARED / n).exists()]
    cases += [(f"torus_chain({g})", lambda g=g: torsion.Mesh(*meshgen.torus_chain(g)), None)
              for g in map(int, a.chains.split(","))]
    print(harness.load_average(), flush=True)
    rows = []
    print("| mesh | faces | genus | boundary loops | cones (boundary) | flipped (seamless) | flipped (integer) | "
          "seam residual | integer residual (boundary) | valid | LS residual (s torsion / s = 0) | time (s) | quads | "
          "other faces | open half-edges | non-manifold edges | χ = input's | irregular off cones (boundary) | "
          "cones wrong (boundary) | quad mesh usable | extract (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, make, factor in cases:
        m = make()
        t = time.perf_counter()
        p = torsion.parametrize(m, edge_length=None if factor is None else factor * m.mean_edge_length)
        dt = time.perf_counter() - t
        st = p.stats
        why = "" if st["valid"] else f" ({'; '.join(st['problems'])})"
        rows.append(dict(mesh=name, faces=m.nF, genus=m.genus, loops=len(m.boundary_loops), seconds=dt,
                         **{k: st[k] for k in ("singularities", "flipped_seamless", "flipped", "seam_residual",
                                               "integer_residual", "valid", "ls_residual", "ls_residual_zero_scale",
                                               "cone_spacing", "cones_moved", "cone_pairs_removed")},
                         boundary=st["boundary"], boundary_cones=st.get("boundary_cones"),
                         boundary_residual=st.get("boundary_residual")))
        t = time.perf_counter()
        try:
            qs = p.quad_mesh().stats
        except torsion.TorsionError as e:                  # said in one line, never a broken mesh
            qs = dict(error=str(e).splitlines()[0])
        dq = time.perf_counter() - t
        keys = ("n_quads", "n_non_quad_faces", "n_open_half_edges", "n_non_manifold_edges", "euler_matches",
                "n_unexpected_irregular", "n_unexpected_boundary_irregular", "n_cones_wrong",
                "n_boundary_cones_wrong", "usable")
        rows[-1].update({f"quad_{k}": qs.get(k) for k in keys}, quad_seconds=dq, quad_error=qs.get("error"))
        pair = lambda a, b: str(qs.get(a)) + ("" if qs.get(b) is None else f" ({qs.get(b)})")     # noqa: E731
        quad = (" | ".join([str(qs.get("n_quads")), str(qs.get("n_non_quad_faces")), str(qs.get("n_open_half_edges")),
                            str(qs.get("n_non_manifold_edges")), str(qs.get("euler_matches")),
                            pair("n_unexpected_irregular", "n_unexpected_boundary_irregular"),
                            pair("n_cones_wrong", "n_boundary_cones_wrong"), str(qs.get("usable"))])
                if "error" not in qs else f"– | – | – | – | – | – | – | refused: {qs['error']}")
        aligned = st["boundary"] == "aligned"
        cones = f"{st['singularities']}" + (f" ({st['boundary_cones']})" if aligned else "")
        ires = f"{st['integer_residual']:.0e}" + (f" ({st['boundary_residual']:.0e})" if aligned else "")
        print(f"| {name} | {m.nF:,} | {m.genus} | {len(m.boundary_loops)} | {cones} | "
              f"{st['flipped_seamless']} | {st['flipped']} | {st['seam_residual']:.0e} | {ires} | "
              f"{'yes' if st['valid'] else 'no'}{why} | {st['ls_residual']:.1e} / {st['ls_residual_zero_scale']:.1e} | "
              f"{dt:.1f} | {quad} | {dq:.2f} |", flush=True)
    print(f"\n({harness.load_average()}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')})")
    harness.save_json(a.json, rows)


if __name__ == "__main__":
    main()
