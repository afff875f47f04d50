"""Shape operator estimate: principal curvatures and directions per face and per vertex.

Sign convention (stated once here)
----------------------------------
The shape operator is the differential of the unit normal, S = dN, on the tangent plane, with
the outward normals of :mod:`torsion.mesh`'s counter-clockwise faces.  Its eigenvalues are
the principal curvatures κ1 ≥ κ2, positive where the surface bends away from its normal: a
sphere of radius R has κ1 = κ2 = +1/R, a cylinder of radius r has κ1 = 1/r around it and
κ2 = 0 along it, a torus of revolution (tube radius r, centre-line radius R, tube angle w)
has 1/r around the tube and cos w / (R + r cos w) along the parallels.

Estimate (Rusinkiewicz 2004, "Estimating curvatures and their derivatives on triangle meshes")
-----------------------------------------------------------------------------------------------
Per face f with frame (e1, e2) (:attr:`Mesh.frames`) and vertex normals N with Max's weights
(:func:`max_vertex_normals`, exact for vertices on a sphere: with the area-weighted normals a
jittered unit sphere reads κ1 = 1.33, κ2 = 0.74 per face), the 2×2 symmetric S_f = [[a, b], [b, c]]
is the least-squares solution of

    S_f (e_k·e1, e_k·e2)ᵀ = ((N_{k+1} − N_k)·e1, (N_{k+1} − N_k)·e2)ᵀ,   k = 0, 1, 2,

over the three halfedge vectors e_k = p_{k+1} − p_k of the face (six equations, three
unknowns; normal equations solved for all faces at once).  Per vertex i, each incident face's
tensor is carried into i's tangent plane by the smallest rotation taking the face normal to
the frame normal of i (the area-weighted normal of :func:`torsion.laplacian.vertex_tangent_basis`)
and expressed in i's frame (X, Y); the average is weighted by A_f / 3 (the barycentric
vertex area of the mass matrix).

Complex (power-2) form
----------------------
In an orthonormal frame, S = H·Id + (trace-free part), and the trace-free part is the complex
number (the Hopf differential, Knöppel et al. 2013 Sec. 6)

    h = (a − c)/2 + i b = ((κ1 − κ2)/2) e^{2iθ1},     H = (a + c)/2 = (κ1 + κ2)/2,

where θ1 is the angle of the κ1 direction: arg h / 2 is the maximum-curvature direction (a
line field: θ1 and θ1 + π are the same line), |h| the anisotropy.  κ1,2 = H ± |h|.
:meth:`PrincipalCurvatures.direction_field` turns h into the power representation of an
n-field (n even) that contains the principal directions: u = |h| (h/|h|)^{n/2}, so that
arg u / n = θ1 (mod 2π/n) and |u| = (κ1 − κ2)/2 weights it by the anisotropy (zero at
umbilics, where the principal directions are undefined).  For n = 2 this is the κ1 line field
(the κ2 field is −u); for n = 4 it is the cross field of both principal directions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import laplacian as lap
from .errors import InputError
from .mesh import Mesh, as_mesh
from ._checks import check_n

__all__ = ["PrincipalCurvatures", "principal_curvatures", "face_shape_operators", "max_vertex_normals"]


@dataclass
class PrincipalCurvatures:
    """Principal curvatures and directions on the faces or vertices of a mesh (module docstring).

    ``k1 ≥ k2`` (N,), ``mean`` = (k1 + k2)/2, ``hopf`` (N,) complex = ((k1 − k2)/2) e^{2iθ1} in
    the local frames (face frames or vertex frames), ``d1`` / ``d2`` (N, 3) unit directions
    of k1 / k2 in 3D (tangent to the face or to the vertex's tangent plane; arbitrary at
    umbilics, where ``hopf`` is zero).
    """

    mesh: Mesh = field(repr=False)
    on: str
    k1: np.ndarray = field(repr=False)
    k2: np.ndarray = field(repr=False)
    mean: np.ndarray = field(repr=False)
    hopf: np.ndarray = field(repr=False)
    d1: np.ndarray = field(repr=False)
    d2: np.ndarray = field(repr=False)

    @property
    def anisotropy(self) -> np.ndarray:
        """κ1 − κ2 ≥ 0 (zero at umbilics)."""
        return self.k1 - self.k2

    def direction_field(self, n: int = 2) -> np.ndarray:
        """Power representation u = |h| (h/|h|)^{n/2} of the n-field (n even) containing the
        principal directions, weighted by the anisotropy |h| = (κ1 − κ2)/2."""
        n = check_n(n)
        if n % 2:
            raise InputError(f"principal directions are line fields: curvature alignment needs an even n "
                             f"(2 line field, 4 cross field), got n = {n}")
        mag = np.abs(self.hopf)
        return mag * np.exp(0.5j * n * np.angle(self.hopf))


def max_vertex_normals(mesh) -> np.ndarray:
    """(nV, 3) unit vertex normals with Max's weights (1999): Σ over the corners at i of
    (u × v) / (|u|² |v|²), u and v the corner's two edge vectors — exact for vertices on a sphere."""
    mesh = as_mesh(mesh)
    P = mesh.V[mesh.F]                                         # (nF, 3, 3)
    u = P[:, [1, 2, 0]] - P
    v = P[:, [2, 0, 1]] - P
    den = ((u * u).sum(-1) * (v * v).sum(-1))[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(den > 0, np.cross(u, v) / den, 0.0)      # a corner with a zero-length edge adds nothing
    vert = mesh.F.ravel()
    c = c.reshape(-1, 3)
    N = np.stack([np.bincount(vert, weights=c[:, d], minlength=mesh.nV) for d in range(3)], axis=1)
    nrm = np.linalg.norm(N, axis=1)
    lost = ~(nrm > 1e-300 * np.maximum(1.0, np.abs(N).max(initial=0.0)))
    if lost.any():                        # every corner degenerate (a mollified, collapsed face): face normals
        fn = np.repeat(mesh.face_normals, 3, axis=0)
        S = np.stack([np.bincount(vert, weights=fn[:, d], minlength=mesh.nV) for d in range(3)], axis=1)
        N[lost] = S[lost]
        nrm = np.linalg.norm(N, axis=1)
        still = ~(nrm > 1e-300)
        N[still], nrm[still] = (0.0, 0.0, 1.0), 1.0
    return N / nrm[:, None]


def face_shape_operators(mesh) -> np.ndarray:
    """(nF, 3) coefficients (a, b, c) of S_f = [[a, b], [b, c]] in the face frames (module docstring)."""
    mesh = as_mesh(mesh)
    e1, e2 = mesh.frames
    N = max_vertex_normals(mesh)
    E = mesh.he_vectors                                        # (nF, 3, 3): p_{k+1} − p_k
    dN = N[mesh.F[:, [1, 2, 0]]] - N[mesh.F]                   # (nF, 3, 3): N_{k+1} − N_k
    x = np.einsum("fkd,fd->fk", E, e1)
    y = np.einsum("fkd,fd->fk", E, e2)
    p = np.einsum("fkd,fd->fk", dN, e1)
    q = np.einsum("fkd,fd->fk", dN, e2)
    # rows [x, y, 0]·(a, b, c) = p and [0, x, y]·(a, b, c) = q, normal equations
    xx, xy, yy = (x * x).sum(1), (x * y).sum(1), (y * y).sum(1)
    A = np.zeros((mesh.nF, 3, 3))
    A[:, 0, 0] = xx
    A[:, 0, 1] = A[:, 1, 0] = xy
    A[:, 1, 1] = xx + yy
    A[:, 1, 2] = A[:, 2, 1] = xy
    A[:, 2, 2] = yy
    rhs = np.stack([(x * p).sum(1), (y * p).sum(1) + (x * q).sum(1), (y * q).sum(1)], axis=1)
    # a face with no two independent edge directions in 3-D (zero area, kept by mollification)
    # determines no shape operator: 0 there (no curvature information, no alignment target)
    scale = np.maximum(xx + yy, 1e-300)
    det = np.linalg.det(A / scale[:, None, None])
    ok = np.abs(det) > 1e-12
    out = np.zeros((mesh.nF, 3))
    if ok.any():
        out[ok] = np.linalg.solve(A[ok], rhs[ok][:, :, None])[:, :, 0]
    return out


def _from_tensor(H, h, frame_x, frame_y):
    k1 = H + np.abs(h)
    k2 = H - np.abs(h)
    th = 0.5 * np.angle(h)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    d1 = c * frame_x + s * frame_y
    d2 = -s * frame_x + c * frame_y
    return k1, k2, d1, d2


def principal_curvatures(V, F=None, on: str = "vertices") -> PrincipalCurvatures:
    """Principal curvatures κ1 ≥ κ2 and directions from the shape-operator estimate of the
    module docstring, per face (``on="faces"``, in the face frames) or per vertex
    (``on="vertices"``, in the frames of :func:`torsion.laplacian.vertex_tangent_basis`).
    Curvatures are in 1/length, positive where the surface bends away from its outward normal."""
    mesh = as_mesh(V, F)
    abc = face_shape_operators(mesh)
    a, b, c = abc.T
    H = 0.5 * (a + c)
    h = 0.5 * (a - c) + 1j * b
    if on == "faces":
        e1, e2 = mesh.frames
        k1, k2, d1, d2 = _from_tensor(H, h, e1, e2)
        return PrincipalCurvatures(mesh, on, k1, k2, H, h, d1, d2)
    if on != "vertices":
        raise InputError(f"on must be 'faces' or 'vertices', got {on!r}")
    X, Y, N = lap.vertex_tangent_basis(mesh)
    e1, _ = mesh.frames
    nf = mesh.face_normals
    vert = mesh.F.ravel()                                      # corner k = 3f + c at vertex F[f, c]
    face = np.repeat(np.arange(mesh.nF), 3)
    Ni, a_, b_ = N[vert], nf[face], e1[face]
    # smallest rotation taking the face normal a_ to N_i, applied to e1 (⟂ a_):
    # R v = v − (v·N)/(1 + a·N) (a + N)
    cosang = np.einsum("kd,kd->k", a_, Ni)
    ok = cosang > -0.999                                       # a face folded over its vertex normal: skip
    den = np.where(ok, 1.0 + cosang, 1.0)
    e1r = b_ - (np.einsum("kd,kd->k", b_, Ni) / den)[:, None] * (a_ + Ni)
    phi = np.arctan2(np.einsum("kd,kd->k", e1r, Y[vert]), np.einsum("kd,kd->k", e1r, X[vert]))
    w = np.where(ok, np.repeat(mesh.face_areas / 3.0, 3), 0.0)
    hv = h[face] * np.exp(2j * phi) * w
    W = np.bincount(vert, weights=w, minlength=mesh.nV)
    W = np.where(W > 0, W, 1.0)
    Hv = np.bincount(vert, weights=H[face] * w, minlength=mesh.nV) / W
    hv = (np.bincount(vert, weights=hv.real, minlength=mesh.nV)
          + 1j * np.bincount(vert, weights=hv.imag, minlength=mesh.nV)) / W
    k1, k2, d1, d2 = _from_tensor(Hv, hv, X, Y)
    return PrincipalCurvatures(mesh, on, k1, k2, Hv, hv, d1, d2)
