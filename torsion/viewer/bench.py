"""``torsion view --benchmark``: the timings of the viewer's edits (docs/VIEWER.md, Speed)."""

from __future__ import annotations

import time

import numpy as np

from ..mesh import Mesh
from .state import ViewerState
from .ui import ViewerUI


def benchmark(mesh=None, render_backend: str | None = "openGL3_egl", repeats: int = 3) -> list:
    """Time the viewer's edits (median of ``repeats``) on ``mesh`` (default: the 82k-face
    ``meshgen.jittered_icosphere(level=6)``).

    Columns: ``compute`` (ViewerState: solves, Hodge parts, display data), ``update`` (pushing
    the results into polyscope), ``draw`` (rendering one frame; on a machine without a GPU this
    is software rasterisation and says nothing about a desktop).  ``ratio`` = compute + update
    relative to the first compute in the same run, which includes the one-time factorisations.
    Prints the table and returns the rows.
    """
    import statistics
    import warnings

    from .. import meshgen
    from ..mesh import as_mesh

    if mesh is None:
        g = meshgen.jittered_icosphere(level=6)
        mesh = g if isinstance(g, Mesh) else as_mesh(*g)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        st = ViewerState(mesh, n=4)
        ui = ps = None
        if render_backend:
            from .. import render
            try:
                render.init(render_backend)
                import polyscope as ps
                ps.set_SSAA_factor(1)             # as in the interactive window
                ui = ViewerUI(st)
            except render.RenderError:
                ui = ps = None

        def measure(action, lazy=None, register=False):
            action()
            t = time.perf_counter()
            st.compute()
            if lazy is not None:
                lazy()
            t1 = time.perf_counter()
            if ui is not None:
                ui.register() if register else ui.refresh()
            t2 = time.perf_counter()
            if ps is not None:
                ps.request_redraw()
                ps.frame_tick()
            t3 = time.perf_counter()
            return t1 - t, t2 - t1, t3 - t2

        c, u, d = measure(lambda: None, register=True)
        rows.append(("first compute (factorisations, once)", c, u, d))
        first = c + u
        rng = np.random.default_rng(0)
        faces = rng.integers(0, mesh.nF, 64)

        def timed(label, action, lazy=None):
            res = [measure(lambda r=r: action(r), lazy) for r in range(repeats)]
            rows.append((label,) + tuple(statistics.median(x[i] for x in res) for i in range(3)))

        def move(r):                  # move one singularity to a vertex of a random face
            v = sorted(st.singularities)[0]
            k = st.singularities[v]
            st.remove_singularity(v)
            st.add_singularity(int(mesh.F[faces[r]][0]), k)
        timed("move a singularity", move)
        timed("add a torsion bump", lambda r: st.add_bump(face=int(faces[20 + r]), radius=0.1, amplitude=2.0))

        def amp(r):
            st.bumps[-1].amplitude = 1.0 + 0.3 * r
            st._edit()
        timed("drag the bump amplitude slider", amp)
        timed("linear potential slider", lambda r: st.set_linear_potential(1.0 + r, "y"))
        timed("switch reference (α^LC ↔ η)", lambda r: st.set_reference("hinge" if r % 2 == 0 else "levi_civita"))
        st.set_log_source(int(mesh.F[0][0]))
        for strategy in ("hybrid", "vector_heat"):
            st.set_log_strategy(strategy)
            timed(f"edit + log map ({strategy}, twisted)",
                  lambda r: st.add_bump(face=int(faces[30 + r]), radius=0.1, amplitude=1.0), lazy=st.log_map)
        timed("edit + optimal field (gauge e^{inf} u0)",
              lambda r: st.add_bump(face=int(faces[40 + r]), radius=0.1, amplitude=1.0), lazy=st.optimal_field)
        if st.n % 2 == 0:
            st.set_alignment("curvature")
            timed("edit + curvature-aligned optimal field",
                  lambda r: st.add_bump(face=int(faces[50 + r]), radius=0.1, amplitude=1.0), lazy=st.optimal_field)
            st.set_alignment("none")
        f0 = int(faces[63])
        st.add_constraint(f0, mesh.frames[0][f0])
        st.set_hard_constraints(True)
        timed("edit + optimal field with a hard constraint",
              lambda r: st.add_bump(face=int(faces[56 + r]), radius=0.1, amplitude=1.0), lazy=st.optimal_field)
    print(f"viewer edits on {mesh.nF} faces, {mesh.nV} vertices, median of {repeats} "
          f"({'backend ' + ps.get_render_engine_backend_name() if ps is not None else 'no polyscope backend'})")
    print(f"  {'edit':48s} {'compute s':>10s} {'update s':>9s} {'draw s':>8s} {'(compute+update)/first':>23s}")
    for label, c, u, d in rows:
        print(f"  {label:48s} {c:10.3f} {u:9.3f} {d:8.3f} {(c + u) / first:23.3f}")
    return rows
