"""Boundary refinement of an intrinsic Delaunay triangulation: split the boundary edges that are
*encroached* (the angle opposite them is obtuse) at their midpoints, re-flip, repeat.

Flips never touch a boundary edge, so an obtuse angle θ opposite a boundary edge survives the
intrinsic Delaunay flips and its circumcentric dual edge area A*_ij = ½ ℓ (½ ℓ cot θ) stays
negative.  The remedy of Delaunay refinement (Chew's second algorithm; Sharp, Soliman & Crane
2019, "Navigating intrinsic triangulations", §5.1, where a circumcentre blocked by the boundary
inserts the midpoint of that edge instead; geometry-central's ``delaunayRefine``, which caps the
number of insertions) is to **split the encroached boundary edge**: a new vertex m at its midpoint (at a power of two
from its end when that end is an input vertex: concentric shells, :func:`split_fractions`),
on the input boundary edge the boundary edge is a piece of (boundary edges are never flipped, so
every boundary edge of the triangulation is a sub-segment of an input boundary edge).

Split of the boundary slot i→j of face f = (i, j, k) at the fraction s from i (s = ½):

    f = (i, j, k) → f = (i, m, k) (same slots: i→m, m→k, k→i),  new g = (m, j, k),
    ℓ_im = s ℓ,  ℓ_mj = (1 − s) ℓ,  ℓ_mk² = (ℓ_ki − s ℓ)² + 4 ℓ_ki s ℓ sin²(θ_i / 2)

(the stable law of cosines at i, as in the flips).  Signposts (:mod:`~torsion.intrinsic.signposts`):
m is a boundary vertex with angle sum Θ_m = π and reference its outgoing boundary halfedge m→j,

    φ(m→j) = 0,  φ(m→k) = θ_m^g,  φ(k→m) = φ(k→i) + θ_k^f (mod Θ_k),

the other halfedges keep theirs (i→m that of i→j, j→k moves to g).  The surface, its boundary,
χ and Gauss–Bonnet do not change (m has angle sum π: geodesic curvature 0).

The splits of a round are vectorised (no two in one face: a triangle has at most one obtuse
angle).  The same splits are applied to the **subdivided input** (:class:`SubdividedInput`):
the input mesh whose boundary edges are cut at the inserted points, each face fanned from the
corner opposite — a planar subdivision of the input faces, so it is the input surface, and it
shares every vertex with the refined triangulation.  The tracer and the point location work on it
unchanged (same signposts: the split rule above is the same on both) and its faces map back to
the input faces by barycentric coordinates (:attr:`SubdividedInput.corner_bary`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .halfedges import HalfedgeArrays, next_slot, prev_slot
from .lengths import corner_tan_half3

__all__ = ["split_boundary_slots", "SubdividedInput", "encroached_boundary_edges", "ENCROACH_TOL"]

#: relative tolerance of the encroachment test: a boundary edge is split when the cotangent of
#: its opposite angle is below −τ (1 + |cot θ|), the interior edges' Delaunay margin
ENCROACH_TOL = 1e-12


def encroached_boundary_edges(tri: HalfedgeArrays, cot: np.ndarray) -> np.ndarray:
    """The boundary edges whose opposite angle is obtuse: cot θ < −τ (1 + |cot θ|)
    (``cot`` per slot, the cotangent of the corner angle at each slot's tail)."""
    b = np.flatnonzero(tri.eb < 0)
    c = cot[prev_slot(tri.ea[b])]
    return b[c < -ENCROACH_TOL * (1.0 + np.abs(c))]


@dataclass
class Split:
    """What one vectorised round of boundary splits did: per split the face ``f`` split, the new
    face ``g``, the edges (``e`` keeps the piece i→m, ``e_mj`` the new boundary piece, ``e_mk``
    the new interior edge) and the new vertex ``m``."""
    f: np.ndarray
    g: np.ndarray
    e: np.ndarray
    e_mj: np.ndarray
    e_mk: np.ndarray
    m: np.ndarray
    slot: np.ndarray


def split_boundary_slots(tri: HalfedgeArrays, phi: np.ndarray, theta: np.ndarray, Theta: np.ndarray,
                         interior: np.ndarray, slots: np.ndarray, s, new_vertices: np.ndarray):
    """Split the boundary ``slots`` (no two in one face) at the fractions ``s`` from their tails,
    giving the new vertices the ids ``new_vertices`` (module docstring).  Returns the grown
    (tri, phi, theta, Theta, interior) — new arrays, ``tri`` is not modified — and the :class:`Split`."""
    a0 = np.asarray(slots, np.int64)
    n = len(a0)
    s = np.broadcast_to(np.asarray(s, float), (n,))
    nF, nE = tri.nF, tri.nE
    a1, a2 = next_slot(a0), prev_slot(a0)
    F = tri.F.ravel()
    j, k = F[a1], F[a2]
    he = tri.he_edge
    e, e_jk, e_ki = he[a0], he[a1], he[a2]
    L = tri.lengths
    l, l_jk, l_ki = L[e], L[e_jk], L[e_ki]
    th_i = theta[a0]
    m = np.asarray(new_vertices, np.int64)
    g = nF + np.arange(n)
    g0, g1, g2 = 3 * g, 3 * g + 1, 3 * g + 2
    e_mk = nE + np.arange(n)
    e_mj = nE + n + np.arange(n)
    l_im, l_mj = s * l, (1.0 - s) * l
    sh = np.sin(0.5 * th_i)
    l_mk = np.sqrt((l_ki - l_im) ** 2 + 4.0 * l_ki * l_im * sh * sh)
    # connectivity (new arrays)
    Fn = np.concatenate([F, np.stack([m, j, k], axis=1).ravel()])
    Fn[a1] = m
    hen = np.concatenate([he, np.stack([e_mj, e_jk, e_mk], axis=1).ravel()])
    hen[a1] = e_mk
    ea = np.concatenate([tri.ea, a1, g0])
    eb = np.concatenate([tri.eb, g2, np.full(n, -1, np.int64)])
    in_a = ea[e_jk] == a1
    ea[e_jk[in_a]] = g1[in_a]
    eb[e_jk[~in_a]] = g1[~in_a]
    Ln = np.concatenate([L, l_mk, l_mj])
    Ln[e] = l_im
    nV = max(tri.nV, int(m.max()) + 1) if n else tri.nV
    out = HalfedgeArrays(F=Fn.reshape(-1, 3), he_edge=hen, ea=ea, eb=eb, lengths=Ln, nV=nV)
    # corner angles of the two faces (i, m, k) on (a0, a1, a2) and (m, j, k) on (g0, g1, g2)
    thn = np.concatenate([theta, np.zeros(3 * n)])
    for slots3, lens in (((a0, a1, a2), (l_im, l_mk, l_ki)), ((g0, g1, g2), (l_mj, l_jk, l_mk))):
        for sl, t in zip(slots3, corner_tan_half3(*lens)):
            thn[sl] = 2.0 * np.arctan(t)
    # signposts
    Thn = np.concatenate([Theta, np.full(nV - len(Theta), np.pi)])
    itn = np.concatenate([interior, np.zeros(nV - len(interior), bool)])
    phn = np.concatenate([phi, np.zeros(3 * n)])
    phn[g1] = phi[a1]
    phn[a1] = thn[g0]
    p_km = phi[a2] + thn[a2]
    phn[g2] = np.where(itn[k], np.mod(p_km, Thn[k]), p_km)
    phn[g0] = 0.0
    return out, phn, thn, Thn, itn, Split(f=a0 // 3, g=g, e=e, e_mj=e_mj, e_mk=e_mk, m=m, slot=a0)


class SubdividedInput:
    """The input mesh with its boundary edges cut at the inserted vertices (module docstring):
    ``tri`` (:class:`HalfedgeArrays` in the input's mollified metric), ``phi`` / ``theta`` per
    slot, ``Theta`` / ``interior`` per vertex, and for every face its input face ``face_of`` and
    ``corner_bary`` (nF, 3, 3): row c = the input-face barycentric coordinates of corner c.
    Vertices 0 … nV_input − 1 are the input's; the others are the inserted ones, with the
    same ids as in the refined triangulation."""

    def __init__(self, tri: HalfedgeArrays, phi, theta, Theta, interior):
        self.tri, self.phi, self.theta, self.Theta, self.interior = tri, phi, theta, Theta, interior
        self.face_of = np.arange(tri.nF)
        self.corner_bary = np.broadcast_to(np.eye(3), (tri.nF, 3, 3)).copy()
        self.n_input_edges = tri.nE
        self.n_input_faces = tri.nF

    def split(self, edges: np.ndarray, new_vertices: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Split its boundary ``edges`` at the fractions ``s`` from the tails of their slots (the
        new vertices ``new_vertices``), in sub-rounds with at most one split per face; returns the
        new boundary edge (m→j piece) of each, in the order given."""
        edges = np.asarray(edges, np.int64)
        s = np.asarray(s, float)
        new_vertices = np.asarray(new_vertices, np.int64)
        out = np.empty(len(edges), np.int64)
        todo = np.arange(len(edges))
        while len(todo):
            slot = self.tri.ea[edges[todo]]
            _, first = np.unique(slot // 3, return_index=True)
            now = todo[np.sort(first)]
            slot = self.tri.ea[edges[now]]
            f = slot // 3
            c = slot % 3
            cb = self.corner_bary
            sn = s[now][:, None]
            b_m = (1.0 - sn) * cb[f, c] + sn * cb[f, (c + 1) % 3]
            new_c = np.stack([b_m, cb[f, (c + 1) % 3], cb[f, (c + 2) % 3]], axis=1)
            self.tri, self.phi, self.theta, self.Theta, self.interior, sp = split_boundary_slots(
                self.tri, self.phi, self.theta, self.Theta, self.interior, slot, s[now], new_vertices[now])
            cb = np.concatenate([cb, new_c])
            cb[f, (c + 1) % 3] = b_m
            self.corner_bary = cb
            self.face_of = np.concatenate([self.face_of, self.face_of[f]])
            out[now] = sp.e_mj
            todo = np.setdiff1d(todo, now)
        return out

    # ------------------------------------------------------------------ edges and sub-faces
    def edge_vertices(self) -> np.ndarray:
        """(nE, 2) tail, head of each edge's lower-numbered slot (its orientation here)."""
        return self.tri.edge_vertices()

    def he_sign(self) -> np.ndarray:
        """(3 nF,) +1 on the slot each edge is oriented along, −1 on its twin."""
        own = self.tri.edge_own_slot()
        return np.where(own[self.tri.he_edge] == np.arange(3 * self.tri.nF), 1.0, -1.0)

    def to_input(self, faces, bary):
        """(input face, input barycentric) of points (sub-face, barycentric)."""
        faces = np.asarray(faces, np.int64)
        return self.face_of[faces], np.einsum("nk,nkd->nd", bary, self.corner_bary[faces])

    def from_input(self, faces, bary):
        """(sub-face, barycentric) of input points (input face, barycentric): among the sub-faces
        of each input face, the one in which the point's smallest coordinate is largest."""
        faces = np.asarray(faces, np.int64)
        bary = np.asarray(bary, float)
        order = np.argsort(self.face_of, kind="stable")
        ptr = np.zeros(self.n_input_faces + 1, np.int64)
        np.cumsum(np.bincount(self.face_of, minlength=self.n_input_faces), out=ptr[1:])
        cnt = ptr[faces + 1] - ptr[faces]
        q = np.repeat(np.arange(len(faces)), cnt)
        cand = order[np.repeat(ptr[faces], cnt) + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)]
        inv = np.linalg.inv(self.corner_bary[cand])                   # point = b_sub @ C → b_sub = p @ C⁻¹
        b = np.einsum("nk,nkd->nd", bary[q], inv)
        score = b.min(axis=1)
        best = np.full(len(faces), -1, np.int64)
        o = np.lexsort((-score, q))
        firsts = np.flatnonzero(np.r_[True, q[o][1:] != q[o][:-1]]) if len(o) else np.zeros(0, np.int64)
        best[q[o][firsts]] = o[firsts]
        return cand[best], b[best]


@dataclass
class Refinement:
    """The result of :func:`refine_boundary`: the final flip state ``st``, the subdivided input
    ``sub``, per edge of the triangulation ``traced`` (not an edge of ``sub``: traced over it) and
    ``base_edge`` (the edge of ``sub`` it is, where not traced), per inserted vertex its input
    boundary edge ``inserted_edge`` and parameter ``inserted_t`` on it (0 at ``input.E[e, 0]``),
    and the counts ``n_flips``, ``rounds`` (flip rounds), ``split_rounds``, ``n_loops_refused``,
    ``encroached_left`` (boundary edges still encroached when a cap stopped it)."""
    st: object
    sub: SubdividedInput
    traced: np.ndarray
    base_edge: np.ndarray
    inserted_edge: np.ndarray
    inserted_t: np.ndarray
    n_flips: int
    rounds: int
    split_rounds: int
    n_loops_refused: int
    encroached_left: int


def split_fractions(tri: HalfedgeArrays, slots: np.ndarray, n_input_vertices: int) -> np.ndarray:
    """Where to split the boundary ``slots`` (fraction from the tail): the midpoint, except on a
    piece with exactly one input vertex end, which is split at the power of two (in the length
    unit) nearest to half its length from that end — Ruppert's *concentric shells*
    (Shewchuk 1997, "Delaunay refinement mesh generation", §3.5), so that two boundary edges
    meeting at a sharp input corner end up cut at equal distances from it and the splits stop
    (midpoints alone ping-pong there forever)."""
    F = tri.F.ravel()
    a, b = F[slots], F[next_slot(slots)]
    ln = tri.lengths[tri.he_edge[slots]]
    at_a = a < n_input_vertices
    one = at_a != (b < n_input_vertices)
    with np.errstate(divide="ignore"):
        d = np.exp2(np.round(np.log2(0.5 * ln)))
    f = np.clip(d / ln, 0.25, 0.75)
    return np.where(one, np.where(at_a, f, 1.0 - f), 0.5)


def _grow(a, n, fill):
    return np.concatenate([a, np.full(n - len(a), fill, a.dtype)])


def refine_boundary(st, input_tri: HalfedgeArrays, input_phi: np.ndarray, input_theta: np.ndarray,
                    input_E: np.ndarray, max_split_rounds: int = 64, max_inserted: int | None = None):
    """Split encroached boundary edges at their midpoints and re-flip to Delaunay, in rounds, until
    none is left or a cap is hit (``max_split_rounds``; ``max_inserted`` vertices, default
    max(64, 4 × the number of boundary edges)).  A boundary that still encroaches after that many
    splits is a near-degenerate corner (fuzz seed 30342: 24 boundary edges next to a mollified
    zero-area face kept asking for splits, 991 of them in 11 rounds, and three traces of the
    result missed their heads); the cap stops it (and :class:`IntrinsicTriangulation` then keeps
    the unrefined triangulation when the cap was the default one).  ``st`` is the flip state of the intrinsic
    Delaunay triangulation of the input (edge ids = input edge ids); ``input_tri``, ``input_phi``,
    ``input_theta`` the input's (mollified) arrays before the flips, ``input_E`` its edge orientation.  Returns a :class:`Refinement`."""
    tri = st.tri
    nV0, nE0 = tri.nV, tri.nE
    b = np.flatnonzero(tri.eb < 0)
    if max_inserted is None:
        max_inserted = max(64, 4 * len(b))
    sub = SubdividedInput(input_tri, np.array(input_phi, float).ravel(), np.array(input_theta, float).ravel(),
                          np.array(st.Theta, float), np.array(st.interior, bool))
    b_edge = np.full(nE0, -1, np.int64)
    b_edge[b] = b
    tail = tri.F.ravel()[tri.ea[b]]
    t_tail = np.zeros(nE0)
    t_tail[b] = np.where(input_E[b, 0] == tail, 0.0, 1.0)
    t_head = 1.0 - t_tail
    to_sub = np.arange(nE0)
    traced = st.flipped.copy()
    ins_e, ins_t = [], []
    n_flips, rounds, loops, split_rounds, n_ins = st.n_flips, st.rounds, st.n_loops_refused, 0, 0
    while True:
        enc = encroached_boundary_edges(st.tri, st.cot)
        if not len(enc) or split_rounds >= max_split_rounds or n_ins + len(enc) > max_inserted:
            break
        split_rounds += 1
        m = st.tri.nV + np.arange(len(enc))
        slot = st.tri.ea[enc]
        s = split_fractions(st.tri, slot, nV0)
        tri, phi, theta, Theta, interior, sp = split_boundary_slots(st.tri, st.phi, st.theta, st.Theta, st.interior,
                                                                    slot, s, m)
        nE = tri.nE
        b_edge, t_tail, t_head = _grow(b_edge, nE, -1), _grow(t_tail, nE, 0.0), _grow(t_head, nE, 0.0)
        to_sub, traced = _grow(to_sub, nE, -1), _grow(traced, nE, True)
        tm = t_tail[enc] + s * (t_head[enc] - t_tail[enc])
        b_edge[sp.e_mj] = b_edge[enc]
        t_tail[sp.e_mj] = tm
        t_head[sp.e_mj] = t_head[enc]
        t_head[enc] = tm
        traced[sp.e_mj] = False
        ins_e.append(b_edge[enc])
        ins_t.append(tm)
        to_sub[sp.e_mj] = sub.split(to_sub[enc], m, s)
        faces = np.concatenate([sp.f, sp.g])
        st = st.grown(tri, phi, theta, Theta, interior, faces)
        st.flip_to_delaunay(edges=tri.he_edge[(3 * faces[:, None] + np.arange(3)).ravel()])
        n_flips, rounds, loops = n_flips + st.n_flips, rounds + st.rounds, loops + st.n_loops_refused
        n_ins += len(enc)
        traced |= st.flipped
    left = len(encroached_boundary_edges(st.tri, st.cot))
    cat = lambda x, dt: np.concatenate(x).astype(dt) if x else np.zeros(0, dt)
    return Refinement(st=st, sub=sub, traced=traced, base_edge=np.where(traced, -1, to_sub),
                      inserted_edge=cat(ins_e, np.int64), inserted_t=cat(ins_t, float), n_flips=int(n_flips),
                      rounds=int(rounds), split_rounds=split_rounds, n_loops_refused=int(loops),
                      encroached_left=int(left))
