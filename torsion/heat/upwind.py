"""The per-source tail of the default log map, compiled: steps 3–5 of :mod:`.spread_blend` —
the spread and trusts, the blended distance, the back-characteristic and the upwind transport of
the polar angle (U1).

:func:`spread_blend_tail`, per source s, from the solves' columns (w, m, Ĥ, q, h):

* **(S2)–(S4), one pass over the column**: ς, λ, λ_a, λ_b, d = λ d₂ + (1 − λ) h, the affine
  direction e^{i arg(m conj Ĥ)}, then the vertex gradients of d₂ and h (one CSR product each with
  the matrix of :func:`~.spread_blend.vertex_gradient`) and the back-characteristic b.  Moduli
  are √(re² + im²) where the squares stay normal (``hypot`` otherwise: it costs ~19 ns, the
  square root ~1).
* **the upwind step** (:func:`upwind_rows`, the inputs as (k, nV) rows d, λ_a, near, b):

  1. **the upwind corner** of each vertex x: per corner (f, c) at x, b = α e_xj + β e_xk in the
     face frame (α, β ≥ 0 up to 1e-9 (α + β): the characteristic enters through edge jk, j, k ≠ s);
     of the valid corners the one whose crossing (α d_j + β d_k)/(α + β) is lowest (first of
     ties), weights (w_j, w_k) ∝ (α d_j, β d_k);
  2. **the first ring** of s: E_x = e^{iθ_sx}, the direction of the edge (intrinsic edges are
     geodesics);
  3. **the fallback** where no corner is valid: the lower neighbours j (d_j < d_x), weights
     ∝ d_j (d_x − d_j)/ℓ_xj; neither: λ_x := 1;
  4. **the sweeps**: E_x = λ_x near_x + (1 − λ_x) c_x Σ_j A_xj E_j, c_x = 1/|Σ_j A_xj Ê_j| from the
     previous sweep, Gauss–Seidel in the order of d (a neighbour lower in d already swept, a
     higher one from the previous sweep) — the unit-lower-triangular solve of (U1) — ``sweeps``
     times from E = near; then E/|E|.

Every *decision* (the order of the sweeps, which neighbours are lower, which corner's crossing
is lowest) compares d on a grid of 2⁻³³ max|d| (≈ 1e-10 relative, :func:`quantized`): exact
and near ties — a symmetric mesh has hundreds — are ties in every run, broken by the vertex or
corner index, so that round-off in d (a query alone or in a batch, lengths or positions) does
not flip a decision unless a value falls within round-off of a grid point.  The weights use d
itself.

Why compiled: the step is a loop over the corners of each vertex and a sweep in the order of d,
per source — in NumPy ~40 passes over (sources × corners) arrays and a sparse triangular solve
per sweep, 7–8× the rest of a batched default log map (camelhead, 64 sources); (S2)–(S4) were
~25 NumPy passes over (nV, k) arrays and five transposes.  numba (``@njit(cache=True)``):
compiled on first use and cached on disk (docs/heat.md, "Speed of the default log map").  The
per-mesh arrays are regrouped once (:func:`_tables`): each vertex's corners in sequence, and a
vertex → edge adjacency for the first ring and the fallback, in the order the decisions need.
Each source is solved on its own (no state shared between rows): a row's bits do not depend on
the other sources of a batch.  The order of d is one NumPy sort for all rows (its SIMD sort
is ~2.5× numba's).
"""

from __future__ import annotations

import numba
import numpy as np

from .operators import SQUARE_HI as _SQ_HI, SQUARE_LO as _SQ_LO

__all__ = ["upwind_rows", "spread_blend_tail", "quantized"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")     # IEEE division (0/0 → NaN) as in NumPy


@numba.njit(**_JIT)
def _quantized(value, scale):
    return np.rint(value * scale) if np.isfinite(value) else np.inf


def quantized(d: np.ndarray):
    """(dq, scale, perm) of (k, nV) rows d: d on a grid of 2⁻³³ max|d| per row (NaN → +inf; the
    key of every decision), the grid's scale 2³³/max|d| (1 if no |d| > 0) and the order of each
    row by dq, ties by vertex index — one sort of unique integer keys dq·nV + v, whose residues
    mod nV are the order."""
    d = np.asarray(d, float)
    fin = np.isfinite(d)
    top = np.abs(np.where(fin, d, 0.0)).max(axis=1, keepdims=True)
    scale = 2.0 ** 33 / np.where(top > 0, top, 1.0)
    with np.errstate(invalid="ignore"):
        dq = np.where(fin, np.rint(d * scale), np.inf)
    n = d.shape[1]
    if n < 2 ** 28:                                      # dq·n + v < 2⁶³: unique keys, any sort is stable
        keys = np.where(fin, dq, 2.0 ** 34).astype(np.int64) * n + np.arange(n)
        keys.sort(axis=1)                                # the keys themselves (NumPy's SIMD sort: 3-6x
        perm = keys % n                                  # its argsort), the vertex is the key mod n
    else:
        perm = np.argsort(dq, axis=1, kind="stable")
    return dq, scale[:, 0], perm


@numba.njit(**_JIT)
def _upwind_one(s, d, dq, scale, perm, lam, near, back, sweeps, g_face, g_a, g_b, g_j, g_k, starts,
                adj_start, adj_w, adj_e, adj_rev, th_ij, th_ji, ell,
                pick_j, pick_k, pick_wj, pick_wk, has_pick, ring, ring_dir, cnt, col, wt, lam_eff, rhs,
                er, ei, f, ur, ui, out):
    n = d.size
    # 1. per vertex, its corners in increasing index: the valid one with the lowest quantised crossing
    for v in range(n):
        best = np.inf
        has_pick[v] = False
        br, bi = back[v].real, back[v].imag
        for t in range(starts[v], starts[v + 1]):
            fr, fi = g_face[t].real, g_face[t].imag
            mr, mi = br * fr - bi * fi, br * fi + bi * fr            # b in the face frame
            al = mr * g_b[t].imag - mi * g_b[t].real                 # b = α e_xj + β e_xk
            be = g_a[t].real * mi - g_a[t].imag * mr
            sm = al + be
            slack = 1e-9 * abs(sm)
            jj, kk = g_j[t], g_k[t]
            # one branch, not a chain of them (2× faster): valid iff α, β ≥ −slack, 0 < α + β < ∞
            if not ((al >= -slack) & (be >= -slack) & (sm > 0) & (sm < np.inf) & (jj != s) & (kk != s)):
                continue
            al, be = max(al, 0.0), max(be, 0.0)
            dj, dk = d[jj], d[kk]
            dc = (al * dj + be * dk) / (al + be)
            cr = np.inf if np.isnan(dc) else _quantized(dc, scale)
            if cr < best:
                pj, pk = al * dj, be * dk
                best = cr
                has_pick[v] = True
                pick_j[v], pick_k[v] = jj, kk
                pick_wj[v], pick_wk[v] = pj / (pj + pk), pk / (pj + pk)
    # 2. the first ring of s (edges s→x, then x→s, each in increasing edge index: the last one wins)
    for t in range(adj_start[s], adj_start[s + 1]):
        e = adj_e[t]
        ring[adj_w[t]] = True
        ring_dir[adj_w[t]] = np.exp(1j * (th_ji[e] if adj_rev[t] else th_ij[e]))
    # 3. rows of A (CSR): the picked corner's two weights, or the fallback's lower neighbours
    cnt[0] = 0
    m = 0
    for v in range(n):
        lam_eff[v] = lam[v]
        if ring[v] or v == s:
            lam_eff[v] = 1.0
        elif has_pick[v]:
            if pick_wj[v] != 0:
                col[m], wt[m] = pick_j[v], pick_wj[v]
                m += 1
            if pick_wk[v] != 0:
                col[m], wt[m] = pick_k[v], pick_wk[v]
                m += 1
        else:                                            # the fallback: lower neighbours
            m0 = m
            tot = 0.0
            for t in range(adj_start[v], adj_start[v + 1]):
                w = adj_w[t]
                if dq[w] < dq[v] and w != s:
                    x = d[w] * (d[v] - d[w]) / ell[adj_e[t]]
                    tot += x
                    col[m], wt[m] = w, x
                    m += 1
            if not tot > 0:
                lam_eff[v] = 1.0
            end, m = m, m0
            for t in range(m0, end):                     # normalised, zeros dropped, in order
                x = wt[t] / tot if tot > 0 else wt[t]
                if x != 0:
                    col[m], wt[m] = col[t], x
                    m += 1
        cnt[v + 1] = m
    for v in range(n):
        rhs[v] = ring_dir[v] if ring[v] else lam_eff[v] * near[v]
    rhs[s] = 1.0
    # 4. the sweeps, in the order of d
    for v in range(n):
        fin = np.isfinite(near[v].real) and np.isfinite(near[v].imag)
        er[v], ei[v] = (near[v].real, near[v].imag) if fin else (1.0, 0.0)
    for _ in range(max(1, sweeps)):
        for v in range(n):
            inv = 1.0 / np.sqrt(er[v] * er[v] + ei[v] * ei[v])
            ur[v], ui[v] = er[v] * inv, ei[v] * inv
        for v in range(n):
            ar = ai = 0.0
            for t in range(cnt[v], cnt[v + 1]):
                ar += wt[t] * ur[col[t]]
                ai += wt[t] * ui[col[t]]
            cv = 1.0 / np.sqrt(ar * ar + ai * ai)
            f[v] = (1.0 - lam_eff[v]) * (cv if np.isfinite(cv) else 1.0)
        for r in range(n):
            v = perm[r]
            ar = ai = 0.0
            for t in range(cnt[v], cnt[v + 1]):
                ar += wt[t] * er[col[t]]
                ai += wt[t] * ei[col[t]]
            er[v], ei[v] = rhs[v].real + f[v] * ar, rhs[v].imag + f[v] * ai
    for v in range(n):
        inv = 1.0 / np.sqrt(er[v] * er[v] + ei[v] * ei[v])
        out[v] = complex(er[v] * inv, ei[v] * inv)
    for t in range(adj_start[s], adj_start[s + 1]):      # clear the ring for the next source
        ring[adj_w[t]] = False
        ring_dir[adj_w[t]] = 0.0


@numba.njit(**_JIT)
def _upwind_rows(src, d, dq, scale, perm, lam, near, back, sweeps, g_face, g_a, g_b, g_j, g_k, starts,
                 adj_start, adj_w, adj_e, adj_rev, th_ij, th_ji, ell, out):
    n = d.shape[1]
    pick_j, pick_k = np.empty(n, np.int64), np.empty(n, np.int64)
    pick_wj, pick_wk = np.empty(n), np.empty(n)
    has_pick = np.empty(n, np.bool_)
    ring = np.zeros(n, np.bool_)
    ring_dir = np.zeros(n, np.complex128)
    cnt = np.empty(n + 1, np.int64)
    col = np.empty(2 * n + adj_w.size, np.int64)
    wt = np.empty(2 * n + adj_w.size)
    lam_eff, rhs = np.empty(n), np.empty(n, np.complex128)
    er, ei, f, ur, ui = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for r in range(src.size):
        _upwind_one(src[r], d[r], dq[r], scale[r], perm[r], lam[r], near[r], back[r], sweeps, g_face, g_a, g_b, g_j,
                    g_k, starts, adj_start, adj_w, adj_e, adj_rev, th_ij, th_ji, ell,
                    pick_j, pick_k, pick_wj, pick_wk, has_pick, ring, ring_dir, cnt, col, wt, lam_eff, rhs,
                    er, ei, f, ur, ui, out[r])


@numba.njit(**_JIT)
def _modulus(re, im):
    """|re + i im|: √(re² + im²) where the square lies in the package's range
    (:data:`torsion.heat.operators.SQUARE_LO` … ``SQUARE_HI``), else ``hypot`` (~19 ns against ~1)."""
    s2 = re * re + im * im
    return np.sqrt(s2) if _SQ_LO <= s2 <= _SQ_HI else np.hypot(re, im)


@numba.njit(**_JIT)
def _trust(rel, sigma):
    """exp(−(ς/σ)²), 0 where that is not finite (and where it underflows)."""
    x = (rel / sigma) ** 2
    if not x < 746.0:                                    # exp(−746) = 0 in double; NaN → 0 too
        return 0.0
    return np.exp(-x)


@numba.njit(**_JIT)
def _blend_rows(src, w, pos, H, q, h, on, has_on, inv_unit, unit, s0, sa, sb, g_ptr, g_idx, g_re, g_im,
                dist_out, d_rows, la_rows, near_rows, back_rows, parts, lam_o, rel_o, d2_o):
    k, n = w.shape                                       # (k, nV) rows: one source per row
    d2r, hr, lam, lb = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    pnr, pni = np.empty(n), np.empty(n)
    for r in range(k):
        s = src[r]
        # (S2)-(S3): spread, trusts, distance; the affine direction m conj Ĥ / |·|
        for v in range(n):
            wv, p, qv, hv, Hv = w[r, v], pos[r, v], q[r, v], h[r, v], H[r, v]
            qw = qv / wv
            pr, pi = p.real * inv_unit, p.imag * inv_unit  # m/h: the unit of (S1)
            pnr[v], pni[v] = pr, pi
            sq = np.sqrt(qw if (qw > 0 or qw != qw) else 0.0)      # √max(q/w, 0), NaN kept
            rel = 0.0 if v == s else np.sqrt(abs(qw - (pr * pr + pi * pi))) / sq
            lam[v] = _trust(rel, s0)
            la_rows[r, v] = _trust(rel, sa)
            x = (rel / sb) ** 2
            lb[v] = 0.0 if x >= 746.0 else np.exp(-x)         # NaN kept (back-characteristic undefined)
            d2 = unit * sq
            dist = 0.0 if v == s else lam[v] * d2 + (1.0 - lam[v]) * hv
            dist_out[r, v] = dist
            if parts:
                lam_o[r, v], rel_o[r, v], d2_o[r, v] = lam[v], rel, d2
            if v == s:
                near_rows[r, v] = 1.0
            else:
                zr, zi = pr * Hv.real + pi * Hv.imag, pi * Hv.real - pr * Hv.imag
                a = _modulus(zr, zi)
                if a > 0 and a < np.inf:
                    near_rows[r, v] = complex(zr / a, zi / a)
                else:                                    # e^{i arg z}, 1 where arg z is undefined
                    t = np.arctan2(zi, zr)
                    near_rows[r, v] = complex(np.cos(t), np.sin(t)) if np.isfinite(t) else 1.0
            inside = on[r, v] if has_on else True
            d2r[v] = 0.0 if v == s else (d2 if inside else np.nan)
            hr[v] = hv if inside else np.nan
            d_rows[r, v] = dist if inside else np.nan
        # (S4): the back-characteristic from the gradients of d₂ and h (one CSR product each)
        for v in range(n):
            gdr = gdi = ghr = ghi = 0.0
            for t in range(g_ptr[v], g_ptr[v + 1]):
                x, y = d2r[g_idx[t]], hr[g_idx[t]]
                gdr += g_re[t] * x
                gdi += g_im[t] * x
                ghr += g_re[t] * y
                ghi += g_im[t] * y
            if v == s:
                back_rows[r, v] = 1.0
                continue
            a, c = lam[v], 1.0 - lam[v]
            gr = (a * gdr if a > 0 else 0.0) + c * ghr
            gi = (a * gdi if a > 0 else 0.0) + c * ghi
            ip, ig = 1.0 / _modulus(pnr[v], pni[v]), 1.0 / _modulus(gr, gi)
            br = -(lb[v] * pnr[v] * ip + (1.0 - lb[v]) * gr * ig)
            bi = -(lb[v] * pni[v] * ip + (1.0 - lb[v]) * gi * ig)
            ib = 1.0 / _modulus(br, bi)
            br, bi = br * ib, bi * ib
            back_rows[r, v] = complex(br, bi) if (np.isfinite(br) and np.isfinite(bi)) else 1.0


def _tables(geo: dict, edges) -> tuple:
    """The per-mesh arrays of the step (cached in ``geo``): the corners' rotations and edges over
    their determinant, far vertices j and k, regrouped by vertex (``order``: each vertex's corners
    in increasing index, read in sequence), with the vertex starts; the vertex → edge adjacency
    (neighbour, edge, which end), per vertex first the edges it is the tail of, then those it
    is the head of, each in increasing edge index."""
    t = geo.get("upwind")
    if t is None:
        order = np.asarray(geo["order"], np.int64)
        starts = np.concatenate([np.asarray(geo["starts"], np.int64), [order.size]])
        by_vertex = lambda z, dt: np.ascontiguousarray(np.asarray(z).ravel()[order], dt)      # noqa: E731
        i0, j0 = np.asarray(edges[:, 0], np.int64), np.asarray(edges[:, 1], np.int64)
        nE, n = i0.size, starts.size - 1
        tail = np.concatenate([i0, j0])
        o = np.argsort(tail, kind="stable")
        adj_start = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(tail, minlength=n), out=adj_start[1:])
        t = (by_vertex(geo["to_face"], np.complex128), by_vertex(geo["a_det"], np.complex128),
             by_vertex(geo["b_det"], np.complex128), by_vertex(geo["j"], np.int64), by_vertex(geo["k"], np.int64),
             starts, adj_start, np.concatenate([j0, i0])[o], np.concatenate([np.arange(nE)] * 2)[o],
             (o >= nE))
        geo["upwind"] = t
    return t


def _gradient_parts(geo: dict) -> tuple:
    """The CSR arrays of the vertex-gradient matrix (``geo["gradient"]``) as the compiled tail reads
    them — indptr, indices, real and imaginary parts — converted once per mesh (cached in ``geo``)."""
    t = geo.get("gradient_parts")
    if t is None:
        G = geo["gradient"]
        t = geo["gradient_parts"] = (np.ascontiguousarray(G.indptr, np.int64), np.ascontiguousarray(G.indices, np.int64),
                                     np.ascontiguousarray(G.data.real, np.float64),
                                     np.ascontiguousarray(G.data.imag, np.float64))
    return t


_f64 = lambda z: np.ascontiguousarray(z, np.float64)                                      # noqa: E731
_c128 = lambda z: np.ascontiguousarray(z, np.complex128)                                  # noqa: E731
_i64 = lambda z: np.ascontiguousarray(z, np.int64)                                        # noqa: E731


def upwind_rows(geo: dict, edges, th_ij, th_ji, ell, src, d, lam, near, back, sweeps: int) -> np.ndarray:
    """(k, nV) complex unit: the upwind directions (module docstring, step 5) for the sources
    ``src`` (k,) and (k, nV) rows ``d``, ``lam`` (λ_a), ``near`` and ``back``; ``geo`` the
    per-corner arrays of the solver (``to_face``, the corner edges over their determinant
    ``a_det``, ``b_det``, the corner vertices ``j``, ``k``, the corners grouped by vertex
    ``order``, ``starts``), ``edges`` (nE, 2) with the angles θ_ij, θ_ji of each edge at its
    ends and its length."""
    k, n = d.shape
    out = np.empty((k, n), np.complex128)
    if k == 0 or n == 0:
        return out
    dq, scale, perm = quantized(d)
    _upwind_rows(_i64(src), _f64(d), dq, scale, _i64(perm), _f64(lam), _c128(near), _c128(back), int(sweeps),
                 *_tables(geo, edges), _f64(th_ij), _f64(th_ji), _f64(ell), out)
    return out


def spread_blend_tail(geo: dict, edges, th_ij, th_ji, ell, src, w, pos, H, q, h, reach, unit: float,
                      sigmas: tuple, sweeps: int, parts: bool = False, keep: bool = False) -> dict:
    """Steps 3–5 of :mod:`.spread_blend`, compiled, from the solves' (nV, k) columns (column c
    the source ``src[c]``): the heat w, the affine development ``pos`` (m), the untwisted
    horizontal section H (Ĥ), the second moment q (in units of ``unit``²) and the heat-method
    distance h; ``reach`` (nV, k) mask or None; ``sigmas`` = (ς₀, ς_a, ς_b).

    Per source, one pass over its column: ς, λ, λ_a, λ_b and d = λ d₂ + (1 − λ) h (S2, S3), the
    affine direction e^{i arg(m conj Ĥ)}, the vertex gradients of d₂ and h (one CSR product each
    with the matrix of :func:`~.spread_blend.vertex_gradient`) and the back-characteristic; then
    the order of d (:func:`quantized`, one NumPy sort for all rows) and the upwind step (U1).
    Nothing is shared between sources.  Returns ``E`` (unit directions) and ``distance``, (nV, k)
    Fortran-ordered (column c contiguous); with ``parts`` also ``lam``, ``spread`` and ``d2``;
    with ``keep`` the upwind step's inputs as (k, nV) rows ``rows`` = (d, λ_a, near, back)."""
    n, k = w.shape
    # every per-source array as (k, nV) rows, C-ordered for any k (one compiled specialisation):
    # the transpose of a Fortran-ordered (nV, k) column block is free
    T = lambda z, dt: np.asfortranarray(z, dt).T         # noqa: E731
    dist = np.empty((k, n))
    rows = (np.empty((k, n)), np.empty((k, n)), np.empty((k, n), np.complex128), np.empty((k, n), np.complex128))
    P = [np.empty((k, n) if parts else (0, 0)) for _ in range(3)]
    E = np.empty((k, n), np.complex128)
    if k and n:
        on = np.ones((1, 1), np.bool_) if reach is None else T(reach, np.bool_)
        _blend_rows(_i64(src), T(w, np.float64), T(pos, np.complex128), T(H, np.complex128), T(q, np.float64),
                    T(h, np.float64), on, reach is not None, 1.0 / unit, float(unit), float(sigmas[0]),
                    float(sigmas[1]), float(sigmas[2]), *_gradient_parts(geo), dist, *rows, parts, *P)
        d, la, near, back = rows
        dq, scale, perm = quantized(d)
        _upwind_rows(_i64(src), d, dq, scale, _i64(perm), la, near, back, int(sweeps), *_tables(geo, edges),
                     _f64(th_ij), _f64(th_ji), _f64(ell), E)
    out = {"E": E.T, "distance": dist.T}
    if parts:
        out.update(lam=P[0].T, spread=P[1].T, d2=P[2].T)
    if keep:
        out["rows"] = rows
    return out
