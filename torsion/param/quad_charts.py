"""Exact integer charts of an integer-grid map: the sanitisation step of quad extraction.

An integer-grid map (Bommes, Zimmer & Kobbelt 2009; Ebke, Bommes, Campen & Kobbelt 2013,
"QEx: robust quad mesh extraction", Sec. 3) gives every face ``f`` its own chart, the per-corner
coordinates ``uv[f, c]`` (grid units: the quad edges are the integer isolines).  Across an
interior edge the two faces' charts differ by a *grid automorphism*, the **transition**

    x_g = R^k x_f + t,     R = rotation by +90° (counter-clockwise),  k ∈ {0, 1, 2, 3},  t ∈ ℤ²,

derived here per edge from the two endpoints' coordinates in both faces and refused
(:class:`~torsion.errors.InputError` naming the edge) if it is not one to ``tol``.  A vertex where
the transitions around its fan turn by a quarter turn is a cone; its uv angle sum is
``2π − k·π/2`` for index ``k/4`` and it must sit at an integer point.

Combinatorial decisions (which grid point lies in which face, which edge an isoline crosses)
must agree between the two charts of an edge, so they are made on exact integers (QEx sanitises
its floats for the same reason): every coordinate becomes an int64 multiple of ``2^-q``
(:attr:`GridCharts.S` ``= 2^q``), coordinates within ``tol`` of an integer become that integer,
and every corner of a vertex is *set* to the image of one reference corner (the vertex's root)
under the composed transitions, so that the charts of adjacent faces agree exactly.  ``q`` is
chosen so that every orientation determinant of a face and a point within its reach fits in
int64: ``2 (s + q) + 2 ≤ 62`` with ``2^s`` above the largest face extent (in grid units) plus 3.
The snapped coordinates decide; the caller's floats give the positions (barycentric
coordinates), so snapping moves no output point.

Conventions of :mod:`torsion.mesh`: halfedge ``h = 3 f + c`` runs from corner ``c`` to ``c + 1``;
corner ``c`` of face ``f`` has index ``3 f + c``.  Directions ``m ∈ {0, 1, 2, 3}`` are
``R^m (1, 0)``: ``+u, +v, −u, −v``.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["GridCharts", "grid_charts", "DIRS", "rotate", "cross", "corner_min", "corner_max", "QUARTER"]

#: the four grid directions m = 0..3: +u, +v, −u, −v (R^m (1, 0))
DIRS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)
#: R^k as 2×2 integer matrices, R = rotation by +90°
_ROT = np.array([[[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]]], dtype=np.int64)
QUARTER = np.pi / 2

#: at most this many candidate grid points (bounding-box integer points of all faces)
MAX_CANDIDATES = 50_000_000


def rotate(x, k):
    """``R^k x`` for arrays ``x`` (..., 2) and quarter turns ``k`` (...) (int or float ``x``)."""
    k = np.asarray(k) % 4
    x = np.asarray(x)
    c = np.array([1, 0, -1, 0])[k]
    s = np.array([0, 1, 0, -1])[k]
    if x.dtype.kind == "f":
        c, s = c.astype(x.dtype), s.astype(x.dtype)
    out = np.empty(np.broadcast_shapes(x.shape, k.shape + (2,)), dtype=x.dtype)
    out[..., 0] = c * x[..., 0] - s * x[..., 1]
    out[..., 1] = s * x[..., 0] + c * x[..., 1]
    return out


def corner_min(x):
    """Per face, the smallest of the three corners' values (x: (nF, 3, ...)); faster than
    ``x.min(1)`` on the short middle axis."""
    return np.minimum(np.minimum(x[:, 0], x[:, 1]), x[:, 2])


def corner_max(x):
    """Per face, the largest of the three corners' values."""
    return np.maximum(np.maximum(x[:, 0], x[:, 1]), x[:, 2])


def cross(a, b):
    """2-D cross product ``a_u b_v − a_v b_u`` over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class GridCharts:
    """The exact charts of an integer-grid map (built by :func:`grid_charts`).

    Attributes
    ----------
    S : int
        ``2^q``: one grid unit in the integer coordinates.
    N : (nF, 3, 2) int64
        Snapped, exactly consistent corner coordinates in units of ``1/S``.
    lo, hi : (nF, 2) int64
        The integer points of face ``f``'s bounding box are ``lo[f] ≤ g ≤ hi[f]``.
    he_twin : (3 nF,) int64
        Opposite halfedge (−1 on the boundary).
    he_rot, he_shift : (3 nF,) int64, (3 nF, 2) int64
        Transition of halfedge ``h`` of face ``f`` into the chart of the face across it:
        ``x_g = R^rot x_f + shift`` (shift in grid units; 0 on the boundary).
    root : (nV,) int64
        Reference corner ``3 f + c`` of every vertex (the first corner of a boundary fan).
    corner_rot, corner_shift : (3 nF,), (3 nF, 2)
        Transform from the root corner's chart of the corner's vertex to the corner's chart.
    is_grid_vertex : (nV,) bool
        The vertex sits exactly at an integer point (after snapping).
    cone : (nV,) int64
        ``k`` of the cone index ``k/4`` from the uv angle sum ``2π − k π/2`` (interior vertices;
        0 on the boundary).
    max_extent : float
        Largest face extent (grid units, max-norm).
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _edge_name(mesh, i, j) -> str:
    return f"edge ({int(mesh.vertex_map[i])}, {int(mesh.vertex_map[j])})"


def _check_uv(mesh, uv, tol) -> tuple[np.ndarray, float]:
    try:
        uv = np.asarray(uv, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("uv must be a numeric (nF, 3, 2) array of per-corner coordinates") from None
    if uv.shape != (mesh.nF, 3, 2):
        raise InputError(f"uv must have shape (nF, 3, 2) = ({mesh.nF}, 3, 2) (per-corner coordinates), got {uv.shape}")
    bad = ~np.isfinite(uv).all(axis=(1, 2))
    if bad.any():
        f = int(np.flatnonzero(bad)[0])
        raise InputError(f"uv of {mesh.describe_face(f)} is not finite ({int(bad.sum())} such faces)")
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise InputError(f"tol must be a positive number, got {tol!r}") from None
    if not (np.isfinite(tol) and 0 < tol < 0.25):
        raise InputError(f"tol must be a positive number below 1/4 (grid units), got {tol!r}")
    return uv, tol


def _flipped_faces(mesh, uv) -> None:
    a = uv[:, 1] - uv[:, 0]
    b = uv[:, 2] - uv[:, 0]
    area = 0.5 * cross(a, b)
    bad = ~(area > 0)
    if bad.any():
        f = int(np.flatnonzero(bad)[0])
        what = "degenerate (zero area)" if area[f] == 0 else "flipped (negative orientation)"
        raise InputError(f"{mesh.describe_face(f)} is {what} in the uv map: signed area {area[f]:.3g} "
                         f"({int(bad.sum())} such faces); an integer-grid map orients every face positively")


def _transitions(mesh, uv, tol):
    """Per-halfedge transitions (rot, shift, twin) from the corner coordinates; refuses edges
    whose two charts are not related by a grid automorphism to ``tol``."""
    nH = 3 * mesh.nF
    twin = np.full(nH, -1, np.int64)
    rot = np.zeros(nH, np.int64)
    shift = np.zeros((nH, 2), np.int64)
    eh = mesh.edge_halfedges
    inner = np.flatnonzero(eh[:, 1] >= 0)
    if len(inner) == 0:
        return twin, rot, shift
    hL, hR = eh[inner, 0], eh[inner, 1]
    L, cL = np.divmod(hL, 3)
    R, cR = np.divmod(hR, 3)
    uLi, uLj = uv[L, cL], uv[L, (cL + 1) % 3]         # hL runs i → j in L
    uRj, uRi = uv[R, cR], uv[R, (cR + 1) % 3]         # hR runs j → i in R
    eL, eR = uLj - uLi, uRj - uRi
    k = np.rint(np.arctan2(cross(eL, eR), np.einsum("ij,ij->i", eL, eR)) / QUARTER).astype(np.int64) % 4
    t = np.rint(uRi - rotate(uLi, k))
    res = np.maximum(np.abs(rotate(uLi, k) + t - uRi).max(1), np.abs(rotate(uLj, k) + t - uRj).max(1))
    bad = ~(res <= tol)
    if bad.any():
        b = int(np.argmax(np.where(bad, res, -1)))
        e = inner[b]
        i, j = mesh.E[e]
        raise InputError(
            f"{_edge_name(mesh, i, j)} between {mesh.describe_face(L[b])} and {mesh.describe_face(R[b])}: "
            f"the two faces' uv are not related by a grid automorphism (a rotation by a multiple of 90° "
            f"and an integer translation): residual {res[b]:.3g} > tol {tol:g} for the closest one "
            f"(rotation {90 * int(k[b])}°, translation ({t[b, 0]:g}, {t[b, 1]:g})); "
            f"{int(bad.sum())} such edges")
    t = t.astype(np.int64)
    twin[hL], twin[hR] = hR, hL
    rot[hL], shift[hL] = k, t
    kinv = (-k) % 4                                    # x_L = R^-k x_R − R^-k t
    rot[hR], shift[hR] = kinv, -rotate(t, kinv)
    return twin, rot, shift


def _precision(uv) -> tuple[int, float]:
    """``q`` of the fixed-point coordinates (see the module docstring) and the largest extent."""
    extent = float((corner_max(uv) - corner_min(uv)).max()) if len(uv) else 0.0
    mag = float(np.abs(uv).max()) if len(uv) else 0.0
    s = int(np.ceil(np.log2(extent + 3.0)))
    m = int(np.ceil(np.log2(mag + 2.0)))
    q = min(30 - s, 50 - m)
    if q < 6:
        raise InputError(f"the uv map is too fine to extract exactly: a face spans {extent:.3g} grid units "
                         f"and coordinates reach {mag:.3g} (choose a coarser grid: a larger edge length)")
    return q, extent


def _snap(uv, S, tol) -> np.ndarray:
    """Fixed-point corner coordinates; those within ``tol`` of an integer become that integer."""
    r = np.rint(uv)
    near = np.abs(uv - r) <= tol
    N = np.rint(uv * S).astype(np.int64)
    N[near] = r[near].astype(np.int64) * S
    return N


def _fans(mesh, twin, rot, shift):
    """Root corner of every vertex and the transform root chart → corner chart of every corner,
    by pointer jumping along the fans (CW predecessor: the corner across the halfedge leaving
    the corner); returns also the closing link of interior fans for the holonomy check."""
    nC = 3 * mesh.nF
    cv = mesh.F.ravel()                                # vertex of corner c = 3f + j
    h2 = twin                                          # halfedge leaving corner c is h = c
    pred = np.where(h2 >= 0, 3 * (h2 // 3) + (h2 % 3 + 1) % 3, -1)
    lk = np.where(h2 >= 0, rot[np.maximum(h2, 0)], 0)          # link pred chart → corner chart
    lt = np.where((h2 >= 0)[:, None], shift[np.maximum(h2, 0)], 0)
    root = np.full(mesh.nV, nC, np.int64)
    np.minimum.at(root, cv, np.arange(nC))
    first = np.flatnonzero(pred < 0)                   # boundary fans start at their first corner
    root[cv[first]] = first
    interior = pred[root] >= 0
    rz = root[interior]                                # interior fans: cut the link into the root
    close_from, close_k, close_t = pred[rz], lk[rz], lt[rz].copy()
    anc = pred.copy()
    anc[root] = -1
    k = np.where(anc >= 0, lk, 0)
    t = np.where((anc >= 0)[:, None], lt, 0)
    while True:
        a = np.flatnonzero(anc >= 0)
        if len(a) == 0:
            break
        p = anc[a]
        new_t = rotate(t[p], k[a]) + t[a]
        new_k = (k[a] + k[p]) % 4
        new_anc = anc[p]
        t[a], k[a], anc[a] = new_t, new_k, new_anc
    return root, k, t, (np.flatnonzero(interior), rz, close_from, close_k, close_t)


def _cone_index(mesh, uv) -> np.ndarray:
    """``k`` of the index ``k/4`` from the uv angle sums ``2π − k π/2`` of interior vertices."""
    a = np.roll(uv, -1, axis=1) - uv                    # corner c → c+1
    b = np.roll(uv, 1, axis=1) - uv                     # corner c → c−1
    ang = np.arctan2(cross(a, b), np.einsum("fcx,fcx->fc", a, b))
    total = np.bincount(mesh.F.ravel(), weights=ang.ravel(), minlength=mesh.nV)
    k = np.rint((2 * np.pi - total) / QUARTER).astype(np.int64)
    k[mesh.is_boundary_vertex] = 0
    return k


def grid_charts(mesh, uv, tol: float = 1e-9) -> GridCharts:
    """Check ``uv`` (nF, 3, 2) as an integer-grid map of ``mesh`` and make its charts exact.

    Refuses (InputError naming the element): non-finite or wrongly shaped uv, a flipped or
    degenerate face, an edge whose two charts are not related by ``R^k x + t`` (t ∈ ℤ²) to
    ``tol``, a cone not at an integer point, transitions that do not close around a vertex.
    """
    uv, tol = _check_uv(mesh, uv, tol)
    _flipped_faces(mesh, uv)
    twin, rot, shift = _transitions(mesh, uv, tol)
    q, extent = _precision(uv)
    S = 1 << q
    N0 = _snap(uv, S, tol).reshape(-1, 2)
    root, ck, ct, (iv, rz, zc, zk, zt) = _fans(mesh, twin, rot, shift)
    cv = mesh.F.ravel()
    N = rotate(N0[root[cv]], ck) + ct * S
    # holonomy around interior fans: H = link(z → root) ∘ T(root → z) must fix the root exactly
    hk = (zk + ck[zc]) % 4
    ht = rotate(ct[zc], zk) + zt
    Nr = N0[rz]
    bad = (rotate(Nr, hk) + ht * S != Nr).any(1) | ((hk != 0) & (Nr % S != 0).any(1))
    if bad.any():
        b = int(np.flatnonzero(bad)[0])
        v = int(iv[b])
        u = uv.reshape(-1, 2)[rz[b]]
        if hk[b]:
            raise InputError(f"vertex {int(mesh.vertex_map[v])} is a cone (the charts turn by {90 * int(hk[b])}° "
                             f"around it) but is not at an integer point: uv = ({u[0]:.12g}, {u[1]:.12g}) "
                             f"({int(bad.sum())} such vertices); an integer-grid map puts every cone on the grid")
        raise InputError(f"the transitions around vertex {int(mesh.vertex_map[v])} do not close: they translate "
                         f"by ({int(ht[b, 0])}, {int(ht[b, 1])}) after one turn ({int(bad.sum())} such vertices)")
    N = N.reshape(-1, 3, 2)
    drift = np.abs(N / S - uv).max(axis=(1, 2))
    far = drift > max(1e-6, 1e3 * tol) + 2.0 / S
    if far.any():                    # cannot happen when every transition passed: kept as a guard
        f = int(np.argmax(drift))
        raise InputError(f"the uv map is not consistent around {mesh.describe_face(f)}: its corners move by "
                         f"{drift[f]:.3g} when the charts are made exact")
    o = cross(N[:, 1] - N[:, 0], N[:, 2] - N[:, 0])
    if (o <= 0).any():
        f = int(np.flatnonzero(o <= 0)[0])
        raise InputError(f"{mesh.describe_face(f)} becomes degenerate or flipped in the uv map once its "
                         f"corners are made exact (to 2^-{q} grid units, and integers within tol {tol:g}): "
                         f"its uv area is only {0.5 * cross(uv[f, 1] - uv[f, 0], uv[f, 2] - uv[f, 0]):.3g}")
    grid = (N0[root] % S == 0).all(1)
    lo = -((-corner_min(N)) // S)                     # integer bounding box of every face
    hi = corner_max(N) // S
    return GridCharts(S=S, q=q, N=N, lo=lo, hi=hi, he_twin=twin, he_rot=rot, he_shift=shift, root=root,
                      corner_rot=ck, corner_shift=ct, is_grid_vertex=grid, cone=_cone_index(mesh, uv),
                      max_extent=extent, tol=tol, uv=uv)
