"""Curvature of α^LC vs the angle defect (paper Sec. 5 inset), per vertex.

    torsion accuracy curvature [MESH] [--out out/curvature] [--dual barycentric] [--no-pictures]

With MESH: statistics of curv(α^LC) − K on that mesh (every dual), a histogram and a picture of
the difference on the mesh.  Without MESH: the study over spheres and the shared public meshes
(:mod:`torsion.studies.curvature`) with one histogram per mesh.  Writes CSV/Parquet tables,
``curvature.npz`` (per-vertex K and curvature for MESH) and PNGs into the out folder.
"""

from __future__ import annotations

import numpy as np

from .. import dec
from ..io import out_dir, save_figure, write_json, write_npz
from ._common import (add_camera_flag, add_parallel_flags, add_pictures_flag, add_progress_flag, base_parser, parse_args,
                      read_mesh, run_main, use_parallel)

DEFAULT_OUT = "out/curvature"


def run(mesh_path=None, out=DEFAULT_OUT, dual: str = "barycentric", pictures: bool = True,
        study: bool | None = None, parallel: bool = False, workers=None, scheduler=None,
        repair: bool = False, plot: bool | None = None, progress: bool = True) -> dict:
    """Single-mesh analysis (``mesh_path`` given) or the study (``mesh_path=None``).

    ``plot`` is the old name of ``pictures`` (kept for old batch settings)."""
    from ..studies import curvature as cs
    if plot is not None:
        pictures = bool(plot)
    plot = pictures
    o = out_dir(out)
    if mesh_path is None and study is not False:
        r = cs.run_study(out=o, plot=plot, parallel=parallel, n_workers=workers, scheduler=scheduler,
                         progress=progress)
        t = r["table"]
        res = {"meshes": int(t["mesh"].nunique()), "errors": int((t["status"] != "ok").sum())}
        res["paths"] = {k: str(v) for k, v in r["paths"].items()}
        return res
    mesh = read_mesh(mesh_path, repair=repair)
    dec.check_dual(dual)
    rows = [cs.mesh_stats(mesh, d, mesh.name) for d in dec.DUALS]
    res = {f"{k}" if d == dual else f"{k}_{d}": v
           for r in rows for d in [r["dual"]] for k, v in r.items() if k not in ("mesh", "dual")}
    res["mesh"] = mesh.name
    res["dual"] = dual
    K, c, inner = cs.vertex_curvatures(mesh, dual)
    write_npz(o / "curvature.npz", compressed=False, V=mesh.V, F=mesh.F, E=mesh.E, K=K, curvature=c,
              interior=inner)
    write_json(o / "curvature.json", {"rows": rows})
    print(f"{mesh.name}: {inner.sum()} interior vertices, Σ K = {K[inner].sum():.6f}, "
          f"Σ curv(α^LC, {dual}) = {np.nansum(c):.6f} (2πχ = {2 * np.pi * mesh.euler_characteristic:.6f})")
    for r in rows:
        print(f"  {r['dual']:>13}: rel L1 {r['rel_L1']:.4f}  max |Δ| {r['max_abs_diff']:.3g}  "
              f"mean |K| {r['mean_abs_K']:.3g}  corr {r['corr']:.4f}  >10%: {r['frac_diff_gt_10pct']:.3f}"
              + (f"  sphere rel L1: K {r['sphere_rel_L1_K']:.4f}, curv {r['sphere_rel_L1_curv']:.4f}"
                 if "sphere_rel_L1_K" in r else ""))
    paths = {"npz": str(o / "curvature.npz")}
    if plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        d = (c[inner] - K[inner]) / max(np.mean(np.abs(K[inner])), 1e-300)
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
        ax[0].hist(np.clip(d, -1, 1), bins=81, color="#1f77b4")
        ax[0].set_yscale("log")
        ax[0].set_xlabel("(curv(α^LC) − K) / mean|K|  (clipped to ±1)")
        ax[0].set_title(f"{mesh.name}, {dual} dual", fontsize=9)
        lim = np.nanmax(np.abs(np.concatenate([K[inner], c[inner]])))
        ax[1].scatter(K[inner], c[inner], s=2, alpha=0.5)
        ax[1].plot([-lim, lim], [-lim, lim], "k-", lw=0.6)
        ax[1].set_xlabel("angle defect K_i")
        ax[1].set_ylabel("curvature of α^LC")
        ax[1].set_title("per vertex", fontsize=9)
        fig.tight_layout()
        save_figure(fig, o / "curvature_hist.png", dpi=120)
        plt.close(fig)
        paths["hist"] = str(o / "curvature_hist.png")
        from .. import render
        try:
            diff = c - K                                # NaN (grey) at boundary vertices
            q = float(np.nanquantile(np.abs(diff), 0.98)) or 1e-12
            with render.figure(o / "curvature_difference.png", camera=render.upright_camera(mesh.V)) as fig3:
                fig3.mesh(mesh.V, mesh.F).scalar("curv(α^LC) − K", diff, on="vertices",
                                                 cmap="coolwarm", vminmax=(-q, q))
            print(f"picture: curv(α^LC) − K on the mesh, colour range ±{q:.3g} (98th percentile)")
            paths["render"] = str(o / "curvature_difference.png")
        except render.RenderError as e:
            print(e)
    res["paths"] = paths
    return res


def parser():
    ap = base_parser("accuracy curvature", __doc__.split("\n\n")[0], DEFAULT_OUT,
                     mesh_help="one mesh to analyse (default: the study over spheres and the shared meshes)")
    ap.add_argument("--dual", default="barycentric", choices=dec.DUALS,
                    help="dual of α^LC in the pictures (default barycentric); the numbers cover all three")
    add_pictures_flag(ap)
    add_camera_flag(ap)
    add_parallel_flags(ap, parallel_default=False)
    add_progress_flag(ap)
    return ap


def main(argv=None):
    a = parse_args(parser(), argv)
    return run_main(run, a.mesh, out=a.out, dual=a.dual, pictures=not a.no_pictures,
                    parallel=use_parallel(a), progress=not a.no_progress, workers=a.workers, scheduler=a.scheduler,
                    repair=a.repair)


if __name__ == "__main__":
    main()
