"""The integer-grid map: greedy rounding of the singular vertices' positions and the seam
translations (Bommes, Zimmer & Kobbelt 2009, "Mixed-integer quadrangulation", Sec. 5).

After the elimination of :mod:`torsion.param.seamless` the map is a quadratic in the few integer
candidates z (arc translations, singular positions),

    E(z) = zᵀ S z − 2 rᵀ z + const,   subject to the node equations C z = 0   (C integer),

and an integer-grid map is a minimiser over the integer points of that subspace: every
transition R^k · + t with t ∈ ℤ², every singular vertex at an integer point.

Lattice of admissible integer points
------------------------------------
{z ∈ ℤᵐ : C z = 0} = B ℤʳ with B an integer basis of the kernel lattice (:func:`integer_kernel`:
unimodular column operations, Euclid's algorithm on each row, the columns left over).  The
unimodular transformation keeps integrality both ways: z is integer iff w is, so rounding w
rounds z.  The continuous (seamless) map is the minimiser over real w: Q w = b with Q = BᵀSB,
b = Bᵀr.

Greedy rounding
---------------
Repeatedly fix the free variable closest to an integer to that integer and re-solve the others
(Bommes et al.: the smallest rounding distance first).  With Q⁻¹ known on the free variables F,
fixing w_i = c gives the new minimiser and inverse by a rank-one update in O(r²),

    w ← w + (c − w_i) Q⁻¹e_i / (Q⁻¹)_ii,    Q⁻¹ ← Q⁻¹ − Q⁻¹e_i e_iᵀQ⁻¹ / (Q⁻¹)_ii,

so r roundings cost O(r³) on the small dense system and no refactorisation of the sparse one.
The inverse is recomputed from Q every 64 steps to keep round-off from accumulating.
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError
from .grid import jacobians
from .stats import distortion

__all__ = ["integer_kernel", "greedy_rounding", "integer_grid_map"]

REFRESH = 64
#: greedy passes: after the first, the variables next to flipped triangles are rounded first
PASSES = 4
_LIMIT = 2 ** 40


def integer_kernel(C: np.ndarray) -> np.ndarray:
    """(m, r) integer basis B of the lattice {z ∈ ℤᵐ : C z = 0} for an integer matrix C (p, m)."""
    A = np.array(C, dtype=np.int64, copy=True)
    p, m = A.shape
    U = np.eye(m, dtype=np.int64)
    col = 0
    for i in range(p):
        while col < m:
            row = A[i, col:]
            nz = np.flatnonzero(row)
            if nz.size == 0:
                break
            j = col + nz[np.argmin(np.abs(row[nz]))]
            if j != col:
                A[:, [col, j]] = A[:, [j, col]]
                U[:, [col, j]] = U[:, [j, col]]
            piv = A[i, col]
            rest = A[i, col + 1:]
            if not rest.any():
                col += 1
                break
            q = np.floor_divide(rest, piv)                # remainders in [0, |piv|)
            A[:, col + 1:] -= np.outer(A[:, col], q)
            U[:, col + 1:] -= np.outer(U[:, col], q)
            if max(int(np.abs(A).max(initial=0)), int(np.abs(U).max(initial=0))) > _LIMIT:
                raise SolverError("integer-grid map: the seam equations have coefficients too large for the "
                                  "integer lattice reduction", kind="lattice")
        if col >= m:
            break
    B = U[:, col:]
    if p and B.size and np.any(C.astype(np.int64) @ B):
        raise SolverError("internal: integer kernel basis does not solve the seam equations", kind="lattice")
    return B


def greedy_rounding(Q: np.ndarray, b: np.ndarray, first=None, progress=None) -> np.ndarray:
    """Integer w minimising wᵀQw − 2bᵀw greedily (module docstring); ``first``: variables rounded
    before all others (in the same closest-first order among themselves); ``progress``: a
    callable told after every rounding (for tqdm)."""
    r = Q.shape[0]
    if r == 0:
        return np.zeros(0)
    Qi = np.linalg.pinv(Q, hermitian=True)
    w = Qi @ b
    free = np.ones(r, bool)
    fixed_val = np.zeros(r)
    early = np.zeros(r, bool)
    if first is not None:
        early[np.asarray(first, np.int64)] = True

    def refresh():
        F = np.flatnonzero(free)
        fx = np.flatnonzero(~free)
        Qn = np.zeros((r, r))
        Qn[np.ix_(F, F)] = np.linalg.pinv(Q[np.ix_(F, F)], hermitian=True)
        wn = fixed_val.copy()
        wn[F] = Qn[np.ix_(F, F)] @ (b[F] - Q[np.ix_(F, fx)] @ fixed_val[fx])
        return Qn, wn

    for step in range(r):
        if step and step % REFRESH == 0:
            Qi, w = refresh()
        F = np.flatnonzero(free)
        if (early & free).any():
            F = np.flatnonzero(free & early)
        d = np.abs(w[F] - np.round(w[F]))
        i = int(F[np.argmin(d)])
        c = float(np.round(w[i]))
        piv = Qi[i, i]
        if not piv > 1e-14 * max(float(np.abs(np.diag(Qi)).max()), 1e-300):
            Qi, w = refresh()                      # round-off of the updates, or a direction E does not see
            c = float(np.round(w[i]))
            piv = Qi[i, i]
        col = Qi[:, i].copy()
        if not piv > 0:                            # w_i does not couple: fix it, leave the others
            w[i] = c
            free[i] = False
            fixed_val[i] = c
            continue
        w = w + (c - w[i]) * col / piv
        Qi -= np.outer(col, col) / piv
        w[i] = c
        free[i] = False
        fixed_val[i] = c
        if progress is not None:
            progress()
    return np.round(w)


def _natural(B: np.ndarray) -> np.ndarray:
    """For every column of the kernel basis B, the row (variable of z) it alone sets to 1."""
    rows = np.flatnonzero((np.count_nonzero(B, axis=1) == 1) & (np.abs(B).sum(axis=1) == 1))
    out = np.full(B.shape[1], -1, np.int64)
    if rows.size and B.shape[1]:
        out[np.argmax(B[rows] != 0, axis=1)] = rows
    return out


def integer_grid_map(sysm, g: np.ndarray):
    """The integer-grid map of the seamless system ``sysm`` for the targets ``g`` (4 nF,): greedy
    rounding of the lattice coordinates w (z = B w) on Q = BᵀSB (:attr:`SeamlessSystem.S`); then, while triangles are flipped, up to
    :data:`PASSES` − 1 more passes that round first the variables of the cones and seam arcs
    next to the flipped triangles (before the others push them; the pass with the fewest flips
    is kept); then local stiffening with the integers fixed
    (:meth:`~torsion.param.seamless.SeamlessSystem.stiffen`).  Returns (uv, info)."""
    mesh, cut, B = sysm.mesh, sysm.cut, sysm.B
    Q = sysm.S
    y0, r = sysm.reduced_rhs(g)
    b = r[:, 0]
    nat = _natural(B)
    first = set()
    best = None
    passes = 0
    for passes in range(1, PASSES + 1):
        w = greedy_rounding(Q, b, first=sorted(first))
        z = B @ w
        uv = sysm.corner_uv(sysm.solve_y(y0[:, 0], w), z)
        F = distortion(mesh, uv)["flipped"]
        if best is None or F < best[0]:
            best = (F, z, uv)
        if F == 0:
            break
        bad = np.linalg.det(jacobians(mesh, uv)) <= 0
        near = np.zeros(mesh.nV, bool)
        near[mesh.F[bad].ravel()] = True
        arcs = np.unique(cut.arc[cut.seam & near[mesh.E].any(axis=1)])
        grow = set()
        for j in np.flatnonzero(nat >= 0):
            i = nat[j]
            if (sysm.z_kind[i] == "p" and near[sysm.z_owner[i]]) or (sysm.z_kind[i] == "t" and sysm.z_owner[i] in arcs):
                grow.add(int(j))
        if grow <= first:
            break
        first |= grow
    F, z, uv = best
    uv, n_stiff = sysm.stiffen(g, uv, z)
    return uv, {"passes": passes, "stiffening": n_stiff}
