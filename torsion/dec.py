"""Discrete exterior calculus on a :class:`~torsion.mesh.Mesh`: d0, d1, Hodge stars and the
dual-mesh quantities of the paper's Eq. 10.

Duals
-----
A dual is fixed by one dual vertex ``c_f`` per face (its barycentric coordinates in the face):

* ``"barycentric"`` — the face barycentre (paper's recommended choice, Sec. 4.4);
* ``"circumcentric"`` — the circumcentre (outside obtuse faces: signed areas and angles);
* ``"mixed"`` — Meyer et al. 2003: the circumcentre, or for an obtuse face the midpoint of the
  edge opposite the obtuse corner (gives Meyer's mixed Voronoi areas, never negative).

The dual edge ``*ij`` is the polyline ``c_L → m_ij → c_R``.  For each halfedge the triangles
``(i, m_ij, c)`` and ``(j, c, m_ij)`` have the same signed area ``ℓ y / 4`` (``y`` the signed
distance from ``c`` to the edge line), so for every such dual ``A*ij = A*ji``.

Quantities of Eq. 10 (per edge ``e = (i, j)``, per vertex ``i``):

* ``A_star[e]``  = A*ij = A*ji: area of the region bounded by ``*ij`` and vertex ``i``;
* ``phi_tail[e]`` = φ*ij: angle at ``i`` subtended by ``*ij``; ``phi_head[e]`` = φ*ji at ``j``;
* ``A_vertex[i]`` = A_i = Σ_j A*ij, the dual cell area;  Φ_i = Σ_j φ*ij (the angle sum);
* ``K`` = the angle defect 2π − Φ_i (interior vertices; 0 on the boundary).

Operators (MATH.md §3)
----------------------
``d0`` (E×V): −1 at the tail, +1 at the head.  ``d1`` (F×E): +1 where the face traverses the edge
along its orientation (the face is the edge's left face), −1 otherwise.  ``d1 @ d0 = 0``.
``star0`` = diag(A_i), ``star2`` = diag(1 / A_f), ``star1`` = diag(|*e| / |e|) with a choice of
star independent of the dual used in α^LC:

* ``"cotan"``: (cot θ_k + cot θ_l) / 2 — circumcentric lengths; d0ᵀ ⋆1 d0 is the cotan Laplacian
  (linear precision; the default for Poisson problems, see MATH.md §3);
* ``"barycentric"``: (|c_L − m| + |m − c_R|) / |e| — always positive.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np
import scipy.sparse as sp

from .errors import InputError
from .mesh import Mesh

__all__ = ["DUALS", "STARS", "DualQuantities", "dual_quantities", "d0", "d1", "star0", "star1", "star2",
           "check_dual", "check_star", "mesh_cache", "face_coords", "dual_vertex_weights", "star1_diagonal",
           "laplacian"]

DUALS = ("barycentric", "circumcentric", "mixed")
STARS = ("cotan", "barycentric")


def check_dual(dual: str) -> str:
    """``dual`` if it is one of :data:`DUALS`, else an :class:`~torsion.InputError` naming the choices."""
    if dual not in DUALS:
        raise InputError(f"unknown dual {dual!r}: choose one of {', '.join(DUALS)}")
    return dual


def check_star(star: str) -> str:
    """``star`` if it is one of :data:`STARS`, else an :class:`~torsion.InputError` naming the choices."""
    if star not in STARS:
        raise InputError(f"unknown Hodge star {star!r}: choose one of {', '.join(STARS)}")
    return star


def mesh_cache(mesh: Mesh) -> dict:
    """The dict of mesh-derived operators cached on ``mesh`` (factorisations, DEC operators,
    dual quantities): every module stores what it builds once per mesh here, under its own keys."""
    c = mesh.__dict__.get("_dec_cache")
    if c is None:
        c = mesh.__dict__["_dec_cache"] = {}
    return c


# private spellings kept while other branches still use them (issue 12; remove after the merge)
_check_dual, _check_star, _cache = check_dual, check_star, mesh_cache


# ------------------------------------------------------------------------------ face layout
def face_coords(mesh: Mesh) -> np.ndarray:
    """(nF, 3, 2) vertex positions in each face frame (vertex 0 at the origin, e1 along edge 0)."""
    c = mesh_cache(mesh)
    if "coords2d" not in c:
        th = mesh.corner_angles
        L = mesh.he_lengths
        P = np.zeros((mesh.nF, 3, 2))
        P[:, 1, 0] = L[:, 0]
        P[:, 2, 0] = L[:, 2] * np.cos(th[:, 0])
        P[:, 2, 1] = L[:, 2] * np.sin(th[:, 0])
        c["coords2d"] = P
    return c["coords2d"]


def dual_vertex_weights(mesh: Mesh, dual: str) -> np.ndarray:
    """(nF, 3) barycentric coordinates of the dual vertex of each face: 1/3 each for the
    barycentric dual, w_k ∝ sin 2θ_k for the circumcentre, Meyer's edge midpoint for an obtuse
    face of the mixed dual (module docstring)."""
    nF = mesh.nF
    if dual == "barycentric":
        return np.full((nF, 3), 1.0 / 3.0)
    th = mesh.corner_angles
    w = np.sin(2.0 * th)                 # circumcentre: w_k ∝ sin 2θ_k
    w /= w.sum(axis=1, keepdims=True)
    if dual == "mixed":
        k = np.argmax(th, axis=1)
        obtuse = th[np.arange(nF), k] > 0.5 * np.pi
        if obtuse.any():
            f = np.flatnonzero(obtuse)
            wm = np.full((len(f), 3), 0.5)
            wm[np.arange(len(f)), k[f]] = 0.0      # midpoint of the edge opposite the obtuse corner
            w[f] = wm
    return w


_face_coords, _dual_vertex_weights = face_coords, dual_vertex_weights   # see _cache above


def _halfedge_dual_geometry(mesh: Mesh, dual: str):
    """Per halfedge ``(nF, 3)``: signed half-area ``a = ℓ y / 4``, angles at tail and head.

    ``x`` is the position of the dual vertex along the halfedge measured from its tail and
    ``y`` its signed distance to the edge line (positive inside the face).
    """
    if dual == "barycentric":
        return _barycentric_halfedge_geometry(mesh)
    P = face_coords(mesh)
    w = dual_vertex_weights(mesh, dual)
    c = np.einsum("fk,fkd->fd", w, P)                     # (nF, 2)
    # per coordinate (contiguous (nF, 3) arrays): the same arithmetic as the (nF, 3, 2) form
    px, py = np.ascontiguousarray(P[:, :, 0]), np.ascontiguousarray(P[:, :, 1])
    L = mesh.he_lengths
    ux = (np.roll(px, -1, axis=1) - px) / L               # unit halfedge vector, tail → head
    uy = (np.roll(py, -1, axis=1) - py) / L
    rx = c[:, 0, None] - px                               # dual vertex relative to the tail
    ry = c[:, 1, None] - py
    x = rx * ux + ry * uy
    y = ux * ry - uy * rx
    if dual == "circumcentric":
        # closed forms (better conditioned on slivers): x = ℓ/2, y = (ℓ/2) cot θ_opposite
        th = mesh.corner_angles
        x = 0.5 * L
        y = 0.5 * L / np.tan(th[:, [2, 0, 1]])
    a = 0.25 * L * y
    ang_tail = np.arctan2(y, x)
    ang_head = np.arctan2(y, L - x)
    return a, ang_tail, ang_head, x, y


def _barycentric_halfedge_geometry(mesh: Mesh):
    """:func:`_halfedge_dual_geometry` for the barycentre c = (p_i + p_j + p_k)/3, in closed form
    (no face frames): with ℓ = |e_ij|, the corner dot product d = e_ij · e_ik = ℓ_ij ℓ_ik cos θ_i
    and the face area A_f,

        x = (ℓ² + d) / (3ℓ),   y = 2A_f / (3ℓ),   a = ℓy/4 = A_f / 6,
        φ_tail = atan2(2A_f, ℓ² + d),   φ_head = atan2(2A_f, 2ℓ² − d)

    (the barycentre splits the face into three triangles of area A_f/3, each halved by the edge
    midpoint).  The same numbers as the face-frame form to round-off, from the cached corner
    angles, halfedge lengths and face areas alone."""
    L = mesh.he_lengths                                   # (nF, 3): halfedge c runs F[c] → F[c+1]
    A2 = 2.0 * mesh.face_areas[:, None]
    d = L * L[:, [2, 0, 1]] * np.cos(mesh.corner_angles)  # e_ij · e_ik at the tail i = F[c]
    l2 = L * L
    x = (l2 + d) / (3.0 * L)
    y = np.broadcast_to(A2 / 3.0, L.shape) / L
    a = np.broadcast_to(A2 / 12.0, L.shape).copy()
    ang_tail = np.arctan2(np.broadcast_to(A2, L.shape), l2 + d)
    ang_head = np.arctan2(np.broadcast_to(A2, L.shape), 2.0 * l2 - d)
    return a, ang_tail, ang_head, x, y


@dataclass(frozen=True)
class DualQuantities:
    """The dual-mesh quantities of Eq. 10 for one choice of dual (see module docstring)."""

    dual: str
    A_star: np.ndarray      # (nE,)  A*ij = A*ji
    phi_tail: np.ndarray    # (nE,)  φ*ij at the tail i
    phi_head: np.ndarray    # (nE,)  φ*ji at the head j
    A_vertex: np.ndarray    # (nV,)  A_i
    angle_sum: np.ndarray   # (nV,)  Φ_i
    K: np.ndarray           # (nV,)  angle defect (0 at boundary vertices)

    @property
    def diamond_area(self) -> np.ndarray:
        """A*ij + A*ji: the edge's diamond area (the paper's "φ_ij" denominator in Eq. 10)."""
        return 2.0 * self.A_star

    @property
    def n_negative_areas(self) -> int:
        """How many dual edges have a non-positive area A*ij (flipped dual edges)."""
        return int((self.A_star <= 0).sum())


def dual_quantities(mesh: Mesh, dual: str = "barycentric") -> DualQuantities:
    """A*ij, φ*ij, A_i, Φ_i, K_i of Eq. 10 for ``dual`` (cached on the mesh)."""
    check_dual(dual)
    cache = mesh_cache(mesh)
    key = ("dualq", dual)
    if key in cache:
        return cache[key]
    a, at, ah, _, _ = _halfedge_dual_geometry(mesh, dual)
    a = a.ravel()
    at = at.ravel()
    ah = ah.ravel()
    hL, hR = mesh.edge_halfedges.T
    interior = hR >= 0
    hRs = np.where(interior, hR, 0)
    A_star = a[hL] + np.where(interior, a[hRs], 0.0)
    # edge i→j: i is the tail of hL and the head of hR
    phi_tail = at[hL] + np.where(interior, ah[hRs], 0.0)
    phi_head = ah[hL] + np.where(interior, at[hRs], 0.0)
    nV = mesh.nV
    F = mesh.F
    tails = F.ravel()
    heads = F[:, [1, 2, 0]].ravel()
    A_vertex = np.bincount(tails, weights=a, minlength=nV) + np.bincount(heads, weights=a, minlength=nV)
    angle_sum = mesh.angle_sums
    q = DualQuantities(dual, A_star, phi_tail, phi_head, A_vertex, angle_sum, mesh.angle_defect)
    cache[key] = q
    return q


# ------------------------------------------------------------------------------ operators
def d0(mesh: Mesh) -> sp.csr_matrix:
    """Exterior derivative on 0-forms, E×V: (d0 u)_e = u_j − u_i for e = (i, j)."""
    cache = mesh_cache(mesh)
    if "d0" not in cache:
        nE = mesh.nE
        rows = np.repeat(np.arange(nE), 2)
        cols = mesh.E.ravel()
        vals = np.tile([-1.0, 1.0], nE)
        cache["d0"] = sp.csr_matrix((vals, (rows, cols)), shape=(nE, mesh.nV))
    return cache["d0"]


def d1(mesh: Mesh) -> sp.csr_matrix:
    """Exterior derivative on 1-forms, F×E: (d1 a)_f = Σ_{halfedges of f} ± a_e."""
    cache = mesh_cache(mesh)
    if "d1" not in cache:
        nF = mesh.nF
        rows = np.repeat(np.arange(nF), 3)
        cache["d1"] = sp.csr_matrix((mesh.he_sign, (rows, mesh.he_edge)), shape=(nF, mesh.nE))
    return cache["d1"]


def star1_diagonal(mesh: Mesh, star: str = "cotan") -> np.ndarray:
    """Diagonal of ⋆1: |*e| / |e| for the chosen star (see module docstring)."""
    check_star(star)
    cache = mesh_cache(mesh)
    key = ("star1", star)
    if key not in cache:
        hL, hR = mesh.edge_halfedges.T
        interior = hR >= 0
        hRs = np.where(interior, hR, 0)
        if star == "cotan":
            # corner opposite halfedge c of face f is (c + 2) % 3
            cot = (1.0 / np.tan(mesh.corner_angles[:, [2, 0, 1]])).ravel()
            s = 0.5 * (cot[hL] + np.where(interior, cot[hRs], 0.0))
        else:
            _, _, _, x, y = _halfedge_dual_geometry(mesh, "barycentric")
            L = mesh.he_lengths
            seg = np.hypot(x - 0.5 * L, y).ravel()            # |c − m| in each face
            s = (seg[hL] + np.where(interior, seg[hRs], 0.0)) / mesh.edge_lengths
        cache[key] = s
    return cache[key]


def star0(mesh: Mesh, dual: str = "barycentric") -> sp.dia_matrix:
    """⋆0 = diag(A_i), the dual cell areas of ``dual``."""
    return sp.diags(dual_quantities(mesh, dual).A_vertex)


def star1(mesh: Mesh, star: str = "cotan") -> sp.dia_matrix:
    """⋆1 = diag(|*e| / |e|)."""
    return sp.diags(star1_diagonal(mesh, star))


def star2(mesh: Mesh) -> sp.dia_matrix:
    """⋆2 = diag(1 / A_f)."""
    return sp.diags(1.0 / mesh.face_areas)


def laplacian(mesh: Mesh, star: str = "cotan") -> sp.csr_matrix:
    """Positive semi-definite Laplacian d0ᵀ ⋆1 d0 (V×V); ``star="cotan"`` is libigl's −cotmatrix."""
    cache = mesh_cache(mesh)
    key = ("lap", star)
    if key not in cache:
        D = d0(mesh)
        cache[key] = (D.T @ sp.diags(star1_diagonal(mesh, star)) @ D).tocsr()
    return cache[key]
