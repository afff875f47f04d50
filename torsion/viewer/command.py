"""``torsion view``: the viewer's command line (a window, or ``--screenshot`` headless)."""

from __future__ import annotations

import argparse

from ..apps.options import (Deprecated, add_camera_flag, add_sources_flag, apply_shared, default_source,
                            source_vertices)
from ..errors import InputError
from .bench import benchmark
from .state import AXES, DUALS, REFERENCES, ViewerState
from .ui import OVERLAY_KEYS, SURFACE_KEYS, SURFACE_QUANTITIES, ViewerUI, screenshot


def parser():
    ap = argparse.ArgumentParser(prog="torsion view", description=(
        "Interactive viewer: choose the reference connection and n, click to add singularities or "
        "torsion bumps, see curvature, torsion and its Hodge parts, parallel / optimal fields, stripes, "
        "the log map, geodesic distance, transport and extend_scalar from source vertices.  --screenshot "
        "renders headless (EGL) and exits."))
    ap.add_argument("mesh", nargs="?", default=None, metavar="MESH",
                    help="triangle mesh (OBJ, OFF, PLY, STL); default: bundled torus.obj")
    ap.add_argument("--repair", action="store_true",
                    help="remove duplicate faces and fix the orientation instead of refusing the mesh")
    ap.add_argument("--out", default="out/viewer", metavar="DIR",
                    help="folder the 'save' button (and --save) writes to (default: out/viewer)")
    ap.add_argument("--n", type=int, default=1, help="field symmetry (1 vector, 2 line, 4 cross field)")
    ap.add_argument("--reference", choices=REFERENCES + ("lc",), default="levi_civita",
                    help="reference connection: levi_civita (α^LC, Eq. 10; alias lc, default) or hinge (η)")
    ap.add_argument("--dual", choices=DUALS, default="barycentric",
                    help="dual of α^LC and of τ = α − α^LC (default barycentric)")
    ap.add_argument("--singularities", nargs="+", action="extend", default=[], metavar="V:K",
                    help="singularities of index K/n at vertices V (default: suggested ones, Poincaré–Hopf)")
    ap.add_argument("--singularity", dest="singularities", action=Deprecated, new="--singularities",
                    nargs=1, store=lambda ns, v: ns.singularities.extend(v))
    ap.add_argument("--bump", action="append", default=[], metavar="FACE:AMPLITUDE[:RADIUS]",
                    help="Gaussian torsion bump at a face (repeatable)")
    ap.add_argument("--linear", type=float, default=0.0, help="linear potential amplitude (rad)")
    ap.add_argument("--axis", choices=list(AXES), default="z", help="axis of the linear potential")
    ap.add_argument("--show", choices=list(SURFACE_KEYS), default="K",
                    help="surface colour: " + ", ".join(f"{k} = {v}" for k, v in SURFACE_KEYS.items()))
    ap.add_argument("--overlay", default="field",
                    help="comma-separated overlays: " + ", ".join(f"{k} = {v}" for k, v in OVERLAY_KEYS.items())
                    + " (default: field)")
    ap.add_argument("--source", type=int, default=None, metavar="V",
                    help="log-map source vertex (as logmap --source; shows the log map with --show logmap; default "
                         "with --show logmap / distance / extend or --overlay transport: logmap's default source)")
    ap.add_argument("--log-source", dest="source", action=Deprecated, new="--source", nargs=1, type=int,
                    store=lambda ns, v: setattr(ns, "source", v[0]))
    add_sources_flag(ap, "--source only; with --show distance / extend or --overlay transport and no --source, "
                         "the first is the log-map source too")
    ap.add_argument("--stripe-frequency", type=float, default=None,
                    help="stripes along the bounding-box diagonal (default: one per 6 mean edge lengths)")
    ap.add_argument("--stripes-of", choices=("parallel", "optimal"), default="parallel",
                    help="field the stripes show (default: the parallel field)")
    ap.add_argument("--screenshot", default=None, metavar="PNG", help="render headless to PNG and exit")
    add_camera_flag(ap)
    ap.add_argument("--save", action="store_true", help="with --screenshot: also write the --out files")
    ap.add_argument("--backend", default=None, metavar="NAME",
                    help="polyscope backend (default: a window, openGL3_glfw; openGL3_egl for --screenshot)")
    ap.add_argument("--benchmark", action="store_true",
                    help="time the interactive edits (default mesh: an 82k-face jittered icosphere) and exit")
    return ap


def _parse_pairs(items, what):
    out = []
    for it in items:
        parts = it.split(":")
        try:
            out.append([float(p) for p in parts])
        except ValueError:
            raise InputError(f"bad {what} {it!r}: expected numbers separated by ':'") from None
    return out


def build_state(args) -> ViewerState:
    from ..io import read_mesh

    mesh = read_mesh(args.mesh, default="torus.obj", repair=args.repair)
    sing = None
    if args.singularities:
        sing = {}
        for p in _parse_pairs(args.singularities, "singularity"):
            if len(p) != 2:
                raise InputError(f"bad singularity {p}: expected V:K")
            sing[int(p[0])] = sing.get(int(p[0]), 0) + int(p[1])
    st = ViewerState(mesh, n=args.n, reference=args.reference, dual=args.dual, singularities=sing)
    for p in _parse_pairs(args.bump, "bump"):
        if len(p) not in (2, 3):
            raise InputError(f"bad bump {p}: expected FACE:AMPLITUDE[:RADIUS]")
        st.add_bump(face=int(p[0]), amplitude=p[1], radius=p[2] if len(p) == 3 else 0.12)
    if args.linear:
        st.set_linear_potential(args.linear, args.axis)
    if args.source is not None:
        st.set_log_source(args.source)
    if args.sources:
        for v in source_vertices(args.sources, mesh):
            if v != st.log_source:
                st.add_source(v)
    if st.log_source is None and (args.show in ("logmap", "distance", "extend") or "transport" in args.overlay):
        st.set_log_source(default_source(mesh))      # as logmap / distance: a source to show them from
    if args.stripe_frequency is not None:
        st.set_stripe_frequency(args.stripe_frequency)
    st.stripes_of = args.stripes_of
    return st


def _quiet_exit():
    """polyscope's exit hook raises if init failed; give it a (do-nothing) backend first."""
    try:
        import polyscope as ps
        if not ps.is_initialized():
            ps.set_allow_headless_backends(True)
            ps.init("openGL_mock")
    except Exception:  # noqa: BLE001
        pass


def main(argv=None) -> ViewerState:
    args = parser().parse_args(argv)
    apply_shared(args)
    if args.benchmark:
        from ..io import read_mesh
        benchmark(None if args.mesh is None else read_mesh(args.mesh), render_backend=args.backend or "openGL3_egl")
        return None
    st = build_state(args)
    import polyscope as ps
    from .. import render

    if args.screenshot:
        render.init(args.backend or "openGL3_egl")
    else:
        import os
        if args.backend is None and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise render.RenderError("cannot open the viewer window: no display (DISPLAY is not set); "
                                     "use --screenshot PNG for a headless picture")
        ps.set_use_prefs_file(False)
        ps.set_program_name("torsion viewer")
        ps.set_verbosity(0)
        try:
            ps.init(args.backend or "openGL3_glfw")
        except Exception as exc:  # noqa: BLE001
            import atexit
            atexit.register(_quiet_exit)
            reason = render.one_line(exc)
            raise render.RenderError(f"cannot open the viewer window: {reason} "
                                     "(use --screenshot PNG for a headless picture)") from None
        ps.set_verbosity(1)
        ps.set_ground_plane_mode("none")
        up = render.upright_up(st.mesh.V)                 # the camera policy's up (or --up) in the window too
        k = int(abs(up).argmax())
        ps.set_up_dir(("neg_" if up[k] < 0 else "") + "xyz"[k] + "_up")
    ui = ViewerUI(st, out=args.out)
    ui.surface = SURFACE_QUANTITIES.index(SURFACE_KEYS[args.show])
    overlays = [o.strip() for o in args.overlay.split(",") if o.strip()]
    bad = [o for o in overlays if o not in OVERLAY_KEYS]
    if bad:
        raise InputError(f"unknown overlay {bad[0]!r}; choose from {', '.join(OVERLAY_KEYS)}")
    for k in ui.show:
        ui.show[k] = False
    for o in overlays:
        ui.show[OVERLAY_KEYS[o]] = True
    ui.register()
    print(st.status)
    if args.screenshot:
        ui.refresh(force=True)
        screenshot(args.screenshot, points=st.mesh.V)
        if args.save:
            st.save(args.out, screenshot=False)
        return st
    ps.set_build_gui(True)
    ps.set_user_callback(ui)
    ps.show()
    return st


if __name__ == "__main__":
    main()
