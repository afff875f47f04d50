"""The cut graph of a parametrization: seams through every singularity that cut the surface to a
disk, the combed cross field, the wedges of the cut mesh and the arcs of the seam.

Cut graph
---------
1. A shortest-path tree of the dual graph (faces, joined through interior edges, weighted by the
   dual edge length |*e| of the barycentric dual; one root per component): the faces glued
   along it form a disk, so the primal edges it does not cross (its complement, which holds
   every boundary edge) cut the surface to a disk.  Dangling branches are pruned (removing a
   degree-1 edge glues two faces of the disk along a slit: still a disk).  What is left is a
   system of 2g handle loops plus the boundary loops and the paths joining them (empty on a
   closed sphere, the boundary on a disk).
2. The singularities not on it are joined to it and to each other by shortest paths (Dijkstra
   on the edge lengths): Mehlhorn's Steiner tree, the minimum spanning tree of the terminals'
   Voronoi regions traced back along one shortest-path forest (:func:`_steiner_paths`).  Cutting
   a disk along a tree of slits from its boundary leaves a disk.

The seam is the set of interior edges of the cut graph (mesh boundary edges are no seam: they
have no second side).

Combing and transitions (sign conventions of :mod:`torsion.mesh` and :mod:`torsion.connection`)
-------------------------------------------------------------------------------------------------
The field is transported along a spanning tree of the faces joined through non-seam edges
(:func:`torsion.optimal.tree_parallel_field`), so one representative direction θ_f per face
agrees with its neighbours' across every non-seam edge: θ_L = θ_R + α_e exactly.  Across a seam
edge θ_L = θ_R + α_e + j_e π/2, and a map whose Jacobian in every face is e^{s}/h · R(θ_f)ᵀ (its
u-gradient along the field, its v-gradient along J times it) satisfies

    uv_L = R^{k_e} uv_R + t_e,    k_e = −j_e mod 4,   R = [[0, −1], [1, 0]] (a quarter turn, CCW in
                                                          the (u, v) plane),

at both ends of the edge (uv_L the coordinates of the edge's vertices in the left face L, which
contains the halfedge i → j; uv_R in the right face R).  k_e = 0 and t_e = 0 off the seam.

Wedges and arcs
---------------
A *wedge* is a fan of corners around a vertex between two seam (or boundary) edges: one (u, v)
per wedge.  A vertex off the seam has one wedge; a vertex on it one per seam edge at it (one more
on the mesh boundary).  *Nodes* are the seam vertices of seam degree ≠ 2, the singular vertices
and the seam vertices on the mesh boundary (and one vertex on every closed seam loop without
one).  An *arc* is a maximal run of seam edges between nodes; its direction is that of its
lowest edge, and its left side is the left face of the edges that run along it.  Along an arc
the transition is constant: left = R^{K_a} right + t_a (one rotation and one translation per
arc; for an edge that runs against its arc, k_e = −K_a and t_e = −R^{−K_a} t_a).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from .. import dec
from ..errors import SolverError
from ..mesh import Mesh
from ..optimal import tree_parallel_field

__all__ = ["Cut", "cut_graph", "comb", "build_cut", "QUARTER", "PairGraph", "edge_graph"]

QUARTER = 0.5 * np.pi


class PairGraph:
    """A weighted graph on n nodes from (a, b, weight, id) edges that may repeat a node pair (the
    two faces of a Δ-complex may share two edges; two vertices may be joined twice): ``G`` the
    symmetric CSR matrix holding the lightest weight of each pair, :meth:`edge` the id of that
    lightest edge for given node pairs."""

    def __init__(self, n: int, a, b, w, ids):
        a, b = np.asarray(a, np.int64), np.asarray(b, np.int64)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo * np.int64(n) + hi
        order = np.lexsort((w, key))
        first = order[np.r_[True, key[order][1:] != key[order][:-1]]] if order.size else order
        self.n, self._key, self._id = n, key[first], np.asarray(ids)[first]
        lo, hi, ww = lo[first], hi[first], np.asarray(w, float)[first]
        self.G = sp.csr_matrix((np.concatenate([ww, ww]), (np.concatenate([lo, hi]), np.concatenate([hi, lo]))),
                               shape=(n, n))

    def edge(self, a, b) -> np.ndarray:
        """Id of the lightest edge joining each pair (a[k], b[k])."""
        a, b = np.asarray(a, np.int64), np.asarray(b, np.int64)
        return self._id[np.searchsorted(self._key, np.minimum(a, b) * np.int64(self.n) + np.maximum(a, b))]


def edge_graph(mesh: Mesh, weights=None) -> PairGraph:
    """The mesh's edges as a :class:`PairGraph` on the vertices (weights: edge lengths by default)."""
    E = mesh.E
    w = mesh.edge_lengths if weights is None else weights
    return PairGraph(mesh.nV, E[:, 0], E[:, 1], w, np.arange(mesh.nE))


def _incidence(mesh: Mesh):
    """CSR vertex → incident edges (cached)."""
    cache = dec.mesh_cache(mesh)
    if "param_vertex_edges" not in cache:
        E = mesh.E
        rows = E.ravel()
        cols = np.repeat(np.arange(mesh.nE), 2)
        M = sp.csr_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(mesh.nV, mesh.nE))
        cache["param_vertex_edges"] = (M.indptr, M.indices)
    return cache["param_vertex_edges"]


def _gather(indptr, indices, rows):
    """Concatenated CSR rows ``rows`` and the row of each entry."""
    starts, ends = indptr[rows], indptr[rows + 1]
    counts = ends - starts
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    owner = np.repeat(np.arange(len(rows)), counts)
    offs = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return indices[np.repeat(starts, counts) + offs], rows[owner]


def _prune(mesh: Mesh, active: np.ndarray, terminal: np.ndarray) -> np.ndarray:
    """Remove dangling edges (an end of degree 1 that is not terminal) until none is left.
    Rounds of vectorised work over the shrinking frontier (each edge is removed once)."""
    active = active.copy()
    E = mesh.E
    indptr, indices = _incidence(mesh)
    deg = np.bincount(E[active].ravel(), minlength=mesh.nV)
    front = np.flatnonzero((deg == 1) & ~terminal)
    while front.size:
        e, _ = _gather(indptr, indices, front)
        e = np.unique(e[active[e]])
        if e.size == 0:
            break
        active[e] = False
        ends = E[e].ravel()
        np.subtract.at(deg, ends, 1)
        front = np.unique(ends)
        front = front[(deg[front] == 1) & ~terminal[front]]
    return active


def _dual_tree_complement(mesh: Mesh) -> np.ndarray:
    """(nE,) bool: edges not crossed by a shortest-path tree of the dual graph (module docstring)."""
    inner = np.flatnonzero(~mesh.is_boundary_edge)
    L, R = mesh.edge_faces[inner].T
    w = (dec.star1_diagonal(mesh, "barycentric") * mesh.edge_lengths)[inner]          # |*e|
    nF = mesh.nF
    pg = PairGraph(nF, L, R, w, inner)
    roots = np.full(mesh.n_components, nF, np.int64)
    np.minimum.at(roots, mesh.face_components, np.arange(nF))
    _, pred, _ = csg.dijkstra(pg.G, directed=False, indices=roots, min_only=True, return_predecessors=True)
    f = np.flatnonzero(pred >= 0)
    crossed = pg.edge(f, pred[f])
    out = np.ones(mesh.nE, bool)
    out[crossed] = False
    return out


def cut_graph(mesh: Mesh, singular) -> np.ndarray:
    """(nE,) bool: the seam (interior edges of the cut graph) through the vertices ``singular``
    (module docstring)."""
    singular = np.unique(np.asarray(singular, np.int64))
    nV = mesh.nV
    graph = _prune(mesh, _dual_tree_complement(mesh), np.zeros(nV, bool))
    on = np.zeros(nV, bool)
    on[mesh.E[graph].ravel()] = True
    left = singular[~on[singular]]
    if left.size:
        graph |= _steiner_paths(mesh, on, left)
    return graph & ~mesh.is_boundary_edge


def _steiner_paths(mesh: Mesh, on: np.ndarray, cones: np.ndarray) -> np.ndarray:
    """(nE,) bool: shortest paths joining the cones to the cut graph ``on`` (vertices) and to each
    other — Mehlhorn's Steiner tree (1988): one multi-source Dijkstra from the terminals (the cut
    graph as one terminal, every cone another) gives each vertex its nearest terminal; every edge
    between two such regions offers a path of length d(a) + ℓ_ab + d(b) between their terminals; the
    minimum spanning tree of those offers, traced back along the shortest-path forest, joins every
    terminal (a tree: the traced paths stay in their regions)."""
    nV = mesh.nV
    pg = edge_graph(mesh)
    base = np.flatnonzero(on)
    src = np.concatenate([base, cones])
    label_of_src = np.concatenate([np.zeros(base.size, np.int64), np.arange(1, cones.size + 1)])
    if base.size == 0:
        label_of_src = label_of_src - 1
    nlab = int(label_of_src.max()) + 1
    dist, pred, source = csg.dijkstra(pg.G, directed=False, indices=src, min_only=True, return_predecessors=True)
    lab_at = np.full(nV + 1, -1, np.int64)
    lab_at[src] = label_of_src
    lab = np.where(source >= 0, lab_at[np.maximum(source, 0)], -1)
    E, w = mesh.E, mesh.edge_lengths
    la, lb = lab[E[:, 0]], lab[E[:, 1]]
    cross = np.flatnonzero((la != lb) & (la >= 0) & (lb >= 0))
    offer = dist[E[cross, 0]] + w[cross] + dist[E[cross, 1]]
    out = np.zeros(mesh.nE, bool)
    if cross.size == 0:
        return out
    # the lightest offer of every pair of regions, then their minimum spanning forest
    a, b = np.minimum(la[cross], lb[cross]), np.maximum(la[cross], lb[cross])
    key = a * np.int64(nlab) + b
    order = np.lexsort((offer, key))
    first = order[np.r_[True, key[order][1:] != key[order][:-1]]]
    T = csg.minimum_spanning_tree(sp.csr_matrix((offer[first] + 1e-300, (a[first], b[first])), shape=(nlab, nlab)))
    T = T.tocoo()
    pick = {(int(x), int(y)) for x, y in zip(T.row, T.col)}
    chosen = np.array([q for q in first if (int(a[q]), int(b[q])) in pick], np.int64)
    e = cross[chosen]
    out[e] = True
    # trace both ends back to their terminals along the shortest-path forest (vectorised per step)
    front = np.unique(E[e].ravel())
    seen = np.zeros(nV, bool)
    while front.size:
        seen[front] = True
        par = pred[front]
        keep = par >= 0
        out[pg.edge(front[keep], par[keep])] = True
        front = np.unique(par[keep])
        front = front[~seen[front]]
    return out


def comb(mesh: Mesh, alpha: np.ndarray, root_angle: np.ndarray, seam: np.ndarray):
    """(θ (nF,), k (nE,)): the field combed along the non-seam edges and the rotation k_e of
    every seam edge (module docstring).  Raises SolverError when the seam does not cut through
    every place where the field turns (a singularity off the seam)."""
    inner = ~mesh.is_boundary_edge
    keep = np.flatnonzero(inner & ~seam)
    L, R = mesh.edge_faces.T
    x = tree_parallel_field(mesh.nF, L[keep], R[keep], np.exp(1j * alpha[keep]))
    theta = np.angle(x) + root_angle[mesh.face_components]
    e = np.flatnonzero(inner)
    q = (theta[L[e]] - theta[R[e]] - alpha[e]) / QUARTER
    j = np.round(q)
    jm = np.mod(j, 4).astype(np.int64)
    bad = (np.abs(q - j) > 1e-6) | (~seam[e] & (jm != 0))
    if bad.any():
        b = int(e[np.flatnonzero(bad)[0]])
        raise SolverError(f"the cross field turns across edge {b} = {tuple(int(v) for v in mesh.E[b])}, which is "
                          "off the seam (a singularity the cut graph misses, or a field that is not a cross field)",
                          kind="seam")
    k = np.zeros(mesh.nE, np.int64)
    k[e] = np.mod(-jm, 4)
    k[~seam] = 0
    return theta, k


@dataclass
class Cut:
    """The cut mesh (module docstring): ``seam`` (nE,) bool, ``theta`` (nF,) combed field, ``k``
    (nE,) seam rotations (uv_L = R^k uv_R + t), ``wedge`` (nF, 3) wedge of every corner,
    ``wedge_vertex`` (nW,), ``arc`` (nE,) arc of every seam edge (−1 off the seam), ``forward``
    (nE,) whether the edge runs along its arc, ``arc_K`` (nA,) the arc rotations (left = R^K right +
    t), ``is_node`` (nV,) and ``singular`` (nV,) bool."""

    mesh: Mesh
    seam: np.ndarray
    theta: np.ndarray
    k: np.ndarray
    wedge: np.ndarray
    wedge_vertex: np.ndarray
    arc: np.ndarray
    forward: np.ndarray
    arc_K: np.ndarray
    is_node: np.ndarray
    singular: np.ndarray

    @property
    def n_wedges(self) -> int:
        return len(self.wedge_vertex)

    @property
    def n_arcs(self) -> int:
        return len(self.arc_K)

    def edge_wedges(self, e):
        """(W_L(i), W_R(i), W_L(j), W_R(j)) for edges e = (i, j): the wedges of the left and right
        faces' corners at each end."""
        m = self.mesh
        hL, hR = m.edge_halfedges[e].T
        nxt = lambda h: 3 * (h // 3) + (h % 3 + 1) % 3
        w = self.wedge.ravel()
        return w[hL], w[nxt(hR)], w[nxt(hL)], w[hR]


def _wedges(mesh: Mesh, seam: np.ndarray):
    """Corners linked across the non-seam interior edges: (wedge (nF, 3), wedge_vertex)."""
    inner = np.flatnonzero(~mesh.is_boundary_edge & ~seam)
    hL, hR = mesh.edge_halfedges[inner].T
    nxt = lambda h: 3 * (h // 3) + (h % 3 + 1) % 3
    a = np.concatenate([hL, nxt(hL)])
    b = np.concatenate([nxt(hR), hR])
    n = 3 * mesh.nF
    G = sp.csr_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n))
    _, lab = csg.connected_components(G, directed=False)
    vert = mesh.F.ravel()
    # number the wedges by vertex (then by label): wedges of one vertex are consecutive
    first = np.full(lab.max() + 1, n, np.int64)
    np.minimum.at(first, lab, np.arange(n))
    wv = vert[first]
    order = np.lexsort((first, wv))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[lab].reshape(-1, 3), wv[order]


def build_cut(mesh: Mesh, alpha: np.ndarray, root_angle: np.ndarray, k_vertex: np.ndarray,
              seam: np.ndarray | None = None) -> Cut:
    """The :class:`Cut` of the cross field (α, root angles) with singularities ``k_vertex`` (nV,)."""
    singular = np.asarray(k_vertex) != 0
    if seam is None:
        seam = cut_graph(mesh, np.flatnonzero(singular))
    theta, k = comb(mesh, alpha, root_angle, seam)
    wedge, wv = _wedges(mesh, seam)
    cut = Cut(mesh, seam, theta, k, wedge, wv, np.full(mesh.nE, -1, np.int64), np.zeros(mesh.nE, bool),
              np.zeros(0, np.int64), np.zeros(mesh.nV, bool), singular)
    _arcs(cut)
    return cut


def _arcs(cut: Cut) -> None:
    """Fill ``arc``, ``forward``, ``arc_K`` and ``is_node`` of ``cut`` (module docstring)."""
    m = cut.mesh
    se = np.flatnonzero(cut.seam)
    nV = m.nV
    if se.size == 0:
        return
    E = m.E[se]
    deg = np.bincount(E.ravel(), minlength=nV)
    node = (deg >= 1) & ((deg != 2) | cut.singular | m.is_boundary_vertex)
    wl_i, _, wl_j, _ = cut.edge_wedges(se)
    while True:                         # again after closed seam loops got a node
        # (vertex, seam edge, its left wedge there) for both ends; link pairs at non-node vertices
        v = E.ravel()
        idx = np.repeat(np.arange(se.size), 2)
        wl = np.stack([wl_i, wl_j], axis=1).ravel()
        sel = ~node[v]
        order = np.argsort(v[sel], kind="stable")
        vv, ii, ww = v[sel][order], idx[sel][order], wl[sel][order]
        a, b = ii[0::2], ii[1::2]                          # each non-node seam vertex has exactly two
        same = ww[0::2] == ww[1::2]
        G = sp.csr_matrix((np.ones(a.size), (a, b)), shape=(se.size, se.size))
        ncomp, lab = csg.connected_components(G, directed=False)
        has_node = np.zeros(ncomp, bool)
        has_node[lab[node[E[:, 0]] | node[E[:, 1]]]] = True
        if has_node.all():
            break
        loops = np.flatnonzero(~has_node)                  # closed seam loops without a node
        lowest = np.full(ncomp, nV, np.int64)
        np.minimum.at(lowest, lab, E.min(axis=1))
        node[lowest[loops]] = True
    # orientation along the arc: parity relative to the arc's lowest edge (links flip when the
    # left wedges differ), by transport of ±1 along each arc
    r = np.where(same, 1.0, -1.0)
    x = tree_parallel_field(se.size, a, b, r) if a.size else np.ones(se.size, complex)
    fwd = x.real > 0
    k = cut.k[se]
    K = np.where(fwd, k, np.mod(-k, 4))
    Kmin = np.full(ncomp, 5, np.int64)
    Kmax = np.full(ncomp, -1, np.int64)
    np.minimum.at(Kmin, lab, K)
    np.maximum.at(Kmax, lab, K)
    if np.any(Kmin != Kmax):
        raise SolverError("internal: the rotation of the cross field is not constant along a seam arc", kind="seam")
    cut.arc[se] = lab
    cut.forward[se] = fwd
    cut.arc_K = Kmin
    cut.is_node = node
