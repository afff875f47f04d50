"""Default cones of a parametrization: the singularities of the smoothest cross field, spaced
for the grid.

The smoothest cross field (Knöppel et al. 2013, :func:`torsion.optimal_field`) puts its
singularities where the geometry asks for them, but at the scale of the mesh: it splits a +1/2
tip into two +1/4 cones one edge apart and leaves ±1/4 dipoles in noisy regions.  A quad mesh
of edge length h cannot hold two cones less than one grid cell apart — in the *map's* metric,
the surface metric scaled by the log-scale e^{s} (:mod:`torsion.param.scale`), which shrinks
where the cones leave curvature unabsorbed — and the integer-grid map folds there.  So, in the
metric ℓ_ij e^{(s_i + s_j)/2} (Dijkstra on the edges), the closest pair of cones nearer than h is
removed if their indices are opposite (a dipole smaller than a grid cell), else the second one
is moved to the nearest interior vertex at least h from every other cone; this repeats until no
pair is nearer than h, then s is recomputed for the new cones (the trivial connection and the
Poisson solve reuse their factorisations) and the check is repeated (at most
:data:`ROUNDS` times).  Poincaré–Hopf is kept: the indices only move or cancel in pairs.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from ..errors import TorsionWarning
from ..mesh import Mesh
from .cut import edge_graph

__all__ = ["smoothest_field_cones", "space_cones", "cone_spacing", "scaled_edge_graph"]

ROUNDS = 2


def scaled_edge_graph(mesh: Mesh, s: np.ndarray | None = None) -> sp.csr_matrix:
    """The vertex graph weighted by ℓ_ij (or ℓ_ij e^{(s_i + s_j)/2} with a log-scale s; the
    lightest of parallel edges)."""
    E, w = mesh.E, mesh.edge_lengths
    if s is not None:
        w = w * np.exp(0.5 * (s[E[:, 0]] + s[E[:, 1]]))
    return edge_graph(mesh, w).G


def cone_spacing(mesh: Mesh, vertices, limit: float, s: np.ndarray | None = None) -> float:
    """The smallest distance between two of ``vertices`` in the metric of :func:`scaled_edge_graph`
    (inf when no pair is within ``limit``)."""
    v = np.asarray(list(vertices), np.int64)
    if v.size < 2:
        return float("inf")
    D = csg.dijkstra(scaled_edge_graph(mesh, s), directed=False, indices=v, limit=limit)[:, v]
    np.fill_diagonal(D, np.inf)
    return float(D.min())


def space_cones(mesh: Mesh, sing: dict, h: float, s: np.ndarray | None = None):
    """Cancel or move cones nearer than ``h`` to each other (module docstring) in one metric.
    Returns (cones, pairs removed, cones moved)."""
    sing = dict(sing)
    G = scaled_edge_graph(mesh, s)
    removed = moved = 0
    for _ in range(4 * len(sing) + 1):
        v = np.array(sorted(sing), np.int64)
        if v.size < 2:
            break
        D = csg.dijkstra(G, directed=False, indices=v, limit=h)[:, v]
        np.fill_diagonal(D, np.inf)
        i, j = np.unravel_index(int(np.argmin(D)), D.shape)
        if not np.isfinite(D[i, j]) or D[i, j] >= h:
            break
        a, b = int(v[i]), int(v[j])
        if sing[a] == -sing[b]:
            del sing[a], sing[b]
            removed += 1
            continue
        d_others = csg.dijkstra(G, directed=False, indices=v[v != b], min_only=True)
        d_self = csg.dijkstra(G, directed=False, indices=b)
        ok = (d_others >= h) & ~mesh.is_boundary_vertex & np.isfinite(d_self)
        if not ok.any():
            break
        c = int(np.flatnonzero(ok)[np.argmin(d_self[ok])])
        sing[c] = sing.pop(b)
        moved += 1
    return sing, removed, moved


def smoothest_field_cones(mesh: Mesh, h: float, scale_of=None):
    """The smoothest cross field's singularities spaced for a grid of edge length ``h`` (module
    docstring); ``scale_of(cones)`` → log-scale s (nV,) of the trivial connection with those
    cones (None: surface distances only).  Returns (cones, pairs removed, cones moved)."""
    from ..fields import field_indices
    from ..optimal import optimal_field

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorsionWarning)           # its Hodge-star choice: not ours to report
        u = optimal_field(mesh, n=4).u
    sing = field_indices(mesh, None, np.angle(u) / 4.0, n=4)
    sing, removed, moved = space_cones(mesh, sing, h)
    if scale_of is None:
        return sing, removed, moved
    for _ in range(ROUNDS):
        s = scale_of(sing)
        sing, r, mv = space_cones(mesh, sing, h, s)
        removed, moved = removed + r, moved + mv
        if r == 0 and mv == 0:
            break
    return sing, removed, moved
