"""Homology generators by tree–cotree (Eppstein 2003; Erickson & Whittlesey 2005).

A primal spanning forest ``T`` (preferring boundary edges, so that every boundary loop lies in
``T`` but for one edge), a dual spanning forest ``C`` of the faces through interior edges not in
``T``; every remaining edge closes one primal loop (its ``T`` path) and, if interior, one dual
loop (its ``C`` path).  On a component of genus g with b boundary loops there are 2g interior
generators and b boundary generators, of which b − 1 are independent in homology.

A *primal loop* is returned as (edges, signs): sign +1 where the loop runs along the edge's
orientation.  A *dual loop* is a cyclic list of faces (see
:meth:`torsion.connection.Connection.loop_holonomy`) plus its (edges, signs) with sign +1 for
crossings R → L.

The forests are breadth-first trees (one scipy BFS per component, no weights, no sort): the
dual one always, the primal one on closed meshes.  With boundary the primal forest is a scipy
minimum spanning tree weighted so that boundary edges come first (then short edges), which keeps
every boundary loop in ``T`` but for one edge.  Depths come from the BFS levels of each tree
(one ``searchsorted`` per level), tree edges from one vectorised test (an edge is in the tree
when one end is the other's parent).  At 84k faces (genus 5) this takes 19 ms, against 73 ms
for the two minimum spanning trees used before.  Which trees are used changes the loops, not their homology classes'
span: :mod:`torsion.trivial` chooses its default generator holonomies independently of the
basis (the minimal-norm admissible values), so its results do not depend on these trees.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from . import dec
from .mesh import Mesh

__all__ = ["Generators", "generators"]


@dataclass
class Generators:
    """Tree–cotree generators of a mesh (see module docstring)."""

    edges: np.ndarray                 # leftover edge of each generator
    kind: np.ndarray                  # "handle" (interior, 2g per component) or "boundary"
    component: np.ndarray
    primal_loops: list = field(default_factory=list)   # [(edges, signs)]
    dual_loops: list = field(default_factory=list)     # [faces] (handle generators only; else None)
    #: [(edges, signs)] the edges each dual loop crosses, +1 for R → L (None for boundary
    #: generators); unambiguous where two faces share two edges (a Δ-complex)
    dual_loop_crossings: list = field(default_factory=list)
    boundary_loop_index: np.ndarray | None = None       # boundary generators: index into mesh.boundary_loops

    @property
    def handle(self) -> np.ndarray:
        return np.flatnonzero(self.kind == "handle")

    @property
    def boundary(self) -> np.ndarray:
        return np.flatnonzero(self.kind == "boundary")


def _tree_parents(n, rows, cols, weights, labels):
    """Spanning forest rooted at each component's first node: parent (−1 at roots), depth.
    ``weights=None``: the breadth-first tree of the graph; else its minimum spanning tree."""
    G = sp.csr_matrix((np.ones(len(rows), np.int8) if weights is None else weights, (rows, cols)), shape=(n, n))
    # a tree has one BFS parent array per root; on the graph itself the BFS tree is the forest
    Tm = G if weights is None else csg.minimum_spanning_tree(G)
    parent = np.full(n, -1, np.int64)
    depth = np.zeros(n, np.int64)
    k = int(labels.max()) + 1
    roots = np.full(k, n, np.int64)
    np.minimum.at(roots, labels, np.arange(n))
    roots = roots[roots < n]
    pos = np.empty(n, np.int64)
    for r in roots:
        order, pred = csg.breadth_first_order(Tm, int(r), directed=False, return_predecessors=True)
        parent[order[1:]] = pred[order[1:]]
        # depths by BFS levels: the queue appends the children of order[0], order[1], ... in
        # turn, so the parents' positions ppos along the order never decrease and level k + 1
        # is the run of nodes whose parents lie in level k (one searchsorted per level)
        pos[order] = np.arange(len(order))
        ppos = pos[parent[order[1:]]]
        ends = [1]                                    # level k is order[ends[k-1]:ends[k]] (ends[-1] = 0)
        while ends[-1] < len(order):
            ends.append(1 + int(np.searchsorted(ppos, ends[-1], side="left")))
        sizes = np.diff(np.concatenate([[0], ends]))
        depth[order] = np.repeat(np.arange(len(sizes)), sizes)
    return parent, depth


def _parent_edges(parent, a, b, ids):
    """(n,) the edge (from ``ids``, joining ``a[k]``–``b[k]``) to each node's tree parent, −1 at
    the roots: the lowest id where parallel edges join a node and its parent."""
    child = np.where(parent[a] == b, a, np.where(parent[b] == a, b, -1))
    hit = np.flatnonzero(child >= 0)
    c = child[hit]
    order = np.lexsort((ids[hit], c))
    first = order[np.r_[True, c[order][1:] != c[order][:-1]]] if len(order) else order
    pe = np.full(len(parent), -1, np.int64)
    pe[c[first]] = ids[hit][first]
    return pe


def _path_edges(parent, pe, nodes):
    """Tree edges between consecutive nodes of a tree path."""
    a, b = nodes[:-1], nodes[1:]
    return np.where(parent[a] == b, pe[a], pe[b])


def _tree_path(parent, depth, a, b):
    """Node path a → b in a rooted tree."""
    pa, pb = [int(a)], [int(b)]
    x, y = int(a), int(b)
    while depth[x] > depth[y]:
        x = int(parent[x]); pa.append(x)
    while depth[y] > depth[x]:
        y = int(parent[y]); pb.append(y)
    while x != y:
        x = int(parent[x]); pa.append(x)
        y = int(parent[y]); pb.append(y)
    return pa + pb[-2::-1]


def generators(mesh: Mesh) -> Generators:
    """Tree–cotree generators of ``mesh`` (cached)."""
    cache = dec.mesh_cache(mesh)
    if "generators" in cache:
        return cache["generators"]
    E = mesh.E
    nV, nF = mesh.nV, mesh.nF
    # primal forest: breadth-first on a closed mesh; with boundary a minimum spanning tree with
    # the boundary edges first (tiny weights), then short edges
    w = None
    if not mesh.is_closed:
        w = mesh.edge_lengths / mesh.mean_edge_length + 1.0
        w = np.where(mesh.is_boundary_edge, 1e-6, w)
    parent, depth = _tree_parents(nV, E[:, 0], E[:, 1], w, mesh.vertex_components)
    # an edge is a tree edge when one end is the other's parent — one such edge per node where
    # parallel edges join the same two vertices (a Δ-complex); the same for the dual tree, whose
    # faces may share two edges
    i0, i1 = E[:, 0], E[:, 1]
    pe = _parent_edges(parent, i0, i1, np.arange(mesh.nE))
    in_T = np.zeros(mesh.nE, bool)
    in_T[pe[pe >= 0]] = True
    # dual forest on interior edges not in T
    L, R = mesh.edge_faces.T
    ce = np.flatnonzero(~in_T & (R >= 0))
    Lc, Rc = L[ce], R[ce]
    fparent, fdepth = _tree_parents(nF, Lc, Rc, None, mesh.face_components)
    fpe = _parent_edges(fparent, Lc, Rc, ce)
    in_C = np.zeros(mesh.nE, bool)
    in_C[fpe[fpe >= 0]] = True
    left = np.flatnonzero(~in_T & ~in_C)

    # classify: boundary generators are boundary edges; map them to boundary loops
    bloop_of_vertex = np.full(nV, -1, np.int64)
    for k, loop in enumerate(mesh.boundary_loops):
        bloop_of_vertex[loop] = k
    kind = np.where(mesh.is_boundary_edge[left], "boundary", "handle")
    comp = mesh.edge_components[left]
    gens = Generators(edges=left, kind=kind, component=comp)
    gens.boundary_loop_index = np.where(kind == "boundary", bloop_of_vertex[E[left, 0]], -1)
    # primal loops: tree path j → i closed by the edge i → j
    for e in left:
        i, j = int(E[e, 0]), int(E[e, 1])
        path = _tree_path(parent, depth, j, i)             # j ... i
        nodes = np.array(path + [j])                      # then i → j along e
        a = nodes[:-1]
        es = np.append(_path_edges(parent, pe, np.array(path)), e)
        signs = np.where(E[es, 0] == a, 1.0, -1.0)
        gens.primal_loops.append((es, signs))
        if mesh.is_boundary_edge[e]:
            gens.dual_loops.append(None)
            gens.dual_loop_crossings.append(None)
        else:
            fpath = np.array(_tree_path(fparent, fdepth, int(L[e]), int(R[e])), dtype=np.int64)  # L ... R
            gens.dual_loops.append(fpath)
            ce_loop = np.append(_path_edges(fparent, fpe, fpath), e)     # then R → L across e
            nxt = np.append(fpath[1:], fpath[0])
            gens.dual_loop_crossings.append((ce_loop, np.where(nxt == L[ce_loop], 1.0, -1.0)))
    cache["generators"] = gens
    return gens
