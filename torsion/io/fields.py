"""Field exchange with other tools: Directional's raw fields and singularity files, per-face
vectors in PLY, and potpourri3d-style tangent coordinates with their basis.

I/O functions take the file first, then the mesh (like ``numpy.save`` and libigl's writers).

Directional (Vaxman et al.; ``directional::write_raw_field`` / ``read_raw_field``)
--------------------------------------------------------------------------------
A *raw field* file is plain text: a header line ``N nF``, then one line per face with the N
vectors of the face's N-direction field as ``x y z`` triples (N·3 numbers), counter-clockwise
about the face normal.  A *singularity* file (``write_singularities`` / ``read_singularities``)
is ``N count``, then one line ``element k`` per singular vertex, the index being k/N — the
same ``{vertex: k}`` convention as :func:`torsion.trivial_connection` with ``n = N``.

Direction constraints (``torsion optimal --constraints FILE``)
-------------------------------------------------------------
A *constraints* file is plain text, one constraint per line, ``element x y z``: a face (or, for
vertex fields, vertex) index and a 3-D direction, projected onto that element's tangent plane
(its length is ignored) — the layout of libigl's n-RoSy tutorial constraints (face index, then
the 3-D vector) and of :func:`torsion.optimal_field`'s ``constraints={element: vector}``.
Blank lines and ``#`` comments are skipped; an element listed twice is refused.
:func:`read_constraints` returns the ``{element: (x, y, z)}`` dict, :func:`write_constraints`
writes one.

Tangent coordinates (potpourri3d's ``transport_tangent_vector``, ``compute_log_map``)
------------------------------------------------------------------------------------
A tangent field is one 2-vector (or complex number) per vertex or face *in a tangent basis*;
the numbers mean nothing without the basis, so :func:`write_tangent_field` stores them together
(``.npz``: ``coords`` (n, 2), ``basis_x``, ``basis_y``, ``basis_n`` (n, 3) — or (1, 3) when every
row is in one tangent plane — and ``on``) and :class:`TangentField` turns them into 3-D vectors
or into another basis.  Two kinds occur:

* per-element tangent spaces — a transported vector field (potpourri3d's
  ``transport_tangent_vector`` with ``solver.get_tangent_frames()``,
  :func:`torsion.transport_tangent_vector` with :func:`torsion.vertex_tangent_basis`): the
  basis has one row per vertex;
* one tangent space — a log map: row x is log_s(x) ∈ T_s, in the frame of the *source* s
  (``basis = (X[s], Y[s], N[s])``, stored as (1, 3) rows).

The vertex tangent coordinates of both libraries are intrinsic (angles around a vertex rescaled
to 2π), so the 3-D vector x·basis_x + y·basis_y is the usual, approximate embedding (measured:
potpourri3d's transport read back and moved into torsion's basis agrees with torsion's own
transport to 0.3° on a jittered icosphere); coordinates in one library's basis are exact.

Every writer is atomic (:mod:`torsion.io.atomic`); every reader refuses a malformed file with a
:class:`~torsion.InputError` naming the file and the line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path, atomic_write
from .ply import read_ply, write_ply

__all__ = ["write_raw_field", "read_raw_field", "RawField", "write_singularities", "read_singularities",
           "write_face_field_ply", "read_face_field_ply", "write_tangent_field", "read_tangent_field",
           "TangentField", "rotations", "read_constraints", "write_constraints"]


def _mesh(mesh):
    from ..mesh import as_mesh

    if isinstance(mesh, tuple) and len(mesh) == 2:
        return as_mesh(*mesh)
    return as_mesh(mesh)


def _int(x, what: str) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise InputError(f"{what} must be an integer, got {x!r}")
    return int(x)


def rotations(vectors, normals, n: int) -> np.ndarray:
    """The n directions of an n-direction field: ``(m, n, 3)``, direction k the representative
    ``vectors`` (m, 3) rotated by 2πk/n counter-clockwise about ``normals`` (m, 3, unit)."""
    v = np.asarray(vectors, dtype=float)
    N = np.asarray(normals, dtype=float)
    w = np.cross(N, v)
    t = 2.0 * np.pi * np.arange(n) / n
    return np.cos(t)[None, :, None] * v[:, None, :] + np.sin(t)[None, :, None] * w[:, None, :]


def _face_directions(m, field, n: int) -> np.ndarray:
    """(nF, n, 3) directions from a representative (nF, 3), complex (nF,) in the face frames, or
    all n directions (nF, n, 3)."""
    a = np.asarray(field)
    if np.iscomplexobj(a):
        if a.shape != (m.nF,):
            raise InputError(f"a complex face field needs one value per face: expected ({m.nF},), got {a.shape}")
        e1, e2 = m.frames
        a = a.real[:, None] * e1 + a.imag[:, None] * e2
    a = np.asarray(a, dtype=float)
    if a.shape == (m.nF, 3):
        a = rotations(a, m.face_normals, n)
    if a.shape != (m.nF, n, 3):
        raise InputError(f"face field must be (nF, 3) vectors, complex (nF,) or (nF, n, 3) directions with "
                         f"nF = {m.nF}, n = {n}; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        f = int(np.flatnonzero(~np.isfinite(a).all(axis=(1, 2)))[0])
        raise InputError(f"face field has NaN or infinite values (first at face {f})")
    return a


# ------------------------------------------------------------------------------ Directional
@dataclass(frozen=True)
class RawField:
    """A Directional raw field: ``N`` and ``vectors`` (nF, N, 3), direction k of face f at
    ``vectors[f, k]``; ``representative`` is direction 0 (nF, 3)."""

    N: int
    vectors: np.ndarray

    @property
    def representative(self) -> np.ndarray:
        return self.vectors[:, 0]


def write_raw_field(path, mesh, field, n: int = 1) -> Path:
    """Write an n-direction face field as a Directional raw field (module docstring).

    ``field``: the representative direction per face (nF, 3), or complex (nF,) in the face
    frames (:attr:`Mesh.frames`, e.g. ``field`` of the viewer), or all n directions (nF, n, 3);
    the other directions are its rotations by 2πk/n about the face normal.  Numbers are written
    as Python's ``repr`` of the double (the shortest decimal that reads back to it, at most 17
    significant digits), so a round trip is exact.
    """
    n = _int(n, "n")
    if n < 1:
        raise InputError(f"n must be ≥ 1, got {n}")
    m = _mesh(mesh)
    D = _face_directions(m, field, n).reshape(m.nF, 3 * n)
    # each number as repr(float(x)) — the shortest text that reads back to the same double — in
    # one %-format of the whole table (the loop over numbers in C, not one Python call per number)
    row = " ".join(["%r"] * (3 * n)) + "\n"
    body = (row * m.nF) % tuple(D.ravel().tolist())
    path = Path(path)
    with atomic_write(path, "w", encoding="ascii") as fh:
        fh.write(f"{n} {m.nF}\n" + body)
    return path


def _numbers(path, line_no: int, text: str, what: str):
    try:
        return [float(t) for t in text.split()]
    except ValueError:
        raise InputError(f"{path}: line {line_no}: {what} must be numbers, got {text.strip()[:60]!r}") from None


def _lines(path):
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii", errors="strict")
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text file") from None
    return [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip()]


def read_raw_field(path, mesh=None) -> RawField:
    """Read a Directional raw field (module docstring); with ``mesh``, check that it has one row
    per face of it.  Refuses a malformed file with an :class:`~torsion.InputError` naming the line."""
    lines = _lines(path)
    if not lines:
        raise InputError(f"{path}: empty raw field file")
    head = _numbers(path, lines[0][0], lines[0][1], "the header 'N nF'")
    if len(head) != 2 or head[0] != int(head[0]) or head[1] != int(head[1]) or head[0] < 1 or head[1] < 0:
        raise InputError(f"{path}: line {lines[0][0]}: the header must be 'N nF' (two non-negative integers, N ≥ 1), "
                         f"got {lines[0][1].strip()[:60]!r}")
    N, nF = int(head[0]), int(head[1])
    rows = lines[1:]
    if len(rows) != nF:
        raise InputError(f"{path}: the header announces {nF} faces but the file has {len(rows)} rows")
    out = np.empty((nF, 3 * N))
    for f, (no, text) in enumerate(rows):
        vals = _numbers(path, no, text, "field values")
        if len(vals) != 3 * N:
            raise InputError(f"{path}: line {no} (face {f}): expected N·3 = {3 * N} numbers, got {len(vals)}")
        out[f] = vals
    if not np.all(np.isfinite(out)):
        f = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
        raise InputError(f"{path}: face {f} (line {rows[f][0]}) has NaN or infinite values")
    if mesh is not None:
        m = _mesh(mesh)
        if m.nF != nF:
            raise InputError(f"{path}: the raw field has {nF} faces but the mesh has {m.nF}")
    return RawField(N, out.reshape(nF, N, 3))


def write_singularities(path, singularities: dict, n: int) -> Path:
    """Write ``{vertex: k}`` (index k/n) as a Directional singularity file ``n count`` /
    ``vertex k`` lines (vertices in increasing order; k = 0 entries are dropped)."""
    n = _int(n, "n")
    if n < 1:
        raise InputError(f"n must be ≥ 1, got {n}")
    items = []
    for v, k in dict(singularities).items():
        v, k = _int(v, "singular vertex"), _int(k, f"index numerator k of vertex {v}")
        if v < 0:
            raise InputError(f"singular vertex {v} is negative")
        if k:
            items.append((v, k))
    items.sort()
    path = Path(path)
    with atomic_write(path, "w", encoding="ascii") as fh:
        fh.write(f"{n} {len(items)}\n" + "".join(f"{v} {k}\n" for v, k in items))
    return path


def read_singularities(path, mesh=None) -> tuple:
    """Read a Directional singularity file: ``(singularities, n)`` with ``singularities`` the
    ``{vertex: k}`` dict (index k/n) :func:`torsion.trivial_connection` takes.  With ``mesh``,
    check the vertices are in range.  A vertex listed twice is refused."""
    lines = _lines(path)
    if not lines:
        raise InputError(f"{path}: empty singularity file")
    head = _numbers(path, lines[0][0], lines[0][1], "the header 'N count'")
    if len(head) != 2 or head[0] != int(head[0]) or head[1] != int(head[1]) or head[0] < 1 or head[1] < 0:
        raise InputError(f"{path}: line {lines[0][0]}: the header must be 'N count' (integers, N ≥ 1), "
                         f"got {lines[0][1].strip()[:60]!r}")
    n, count = int(head[0]), int(head[1])
    rows = lines[1:]
    if len(rows) != count:
        raise InputError(f"{path}: the header announces {count} singularities but the file has {len(rows)} rows")
    sing = {}
    nV = _mesh(mesh).nV if mesh is not None else None
    for no, text in rows:
        vals = _numbers(path, no, text, "'vertex k'")
        if len(vals) != 2 or any(x != int(x) for x in vals):
            raise InputError(f"{path}: line {no}: expected two integers 'vertex k', got {text.strip()[:60]!r}")
        v, k = int(vals[0]), int(vals[1])
        if v < 0 or (nV is not None and v >= nV):
            raise InputError(f"{path}: line {no}: vertex {v} out of range" + (f" [0, {nV - 1}]" if nV else ""))
        if v in sing:
            raise InputError(f"{path}: line {no}: vertex {v} is listed twice")
        sing[v] = k
    return sing, n


def write_constraints(path, constraints: dict) -> Path:
    """Write ``{element: 3-vector}`` as a constraints file (module docstring), elements in
    increasing order."""
    items = []
    for k, v in dict(constraints).items():
        k = _int(k, "constrained element")
        vec = np.asarray(v, dtype=float).reshape(-1)
        if k < 0 or vec.shape != (3,) or not np.isfinite(vec).all():
            raise InputError(f"constraint {k}: need a non-negative element index and a finite 3-vector, got {v!r}")
        items.append((k, vec))
    items.sort(key=lambda kv: kv[0])
    path = Path(path)
    with atomic_write(path, "w", encoding="ascii") as fh:
        fh.write("# element x y z (torsion constraints file)\n"
                 + "".join(f"{k} {x!r} {y!r} {z!r}\n" for k, (x, y, z) in ((k, tuple(map(float, v))) for k, v in items)))
    return path


def read_constraints(path, count: int | None = None, element: str = "face") -> dict:
    """Read a constraints file: ``{element: (x, y, z)}``.  ``count``: the number of elements
    (faces or vertices) of the mesh, to check the indices; ``element`` names them in messages.
    Refuses a malformed file with an :class:`~torsion.InputError` naming the file and line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii", errors="strict")
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text file") from None
    out = {}
    for no, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        vals = _numbers(p, no, body, f"'{element} x y z'")
        if len(vals) != 4 or vals[0] != int(vals[0]):
            raise InputError(f"{p}: line {no}: expected '{element} x y z' (an integer and three numbers), "
                             f"got {body[:60]!r}")
        k = int(vals[0])
        if k < 0 or (count is not None and k >= count):
            raise InputError(f"{p}: line {no}: {element} {k} out of range" + (f" [0, {count - 1}]" if count else ""))
        if not np.all(np.isfinite(vals[1:])):
            raise InputError(f"{p}: line {no}: the direction has NaN or infinite values")
        if k in out:
            raise InputError(f"{p}: line {no}: {element} {k} is constrained twice")
        out[k] = tuple(vals[1:])
    if not out:
        raise InputError(f"{p}: no constraints in the file (expected lines '{element} x y z')")
    return out


# ------------------------------------------------------------------------------ PLY
def write_face_field_ply(path, mesh, field, n: int = 1, name: str = "field") -> Path:
    """The mesh as a PLY with the representative direction of an n-field per face as the face
    properties ``<name>_x, <name>_y, <name>_z`` (and ``comment <name> n=<n>``); ``field`` as in
    :func:`write_raw_field`.  :func:`read_face_field_ply` reads it back."""
    n = _int(n, "n")
    if n < 1:
        raise InputError(f"n must be ≥ 1, got {n}")
    m = _mesh(mesh)
    rep = _face_directions(m, field, n)[:, 0]
    return write_ply(path, m.V, m.F, face_data={name: rep}, comments=[f"{name} n={n}"])


def read_face_field_ply(path, name: str = "field") -> tuple:
    """``(V, F, vectors, n)`` from a PLY written by :func:`write_face_field_ply` (``n`` = 1 if
    the file has no ``<name> n=`` comment, e.g. a PLY with face vectors from another tool)."""
    from .ply import ply_header_lines, ply_vectors

    r = read_ply(path)
    n = 1
    for line in ply_header_lines(path):
        parts = line.split()
        if parts[:2] == ["comment", name] and len(parts) == 3 and parts[2].startswith("n="):
            try:
                n = int(parts[2][2:])
            except ValueError:
                raise InputError(f"{path}: bad comment {line!r}: expected '{name} n=<integer>'") from None
    return r["V"], r["F"], ply_vectors(r["face"], name), n


# ------------------------------------------------------------------------------ tangent coordinates
@dataclass(frozen=True)
class TangentField:
    """Tangent coordinates and their basis: ``coords`` (m, 2), ``basis_x``, ``basis_y`` (m, 3),
    ``basis_n`` (m, 3) or None, ``on`` = "vertices" or "faces"."""

    coords: np.ndarray
    basis_x: np.ndarray
    basis_y: np.ndarray
    basis_n: np.ndarray | None
    on: str

    @property
    def shared_basis(self) -> bool:
        """True when every row is in one tangent plane (a log map: the source's frame)."""
        return len(self.basis_x) == 1 and len(self.coords) != 1

    @property
    def complex(self) -> np.ndarray:
        """The coordinates as complex numbers x + iy."""
        return self.coords[:, 0] + 1j * self.coords[:, 1]

    def vectors(self) -> np.ndarray:
        """(m, 3) vectors in space: x·basis_x + y·basis_y."""
        return self.coords[:, [0]] * self.basis_x + self.coords[:, [1]] * self.basis_y

    def in_basis(self, basis_x, basis_y) -> np.ndarray:
        """(m, 2) coordinates of the same tangent vectors in another tangent basis (``basis_x``,
        ``basis_y`` (m, 3) spanning the same planes, e.g. torsion's :func:`vertex_tangent_basis`)."""
        X, Y = (np.asarray(b, dtype=float).reshape(-1, 3) for b in (basis_x, basis_y))
        if X.shape != self.basis_x.shape or Y.shape != self.basis_x.shape:
            raise InputError(f"the new basis must be two {self.basis_x.shape} arrays, got {X.shape}, {Y.shape}")
        w = self.vectors()
        # solve [X Y] c = w per row in the least-squares sense (exact when the planes agree)
        g11, g12, g22 = (X * X).sum(1), (X * Y).sum(1), (Y * Y).sum(1)
        b1, b2 = (w * X).sum(1), (w * Y).sum(1)
        det = g11 * g22 - g12 * g12
        return np.stack([(g22 * b1 - g12 * b2) / det, (g11 * b2 - g12 * b1) / det], axis=1)


def _check_basis(a, m: int, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape == (3,):
        a = a.reshape(1, 3)
    if a.shape not in ((m, 3), (1, 3)):
        raise InputError(f"{what} must be ({m}, 3), or (3,) for one tangent plane, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} has NaN or infinite values (first at row {int(np.flatnonzero(~np.isfinite(a).all(1))[0])})")
    return a


def write_tangent_field(path, coords, basis, on: str = "vertices") -> Path:
    """Write tangent coordinates with their basis as an ``.npz`` (module docstring).

    ``coords``: (m, 2) real or (m,) complex; ``basis``: ``(X, Y)`` or ``(X, Y, N)``, each (m, 3)
    — e.g. potpourri3d's ``solver.get_tangent_frames()`` or :func:`torsion.vertex_tangent_basis`
    — or each (3,) when every row lives in one tangent plane (a log map: the source's frame);
    ``on``: "vertices" or "faces".  Non-finite coordinates (e.g. unreached vertices) are refused.
    """
    if on not in ("vertices", "faces"):
        raise InputError(f"on must be 'vertices' or 'faces', got {on!r}")
    c = np.asarray(coords)
    if np.iscomplexobj(c):
        if c.ndim != 1:
            raise InputError(f"complex tangent coordinates must be (m,), got {c.shape}")
        c = np.stack([c.real, c.imag], axis=1)
    c = np.asarray(c, dtype=float)
    if c.ndim != 2 or c.shape[1] != 2:
        raise InputError(f"tangent coordinates must be (m, 2) or complex (m,), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise InputError(f"tangent coordinates have NaN or infinite values (first at row "
                         f"{int(np.flatnonzero(~np.isfinite(c).all(1))[0])})")
    basis = tuple(basis)
    if len(basis) not in (2, 3):
        raise InputError(f"basis must be (X, Y) or (X, Y, N), got {len(basis)} arrays")
    arrays = {"coords": c, "on": np.array(on)}
    for key, b in zip(("basis_x", "basis_y", "basis_n"), basis):
        arrays[key] = _check_basis(b, len(c), key)
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)
    return path


def read_tangent_field(path) -> TangentField:
    """Read a file written by :func:`write_tangent_field`."""
    with np.load(path, allow_pickle=False) as z:
        missing = [k for k in ("coords", "basis_x", "basis_y", "on") if k not in z.files]
        if missing:
            raise InputError(f"{path}: not a tangent-field file (missing {', '.join(missing)})")
        c = z["coords"]
        return TangentField(c, _check_basis(z["basis_x"], len(c), "basis_x"),
                            _check_basis(z["basis_y"], len(c), "basis_y"),
                            _check_basis(z["basis_n"], len(c), "basis_n") if "basis_n" in z.files else None,
                            str(z["on"]))
