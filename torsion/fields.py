"""Face-based n-direction fields: parallel transport of a seed over the dual graph, conversions
between face-frame angles and 3D vectors, and singularity indices read back from a field or
from a connection (paper Sec. 3.4, 4.1; MATH.md §4).

Conventions (Sec. 3.1, :mod:`torsion.mesh`, :mod:`torsion.connection`)
---------------------------------------------------------------------
A tangent vector of face f is an angle θ_f in the face frame (e1 along F[f,0] → F[f,1],
e2 = n × e1): the 3D vector is cos θ e1 + sin θ e2.  An n-direction field is represented by
one of its n directions; the others are θ + 2πm/n.  A connection α_e rotates coordinates in
the right face R's frame into those of the transported vector in the left face L's frame, so a
field parallel for α satisfies

    θ_L = θ_R + α_e   (mod 2π/n)     across every interior edge e (crossing R → L).

Parallel transport
------------------
:func:`parallel_field_angles` sets θ at the seed face and propagates it over a breadth-first
spanning tree of the dual graph (faces joined through interior edges): each face's angle is
the seed angle plus the signed sum of α over its tree path to the seed.  The path sums are
formed by pointer jumping (⌈log2 depth⌉ vectorised gathers), not a loop over faces.  For a
trivial connection (:mod:`torsion.trivial`) the result does not depend on the tree: the
relation above then holds on every interior edge.  Each further connected component is seeded
at its lowest-numbered face with angle 0.

Arguments: every function takes ``(V, F, values)`` (plain arrays) or ``(mesh, values)``
(a :class:`~torsion.mesh.Mesh`).

Indices
-------
From a field (:func:`field_indices`): the per-edge rotation mismatch against the hinge map η,

    m_e = wrap_n(θ_L − θ_R − η_e)  ∈ (−π/n, π/n],

is the offset α' − η of the connection α' = η + m for which the field is parallel; the index of
interior vertex i is then k_i/n with k_i = (hol_i(m) + K_i) / (2π/n), an exact integer up to
round-off (hol_i(m) = Σ_{e ∋ i} ±m_e, K_i the angle defect).  This recovers the true index
only where the field turns by less than π/n per dual edge: an index +1 singularity of a cross
field (n = 4) turns by about 2π/valence per edge and reads back wrong from face samples —
read it from the connection instead (:func:`connection_indices`:
k_i = (hol_i(α − η) + K_i) / (2π/n), using α − η as the real lift given).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from ._checks import check_index, check_n, per_element
from . import dec
from . import laplacian as lap
from .connection import as_edge_form, unwrapped_holonomy, hinge_angles
from .errors import InputError
from .intrinsic.transfer import face_field_to_input, face_points_to_intrinsic, unpack as unpack_form
from .mesh import Mesh, as_mesh

__all__ = ["parallel_field", "parallel_field_angles", "face_vectors", "face_angles",
           "field_indices", "field_index_values", "connection_indices", "connection_index_values",
           "field_mismatch", "wrap_n", "dual_spanning_tree", "vertex_field_index_values"]

_TWO_PI = 2.0 * np.pi


def _args(V, F, x):
    """(mesh, x) for ``f(V, F, x)`` and the Mesh shorthand ``f(mesh, x)``."""
    if isinstance(V, Mesh) and x is None and F is not None:
        return V, F
    if x is None:
        raise InputError("missing argument: pass (V, F, values) or (mesh, values)")
    return as_mesh(V, F), x


def wrap_n(x, n: int = 1):
    """Reduce angles modulo 2π/n into (−π/n, π/n]."""
    q = _TWO_PI / n
    x = np.asarray(x, dtype=float)
    return np.pi / n - np.mod(np.pi / n - x, q)


# --------------------------------------------------------------------------------------------
# 2D ↔ 3D
# --------------------------------------------------------------------------------------------

def face_vectors(V, F=None, theta=None) -> np.ndarray:
    """(nF, 3) unit vectors cos θ e1 + sin θ e2 in the face frames for per-face angles θ."""
    mesh, theta = _args(V, F, theta)
    th = per_element(theta, mesh.nF, "face angles", "face")
    e1, e2 = mesh.frames
    return np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2


def face_angles(V, F=None, vectors=None) -> np.ndarray:
    """Angles atan2(v·e2, v·e1) of per-face 3D vectors (projected to the face plane) in the face frames."""
    mesh, vectors = _args(V, F, vectors)
    W = np.asarray(vectors, dtype=float)
    if W.shape != (mesh.nF, 3):
        raise InputError(f"face vectors must have shape ({mesh.nF}, 3), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise InputError(f"face vectors have NaN or infinite values (first at face "
                         f"{int(np.flatnonzero(~np.isfinite(W).all(1))[0])})")
    e1, e2 = mesh.frames
    x, y = (W * e1).sum(1), (W * e2).sum(1)
    zero = (x * x + y * y) <= 1e-300
    if zero.any():
        raise InputError(f"face vector of face {int(np.flatnonzero(zero)[0])} is zero (or normal to the face): "
                         "it has no direction")
    return np.arctan2(y, x)


def _field_angles(mesh: Mesh, field) -> np.ndarray:
    a = np.asarray(field)
    if np.iscomplexobj(a):
        if a.shape != (mesh.nF,):
            raise InputError(f"complex face field must have shape ({mesh.nF},), got {a.shape}")
        return np.angle(a)
    a = np.asarray(a, dtype=float)
    if a.shape == (mesh.nF,):
        if not np.all(np.isfinite(a)):
            raise InputError("face angles have NaN or infinite values")
        return a
    if a.shape == (mesh.nF, 3):
        return face_angles(mesh, None, a)
    raise InputError(f"a face field is (nF, 3) vectors, (nF,) angles in the face frames or (nF,) complex "
                     f"numbers; nF = {mesh.nF}, got shape {a.shape}")


# --------------------------------------------------------------------------------------------
# parallel transport
# --------------------------------------------------------------------------------------------

def dual_spanning_tree(mesh: Mesh, seed_face: int = 0):
    """Breadth-first spanning forest of the dual graph.

    Returns ``(parent, edge, sign)`` per face: the parent face (−1 at the roots: ``seed_face``
    and the lowest face of every other component), the edge crossed from the parent, and +1
    if that crossing runs R → L (the face is the edge's left face), −1 otherwise.
    Cached on the mesh per seed face.
    """
    cache = dec.mesh_cache(mesh)
    key = ("dual_tree", int(seed_face))
    if key in cache:
        return cache[key]
    nF = mesh.nF
    inner = np.flatnonzero(~mesh.is_boundary_edge)
    L, R = mesh.edge_faces[inner].T
    roots = np.full(mesh.n_components, nF, np.int64)
    np.minimum.at(roots, mesh.face_components, np.arange(nF))
    roots[mesh.face_components[seed_face]] = seed_face
    # one virtual node (index nF) joined to every root: a single BFS covers all components
    rows = np.concatenate([L, R, np.full(len(roots), nF)])
    cols = np.concatenate([R, L, roots])
    data = np.concatenate([inner + 1, inner + 1, np.zeros(len(roots), np.int64) - 1])
    G = sp.csr_matrix((data.astype(np.float64), (rows, cols)), shape=(nF + 1, nF + 1))
    order, pred = csg.breadth_first_order(G, nF, directed=True, return_predecessors=True)
    parent = pred[:nF].astype(np.int64)
    if np.any(parent < 0):
        raise InputError("internal: dual spanning tree does not reach every face")
    is_root = parent == nF
    parent[is_root] = -1
    f = np.flatnonzero(~is_root)
    e = np.asarray(G[parent[f], f]).ravel().astype(np.int64) - 1 if len(f) else np.zeros(0, np.int64)
    edge = np.full(nF, -1, np.int64)
    edge[f] = e
    sign = np.zeros(nF)
    sign[f] = np.where(mesh.edge_faces[e, 0] == f, 1.0, -1.0)
    cache[key] = (parent, edge, sign)
    return cache[key]


def _tree_sums(parent, step):
    """Σ of ``step`` over each node's path to its root (root included) by pointer jumping."""
    n = len(parent)
    val = step.astype(float).copy()
    anc = np.where(parent < 0, n, parent)              # n: a virtual root with value 0
    val = np.append(val, 0.0)
    anc = np.append(anc, n)
    while True:
        done = anc == n
        if done.all():
            break
        val = val + np.where(done, 0.0, val[anc])
        anc = anc[anc]
    return val[:n]


def parallel_field_angles(V, F=None, alpha=None, seed_face: int = 0, angle: float = 0.0, n: int = 1) -> np.ndarray:
    """Per-face angles (face frames) of the parallel transport of the seed direction ``angle``
    at ``seed_face`` by the connection ``alpha`` (module docstring): θ_L = θ_R + α_e along a
    breadth-first dual spanning tree.  One representative per face, reduced into (−π/n, π/n].
    ``alpha`` may be an :class:`~torsion.intrinsic.IntrinsicForm` (a connection on the intrinsic
    triangulation, e.g. ``trivial_connection(..., intrinsic=True)``): the field is transported
    there and returned on the input faces, in their frames."""
    mesh, alpha = _args(V, F, alpha)
    n = check_n(n)
    sf = check_index(seed_face, mesh.nF, "seed_face", "face")
    if not np.isfinite(angle):
        raise InputError(f"seed angle must be finite, got {angle!r}")
    mesh, alpha, T = unpack_form(mesh, alpha)
    if T is not None:
        # transported on the intrinsic triangulation from the intrinsic face holding the seed
        # face's barycentre, then read at every input face's barycentre (module transfer)
        g, rot = face_points_to_intrinsic(T, [sf])
        th = parallel_field_angles(mesh, None, alpha, int(g[0]), float(angle + rot[0]), n)
        return wrap_n(np.angle(face_field_to_input(T, np.exp(1j * n * th), n)) / n, n)
    a = as_edge_form(mesh, alpha, "alpha")
    parent, edge, sign = dual_spanning_tree(mesh, sf)
    step = np.zeros(mesh.nF)
    has = parent >= 0
    step[has] = sign[has] * a[edge[has]]
    step[sf] = float(angle)
    theta = _tree_sums(parent, step)
    return wrap_n(theta, n)


def parallel_field(V, F=None, alpha=None, seed_face: int = 0, angle: float = 0.0, n: int = 1) -> np.ndarray:
    """(nF, 3) unit vectors: the parallel transport of the seed direction (``angle`` in the
    frame of ``seed_face``) by ``alpha``; one representative direction of the n-field per face
    (the others are rotated by 2πm/n about the face normal)."""
    mesh, alpha = _args(V, F, alpha)
    return face_vectors(mesh, None, parallel_field_angles(mesh, None, alpha, seed_face, angle, n))


# --------------------------------------------------------------------------------------------
# indices
# --------------------------------------------------------------------------------------------

def field_mismatch(V, F=None, field=None, n: int = 1) -> np.ndarray:
    """Per-edge m_e = wrap_n(θ_L − θ_R − η_e) ∈ (−π/n, π/n] (0 on boundary edges)."""
    mesh, field = _args(V, F, field)
    n = check_n(n)
    th = _field_angles(mesh, field)
    L, R = mesh.edge_faces.T
    inner = R >= 0
    m = np.zeros(mesh.nE)
    m[inner] = wrap_n(th[L[inner]] - th[R[inner]] - hinge_angles(mesh)[inner], n)
    return m


def field_index_values(V, F=None, field=None, n: int = 1) -> np.ndarray:
    """Per-vertex real k_i = (hol_i(m) + K_i)/(2π/n) (NaN on boundary vertices); integers up to round-off."""
    mesh, field = _args(V, F, field)
    n = check_n(n)
    m = field_mismatch(mesh, None, field, n)
    k = (unwrapped_holonomy(mesh, m) + mesh.angle_defect) / (_TWO_PI / n)
    k[mesh.is_boundary_vertex] = np.nan
    return k


def _as_dict(k) -> dict:
    kk = np.where(np.isfinite(k), np.round(k), 0).astype(np.int64)
    v = np.flatnonzero(kk)
    return {int(i): int(kk[i]) for i in v}


def field_indices(V, F=None, field=None, n: int = 1) -> dict:
    """Singularities of a face-based n-direction field: {interior vertex: k} for k ≠ 0 (index k/n).

    ``field``: (nF, 3) vectors, (nF,) face-frame angles or (nF,) complex numbers (one
    representative direction per face).  See the module docstring for the limits (per-edge
    turning below π/n).
    """
    return _as_dict(field_index_values(V, F, field, n))


def connection_index_values(V, F=None, alpha=None, n: int = 1) -> np.ndarray:
    """Per-vertex real k_i = (hol_i(α − η) + K_i)/(2π/n) (NaN on boundary vertices)."""
    mesh, alpha = _args(V, F, alpha)
    n = check_n(n)
    mesh, alpha, _ = unpack_form(mesh, alpha)        # the intrinsic triangulation's vertices are the input's
    a = as_edge_form(mesh, alpha, "alpha")
    k = (unwrapped_holonomy(mesh, a - hinge_angles(mesh)) + mesh.angle_defect) / (_TWO_PI / n)
    k[mesh.is_boundary_vertex] = np.nan
    return k


def connection_indices(V, F=None, alpha=None, n: int = 1, tol: float = 1e-6) -> dict:
    """Singularities of a trivial connection: {interior vertex: k} for k ≠ 0, k = curvature/(2π/n).

    α − η is used as the real 1-form given (as :func:`torsion.trivial_connection` returns it),
    so any index is recovered, e.g. +1 (k = 4) of a cross field.  Raises InputError when the
    curvature at some vertex is not a multiple of 2π/n within ``tol`` (times 2π/n): the
    connection is then not trivial for this n.
    """
    mesh, alpha = _args(V, F, alpha)
    k = connection_index_values(mesh, None, alpha, n)
    fin = np.isfinite(k)
    off = np.abs(k - np.round(k))
    off[~fin] = 0.0
    if off.max(initial=0.0) > tol:
        v = int(np.argmax(off))
        raise InputError(f"the connection is not trivial for n = {check_n(n)}: its curvature at vertex {v} is "
                         f"{k[v]:.6g} × 2π/n ({int((off > tol).sum())} such vertices)")
    return _as_dict(k)


def vertex_field_index_values(mesh, u, n: int = 1, torsion=None) -> np.ndarray:
    """Per-face real k_f (integer up to round-off; index k_f / n) of a vertex-based n-field in
    power representation u, for the vertex connection ρ (+ a primal torsion 1-form β).

    Around face f (halfedges i → j), d_ij = wrap(arg u_j − arg u_i − n s ρ_e) ∈ (−π, π] with
    s = ±1 the halfedge's orientation along its edge; with Ω_f the face's holonomy of ρ
    (wrapped into (−π, π]) plus that of β, Σ d_ij + n Ω_f = 2π k_f.  Zeros of u count as
    singular wherever they fall; Σ_f k_f / n = χ on a closed mesh (Poincaré–Hopf)."""
    mesh = as_mesh(mesh)
    n = check_n(n)
    u = np.asarray(u, dtype=complex)
    if u.shape != (mesh.nV,):
        raise InputError(f"vertex field must have one complex value per vertex: expected ({mesh.nV},), got {u.shape}")
    rho = lap.vertex_transport(mesh)
    e, s = mesh.he_edge, mesh.he_sign
    beta = np.zeros(mesh.nE) if torsion is None else np.asarray(torsion, dtype=float)
    t = (s * rho[e]).reshape(-1, 3)
    tb = (s * beta[e]).reshape(-1, 3)
    a = np.angle(u)
    i, j = mesh.he_tail.reshape(-1, 3), mesh.he_head.reshape(-1, 3)
    d = wrap_n(a[j] - a[i] - n * (t + tb), 1)
    omega = wrap_n(t.sum(1), 1) + tb.sum(1)
    return (d.sum(1) + n * omega) / (2.0 * np.pi)
