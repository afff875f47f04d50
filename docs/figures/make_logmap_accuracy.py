"""The issue-18 accuracy verdict as a picture: ``python docs/figures/make_logmap_accuracy.py [OUT_DIR]``
writes ``logmap_accuracy_intrinsic.png`` from ``benchmarks/results/logmap_accuracy_intrinsic.json``.

For every mesh, four bars: the default log map's (strategy ``spread_blend`` on the iDT) distance median, distance p95, angle median
and angle p95 divided by the best of potpourri3d's three defaults in that column (log scale);
bars grow from the line at 1, downward where the default is more accurate.  Grey markers: our hybrid on the iDT (the
previous default, on the intrinsic triangulation), for comparison.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "benchmarks" / "results" / "logmap_accuracy_intrinsic.json"
DEFAULT = "ours spread_blend (iDT)"
HYBRID = "ours hybrid (iDT)"
PP3D = ("pp3d VectorHeat (iDT, default)", "pp3d AffineLocal (iDT, default)", "pp3d HeatMethod (robust, default)")
STATS = (("dist_median", "distance median"), ("dist_p95", "distance p95"), ("ang_median", "angle median"),
         ("ang_p95", "angle p95"))


def ratios(rows, method):
    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    out = np.zeros((len(meshes), len(STATS)))
    for i, m in enumerate(meshes):
        rs = {r["method"]: r for r in rows if r["mesh"] == m}
        for k, (key, _) in enumerate(STATS):
            peers = PP3D if key.startswith("dist") else PP3D[:2]
            out[i, k] = rs[method][key] / min(rs[p][key] for p in peers)
    return meshes, out


def ratio_axes(ax, meshes, ylim, ticks):
    """A log-scale ratio axis with the line at 1 and the mesh names (no extension) as x labels."""
    import matplotlib.ticker
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_yscale("log")
    ax.set_ylim(*ylim)
    ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_yticks(list(ticks))
    ax.set_yticklabels([f"{t:g}" for t in ticks])
    ax.set_xticks(np.arange(len(meshes)))
    ax.set_xticklabels([m.replace(".obj", "").replace(".off", "") for m in meshes], rotation=30, ha="right")


def save(fig, out_dir, name):
    """Write ``name`` into ``out_dir`` (default: docs/figures) at the docs' resolution."""
    fig.tight_layout()
    out = Path(out_dir) if out_dir else Path(__file__).resolve().parent
    fig.savefig(out / name, dpi=110)
    print(out / name)


def main(out_dir=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = json.loads(RESULTS.read_text())
    meshes, rec = ratios(rows, DEFAULT)
    _, hyb = ratios(rows, HYBRID)
    fig, ax = plt.subplots(figsize=(12, 4.2))
    x = np.arange(len(meshes))
    colors = ("#1f77b4", "#aec7e8", "#d62728", "#ff9896")
    wdt = 0.2
    for k, (_, label) in enumerate(STATS):
        ax.bar(x + (k - 1.5) * wdt, rec[:, k] - 1.0, wdt, bottom=1.0, color=colors[k],
               label=f"default: {label}")
        ax.plot(x + (k - 1.5) * wdt, hyb[:, k], "_", color="0.35", markersize=9,
                label="hybrid on the iDT" if k == 0 else None)
    ratio_axes(ax, meshes, (0.2, 8.0), (0.25, 0.5, 1, 2, 4))
    ax.set_ylabel("error / best potpourri3d default")
    ax.set_title("Log map against exact geodesics (MMP, exact sphere): below 1 = more accurate than "
                 "the best of potpourri3d's defaults")
    ax.legend(ncol=3, fontsize=8, loc="upper left")
    save(fig, out_dir, "logmap_accuracy_intrinsic.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
