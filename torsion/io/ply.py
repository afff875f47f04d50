"""PLY files with per-vertex, per-face and per-edge attributes (binary little-endian).

Layout (what :func:`write_ply` writes and :func:`read_ply` reads back):

* ``vertex``: ``x, y, z`` then one property per column of each vertex array;
* ``face``: ``list uchar int vertex_indices`` then the face properties;
* ``edge`` (optional): ``vertex1, vertex2`` then the edge properties, in the order and
  orientation of :func:`torsion.edges` (``mesh.E``).

An ``(n, 3)`` array ``name`` becomes ``name_x, name_y, name_z``, an ``(n, 2)`` complex-derived
one ``name_re, name_im``, other ``(n, k)`` arrays ``name_0 … name_{k-1}``.  Every property is a
``double`` (libigl's ``readPLY`` refuses elements whose properties have mixed types).  MeshLab,
Blender, CloudCompare and ``igl.read_triangle_mesh`` read these files.  Files are written
atomically (:mod:`torsion.io.atomic`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import atomic_write

__all__ = ["write_ply", "read_ply", "read_ply_header", "ply_header_lines", "npz_to_ply", "ply_vectors", "PLY_MAX_STACK"]


_PLY_TYPES = {np.dtype(np.float32): "float", np.dtype(np.float64): "double",
              np.dtype(np.int32): "int", np.dtype(np.uint8): "uchar"}


def _ply_columns(data: dict, n: int, what: str):
    """Flatten ``{name: (n,) or (n, k) array}`` into PLY property columns (name, array)."""
    cols = []
    for name, a in data.items():
        a = np.asarray(a)
        if a.shape[:1] != (n,):
            raise ValueError(f"{what} attribute {name!r} has {a.shape[:1]} rows, expected {n}")
        if np.iscomplexobj(a):
            a = np.stack([a.real, a.imag], axis=-1)
            suffixes = ("re", "im")
        else:
            suffixes = None
        a = a.astype(np.float64)      # one type for every property: libigl's readPLY needs it
        safe = "".join(c if (c.isalnum() or c == "_") else "_" for c in str(name))
        if a.ndim == 1:
            cols.append((safe, a))
        elif a.ndim == 2:
            k = a.shape[1]
            sfx = suffixes if (suffixes and k == 2) else (("x", "y", "z") if k == 3 else [str(i) for i in range(k)])
            cols += [(f"{safe}_{s}", a[:, i]) for i, s in enumerate(sfx)]
        else:
            raise ValueError(f"{what} attribute {name!r} has shape {a.shape}; only (n,) or (n, k) can go in a PLY")
    return cols


def _struct(cols, lead=()):
    """numpy structured dtype and record array for fixed-size PLY rows."""
    fields = list(lead) + [(name, "<" + a.dtype.str[1:]) for name, a in cols]
    return np.dtype(fields)


def write_ply(path, V, F, vertex_data: dict | None = None, face_data: dict | None = None,
              edges=None, edge_data: dict | None = None, comments=()) -> Path:
    """Write a binary little-endian PLY with per-vertex, per-face (and per-edge) properties.

    ``vertex_data`` / ``face_data`` / ``edge_data`` map a name to an ``(n,)`` or ``(n, k)``
    array; ``(n, 3)`` becomes ``name_x, name_y, name_z``, complex arrays ``name_re, name_im``.
    Every property (positions included) is stored as ``double``: libigl's ``readPLY`` refuses
    elements whose properties have mixed types.  The face element is ``list uchar int vertex_indices`` followed by
    the face properties, the standard layout MeshLab, Blender and libigl's ``readPLY`` read
    (libigl's own ``writePLY`` can also write vertex/face data, but only as doubles and without
    complex/vector naming; this writer keeps the file self-describing).
    """
    path = Path(path)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    vcols = _ply_columns(vertex_data or {}, len(V), "vertex")
    fcols = _ply_columns(face_data or {}, len(F), "face")
    header = ["ply", "format binary_little_endian 1.0"]
    header += [f"comment {c}" for c in comments]
    header += [f"element vertex {len(V)}", "property double x", "property double y", "property double z"]
    header += [f"property {_PLY_TYPES[a.dtype]} {name}" for name, a in vcols]
    header += [f"element face {len(F)}", "property list uchar int vertex_indices"]
    header += [f"property {_PLY_TYPES[a.dtype]} {name}" for name, a in fcols]
    ecols = []
    if edges is not None:
        E = np.asarray(edges, dtype=np.int64)
        ecols = _ply_columns(edge_data or {}, len(E), "edge")
        header += [f"element edge {len(E)}", "property int vertex1", "property int vertex2"]
        header += [f"property {_PLY_TYPES[a.dtype]} {name}" for name, a in ecols]
    header.append("end_header")
    vt = _struct(vcols, [("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    vrec = np.empty(len(V), vt)
    vrec["x"], vrec["y"], vrec["z"] = V[:, 0], V[:, 1], V[:, 2]
    for name, a in vcols:
        vrec[name] = a
    ft = _struct(fcols, [("n", "u1"), ("i0", "<i4"), ("i1", "<i4"), ("i2", "<i4")])
    frec = np.empty(len(F), ft)
    frec["n"] = 3
    frec["i0"], frec["i1"], frec["i2"] = F[:, 0], F[:, 1], F[:, 2]
    for name, a in fcols:
        frec[name] = a
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(vrec.tobytes())
        fh.write(frec.tobytes())
        if edges is not None:
            et = _struct(ecols, [("v1", "<i4"), ("v2", "<i4")])
            erec = np.empty(len(E), et)
            erec["v1"], erec["v2"] = E[:, 0], E[:, 1]
            for name, a in ecols:
                erec[name] = a
            fh.write(erec.tobytes())
    return path


def ply_header_lines(path):
    """The header lines of a PLY file (ASCII, stripped), up to ``end_header``."""
    with open(path, "rb") as fh:
        for raw in fh:
            line = raw.decode("ascii", "replace").strip()
            if line == "end_header":
                return
            yield line


def read_ply_header(path) -> dict:
    """``{element: (count, [property names])}`` of a PLY file (used by the tests and ``info``)."""
    out, cur = {}, None
    for line in ply_header_lines(path):
        parts = line.split()
        if parts[:1] == ["element"]:
            cur = parts[1]
            out[cur] = (int(parts[2]), [])
        elif parts[:1] == ["property"] and cur is not None:
            out[cur][1].append(parts[-1])
    return out


def read_ply(path) -> dict:
    """Read back a PLY written by :func:`write_ply`: ``{"V", "F", "vertex": {...}, "face": {...},
    "edge": {...}}`` (binary little-endian, double properties, triangle faces)."""
    with open(path, "rb") as fh:
        raw = fh.read()
    end = raw.index(b"end_header") + len(b"end_header")
    end = raw.index(b"\n", end) + 1
    header = read_ply_header(path)
    pos, out = end, {}
    for elem, (count, props) in header.items():
        if elem == "face":
            names = props[1:]
            dt = np.dtype([("n", "u1"), ("i0", "<i4"), ("i1", "<i4"), ("i2", "<i4")]
                          + [(p, "<f8") for p in names])
        elif elem == "edge":
            names = props[2:]
            dt = np.dtype([("v1", "<i4"), ("v2", "<i4")] + [(p, "<f8") for p in names])
        else:
            names = props
            dt = np.dtype([(p, "<f8") for p in names])
        rec = np.frombuffer(raw, dt, count, pos)
        pos += count * dt.itemsize
        out[elem] = {p: np.array(rec[p]) for p in dt.names}
    res = {"vertex": out.get("vertex", {}), "face": out.get("face", {}), "edge": out.get("edge", {})}
    v = res["vertex"]
    res["V"] = np.stack([v.pop("x"), v.pop("y"), v.pop("z")], axis=1)
    f = res["face"]
    if f:
        f.pop("n")
        res["F"] = np.stack([f.pop("i0"), f.pop("i1"), f.pop("i2")], axis=1).astype(np.int64)
    return res


#: a stack of at most this many per-element arrays ((K, n) or (K, n, c)) goes into a PLY as K
#: properties; a larger stack (e.g. 64 log maps) is left to the archive
PLY_MAX_STACK = 16


def npz_to_ply(npz_path, ply_path=None, mesh=None) -> Path | None:
    """Write ``<npz>.ply`` from an ``.npz``: every array whose first dimension is the number of
    vertices / faces / edges of the mesh becomes a property, and a stack of K ≤
    :data:`PLY_MAX_STACK` such arrays — shape (K, n) or (K, n, c) with c ≤ 4, one per source
    of a batched query — becomes K properties ``name_0`` … ``name_<K−1>``.

    The mesh is the archive's ``V`` and ``F`` (and ``E``), else ``mesh`` (a
    :class:`~torsion.mesh.Mesh`).  Returns None (writes nothing) if there is no mesh, if the
    mesh comes from ``mesh`` and no array of the archive fits it, or if the archive's only
    per-element data are stacks too large for a PLY.  Arrays of edge length go in an ``edge``
    element.  Ambiguous sizes (e.g. nV == nF) are assigned to vertices first.
    """
    npz_path = Path(npz_path)
    with np.load(npz_path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    own = "V" in data and "F" in data
    if own:
        V, F = data.pop("V"), data.pop("F")
        if V.ndim != 2 or F.ndim != 2 or F.shape[1] != 3:
            return None
        E = data.pop("E", None)
        if E is None:
            try:
                from ..mesh import Mesh
                E = Mesh(V, F).E
            except Exception:  # noqa: BLE001 — no edges then
                E = None
    elif mesh is not None:
        V, F, E = mesh.V, mesh.F, mesh.E
    else:
        return None
    nV, nF = len(V), len(F)
    nE = len(E) if E is not None else None
    vd, fd, ed = {}, {}, {}
    big_stack = False
    sizes = {nV, nF} | ({nE} if nE is not None else set())
    for k, a in list(data.items()):
        if not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
            continue
        stack = (a.ndim == 3 and a.shape[1] in sizes and a.shape[2] <= 4) or \
            (a.ndim == 2 and a.shape[1] in sizes and a.shape[0] not in sizes)
        if stack:
            if a.shape[0] > PLY_MAX_STACK:
                big_stack = True
                continue
            del data[k]
            data.update({f"{k}_{j}": a[j] for j in range(a.shape[0])})
    for k, a in data.items():
        if a.ndim == 0 or a.ndim > 2 or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
            continue
        if a.ndim == 2 and a.shape[1] > 4:
            continue
        n = a.shape[0]
        if n == nV:
            vd[k] = a
        elif n == nF:
            fd[k] = a
        elif nE is not None and n == nE:
            ed[k] = a
    if not (vd or fd or ed) and (not own or big_stack):
        return None
    ply_path = Path(ply_path) if ply_path is not None else npz_path.with_suffix(".ply")
    return write_ply(ply_path, V, F, vd, fd, edges=E if ed else None, edge_data=ed,
                     comments=[f"written by torsion from {npz_path.name}"])


def ply_vectors(element: dict, name: str) -> np.ndarray:
    """The ``(n, 3)`` array ``name`` of an element read by :func:`read_ply` (its columns
    ``name_x, name_y, name_z`` stacked again)."""
    cols = [f"{name}_{s}" for s in ("x", "y", "z")]
    missing = [c for c in cols if c not in element]
    if missing:
        from ..errors import InputError
        raise InputError(f"no vector property {name!r} in the PLY element (missing {', '.join(missing)}; "
                         f"it has {', '.join(element) or 'no properties'})")
    return np.stack([element[c] for c in cols], axis=1)
