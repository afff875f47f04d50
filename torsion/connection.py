"""Discrete metric connections: the hinge map η, the discrete Levi-Civita connection α^LC
(Eq. 10), torsion τ = α − α^LC (Eq. 11), holonomy and curvature.

Sign convention (paper Sec. 3.1, MATH.md §1)
--------------------------------------------
A connection is one angle ``α_e`` per edge ``e = (i, j)``: the rotation that takes the
coordinates of a tangent vector in the frame of the right face ``R`` to the coordinates of its
parallel transport in the frame of the left face ``L`` (across the dual edge ``*e``, R → L).
The dual edge is counter-clockwise about the tail ``i``, so the holonomy around the dual cell
of vertex ``i`` is

    hol_i(α) = Σ_{e ∋ i} (+α_e if i is the tail of e, −α_e if it is the head) = −(d0ᵀ α)_i .

Boundary edges have no dual edge; every connection stores 0 there.  The Appendix of the paper
uses the opposite sign (connection 1-forms with ∇ = d + Jα); nothing here does.
"""

from __future__ import annotations

import warnings

import numpy as np

from . import dec
from ._checks import per_element
from .errors import InputError, MeshError
from .intrinsic.transfer import EDGES_REFINE_BOUNDARY, IntrinsicForm, resolve as resolve_intrinsic, unpack as unpack_form
from .mesh import Mesh, TorsionWarning, as_mesh

__all__ = ["Connection", "hinge", "levi_civita", "torsion", "vertex_holonomy",
           "hinge_angles", "levi_civita_angles", "wrap_angle", "unwrapped_holonomy", "as_edge_form",
           "levi_civita_offset", "dual_loop_edges", "dual_loop_sum"]


def wrap_angle(x):
    """Wrap angles to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)


def hinge_angles(mesh: Mesh) -> np.ndarray:
    """Hinge connection η (Crane et al. 2010; paper Sec. 2.3), per edge, in (−π, π].

    η_e = (angle of the edge vector i→j in L's frame) − (its angle in R's frame): unfolding the
    two faces about their shared edge, the transport is a translation.  0 on boundary edges.
    """
    cache = dec.mesh_cache(mesh)
    if "hinge" not in cache:
        ang = mesh.he_angles.ravel()
        hL, hR = mesh.edge_halfedges.T
        interior = hR >= 0
        hRs = np.where(interior, hR, 0)
        # in R the halfedge runs j→i, so the edge vector i→j has angle (angle of hR) + π
        eta = np.where(interior, wrap_angle(ang[hL] - ang[hRs] - np.pi), 0.0)
        cache["hinge"] = eta
    return cache["hinge"]


def levi_civita_offset(mesh: Mesh, dual: str = "barycentric") -> np.ndarray:
    """δ = α^LC − η of Eq. 10 for ``dual``.

    δ_ij = [K_i A*ij (A*ij/A_i − φ*ij/Φ_i) − K_j A*ji (A*ji/A_j − φ*ji/Φ_j)] / (A*ij + A*ji).
    The paper prints the denominator as "φ_ij"; it is the diamond area A*ij + A*ji (MATH.md §2).
    Every dual here has one dual vertex per face, so A*ij = A*ji and δ simplifies to
    ½ [K_i (A*/A_i − φ*ij/Φ_i) − K_j (A*/A_j − φ*ji/Φ_j)] (no division by A*, which may vanish on
    the circumcentric dual).  K = 0 at boundary vertices: no curvature spreading there.
    """
    cache = dec.mesh_cache(mesh)
    key = ("lc_offset", dual)
    if key not in cache:
        q = dec.dual_quantities(mesh, dual)
        i, j = mesh.E.T
        Ai, Aj = q.A_vertex[i], q.A_vertex[j]
        Ki, Kj = q.K[i], q.K[j]
        bad = (q.A_vertex == 0) & (q.K != 0)
        if bad.any():
            v = int(np.flatnonzero(bad)[0])
            raise MeshError(f"vertex {v} has a zero dual cell area on the {dual} dual "
                            f"({int(bad.sum())} such vertices); use dual='barycentric'",
                            kind="zero_dual_area", elements=np.flatnonzero(bad))
        neg = (q.A_vertex < 0) & (q.K != 0)
        if neg.any():
            warnings.warn(f"{int(neg.sum())} vertices have negative dual cell areas on the {dual} dual "
                          f"(first: vertex {int(np.flatnonzero(neg)[0])}); α^LC is unreliable there "
                          "(paper Sec. 4.4) — the barycentric dual has none", TorsionWarning, stacklevel=3)
        with np.errstate(divide="ignore", invalid="ignore"):
            ti = np.where(Ki != 0, Ki * (q.A_star / Ai - q.phi_tail / q.angle_sum[i]), 0.0)
            tj = np.where(Kj != 0, Kj * (q.A_star / Aj - q.phi_head / q.angle_sum[j]), 0.0)
        delta = 0.5 * (ti - tj)
        delta[mesh.is_boundary_edge] = 0.0
        cache[key] = delta
    return cache[key]


def levi_civita_angles(mesh: Mesh, dual: str = "barycentric") -> np.ndarray:
    """α^LC = η + δ (Eq. 10), per edge (not wrapped: δ is a small real offset)."""
    return hinge_angles(mesh) + levi_civita_offset(mesh, dual)


def unwrapped_holonomy(mesh: Mesh, alpha: np.ndarray) -> np.ndarray:
    """hol_i(α) = Σ_{e ∋ i} ±α_e = −(d0ᵀ α)_i per vertex as real numbers (no wrapping; + where
    i is the tail of e): the real lift of the holonomy, e.g. K_i + hol_i(α − η) is the
    curvature of α.  Not defined (but computed over the open fan) at boundary vertices."""
    i, j = mesh.E.T
    return (np.bincount(i, weights=alpha, minlength=mesh.nV)
            - np.bincount(j, weights=alpha, minlength=mesh.nV))


def as_edge_form(mesh: Mesh, alpha, what: str = "alpha") -> np.ndarray:
    """``alpha`` as a float array with one finite value per edge of ``mesh`` (a connection or a
    dual 1-form, order of ``mesh.E``), else an :class:`~torsion.InputError` naming ``what``."""
    return per_element(alpha, mesh.nE, what, "edge")


# private spellings kept while other branches still use them (issue 12; remove after the merge)
_holonomy_raw, _as_edge_array = unwrapped_holonomy, as_edge_form


class Connection:
    """A discrete metric connection on ``mesh``: one angle per edge (Sec. 3.1 convention).

    Build with :meth:`hinge`, :meth:`levi_civita` or ``Connection(mesh, alpha)``; add a dual
    1-form with ``+``; subtract two connections to get their difference 1-form.
    """

    def __init__(self, mesh: Mesh, alpha, name: str = "connection"):
        self.mesh = mesh
        self.alpha = as_edge_form(mesh, alpha)
        self.alpha.flags.writeable = False
        self.name = name

    # constructors
    @classmethod
    def hinge(cls, mesh: Mesh) -> "Connection":
        return cls(mesh, hinge_angles(mesh), name="hinge")

    @classmethod
    def levi_civita(cls, mesh: Mesh, dual: str = "barycentric") -> "Connection":
        return cls(mesh, levi_civita_angles(mesh, dual), name=f"levi_civita[{dual}]")

    # algebra: connections form an affine space over dual 1-forms
    def __add__(self, form) -> "Connection":
        if isinstance(form, Connection):
            raise TypeError("cannot add two connections; add a dual 1-form (their difference) instead")
        return Connection(self.mesh, self.alpha + as_edge_form(self.mesh, form, "dual 1-form"),
                          name=self.name + "+form")

    def __sub__(self, other):
        if isinstance(other, Connection):
            if other.mesh is not self.mesh:
                raise InputError("connections live on different meshes")
            d = self.alpha - other.alpha
            d[self.mesh.is_boundary_edge] = 0.0
            return d
        return self + (-as_edge_form(self.mesh, other, "dual 1-form"))

    # holonomy and curvature
    def vertex_holonomy(self) -> np.ndarray:
        """Rotation angle of transport around each vertex's dual cell, wrapped to (−π, π].

        NaN at boundary vertices (their dual cell is not closed).
        """
        h = wrap_angle(unwrapped_holonomy(self.mesh, self.alpha))
        h[self.mesh.is_boundary_vertex] = np.nan
        return h

    def curvature(self) -> np.ndarray:
        """Integrated curvature per vertex, the real lift K_i + hol_i(α − η) of the holonomy.

        Equal to the angle defect for η, and Σ_i = 2πχ on closed meshes for every connection
        (Gauss–Bonnet; the offset α − η is a real 1-form whose holonomies sum to zero).
        NaN at boundary vertices.
        """
        m = self.mesh
        c = m.angle_defect + unwrapped_holonomy(m, self.alpha - hinge_angles(m))
        c[m.is_boundary_vertex] = np.nan
        return c

    def boundary_turning(self) -> np.ndarray:
        """Discrete geodesic curvature of the boundary for this connection: at boundary vertices
        π − Φ_i + Σ_{e ∋ i} ±(α − η)_e over the open fan; 0 elsewhere.

        With :meth:`curvature` it satisfies Gauss–Bonnet on surfaces with boundary:
        Σ_interior curvature + Σ_boundary turning = 2πχ.
        """
        m = self.mesh
        t = m.boundary_turning + unwrapped_holonomy(m, self.alpha - hinge_angles(m))
        t[~m.is_boundary_vertex] = 0.0
        return t

    def loop_holonomy(self, faces) -> float:
        """Holonomy (wrapped) around a closed dual loop given as a cyclic list of faces."""
        return float(wrap_angle(dual_loop_sum(self.mesh, faces, self.alpha)))

    def torsion(self, dual: str = "barycentric") -> np.ndarray:
        """τ = α − α^LC (Eq. 11), a dual 1-form."""
        return self - Connection.levi_civita(self.mesh, dual)

    def __repr__(self):
        return f"Connection({self.name}, nE={self.mesh.nE})"


def dual_loop_edges(mesh: Mesh, faces):
    """Edges and signs (+1 for a crossing R→L) of a closed dual loop given as a face cycle."""
    f = np.asarray(faces, dtype=np.int64)
    if f.ndim != 1 or len(f) < 2:
        raise InputError("a dual loop is a cyclic list of at least two faces")
    a, b = f, np.roll(f, -1)
    # the edge shared by consecutive faces
    he = mesh.he_edge.reshape(-1, 3)
    ea = he[a]
    eb = he[b]
    match = (ea[:, :, None] == eb[:, None, :]).any(axis=2)
    if not match.any(axis=1).all():
        k = int(np.flatnonzero(~match.any(axis=1))[0])
        raise InputError(f"faces {int(a[k])} and {int(b[k])} of the dual loop are not adjacent")
    e = ea[np.arange(len(a)), np.argmax(match, axis=1)]
    L = mesh.edge_faces[e, 0]
    sign = np.where(b == L, 1.0, -1.0)
    return e, sign


def dual_loop_sum(mesh: Mesh, faces, alpha) -> float:
    """Σ ±α_e along a closed dual loop (real, not wrapped)."""
    e, s = dual_loop_edges(mesh, faces)
    return float((s * np.asarray(alpha)[e]).sum())


# ------------------------------------------------------------------ plain-array public API
def hinge(V, F=None, intrinsic=False):
    """Hinge connection η per edge, in the order and orientation of ``torsion.edges(V, F)``.

    ``intrinsic=True`` (or an :class:`~torsion.IntrinsicTriangulation` of the mesh): η of the
    intrinsic Delaunay triangulation, returned as an :class:`~torsion.intrinsic.IntrinsicForm`
    ``(form, triangulation)`` (per edge of ``triangulation.mesh``); ``True`` is the
    boundary-refined triangulation (``triangulation_of(mesh, refine_boundary=True)``), the one
    :func:`levi_civita` uses, so that τ = η − α^LC lives on one triangulation."""
    m = as_mesh(V, F)
    T = resolve_intrinsic(m, intrinsic, refine_boundary=EDGES_REFINE_BOUNDARY)
    if T is not None:
        return IntrinsicForm(hinge_angles(T.mesh).copy(), T)
    return hinge_angles(m).copy()


def levi_civita(V, F=None, dual: str = "barycentric", intrinsic=False):
    """Discrete Levi-Civita connection α^LC (Eq. 10) per edge, order of ``torsion.edges(V, F)``.

    ``intrinsic=True`` (or an :class:`~torsion.IntrinsicTriangulation`): α^LC of the intrinsic
    Delaunay triangulation with its boundary refined (every cotan weight ≥ 0 and no obtuse angle
    opposite a boundary edge, so the circumcentric dual has no negative dual edge area; the
    triangulation may have inserted boundary vertices after the input's, :mod:`torsion.intrinsic.refine`),
    as an :class:`~torsion.intrinsic.IntrinsicForm` ``(form, triangulation)``."""
    m = as_mesh(V, F)
    T = resolve_intrinsic(m, intrinsic, refine_boundary=EDGES_REFINE_BOUNDARY)
    if T is not None:
        return IntrinsicForm(levi_civita_angles(T.mesh, dec.check_dual(dual)).copy(), T)
    return levi_civita_angles(m, dec.check_dual(dual)).copy()


def torsion(V, F, alpha, dual: str = "barycentric"):
    """Torsion τ = α − α^LC (Eq. 11) of a per-edge connection ``alpha``; for an
    :class:`~torsion.intrinsic.IntrinsicForm` α, on its triangulation (an IntrinsicForm too)."""
    m = as_mesh(V, F)
    cm, a, T = unpack_form(m, alpha)
    tau = Connection(cm, a).torsion(dec.check_dual(dual))
    return tau if T is None else IntrinsicForm(tau, T)


def vertex_holonomy(V, F, alpha) -> np.ndarray:
    """Per-vertex holonomy (wrapped to (−π, π], NaN on the boundary) of a per-edge connection."""
    m = as_mesh(V, F)
    return Connection(m, alpha).vertex_holonomy()
