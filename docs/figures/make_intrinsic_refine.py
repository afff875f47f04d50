"""Picture of boundary refinement for docs/intrinsic.md (issue 18).

``python docs/figures/make_intrinsic_refine.py [OUT_DIR]`` writes ``intrinsic_refine.png``: left,
a flat strip whose boundary triangles have 130° opposite their boundary edges (input edges grey);
right, a close-up of airplane (``../shared/meshes``; skipped when absent) around one of its
inserted vertices, projected onto its best-fitting plane.  Red: the edges of the boundary-refined
intrinsic triangulation that are not input edges, traced over the input (``trace_edges``); blue
dots: inserted vertices.
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "meshes"
sys.path.insert(0, str(REPO / "tests"))


def _draw(ax, mesh, T, frame, centre=None, radius=None):
    """Input edges, traced refined edges and inserted vertices, projected by ``frame`` (3, 2)."""
    P = (mesh.V - (centre if centre is not None else 0.0)) @ frame
    E = mesh.E
    keep = np.ones(len(E), bool) if radius is None else (np.linalg.norm(P[E], axis=2).max(axis=1) < radius)
    for a, b in E[keep]:
        ax.plot(*P[[a, b]].T, color="0.6", lw=0.8, zorder=1)
    tr = T.trace_edges()
    new = np.zeros(T.nE, bool)                        # not an input edge: traced, or at an inserted vertex
    new[tr.traced] = True
    new |= (T.E >= mesh.nV).any(axis=1)
    for e in np.flatnonzero(new):
        Q = (tr.polyline(e) - (centre if centre is not None else 0.0)) @ frame
        if radius is None or np.linalg.norm(Q, axis=1).max() < radius:
            ax.plot(*Q.T, color="tab:red", lw=1.2, zorder=2)
    ins = (T.vertex_points[mesh.nV:] - (centre if centre is not None else 0.0)) @ frame
    if radius is not None:
        ins = ins[np.linalg.norm(ins, axis=1) < radius]
    ax.scatter(*ins.T, s=18, color="tab:blue", zorder=3)
    ax.set_aspect("equal")
    ax.axis("off")


def main(out=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import torsion
    from test_intrinsic_refine import obtuse_strip

    out = Path(out or REPO / "docs" / "figures")
    strip = obtuse_strip(6, 130.0)
    Ts = torsion.intrinsic_delaunay(strip, refine_boundary=True)
    panels = [("strip", strip, Ts, np.eye(3)[:, :2], None, None)]
    path = SHARED / "airplane.obj"
    if path.exists():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = torsion.load_mesh(path)
        T = torsion.intrinsic_delaunay(m, refine_boundary=True)
        c = T.vertex_points[m.nV]
        r = 2.5 * float(np.linalg.norm(m.V[m.E[T.inserted_edge[0], 1]] - m.V[m.E[T.inserted_edge[0], 0]]))
        near = np.linalg.norm(m.V - c, axis=1) < r
        _, _, vt = np.linalg.svd(m.V[near] - m.V[near].mean(0))
        panels.append(("airplane", m, T, vt[:2].T, c, r))
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4))
    axes = np.atleast_1d(axes)
    for ax, (name, mesh, T, frame, centre, radius) in zip(axes, panels):
        _draw(ax, mesh, T, frame, centre, radius)
        ax.set_title(f"{name}: {T.n_inserted} inserted, {T.split_rounds} split rounds")
    fig.tight_layout()
    fig.savefig(out / "intrinsic_refine.png", dpi=130)
    print(out / "intrinsic_refine.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
