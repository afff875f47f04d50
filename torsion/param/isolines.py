"""Grid points and integer isolines of an integer-grid map: the vertices and edges of the quad mesh.

Steps 1 and 2 of QEx (Ebke, Bommes, Campen & Kobbelt 2013, Sec. 4–5), on the exact charts of
:mod:`torsion.param.quad_charts`:

1. **Grid points** — the integer points ``g ∈ ℤ²`` in the closed uv triangles, each once: at a
   mesh vertex (read from the vertex's root corner), on an edge (found in the edge's left face
   ``L`` and mapped into ``R`` by the transition), or inside a face.  Per face the integer points
   of its bounding box are tested with exact int64 orientations.
2. **Isolines** — from every grid point, each grid direction ``m`` (``+u, +v, −u, −v``) that
   enters the surface is traced along the isoline through the triangles (crossing an edge maps
   the point into the next chart and turns the direction by the transition's rotation) to the
   next grid point.

Degenerate positions (an isoline along a mesh edge or through a mesh vertex, a grid point on an
edge or at a vertex) are resolved by one symbolic perturbation, the same in every chart: the
isoline from ``p`` in direction ``d`` is shifted by ``ε`` to its left, ``n = R d``, i.e. a vertex
``w`` lies to the *left* iff ``(w − p)·n > 0`` (a vertex on the isoline counts as right).  A
traced half-edge therefore runs inside the face to its left: along a boundary isoline only the
half-edge with the surface on its left exists.  Where a point sits relative to a face is decided
by :func:`locate` on the perturbed point ``P + ε x + ε² y`` (``x ⊥ y`` grid directions):

* a half-edge in direction ``m`` *starts* in the face containing ``P + ε m + ε² R m`` (just
  counter-clockwise of ``m``);
* it *ends* in the face containing ``Q + ε n − ε² d`` (just past ``n = R d`` at the end ``Q``),
  which is where the next half-edge of its quad starts: the face to the left turns by ``R``.

Inside a face the perturbed isoline leaves through the unique halfedge whose tail is right and
head is left of it.  Every test is an integer comparison or an int64 orientation: the answers
in the two charts of an edge agree exactly.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .quad_charts import DIRS, MAX_CANDIDATES, cross, rotate

__all__ = ["GridPoints", "grid_points", "locate", "along", "Traces", "trace_isolines"]

VERTEX, EDGE, FACE = 0, 1, 2          #: where a grid point lies (GridPoints.kind)

_CHUNK = 2_000_000                     # candidate points tested at once


def locate(N, G, P, x, y) -> np.ndarray:
    """Is ``P + ε DIRS[x] + ε² DIRS[y]`` inside the triangle ``N`` (ε → 0)?

    ``N`` (n, 3, 2) int64 counter-clockwise corners and ``G`` (n, 3, 2) their edge vectors
    ``N[c+1] − N[c]``, ``P`` (n, 2) int64, ``x``, ``y`` (n,) directions.  Per edge ``(a, b)`` the
    sign of ``(b − a) × (P − a)``, else of ``(b − a) × x``, else of ``(b − a) × y``; inside iff
    all three are positive.
    """
    o = cross(G, P[:, None, :] - N)
    ox = cross(G, DIRS[x][:, None, :])
    oy = cross(G, DIRS[y][:, None, :])
    s = np.where(o != 0, o, np.where(ox != 0, ox, oy))
    return (s > 0).all(1)


def along(X, n) -> np.ndarray:
    """``X · DIRS[n]`` for grid directions ``n`` (n,), ``X`` (n, ..., 2): a signed coordinate."""
    axis = n % 2
    sign = 1 - 2 * (n // 2)
    shape = (len(n),) + (1,) * (X.ndim - 2)
    pick = np.where(axis.reshape(shape) == 1, X[..., 1], X[..., 0])
    return sign.reshape(shape) * pick


class GridPoints:
    """The grid points of the map (the quad mesh's vertices) and their charts.

    ``kind`` (k,) VERTEX / EDGE / FACE, ``element`` (k,) the mesh vertex, edge or face,
    ``face`` (k,) home face, ``g`` (k, 2) int64 integer coordinates in the home face's chart,
    ``bary`` (k, 3) barycentric coordinates in the home face (from the caller's uv).
    The *star* lists every (grid point, face whose closure contains it, coordinates in that
    face's chart): ``star_point``, ``star_face``, ``star_g``.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def __len__(self) -> int:
        return len(self.kind)


def _candidates(charts):
    """Per chunk of faces: (face, g) of every integer point of the faces' bounding boxes."""
    lo, hi = charts.lo, charts.hi
    span = np.maximum(hi - lo + 1, 0)
    count = span[:, 0] * span[:, 1]
    total = int(count.sum())
    if total > MAX_CANDIDATES:
        raise InputError(f"the uv map has about {total:,} grid points: more than {MAX_CANDIDATES:,} "
                         "(the edge length is too fine for this mesh)")
    ends = np.cumsum(count)
    start = 0
    while start < len(count):
        base = int(ends[start - 1]) if start else 0
        stop = int(np.searchsorted(ends, base + _CHUNK, side="right"))
        stop = max(stop, start + 1)
        f = np.repeat(np.arange(start, stop), count[start:stop])
        if len(f):
            local = np.arange(len(f)) - np.repeat(ends[start:stop] - count[start:stop] - base, count[start:stop])
            nv = span[f, 1]
            g = lo[f] + np.stack([local // nv, local % nv], axis=1)
            yield f, g
        start = stop


def _bary_face(uv, f, g):
    """Barycentric coordinates of ``g`` in faces ``f`` from the caller's float uv (clipped ≥ 0)."""
    a, b, c = uv[f, 0], uv[f, 1], uv[f, 2]
    det = cross(b - a, c - a)
    l1 = cross(g - a, c - a) / det
    l2 = cross(b - a, g - a) / det
    lam = np.stack([1 - l1 - l2, l1, l2], axis=1)
    lam = np.maximum(lam, 0)
    return lam / lam.sum(1, keepdims=True)


def _bary_edge(uv, f, j, g):
    a, b = uv[f, j], uv[f, (j + 1) % 3]
    t = np.einsum("ij,ij->i", g - a, b - a) / np.einsum("ij,ij->i", b - a, b - a)
    t = np.clip(t, 0.0, 1.0)
    lam = np.zeros((len(f), 3))
    lam[np.arange(len(f)), j] = 1 - t
    lam[np.arange(len(f)), (j + 1) % 3] = t
    return lam


def grid_points(mesh, charts) -> GridPoints:
    """Every integer point of the closed uv triangles, once (vertices, edges, faces; see above)."""
    N, S, uv = charts.N, charts.S, charts.uv
    own = (mesh.he_sign > 0).reshape(-1, 3)            # halfedge is its edge's own (left face)
    ef, eg, ej, ff, fg = [], [], [], [], []
    for f, g in _candidates(charts):
        P = g * S
        A = N[f]
        o = cross(np.roll(A, -1, axis=1) - A, P[:, None, :] - A)
        pos = o > 0
        inside = pos.all(1)
        ff.append(f[inside])
        fg.append(g[inside])
        for j in range(3):
            on = (o[:, j] == 0) & pos[:, (j + 1) % 3] & pos[:, (j + 2) % 3] & own[f, j]
            ef.append(f[on])
            eg.append(g[on])
            ej.append(np.full(int(on.sum()), j, np.int64))
    cat = lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape, np.int64)   # noqa: E731
    ef, eg, ej = cat(ef, (0,)), cat(eg, (0, 2)).reshape(-1, 2), cat(ej, (0,))
    ff, fg = cat(ff, (0,)), cat(fg, (0, 2)).reshape(-1, 2)
    # vertices at integer points, from their root corners
    gv = np.flatnonzero(charts.is_grid_vertex)
    rc = charts.root[gv]
    vf, vj = np.divmod(rc, 3)
    vg = N[vf, vj] // S
    nv, ne, nf = len(gv), len(ef), len(ff)
    kind = np.concatenate([np.full(nv, VERTEX), np.full(ne, EDGE), np.full(nf, FACE)]).astype(np.int8)
    edge_of = mesh.he_edge[3 * ef + ej]
    element = np.concatenate([gv, edge_of, ff]).astype(np.int64)
    face = np.concatenate([vf, ef, ff]).astype(np.int64)
    g = np.concatenate([vg, eg, fg]).astype(np.int64).reshape(-1, 2)
    bary_v = np.zeros((nv, 3))
    bary_v[np.arange(nv), vj] = 1.0
    bary = np.concatenate([bary_v, _bary_edge(uv, ef, ej, eg.astype(float)),
                           _bary_face(uv, ff, fg.astype(float))]).reshape(-1, 3)
    # the star: every face whose closure holds the point, with the point in that face's chart
    corners = np.flatnonzero(charts.is_grid_vertex[mesh.F.ravel()])
    vid = np.full(mesh.nV, -1, np.int64)
    vid[gv] = np.arange(nv)
    sv_point = vid[mesh.F.ravel()[corners]]
    sv_face = corners // 3
    sv_g = N.reshape(-1, 2)[corners] // S
    h = 3 * ef + ej
    tw = charts.he_twin[h]
    has = tw >= 0
    se_point = np.concatenate([nv + np.arange(ne), nv + np.flatnonzero(has)])
    se_face = np.concatenate([ef, tw[has] // 3])
    se_g = np.concatenate([eg, rotate(eg[has], charts.he_rot[h[has]]) + charts.he_shift[h[has]]]).reshape(-1, 2)
    return GridPoints(kind=kind, element=element, face=face, g=g, bary=bary,
                      star_point=np.concatenate([sv_point, se_point, nv + ne + np.arange(nf)]).astype(np.int64),
                      star_face=np.concatenate([sv_face, se_face, ff]).astype(np.int64),
                      star_g=np.concatenate([sv_g, se_g, fg]).astype(np.int64).reshape(-1, 2))


class _Keys:
    """Exact lookup of (face, integer point in its chart[, direction]) → row, by sorted int64 keys."""

    def __init__(self, charts, face, g, extra=None, n_extra=1):
        self.lo = charts.lo - 1                                     # (nF, 2)
        self.M = int((charts.hi - self.lo).max()) + 2 if len(charts.N) else 2
        self.n_extra = n_extra
        if len(charts.N) * self.M * self.M * n_extra >= 2**62:
            raise InputError("the uv map is too fine to extract (a face spans too many grid units)")
        key = self.key(face, g, extra)
        self.order = np.argsort(key, kind="stable")
        self.sorted = key[self.order]
        if len(key) and (np.diff(self.sorted) == 0).any():
            raise InputError("two grid points of the map coincide in one chart (the map is not injective there)")

    def key(self, face, g, extra=None):
        d = g - self.lo[face]
        ok = ((d >= 0) & (d < self.M)).all(1)
        k = (face * self.M + d[:, 0]) * self.M + d[:, 1]
        k = k * self.n_extra + (0 if extra is None else extra)
        return np.where(ok, k, -1)

    def find(self, face, g, extra=None) -> np.ndarray:
        """Row of each query, −1 where absent."""
        k = self.key(face, g, extra)
        if len(self.sorted) == 0:
            return np.full(len(k), -1, np.int64)
        i = np.minimum(np.searchsorted(self.sorted, k), len(self.sorted) - 1)
        hit = (k >= 0) & (self.sorted[i] == k)
        return np.where(hit, self.order[i], -1)


class Traces:
    """The traced half-edges of the quad mesh.

    ``start`` (h,) and ``end`` (h,) grid points (−1: the isoline left the surface through a
    boundary edge, or did not close), ``next`` (h,) the next half-edge counter-clockwise around
    the quad to its left (−1 if none), ``start_face`` / ``start_dir`` where it leaves its start
    point; ``cross_trace``, ``cross_halfedge``, ``cross_t`` the mesh edges each half-edge crosses
    (in order) and where (``t`` from the halfedge's tail).  ``n_open`` half-edges leave the
    surface through a boundary edge; ``n_lost`` found no way on (a guard: 0 on an exact map).
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _crossing(charts, f, j, Q, n) -> np.ndarray:
    """Where the isoline ``x·n = Q·n`` crosses halfedge ``j`` of face ``f``: ``t`` from its tail,
    from the caller's float uv (the integer charts decided *that* it crosses), clipped to [0, 1]."""
    uv = charts.uv
    c = along(Q, n) / charts.S                          # an integer: exact in float
    a = along(uv[f, j], n)
    b = along(uv[f, (j + 1) % 3], n)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (c - a) / (b - a)
    return np.clip(np.nan_to_num(t, nan=0.0), 0.0, 1.0)


def trace_isolines(mesh, charts, pts: GridPoints) -> Traces:
    """Trace every grid direction from every grid point to the next grid point (vectorised over
    all half-edges, one face per round)."""
    N, S = charts.N, charts.S
    G = np.roll(N, -1, axis=1) - N                      # edge vectors of every face
    star = _Keys(charts, pts.star_face, pts.star_g)
    # outgoing half-edges: the star face containing P + ε m + ε² R m, for every direction m
    n_star = len(pts.star_point)
    rows = np.repeat(np.arange(n_star), 4)
    m = np.tile(np.arange(4), n_star)
    sf = pts.star_face[rows]
    starts = locate(N[sf], G[sf], pts.star_g[rows] * S, m, (m + 1) % 4)
    rows, m, sf = rows[starts], m[starts], sf[starts]
    nH = len(rows)
    start_pt = pts.star_point[rows]
    sg = pts.star_g[rows]
    halfedges = _Keys(charts, sf, sg, m, n_extra=4)
    # trace state: face, end point Q (fixed point, in the face's chart), direction
    f = sf.copy()
    Q = (sg + DIRS[m]) * S
    d = m.copy()
    end_face = np.full(nH, -1, np.int64)
    end_Q = np.zeros((nH, 2), np.int64)
    end_d = np.zeros(nH, np.int64)
    lost = np.zeros(nH, bool)          # no exit found (cannot happen on an exact map: a guard)
    ct, ch, cl = [], [], []
    active = np.arange(nH)
    fa, Qa, da = f, Q, d
    for _ in range(mesh.nF + 2):
        if len(active) == 0:
            break
        Na = N[fa]
        n = (da + 1) % 4
        done = locate(Na, G[fa], Qa, n, (da + 2) % 4)
        end_face[active[done]], end_Q[active[done]], end_d[active[done]] = fa[done], Qa[done], da[done]
        keep = ~done
        active, fa, Qa, da, Na, n = active[keep], fa[keep], Qa[keep], da[keep], Na[keep], n[keep]
        if len(active) == 0:
            break
        w = along(Na - Qa[:, None, :], n)                                  # (w − Q)·n: > 0 left
        left = w > 0
        exit_ = ~left & np.roll(left, -1, axis=1)                         # tail right, head left
        one = exit_.sum(1) == 1
        j = np.argmax(exit_, axis=1)
        h = 3 * fa + j
        tw = charts.he_twin[h]
        go = one & (tw >= 0)
        lost[active[~one]] = True
        ct.append(active[one])
        ch.append(h[one])
        cl.append(_crossing(charts, fa[one], j[one], Qa[one], n[one]))
        active, h, tw = active[go], h[go], tw[go]
        fa = tw // 3
        Qa = rotate(Qa[go], charts.he_rot[h]) + charts.he_shift[h] * S
        da = (da[go] + charts.he_rot[h]) % 4
    lost[active] = True                # still running after nF rounds
    closed = end_face >= 0
    end_pt = np.full(nH, -1, np.int64)
    nxt = np.full(nH, -1, np.int64)
    if closed.any():
        c = np.flatnonzero(closed)
        eg = end_Q[c] // S
        r = star.find(end_face[c], eg)
        end_pt[c] = np.where(r >= 0, pts.star_point[np.maximum(r, 0)], -1)
        nxt[c] = halfedges.find(end_face[c], eg, (end_d[c] + 1) % 4)
        lost[c[r < 0]] = True          # ended at no grid point (a guard, as above)
        closed[c[r < 0]] = False
    cat = lambda xs, dt: np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)   # noqa: E731
    ct, ch, cl = cat(ct, np.int64), cat(ch, np.int64), cat(cl, float)
    order = np.argsort(ct, kind="stable")          # rounds were appended in order
    return Traces(start=start_pt, end=end_pt, next=nxt, start_face=sf, start_dir=m,
                  cross_trace=ct[order], cross_halfedge=ch[order], cross_t=cl[order],
                  n_open=int((~closed & ~lost).sum()), n_lost=int(lost.sum()))
