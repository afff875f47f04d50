"""Signposts: the direction of every halfedge at its tail, as a polar angle around the vertex.

Sharp, Soliman & Crane 2019, "Navigating intrinsic triangulations", §3.2.  Around vertex i the
outgoing halfedges are met counter-clockwise; the **polar angle** φ of a halfedge is the sum of
the corner angles swept from the vertex's *reference halfedge* to it, so φ ∈ [0, Θ_i) with Θ_i
the angle sum at i (radians, not rescaled).  The rescaled polar angle of the vertex tangent
spaces of :mod:`torsion.laplacian` is φ · s_i, s_i = 2π/Θ_i (π/Θ_i at a boundary vertex).

Reference halfedge (the rule of ``torsion.laplacian``): the lowest-numbered outgoing slot at an
interior vertex; the outgoing slot without a twin at a boundary vertex (its face lies on its
left, so the polar angles grow from it into the surface and the other boundary halfedge has
φ = Θ_i).

The counter-clockwise successor of an outgoing slot k is ``twin(prev(k))`` and
φ(twin(prev(k))) = φ(k) + θ(corner of k): every vertex walks its fan from its reference, all
vertices at once (:func:`polar_angles`).

In an intrinsic triangulation the signposts keep the *input's* angular coordinate: a flip gives
the new halfedge at k the angle of the halfedge before it (counter-clockwise) plus the new
triangle's corner angle at k (:mod:`torsion.intrinsic.flips`).  :class:`CornerLookup` finds, for
a direction (vertex, φ), the corner of a triangulation that contains it.
"""

from __future__ import annotations

import numpy as np

from .halfedges import slot_tables

__all__ = ["reference_halfedges", "polar_angles", "CornerLookup", "wrap_angle"]


def reference_halfedges(F: np.ndarray, twin: np.ndarray, nV: int) -> np.ndarray:
    """(nV,) reference slot of each vertex: the lowest outgoing slot, or at a boundary vertex
    the outgoing slot with no twin."""
    tail = F.ravel()
    h = np.arange(len(tail))
    start = np.full(nV, len(tail), np.int64)
    np.minimum.at(start, tail, h)
    b = twin < 0
    start[tail[b]] = h[b]
    return start


def polar_angles(F: np.ndarray, twin: np.ndarray, corner_angle: np.ndarray, nV: int,
                 reference: np.ndarray | None = None, rank: bool = False):
    """(3 nF,) polar angle φ of every slot at its tail (radians, from the reference slot,
    counter-clockwise); ``corner_angle`` (3 nF,) is the angle of the corner at each slot's tail.
    ``rank=True`` also returns each slot's position (0, 1, …) in the counter-clockwise order of
    its vertex's slots from the reference.

    All vertices walk their fans together: the counter-clockwise successor of slot k is
    twin(prev(k)), and the walk of a vertex stops when it comes back to its reference (interior)
    or reaches the boundary — max-degree passes over a shrinking set, one visit per slot."""
    nH = len(twin)
    start = reference_halfedges(F, twin, nV) if reference is None else reference
    prv = slot_tables(nH // 3)[1]
    phi = np.zeros(nH)
    rk = np.zeros(nH, np.int64) if rank else None
    cur = start.copy()
    first = start.copy()
    acc = np.zeros(len(cur))
    k = 0
    while len(cur):
        phi[cur] = acc
        if rank:
            rk[cur] = k
        acc = acc + corner_angle[cur]
        nxt = twin[prv[cur]]
        go = (nxt >= 0) & (nxt != first)
        cur, first, acc = nxt[go], first[go], acc[go]
        k += 1
        if k > nH:                                   # pragma: no cover - corrupt connectivity
            raise RuntimeError("polar_angles: a vertex fan does not close")
    return (phi, rk) if rank else phi


def wrap_angle(phi, Theta, interior):
    """φ mod Θ at interior vertices (φ ∈ [0, Θ)); unchanged at boundary vertices (φ ∈ [0, Θ])."""
    return np.where(interior, np.mod(phi, Theta), phi)


class CornerLookup:
    """For a direction (vertex v, polar angle φ) the slot h leaving v whose corner contains it,
    and the angle swept from h: φ(h) ≤ φ < φ(h) + θ(h) (mod Θ_v).

    ``key`` (3 nF,) is each slot's angle counter-clockwise from its vertex's first slot
    (``first``, whose key is 0) and ``rank`` its position in that order: the slots of every
    vertex are laid out by rank (CSR, no sort), and a query φ becomes the key
    (φ − φ(first)) mod Θ_v and is found by a binary search within its vertex's run,
    ⌈log₂ max degree⌉ vectorised passes."""

    def __init__(self, tail, key, rank, phi_first, Theta, interior):
        nV = len(Theta)
        self.ptr = np.zeros(nV + 1, np.int64)
        np.cumsum(np.bincount(tail, minlength=nV), out=self.ptr[1:])
        pos = self.ptr[tail] + rank
        self.order = np.empty(len(tail), np.int64)
        self.order[pos] = np.arange(len(tail))
        self.key_sorted = np.empty(len(tail))
        self.key_sorted[pos] = key
        self.phi_first = phi_first
        self.Theta = Theta
        self.interior = interior

    def find(self, v: np.ndarray, phi: np.ndarray, partial: bool = False):
        """(slot, offset): the slot whose corner contains φ at v and the angle from it (≥ 0).

        ``partial`` (a patch, whose vertices may lack corners; keys from φ = 0): the offset is
        not clamped, and a key below the vertex's first is taken from its last corner, which may
        wrap past Θ_v; a vertex without corners gets an infinite offset — the caller compares
        the offset with the corner's angle (:meth:`Layout.corner_direction`)."""
        v = np.asarray(v, np.int64)
        x = np.asarray(phi, float) - self.phi_first[v]
        x = np.where(self.interior[v], np.mod(x, self.Theta[v]), x)
        lo = self.ptr[v]
        a, b = lo.copy(), self.ptr[v + 1].copy()
        act = np.flatnonzero(a < b)
        while len(act):                             # first index in [a, b) with key > x
            mid = (a[act] + b[act]) // 2
            gt = self.key_sorted[mid] > x[act]
            b[act] = np.where(gt, mid, b[act])
            a[act] = np.where(gt, a[act], mid + 1)
            act = act[a[act] < b[act]]
        if partial:
            hi = self.ptr[v + 1]
            empty = hi == lo
            k = np.minimum(np.maximum(a - 1, lo), max(len(self.order) - 1, 0))
            d = x - self.key_sorted[k]
            before = (a == lo) & self.interior[v] & ~empty
            last = np.maximum(hi - 1, 0)
            k = np.where(before, last, k)
            d = np.where(before, x + self.Theta[v] - self.key_sorted[last], d)
            return self.order[k], np.where(empty, np.inf, d)
        k = np.maximum(a - 1, lo)
        slot = self.order[k]
        return slot, np.maximum(x - self.key_sorted[k], 0.0)
