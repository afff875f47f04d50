"""Pictures and the distortion table of docs/parametrize.md (issue 19).

``python docs/figures/make_param.py [OUT_DIR] [--table]`` writes

* ``param_gallery.png`` — integer-grid maps as a checkerboard (one square per grid cell) with the
  seam (black) and the cones (red +1/4, blue −1/4): the subdivided cube (its unfolding), spot,
  eight and fertility with the default cones, lilium (a disk: free boundary);
* ``param_knob.png`` — the torsion knob on the torus: the minimal-torsion map, a harmonic edit of
  one generator's holonomy by 2π/4 (the seam across it becomes a quarter turn and the map
  cannot follow: it folds), and a torsion potential d1ᵀf (a bump) that turns the grid locally;
* with ``--table``, the distortion table (this map with the torsion's log-scale, with s = 0, and
  libigl's least-squares conformal map on the disk-topology meshes) as Markdown on stdout.

The shared meshes come from ``../shared/meshes`` (skipped when absent).
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "meshes"


def draw(path, mesh, p, camera=None, checker=1.0, cones=True, seam=True):
    """A checkerboard of ``p.uv`` on ``mesh`` with the seam and the cones."""
    from torsion import render

    kw = {} if camera is None else {"camera": camera}
    with render.figure(path, **kw) as fig:
        fm = fig.mesh(mesh.V, mesh.F)
        fm.uv("uv", p.uv, style="checker", checker_size=checker)
        if cones and p.singularities:
            fm.singularities(list(p.singularities), list(p.singularities.values()), radius=0.45 * p.edge_length)
        if seam and p.cut.any():
            v, e = np.unique(mesh.E[p.cut], return_inverse=True)
            fig.curve(mesh.V[v], e.reshape(-1, 2), name="seam", radius=0.12 * p.edge_length, color=(0.05, 0.05, 0.05))
    return path


def gallery(out: Path, tmp: Path):
    import torsion
    from torsion import meshgen, render

    panels, titles = [], []
    V, F = meshgen.cube(8)
    m = torsion.Mesh(V, F)
    corners = {int(c): 1 for c in np.flatnonzero(np.all((V == 0) | (V == 1), axis=1))}
    p = torsion.parametrize(m, singularities=corners, reference="hinge", edge_length=0.125)
    panels.append(draw(tmp / "cube.png", m, p, camera=dict(direction=(-1.0, -0.8, -0.6))))
    titles.append(f"cube, +1/4 at the corners (hinge reference):\nthe unfolding, conformal distortion "
                  f"{p.stats['angle_distortion_max'] - 1:.0e}")
    for name, h in (("spot.obj", None), ("eight.off", None), ("fertility.off", None), ("lilium.obj", None)):
        path = SHARED / name
        if not path.exists():
            continue
        m = torsion.load_mesh(path)
        p = torsion.parametrize(m, edge_length=h)
        st = p.stats
        panels.append(draw(tmp / f"{path.stem}.png", m, p))
        titles.append(f"{path.stem}: {st['singularities']} cones, {st['flipped']} flips,\n"
                      f"conformal distortion {st['angle_distortion_mean']:.3f} (mean)")
    render.render_panels(panels, out / "param_gallery.png", titles=titles, ncols=3)


def knob(out: Path, tmp: Path):
    import torsion
    from torsion import meshgen, render

    m = torsion.Mesh(*meshgen.torus(96, 48, 1.0, 0.4))
    c = m.face_barycenters
    bump = np.exp(-np.sum((c - np.array([0.0, 1.4, 0.0])) ** 2, 1) / 0.35 ** 2)
    cam = dict(direction=(0.35, -1.0, -0.9), up=(0, 0, 1))
    h = 0.12
    cases = [("plain", {}, "minimal torsion: seams are translations,\nLS residual {ls:.1e}"),
             ("harmonic", dict(harmonic=[np.pi / 2, 0.0], integer=False),
              "harmonic edit +2π/4 of generator 0: a quarter-turn\nseam, LS residual {ls:.2f} (not integrable: folds)"),
             ("potential", dict(torsion_potential=0.25 * np.pi * bump),
              "torsion potential d1ᵀf (f: a bump of π/4 in front):\nthe grid turns by f, LS residual {ls:.1e}")]
    panels, titles = [], []
    for name, kw, title in cases:
        p = torsion.parametrize(m, singularities={}, edge_length=h, **kw)
        panels.append(draw(tmp / f"torus_{name}.png", m, p, camera=cam, checker=1.0))
        titles.append(title.format(ls=p.stats["ls_residual"]))
    render.render_panels(panels, out / "param_knob.png", titles=titles, ncols=3)


def table():
    """Distortion of the seamless map (torsion's log-scale, s = 0) and of libigl's LSCM."""
    import igl

    import torsion
    from torsion.param.stats import distortion

    rows = []
    for name in ("lilium.obj", "camelhead.off", "mountain.obj", "spot.obj", "bumpy-cube.obj", "eight.off",
                 "fertility.off", "chassis-upright.off", "airplane.obj"):
        path = SHARED / name
        if not path.exists():
            continue
        m = torsion.load_mesh(path)
        disk = len(m.boundary_loops) == 1 and m.genus == 0
        for scale in ("torsion", "zero"):
            kw = dict(singularities={}) if disk else {}
            p = torsion.parametrize(m, scale=scale, integer=False, **kw)
            st = p.stats
            rows.append((name, f"seamless, s from torsion" if scale == "torsion" else "seamless, s = 0",
                         st["singularities"], st["flipped"], st["angle_distortion_mean"], st["angle_distortion_max"],
                         st["area_distortion_mean"], st["area_distortion_max"], st["ls_residual"]))
        if disk:
            b = np.asarray(igl.boundary_loop_all(m.F)[0])
            uv = np.asarray(igl.lscm(m.V, m.F, np.array([b[0], b[len(b) // 2]]), np.array([[0.0, 0], [1.0, 0]]))[0])
            d = distortion(m, uv[m.F])
            rows.append((name, "libigl lscm", 0, d["flipped"], d["angle_distortion_mean"], d["angle_distortion_max"],
                         d["area_distortion_mean"], d["area_distortion_max"], None))
    print("| mesh | map | cones | flipped | angle distortion mean | max | area distortion mean | max | LS residual |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ls = "–" if r[8] is None else f"{r[8]:.2e}"
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]:.4f} | {r[5]:.3f} | {r[6]:.3f} | {r[7]:.2f} | {ls} |")


def main(argv=None):
    import torsion

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(REPO / "docs" / "figures"))
    ap.add_argument("--table", action="store_true")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore", torsion.TorsionWarning)
    if a.table:
        table()
        return
    import tempfile

    out = Path(a.out)
    with tempfile.TemporaryDirectory() as tmp:       # the single panels
        gallery(out, Path(tmp))
        knob(out, Path(tmp))


if __name__ == "__main__":
    sys.exit(main())
