"""Smooth reference geometry for the accuracy studies: exact Gaussian curvature and exact
Levi-Civita parallel transport on the smooth surfaces that the test meshes sample.

Two surfaces are provided, with one interface (``lift``, ``normal``, ``gaussian_curvature``,
``transport``):

* :class:`QuadraticSurface` — the graph z = λ1 x² + λ2 y² of the paper's Fig. 5 (Sec. 4.3).
  With f = λ1 x² + λ2 y² and the (unnormalised) upward normal N = (−f_x, −f_y, 1),

      K(x, y) = (f_xx f_yy − f_xy²) / |N|⁴ = 4 λ1 λ2 / (1 + 4λ1² x² + 4λ2² y²)².

  Curves are lifted *vertically*: a point p of a mesh (or of a dual edge) stands for the surface
  point (p_x, p_y, f(p_x, p_y)) above it (the vertices of :func:`torsion.meshgen.quadratic_patch`
  lie on the surface, so they lift to themselves).

* :class:`Sphere` — the sphere of radius R about a centre, K = 1/R²; curves are lifted by radial
  projection.

Levi-Civita transport along a curve γ on an embedded surface: a tangent field V(t) is parallel
iff V' is normal, i.e.

    V' = −⟨V, n'⟩ n          (n the unit normal along γ).

For the graph, with N = (−f_x, −f_y, 1) and ⟨V, N⟩ = 0 this is V' = −⟨V, N'⟩ N / |N|², with
N' = (−2λ1 x', −2λ2 y', 0).  The lifted straight xy segment a → b has x' , y' constant, so N'
is constant along it.  :meth:`QuadraticSurface.transport` integrates this linear ODE with
classical RK4, vectorised over all segments at once (every dual edge of a mesh in one call);
the exact flow keeps ⟨V, N⟩ = 0 and |V|, and the result is re-projected onto the tangent plane
and re-normalised at the end (the drift is at round-off level for the default step count;
see ``tests/test_studies.py`` for the step-count and holonomy checks).

On the sphere the radial projection of a straight chord a → b is the great-circle arc between
the projected points, a geodesic, so the exact transport is the rotation about a × b by the arc
angle (:meth:`Sphere.transport`, closed form).

Frames: a face frame (e1, e2) is carried to the tangent plane at the lifted dual vertex by the
minimal rotation taking the face normal to the surface normal (:func:`rotated_frames`; an
isometry of planes, the default), or by orthogonal projection of e1 followed by orthonormal
completion (:func:`projected_frames`).  The choice matters: the face plane is tilted against
the tangent plane by ε = O(κh), and projection changes angles by O(ε²) = O(κ²h²) depending on
the direction — the same order as the connection errors being measured (with projection, the
measured α^LC/hinge error ratio on spheres moves from ≈0.70 to ≈0.77).

Intrinsic triangulations (:mod:`torsion.intrinsic`): their faces are flat triangles made of
geodesics of the input surface, so a point of an intrinsic face (its barycentre, its circumcentre
— beyond one edge when the face is obtuse, reached by the straight line from the opposite corner
over the neighbouring face) is a point of the input surface (``locate_on_input``), and the
intrinsic face frame is an input face frame turned by the rotation measured there
(:func:`intrinsic_points_on_input`).  An intrinsic dual edge c_R → m_e → c_L is the polyline
through three such points: :func:`intrinsic_dual_edge_transport_angles` lifts the three points
and transports along the great-circle / lifted arcs between them, as :func:`dual_edge_transport_angles`
does for the input's dual edges (the pieces of the intrinsic polyline are geodesics of the
polyhedral surface; their lifts differ from the lifted chords by O(h³) in position).

The angle convention is the library's (paper Sec. 3.1): the transport angle along the dual
edge *e (R → L) is the rotation taking coordinates in R's (projected) frame to coordinates of
the transported vector in L's (projected) frame (:func:`dual_edge_transport_angles`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..mesh import Mesh

__all__ = ["QuadraticSurface", "Sphere", "Ellipsoid", "projected_frames", "rotated_frames",
           "dual_edge_transport_angles", "transport_polyline", "dual_points", "IntrinsicPoints",
           "intrinsic_points_on_input", "intrinsic_dual_points", "intrinsic_dual_edge_transport_angles"]


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


class QuadraticSurface:
    """The graph z = λ1 x² + λ2 y² (paper Sec. 4.3), with exact curvature and LC transport."""

    def __init__(self, l1: float, l2: float):
        self.l1 = float(l1)
        self.l2 = float(l2)
        if not (np.isfinite(self.l1) and np.isfinite(self.l2)):
            raise InputError(f"λ1, λ2 must be finite, got ({l1}, {l2})")

    def __repr__(self):
        return f"QuadraticSurface(λ1={self.l1:g}, λ2={self.l2:g})"

    def height(self, x, y):
        return self.l1 * x * x + self.l2 * y * y

    def lift(self, P) -> np.ndarray:
        """Vertical lift (x, y, ·) → (x, y, f(x, y)); ``P`` is (..., 2) or (..., 3)."""
        P = np.asarray(P, dtype=float)
        x, y = P[..., 0], P[..., 1]
        return np.stack([x, y, self.height(x, y)], axis=-1)

    def _N(self, x, y):
        return np.stack([-2.0 * self.l1 * x, -2.0 * self.l2 * y, np.ones_like(x)], axis=-1)

    def normal(self, P) -> np.ndarray:
        """Unit upward normal at the point above (x, y)."""
        P = np.asarray(P, dtype=float)
        return _unit(self._N(P[..., 0], P[..., 1]))

    def gaussian_curvature(self, P) -> np.ndarray:
        """K = 4 λ1 λ2 / (1 + 4 λ1² x² + 4 λ2² y²)² at the point above (x, y)."""
        P = np.asarray(P, dtype=float)
        x, y = P[..., 0], P[..., 1]
        W2 = 1.0 + 4.0 * self.l1 ** 2 * x * x + 4.0 * self.l2 ** 2 * y * y
        return 4.0 * self.l1 * self.l2 / (W2 * W2)

    def transport(self, V, A, B, steps: int = 4) -> np.ndarray:
        """Levi-Civita transport of tangent vectors ``V`` (m, 3) at the points above ``A`` along
        the vertical lift of the straight xy segments A → B (m, 2|3), by RK4 with ``steps``
        steps per segment (all segments at once).  Returns the vectors at the points above B,
        projected onto the tangent plane there and rescaled to the input lengths."""
        V = np.array(V, dtype=float)
        A = np.asarray(A, dtype=float)[..., :2]
        B = np.asarray(B, dtype=float)[..., :2]
        D = B - A
        Nd = np.stack([-2.0 * self.l1 * D[:, 0], -2.0 * self.l2 * D[:, 1], np.zeros(len(D))], axis=1)
        norm0 = np.linalg.norm(V, axis=1, keepdims=True)

        def rhs(t, v):
            P = A + t * D
            N = self._N(P[:, 0], P[:, 1])
            return -(np.einsum("ij,ij->i", v, Nd) / np.einsum("ij,ij->i", N, N))[:, None] * N

        h = 1.0 / int(steps)
        for s in range(int(steps)):
            t = s * h
            k1 = rhs(t, V)
            k2 = rhs(t + 0.5 * h, V + 0.5 * h * k1)
            k3 = rhs(t + 0.5 * h, V + 0.5 * h * k2)
            k4 = rhs(t + h, V + h * k3)
            V = V + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        n = self.normal(B)
        V -= (V * n).sum(1, keepdims=True) * n
        return V * (norm0 / np.linalg.norm(V, axis=1, keepdims=True))


class Sphere:
    """The sphere |p − c| = R: K = 1/R², radial lift, exact great-circle transport."""

    def __init__(self, radius: float = 1.0, center=(0.0, 0.0, 0.0)):
        self.radius = float(radius)
        self.center = np.asarray(center, dtype=float)
        if not self.radius > 0:
            raise InputError(f"sphere radius must be positive, got {radius}")

    def __repr__(self):
        return f"Sphere(R={self.radius:g})"

    def lift(self, P) -> np.ndarray:
        P = np.asarray(P, dtype=float)
        return self.center + self.radius * _unit(P - self.center)

    def normal(self, P) -> np.ndarray:
        return _unit(np.asarray(P, dtype=float) - self.center)

    def gaussian_curvature(self, P) -> np.ndarray:
        P = np.asarray(P, dtype=float)
        return np.full(P.shape[:-1], 1.0 / self.radius ** 2)

    def transport(self, V, A, B, steps=None) -> np.ndarray:
        """Exact transport along the great-circle arc from the projection of A to that of B:
        rotation about a × b by the arc angle (Rodrigues).  ``steps`` is ignored."""
        V = np.asarray(V, dtype=float)
        a = self.normal(A)
        b = self.normal(B)
        out = rotate_taking(a, b, V)
        out -= (out * b).sum(1, keepdims=True) * b
        return out


class Ellipsoid:
    """The ellipsoid x²/a² + y²/b² + z²/c² = 1 (``torsion.meshgen.ellipsoid``): radial lift,
    outward normal, Gaussian curvature and principal directions in closed form (no transport:
    it is the reference of the curvature-alignment studies).

    With F(x) = Σ x_k²/a_k² − 1, ∇F = 2 x/a², n = ∇F/|∇F| and the Hessian H = diag(2/a²), the
    shape operator on the tangent plane is S = P H P / |∇F| (P = I − n nᵀ): its two tangent
    eigenpairs are the principal curvatures κ1 ≥ κ2 > 0 and directions, and

        K = κ1 κ2 = 1 / (a² b² c² (x²/a⁴ + y²/b⁴ + z²/c⁴)²).
    """

    def __init__(self, a: float = 1.0, b: float = 0.8, c: float = 0.6):
        self.axes = np.array([a, b, c], dtype=float)
        if not (np.all(np.isfinite(self.axes)) and np.all(self.axes > 0)):
            raise InputError(f"ellipsoid semi-axes must be positive, got {(a, b, c)}")

    def __repr__(self):
        return "Ellipsoid(a={:g}, b={:g}, c={:g})".format(*self.axes)

    def lift(self, P) -> np.ndarray:
        """Radial projection onto the ellipsoid: x / sqrt(Σ x_k²/a_k²)."""
        P = np.asarray(P, dtype=float)
        return P / np.sqrt(((P / self.axes) ** 2).sum(-1, keepdims=True))

    def normal(self, P) -> np.ndarray:
        return _unit(self.lift(P) / self.axes ** 2)

    def gaussian_curvature(self, P) -> np.ndarray:
        X = self.lift(P)
        a, b, c = self.axes
        return 1.0 / ((a * b * c) ** 2 * ((X / self.axes ** 2) ** 2).sum(-1) ** 2)

    def principal_directions(self, P):
        """(d1, d2, κ1, κ2) at the lifted points of ``P`` (n, 3): unit principal directions
        (tangent, d2 = n × d1) and the principal curvatures κ1 ≥ κ2 (outward normal, so > 0)."""
        X = self.lift(P)
        g = 2.0 * X / self.axes ** 2
        gn = np.linalg.norm(g, axis=1)
        n = g / gn[:, None]
        Pm = np.eye(3)[None] - n[:, :, None] * n[:, None, :]
        S = Pm @ np.diag(2.0 / self.axes ** 2) @ Pm / gn[:, None, None]
        w, v = np.linalg.eigh(S)                       # ascending; the normal's eigenvalue is 0
        d1 = v[:, :, 2]
        return d1, np.cross(n, d1), w[:, 2], w[:, 1]


def rotate_taking(a, b, V) -> np.ndarray:
    """Apply to the rows of ``V`` the minimal rotation taking unit vector a to unit vector b
    (row-wise; Rodrigues about a × b: v cosθ + (k × v) sinθ + k (k·v)(1 − cosθ))."""
    ax = np.cross(a, b)
    s = np.linalg.norm(ax, axis=1)
    c = (a * b).sum(1)
    k = ax / np.where(s > 0, s, 1.0)[:, None]
    kv = (k * V).sum(1, keepdims=True)
    return V * c[:, None] + np.cross(k, V) * s[:, None] + k * kv * (1.0 - c)[:, None]


def transport_polyline(surface, V, points, steps: int = 4) -> np.ndarray:
    """Transport ``V`` along the lifted polylines points[0] → points[1] → … (each (m, 3))."""
    for P0, P1 in zip(points[:-1], points[1:]):
        V = surface.transport(V, P0, P1, steps=steps)
    return V


def projected_frames(surface, P, e1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthonormal tangent frames (u1, u2) at the lifted points of ``P``: u1 = the projection of
    ``e1`` onto the tangent plane (normalised), u2 = n × u1.  Returns (u1, u2, lifted points)."""
    Q = surface.lift(P)
    n = surface.normal(Q)
    u1 = e1 - (e1 * n).sum(1, keepdims=True) * n
    u1 = _unit(u1)
    return u1, np.cross(n, u1), Q


def rotated_frames(surface, P, e1, n_face) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthonormal tangent frames (u1, u2) at the lifted points of ``P``: the face frame vector
    ``e1`` rotated by the minimal rotation taking the face normal ``n_face`` to the surface normal
    n (Rodrigues about n_face × n), u2 = n × u1.  Returns (u1, u2, lifted points)."""
    Q = surface.lift(P)
    n = surface.normal(Q)
    u1 = rotate_taking(n_face, n, e1)
    u1 -= (u1 * n).sum(1, keepdims=True) * n
    u1 = _unit(u1)
    return u1, np.cross(n, u1), Q


def dual_points(mesh: Mesh, dual: str = "barycentric") -> np.ndarray:
    """(nF, 3) dual vertex of each face for ``dual`` (barycentre, circumcentre, or Meyer's mixed
    point), from the barycentric weights of :mod:`torsion.dec`."""
    from .. import dec
    if dual == "barycentric":
        return mesh.face_barycenters
    w = dec.dual_vertex_weights(mesh, dec.check_dual(dual))
    return np.einsum("fk,fkd->fd", w, mesh.V[mesh.F])


def dual_edge_transport_angles(mesh: Mesh, surface, steps: int = 4, edges=None,
                               dual: str = "barycentric", frames: str = "rotation") -> np.ndarray:
    """Exact smooth Levi-Civita transport angle across each interior dual edge (Sec. 3.1 sign).

    For edge e with faces (L, R): R's frame is carried to the tangent plane at the point above
    R's dual vertex c_R (``frames="rotation"``: minimal rotation of the face plane; or
    ``"projection"``), its first vector is transported along the lifted dual polyline
    c_R → m_e → c_L of ``dual``, and its angle is read in L's carried frame at the point above
    c_L.  That angle is what a perfect discrete connection would store in α_e.  NaN on boundary
    edges.  ``edges`` restricts the computation to a subset (indices); the result has nE entries.
    """
    if frames not in ("rotation", "projection"):
        raise InputError(f"unknown frame transfer {frames!r}: choose 'rotation' or 'projection'")
    nE = mesh.nE
    out = np.full(nE, np.nan)
    sel = np.flatnonzero(~mesh.is_boundary_edge) if edges is None else np.asarray(edges, dtype=np.int64)
    sel = sel[~mesh.is_boundary_edge[sel]]
    if len(sel) == 0:
        return out
    L, R = mesh.edge_faces[sel].T
    C = dual_points(mesh, dual)
    e1, _ = mesh.frames
    if frames == "rotation":
        nf = mesh.face_normals
        uR, _, QR = rotated_frames(surface, C[R], e1[R], nf[R])
        uL1, uL2, QL = rotated_frames(surface, C[L], e1[L], nf[L])
    else:
        uR, _, QR = projected_frames(surface, C[R], e1[R])
        uL1, uL2, QL = projected_frames(surface, C[L], e1[L])
    Mid = surface.lift(0.5 * (mesh.V[mesh.E[sel, 0]] + mesh.V[mesh.E[sel, 1]]))
    W = transport_polyline(surface, uR, [QR, Mid, QL], steps=steps)
    out[sel] = np.arctan2((W * uL2).sum(1), (W * uL1).sum(1))
    return out


class IntrinsicPoints(NamedTuple):
    """Points of an intrinsic triangulation's faces on the input surface: ``points`` (k, 3) on the
    input mesh, ``face`` (k,) the input face holding each, ``rotation`` (k,) the angle to add to a
    tangent angle in the intrinsic face's frame to get it in that input face's frame."""
    points: np.ndarray
    face: np.ndarray
    rotation: np.ndarray


def intrinsic_points_on_input(T, faces, barycentric) -> IntrinsicPoints:
    """Intrinsic-surface points (intrinsic face, barycentric; one coordinate may be negative: a
    point beyond one edge) located on the input mesh (:meth:`IntrinsicTriangulation.locate_on_input`).
    InputError when a point cannot be reached (its trace leaves through the boundary)."""
    loc = T.locate_on_input(faces, barycentric)
    if not np.all(loc.ok):
        bad = int(np.flatnonzero(~loc.ok)[0])
        raise InputError(f"point {bad} of intrinsic face {int(np.asarray(faces).ravel()[bad])} could not be traced "
                         "over the input surface (it leaves through the boundary)")
    m = T.input
    P = np.einsum("nk,nkd->nd", loc.bary, m.V[m.F[loc.face]])
    return IntrinsicPoints(P, loc.face, loc.rotation)


def intrinsic_dual_points(T, dual: str = "barycentric") -> IntrinsicPoints:
    """The dual vertex of every face of the intrinsic triangulation T (barycentre, circumcentre or
    Meyer's mixed point of the intrinsic triangle, :func:`torsion.dec.dual_vertex_weights` of
    ``T.mesh``) on the input surface."""
    from .. import dec
    w = dec.dual_vertex_weights(T.mesh, dec.check_dual(dual))
    return intrinsic_points_on_input(T, np.arange(T.nF), w)


def _carried_frames(T, surface, at: IntrinsicPoints):
    """(u1, u2, lifted points): each intrinsic face frame at its point, as an input face frame
    turned by ``at.rotation``, carried to the smooth surface by the minimal rotation."""
    m = T.input
    e1, e2 = m.frames
    c, s = np.cos(at.rotation)[:, None], np.sin(at.rotation)[:, None]
    u = c * e1[at.face] + s * e2[at.face]
    return rotated_frames(surface, at.points, u, m.face_normals[at.face])


def intrinsic_dual_edge_transport_angles(T, surface, dual: str = "barycentric", steps: int = 4) -> np.ndarray:
    """Exact smooth Levi-Civita transport angle across each interior dual edge of the intrinsic
    triangulation T (Sec. 3.1 sign, edges of ``T.mesh``): R's frame at its dual vertex c_R (on the
    input surface, :func:`intrinsic_dual_points`) carried to the smooth surface, transported along
    the lifted polyline c_R → m_e → c_L (m_e the midpoint of the intrinsic edge, located on the
    input too) and read in L's carried frame — the angle a perfect discrete connection on T would
    store (module docstring).  NaN on boundary edges."""
    tm = T.mesh
    out = np.full(tm.nE, np.nan)
    sel = np.flatnonzero(~tm.is_boundary_edge)
    if len(sel) == 0:
        return out
    C = intrinsic_dual_points(T, dual)
    L, R = tm.edge_faces[sel].T
    h = tm.edge_halfedges[sel, 0]                       # the halfedge of each edge in L
    f, k = h // 3, h % 3
    b = np.zeros((len(sel), 3))
    b[np.arange(len(sel)), k] = 0.5
    b[np.arange(len(sel)), (k + 1) % 3] = 0.5
    mid = intrinsic_points_on_input(T, f, b)
    uR, _, QR = _carried_frames(T, surface, IntrinsicPoints(*(x[R] for x in C)))
    uL1, uL2, QL = _carried_frames(T, surface, IntrinsicPoints(*(x[L] for x in C)))
    W = transport_polyline(surface, uR, [QR, surface.lift(mid.points), QL], steps=steps)
    out[sel] = np.arctan2((W * uL2).sum(1), (W * uL1).sum(1))
    return out
