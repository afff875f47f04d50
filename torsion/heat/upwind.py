"""The upwind transport of the polar angle (step 5 of :mod:`.spread_blend`, (U1)), compiled.

Per source s, with the distance d, the trust λ_a of the affine direction, the affine directions
``near`` and the back-characteristics b (one per vertex, its tangent coordinates):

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
per sweep, 7–8× the rest of a batched default log map (camelhead, 64 sources); here one pass.
numba (``@njit(cache=True)``): compiled on first use and cached on disk (docs/heat.md, "Speed
of the default log map"); each source is solved on its own (no state shared between rows), so a
row's bits do not depend on the other sources of a batch.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["upwind_rows", "quantized"]

_JIT = dict(cache=True, nogil=True, error_model="numpy")     # IEEE division (0/0 → NaN) as in NumPy


@numba.njit(**_JIT)
def _quantized(value, scale):
    return np.rint(value * scale) if np.isfinite(value) else np.inf


def quantized(d: np.ndarray):
    """(dq, scale, perm) of (k, nV) rows d: d on a grid of 2⁻³³ max|d| per row (NaN → +inf; the
    key of every decision), the grid's scale 2³³/max|d| (1 if no |d| > 0) and the order of each
    row by dq, ties by vertex index — one sort of unique integer keys dq·nV + v."""
    d = np.asarray(d, float)
    fin = np.isfinite(d)
    top = np.abs(np.where(fin, d, 0.0)).max(axis=1, keepdims=True)
    scale = 2.0 ** 33 / np.where(top > 0, top, 1.0)
    with np.errstate(invalid="ignore"):
        dq = np.where(fin, np.rint(d * scale), np.inf)
    n = d.shape[1]
    if n < 2 ** 28:                                      # dq·n + v < 2⁶³: unique keys, any sort is stable
        keys = np.where(fin, dq, 2.0 ** 34).astype(np.int64) * n + np.arange(n)
        perm = np.argsort(keys, axis=1)
    else:
        perm = np.argsort(dq, axis=1, kind="stable")
    return dq, scale[:, 0], perm


@numba.njit(**_JIT)
def _upwind_one(s, d, dq, scale, perm, lam, near, back, sweeps, to_face, a_det, b_det, x, jv, kv, order, starts,
                count, i0, j0, th_ij, th_ji, ell, out):
    n = d.size
    nc = x.size
    # 1. per corner: valid?, weights, quantised crossing
    wj = np.zeros(nc)
    wk = np.zeros(nc)
    cross = np.full(nc, np.inf)
    for ci in range(nc):
        f, c = divmod(ci, 3)
        mg = back[x[ci]] * to_face[f, c]
        al = mg.real * b_det[f, c].imag - mg.imag * b_det[f, c].real        # b = α e_xj + β e_xk
        be = a_det[f, c].real * mg.imag - a_det[f, c].imag * mg.real
        slack = 1e-9 * abs(al + be)
        if not (al >= -slack and be >= -slack and al + be > 0 and np.isfinite(al + be) and jv[ci] != s and kv[ci] != s):
            continue
        al, be = max(al, 0.0), max(be, 0.0)
        dj, dk = d[jv[ci]], d[kv[ci]]
        pj, pk = al * dj, be * dk
        wj[ci], wk[ci] = pj / (pj + pk), pk / (pj + pk)
        dc = (al * dj + be * dk) / (al + be)
        cross[ci] = np.inf if np.isnan(dc) else _quantized(dc, scale)
    pick = np.full(n, -1)
    for v in range(n):                                   # corners of v in increasing index
        best = np.inf
        for t in range(starts[v], starts[v] + count[v]):
            ci = order[t]
            if cross[ci] < best:
                best, pick[v] = cross[ci], ci
    # 2. the first ring of s
    ring = np.zeros(n, np.bool_)
    ring_dir = np.zeros(n, np.complex128)
    for e in range(i0.size):
        if i0[e] == s:
            ring[j0[e]], ring_dir[j0[e]] = True, np.exp(1j * th_ij[e])
    for e in range(i0.size):
        if j0[e] == s:
            ring[i0[e]], ring_dir[i0[e]] = True, np.exp(1j * th_ji[e])
    # 3. the fallback: lower neighbours, weights normalised per vertex
    nfb = 0
    fr = np.empty(2 * i0.size, np.int64)
    fc = np.empty(2 * i0.size, np.int64)
    fv = np.empty(2 * i0.size)
    tot_fb = np.zeros(n)
    for rev in range(2):
        for e in range(i0.size):
            u, w = (j0[e], i0[e]) if rev else (i0[e], j0[e])
            if pick[u] < 0 and not ring[u] and u != s and dq[w] < dq[u] and w != s:
                fr[nfb], fc[nfb], fv[nfb] = u, w, d[w] * (d[u] - d[w]) / ell[e]
                tot_fb[u] += fv[nfb]
                nfb += 1
    # A[R, C] = W as per-row lists (CSR), rows of the first ring and of s left out, zeros dropped
    cnt = np.zeros(n + 1, np.int64)
    for v in range(n):
        if pick[v] >= 0 and not ring[v] and v != s:
            cnt[v + 1] += int(wj[pick[v]] != 0) + int(wk[pick[v]] != 0)
    for t in range(nfb):
        if tot_fb[fr[t]] > 0:
            fv[t] /= tot_fb[fr[t]]
        if not ring[fr[t]] and fv[t] != 0:
            cnt[fr[t] + 1] += 1
    for v in range(n):
        cnt[v + 1] += cnt[v]
    col = np.empty(cnt[n], np.int64)
    wt = np.empty(cnt[n])
    fill = cnt[:n].copy()
    for v in range(n):
        if pick[v] >= 0 and not ring[v] and v != s:
            ci = pick[v]
            if wj[ci] != 0:
                col[fill[v]], wt[fill[v]] = jv[ci], wj[ci]
                fill[v] += 1
            if wk[ci] != 0:
                col[fill[v]], wt[fill[v]] = kv[ci], wk[ci]
                fill[v] += 1
    for t in range(nfb):
        if not ring[fr[t]] and fv[t] != 0:
            col[fill[fr[t]]], wt[fill[fr[t]]] = fc[t], fv[t]
            fill[fr[t]] += 1
    lam_eff = lam.copy()
    rhs = np.empty(n, np.complex128)
    for v in range(n):
        if not (pick[v] >= 0 or tot_fb[v] > 0) or ring[v] or v == s:
            lam_eff[v] = 1.0
        rhs[v] = ring_dir[v] if ring[v] else lam_eff[v] * near[v]
    rhs[s] = 1.0
    # 4. the sweeps, in the order of d (``perm``: ties by vertex index); E as real and imaginary
    # parts (the products with the real weights are two multiplications, not a complex one)
    er, ei = np.empty(n), np.empty(n)
    for v in range(n):
        fin = np.isfinite(near[v].real) and np.isfinite(near[v].imag)
        er[v], ei[v] = (near[v].real, near[v].imag) if fin else (1.0, 0.0)
    f = np.empty(n)
    ur, ui = np.empty(n), np.empty(n)
    for _ in range(max(1, sweeps)):
        for v in range(n):                               # Ê = E/|E| (0 or NaN: NaN)
            inv = 1.0 / np.sqrt(er[v] * er[v] + ei[v] * ei[v])
            ur[v], ui[v] = er[v] * inv, ei[v] * inv
        for v in range(n):                               # c = 1/|A Ê| (1 where not finite)
            ar = ai = 0.0
            for t in range(cnt[v], cnt[v + 1]):
                ar += wt[t] * ur[col[t]]
                ai += wt[t] * ui[col[t]]
            cv = 1.0 / np.sqrt(ar * ar + ai * ai)
            f[v] = (1.0 - lam_eff[v]) * (cv if np.isfinite(cv) else 1.0)
        for r in range(n):                               # Gauss–Seidel in the order of d
            v = perm[r]
            ar = ai = 0.0
            for t in range(cnt[v], cnt[v + 1]):
                ar += wt[t] * er[col[t]]
                ai += wt[t] * ei[col[t]]
            er[v], ei[v] = rhs[v].real + f[v] * ar, rhs[v].imag + f[v] * ai
    for v in range(n):
        inv = 1.0 / np.sqrt(er[v] * er[v] + ei[v] * ei[v])
        out[v] = complex(er[v] * inv, ei[v] * inv)


@numba.njit(**_JIT)
def _upwind_rows(src, d, dq, scale, perm, lam, near, back, sweeps, to_face, a_det, b_det, x, jv, kv, order, starts,
                 count, i0, j0, th_ij, th_ji, ell, out):
    for r in range(src.size):
        _upwind_one(src[r], d[r], dq[r], scale[r], perm[r], lam[r], near[r], back[r], sweeps, to_face, a_det, b_det,
                    x, jv, kv, order, starts, count, i0, j0, th_ij, th_ji, ell, out[r])


def upwind_rows(geo: dict, edges, th_ij, th_ji, ell, src, d, lam, near, back, sweeps: int) -> np.ndarray:
    """(k, nV) complex unit: the upwind directions (module docstring) for the sources ``src``
    (k,) and (k, nV) rows ``d``, ``lam`` (λ_a), ``near`` and ``back``; ``geo`` the per-corner
    arrays of the solver (``to_face``, the corner edges over their determinant ``a_det``,
    ``b_det``, the corner vertices ``x``, ``j``, ``k``, the corners grouped by vertex ``order``,
    ``starts``, ``count``), ``edges`` (nE, 2) with the angles
    θ_ij, θ_ji of each edge at its ends and its length."""
    k, n = d.shape
    out = np.empty((k, n), np.complex128)
    if k == 0 or n == 0:
        return out
    f64, c128 = (lambda z: np.ascontiguousarray(z, np.float64)), (lambda z: np.ascontiguousarray(z, np.complex128))
    i64 = lambda z: np.ascontiguousarray(z, np.int64)                                     # noqa: E731
    dq, scale, perm = quantized(d)
    _upwind_rows(i64(src), f64(d), dq, scale, i64(perm), f64(lam), c128(near), c128(back), int(sweeps), c128(geo["to_face"]),
                 c128(geo["a_det"]), c128(geo["b_det"]), i64(geo["x"]), i64(geo["j"]), i64(geo["k"]),
                 i64(geo["order"]), i64(geo["starts"]), i64(geo["count"]), i64(edges[:, 0]), i64(edges[:, 1]),
                 f64(th_ij), f64(th_ji), f64(ell), out)
    return out
