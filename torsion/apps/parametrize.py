"""``torsion parametrize``: a seamless and integer-grid parametrization aligned with a cross field,
and its quad mesh (issue 19; docs/parametrize.md, docs/quads.md).

The cross field comes from a trivial connection (``--singularities V:K …`` in quarter turns,
``poincare_hopf``, or by default the smoothest cross field's singularities), from a smoothest or
aligned face field (``--field optimal|aligned``) or from a Directional raw field
(``--rawfield FILE``); it is made integrable through its torsion (:func:`torsion.parametrize`):
the co-exact part becomes the log-scale, the exact part is removed, and ``--torsion-potential``
adds a face potential back on purpose (the grid turns with it).  ``--edge-length H`` is the target
quad edge length on the surface; ``--no-integer`` stops at the seamless map; ``--quads`` extracts
the quad mesh of the integer isolines (:mod:`torsion.param.quads`).

Writes ``param.obj`` (the mesh with per-corner ``vt``: seams allowed), ``quads.obj`` (with
``--quads``), ``param.npz`` (uv, cut, log-scale, transitions, cones), ``param.json`` (the map's
stats — flips, distortion, seam and integer residuals, the least-squares split — and the quad
mesh's), and the pictures ``param_checker.png`` (a checkerboard of the map on the surface, the
seam and the cones), ``param_quads.png`` (the quad wireframe over the surface, with ``--quads``)
and the panel ``param.png``.  A map that is not a valid integer-grid map is reported (one
``warning:`` line, ``valid: false`` and the reasons in ``param.json``), never written silently as
good; nothing usable (an edge length too large for one grid cell) exits 1 with one line.

    torsion parametrize [MESH] [--singularities V:K … | --field optimal | --rawfield FILE]
                        [--edge-length H] [--torsion-potential FILE|height:TURNS] [--quads]
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import InputError
from ..io import out_dir, write_json, write_npz, write_uv_obj
from ..mesh import Mesh, TorsionWarning
from ..param import parametrize
from ._common import (add_camera_flag, add_pictures_flag, add_progress_flag, base_parser, draw, mesh_line,
                      parse_args, read_mesh, run_main)

DEFAULT_MESH = "genus2.obj"     # two handles: cones and quarter-turn seams, an all-quad result
DEFAULT_OUT = "out/parametrize"
FIELDS = ("trivial", "optimal", "aligned")


def parse_singularities(items) -> dict | str | None:
    """``None``, ``["poincare_hopf"]`` or ``["V:K", …]`` (K in quarter turns) from the command line."""
    if not items:
        return None
    if len(items) == 1 and str(items[0]) == "poincare_hopf":
        return "poincare_hopf"
    out = {}
    for it in items:
        for w in str(it).replace(",", " ").split():
            try:
                v, k = w.split(":")
                out[int(v)] = int(k)
            except ValueError:
                raise InputError(f"singularities are VERTEX:K pairs (K in quarter turns) or poincare_hopf, "
                                 f"got {w!r}") from None
    return out


def torsion_potential(mesh: Mesh, spec) -> np.ndarray | None:
    """A face potential from ``spec``: None, an (nF,) array, ``"height:TURNS"`` (the height along the
    mesh's principal axis, spanning TURNS full turns) or the path of a file with one number per
    face (text or ``.npy``)."""
    if spec is None:
        return None
    if not isinstance(spec, str):
        return np.asarray(spec, dtype=float)
    if spec.startswith("height:"):
        from .fig4 import height_potential
        try:
            turns = float(spec.split(":", 1)[1])
        except ValueError:
            raise InputError(f"--torsion-potential height:TURNS needs a number of turns, got {spec!r}") from None
        return height_potential(mesh, turns)
    from pathlib import Path
    p = Path(spec)
    if not p.exists():
        raise InputError(f"torsion potential file not found: {spec} (or use height:TURNS)")
    try:
        f = np.load(p) if p.suffix == ".npy" else np.loadtxt(p, ndmin=1)
    except ValueError as exc:
        raise InputError(f"cannot read the torsion potential {spec}: {exc}") from None
    return np.asarray(f, dtype=float).ravel()


def run(mesh_path=None, out=DEFAULT_OUT, singularities=None, field=None, rawfield=None, edge_length=None,
        potential=None, scale: str = "torsion", integer: bool = True, quads: bool = False,
        pictures: bool = True, repair: bool = False, progress: bool = False) -> dict:
    """Parametrize one mesh and write the files of the module docstring."""
    mesh = read_mesh(mesh_path, default=DEFAULT_MESH, repair=repair)
    out = out_dir(out)
    if field == "trivial":
        field = None
    f = torsion_potential(mesh, potential)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TorsionWarning)
        p = parametrize(mesh, singularities=singularities, field=field, rawfield=rawfield, torsion_potential=f,
                        edge_length=edge_length, scale=scale, integer=integer, progress=progress)
    for w in caught:                               # the map's own report, once, as one line
        warnings.warn(str(w.message), TorsionWarning, stacklevel=2)
    st = {k: v for k, v in p.stats.items() if not isinstance(v, np.ndarray)}
    result = {"mesh": mesh.summary(), "edge_length": p.edge_length, "integer": p.integer, "scale": scale,
              "singularities": {str(v): int(k) for v, k in p.singularities.items()}, "stats": st, "files": []}
    write_uv_obj(out / "param.obj", mesh.V, mesh.F, p.uv, comments=[f"torsion parametrize: h = {p.edge_length:.6g}"])
    result["files"].append(str(out / "param.obj"))
    cones = np.array(sorted(p.singularities), np.int64)
    write_npz(out / "param.npz", V=mesh.V, F=mesh.F, uv=p.uv, seamless_uv=p.seamless_uv, cut=p.cut,
              log_scale=p.log_scale, transition_k=p.transitions.k, transition_t=p.transitions.t,
              cones=cones, cone_k=np.array([p.singularities[int(v)] for v in cones], np.int64))
    result["files"].append(str(out / "param.npz"))
    qm = None
    if quads and not p.integer:
        raise InputError("--quads needs the integer-grid map: drop --no-integer")
    if quads and not p.stats.get("valid", False):
        result["quads"] = {"skipped": "the map is not a valid integer-grid map: " + "; ".join(p.stats.get("problems", []))}
        warnings.warn("no quad mesh: the map is not a valid integer-grid map (see the warning above and param.json)",
                      TorsionWarning, stacklevel=2)
    elif quads:
        qm = p.quad_mesh()
        result["quads"] = {k: v for k, v in qm.stats.items() if not isinstance(v, np.ndarray)}
        if len(qm.Q) or len(qm.polygons):
            qm.write_obj(out / "quads.obj", comments=[f"torsion parametrize --quads: h = {p.edge_length:.6g}"])
            result["files"].append(str(out / "quads.obj"))
        if not qm.stats.get("usable", False):
            warnings.warn(f"the quad mesh is not usable as it is: {_quad_problem(qm.stats)}", TorsionWarning,
                          stacklevel=2)
    if pictures:
        draw(result, _pictures, mesh, p, qm, out)
    write_json(out / "param.json", result)
    result["files"].append(str(out / "param.json"))
    return result


def _quad_problem(s: dict) -> str:
    if s.get("empty"):
        return s.get("note", "no integer point: the edge length is too coarse")
    parts = []
    for key, what in (("n_non_quad_faces", "non-quad faces"), ("n_open_isolines", "isolines end on the boundary"),
                      ("n_non_manifold_edges", "non-manifold edges"), ("n_cones_wrong", "cones with the wrong valence"),
                      ("n_unexpected_irregular", "irregular vertices off the cones")):
        if s.get(key):
            parts.append(f"{s[key]} {what}")
    if not s.get("euler_matches", True):
        parts.append(f"χ {s.get('euler_characteristic')} ≠ the input's {s.get('input_euler_characteristic')}")
    return ", ".join(parts) or "see param.json"


def _pictures(mesh: Mesh, p, qm, out) -> list:
    from .. import render

    files = []
    h = p.edge_length
    with render.figure(out / "param_checker.png") as fig:
        fm = fig.mesh(mesh.V, mesh.F)
        fm.uv("uv", p.uv, style="checker", checker_size=1.0)
        if p.singularities:
            fm.singularities(list(p.singularities), list(p.singularities.values()), radius=0.45 * h)
        if p.cut.any():
            v, e = np.unique(mesh.E[p.cut], return_inverse=True)
            fig.curve(mesh.V[v], e.reshape(-1, 2), name="seam", radius=0.12 * h, color=(0.05, 0.05, 0.05))
    files.append(str(out / "param_checker.png"))
    panels = [out / "param_checker.png"]
    titles = [f"integer-grid map (h = {h:.3g}): {len(p.singularities)} cones, {p.stats['flipped']} flips"
              if p.integer else f"seamless map (h = {h:.3g}): {p.stats['flipped']} flips"]
    if qm is not None and len(qm.Q):
        nodes, seg = qm.isolines()
        with render.figure(out / "param_quads.png") as fig:
            fm = fig.mesh(mesh.V, mesh.F, color=(0.92, 0.92, 0.9))
            fig.curve(nodes, seg, name="quad edges", radius=0.06 * h, color=(0.1, 0.25, 0.6))
            if p.singularities:          # red: valence 3 (+1/4), blue: valence 5 (−1/4)
                fm.singularities(list(p.singularities), list(p.singularities.values()), radius=0.3 * h)
        files.append(str(out / "param_quads.png"))
        panels.append(out / "param_quads.png")
        titles.append(f"quad mesh: {len(qm.Q)} quads, {qm.stats.get('n_irregular_vertices', 0)} irregular vertices")
    files.append(str(render.render_panels(panels, out / "param.png", titles=titles)))
    return files


def _print(result) -> None:
    print(mesh_line(result["mesh"]))
    st = result["stats"]
    kind = "integer-grid" if result["integer"] else "seamless"
    print(f"  {kind} map, h = {result['edge_length']:.4g}: {st.get('singularities', len(result['singularities']))} cones, "
          f"{st.get('flipped')} flipped triangles, valid = {st.get('valid')}")
    for key in ("angle_distortion_mean", "angle_distortion_max", "area_distortion_mean", "area_distortion_max",
                "seam_residual", "integer_residual", "ls_residual", "ls_residual_zero_scale", "ls_explained_by_scale",
                "torsion_coexact_norm", "torsion_rest_norm"):
        if key in st and st[key] is not None:
            v = st[key]
            print(f"  {key:24s} {v:.4g}" if isinstance(v, float) else f"  {key:24s} {v}")
    for prob in st.get("problems", []) or []:
        print(f"  problem: {prob}")
    q = result.get("quads")
    if q is not None and "skipped" in q:
        print(f"  quad mesh: none ({q['skipped']})")
    elif q is not None:
        edges_ok = "every edge on at most two quads" if not q.get("n_non_manifold_edges") else \
            f"{q['n_non_manifold_edges']} edges on three or more faces"
        print(f"  quad mesh: {q.get('n_quads')} quads, {q.get('n_non_quad_faces')} other faces, "
              f"{q.get('n_boundary_edges')} boundary edges, {edges_ok}, "
              f"χ = {q.get('euler_characteristic')} (input {q.get('input_euler_characteristic')}), "
              f"{q.get('n_irregular_vertices')} irregular vertices, usable = {q.get('usable')}")


def parser():
    ap = base_parser("parametrize", "Seamless and integer-grid parametrization aligned with a cross field, made "
                     "integrable through its torsion (issue 19), and its quad mesh.", DEFAULT_OUT,
                     mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--singularities", nargs="+", default=None, metavar="V:K",
                     help="cones of the trivial connection, index K/4 at vertex V (Σ K/4 = χ), or poincare_hopf "
                          "(default: the smoothest cross field's singularities)")
    src.add_argument("--field", choices=FIELDS, default=None,
                     help="the cross field: trivial (a trivial connection, default), optimal (the smoothest, "
                          "Knöppel 2013) or aligned (to the curvature, or the boundary)")
    src.add_argument("--rawfield", default=None, metavar="FILE", help="a Directional raw cross field (N = 4) to follow")
    ap.add_argument("--edge-length", type=float, default=None, metavar="H",
                    help="target quad edge length on the surface (default: twice the mean edge length)")
    ap.add_argument("--torsion-potential", default=None, metavar="SPEC",
                    help="a face potential f added to the trivial connection's torsion (d1ᵀf: the grid turns by f): a "
                         "file of one number per face (text or .npy), or height:TURNS along the principal axis")
    ap.add_argument("--scale", choices=("torsion", "zero"), default="torsion",
                    help="log-scale of the map: from the torsion (default) or zero (MIQ's choice, for comparison)")
    ap.add_argument("--no-integer", action="store_true", help="stop at the seamless map (no rounding to integers)")
    ap.add_argument("--quads", action="store_true", help="extract the quad mesh of the integer isolines (quads.obj)")
    add_pictures_flag(ap)
    add_camera_flag(ap)
    add_progress_flag(ap)
    return ap


def main(argv=None) -> dict:
    a = parse_args(parser(), argv)
    result = run_main(run, a.mesh, out=a.out, singularities=parse_singularities(a.singularities), field=a.field,
                      rawfield=a.rawfield, edge_length=a.edge_length, potential=a.torsion_potential, scale=a.scale,
                      integer=not a.no_integer, quads=a.quads, pictures=not a.no_pictures, repair=a.repair,
                      progress=not a.no_progress)
    _print(result)
    return result


if __name__ == "__main__":
    main()
