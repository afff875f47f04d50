"""The default log map: the affine and heat-method distances blended by the spread of the affine
developments, and the polar angle carried outward along the distance's characteristics
(strategy ``"spread_blend"`` of :meth:`~torsion.heat.VectorHeatSolver.log_map`; issue 18,
docs/heat.md "The default log map").

The affine heat method (Soliman & Sharp 2025, :mod:`.affine`) averages, with the heat kernel's
weights, the developments of all paths s → x into the source's tangent plane; its distance is
second-order accurate where they agree and shrinks where they scatter.  A third homogeneous
coordinate measures the scatter; the distance is the affine answer where the developments agree
and the heat method's (Crane et al. 2013) elsewhere, and the affine polar angle is carried
outward along the distance's characteristics instead of being averaged.  Every rule is
scale-free (lengths over lengths); three thresholds on the relative spread ς: ς₀ = 0.15 (the
distance), ς_a = 0.10 (the angle), ς_b = 0.30 (the back-characteristic) — chosen on the
benchmark's 13 meshes (docs/heat.md: ς_a = ς₀ = 0.15 loses the angle on lilium and mountain).

With the solver's heat time t, lumped mass M, cotan weights w_e, transport ρ_e and
e_ij = ℓ_e e^{iθ_ij} (edge e = (i, j) in i's tangent coordinates):

1. **heat and affine development** (:func:`~torsion.heat.affine.affine_log_maps`):
   w = (M + tL)⁻¹δ_s (A2), [p, H] = (M + tL∇)⁻¹[b_p, δ_s] (A3, A4), m = p/w, Ĥ = H/|H|,
   affine direction e^{iα_a} = (m/Ĥ)/|m/Ĥ|.
2. **second moment** (S1): (M + tL) q = b_q, per edge
   b_q,i += t w_e (ℓ_e² w_j − 2 Re(conj(e^{−iρ_e} p_j) e_ij)),
   b_q,j += t w_e (ℓ_e² w_i − 2 Re(conj(e^{iρ_e} p_i) e_ji)) —
   the heat flow of q = w|x|², carried by the affine transport x ↦ e^{−iρ}x − e_ij as
   |x|² ↦ |x|² − 2 Re(conj(e^{−iρ}x) e_ij) + ℓ².  On a flat mesh (w x, w, w|x|²) solves the
   system exactly; with cotan weights ≥ 0 q/w is the mean square of the developments.
3. **spread and trust** (S2): d₂ = √(max(q/w, 0)), ς = √|q/w − |m|²| / d₂ (ς(s) = 0),
   λ = exp(−ς²/ς₀²), 0 where ς is undefined (q w ≤ 0, w underflowed).  The variance
   q/w − |m|² is ≥ 0 up to round-off where the heat solve is a positive path sum (cotan
   weights ≥ 0: the intrinsic Delaunay triangulation); on a triangulation with negative weights
   it can be negative, and a negative variance is as far from agreement as a positive one
   (on the input chassis-upright the clipped rule trusted d₂ = 14.6 where d = 0.71).
4. **distance** (S3): d = λ d₂ + (1 − λ) h, h the heat method on the same w (h(s) = 0, Neumann).
5. **polar angle, upwind** (S4; the exact angle is constant along the integral curves of ∇d,
   so E = e^{iα} solves ⟨∇E, ∇d⟩ = 0): back-characteristic b_x = −normalise(λ_b m̂ + (1 − λ_b) ĝ),
   λ_b = exp(−ς²/ς_b²), ς_b = :data:`SIGMA_BACK` = 2ς₀ (a symmetric scatter shortens the mean
   development, it does not turn it: its direction is trusted twice as far as its length), ĝ the unit
   blend of the two distances' vertex gradients λ ∇d₂ + (1 − λ) ∇h (:func:`characteristic_gradient`:
   not ∇d, whose extra term (d₂ − h) ∇λ turns it where the blend switches); per corner (f, c) at x with b_x = α e_xj + β e_xk,
   α, β ≥ 0 (the characteristic enters through edge jk): weights (w_j, w_k) ∝ (α d_j, β d_k),
   of several the corner whose crossing (α d_j + β d_k)/(α + β) is lowest; none: the lower
   neighbours, weights ∝ d_j (d_x − d_j)/ℓ_xj; neither: λ_x := 1.  First ring E_x = e^{iθ_sx}
   (intrinsic edges are geodesics); elsewhere, with λ_a = exp(−ς²/ς_a²), ς_a = :data:`SIGMA_ANGLE`,
   E_x = λ_a,x e^{iα_a(x)} + (1 − λ_a,x) c_x Σ_j A_xj E_j,  c_x = 1/|Σ_j A_xj Ê_j|          (U1)
   solved by :data:`SWEEPS` sweeps, each one unit-lower-triangular solve in the order of d
   (Gauss–Seidel: entries toward higher d — near-ties — and c from the previous sweep).
   Steps 3–5 are compiled and run source by source (:mod:`.upwind`); the NumPy functions below
   (:func:`vertex_gradient`, :func:`characteristic_gradient`, :func:`upwind_direction`) state
   the same steps one at a time (the tests compare the two).
6. **log map**: d · E in the source's tangent coordinates.

Torsion: steps 1–5 are torsion-free (the characteristics are the metric's; α_a from the
untwisted Ĥ), then E ← E · Ĥ/Ĥ^β, so the polar angle turns by arg(Ĥ/Ĥ^β) as in the other
strategies: −(u(x) − u(s)) for a torsion potential u (exactly), the general 1-form's own
twisted parallel section otherwise.

Cost per source: the hybrid's solves (w; [p, H]; one Poisson) plus one scalar heat solve (q) on
the same factor, then the compiled tail: one pass over the source's column for (S2)–(S3), two
CSR products for the vertex gradients, one pass over the corners, one sort of d, :data:`SWEEPS`
sweeps with ≤ 2 entries per row off the diagonal; per-mesh arrays (corner rotations, the gradient matrix, the edge operators of
(S1)) are cached on the solver.  No new factorisation.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .. import laplacian as lap
from .affine import affine_log_maps
from .operators import SplitOperator, _product, _unit_parts, vertex_graph

__all__ = ["SIGMA0", "SIGMA_ANGLE", "SIGMA_BACK", "SWEEPS", "spread_blend_log_maps", "second_moment_rhs", "vertex_gradient",
           "characteristic_gradient", "upwind_direction"]

#: the relative spread ς₀ of the affine developments at which their distance is trusted e⁻¹
SIGMA0 = 0.15
#: ... at which the affine polar angle is trusted e⁻¹ in the upwind blend (U1), ς_a
SIGMA_ANGLE = 0.10
#: ... at which the development's direction is trusted e⁻¹ as the back-characteristic, ς_b
SIGMA_BACK = 0.30
#: sweeps of the upwind transport of the polar angle (S4)
SWEEPS = 4


# ------------------------------------------------------------------------------ per-mesh arrays
def _geometry(solver) -> dict:
    """Per face and corner c (cached on the solver): the halfedge vectors e_c (face frame), the
    face → vertex rotations e^{i r} of :func:`vertex_gradient` (corner-angle weighted) and back,
    J e_{c+1} (the halfedge opposite c turned by +90°), the corner's edges x→j, x→k, their
    determinant and each over it, the vertex arrays x = F[f,c], j = F[f,c+1], k = F[f,c+2], the
    corners grouped by x, the second moment's edge operators (:func:`second_moment_rhs`) and the
    matrix of :func:`vertex_gradient`."""
    g = getattr(solver, "_spread_geometry", None)
    if g is None:
        m = solver.mesh
        e = m.he_lengths * np.exp(1j * m.he_angles)                   # halfedge c: F[f,c] → F[f,c+1]
        th = m.corner_angles
        scale = np.where(m.is_boundary_vertex, np.pi, 2.0 * np.pi) / m.angle_sums
        rot = lap.vertex_corner_angles(m) - m.he_angles + th * (scale[m.F] - 1.0) / 2.0
        a, b = e, -np.roll(e, -2, axis=1)                              # corner c: x→j, x→k
        x = m.F.ravel()
        order, starts = m.corners_by_vertex
        g = {"e": e, "perp": 1j * np.roll(e, -1, axis=1), "to_vertex": th * np.exp(1j * rot),
             "to_face": np.exp(-1j * rot), "a": a, "b": b, "det": a.real * b.imag - a.imag * b.real,
             "x": x, "j": np.roll(m.F, -1, axis=1).ravel(), "k": np.roll(m.F, -2, axis=1).ravel(),
             "order": order, "starts": starts[:-1], "count": np.diff(starts)}
        with np.errstate(invalid="ignore", divide="ignore"):
            g["a_det"], g["b_det"] = a / g["det"], b / g["det"]             # (:mod:`.upwind`: b_x = α a + β b)
        g["moment"] = _moment_operators(solver)
        g["gradient"] = _vertex_gradient_matrix(m, g)
        solver._spread_geometry = g
    return g


def _moment_operators(solver):
    """(W2, K) of (S1) in units of the mean edge length h (q/h², p/h: t ℓ² would leave the
    double range on a mesh of extent 1e±100): b_q/h² = W2 w + Re(K p/h) with W2 symmetric,
    W2[i, j] = t w_e (ℓ_e/h)², and K[i, j] = −2 t w_e conj(e^{iρ_e} e_ij)/h,
    K[j, i] = −2 t w_e conj(e^{−iρ_e} e_ji)/h (Re(conj(e^{∓iρ} p) e) = Re(p conj(e^{±iρ} e)))."""
    m = solver.mesh
    G = vertex_graph(m)
    th_ij, th_ji = solver._vertex_edge_angles()
    t, cw, ell, rho = solver.t, solver._w, m.edge_lengths / solver.mean_edge, solver.rho
    W2 = G.full(np.zeros(m.nV), t * cw * ell ** 2)
    c = -2.0 * t * cw * ell
    K = SplitOperator(G, np.zeros(m.nV, complex), c * np.exp(-1j * (th_ji - rho)), c * np.exp(-1j * (th_ij + rho)))
    return W2, K


def second_moment_rhs(solver, w: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(nV, k) right-hand side b_q / h² of (S1) (h the solver's mean edge length) for the heat
    w (nV, k) and the affine development in units of h, p/h (nV, k) complex (vertex frames; 0
    off the source's component)."""
    W2, K = _geometry(solver)["moment"]
    out = W2 @ w
    out += K.real_product(np.ascontiguousarray(p.real), np.ascontiguousarray(p.imag))
    return out


def _as_rows(*arrays):
    """The per-source arrays of this module as (k, nV) rows (one source per row, each row
    contiguous: a row's bits do not depend on the other rows); a 1-D array is one row."""
    return tuple(np.atleast_2d(np.asarray(a)) for a in arrays)


def vertex_gradient(solver, phi: np.ndarray) -> np.ndarray:
    """(nV,) complex: the gradient of the P1 function ``phi`` per face, ∇φ_f = Σ_c φ_c J e_{c+1}
    / (2 A_f), carried into each vertex's tangent coordinates and summed over the incident faces
    with the corner angles θ as weights.  Face → vertex at corner c (vertex v): the rotation
    r = ψ − φ_e + θ (s_v − 1)/2 that maps the corner's bisector onto its rescaled bisector
    (ψ, φ_e the rescaled and face-frame angles of halfedge c at v; s_v = 2π/Θ_v, π/Θ_v on the
    boundary).  Exact direction for a linear function on a flat mesh.  Linear in φ: one sparse
    complex (nV, nV) matrix, assembled once per solver (:func:`_geometry`); ``phi`` (k, nV): k
    functions, one per row → (k, nV)."""
    G = _geometry(solver)["gradient"]
    P = np.atleast_2d(np.asarray(phi, float))
    out = np.ascontiguousarray((G @ np.ascontiguousarray(P.T)).T)
    return out[0] if np.ndim(phi) == 1 else out


def _vertex_gradient_matrix(m, geo) -> sp.csr_matrix:
    """The matrix of :func:`vertex_gradient`: entry (F[f, c], F[f, c']) = θ_fc e^{i r_fc}
    (J e_{c'+1}) / (2 A_f), duplicates summed (explicit zeros kept: NaN in φ spreads as per face)."""
    coef = geo["to_vertex"][:, :, None] * (geo["perp"] / (2.0 * m.face_areas)[:, None])[:, None, :]   # (nF, 3, 3)
    rows = np.repeat(m.F, 3, axis=1).ravel()
    cols = np.tile(m.F, (1, 3)).ravel()
    return sp.csr_matrix((coef.ravel(), (rows, cols)), shape=(m.nV, m.nV))


def characteristic_gradient(solver, d2: np.ndarray, h: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """(nV,) complex: the distance's direction of steepest ascent per vertex, the blend of the
    two distances' gradients g = λ ∇d₂ + (1 − λ) ∇h (:func:`vertex_gradient` of each; λ ∇d₂
    := 0 where λ = 0) — the gradient of d = λ d₂ + (1 − λ) h (S3) with λ frozen at the vertex.
    The full gradient is ∇d = g + (d₂ − h) ∇λ; its last term, the two estimates' disagreement
    times the change of the trust, says nothing about the direction of the geodesic and turns
    ∇d where the blend switches (a 1% disagreement across a switch of width ~d/3: ≈ 2°;
    docs/heat.md, "Why the angle lost on mountain").  (k, nV) arrays: one source per row."""
    gh = vertex_gradient(solver, h)
    with np.errstate(invalid="ignore"):
        g2 = np.where(lam > 0, lam * vertex_gradient(solver, d2), 0.0)
    return g2 + (1.0 - lam) * gh


# ------------------------------------------------------------------------------ upwind angle
def upwind_direction(solver, s, d: np.ndarray, lam: np.ndarray, near_dir: np.ndarray, back: np.ndarray,
                     sweeps: int = SWEEPS) -> np.ndarray:
    """(nV,) complex unit: the initial direction at s (source tangent coordinates) of the
    geodesic to each vertex, carried outward along the characteristics of the distance ``d``
    from the directions ``near_dir`` trusted with weight ``lam`` (step 5 of the module
    docstring, (U1)); ``back`` the back-characteristic per vertex (its tangent coordinates).
    ``s`` (k,) sources and (k, nV) arrays: one source per row, each solved on its own.  The
    step itself is compiled (:mod:`.upwind`)."""
    from .upwind import upwind_rows                      # numba is imported with the first default log map
    single = np.ndim(d) == 1
    src = np.atleast_1d(np.asarray(s, dtype=np.int64))
    d, lam, near_dir, back = _as_rows(d, lam, near_dir, back)
    m = solver.mesh
    th_ij, th_ji = solver._vertex_edge_angles()
    E = upwind_rows(_geometry(solver), m.E, th_ij, th_ji, m.edge_lengths, src, d, lam, near_dir, back, sweeps)
    return E[0] if single else E


# ------------------------------------------------------------------------------ the strategy
def spread_blend_log_maps(solver, src: np.ndarray, reach=None, parts: bool = False, sigma0: float = SIGMA0,
                          sigma_angle: float = SIGMA_ANGLE, sigma_back: float = SIGMA_BACK,
                          sweeps: int = SWEEPS, keep_rows: bool = False) -> dict:
    """The log maps from the checked sources ``src`` (k,), one column each, on the factors of
    ``solver`` (module docstring): a dict of (nV, k) arrays ``z`` (complex, x + iy in each
    source's frame, twisted by the solver's torsion) and ``distance``; with ``parts`` also
    ``angle`` (twisted), ``lam`` λ, ``spread`` ς, ``heat`` h (the heat-method distance),
    ``d2`` √(q/w), ``position`` m = p/w and ``horizontal`` Ĥ^β.  ``reach``: (nV, k) mask of each
    source's component (None: all).  Solves for k sources: one k-column scalar heat solve (w),
    one 2k-column complex solve ([p, H]), one k-column scalar solve (q), one k-column Poisson
    solve (h), then :data:`SWEEPS` triangular sweeps per source."""
    m = solver.mesh
    n, k = m.nV, len(src)
    cols = np.arange(k)
    af = affine_log_maps(solver, src, reach, parts=True)
    w, pos, Hb = af["homogeneous"], af["position"], af["horizontal"]
    on = np.ones((n, k), bool) if reach is None else reach
    tw = solver._twist
    if solver.beta is None:
        H = Hb
    elif tw is not None:                                 # H^β = e^{i(u − u_s)} H exactly
        H = _product(Hb, _product(np.broadcast_to(tw[src][None, :], (n, k)), tw[:, None], conj=True))
    else:                                                # a general β: the untwisted section as well
        delta = np.zeros((n, k), complex, order="F")
        delta[src, cols] = solver._far_scales(src)
        Hu = solver.solve_vector_heat(delta, twisted=False)
        Hr, Hi = _unit_parts(Hu, np.abs(Hu))
        H = Hr + 1j * Hi
    unit = solver.mean_edge                              # (S1) in units of h: q/h², p/h
    posn = pos / unit
    q = solver.solve_scalar_heat(second_moment_rhs(solver, np.where(on, w, 0.0), np.where(on, posn * w, 0.0)))
    h = solver._heat_method(src, w, reach, per_column=True)["distance"]
    # (S2)-(S5) source by source, compiled (:mod:`.upwind`): one pass over each column
    from .upwind import spread_blend_tail                # numba is imported with the first default log map
    th_ij, th_ji = solver._vertex_edge_angles()
    tail = spread_blend_tail(_geometry(solver), m.E, th_ij, th_ji, m.edge_lengths, src, w, pos, H, q, h, reach, unit,
                             (sigma0, sigma_angle, sigma_back), sweeps, parts=parts, keep=keep_rows)
    E, dist = tail["E"], tail["distance"]
    if solver.beta is not None:                          # the torsion: E · Ĥ/Ĥ^β
        E = _product(E, _product(H, Hb, conj=True))
    z = np.empty((n, k), complex, order="F")
    np.multiply(dist, E.real, out=z.real)
    np.multiply(dist, E.imag, out=z.imag)
    z[src, cols] = 0.0
    out = {"z": z, "distance": dist}
    if parts:
        out.update(angle=np.angle(E), lam=tail["lam"], spread=tail["spread"], heat=h, d2=tail["d2"], position=pos,
                   horizontal=Hb)
    if keep_rows:
        out["rows"] = tail["rows"]
    return out
