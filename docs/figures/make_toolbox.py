"""Pictures of the vector heat toolbox for the README (issue 13).

``python docs/figures/make_toolbox.py [OUT_DIR]`` writes ``toolbox.png`` (four panels, all on the
factorisations of one :class:`torsion.heat.VectorHeatSolver` per mesh):

1. heat-method geodesic distance (Crane et al. 2013) from three sources on spot (closed),
   with isolines;
2. the default log map (strategy "hybrid") from one vertex of eight (genus 2) as a polar
   checkerboard;
3. the same log map with a torsion potential u = 1.5·(distance from the source): the radial
   lines twist by −(u(x) − u(source)), the distances do not change;
4. transport of three tangent vectors from three sources in one solve on lilium (boundary),
   coloured by extend_scalar of the values 0, 1, 2 at those sources.

The meshes come from ``../shared/meshes`` (never copied into the repository); without it the
generated stand-ins are a jittered icosphere, :func:`torsion.meshgen.genus2` and
:func:`torsion.meshgen.disk`.
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "meshes"


def _mesh(name, fallback):
    import torsion
    p = SHARED / name
    return torsion.load_mesh(p) if p.exists() else torsion.Mesh(*fallback())


def main(out_dir=None):
    import torsion
    from torsion import heat, meshgen, render

    out = Path(out_dir or REPO / "docs" / "figures")
    tmp = out / "_toolbox_panels"
    warnings.simplefilter("ignore", torsion.TorsionWarning)
    panels, titles = [], []

    # 1. geodesic distance from three sources (closed)
    m = _mesh("spot.obj", lambda: meshgen.jittered_icosphere(4))
    S = heat.VectorHeatSolver(m)
    rng = np.random.default_rng(1)
    src = [int(v) for v in rng.choice(m.nV, 3, replace=False)]
    d = S.geodesic_distance(src)
    p = tmp / "distance.png"
    with render.figure(p) as fig:
        fig.mesh(m.V, m.F).scalar("distance", d, on="vertices", cmap="viridis", isolines_enabled=True,
                                  isoline_width=0.04 * float(d.max()))
        fig.points(m.V[src], name="sources", radius=1.5 * m.mean_edge_length, color=(0.9, 0.1, 0.1))
    panels.append(p)
    titles.append(f"{m.name or 'sphere'}: heat-method geodesic distance\nfrom 3 sources (one solver)")

    # 2–3. the default log map without and with torsion (genus 2)
    m = _mesh("eight.off", meshgen.genus2)
    S = heat.VectorHeatSolver(m)
    c = m.V.mean(0) + 0.5 * np.ptp(m.V, axis=0) * np.array([0.5, 0.0, 1.0])
    s = int(np.argmin(np.linalg.norm(m.V - c, axis=1)))           # a vertex on the upper side, near the middle
    lm = S.log_map(s)                                             # strategy "hybrid", the default
    dist = np.linalg.norm(lm, axis=1)
    u = 1.5 * dist / dist.max() * np.pi                           # up to 1.5π of twist at the far end
    lm_t = heat.VectorHeatSolver(m, t=S.t, torsion_potential=u).log_map(s)
    size = 0.06 * float(np.nanmax(dist))
    for name, uv, title in (("logmap.png", lm, "log map (default 'hybrid') from one vertex"),
                            ("logmap_twisted.png", lm_t, "the same with a torsion potential:\nradial lines twist, distances stay")):
        p = tmp / name
        with render.figure(p) as fig:
            fig.mesh(m.V, m.F).uv("log map", uv, on="vertices", style="local_check", checker_size=size)
            fig.points(m.V[[s]], name="source", radius=1.5 * m.mean_edge_length, color=(0.9, 0.1, 0.1))
        panels.append(p)
        titles.append(f"{m.name or 'genus 2'}: {title}")

    # 4. transport from three sources at once, and extend_scalar (boundary)
    m = _mesh("lilium.obj", lambda: meshgen.disk(24, 6))
    S = heat.VectorHeatSolver(m)
    interior = np.flatnonzero(~m.is_boundary_vertex)
    src = [int(v) for v in np.random.default_rng(2).choice(interior, 3, replace=False)]
    X, Y, _ = torsion.laplacian.vertex_tangent_basis(m)
    vec = np.array([X[src[0]], Y[src[1]], X[src[2]] + Y[src[2]]])
    z = S.transport(src, vec)
    val = S.extend_scalar(src, [0.0, 1.0, 2.0])
    mask, length, _ = render.glyph_layout(m.V, m.F, max_glyphs=300, n=1)
    shown = np.zeros(m.nV)
    shown[m.F[mask, 0]] = 1.0                                     # one glyph per evenly spread face
    p = tmp / "transport.png"
    with render.figure(p) as fig:
        fm = fig.mesh(m.V, m.F)
        fm.scalar("extend_scalar", val, on="vertices", cmap="coolwarm", lighten=0.45)
        fm.directions("transported", shown * z / np.abs(z), n=1, on="vertices", basis=(X, Y),
                      length=length, radius=0.12 * length, color=(0.1, 0.1, 0.1))
        fig.points(m.V[src], name="sources", radius=1.5 * m.mean_edge_length, color=(0.1, 0.7, 0.1))
    panels.append(p)
    titles.append(f"{m.name or 'disk'}: 3 vectors transported in one solve,\ncolour: extend_scalar of 0, 1, 2")

    dst = render.render_panels(panels, out / "toolbox.png", titles, ncols=4)
    for q in panels:
        q.unlink()
    tmp.rmdir()
    print(dst)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
