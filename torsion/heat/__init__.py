"""The vector heat method (Sharp, Soliman & Crane 2019) for any primal connection, with torsion.

Parallel transport of a tangent vector from a source vertex, and the logarithmic map from a
source vertex, computed by short-time heat flow of vertex tangent vectors (paper Sec. 4.2,
Fig. 1).  Vertex tangent vectors are complex numbers in the frames of
:func:`torsion.laplacian.vertex_tangent_basis` (rescaled polar angles; ``z = x + iy`` means
``x X + y Y``).  With a torsion β (a primal 1-form, e.g. β = d0 u of a vertex *torsion potential*
u) the transport along edge e = (i, j) becomes ``z_j = e^{i(ρ_e + β_e)} z_i``
(:mod:`torsion.laplacian`: positive β rotates the transported vector counter-clockwise).

Algorithm (Sharp et al. 2019, Alg. 1 and Sec. 7.3; geometry-central's ``computeLogMap``
"VectorHeat" strategy)
--------------------------------------------------------------------------------------
With M the lumped (barycentric) vertex areas, L∇ the vertex connection Laplacian, L the cotan
Laplacian (both positive semi-definite) and the heat time t (default: mean edge length², the
paper's choice):

1. **horizontal field** H: solve (M + t L∇^β) H = δ_s (the source's X axis) and normalise:
   H_x ≈ the transport of the source's X axis to x.  This diffusion uses the *twisted*
   connection ρ + β, so the torsion twists the result.
2. **radial field** R: solve (M + t L∇) R = b_s, with b_s the integrated outward unit vectors
   on the source's one-ring (Sharp et al. 2019, App. A), and normalise; R_s = 0.  This uses the
   torsion-free connection, so that R stays the gradient of the geodesic distance.
3. **distance** φ: L φ = −Σ w_ij ⟨½(R_i + transported R_j), e_ij⟩ (the divergence of R),
   φ ← φ − φ_s.
4. **log map** log(x) = φ_x · R_x / H_x ∈ ℂ ≅ ℝ², in the source's tangent frame.

Sign convention of the twist: with β = d0 u the twisted transport is gauge-equivalent to the
untwisted one, H^β_x = e^{i(u_x − u_s)} H_x exactly, so the twisted log map is the untwisted one
rotated by **−(u(x) − u(source))**: arg log^β(x) = arg log(x) − (u(x) − u(s)).  The distances
(norms) are unchanged.

Exact torsion is a gauge change
-------------------------------
With β = d0 u, z ↦ e^{iu} z maps ρ-transport to (ρ + β)-transport, so the twisted operator is
D (M + t L∇) D̄ with D = diag(e^{iu}) and H^β = D · (M + t L∇)⁻¹ (e^{−iu_s} δ_s): a torsion
potential costs nothing beyond the untwisted solve (R and H are one two-column solve), and
:meth:`VectorHeatSolver.set_torsion_potential` changes u keeping every factorisation (the
viewer's torsion edits).  A general (non-exact) 1-form β gets its own twisted operator.

Solving the heat systems
------------------------
* ``"direct"`` (the default whenever its factors fit in memory — at every size measured, 1.3M
  faces included): one sparse **complex Hermitian Cholesky** factorisation of M + tL∇ (CHOLMOD
  through :mod:`torsion.solvers`) and one of the grounded cotan Laplacian, both on the vertex
  graph's single symbolic analysis; every query is then two triangular-solve pairs (R and H as
  two columns of one solve, then the distance) — exact, as geometry-central does, with no
  threads and no reliance on a second core.  Each solve checks its residual.
* ``"gauge"`` / ``"cg"``: the iterative fallback when the factors do not fit
  (:mod:`torsion.heat.gauge`).

Heat times that underflow
-------------------------
The heat kernel falls like e^{−d/√t} (per ring ≈ t/h² when t ≪ h²): across a mesh it spans
D decades, ≈ 290 at 1.3M faces with the default t.  The direct solve returns the field scaled
into the normal range (only directions are used), which covers D up to ``MAX_DECADES`` (390).
A heat time for which the estimated D exceeds that (``log_map(t=1e-20)``, which returned NaN on
136 of 642 rows in 0.1) is refused with an :class:`~torsion.errors.InputError` giving the
smallest usable t; a vertex where the diffused vector still underflows or vanishes raises
:class:`~torsion.errors.SolverError`.  Vertices off the source's connected component have no
geodesic distance: by default a query from a source refuses such a mesh with an InputError
saying how many vertices on how many other components are unreachable; ``unreachable="nan"``
returns NaN on exactly those vertices — the only NaN the library returns (:mod:`.reach`, the one
helper every query, the toolbox's included, calls).

Modules: :mod:`.operators` (assembly on the vertex graph, right-hand sides, divergence),
:mod:`.solver` (:class:`VectorHeatSolver`: set-up, the direct strategy, the vector heat log
map and transport of k sources, one column each), :mod:`.toolbox` (the queries of the heat
toolbox, a mix-in of the solver), :mod:`.batched` (many sources at once, in chunks),
:mod:`.affine` (the affine local log map), :mod:`.reach` (vertices a query cannot reach),
:mod:`.gauge` (the iterative fallback); the plain-array functions are below.

The heat toolbox (:mod:`.toolbox`)
----------------------------------
``S = VectorHeatSolver(mesh, t=..., torsion_potential=u)`` then, on the same factorisations:
``S.extend_scalar(sources, values)``, ``S.transport(sources, vectors)`` (one or many sources,
twisted by the torsion), ``S.geodesic_distance(sources)`` (the heat method of Crane et al.
2013; torsion-free by definition), ``S.log_map(source, strategy=...)`` with the strategies
``"hybrid"`` (default: heat-method distance, affine angle), ``"vector_heat"`` and
``"affine_local"`` (:mod:`.affine`).  The one-shot functions below do the same for one query.
Lower level: ``S.solve_vector_heat(B)`` — (M + tL∇^β)⁻¹B for any number of complex columns,
``S.solve_scalar_heat(B)`` — (M + tL)⁻¹B, ``S.solve_poisson(b)`` — the grounded Poisson solve,
``S.divergence(Z)``, and :func:`outward_ball_rhs`; all share one
:class:`~torsion.solvers.Analysis` of the vertex graph and each factorisation is computed once.

Many sources at once (:mod:`.batched`): ``S.log_maps(sources, strategy=None)`` → (K, nV, 2),
``S.geodesic_distances(sources)`` → (K, nV) (one row per source, not to the nearest) and
``S.transports(sources, vectors)`` → (K, nV), as chunks of multi-column solves on the same
factors — row k equals the one-source query from ``sources[k]`` (the one-source queries are the
k = 1 case of the same column cores), and a chunked run equals an unchunked one bit for bit.
"""

from __future__ import annotations

import numpy as np

from .. import laplacian as lap
from ..mesh import as_mesh
from ..solvers import fits_in_memory
from .operators import _check_vertex, outward_ball_rhs, vector_divergence, vertex_graph
from .reach import UNREACHABLE, mark_unreachable, reachable
from .solver import MAX_DECADES, STRATEGIES, VectorHeatSolver
from .toolbox import DEFAULT_LOG_MAP_STRATEGY, LOG_MAP_STRATEGIES, check_strategy

__all__ = ["VectorHeatSolver", "log_map", "transport_tangent_vector", "transport_tangent_vectors",
           "extend_scalar", "geodesic_distance", "outward_ball_rhs", "vector_divergence", "STRATEGIES",
           "MAX_DECADES", "LOG_MAP_STRATEGIES", "DEFAULT_LOG_MAP_STRATEGY", "check_strategy", "UNREACHABLE", "reachable",
           "mark_unreachable"]


def _one_query_strategy(mesh, solver: str) -> str:
    """``"auto"`` for one query: the direct strategy when its factors fit in memory, else
    Jacobi-CG (no factorisation at all)."""
    if solver != "auto":
        return solver
    an = vertex_graph(mesh).analysis()
    need = an.predicted_bytes(np.complex128) + an.predicted_bytes(np.float64)
    return "direct" if fits_in_memory(need) else "cg"


def log_map(V, F=None, source: int = 0, strategy: str | None = None, torsion_potential=None, torsion=None,
            t=None, solver: str = "auto", unreachable: str = "raise"):
    """(nV, 2) logarithmic map from vertex ``source`` (potpourri3d's layout): coordinates in the
    source's tangent frame (:func:`torsion.laplacian.vertex_tangent_basis`) whose norm is the
    geodesic distance.  ``strategy``: ``"hybrid"`` (default: the heat-method distance with the
    affine heat angle, the most accurate on real meshes — README), ``"vector_heat"`` (Sharp et
    al. 2019) or ``"affine_local"`` (Soliman & Sharp 2025); :mod:`torsion.heat.toolbox`.
    With a ``torsion_potential`` u (or a primal 1-form ``torsion`` β) the radial lines twist: the
    polar angle changes by −(u(x) − u(source)) (module docstring).  ``V`` may be a Mesh (then
    ``F=None``).  ``solver="auto"`` means ``"direct"`` whenever its factors fit in memory, else
    ``"cg"`` (no factorisation; vector heat strategy only: the affine strategies always factor,
    so without a ``strategy`` a mesh whose factors do not fit gets ``"vector_heat"``); for many
    sources keep a :class:`VectorHeatSolver`.  On a mesh with several connected
    components: ``unreachable="raise"`` (default) refuses, ``"nan"`` gives NaN off the source's
    component (:mod:`torsion.heat.reach`)."""
    mesh = as_mesh(V, F)
    if strategy is None and _one_query_strategy(mesh, solver) != "direct":
        strategy = "vector_heat"                   # the default's affine solves would factor what does not fit
    strategy = check_strategy(strategy)
    reachable(mesh, _check_vertex(mesh, source), unreachable, "log map")     # refuse before any set-up
    solver = _one_query_strategy(mesh, solver) if strategy == "vector_heat" else \
        ("direct" if solver == "auto" else solver)
    S = VectorHeatSolver(mesh, t=t, torsion_potential=torsion_potential, torsion=torsion, solver=solver)
    return S.log_map(source, strategy=strategy, unreachable=unreachable)


def transport_tangent_vector(V, F=None, source: int = 0, vector=1.0 + 0j, torsion_potential=None,
                             t=None, solver: str = "auto", as_3d: bool = False, unreachable: str = "raise"):
    """Transport of a tangent vector from ``source`` to every vertex (vector heat method).

    ``vector``: complex (or (2,)) in the source's frame, or (3,) in space (projected).  Returns
    (nV,) complex in the vertex frames, or (nV, 3) vectors with ``as_3d=True``.  A
    ``torsion_potential`` u twists the transport by e^{i(u(x) − u(source))}.  ``unreachable``:
    as in :func:`log_map` (with ``"nan"``, NaN rows off the source's component, also in 3D)."""
    mesh = as_mesh(V, F)
    reachable(mesh, _check_vertex(mesh, source), unreachable, "transport")   # refuse before any set-up
    solver = _one_query_strategy(mesh, solver)
    z = VectorHeatSolver(mesh, t=t, torsion_potential=torsion_potential,
                         solver=solver).transport(source, vector, unreachable=unreachable)
    return _as_3d(mesh, z) if as_3d else z


def _as_3d(mesh, z):
    return mark_unreachable(lap.vertex_vectors_to_3d(mesh, np.nan_to_num(z)), np.isfinite(z))


def transport_tangent_vectors(V, F=None, sources=(0,), vectors=(1.0 + 0j,), torsion_potential=None,
                              t=None, as_3d: bool = False, unreachable: str = "raise"):
    """Transport of tangent vectors from several sources at once (potpourri3d's
    ``transport_tangent_vectors``): one vector heat solve for the directions, the lengths
    extended by :meth:`VectorHeatSolver.extend_scalar`.  ``vectors``: (k,) complex or (k, 2) in
    each source's frame, or (k, 3) in space.  Returns (nV,) complex in the vertex frames, or
    (nV, 3) with ``as_3d=True``.  A ``torsion_potential`` twists the transport."""
    mesh = as_mesh(V, F)
    z = VectorHeatSolver(mesh, t=t, torsion_potential=torsion_potential,
                         solver="direct").transport(list(np.atleast_1d(sources)), vectors, unreachable=unreachable)
    return _as_3d(mesh, z) if as_3d else z


def extend_scalar(V, F=None, sources=(0,), values=(1.0,), t=None, unreachable: str = "raise") -> np.ndarray:
    """(nV,) the ``values`` at ``sources`` extended to every vertex by scalar heat flow
    (potpourri3d's ``extend_scalar``; :meth:`VectorHeatSolver.extend_scalar`).  No torsion:
    scalar heat flow does not see the connection."""
    mesh = as_mesh(V, F)
    return VectorHeatSolver(mesh, t=t, solver="direct").extend_scalar(sources, values, unreachable=unreachable)


def geodesic_distance(V, F=None, sources=0, t=None, unreachable: str = "raise") -> np.ndarray:
    """(nV,) geodesic distance to the nearest source by the heat method (Crane et al. 2013;
    potpourri3d's ``MeshHeatMethodDistanceSolver`` with ``use_robust=False``;
    :meth:`VectorHeatSolver.geodesic_distance`).  Torsion-free by definition."""
    mesh = as_mesh(V, F)
    return VectorHeatSolver(mesh, t=t, solver="direct").geodesic_distance(sources, unreachable=unreachable)
