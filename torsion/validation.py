"""Validation and repair of raw triangle-mesh arrays (V, F), before any topology is built.

:func:`validate` checks, in this order, and refuses with a :class:`~torsion.errors.MeshError`
naming the first offending element in the *input's* numbering (the row of ``F`` as given, or
the file's face number and line when the mesh came from a file):

1. ``V`` is an (n, 3) (or (n, 2)) real array, ``F`` an (m, 3) integer array (Python's
   ``operator.index`` rule: floats, booleans and strings are not indices);
2. finite coordinates, indices in range;
3. faces that repeat a vertex (kind ``repeated_vertex``)   (repair: removed);
4. duplicate faces, in any order or orientation  (repair: the first one in input order is kept,
   except in a *fin* — faces of both orientations on one vertex set whose single face would
   leave an edge on three or more faces, e.g. a back-to-back pair glued to the surface along an
   edge — where every face of the set is removed: no choice of one face is manifold);
5. unreferenced vertices                   (always dropped, with a TorsionWarning);
6. the mesh's extent (bounding-box diagonal) inside :data:`EXTENT_RANGE`;
7. zero-area faces: double area ≤ 1e-12 ℓmax² (the face's own shape), or ℓmax below 2⁻⁴³ of the
   extent (below the precision of the coordinates)   (kept with ``mollify=True``, the default:
   the mesh mollifies its metric; otherwise refused, or removed with repair).

Scale.  Every quantity is computed on the positions rescaled by an exact power of two,
``V · 2^-e`` with ``2^e`` the nearest power of two to the extent (multiplying by a power of two
rounds nothing), and scaled back; so the tests are relative to the mesh's own size and the same
at every scale inside the supported range.  Outside ``1e-100 .. 1e100`` squared lengths, areas
(∝ extent²) and heat times would leave the normal float64 range (≈ 1e±308 for extent⁴-sized
intermediate products), so such a mesh is refused with its extent and how to rescale it.

Repairs are listed in the returned notes; the maps ``vertex_map`` / ``face_map`` take the
returned arrays' indices back to the input's.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import metric
from .errors import MeshError, TorsionWarning

__all__ = ["validate", "Validated", "ElementNames", "EXTENT_RANGE", "REPAIR_HINT", "extent_of",
           "validate_lengths", "ValidatedMetric", "check_lengths"]

#: Supported bounding-box diagonals (inclusive).
EXTENT_RANGE = (1e-100, 1e100)
#: Appended to refusals that ``repair=True`` fixes.
REPAIR_HINT = "repair=True (command line: --repair)"

_ZERO_AREA = 1e-12          # double area ≤ this · ℓmax²  (the face's own shape)
_SPECK = 2.0 ** -43         # ℓmax ≤ this · extent        (≈ 1.1e-13: below coordinate precision)


@dataclass
class ElementNames:
    """Names elements of the current arrays in the input's numbering (for error messages)."""
    face_map: np.ndarray | None = None        # current face → input row (None: identity)
    vertex_map: np.ndarray | None = None      # current vertex → input vertex
    source: object = None                     # readers.FaceSource of the file, if any

    def face_index(self, t) -> int:
        return int(t if self.face_map is None else self.face_map[int(t)])

    def face(self, t) -> str:
        i = self.face_index(t)
        if self.source is not None:
            return self.source.describe(i)
        return f"face {i}"

    def faces(self, ts, last: str = ", ") -> str:
        """The distinct input faces of the triangles ``ts``, in order of first appearance (two
        triangles of one file polygon are named once: ``"2 triangles of face 5 (line 9)"``);
        ``last`` joins the last two names (``" and "`` for a pair)."""
        names = [self.face(t) for t in ts]
        distinct = list(dict.fromkeys(names))
        said = [n if names.count(n) == 1 else f"{names.count(n)} triangles of {n}" for n in distinct]
        return said[0] if len(said) == 1 else ", ".join(said[:-1]) + last + said[-1]

    def vertex(self, v) -> int:
        return int(v if self.vertex_map is None else self.vertex_map[int(v)])

    def vertices(self, vs) -> tuple:
        return tuple(self.vertex(v) for v in vs)


@dataclass
class Validated:
    V: np.ndarray                 # (n, 3) float64, referenced vertices only
    F: np.ndarray                 # (m, 3) int64
    notes: list
    names: ElementNames
    extent: float                 # bounding-box diagonal
    scale: float                  # exact power of two: V * scale has extent in [0.7, 1.4]
    geometry: dict = field(default_factory=dict)   # face_areas, he_lengths
    n_input_vertices: int = 0
    degenerate: np.ndarray | None = None          # zero-area faces kept for mollification (mask)


def extent_of(V: np.ndarray) -> float:
    """Bounding-box diagonal of ``V``, computed without overflow or underflow."""
    if len(V) == 0:
        return 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        p = np.ptp(V, axis=0)
    if not np.all(np.isfinite(p)):
        return math.inf
    m = float(p.max())
    if m == 0.0:
        return 0.0
    return m * float(np.sqrt(np.sum((p / m) ** 2)))


def _kind_check(V, F):
    """V as float64 (n, 3), F as int64 (m, 3); MeshError for anything else."""
    if V is None:
        raise MeshError("vertex positions V are missing (got None): pass an (n, 3) array of coordinates",
                        kind="bad_vertices")
    try:
        Va = np.asarray(V)
    except (TypeError, ValueError):
        Va = None
    if Va is None or Va.dtype == object or Va.dtype.kind not in "iuf":
        what = (type(V).__name__ if Va is None or Va.ndim else type(Va.item()).__name__
                ) if Va is None or Va.dtype == object else f"dtype {Va.dtype}"
        raise MeshError(f"vertex positions V must be an (n, 3) array of real numbers, got {what}",
                        kind="bad_vertices")
    if Va.ndim != 2 or Va.shape[1] not in (2, 3):
        raise MeshError(f"vertex positions V must be an (n, 3) array, got shape {Va.shape}", kind="bad_vertices")
    Va = np.array(Va, dtype=np.float64)
    if Va.shape[1] == 2:
        Va = np.hstack([Va, np.zeros((len(Va), 1))])
    if F is None:
        raise MeshError("faces F are missing (got None): pass an (m, 3) integer array", kind="bad_indices")
    try:
        Fa = np.asarray(F)
    except (TypeError, ValueError):
        Fa = None
    if Fa is None or Fa.dtype == object or (Fa.ndim != 2 and Fa.dtype.kind in "iufb"):
        raise MeshError("faces are not triangles: F must be an (m, 3) integer array "
                        "(polygons of mixed size found)", kind="not_triangles")
    if Fa.dtype.kind not in "iu":
        hint = ""
        if Fa.dtype.kind == "f":
            hint = " (F.astype(int) if they are whole numbers)"
        raise MeshError(f"face indices F must be integers, got dtype {Fa.dtype}{hint}", kind="bad_indices")
    if Fa.ndim != 2:
        raise MeshError(f"faces F must be an (m, 3) array, got shape {Fa.shape}", kind="not_triangles")
    if Fa.shape[1] != 3:
        raise MeshError(f"faces are not triangles: F has {Fa.shape[1]} vertices per face "
                        "(triangulate first, e.g. igl.polygons_to_triangles)", kind="not_triangles")
    if len(Fa) == 0:
        raise MeshError("the mesh has no faces", kind="empty")
    if Fa.dtype.kind == "u" and Fa.dtype.itemsize >= 8 and Fa.max() > np.iinfo(np.int64).max:
        raise MeshError(f"face index {int(Fa.max())} is out of range", kind="index_out_of_range")
    return Va, Fa.astype(np.int64)


def _duplicate_pairs(F: np.ndarray, nV: int) -> np.ndarray:
    """(k, 2) pairs (first, later) of faces with the same vertex set, first in input order."""
    if nV < 2_000_000:                       # (lo n + mid) n + hi fits in int64
        a, b, c = F[:, 0], F[:, 1], F[:, 2]
        lo = np.minimum(np.minimum(a, b), c)
        hi = np.maximum(np.maximum(a, b), c)
        n = np.int64(nV)
        key = (lo * n + (a + b + c - lo - hi)) * n + hi
        order = np.argsort(key)
        ks = key[order]
        same = ks[1:] == ks[:-1]
        if not same.any():                   # the usual case: one sort, one comparison
            return np.zeros((0, 2), np.int64)
        order = np.argsort(key, kind="stable")     # rare: equal keys in input order
        ks = key[order]
        same = ks[1:] == ks[:-1]
        new = np.concatenate([[True], ~same])
        first_of_run = order[np.flatnonzero(new)][np.cumsum(new) - 1]
        d = np.flatnonzero(~new)
        return np.stack([first_of_run[d], order[d]], axis=1)
    Fs = np.sort(F, axis=1)
    _, first, inv, cnt = np.unique(Fs, axis=0, return_index=True, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    d = np.flatnonzero(cnt[inv] > 1)
    d = d[d != first[inv[d]]]
    return np.stack([first[inv[d]], d], axis=1)


def validate(V, F, repair: bool = False, source=None, stacklevel: int = 3, mollify: bool = True) -> Validated:
    """Check (and with ``repair=True`` fix what can be fixed in) the arrays ``(V, F)``.

    ``source`` (a :class:`torsion.readers.FaceSource`) names faces as the file does.
    ``mollify=True``: zero-area faces are kept and flagged in ``degenerate`` (the mesh mollifies
    its metric, Sharp & Crane 2020); ``False``: refused, or removed with ``repair=True``.
    Returns a :class:`Validated`; raises :class:`MeshError` otherwise (see the module docstring).
    """
    notes: list[str] = []
    V, F = _kind_check(V, F)
    names = ElementNames(source=source)
    n_input = len(V)
    if not np.isfinite(V).all():
        bad = ~np.all(np.isfinite(V), axis=1)
        v = int(np.flatnonzero(bad)[0])
        raise MeshError(f"vertex {v} has a NaN or infinite coordinate ({int(bad.sum())} such vertices)",
                        kind="nonfinite_vertex", elements=np.flatnonzero(bad))
    if F.min() < 0 or F.max() >= len(V):
        out = (F < 0) | (F >= len(V))
        f = int(np.flatnonzero(out.any(axis=1))[0])
        raise MeshError(f"{names.face(f)} has vertex index {int(F[f][out[f]][0])} out of range "
                        f"[0, {len(V) - 1}]", kind="index_out_of_range",
                        elements=np.flatnonzero(out.any(axis=1)))
    keep = np.ones(len(F), bool)
    rep = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    if rep.any():
        if not repair:
            f = int(np.flatnonzero(rep)[0])
            raise MeshError(f"{names.face(f)} repeats a vertex {tuple(int(x) for x in F[f])}: a triangle needs "
                            f"three distinct vertices (an edge from a vertex to itself has no gluing; "
                            f"{int(rep.sum())} such faces; {REPAIR_HINT} removes them)",
                            kind="repeated_vertex", elements=np.flatnonzero(rep))
        keep &= ~rep
        notes.append(f"removed {int(rep.sum())} faces that repeat a vertex (repair=True)")
    pairs = _duplicate_pairs(F, len(V))
    if len(pairs) and not repair:
        pairs = pairs[keep[pairs[:, 0]] & keep[pairs[:, 1]]]
    if len(pairs):
        fins, crowded = _fins(F, keep, pairs, len(V))
        n_fins = len(np.unique(pairs[fins, 0]))
        if repair:
            n_dup = int(keep[pairs[:, 1]].sum())
            keep[pairs[:, 1]] = False
            if n_fins:
                f1, f2 = (int(x) for x in pairs[np.flatnonzero(fins)[0]])
                keep[pairs[fins, 0]] = False
                what = ("both faces of 1 back-to-back duplicate pair (a fin: " if n_fins == 1 else
                        f"the {n_fins + int(fins.sum())} faces of {n_fins} back-to-back duplicate pairs (fins; first: ")
                notes.append(f"removed {what}{names.faces([f1, f2], ' and ')}, vertices {tuple(int(x) for x in F[f1])}): "
                             f"keeping one would leave {crowded} (repair=True)")
            if n_dup > int(fins.sum()):
                notes.append(f"removed {n_dup - int(fins.sum())} duplicate faces, keeping the first of each "
                             "(repair=True)")
        else:
            f1, f2 = (int(x) for x in pairs[0])
            opp = " with opposite orientation" if _opposite(F[[f1]], F[[f2]])[0] else ""
            fix = "keeps the first of each"
            if fins[0]:
                fix = (f"removes both: keeping one would leave {crowded}, a fin"
                       + ("" if n_fins == 1 else f"; it keeps the first of the others and removes all {n_fins} fins"))
            elif n_fins:
                fix += f" and removes both faces of the {n_fins} back-to-back pairs (fins) where one would leave a " \
                       "non-manifold edge"
            raise MeshError(f"duplicate faces{opp}: {names.faces([f1, f2], ' and ')} (vertices "
                            f"{tuple(int(x) for x in F[f1])}; {len(pairs)} duplicates; {REPAIR_HINT} "
                            f"{fix})", kind="duplicate_face", elements=pairs[:, 1])
    face_map = np.flatnonzero(keep)
    if len(face_map) == 0:
        raise MeshError("the mesh has no faces left after removing the degenerate ones", kind="empty")
    if len(face_map) < len(F):
        F = F[face_map]
        names.face_map = face_map
    V, F, vertex_map = _drop_unreferenced(V, F, notes, stacklevel)
    names.vertex_map = vertex_map
    extent = extent_of(V)
    lo, hi = EXTENT_RANGE
    if not (lo <= extent <= hi):
        if extent == 0.0:
            raise MeshError("every vertex of the mesh is at the same position (extent 0): all faces have "
                            "zero area", kind="zero_area_face", elements=np.arange(len(F)))
        sugg = "" if not math.isfinite(extent) else f"; e.g. multiply V by {2.0 ** -round(math.log2(extent)):.3g}"
        raise MeshError(f"the mesh's extent (bounding-box diagonal) {extent:.3g} is outside the supported "
                        f"range {lo:g}..{hi:g}, where squared lengths, areas and heat times stay normal "
                        f"float64 numbers: rescale the vertex positions to a size in that range{sugg}",
                        kind="scale")
    scale = 2.0 ** -round(math.log2(extent))
    dbl, lengths = _normalised_geometry(V * scale, F)
    lmax = lengths.max(axis=1)
    zero = (dbl <= _ZERO_AREA * lmax * lmax) | (lmax <= _SPECK * extent * scale)
    degenerate = None
    remove = zero
    if zero.any() and mollify:
        # a zero-area face on an edge that more than two faces share (a degenerate fin) cannot
        # be kept: with repair it is removed, the others are kept with a mollified metric
        remove = zero & _on_crowded_edge(F, len(V))
        if remove.any() and not repair:
            f = int(np.flatnonzero(remove)[0])
            raise MeshError(f"zero-area {names.face(f)} (vertices {names.vertices(F[f])}) lies on an edge that "
                            f"more than two faces share ({int(remove.sum())} such faces; {REPAIR_HINT} "
                            "removes them)", kind="zero_area_face", elements=np.flatnonzero(remove))
        keep_zero = zero & ~remove
        degenerate = keep_zero if keep_zero.any() else None
    if remove.any():
        if not repair:
            f = int(np.flatnonzero(zero)[0])
            raise MeshError(f"zero-area {names.face(f)} (vertices {names.vertices(F[f])}; "
                            f"{int(zero.sum())} degenerate faces in all; mollify=True keeps them with a "
                            f"mollified metric, {REPAIR_HINT} removes them)",
                            kind="zero_area_face", elements=np.flatnonzero(zero))
        ok = ~remove
        if not ok.any():
            raise MeshError("every face of the mesh has zero area", kind="zero_area_face",
                            elements=np.arange(len(F)))
        why = "on edges shared by more than two faces; " if mollify else ""
        notes.append(f"removed {int(remove.sum())} zero-area faces ({why}repair=True; they leave small holes)")
        fm = names.face_map if names.face_map is not None else np.arange(len(F))
        names.face_map = fm[ok]
        F, dbl, lengths = F[ok], dbl[ok], lengths[ok]
        if degenerate is not None:
            degenerate = degenerate[ok]
        vm = names.vertex_map if names.vertex_map is not None else np.arange(len(V))
        V, F, vm2 = _drop_unreferenced(V, F, notes, stacklevel, warn=False)
        if vm2 is not None:
            names.vertex_map = vm[vm2]
        extent = extent_of(V)
        scale = 2.0 ** -round(math.log2(extent))
        dbl, lengths = _normalised_geometry(V * scale, F)
    geometry = {"face_areas": 0.5 * dbl / (scale * scale), "he_lengths": lengths[:, [2, 0, 1]] / scale}
    return Validated(V=V, F=F, notes=notes, names=names, extent=extent, scale=scale, geometry=geometry,
                     n_input_vertices=n_input, degenerate=degenerate)


def _on_crowded_edge(F: np.ndarray, nV: int) -> np.ndarray:
    """(m,) True for the faces with an edge (vertex pair) that more than two faces contain."""
    a, b = F.ravel(), F[:, [1, 2, 0]].ravel()
    key = np.minimum(a, b) * np.int64(nV) + np.maximum(a, b)
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    return (cnt[inv.ravel()] > 2).reshape(-1, 3).any(axis=1)


def _opposite(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(k,) True where triangles ``A[i]`` and ``B[i]`` (same vertex set) run in opposite
    directions: ``B[i]`` is not a cyclic rotation of ``A[i]``."""
    r = np.arange(len(A))
    at = np.argmax(B == A[:, :1], axis=1)                  # where A's first vertex sits in B
    return B[r, (at + 1) % 3] != A[:, 1]


def _fins(F: np.ndarray, keep: np.ndarray, pairs: np.ndarray, nV: int):
    """Which duplicate ``pairs`` (first, later) belong to a *fin*: a vertex set with faces of both
    orientations whose first face, kept alone (every later duplicate removed, and the faces not
    in ``keep``), would have an edge on more than two faces — a back-to-back pair glued to the
    surface along an edge, or a cap over three surface edges.  Keeping one face of a fin cannot
    give a manifold mesh, so ``repair`` removes every face of it; any other duplicate set keeps
    its first face (same orientation, a face doubled on the surface, a lone two-face pillow).

    Returns ``(fins, crowded)``: (k,) bool over the pairs, and the first fin's offending edge in
    words (``"edge (0, 12) shared by 3 faces"``; None without fins)."""
    kept = keep.copy()
    kept[pairs[:, 1]] = False
    on_crowded = np.zeros(len(F), bool)
    on_crowded[kept] = _on_crowded_edge(F[kept], nV)
    live = pairs[keep[pairs[:, 0]]]                    # faces repeating a vertex are gone already
    both = np.zeros(len(F), bool)
    both[live[_opposite(F[live[:, 0]], F[live[:, 1]]), 0]] = True
    fins = (on_crowded & both)[pairs[:, 0]]
    if not fins.any():
        return fins, None
    f = F[pairs[np.flatnonzero(fins)[0], 0]]
    Fk = F[kept]
    for i, j in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
        n = int(((Fk == i).any(axis=1) & (Fk == j).any(axis=1)).sum())
        if n > 2:
            return fins, f"edge {(int(min(i, j)), int(max(i, j)))} shared by {n} faces"
    return fins, "a non-manifold edge"                   # pragma: no cover  (on_crowded found one)


def _drop_unreferenced(V, F, notes, stacklevel, warn: bool = True):
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    if used.all():
        return V, F, None
    n_un = int((~used).sum())
    remap = np.cumsum(used) - 1
    msg = f"dropped {n_un} unreferenced vertices (first: {int(np.flatnonzero(~used)[0])})"
    notes.append(msg)
    if warn:
        warnings.warn(msg, TorsionWarning, stacklevel=stacklevel + 1)
    return V[used], remap[F], np.flatnonzero(used)


def _normalised_geometry(Vn: np.ndarray, F: np.ndarray):
    """Double areas and the (m, 3) lengths of the edges opposite each corner (libigl's
    ``doublearea`` and ``edge_lengths``), on positions of extent ≈ 1 (no overflow, no underflow)."""
    import igl
    Vn = np.ascontiguousarray(Vn)
    F = np.ascontiguousarray(F)
    return np.asarray(igl.doublearea(Vn, F)).ravel(), np.asarray(igl.edge_lengths(Vn, F))


# ------------------------------------------------------------------------------ metric meshes
@dataclass
class ValidatedMetric:
    F: np.ndarray                 # (m, 3) int64
    edges: np.ndarray | None      # (m, 3) int64 edge id per halfedge, or None (vertex pairs)
    lengths: np.ndarray           # as given: (nE,) per edge or (m, 3) per halfedge (checked by check_lengths)
    nV: int


def _face_array(F) -> np.ndarray:
    _, Fa = _kind_check(np.zeros((0, 3)), F)
    return Fa


def validate_lengths(F, lengths, edges=None) -> ValidatedMetric:
    """Check the faces, the optional explicit gluing ``edges`` and the edge ``lengths`` of a mesh
    given by its metric alone (:meth:`torsion.mesh.Mesh.from_lengths`), refusing with a
    :class:`MeshError` naming the element: non-integer or negative indices, a vertex no face
    uses, non-finite or non-positive lengths, the two halfedges of an edge given different
    lengths, lengths outside :data:`EXTENT_RANGE`, and a face that fails the strict triangle
    inequality (``degenerate_face``: mollify it first, :func:`torsion.metric.mollify`).  Without
    ``edges`` the mesh must be a simplicial complex (no face repeats a vertex, no duplicate
    faces); with them it may be a Δ-complex (edges ids 0..nE−1, each on one or two halfedges;
    two edges may join the same vertices, but no edge may join a vertex to itself)."""
    F = _face_array(F)
    nF = len(F)
    if F.min() < 0:
        f = int(np.flatnonzero((F < 0).any(axis=1))[0])
        raise MeshError(f"face {f} has a negative vertex index {int(F[f].min())}", kind="index_out_of_range",
                        elements=np.array([f]))
    nV = int(F.max()) + 1
    used = np.zeros(nV, bool)
    used[F.ravel()] = True
    if not used.all():
        v = int(np.flatnonzero(~used)[0])
        raise MeshError(f"vertex {v} is used by no face ({int((~used).sum())} such vertices below the "
                        f"largest index {nV - 1}): number the vertices of a metric mesh 0..n−1",
                        kind="unreferenced_vertex", elements=np.flatnonzero(~used))
    if edges is not None:
        try:
            Ea = np.asarray(edges)
        except (TypeError, ValueError):
            Ea = None
        if Ea is None or Ea.dtype.kind not in "iu" or Ea.shape != F.shape:
            what = "not an integer array" if Ea is None or Ea.dtype.kind not in "iu" else f"shape {Ea.shape}"
            raise MeshError(f"edges must be an ({nF}, 3) integer array (the edge of halfedge c of face f), "
                            f"got {what}", kind="bad_edges")
        Ea = Ea.astype(np.int64)
        nE = int(Ea.max()) + 1
        if Ea.min() < 0:
            raise MeshError(f"edges has a negative edge id {int(Ea.min())}", kind="bad_edges")
        cnt = np.bincount(Ea.ravel(), minlength=nE)
        if (cnt == 0).any():
            e = int(np.flatnonzero(cnt == 0)[0])
            raise MeshError(f"edge id {e} is carried by no halfedge (ids must be 0..nE−1)", kind="bad_edges")
        if (cnt > 2).any():
            e = int(np.flatnonzero(cnt > 2)[0])
            faces = np.unique(np.flatnonzero((Ea == e).any(axis=1)))
            raise MeshError(f"non-manifold edge {e}: carried by {int(cnt[e])} halfedges (faces "
                            f"{', '.join(str(int(x)) for x in faces)})", kind="non_manifold_edge",
                            elements=np.array([e]))
        loop = F == np.roll(F, -1, axis=1)                 # halfedge c runs F[c] → F[c+1]
        if loop.any():
            f, c = (int(x) for x in np.argwhere(loop)[0])
            raise MeshError(f"edge {int(Ea[f, c])} (halfedge {c} of face {f}) joins vertex {int(F[f, c])} to "
                            "itself: self-loop edges are not supported", kind="self_loop",
                            elements=np.array([int(Ea[f, c])]))
        edges = Ea
    else:
        rep = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
        if rep.any():
            f = int(np.flatnonzero(rep)[0])
            raise MeshError(f"face {f} repeats a vertex {tuple(int(x) for x in F[f])}: a Δ-complex needs its "
                            "gluing, pass edges=", kind="repeated_vertex", elements=np.flatnonzero(rep))
        pairs = _duplicate_pairs(F, nV)
        if len(pairs):
            f1, f2 = (int(x) for x in pairs[0])
            raise MeshError(f"duplicate faces {f1} and {f2} (vertices {tuple(int(x) for x in F[f1])}): a "
                            "Δ-complex needs its gluing, pass edges=", kind="duplicate_face", elements=pairs[:, 1])
    try:
        La = np.asarray(lengths, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError("lengths must be an array of real numbers", kind="bad_lengths") from None
    return ValidatedMetric(F=F, edges=edges, lengths=La, nV=nV)


def check_lengths(La: np.ndarray, he_edge: np.ndarray, nE: int, nF: int) -> tuple[np.ndarray, float]:
    """The (nF, 3) halfedge lengths from ``La`` — (nE,) per edge, or (nF, 3) per halfedge, the
    two halfedges of an edge agreeing to 1e-12 — and the exact power of two that brings the
    largest to ≈ 1; :class:`MeshError` for non-finite, non-positive or out-of-range lengths and
    for faces that fail the strict triangle inequality."""
    if La.shape == (nE,):
        L = La[he_edge].reshape(nF, 3)
    elif La.shape == (nF, 3):
        L = La
        flat = L.ravel()
        # per edge: the spread between its halfedges' lengths
        hi = np.full(nE, -np.inf)
        lo = np.full(nE, np.inf)
        np.maximum.at(hi, he_edge, flat)
        np.minimum.at(lo, he_edge, flat)
        bad = ~(hi - lo <= 1e-12 * np.abs(hi))
        if bad.any() and np.all(np.isfinite(flat)):
            e = int(np.flatnonzero(bad)[0])
            raise MeshError(f"edge {e} has two different lengths in its two faces ({lo[e]:.17g} and {hi[e]:.17g})",
                            kind="bad_lengths", elements=np.flatnonzero(bad))
    else:
        raise MeshError(f"lengths must have shape ({nE},) (one per edge) or ({nF}, 3) (one per halfedge), "
                        f"got {La.shape}", kind="bad_lengths")
    if not np.all(np.isfinite(L)):
        f = int(np.flatnonzero(~np.isfinite(L).all(axis=1))[0])
        raise MeshError(f"face {f} has a NaN or infinite edge length", kind="bad_lengths", elements=np.array([f]))
    if not np.all(L > 0):
        f = int(np.flatnonzero(~(L > 0).all(axis=1))[0])
        raise MeshError(f"face {f} has a zero or negative edge length {float(L[f].min()):g} (mollify first: "
                        "torsion.metric.mollify)", kind="degenerate_face", elements=np.array([f]))
    lmax = float(L.max())
    lo, hi = EXTENT_RANGE
    # as Mesh(V, F): the size (here the longest edge, at most the extent) within the range, scaled
    # by a power of two; every length then ≥ 2^-100 of it keeps squares and areas normal
    if not (lo * 2.0 ** -20 <= lmax <= hi) or not (float(L.min()) >= lmax * 2.0 ** -100):
        raise MeshError(f"edge lengths {float(L.min()):.3g}..{lmax:.3g} are outside the supported range "
                        f"(the longest {lo:g}..{hi:g}, the shortest at least 2^-100 of it): rescale them",
                        kind="scale")
    scale = 2.0 ** -round(math.log2(lmax))
    # the margin's sign is that of the scaled lengths' (× scale is exact in the range checked above)
    margin = metric.triangle_inequality_margin(L)
    if not np.all(margin > 0):
        bad = ~(margin > 0)
        f = int(np.flatnonzero(bad)[0])
        raise MeshError(f"face {f} fails the strict triangle inequality (lengths {tuple(float(x) for x in L[f])}; "
                        f"{int(bad.sum())} such faces): mollify the lengths first (torsion.metric.mollify)",
                        kind="degenerate_face", elements=np.flatnonzero(bad))
    return np.ascontiguousarray(L), scale
