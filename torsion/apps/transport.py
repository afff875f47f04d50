"""``torsion transport``: tangent vectors at many source vertices transported to every vertex in
one vector heat solve (Sharp, Soliman & Crane 2019, Sec. 5.2), with or without torsion.

On the factorisations of one :class:`torsion.heat.VectorHeatSolver`
(:meth:`~torsion.heat.VectorHeatSolver.transport`, potpourri3d's
``MeshVectorHeatSolver.transport_tangent_vectors``):

    (M + t L∇^β) X = Σ_k ẑ_k δ_{s_k},   result = X/|X| · extend_scalar(|z_k|),

z_k the vector at source s_k in its vertex frame (:func:`torsion.laplacian.vertex_tangent_basis`;
default: 1, the direction of the source's reference outgoing edge, projected onto its tangent
plane) and ``extend_scalar`` the heat-weighted extension (M + tL)⁻¹[Σ v_k δ_k] / (M + tL)⁻¹[Σ δ_k].

Torsion (``--twist`` ≠ 0): the connection is twisted by β = d0 u with the torsion potential u
of ``torsion logmap`` (``--potential distance``: u = twist · π · d / max d, d the heat-method
distance to the nearest source; ``height``: along the longest bounding-box axis).  β is solved
as a 1-form with its own twisted operator, so the gauge identity of an exact torsion,

    X^β(x) = e^{iu(x)} · X(x) for the source vectors e^{−iu(s_k)} z_k   (one source:
    X^β = e^{i(u(x) − u(s))} X, the transported vector turns by u(x) − u(s)),

is a check (``gauge_deviation_rad``), not a construction.

Sources: ``--sources V …``, or the lines ``V x y z`` of a ``--vectors FILE`` (a vertex and a 3-D
vector, projected onto the vertex's tangent plane; ``#`` comments), or by default three
vertices spread by farthest-point sampling from the log map's default source.

Writes ``transport.npz`` (V, F, sources, vectors, transported — complex in the vertex frames —,
transported_3d, extend — extend_scalar of the source numbers 0 … k−1 —, u and the twisted
arrays with torsion; the command adds ``transport.ply``), ``transport_field.npz`` (tangent
coordinates with their basis, :func:`torsion.io.write_tangent_field`), ``transport.json`` and
``transport.png``: glyphs of the transported directions over the colours of ``extend``, the
sources as green points with their vectors in red (with torsion: ``transport_plain.png``,
``transport_twisted.png`` and both side by side in ``transport.png``).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import out_dir, write_json, write_npz, write_tangent_field
from ._common import (add_camera_flag, add_heat_time_flags, add_intrinsic_flag, add_pictures_flag, add_sources_flag,
                      base_parser, default_source, draw, heat_time, heat_triangulation, mesh_line, parse_args, read_mesh, run_main, source_vertices)
from .distance import warn_unreached
from .fig1 import POTENTIALS, check_twist, torsion_potential

DEFAULT_MESH = "genus2.obj"
DEFAULT_OUT = "out/transport"
DEFAULT_SOURCES = 3


def spread_sources(mesh, k: int = DEFAULT_SOURCES) -> list:
    """``k`` interior vertices on the default source's component, spread by farthest-point
    sampling (Euclidean) from :func:`~torsion.apps._common.default_source`."""
    first = default_source(mesh)
    comp = mesh.vertex_components
    cand = np.flatnonzero((comp == comp[first]) & ~mesh.is_boundary_vertex)
    if len(cand) == 0:
        cand = np.flatnonzero(comp == comp[first])
    out = [first]
    dist = np.linalg.norm(mesh.V[cand] - mesh.V[first], axis=1)
    while len(out) < min(k, len(cand)):
        v = int(cand[int(np.argmax(dist))])
        out.append(v)
        dist = np.minimum(dist, np.linalg.norm(mesh.V[cand] - mesh.V[v], axis=1))
    return out


def read_source_vectors(path, mesh) -> tuple:
    """``(sources, vectors)`` from a text file of ``V x y z`` lines (``#`` comments): the source
    vertices in file order and their (k, 3) vectors.  :class:`InputError` naming the file and
    line for a malformed line, a vertex out of range or given twice, a non-finite vector."""
    p = Path(path)
    text = p.read_text(encoding="utf-8", errors="replace")      # OSError: the command's one line
    src, vec = [], []
    for no, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        words = body.split()
        try:
            vals = [float(w) for w in words]
        except ValueError:
            vals = []
        if len(vals) != 4 or not float(vals[0]).is_integer():
            raise InputError(f"{p}: line {no}: expected 'vertex x y z' (an integer and three numbers), "
                             f"got {body[:60]!r}")
        v = int(vals[0])
        if not 0 <= v < mesh.nV:
            raise InputError(f"{p}: line {no}: source vertex {v} is out of range: the mesh has {mesh.nV} vertices")
        if v in src:
            raise InputError(f"{p}: line {no}: source vertex {v} is given twice")
        if not np.all(np.isfinite(vals[1:])):
            raise InputError(f"{p}: line {no}: the vector has NaN or infinite values")
        src.append(v)
        vec.append(vals[1:])
    if not src:
        raise InputError(f"{p}: no source vectors in the file (expected lines 'vertex x y z')")
    return src, np.array(vec, dtype=float)


def _frame_coordinates(mesh, src, vectors) -> np.ndarray:
    """(k,) complex: 3-D vectors at the sources in their vertex frames (projected); InputError
    for a vector normal to its vertex's tangent plane."""
    from ..laplacian import vertex_tangent_basis

    X, Y, _ = vertex_tangent_basis(mesh)
    z = (vectors * X[src]).sum(1) + 1j * (vectors * Y[src]).sum(1)
    scale = np.linalg.norm(vectors, axis=1)
    bad = ~(np.abs(z) > 1e-12 * np.maximum(scale, 1e-300))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"the vector at source vertex {src[i]} is zero or normal to its tangent plane")
    return z


def run(mesh_path=None, out=DEFAULT_OUT, sources=None, vectors=None, potential: str = "distance",
        twist: float = 0.0, t=None, t_coef=None, pictures: bool = True, repair: bool = False,
        intrinsic: bool = True) -> dict:
    """Transport the source vectors (module docstring), write the files, return the numbers.
    ``vectors``: the path of a ``V x y z`` file (its vertices are the sources)."""
    from ..dec import d0
    from ..heat import VectorHeatSolver
    from ..laplacian import vertex_tangent_basis, vertex_vectors_to_3d

    mesh = read_mesh(mesh_path, default=DEFAULT_MESH, repair=repair)
    twist = check_twist(potential, twist)
    src = source_vertices(sources, mesh)
    if vectors is not None:
        if src is not None:
            raise InputError("give the sources either with --sources or as the vertices of the --vectors file, "
                             "not both")
        src, W = read_source_vectors(vectors, mesh)
        Z = _frame_coordinates(mesh, src, W)
    else:
        src = src or spread_sources(mesh)
        Z = np.ones(len(src), complex)          # the reference edge direction of each source's frame
    k = len(src)
    folder = out_dir(out)

    t0 = time.perf_counter()
    S = VectorHeatSolver(mesh, intrinsic=intrinsic, **heat_time(t, t_coef))
    plain = S.transport(src, Z, unreachable="nan")
    extend = S.extend_scalar(src, np.arange(k, dtype=float), unreachable="nan")
    t1 = time.perf_counter()
    unreached = warn_unreached(mesh, plain.real, src, "transported vector", "transport.npz, transport.ply")
    src_arr = np.array(src)
    # at the sources the blend of k solves returns each given vector nearly (exactly for k = 1)
    at_src = plain[src_arr] / Z
    result = {
        "mesh": mesh.summary(), "vertices": mesh.nV, "faces": mesh.nF, "sources": src, "heat_time": S.t,
        "triangulation": heat_triangulation(S),
        "vectors_from": str(vectors) if vectors is not None else "reference edge direction",
        "max_angle_at_sources_deg": float(np.degrees(np.max(np.abs(np.angle(at_src))))),
        "max_length_error_at_sources": float(np.max(np.abs(np.abs(at_src) - 1.0))),
        "potential": potential if twist else None, "twist": twist, "unreached_vertices": unreached,
        "time_s": t1 - t0,
    }
    X, Y, _ = vertex_tangent_basis(mesh)
    arrays = dict(V=mesh.V, F=mesh.F, sources=src_arr, vectors=Z, t=S.t, transported=plain,
                  transported_3d=_to_3d(vertex_vectors_to_3d, mesh, plain), extend=extend)
    twisted = None
    if twist:
        d = S.geodesic_distance(src, unreachable="nan") if potential == "distance" else None
        u = torsion_potential(mesh, potential, twist, d)
        # β = d0 u as a 1-form with its own operator, so that the gauge identity is a check
        twisted = VectorHeatSolver(mesh, t=S.t, torsion=d0(mesh) @ u, intrinsic=intrinsic).transport(src, Z, unreachable="nan")
        gauge = np.exp(1j * u) * S.transport(src, np.exp(-1j * u[src_arr]) * Z, unreachable="nan")
        ok = np.isfinite(twisted) & np.isfinite(gauge)
        dev = np.abs(np.angle(twisted[ok] * np.conj(gauge[ok])))
        result.update(max_twist_rad=float(np.max(np.abs(u[ok] - u[src_arr[0]]))) if k == 1 else
                      float(np.ptp(u[ok])), gauge_deviation_rad=float(np.median(dev)),
                      max_gauge_deviation_rad=float(dev.max()), time_twisted_s=time.perf_counter() - t1)
        arrays.update(u=u, transported_twisted=twisted,
                      transported_twisted_3d=_to_3d(vertex_vectors_to_3d, mesh, twisted))
    write_npz(folder / "transport.npz", **arrays)
    result["files"] = [str(folder / "transport.npz")]
    shown = twisted if twisted is not None else plain
    if np.all(np.isfinite(shown)):
        result["files"].append(str(write_tangent_field(folder / "transport_field.npz", shown, (X, Y))))
    if pictures:
        draw(result, _render, mesh, src, Z, plain, twisted, extend, folder)
    write_json(folder / "transport.json", result)
    result["files"].append(str(folder / "transport.json"))
    return result


def _to_3d(to3d, mesh, z):
    ok = np.isfinite(z)
    out = to3d(mesh, np.where(ok, z, 0.0))
    out[~ok] = np.nan
    return out


def _render(mesh, src, Z, plain, twisted, extend, folder):
    """Glyphs of the transported directions at about 400 evenly spread vertices over the colours
    of extend_scalar(source numbers), the sources and their vectors; from the first source's side."""
    from .. import render
    from ..laplacian import vertex_tangent_basis

    X, Y, _ = vertex_tangent_basis(mesh)
    mask, length, _ = render.glyph_layout(mesh.V, mesh.F, max_glyphs=400, n=1)
    shown = np.zeros(mesh.nV, bool)
    shown[mesh.F[mask, 0]] = True                       # one glyph per evenly spread face
    shown[src] = False
    at_src = np.zeros(mesh.nV, complex)
    at_src[src] = Z / np.abs(Z)
    camera = render.upright_camera(mesh.V, facing=mesh.V[src[0]])
    k = len(src)
    panels = [("transport_plain.png" if twisted is not None else "transport.png", plain)]
    if twisted is not None:
        panels.append(("transport_twisted.png", twisted))
    paths = []
    for name, z in panels:
        unit = np.where(np.isfinite(z) & (np.abs(z) > 0), z / np.where(np.abs(z) > 0, np.abs(z), 1.0), 0.0)
        p = folder / name
        with render.figure(p, camera=camera) as fig:
            fm = fig.mesh(mesh.V, mesh.F)
            fm.scalar("extend_scalar of the source numbers", extend, on="vertices", cmap="viridis",
                      vminmax=(0.0, max(k - 1, 1)), lighten=0.4)
            fm.directions("transported", np.where(shown, unit, 0.0), n=1, on="vertices", basis=(X, Y),
                          length=length, radius=0.1 * length, color=(0.08, 0.08, 0.1))
            fm.directions("source vectors", at_src, n=1, on="vertices", basis=(X, Y), length=3.0 * length,
                          radius=0.16 * length, color=(0.85, 0.1, 0.1))
            fig.points(mesh.V[src], name="sources", radius=0.6 * mesh.mean_edge_length, color=(0.1, 0.65, 0.1))
        paths.append(p)
    if twisted is None:
        return [str(paths[0])]
    panel = render.render_panels(paths, folder / "transport.png",
                                 titles=["transport, torsion-free", "transport with torsion β = d0 u"])
    return [str(p) for p in paths] + [str(panel)]


def _print(res) -> None:
    src = res["sources"]
    shown = ", ".join(map(str, src[:8])) + (f", … ({len(src)} sources)" if len(src) > 8 else "")
    print(mesh_line(res["mesh"]) + f"; source vert{'ex' if len(src) == 1 else 'ices'} {shown}, "
          f"heat time t = {res['heat_time']:.4g}; vectors: {res['vectors_from']}")
    print(f"  at the sources: max angle to the given vector {res['max_angle_at_sources_deg']:.3g}°, "
          f"max length error {res['max_length_error_at_sources']:.3g} (relative)")
    if res["twist"]:
        print(f"  torsion potential u = {res['potential']}, twist {res['twist']:g}·π: span of u {res['max_twist_rad']:.4g} "
              f"rad; gauge identity: median |arg(X^β / e^(iu) X)| = {res['gauge_deviation_rad']:.2e} rad "
              f"(max {res['max_gauge_deviation_rad']:.2e})")
    print(f"  time {res['time_s']:.3f} s" + (f", twisted {res['time_twisted_s']:.3f} s" if res["twist"] else "")
          + f"; unreached vertices {res['unreached_vertices']}")


def parser():
    ap = base_parser("transport", "Tangent vectors at one or many source vertices transported to every vertex in "
                     "one vector heat solve (Sharp et al. 2019), torsion-free or twisted by a torsion potential u "
                     "(β = d0 u).", DEFAULT_OUT,
                     mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    add_sources_flag(ap, f"{DEFAULT_SOURCES} vertices spread by farthest-point sampling from logmap's default source")
    ap.add_argument("--vectors", default=None, metavar="FILE",
                    help="the sources and their vectors: lines 'vertex x y z' (3-D, projected onto the tangent "
                         "plane); default: each source's reference edge direction")
    ap.add_argument("--potential", choices=POTENTIALS, default="distance",
                    help="torsion potential u (with --twist): distance (from the nearest source) or height; "
                         "default distance")
    ap.add_argument("--twist", type=float, default=0.0,
                    help="largest twist of u in units of π (default 0: torsion-free)")
    add_heat_time_flags(ap)
    add_intrinsic_flag(ap, default=True)
    add_pictures_flag(ap)
    add_camera_flag(ap)
    return ap


def main(argv=None):
    args = parse_args(parser(), argv)
    res = run_main(run, args.mesh, out=args.out, sources=args.sources, vectors=args.vectors,
                   potential=args.potential, twist=args.twist, t=args.t, t_coef=args.t_coef,
                   pictures=not args.no_pictures, repair=args.repair, intrinsic=args.intrinsic)
    _print(res)
    return res


if __name__ == "__main__":
    main()
