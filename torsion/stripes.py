"""Stripe patterns of Knöppel et al. 2015 ("Stripe Patterns on Surfaces"), to display a
direction field as stripes (paper Fig. 4).

Input: a vector field (n = 1) or line field (n = 2) X and a frequency ν (stripes per unit length).
Output: a stripe phase α per face corner whose gradient is 2πν X (``direction="across"``,
Knöppel's convention: the stripes cross X) or 2πν JX (``"along"``, the default here: the stripe
lines follow X like streamlines), so that ``cos α`` draws the stripes.

Algorithm (vertex-based, in the rescaled-angle vertex tangent spaces of
:mod:`torsion.laplacian`)
--------------------------------------------------------------------------------------------
1. X is brought to the vertices (a face field is averaged in the power representation, area
   weighted, transported into each vertex tangent space across the corner) and normalised.
2. Per edge e = (i, j): the sheet sign s_e = sign⟨e^{iρ_e} X_i, X_j⟩ (n = 2: do the two line
   representatives agree after transport? always +1 for n = 1) and the 1-form of Knöppel's Eq. 7

       ω_e = (ℓ_e / 2) · 2π (ν_i cos(φ_i − θ_ij) + ν_j cos(φ_j − θ_ji − π)),
       φ_i = arg X_i,  φ_j = arg(s_e X_j),

   the expected phase increase from i to j (θ_ij, θ_ji the edge angles at i and at j).
3. ψ (one complex number per vertex) is the smallest eigenvector of the stripe energy

       Σ_e w_e |ψ_j − e^{iω_e} ψ_i|²        (s_e = +1)
       Σ_e w_e |ψ̄_j − e^{iω_e} ψ_i|²        (s_e = −1: the orientation of X flips),

   w_e = the cotan weights of the adjacent faces that are not singular for X (index ≠ 0,
   computed from the power-n field), with the lumped vertex areas as mass matrix (Knöppel's
   Eq. 9).  It is a real symmetric 2V×2V problem (conjugation is not complex-linear) where some
   s_e = −1; without sheet flips (n = 1) it is the complex Hermitian V×V problem (half the
   factor).  Solved by one sparse Cholesky factorisation (:mod:`torsion.solvers`) and the
   shift-invert Lanczos iteration of :func:`torsion.optimal.smallest_eigenpairs`, started from ψ
   transported along a spanning tree by the energy's own edge maps (no random numbers).  With
   cotan weights the energy is indefinite on strongly obtuse meshes (camelhead, random convex
   hulls: "Matrix is not positive definite" in 0.1); the shift then goes below the spectrum
   (:func:`torsion.solvers.shifted_factor`), and the pattern is still the smallest eigenvector
   of the energy.
4. Per face (a, b, c) the line field is put on a's sheet (σ_b, σ_c = sheet signs of edges ab,
   ca; ψ on the other sheet is conjugated, ω changes sign) and the corner phases are
   α_a = arg ψ_a, α_b = α_a + ω'_ab − wrap(α_a + ω'_ab − arg ψ'_b), α_c likewise from b; going on
   around to a gives the winding 2π k of ψ in the face: k ≠ 0 marks a zero of ψ (a stripe
   fork).  Faces where the field itself is singular (branch points) are flagged as well.

Within a face the corner phases are continuous; at a vertex shared by two faces they agree
up to 2π (and up to sign where the faces lie on opposite sheets, which cos α does not see).
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field as dc_field

import numpy as np
import scipy.sparse as sp

from . import dec
from . import laplacian as lap
from ._checks import check_n
from .connection import wrap_angle
from .errors import InputError, SolverError, TorsionWarning
from .mesh import Mesh, as_mesh

__all__ = ["StripePattern", "stripe_pattern", "vertex_field_from_faces", "face_field_index"]


def vertex_field_from_faces(mesh: Mesh, z_face, n: int = 1) -> np.ndarray:
    """Unit vertex field (complex, vertex frames) from a face field (complex, face frames).

    The power representation z^n of each face is transported into the tangent space of each
    of its vertices across the corner (angle of the halfedge in the vertex minus its angle in
    the face) and averaged with the face areas; the result is normalised (its n-th root taken).
    """
    mesh = as_mesh(mesh)
    n = check_n(n)
    z = np.asarray(z_face, dtype=complex)
    uf = np.exp(1j * n * np.angle(z))
    rot = lap.vertex_corner_angles(mesh) - mesh.he_angles           # face frame -> vertex frame
    contrib = (mesh.face_areas[:, None] * uf[:, None]) * np.exp(1j * n * rot)
    uv = np.bincount(mesh.F.ravel(), contrib.real.ravel(), minlength=mesh.nV) \
        + 1j * np.bincount(mesh.F.ravel(), contrib.imag.ravel(), minlength=mesh.nV)
    return np.exp(1j * np.angle(uv) / n)


def face_field_index(mesh: Mesh, z_vertex, n: int = 1) -> np.ndarray:
    """Index of a vertex n-field in each face (multiples of 1/n; positive = counter-clockwise).

    With u = z^n and the vertex transport ρ: (Σ_{halfedges p→q} wrap(arg u_q − arg u_p − nρ_pq)
    + n Ω_f) / 2π n, where Ω_f = Σ (scaled corner angles) − π is the face's holonomy.
    """
    mesh = as_mesh(mesh)
    u_arg = n * np.angle(np.asarray(z_vertex, dtype=complex))
    rho = lap.vertex_transport(mesh)
    he_e = mesh.he_edge
    sgn = mesh.he_sign
    tail, head = mesh.he_tail, mesh.he_head
    d = wrap_angle(u_arg[head] - u_arg[tail] - n * sgn * rho[he_e]).reshape(-1, 3).sum(1)
    scale = np.where(mesh.is_boundary_vertex, np.pi, 2 * np.pi) / mesh.angle_sums
    omega_f = (mesh.corner_angles * scale[mesh.F]).sum(1) - np.pi
    return np.round((d + n * omega_f) / (2 * np.pi)) / n


@dataclass
class StripePattern:
    """Result of :func:`stripe_pattern` (unpacks as ``phase, singular = pattern``).

    ``phase`` (nF, 3): stripe phase α per corner (corner k of face f = vertex F[f, k]);
    ``singular`` (nF,): faces where the pattern is not a smooth stripe (field branch point or
    zero of ψ); ``psi`` (nV,) complex; ``field_index`` and ``zero_index`` per face;
    ``frequency`` (nV,); ``X`` the unit vertex field (vertex frames) the stripes were built from.
    """

    mesh: Mesh
    phase: np.ndarray
    singular: np.ndarray
    psi: np.ndarray
    field_index: np.ndarray
    zero_index: np.ndarray
    frequency: np.ndarray
    n: int
    direction: str
    X: np.ndarray
    eigenvalue: float
    info: dict = dc_field(repr=False)

    def __iter__(self):
        yield self.phase
        yield self.singular

    @property
    def values(self) -> np.ndarray:
        """cos α per corner, shape (3 nF,) in polyscope's corner order (row 3f + k)."""
        return np.cos(self.phase).ravel()

    @property
    def uv(self) -> np.ndarray:
        """(3 nF, 2) corner texture coordinates (α / 2π, 1/4): a checker texture of size 1/2 draws
        one dark and one light stripe per period."""
        return np.stack([self.phase.ravel() / (2 * np.pi), np.full(self.phase.size, 0.25)], axis=1)


def _as_vertex_field(mesh: Mesh, field, n: int, on):
    """Unit complex vertex field (vertex frames) from the accepted inputs."""
    from .optimal import OptimalField

    if isinstance(field, OptimalField):
        if field.mesh is not mesh and (field.mesh.nV != mesh.nV or field.mesh.nF != mesh.nF):
            raise InputError("the optimal field lives on another mesh")
        z, on_f = field.z, field.on
        if field.n != n:
            n = field.n
    else:
        A = np.asarray(field)
        if A.ndim == 2 and A.shape[1] == 3:
            cands = [o for o, N in (("faces", mesh.nF), ("vertices", mesh.nV)) if N == len(A)]
        elif A.ndim == 1:
            cands = [o for o, N in (("faces", mesh.nF), ("vertices", mesh.nV)) if N == len(A)]
        else:
            raise InputError(f"field must be (nF, 3) or (nV, 3) vectors or a complex (nF,)/(nV,) array, "
                             f"got shape {A.shape}")
        if on is not None:
            if on not in ("faces", "vertices"):
                raise InputError(f"on must be 'faces' or 'vertices', got {on!r}")
            if on not in cands:
                raise InputError(f"field has {len(A)} rows but the mesh has {mesh.nF} faces and {mesh.nV} vertices")
            on_f = on
        elif len(cands) == 1:
            on_f = cands[0]
        elif not cands:
            raise InputError(f"field has {len(A)} rows but the mesh has {mesh.nF} faces and {mesh.nV} vertices")
        else:
            raise InputError("field length matches both faces and vertices: pass on='faces' or on='vertices'")
        if A.ndim == 2:
            A = np.asarray(A, dtype=float)
            if not np.all(np.isfinite(A)):
                raise InputError("field has NaN or infinite values")
            z = lap.face_vectors_from_3d(mesh, A) if on_f == "faces" else lap.vertex_vectors_from_3d(mesh, A)
        else:
            z = np.asarray(A, dtype=complex)
    if not np.all(np.isfinite(z)):
        raise InputError("field has NaN or infinite values")
    if on_f == "faces":
        zv = vertex_field_from_faces(mesh, z, n)
    else:
        zv = np.exp(1j * np.angle(z))
    return zv, n


def stripe_pattern(V, F=None, field=None, frequency=None, n: int = 2, direction: str = "along",
                   on: str | None = None, tol: float = 1e-8) -> StripePattern:
    """Knöppel et al. 2015 stripes for a direction field (module docstring).

    Parameters
    ----------
    V, F : arrays or a :class:`~torsion.mesh.Mesh` (then ``F=None``).
    field : (nF, 3) or (nV, 3) tangent vectors, a complex (nF,)/(nV,) array of representatives
        in the face / vertex frames, or an :class:`~torsion.optimal.OptimalField` (its n is used).
    frequency : stripes per unit length, a number or one per vertex; default
        ``1 / (6 · mean edge length)`` (six edges per period).
    n : 1 (vector field) or 2 (line field: X and −X are the same).
    direction : ``"along"`` — the stripe lines follow the field; ``"across"`` — the phase
        gradient follows it (Knöppel's convention).
    on : ``"faces"``/``"vertices"`` when the field's length is ambiguous.

    Returns
    -------
    :class:`StripePattern` (``phase, singular = stripe_pattern(...)`` also works).
    """
    from .optimal import smallest_eigenpairs, tree_parallel_field

    mesh = as_mesh(V, F)
    if field is None:
        raise InputError("stripe_pattern needs a direction field")
    if direction not in ("along", "across"):
        raise InputError(f"direction must be 'along' or 'across', got {direction!r}")
    n = check_n(n)
    X, n = _as_vertex_field(mesh, field, n, on)
    if n not in (1, 2):
        raise InputError(f"stripe patterns need a vector field (n=1) or a line field (n=2), got n={n} "
                         "(for a cross field use two line fields, X and its 90° rotation)")
    if frequency is None:
        frequency = 1.0 / (6.0 * mesh.mean_edge_length)
    nu = np.broadcast_to(np.asarray(frequency, dtype=float), (mesh.nV,)).copy() \
        if np.ndim(frequency) == 0 else np.asarray(frequency, dtype=float)
    if nu.shape != (mesh.nV,) or not np.all(np.isfinite(nu)) or np.any(nu < 0):
        raise InputError(f"frequency must be a non-negative number or one per vertex ({mesh.nV},)")
    findex = face_field_index(mesh, X, n)                      # singularities of the field itself
    Xs = X * 1j if direction == "along" else X                 # the phase gradient direction
    i, j = mesh.E.T
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    rho = th_ji + np.pi - th_ij
    if n == 2:
        s = np.where((np.conj(Xs[j]) * np.exp(1j * rho) * Xs[i]).real >= 0, 1.0, -1.0)
    else:
        s = np.ones(mesh.nE)
    phi_i = np.angle(Xs[i])
    phi_j = np.angle(s * Xs[j])
    ell = mesh.edge_lengths
    omega = 0.5 * ell * 2 * np.pi * (nu[i] * np.cos(phi_i - th_ij) + nu[j] * np.cos(phi_j - th_ji - np.pi))
    # cotan weights of the non-singular faces only
    th = mesh.corner_angles
    cot_opp = (1.0 / np.tan(th[:, [2, 0, 1]])).ravel()       # opposite halfedge c is corner c+2
    ok_face = np.repeat(findex == 0, 3)
    w = np.bincount(mesh.he_edge, weights=0.5 * cot_opp * ok_face, minlength=mesh.nE)
    # real 2V×2V energy: |S ψ_j − R ψ_i|², R = rotation by ω, S = I or conjugation
    Mv = dec.dual_quantities(mesh, "barycentric").A_vertex
    # start: ψ transported along a spanning tree by the energy's own edge maps, ψ_j = e^{iω} ψ_i
    # (s = −1: ψ_j = conj(e^{iω} ψ_i)) — derived from the mesh, no random numbers, and not
    # nearly orthogonal to the stripes as a constant is where they wind (a round torus)
    psi0 = tree_parallel_field(mesh.nV, j, i, np.exp(1j * s * omega), conj=s < 0)
    if np.all(s > 0):
        # no sheet flips (n = 1, or a line field that is a vector field): the energy is
        # complex-linear, Σ w |ψ_j − e^{iω} ψ_i|² = ψᴴ H ψ with H complex Hermitian V × V — half the
        # factor of the real 2V form, and no ψ ↦ iψ pair of equal eigenvalues
        H = lap.assemble_energy(mesh.nV, j, i, w, np.exp(1j * omega))
        with _naming_an_empty_energy(mesh, findex, w, i):
            psi, lam, info = smallest_eigenpairs(H, sp.diags(Mv), mesh.vertex_components, solver="direct", tol=tol,
                                                 maxiter=200, candidate=np.ones(mesh.nV, complex), start=psi0,
                                                 what="stripe energy (complex V × V; rows are vertices)")
    else:
        c, sn = np.cos(omega), np.sin(omega)
        # K = Sᵀ R: S = I -> [[c, -s],[s, c]];  S = diag(1, -1) -> [[c, -s],[-s, -c]]
        K = np.empty((mesh.nE, 2, 2))
        K[:, 0, 0] = c
        K[:, 0, 1] = -sn
        K[:, 1, 0] = s * sn
        K[:, 1, 1] = s * c
        rows, cols, vals = [], [], []
        for p in range(2):
            # diagonal blocks
            rows += [2 * i + p, 2 * j + p]
            cols += [2 * i + p, 2 * j + p]
            vals += [w, w]
            for q in range(2):
                rows += [2 * j + p, 2 * i + q]          # block (j, i) = −w K, block (i, j) = −w Kᵀ
                cols += [2 * i + q, 2 * j + p]
                vals += [-w * K[:, p, q], -w * K[:, p, q]]
        A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(2 * mesh.nV, 2 * mesh.nV))
        M = sp.diags(np.repeat(Mv, 2))
        labels = np.repeat(mesh.vertex_components, 2)
        x0 = np.empty(2 * mesh.nV)
        x0[0::2], x0[1::2] = psi0.real, psi0.imag
        with _naming_an_empty_energy(mesh, findex, w, i):
            x, lam, info = smallest_eigenpairs(A, M, labels, solver="direct", tol=tol, maxiter=200,
                                               candidate=np.ones(2 * mesh.nV), start=x0,
                                               what="stripe energy (real 2V × 2V; rows are vertex coordinates)")
        x = np.real(x) if np.iscomplexobj(x) else x
        psi = x[0::2] + 1j * x[1::2]
    phase, zero = _corner_phases(mesh, psi, omega, s)
    singular = (findex != 0) | (zero != 0)
    return StripePattern(mesh, phase, singular, psi, findex, zero, nu, n, direction, X,
                         float(np.max(lam)), info)


def _empty_energy(mesh: Mesh, findex, w, tails) -> str | None:
    """Why some component keeps no edge of the stripe energy (its block is the zero matrix: every
    ψ there is optimal), or None: every face of it a singularity of the field, or the cotan
    weights of its other faces all zero."""
    comp = mesh.vertex_components
    kept = np.bincount(comp[tails], weights=(w != 0).astype(float), minlength=mesh.n_components)
    if not np.any(kept == 0):
        return None
    c = int(np.flatnonzero(kept == 0)[0])
    on_c = comp[mesh.F[:, 0]] == c
    regular = int(np.count_nonzero(on_c & (findex == 0)))
    return (f"every face of component {c} ({int(on_c.sum())} faces) holds a singularity of the field (a nonzero "
            "index)" if regular == 0 else
            f"the cotan weights of the {regular} non-singular faces of component {c} all vanish")


@contextmanager
def _naming_an_empty_energy(mesh: Mesh, findex, w, tails):
    """Where the eigen-solve of the stripe energy fails and some component keeps no edge of it
    (:func:`_empty_energy`), an InputError naming that instead of the solve; where the solve
    succeeds there, a TorsionWarning that ψ on that component is the start phase."""
    why = _empty_energy(mesh, findex, w, tails)
    try:
        yield
    except SolverError as exc:
        if why is None:
            raise
        raise InputError(f"stripe pattern: {why}, so the stripe energy keeps no edge there and its solve "
                         f"fails ({exc}); use a smoother field or a finer mesh") from exc
    if why is not None:
        warnings.warn(f"stripe pattern: {why}, so the stripe energy keeps no edge there: ψ there is the start "
                      "phase, with no stripe to draw (use a smoother field or a finer mesh)", TorsionWarning,
                      stacklevel=4)


def _corner_phases(mesh: Mesh, psi, omega, s):
    """Corner phases α (nF, 3) and the winding of ψ per face (module docstring, step 4)."""
    nF = mesh.nF
    he_e = mesh.he_edge.reshape(nF, 3)
    sg = mesh.he_sign.reshape(nF, 3)
    # ω of halfedge p→q on p's own sheet: ω_e (p is the edge's tail) or −s_e ω_e (p its head)
    w_own = np.where(sg > 0, omega[he_e], -s[he_e] * omega[he_e])
    sig_b = s[he_e[:, 0]]                       # sheet of b relative to a (edge ab)
    sig_c = s[he_e[:, 2]]                       # sheet of c relative to a (edge ca)
    w_ab = w_own[:, 0]
    w_bc = sig_b * w_own[:, 1]
    w_ca = sig_c * w_own[:, 2]
    pa = psi[mesh.F[:, 0]]
    pb = psi[mesh.F[:, 1]]
    pc = psi[mesh.F[:, 2]]
    pb = np.where(sig_b > 0, pb, np.conj(pb))
    pc = np.where(sig_c > 0, pc, np.conj(pc))
    a_a = np.angle(pa)
    a_b = a_a + w_ab - wrap_angle(a_a + w_ab - np.angle(pb))
    a_c = a_b + w_bc - wrap_angle(a_b + w_bc - np.angle(pc))
    a_end = a_c + w_ca - wrap_angle(a_c + w_ca - a_a)
    zero = np.round((a_end - a_a) / (2 * np.pi)).astype(np.int64)
    return np.stack([a_a, a_b, a_c], axis=1), zero
