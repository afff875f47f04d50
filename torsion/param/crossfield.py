"""The cross field a parametrization integrates, and the torsion that says how integrable it is
(PARAM.md; paper Sec. 3.3–3.4; MATH.md §3–4).

A cross field (n = 4) is given here by a connection α for which it is parallel (real lift: the
vertex holonomies are the true cone angles, not wrapped) and one angle per connected
component (the direction at the component's lowest face); every face's direction follows by
transport: θ_L = θ_R + α_e (mod 2π/4) across every interior edge (:mod:`torsion.fields`).

Two sources
-----------
* :func:`trivial_cross_field` — the trivial connection of :mod:`torsion.trivial` with the given
  singularities, torsion potential and harmonic (generator holonomy) edits, on the minimal-
  torsion reference α^LC (Eq. 10) or the hinge map η (Crane et al. 2010).  The global rotation is
  the one that best follows the principal curvature directions (Σ_f A_f |h_f| e^{4i(θ1_f − θ_f)}
  maximal; 0 where the mesh has no anisotropy, e.g. metric-only or flat meshes).
* :func:`integrable_cross_field` — any face cross field (Knöppel's smoothest, an aligned field, a
  Directional raw field).  Its mismatch connection α' = η + wrap_{π/4}(θ_L − θ_R − η) makes it
  parallel; the torsion τ' = α' − α_ref has an exact part d1ᵀf (f on faces) that keeps every
  holonomy and only rotates the field pointwise by f (MATH.md §4, "exact rotation by f"): it is
  the non-integrable curl of the field.  It is removed — the field is rotated back by f — which
  keeps the singularities and the generator holonomies.  f is the least-squares fit
  min Σ_e (τ'_e − (d1ᵀf)_e)² / ⋆1_e over all edges (τ' = 0 on boundary edges, the outside at
  f = 0: :func:`exact_part` says why), one dual Laplacian solve factored once per (mesh, star).

What is left of the torsion τ = α − α_ref (:attr:`CrossField.torsion`) is its co-exact part, which
changes curvature and is integrable by a conformal scale (:mod:`torsion.param.scale`), plus the
harmonic part, which sets the holonomy around the handles (quarter turns for a seamless map) and
is not integrable: the least-squares map absorbs it, and its residual measures it.  A torsion
potential given to the trivial path is *kept* in the field (that is the point of the edit: it
steers the layout at the price of integrability) and is reported as :attr:`CrossField.exact`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .. import dec
from ..connection import hinge_angles, levi_civita_angles
from ..errors import InputError
from ..fields import field_index_values, field_mismatch, parallel_field_angles, wrap_n
from ..hodge import resolve_star
from ..mesh import Mesh
from ..solvers import GroundedLaplacian

__all__ = ["CrossField", "trivial_cross_field", "integrable_cross_field", "exact_part", "reference_angles",
           "curvature_rotation"]

N = 4                      #: cross fields
QUARTER = 0.5 * np.pi


@dataclass
class CrossField:
    """A cross field given by a connection ``alpha`` (nE,) it is parallel for and the angle
    ``root_angle`` (per connected component) at each component's lowest face.

    ``k`` (nV,) the singularity indices in quarter turns; ``reference`` / ``star`` the reference
    connection and Hodge star of ``torsion`` = α − α_ref − ``exact`` (the co-exact + harmonic part,
    what the log-scale and the least-squares residual see); ``exact`` the d1ᵀf part: the user's
    torsion potential (kept in α) on the trivial path, the part removed from the input field on
    the field path (not in α); ``source`` "trivial" or "field"; ``trivial`` the
    :class:`~torsion.trivial.TrivialConnection` when there is one; ``exact_potential`` f."""

    mesh: Mesh
    alpha: np.ndarray
    root_angle: np.ndarray
    k: np.ndarray
    reference: str
    star: str
    torsion: np.ndarray
    exact: np.ndarray
    source: str
    exact_potential: np.ndarray | None = None
    trivial: object = field(default=None, repr=False)

    @property
    def singularities(self) -> dict:
        """{vertex: k} (index k/4) of the non-zero indices."""
        return {int(v): int(self.k[v]) for v in np.flatnonzero(self.k)}

    def angles(self) -> np.ndarray:
        """(nF,) one representative direction per face (angle in the face frame)."""
        m = self.mesh
        th = parallel_field_angles(m, None, self.alpha, seed_face=0, angle=0.0, n=N)
        return th + self.root_angle[m.face_components]


def reference_angles(mesh: Mesh, reference: str) -> np.ndarray:
    """α^LC (Eq. 10, barycentric dual) for ``"levi_civita"``, η for ``"hinge"``."""
    if reference == "levi_civita":
        return levi_civita_angles(mesh, "barycentric")
    if reference == "hinge":
        return hinge_angles(mesh)
    raise InputError(f"unknown reference {reference!r}: choose 'levi_civita' (minimal torsion) or 'hinge'")


def _roots(mesh: Mesh) -> np.ndarray:
    """The lowest face of every connected component (where transport is seeded)."""
    first = np.full(mesh.n_components, mesh.nF, np.int64)
    np.minimum.at(first, mesh.face_components, np.arange(mesh.nF))
    return first


def curvature_rotation(mesh: Mesh, theta: np.ndarray) -> np.ndarray:
    """Per component the rotation φ that best aligns the cross field θ (nF,) with the principal
    curvature directions θ1: φ = arg Σ_f A_f |h_f| e^{4i(θ1_f − θ_f)} / 4 (h the face Hopf
    differential of :mod:`torsion.shape_operator`; 0 where the sum vanishes, the mesh has no
    embedding or its shape-operator fit is singular — collapsed faces)."""
    k = mesh.n_components
    if not mesh.has_positions:
        return np.zeros(k)
    from ..shape_operator import principal_curvatures

    cache = dec.mesh_cache(mesh)
    if "param_curvature_cross" not in cache:
        try:
            u = principal_curvatures(mesh, on="faces").direction_field(4)
        except np.linalg.LinAlgError:   # the shape-operator fit is singular on collapsed faces
            u = np.zeros(mesh.nF, complex)
        cache["param_curvature_cross"] = np.where(np.isfinite(u), u, 0.0)
    u = cache["param_curvature_cross"]                              # |h| e^{4iθ1}
    z = mesh.face_areas * u * np.exp(-4j * theta)
    lab = mesh.face_components
    s = np.bincount(lab, weights=z.real, minlength=k) + 1j * np.bincount(lab, weights=z.imag, minlength=k)
    scale = np.bincount(lab, weights=mesh.face_areas * np.abs(u), minlength=k)
    ok = np.abs(s) > 1e-8 * np.maximum(scale, 1e-300)
    return np.where(ok, np.angle(s) / 4.0, 0.0)


def trivial_cross_field(mesh: Mesh, singularities=None, torsion_potential=None, harmonic=None,
                        reference: str = "levi_civita", align: bool = True) -> CrossField:
    """The parallel cross field of the trivial connection (:func:`torsion.trivial_connection`,
    n = 4) with these singularities ({vertex: k}, k in quarter turns), torsion potential and
    harmonic coefficients (module docstring).  Generator holonomies that are not quarter turns
    (a harmonic edit by a non-multiple of 2π/4) are refused: the field would have a seam.
    ``align``: rotate the field to follow the principal curvature directions (else its direction
    is 0 at every component's lowest face)."""
    from ..trivial import trivial_solver

    reference_angles(mesh, reference)                              # checks the name
    tc = trivial_solver(mesh, n=N, reference=reference).solve(singularities, torsion_potential=torsion_potential,
                                                              harmonic=harmonic)
    T = np.concatenate([tc.generator_targets, tc.ring_targets])
    off = np.abs(T / QUARTER - np.round(T / QUARTER))
    if off.size and off.max() > 1e-6:
        g = int(np.argmax(off))
        raise InputError(f"generator loop {g} has holonomy {T[g]:.6g} rad, not a multiple of 2π/4: a harmonic "
                         "edit must change generator holonomies by quarter turns for a seamless cross field "
                         f"({int((off > 1e-6).sum())} such loops)")
    exact = np.zeros(mesh.nE)
    if torsion_potential is not None:
        exact = dec.d1(mesh).T @ np.asarray(torsion_potential, dtype=float)
        exact[mesh.is_boundary_edge] = 0.0
    tau = tc.alpha - reference_angles(mesh, reference) - exact
    tau[mesh.is_boundary_edge] = 0.0
    rot = np.zeros(mesh.n_components)
    if align:
        rot = curvature_rotation(mesh, parallel_field_angles(mesh, None, tc.alpha, seed_face=0, angle=0.0, n=N))
    return CrossField(mesh, tc.alpha.copy(), rot, tc.k.copy(), reference, tc.star, tau, exact, "trivial",
                      None if torsion_potential is None else np.asarray(torsion_potential, float), tc)


def _exact_solver(mesh: Mesh, star: str) -> GroundedLaplacian:
    """The dual Laplacian d1⋆1⁻¹d1ᵀ over all edges (a boundary edge joins its face to the
    outside, where f = 0), grounded on the closed components (module docstring)."""
    cache = dec.mesh_cache(mesh)
    key = ("param_exact_solver", star)
    if key not in cache:
        inner = ~mesh.is_boundary_edge
        L, R = mesh.edge_faces[inner].T
        winv = 1.0 / dec.star1_diagonal(mesh, star)
        w = winv[inner]
        nF = mesh.nF
        Lb = mesh.edge_faces[~inner, 0]
        d = (np.bincount(L, weights=w, minlength=nF) + np.bincount(R, weights=w, minlength=nF)
             + np.bincount(Lb, weights=winv[~inner], minlength=nF))
        A = sp.csr_matrix((np.concatenate([-w, -w, d]), (np.concatenate([L, R, np.arange(nF)]),
                                                          np.concatenate([R, L, np.arange(nF)]))), shape=(nF, nF))
        closed = mesh.component_boundary_loops == 0
        cache[key] = GroundedLaplacian(A, mesh.face_components, singular=closed,
                                       what=f"dual Laplacian d1⋆1⁻¹d1ᵀ ({star} star; rows are faces)")
    return cache[key]


def exact_part(mesh: Mesh, tau: np.ndarray, star: str) -> np.ndarray:
    """f (nF,) of the exact part d1ᵀf of the dual 1-form ``tau`` (0 on boundary edges): the
    least-squares fit min Σ_e (τ_e − (d1ᵀf)_e)² / ⋆1_e over all edges, the outside of a boundary
    edge at f = 0 — the exact forms ⋆1⁻¹-orthogonal to every co-exact form ⋆1 d0 s, whatever s
    does on the boundary, so that the fit removes the curl and never a conformal part (with f
    free on the boundary faces, ⋆1 d0 s of a harmonic s — a rotation by its conjugate — would
    be removed too).  Zero mean per closed component."""
    inner = ~mesh.is_boundary_edge
    L, R = mesh.edge_faces[inner].T
    r = tau[inner] / dec.star1_diagonal(mesh, star)[inner]
    b = np.bincount(L, weights=r, minlength=mesh.nF) - np.bincount(R, weights=r, minlength=mesh.nF)
    f = _exact_solver(mesh, star).solve(b, check=False)
    w = mesh.face_areas
    lab = mesh.face_components
    mean = np.bincount(lab, weights=w * f) / np.bincount(lab, weights=w)
    closed = (mesh.component_boundary_loops == 0)[lab]
    return f - np.where(closed, mean[lab], 0.0)


def integrable_cross_field(mesh: Mesh, theta, reference: str = "levi_civita") -> CrossField:
    """The integrable part of the face cross field ``theta`` (nF,) angles in the face frames
    (module docstring): its mismatch connection minus the exact part of its torsion, with the
    same singularities (read from the field: :func:`torsion.fields.field_index_values`)."""
    theta = np.asarray(theta, dtype=float)
    alpha_ref = reference_angles(mesh, reference)
    star = resolve_star(mesh, "auto")
    m = field_mismatch(mesh, None, theta, n=N)
    alpha1 = hinge_angles(mesh) + m
    alpha1[mesh.is_boundary_edge] = 0.0
    kv = field_index_values(mesh, None, theta, n=N)
    k = np.where(np.isfinite(kv), np.round(kv), 0).astype(np.int64)
    tau1 = alpha1 - alpha_ref
    tau1[mesh.is_boundary_edge] = 0.0
    f = exact_part(mesh, tau1, star)
    ex = dec.d1(mesh).T @ f
    ex[mesh.is_boundary_edge] = 0.0
    alpha0 = alpha1 - ex
    theta0 = theta - f                                   # the field rotated back by f
    roots = _roots(mesh)
    base = parallel_field_angles(mesh, None, alpha0, seed_face=0, angle=0.0, n=N)
    rot = wrap_n(theta0[roots] - base[roots], N)
    tau = alpha0 - alpha_ref
    tau[mesh.is_boundary_edge] = 0.0
    return CrossField(mesh, alpha0, rot, k, reference, star, tau, ex, "field", f, None)
