"""Pictures of boundary-aligned integer-grid maps for docs/parametrize.md (issue 19).

``python docs/figures/make_param_boundary.py [OUT_DIR]`` writes ``param_boundary.png``: the quad
mesh (integer isolines traced through the triangles) over the map's checkerboard of an irregularly
meshed L-shaped domain (the exact grid: convex corners of valence 2, the reflex corner of valence
4), of lilium and of camelhead (``../shared/meshes``; skipped when absent) with their default
boundary-aligned maps.  Interior cones are red (+1/4) and blue (−1/4), boundary cones orange
(+1/4: a convex corner) and purple (−1/4: a concave one).
"""
from __future__ import annotations

import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "meshes"
sys.path.insert(0, str(REPO / "tests"))


def panel(path, mesh, p, q, camera=None):
    from torsion import render

    nodes, seg = q.isolines()
    r = 0.45 * p.edge_length
    kw = {} if camera is None else {"camera": camera}
    with render.figure(path, **kw) as fig:
        fm = fig.mesh(mesh.V, mesh.F)
        fm.uv("uv", p.uv, style="checker", checker_size=1.0, checker_colors=((0.97, 0.97, 0.97), (0.62, 0.74, 0.90)))
        fig.curve(nodes, seg, name="quad edges", radius=0.06 * p.edge_length, color=(0.1, 0.1, 0.1))
        if p.singularities:
            v = list(p.singularities)
            fig.points(mesh.V[v], values=[p.singularities[i] for i in v], name="cones", radius=r,
                       cmap="coolwarm", symmetric=True)
        for k, color in ((1, (0.95, 0.55, 0.1)), (-1, (0.55, 0.2, 0.75))):
            v = [i for i, kv in p.boundary_cones.items() if kv == k]
            if v:
                fig.points(mesh.V[v], name=f"boundary cones {k}/4", radius=r, color=color)
    return path


def main(out_dir=None):
    import torsion
    from torsion import render
    from test_param_boundary import planar

    warnings.simplefilter("ignore", torsion.TorsionWarning)
    out = Path(out_dir or REPO / "docs" / "figures")
    cases = [("L", torsion.Mesh(*planar("L", n=16)), 0.0625, dict(direction=(0.0, 0.0, 1.0), up=(0, 1, 0)))]
    for name in ("lilium.obj", "camelhead.off"):
        if (SHARED / name).exists():
            m = torsion.load_mesh(SHARED / name)
            b = m.V[m.is_boundary_vertex].mean(0) - m.V.mean(0)   # look at the boundary, from its side
            d = b / np.linalg.norm(b)
            cases.append((Path(name).stem, m, None, dict(direction=tuple(0.75 * d + 0.25 * np.roll(d, 1)))))
    panels, titles = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name, mesh, h, camera in cases:
            panels.append(_one(Path(tmp) / f"{name}.png", name, mesh, h, camera, titles))
        print(render.render_panels(panels, out / "param_boundary.png", titles, ncols=len(panels)))


def _one(path, name, mesh, h, camera, titles):
    """One panel: the default map of ``mesh`` at edge length ``h`` and its quad mesh."""
    import torsion

    p = torsion.parametrize(mesh, edge_length=h)
    q = p.quad_mesh()
    qs = q.stats
    bv = qs["boundary_valences"]
    titles.append(f"{name}: {qs['n_quads']} quads, usable = {qs['usable']}\n{len(p.singularities)} cones, "
                  f"{len(p.boundary_cones)} boundary cones (valences {', '.join(map(str, sorted(bv)))})")
    return panel(path, mesh, p, q, camera)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
