"""A NumPy reference of the upwind step (S4) of the default log map — the implementation that
:mod:`torsion.heat.upwind` (compiled) replaced, kept to test it against: the same decisions on
the same 2⁻³³ grid, the sweeps as sparse unit-lower-triangular solves (SciPy)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from torsion.heat.spread_blend import SWEEPS, _geometry


def reference_upwind_direction(solver, s: int, d: np.ndarray, lam: np.ndarray, near_dir: np.ndarray, back: np.ndarray,
                     sweeps: int = SWEEPS) -> np.ndarray:
    """(nV,) complex unit: the initial direction at s (source tangent coordinates) of the
    geodesic to each vertex, carried outward along the characteristics of the distance ``d``
    from the directions ``near_dir`` trusted with weight ``lam`` (step 5 of the module
    docstring, (U1)); ``back`` the back-characteristic per vertex (its tangent coordinates).
    Vectorised over corners and edges; the sweeps are sparse unit-lower-triangular solves in
    the order of d (one real two-column solve each)."""
    m = solver.mesh
    n = m.nV
    F = m.F
    geo = _geometry(solver)
    mg = back[F] * geo["to_face"]                                      # back-characteristic per corner, face frame
    a, b, det = geo["a"], geo["b"], geo["det"]
    with np.errstate(invalid="ignore", divide="ignore"):
        al = ((mg.real * b.imag - mg.imag * b.real) / det).ravel()
        be = ((a.real * mg.imag - a.imag * mg.real) / det).ravel()
    x, jv, kv = geo["x"], geo["j"], geo["k"]
    # a characteristic along an edge (every vertex of a symmetric grid) has α or β = 0 up to
    # round-off: accept −1e-9 (α + β) and clip, so that both corners of the edge take it
    # (the choice between them is then continuous: both put the weight on the edge's far end)
    slack = 1e-9 * np.abs(al + be)
    ok = (al >= -slack) & (be >= -slack) & (al + be > 0) & np.isfinite(al + be) & (jv != s) & (kv != s)
    al, be = np.maximum(al, 0.0), np.maximum(be, 0.0)
    dj, dk = d[jv], d[kv]
    dq, grid = _quantized(d)
    with np.errstate(invalid="ignore"):
        pj, pk = np.where(ok, al * dj, 0.0), np.where(ok, be * dk, 0.0)
        tot = np.where(ok, pj + pk, 1.0)
        wj, wk = pj / tot, pk / tot
        # one corner per vertex: the valid one whose crossing point lies lowest (first of ties)
        dcross = np.where(ok, (al * dj + be * dk) / np.where(ok, al + be, 1.0), np.inf)
    dcross, _ = _quantized(np.where(np.isnan(dcross), np.inf, dcross), grid)
    order, starts, hc = geo["order"], geo["starts"], geo["count"] > 0
    dsort = dcross[order]
    low = np.full(n, np.inf)
    low[hc] = np.minimum.reduceat(dsort, starts[hc])
    hit = np.flatnonzero((dsort == low[x[order]]) & np.isfinite(dsort))
    first = hit[np.r_[True, x[order[hit[1:]]] != x[order[hit[:-1]]]]] if hit.size else hit
    pick = order[first]
    has = np.zeros(n, bool)
    has[x[pick]] = True
    # first ring: the direction of the edge at s
    th_ij, th_ji = solver._vertex_edge_angles()
    i0, j0 = m.E[:, 0], m.E[:, 1]
    ring = np.zeros(n, bool)
    ring_dir = np.zeros(n, complex)
    at_i, at_j = i0 == s, j0 == s
    ring[j0[at_i]], ring_dir[j0[at_i]] = True, np.exp(1j * th_ij[at_i])
    ring[i0[at_j]], ring_dir[i0[at_j]] = True, np.exp(1j * th_ji[at_j])
    # fallback: lower neighbours
    need = ~has & ~ring
    need[s] = False
    ell = m.edge_lengths
    fr, fc, fv = [], [], []
    for u, v in ((i0, j0), (j0, i0)):
        with np.errstate(invalid="ignore"):
            sel = need[u] & (dq[v] < dq[u]) & (v != s)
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
    return _sweep(n, dq, R, C, W, lam_eff, rhs, near_dir, sweeps)


def _quantized(d: np.ndarray, scale: float | None = None):
    """(q, scale): d on a grid of 2⁻³³ max|d| (≈ 1e-10 relative; NaN → +inf), the key of every
    *decision* of the upwind step (the order of the sweeps, which neighbours are lower, which
    corner's crossing is lowest).  Exact and near ties (a symmetric mesh has hundreds) are then
    ties in every run, broken by the vertex or corner index, so that round-off in d — a query
    alone or in a batch, lengths or positions — does not flip a decision (unless a value falls
    within round-off of a grid point).  The weights use d itself."""
    if scale is None:
        fin = np.isfinite(d)
        top = float(np.abs(d[fin]).max()) if fin.any() else 1.0
        scale = 2.0 ** 33 / (top if top > 0 else 1.0)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(d), np.round(np.asarray(d) * scale), np.inf), scale


def _sweep(n: int, d, R, C, W, lam_eff, rhs, start, sweeps: int) -> np.ndarray:
    """E = λ near + (1 − λ) c ⊙ (A E) with A[R, C] = W (U1): ``sweeps`` times, the part of A
    below the diagonal in the order of d solved exactly (a unit-lower-triangular solve, real,
    two columns), the rest and c = 1/|A Ê| from the previous sweep."""
    perm = np.argsort(d, kind="stable")
    pos = np.empty(n, np.int64)
    pos[perm] = np.arange(n)
    lower = pos[C] < pos[R]
    A = sp.csr_matrix((W, (R, C)), shape=(n, n))
    # the lower part in sorted coordinates with an explicit unit diagonal, assembled once; each
    # sweep rescales its rows (duplicates summed: the scale is per row)
    rl, cl = pos[R[lower]], pos[C[lower]]
    Lp = sp.csr_matrix((np.concatenate([np.zeros(n), W[lower]]),
                        (np.concatenate([np.arange(n), rl]), np.concatenate([np.arange(n), cl]))), shape=(n, n))
    Lp.sum_duplicates()
    base = Lp.data.copy()
    lrow = np.repeat(np.arange(n), np.diff(Lp.indptr))
    diag = lrow == Lp.indices
    Ru, Cu, Wu = R[~lower], C[~lower], W[~lower]
    one_minus = 1.0 - lam_eff
    E = np.where(np.isfinite(start), start, 1.0).astype(complex)
    for _ in range(max(1, sweeps)):
        with np.errstate(invalid="ignore", divide="ignore"):
            Eh = E / np.abs(E)
            c = 1.0 / np.abs(A @ Eh)
        c = np.where(np.isfinite(c), c, 1.0)
        f = one_minus * c                                   # per row
        Lp.data = np.where(diag, 1.0, -base * f[perm][lrow])
        up = f[Ru] * Wu * E[Cu]
        b_ = rhs + (np.bincount(Ru, weights=up.real, minlength=n) + 1j * np.bincount(Ru, weights=up.imag, minlength=n))
        bp = np.stack([b_.real[perm], b_.imag[perm]], axis=1)
        y = spl.spsolve_triangular(Lp, bp, lower=True, unit_diagonal=True, overwrite_b=True)
        E = np.empty(n, complex)
        E.real[perm], E.imag[perm] = y[:, 0], y[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        return E / np.abs(E)


def reference_blend_rows(solver, src, w, pos, H, q, h, reach, sigmas):
    """Steps (S2)–(S4) of the default log map in NumPy — the code the compiled
    :func:`torsion.heat.upwind.spread_blend_tail` replaced — from the same solves' (nV, k)
    columns: (distance (nV, k), λ (nV, k), ς (nV, k), d₂ (nV, k), and the upwind step's (k, nV)
    rows d, λ_a, near, back)."""
    from torsion.heat.operators import _product
    from torsion.heat.spread_blend import characteristic_gradient
    sigma0, sigma_angle, sigma_back = sigmas
    n, k = w.shape
    cols = np.arange(k)
    on = np.ones((n, k), bool) if reach is None else reach
    unit = solver.mean_edge
    posn = pos / unit
    with np.errstate(invalid="ignore", divide="ignore"):
        qw = q / w
        sigma2 = qw - np.abs(posn) ** 2
        d2 = unit * np.sqrt(np.maximum(qw, 0.0))
        rel = np.sqrt(np.abs(sigma2)) / np.sqrt(np.maximum(qw, 0.0))
        rel[src, cols] = 0.0
        lam = np.exp(-(rel / sigma0) ** 2)
        lam = np.where(np.isfinite(lam), lam, 0.0)
        lam_a = np.exp(-(rel / sigma_angle) ** 2)
        lam_a = np.where(np.isfinite(lam_a), lam_a, 0.0)
        lam_b = np.exp(-(rel / sigma_back) ** 2)
        dist = lam * d2 + (1.0 - lam) * h
        za = _product(pos, H, conj=True)
    dist[src, cols] = 0.0
    za[src, cols] = 0.0
    ang = np.angle(za)
    near = np.exp(1j * np.where(np.isfinite(ang), ang, 0.0))
    row = lambda a: np.ascontiguousarray(a.T)                              # noqa: E731
    onr = row(on)
    d2r = np.where(onr, row(d2), np.nan)
    d2r[cols, src] = 0.0
    g = characteristic_gradient(solver, d2r, np.where(onr, row(h), np.nan), row(lam))
    back = _back_characteristic(solver, src, g, row(lam_b), row(pos))
    return dist, lam, rel, d2, (np.where(onr, row(dist), np.nan), row(lam_a), row(near), back)


def _back_characteristic(solver, s, g, lam_b, position) -> np.ndarray:
    """(k, nV) unit vectors at each vertex (its tangent coordinates) pointing back along the
    geodesic to s: −normalise(λ_b m̂ + (1 − λ_b) ĝ) (S4), ĝ = g/|g| with g from
    :func:`characteristic_gradient`; 1 where undefined.  One source s[r] per row r."""
    with np.errstate(invalid="ignore", divide="ignore"):
        b = -(lam_b * position / np.abs(position) + (1.0 - lam_b) * g / np.abs(g))
        b = b / np.abs(b)
    b[np.arange(len(s)), s] = 1.0
    return np.where(np.isfinite(b), b, 1.0)
