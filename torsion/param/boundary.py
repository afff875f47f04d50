"""Boundary-aligned integer-grid maps: every boundary edge on an isoline (libigl MIQ, QuadCover,
Directional; Bommes, Zimmer & Kobbelt 2009, Sec. 4 "boundary alignment").

With a cross field aligned to the boundary, the map's Jacobian (e^{s}/h) R(θ)ᵀ sends a boundary
edge parallel to the field X (or to JX) onto a u-line (or v-line).  The seamless and the
integer-grid solve impose it exactly:

* **axis** of a boundary edge e (face f, direction angle φ_e in f's frame): the coordinate the
  field keeps constant along it, c_e = 1 (v) if |cos(φ_e − θ_f)| ≥ |sin(φ_e − θ_f)| (the edge
  runs along X, u varies), else c_e = 0 (u) — in the chart of f.
* **segments**: maximal runs of boundary edges with one axis and one chart (two consecutive
  edges share the wedge at their common vertex); one unknown b per segment, and the constraint
  (uv_w)_c = b at both ends of every edge of the segment (w the corner's wedge).  In the integer
  stage every b is an integer candidate like the seam translations (:mod:`torsion.param.integer`):
  the boundary loops become unions of integer isolines.
* **boundary cones**: where the axis changes, the boundary turns by a quarter turn relative to
  the field.  The index of a boundary vertex i (quarter turns) is the boundary's turning relative
  to the field, κ_i = π − Φ_i + hol_i(α − η) (:meth:`torsion.connection.Connection.boundary_turning`),
  corrected by the field's misalignment ε_e = φ_e − θ_f wrapped to (−π/4, π/4] on the two
  boundary edges at i,

      k_i = round((κ_i + ε_in − ε_out) / (π/2))          (an integer up to round-off),

  so that Σ_loop k_i = (2/π) Σ_loop κ_i and Poincaré–Hopf with boundary reads
  Σ_interior k/4 + Σ_boundary k/4 = χ.  A convex right-angled corner has k = +1 (valence 2 in
  the quad mesh), a concave one k = −1 (valence 4), a regular boundary vertex k = 0 (valence 3):
  boundary valence 3 − k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from ..connection import Connection
from ..mesh import Mesh

__all__ = ["BoundaryIsolines", "boundary_isolines", "boundary_indices", "boundary_residual",
           "MODES", "QUARTER"]

QUARTER = 0.5 * np.pi
MODES = ("aligned", "free")


@dataclass
class BoundaryIsolines:
    """Boundary edges ``edges`` (b,), their halfedge in their face ``halfedge`` (b,), axis ``axis``
    (b,) in {0: u, 1: v} constant along them in that face's chart, and ``segment`` (b,) in
    0..n_segments − 1 (module docstring)."""

    edges: np.ndarray
    halfedge: np.ndarray
    axis: np.ndarray
    segment: np.ndarray
    n_segments: int


def _nxt(h):
    return 3 * (h // 3) + (h % 3 + 1) % 3


def edge_misalignment(mesh: Mesh, theta: np.ndarray, halfedge: np.ndarray):
    """(φ − θ, its wrap to (−π/4, π/4]) for the boundary halfedges (face frames)."""
    phi = mesh.he_angles.ravel()[halfedge] - theta[halfedge // 3]
    eps = phi - QUARTER * np.round(phi / QUARTER)
    return phi, eps


def boundary_isolines(mesh: Mesh, theta: np.ndarray, wedge: np.ndarray) -> BoundaryIsolines:
    """Axes and segments of the boundary edges (module docstring) for the combed field ``theta``
    (nF,) and the wedges ``wedge`` (nF, 3) of the cut (:class:`torsion.param.cut.Cut`)."""
    e = np.flatnonzero(mesh.is_boundary_edge)
    h = mesh.edge_halfedges[e, 0]                      # the face's own halfedge i → j
    phi, _ = edge_misalignment(mesh, theta, h)
    axis = (np.abs(np.cos(phi)) >= np.abs(np.sin(phi))).astype(np.int64)
    w = wedge.ravel()
    i, j = mesh.F.ravel()[h], mesh.F.ravel()[_nxt(h)]
    out = np.full(mesh.nV, -1, np.int64)               # boundary edge (position in e) leaving each vertex
    out[i] = np.arange(e.size)
    nx = out[j]
    link = (w[_nxt(h)] == w[h[nx]]) & (axis == axis[nx])
    a = np.flatnonzero(link)
    G = sp.csr_matrix((np.ones(a.size), (a, nx[a])), shape=(e.size, e.size))
    nseg, seg = csg.connected_components(G, directed=False) if e.size else (0, np.zeros(0, np.int64))
    return BoundaryIsolines(e, h, axis, seg.astype(np.int64), int(nseg))


def boundary_indices(mesh: Mesh, alpha: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(nV,) int: the index k_i (quarter turns) of every boundary vertex relative to the cross
    field parallel for ``alpha`` with combed angles ``theta`` (module docstring); 0 inside."""
    k = np.zeros(mesh.nV, np.int64)
    e = np.flatnonzero(mesh.is_boundary_edge)
    if e.size == 0:
        return k
    h = mesh.edge_halfedges[e, 0]
    _, eps = edge_misalignment(mesh, theta, h)
    i, j = mesh.F.ravel()[h], mesh.F.ravel()[_nxt(h)]
    eps_out = np.zeros(mesh.nV)
    eps_in = np.zeros(mesh.nV)
    eps_out[i] = eps
    eps_in[j] = eps
    kappa = Connection(mesh, alpha).boundary_turning()
    b = np.flatnonzero(mesh.is_boundary_vertex)
    k[b] = np.round((kappa[b] + eps_in[b] - eps_out[b]) / QUARTER).astype(np.int64)
    return k


def boundary_residual(mesh: Mesh, uv: np.ndarray, iso: BoundaryIsolines, integer: bool) -> float:
    """max over the boundary edges of |x_i − x_j| of the constant coordinate x = uv[·, c] at its two
    ends, and (``integer``) of the distance of x to the nearest integer (grid units)."""
    if iso.edges.size == 0:
        return 0.0
    h = iso.halfedge
    f, ci, cj = h // 3, h % 3, _nxt(h) % 3
    xi = uv[f, ci, iso.axis]
    xj = uv[f, cj, iso.axis]
    r = float(np.abs(xi - xj).max())
    if integer:
        r = max(r, float(np.abs(xi - np.round(xi)).max()))
    return r
