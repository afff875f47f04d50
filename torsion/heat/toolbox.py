"""The heat toolbox on one set of factorisations: what potpourri3d's ``MeshVectorHeatSolver`` and
``MeshHeatMethodDistanceSolver`` offer, with torsion where it applies.

:class:`HeatToolbox` is a mix-in of :class:`~torsion.heat.VectorHeatSolver`; every query reuses
the solver's factorisations of the vector heat operator M + tL∇, the scalar heat operator
M + tL and the grounded cotan Laplacian L (one symbolic analysis of the vertex graph,
:mod:`torsion.heat.operators`) — no query factors anything that another query has factored.
M is the lumped (barycentric) vertex area, t the heat time (default mean edge length²).

* ``extend_scalar`` — solves (M + tL) [a, b] = [Σ v_k δ_k, Σ δ_k] and returns a / b.  No
  torsion: scalar heat flow does not see the connection.
* ``transport`` (k sources) — (M + tL∇^β) X = Σ ẑ_k δ_k; X/|X| × extend_scalar(|z_k|).  Twisted
  by the torsion (β = d0 u, a gauge change, or any primal 1-form β).
* ``geodesic_distance`` — (M + tL) u = Σ δ_k, Y = ∇u/|∇u| per face, L φ = div Y.  No torsion: a
  distance is torsion-free by definition.
* ``log_map`` (strategies below) — the polar angle turns by −(u(x) − u(source)) with a torsion
  potential u (a general β twists the parallel section by its own operator).

Each one-source query is the k = 1 case of a column core that answers k sources, one column
each, in the same solves (``_log_map_columns``, ``_heat_method(..., per_column=True)``,
``_transport_columns``); :mod:`.batched` calls the same cores on chunks of many sources.

Geodesic distance (the heat method, Crane, Weischedel & Wardetzky 2013, Alg. 1)
--------------------------------------------------------------------------------
u = (M + tL)⁻¹ δ_S (δ_S = 1 at every source); in each face the gradient direction
Y_f = ∇u/|∇u| = Σ_c u_c · J e_{c+1} / |·| (J the rotation by +90° in the face, e_{c+1} the
halfedge opposite corner c — geometry-central's ``HeatMethodDistanceSolver``); the integrated
divergence at a vertex gets ½ cot θ ⟨e, Y_f⟩ from each incident halfedge e (+ at its tail,
− at its head, θ the angle opposite e); then L φ = div Y with L the positive semidefinite
cotan Laplacian, grounded, and φ is shifted so that its mean over the sources of each connected
component is zero (geometry-central: the mean over all sources).  Boundaries get the plain
(Neumann) Laplacian, as in geometry-central.  Faces where u is constant (off the sources'
components) contribute nothing.

Log-map strategies (:meth:`HeatToolbox.log_map`)
-------------------------------------------------
* ``"vector_heat"`` — Sharp et al. 2019 (:mod:`torsion.heat`): distance from integrating the
  radial field, angle from the radial field against the horizontal one;
* ``"affine_local"`` — the affine heat method's local log map (:mod:`.affine`): distance and
  angle from the heat-flowed affine development;
* ``"spread_blend"`` (the default) — :mod:`.spread_blend`: the affine map's RMS development
  length where the heat-weighted developments agree and the heat method's distance elsewhere,
  blended by their relative spread (a second-moment coordinate, one more scalar heat solve),
  and the affine polar angle carried outward along the distance's characteristics (sparse
  triangular sweeps).  Measured against exact geodesics (benchmarks/bench_logmap_accuracy.py,
  docs/heat.md "The default log map"): on the intrinsic Delaunay triangulation at least as
  accurate as the best of potpourri3d's three defaults in distance median and p95 on every
  shared mesh and jittered sphere, and in the polar angle on all but one (mountain, angle p95
  within 1%); set-up + first query 1.1–1.4× the hybrid's, a second query 2–5× (docs/heat.md).
* ``"hybrid"`` (the default before issue 18) — the heat method's geodesic distance with the affine map's polar
  angle: d_heat · e^{i arg log_affine}, both from the one scalar heat solve w = (M + tL)⁻¹δ_s
  (the affine map's homogeneous coordinate is the heat method's u).  Chosen by measurement
  against exact polyhedral geodesics (MMP) on 9 real meshes and exact sphere geodesics
  (benchmarks/bench_logmap_accuracy.py; table in docs/heat.md): the
  heat-method distance has a lower median error than the vector heat method's on all 9 real
  meshes (e.g. spot 1.2% vs 3.4%, chassis-upright 3.5% vs 15%) and the lowest of the three
  strategies on 7 of 9, with no outliers (max ≤ 90%); the affine distance has unbounded outliers
  (1e5–1e6%) on meshes with obtuse or sliver triangles, where w comes near zero; the affine
  angle is the better angle on 8 of 9 real meshes and on every sphere.  On exact spheres and
  on lilium and mountain the affine distance is more accurate in the median.  The hybrid costs
  one Poisson solve more than the affine map and about 1–2× the vector heat strategy's time.

Sources off other components
----------------------------
Every query is defined on the components of its sources only: ``unreachable="raise"`` (default)
refuses with an :class:`~torsion.errors.InputError` saying how many vertices cannot be reached,
``"nan"`` gives NaN there (:mod:`torsion.heat.reach`).
"""

from __future__ import annotations

import warnings

import numpy as np

from .. import laplacian as lap
from .._checks import all_finite, check_index
from ..errors import InputError, SolverError, TorsionWarning
from .affine import affine_log_maps, affine_operator
from .operators import _modulus
from .reach import mark_unreachable, reachable
from .spread_blend import spread_blend_log_maps

__all__ = ["HeatToolbox", "LOG_MAP_STRATEGIES", "DEFAULT_LOG_MAP_STRATEGY"]

LOG_MAP_STRATEGIES = ("spread_blend", "hybrid", "vector_heat", "affine_local")
#: the default of every log map (module docstring; the measured tables are in docs/heat.md)
DEFAULT_LOG_MAP_STRATEGY = "spread_blend"
#: more sources than this: the far-field scale comes from the bounding box, not from each source
_PER_SOURCE_DECADES = 16


def check_strategy(strategy) -> str:
    """The log-map strategy name (None: the default); InputError naming the choices otherwise."""
    if strategy is None:
        return DEFAULT_LOG_MAP_STRATEGY
    aliases = {"VectorHeat": "vector_heat", "AffineLocal": "affine_local"}     # potpourri3d's spellings
    if isinstance(strategy, str):
        strategy = aliases.get(strategy, strategy)
    if not isinstance(strategy, str) or strategy not in LOG_MAP_STRATEGIES:
        raise InputError(f"unknown log-map strategy {strategy!r}: choose one of {', '.join(LOG_MAP_STRATEGIES)}")
    return strategy


def _unit(z: np.ndarray) -> np.ndarray:
    a = np.abs(z)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(a > 0, z / a, np.nan)


class HeatToolbox:
    """Queries of :class:`~torsion.heat.VectorHeatSolver` beyond one-source transport (module
    docstring).  Uses the solver's factorisations, heat time and torsion.

    Every query from one source is the k = 1 case of a *column* core that answers k sources at
    once, one column each (``_log_map_columns``, ``_heat_method(..., per_column=True)``,
    ``_transport_columns``): the batched queries of :mod:`.batched` call the same cores on
    chunks of sources."""

    # ------------------------------------------------------------------ arguments
    def _source_list(self, sources, distinct: bool = True) -> np.ndarray:
        """The source vertices as an int64 array (an int is one source); InputError naming the
        position of the first bad one (``sources[3]: …``), and, if ``distinct``, a repeated one
        (the batched queries allow repeats: a repeated source gives its row again)."""
        n = self.mesh.nV
        if np.ndim(sources) == 0:
            return np.array([check_index(sources, n, "source vertex")], np.int64)
        try:
            seq = list(sources)
        except TypeError:
            raise InputError(f"sources must be a vertex index or a sequence of vertex indices, got {sources!r}") from None
        if not seq:
            raise InputError("sources is empty: give at least one source vertex")
        idx = None
        if all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in seq):
            try:
                idx = np.asarray(seq, dtype=np.int64)        # the fast path: a list or array of integers
            except OverflowError:
                idx = None
            if idx is not None and ((idx < 0) | (idx >= n)).any():
                idx = None
        if idx is None:                                      # the slow path names the first bad entry
            out = []
            for i, v in enumerate(seq):
                try:
                    out.append(check_index(v, n, "source vertex"))
                except InputError as exc:
                    raise InputError(f"sources[{i}]: {exc}") from None
            idx = np.array(out, np.int64)
        if distinct:
            u, cnt = np.unique(idx, return_counts=True)
            if (cnt > 1).any():
                raise InputError(f"source vertex {int(u[cnt > 1][0])} is given twice")
        return idx

    # ------------------------------------------------------------------ far-field scaling
    def _far_scale(self, sources) -> float:
        """10^k that lifts a heat kernel spanning D decades (``_check_heat_time``, which also
        refuses a heat time too small for the mesh) into the normal range
        (:meth:`~torsion.heat.VectorHeatSolver._lift_exponent`; 1 wherever D ≤ 250), for one
        field from all of ``sources``.  With many sources D is the bounding-box bound."""
        src = np.atleast_1d(sources)
        if len(src) <= _PER_SOURCE_DECADES:
            d = max(self._check_heat_time(int(s)) for s in src)
        else:
            d = max(self._check_heat_time(int(src[0])), self._decades_bound)
        return 10.0 ** float(self._lift_exponent(d))

    def _far_scales(self, src: np.ndarray) -> np.ndarray:
        """(k,) the lift of :meth:`_far_scale` for each source alone (one field per source)."""
        d = {int(v): self._check_heat_time(int(v)) for v in np.unique(src)}
        return 10.0 ** self._lift_exponent(np.array([d[int(v)] for v in src], dtype=float))

    def _scalar_heat_far(self, B, sources) -> np.ndarray:
        """(M + tL)⁻¹ B × the far-field lift of ``sources`` (B (nV,) or (nV, k) real)."""
        return self.solve_scalar_heat(np.asarray(B, dtype=float), scale=self._far_scale(sources))

    def _vertex_edge_angles(self):
        if getattr(self, "_edge_angles", None) is None:
            self._edge_angles = lap.vertex_edge_angles(self.mesh)
        return self._edge_angles

    def _affine_operator(self):
        """The map w ↦ right-hand side of the affine development (:func:`~torsion.heat.affine.affine_operator`), cached."""
        if getattr(self, "_affine_T", None) is None:
            self._affine_T = affine_operator(self.mesh, self.t, self._w, self._vertex_edge_angles())
        return self._affine_T

    def _check_reached(self, values, reach, what: str, sources, per_column: bool = False) -> None:
        """SolverError where a heat solution underflows or vanishes on a reachable vertex.
        ``per_column``: ``values`` (nV, k), column c from source ``sources[c]`` alone (``reach``
        None or (nV, k)); else one field from all of ``sources``."""
        bad = ~(np.abs(values) >= np.finfo(float).tiny)
        if reach is not None:
            bad &= reach
        if bad.any():
            src = np.atleast_1d(sources)
            if per_column:
                c = int(np.flatnonzero(bad.any(axis=0))[0])
                bad, src = bad[:, c], src[c:c + 1]
            v = int(np.flatnonzero(bad)[0])
            frm = f"vertex {int(src[0])}" if len(src) == 1 else f"{len(src)} sources"
            raise SolverError(f"{what} from {frm}: the heat-diffused value underflows or vanishes at "
                              f"{int(bad.sum())} vertices (first: vertex {v}); use a larger heat time (t or t_coef)"
                              + ("" if len(src) == 1 else " or check for sources that cancel"),
                              kind="underflow", row=v)

    def _finish_columns(self, values, reach, what: str, src) -> np.ndarray:
        """``values`` (nV, k[, 2]) with NaN off each column's ``reach`` ((nV, k) or None) and
        finite on it, or SolverError naming the column's source and the first vertex that is not
        (NaN is returned only off the source's component: :mod:`.reach`)."""
        if reach is not None:
            values = mark_unreachable(values, reach)
        elif all_finite(values):                    # the common case: two reductions, no mask
            return values
        fin = np.isfinite(values)
        bad = ~(fin.all(axis=2) if values.ndim == 3 else fin)
        if reach is not None:
            bad &= reach
        if bad.any():
            c = int(np.flatnonzero(bad.any(axis=0))[0])
            v = int(np.flatnonzero(bad[:, c])[0])
            raise SolverError(f"{what} from vertex {int(src[c])}: no finite value at {int(bad[:, c].sum())} vertices "
                              f"(first: vertex {v})", kind="non_finite", row=v)
        return values

    # ------------------------------------------------------------------ scalar extension
    def extend_scalar(self, sources, values, unreachable: str = "raise") -> np.ndarray:
        """(nV,) the values given at ``sources`` extended to every vertex by heat flow
        (potpourri3d's ``extend_scalar``; Sharp et al. 2019, Sec. 5.1): with
        a = (M + tL)⁻¹ Σ_k v_k δ_k and b = (M + tL)⁻¹ Σ_k δ_k, the result is a / b — at each
        vertex a weighted mean of the source values, weighted by the heat kernel (nearly the
        value of the nearest source).  Scalar heat flow does not see the connection: no torsion.

        ``sources``: vertex indices (distinct), ``values``: one finite number each.
        ``unreachable``: see the module docstring."""
        src = self._source_list(sources)
        if np.iscomplexobj(values):
            raise InputError("values must be real numbers, one per source")
        try:
            vals = np.asarray(values, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError("values must be real numbers, one per source") from None
        if vals.shape != (len(src),):
            raise InputError(f"values must be one real number per source ({len(src)}), got shape {np.shape(values)}")
        if not np.isfinite(vals).all():
            raise InputError(f"value at source vertex {int(src[~np.isfinite(vals)][0])} is not finite")
        reach = reachable(self.mesh, src, unreachable, "extend_scalar")
        n = self.mesh.nV
        B = np.zeros((n, 2))
        B[src, 0] = vals
        B[src, 1] = 1.0
        X = self._scalar_heat_far(B, src)
        self._check_reached(X[:, 1], reach, "extend_scalar", src)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = X[:, 0] / X[:, 1]
        return mark_unreachable(out, reach)

    # ------------------------------------------------------------------ transport
    def transport(self, sources, vectors=1.0 + 0j, twisted: bool = True, unreachable: str = "raise") -> np.ndarray:
        """(nV,) complex: tangent vectors transported from one or many sources to every vertex
        by vector heat flow, in the vertex frames (:func:`torsion.laplacian.vertex_tangent_basis`),
        with the solver's torsion if ``twisted`` (potpourri3d's ``transport_tangent_vector(s)``).

        ``sources`` an int: ``vectors`` is one tangent vector (complex or (2,) in the source's
        frame, or (3,) in space, projected) and the result has its length everywhere.  A sequence
        of k distinct sources: ``vectors`` is (k,) complex, (k, 2) or (k, 3); one vector heat
        solve of Σ_k ẑ_k δ_k gives the directions (ẑ = z/|z|) and the lengths are the extension
        of |z_k| (:meth:`extend_scalar`), as in Sharp et al. 2019, Sec. 5.2 — one field blending
        all sources (K separate fields, one per source: :meth:`transports`).  With a torsion
        potential u the result is e^{i(u(x) − u(s))} × the untwisted one for a single source.
        """
        if np.ndim(sources) == 0:
            m = self.mesh
            s = check_index(sources, m.nV, "source vertex")
            reach = reachable(m, s, unreachable, "transport")
            z = self._source_vector(s, vectors)
            if z == 0:
                raise InputError("the tangent vector to transport is zero (after projection onto the source's "
                                 "tangent plane)")
            src = np.array([s])
            return self._transport_chunk(src, np.array([z]), twisted, None if reach is None else reach[:, None])[:, 0]
        src = self._source_list(sources)
        Z = self._source_vectors(src, vectors)
        reach = reachable(self.mesh, src, unreachable, "transport")
        n = self.mesh.nV
        b = np.zeros(n, complex)
        b[src] = Z / np.abs(Z)
        tw = bool(twisted and self.beta is not None)
        if self.strategy == "direct":
            far = [self._far_distance(int(s)) for s in src[:_PER_SOURCE_DECADES]]
            X = self._solve_heat(b, tw, int(src[int(np.argmax(far))]))[:, 0]
        else:                       # the iterative strategies are built around one source: use the factor
            X = self.solve_vector_heat(b, twisted=tw, scale=self._far_scale(src))
        self._check_reached(X, reach, "transport", src)
        mags = self.extend_scalar(src, np.abs(Z), unreachable="nan")
        return mark_unreachable(self.fields_to_input(_unit(X)) * mags, reach)

    def _transport_chunk(self, src, Z, twisted: bool, reach) -> np.ndarray:
        """(nV, k): the vectors ``Z`` transported from the sources ``src`` alone, one column each
        (:meth:`~torsion.heat.VectorHeatSolver._transport_columns`), checked: finite on each
        column's ``reach`` ((nV, k) or None), NaN off it."""
        out = self._transport_columns(src, Z, twisted)
        self._check_reached(out, reach, "transport", src, per_column=True)
        return self.fields_to_input(self._finish_columns(out, reach, "transport", src))

    def _source_vectors(self, src: np.ndarray, vectors) -> np.ndarray:
        """(k,) complex source vectors from (k,) complex, (k, 2) in the input's frames or (k, 3)
        in space (projected onto the input's tangent planes), in the frames of ``mesh`` (:mod:`.frames`)."""
        k = len(src)
        v = np.asarray(vectors)
        if v.dtype == object or not np.issubdtype(v.dtype, np.number):
            raise InputError("tangent vectors must be numeric")
        if np.iscomplexobj(v) or v.ndim == 1:
            if v.shape != (k,):
                raise InputError(f"tangent vectors must be (k,) complex, (k, 2) or (k, 3) for k = {k} sources; "
                                 f"got shape {v.shape}")
            z = v.astype(complex)
        elif v.ndim == 2 and v.shape == (k, 2):
            z = v[:, 0].astype(float) + 1j * v[:, 1].astype(float)
        elif v.ndim == 2 and v.shape == (k, 3):
            X, Y, _ = self._input_basis()
            W = v.astype(float)
            z = (W * X[src]).sum(1) + 1j * (W * Y[src]).sum(1)
        else:
            raise InputError(f"tangent vectors must be (k,) complex, (k, 2) or (k, 3) for k = {k} sources; "
                             f"got shape {v.shape}")
        if not np.isfinite(z).all():
            raise InputError(f"tangent vector at source vertex {int(src[~np.isfinite(z)][0])} is not finite")
        zero = np.abs(z) == 0
        if zero.any():
            raise InputError(f"the tangent vector at source vertex {int(src[zero][0])} is zero (after projection onto "
                             "its tangent plane)")
        return self._vectors_from_input(src, z)

    # ------------------------------------------------------------------ geodesic distance
    def _heat_face_data(self) -> tuple:
        """The heat method's per-corner face data (cached; :func:`~torsion.heat.face_step.face_step_data`):
        ``perp`` = J e_{c+1}, the halfedge opposite corner c turned by +90° in the face frame (so
        that Σ_c u_{F[f,c]} J e_{c+1} ∝ ∇u in face f), and ``g`` = ½ cot θ_c e_c − ½ cot θ_{c−1} e_{c−1},
        the weight of Y_f in the integrated divergence at F[f, c] (+ at the tail of halfedge e, −
        at its head; θ_e the angle opposite e; a zero angle contributes 0)."""
        if getattr(self, "_face_data", None) is None:
            from .face_step import face_step_data
            m = self.mesh
            e = m.he_lengths * np.exp(1j * m.he_angles)                  # halfedge c: F[f,c] → F[f,c+1]
            perp = 1j * np.roll(e, -1, axis=1)                           # opposite corner c: halfedge c+1
            with np.errstate(divide="ignore", invalid="ignore"):
                cot = 1.0 / np.tan(np.roll(m.corner_angles, -2, axis=1))  # angle opposite halfedge c: corner c+2
            ce = 0.5 * cot * e
            ce = np.where(np.isfinite(ce), ce, 0.0)
            # vertex F[f, c] is the tail of halfedge c (+ce_c) and the head of halfedge c − 1 (−ce_{c−1})
            g = ce - np.roll(ce, 1, axis=1)
            self._face_data = face_step_data(m.F, perp, g)
        return self._face_data

    def geodesic_distance(self, sources, unreachable: str = "raise", return_parts: bool = False):
        """(nV,) geodesic distance to the nearest of ``sources`` by the heat method (Crane et al.
        2013; module docstring), on the solver's scalar heat and Poisson factorisations
        (potpourri3d's ``MeshHeatMethodDistanceSolver(..., use_robust=False)``); one distance
        per source: :meth:`geodesic_distances`.

        A distance is torsion-free by definition — it depends on the metric only — so the
        solver's torsion is not used.  Zero mean over the sources of each component; a few
        percent accurate at the default heat time (docs/heat.md: accuracy against exact geodesics).
        Where negative cotan weights make the short-time heat kernel change sign a
        :class:`~torsion.errors.TorsionWarning` says so (module docstring).
        ``return_parts=True``: a dict with ``distance``, the heat ``u`` (scaled), the unit
        gradient directions ``gradient`` (complex per face, in the face frames of
        :attr:`torsion.mesh.Mesh.frames`) and the integrated ``divergence`` (the Poisson
        right-hand side).
        """
        src = self._source_list(sources)
        m = self.mesh
        reach = reachable(m, src, unreachable, "geodesic distance")
        delta = np.zeros(m.nV)
        delta[src] = 1.0
        parts = self._heat_method(src, self._scalar_heat_far(delta, src), reach)
        return self._heat_parts_to_input(parts) if return_parts else parts["distance"]

    def _distance_columns(self, src: np.ndarray, reach, out: np.ndarray | None = None) -> np.ndarray:
        """(nV, k) heat-method distances, column c from source ``src[c]`` alone (one k-column
        scalar heat solve of the unit impulses, one k-column Poisson solve); ``reach`` None or
        (nV, k).  ``out``: a (k, nV) array to write the distances into, row c for ``src[c]``
        (returned; the batched query's result block, written without a transposed copy)."""
        m = self.mesh
        delta = np.zeros((m.nV, len(src)), order="F")
        delta[src, np.arange(len(src))] = 1.0
        # the unit impulse: the heat method uses the direction of ∇u only (no scaling pass)
        U = self._scalar_factor().solve(delta, scale=self._far_scales(src), tile=self._tile, unit_rhs=True,
                                        overwrite_b=True, rows=src)
        return self._heat_method(src, U, reach, per_column=True, out=out)["distance"]

    def _heat_method(self, src: np.ndarray, u: np.ndarray, reach, per_column: bool = False,
                     out: np.ndarray | None = None) -> dict:
        """Steps 2–3 of the heat method from the scalar heat u of the sources (any positive scale
        per column).  ``per_column=False``: u (nV,) is the heat of all of ``src`` together, the
        distance is to the nearest source (``reach`` None or (nV,)); ``per_column=True``: u is
        (nV, k), column c the heat of ``src[c]`` alone and the distance from it (``reach`` None or
        (nV, k)).  Per face, Y = ∇u/|∇u| = Σ_c u_c J e_{c+1} / |·|; per vertex, the integrated
        divergence Σ ½ cot θ ⟨e, Y⟩ (+ at the tail of halfedge e, − at its head); then L φ = div Y
        — the two in one compiled pass over the faces for all columns (:mod:`.face_step`), the
        checks of u (underflow, negative heat) in one more when the block's minimum calls for them.
        ``out`` (per column, connected mesh): a (k, nV) array the distances are written into
        (:meth:`_distance_columns`)."""
        from .face_step import heat_signs, unit_gradient_divergence        # numba: with the first distance
        m = self.mesh
        U = u.reshape(m.nV, -1)                                # made row-major by the step if it is not
        # the common case in one reduction: every value positive and normal (nothing underflows,
        # no negative heat); else one compiled pass for the checks (the message names the vertices)
        low = u.min() if reach is None else -np.inf
        if not low >= np.finfo(float).tiny:
            vanish, neg_rows, neg_cols = heat_signs(U, None if reach is None else reach.reshape(m.nV, -1))
            if vanish.any():
                self._check_reached(u, reach, "geodesic distance", src, per_column=per_column)
            if neg_rows:
                where = "" if neg_cols.size == 1 else f" (in {int(neg_cols.sum())} of {neg_cols.size} fields)"
                warnings.warn(f"heat-method distance: the heat kernel is negative at {neg_rows} of {m.nV} vertices"
                              f"{where} (negative cotan weights on obtuse triangles: {int((self._w < 0).sum())} "
                              "edges); heat-method distances are unreliable there — a larger heat time (t_coef=4) helps",
                              TorsionWarning, stacklevel=3)
        # Y = ∇u/|∇u| per face and div Y in one compiled pass over the faces (:mod:`.face_step`).
        # No per-face rescaling is needed: the far-field lift keeps u within ~1e-250 … 1e290, so
        # the products with the halfedges stay in the normal range
        if per_column:
            # column-major: the Poisson solve scales it in place (no transposed copy)
            div = unit_gradient_divergence(self._heat_face_data(), U, m.nV, order="F")
            write = out is not None and reach is None
            # φ − φ(source) next: the batched distances skip the grounding pass (the other callers'
            # φ keep the grounded bits their own tests were measured with)
            phi = self.solve_poisson(div, check=False, order="F" if write else "C", overwrite_b=True,
                                     ground=not write)
            at_src = phi[src, np.arange(len(src))]
            if write:                                          # φ − φ(source), straight into the rows of out
                np.subtract(phi.T, at_src[:, None], out=out)
                return {"distance": out, "u": u}
            phi -= at_src
            return {"distance": phi if reach is None else mark_unreachable(phi, reach), "u": u}
        div, yre, yim = unit_gradient_divergence(self._heat_face_data(), U, m.nV, gradient=True)
        phi = self.solve_poisson(div, check=False)
        phi, div = phi[:, 0], div[:, 0]
        comp = m.vertex_components
        if m.n_components == 1:
            phi = phi - phi[src].mean()
        else:
            k = m.n_components
            ssum = np.bincount(comp[src], weights=phi[src], minlength=k)
            scnt = np.bincount(comp[src], minlength=k)
            shift = np.where(scnt > 0, ssum / np.maximum(scnt, 1), 0.0)
            phi = phi - shift[comp]
        return {"distance": mark_unreachable(phi, reach), "u": u, "gradient": (yre + 1j * yim)[:, 0],
                "divergence": div}

    # ------------------------------------------------------------------ log map
    def log_map(self, source, strategy: str | None = None, return_parts: bool = False,
                unreachable: str = "raise"):
        """(nV, 2) logarithmic map from ``source``: coordinates in the source's tangent frame
        (:func:`torsion.laplacian.vertex_tangent_basis`) whose norm is the geodesic distance,
        with the solver's torsion twisting the polar angle by −(u(x) − u(source)).

        ``strategy``: ``"spread_blend"`` (default: :mod:`torsion.heat.spread_blend`), ``"hybrid"``
        (the heat-method distance with the affine angle), ``"vector_heat"`` (Sharp et al. 2019)
        or ``"affine_local"`` (Soliman & Sharp 2025; potpourri3d's "VectorHeat" / "AffineLocal"
        spellings are accepted) — module docstring and docs/heat.md's measured tables.
        ``"spread_blend"``, ``"affine_local"`` and ``"hybrid"`` use the direct factorisations
        whatever the solver's strategy; so the default (``strategy=None``) is
        ``"spread_blend"`` on a solver whose strategy is ``"direct"`` (its factors fit in memory) and
        ``"vector_heat"`` on one that iterates (``"gauge"``, ``"cg"``: meshes too large to factor).
        Many sources at once, one log map each: :meth:`log_maps`.

        ``return_parts=True`` returns a dict with ``log``, ``distance``, ``angle`` (polar angle
        in the source frame), ``horizontal`` (the unit parallel section H), ``strategy``, and
        the strategy's own parts: ``radial``, ``stats`` (vector heat); ``position``,
        ``homogeneous`` (affine); ``lam``, ``spread``, ``heat``, ``d2`` (spread blend).
        """
        strategy = self._log_map_strategy(strategy)
        m = self.mesh
        s = check_index(source, m.nV, "source vertex")
        reach = reachable(m, s, unreachable, "log map")
        parts = self._log_map_columns(np.array([s], np.int64), strategy, None if reach is None else reach[:, None],
                                      return_parts)
        z = parts["z"][:, 0]
        log = np.stack([z.real, z.imag], axis=1)
        if not return_parts:
            return log
        out = {k: (v[:, 0] if isinstance(v, np.ndarray) and v.ndim == 2 else v) for k, v in parts.items()
               if k not in ("z", "reach")}
        out.update(log=log, strategy=strategy)
        return out

    def _log_map_strategy(self, strategy) -> str:
        """The strategy of a log-map query: the default is ``"vector_heat"`` on a solver that
        iterates (the affine strategies would factor what does not fit), else ``"spread_blend"``."""
        if strategy is None and self.strategy != "direct":
            strategy = "vector_heat"
        return check_strategy(strategy)

    def _log_map_columns(self, src: np.ndarray, strategy: str, reach, parts: bool = False) -> dict:
        """The log maps from the checked sources ``src`` (k,), one column each, by ``strategy``:
        ``z`` (nV, k) complex (x + iy in each source's frame), ``distance`` (nV, k), NaN off each
        column's ``reach`` (None or (nV, k): the source's component) and finite on it (checked,
        SolverError naming the source).  ``parts``: also ``angle`` and the strategy's own parts
        (:meth:`log_map`).  Every log-map query is this core, for one source or a chunk."""
        cols = np.arange(len(src))
        if strategy == "vector_heat":
            out = self._vector_heat_columns(src, parts)
        elif strategy == "spread_blend":
            out = spread_blend_log_maps(self, src, reach, parts)
        elif strategy == "affine_local":
            out = affine_log_maps(self, src, reach, parts)
            out["distance"] = np.abs(out["z"])
            if parts:
                out["angle"] = np.angle(out["z"])
        else:                       # hybrid: the heat method's distance, the affine map's polar angle
            out = affine_log_maps(self, src, reach, parts)
            d = self._heat_method(src, out["homogeneous"], reach, per_column=True)["distance"]   # the same scalar heat
            z = out["z"]
            if parts:
                out["angle"] = np.angle(z)
            a = _modulus(z.real, z.imag)
            scale = np.divide(d, a, out=np.zeros_like(a), where=a > 0)      # z ← d · z/|z|
            z.real *= scale
            z.imag *= scale
            flat = a == 0                                   # no affine direction (a symmetric point): angle 0
            z[flat] = d[flat]
            z[src, cols] = 0.0
            out["distance"] = d
        out["distance"] = mark_unreachable(out["distance"], reach)
        out["z"] = self._finish_columns(out["z"], reach, f"log map ({strategy})", src)
        return out
