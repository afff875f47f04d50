"""The Δ-complex of an intrinsic triangulation as flat halfedge arrays.

An intrinsic triangulation is a Δ-complex, not a simplicial complex: two edges may join the same
two vertices, an edge may be a loop (i, i), a face may be (i, i, j), and a face may be glued to
itself along one of its edges.  So nothing here is keyed by vertex pairs; everything is keyed by
**halfedge slots**, as in :mod:`torsion.mesh`:

* slot ``h = 3 f + c`` is halfedge c of face f, from ``F[f, c]`` to ``F[f, (c + 1) % 3]``;
  its face's corner c sits at its tail, the corner opposite it is ``(c + 2) % 3``;
* ``he_edge[h]`` is the edge id of slot h; ``ea[e]``, ``eb[e]`` are the two slots of edge e
  (``eb = −1`` on the boundary), in no particular order;
* the twin of h is the other slot of its edge; ``next(h) = 3f + (c + 1) % 3``.

:class:`HalfedgeArrays` holds these arrays and the edge lengths; it is what the flips mutate
(:mod:`torsion.intrinsic.flips`) and what the tracer walks (:mod:`torsion.intrinsic.trace`).
(One-dimensional arrays throughout: numpy gathers from 1-D arrays are several times faster
than row gathers from (n, 2) or (n, 3) arrays, and the flips are made of gathers.)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..mesh import Mesh

__all__ = ["HalfedgeArrays", "next_slot", "prev_slot", "slot_tables"]


def next_slot(h):
    """The next halfedge slot in the same face: 3f + (c + 1) % 3."""
    h = np.asarray(h)
    return h + _NEXT_STEP[h - 3 * (h // 3)]


def prev_slot(h):
    """The previous halfedge slot in the same face: 3f + (c + 2) % 3 (also the corner opposite h)."""
    h = np.asarray(h)
    return h + _PREV_STEP[h - 3 * (h // 3)]


_NEXT_STEP = np.array([1, 1, -2])
_PREV_STEP = np.array([2, -1, -1])


@lru_cache(maxsize=2)
def slot_tables(nF: int):
    """(next, prev) slot tables of length 3 nF (a gather from them is ~10× faster than the
    modular arithmetic of :func:`next_slot` on large arrays); read-only, the last two sizes
    kept (a triangulation, its flips, signposts and layouts ask for the same size several times)."""
    base = 3 * np.arange(nF)[:, None]
    got = (base + np.array([1, 2, 0])).ravel(), (base + np.array([2, 0, 1])).ravel()
    for a in got:
        a.flags.writeable = False
    return got


@dataclass
class HalfedgeArrays:
    """Faces, slot → edge, edge → slots and edge lengths of a (Δ-complex) triangulation."""

    F: np.ndarray          #: (nF, 3) vertex of each corner (tail of each slot)
    he_edge: np.ndarray    #: (3 nF,) edge id of each slot
    ea: np.ndarray         #: (nE,) one slot of each edge
    eb: np.ndarray         #: (nE,) the other slot (−1 on the boundary)
    lengths: np.ndarray    #: (nE,) edge lengths
    nV: int

    @classmethod
    def from_mesh(cls, mesh: Mesh, lengths=None) -> "HalfedgeArrays":
        """The arrays of ``mesh`` (copies, so that flips do not touch the mesh); ``lengths``
        (nE,) replaces the mesh's edge lengths (e.g. mollified ones)."""
        L = mesh.edge_lengths if lengths is None else lengths
        eh = mesh.edge_halfedges
        return cls(F=np.array(mesh.F, np.int64), he_edge=np.array(mesh.he_edge, np.int64),
                   ea=np.ascontiguousarray(eh[:, 0], np.int64), eb=np.ascontiguousarray(eh[:, 1], np.int64),
                   lengths=np.array(L, float), nV=mesh.nV)

    def copy(self) -> "HalfedgeArrays":
        return HalfedgeArrays(self.F.copy(), self.he_edge.copy(), self.ea.copy(), self.eb.copy(),
                              self.lengths.copy(), self.nV)

    @property
    def nF(self) -> int:
        return len(self.F)

    @property
    def nE(self) -> int:
        return len(self.ea)

    @property
    def edge_he(self) -> np.ndarray:
        """(nE, 2) the two slots of each edge."""
        return np.stack([self.ea, self.eb], axis=1)

    def twin(self) -> np.ndarray:
        """(3 nF,) the other slot of each slot's edge (−1 across the boundary)."""
        h = np.arange(3 * self.nF)
        a = self.ea[self.he_edge]
        return np.where(a == h, self.eb[self.he_edge], a)

    def he_lengths(self) -> np.ndarray:
        """(nF, 3) length of each slot."""
        return self.lengths[self.he_edge].reshape(-1, 3)

    def edge_own_slot(self) -> np.ndarray:
        """(nE,) the lower-numbered slot of each edge (the one ``mesh.E`` is oriented along)."""
        return np.where((self.eb >= 0) & (self.eb < self.ea), self.eb, self.ea)

    def edge_vertices(self) -> np.ndarray:
        """(nE, 2) (tail, head) of each edge's lower-numbered slot — the orientation of
        ``mesh.E`` on a mesh built from these arrays (``Mesh.from_lengths(..., edges=...)``)."""
        lo = self.edge_own_slot()
        Ff = self.F.ravel()
        return np.stack([Ff[lo], Ff[next_slot(lo)]], axis=1)
