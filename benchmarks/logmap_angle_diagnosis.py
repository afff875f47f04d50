"""Where the default log map's polar angle is worse than affine_local's (issue 18): per exact
shortest path of ``bench_logmap_accuracy.py`` (same sources, same MMP targets), the angle error
of ``spread_blend`` and of ``affine_local`` on the intrinsic Delaunay triangulation, binned by the
relative spread ς of the affine developments and by the distance to the boundary, a bootstrap
interval for the ratio of their 95th percentiles, and a picture (top view of a terrain: x, z).

Usage: ``python benchmarks/bench_logmap_accuracy.py``'s references must be in ``--ref-cache``;
``python benchmarks/logmap_angle_diagnosis.py --mesh mountain.obj --ref-cache out/mmp
--png docs/figures/logmap_angle_mountain.png``.  One thread.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_logmap_accuracy as B  # noqa: E402

SPREAD_BINS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5, np.inf)
BOUNDARY_BINS = (0.0, 3.0, 8.0, 20.0, np.inf)          # in mean edge lengths


def per_target(mesh, label, n_sources, n_paths, cache):
    """Rows (source, target, spread ς, distance to the boundary / mean edge, error affine_local,
    error spread_blend) in degrees, and the per-source angle differences over all vertices."""
    import scipy.sparse as sp
    import scipy.sparse.csgraph as cg
    import torsion
    from torsion.heat import VectorHeatSolver
    from torsion.heat.spread_blend import spread_blend_log_maps
    srcs = B.pick_sources(mesh, n_sources, 0)
    rng = np.random.default_rng(1)
    refs = [B.reference(mesh, label, False, s, n_paths, rng, cache) for s in srcs]
    T = torsion.intrinsic.IntrinsicTriangulation(mesh)
    S = VectorHeatSolver(T.mesh, intrinsic=False)
    G = sp.coo_matrix((mesh.edge_lengths, (mesh.E[:, 0], mesh.E[:, 1])), shape=(mesh.nV,) * 2).tocsr()
    bd = np.flatnonzero(mesh.is_boundary_vertex)
    d_b = (cg.dijkstra(G, directed=False, indices=bd, min_only=True) if bd.size else np.full(mesh.nV, np.inf))
    d_b = d_b / mesh.mean_edge_length
    rows, fields = [], []
    for s, (_, tg, ex) in zip(srcs, refs):
        ok = np.isfinite(ex)
        tg, ex = tg[ok], ex[ok]
        za = B.to_input_frame(T, s, S.log_map(s, strategy="affine_local"))
        zs = B.to_input_frame(T, s, S.log_map(s, strategy="spread_blend"))
        spread = spread_blend_log_maps(S, np.array([s]), parts=True)["spread"][:, 0]
        ea = np.degrees(np.abs(B._wrap(np.angle(za[tg]) - ex)))
        es = np.degrees(np.abs(B._wrap(np.angle(zs[tg]) - ex)))
        rows += [(s, t, spread[t], d_b[t], a, b) for t, a, b in zip(tg, ea, es)]
        fields.append((s, np.degrees(np.abs(np.angle(zs / za))), spread, np.abs(zs)))
    return np.array(rows), fields


def report(R, file=sys.stdout, n_boot=2000):
    print("| spread ς | targets | mean error affine_local | mean error default | default worse by > 0.2° | "
          "better by > 0.2° |", file=file)
    print("|---|---|---|---|---|---|", file=file)
    for lo, hi in zip(SPREAD_BINS[:-1], SPREAD_BINS[1:]):
        q = (R[:, 2] >= lo) & (R[:, 2] < hi)
        if q.any():
            d = R[q, 5] - R[q, 4]
            print(f"| {lo:g}–{hi:g} | {q.sum()} | {R[q, 4].mean():.2f}° | {R[q, 5].mean():.2f}° | "
                  f"{(d > 0.2).mean():.0%} | {(d < -0.2).mean():.0%} |", file=file)
    print("\n| distance to the boundary (mean edges) | targets | mean error affine_local | mean error default |", file=file)
    print("|---|---|---|---|", file=file)
    for lo, hi in zip(BOUNDARY_BINS[:-1], BOUNDARY_BINS[1:]):
        q = (R[:, 3] >= lo) & (R[:, 3] < hi)
        if q.any():
            print(f"| {lo:g}–{hi:g} | {q.sum()} | {R[q, 4].mean():.2f}° | {R[q, 5].mean():.2f}° |", file=file)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(R), size=(n_boot, len(R)))
    for name, f in (("median", np.median), ("p95", lambda a, axis: np.percentile(a, 95, axis=axis))):
        ratio = f(R[idx, 5], axis=1) / f(R[idx, 4], axis=1)
        lo, hi = np.percentile(ratio, [5, 95])
        print(f"\nangle {name}, default / affine_local: {f(R[:, 5], axis=0) / f(R[:, 4], axis=0):.3f} "
              f"(bootstrap over the {len(R)} targets, 90% interval {lo:.3f}–{hi:.3f})", file=file)
    top = np.argsort(-R[:, 5])[:8]
    print("\nlargest errors of the default: source, target, ς, boundary distance, affine_local, default", file=file)
    for r in R[top]:
        print(f"  {int(r[0])} {int(r[1])} {r[2]:.3f} {r[3]:.1f} {r[4]:.2f}° {r[5]:.2f}°", file=file)


def picture(mesh, R, fields, png, axes=(0, 2)):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri
    P = mesh.V[:, list(axes)]
    tri = mtri.Triangulation(P[:, 0], P[:, 1], mesh.F)
    up = 3 - sum(axes)
    bd = mesh.is_boundary_vertex
    fig, ax = plt.subplots(len(fields), 2, figsize=(14, 6.5 * len(fields)), squeeze=False)
    for r, (s, diff, spread, dist) in enumerate(fields):
        a = ax[r, 0]
        tc = a.tripcolor(tri, np.log10(np.maximum(diff, 1e-3)), shading="gouraud", cmap="magma", vmin=-2, vmax=1.5)
        fig.colorbar(tc, ax=a, label="log10 |angle(default) − angle(affine_local)| (deg)")
        a.tricontour(tri, spread, levels=[0.1, 0.2, 0.3], colors=["cyan", "lime", "white"], linewidths=0.8)
        a.plot(*P[s], "w*", ms=14, mec="k")
        a.set_title(f"source {s}: where the default's angle leaves affine_local's\n"
                    "spread ς contours 0.1 (cyan; ς_a), 0.2 (lime), 0.3 (white; ς_b)")
        a.set_aspect("equal")
        b = ax[r, 1]
        b.tricontourf(tri, mesh.V[:, up], levels=20, cmap="gray", alpha=0.5)
        b.tricontour(tri, dist, levels=15, colors="k", linewidths=0.4)
        sel = R[:, 0] == s
        t = R[sel, 1].astype(int)
        sc = b.scatter(P[t, 0], P[t, 1], c=np.clip(R[sel, 5] - R[sel, 4], -2, 2), cmap="coolwarm", vmin=-2, vmax=2,
                       s=40, edgecolors="k", linewidths=0.4)
        fig.colorbar(sc, ax=b, label="angle error, default − affine_local (deg; red: default worse)")
        b.plot(*P[bd].T, "b.", ms=1)
        b.plot(*P[s], "y*", ms=14, mec="k")
        b.set_title("targets of the exact (MMP) shortest paths;\nheight shaded, the default's distance isolines")
        b.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(png, dpi=70)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mesh", default="mountain.obj", help="names in ../shared/meshes (comma-separated: pooled)")
    ap.add_argument("--sources", type=int, default=2, help="source vertices (as bench_logmap_accuracy.py)")
    ap.add_argument("--paths", type=int, default=40, help="exact shortest paths per source (as bench_logmap_accuracy.py)")
    ap.add_argument("--ref-cache", default=None, help="directory of the MMP references")
    ap.add_argument("--png", default=None, help="write the picture here")
    args = ap.parse_args(argv)
    import torsion
    from threadpoolctl import threadpool_limits
    warnings.simplefilter("ignore")
    names = [x for x in args.mesh.split(",") if x]
    Rs = []
    for name in names:                        # several: the targets pooled (the picture: the first)
        mesh = torsion.load_mesh(B.SHARED / name)
        with threadpool_limits(1):
            R, fields = per_target(mesh, name, args.sources, args.paths,
                                   None if args.ref_cache is None else Path(args.ref_cache))
        Rs.append(R)
        if args.png and name == names[0]:
            picture(mesh, R, fields, args.png)
    R = np.concatenate(Rs)
    la = os.getloadavg()
    print(f"{', '.join(names)}: {len(R)} exact shortest paths; load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}\n")
    report(R)


if __name__ == "__main__":
    main()
