"""Triangle meshes: loading, validation, topology and per-face geometry.

Conventions (stated once here, followed everywhere; paper Sec. 3.1, MATH.md §1)
------------------------------------------------------------------------------
* Faces ``F[f] = (a, b, c)`` are oriented counter-clockwise about the outward normal.
* Halfedge ``h = 3 f + c`` (``c`` in 0, 1, 2) runs from ``F[f, c]`` to ``F[f, (c + 1) % 3]``;
  the corner opposite it is ``(c + 2) % 3``.
* Edges are the unordered vertex pairs, sorted lexicographically by ``(min, max)`` (a mesh given
  by its gluing, :meth:`Mesh.from_lengths` with ``edges=``, keeps the ids it was given: a
  Δ-complex may join two vertices by two edges).  Each edge
  ``e = (i, j)`` is *oriented* like the first halfedge (lowest ``h``) that contains it, so its
  **left face** ``L`` (which contains the halfedge ``i → j``) always exists; the **right face**
  ``R`` contains ``j → i`` and is ``-1`` on boundary edges.  ``mesh.E`` lists ``(i, j)`` in that
  order and orientation, and every per-edge array of the library uses it.
* The dual edge ``*e`` runs from ``R`` to ``L``: counter-clockwise around the tail ``i``.
* Face frame: ``e1`` along the face's first edge ``F[f,0] → F[f,1]``, ``e2 = n × e1``.
* Angles are in radians.
* Metric: a mesh is embedded (``Mesh(V, F)``) or given by its edge lengths alone
  (:meth:`Mesh.from_lengths`, no positions).  Every intrinsic quantity comes from the lengths;
  an embedded mesh keeps its vector formulas for angles and areas (more accurate on caps) unless
  its metric was mollified (zero-area faces, Sharp & Crane 2020), see :mod:`torsion.metric`.
* Scale: lengths, areas and angles are computed on the positions rescaled by an exact power of
  two (``mesh.scale``, which rounds nothing) and scaled back, so they are the same at every
  extent in :data:`torsion.validation.EXTENT_RANGE` (1e-100 .. 1e100).

Several connected components are supported: every quantity is local or solved per component.
Array checks and repairs: :mod:`torsion.validation`; file formats: :mod:`torsion.readers`.

Why this file is long: it is the one ``Mesh`` class and the topology every module reads from it
(one sort of the halfedge keys → edges, incidences, components, the vertex-fan check, per-face
geometry); the vectorised fast paths of the set-up (components on the sorted vertex graph, the
fan check by pointer jumping) sit beside the properties they compute rather than in a module of
their own that would only be imported here.
"""

from __future__ import annotations

import os
import warnings
import weakref
from functools import cached_property
from typing import NamedTuple

import igl
import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from . import metric
from ._checks import check_index
from .errors import InputError, MeshError, TorsionWarning
from .readers import mesh_path, read_mesh_file
from .validation import REPAIR_HINT, ElementNames, check_lengths, validate, validate_lengths

__all__ = ["Mesh", "MeshComponent", "load_mesh", "as_mesh", "edges", "TorsionWarning"]


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------

def load_mesh(path, repair: bool = False) -> "Mesh":
    """Read an OBJ/OFF/PLY/STL/... triangle mesh and return a validated :class:`Mesh`.

    ``path``: str, bytes or os.PathLike.  Errors are :class:`~torsion.errors.MeshError` naming
    the file and, for text formats, the line; a refused mesh names its faces as the file numbers
    them (0-based face records, with their line).  Polygons are split into triangle fans
    (``mesh.face_map`` maps each triangle to its file face).  ``repair=True``: see :class:`Mesh`.
    """
    path = mesh_path(path)
    V, F, source = read_mesh_file(path)
    mesh = Mesh(V, F, repair=repair, name=os.path.basename(path), _source=source)
    mesh.notes[:0] = source.notes
    return mesh


class MeshComponent(NamedTuple):
    """One connected component of a mesh (:meth:`Mesh.component`)."""
    mesh: "Mesh"
    vertices: np.ndarray     #: (nV_c,) index in the parent mesh of each of the component's vertices
    faces: np.ndarray        #: (nF_c,) index in the parent mesh of each of the component's faces


def _vector_angle(e1, e2, out=None) -> np.ndarray:
    """atan2(|e1 × e2|, e1 · e2) of vectors given by their coordinate arrays e1 = (x1, y1, z1),
    e2 (the corner-angle formula of :attr:`Mesh.corner_angles`, in one fixed order of operations)."""
    (x1, y1, z1), (x2, y2, z2) = e1, e2
    cx, cy, cz = y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2
    return np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), x1 * x2 + y1 * y2 + z1 * z2, out=out)


class _Topology:
    """Edge and halfedge incidences built from one sort of the halfedge keys."""

    def __init__(self, nV: int, F: np.ndarray, repair: bool, notes: list, names: ElementNames):
        tail = F.ravel()                                   # halfedge h = 3f + c
        head = np.empty_like(F)                            # F[:, [1, 2, 0]] by slices (no gather)
        head[:, :2] = F[:, 1:]
        head[:, 2] = F[:, 0]
        head = head.ravel()
        lo = np.minimum(tail, head)
        hi = np.maximum(tail, head)
        key = lo * np.int64(nV) + hi
        order = np.argsort(key)
        ks = key[order]
        new = np.empty(len(ks), bool)
        new[0] = True
        np.not_equal(ks[1:], ks[:-1], out=new[1:])
        starts = np.flatnonzero(new)
        counts = np.diff(np.append(starts, len(ks)))
        if (counts > 2).any():
            g = int(np.flatnonzero(counts > 2)[0])
            h = order[starts[g]]
            faces = order[starts[g]:starts[g] + counts[g]] // 3
            n_bad = int((counts > 2).sum())
            raise MeshError(f"non-manifold edge {names.vertices((lo[h], hi[h]))}: shared by "
                            f"{int(counts[g])} faces ({names.faces(faces)}); {n_bad} such edges "
                            "(repair cannot fix this: remove or separate the extra faces)",
                            kind="non_manifold_edge", elements=np.array([[lo[h], hi[h]]]))
        nE = len(starts)
        he_edge = np.empty(len(ks), np.int64)
        he_edge[order] = np.cumsum(new) - 1
        two = counts == 2
        hL = order[starts].copy()
        hR = np.full(nE, -1, np.int64)
        other = order[starts[two] + 1]
        first = np.minimum(hL[two], other)          # orient each edge like its lowest halfedge
        hR[two] = np.maximum(hL[two], other)
        hL[two] = first
        # orientation consistency: the two halfedges of an interior edge run opposite ways
        same = two & (tail[hL] == tail[np.where(two, hR, 0)])
        if same.any():
            g = int(np.flatnonzero(same)[0])
            FF = _bfs_orient_majority(F)
            fixable = _orientation_consistent(FF)
            if fixable and repair:
                notes.append(f"re-oriented faces consistently ({int(same.sum())} edges were "
                             "inconsistent; repair=True)")
                raise _Reoriented(FF)
            i, j = int(tail[hL[g]]), int(head[hL[g]])
            vi, vj = names.vertex(i), names.vertex(j)
            if fixable:
                raise MeshError(f"inconsistent orientation at edge ({vi}, {vj}): "
                                f"{names.faces([hL[g] // 3, hR[g] // 3], ' and ')} both traverse it as {vi}->{vj} "
                                f"({int(same.sum())} such edges; {REPAIR_HINT} re-orients the faces)",
                                kind="inconsistent_orientation", elements=np.array([[i, j]]))
            C = _face_components(len(F), hL, hR)
            raise MeshError(f"non-orientable component {int(C[hL[g] // 3])} (e.g. a Moebius "
                            f"strip): no consistent orientation exists around edge ({vi}, {vj}), "
                            f"next to {names.face(hL[g] // 3)}",
                            kind="non_orientable", elements=np.array([int(C[hL[g] // 3])]))
        self.he_tail = tail
        self.he_head = head
        self.he_edge = he_edge
        self.edge_halfedges = np.stack([hL, hR], axis=1)
        E = np.stack([tail[hL], head[hL]], axis=1)
        self.E = E
        self.he_sign = np.where(hL[he_edge] == np.arange(len(tail)), 1.0, -1.0)   # +1: the edge's own halfedge
        fR = np.where(hR >= 0, hR // 3, -1)
        self.edge_faces = np.stack([hL // 3, fR], axis=1)
        self.nE = nE


class _GluedTopology(_Topology):
    """:class:`_Topology` of a Δ-complex given by its gluing: ``edges[f, c]`` is the edge of
    halfedge ``3f + c`` (two edges may join the same two vertices, an edge may be a loop).
    Edge e is oriented like its lower halfedge; the order of the edges is the order of the ids."""

    def __init__(self, nV: int, F: np.ndarray, edges: np.ndarray):
        tail = F.ravel()
        head = F[:, [1, 2, 0]].ravel()
        he_edge = edges.ravel().astype(np.int64)
        nE = int(he_edge.max()) + 1
        nH = len(he_edge)
        h = np.arange(nH, dtype=np.int64)
        counts = np.bincount(he_edge, minlength=nE)
        # each edge has one or two halfedges (validated): the lowest and the highest by two
        # scatters (the last write wins), no sort
        hL = np.empty(nE, np.int64)
        hL[he_edge[::-1]] = h[::-1]
        last = np.empty(nE, np.int64)
        last[he_edge] = h
        two = counts == 2
        hR = np.where(two, last, -1)
        # the two halfedges of an edge must run opposite ways
        hRs = np.where(two, hR, 0)
        bad = two & ~((tail[hL] == head[hRs]) & (head[hL] == tail[hRs]))
        if bad.any():
            e = int(np.flatnonzero(bad)[0])
            raise MeshError(f"edge {e} is glued inconsistently: halfedges {int(hL[e])} "
                            f"({int(tail[hL[e]])}->{int(head[hL[e]])}) and {int(hR[e])} "
                            f"({int(tail[hR[e]])}->{int(head[hR[e]])}) must run opposite ways",
                            kind="inconsistent_orientation", elements=np.array([e]))
        self.he_tail, self.he_head, self.he_edge = tail, head, he_edge
        self.edge_halfedges = np.stack([hL, hR], axis=1)
        self.E = np.stack([tail[hL], head[hL]], axis=1)
        self.he_sign = np.where(hL[he_edge] == np.arange(nH), 1.0, -1.0)
        self.edge_faces = np.stack([hL // 3, np.where(hR >= 0, hR // 3, -1)], axis=1)
        self.nE = nE


class _Reoriented(Exception):
    def __init__(self, F):
        self.F = F


def _bfs_orient_majority(F: np.ndarray) -> np.ndarray:
    """libigl's ``bfs_orient`` (consistent orientation per component, seeded at an arbitrary
    face), then each component flipped back if that reversed most of its faces: the input's
    majority orientation wins (a single reversed duplicate must not turn a sphere inside out)."""
    FF, C = igl.bfs_orient(F)
    FF = np.asarray(FF, np.int64)
    C = np.asarray(C, np.int64).ravel()
    # a face kept its orientation iff its (tail → head) of corner 0 appears among its halfedges
    a = F[:, 0][:, None]
    b = F[:, 1][:, None]
    kept = ((FF == a) & (np.roll(FF, -1, axis=1) == b)).any(axis=1)
    k = int(C.max()) + 1 if len(C) else 0
    flipped = np.bincount(C, weights=(~kept).astype(float), minlength=k)
    total = np.bincount(C, minlength=k)
    back = (2 * flipped > total)[C]
    flip = ~kept ^ back                      # keep the input's corner order, reverse the rest
    out = F.copy()
    out[flip] = F[flip][:, ::-1]
    return out


def _orientation_consistent(F) -> bool:
    tail = F.ravel()
    head = F[:, [1, 2, 0]].ravel()
    key = tail * np.int64(F.max() + 1) + head
    return len(np.unique(key)) == len(key)


def _face_components(nF: int, hL: np.ndarray, hR: np.ndarray) -> np.ndarray:
    """(nF,) component label of each face: faces linked across interior edges (scipy
    ``connected_components`` on the dual graph; labels in order of each component's first face)."""
    inner = hR >= 0
    a, b = hL[inner] // 3, hR[inner] // 3
    G = sp.csr_matrix((np.ones(len(a), np.int8), (a, b)), shape=(nF, nF))
    _, lab = csg.connected_components(G, directed=False)
    return lab.astype(np.int64)


class Mesh:
    """A validated, consistently oriented manifold triangle mesh with cached quantities.

    ``Mesh(V, F)`` validates its input (:func:`torsion.validation.validate`) and raises
    :class:`~torsion.errors.MeshError` naming the problem and the element, in the input's own
    numbering: V or F of the wrong kind or shape, faces that are not triangles, NaN/inf
    coordinates, indices out of range, faces repeating a vertex, duplicate faces (either
    orientation), an extent outside 1e-100..1e100, zero-area faces, non-manifold edges and
    vertices, inconsistent orientation, and non-orientable components.  Unreferenced vertices
    are dropped with a :class:`TorsionWarning`.

    ``repair=True`` fixes what has one right fix and lists it in ``mesh.notes``: faces repeating
    a vertex and zero-area faces are removed, duplicate faces are removed (the first of each
    kept; both faces of a back-to-back pair whose single face would leave a non-manifold edge, a
    fin), the orientation is made consistent per component, and a non-manifold vertex is split
    into one vertex per fan of faces.  Non-manifold edges and non-orientable components are
    refused with or without it.  ``mesh.vertex_map`` / ``mesh.face_map`` map the mesh's vertices
    and faces to the input's.

    Every attribute is computed on first use and cached; the mesh is immutable.
    """

    def __init__(self, V, F, repair: bool = False, name: str | None = None, mollify: bool = True,
                 _source=None):
        self.name = name or "mesh"
        val = validate(V, F, repair, source=_source, mollify=mollify)
        V, F, notes, names = val.V, val.F, val.notes, val.names
        geometry = val.geometry
        self.notes = notes
        self.n_input_vertices = val.n_input_vertices
        self.extent = val.extent
        self.scale = val.scale          # exact power of two: V * scale has extent ≈ 1
        topo, F, reoriented = _topology(len(V), F, repair, notes, names)
        if reoriented:
            geometry = {}                  # corners were permuted: recompute lengths lazily
        nm_fans = _vertex_fans(len(V), F, topo)
        if nm_fans is not None:
            bad = nm_fans[0]
            if not repair:
                v = int(bad[0])
                raise MeshError(f"non-manifold vertex {names.vertex(v)}: its faces form more than one fan "
                                f"({len(bad)} such vertices; {REPAIR_HINT} splits each into one vertex per fan)",
                                kind="non_manifold_vertex",
                                elements=np.array([names.vertex(x) for x in bad]))
            V, F, vmap = _split_fans(V, F, nm_fans)
            base = names.vertex_map if names.vertex_map is not None else np.arange(len(vmap))
            names.vertex_map = base[np.minimum(vmap, len(base) - 1)] if len(base) else vmap
            notes.append(f"split {len(bad)} non-manifold vertices into one vertex per fan (repair=True)")
            topo, F, _ = _topology(len(V), F, repair, notes, names)
        self._V = np.ascontiguousarray(V)
        self._nV = len(self._V)
        self.F = np.ascontiguousarray(F)
        self.__dict__.update(geometry)     # face areas and halfedge lengths from the validation
        self._V.flags.writeable = False
        self.F.flags.writeable = False
        self._topo = topo
        self._names = names
        #: δ added to every edge length by mollification (Sharp & Crane 2020); 0 when not mollified
        self.mollified_by = 0.0
        if val.degenerate is not None:
            self._mollify(val.degenerate)
        self.vertex_map = (np.arange(self.nV) if names.vertex_map is None else names.vertex_map).astype(np.int64)
        self.face_map = (np.arange(self.nF) if names.face_map is None else names.face_map).astype(np.int64)
        if _source is not None and _source.file_face is not None:
            self.face_map = np.asarray(_source.file_face, np.int64)[self.face_map]
        self.vertex_map.flags.writeable = False
        self.face_map.flags.writeable = False
        #: input vertices no face uses (dropped); split fan copies do not count
        self.n_dropped_vertices = (0 if names.vertex_map is None else
                                   int(self.n_input_vertices - len(np.unique(self.vertex_map))))
        # plain-array calls with this mesh's own (read-only) arrays reuse this object while it lives
        _RECENT.insert(0, weakref.ref(self))
        del _RECENT[4:]

    def _mollify(self, degenerate: np.ndarray) -> None:
        """Give the zero-area faces ``degenerate`` (a mask) a valid metric: every edge length
        + δ (:func:`torsion.metric.mollify`); angles and areas then come from the lengths."""
        L, delta = metric.mollify(self.he_lengths * self.scale, mean_length=self.mean_edge_length * self.scale)
        self.__dict__["he_lengths"] = L / self.scale
        for k in ("edge_lengths", "mean_edge_length", "face_areas", "corner_angles"):
            self.__dict__.pop(k, None)
        self.mollified_by = delta / self.scale
        self.degenerate_faces = np.flatnonzero(degenerate)
        first = self._names.face(int(self.degenerate_faces[0]))
        msg = (f"mollified the metric of {len(self.degenerate_faces)} zero-area faces (first: {first}): "
               f"every edge length + {self.mollified_by:.3g} ({metric.MOLLIFY_FACTOR:g} of the mean edge "
               "length; Sharp & Crane 2020); no vertex moved")
        self.notes.append(msg)
        warnings.warn(msg, TorsionWarning, stacklevel=4)

    @classmethod
    def from_lengths(cls, F, lengths, *, edges=None, name: str | None = None, _manifold: bool = False) -> "Mesh":
        """A mesh given by its metric alone: faces and one length per edge, no positions.

        ``F`` (nF, 3) faces, consistently oriented.  ``edges``: None (the edges are the vertex
        pairs, ordered as :func:`edges` orders them) or (nF, 3) ids, ``edges[f, c]`` the edge of
        halfedge c of face f (``F[f,c] → F[f,c+1]``), each id on one (boundary) or two
        halfedges running opposite ways — the gluing of a Δ-complex, where two edges may join
        the same vertices (intrinsic triangulations; self-loops are refused).  ``lengths``:
        (nE,) one per edge (the order of ``mesh.E``: the ids when ``edges`` is given), or
        (nF, 3) per halfedge as :attr:`he_lengths`.  Every face must satisfy the strict triangle
        inequality (:func:`torsion.metric.mollify` makes it so).

        Every intrinsic quantity — angles, areas, cotan weights, the duals of Eq. 10, η, α^LC,
        holonomy, Laplacians, trivial connections — works as on an embedded mesh; the
        extrinsic ones (:attr:`V`, normals, frames in 3-D, pictures) raise a :class:`MeshError`
        of kind ``"no_positions"``.  Angles and areas come from the lengths by Kahan's stable
        formulas (:mod:`torsion.metric`)."""
        val = validate_lengths(F, lengths, edges)
        self = cls.__new__(cls)
        self.name = name or "metric mesh"
        self.notes = []
        names = ElementNames()
        F = val.F
        if val.edges is None:
            topo = _Topology(val.nV, F, False, self.notes, names)
        else:
            topo = _GluedTopology(val.nV, F, val.edges)
        # (``_manifold``: the caller's edge flips kept every vertex a single fan — skip the check)
        if not _manifold and _vertex_fans(val.nV, F, topo) is not None:
            bad = _vertex_fans(val.nV, F, topo)[0]
            raise MeshError(f"non-manifold vertex {int(bad[0])}: its faces form more than one fan "
                            f"({len(bad)} such vertices)", kind="non_manifold_vertex", elements=bad)
        L, scale = check_lengths(val.lengths, topo.he_edge, topo.nE, len(F))
        self._V = None
        self._nV = val.nV
        self.F = np.ascontiguousarray(F)
        self.F.flags.writeable = False
        self._topo = topo
        self._names = names
        self.scale = scale
        L.flags.writeable = False
        self.__dict__["he_lengths"] = L
        self.extent = float(L.max())
        self.n_input_vertices = val.nV
        self.vertex_map = np.arange(val.nV, dtype=np.int64)
        self.face_map = np.arange(len(F), dtype=np.int64)
        self.vertex_map.flags.writeable = False
        self.face_map.flags.writeable = False
        self.n_dropped_vertices = 0
        self.mollified_by = 0.0
        return self

    @property
    def V(self) -> np.ndarray:
        """(nV, 3) vertex positions; a :class:`MeshError` (kind ``"no_positions"``) for a mesh
        built from edge lengths (:meth:`from_lengths`)."""
        if self._V is None:
            raise MeshError(f"{self.name!r} has no vertex positions (it was built from edge lengths): "
                            "this needs an embedded mesh", kind="no_positions")
        return self._V

    @property
    def has_positions(self) -> bool:
        """False for a mesh built from edge lengths alone (:meth:`from_lengths`)."""
        return self._V is not None

    @property
    def is_metric(self) -> bool:
        """True when angles and areas come from the edge lengths (:mod:`torsion.metric`): a mesh
        built from lengths, or an embedded mesh whose metric was mollified."""
        return self._V is None or self.mollified_by > 0.0

    def describe_face(self, f) -> str:
        """``"face 17"`` (or ``"face 17 (line 42)"`` for a file) in the input's own numbering."""
        return self._names.face(f)

    # ---------------------------------------------------------------- counts and topology
    @property
    def nV(self) -> int:
        return self._nV

    @property
    def nF(self) -> int:
        return len(self.F)

    @property
    def nE(self) -> int:
        return self._topo.nE

    @property
    def E(self) -> np.ndarray:
        """(nE, 2) oriented edges ``(i, j)``; see the module docstring for order and orientation."""
        return self._topo.E

    @property
    def edge_faces(self) -> np.ndarray:
        """(nE, 2) ``[L, R]``: left face (contains i→j) and right face (j→i, -1 on the boundary)."""
        return self._topo.edge_faces

    @property
    def edge_halfedges(self) -> np.ndarray:
        """(nE, 2) ``[hL, hR]`` halfedge indices of each edge in its left / right face (-1)."""
        return self._topo.edge_halfedges

    @property
    def he_edge(self) -> np.ndarray:
        """(3 nF,) edge of halfedge ``h = 3f + c``."""
        return self._topo.he_edge

    @property
    def he_sign(self) -> np.ndarray:
        """(3 nF,) +1 where the halfedge runs along its edge's orientation (its face is L), else -1."""
        return self._topo.he_sign

    @property
    def he_tail(self) -> np.ndarray:
        return self._topo.he_tail

    @property
    def he_head(self) -> np.ndarray:
        return self._topo.he_head

    @cached_property
    def is_boundary_edge(self) -> np.ndarray:
        return self.edge_faces[:, 1] < 0

    @cached_property
    def is_boundary_vertex(self) -> np.ndarray:
        b = np.zeros(self.nV, bool)
        b[self.E[self.is_boundary_edge].ravel()] = True
        return b

    @cached_property
    def interior_vertices(self) -> np.ndarray:
        return np.flatnonzero(~self.is_boundary_vertex)

    @cached_property
    def corners_by_vertex(self):
        """(order, starts): the corners 3f + c (halfedge slots, tail ``F[f, c]``) grouped by
        vertex in increasing corner order — vertex v's are ``order[starts[v]:starts[v + 1]]``
        ((3 nF,) and (nV + 1,))."""
        x = self.F.ravel()
        order = np.argsort(x, kind="stable")
        starts = np.zeros(self.nV + 1, np.int64)
        np.cumsum(np.bincount(x, minlength=self.nV), out=starts[1:])
        return order, starts

    @cached_property
    def boundary_loops(self) -> list:
        """Boundary loops as arrays of vertex indices (libigl ``boundary_loop_all``)."""
        if not self.is_boundary_edge.any():
            return []
        if isinstance(self._topo, _GluedTopology):
            return _glued_boundary_loops(self)
        return [np.asarray(l, dtype=np.int64) for l in igl.boundary_loop_all(self.F)]

    @cached_property
    def face_components(self) -> np.ndarray:
        """(nF,) connected-component label of each face (faces linked across interior edges),
        labels in order of each component's first face.

        Computed on the vertex graph (no sparse conversion where its edges are sorted, as those of
        ``Mesh(V, F)`` are; the edges of an intrinsic triangulation's Δ-complex are not, and are
        sorted first): in a mesh without non-manifold vertices two faces are edge-connected exactly
        when they are vertex-connected."""
        n = self.nV
        E = self.E
        lo, hi = np.minimum(E[:, 0], E[:, 1]), np.maximum(E[:, 0], E[:, 1])
        if lo.size and np.any(lo[1:] < lo[:-1]):            # CSR rows need the edges by their lower end
            order = np.argsort(lo, kind="stable")
            lo, hi = lo[order], hi[order]
        indptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(lo, minlength=n), out=indptr[1:])
        G = sp.csr_matrix((np.ones(len(lo), np.int8), hi, indptr), shape=(n, n))
        k, vlab = csg.connected_components(G, directed=False)
        lab = vlab[self.F[:, 0]].astype(np.int64)
        if k > 1:                                           # relabel by each component's first face
            first = np.full(k, self.nF, np.int64)
            np.minimum.at(first, lab, np.arange(self.nF))
            rank = np.empty(k, np.int64)
            rank[np.argsort(first)] = np.arange(k)
            lab = rank[lab]
        return lab

    @cached_property
    def n_components(self) -> int:
        return int(self.face_components.max()) + 1

    @cached_property
    def vertex_components(self) -> np.ndarray:
        c = np.empty(self.nV, np.int64)
        c[self.F.ravel()] = np.repeat(self.face_components, 3)
        return c

    def vertex_component_means(self, x) -> np.ndarray:
        """(nV,) the mean of the vertex values ``x`` over each vertex's connected component (the
        constant part that a Neumann or closed-surface Poisson right-hand side must not have);
        for ``x`` of shape (nV, k), the same for each column."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 2:
            # each column summed as one contiguous row (pairwise, as a 1-D array): its mean does not
            # depend on the other columns
            rows = np.ascontiguousarray(x.T)
            if self.n_components == 1:
                return np.broadcast_to(rows.mean(axis=1), x.shape)
            return np.stack([self.vertex_component_means(r) for r in rows], axis=1) if len(rows) else np.zeros_like(x)
        if self.n_components == 1:
            return np.full(self.nV, x.mean())
        comp = self.vertex_components
        sums = np.bincount(comp, weights=x, minlength=self.n_components)
        return (sums / np.bincount(comp, minlength=self.n_components))[comp]

    @cached_property
    def edge_components(self) -> np.ndarray:
        return self.face_components[self.edge_faces[:, 0]]

    @cached_property
    def euler_characteristic(self) -> int:
        """χ = V − E + F (summed over components)."""
        return int(self.nV - self.nE + self.nF)

    @cached_property
    def component_euler(self) -> np.ndarray:
        """χ of each connected component."""
        k = self.n_components
        return (np.bincount(self.vertex_components, minlength=k)
                - np.bincount(self.edge_components, minlength=k)
                + np.bincount(self.face_components, minlength=k)).astype(np.int64)

    @cached_property
    def component_boundary_loops(self) -> np.ndarray:
        k = self.n_components
        counts = np.zeros(k, np.int64)
        for loop in self.boundary_loops:
            counts[self.vertex_components[loop[0]]] += 1
        return counts

    @cached_property
    def component_genus(self) -> np.ndarray:
        """Genus of each component: (2 − χ − b) / 2 with b its number of boundary loops."""
        return (2 - self.component_euler - self.component_boundary_loops) // 2

    def component(self, i) -> "MeshComponent":
        """Connected component ``i`` (labels of :attr:`face_components`; ``vertex_components[v]``
        is the component of vertex v) as its own :class:`Mesh`, with the maps back:
        ``(mesh, vertices, faces)``, ``vertices[k]`` / ``faces[k]`` the index in this mesh of the
        component's vertex / face k (both increasing, so the orders are kept)."""
        i = check_index(i, self.n_components, "component", "component")
        faces = np.flatnonzero(self.face_components == i)
        vertices = np.flatnonzero(self.vertex_components == i)
        new = np.full(self.nV, -1, np.int64)
        new[vertices] = np.arange(len(vertices))
        name = f"{self.name} (component {i})"
        if self.has_positions and not self.is_metric:
            sub = Mesh(self.V[vertices], new[self.F[faces]], name=name)
        else:
            he = self.he_edge.reshape(-1, 3)[faces]
            ids, glue = np.unique(he, return_inverse=True)
            sub = Mesh.from_lengths(new[self.F[faces]], self.edge_lengths[ids], edges=glue.reshape(-1, 3), name=name)
        return MeshComponent(sub, vertices, faces)

    @property
    def genus(self) -> int:
        """Total genus (sum over components)."""
        return int(self.component_genus.sum())

    @property
    def is_closed(self) -> bool:
        return not bool(self.is_boundary_edge.any())

    # ---------------------------------------------------------------- geometry
    @cached_property
    def _Vn(self) -> np.ndarray:
        """Positions times :attr:`scale` (an exact power of two): extent ≈ 1, no rounding."""
        return self.V * self.scale

    @cached_property
    def _face_cross(self):
        """Cross products of the first two halfedges on the normalised positions (extent ≈ 1)."""
        V, F = self._Vn, self.F
        return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])

    @cached_property
    def face_areas(self) -> np.ndarray:
        """(nF,) face areas: from the cross product on an embedded mesh, from the three edge
        lengths by Kahan's Heron (:func:`torsion.metric.double_areas`) on a metric one."""
        if self.is_metric:
            return 0.5 * metric.double_areas(self.he_lengths * self.scale) / (self.scale * self.scale)
        return 0.5 * np.linalg.norm(self._face_cross, axis=1) / (self.scale * self.scale)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(nF, 3) unit normals.  A zero-area face (kept by mollification) has none of its own: it
        takes the normalised sum of its edge-neighbours' cross products, else of every face at its
        vertices, else a unit vector perpendicular to its longest edge, else +z."""
        c = self._face_cross
        nrm = np.linalg.norm(c, axis=1)
        flat = ~(nrm > 1e-300)
        if flat.any():
            c = c.copy()
            f = np.flatnonzero(flat)
            ef = self.edge_faces
            own = np.repeat(np.arange(self.nF), 3)
            g = np.where(ef[self.he_edge, 0] == own, ef[self.he_edge, 1], ef[self.he_edge, 0]).reshape(-1, 3)[f]
            c[f] = np.where((g >= 0)[:, :, None], self._face_cross[np.maximum(g, 0)], 0.0).sum(axis=1)
            still = f[~(np.linalg.norm(c[f], axis=1) > 1e-300)]
            if len(still):                                       # every face at its three vertices
                vsum = np.stack([np.bincount(self.F.ravel(), weights=np.repeat(self._face_cross[:, d], 3),
                                             minlength=self.nV) for d in range(3)], axis=1)
                c[still] = vsum[self.F[still]].sum(axis=1)
                still = still[~(np.linalg.norm(c[still], axis=1) > 1e-300)]
            if len(still):                                       # perpendicular to the longest edge
                h = self.he_vectors[still] * self.scale
                d = h[np.arange(len(still)), np.argmax(np.linalg.norm(h, axis=2), axis=1)]
                c[still] = np.cross(d, np.eye(3)[np.argmin(np.abs(d), axis=1)])
                still = still[~(np.linalg.norm(c[still], axis=1) > 1e-300)]
            c[still] = (0.0, 0.0, 1.0)
            nrm = np.linalg.norm(c, axis=1)
        return c / nrm[:, None]

    @cached_property
    def frames(self) -> tuple[np.ndarray, np.ndarray]:
        """Face frames ``(e1, e2)``, each (nF, 3): e1 along ``F[f,0]→F[f,1]``, e2 = n × e1.

        A mollified zero-area face whose first edge has zero length in 3-D takes its longest
        edge's direction for e1, or any direction in its fallback tangent plane when it collapsed
        to a point (its 3-D vectors are then approximate: it has no tangent plane)."""
        V, F = self._Vn, self.F
        e1 = V[F[:, 1]] - V[F[:, 0]]
        n = self.face_normals
        if self.mollified_by > 0.0:
            h = self.he_vectors * self.scale
            k = np.argmax(np.linalg.norm(h, axis=2), axis=1)
            short = ~(np.linalg.norm(e1, axis=1) > 0)
            e1[short] = h[np.flatnonzero(short), k[short]]
            e1 -= (e1 * n).sum(axis=1)[:, None] * n                  # in the (fallback) tangent plane
            none = ~(np.linalg.norm(e1, axis=1) > 1e-300)            # a face collapsed to a point
            if none.any():
                e1[none] = np.cross(n[none], np.eye(3)[np.argmin(np.abs(n[none]), axis=1)])
        e1 /= np.linalg.norm(e1, axis=1)[:, None]
        e2 = np.cross(n, e1)
        return e1, e2

    @cached_property
    def face_barycenters(self) -> np.ndarray:
        return self.V[self.F].mean(axis=1)

    @cached_property
    def he_vectors(self) -> np.ndarray:
        """(nF, 3, 3) halfedge vectors: ``[f, c] = V[F[f,c+1]] − V[F[f,c]]``."""
        P = self.V[self.F]
        return P[:, [1, 2, 0]] - P

    @cached_property
    def he_lengths(self) -> np.ndarray:
        """(nF, 3) length of halfedge c of face f (libigl ``edge_lengths``, reordered)."""
        return np.asarray(igl.edge_lengths(self._Vn, self.F))[:, [2, 0, 1]] / self.scale

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """(nE,) edge lengths."""
        return self.he_lengths.ravel()[self.edge_halfedges[:, 0]]

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """(nF, 3) interior angle at corner ``F[f, c]``.

        On a metric mesh (:attr:`is_metric`) from the edge lengths by Kahan's formula
        (:func:`torsion.metric.corner_angles`).  On an embedded mesh from the positions, which is
        more accurate on caps (an angle near π moves by up to ~1e-12 relative when its lengths are
        rounded): θ = atan2(|e1 × e2|, e1 · e2) with e1, e2
        the edge vectors from F[f, c] to F[f, c+1] and F[f, c−1], on the normalised positions;
        libigl's ``internal_angles`` to round-off where acos is accurate, and accurate near 0 and
        π too.  (A form from the squared lengths, atan2(4A, a² + b² − c²), loses digits to the
        cancellation in a² + b² − c² on slivers — 1e-8 rad — and put 85 of 10,000 fuzz meshes
        past the trivial connection's 1e-10 rad contract.)"""
        return self.corner_angles_of(slice(None))

    def corner_angles_of(self, faces) -> np.ndarray:
        """(k, 3) :attr:`corner_angles` of the faces ``faces`` only (an index array or a slice), by
        the same formula, bit for bit (from the cache when it is filled)."""
        if "corner_angles" in self.__dict__:
            return self.__dict__["corner_angles"][faces]
        if self.is_metric:
            return metric.corner_angles(self.he_lengths[faces] * self.scale)
        if not isinstance(faces, slice) and len(faces) < 64:
            # a few faces (a vertex's fan): the same products and sums in the same order, on
            # (k, 3) blocks per coordinate (no transposed copy of every position)
            P = self._Vn[self.F[faces]]
            e1, e2 = P[:, [1, 2, 0]] - P, P[:, [2, 0, 1]] - P
            return _vector_angle(np.moveaxis(e1, 2, 0), np.moveaxis(e2, 2, 0))
        Vt, FT = np.ascontiguousarray(self._Vn.T), np.ascontiguousarray(self.F[faces].T)
        # corner positions, (3, nF) each, gathered one coordinate at a time so that every row is
        # contiguous (strided (nF, 3) columns made the arithmetic below 1.4–2× slower at 40–82k faces)
        P = [np.stack([Vt[k][FT[c]] for k in range(3)]) for c in range(3)]
        out = np.empty(FT.shape)
        for c in range(3):                                      # three corners, vectorised over faces
            _vector_angle(P[(c + 1) % 3] - P[c], P[(c + 2) % 3] - P[c], out=out[c])
        return np.ascontiguousarray(out.T)

    @cached_property
    def he_angles(self) -> np.ndarray:
        """(nF, 3) angle of halfedge vector c in its face's frame (halfedge 0 has angle 0).

        Obtained from the corner angles: halfedge 1 has angle π − θ1, halfedge 2 has angle
        π + θ0 (measured counter-clockwise from e1 in a CCW face).
        """
        th = self.corner_angles
        out = np.zeros_like(th)
        out[:, 1] = np.pi - th[:, 1]
        out[:, 2] = -(np.pi - th[:, 0])
        return out

    @cached_property
    def angle_sums(self) -> np.ndarray:
        """Φ_i: sum of the corner angles at each vertex."""
        return np.bincount(self.F.ravel(), weights=self.corner_angles.ravel(), minlength=self.nV)

    @cached_property
    def angle_defect(self) -> np.ndarray:
        """K_i = 2π − Φ_i at interior vertices; 0 at boundary vertices (see MATH.md §2).

        The geodesic curvature π − Φ_i of boundary vertices is :attr:`boundary_turning`.
        """
        K = 2.0 * np.pi - self.angle_sums
        K[self.is_boundary_vertex] = 0.0
        return K

    @cached_property
    def boundary_turning(self) -> np.ndarray:
        """π − Φ_i at boundary vertices (discrete geodesic curvature), 0 elsewhere."""
        k = np.zeros(self.nV)
        b = self.is_boundary_vertex
        k[b] = np.pi - self.angle_sums[b]
        return k

    def edge_path_distances(self, sources) -> np.ndarray:
        """(k, nV) lengths of the shortest edge paths from each vertex of ``sources`` (Dijkstra on
        the edge graph; inf off the source's component): an upper bound of the geodesic
        distance, for estimates where a metric mesh has no positions to measure."""
        i, j = self.E.T
        key = np.minimum(i, j) * np.int64(self.nV) + np.maximum(i, j)
        order = np.lexsort((self.edge_lengths, key))          # parallel edges: the shortest first
        keep = order[np.r_[True, key[order][1:] != key[order][:-1]]]
        G = sp.csr_matrix((self.edge_lengths[keep], (i[keep], j[keep])), shape=(self.nV, self.nV))
        return np.atleast_2d(csg.dijkstra(G, directed=False, indices=np.atleast_1d(sources)))

    @cached_property
    def mean_edge_length(self) -> float:
        return float(self.edge_lengths.mean())

    def summary(self) -> dict:
        """Counts, topology and triangle quality, as printed by ``torsion info``."""
        ang = np.degrees(self.corner_angles)
        return {
            "name": self.name,
            "vertices": self.nV, "edges": self.nE, "faces": self.nF,
            "euler_characteristic": self.euler_characteristic,
            "genus": self.genus,
            "boundary_loops": len(self.boundary_loops),
            "components": self.n_components,
            "min_angle_deg": float(ang.min()), "max_angle_deg": float(ang.max()),
            "obtuse_faces_fraction": float((ang.max(axis=1) > 90.0).mean()),
            "notes": list(self.notes),
        }

    def __repr__(self) -> str:
        return (f"Mesh({self.name!r}: V={self.nV}, E={self.nE}, F={self.nF}, χ={self.euler_characteristic}, "
                f"genus={self.genus}, boundary loops={len(self.boundary_loops)}, components={self.n_components})")


def _glued_boundary_loops(mesh: "Mesh") -> list:
    """Boundary loops of a Δ-complex from its halfedges.  Each boundary vertex of a manifold mesh
    has exactly one outgoing boundary halfedge, so "the boundary halfedge leaving my head" is a
    permutation of the boundary halfedges; its cycles are the loops.  Each loop starts at its
    lowest-numbered halfedge, loops in the order of their starts; positions along each loop by
    list ranking (pointer jumping, ⌈log2 length⌉ vectorised passes)."""
    hL, hR = mesh.edge_halfedges.T
    b = np.sort(hL[hR < 0])                              # boundary halfedges (faces on their left)
    n = len(b)
    tail, head = mesh.he_tail[b], mesh.he_head[b]
    at = np.full(mesh.nV, -1, np.int64)
    at[tail] = np.arange(n)
    succ = at[head]
    G = sp.csr_matrix((np.ones(n, np.int8), (np.arange(n), succ)), shape=(n, n))
    k, lab = csg.connected_components(G, directed=True, connection="strong")
    first = np.full(k, n, np.int64)
    np.minimum.at(first, lab, np.arange(n))
    # cut each cycle before its first halfedge, then rank: distance to the cycle's last halfedge
    last = succ == first[lab]
    nxt = np.where(last, np.arange(n), succ)
    dist = np.where(last, 0, 1)                          # invariant: dist[i] = steps from i to nxt[i]
    while not np.array_equal(nxt[nxt], nxt):
        dist = dist + dist[nxt]
        nxt = nxt[nxt]
    size = np.bincount(lab, minlength=k)
    pos = size[lab] - 1 - dist
    by_start = np.argsort(first)
    rank = np.empty(k, np.int64)
    rank[by_start] = np.arange(k)
    order = np.lexsort((pos, rank[lab]))
    splits = np.cumsum(size[by_start])[:-1]
    return [tail[o].astype(np.int64) for o in np.split(order, splits)]


def _topology(nV: int, F: np.ndarray, repair: bool, notes: list, names: ElementNames):
    """(_Topology, F, re-oriented?): with ``repair`` an inconsistent orientation is fixed by
    libigl's ``bfs_orient`` (per component) and the topology rebuilt once."""
    try:
        return _Topology(nV, F, repair, notes, names), F, False
    except _Reoriented as r:
        F = np.ascontiguousarray(r.F, dtype=np.int64)
        return _Topology(nV, F, repair, notes, names), F, True


def _single_fans(nV: int, F: np.ndarray, topo: "_Topology") -> bool:
    """True when every vertex's corners form one fan — checked without a graph search.

    Corner k = 3f + c (at F[f, c]) has a counter-clockwise neighbour σ(k) = next(twin(k)) at the
    same vertex (none across the boundary).  Give each vertex one root corner (its boundary
    corner if it has one, else any of its corners), let every other corner point to σ(k), and
    jump pointers (p ← p∘p, ⌈log2 degree⌉ passes): the corners form one fan iff every corner
    reaches its vertex's root and no vertex has two boundary corners.  (A second fan either
    brings a second boundary corner or closes a cycle that never reaches the root.)"""
    nH = 3 * len(F)
    hL, hR = topo.edge_halfedges.T
    e = topo.he_edge
    h = np.arange(nH, dtype=np.int64)
    tw = np.where(hL[e] == h, hR[e], hL[e])
    vert = F.ravel()
    bnd = tw < 0
    if np.bincount(vert[bnd], minlength=nV).max(initial=0) > 1:
        return False
    root = np.empty(nV, np.int64)
    root[vert] = h                      # any corner of an interior vertex will do as its root
    root[vert[bnd]] = h[bnd]            # a boundary vertex's fan starts at its boundary corner
    twc = np.where(bnd, 0, tw)
    p = np.where(bnd, h, twc - twc % 3 + (twc % 3 + 1) % 3)
    p[root] = root
    for _ in range(int(np.ceil(np.log2(max(nH, 2)))) + 1):
        q = p[p]
        if np.array_equal(q, p):
            break
        p = q
    return bool(np.array_equal(p, root[vert]))


def _vertex_fans(nV: int, F: np.ndarray, topo: "_Topology"):
    """None if every vertex's faces form a single fan (one edge-connected piece); else
    ``(bad vertices, corner fan labels, number of fans)``.

    Corners (h = 3f + c, at vertex F[f, c]) at the same vertex are linked across each interior
    edge; a vertex is manifold iff its corners form one connected component
    (:func:`_single_fans` decides the common case without the graph search).
    """
    if _single_fans(nV, F, topo):
        return None
    hL, hR = topo.edge_halfedges.T
    inner = hR >= 0
    hL, hR = hL[inner], hR[inner]
    nxt = lambda h: 3 * (h // 3) + (h % 3 + 1) % 3
    a = np.concatenate([hL, nxt(hL)])
    b = np.concatenate([nxt(hR), hR])
    nC = 3 * len(F)
    G = sp.csr_matrix((np.ones(len(a), np.int8), (a, b)), shape=(nC, nC))
    n_comp, labels = csg.connected_components(G, directed=False)
    if n_comp == nV:
        return None
    corner_vertex = F.ravel()
    fan_vertex = np.full(n_comp, -1, np.int64)
    fan_vertex[labels] = corner_vertex       # any corner's vertex (all corners of a fan share it)
    fans = np.bincount(fan_vertex, minlength=nV)
    bad = np.flatnonzero(fans > 1)
    return bad, labels, fan_vertex


def _split_fans(V, F, fans):
    """Give every fan but the first (lowest label) of each non-manifold vertex its own copy of
    the vertex.  Returns (V, F, vertex map new → old)."""
    _, labels, fan_vertex = fans
    nV = len(V)
    primary = np.full(nV, np.iinfo(np.int64).max, np.int64)
    np.minimum.at(primary, fan_vertex, np.arange(len(fan_vertex)))
    extra = np.flatnonzero(primary[fan_vertex] != np.arange(len(fan_vertex)))
    new_id = np.full(len(fan_vertex), -1, np.int64)
    new_id[extra] = nV + np.arange(len(extra))
    Fl = F.ravel().copy()
    moved = new_id[labels] >= 0
    Fl[moved] = new_id[labels[moved]]
    vmap = np.concatenate([np.arange(nV), fan_vertex[extra]])
    return np.vstack([V, V[fan_vertex[extra]]]), Fl.reshape(-1, 3), vmap


def as_mesh(V, F=None) -> Mesh:
    """Return ``V`` if it is already a :class:`Mesh`, else ``Mesh(V, F)``.

    Plain-array entry points call this; the last mesh built from the same arrays is reused so
    that ``torsion.hinge(V, F)`` followed by ``torsion.levi_civita(V, F)`` validates once.
    """
    if isinstance(V, Mesh):
        return V
    if F is None:
        raise InputError("expected a Mesh, or the two arrays (V, F): the faces F are missing")
    return _cached_mesh(V, F)


#: weak references to the last four meshes built from (V, F), newest first: a plain-array call
#: with a living mesh's own arrays reuses it (no reference here keeps a mesh alive)
_RECENT: list = []
#: the one mesh built by a plain-array call, keyed by private copies of its arrays (the caller
#: may mutate them): the only mesh the library itself keeps alive, until the next such call
_CACHE: list = []


def _cached_mesh(V, F) -> Mesh:
    Va = np.asarray(V)
    Fa = np.asarray(F)
    keyed = [(m._V, m.F, m) for m in (r() for r in _RECENT) if m is not None and m._V is not None] + _CACHE
    for (v, f, m) in keyed:
        if v is V and f is F:
            return m
        if (v.shape == Va.shape and f.shape == Fa.shape and v.dtype == Va.dtype
                and f.dtype == Fa.dtype and np.array_equal(v, Va) and np.array_equal(f, Fa)):
            return m
    m = Mesh(V, F)
    _CACHE[:] = [(Va.copy(), Fa.copy(), m)]
    return m


def edges(V, F) -> np.ndarray:
    """E×2 oriented edges ``(i, j)`` in the order every per-edge array of torsion uses."""
    return as_mesh(V, F).E.copy()
