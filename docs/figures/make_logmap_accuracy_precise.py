"""The precise angle verdict as a picture: ``python docs/figures/make_logmap_accuracy_precise.py [OUT_DIR]``
writes ``logmap_accuracy_precise.png`` from ``benchmarks/results/logmap_accuracy_precise.json``.

For every mesh, the default log map's (``spread_blend`` on the iDT) angle median and angle p95
divided by the best of potpourri3d's two log maps (VectorHeat, AffineLocal), each with its paired
two-stage bootstrap 90 % interval (benchmarks/paired_bootstrap.py), and the two distance ratios
(over all vertices; no interval) as small markers.  Log scale; below the line at 1 = more accurate.
An interval that crosses 1 is an undecided cell.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_logmap_accuracy import ratio_axes, save  # noqa: E402  (a sibling script: the shared axis)

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "benchmarks" / "results" / "logmap_accuracy_precise.json"
DEFAULT = "ours spread_blend (iDT)"
PP3D = ("pp3d VectorHeat (iDT, default)", "pp3d AffineLocal (iDT, default)", "pp3d HeatMethod (robust, default)")


def main(out_dir=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = json.loads(RESULTS.read_text())
    de = [r for r in rows if r["method"] == DEFAULT and "ang_median_ci" in r]
    meshes = [r["mesh"] for r in de]
    x = np.arange(len(de))
    fig, ax = plt.subplots(figsize=(12, 4.4))
    for k, (key, label, color) in enumerate((("ang_median", "angle median", "#d62728"),
                                             ("ang_p95", "angle p95", "#1f77b4"))):
        r = np.array([d[f"{key}_ratio"] for d in de])
        lo = np.array([d[f"{key}_ci"][0] for d in de])
        hi = np.array([d[f"{key}_ci"][1] for d in de])
        ax.errorbar(x + (k - 0.5) * 0.25, r, yerr=[r - lo, hi - r], fmt="o", color=color, capsize=4,
                    label=f"{label} (90 % paired bootstrap interval)")
    for k, (key, label, marker) in enumerate((("dist_median", "distance median", "_"), ("dist_p95", "distance p95", "x"))):
        rat = []
        for d in de:
            peers = [r for r in rows if r["mesh"] == d["mesh"] and r["method"] in PP3D]
            rat.append(d[key] / min(p[key] for p in peers))
        ax.plot(x + 0.3, rat, marker, color="0.35", markersize=8, linestyle="none", label=label)
    ratio_axes(ax, meshes, (0.1, 2.0), (0.125, 0.25, 0.5, 1, 2))
    ax.set_ylabel("default / best potpourri3d default")
    n = de[0]["ang_sources"] if de else 0
    ax.set_title(f"Polar angle against exact geodesics, {n} sources per mesh: an interval below 1 is a decided win")
    ax.legend(ncol=2, fontsize=8, loc="lower left")
    save(fig, out_dir, "logmap_accuracy_precise.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
