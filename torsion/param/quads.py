"""Quad meshes from integer-grid maps (QEx-like extraction; Ebke, Bommes, Campen & Kobbelt 2013).

:func:`extract_quads` takes a :class:`~torsion.Mesh` and the per-corner coordinates ``uv``
(nF, 3, 2) of an integer-grid map — across every interior edge the two faces' coordinates differ
by ``R^k x + t`` (a quarter turn ``R^k`` and ``t ∈ ℤ²``), cones at integer points, every face
positively oriented in uv — and returns the :class:`QuadMesh` whose vertices are the integer
points of the map and whose edges are its integer isolines:

1. exact charts (:mod:`torsion.param.quad_charts`): transitions derived per edge and checked,
   coordinates made exactly consistent in fixed point;
2. grid points and isoline traces (:mod:`torsion.param.isolines`), with one symbolic
   perturbation for every degenerate position;
3. faces: each traced half-edge knows the next one counter-clockwise around the quad on its left
   (at its end it turns left by a quarter turn, ``n = R d``); the cycles of ``next`` are the faces.

A cone of index ``k/4`` becomes a vertex of valence ``4 − k``; the faces are oriented like the
input (counter-clockwise about its outward normal, since uv orientation is positive).
:attr:`QuadMesh.stats` says whether the result is usable (:func:`quad_mesh_stats`).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..errors import InputError
from ..io.param import write_quad_obj
from ..mesh import Mesh
from ..singularities import parse_singularities
from .isolines import EDGE, FACE, VERTEX, grid_points, trace_isolines
from .quad_charts import grid_charts

__all__ = ["QuadMesh", "extract_quads", "quad_mesh_stats", "KINDS"]

KINDS = {VERTEX: "vertex", EDGE: "edge", FACE: "face"}   #: QuadMesh.kind codes
_MAX_FACE = 4096                                          # longer face walks count as open
_MAX_LISTED = 1000                                        # irregular vertices listed in the stats


class QuadMesh:
    """A quad mesh extracted from an integer-grid map.

    Attributes
    ----------
    V : (k, 3) float
        Vertices on the input surface (barycentric interpolation in their home face).
    Q : (m, 4) int64
        Quads, counter-clockwise about the input's outward normal.
    polygons : list of int64 arrays
        Closed faces that are not quads (empty for a valid map).
    stats : dict
        :func:`quad_mesh_stats` (face count, non-quad faces, boundary and non-manifold edges,
        Euler characteristic against the input's, irregular vertices against the cones, ``usable``).
    face, bary : (k,) int64, (k, 3) float
        Where each vertex came from: input face and barycentric coordinates in it
        (``V = Σ bary · mesh.V[mesh.F[face]]``).
    uv : (k, 2) int64
        Its integer coordinates in the chart of ``face``.
    kind, element : (k,) int8, (k,) int64
        ``0`` at a mesh vertex, ``1`` on a mesh edge (``element`` indexes ``mesh.E``), ``2`` inside
        a face (see :data:`KINDS`); ``element`` is that vertex, edge or face.
    """

    def __init__(self, mesh, V, Q, polygons, stats, pts, traces):
        self.V, self.Q, self.polygons, self.stats = V, Q, polygons, stats
        self.face, self.bary, self.uv = pts.face, pts.bary, pts.g
        self.kind, self.element = pts.kind, pts.element
        self._mesh = mesh
        self._traces = traces

    def __repr__(self) -> str:
        s = self.stats
        return (f"<QuadMesh: {len(self.V)} vertices, {len(self.Q)} quads, {len(self.polygons)} other faces, "
                f"χ = {s['euler_characteristic']} (input {s['input_euler_characteristic']}), "
                f"{'usable' if s['usable'] else 'not usable'}>")

    @property
    def n_quads(self) -> int:
        return int(len(self.Q))

    def write_obj(self, path, comments=()):
        """Write the quad mesh as OBJ (:func:`torsion.io.write_quad_obj`, atomic); returns the path."""
        return write_quad_obj(path, self.V, self.Q, self.polygons, comments=comments)

    def isolines(self) -> tuple[np.ndarray, np.ndarray]:
        """The quad edges as polylines on the input surface, through every mesh edge they cross:
        ``(nodes (n, 3), segments (s, 2))`` for :meth:`torsion.render.Figure.curve`.  One polyline
        per edge (the half-edge from the lower vertex id, or the only one on a boundary)."""
        tr, mesh = self._traces, self._mesh
        keep = (tr.end >= 0) & ((tr.start < tr.end) | ~_has_reverse(tr.start, tr.end))
        ids = np.flatnonzero(keep)
        sel = np.isin(tr.cross_trace, ids)
        ct, ch, cl = tr.cross_trace[sel], tr.cross_halfedge[sel], tr.cross_t[sel]
        a = mesh.F.ravel()[ch]
        b = mesh.F[ch // 3, (ch % 3 + 1) % 3]
        P = (1 - cl)[:, None] * mesh.V[a] + cl[:, None] * mesh.V[b]
        # node sequence per half-edge: start vertex, crossings, end vertex
        n_cross = np.bincount(ct, minlength=len(tr.start))[ids]
        seq_len = n_cross + 2
        offs = np.concatenate([[0], np.cumsum(seq_len)[:-1]])
        nodes = np.empty((int(seq_len.sum()), 3))
        nodes[offs] = self.V[tr.start[ids]]
        nodes[offs + seq_len - 1] = self.V[tr.end[ids]]
        rank = np.arange(len(ct)) - np.repeat(np.concatenate([[0], np.cumsum(n_cross)[:-1]]), n_cross)
        nodes[np.repeat(offs, n_cross) + 1 + rank] = P
        first = np.arange(len(nodes))
        last = np.zeros(len(nodes), bool)
        last[offs + seq_len - 1] = True
        seg = np.stack([first[~last], first[~last] + 1], axis=1)
        # an isoline through a mesh vertex "crosses" the edges around it there: drop the repeats
        long = (nodes[seg[:, 0]] != nodes[seg[:, 1]]).any(1)
        return nodes, seg[long]


def _has_reverse(start, end) -> np.ndarray:
    """Whether the half-edge (start → end) has a traced half-edge (end → start)."""
    ok = (start >= 0) & (end >= 0)
    n = int(max(start.max(initial=0), end.max(initial=0))) + 1
    key = np.where(ok, start * n + end, -1)
    rev = np.where(ok, end * n + start, -2)
    return np.isin(rev, key[ok])


def _faces(nxt: np.ndarray, start: np.ndarray):
    """Cycles of the half-edge successor map ``nxt`` (−1: none) as vertex sequences: quads
    (m, 4), other closed faces, and the number of half-edges on no closed face."""
    nH = len(nxt)
    cur = np.arange(nH)
    low = np.arange(nH)
    length = np.zeros(nH, np.int64)
    alive = np.arange(nH)
    for step in range(1, _MAX_FACE + 1):
        if len(alive) == 0:
            break
        c = nxt[cur[alive]]
        cur[alive] = c
        dead = c < 0
        back = c == alive
        length[alive[back]] = step
        low[alive[~dead]] = np.minimum(low[alive[~dead]], c[~dead])
        alive = alive[~dead & ~back]
    closed = length > 0
    reps = np.flatnonzero(closed & (low == np.arange(nH)))
    quads = np.zeros((0, 4), np.int64)
    others = []
    for L in np.unique(length[reps]):
        r = reps[length[reps] == L]
        seq = [r]
        for _ in range(int(L) - 1):
            seq.append(nxt[seq[-1]])
        verts = start[np.stack(seq, axis=1)]
        if L == 4:
            quads = verts
        else:
            others.extend(list(verts))
    return quads, others, int((~closed).sum())


def _vertex_ids(x, n: int, what: str) -> np.ndarray:
    x = np.asarray(x)
    if x.size and (not np.issubdtype(x.dtype, np.integer) or x.min() < 0 or x.max() >= n):
        raise InputError(f"{what} must hold vertex ids in 0..{n - 1}, got {x.dtype} values "
                         f"{x.min() if x.size else ''}..{x.max() if x.size else ''}")
    if what == "Q" and x.size and (x.ndim != 2 or x.shape[1] != 4):
        raise InputError(f"Q must be an (m, 4) array of quads, got shape {x.shape}")
    return x.astype(np.int64)


def quad_mesh_stats(mesh, n_vertices: int, Q, polygons=(), cones=None, map_cones=None,
                    vertex_of=None, n_open: int = 0) -> dict:
    """Whether a polygon mesh extracted from ``mesh`` is usable, as a JSON-friendly dict.

    ``n_vertices`` and the faces ``Q`` (m, 4) plus ``polygons`` (other faces) describe the
    extracted mesh.  Counts: faces, quads, non-quad faces by size, edges, boundary edges (one
    face), non-manifold edges (more than two faces, or two faces running it the same way),
    isolated vertices, Euler characteristic ``χ = V − E + F`` against ``mesh.euler_characteristic``.
    Valences: interior vertices (not on a boundary edge) of valence ≠ 4 are *irregular* (listed
    as ``[vertex, valence]``, the first 1000); with
    ``cones`` ({input vertex: k}, index k/4) or else ``map_cones`` (the same, found in the map)
    and ``vertex_of`` (input vertex → extracted vertex, −1 where none), each cone's expected
    valence ``4 − k`` is compared with the one found (``cones_mismatch``: vertices where given
    and map cones differ, when both are passed).  ``n_open``: half-edges on no closed face
    (isolines that left the surface).  ``usable``: all quads, closed, manifold, the input's χ, and
    irregular vertices exactly at the cones with their valences.
    """
    nV = int(n_vertices)
    Q = _vertex_ids(Q, nV, "Q").reshape(-1, 4)
    polygons = [_vertex_ids(p, nV, "polygon").ravel() for p in polygons]
    sizes = Counter(len(p) for p in polygons)
    # directed edges of every face (a → b), quads vectorised, the rest by concatenation
    a = [Q.ravel()]
    b = [np.roll(Q, -1, axis=1).ravel()]
    for p in polygons:
        a.append(p)
        b.append(np.roll(p, -1))
    a, b = np.concatenate(a), np.concatenate(b)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * max(nV, 1) + hi
    uniq, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    fwd = np.bincount(inv, weights=(a < b), minlength=len(uniq))
    nonman = (cnt > 2) | ((cnt == 2) & (fwd != 1))
    n_faces = len(Q) + len(polygons)
    ue = np.stack([uniq // max(nV, 1), uniq % max(nV, 1)], axis=1) if len(uniq) else np.zeros((0, 2), np.int64)
    valence = np.bincount(ue.ravel(), minlength=nV) if nV else np.zeros(0, np.int64)
    on_boundary = np.zeros(nV, bool)
    on_boundary[ue[cnt == 1].ravel()] = True
    used = np.zeros(nV, bool)
    used[a] = True
    chi = int(nV - len(uniq) + n_faces)
    interior = used & ~on_boundary
    irregular = interior & (valence != 4)
    hist = lambda x: {int(k): int(v) for k, v in zip(*np.unique(x, return_counts=True))}   # noqa: E731
    stats = {
        "n_vertices": nV,
        "n_faces": int(n_faces),
        "n_quads": int(len(Q)),
        "n_non_quad_faces": int(len(polygons)),
        "non_quad_face_sizes": {int(k): int(v) for k, v in sorted(sizes.items())},
        "n_open_half_edges": int(n_open),
        "n_edges": int(len(uniq)),
        "n_boundary_edges": int((cnt == 1).sum()),
        "n_non_manifold_edges": int(nonman.sum()),
        "n_degenerate_edges": int((ue[:, 0] == ue[:, 1]).sum()),
        "n_isolated_vertices": int((~used).sum()),
        "euler_characteristic": chi,
        "input_euler_characteristic": int(mesh.euler_characteristic),
        "euler_matches": bool(chi == mesh.euler_characteristic),
        "n_irregular_vertices": int(irregular.sum()),
        "irregular_vertices": [[int(v), int(valence[v])] for v in np.flatnonzero(irregular)[:_MAX_LISTED]],
        "interior_valences": hist(valence[interior]),
        "boundary_valences": hist(valence[used & on_boundary]),
    }
    expected = {}
    source = "none"
    if cones is not None:
        k = parse_singularities(mesh, cones, 4)
        expected = {int(v): int(k[v]) for v in np.flatnonzero(k)}
        source = "given"
    elif map_cones is not None:
        expected = {int(v): int(kv) for v, kv in dict(map_cones).items() if kv}
        source = "map"
    rows, at_cone = [], np.zeros(nV, bool)
    for v, kv in sorted(expected.items()):
        qv = int(vertex_of[v]) if vertex_of is not None else -1
        val = int(valence[qv]) if 0 <= qv < nV else None
        if 0 <= qv < nV:
            at_cone[qv] = True
        rows.append({"vertex": int(mesh.vertex_map[v]), "index": f"{kv}/4", "expected_valence": 4 - kv,
                     "valence": val, "quad_vertex": qv, "ok": val == 4 - kv})
    stats["cones"] = rows
    stats["cone_source"] = source
    stats["n_cones_wrong"] = int(sum(not r["ok"] for r in rows))
    stats["n_unexpected_irregular"] = int((irregular & ~at_cone).sum())
    if map_cones is not None and cones is not None:
        mc = {int(v): int(kv) for v, kv in dict(map_cones).items() if kv}
        stats["cones_mismatch"] = sorted(int(mesh.vertex_map[v]) for v in set(expected) | set(mc)
                                           if expected.get(v) != mc.get(v))
    stats["empty"] = bool(n_faces == 0)
    if n_faces == 0:
        stats["note"] = ("no quad: the map has no closed grid cell (no integer point, or too few: "
                         "the edge length is too coarse for this surface)")
    stats["usable"] = bool(n_faces > 0 and not polygons and n_open == 0 and not nonman.any()
                           and stats["n_degenerate_edges"] == 0 and stats["euler_matches"]
                           and stats["n_cones_wrong"] == 0 and stats["n_unexpected_irregular"] == 0
                           and stats["n_isolated_vertices"] == 0)
    return stats


def extract_quads(mesh, uv, tol: float = 1e-9, cones=None) -> QuadMesh:
    """Quad mesh of the integer isolines of the integer-grid map ``uv`` on ``mesh``.

    Parameters
    ----------
    mesh : Mesh
        The input surface (embedded: ``mesh.V``, ``mesh.F``).
    uv : (nF, 3, 2) array
        Per-corner coordinates of an integer-grid map, in grid units (quad edge length 1).
    tol : float
        How far (grid units) the corner coordinates may be from exact transitions and cones from
        integer points; coordinates within ``tol`` of an integer are taken as that integer.
    cones : mapping {vertex: k} or None
        The field's singularities (index ``k/4``) to check the valences ``4 − k`` against; by
        default the cones are read from the map (uv angle sums).

    Returns
    -------
    QuadMesh
        An empty quad mesh (``stats["empty"]``) when the map has no grid cell.

    Raises
    ------
    InputError
        ``uv`` of the wrong shape or not finite; a flipped or degenerate face (named); an edge
        whose transition is not a grid automorphism to ``tol`` (named); a cone off the grid.
    """
    if not isinstance(mesh, Mesh):
        raise InputError(f"extract_quads takes a torsion.Mesh first, got {type(mesh).__name__}")
    charts = grid_charts(mesh, uv, tol)
    pts = grid_points(mesh, charts)
    traces = trace_isolines(mesh, charts, pts)
    Q, polygons, n_open = _faces(traces.next, traces.start)
    Vq = np.einsum("kc,kcx->kx", pts.bary, mesh.V[mesh.F[pts.face]]) if len(pts) else np.zeros((0, 3))
    vertex_of = np.full(mesh.nV, -1, np.int64)
    at_vertex = pts.kind == VERTEX
    vertex_of[pts.element[at_vertex]] = np.flatnonzero(at_vertex)
    map_cones = {int(v): int(charts.cone[v]) for v in np.flatnonzero(charts.cone)}
    stats = quad_mesh_stats(mesh, len(pts), Q, polygons, cones=cones, map_cones=map_cones,
                            vertex_of=vertex_of, n_open=n_open)
    stats["n_open_isolines"] = traces.n_open
    stats["n_lost_isolines"] = traces.n_lost
    stats["map_cones"] = {int(mesh.vertex_map[v]): f"{k}/4" for v, k in map_cones.items()}
    stats["precision"] = f"2^-{charts.q}"
    return QuadMesh(mesh, Vq, Q, polygons, stats, pts, traces)
