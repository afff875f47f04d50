"""Intrinsic Delaunay edge flips on a Δ-complex, in vectorised rounds, with signposts.

Edge e shared by the faces f = (i, j, k) (slot i→j) and g = (j, i, l) (slot j→i) is
*intrinsic Delaunay* when the angles opposite it satisfy θ_k + θ_l ≤ π, i.e. its cotan weight
w_e = cot θ_k + cot θ_l ≥ 0 (Bobenko & Springborn 2007; greedy flipping terminates, Indermitte
et al. 2001).  Here an interior edge is flipped when

    w_e < −τ (1 + |cot θ_k| + |cot θ_l|),    τ = :data:`DELAUNAY_TOL` = 1e-12,

a margin far above the round-off of the cotangents (computed from Kahan's tan(θ/2),
:mod:`torsion.intrinsic.lengths`, absolute error ~ε(1 + |cot θ|)), so that no edge flips back
and forth.  A non-Delaunay edge always has a convex quad (θ_k + θ_l > π leaves less than π at i
and at j); it is not flipped when both its halfedges lie in the same face (a self-glued face),
when the new triangles would fail the strict triangle inequality in floating point, or when the
two apexes are one vertex (k = l: the new edge would be a self-loop, which ``Mesh.from_lengths``
refuses — the edge is left, counted in ``stuck``; ``self_loops=True`` flips it).  Spiky meshes need
such loops: the intrinsic Delaunay triangulation of a tetrahedron with one far vertex has one.

Flip (the layout of the two triangles in the plane; stable form of the law of cosines at i):

    ℓ_kl² = (ℓ_ki − ℓ_il)² + 4 ℓ_ki ℓ_il sin²((θ_i^f + θ_i^g) / 2),
    f = (i, j, k), g = (j, i, l)  →  f = (l, j, k), g = (k, i, l),

kept in the same slots: slot i→j of f becomes l→j (moved from g), j→k stays, k→i becomes the new
k→l; slot j→i of g becomes k→i (moved from f), i→l stays, l→j becomes l→k.  Signposts (input
polar angles at the tail, :mod:`torsion.intrinsic.signposts`): the moved halfedges keep theirs,
and

    φ(k→l) = φ(k→i) + θ_k^{(k,i,l)},    φ(l→k) = φ(l→j) + θ_l^{(l,j,k)}    (mod Θ).

Rounds: every round checks the *dirty* edges, takes the non-Delaunay ones as candidates, ranks
them (most negative w_e / (1 + |cot θ_k| + |cot θ_l|) first), and flips the set of candidates
that rank first among the candidates of *both* their faces — so no two flips of a round share a
face, and the whole set is updated with array operations.  The next round checks the edges of
the faces it touched and the candidates that lost.  No Python loop over edges.
"""

from __future__ import annotations

import numpy as np

from .halfedges import HalfedgeArrays, prev_slot, slot_tables
from .lengths import corner_tan_half, corner_tan_half3, cot_from_tan_half

__all__ = ["DELAUNAY_TOL", "FlipState", "flip_to_delaunay", "cotan_weights"]

#: relative tolerance of the Delaunay test (module docstring)
DELAUNAY_TOL = 1e-12


class FlipState:
    """Mutable arrays of an intrinsic triangulation while it is flipped.

    ``tri`` (:class:`HalfedgeArrays`), per slot: ``theta`` (corner angle at the slot's tail),
    ``cot`` (its cotangent), ``phi`` (signpost), and per vertex ``Theta`` (angle sum, the same
    in every triangulation of the surface) and ``interior``."""

    def __init__(self, tri: HalfedgeArrays, phi: np.ndarray, Theta: np.ndarray, interior: np.ndarray,
                 tan_half: np.ndarray | None = None, theta: np.ndarray | None = None, self_loops: bool = False):
        self.tri = tri
        self.self_loops = self_loops
        t = (corner_tan_half(tri.he_lengths()) if tan_half is None else tan_half).ravel()
        self.theta = 2.0 * np.arctan(t) if theta is None else np.array(theta, float).ravel()
        with np.errstate(divide="ignore", invalid="ignore"):
            self.cot = cot_from_tan_half(t)
        self.phi = np.array(phi, float)
        self.Theta = Theta
        self.interior = interior
        self.nxt, self.prv = slot_tables(tri.nF)
        self.flipped = np.zeros(tri.nE, bool)     #: edges flipped at least once
        self.stuck = np.zeros(tri.nE, bool)       #: non-Delaunay edges whose flip failed the triangle test
        self.blocked = np.zeros(tri.nE, bool)     #: non-Delaunay edges in a self-glued face
        self.n_flips = 0
        self.rounds = 0
        self.n_loops_refused = 0                  #: flips not done because they would make a self-loop

    def grown(self, tri: HalfedgeArrays, phi, theta, Theta, interior, faces) -> "FlipState":
        """The state of ``tri``, the triangulation after boundary splits (:mod:`~torsion.intrinsic.refine`)
        grew and changed the arrays of this one in ``faces`` only (the split faces and the new
        ones): the cotangents are recomputed there, the flags and counts carried over (counts
        restart at 0).  Then ``flip_to_delaunay(edges=...)`` checks the edges of those faces."""
        new = FlipState.__new__(FlipState)
        new.tri, new.self_loops = tri, self.self_loops
        new.theta, new.phi, new.Theta, new.interior = theta, phi, Theta, interior
        n3, nE = 3 * tri.nF, tri.nE
        new.cot = np.concatenate([self.cot, np.zeros(n3 - len(self.cot))])
        faces = np.asarray(faces, np.int64)
        sl = (3 * faces[:, None] + np.arange(3)).ravel()
        with np.errstate(divide="ignore", invalid="ignore"):
            new.cot[sl] = cot_from_tan_half(corner_tan_half(tri.lengths[tri.he_edge[sl]].reshape(-1, 3)).ravel())
        nf0 = len(self.nxt) // 3
        nx, pv = slot_tables(tri.nF - nf0)
        new.nxt = np.concatenate([self.nxt, nx + 3 * nf0])
        new.prv = np.concatenate([self.prv, pv + 3 * nf0])
        grow = lambda a: np.concatenate([a, np.zeros(nE - len(a), bool)])
        new.flipped, new.stuck, new.blocked = grow(self.flipped), grow(self.stuck), grow(self.blocked)
        new.n_flips = new.rounds = new.n_loops_refused = 0
        return new

    # ------------------------------------------------------------------ the test
    def weights(self, edges: np.ndarray | None):
        """(w_e, scale = 1 + |cot θ_k| + |cot θ_l|, flippable, slot a, slot b) for ``edges``
        (None: all); boundary edges and self-glued faces are not flippable (w = +inf)."""
        if edges is None:
            ea, eb = self.tri.ea, self.tri.eb
        else:
            ea, eb = self.tri.ea[edges], self.tri.eb[edges]
        inner = eb >= 0
        ebs = np.where(inner, eb, ea)
        c0 = self.cot[self.prv[ea]]
        c1 = self.cot[self.prv[ebs]]
        w = np.where(inner, c0 + c1, np.inf)
        scale = 1.0 + np.abs(c0) + np.abs(c1)
        ok = inner & (ea // 3 != ebs // 3)
        return w, scale, ok, ea, ebs

    # ------------------------------------------------------------------ one round
    def _choose(self, cand, rel, ea, eb):
        """The candidates that rank first (most negative ``rel``) in both their faces."""
        he = self.tri.he_edge
        m = len(cand)
        rank = np.empty(m, np.int64)
        rank[np.argsort(rel, kind="stable")] = np.arange(m)
        prio = self._prio
        prio[cand] = rank
        fa = 3 * (ea // 3)
        fb = 3 * (eb // 3)
        best_a = np.minimum(np.minimum(prio[he[fa]], prio[he[fa + 1]]), prio[he[fa + 2]])
        best_b = np.minimum(np.minimum(prio[he[fb]], prio[he[fb + 1]]), prio[he[fb + 2]])
        prio[cand] = _NEVER
        win = (best_a == rank) & (best_b == rank)
        return cand[win], ea[win], eb[win]

    def _flip(self, S, a0, b0):
        """Flip the edges S (no two sharing a face; a0, b0 their slots); returns (the edges
        flipped, the edges of the quads' sides).  Edges whose flip would leave a triangle
        failing the strict triangle inequality are marked stuck instead."""
        tri = self.tri
        Ff = tri.F.reshape(-1)
        he = tri.he_edge
        nxt, prv = self.nxt, self.prv
        a1, a2 = nxt[a0], prv[a0]                         # f: a0 = i→j, a1 = j→k, a2 = k→i
        b1, b2 = nxt[b0], prv[b0]                         # g: b0 = j→i, b1 = i→l, b2 = l→j
        e_jk, e_ki, e_il, e_lj = he[a1], he[a2], he[b1], he[b2]
        L = tri.lengths
        l_jk, l_ki, l_il, l_lj = L[e_jk], L[e_ki], L[e_il], L[e_lj]
        th = self.theta
        alpha_i = th[a0] + th[b1]
        alpha_j = th[a1] + th[b0]
        s = np.sin(0.5 * alpha_i)
        l_new = np.sqrt((l_ki - l_il) ** 2 + 4.0 * l_ki * l_il * s * s)
        # new f = (l, j, k) on slots a0, a1, a2; new g = (k, i, l) on slots b0, b1, b2
        ok = ((alpha_i < np.pi) & (alpha_j < np.pi) & (l_new > 0)
              & _strict(l_lj, l_jk, l_new) & _strict(l_ki, l_il, l_new))
        loop = Ff[a2] == Ff[b2]                           # k = l: the new edge would be a self-loop
        if loop.any() and not self.self_loops:
            self.n_loops_refused += int(loop.sum())
            ok &= ~loop
        if not ok.all():
            self.stuck[S[~ok]] = True
            S, a0, a1, a2, b0, b1, b2, e_jk, e_ki, e_il, e_lj, l_jk, l_ki, l_il, l_lj, l_new = (
                x[ok] for x in (S, a0, a1, a2, b0, b1, b2, e_jk, e_ki, e_il, e_lj, l_jk, l_ki, l_il, l_lj, l_new))
        k, l = Ff[a2], Ff[b2]
        tf = corner_tan_half3(l_lj, l_jk, l_new)
        tg = corner_tan_half3(l_ki, l_il, l_new)
        th_f = [2.0 * np.arctan(x) for x in tf]
        th_g = [2.0 * np.arctan(x) for x in tg]
        # signposts (read before the slots move)
        phi = self.phi
        phi_ki, phi_lj = phi[a2], phi[b2]
        phi_kl = phi_ki + th_g[0]
        phi_lk = phi_lj + th_f[0]
        it = self.interior
        phi[a0] = phi_lj
        phi[b0] = phi_ki
        phi[a2] = np.where(it[k], np.mod(phi_kl, self.Theta[k]), phi_kl)
        phi[b2] = np.where(it[l], np.mod(phi_lk, self.Theta[l]), phi_lk)
        # connectivity: two halfedges change slots, the flipped edge gets the two new ones
        Ff[a0] = l
        Ff[b0] = k
        ea, eb = tri.ea, tri.eb
        in_b = eb[e_lj] == b2
        ea[e_lj[~in_b]] = a0[~in_b]
        eb[e_lj[in_b]] = a0[in_b]
        in_b = eb[e_ki] == a2
        ea[e_ki[~in_b]] = b0[~in_b]
        eb[e_ki[in_b]] = b0[in_b]
        he[a0] = e_lj
        he[b0] = e_ki
        he[a2] = S
        he[b2] = S
        ea[S] = a2
        eb[S] = b2
        L[S] = l_new
        # corner angles of the two new faces
        with np.errstate(divide="ignore", invalid="ignore"):
            for slots, t3, th3 in (((a0, a1, a2), tf, th_f), ((b0, b1, b2), tg, th_g)):
                for c in range(3):
                    th[slots[c]] = th3[c]
                    self.cot[slots[c]] = cot_from_tan_half(t3[c])
        self.flipped[S] = True
        self.n_flips += len(S)
        return S, np.concatenate([e_jk, e_ki, e_il, e_lj])

    def flip_to_delaunay(self, max_rounds: int = 100_000, edges=None) -> bool:
        """Flip rounds until no flippable edge fails the test; True if none is left at all.
        ``edges``: the edges the first round checks (default: every edge)."""
        tri = self.tri
        nE = tri.nE
        self._prio = np.full(nE, _NEVER, np.int64)
        owner = np.empty(nE, np.int64)
        dirty = None if edges is None else np.unique(np.asarray(edges, np.int64))   # None: every edge
        while (dirty is None or len(dirty)) and self.rounds < max_rounds:
            w, scale, ok, ea, eb = self.weights(dirty)
            if dirty is None:
                dirty = np.arange(nE)
            nd = w < -DELAUNAY_TOL * scale
            self.blocked[dirty] = nd & ~ok
            bad = nd & ok
            bad &= ~self.stuck[dirty]
            cand = dirty[bad]
            if not len(cand):
                break
            self.rounds += 1
            S, a0, b0 = self._choose(cand, w[bad] / scale[bad], ea[bad], eb[bad])
            S, sides = self._flip(S, a0, b0)
            self.stuck[sides] = False                   # their quads changed
            x = np.concatenate([cand, sides])
            ar = np.arange(len(x))
            owner[x] = ar
            dirty = x[owner[x] == ar]
        del self._prio
        return self.is_delaunay()

    def non_delaunay_edges(self) -> np.ndarray:
        """The edges failing the test after :meth:`flip_to_delaunay`: only stuck or blocked edges
        can (every other edge was checked after its quad last changed)."""
        e = np.flatnonzero(self.stuck | self.blocked)
        w, scale, _, _, _ = self.weights(e)
        return e[w < -DELAUNAY_TOL * scale]

    def is_delaunay(self) -> bool:
        return len(self.non_delaunay_edges()) == 0


_NEVER = np.iinfo(np.int64).max


def _strict(L0, L1, L2) -> np.ndarray:
    return ((L0 + L1) > L2) & ((L1 + L2) > L0) & ((L2 + L0) > L1)


def flip_to_delaunay(tri: HalfedgeArrays, phi, Theta, interior) -> FlipState:
    """Flip ``tri`` (in place) to an intrinsic Delaunay triangulation; returns the state."""
    st = FlipState(tri, phi, Theta, interior)
    st.flip_to_delaunay()
    return st


def cotan_weights(tri: HalfedgeArrays) -> np.ndarray:
    """(nE,) cot θ_k + cot θ_l of every edge (one term on the boundary) from the lengths."""
    with np.errstate(divide="ignore", invalid="ignore"):
        cot = cot_from_tan_half(corner_tan_half(tri.he_lengths()).ravel())
    inner = tri.eb >= 0
    w = cot[prev_slot(tri.ea)]
    w[inner] += cot[prev_slot(tri.eb[inner])]
    return w
