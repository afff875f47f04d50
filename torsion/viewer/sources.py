"""The heat toolbox from the viewer's source vertices: a mix-in of
:class:`~torsion.viewer.state.ViewerState` — the sources (the log-map source first, then more),
and the geodesic distance, transport and extend_scalar from them, all on one
:class:`torsion.heat.VectorHeatSolver` (factored once; a torsion edit is a gauge change).

Results are on-demand (``ViewerState._lazy_get``): recomputed after an edit of the design or of
the sources, otherwise cached.  Vertices off the sources' components are NaN.  The solver computes
on the mesh's intrinsic Delaunay triangulation unless ``heat_intrinsic`` is False
(:meth:`SourceQueries.set_heat_intrinsic`, the viewer's toggle; results on the mesh's vertices in
its own frames either way, :mod:`torsion.heat.frames`); :meth:`SourceQueries.intrinsic_edges`
gives that triangulation's flipped edges traced over the surface, to draw.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["SourceQueries"]


class SourceQueries:
    """Sources and heat-toolbox queries of the viewer (module docstring).  Uses the state's
    ``mesh``, ``log_source``, ``extra_sources``, ``potential()``, ``_solvers``, ``_lazy`` and
    ``_lazy_get``."""

    #: the heat toolbox computes on the intrinsic Delaunay triangulation (the library's default)
    heat_intrinsic = True

    def _heat_changed(self) -> None:
        for key in ("geodesic distance", "transport", "extend_scalar"):
            self._lazy.pop(key, None)

    def set_heat_intrinsic(self, on: bool) -> None:
        """Compute the log map, distance, transport and extend_scalar on the intrinsic Delaunay
        triangulation (True) or on the mesh as given (False): the heat solver is rebuilt on the
        next query and the cached results are dropped."""
        on = bool(on)
        if on != self.heat_intrinsic:
            self.heat_intrinsic = on
            self._solvers.pop("heat", None)
            self._lazy.pop("log map", None)
            self._heat_changed()

    def intrinsic_edges(self):
        """(nodes (k, 3), segments (m, 2)): the edges of the mesh's intrinsic Delaunay triangulation
        that are not edges of the mesh (the flipped ones), traced over the surface as polylines
        (:meth:`torsion.IntrinsicTriangulation.trace_edges`); None when nothing was flipped."""
        from ..intrinsic import triangulation_of
        T = triangulation_of(self.mesh)
        tr = T.trace_edges()
        flipped = np.flatnonzero(tr.traced)
        return tr.curve_network(flipped) if flipped.size else None

    def add_source(self, v: int) -> None:
        """One more source of the geodesic distance, the transport and extend_scalar (the first
        is ``log_source``; without one, ``v`` becomes it).  A vertex already a source is refused."""
        v = self._check_vertex(v)
        if self.log_source is None:
            self.set_log_source(v)
            return
        if v in self.sources():
            raise InputError(f"vertex {v} is already a source")
        self.extra_sources.append(v)
        self._heat_changed()

    def clear_extra_sources(self) -> None:
        """Keep only the log-map source."""
        if self.extra_sources:
            self.extra_sources = []
            self._heat_changed()

    def sources(self) -> list:
        """The source vertices of the heat toolbox: ``log_source`` first, then ``extra_sources``."""
        if self.log_source is None:
            return []
        return [self.log_source] + [v for v in self.extra_sources if v != self.log_source]

    def _heat_solver(self):
        """The one :class:`torsion.heat.VectorHeatSolver` of every heat query (factored once), with
        the current torsion potential u at the vertices — an exact torsion d0 u is a gauge change,
        so a potential edit keeps the factorisations."""
        from .. import heat
        hs = self._solvers.get("heat")
        if hs is None:
            hs = self._solvers["heat"] = heat.VectorHeatSolver(self.mesh, intrinsic=self.heat_intrinsic)
        u = self.potential(at="vertices")
        hs.set_torsion_potential(u if np.any(u) else None)
        return hs

    def geodesic_distance(self):
        """(nV,) heat-method geodesic distance (Crane et al. 2013) to the nearest of
        :meth:`sources` (:meth:`torsion.heat.VectorHeatSolver.geodesic_distance`; torsion-free by
        definition), NaN off the sources' components; None without a source."""
        src = self.sources()
        if not src:
            return None
        return self._lazy_get("geodesic distance",
                              lambda: self._heat_solver().geodesic_distance(src, unreachable="nan"))

    def transport(self):
        """(nV,) complex in the vertex frames (:func:`torsion.laplacian.vertex_tangent_basis`): each
        source's reference edge direction (1 in its frame) transported to every vertex in one
        vector heat solve, twisted by the torsion potential u (e^{i(u(x) − u(s))} for one source;
        :meth:`torsion.heat.VectorHeatSolver.transport`); None without a source."""
        src = self.sources()
        if not src:
            return None
        return self._lazy_get("transport", lambda: self._heat_solver().transport(
            src, np.ones(len(src), complex), unreachable="nan"))

    def extend_scalar(self):
        """(nV,) extend_scalar of the source numbers 0, 1, … (:meth:`sources` order): by heat flow,
        a smooth label of the nearest source (potpourri3d's ``extend_scalar``); None without a source."""
        src = self.sources()
        if not src:
            return None
        return self._lazy_get("extend_scalar", lambda: self._heat_solver().extend_scalar(
            src, np.arange(len(src), dtype=float), unreachable="nan"))
