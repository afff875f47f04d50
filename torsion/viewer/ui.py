"""The viewer's ImGui layer: :class:`ViewerUI`, the polyscope user callback over a
:class:`~torsion.viewer.state.ViewerState`, and the screenshot of its scene."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import TorsionError
from .state import ALIGNMENTS, AXES, DUALS, REFERENCES, ViewerState

REFERENCE_LABELS = {"levi_civita": "α^LC (Eq. 10)", "hinge": "hinge η"}
CLICK_MODES = ("add singularity", "remove singularity", "torsion bump", "log-map source",
               "add a source (distance, transport)", "constraint (press on a face, drag a direction)",
               "remove constraint")
LOG_STRATEGY_LABELS = {"hybrid": "hybrid (heat-method distance, affine angle)",
                       "vector_heat": "vector heat (Sharp et al. 2019)", "affine_local": "affine local"}
SURFACE_QUANTITIES = ("none", "angle defect K", "curvature of α", "torsion potential f", "|τ|",
                      "|τ exact|", "|τ co-exact|", "|τ harmonic|", "stripes", "log map distance",
                      "geodesic distance", "nearest source (extend_scalar)", "parametrization (checkerboard)")
SURFACE_KEYS = dict(zip(("none", "K", "curvature", "potential", "tau", "exact", "coexact", "harmonic",
                         "stripes", "logmap", "distance", "extend", "param"), SURFACE_QUANTITIES))
#: surface quantities drawn from the sources (a click on a source keeps them on screen)
SOURCE_SURFACES = ("log map distance", "geodesic distance", "nearest source (extend_scalar)")
OVERLAY_KEYS = {"field": "parallel field", "optimal": "optimal field", "tau": "torsion τ", "exact": "τ exact",
                "coexact": "τ co-exact", "harmonic": "τ harmonic", "transport": "transported vector"}


class ViewerUI:
    """The polyscope user callback over a :class:`ViewerState` (``ps.set_user_callback(ui)``).

    ``imgui`` and ``ps`` default to ``polyscope.imgui`` and ``polyscope``; tests may pass a
    scripted stand-in for ``imgui`` that returns chosen widget values.
    """

    MESH = "mesh"
    MAX_GLYPHS = 1500            # field glyphs on screen (evenly spread faces)

    def __init__(self, state: ViewerState, out="out/viewer", imgui=None, ps=None):
        if ps is None:
            import polyscope as ps
        if imgui is None:
            import polyscope.imgui as imgui
        self.state, self.ps, self.im = state, ps, imgui
        self.out = str(out)
        self.click_mode = 0
        self.sing_k = 1
        self.bump_radius = 0.12
        self.bump_amplitude = float(np.pi)
        self.surface = 1
        self.show = {"parallel field": True, "optimal field": False, "torsion τ": False,
                     "τ exact": False, "τ co-exact": False, "τ harmonic": False, "transported vector": False}
        self.auto = True
        self.frames = 0
        self.saved: list = []
        self.message = "click on the mesh (the click mode below says what a click does)"
        self._shown_version = -2
        self._registered = False
        self._sing_vertices = np.zeros(0, np.int64)
        self._layout: dict = {}
        self._drag = None                  # (face, start point, navigation style) while a constraint is dragged
        self._dragged = False              # a drag just ended (its click selection is not a new pick)

    # ---------------------------------------------------------------- polyscope scene
    def register(self) -> None:
        m = self.state.mesh
        s = self.ps.register_surface_mesh(self.MESH, m.V, m.F, color=(0.82, 0.84, 0.88), smooth_shade=False)
        s.set_edge_width(0.0)
        self._registered = True
        self.refresh(force=True)

    def handle_pick(self, element_type: str, index: int, position) -> str:
        """Apply the click mode to a pick on the mesh (element type 'vertex'/'face'/...)."""
        st = self.state
        face = int(index) if element_type == "face" else None
        if element_type == "vertex":
            position = st.mesh.V[int(index)]
        mode = CLICK_MODES[self.click_mode]
        try:
            if mode == "add singularity":
                v = int(index) if element_type == "vertex" else st.nearest_vertex(position, face)
                st.add_singularity(v, self.sing_k)
                msg = f"singularity {self.sing_k}/{st.n} at vertex {v}"
            elif mode == "remove singularity":
                v = st.nearest_singularity(position)
                msg = f"removed singularity at vertex {v}" if v is not None and st.remove_singularity(v) \
                    else "no singularity to remove"
            elif mode == "torsion bump":
                st.add_bump(point=position, radius=self.bump_radius, amplitude=self.bump_amplitude)
                msg = f"torsion bump at {np.round(position, 3).tolist()}"
            elif mode == "log-map source":
                v = int(index) if element_type == "vertex" else st.nearest_vertex(position, face)
                st.set_log_source(v)
                if SURFACE_QUANTITIES[self.surface] not in SOURCE_SURFACES:
                    self.surface = SURFACE_QUANTITIES.index("log map distance")
                msg = f"log-map source: vertex {v}"
            elif mode.startswith("add a source"):
                v = int(index) if element_type == "vertex" else st.nearest_vertex(position, face)
                st.add_source(v)
                if SURFACE_QUANTITIES[self.surface] not in SOURCE_SURFACES:
                    self.surface = SURFACE_QUANTITIES.index("geodesic distance")
                msg = f"source vertex {v}: {len(st.sources())} sources"
            elif mode == "remove constraint":
                f = st.nearest_constraint(position)
                msg = f"removed the constraint at face {f}" if f is not None and st.remove_constraint(f) \
                    else "no constraint to remove"
            else:                          # constraint mode: the press-and-drag (_poll_drag) places it;
                # polyscope's click selection that follows it must not overwrite the drag's message
                msg = self.message if self._dragged else "press on a face and drag a direction, then release"
                self._dragged = False
        except TorsionError as exc:
            msg = f"error: {exc}"
        self.message = msg
        return msg

    def handle_drag(self, face: int, start, end) -> str:
        """A constraint at ``face`` along the drag ``start`` → ``end`` (surface points under the
        mouse at press and release; :meth:`ViewerState.constraint_from_drag`)."""
        try:
            d = self.state.constraint_from_drag(face, start, end)
            msg = f"constraint at face {face}: direction {np.round(d, 3).tolist()}"
            self.show["optimal field"] = True
        except TorsionError as exc:
            msg = f"error: {exc}"
        self.message = msg
        return msg

    def _pick_mesh(self, screen):
        """(face or None, point or None) under the screen position (polyscope's pick)."""
        try:
            r = self.ps.pick(screen_coords=tuple(float(x) for x in screen))
        except Exception:  # noqa: BLE001 — a backend without picking
            return None, None
        if not getattr(r, "is_hit", False):
            return None, None
        pos = np.asarray(r.position, dtype=float)
        if r.structure_name != self.MESH:
            return None, pos
        data = getattr(r, "structure_data", {}) or {}
        if data.get("element_type") == "face":
            return int(data.get("index", r.local_index)), pos
        return int(np.argmin(np.linalg.norm(self.state.mesh.face_barycenters - pos, axis=1))), pos

    def _poll_drag(self) -> None:
        """The constraint click mode: press on a face (the camera stops navigating while the
        button is down), release where the direction points; then :meth:`handle_drag`."""
        im, ps = self.im, self.ps
        if not CLICK_MODES[self.click_mode].startswith("constraint"):
            return
        try:
            over_ui = bool(im.GetIO().WantCaptureMouse)
        except Exception:  # noqa: BLE001 — a scripted stand-in without the io object
            over_ui = False
        if self._drag is None and not over_ui and im.IsMouseClicked(0):
            face, pos = self._pick_mesh(im.GetMousePos())
            if face is not None:
                nav = ps.get_navigation_style()
                ps.set_navigation_style("none")
                self._drag = (face, pos, nav)
                self.message = f"dragging a direction from face {face} …"
        elif self._drag is not None and im.IsMouseReleased(0):
            face, start, nav = self._drag
            self._drag = None
            ps.set_navigation_style(nav)
            _, end = self._pick_mesh(im.GetMousePos())
            if end is None:
                try:
                    end = np.asarray(ps.screen_coords_to_world_position(tuple(im.GetMousePos())), dtype=float)
                except Exception:  # noqa: BLE001
                    end = None
            if end is None or not np.all(np.isfinite(end)):
                self.message = "release the drag over the mesh (or near it) to give a direction"
            else:
                self.handle_drag(face, start, end)
            self._dragged = True

    def _poll_selection(self) -> None:
        ps = self.ps
        try:
            if not ps.have_selection():
                return
            sel = ps.get_selection()
        except Exception:  # noqa: BLE001 — old polyscope without selection API
            return
        if sel.is_hit and sel.structure_name == self.MESH:
            et = sel.structure_data.get("element_type", "")
            self.handle_pick(str(et), int(sel.structure_data.get("index", sel.local_index)), sel.position)
        elif sel.is_hit and sel.structure_name == "singularities":     # a click on a singularity's sphere
            i = int(sel.structure_data.get("index", sel.local_index))
            if 0 <= i < len(self._sing_vertices):
                self.handle_pick("vertex", int(self._sing_vertices[i]), None)
        ps.reset_selection()

    def refresh(self, force: bool = False) -> None:
        """Recompute (if needed) and push the state's results into polyscope."""
        st = self.state
        if not self._registered:
            return
        if not force and self._shown_version == self._view_key():
            return
        res = st.compute()
        ps, m = self.ps, st.mesh
        s = ps.get_surface_mesh(self.MESH)
        t0 = time.perf_counter()
        name = SURFACE_QUANTITIES[self.surface]
        e1, e2 = m.frames
        # surface colour
        if name == "angle defect K":
            s.add_scalar_quantity(name, m.angle_defect, defined_on="vertices", enabled=True, cmap="coolwarm",
                                  vminmax=_sym(m.angle_defect))
        elif name == "curvature of α" and res:
            c = np.nan_to_num(res["curvature"])
            s.add_scalar_quantity(name, c, defined_on="vertices", enabled=True, cmap="coolwarm", vminmax=_sym(c))
        elif name == "torsion potential f":
            f = st.potential()
            s.add_scalar_quantity(name, f, defined_on="faces", enabled=True, cmap="coolwarm", vminmax=_sym(f))
        elif name.startswith("|τ") and res:
            key = {"|τ|": "tau", "|τ exact|": "tau_exact", "|τ co-exact|": "tau_coexact",
                   "|τ harmonic|": "tau_harmonic"}[name]
            val = np.linalg.norm(res[key + "_vectors"], axis=1)
            # the range follows the data (as for the potential): 0 … 98th percentile, so that one
            # large bump does not leave every other face at the bottom of the colormap
            s.add_scalar_quantity(name, val, defined_on="faces", enabled=True, cmap="viridis",
                                  vminmax=_upper(val))
        elif name == "stripes":
            uv = st.stripes()
            if uv is not None:
                _show_stripes(s, uv)
        elif name == "log map distance":
            lm = st.log_map()
            if lm is not None:
                _show_log_map(s, lm, st)
        elif name == "geodesic distance":
            d = st.geodesic_distance()
            if d is not None:
                _show_distance(s, name, d)
        elif name == "parametrization (checkerboard)":
            p = st.parametrization()
            if p is not None:
                s.add_parameterization_quantity(name, p.uv.reshape(-1, 2), defined_on="corners", enabled=True,
                                                viz_style="checker", checker_size=1.0)
                if p.cut.any():           # the seam the map is cut along
                    v, e = np.unique(m.E[p.cut], return_inverse=True)
                    ps.register_curve_network("seam", m.V[v], e.reshape(-1, 2), radius=0.0015, color=(0.05, 0.05, 0.05))
        elif name == "nearest source (extend_scalar)":
            x = st.extend_scalar()
            if x is not None:
                s.add_scalar_quantity(name, np.nan_to_num(x), defined_on="vertices", enabled=True, cmap="viridis",
                                      vminmax=(0.0, float(max(len(st.sources()) - 1, 1))))
        if name != "parametrization (checkerboard)" and ps.has_curve_network("seam"):
            ps.remove_curve_network("seam")
        if name == "none":
            for q in SURFACE_QUANTITIES[1:]:
                try:
                    s.remove_quantity(q, error_if_absent=False)
                except Exception:  # noqa: BLE001
                    pass
        # vector quantities: at most MAX_GLYPHS evenly spread faces, branches sized to their spacing
        mask, L, _ = self._glyphs(st.n)
        vec = {"torsion τ": "tau", "τ exact": "tau_exact", "τ co-exact": "tau_coexact", "τ harmonic": "tau_harmonic"}
        for label, key in vec.items():
            if self.show[label] and res:
                W = np.where(mask[:, None], res[key + "_vectors"], 0.0)
                # "standard": polyscope scales the longest vector to `length` (× scene length scale)
                s.add_vector_quantity(label, W, defined_on="faces", enabled=True, vectortype="standard",
                                      length=self._glyphs(1)[1] / ps.get_length_scale(), radius=0.0015,
                                      color=(0.8, 0.3, 0.1))
            else:
                s.remove_quantity(label, error_if_absent=False)
        def face_field(label, z, color):         # an n-direction face field's glyphs, or none
            if z is None:
                s.remove_quantity(label, error_if_absent=False)
                return
            z = np.where(mask, z, 0.0)
            s.add_tangent_vector_quantity(label, np.stack([z.real, z.imag], 1), e1, e2,
                                          n_sym=st.n, defined_on="faces", enabled=True,
                                          length=L / ps.get_length_scale(), radius=0.0012, color=color)

        face_field("parallel field", res.get("field") if self.show["parallel field"] else None, (0.1, 0.1, 0.12))
        face_field("optimal field", st.optimal_field() if self.show["optimal field"] else None, (0.1, 0.3, 0.8))
        tr = st.transport() if self.show["transported vector"] else None
        if tr is not None:
            X, Y, _ = self._vertex_frames()
            z = np.where(self._vertex_glyphs() & np.isfinite(tr), tr, 0.0)
            z = np.where(np.abs(z) > 0, z / np.where(np.abs(z) > 0, np.abs(z), 1.0), 0.0)
            s.add_tangent_vector_quantity("transported vector", np.stack([z.real, z.imag], 1), X, Y, n_sym=1,
                                          defined_on="vertices", enabled=True, length=L / ps.get_length_scale(),
                                          radius=0.0015, color=(0.95, 0.45, 0.05))
        else:
            s.remove_quantity("transported vector", error_if_absent=False)
        # direction constraints: an arrow per constrained face
        if st.constraints:
            fs = np.fromiter(st.constraints, dtype=np.int64)
            W = np.zeros((m.nF, 3))
            W[fs] = np.array([st.constraints[f] for f in fs])
            s.add_vector_quantity("constraints", W, defined_on="faces", enabled=True, vectortype="ambient",
                                  length=2.5 * self._glyphs(1)[1] / ps.get_length_scale(), radius=0.004,
                                  color=(0.85, 0.1, 0.1))
        else:
            s.remove_quantity("constraints", error_if_absent=False)
        # singularities and bump centres as points
        if st.singularities:
            vs = np.fromiter(st.singularities, dtype=np.int64)
            self._sing_vertices = vs
            ks = np.array([st.singularities[v] for v in vs], float)
            pc = ps.register_point_cloud("singularities", m.V[vs], radius=0.012, color=(0.9, 0.1, 0.1))
            col = np.where(ks[:, None] > 0, [[0.86, 0.12, 0.12]], [[0.12, 0.3, 0.9]])
            pc.add_color_quantity("sign", col, enabled=True)
        elif ps.has_point_cloud("singularities"):
            ps.remove_point_cloud("singularities")
        if st.bumps:
            ps.register_point_cloud("bump centres", np.array([b.center for b in st.bumps]), radius=0.007,
                                    color=(0.95, 0.7, 0.1))
        elif ps.has_point_cloud("bump centres"):
            ps.remove_point_cloud("bump centres")
        src = st.sources() if name in SOURCE_SURFACES or self.show["transported vector"] else []
        if name == "log map distance":
            src = src[:1]
        if src:
            ps.register_point_cloud("sources", m.V[src], radius=0.012, color=(0.1, 0.7, 0.2))
        elif ps.has_point_cloud("sources"):
            ps.remove_point_cloud("sources")
        st.timings["polyscope upload"] = time.perf_counter() - t0
        self._shown_version = self._view_key()

    def _view_key(self):
        """What the picture depends on beyond the state's edit counter."""
        st = self.state
        return (st._version, self.surface, tuple(self.show.values()), st.n, st.alignment, st.alignment_weight,
                st.hard_constraints, tuple(sorted(st.constraints)), st.log_strategy, tuple(st.sources()))

    def _glyphs(self, n: int):
        """(mask, branch length, spacing) of the field glyphs (:func:`torsion.render.glyph_layout`)."""
        key = ("glyphs", int(n))
        if key not in self._layout:
            from ..render.glyphs import glyph_layout
            self._layout[key] = glyph_layout(self.state.mesh.V, self.state.mesh.F, self.MAX_GLYPHS, n)
        return self._layout[key]

    def _vertex_frames(self):
        if "vertex frames" not in self._layout:
            from ..laplacian import vertex_tangent_basis
            self._layout["vertex frames"] = vertex_tangent_basis(self.state.mesh)
        return self._layout["vertex frames"]

    def _vertex_glyphs(self) -> np.ndarray:
        """(nV,) bool: the vertices that get a glyph of a vertex field (one per glyph face)."""
        if "vertex glyphs" not in self._layout:
            mask = self._glyphs(1)[0]
            shown = np.zeros(self.state.mesh.nV, bool)
            shown[self.state.mesh.F[mask, 0]] = True
            self._layout["vertex glyphs"] = shown
        return self._layout["vertex glyphs"]

    def screenshot(self, path, size=(1024, 768)) -> Path:
        """Refresh and photograph the scene, framed on the mesh (:func:`screenshot`)."""
        self.refresh()
        return screenshot(path, size=size, points=self.state.mesh.V)

    # ---------------------------------------------------------------- the callback
    def __call__(self) -> None:
        im, st = self.im, self.state
        self.frames += 1
        self._poll_drag()
        self._poll_selection()
        im.PushItemWidth(180)
        im.TextUnformatted(f"{st.mesh.name}: V={st.mesh.nV} F={st.mesh.nF} χ={st.mesh.euler_characteristic} "
                           f"genus={st.mesh.genus}")
        im.TextWrapped(st.status)
        im.TextWrapped(self.message)
        if st.timings:
            im.TextWrapped("last update: " + ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in st.timings.items()))
        ch, self.auto = im.Checkbox("recompute on every edit", self.auto)
        im.SameLine()
        if im.Button("recompute"):
            self.refresh(force=True)
        ch, self.out = im.InputText("save folder", self.out)
        im.SameLine()
        if im.Button("save"):
            try:
                self.saved = st.save(self.out)
                self.message = "saved " + ", ".join(str(p) for p in self.saved)
            except (TorsionError, OSError) as exc:
                self.message = f"error: cannot save: {exc}"
        im.Separator()
        if im.CollapsingHeader("Connection", im.ImGuiTreeNodeFlags_DefaultOpen):
            ch, r = im.Combo("reference", REFERENCES.index(st.reference), [REFERENCE_LABELS[x] for x in REFERENCES])
            if ch:
                st.set_reference(reference=REFERENCES[r])
            ch, d = im.Combo("dual", DUALS.index(st.dual), list(DUALS))
            if ch:
                try:
                    st.set_reference(dual=DUALS[d])
                except TorsionError as exc:
                    st.status = f"error: {exc}"
            ch, n = im.InputInt("n (symmetry)", st.n)
            if ch and n >= 1:
                st.set_n(n)
        if im.CollapsingHeader("Click on the mesh to ...", im.ImGuiTreeNodeFlags_DefaultOpen):
            for i, mode in enumerate(CLICK_MODES):
                if im.RadioButton(mode, self.click_mode == i):
                    self.click_mode = i
            ch, k = im.InputInt("index k (index = k/n)", self.sing_k)
            if ch and k != 0:
                self.sing_k = k
            ch, r = im.SliderFloat("bump radius (× diagonal)", self.bump_radius, 0.01, 0.5)
            if ch:
                self.bump_radius = r
            ch, a = im.SliderFloat("bump amplitude (rad)", self.bump_amplitude, -2 * np.pi, 2 * np.pi)
            if ch:
                self.bump_amplitude = a
        if im.CollapsingHeader("Singularities", im.ImGuiTreeNodeFlags_DefaultOpen):
            chi = st.mesh.euler_characteristic
            im.TextUnformatted(f"{len(st.singularities)} singularities, Σ index = {st.index_sum():g}, χ = {chi}")
            if im.Button("suggest (Poincaré–Hopf)"):
                st.suggest_singularities()
            im.SameLine()
            if im.Button("clear singularities"):
                st.clear_singularities()
        if im.CollapsingHeader("Torsion potential f", im.ImGuiTreeNodeFlags_DefaultOpen):
            im.TextUnformatted(f"{len(st.bumps)} Gaussian bumps")
            im.SameLine()
            if im.Button("clear bumps"):
                st.clear_bumps()
            if st.bumps:
                ch, a = im.SliderFloat("last bump amplitude", st.bumps[-1].amplitude, -2 * np.pi, 2 * np.pi)
                if ch:
                    st.bumps[-1].amplitude = a
                    st._edit()
                ch, r = im.SliderFloat("last bump radius", st.bumps[-1].radius / st.diagonal, 0.01, 0.5)
                if ch:
                    st.bumps[-1].radius = r * st.diagonal
                    st._edit()
            axes = list(AXES)
            ch, ax = im.Combo("linear potential axis", axes.index(st.linear.axis), axes)
            if ch:
                st.set_linear_potential(st.linear.amplitude, axes[ax])
            ch, a = im.SliderFloat("linear potential (rad)", st.linear.amplitude, -4 * np.pi, 4 * np.pi)
            if ch:
                st.set_linear_potential(a, st.linear.axis)
        if im.CollapsingHeader("Optimal field: alignment and constraints", im.ImGuiTreeNodeFlags_DefaultOpen):
            ch, a = im.Combo("alignment", ALIGNMENTS.index(st.alignment), list(ALIGNMENTS))
            if ch:
                try:
                    st.set_alignment(ALIGNMENTS[a], st.alignment_weight)
                    self.show["optimal field"] = True
                except TorsionError as exc:
                    self.message = f"error: {exc}"
            w0 = st.alignment_weight if st.alignment_weight is not None else (10.0 if st.alignment == "boundary" else 1.0)
            ch, w = im.SliderFloat("alignment weight", w0, 0.01, 100.0, "%.3g", im.ImGuiSliderFlags_Logarithmic)
            if ch and w > 0:
                st.set_alignment(st.alignment, w)
            im.TextUnformatted(f"{len(st.constraints)} direction constraints (click mode 'constraint')")
            ch, h = im.Checkbox("hard constraints", st.hard_constraints)
            if ch:
                st.set_hard_constraints(h)
            im.SameLine()
            if im.Button("clear constraints"):
                st.clear_constraints()
        if im.CollapsingHeader("Sources: log map, distance, transport", im.ImGuiTreeNodeFlags_DefaultOpen):
            from ..heat import LOG_MAP_STRATEGIES
            ch, k = im.Combo("log-map strategy", LOG_MAP_STRATEGIES.index(st.log_strategy),
                             [LOG_STRATEGY_LABELS[x] for x in LOG_MAP_STRATEGIES])
            if ch:
                st.set_log_strategy(LOG_MAP_STRATEGIES[k])
            src = st.sources()
            im.TextUnformatted(f"{len(src)} sources" + (f": {', '.join(map(str, src[:6]))}" if src else
                                                       " (click mode 'log-map source' / 'add a source')")
                               + (" …" if len(src) > 6 else ""))
            im.SameLine()
            if im.Button("clear extra sources"):
                st.clear_extra_sources()
        if im.CollapsingHeader("Show", im.ImGuiTreeNodeFlags_DefaultOpen):
            ch, q = im.Combo("surface", self.surface, list(SURFACE_QUANTITIES))
            if ch:
                self.surface = q
            for label in self.show:
                ch, v = im.Checkbox(label, self.show[label])
                if ch:
                    self.show[label] = v
            ch, fr = im.SliderFloat("stripes per diagonal", st.stripe_frequency, 1.0, st.max_stripe_frequency)
            if ch:
                st.set_stripe_frequency(fr)
            ch, so = im.Combo("stripes of", 0 if st.stripes_of == "parallel" else 1, ["parallel field", "optimal field"])
            if ch:
                st.stripes_of = ("parallel", "optimal")[so]
                st._lazy.pop("stripes", None)
                self._shown_version = -2
        if self.auto:
            self.refresh()
        im.PopItemWidth()


def _sym(x):
    x = np.asarray(x, float)
    finite = x[np.isfinite(x)]
    v = float(np.percentile(np.abs(finite), 98)) if finite.size else 1.0
    v = v if v > 0 else 1.0
    return (-v, v)


def _upper(x):
    """Colour range (0, 98th percentile) of a non-negative quantity (the top 2% saturate)."""
    x = np.asarray(x, float)
    finite = x[np.isfinite(x)]
    v = float(np.percentile(finite, 98)) if finite.size else 1.0
    v = v if v > 0 else (float(finite.max()) if finite.size and finite.max() > 0 else 1.0)
    return (0.0, v)


def _show_stripes(s, values):
    """Stripes: cos α per corner (3 nF,) as a grey scalar, interpolated within each face."""
    s.add_scalar_quantity("stripes", np.asarray(values, float).ravel(), defined_on="corners", enabled=True,
                          cmap="gray", vminmax=(-1.0, 1.0))


def _show_log_map(s, lm, st):
    lm = np.asarray(lm)
    if np.iscomplexobj(lm):
        uv = np.stack([lm.real, lm.imag], 1)
    else:
        uv = lm
    uv = np.nan_to_num(uv)          # NaN off the source's component: drawn as the source's colour
    s.add_parameterization_quantity("log map distance", uv, defined_on="vertices", enabled=True,
                                    viz_style="local_rad", checker_size=0.05 * st.diagonal)


def _isoline_period(dmax: float, lines: int = 16) -> float:
    """A round isoline spacing (1, 2, 2.5 or 5 × 10^k), about ``lines`` isolines up to ``dmax``."""
    if not dmax > 0:
        return 1.0
    raw = dmax / lines
    k = 10.0 ** np.floor(np.log10(raw))
    return float(next(m * k for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * k >= raw))


def _show_distance(s, name, d):
    """Geodesic distance: viridis over the data's range (0 … max), isolines at a round spacing;
    vertices off the sources' components (NaN) get the far colour."""
    d = np.asarray(d, float)
    dmax = float(np.nanmax(d)) if np.isfinite(d).any() else 1.0
    dmax = dmax if dmax > 0 else 1.0
    s.add_scalar_quantity(name, np.where(np.isfinite(d), d, dmax), defined_on="vertices", enabled=True,
                          cmap="viridis", vminmax=(0.0, dmax), isolines_enabled=True,
                          isoline_period=_isoline_period(dmax), isoline_darkness=0.8)


def screenshot(path, size=(1024, 768), points=None) -> Path:
    """Photograph the current polyscope scene (the viewer's structures stay registered), written
    atomically: the camera policy of every picture (:func:`torsion.render.upright_camera`:
    upright, a 3/4 view) fitted to ``points`` (default: polyscope's scene box)."""
    from .. import render

    return render.screenshot(path, camera="auto", size=size, fit=points, clear=False)
