"""Fig. 1: torsion-controlled vector heat method — a log map without and with torsion.

The logarithmic map from a source vertex (vector heat method, Sharp et al. 2019) is computed
with the torsion-free connection and with a connection twisted by a torsion potential u
(β = d0 u, paper Sec. 4.2).  The twisted map's polar angle is the plain one minus
u(x) − u(source) (:mod:`torsion.heat`), so its radial lines twist.  The twisted map is solved
with the twisted operator itself (β as a 1-form, not the gauge shortcut of a potential), so the
report's ``median_twist_deviation_rad`` checks that identity.  Potentials:

* ``"distance"`` (default): u = twist · π · d(x) / max d — the angle turns linearly with the
  geodesic distance d (from the plain log map), radial lines become spirals, the circles stay;
* ``"height"``: u = twist · π · (h(x) − min h) / (max h − min h), h the coordinate along the
  mesh's longest bounding-box axis: the twist varies across the surface.

``strategy`` (``--strategy``): how the log map is computed (:mod:`torsion.heat.toolbox`) —
``hybrid`` (default: the heat-method distance with the affine heat method's polar angle, the
most accurate on real meshes), ``vector_heat`` (Sharp et al. 2019, the paper's Fig. 1) or
``affine_local``; the torsion twists every one of them by −(u(x) − u(source)).

Writes ``fig1_plain.png``, ``fig1_twisted.png`` (polyscope parameterisation of the log-map
coordinates as a checkerboard, ``--style`` local_rad or local_check for polar patterns),
``fig1.png`` (both side by side), ``fig1.npz`` (V, F, source, u, t, log_plain, log_twisted),
and both log maps as tangent coordinates with the source's frame (``fig1_log_plain.npz``,
``fig1_log_twisted.npz``: :func:`torsion.io.write_tangent_field`, potpourri3d's layout).

Many sources (``--sources V …``): the K log maps of one solver in one batched query
(:meth:`torsion.heat.VectorHeatSolver.log_maps`, chunks of multi-column solves), torsion-free
unless ``--twist`` is given (then u is the potential above, ``distance`` from the nearest
source).  Writes ONE archive ``logmaps.npz``: ``log`` (K, nV, 2) — row k the log map from
``sources[k]`` in its own tangent frame —, ``sources``, ``t``, ``strategy``, ``V``, ``F`` (and
``u`` with torsion); the command adds ``logmaps.ply`` with the maps as vertex properties
``log_<k>_0``, ``log_<k>_1`` when K ≤ 16 (:data:`torsion.io.PLY_MAX_STACK`; more maps do not
make a useful PLY: the archive only); ``logmaps.json`` and ``logmaps.png`` (the first four maps).
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from ..errors import InputError, TorsionWarning
from ..dec import d0
from ..heat import DEFAULT_LOG_MAP_STRATEGY, LOG_MAP_STRATEGIES, VectorHeatSolver, check_strategy
from ..io import out_dir, write_json, write_npz, write_tangent_field
from ..laplacian import vertex_tangent_basis
from .distance import warn_unreached_each
from ._common import (add_camera_flag, add_pictures_flag, add_progress_flag, add_sources_flag, base_parser,
                      default_source, draw, heat_time, mesh_line, parse_args, read_mesh, run_main, source_vertices)

DEFAULT_MESH = "genus2.obj"
DEFAULT_OUT = "out/logmap"
POTENTIALS = ("distance", "height")


def check_twist(potential: str, twist) -> float:
    """The torsion potential's kind (one of :data:`POTENTIALS`) and its largest twist (a finite
    number, units of π) of ``logmap`` and ``transport``, checked; returns the twist as a float."""
    if potential not in POTENTIALS:
        raise InputError(f"unknown torsion potential {potential!r}: choose one of {', '.join(POTENTIALS)}")
    try:
        twist = float(twist)
    except (TypeError, ValueError):
        raise InputError(f"twist must be a number, got {twist!r}") from None
    if not np.isfinite(twist):
        raise InputError(f"twist must be finite, got {twist!r}")
    return twist
STYLES = ("checker", "grid", "local_check", "local_rad")


def torsion_potential(mesh, kind: str, twist: float, distance=None) -> np.ndarray:
    """The vertex torsion potential u of the figure (module docstring)."""
    if kind == "distance":
        d = np.nan_to_num(distance, nan=0.0)
        return twist * np.pi * d / max(float(d.max()), 1e-300)
    if kind == "height":
        lo, hi = mesh.V.min(0), mesh.V.max(0)
        h = mesh.V[:, int(np.argmax(hi - lo))]
        return twist * np.pi * (h - h.min()) / max(float(np.ptp(h)), 1e-300)
    raise InputError(f"unknown torsion potential {kind!r}: choose one of {', '.join(POTENTIALS)}")


def run(mesh_path=None, out=DEFAULT_OUT, source=None, potential: str = "distance", twist=None,
        t=None, style: str = "checker", checker_size=None, pictures: bool = True, repair: bool = False,
        render: bool | None = None, strategy: str | None = None, t_coef=None, sources=None,
        progress: bool = True) -> dict:
    """Compute both log maps, write the pictures and data, return the numbers.  With
    ``sources`` (vertex indices, or a string "0,17 33"): the log map from each of them instead
    (module docstring); ``twist`` defaults to 1 (the figure) for one ``source``, 0 for ``sources``.

    ``render`` is the old name of ``pictures`` (kept for old batch settings)."""
    if render is not None:
        pictures = bool(render)
    if style not in STYLES:
        raise InputError(f"unknown style {style!r}: choose one of {', '.join(STYLES)}")
    strategy = check_strategy(strategy)
    if sources is not None and source is not None:
        raise InputError("give either one --source (the figure) or --sources (one log map each), not both")
    mesh = read_mesh(mesh_path, default=DEFAULT_MESH, repair=repair)
    if sources is not None:
        twist = check_twist(potential, 0.0 if twist is None else twist)
        return _run_many(mesh, source_vertices(sources, mesh), out, potential, twist, t, t_coef, strategy, style,
                         checker_size, pictures, progress)
    twist = check_twist(potential, 1.0 if twist is None else twist)
    s = default_source(mesh) if source is None else source
    folder = out_dir(out)

    t0 = time.perf_counter()
    plain_solver = VectorHeatSolver(mesh, **heat_time(t, t_coef))
    # several components: the log map is defined on the source's only; the others stay NaN in
    # fig1.npz / fig1.ply (torsion.heat.reach) and one warning line says how many
    plain = plain_solver.log_map(s, strategy=strategy, return_parts=True, unreachable="nan")
    off = ~np.isfinite(plain["distance"])
    if off.any():
        k = len(np.unique(mesh.vertex_components[off]))
        warnings.warn(f"{int(off.sum())} vertices on {k} other connected component{'s' if k != 1 else ''} are not "
                      f"reachable from source vertex {s}: their log map is NaN (fig1.npz, fig1.ply)", TorsionWarning)
    t1 = time.perf_counter()
    u = torsion_potential(mesh, potential, twist, plain["distance"])
    # the twisted connection ρ + β with β = d0 u as its own operator (not the gauge shortcut of
    # a torsion potential), so that the twist identity below is a check, not a construction
    beta = d0(mesh) @ u
    twisted = VectorHeatSolver(mesh, t=plain_solver.t, torsion=beta).log_map(s, strategy=strategy, return_parts=True,
                                                                             unreachable="nan")
    t2 = time.perf_counter()

    ok = np.isfinite(plain["distance"]) & (np.arange(mesh.nV) != s)
    z0 = plain["log"][:, 0] + 1j * plain["log"][:, 1]
    z1 = twisted["log"][:, 0] + 1j * twisted["log"][:, 1]
    twist_angle = np.angle(z1[ok] * np.conj(z0[ok]))
    expected = -(u[ok] - u[s])
    dev = np.abs(np.angle(np.exp(1j * (twist_angle - expected))))
    dmax = float(np.nanmax(plain["distance"]))
    result = {
        "mesh": mesh.summary(), "vertices": mesh.nV, "faces": mesh.nF, "source": int(s),
        "heat_time": plain_solver.t, "strategy": strategy, "potential": potential, "twist": twist,
        "max_distance": dmax, "max_twist_rad": float(np.max(np.abs(expected))) if ok.any() else 0.0,
        "median_twist_deviation_rad": float(np.median(dev)) if ok.any() else 0.0,
        "time_plain_s": t1 - t0, "time_twisted_s": t2 - t1,
        "unreached_vertices": int(np.sum(~np.isfinite(plain["distance"]))),
    }
    write_npz(folder / "fig1.npz", V=mesh.V, F=mesh.F, source=s, u=u, t=plain_solver.t,
              log_plain=plain["log"], log_twisted=twisted["log"], distance=plain["distance"])
    result["files"] = [str(folder / "fig1.npz")]
    basis = tuple(b[s] for b in vertex_tangent_basis(mesh))       # log_s(x) lives in T_s
    for name, lm in (("plain", plain["log"]), ("twisted", twisted["log"])):
        if np.all(np.isfinite(lm)):
            result["files"].append(str(write_tangent_field(folder / f"fig1_log_{name}.npz", lm, basis)))
    if pictures:
        draw(result, _render, mesh, s, plain["log"], twisted["log"], folder, style,
             checker_size if checker_size is not None else dmax / 12.0)
    write_json(folder / "fig1.json", result)
    result["files"].append(str(folder / "fig1.json"))
    return result


def _run_many(mesh, src, out, potential, twist, t, t_coef, strategy, style, checker_size, pictures, progress):
    """The log map from each of the sources ``src`` in one batched query (module docstring)."""
    folder = out_dir(out)
    t0 = time.perf_counter()
    S = VectorHeatSolver(mesh, **heat_time(t, t_coef))
    u = None
    if twist:
        d = S.geodesic_distance(src, unreachable="nan") if potential == "distance" else None
        u = torsion_potential(mesh, potential, twist, d)
        S.set_torsion_potential(u)
    t1 = time.perf_counter()
    logs = S.log_maps(src, strategy=strategy, unreachable="nan", progress=progress)
    t2 = time.perf_counter()
    unreached = warn_unreached_each(logs, src, "log maps", "logmaps.npz")
    far = np.nanmax(np.hypot(logs[..., 0], logs[..., 1]), axis=1)
    result = {
        "mesh": mesh.summary(), "vertices": mesh.nV, "faces": mesh.nF, "sources": [int(v) for v in src],
        "heat_time": S.t, "strategy": strategy, "potential": potential if twist else None, "twist": twist,
        "max_distance": float(np.max(far)), "max_distance_per_source": [float(x) for x in far],
        "time_setup_s": t1 - t0, "time_log_maps_s": t2 - t1,
        "unreached_values": unreached,
    }
    arrays = dict(V=mesh.V, F=mesh.F, sources=np.array(src), log=logs, t=S.t, strategy=np.array(strategy))
    if u is not None:
        arrays["u"] = u
    write_npz(folder / "logmaps.npz", **arrays)
    result["files"] = [str(folder / "logmaps.npz")]
    if pictures:
        shown = list(range(min(len(src), 4)))
        draw(result, _render_many, mesh, [src[k] for k in shown], logs[shown], folder, style,
             checker_size if checker_size is not None else result["max_distance"] / 12.0)
    write_json(folder / "logmaps.json", result)
    result["files"].append(str(folder / "logmaps.json"))
    return result


def _render_many(mesh, src, logs, folder, style, checker_size):
    """The first log maps, each from its source's side, side by side in ``logmaps.png``."""
    from .. import render

    paths = []
    for v, uv in zip(src, logs):
        p = folder / f"logmaps_{v}.png"
        with render.figure(p, camera=render.upright_camera(mesh.V, facing=mesh.V[v])) as fig:
            fig.mesh(mesh.V, mesh.F).uv("log map", np.nan_to_num(uv), on="vertices", style=style,
                                        checker_size=checker_size)
            fig.points(mesh.V[[v]], name="source", radius=mesh.edge_lengths.mean(), color=(0.9, 0.1, 0.1))
        paths.append(p)
    panel = render.render_panels(paths, folder / "logmaps.png", titles=[f"log map from vertex {v}" for v in src])
    return [str(p) for p in paths] + [str(panel)]


def _render(mesh, s, log0, log1, folder, style, checker_size):
    """The two log maps from the source's side, upright (the camera policy of
    :func:`torsion.render.upright_camera`, turned to face the source)."""
    from .. import render

    camera = render.upright_camera(mesh.V, facing=mesh.V[s])
    paths = []
    for name, uv in (("fig1_plain.png", log0), ("fig1_twisted.png", log1)):
        uv = np.nan_to_num(uv)
        with render.figure(folder / name, camera=camera) as fig:
            fig.mesh(mesh.V, mesh.F).uv("log map", uv, on="vertices", style=style, checker_size=checker_size)
            fig.points(mesh.V[[s]], radius=0.35 * mesh.edge_lengths.mean())
        paths.append(folder / name)
    panel = render.render_panels(paths, folder / "fig1.png",
                                 titles=["log map, torsion-free", "log map with torsion β = d0 u"])
    return [str(p) for p in paths] + [str(panel)]


def _print(res) -> None:
    if "sources" in res:
        src = res["sources"]
        shown = ", ".join(map(str, src[:8])) + (f", … ({len(src)} sources)" if len(src) > 8 else "")
        print(mesh_line(res["mesh"]) + f"; {len(src)} log maps ({res['strategy']}) from vert"
              f"{'ex' if len(src) == 1 else 'ices'} {shown}, heat time t = {res['heat_time']:.4g}"
              + (f", torsion potential {res['potential']} × {res['twist']:g}·π" if res["twist"] else ""))
        print(f"  max distance {res['max_distance']:.4g}; time: set-up {res['time_setup_s']:.3f} s, "
              f"{len(src)} log maps {res['time_log_maps_s']:.3f} s")
        return
    print(mesh_line(res["mesh"]) + f"; source vertex {res['source']}, heat time t = {res['heat_time']:.4g}, "
          f"log map {res['strategy']}")
    print(f"  torsion potential u = {res['potential']}, twist {res['twist']:g}·π: max |u − u(source)| = "
          f"{res['max_twist_rad']:.4g} rad; max distance {res['max_distance']:.4g}")
    print(f"  twist identity: median |arg(log_twisted / log_plain) + (u − u(source))| = "
          f"{res['median_twist_deviation_rad']:.2e} rad")
    print(f"  time: plain {res['time_plain_s']:.3f} s, twisted {res['time_twisted_s']:.3f} s; "
          f"unreached vertices {res['unreached_vertices']}")


def parser():
    ap = base_parser("logmap", "Fig. 1: log map (vector heat method) from a source vertex without and with a "
                     "torsion potential u (connection twisted by β = d0 u).", DEFAULT_OUT,
                     mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    ap.add_argument("--source", type=int, default=None, metavar="V",
                    help="source vertex (default: the interior vertex nearest the top of the bounding box)")
    add_sources_flag(ap, "none: the figure's one --source; with --sources, one log map from each, all in "
                         "logmaps.npz")
    ap.add_argument("--potential", choices=POTENTIALS, default="distance",
                    help="torsion potential u: distance (twist grows with the geodesic distance; from the nearest "
                         "of --sources) or height (along the longest bounding-box axis); default distance")
    ap.add_argument("--twist", type=float, default=None,
                    help="largest twist of u in units of π (default 1; 0, torsion-free, with --sources)")
    ap.add_argument("--t", type=float, default=None, help="heat time (default: mean edge length²)")
    ap.add_argument("--t-coef", type=float, default=None, metavar="C", help="heat time as C × mean edge length²")
    ap.add_argument("--strategy", choices=LOG_MAP_STRATEGIES, default=DEFAULT_LOG_MAP_STRATEGY,
                    help=f"how the log map is computed (default {DEFAULT_LOG_MAP_STRATEGY}): hybrid (heat-method "
                         "distance, affine heat angle), "
                         "vector_heat (Sharp et al. 2019) or affine_local (Soliman & Sharp 2025)")
    ap.add_argument("--style", default="checker", choices=STYLES,
                    help="how the log-map coordinates are drawn (default checker; local_rad / local_check: polar)")
    add_pictures_flag(ap)
    add_camera_flag(ap)
    add_progress_flag(ap)
    return ap


def main(argv=None):
    args = parse_args(parser(), argv)
    res = run_main(run, args.mesh, out=args.out, source=args.source, potential=args.potential,
                   twist=args.twist, t=args.t, style=args.style, pictures=not args.no_pictures,
                   repair=args.repair, strategy=args.strategy, t_coef=args.t_coef, sources=args.sources,
                   progress=not args.no_progress)
    _print(res)
    return res


if __name__ == "__main__":
    main()
