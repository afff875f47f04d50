"""Pictures of extracted quad meshes for docs/quads.md (issue 19).

``python docs/figures/make_quads.py [OUT_DIR]`` writes ``quads.png`` (three panels): the quad
wireframe (the integer isolines, traced through the triangles) over the subdivided cube with its
8 cones of index +1/4 (valence 3, red), over the torus with its translation-only seams, and over
five squares around a cone of index −1/4 (valence 5, blue).  The surfaces carry the map's
checkerboard texture (one checker per quad) and their triangle wireframe where it stays legible.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def _panel(path, mesh, uv, q, camera):
    from torsion import render

    nodes, seg = q.isolines()
    cones = [r["quad_vertex"] for r in q.stats["cones"]]
    index = [int(r["index"].split("/")[0]) for r in q.stats["cones"]]
    with render.figure(path, camera=camera) as fig:
        fm = fig.mesh(mesh.V, mesh.F, edges="auto")
        fm.uv("uv", uv, style="checker", checker_size=1.0,
              checker_colors=((0.97, 0.97, 0.97), (0.62, 0.74, 0.90)))
        fig.curve(nodes, seg, name="quad edges", radius=0.12 * mesh.mean_edge_length, color=(0.1, 0.1, 0.1))
        if cones:
            fig.points(q.V[cones], values=index, name="cones", radius=0.45 * mesh.mean_edge_length,
                       cmap="coolwarm", symmetric=True)


def main(out_dir=None):
    import torsion
    from torsion import render
    from torsion.param.quads import extract_quads
    from torsion.param.reference_maps import cube_grid_map, square_fan_map, torus_grid_map

    out = Path(out_dir or REPO / "docs" / "figures")
    tmp = out / "_quads_panels"
    panels, titles = [], []
    for name, (V, F, uv), camera, title in (
            ("cube", cube_grid_map(9, 5, jitter=0.4, seed=1), dict(direction=(1.0, -0.8, 0.7), up=(0, 0, 1)),
             "cube: 150 quads, valence 3 at the\n8 cones of index +1/4 (χ = 2)"),
            ("torus", torus_grid_map(64, 24, 28, 8), dict(direction=(0.3, -1.0, 1.1), up=(0, 0, 1)),
             "torus: 224 quads, no irregular vertex,\nseams are integer translations (χ = 0)"),
            ("fan", square_fan_map(5, 6, 3, jitter=0.4, seed=2), dict(direction=(0.0, -0.35, 1.0), up=(0, 1, 0)),
             "5 squares around a cone of index −1/4:\nvalence 5, 45 quads, boundary on isolines")):
        mesh = torsion.Mesh(V, F)
        q = extract_quads(mesh, uv)
        assert q.stats["usable"], (name, q.stats)
        p = tmp / f"{name}.png"
        _panel(p, mesh, uv, q, camera)
        panels.append(p)
        titles.append(title)
    dst = render.render_panels(panels, out / "quads.png", titles, ncols=3)
    for p in panels:
        p.unlink()
    tmp.rmdir()
    print(dst)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
