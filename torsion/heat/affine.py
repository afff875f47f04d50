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
docs/heat.md).  That is why the solver's log maps do not take the affine distance alone: the
``"hybrid"`` strategy takes its distances from the heat method on the same w (Crane et al. 2013)
and only its polar angles from (A1), and the default ``"spread_blend"``
(:mod:`torsion.heat.spread_blend`) trusts the affine distance only where the developments agree.
"""

from __future__ import annotations

import numpy as np

from .. import laplacian as lap
from ..errors import SolverError
from .operators import SplitOperator, _product, _unit_parts, vertex_graph

__all__ = ["affine_rhs", "affine_operator", "affine_log_maps", "affine_log_map_parts"]


def affine_operator(mesh, t: float, weights: np.ndarray, angles=None):
    """The linear map w ↦ b of (A3), b_i = −t Σ_{j∼i} w_ij ℓ_ij e^{iθ_ij} w_j (:func:`affine_rhs`),
    as a :class:`~torsion.heat.operators.SplitOperator` on the vertex graph's lower pattern (no
    sort): ``op.of_real(w)`` gives (Re b, Im b) for the real columns of w."""
    th_ij, th_ji = lap.vertex_edge_angles(mesh) if angles is None else angles
    c = -t * weights * mesh.edge_lengths
    # entry [i, j] (row i: w_j's term) = c e^{iθ_ij}, entry [j, i] = c e^{iθ_ji}, no diagonal
    return SplitOperator(vertex_graph(mesh), np.zeros(mesh.nV, complex), c * np.exp(1j * th_ji), c * np.exp(1j * th_ij))


def affine_rhs(mesh, w: np.ndarray, t: float, weights: np.ndarray, angles=None) -> np.ndarray:
    """(nV,) complex right-hand side of (A3): b_i = −t Σ_{j∼i} w_ij ℓ_ij e^{iθ_ij} w_j (or (nV, k)
    for the k columns of w).

    ``w``: the homogeneous coordinate (the scalar heat solution of (A2)), ``weights``: the
    cotan weights w_ij per edge, ``angles``: ``lap.vertex_edge_angles(mesh)`` (computed if None).
    """
    w = np.asarray(w, dtype=float)
    re, im = affine_operator(mesh, t, weights, angles).of_real(w)
    return re + 1j * im


def affine_log_maps(solver, src: np.ndarray, reach=None, parts: bool = False) -> dict:
    """(A1)–(A4) from the checked source vertices ``src`` (k,), one column each, with the
    factorisations of ``solver`` (a :class:`~torsion.heat.VectorHeatSolver`): one k-column
    scalar heat solve (A2), one 2k-column vector heat solve for (A3) and (A4) together (a
    general 1-form β: k columns more on the twisted factor).  ``reach``: (nV, k) mask of the
    vertices on each source's component (None: all).

    Returns a dict of (nV, k) arrays: ``z`` the log maps (complex, x + iy in each source's
    frame; log = (p/w)/H = p H̄ / (w |H|)) and ``homogeneous`` w; with ``parts`` also the
    development ``position`` = p / w (complex, vertex frames) and the unit parallel section
    ``horizontal`` H (NaN off ``reach``).  Raises :class:`~torsion.errors.SolverError` where w or
    H underflows on the reachable vertices, naming the source.
    """
    m = solver.mesh
    n, k = m.nV, len(src)
    cols = np.arange(k)
    delta = np.zeros((n, k), order="F")          # column-major: what the native solve reads
    delta[src, cols] = 1.0
    lift = solver._far_scales(src)                      # keeps the far field above the subnormal range
    w = solver.solve_scalar_heat(delta, scale=lift)     # (A2), × lift: p / w is free of any positive scale
    tw = solver._twist
    general = solver.beta is not None and tw is None
    B = np.zeros((n, k if general else 2 * k), complex, order="F")
    B.real[:, :k], B.imag[:, :k] = solver._affine_operator().of_real(w)      # (A3)'s right-hand side
    if not general:
        B[src, k + cols] = lift * (1.0 if tw is None else np.conj(tw[src]))  # H^β = e^{iu} · heat solve of e^{−iu_s} δ_s
    X = solver.solve_vector_heat(B, twisted=False)
    p = X[:, :k]
    if general:
        h_rhs = np.zeros((n, k), complex)
        h_rhs[src, cols] = 1.0
        H, absH = solver._solve_heat(h_rhs, True, src, with_abs=True)
    else:
        H = X[:, k:] if tw is None else _product(tw[:, None], X[:, k:])
        absH = np.abs(H)
    on = np.ones((n, k), bool) if reach is None else reach
    _check_positive(np.abs(w), on, src, "the homogeneous coordinate (scalar heat flow) underflows",
                    " or strategy='vector_heat'")
    _check_positive(absH, on, src, "the parallel section underflows or vanishes", "")
    # log = p · conj(H/|H|) / w, in this order: p H̄ could overflow (|p| ~ 1e290 on a mesh of
    # extent 1e98) and w |H| underflow (1e-70 · 1e-250)
    Hr, Hi = _unit_parts(H, absH)
    Hn = np.empty((n, k), complex)
    Hn.real, Hn.imag = Hr, Hi
    z = _product(p, Hn, conj=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv_w = np.where(on, 1.0 / w, np.nan)
    z.real *= inv_w
    z.imag *= inv_w
    z[src, cols] = 0.0
    out = {"z": z, "homogeneous": w}
    if parts:
        with np.errstate(invalid="ignore", divide="ignore"):
            out["horizontal"] = Hn
            out["position"] = np.where(on, p / w, complex(np.nan, np.nan))
    return out


def _check_positive(a, on, src, what: str, hint: str) -> None:
    """SolverError naming the source and the first vertex where ``a`` (nV, k) underflows on ``on``."""
    tiny = on & ~(a >= np.finfo(float).tiny)
    if tiny.any():
        c = int(np.flatnonzero(tiny.any(axis=0))[0])
        v = int(np.flatnonzero(tiny[:, c])[0])
        raise SolverError(f"affine log map from vertex {int(src[c])}: {what} at {int(tiny[:, c].sum())} vertices "
                          f"(first: vertex {v}); use a larger heat time (t or t_coef){hint}", kind="underflow", row=v)


def affine_log_map_parts(solver, s: int, reach=None) -> dict:
    """The affine local log map from one source ``s`` (:func:`affine_log_maps` with k = 1):
    a dict with ``log`` (nV, 2) in the source's frame, ``distance`` = |log|, ``position``,
    ``homogeneous``, ``horizontal`` and ``angle`` = arg(p / (w H)); ``reach`` (nV,) or None."""
    parts = affine_log_maps(solver, np.array([s], np.int64), None if reach is None else reach[:, None], parts=True)
    out = {k: v[:, 0] for k, v in parts.items()}
    z = out.pop("z")
    out.update(log=np.stack([z.real, z.imag], axis=1), distance=np.abs(z), angle=np.angle(z))
    return out
