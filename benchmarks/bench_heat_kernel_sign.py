"""Sign of the short-time heat kernel w = (M + tL)⁻¹ δ_s on the input mesh and on its intrinsic
Delaunay triangulation (issue 18): with cotan weights ≥ 0, M + tL is an M-matrix and w > 0 at
every vertex (discrete maximum principle); obtuse or sliver triangles give negative weights and
a kernel that changes sign — where the affine log map's homogeneous coordinate w nearly
vanishes and p/w has unbounded outliers (docs/heat.md).

For every shared mesh (all but ogre) and two sources (those of bench_logmap_accuracy.py):
negative cotan weights, vertices with w < 0, and min(w)/max(w), on the input and on the iDT
(heat time t = mean edge length² of each).  Usage: ``python benchmarks/bench_heat_kernel_sign.py``.
"""
from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_logmap_accuracy as acc  # noqa: E402


def main():
    import torsion
    from torsion import dec
    from torsion.heat import VectorHeatSolver
    la = os.getloadavg()
    print(f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    print("| mesh | faces | triangulation | negative cotan weights | vertices with w < 0 (2 sources) | min w / max w |")
    print("|---|---|---|---|---|---|")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in acc.DEFAULT_MESHES:
            mesh = torsion.load_mesh(acc.SHARED / name)
            srcs = acc.pick_sources(mesh, 2, 0)
            T = torsion.intrinsic.triangulation_of(mesh)
            for label, m in (("input", mesh), ("iDT", T.mesh)):
                S = VectorHeatSolver(m)
                neg_w = int((dec.star1_diagonal(m, "cotan") < -1e-12).sum())
                B = np.zeros((m.nV, len(srcs)))
                B[srcs, np.arange(len(srcs))] = 1.0
                W = S.solve_scalar_heat(B)
                neg = int((W < 0).sum())
                ratio = float((W.min(axis=0) / W.max(axis=0)).min())
                print(f"| {name} | {mesh.nF:,} | {label} | {neg_w:,} | {neg:,} | {ratio:.2g} |")


if __name__ == "__main__":
    main()
