"""The intrinsic Delaunay triangulation of a surface mesh, with its correspondence to the input.

``intrinsic_delaunay(V, F=None, mollify=True)`` (V may be a :class:`~torsion.mesh.Mesh`):

1. **mollify** the input edge lengths (Sharp & Crane 2020; :mod:`~torsion.intrinsic.mollify`):
   ℓ ← ℓ + δ so that every face has triangle-inequality margin ε = 1e-6 × mean edge length;
2. **flip** to intrinsic Delaunay with signposts (Sharp, Soliman & Crane 2019;
   :mod:`~torsion.intrinsic.flips`) — on a Δ-complex, in vectorised rounds;
3. keep the **correspondence**: every intrinsic halfedge's signpost φ ∈ [0, Θ_i) is the polar angle
   of its direction at its tail *in the input's angular coordinate*, measured counter-clockwise
   from the input mesh's reference halfedge of the vertex (lowest outgoing halfedge, the
   outgoing boundary halfedge at a boundary vertex), in radians, not rescaled: the input's
   vertex tangent spaces (``torsion.laplacian``) use the rescaled angle φ · 2π/Θ_i (π/Θ_i on the
   boundary).

The *input surface* that the intrinsic triangulation retriangulates is the input mesh with the
mollified lengths (δ = 0, i.e. identical, unless some face had margin below ε); points on it are
given by barycentric coordinates in input faces, and their 3-D positions are those barycentric
combinations of the input's vertex positions.

Correspondence (all vectorised; rays advance together face by face, :mod:`~torsion.intrinsic.trace`):

* :meth:`IntrinsicTriangulation.trace_edges` — every intrinsic edge as a path over the input;
* :meth:`~IntrinsicTriangulation.locate` (input points → intrinsic face, barycentric, rotation of
  tangent angles between the face frames) and :meth:`~IntrinsicTriangulation.locate_on_input`
  (the reverse), by tracing from the nearest corner's vertex of the point's face;
* :meth:`~IntrinsicTriangulation.vertex_vectors_to_input` / ``_from_input`` — a rotation per vertex;
* :meth:`~IntrinsicTriangulation.edge_form_from_input` — a primal 1-form integrated (Whitney) along
  the traced paths.

``refine_boundary=True`` (:mod:`~torsion.intrinsic.refine`) also splits the boundary edges opposite
an obtuse angle: the triangulation then has more vertices than the input (the input's first,
then the inserted ones, each on an input boundary edge: :attr:`~IntrinsicTriangulation.inserted_edge`,
``inserted_t``, ``vertex_points``).  The edges are then traced over the *subdivided input* (the
input faces cut at the inserted points, which shares every vertex with the triangulation) and
the traces, located points and frame rotations are carried to the input faces by barycentric
coordinates; ``vertex_rotation`` covers the input's vertices only (an inserted vertex has no
input tangent space).

Why this file is long: it is the one :class:`IntrinsicTriangulation` class — construction, the
edge traces, point location both ways, vertex vectors and 1-forms — which all read the same
layouts and (with boundary refinement) the same subdivided input; split, each half would reach
into the other's private state.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .. import dec
from ..errors import InputError, TorsionWarning
from ..mesh import Mesh, as_mesh
from ..metric import double_areas
from .flips import DELAUNAY_TOL, FlipState
from .halfedges import HalfedgeArrays, next_slot
from .lengths import corner_tan_half
from .mollify import check_triangle_inequality, mollify_lengths
from .refine import encroached_boundary_edges, refine_boundary as _refine
from .signposts import polar_angles, reference_halfedges, wrap_angle
from .trace import Layout

__all__ = ["intrinsic_delaunay", "IntrinsicTriangulation", "TracedEdges", "Located"]

TWO_PI = 2.0 * np.pi


class Located(NamedTuple):
    """Points located on the other triangulation: ``face`` (n,), ``bary`` (n, 3) and ``rotation``
    (n,): the angle to add to a tangent vector's angle in the source face's frame to get its
    angle in the target face's frame (radians, in (−π, π]); ``ok`` (n,) False where a trace
    failed (it left through the boundary)."""
    face: np.ndarray
    bary: np.ndarray
    rotation: np.ndarray
    ok: np.ndarray


@dataclass
class TracedEdges:
    """Every intrinsic edge as a path over the input surface (:meth:`IntrinsicTriangulation.trace_edges`).

    Edge e runs from ``E[e, 0]`` to ``E[e, 1]`` (the intrinsic mesh's edge orientation) and
    crosses the input edges ``crossing_edge[offsets[e]:offsets[e+1]]`` at the parameters
    ``crossing_t`` (0 at the input edge's tail ``input.E[., 0]``, 1 at its head), in order.  Its
    pieces, one per input face it passes through (``offsets[e] + e`` … ``offsets[e+1] + e``), are
    ``piece_face`` with barycentric end points ``piece_from`` / ``piece_to``; an edge that is an
    input edge (never flipped) is one piece along that edge.  ``nodes`` (3-D polyline points:
    tail, crossings, head; ``node_offsets``) when the input has positions.  ``end_error``: the
    distance (same units as the lengths) between where each trace ends and its head vertex;
    ``angle_error``: the difference (radians) between the direction it arrives in and the
    reversed signpost of its twin — the standard signpost consistency check.  ``traced``: the
    edges actually traced (flipped at least once)."""

    E: np.ndarray
    offsets: np.ndarray
    crossing_edge: np.ndarray
    crossing_t: np.ndarray
    piece_face: np.ndarray
    piece_from: np.ndarray
    piece_to: np.ndarray
    end_error: np.ndarray
    angle_error: np.ndarray
    traced: np.ndarray
    nodes: np.ndarray | None = None

    @property
    def piece_offsets(self) -> np.ndarray:
        return self.offsets + np.arange(len(self.offsets))

    @property
    def node_offsets(self) -> np.ndarray:
        return self.offsets + 2 * np.arange(len(self.offsets))

    def polyline(self, e: int) -> np.ndarray:
        """(k, 3) the 3-D polyline of intrinsic edge ``e``."""
        if self.nodes is None:
            raise InputError("the input mesh has no vertex positions: no 3-D polylines")
        o = self.node_offsets
        return self.nodes[o[e]:o[e + 1]]

    def curve_network(self, edges=None):
        """(nodes (n, 3), segments (m, 2)) of the polylines of ``edges`` (default: all), for
        ``torsion.render.Figure.curve``."""
        if self.nodes is None:
            raise InputError("the input mesh has no vertex positions: no 3-D polylines")
        o = self.node_offsets
        sel = np.arange(len(o) - 1) if edges is None else np.asarray(edges, np.int64)
        counts = o[sel + 1] - o[sel]
        idx = np.repeat(o[sel], counts) + (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts))
        nodes = self.nodes[idx]
        starts = np.cumsum(counts) - counts
        seg_counts = counts - 1
        a = np.repeat(starts, seg_counts) + (np.arange(seg_counts.sum())
                                             - np.repeat(np.cumsum(seg_counts) - seg_counts, seg_counts))
        return nodes, np.stack([a, a + 1], axis=1)


def _input_mesh(V, F, mollify: bool) -> Mesh:
    if isinstance(V, Mesh):
        if F is not None:
            raise InputError("intrinsic_delaunay(mesh): F must be None when V is a Mesh")
        return V
    if F is None:
        raise InputError("expected a Mesh, or the two arrays (V, F): the faces F are missing")
    if mollify:
        with warnings.catch_warnings():           # the mollification is reported in .mollified_by
            warnings.simplefilter("ignore", TorsionWarning)
            return as_mesh(V, F)
    return Mesh(V, F, mollify=False)


def intrinsic_delaunay(V, F=None, mollify: bool = True, *, self_loops: bool = False,
                       refine_boundary: bool = False, max_inserted: int | None = None) -> "IntrinsicTriangulation":
    """The intrinsic Delaunay triangulation of the mesh (V, F) (or of the :class:`Mesh` V), with
    signposts; ``mollify`` (default) first lengthens every edge by δ so that each face has
    triangle-inequality margin 1e-6 × mean edge length (``False``: a face violating the strict
    triangle inequality is a :class:`~torsion.MeshError` ``degenerate_face``).  ``self_loops``:
    allow the flips that make an edge from a vertex to itself (spiky meshes need them to become
    Delaunay; ``Mesh.from_lengths`` refuses such edges, so ``.mesh`` then raises); by default
    those edges are left unflipped (:attr:`IntrinsicTriangulation.unflipped`, ``is_delaunay``
    False).  ``refine_boundary``: also split every boundary edge whose opposite angle is obtuse at
    its midpoint and re-flip, until none is (:mod:`~torsion.intrinsic.refine`; then every
    circumcentric dual edge area is ≥ 0, boundary edges too); the triangulation then has
    ``nV_input + n_inserted`` vertices, the input's first, and the inserted ones lie on input
    boundary edges (:attr:`IntrinsicTriangulation.inserted_edge`, ``inserted_t``).  ``max_inserted``
    caps the insertions (default max(64, 4 × the boundary edges); a
    :class:`~torsion.TorsionWarning` says when it stopped with encroached edges left).  See the
    module docstring for the conventions."""
    return IntrinsicTriangulation(_input_mesh(V, F, mollify), mollify=mollify, self_loops=self_loops,
                                  refine_boundary=refine_boundary, max_inserted=max_inserted)


#: a boundary refinement whose triangles' total area differs from the unrefined one's by more than
#: this (relative) is abandoned: splits and flips preserve area exactly, so the difference is the
#: round-off of near-flat triangles, whose lengths no longer determine their shape (fuzz seed 50387:
#: one 4e-5° needle, 26 inserted vertices, 7e-6)
REFINE_AREA_TOL = 1e-9


#: a trace ends at its head within this fraction of max(the edge's length, the mean length)
TRACE_TOL = 1e-8


def _refinement_failure(st, ref, max_inserted, n_input: int, layout) -> str | None:
    """Why the boundary refinement ``ref`` of the flip state ``st`` is not kept (None: it is):
    the default cap stopped it — a corner that keeps encroaching is near-degenerate, and the
    traces of what it inserted there need not reach their heads (fuzz seeds 30342, 50227); its
    total area moved (:data:`REFINE_AREA_TOL`); or, within the cap and with the area kept, a
    flipped edge of a face around an inserted vertex, traced over ``layout`` (the subdivided
    input's), ends farther than :data:`TRACE_TOL` from its head (fuzz seed 70964: a 1e-8° corner
    by the boundary).  ``n_input``: the input's vertex count (inserted vertices come after)."""
    n = len(ref.inserted_edge)
    if ref.encroached_left and max_inserted is None:
        return (f"the boundary kept asking for splits ({n} inserted vertices in {ref.split_rounds} rounds, "
                f"{ref.encroached_left} boundary edges still opposite an obtuse angle: a near-degenerate corner)")
    if n:
        a0 = double_areas(st.tri.he_lengths()).sum()
        a1 = double_areas(ref.st.tri.he_lengths()).sum()
        if not abs(a1 - a0) <= REFINE_AREA_TOL * a0:
            return (f"the refined triangles' total area differs from the input's by {abs(a1 - a0) / a0:.1e} "
                    "of it (near-flat triangles by the boundary)")
        tri = ref.st.tri
        own = tri.edge_own_slot()
        Ff = tri.F.ravel()
        near = np.zeros(tri.nE, bool)
        near[tri.he_edge.reshape(-1, 3)[(tri.F >= n_input).any(axis=1)].ravel()] = True
        e = np.flatnonzero(near & ref.traced)
        if len(e):
            f0, c0, a0 = layout.corner_direction(Ff[own[e]], ref.st.phi[own[e]])
            tr = layout.trace(f0, tri.lengths[e], a0, corner=c0)
            _, _, err = _trace_ends(layout, tr, Ff[next_slot(own[e])])
            miss = int((~(err <= TRACE_TOL * np.maximum(tri.lengths.mean(), tri.lengths[e]))).sum())
            if miss:
                return (f"{miss} of the edges at its {n} inserted vertices do not reach their heads when traced "
                        "over the input (near-degenerate triangles by the boundary)")
    return None


def _trace_ends(layout, tr, head):
    """(has, k, err) of traces ``tr`` over ``layout`` meant to end at the vertices ``head``:
    whether the end face has the head as a corner, which corner, and the distance from the end
    point to it (inf where the face lacks it or the trace failed)."""
    is_head = layout.F[tr.face] == head[:, None]
    has = is_head.any(axis=1)
    k = np.argmax(is_head, axis=1)
    err = np.where(has & tr.ok, np.linalg.norm(layout.point(tr.face, tr.bary) - layout.P[tr.face, k], axis=1), np.inf)
    return has, k, err


def _sub_layout(sub) -> Layout:
    """The layout of the subdivided input ``sub`` (what a refined triangulation is traced over)."""
    return Layout(sub.tri.F, sub.tri.twin(), sub.tri.he_lengths(), sub.theta.reshape(-1, 3), sub.phi,
                  sub.Theta, sub.interior)


class IntrinsicTriangulation:
    """The intrinsic Delaunay triangulation of ``mesh`` (same vertices), with signposts
    (``IntrinsicTriangulation(mesh, mollify=True)`` is :func:`intrinsic_delaunay`).

    Arrays: ``F`` (nF, 3), ``edges`` (nF, 3) edge id of each halfedge slot, ``lengths`` (nE,),
    ``E`` (nE, 2) edge orientation (tail, head of the lower-numbered slot, as ``mesh.E``),
    ``signposts`` (nF, 3) polar angle at the tail of each slot in the input's angular coordinate
    (module docstring).  ``mesh``: the metric-only :class:`~torsion.mesh.Mesh` on these arrays.
    Counts: ``n_flips``, ``rounds``, ``mollified_by`` (δ), ``is_delaunay``, ``unflipped`` (the
    non-Delaunay edges left), ``n_loops_refused``; ``stats``.  ``vertex_rotation`` (nV,): the
    rotation of vertex tangent coordinates, intrinsic → input."""

    def __init__(self, mesh: Mesh, mollify: bool = True, *, self_loops: bool = False,
                 refine_boundary: bool = False, max_inserted: int | None = None):
        mesh = as_mesh(mesh)
        self.input = mesh
        L = np.array(mesh.edge_lengths, float)
        delta = float(mesh.mollified_by)        # Mesh(V, F) mollifies zero-area faces itself
        if mollify and delta == 0.0:
            L, delta = mollify_lengths(L, mesh.he_edge)
        elif not mollify:
            check_triangle_inequality(L, mesh.he_edge, mesh.describe_face)
        tri = HalfedgeArrays.from_mesh(mesh, L)
        t = corner_tan_half(tri.he_lengths())
        theta = 2.0 * np.arctan(t)
        Theta = np.bincount(tri.F.ravel(), weights=theta.ravel(), minlength=mesh.nV)
        interior = ~mesh.is_boundary_vertex
        phi = polar_angles(tri.F, tri.twin(), theta.ravel(), mesh.nV)
        st = FlipState(tri, phi, Theta, interior, tan_half=t, theta=theta,   # tri: copies of the mesh's arrays
                       self_loops=self_loops)
        st.flip_to_delaunay()
        self._sub = None                        # the subdivided input (refine_boundary), else None
        self._traced_mask = st.flipped
        self.n_inserted = 0
        self.split_rounds = 0
        self.inserted_edge = np.zeros(0, np.int64)
        self.inserted_t = np.zeros(0)
        ref = None
        if refine_boundary:
            ref = _refine(st, HalfedgeArrays.from_mesh(mesh, L), phi, theta, mesh.E, max_inserted=max_inserted)
            sub_layout = _sub_layout(ref.sub) if len(ref.inserted_edge) else None
            why = _refinement_failure(st, ref, max_inserted, mesh.nV, sub_layout)
            if why:
                warnings.warn(f"{mesh.name}: boundary refinement abandoned: {why}; the unrefined intrinsic Delaunay "
                              "triangulation is used (its boundary edges opposite an obtuse angle keep a negative "
                              "circumcentric dual area; max_inserted= keeps a partial refinement)", TorsionWarning,
                              stacklevel=3)
                ref = None
        if ref is not None:
            st = ref.st
            st.n_flips, st.rounds, st.n_loops_refused = ref.n_flips, ref.rounds, ref.n_loops_refused
            self.n_inserted = len(ref.inserted_edge)
            self.split_rounds = ref.split_rounds
            if self.n_inserted:
                self._sub = ref.sub
                self.__dict__["_base_layout"] = sub_layout        # built for the check: not twice
                self._traced_mask = ref.traced
                self._base_edge = ref.base_edge
                self.inserted_edge, self.inserted_t = ref.inserted_edge, ref.inserted_t
            Theta, interior = st.Theta, st.interior
            if ref.encroached_left:
                warnings.warn(f"{mesh.name}: boundary refinement stopped after {ref.split_rounds} rounds and "
                              f"{self.n_inserted} inserted vertices with {ref.encroached_left} boundary edges "
                              "still opposite an obtuse angle (raise max_inserted)", TorsionWarning, stacklevel=3)
        #: boundary edges opposite an obtuse angle (cot θ < −1e-12 (1 + |cot θ|)) left
        self.n_encroached = len(encroached_boundary_edges(st.tri, st.cot))
        self._tri = st.tri
        self.F = st.tri.F
        self.edges = st.tri.he_edge.reshape(-1, 3)
        self.lengths = st.tri.lengths
        self.signposts = st.phi.reshape(-1, 3)
        self._theta = st.theta.reshape(-1, 3)
        self.n_flips = int(st.n_flips)
        self.rounds = int(st.rounds)
        self.flipped = st.flipped
        #: non-Delaunay edges left unflipped (a self-loop refused, a self-glued face, a flip the
        #: floating-point triangle inequality refuses); empty when ``is_delaunay``
        self.unflipped = st.non_delaunay_edges()
        self.n_stuck = len(self.unflipped)
        self.n_loops_refused = int(st.n_loops_refused)
        self.mollified_by = float(delta)
        #: Θ_i of the (mollified) input, shared by both (π at an inserted boundary vertex)
        self.angle_sums = Theta
        self._interior = interior
        self._input_lengths = L
        self._input_theta = theta
        self._input_phi = phi
        self.is_delaunay = len(self.unflipped) == 0
        for a in (self.F, self.edges, self.lengths, self.signposts, self.flipped, self.unflipped,
                  self.inserted_edge, self.inserted_t):
            a.flags.writeable = False

    # ------------------------------------------------------------------ the metric-only mesh
    @cached_property
    def mesh(self) -> Mesh:
        """The intrinsic triangulation as a metric-only :class:`Mesh` (``Mesh.from_lengths``)."""
        name = f"{self.input.name} (intrinsic Delaunay)"
        # flips keep every vertex one fan of faces: the fan check of from_lengths is skipped
        return Mesh.from_lengths(self.F, self.lengths, edges=self.edges, name=name,
                                 _manifold=True)

    @property
    def nV(self) -> int:
        """Vertices of the triangulation: the input's, then the inserted ones (``refine_boundary``)."""
        return len(self.angle_sums)

    @property
    def needs_boundary_refinement(self) -> bool:
        """True when some boundary edge is opposite an obtuse angle (its circumcentric dual edge
        area is negative; ``refine_boundary=True`` splits it)."""
        return self.n_encroached > 0

    @property
    def refined(self) -> bool:
        """True when boundary refinement inserted vertices (then ``nV > input.nV``)."""
        return self._sub is not None

    @cached_property
    def vertex_points(self) -> np.ndarray:
        """(nV, 3) the positions on the input surface of the triangulation's vertices: the input's
        vertices, then the inserted ones on their input boundary edges."""
        m = self.input
        e, t = self.inserted_edge, self.inserted_t
        Vi = m.V[m.E[e, 0]] * (1.0 - t)[:, None] + m.V[m.E[e, 1]] * t[:, None]
        return np.concatenate([m.V, Vi])

    @cached_property
    def inserted_location(self):
        """(input face (k,), barycentric (k, 3)) of the inserted vertices on the input surface."""
        k = self.n_inserted
        if not k:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        sub = self._sub
        tail = sub.tri.F.ravel()
        h = np.full(self.nV, -1, np.int64)
        h[tail] = np.arange(len(tail))
        h = h[self.input.nV:]
        c = np.zeros((k, 3))
        c[np.arange(k), h % 3] = 1.0
        return sub.to_input(h // 3, c)

    @property
    def nF(self) -> int:
        return len(self.F)

    @property
    def nE(self) -> int:
        return len(self.lengths)

    @cached_property
    def E(self) -> np.ndarray:
        return self._tri.edge_vertices()

    @cached_property
    def stats(self) -> dict:
        key = np.sort(self.E, axis=1)
        multi = len(key) - len(np.unique(key, axis=0))
        return {"faces": self.nF, "edges": self.nE, "flips": self.n_flips, "rounds": self.rounds,
                "multi_edges": int(multi), "self_loops": int((self.E[:, 0] == self.E[:, 1]).sum()),
                "edges_flipped": int(self.flipped.sum()), "stuck": self.n_stuck,
                "loops_refused": self.n_loops_refused,
                "inserted_vertices": self.n_inserted, "split_rounds": self.split_rounds,
                "encroached_left": self.n_encroached,
                "mollified_by": self.mollified_by,
                "mollified_by_relative": self.mollified_by / float(self._input_lengths.mean()),
                "is_delaunay": self.is_delaunay, "delaunay_tolerance": DELAUNAY_TOL}

    def __repr__(self) -> str:
        return (f"IntrinsicTriangulation({self.input.name!r}: {self.nF} faces, {self.n_flips} flips in "
                f"{self.rounds} rounds, mollified by {self.mollified_by:.3g}, Delaunay={self.is_delaunay})")

    # ------------------------------------------------------------------ layouts
    @cached_property
    def _input_layout(self) -> Layout:
        m = self.input
        return Layout(m.F, _twin_of(m), self._input_lengths[m.he_edge].reshape(-1, 3), self._input_theta,
                      self._input_phi, self.angle_sums[:m.nV], self._interior[:m.nV])

    @cached_property
    def _base_layout(self) -> Layout:
        """The layout the edges are traced over: the input's, or the subdivided input's."""
        if self._sub is None:
            return self._input_layout
        return _sub_layout(self._sub)

    @cached_property
    def _sub_frame_offset(self) -> np.ndarray:
        """(nF_sub,) angle, in its input face's frame, of each sub-face's first halfedge."""
        sub = self._sub
        P = self._input_layout.P[sub.face_of]
        Q = np.einsum("nck,nkd->ncd", sub.corner_bary, P)
        d = Q[:, 1] - Q[:, 0]
        return np.arctan2(d[:, 1], d[:, 0])

    @cached_property
    def _intrinsic_layout(self) -> Layout:
        tri = self._tri
        return Layout(tri.F, tri.twin(), tri.he_lengths(), self._theta, self.signposts.ravel(),
                      self.angle_sums, self._interior)

    @cached_property
    def _patch_layouts(self) -> tuple[Layout, Layout, np.ndarray, np.ndarray]:
        """(input layout, intrinsic layout, input faces, intrinsic faces) of the changed faces
        only (not :attr:`unchanged_faces`): they cover the same part of the surface on both
        triangulations, so a point of a changed face is traced within it."""
        m, tri = self.input, self._tri
        fi = np.flatnonzero(~self.unchanged_faces) if self.nF == m.nF else np.arange(m.nF)
        ft = np.flatnonzero(~self.unchanged_faces)
        si, st = (3 * fi[:, None] + np.arange(3)).ravel(), (3 * ft[:, None] + np.arange(3)).ravel()
        eh = m.edge_halfedges
        src = Layout(m.F[fi], _slot_twins(m.he_edge, eh[:, 0], eh[:, 1], si),
                     self._input_lengths[m.he_edge[si]].reshape(-1, 3), self._input_theta[fi], self._input_phi[si],
                     self.angle_sums[:m.nV], self._interior[:m.nV], faces=(fi, 3 * m.nF))
        dst = Layout(tri.F[ft], _slot_twins(tri.he_edge, tri.ea, tri.eb, st), tri.lengths[tri.he_edge[st]].reshape(-1, 3),
                     self._theta[ft], self.signposts.ravel()[st], self.angle_sums, self._interior,
                     faces=(ft, 3 * self.nF))
        return src, dst, fi, ft

    # ------------------------------------------------------------------ edges over the input
    def trace_edges(self) -> TracedEdges:
        """Every intrinsic edge as a path over the input surface (computed once, cached)."""
        c = self.__dict__.get("_traced")
        if c is None:
            c = self.__dict__["_traced"] = self._trace_edges()
        return c

    def _trace_edges(self) -> TracedEdges:
        m, tri = self.input, self._tri
        lay = self._base_layout
        nE = self.nE
        own = tri.edge_own_slot()
        Ff = tri.F.ravel()
        tail, head = Ff[own], Ff[next_slot(own)]
        traced = np.flatnonzero(self._traced_mask)
        keep = np.flatnonzero(~self._traced_mask)
        # the base the edges run over: the input, or the subdivided input (refine_boundary)
        if self._sub is None:
            b_he, b_sign, bE, b_h0 = m.he_edge, m.he_sign, m.E, m.edge_halfedges[:, 0]
            kb = keep
        else:
            sub = self._sub
            b_he, b_sign, bE, b_h0 = sub.tri.he_edge, sub.he_sign(), sub.edge_vertices(), sub.tri.edge_own_slot()
            kb = self._base_edge[keep]
        # never-flipped edges are edges of the base (same id, or base_edge): one piece along it
        hin = b_h0[kb]
        same = bE[kb, 0] == tail[keep]
        f_keep, c_keep = hin // 3, hin % 3
        b_a = np.zeros((len(keep), 3))
        b_b = np.zeros((len(keep), 3))
        b_a[np.arange(len(keep)), c_keep] = 1.0
        b_b[np.arange(len(keep)), (c_keep + 1) % 3] = 1.0
        p_from_keep = np.where(same[:, None], b_a, b_b)
        p_to_keep = np.where(same[:, None], b_b, b_a)
        # traced edges: from the tail along the signpost, the edge's length
        phi = self.signposts.ravel()[own[traced]]
        f0, c0, a0 = lay.corner_direction(tail[traced], phi)
        tr = lay.trace(f0, tri.lengths[traced], a0, corner=c0, record=True)
        # end checks: the head is a corner of the end face, and the arrival direction
        end_f = tr.face
        has, k, end_err = _trace_ends(lay, tr, head[traced])
        back = lay.polar_angle(end_f, k, tr.angle + np.pi, clamp=False)
        twin_phi = self.signposts.ravel()[tri.twin()[own[traced]]]
        d = np.mod(back - twin_phi + np.pi, TWO_PI) - np.pi
        ang_err = np.where(has, np.abs(d), np.inf)
        # pieces: snap each trace's end onto its head vertex (exact for d0 u)
        pr = traced[tr.piece_ray]
        last = np.r_[tr.piece_ray[1:] != tr.piece_ray[:-1], True] if len(pr) else np.zeros(0, bool)
        p_to = tr.piece_to.copy()
        lr = tr.piece_ray[last]
        snap = np.zeros((int(last.sum()), 3))
        snap[np.arange(len(lr)), k[lr]] = 1.0
        p_to[last] = np.where(has[lr, None], snap, p_to[last])
        # assemble per edge (pieces of edge e contiguous, in order)
        n_pieces = np.ones(nE, np.int64)
        n_pieces[traced] = np.bincount(tr.piece_ray, minlength=len(traced))      # ≥ 1 each
        piece_off = np.zeros(nE + 1, np.int64)
        np.cumsum(n_pieces, out=piece_off[1:])
        P = int(piece_off[-1])
        piece_face = np.empty(P, np.int64)
        piece_from = np.empty((P, 3))
        piece_to = np.empty((P, 3))
        piece_face[piece_off[keep]] = f_keep
        piece_from[piece_off[keep]] = p_from_keep
        piece_to[piece_off[keep]] = p_to_keep
        counts = np.bincount(tr.piece_ray, minlength=len(traced))
        order_in_ray = np.arange(len(pr)) - (np.cumsum(counts) - counts)[tr.piece_ray]
        dst = piece_off[pr] + order_in_ray
        piece_face[dst] = tr.piece_face
        piece_from[dst] = tr.piece_from
        piece_to[dst] = p_to
        # crossings: every piece but the last of a traced edge ends on an input edge
        cross = tr.piece_exit >= 0
        ch = tr.piece_exit[cross]
        ce = b_he[ch]
        own_in = b_sign[ch] > 0
        ct = np.where(own_in, tr.piece_s[cross], 1.0 - tr.piece_s[cross])
        offsets = piece_off - np.arange(nE + 1)
        crossing_edge = np.empty(int(offsets[-1]), np.int64)
        crossing_t = np.empty(int(offsets[-1]))
        cdst = dst[cross] - pr[cross]
        crossing_edge[cdst] = ce
        crossing_t[cdst] = ct
        end_error = np.zeros(nE)
        end_error[traced] = end_err
        angle_error = np.zeros(nE)
        angle_error[traced] = ang_err
        if self._sub is not None:
            return self._traced_on_input(tail, head, offsets, crossing_edge, crossing_t, piece_face, piece_from,
                                         piece_to, end_error, angle_error, traced)
        nodes = None
        if m.has_positions:
            nodes = _trace_nodes(m.V, m, tail, head, offsets, cdst + 2 * pr[cross] + 1, ce, ct)
        E = np.stack([tail, head], axis=1)
        return TracedEdges(E=E, offsets=offsets, crossing_edge=crossing_edge, crossing_t=crossing_t,
                           piece_face=piece_face, piece_from=piece_from, piece_to=piece_to,
                           end_error=end_error, angle_error=angle_error, traced=traced, nodes=nodes)

    def _traced_on_input(self, tail, head, offsets, crossing_edge, crossing_t, piece_face, piece_from, piece_to,
                         end_error, angle_error, traced) -> TracedEdges:
        """Traces over the subdivided input → over the input: pieces in sub-faces of one input face
        merge (the crossings of the fan edges inside an input face drop), crossings of input edges
        are re-oriented along ``input.E``, barycentric coordinates move to the input faces."""
        m, sub, nE = self.input, self._sub, self.nE
        n_cross = np.diff(offsets)
        keep_c = crossing_edge < sub.n_input_edges                       # an input (interior) edge
        bE = sub.edge_vertices()
        ce = crossing_edge[keep_c]
        flip = bE[ce, 0] != m.E[ce, 0]
        ct = np.where(flip, 1.0 - crossing_t[keep_c], crossing_t[keep_c])
        edge_of_c = np.repeat(np.arange(nE), n_cross)
        new_off = np.zeros(nE + 1, np.int64)
        np.cumsum(np.bincount(edge_of_c[keep_c], minlength=nE), out=new_off[1:])
        # pieces: a new piece starts at each edge's first piece and after each kept crossing
        f_in, b_from = sub.to_input(piece_face, piece_from)
        _, b_to = sub.to_input(piece_face, piece_to)
        P = len(piece_face)
        piece_off = offsets + np.arange(nE + 1)
        start = np.zeros(P, bool)
        start[piece_off[:-1]] = True
        # the piece after crossing c of edge e is piece_off[e] + (c − offsets[e]) + 1
        after = np.arange(len(crossing_edge)) + edge_of_c + 1
        start[after[keep_c]] = True
        first = np.flatnonzero(start)
        last = np.r_[first[1:] - 1, P - 1] if P else first
        nodes = None
        if m.has_positions:
            nodes = _trace_nodes(self.vertex_points, m, tail, head, new_off,
                                 np.arange(len(ce)) + 2 * edge_of_c[keep_c] + 1, ce, ct)
        E = np.stack([tail, head], axis=1)
        return TracedEdges(E=E, offsets=new_off, crossing_edge=ce, crossing_t=ct, piece_face=f_in[first],
                           piece_from=b_from[first], piece_to=b_to[last], end_error=end_error,
                           angle_error=angle_error, traced=traced, nodes=nodes)

    # ------------------------------------------------------------------ points
    @cached_property
    def unchanged_faces(self) -> np.ndarray:
        """(nF,) bool: intrinsic face f *is* input face f — none of its edges was ever flipped
        (a flip rewrites the two faces beside the edge and marks the edge for good), with the same
        corners and edges in the same slots.  Its points are the same points, with the same
        barycentric coordinates and the same face frame (first edge from corner 0 to corner 1):
        :meth:`locate` answers them without tracing (3–5 % of the faces are changed on the
        benchmark meshes)."""
        m = self.input
        if self.nF != m.nF or self._sub is not None:
            return np.zeros(self.nF, bool)
        fl, same = self._traced_mask[self.edges], (self.F == m.F) & (self.edges == m.he_edge.reshape(-1, 3))
        return ~(fl[:, 0] | fl[:, 1] | fl[:, 2]) & same[:, 0] & same[:, 1] & same[:, 2]

    def locate(self, input_faces, barycentric) -> Located:
        """Input-surface points (input face, barycentric) → intrinsic (face, barycentric), and the
        rotation from the input face's frame to the intrinsic face's frame (:class:`Located`).
        One coordinate may be negative: a point of the face's plane beyond the opposite edge (the
        circumcentre of an obtuse face), reached by the straight line from that corner over the
        neighbouring faces (the frame rotation is then measured at that point along it).  With
        inserted vertices the points are first placed in the sub-faces of the subdivided input
        (:class:`~torsion.intrinsic.refine.SubdividedInput`) and traced from there; without, a
        point inside one of the :attr:`unchanged_faces` is itself (untraced) and the others are
        traced over the changed faces only (:func:`_transfer`)."""
        if self._sub is None:
            return _transfer(lambda: self._input_layout, lambda: self._intrinsic_layout, input_faces, barycentric,
                             self.input.nF, self.unchanged_faces, lambda: self._patch_layouts)
        f, b = _check_points(input_faces, barycentric, self.input.nF)
        g, bg = self._sub.from_input(f, b)
        loc = _transfer(self._base_layout, self._intrinsic_layout, g, bg, len(self._sub.face_of))
        return loc._replace(rotation=_wrap_pi(loc.rotation - self._sub_frame_offset[g]))

    def locate_on_input(self, faces, barycentric) -> Located:
        """Intrinsic-surface points (intrinsic face, barycentric) → input (face, barycentric), and
        the rotation from the intrinsic face's frame to the input face's frame; one coordinate may
        be negative, as in :meth:`locate`."""
        if self._sub is None:
            return _transfer(lambda: self._intrinsic_layout, lambda: self._input_layout, faces, barycentric, self.nF,
                             self.unchanged_faces, lambda: (lambda s, d, fs, fd: (d, s, fd, fs))(*self._patch_layouts))
        loc = _transfer(self._intrinsic_layout, self._base_layout, faces, barycentric, self.nF)
        f, b = self._sub.to_input(loc.face, loc.bary)
        return Located(f, b, _wrap_pi(loc.rotation + self._sub_frame_offset[loc.face]), loc.ok)

    def input_points(self, faces, barycentric) -> np.ndarray:
        """(n, 3) positions on the input surface of intrinsic points (intrinsic face, barycentric)."""
        loc = self.locate_on_input(faces, barycentric)
        return np.einsum("nk,nkd->nd", loc.bary, self.input.V[self.input.F[loc.face]])

    # ------------------------------------------------------------------ vertex tangent vectors
    @cached_property
    def vertex_rotation(self) -> np.ndarray:
        """(input.nV,) ψ_ref(i): the input's rescaled polar angle of the intrinsic mesh's reference
        direction at each input vertex; a vertex vector rotates by it from the intrinsic tangent
        coordinates to the input's (:meth:`vertex_vectors_to_input`).  Inserted vertices (which
        have no input tangent space) are not in it."""
        nv = self.input.nV
        phi = self.signposts.ravel()[self._reference_slots[:nv]]
        return self._input_rescaled(np.arange(nv), phi)

    @cached_property
    def _one_slot(self) -> np.ndarray:
        """(nV,) the lowest slot of T at each vertex (:func:`_one_slot_per_vertex`)."""
        return _one_slot_per_vertex(self._tri.F.ravel(), self._tri.nV)

    @cached_property
    def _reference_slots(self) -> np.ndarray:
        """(nV,) the reference slot of each vertex of T (:func:`.signposts.reference_halfedges`)."""
        tri = self._tri
        return reference_halfedges(tri.F, tri.twin(), self.nV)

    def vertex_rotation_at(self, vertices) -> np.ndarray:
        """:attr:`vertex_rotation` at ``vertices`` only (e.g. a log map's sources), without the
        input's trace layout and without per-mesh tables: the reference slots of T and the
        input, the input's corner angles and polar angles are computed on these vertices' fans
        alone, walked from one slot of each (:func:`_fan`, :func:`_mesh_polar_at`); the
        corner of each input fan that holds the signpost of T's reference halfedge is found
        among its slots, then the same rescaling.  O(fans) a call after one O(mesh) scatter per
        mesh.  Equal to ``vertex_rotation[vertices]`` bit for bit (tested)."""
        if "vertex_rotation" in self.__dict__:
            return self.vertex_rotation[np.asarray(vertices, np.int64)]
        v = np.atleast_1d(np.asarray(vertices, np.int64))
        uv, inv = np.unique(v, return_inverse=True)
        m = self.input
        tail = m.F.ravel()
        tri, one = self._tri, self._one_slot
        inner = self._interior[uv]                                     # T's reference: the lowest slot
        ref = one[uv]                                                  # inside, the twinless one on the boundary
        ref[~inner] = [_fan(tri.he_edge, tri.ea, tri.eb, int(one[x]))[0] for x in uv[~inner].tolist()]
        hs, q, psi_hs, th_hs, scale = _mesh_polar_at(m, uv)            # the input's fans at uv
        ph = self.signposts.ravel()[ref]                               # T's reference direction, φ
        off = ph[q] - self._input_phi[hs]
        th = self._input_theta.ravel()[hs]
        off = np.where(self._interior[tail[hs]], np.mod(off, self.angle_sums[tail[hs]]), off)
        ok = (off >= 0) & (off < th + 1e-12)
        score = np.where(ok, off, np.inf)
        best = np.full(len(uv), -1, np.int64)
        order = np.lexsort((score, q))                                 # per vertex, the smallest offset first
        first = np.flatnonzero(np.r_[True, q[order][1:] != q[order][:-1]])
        best[q[order][first]] = order[first]
        o = off[best]
        ratio = th_hs[best] / np.maximum(self._input_theta.ravel()[hs[best]], 1e-300)
        return np.mod(psi_hs[best] + o * ratio * scale, TWO_PI)[inv]

    def _input_rescaled(self, v, phi):
        """The input Mesh's rescaled polar angle (``torsion.laplacian`` vertex tangent spaces) of
        the direction with polar angle φ (input metric) at v: linear in each input corner, exact
        on the input edges (ψ = φ · s_v when the input was not mollified)."""
        m = self.input
        lay = self._input_layout
        h, off = lay.lookup.find(v, phi)
        th_mesh = m.corner_angles.ravel()
        psi_h, scale = _mesh_polar(m)
        f, c = h // 3, h % 3
        ratio = th_mesh[h] / np.maximum(lay.theta[f, c], 1e-300)
        return np.mod(psi_h[h] + off * ratio * scale[v], TWO_PI)

    def vertex_vectors_to_input(self, z) -> np.ndarray:
        """Complex vertex vectors (nV,) or (nV, k) in the intrinsic mesh's vertex tangent
        coordinates (rescaled polar angle from its own reference halfedge) → the input mesh's:
        z · exp(i ψ_ref) (:attr:`vertex_rotation`).  Exact inverse of :meth:`vertex_vectors_from_input`.
        With inserted vertices z has ``nV`` rows and the input's ``input.nV`` rows come back."""
        z = self._vertex_array(z)[:self.input.nV]
        r = np.exp(1j * self.vertex_rotation)
        return z * (r if z.ndim == 1 else r[:, None])

    def vertex_vectors_from_input(self, z) -> np.ndarray:
        """The inverse of :meth:`vertex_vectors_to_input`: input tangent coordinates → intrinsic
        (InputError with inserted vertices: they have no input tangent vectors to take)."""
        if self.refined:
            raise InputError(f"this triangulation has {self.n_inserted} inserted boundary vertices with no input "
                             "tangent space: vertex vectors cannot move onto it (use refine_boundary=False)")
        z = self._vertex_array(z)
        r = np.exp(-1j * self.vertex_rotation)
        return z * (r if z.ndim == 1 else r[:, None])

    def _vertex_array(self, z) -> np.ndarray:
        z = np.asarray(z, dtype=complex)
        if z.ndim not in (1, 2) or z.shape[0] != self.nV:
            raise InputError(f"vertex vectors must have shape ({self.nV},) or ({self.nV}, k), got {z.shape}")
        return z

    # ------------------------------------------------------------------ 1-forms
    def edge_form_from_input(self, beta) -> np.ndarray:
        """A primal 1-form β on the input edges (``input.E`` orientation) → the intrinsic edges
        (orientation :attr:`E`): the integral of β's Whitney interpolant along each traced path.
        In an input face with barycentric end points a, b a straight piece contributes
        Σ_{halfedges i→j} β_ij (a_i b_j − a_j b_i).  Exact for β = d0 u (gives u_head − u_tail)
        and for the edges that were never flipped (β of that input edge)."""
        m = self.input
        beta = np.asarray(beta, float)
        if beta.shape != (m.nE,):
            raise InputError(f"beta must be one value per input edge, shape ({m.nE},), got {beta.shape}")
        tr = self.trace_edges()
        bh = (beta[m.he_edge] * m.he_sign).reshape(-1, 3)[tr.piece_face]       # (P, 3) per slot
        a, b = tr.piece_from, tr.piece_to
        a1, b1 = np.roll(a, -1, axis=1), np.roll(b, -1, axis=1)
        val = (bh * (a * b1 - a1 * b)).sum(axis=1)
        edge_of_piece = np.repeat(np.arange(self.nE), np.diff(tr.piece_offsets))
        return np.bincount(edge_of_piece, weights=val, minlength=self.nE)


# ---------------------------------------------------------------------------------------------
def _slot_twins(he_edge, ea, eb, slots) -> np.ndarray:
    """The other slot of each of ``slots``' edges (−1 across the boundary), from the edges' two
    slots (ea, eb): :meth:`HalfedgeArrays.twin` at these slots only."""
    e = he_edge[slots]
    a = ea[e]
    return np.where(a == slots, eb[e], a)


def _one_slot_per_vertex(tail: np.ndarray, nV: int) -> np.ndarray:
    """(nV,) the lowest slot whose tail is each vertex (one scatter; a fan walk starts there)."""
    one = np.full(nV, -1, np.int64)
    one[tail[::-1]] = np.arange(len(tail) - 1, -1, -1)
    return one


def _twin_at(he_edge, ea, eb, h: int) -> int:
    """The other slot of slot h's edge (−1 across the boundary): :func:`_slot_twins` of one slot."""
    e = int(he_edge[h])
    a = int(ea[e])
    return int(eb[e]) if a == h else a


def _fan(he_edge: np.ndarray, ea: np.ndarray, eb: np.ndarray, s0: int) -> list:
    """The slots whose tail is the tail of slot ``s0`` — the lowest such slot — counter-
    clockwise from that vertex's reference slot (:func:`.signposts.reference_halfedges`: s0 at
    an interior vertex, the outgoing slot without a twin at a boundary vertex): walked
    counter-clockwise from s0 — twin(prev(k)) — and, at a boundary vertex, clockwise —
    next(twin(k)) — on the edges' two slots (ea, eb).  A loop over the few slots of one fan."""
    ccw, h = [s0], s0
    for _ in range(len(he_edge)):
        t = _twin_at(he_edge, ea, eb, h - h % 3 + (h + 2) % 3)
        if t == s0:
            return ccw                                  # closed: an interior vertex
        if t < 0:
            break
        ccw.append(t)
        h = t
    cw, h = [], s0
    for _ in range(len(he_edge)):
        t = _twin_at(he_edge, ea, eb, h)
        if t < 0:
            break
        h = t - t % 3 + (t + 1) % 3
        cw.append(h)
    return cw[::-1] + ccw


def _mesh_polar_at(mesh: Mesh, v: np.ndarray):
    """:func:`_mesh_polar` on the fans of the distinct vertices ``v`` only, bit for bit:
    (hs, q, ψ, θ, s) — the slots at ``v`` grouped by vertex in the order of ``v`` and by
    increasing slot inside a group (as ``Mesh.corners_by_vertex``), q the position in ``v`` of
    each slot's tail, the slots' rescaled polar angles ψ and corner angles θ
    (``mesh.corner_angles``), and the scale s_v = 2π/Θ_v (π/Θ_v at a boundary vertex) of each
    of ``v``.  The same floating-point operations in the same order as the per-mesh tables:
    Θ_v summed in slot order (``np.bincount``'s), φ accumulated counter-clockwise from the
    reference (:func:`.signposts.polar_angles`).  O(fans), no pass over the mesh."""
    cache = dec.mesh_cache(mesh)
    if "one_slot_per_vertex" not in cache:
        cache["one_slot_per_vertex"] = _one_slot_per_vertex(mesh.F.ravel(), mesh.nV)
    one = cache["one_slot_per_vertex"]
    hL, hR = mesh.edge_halfedges[:, 0], mesh.edge_halfedges[:, 1]
    fans = [_fan(mesh.he_edge, hL, hR, int(one[x])) for x in v.tolist()]
    hs = np.array([h for fan in fans for h in sorted(fan)], np.int64)
    q = np.repeat(np.arange(len(v)), [len(fan) for fan in fans])
    c = mesh.__dict__.get("_intrinsic_mesh_polar")
    if c is not None:
        return hs, q, c[0][hs], mesh.corner_angles.ravel()[hs], c[1][v]
    th = mesh.corner_angles_of(hs // 3)[np.arange(len(hs)), hs % 3]
    angle = dict(zip(hs.tolist(), th.tolist()))
    boundary = mesh.is_boundary_vertex[v].tolist()
    psi, scale = {}, []
    for fan, b in zip(fans, boundary):
        Theta = 0.0
        for h in sorted(fan):                           # in slot order, like np.bincount
            Theta = Theta + angle[h]
        sc = (np.pi if b else TWO_PI) / Theta
        acc = 0.0
        for h in fan:                                   # counter-clockwise from the reference
            psi[h] = acc * sc
            acc = acc + angle[h]
        scale.append(sc)
    return hs, q, np.array([psi[h] for h in hs.tolist()]), th, np.array(scale)


def _twin_of(mesh: Mesh) -> np.ndarray:
    hL, hR = mesh.edge_halfedges.T
    e = mesh.he_edge
    h = np.arange(3 * mesh.nF)
    return np.where(hL[e] == h, hR[e], hL[e])


def _mesh_polar(mesh: Mesh):
    """(3 nF,) rescaled polar angle of every input halfedge at its tail and (nV,) the scale s_i:
    the vertex tangent spaces of ``torsion.laplacian`` (same reference rule, same corner angles)."""
    c = mesh.__dict__.get("_intrinsic_mesh_polar")
    if c is None:
        th = mesh.corner_angles.ravel()
        phi = polar_angles(mesh.F, _twin_of(mesh), th, mesh.nV)
        scale = np.where(mesh.is_boundary_vertex, np.pi, TWO_PI) / mesh.angle_sums
        c = mesh.__dict__["_intrinsic_mesh_polar"] = (phi * scale[mesh.F.ravel()], scale)
    return c


def _trace_nodes(Vt, m: Mesh, tail, head, offsets, idx, ce, ct) -> np.ndarray:
    """3-D polyline nodes of traced edges: tail and head points ``Vt`` of each edge, and at the
    node slots ``idx`` the crossings of the input edges ``ce`` at the parameters ``ct``."""
    nE = len(offsets) - 1
    node_off = offsets + 2 * np.arange(nE + 1)
    nodes = np.empty((int(node_off[-1]), 3))
    nodes[node_off[:-1]] = Vt[tail]
    nodes[node_off[1:] - 1] = Vt[head]
    Ee = m.E[ce]
    nodes[idx] = m.V[Ee[:, 0]] * (1.0 - ct)[:, None] + m.V[Ee[:, 1]] * ct[:, None]
    return nodes


def _wrap_pi(a):
    return np.mod(a + np.pi, TWO_PI) - np.pi


def _transfer(src, dst, faces, bary, n_faces: int, unchanged=None, patches=None) -> Located:
    """Points of one triangulation on the other, traced (:func:`_trace_points`) over the layouts
    ``src`` / ``dst`` (layouts, or callables that build them).  With ``unchanged``
    (:attr:`IntrinsicTriangulation.unchanged_faces`) a point inside (no negative coordinate) a
    face that is the same in both is itself (same face, same coordinates, rotation 0, exactly),
    and the others are traced over the layouts of the changed faces (``patches()``: source
    layout, target layout, source faces, target faces); a point whose trace leaves them — one
    beyond an edge of its face — is traced again over the whole layouts, built only then."""
    def whole(x):
        return x() if callable(x) else x
    faces, bary, outside = _normalized_points(faces, bary, n_faces)
    if unchanged is None:
        return _trace_points(whole(src), whole(dst), faces, bary, outside)
    hard = np.flatnonzero(~unchanged[faces] | outside)
    face, out, rot, ok = faces.copy(), bary.copy(), np.zeros(len(faces)), np.ones(len(faces), bool)
    if len(hard) and patches is not None:
        ps, pd, fs, fd = patches()
        local = np.full(n_faces, -1, np.int64)
        local[fs] = np.arange(len(fs))
        lf = local[faces[hard]]
        inside = lf >= 0
        h = hard[inside]
        if len(h):
            loc = _trace_points(ps, pd, lf[inside], bary[h], outside[h], checked=True)
            good = loc.ok
            g = h[good]
            face[g], out[g], rot[g] = fd[loc.face[good]], loc.bary[good], loc.rotation[good]
            hard = np.concatenate([hard[~inside], h[~good]])
    if len(hard):
        loc = _trace_points(whole(src), whole(dst), faces[hard], bary[hard], outside[hard])
        face[hard], out[hard], rot[hard], ok[hard] = loc
    return Located(face, out, rot, ok)


def _check_points(faces, bary, n_faces: int):
    """(faces, barycentric) as arrays after the range, shape and finiteness checks of
    :func:`_transfer`."""
    faces = np.asarray(faces, np.int64).ravel()
    bary = np.asarray(bary, float).reshape(-1, 3)
    if len(faces) != len(bary):
        raise InputError(f"faces and barycentric coordinates differ in length ({len(faces)} vs {len(bary)})")
    if len(faces) and (faces.min() < 0 or faces.max() >= n_faces):
        bad = int(faces[(faces < 0) | (faces >= n_faces)][0])
        raise InputError(f"face {bad} out of range (0..{n_faces - 1})")
    if not np.isfinite(bary.sum()) and not np.all(np.isfinite(bary)):
        raise InputError("barycentric coordinates must be finite")
    return faces, bary


def _normalized_points(faces, bary, n_faces: int):
    """(faces, barycentric coordinates normalised to sum 1, outside: one negative coordinate), or
    an InputError naming the first bad point."""
    faces, bary = _check_points(faces, bary, n_faces)
    s = (bary[:, 0] + bary[:, 1] + bary[:, 2])[:, None]
    if len(s) and np.max(np.abs(s - 1.0)) > 1e-6:
        raise InputError("barycentric coordinates must sum to 1")
    if len(bary) == 0 or bary.min() >= 0.0:             # every point inside its face (the common case)
        return faces, bary / s, np.zeros(len(bary), bool)
    neg = bary < -1e-9
    if np.any(neg.sum(axis=1) > 1):
        bad = int(np.flatnonzero(neg.sum(axis=1) > 1)[0])
        raise InputError(f"point {bad}: at most one barycentric coordinate may be negative (a point beyond "
                         f"one edge of its face), got {bary[bad].tolist()}")
    outside = neg.any(axis=1)
    return faces, np.where(outside[:, None], bary, np.maximum(bary, 0.0)) / s, outside


def _trace_points(src: Layout, dst: Layout, faces, bary, outside, checked: bool = False) -> Located:
    """Trace from the nearest corner's vertex of each source point to it over ``dst`` (from the
    corner opposite the edge it lies beyond, for a point with one negative coordinate).
    ``checked`` (``dst`` a patch): ``ok`` is also False where the start direction lies in a
    corner outside the patch."""
    # inside: from the nearest corner; beyond an edge: from the opposite corner, whose wedge holds it
    c = np.where(outside, np.argmin(bary, axis=1), np.argmax(bary, axis=1))
    v = src.F[faces, c]
    d = src.point(faces, bary) - src.P[faces, c]
    r = np.hypot(d[:, 0], d[:, 1])
    a_src = np.where(r > 0, np.arctan2(d[:, 1], d[:, 0]), src.A[faces, c] + 0.5 * src.theta[faces, c])
    phi = src.polar_angle(faces, c, a_src)
    g, cg, a_dst, *held = dst.corner_direction(v, phi, checked=checked)
    tr = dst.trace(g, r, a_dst, corner=cg)
    rot = np.mod(tr.angle - a_src + np.pi, TWO_PI) - np.pi
    return Located(tr.face, tr.bary, rot, tr.ok & held[0] if checked else tr.ok)
