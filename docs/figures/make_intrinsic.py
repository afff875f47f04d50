"""Pictures of intrinsic Delaunay triangulations for docs/intrinsic.md (issue 18).

``python docs/figures/make_intrinsic.py [OUT_DIR]`` writes ``intrinsic.png``: the input mesh
(grey, its edges dark) with the intrinsic Delaunay edges that are not input edges traced over
it (red polylines, straight inside every input face they cross) — on the bundled jittered
sphere and on a close-up of camelhead around its trace that crosses most input edges
(``../shared/meshes``; skipped when absent).
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "meshes"


def _panel(m, it, path, faces=None, camera="auto", width=0.06):
    """The input (faces ``faces``, default all) with its wireframe and the traced flipped edges."""
    from torsion import render

    tr = it.trace_edges()
    keep = tr.traced
    if faces is not None:                                     # traced edges that stay near the faces shown
        inside = np.zeros(m.nF, bool)
        inside[faces] = True
        po = tr.piece_offsets
        owner = np.repeat(np.arange(it.nE), np.diff(po))
        ok = np.bincount(owner, weights=~inside[tr.piece_face], minlength=it.nE) == 0
        keep = keep[ok[keep]]
    sub = np.arange(m.nF) if faces is None else np.asarray(faces)
    used, F = np.unique(m.F[sub], return_inverse=True)
    nodes, seg = tr.curve_network(keep)
    r = width * m.mean_edge_length
    with render.figure(path, camera=camera) as fig:
        fig.mesh(m.V[used], F.reshape(-1, 3), edges=True)
        if len(seg):
            fig.curve(nodes, seg, name="intrinsic edges", radius=r, color=(0.85, 0.1, 0.1))
    return path


def main(out_dir=None):
    import torsion
    from torsion import render

    out = Path(out_dir or REPO / "docs" / "figures")
    tmp = out / "_intrinsic_panels"
    warnings.simplefilter("ignore", torsion.TorsionWarning)
    panels, titles = [], []

    m = torsion.load_mesh(REPO / "data" / "jittered_sphere.obj")
    it = torsion.intrinsic_delaunay(m)
    panels.append(_panel(m, it, tmp / "sphere.png", width=0.04))
    titles.append(f"jittered sphere: {it.n_flips} flips,\n{len(it.trace_edges().traced)} of {it.nE} edges not input edges")

    for name, radius in (("camelhead.off", 9),):
        p = SHARED / name
        if not p.exists():
            continue
        m = torsion.load_mesh(p)
        it = torsion.intrinsic_delaunay(m)
        tr = it.trace_edges()
        # a close-up: the input faces within `radius` edge lengths of the trace crossing most edges
        e = tr.traced[np.argmax(np.diff(tr.offsets)[tr.traced])]
        c = tr.polyline(e).mean(axis=0)
        d = np.linalg.norm(m.face_barycenters - c, axis=1)
        faces = np.flatnonzero(d < radius * m.mean_edge_length)
        n = (m.face_normals[faces] * m.face_areas[faces, None]).sum(axis=0)
        n /= np.linalg.norm(n)
        up = np.cross(n, np.cross((0.0, 1.0, 0.0), n))
        camera = dict(target=tuple(c), direction=tuple(n), up=tuple(up / np.linalg.norm(up)))
        panels.append(_panel(m, it, tmp / f"{name}.png", faces=faces, camera=camera, width=0.07))
        ncross = np.diff(tr.offsets)[tr.traced]
        titles.append(f"{name} (close-up): {it.n_flips} flips in {it.rounds} rounds;\n"
                      f"a traced edge crosses up to {ncross.max()} input edges")
    dst = render.render_panels(panels, out / "intrinsic.png", titles, ncols=len(panels))
    print(dst)
    return dst


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
