"""``torsion distance``: geodesic distance to one or many source vertices by the heat method.

The heat method (Crane, Weischedel & Wardetzky 2013, Alg. 1) on the factorisations of one
:class:`torsion.heat.VectorHeatSolver` (:meth:`~torsion.heat.VectorHeatSolver.geodesic_distance`,
potpourri3d's ``MeshHeatMethodDistanceSolver(use_robust=False)``):

    u = (M + tL)⁻¹ δ_S,   Y = −∇u/|∇u| per face,   L φ = div Y,

φ shifted so that its mean over the sources of each component is zero.  t is the heat time
(``--t``, or ``--t-coef`` × mean edge length², default 1 ×).  A distance depends on the metric
only: no torsion.  Several sources give the distance to the nearest one, in one solve.

Writes ``distance.npz`` (V, F, sources, distance, t; the command adds ``distance.ply`` with the
distance as a vertex property), ``distance.json`` and ``distance.png`` (the distance as a colour
map with isolines at a round spacing, the sources as red points, seen from the first source's side).  Vertices on
components without a source have no distance: NaN in the files, one warning line.

``--each``: one distance per source instead (:meth:`~torsion.heat.VectorHeatSolver.geodesic_distances`,
chunks of multi-column solves): ``distances.npz`` with ``distance`` (K, nV) — row k from
``sources[k]`` alone —, the command adds ``distances.ply`` with one vertex property
``distance_<k>`` per source when K ≤ 16 (:data:`torsion.io.PLY_MAX_STACK`); ``distances.json``,
``distances.png`` (the first four, side by side).
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from ..errors import TorsionWarning
from ..io import out_dir, write_json, write_npz
from ._common import (add_camera_flag, add_heat_time_flags, add_pictures_flag, add_progress_flag, add_sources_flag,
                      base_parser, default_source, draw, heat_time, mesh_line, parse_args, read_mesh, run_main,
                      source_vertices)

DEFAULT_MESH = "genus2.obj"
DEFAULT_OUT = "out/distance"


def warn_unreached(mesh, values, sources, what: str, files: str) -> int:
    """One warning line when some vertices (on components without a source) are NaN; their count."""
    off = ~np.isfinite(values)
    if off.any():
        k = len(np.unique(mesh.vertex_components[off]))
        frm = f"source vertex {sources[0]}" if len(sources) == 1 else f"the {len(sources)} sources"
        warnings.warn(f"{int(off.sum())} vertices on {k} other connected component{'s' if k != 1 else ''} are not "
                      f"reachable from {frm}: their {what} is NaN ({files})", TorsionWarning)
    return int(off.sum())


def warn_unreached_each(values, sources, what: str, files: str) -> int:
    """One warning line when the rows of ``values`` (one per source: (K, nV[, …])) are NaN on
    vertices off their sources' components; the number of such values."""
    off = ~np.isfinite(values)
    if off.ndim == 3:
        off = off.any(axis=2)
    if off.any():
        warnings.warn(f"{int(off.any(axis=0).sum())} vertices are not reachable from some of the {len(sources)} "
                      f"sources (other connected components): their {what} are NaN there ({files})", TorsionWarning)
    return int(off.sum())


def isoline_period(dmax: float, lines: int = 16) -> float:
    """A round isoline spacing (1, 2, 2.5 or 5 × 10^k) giving about ``lines`` isolines up to ``dmax``."""
    if not dmax > 0:
        return 1.0
    raw = dmax / lines
    k = np.floor(np.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10 ** k >= raw:
            return float(m * 10 ** k)
    return float(10 ** (k + 1))


def isoline_segments(V, F, values, levels) -> np.ndarray:
    """(S, 2, 3) the segments of the isolines {values = c} for every c in ``levels`` (marching
    triangles on the piecewise-linear vertex function; faces with a NaN value are skipped)."""
    V, F = np.asarray(V, float), np.asarray(F)
    segs = []
    fv = np.asarray(values, float)[F]                          # (nF, 3)
    ok = np.isfinite(fv).all(axis=1)
    fv, F = fv[ok], F[ok]
    A, B = V[F], V[np.roll(F, -1, axis=1)]                     # edge k: corner k → corner k + 1
    for c in levels:
        g = fv - c
        gb = np.roll(g, -1, axis=1)
        cross = (g > 0) != (gb > 0)
        two = cross.sum(axis=1) == 2
        if not two.any():
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(cross, g / (g - gb), 0.0)[two]        # where each crossed edge meets c
        P = A[two] + w[:, :, None] * (B[two] - A[two])         # (n, 3 edges, 3)
        first = np.argmax(cross[two], axis=1)
        second = 2 - np.argmax(cross[two][:, ::-1], axis=1)
        rows = np.arange(len(P))
        segs.append(np.stack([P[rows, first], P[rows, second]], axis=1))
    return np.concatenate(segs) if segs else np.zeros((0, 2, 3))


def run(mesh_path=None, out=DEFAULT_OUT, sources=None, t=None, t_coef=None, pictures: bool = True,
        repair: bool = False, each: bool = False, progress: bool = True) -> dict:
    """Heat-method distance from ``sources`` (default: the log map's default source, the interior
    vertex nearest the top of the bounding box) — to the nearest, or with ``each`` one per
    source; writes the files, returns the numbers."""
    from ..heat import VectorHeatSolver

    mesh = read_mesh(mesh_path, default=DEFAULT_MESH, repair=repair)
    src = source_vertices(sources, mesh) or [default_source(mesh)]
    folder = out_dir(out)
    t0 = time.perf_counter()
    S = VectorHeatSolver(mesh, **heat_time(t, t_coef))
    if each:
        return _run_each(mesh, S, src, folder, pictures, progress, t0)
    d = S.geodesic_distance(src, unreachable="nan")
    seconds = time.perf_counter() - t0
    unreached = warn_unreached(mesh, d, src, "distance", "distance.npz, distance.ply")
    ok = d[np.isfinite(d)]
    result = {
        "mesh": mesh.summary(), "vertices": mesh.nV, "faces": mesh.nF, "sources": src, "heat_time": S.t,
        "min_distance": float(ok.min()), "max_distance": float(ok.max()), "median_distance": float(np.median(ok)),
        # the heat method's zero is the mean over the sources: with several, each is only near 0
        "max_abs_distance_at_sources": float(np.max(np.abs(d[src]))),
        "unreached_vertices": unreached, "time_s": seconds,
    }
    write_npz(folder / "distance.npz", V=mesh.V, F=mesh.F, sources=np.array(src), distance=d, t=S.t)
    result["files"] = [str(folder / "distance.npz")]
    if pictures:
        draw(result, _render, mesh, src, d, folder)
    write_json(folder / "distance.json", result)
    result["files"].append(str(folder / "distance.json"))
    return result


def _run_each(mesh, S, src, folder, pictures, progress, t0) -> dict:
    """One heat-method distance per source, in one batched query (module docstring)."""
    D = S.geodesic_distances(src, unreachable="nan", progress=progress)
    seconds = time.perf_counter() - t0
    unreached = warn_unreached_each(D, src, "distances", "distances.npz")
    far = np.nanmax(D, axis=1)
    result = {
        "mesh": mesh.summary(), "vertices": mesh.nV, "faces": mesh.nF, "sources": src, "heat_time": S.t,
        "each": True, "max_distance": float(far.max()), "max_distance_per_source": [float(x) for x in far],
        "min_distance": float(np.nanmin(D)), "unreached_values": unreached, "time_s": seconds,
    }
    write_npz(folder / "distances.npz", V=mesh.V, F=mesh.F, sources=np.array(src), distance=D, t=S.t)
    result["files"] = [str(folder / "distances.npz")]
    if pictures:
        k = min(len(src), 4)
        draw(result, _render_each, mesh, src[:k], D[:k], folder)
    write_json(folder / "distances.json", result)
    result["files"].append(str(folder / "distances.json"))
    return result


def _render_each(mesh, src, D, folder):
    """The first distances, each with its source, side by side in ``distances.png``."""
    from .. import render

    paths = []
    for v, d in zip(src, D):
        paths += _render(mesh, [v], d, folder, name=f"distances_{v}.png")
    panel = render.render_panels(paths, folder / "distances.png", titles=[f"distance from vertex {v}" for v in src])
    return paths + [str(panel)]


def _render(mesh, src, d, folder, name: str = "distance.png"):
    """The distance as a colour map with isolines (a round spacing), the sources as points, from
    the first source's side (the camera policy of :func:`torsion.render.upright_camera`)."""
    from .. import render

    dmax = float(np.nanmax(d))
    path = folder / name
    with render.figure(path, camera=render.upright_camera(mesh.V, facing=mesh.V[src[0]])) as fig:
        fig.mesh(mesh.V, mesh.F).scalar("geodesic distance", d, on="vertices", cmap="viridis", vminmax=(0.0, dmax),
                                        lighten=0.25)
        step = isoline_period(dmax)
        seg = isoline_segments(mesh.V, mesh.F, d, np.arange(step, dmax, step))
        if len(seg):
            fig.curve(seg.reshape(-1, 3), "segments", name="isolines", radius=0.09 * mesh.mean_edge_length,
                      color=(0.05, 0.05, 0.07))
        fig.points(mesh.V[src], name="sources", radius=1.2 * mesh.mean_edge_length, color=(0.9, 0.1, 0.1))
    return [str(path)]


def _print(res) -> None:
    src = res["sources"]
    shown = ", ".join(map(str, src[:8])) + (f", … ({len(src)} sources)" if len(src) > 8 else "")
    if res.get("each"):
        print(mesh_line(res["mesh"]) + f"; {len(src)} distances, one from each of the vertices {shown}, "
              f"heat time t = {res['heat_time']:.4g}")
        print(f"  geodesic distance (heat method): max {res['max_distance']:.4g}; time {res['time_s']:.3f} s; "
              f"unreached values {res['unreached_values']}")
        return
    print(mesh_line(res["mesh"]) + f"; source vert{'ex' if len(src) == 1 else 'ices'} {shown}, "
          f"heat time t = {res['heat_time']:.4g}")
    print(f"  geodesic distance (heat method): min {res['min_distance']:.4g}, max {res['max_distance']:.4g}, "
          f"median {res['median_distance']:.4g}")
    if len(src) > 1:
        print(f"  at the sources (zero in the mean): max |distance| = {res['max_abs_distance_at_sources']:.3g}")
    print(f"  time {res['time_s']:.3f} s; unreached vertices {res['unreached_vertices']}")


def parser():
    ap = base_parser("distance", "Geodesic distance to the nearest of one or many source vertices by the heat "
                     "method (Crane et al. 2013), in one solve.", DEFAULT_OUT,
                     mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    add_sources_flag(ap, "the interior vertex nearest the top of the bounding box, as logmap --source")
    ap.add_argument("--each", action="store_true",
                    help="one distance per source (distances.npz, row k from the k-th source alone) instead of the "
                         "distance to the nearest")
    add_heat_time_flags(ap)
    add_pictures_flag(ap)
    add_camera_flag(ap)
    add_progress_flag(ap)
    return ap


def main(argv=None):
    args = parse_args(parser(), argv)
    res = run_main(run, args.mesh, out=args.out, sources=args.sources, t=args.t, t_coef=args.t_coef,
                   pictures=not args.no_pictures, repair=args.repair, each=args.each, progress=not args.no_progress)
    _print(res)
    return res


if __name__ == "__main__":
    main()
