"""Connection Laplacians for face (dual) and vertex (primal) tangent fields (paper Sec. 4.2).

A tangent field is stored as one complex number per element, ``z = x + i y`` in a local
orthonormal frame: the face frame ``(e1, e2)`` of :attr:`Mesh.frames` on faces, the vertex
frame ``(X, Y)`` of :func:`vertex_tangent_basis` on vertices.  An n-direction field (line field
n = 2, cross field n = 4, ...) is stored in the *power representation* ``u = z^n`` (Knöppel
et al. 2013): see :func:`to_power` / :func:`from_power`.

Dual (face) connection Laplacian — any connection α (Sec. 3.1 sign convention)
-----------------------------------------------------------------------------
α_e rotates the coordinates of a vector in the right face R's frame into the coordinates of
its transport in the left face L's frame, so with ``r_e = exp(i n α_e)`` the energy is

    E(u) = Σ_{interior e} w_e |u_L − r_e u_R|²,     w_e = |e| / |*e| = 1 / ⋆1_e,

``E(u) = uᴴ L u`` with ``L[L,L] += w``, ``L[R,R] += w``, ``L[L,R] = −w r``, ``L[R,L] = −w r̄``,
and the mass matrix ``M = diag(face areas)``.  The star for ⋆1 comes from
:func:`torsion.hodge.resolve_star` (``"auto"``: cotan if all cotan weights are positive, else
barycentric).  ``alpha`` defaults to α^LC (Eq. 10) for ``dual``; ``torsion`` (a dual 1-form τ)
is added to it: α = α^LC + τ (Eq. 11).  Boundary edges have no dual edge and carry no term.

Primal (vertex) connection Laplacian — vertex tangent spaces
-------------------------------------------------------------
The tangent space of vertex i is parameterised by the *rescaled polar angle*: the outgoing
edges of i are met counter-clockwise (about the outward normal), each corner angle θ scaled by
``s_i = 2π/Φ_i`` at interior vertices and ``π/Φ_i`` at boundary vertices (geometry-central's
``halfedgeVectorsInVertex``; potpourri3d's ``get_connection_laplacian``).  The reference
direction (angle 0) is the lowest-index outgoing halfedge of an interior vertex, and the
outgoing boundary edge whose face lies on its left at a boundary vertex (the last boundary
edge, seen from i, then has angle π).  θ_ij is the angle of edge i→j at i, θ_ji that of j→i at
j; the discrete Levi-Civita transport from i's tangent coordinates into j's is the rotation

    ρ_e = θ_ji + π − θ_ij        (z ↦ e^{iρ_e} z,  e = (i, j) in the order of ``mesh.E``).

A primal 1-form β (one number per edge, e.g. β = d0 u of a vertex potential u, Fig. 1) adds
torsion: the transport becomes ``z ↦ e^{i(ρ_e + β_e)} z`` — a **positive β_e rotates the
vector transported from i to j counter-clockwise** by β_e.  With ``r_e = e^{in(ρ_e + β_e)}``

    E(u) = Σ_e w_e |u_j − r_e u_i|²,     w_e = (cot θ_k + cot θ_l)/2 (cotan weights),

so ``L[i,i] += w``, ``L[j,j] += w``, ``L[j,i] = −w r``, ``L[i,j] = −w r̄`` (geometry-central's
``vertexConnectionLaplacian``), and ``M = diag(A_i)`` the lumped vertex areas of ``dual``
(barycentric by default: A_f/3 per incident face, as potpourri3d's ``vertex_areas`` and
geometry-central's ``vertexLumpedMassMatrix``; ``"mixed"`` gives Meyer's Voronoi areas).

Both Laplacians are Hermitian positive semi-definite; their spectra do not depend on the
choice of frames.  :func:`to_real_block` gives the equivalent real symmetric 2N×2N matrix.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._checks import check_n, per_element
from . import dec
from .connection import hinge_angles, levi_civita_angles
from .errors import InputError
from .hodge import resolve_star
from .intrinsic.transfer import default_intrinsic, resolve as resolve_intrinsic
from .mesh import Mesh, as_mesh

__all__ = ["vertex_tangent_basis", "vertex_edge_angles", "vertex_transport", "vertex_corner_angles",
           "connection_laplacian", "dual_connection_laplacian", "primal_connection_laplacian",
           "to_real_block", "from_real_vector", "to_real_vector", "field_energy", "to_power",
           "from_power", "vertex_vectors_to_3d", "face_vectors_to_3d", "vertex_vectors_from_3d",
           "face_vectors_from_3d", "mass_matrix"]


# --------------------------------------------------------------------------------------------
# vertex tangent spaces
# --------------------------------------------------------------------------------------------

def _twin(mesh: Mesh) -> np.ndarray:
    """(3 nF,) the opposite halfedge of each halfedge, −1 across the boundary."""
    c = dec.mesh_cache(mesh)
    if "he_twin" not in c:
        hL, hR = mesh.edge_halfedges.T
        e = mesh.he_edge
        h = np.arange(3 * mesh.nF)
        c["he_twin"] = np.where(hL[e] == h, hR[e], hL[e])
    return c["he_twin"]


def _vertex_angle_data(mesh: Mesh) -> dict:
    """Rescaled polar angle of every corner's outgoing halfedge, reference halfedge per vertex.

    Corner ``k = 3f + c`` sits at ``F[f, c]`` and its halfedge k leaves that vertex.  Its
    counter-clockwise predecessor around the vertex is ``next(twin(k))``; the angles are the
    prefix sums of the scaled corner angles along that order from the reference corner,
    computed for all vertices at once by pointer jumping (⌈log2 degree⌉ vectorised passes).
    """
    c = dec.mesh_cache(mesh)
    if "vertex_angles" in c:
        return c["vertex_angles"]
    nF, nV = mesh.nF, mesh.nV
    nH = 3 * nF
    h = np.arange(nH)
    tw = _twin(mesh)
    nxt = (h // 3) * 3 + (h % 3 + 1) % 3
    vert = mesh.F.ravel()                                   # vertex of corner k (tail of halfedge k)
    bnd_v = mesh.is_boundary_vertex
    scale = np.where(bnd_v, np.pi, 2.0 * np.pi) / mesh.angle_sums
    w = mesh.corner_angles.ravel() * scale[vert]            # scaled corner angle
    # reference corner: boundary vertex -> the corner whose halfedge has no twin; else lowest k
    start = np.full(nV, nH, np.int64)
    np.minimum.at(start, vert, h)
    bstart = tw < 0
    start[vert[bstart]] = h[bstart]
    is_start = np.zeros(nH, bool)
    is_start[start] = True
    pred = np.where(is_start, h, nxt[np.where(tw >= 0, tw, 0)])
    acc = np.where(is_start, 0.0, w[pred])
    p = pred.copy()
    for _ in range(64):                                     # Wyllie list ranking
        if np.all(p == p[p]):
            break
        acc = acc + acc[p]
        p = p[p]
    corner_angle = acc                                      # angle of halfedge k at its tail
    data = {"corner_angle": corner_angle, "start": start, "scale": scale}
    c["vertex_angles"] = data
    return data


def vertex_corner_angles(mesh: Mesh) -> np.ndarray:
    """(nF, 3) rescaled polar angle, in the tangent space of ``F[f, c]``, of halfedge ``F[f,c] → F[f,c+1]``."""
    return _vertex_angle_data(as_mesh(mesh))["corner_angle"].reshape(-1, 3).copy()


def vertex_edge_angles(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Per edge ``e = (i, j)``: (θ_ij, θ_ji), the rescaled polar angles of i→j at i and j→i at j.

    Angles lie in [0, 2π) (interior vertices) or [0, π] (boundary vertices, where the two
    boundary edges have angles 0 and π).  Consistent with :func:`vertex_tangent_basis`.
    """
    mesh = as_mesh(mesh)
    c = dec.mesh_cache(mesh)
    if "vertex_edge_angles" not in c:
        A = _vertex_angle_data(mesh)["corner_angle"]
        hL, hR = mesh.edge_halfedges.T
        th_ij = A[hL]                                        # hL = i→j leaves i
        th_ji = np.where(hR >= 0, A[np.where(hR >= 0, hR, 0)], np.pi)   # boundary: last edge, angle π
        c["vertex_edge_angles"] = (th_ij, th_ji)
    a, b = c["vertex_edge_angles"]
    return a.copy(), b.copy()


def vertex_transport(mesh: Mesh) -> np.ndarray:
    """Per edge ``e = (i, j)``: ρ_e = θ_ji + π − θ_ij, the rotation taking tangent coordinates at
    i into coordinates at j (discrete Levi-Civita transport on vertices; z_j = e^{iρ} z_i)."""
    mesh = as_mesh(mesh)
    a, b = vertex_edge_angles(mesh)
    return b + np.pi - a


def _vertex_normals(mesh: Mesh) -> np.ndarray:
    """Area-weighted vertex normals (Σ of the incident faces' cross products, normalised).

    Where the cross products cancel (|Σ| ≤ 1e-8 Σ|·|: a vertex whose faces point every way, as
    at a tent of needles) the sum carries no direction; the normal of the vertex's largest
    incident face is used there instead."""
    C = np.repeat(mesh._face_cross, 3, axis=0)
    v = mesh.F.ravel()
    N = np.stack([np.bincount(v, weights=C[:, d], minlength=mesh.nV) for d in range(3)], axis=1)
    nrm = np.linalg.norm(N, axis=1)
    c_len = np.linalg.norm(C, axis=1)
    flat = nrm <= 1e-8 * np.bincount(v, weights=c_len, minlength=mesh.nV)
    if flat.any():
        order = np.lexsort((-c_len, v))                       # per vertex, its largest face first
        first = order[np.r_[True, v[order][1:] != v[order][:-1]]]
        best = np.empty(mesh.nV, np.int64)
        best[v[first]] = first
        N[flat] = C[best[flat]]
        nrm[flat] = c_len[best[flat]]
        none = ~(nrm > 1e-300)            # every face at the vertex has zero area (mollified)
        if none.any():
            fn = np.repeat(mesh.face_normals, 3, axis=0)             # with their own fallbacks
            S = np.stack([np.bincount(v, weights=fn[:, d], minlength=mesh.nV) for d in range(3)], axis=1)
            N[none] = S[none]
            nrm[none] = np.linalg.norm(S[none], axis=1)
            last = none & ~(nrm > 1e-300)
            N[last], nrm[last] = (0.0, 0.0, 1.0), 1.0
    return N / nrm[:, None]


def _reference_directions(mesh: Mesh, N: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(nV, 3) unit X axes: the projection onto N⊥ of each vertex's reference edge (polar angle
    0).  Where that edge is (nearly) parallel to N (projection < 1e-3 of its length, e.g. at a
    corner of the unit-corner tetrahedron, whose area-weighted normal is an edge), the direction
    is taken from the outgoing edge with the longest projection d̂ and turned back by that edge's
    rescaled polar angle θ: X = cos θ d̂ − sin θ (N × d̂) — the same axis up to the projection's
    own approximation, and well conditioned."""
    tail, head = mesh.he_tail, mesh.he_head
    X = mesh.V[head[start]] - mesh.V[tail[start]]
    X -= (X * N).sum(1)[:, None] * N
    frac = np.linalg.norm(X, axis=1) / mesh.he_lengths.ravel()[start]
    bad = frac < 1e-3
    if bad.any():
        h = np.flatnonzero(bad[tail])                         # outgoing halfedges of those vertices
        d = mesh.V[head[h]] - mesh.V[tail[h]]
        n = N[tail[h]]
        d -= (d * n).sum(1)[:, None] * n
        f = np.linalg.norm(d, axis=1) / mesh.he_lengths.ravel()[h]
        order = np.lexsort((-f, tail[h]))
        first = order[np.r_[True, tail[h][order][1:] != tail[h][order][:-1]]]
        dn = np.linalg.norm(d[first], axis=1)
        ok = dn > 1e-300 * np.maximum(mesh.he_lengths.ravel()[h[first]], 1e-300)
        hv, dv, nv = h[first], d[first] / np.where(ok, dn, 1.0)[:, None], n[first]
        th = _vertex_angle_data(mesh)["corner_angle"][hv][:, None]
        X[tail[hv]] = np.cos(th) * dv - np.sin(th) * np.cross(nv, dv)
        # no outgoing edge has a direction in 3-D (a vertex on a face collapsed to a point,
        # mollified): any unit vector perpendicular to N
        lost = tail[hv][~ok]
        if len(lost):
            X[lost] = np.cross(N[lost], np.eye(3)[np.argmin(np.abs(N[lost]), axis=1)])
    return X / np.linalg.norm(X, axis=1)[:, None]


def vertex_tangent_basis(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex frames (X, Y, N), each (nV, 3).

    N is the **area-weighted** vertex normal; X is the unit projection onto N⊥ of the vertex's
    reference outgoing edge (the direction whose rescaled polar angle is 0, see the module
    docstring; where that edge is nearly parallel to N, the same axis from another edge:
    :func:`_reference_directions`); Y = N × X.  A vertex vector z = x + iy means x X + y Y.
    """
    mesh = as_mesh(mesh)
    c = dec.mesh_cache(mesh)
    if "vertex_basis" not in c:
        N = _vertex_normals(mesh)
        X = _reference_directions(mesh, N, _vertex_angle_data(mesh)["start"])
        Y = np.cross(N, X)
        c["vertex_basis"] = (X, Y, N)
    return tuple(a.copy() for a in c["vertex_basis"])


# --------------------------------------------------------------------------------------------
# representations
# --------------------------------------------------------------------------------------------

def to_power(z, n: int = 1) -> np.ndarray:
    """Power representation u = |z| (z/|z|)^n of an n-direction field given by one representative z."""
    n = check_n(n)
    z = np.asarray(z, dtype=complex)
    r = np.abs(z)
    return r * np.exp(1j * n * np.angle(z))


def from_power(u, n: int = 1) -> np.ndarray:
    """One representative z = |u| e^{i arg(u)/n} of the n-direction field with power form u
    (the others are z e^{2πik/n})."""
    n = check_n(n)
    u = np.asarray(u, dtype=complex)
    return np.abs(u) * np.exp(1j * np.angle(u) / n)


def vertex_vectors_to_3d(mesh, z) -> np.ndarray:
    """(nV, 3) vectors Re z · X + Im z · Y in the frames of :func:`vertex_tangent_basis`."""
    mesh = as_mesh(mesh)
    z = np.asarray(z, dtype=complex)
    if z.shape != (mesh.nV,):
        raise InputError(f"vertex field must have one complex value per vertex: expected ({mesh.nV},), got {z.shape}")
    X, Y, _ = vertex_tangent_basis(mesh)
    return z.real[:, None] * X + z.imag[:, None] * Y


def vertex_vectors_from_3d(mesh, W) -> np.ndarray:
    """Complex coordinates (X·w + i Y·w) of 3D vectors W (nV, 3) in the vertex frames."""
    mesh = as_mesh(mesh)
    W = np.asarray(W, dtype=float)
    if W.shape != (mesh.nV, 3):
        raise InputError(f"expected one 3D vector per vertex, shape ({mesh.nV}, 3), got {W.shape}")
    X, Y, _ = vertex_tangent_basis(mesh)
    return (W * X).sum(1) + 1j * (W * Y).sum(1)


def face_vectors_to_3d(mesh, z) -> np.ndarray:
    """(nF, 3) vectors Re z · e1 + Im z · e2 in the face frames :attr:`Mesh.frames`."""
    mesh = as_mesh(mesh)
    z = np.asarray(z, dtype=complex)
    if z.shape != (mesh.nF,):
        raise InputError(f"face field must have one complex value per face: expected ({mesh.nF},), got {z.shape}")
    e1, e2 = mesh.frames
    return z.real[:, None] * e1 + z.imag[:, None] * e2


def face_vectors_from_3d(mesh, W) -> np.ndarray:
    """Complex coordinates (e1·w + i e2·w) of 3D vectors W (nF, 3) in the face frames."""
    mesh = as_mesh(mesh)
    W = np.asarray(W, dtype=float)
    if W.shape != (mesh.nF, 3):
        raise InputError(f"expected one 3D vector per face, shape ({mesh.nF}, 3), got {W.shape}")
    e1, e2 = mesh.frames
    return (W * e1).sum(1) + 1j * (W * e2).sum(1)


# --------------------------------------------------------------------------------------------
# Laplacians
# --------------------------------------------------------------------------------------------

def edge_form(mesh: Mesh, a, what: str) -> np.ndarray:
    """``a`` as one finite float per edge (order of ``mesh.E``), else an InputError naming ``what``."""
    return per_element(a, mesh.nE, f"{what} (order of torsion.edges)", "edge")


def assemble_energy(n_el: int, a, b, w, r) -> sp.csr_matrix:
    """Σ w |x_a − r x_b|² as a Hermitian matrix: diag += w at a and b, [a,b] = −w r, [b,a] = −w r̄."""
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    w = np.asarray(w, np.float64)
    # the diagonal summed first (n_el entries instead of 2 per edge in the COO → CSR conversion)
    diag = np.bincount(a, weights=w, minlength=n_el) + np.bincount(b, weights=w, minlength=n_el)
    el = np.arange(n_el)
    rows = np.concatenate([el, a, b])
    cols = np.concatenate([el, b, a])
    wr = w * r
    vals = np.concatenate([diag.astype(complex), -wr, -np.conj(wr)])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n_el, n_el))


def mass_matrix(mesh, on: str = "faces", dual: str = "barycentric", intrinsic=None) -> sp.dia_matrix:
    """Diagonal mass matrix: face areas (``on="faces"``) or lumped vertex areas A_i of ``dual``
    (of the intrinsic triangulation ``intrinsic``, an :class:`~torsion.IntrinsicTriangulation`
    of the mesh, when given: vertices only)."""
    mesh = as_mesh(mesh)
    if intrinsic is not None and on == "vertices":
        return sp.diags(dec.dual_quantities(intrinsic.mesh, dec.check_dual(dual)).A_vertex.copy())
    if on == "faces":
        return sp.diags(mesh.face_areas.copy())
    if on == "vertices":
        return sp.diags(dec.dual_quantities(mesh, dec.check_dual(dual)).A_vertex.copy())
    raise InputError(f"on must be 'faces' or 'vertices', got {on!r}")


def _connection_angles(mesh: Mesh, alpha, dual: str) -> np.ndarray:
    """α per edge from None / "levi_civita" (α^LC of ``dual``), "hinge" (η), a Connection or an array."""
    if alpha is None or (isinstance(alpha, str) and alpha == "levi_civita"):
        return levi_civita_angles(mesh, dual)
    if isinstance(alpha, str):
        if alpha == "hinge":
            return hinge_angles(mesh)
        raise InputError(f"unknown connection {alpha!r}: use 'levi_civita', 'hinge', a Connection or "
                         "one angle per edge")
    if hasattr(alpha, "alpha") and hasattr(alpha, "mesh"):       # a torsion.Connection
        if alpha.mesh is not mesh and alpha.mesh.nE != mesh.nE:
            raise InputError("the connection lives on another mesh")
        alpha = alpha.alpha
    return edge_form(mesh, alpha, "alpha")


def dual_edge_terms(mesh: Mesh, alpha=None, n: int = 1, torsion=None, dual: str = "barycentric",
                star: str = "auto"):
    """Edge terms (a, b, w, r) of the dual energy Σ w |u_a − r u_b|² (a = L, b = R)."""
    n = check_n(n)
    dec.check_dual(dual)
    a = _connection_angles(mesh, alpha, dual)
    if torsion is not None:
        a = a + edge_form(mesh, torsion, "torsion")
    star = resolve_star(mesh, star)
    w_all = 1.0 / dec.star1_diagonal(mesh, star)
    inner = ~mesh.is_boundary_edge
    fL = mesh.edge_faces[inner, 0]
    fR = mesh.edge_faces[inner, 1]
    return fL, fR, w_all[inner], np.exp(1j * n * a[inner])


def primal_edge_terms(mesh: Mesh, n: int = 1, torsion=None, transport=None, intrinsic=None):
    """Edge terms (a, b, w, r) of the primal energy Σ w |z_a − r z_b|² (a = j, b = i).

    ``intrinsic`` (an :class:`~torsion.IntrinsicTriangulation` of the mesh): the terms of its
    edges, in the *input's* vertex tangent bases — with u_iDT = e^{−inψ} u_input per vertex
    (:mod:`torsion.intrinsic.transfer`), w|u_j − r u_i|² becomes w|u_j − r e^{in(ψ_j − ψ_i)} u_i|²;
    a primal ``torsion`` β on the input edges is carried to the intrinsic edges first (Whitney
    integral along the traced paths, exact for β = d0 u)."""
    n = check_n(n)
    if intrinsic is not None:
        if transport is not None:
            raise InputError("a vertex transport override lives on the input edges: pass intrinsic=False")
        beta = None if torsion is None else intrinsic.edge_form_from_input(
            edge_form(mesh, torsion, "torsion (primal 1-form β)"))
        a, b, w, r = primal_edge_terms(intrinsic.mesh, n, beta)
        psi = intrinsic.vertex_rotation
        return a, b, w, r * np.exp(1j * n * (psi[a] - psi[b]))
    rho = vertex_transport(mesh) if transport is None else edge_form(mesh, transport, "vertex transport")
    if torsion is not None:
        rho = rho + edge_form(mesh, torsion, "torsion (primal 1-form β)")
    w = dec.star1_diagonal(mesh, "cotan")
    i, j = mesh.E.T
    return j, i, w, np.exp(1j * n * rho)


def dual_connection_laplacian(mesh: Mesh, alpha=None, n: int = 1, torsion=None,
                              dual: str = "barycentric", star: str = "auto"):
    """(L, M) of the face-based connection Laplacian (module docstring), α = alpha + torsion."""
    a, b, w, r = dual_edge_terms(mesh, alpha, n, torsion, dual, star)
    return assemble_energy(mesh.nF, a, b, w, r), mass_matrix(mesh, "faces")


def primal_connection_laplacian(mesh: Mesh, n: int = 1, torsion=None, transport=None,
                                dual: str = "barycentric", intrinsic=None):
    """(L, M) of the vertex-based connection Laplacian (module docstring).

    ``transport``: optional per-edge override of ρ (default :func:`vertex_transport`);
    ``torsion``: primal 1-form β added to the transport (positive = counter-clockwise);
    ``intrinsic``: assemble on that intrinsic triangulation, in the input's tangent bases
    (:func:`primal_edge_terms`).
    """
    a, b, w, r = primal_edge_terms(mesh, n, torsion, transport, intrinsic)
    return assemble_energy(mesh.nV, a, b, w, r), mass_matrix(mesh, "vertices", dual, intrinsic)


def connection_laplacian(V, F=None, alpha=None, n: int = 1, on: str = "faces", torsion=None,
                         dual: str = "barycentric", star: str = "auto", intrinsic=None):
    """Connection Laplacian and mass matrix ``(L, M)`` (paper Sec. 4.2), both sparse.

    Parameters
    ----------
    V, F : arrays or a :class:`~torsion.mesh.Mesh` (then ``F=None``).
    alpha : the connection for ``on="faces"``: None or ``"levi_civita"`` (α^LC of ``dual``,
        Eq. 10), ``"hinge"`` (η), a :class:`~torsion.connection.Connection` or one angle per edge
        (Sec. 3.1 convention); for ``on="vertices"`` an optional override of the vertex transport ρ
        (default: the rescaled-angle Levi-Civita transport, see module docstring).
    n : symmetry order; the operator acts on the power representation u = z^n.
    on : ``"faces"`` (dual Laplacian, weights 1/⋆1, mass = face areas) or ``"vertices"``
        (primal, cotan weights, mass = lumped vertex areas of ``dual``).
    torsion : ``"faces"``: a dual 1-form τ, α = alpha + τ (Eq. 11).  ``"vertices"``: a primal
        1-form β (e.g. ``d0 @ u``), transport e^{i(ρ+β)}: positive β rotates counter-clockwise.
    dual : dual mesh for α^LC (faces) or the vertex areas (vertices).
    star : Hodge star of the dual weights (faces only): ``"auto"``, ``"cotan"``, ``"barycentric"``.
    intrinsic : vertices only (default True — as potpourri3d's ``get_connection_laplacian`` —
        unless a transport override ``alpha`` is given, which lives on the input edges):
        assemble on the intrinsic Delaunay triangulation (cotan weights ≥ 0) and express it in
        the input's vertex tangent bases, L = D L_iDT Dᴴ with D = diag(e^{inψ})
        (:mod:`torsion.intrinsic.transfer`); a primal ``torsion`` β on the input edges is carried
        to the intrinsic edges (exact for β = d0 u); an :class:`~torsion.IntrinsicTriangulation`
        of the mesh may be passed.  ``False``: the input triangulation.  For face Laplacians
        use the intrinsic triangulation's own mesh, ``connection_laplacian(T.mesh, on="faces")``.

    Returns
    -------
    L : complex Hermitian PSD ``csr_matrix`` with E(u) = uᴴ L u; M : real diagonal sparse matrix.
    """
    mesh = as_mesh(V, F)
    if on == "vertices":
        T = resolve_intrinsic(mesh, default_intrinsic(on, alpha) if intrinsic is None else intrinsic)
        return primal_connection_laplacian(mesh, n=n, torsion=torsion, transport=alpha, dual=dual, intrinsic=T)
    if on == "faces" and intrinsic not in (None, False):
        raise InputError("connection_laplacian(on='faces', intrinsic=...) is not defined on the input's faces: "
                         "use the triangulation's own mesh, connection_laplacian(T.mesh, on='faces')")
    if on == "faces":
        return dual_connection_laplacian(mesh, alpha=alpha, n=n, torsion=torsion, dual=dual, star=star)
    raise InputError(f"on must be 'faces' or 'vertices', got {on!r}")


# --------------------------------------------------------------------------------------------
# real forms and energies
# --------------------------------------------------------------------------------------------

def to_real_block(L, layout: str = "interleaved") -> sp.csr_matrix:
    """Real symmetric 2N×2N form of a complex Hermitian N×N matrix ``L = A + iB``.

    ``layout="interleaved"``: unknowns (x0, y0, x1, y1, ...), each entry a + ib becomes the
    block [[a, −b], [b, a]];  ``"blocked"``: unknowns (x, y), matrix [[A, −B], [B, A]].
    Then (x, y)ᵀ R (x, y) = zᴴ L z for z = x + iy (see :func:`to_real_vector`).
    """
    L = sp.coo_matrix(L)
    A, B = L.data.real, L.data.imag
    r, c = L.row, L.col
    N = L.shape[0]
    if layout == "interleaved":
        rows = np.concatenate([2 * r, 2 * r, 2 * r + 1, 2 * r + 1])
        cols = np.concatenate([2 * c, 2 * c + 1, 2 * c, 2 * c + 1])
    elif layout == "blocked":
        rows = np.concatenate([r, r, r + N, r + N])
        cols = np.concatenate([c, c + N, c, c + N])
    else:
        raise InputError(f"layout must be 'interleaved' or 'blocked', got {layout!r}")
    vals = np.concatenate([A, -B, B, A])
    R = sp.csr_matrix((vals, (rows, cols)), shape=(2 * N, 2 * N))
    R.eliminate_zeros()
    return R


def to_real_vector(z, layout: str = "interleaved") -> np.ndarray:
    """Real vector of complex ``z`` in the layout of :func:`to_real_block`."""
    z = np.asarray(z, dtype=complex)
    if layout == "interleaved":
        return np.stack([z.real, z.imag], axis=1).ravel()
    if layout == "blocked":
        return np.concatenate([z.real, z.imag])
    raise InputError(f"layout must be 'interleaved' or 'blocked', got {layout!r}")


def from_real_vector(x, layout: str = "interleaved") -> np.ndarray:
    """Inverse of :func:`to_real_vector`."""
    x = np.asarray(x, dtype=float)
    if layout == "interleaved":
        return x[0::2] + 1j * x[1::2]
    if layout == "blocked":
        N = len(x) // 2
        return x[:N] + 1j * x[N:]
    raise InputError(f"layout must be 'interleaved' or 'blocked', got {layout!r}")


def field_energy(L, u, M=None) -> float:
    """E(u) = uᴴ L u (real for Hermitian L); divided by uᴴ M u when ``M`` is given (Rayleigh quotient)."""
    u = np.asarray(u, dtype=complex)
    e = float(np.real(np.vdot(u, L @ u)))
    if M is not None:
        e /= float(np.real(np.vdot(u, M @ u)))
    return e
