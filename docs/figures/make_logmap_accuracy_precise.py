"""The precise angle verdict as a picture: ``python docs/figures/make_logmap_accuracy_precise.py [OUT_DIR]``
writes ``logmap_accuracy_precise.png`` from ``benchmarks/results/logmap_accuracy_precise.json``.

For every mesh, the default log map's (``spread_blend`` on the iDT) distance median and p95 (over
all vertices) and angle median and p95 (over the exact paths), each divided by the best of
potpourri3d's defaults in that cell, with its paired two-stage bootstrap 90 % interval
(benchmarks/paired_bootstrap.py).  Log scale; below the line at 1 = more accurate.  An interval
that crosses 1 is an undecided cell.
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


def main(out_dir=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = json.loads(RESULTS.read_text())
    de = [r for r in rows if r["method"] == DEFAULT and "ang_median_ci" in r]
    meshes = [r["mesh"] for r in de]
    x = np.arange(len(de))
    fig, ax = plt.subplots(figsize=(13, 4.6))
    cells = (("dist_median", "distance median", "#1f77b4"), ("dist_p95", "distance p95", "#aec7e8"),
             ("ang_median", "angle median", "#d62728"), ("ang_p95", "angle p95", "#ff9896"))
    for k, (key, label, color) in enumerate(cells):
        r = np.array([d[f"{key}_ratio"] for d in de])
        lo = np.array([d[f"{key}_ci"][0] for d in de])
        hi = np.array([d[f"{key}_ci"][1] for d in de])
        ax.errorbar(x + (k - 1.5) * 0.18, r, yerr=[r - lo, hi - r], fmt="o", color=color, capsize=3,
                    markersize=4, label=label)
    ratio_axes(ax, meshes, (0.15, 1.6), (0.25, 0.5, 1))
    ax.set_ylabel("default / best potpourri3d default")
    n = de[0]["ang_sources"] if de else 0
    ax.set_title(f"Default log map / best potpourri3d default, {n} sources per mesh, paired bootstrap 90 % "
                 "intervals: wholly below 1 = decided")
    ax.legend(ncol=4, fontsize=8, loc="lower left")
    save(fig, out_dir, "logmap_accuracy_precise.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
