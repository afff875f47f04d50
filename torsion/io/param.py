"""OBJ files of parametrizations and quad meshes (issue 19).

* :func:`write_uv_obj` — a triangle mesh with per-corner texture coordinates: ``v`` lines, then
  ``vt`` lines, then ``f a/ta b/tb c/tc``.  A vertex gets one ``vt`` per distinct coordinate
  pair among its corners, so corners where the map is continuous share an index and a seam
  vertex has one ``vt`` per side (what Blender, MeshLab and libigl's ``readOBJ`` expect of a
  texture atlas);
* :func:`write_quad_obj` — a polygon mesh: ``v`` lines, then ``f a b c d`` per quad (and one
  ``f`` line per other polygon, if any).

Indices are 1-based as OBJ wants; numbers are written with 17 significant digits, so reading a
file back gives the same floats.  Every writer is atomic (:mod:`torsion.io.atomic`); I/O
functions take the file first (like ``numpy.save``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_write

__all__ = ["write_uv_obj", "write_quad_obj", "corner_texture_indices"]


def _rows(fmt: str, a: np.ndarray) -> str:
    if len(a) == 0:
        return ""
    return "\n".join(fmt % tuple(r) for r in a.tolist()) + "\n"


def _points(V, what: str, dim: int) -> np.ndarray:
    try:
        V = np.asarray(V, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a numeric (n, {dim}) array") from None
    if V.ndim != 2 or V.shape[1] != dim:
        raise InputError(f"{what} must have shape (n, {dim}), got {V.shape}")
    if not np.isfinite(V).all():
        raise InputError(f"{what} has a non-finite entry (row {int(np.flatnonzero(~np.isfinite(V).all(1))[0])})")
    return V


def _faces(F, n: int, what: str, width=None) -> np.ndarray:
    try:
        F = np.asarray(F)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be an integer array") from None
    if F.size == 0:
        return np.zeros((0, width or 3), np.int64)
    if F.ndim != 2 or (width is not None and F.shape[1] != width) or not np.issubdtype(F.dtype, np.integer):
        raise InputError(f"{what} must be an integer (m, {width or 'k'}) array, got {F.dtype} {F.shape}")
    if F.min() < 0 or F.max() >= n:
        raise InputError(f"{what} refers to vertex {int(F.max() if F.max() >= n else F.min())}, "
                         f"but there are {n} vertices")
    return F.astype(np.int64)


def corner_texture_indices(F, uv) -> tuple[np.ndarray, np.ndarray]:
    """``(TC, FTC)``: the distinct coordinate pairs per vertex and each corner's index into them.

    Corners of one vertex with bitwise-equal ``uv`` (after ``-0.0 → 0.0``) share a row of ``TC``;
    ``TC[FTC] == uv``.  ``F`` (m, 3), ``uv`` (m, 3, 2)."""
    F = np.asarray(F, np.int64)
    uv = np.asarray(uv, np.float64) + 0.0
    key = np.column_stack([F.ravel(), uv.reshape(-1, 2).view(np.int64)])
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    # number the rows in order of first use, so the file reads in corner order
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(first), np.int64)
    rank[order] = np.arange(len(first))
    TC = uv.reshape(-1, 2)[first[order]]
    return TC, rank[inv.ravel()].reshape(F.shape)


def write_uv_obj(path, V, F, uv, comments=()) -> Path:
    """Triangle mesh ``(V, F)`` with per-corner texture coordinates ``uv`` (m, 3, 2) as OBJ.

    ``vt`` indices are shared by the corners of a vertex whose coordinates are equal
    (:func:`corner_texture_indices`); libigl's ``readOBJ`` returns ``TC[FTC] == uv``."""
    path = Path(path)
    V = _points(V, "V", 3)
    F = _faces(F, len(V), "F", 3)
    try:
        uv = np.asarray(uv, np.float64)
    except (TypeError, ValueError):
        raise InputError("uv must be a numeric (m, 3, 2) array") from None
    if uv.shape != (len(F), 3, 2):
        raise InputError(f"uv must have shape (m, 3, 2) = ({len(F)}, 3, 2), got {uv.shape}")
    if not np.isfinite(uv).all():
        raise InputError("uv has a non-finite entry")
    TC, FTC = corner_texture_indices(F, uv)
    idx = np.stack([F + 1, FTC + 1], axis=2).reshape(len(F), 6)
    head = "".join(f"# {c}\n" for c in comments)
    head += f"# {len(V)} vertices, {len(TC)} texture coordinates, {len(F)} faces (written by torsion)\n"
    with atomic_write(path, "w", encoding="ascii") as fh:
        fh.write(head)
        fh.write(_rows("v %.17g %.17g %.17g", V))
        fh.write(_rows("vt %.17g %.17g", TC))
        fh.write(_rows("f %d/%d %d/%d %d/%d", idx))
    return path


def write_quad_obj(path, V, Q, polygons=(), comments=()) -> Path:
    """Quad mesh ``(V, Q)`` (``Q`` (m, 4)) and any other ``polygons`` (lists of vertex ids) as OBJ;
    libigl's ``readOBJ`` of an all-quad file returns ``Q``."""
    path = Path(path)
    V = _points(V, "V", 3)
    Q = _faces(Q, len(V), "Q", 4)
    polys = [_faces(np.asarray(p).reshape(1, -1), len(V), "polygon") for p in polygons]
    head = "".join(f"# {c}\n" for c in comments)
    head += f"# {len(V)} vertices, {len(Q)} quads, {len(polys)} other faces (written by torsion)\n"
    with atomic_write(path, "w", encoding="ascii") as fh:
        fh.write(head)
        fh.write(_rows("v %.17g %.17g %.17g", V))
        fh.write(_rows("f %d %d %d %d", Q + 1))
        for p in polys:
            fh.write("f " + " ".join(str(int(i) + 1) for i in p[0]) + "\n")
    return path
