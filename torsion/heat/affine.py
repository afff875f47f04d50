"""The affine heat method's local log map (Soliman & Sharp 2025; geometry-central's
``computeLogMap`` strategy "AffineLocal") on the vector heat solver's own factorisations.

Idea
----
Augment each vertex tangent space T_iM with a homogeneous coordinate: an element (p, w) with
w ≠ 0 stands for the point p / w of T_iM ≅ ℂ (vertex frames of :mod:`torsion.laplacian`).
Along edge i→j the *affine* transport from T_jM into T_iM rotates by the Levi-Civita
transport and then translates by the edge, (p, w) ↦ (e^{−iρ_ij} p − w e_ij, w), with
e_ij = ℓ_ij e^{iθ_ij} the edge vector of i→j in i's frame (rescaled polar angle θ_ij): if p_j / w
is the position of j relative to the source in j's frame, then p_i / w = (i − s) in i's frame.
Short-time heat flow of the source's origin (0, 1) under the affine connection Laplacian gives,
at every vertex x, the vector x − s in x's own frame; dividing by the parallel section H (the
source's X axis transported to x) expresses it in the source's frame:

    log_s(x) = (p_x / w_x) / H_x.                                                      (A1)

Block structure: no new factorisation
-------------------------------------
geometry-central assembles the 3N×3N real affine heat operator and factors it by a general LU
(it is not symmetric).  Its homogeneous row couples only homogeneous coordinates, so the system
is block triangular and falls apart into solves the vector heat method already has:

    (M + t L) w = δ_s                                  scalar heat flow    (A2)
    (M + t L∇) p = −t Σ_{j∼i} w_ij e_ij w_j            vector heat flow    (A3)
    (M + t L∇^β) H = δ_s,   H ← H / |H|                parallel section    (A4)

with M the lumped (barycentric) vertex areas, L the cotan Laplacian, L∇ the vertex connection
Laplacian (the same cotan weights w_ij = (cot θ_k + cot θ_l)/2) and t the solver's heat time.
:class:`~torsion.heat.VectorHeatSolver` holds the factorisations of M + tL and M + tL∇ on the
vertex graph's one symbolic analysis; (A3) and (A4) are two columns of one complex solve (a
general 1-form β needs the twisted factor for (A4)).  Any positive scale of w passes linearly to
p, so p / w does not see the far-field scaling of the solves.

Torsion
-------
The torsion twists the parallel section only — the development p / w is a position, not a
transported direction — so with a torsion potential u (β = d0 u) the polar angle changes by
−(u(x) − u(source)) exactly, as for the vector heat log map (:mod:`torsion.heat`); a general
primal 1-form β uses its own twisted operator for (A4).

Accuracy and range
------------------
Near the source the development is second-order accurate and much more regular than the vector
heat method's integrated distance; far from it (across strong curvature, near the cut locus) the
heat-flowed affine average drifts, and on meshes with obtuse or sliver triangles M + tL is not an
M-matrix, w can come near zero and p / w has unbounded outliers (benchmarks/bench_logmap_accuracy.py;
README).  That is why the solver's default log map takes its distances from the heat method on
the same w (Crane et al. 2013) and only its polar angles from (A1) (:mod:`torsion.heat.toolbox`,
strategy ``"hybrid"``).
"""

from __future__ import annotations

import numpy as np

from .. import laplacian as lap
from ..errors import SolverError

__all__ = ["affine_rhs", "affine_log_map_parts"]


def affine_rhs(mesh, w: np.ndarray, t: float, weights: np.ndarray, angles=None) -> np.ndarray:
    """(nV,) complex right-hand side of (A3): b_i = −t Σ_{j∼i} w_ij ℓ_ij e^{iθ_ij} w_j.

    ``w``: the homogeneous coordinate (the scalar heat solution of (A2)), ``weights``: the
    cotan weights w_ij per edge, ``angles``: ``lap.vertex_edge_angles(mesh)`` (computed if None).
    """
    th_ij, th_ji = lap.vertex_edge_angles(mesh) if angles is None else angles
    i, j = mesh.E[:, 0], mesh.E[:, 1]
    c = -t * weights * mesh.edge_lengths
    bi = c * np.exp(1j * th_ij) * w[j]                  # the edge's term in row i
    bj = c * np.exp(1j * th_ji) * w[i]                  # and in row j
    n = mesh.nV
    return (np.bincount(i, weights=bi.real, minlength=n) + np.bincount(j, weights=bj.real, minlength=n)
            + 1j * (np.bincount(i, weights=bi.imag, minlength=n) + np.bincount(j, weights=bj.imag, minlength=n)))


def affine_log_map_parts(solver, s: int, reach=None, horizontal=None) -> dict:
    """(A1)–(A4) from source vertex ``s`` with the factorisations of ``solver`` (a
    :class:`~torsion.heat.VectorHeatSolver`).  ``reach``: mask of the vertices on the source's
    component (None: all); ``horizontal``: the unit parallel section H when the caller has it
    already (a caller that has computed it by the vector heat method).

    Returns a dict with ``log`` (nV, 2) in the source's frame, ``distance`` = |log|, the
    development ``position`` = p / w (complex, vertex frames), ``homogeneous`` w, the unit
    parallel section ``horizontal`` H and ``angle`` = arg(p / (w H)) (NaN off ``reach``).
    Raises :class:`~torsion.errors.SolverError` where w underflows on the reachable vertices.
    """
    m = solver.mesh
    n = m.nV
    delta = np.zeros(n)
    delta[s] = 1.0
    lift = solver._far_scale([s])                       # keeps the far field above the subnormal range
    w = solver._scalar_heat_far(delta, [s])             # (A2), × lift: p / w is free of any positive scale
    b = affine_rhs(m, w, solver.t, solver._w, solver._vertex_edge_angles())
    tw = solver._twist
    general = solver.beta is not None and tw is None
    if horizontal is None and not general:
        h_rhs = np.zeros(n, complex)
        h_rhs[s] = lift * (1.0 if tw is None else np.conj(tw[s]))    # H^β = e^{iu} · heat solve of e^{−iu_s} δ_s
        X = solver.solve_vector_heat(np.stack([b, h_rhs], axis=1), twisted=False)
        p = X[:, 0]
        H = X[:, 1] if tw is None else tw * X[:, 1]
    else:
        p = solver.solve_vector_heat(b, twisted=False)
        if horizontal is None:
            h_rhs = np.zeros(n, complex)
            h_rhs[s] = 1.0
            H = solver._solve_heat(h_rhs, True, s)[:, 0]
        else:
            H = horizontal
    on = np.ones(n, bool) if reach is None else reach
    tiny = on & ~(np.abs(w) >= np.finfo(float).tiny)
    if tiny.any():
        v = int(np.flatnonzero(tiny)[0])
        raise SolverError(f"affine log map from vertex {s}: the homogeneous coordinate (scalar heat flow) underflows "
                          f"at {int(tiny.sum())} vertices (first: vertex {v}); use a larger heat time (t or t_coef) "
                          "or strategy='vector_heat'", kind="underflow", row=v)
    absH = np.abs(H)
    tiny = on & ~(absH >= np.finfo(float).tiny)
    if tiny.any():
        v = int(np.flatnonzero(tiny)[0])
        raise SolverError(f"affine log map from vertex {s}: the parallel section underflows or vanishes at "
                          f"{int(tiny.sum())} vertices (first: vertex {v}); use a larger heat time (t or t_coef)",
                          kind="underflow", row=v)
    with np.errstate(invalid="ignore", divide="ignore"):
        Hn = np.where(absH > 0, H / absH, np.nan)
        pos = np.where(on, p / w, complex(np.nan, np.nan))
        z = np.where(on, pos / Hn, complex(np.nan, np.nan))
    z[s] = 0.0
    return {"log": np.stack([z.real, z.imag], axis=1), "distance": np.abs(z), "position": pos,
            "homogeneous": w, "horizontal": Hn, "angle": np.angle(z)}
