"""Prototypes of log-map defaults on the intrinsic Delaunay triangulation (issue 18), built only
from :class:`torsion.heat.VectorHeatSolver`'s public toolbox (``solve_scalar_heat``,
``solve_poisson``, ``L``, ``mass``, ``t``, ``log_map(..., return_parts=True)``) so that
``bench_logmap_accuracy.py`` can measure them before any of them moves into
``torsion/heat/toolbox.py``.

Every function works on a solver of any mesh — the input or its intrinsic Delaunay
triangulation's metric-only mesh ``T.mesh`` (:func:`intrinsic_solver`) — and returns values on
the vertices; a log map on ``T.mesh`` is rotated into the input's tangent coordinates by
:func:`to_input_frame` (uv_input = uv_iDT · e^{iψ_s}, ψ = ``T.vertex_rotation``).

Pieces
------
* :func:`heat_method_distance` — steps 2–3 of the heat method (Crane, Weischedel & Wardetzky
  2013, Alg. 1) from any heat u: Y_f = ∇u/|∇u| per face, ∇·Y at the vertices, L φ = ∇·Y
  (Neumann), φ(s) = 0.  With u = (M + tL)⁻¹δ_s it is ``S.geodesic_distance(s)``.
* :func:`dirichlet_heat` — u_D = (M + tL)_II⁻¹ δ_s on the interior vertices I, 0 on the boundary
  (one more factorisation, of the interior block; meshes with boundary only).
* :func:`nd_heat` — u = ½(u_N + u_D), the boundary condition Crane et al. 2013 (Sec. 3.2.x,
  "boundary conditions") recommend for the heat step: the Neumann kernel alone spreads along
  a boundary (heat is reflected, the level sets bend toward it), the Dirichlet one is absorbed
  (level sets bend away); their mean is close to the free-space kernel.
* :func:`blend_weight` — λ = exp(−(d/(k√t))²), the weight of the affine distance in the
  near-source blend d = λ d_affine + (1 − λ) d_heat (scale-free: √t is the heat step's length).
* :func:`affine_moments` — the affine heat method with a second-moment coordinate: the mean
  p/w, the RMS length d₂ = √(q/w) and the variance σ² of the heat-weighted developments.
* :func:`spread_blend` — the candidate default distance: the affine distance |p/w| where the
  developments agree (σ/d₂ small), the heat-method distance elsewhere, blended by
  λ = exp(−(σ/d₂)²/ς₀²).
* :func:`vertex_gradient`, :func:`back_characteristic`, :func:`upwind_direction` — the polar
  angle carried outward along the distance's characteristics (first-order upwinding, one
  sparse triangular solve per sweep) from the near field where the affine angle is trusted.
* :func:`log_map_default` — the recommended default: spread-blend distance, upwind angle.
"""
from __future__ import annotations

import weakref

import numpy as np
import scipy.sparse as sp

#: per-mesh arrays that do not depend on the query (gradient weights, corner rotations), by mesh
_GEOMETRY: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()

__all__ = ["intrinsic_solver", "to_input_frame", "heat_method_distance", "dirichlet_heat", "nd_heat",
           "blend_weight", "as_complex", "affine_moments", "spread_blend", "vertex_gradient",
           "back_characteristic", "upwind_direction", "log_map_default"]


def intrinsic_solver(mesh, **kw):
    """(T, S): the intrinsic Delaunay triangulation of ``mesh`` (cached on it) and a
    :class:`~torsion.heat.VectorHeatSolver` on its metric-only mesh (heat time t_coef × the
    mean *intrinsic* edge length², as geometry-central's VectorHeatMethodSolver on a
    SignpostIntrinsicTriangulation)."""
    import torsion
    from torsion.heat import VectorHeatSolver
    T = torsion.intrinsic.triangulation_of(mesh)
    return T, VectorHeatSolver(T.mesh, **kw)


def as_complex(uv) -> np.ndarray:
    uv = np.asarray(uv)
    return uv[:, 0] + 1j * uv[:, 1] if uv.ndim == 2 else uv.astype(complex)


def to_input_frame(T, s: int, uv) -> np.ndarray:
    """(nV,) complex log-map coordinates of source ``s`` computed on ``T.mesh``, in the input
    mesh's tangent coordinates at s: uv · e^{iψ_s} (``T.vertex_rotation``)."""
    return as_complex(uv) * np.exp(1j * T.vertex_rotation[s])


def _geometry(m) -> dict:
    """Per face and corner c (cached per mesh): the halfedge vectors e_c (face frame), J e_{c+1}
    (+90° turn of the halfedge opposite c), ½ cot(θ opposite halfedge c) · e_c (the integrated
    divergence's weights), the face → vertex rotation e^{i r} of :func:`vertex_gradient`, and the
    vertex arrays x = F[f,c], j = F[f,c+1], k = F[f,c+2]."""
    g = _GEOMETRY.get(m)
    if g is None:
        from torsion import laplacian as lap
        e = m.he_lengths * np.exp(1j * m.he_angles)
        with np.errstate(divide="ignore", invalid="ignore"):
            cot = 1.0 / np.tan(np.roll(m.corner_angles, -2, axis=1))
        th = m.corner_angles
        scale = np.where(m.is_boundary_vertex, np.pi, 2.0 * np.pi) / m.angle_sums
        rot = lap.vertex_corner_angles(m) - m.he_angles + th * (scale[m.F] - 1.0) / 2.0
        g = _GEOMETRY[m] = {"e": e, "perp": 1j * np.roll(e, -1, axis=1), "ce": 0.5 * cot * e,
                            "to_vertex": th * np.exp(1j * rot), "to_face": np.exp(-1j * rot),
                            "x": m.F.ravel(), "j": np.roll(m.F, -1, axis=1).ravel(),
                            "k": np.roll(m.F, -2, axis=1).ravel()}
    return g


def _gradient_data(m):
    g = _geometry(m)
    return g["perp"], g["ce"]


def heat_method_distance(S, u: np.ndarray, s: int) -> np.ndarray:
    """(nV,) the heat method's distance from the heat ``u`` of source ``s`` (steps 2–3, Neumann
    Poisson step, zero at s).  Scale-free in u (one face-wise normalisation)."""
    m = S.mesh
    perp, ce = _gradient_data(m)
    uf = u[m.F]
    top = np.abs(uf).max(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        g = (np.where(top > 0, uf / np.where(top > 0, top, 1.0), 0.0) * perp).sum(axis=1)
        ag = np.abs(g)
        Y = np.where(ag > 0, g / np.where(ag > 0, ag, 1.0), 0.0)
    val = np.real(np.conj(ce) * Y[:, None])
    val = np.where(np.isfinite(val), val, 0.0)
    n = m.nV
    div = (np.bincount(m.F.ravel(), weights=val.ravel(), minlength=n)
           - np.bincount(np.roll(m.F, -1, axis=1).ravel(), weights=val.ravel(), minlength=n))
    phi = S.solve_poisson(div - m.vertex_component_means(div), check=False)
    return phi - phi[s]


def dirichlet_heat(S, s: int, cache: dict | None = None) -> np.ndarray:
    """(nV,) u_D: (M + tL) u = δ_s on the interior vertices, u = 0 on the boundary (u_D = u_N
    on a closed mesh).  The interior block is factored once per solver (``cache``)."""
    from torsion.solvers import factor
    m = S.mesh
    B = m.is_boundary_vertex
    if not B.any():
        return S.solve_scalar_heat(np.eye(1, m.nV, s).ravel())
    if B[s]:
        raise ValueError(f"source vertex {s} is on the boundary: the Dirichlet heat kernel vanishes there")
    cache = {} if cache is None else cache
    if "dirichlet" not in cache:
        I = np.flatnonzero(~B)
        A = (sp.diags(S.mass) + S.t * S.L).tocsr()[I][:, I]
        cache["dirichlet"] = (I, np.full(m.nV, -1), factor(A.tocsc(), "Dirichlet heat operator (M + tL)_II"))
        cache["dirichlet"][1][I] = np.arange(len(I))
    I, pos, fac = cache["dirichlet"]
    rhs = np.zeros(len(I))
    rhs[pos[s]] = 1.0
    u = np.zeros(m.nV)
    u[I] = fac.solve(rhs)
    return u


def nd_heat(S, s: int, cache: dict | None = None) -> np.ndarray:
    """½(u_N + u_D) for source ``s``: Crane et al. 2013's boundary condition for the heat step."""
    uN = S.solve_scalar_heat(np.eye(1, S.mesh.nV, s).ravel())
    return 0.5 * (uN + dirichlet_heat(S, s, cache))


def blend_weight(d: np.ndarray, t: float, k: float) -> np.ndarray:
    """λ = exp(−(d / (k√t))²): 1 at the source, ≤ e^{−1} beyond k heat-time lengths √t."""
    return np.exp(-(np.asarray(d) / (k * np.sqrt(t))) ** 2)


def affine_moments(S, s: int) -> dict:
    """The affine heat method (Soliman & Sharp 2025, :mod:`torsion.heat.affine`) with a third,
    *second-moment* homogeneous coordinate q = w |x|² beside (p, w) = (w x, w).

    Along edge i → j the development x_j (position of j relative to s, in j's frame) carried
    into i is x ↦ e^{−iρ} x − e_ij (ρ the transport of edge (i, j) into j, e_ij = ℓ e^{iθ_ij}),
    so |x|² ↦ |x|² − 2 Re(conj(e^{−iρ} x) e_ij) + ℓ²: linear in (p, w, q).  The heat flow of
    (0, δ_s, 0) under this augmented affine Laplacian is block triangular like (A2)–(A3):

        (M + tL) w = δ_s                                                    (A2)
        (M + tL∇) p = −t Σ_{j∼i} w_ij e_ij w_j                              (A3)
        (M + tL) q = t Σ_{j∼i} w_ij (ℓ_ij² w_j − 2 Re(conj(R_{i←j} p_j) e_ij))   (A5)

    On a flat mesh (w x, w, w|x|²) solves the system exactly, so q/w = |p/w|².  On a
    triangulation with cotan weights ≥ 0 (intrinsic Delaunay) the solve is a positive path sum,
    p/w and q/w are the mean and mean square of the developments of the heat-weighted paths
    s → x, and σ² = q/w − |p/w|² ≥ 0 is their variance: 0 where all paths develop alike,
    growing with the holonomy between them.  Returns w, p/w (``position``), the unit parallel
    section ``horizontal`` H, the affine polar angle ``angle`` = arg(p / (w H)), ``q_over_w``,
    ``sigma2`` and the RMS development length ``d2`` = √(q/w).  Cost: one scalar heat solve
    (the factor of (A2)) on top of the affine map.
    """
    from torsion import dec
    from torsion import laplacian as lap
    from torsion.heat.affine import affine_rhs
    m = S.mesh
    n = m.nV
    w = S.solve_scalar_heat(np.eye(1, n, s).ravel())
    cw = dec.star1_diagonal(m, "cotan")
    th_ij, th_ji = lap.vertex_edge_angles(m)
    rhs = np.zeros((n, 2), complex)
    rhs[:, 0] = affine_rhs(m, w, S.t, cw, (th_ij, th_ji))
    rhs[s, 1] = 1.0
    X = S.solve_vector_heat(rhs, twisted=False)                  # (A3) and the parallel section (A4)
    p, H = X[:, 0], X[:, 1] / np.abs(X[:, 1])
    i, j = m.E[:, 0], m.E[:, 1]
    ell = m.edge_lengths
    rho = S.rho
    # row i gets p_j carried into i (e^{−iρ}), row j gets p_i carried into j (e^{+iρ})
    ti = S.t * cw * (ell ** 2 * w[j] - 2.0 * np.real(np.conj(np.exp(-1j * rho) * p[j]) * ell * np.exp(1j * th_ij)))
    tj = S.t * cw * (ell ** 2 * w[i] - 2.0 * np.real(np.conj(np.exp(1j * rho) * p[i]) * ell * np.exp(1j * th_ji)))
    bq = np.bincount(i, weights=ti, minlength=n) + np.bincount(j, weights=tj, minlength=n)
    q = S.solve_scalar_heat(bq)
    pos = p / w
    qw = q / w
    sigma2 = qw - np.abs(pos) ** 2
    z = pos / H
    z[s] = 0.0
    return {"w": w, "p": p, "position": pos, "horizontal": H, "angle": np.angle(z), "q_over_w": qw,
            "sigma2": sigma2, "d2": np.sqrt(np.maximum(qw, 0.0))}


def spread_blend(S, s: int, sigma0: float = 0.15, nd: bool = False, cache: dict | None = None,
                 moments: dict | None = None, near: str = "d2", fit: str = "none") -> dict:
    """The candidate default's distance (issue 18), from the affine moments (:func:`affine_moments`)
    and the heat method on the same scalar heat w:

        ς = σ / d₂                     relative spread of the developments (0 at s)
        λ = exp(−(ς/ς₀)²)               trust in the affine development
        c = Σ_{x≠s} ω (d_near − h) / Σ_{x≠s} ω      shift of the heat-method distance h
        d = λ d_near + (1 − λ)(h + c)

    ``near``: "d2" (d₂ = √(q/w), the RMS development length) or "mean" (|p/w|, the affine map's
    own distance); ``fit``: ω = λ M ("lam": where the developments agree) or λ(1 − λ) M
    ("transition": where the two estimates meet, so that the blend is continuous there) or no shift
    ("none": c = 0).
    h is the heat method's distance from w (``nd=True``: from ½(u_N + u_D), Crane et al. 2013's
    boundary average); c replaces the heat method's own additive constant (h(s) = 0, where its
    P1 field resolves the distance cone worst).  Every quantity is dimensionless or a length:
    the rule has no scale.  Returns ``distance``, the affine ``angle``, ``lam``, ``shift`` c,
    ``heat`` h, ``near`` and the relative ``spread`` ς."""
    mo = affine_moments(S, s) if moments is None else moments
    u = nd_heat(S, s, cache) if nd else mo["w"]
    h = heat_method_distance(S, u, s)
    dn = mo["d2"] if near == "d2" else np.abs(mo["position"])
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.sqrt(np.maximum(mo["sigma2"], 0.0)) / mo["d2"]
    rel[s] = 0.0
    lam = np.exp(-(rel / sigma0) ** 2)
    lam = np.where(np.isfinite(lam), lam, 0.0)          # q w ≤ 0 or w underflowed: the heat method
    wgt = (lam if fit == "lam" else lam * (1.0 - lam)) * S.mass
    wgt[s] = 0.0
    c = float((wgt * (dn - h)).sum() / wgt.sum()) if fit != "none" and wgt.sum() > 0 else 0.0
    d = lam * dn + (1.0 - lam) * (h + c)
    d[s] = 0.0
    return {"distance": d, "angle": mo["angle"], "lam": lam, "spread": rel, "shift": c, "heat": h, "near": dn}

def vertex_gradient(S, phi: np.ndarray) -> np.ndarray:
    """(nV,) complex: the gradient of the P1 function ``phi`` per face, carried into each
    vertex's tangent coordinates (:func:`torsion.laplacian.vertex_tangent_basis`) and averaged
    over the incident faces with the corner angles as weights.

    Face → vertex at corner c (vertex v): the face vector with face-frame angle α has rescaled
    polar angle α + ψ_a − α_a + θ_c (s_v − 1)/2 at v — the rotation that maps the corner's
    bisector onto its rescaled bisector (edge a = halfedge c, face angle α_a, polar angle ψ_a;
    θ_c the corner angle; s_v = 2π/Θ_v, π/Θ_v on the boundary)."""
    m = S.mesh
    geo = _geometry(m)
    g = (phi[m.F] * geo["perp"]).sum(axis=1) / (2.0 * m.face_areas)    # ∇φ, face frame
    val = (g[:, None] * geo["to_vertex"]).ravel()                        # corner-angle weighted, vertex frame
    n = m.nV
    return (np.bincount(geo["x"], weights=val.real, minlength=n)
            + 1j * np.bincount(geo["x"], weights=val.imag, minlength=n))


def upwind_direction(S, s: int, d: np.ndarray, lam: np.ndarray, near_dir: np.ndarray, back: np.ndarray,
                     iters: int = 4) -> np.ndarray:
    """(nV,) complex unit: the initial direction at s (source tangent coordinates of ``S.mesh``)
    of the geodesic to each vertex, carried outward along the characteristics of the distance d.

    The exact log map's polar angle α is constant along every radial geodesic — the integral
    curves of ∇d — so E = e^{iα} solves the transport equation ⟨∇E, ∇d⟩ = 0.  First-order
    upwinding: at vertex x the back-characteristic ``back`` (a direction in x's tangent
    coordinates, −∇d), carried into an incident face f, enters the corner of f at x between
    its edges a = x→j and b = x→k where back = α a + β b with α, β ≥ 0, and crosses edge jk at
    p = (α z_j + β z_k)/(α + β) in log-map positions z = d E; E_x is the direction of p:

        E_x = normalise(w_j E_j + w_k E_k),   (w_j, w_k) ∝ (α d_j, β d_k)               (U1)

    exact on a flat mesh, where the log map is linear.  Boundary values: the first ring of s
    gets the direction of its edge at s (intrinsic edges are geodesics); every other vertex
    mixes in the affine direction ``near_dir`` with weight ``lam``:
    E_x = λ_x near_x + (1 − λ_x) (U1).  A vertex with no such corner (its back-characteristic
    leaves the mesh or its corner touches s) takes its lower neighbours j (d_j < d_x) with
    weights ∝ d_j (d_x − d_j)/ℓ_xj; one with neither keeps the affine direction.  The rows
    refer to smaller d except at near-ties, so: one sparse triangular solve in the order of d
    per sweep, the few other entries and the normalisation of (U1) (a convex combination of unit
    vectors is shorter than 1 — by cos 35° between first-ring directions 70° apart) taken from
    the previous sweep, ``iters`` sweeps."""
    import scipy.sparse.linalg as spl
    from torsion import laplacian as lap
    m = S.mesh
    n = m.nV
    F = m.F
    geo = _geometry(m)
    e = geo["e"]                                                       # halfedge c: F[f,c] → F[f,c+1]
    mg = back[F] * geo["to_face"]                                      # back-characteristic per corner, face frame
    a = e                                                              # corner c: x→j
    b = -np.roll(e, -2, axis=1)                                        # corner c: x→k
    det = a.real * b.imag - a.imag * b.real
    with np.errstate(invalid="ignore", divide="ignore"):
        al = ((mg.real * b.imag - mg.imag * b.real) / det).ravel()
        be = ((a.real * mg.imag - a.imag * mg.real) / det).ravel()
    x, jv, kv = geo["x"], geo["j"], geo["k"]
    ok = (al >= 0) & (be >= 0) & (al + be > 0) & np.isfinite(al + be) & (jv != s) & (kv != s)
    pj, pk = np.where(ok, al * d[jv], 0.0), np.where(ok, be * d[kv], 0.0)
    tot = np.where(ok, pj + pk, 1.0)
    wj, wk = pj / tot, pk / tot
    # one corner per vertex: the valid one whose crossing point lies lowest
    dcross = np.where(ok, (al * d[jv] + be * d[kv]) / np.where(ok, al + be, 1.0), np.inf)
    order = np.lexsort((dcross, x))
    first = np.ones(len(order), bool)
    first[1:] = x[order[1:]] != x[order[:-1]]
    pick = order[first & np.isfinite(dcross[order])]
    has = np.zeros(n, bool)
    has[x[pick]] = True
    # first ring: the direction of the edge at s
    th_ij, th_ji = lap.vertex_edge_angles(m)
    i0, j0 = m.E[:, 0], m.E[:, 1]
    ring = np.zeros(n, bool)
    ring_dir = np.zeros(n, complex)
    ring[j0[i0 == s]], ring_dir[j0[i0 == s]] = True, np.exp(1j * th_ij[i0 == s])
    ring[i0[j0 == s]], ring_dir[i0[j0 == s]] = True, np.exp(1j * th_ji[j0 == s])
    # fallback: lower neighbours
    need = ~has & ~ring
    need[s] = False
    ell = m.edge_lengths
    fr, fc, fv = [], [], []
    for u, v in ((i0, j0), (j0, i0)):
        sel = need[u] & (d[v] < d[u]) & (v != s)
        fr.append(u[sel]); fc.append(v[sel]); fv.append(d[v[sel]] * (d[u[sel]] - d[v[sel]]) / ell[sel])
    fr, fc, fv = np.concatenate(fr), np.concatenate(fc), np.concatenate(fv)
    tot_fb = np.bincount(fr, weights=fv, minlength=n)
    fv = fv / np.where(tot_fb[fr] > 0, tot_fb[fr], 1.0)
    R = np.concatenate([x[pick], x[pick], fr])
    C = np.concatenate([jv[pick], kv[pick], fc])
    W = np.concatenate([wj[pick], wk[pick], fv])
    keep = ~ring[R] & (R != s) & (W != 0)
    R, C, W = R[keep], C[keep], W[keep]
    lam_eff = np.asarray(lam, float).copy()
    lam_eff[~(has | (tot_fb > 0)) | ring] = 1.0
    lam_eff[s] = 1.0
    rhs = (lam_eff * near_dir).astype(complex)
    rhs[ring] = ring_dir[ring]
    rhs[s] = 1.0
    # sweeps: E = λ near + (1 − λ) c ⊙ (A E), lower part (in the order of d) solved exactly
    perm = np.argsort(d, kind="stable")
    pos = np.empty(n, np.int64)
    pos[perm] = np.arange(n)
    lower = pos[C] < pos[R]
    A = sp.csr_matrix((W, (R, C)), shape=(n, n))
    E = np.where(np.isfinite(near_dir), near_dir, 1.0).astype(complex)
    for _ in range(max(1, iters)):
        with np.errstate(invalid="ignore", divide="ignore"):
            c = 1.0 / np.abs(A @ (E / np.abs(E)))
        c = np.where(np.isfinite(c), c, 1.0)
        coef = (1.0 - lam_eff[R]) * c[R] * W
        Up = sp.csr_matrix((coef[~lower], (R[~lower], C[~lower])), shape=(n, n))
        Lp = sp.csr_matrix((np.concatenate([np.ones(n), -coef[lower]]),
                            (np.concatenate([np.arange(n), pos[R[lower]]]),
                             np.concatenate([np.arange(n), pos[C[lower]]]))), shape=(n, n))
        b_ = rhs + Up @ E
        E = np.empty(n, complex)
        E[perm] = spl.spsolve_triangular(Lp, b_[perm], lower=True, unit_diagonal=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return E / np.abs(E)


def back_characteristic(S, s: int, d: np.ndarray, lam: np.ndarray, position: np.ndarray) -> np.ndarray:
    """(nV,) unit vectors at each vertex (its own tangent coordinates) pointing back along the
    geodesic to s: the affine development's −p/w where it is trusted (λ), the distance's
    −∇d (:func:`vertex_gradient`) elsewhere, −normalise(λ p̂ + (1 − λ) ∇̂d)."""
    g = vertex_gradient(S, d)
    with np.errstate(invalid="ignore", divide="ignore"):
        b = -(lam * position / np.abs(position) + (1.0 - lam) * g / np.abs(g))
        b = b / np.abs(b)
    b[s] = 1.0
    return np.where(np.isfinite(b), b, 1.0)


def log_map_default(S, s: int, sigma0: float = 0.15, iters: int = 4) -> dict:
    """The recommended default log map (docs/heat.md, "log map on the intrinsic Delaunay
    triangulation"): the spread-blend distance (:func:`spread_blend`, ς₀ = ``sigma0``) and the
    upwind polar angle (:func:`upwind_direction`) from the affine direction where the affine
    developments agree.  Solves: w (scalar heat), [p, H] (one two-column vector heat solve), q
    (scalar heat), the heat method's Poisson solve; then ``iters`` sparse triangular sweeps.
    Returns ``log`` (complex, source coordinates of ``S.mesh``), ``distance``, ``angle``, ``lam``."""
    mo = affine_moments(S, s)
    bl = spread_blend(S, s, sigma0=sigma0, moments=mo)
    za = np.exp(1j * np.where(np.isfinite(mo["angle"]), mo["angle"], 0.0))
    # the back-characteristic trusts the development's *direction* twice as far as its length:
    # a symmetric scatter of relative size ς shortens the mean by O(ς²) but does not turn it
    lam_b = np.exp(-(bl["spread"] / (2.0 * sigma0)) ** 2)
    back = back_characteristic(S, s, bl["distance"], lam_b, mo["position"])
    E = upwind_direction(S, s, bl["distance"], bl["lam"], za, back, iters=iters)
    z = bl["distance"] * E
    z[s] = 0.0
    return {"log": z, "distance": bl["distance"], "angle": np.angle(E), "lam": bl["lam"]}
