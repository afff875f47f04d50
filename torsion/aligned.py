"""Aligned and constrained optimal n-direction fields (Knöppel et al. 2013) for any connection.

The energy solved
-----------------
With (L, M) the connection Laplacian of :func:`torsion.laplacian.connection_laplacian` for the
connection α = α^LC + τ (faces: dual 1-form τ, paper Eq. 11; vertices: primal 1-form β) and
the power representation u = z^n of the n-field,

    E(u) = uᴴ L u + Σ_k ω_k |u_k − g_k|²                                              (1)

      = Σ_e w_e |u_a − e^{inα_e} u_b|²  (smoothness, paper Sec. 4.2)  +  Σ_k ω_k |u_k − g_k|²  (targets)

where g_k is a target (guidance) value of element k and ω_k ≥ 0 its weight.  The minimiser
solves the sparse Hermitian positive-definite system

    (L + Ω) u = Ω g,          Ω = diag(ω),                                          (2)

one factorisation and one solve (no eigenproblem).  Elements whose value is imposed
exactly (``hard=True`` constraints, ``alignment_weight=inf``) are eliminated: with C the
imposed and F the free elements, (L_FF + Ω_F) u_F = Ω_F g_F − L_FC u_C.

Targets
-------
* ``align="curvature"`` — Knöppel et al. 2013's curvature-aligned fields (their Sec. 6 and
  their fieldgen's ``SmoothestCurvatureAlignment``, which solves (A − λM) u = M q̂ with the
  same normalisation of q̂; geometry-central's ``computeCurvatureAlignedVertexDirectionField``
  is a variant with the mass matrix on the right only):
  g = q̂, the n-field of the principal directions weighted by the anisotropy
  (:meth:`torsion.shape_operator.PrincipalCurvatures.direction_field`, |q| = (κ1 − κ2)/2,
  the n/2-th power of the principal line field), scaled on each connected component S_c so
  that its mean square is one, Σ_k M_k |q̂_k|² = |S_c|; ω_k = (w / |S_c|) M_k.  So (1) is

      E(u) = uᴴ L u + (w / |S_c|) ‖u − q̂‖²_M,

  Knöppel's "(A − λB) u = B q" with λ = −w/|S_c| ≤ 0 (the right-hand side's factor μ = w/|S_c|
  scales u, not its directions); ``alignment_weight`` w is dimensionless
  (the smoothness term of a unit field is scale-invariant in 2D).  w → ∞ gives u = q̂, the
  pure principal-direction field, whose zeros (singularities) are the umbilics; smaller w
  trades alignment for smoothness where the anisotropy is weak.  n must be even.
* ``align="boundary"`` — the field tangent to every boundary loop (geometry-central's
  ``computeSmoothestBoundaryAlignedVertexDirectionField``; for n = 4 tangent and normal are
  the same cross): g_k = t_k^n for the unit tangent t_k of the boundary in k's frame, along
  the boundary's orientation (the surface on its left).  Faces: every face with a boundary
  edge, t the direction of that edge (the n-th powers of several boundary edges averaged).
  Vertices: every boundary vertex, where the tangent has rescaled polar angle 0 in the
  vertex frame (:mod:`torsion.laplacian`: the outgoing boundary edge has angle 0, the
  incoming one continues it), so g = 1.  ω_k = w · L_kk: the pull towards the tangent
  relative to the element's own coupling to its neighbours (w = 1: as strong as they are);
  w = ∞ imposes the tangent exactly (Dirichlet, as geometry-central does).
* ``align`` = an (N, 3) array — a user guidance field (Knöppel's "given guidance field"):
  direction ↦ its n-th power in the local frame, length ↦ its weight; normalised and weighted
  like ``"curvature"``.
* ``constraints={k: 3-vector}`` — the direction of the vector projected onto k's tangent
  plane (its length is ignored): g_k = e^{inθ_k}.  Soft: ω_k += ``constraint_weight`` · L_kk
  (added to an alignment target of the same element as a weighted mean).  ``hard=True``:
  u_k = e^{inθ_k} exactly (eliminated from (2)); hard constraints win over ``w = ∞``
  alignment on the same element (soft ones have no effect on elements that ``w = ∞`` imposes).

Torsion and the gauge argument (paper Sec. 3.3)
-----------------------------------------------
For an exact torsion the connection changes by a gauge: faces α + d1ᵀf (f a face potential,
(d1ᵀf)_e = f_L − f_R), vertices ρ + d0 g.  Then Σ_e w |u_a − e^{in(α + f_a − f_b)} u_b|² equals
the torsion-free smoothness of v = e^{−inf} u, and |u_k − g_k| = |v_k − e^{−inf_k} g_k|, so the
twisted problem with targets g is the untwisted one with targets e^{−inf} g:

    u^{α + d1ᵀf}(g) = e^{inf} · u^{α}(e^{−inf} g).

Without targets (the smoothest field) this is the pure rotation e^{inf} of the field; with
constraints the gauge also rotates the constraints: imposing e^{inf} c under the twisted
connection returns e^{inf} × the field for c under the untwisted one, exactly (to the solver's
round-off), and imposing the same c does not.  A curvature or boundary target is geometric and
does not turn with the gauge: there, torsion genuinely changes the aligned field.

Every connected component needs a target (an alignment target that is not zero, or a
constraint), otherwise its field is undefined (zero) and :class:`~torsion.errors.InputError`
names the component.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import laplacian as lap
from .errors import InputError
from .field_result import OptimalField
from .fields import vertex_field_index_values
from .intrinsic.transfer import (IntrinsicForm, default_intrinsic, face_field_from_input, face_field_to_input,
                                 face_points_to_intrinsic, resolve as resolve_intrinsic, resolve_faces)
from .mesh import Mesh, as_mesh
from .shape_operator import principal_curvatures
from .solvers import AMGPreconditioner, Analysis, SolverError, fits_in_memory, pcg
from ._checks import check_n

__all__ = ["AlignedField", "aligned_field", "alignment_target", "boundary_target",
           "constraint_targets", "vertex_field_index_values", "solve_hermitian", "ALIGN", "SOLVERS"]

ALIGN = (None, "curvature", "boundary")
SOLVERS = ("auto", "direct", "cholesky", "amg")
DEFAULT_ALIGNMENT_WEIGHT = {"curvature": 1.0, "boundary": 10.0, "field": 1.0}
DEFAULT_CONSTRAINT_WEIGHT = 10.0


# --------------------------------------------------------------------------------------------
# targets
# --------------------------------------------------------------------------------------------

def _elements(mesh: Mesh, on: str):
    if on == "faces":
        return mesh.nF, mesh.face_components, mesh.face_areas
    if on == "vertices":
        return mesh.nV, mesh.vertex_components, None
    raise InputError(f"on must be 'faces' or 'vertices', got {on!r}")


def _normalise_per_component(q, m, labels, what: str):
    """q scaled on each component so that Σ m |q|² = Σ m; InputError where q vanishes."""
    k = int(labels.max()) + 1
    area = np.bincount(labels, weights=m, minlength=k)
    ms = np.bincount(labels, weights=m * np.abs(q) ** 2, minlength=k)
    zero = ~(ms > 1e-30 * np.maximum(area, 1e-300))
    if zero.any():
        c = int(np.flatnonzero(zero)[0])
        raise InputError(f"the {what} is zero on connected component {c}: nothing to align with there "
                         "(a plane or a sphere has no principal directions)")
    return q / np.sqrt(ms / area)[labels], area


def boundary_target(mesh, n: int = 1, on: str = "faces"):
    """(indices, g): the boundary elements and the n-th power of the unit boundary tangent in
    their frames, along the boundary orientation (module docstring).  Faces whose boundary
    edges' n-th powers cancel (e.g. n = 2 at a right-angled corner face) are left out."""
    mesh = as_mesh(mesh)
    n = check_n(n)
    bnd = mesh.is_boundary_edge
    if not bnd.any():
        raise InputError(f"align='boundary' needs a mesh with boundary; {mesh.name or 'this mesh'} is closed")
    if on == "vertices":
        idx = np.flatnonzero(mesh.is_boundary_vertex)
        return idx, np.ones(len(idx), complex)
    if on != "faces":
        raise InputError(f"on must be 'faces' or 'vertices', got {on!r}")
    h = mesh.edge_halfedges[bnd, 0]                    # the face's own halfedge i → j (face on its left)
    f = h // 3
    ang = mesh.he_angles.ravel()[h]
    s = np.exp(1j * n * ang)
    acc = np.bincount(f, weights=s.real, minlength=mesh.nF) + 1j * np.bincount(f, weights=s.imag, minlength=mesh.nF)
    cnt = np.bincount(f, minlength=mesh.nF)
    idx = np.flatnonzero((cnt > 0) & (np.abs(acc) > 1e-8 * np.maximum(cnt, 1)))
    return idx, acc[idx] / np.abs(acc[idx])


def alignment_target(mesh, n: int, on: str = "faces", align="curvature"):
    """Per-element power-representation target q (unnormalised) of ``align="curvature"``, of a
    user guidance field given as (N, 3) vectors (module docstring), or of an (N,) complex array
    (the target itself, in the element frames)."""
    mesh = as_mesh(mesh)
    n = check_n(n)
    N, _, _ = _elements(mesh, on)
    if isinstance(align, str):
        if align != "curvature":
            raise InputError(f"unknown alignment {align!r}: use None, 'curvature', 'boundary' or an (N, 3) guidance field")
        return principal_curvatures(mesh, on=on).direction_field(n)
    if np.iscomplexobj(align):                   # a target already in the power representation
        q = np.asarray(align)
        if q.shape != (N,) or not np.all(np.isfinite(q)):
            raise InputError(f"a complex guidance field must be one finite power-representation value per "
                             f"{on[:-1]}: shape ({N},), got {q.shape}")
        return q
    W = np.asarray(align, dtype=float)
    if W is None or W.shape != (N, 3):
        raise InputError(f"a guidance field must be one 3D vector per {on[:-1]}: shape ({N}, 3), got "
                         f"{np.shape(align)}")
    bad = ~np.isfinite(W).all(1)
    if bad.any():
        raise InputError(f"guidance field has NaN or infinite values (first at {on[:-1]} {int(np.flatnonzero(bad)[0])})")
    z = lap.face_vectors_from_3d(mesh, W) if on == "faces" else lap.vertex_vectors_from_3d(mesh, W)
    return np.abs(z) * np.exp(1j * n * np.angle(z))


def constraint_targets(mesh, constraints, n: int, on: str = "faces"):
    """(indices, g) of ``constraints`` ({element: 3-vector} or a pair (indices, (k, 3) vectors)):
    g = e^{inθ} for the direction θ of the vector projected into the element's frame; a pair
    (indices, (k,) complex) gives the power-representation targets g in the frames directly."""
    mesh = as_mesh(mesh)
    n = check_n(n)
    N, _, _ = _elements(mesh, on)
    what = on[:-1]
    if isinstance(constraints, dict):
        keys, vecs = list(constraints.keys()), list(constraints.values())
    else:
        try:
            keys, vecs = constraints
        except (TypeError, ValueError):
            raise InputError("constraints must be a dict {element: 3-vector} or a pair (indices, vectors)") from None
    try:
        idx = np.array([operator.index(k) for k in np.asarray(keys, dtype=object).ravel()], dtype=np.int64)
    except TypeError:
        raise InputError(f"constraint keys must be {what} indices (integers), got {keys!r}"[:200]) from None
    if len(idx) == 0:
        raise InputError("constraints is empty")
    if np.iscomplexobj(vecs):                    # power-representation targets in the element frames
        g = np.asarray(vecs).ravel()
        if len(g) != len(idx) or not np.all(np.isfinite(g)) or np.any(np.abs(g) == 0):
            raise InputError("complex constraint targets must be one finite non-zero value per constrained element")
        if ((idx < 0) | (idx >= N)).any() or len(np.unique(idx)) < len(idx):
            raise InputError(f"constraint {what}s must be distinct and in range 0..{N - 1}")
        return idx, g / np.abs(g)
    try:
        W = np.asarray(vecs, dtype=float).reshape(len(idx), -1)
    except (TypeError, ValueError):
        raise InputError("each constraint must be a 3D vector") from None
    if W.shape[1] != 3:
        raise InputError(f"each constraint must be a 3D vector, got {W.shape[1]} numbers")
    out = (idx < 0) | (idx >= N)
    if out.any():
        raise InputError(f"constraint {what} {int(idx[out][0])} is out of range: the mesh has {N} {on} (0..{N - 1})")
    u, cnt = np.unique(idx, return_counts=True)
    if (cnt > 1).any():
        raise InputError(f"{what} {int(u[cnt > 1][0])} is constrained twice")
    if not np.isfinite(W).all():
        raise InputError(f"constraint at {what} {int(idx[~np.isfinite(W).all(1)][0])} has NaN or infinite values")
    if on == "faces":
        e1, e2 = mesh.frames
        X, Y = e1[idx], e2[idx]
    else:
        X, Y, _ = lap.vertex_tangent_basis(mesh)
        X, Y = X[idx], Y[idx]
    z = (W * X).sum(1) + 1j * (W * Y).sum(1)
    tiny = np.abs(z) <= 1e-12 * np.maximum(np.linalg.norm(W, axis=1), 1e-300)
    if tiny.any():
        raise InputError(f"constraint at {what} {int(idx[tiny][0])} is zero or normal to the surface: it has no "
                         "tangent direction")
    return idx, np.exp(1j * n * np.angle(z))


# --------------------------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------------------------

@dataclass
class AlignedField(OptimalField):
    """Result of :func:`aligned_field` — an :class:`~torsion.field_result.OptimalField` (what
    :func:`torsion.optimal_field` returns without targets), with the targets it followed.

    ``u``: power representation (one complex number per face or vertex); ``energy`` per component
    = uᴴ L u (smoothness), ``eigenvalue`` = the Rayleigh quotient uᴴ L u / uᴴ M u per component,
    ``target_energy`` = Σ ω |u − g|² (alignment + soft constraints); ``target``, ``weight``: g
    and ω of Eq. (1); ``fixed``: elements imposed exactly; ``info``: solver, iterations,
    relative residual, converged, and the alignment parameters.
    """

    target_energy: np.ndarray = field(default=None)
    target: np.ndarray = field(default=None, repr=False)
    weight: np.ndarray = field(default=None, repr=False)
    fixed: np.ndarray = field(default=None, repr=False)


# --------------------------------------------------------------------------------------------
# the aligned / constrained field
# --------------------------------------------------------------------------------------------

def _weight(w, default: float, what: str) -> float:
    if w is None:
        return default
    try:
        w = float(w)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a positive number (or inf), got {w!r}") from None
    if not (w > 0):
        raise InputError(f"{what} must be a positive number (or inf), got {w!r}")
    return w


def aligned_field(V, F=None, n: int = 1, torsion=None, align=None, alignment_weight=None,
                  constraints=None, constraint_weight=None, hard: bool = False, on: str = "faces",
                  alpha=None, dual: str = "barycentric", star: str = "auto", solver: str = "auto",
                  tol: float | None = None, maxiter: int | None = None, seed: int = 0,
                  intrinsic=None) -> AlignedField:
    """Minimiser of Eq. (1) of the module docstring: the smoothest n-field for the connection
    α^LC + torsion that follows an alignment target and/or user constraints.

    Parameters
    ----------
    V, F : arrays or a :class:`~torsion.mesh.Mesh` (then ``F=None``).
    n : symmetry order (``align="curvature"`` needs an even n).
    torsion : faces: a dual 1-form τ (α = α^LC + τ, Eq. 11); vertices: a primal 1-form β.
    align : None, ``"curvature"``, ``"boundary"`` or an (N, 3) guidance field.
    alignment_weight : w > 0 or ``inf`` (default 1 for curvature / guidance fields, 10 for the
        boundary; module docstring for the meaning); ``inf`` imposes the target exactly.
    constraints : {element: 3-vector} (face indices for ``on="faces"``, vertex indices for
        ``on="vertices"``), or a pair (indices, (k, 3) vectors).
    constraint_weight : weight of soft constraints relative to L_kk (default 10).
    hard : impose the constraints exactly (constrained elements keep their direction).
    on, alpha, dual, star : as in :func:`torsion.laplacian.connection_laplacian`.
    solver : how the sparse Hermitian system (2) is solved (:func:`solve_hermitian`):
        ``"auto"`` (the direct factorisation whenever its factor fits the memory budget of
        :mod:`torsion.solvers.policy`, else ``"amg"``), ``"direct"`` (= ``"cholesky"``: one
        complex Hermitian Cholesky of the solver layer, LDLᴴ if the cotan weights make it
        indefinite) or ``"amg"`` (conjugate gradients preconditioned by complex smoothed-aggregation
        multigrid).
    tol : bound on the relative residual ‖b − A u‖∞ / ‖b‖∞ of (2): the multigrid iteration stops
        there (default 1e-8); a direct solve is checked against it (default: the solver layer's
        own backward-error check) and raises :class:`~torsion.errors.SolverError` above it.
    maxiter : iteration cap of ``"amg"`` (default 1000; the direct solve takes none).
    seed : accepted so that :func:`torsion.optimal_field` passes its keywords on unchanged; a
        linear solve has no random start, so the result does not depend on it.
    intrinsic : solve on the intrinsic Delaunay triangulation (True, or an
        :class:`~torsion.IntrinsicTriangulation` of the mesh): on vertices (the default there,
        as for :func:`torsion.connection_laplacian`) the operator is assembled on it in the
        input's tangent bases, so targets and results are the input's as they are; on faces
        (the default too, unless ``torsion`` / ``alpha`` are given on the input's edges) targets
        and constraints are moved to its faces and the field back to the input's
        (:func:`intrinsic_face_field`).
    """
    if solver not in SOLVERS:
        raise InputError(f"unknown solver {solver!r}: choose one of {', '.join(SOLVERS)}")
    if tol is not None and not (isinstance(tol, (int, float, np.floating)) and np.isfinite(tol) and tol > 0):
        raise InputError(f"tol must be a positive number, got {tol!r}")
    if maxiter is not None and (isinstance(maxiter, bool) or not isinstance(maxiter, (int, np.integer)) or maxiter < 1):
        raise InputError(f"maxiter must be a positive integer, got {maxiter!r}")
    mesh = as_mesh(V, F)
    n = check_n(n)
    N, labels, _ = _elements(mesh, on)
    T = (resolve_faces(mesh, intrinsic, alpha, torsion) if on == "faces" else
         resolve_intrinsic(mesh, default_intrinsic(on, alpha, torsion) if intrinsic is None else intrinsic))
    if T is not None and on == "faces":
        return intrinsic_face_field(mesh, T, n, aligned_field, torsion=torsion, alpha=alpha, align=align,
                                    constraints=constraints, alignment_weight=alignment_weight,
                                    constraint_weight=constraint_weight, hard=hard, dual=dual, star=star,
                                    solver=solver, tol=tol, maxiter=maxiter, seed=seed)
    L, M = lap.connection_laplacian(mesh, alpha=alpha, n=n, on=on, torsion=torsion, dual=dual, star=star,
                                    intrinsic=(False if T is None else T) if on == "vertices" else None)
    L = sp.csr_matrix(L)
    m = M.diagonal()
    d = L.diagonal().real
    omega = np.zeros(N)
    b = np.zeros(N, complex)                      # Σ ω g
    fixed = np.zeros(N, bool)
    uc = np.zeros(N, complex)                     # imposed values
    info = {"align": align if isinstance(align, str) or align is None else "field", "hard": bool(hard),
            "torsion": None if (torsion is None or on == "faces") else np.asarray(torsion, float)}
    if hard and constraints is None:
        raise InputError("hard=True needs constraints")
    if align is not None:
        kind = align if isinstance(align, str) else "field"
        if isinstance(align, str) and align not in ("curvature", "boundary"):
            raise InputError(f"unknown alignment {align!r}: use None, 'curvature', 'boundary' or an (N, 3) guidance field")
        w = _weight(alignment_weight, DEFAULT_ALIGNMENT_WEIGHT[kind], "alignment_weight")
        info["alignment_weight"] = w
        if kind == "boundary":
            idx, g = boundary_target(mesh, n, on)
            if np.isinf(w):
                fixed[idx], uc[idx] = True, g
            else:
                omega[idx] += w * d[idx]
                b[idx] += w * d[idx] * g
        else:
            q = alignment_target(mesh, n, on, align)
            qh, area = _normalise_per_component(q, m, labels, "curvature anisotropy" if kind == "curvature"
                                                else "guidance field")
            if np.isinf(w):
                fixed[:], uc[:] = True, qh
            else:
                mu = (w / area)[labels] * m
                omega += mu
                b += mu * qh
    elif alignment_weight is not None:
        raise InputError("alignment_weight given without align")
    if constraints is not None:
        idx, g = constraint_targets(mesh, constraints, n, on)
        info["constraints"] = idx
        if hard:
            fixed[idx], uc[idx] = True, g
            omega[idx], b[idx] = 0.0, 0.0
        else:
            cw = _weight(constraint_weight, DEFAULT_CONSTRAINT_WEIGHT, "constraint_weight")
            info["constraint_weight"] = cw
            omega[idx] += cw * d[idx]
            b[idx] += cw * d[idx] * g
    elif constraint_weight is not None:
        raise InputError("constraint_weight given without constraints")
    if align is None and constraints is None:
        raise InputError("aligned_field needs align or constraints (the smoothest field is torsion.optimal_field)")
    # every component needs something to follow
    k = int(labels.max()) + 1
    has = np.bincount(labels, weights=(omega > 0) | fixed, minlength=k) > 0
    if not has.all():
        c = int(np.flatnonzero(~has)[0])
        raise InputError(f"connected component {c} has no alignment target and no constraint: its field is "
                         "undefined (add a constraint there, or compute it with torsion.optimal_field)")
    free = np.flatnonzero(~fixed)
    u = uc.copy()
    info.update(solver=None, iterations=0, residual=0.0, converged=True, seed=seed)
    if len(free):
        Lf = L[free][:, free]
        rhs = b[free]
        if fixed.any():
            rhs = rhs - L[free][:, np.flatnonzero(fixed)] @ uc[fixed]
        A = (Lf + sp.diags(omega[free])).tocsr()
        u[free], sinfo = solve_hermitian(A, rhs, solver=solver, tol=tol, maxiter=maxiter,
                                         what=f"aligned-field system L + Ω (rows are free {on})")
        info.update(sinfo)
    Lu = L @ u
    energy = np.bincount(labels, weights=np.real(np.conj(u) * Lu), minlength=k)
    mass = np.bincount(labels, weights=m * np.abs(u) ** 2, minlength=k)
    target = np.where(omega > 0, b / np.where(omega > 0, omega, 1.0), uc)
    target_energy = np.bincount(labels, weights=omega * np.abs(u - target) ** 2, minlength=k)
    info.update(free=len(free), fixed=int(fixed.sum()))
    return AlignedField(mesh, on, n, u, energy / np.maximum(mass, 1e-300), energy, L, M, info,
                        target_energy=target_energy, target=target, weight=omega, fixed=fixed)


# --------------------------------------------------------------------------------------------
# face fields on the intrinsic Delaunay triangulation
# --------------------------------------------------------------------------------------------
def _intrinsic_form(T, x, what: str):
    if x is None or isinstance(x, str):
        return x
    if isinstance(x, IntrinsicForm):
        if x.triangulation is not T:
            raise InputError(f"{what} lives on another intrinsic triangulation than the one solved on")
        return x.form
    raise InputError(f"{what} on the input edges does not carry over to the intrinsic triangulation: pass an "
                     f"IntrinsicForm on its edges (e.g. from torsion.trivial_connection(..., intrinsic=True) or "
                     f"torsion.exact_form(T.mesh, f)), or intrinsic=False")


def intrinsic_face_field(mesh: Mesh, T, n: int, solve, torsion=None, alpha=None, align=None,
                         constraints=None, **options) -> OptimalField:
    """The face field of ``solve`` (:func:`torsion.optimal_field` or :func:`aligned_field`,
    called on ``T.mesh`` with ``intrinsic=False``) with the input's targets moved to T and the
    result moved back (``optimal_field(..., on="faces", intrinsic=True)``).

    The energy of Knöppel et al. 2013 is assembled on the intrinsic triangulation T, whose cotan
    star is positive (Delaunay); the input's targets are moved onto T's faces and the solution back
    (:mod:`torsion.intrinsic.transfer`):

    * ``align="curvature"`` and (N, 3) guidance fields: the target q is computed on the input faces
      (it needs the embedding) and sampled at T's face barycentres, turned into T's frames;
    * ``align="boundary"``: computed on T itself (boundary edges are never flipped);
    * constraints {input face: vector}: imposed at the T face containing that face's barycentre,
      turned into its frame — two constrained input faces in one T face are refused;
    * ``torsion`` / ``alpha``: dual 1-forms on the *intrinsic* edges
      (:class:`~torsion.intrinsic.IntrinsicForm`); a dual 1-form on the input edges does not carry
      over (it is a rotation across the input's dual edges) and is refused.

    The result is an :class:`~torsion.field_result.OptimalField` on the input mesh (``u`` at each
    input face's barycentre, input frames; ``vectors``; ``singularities()`` read on the input),
    whose ``eigenvalue`` / ``energy`` / ``L`` / ``M`` are those of the solve on T;
    ``info["intrinsic"]`` is T and ``info["intrinsic_result"]`` the field on T's faces.  A hard
    constraint holds exactly at its input face (the rotation there is applied both ways).
    """
    tau = _intrinsic_form(T, torsion, "torsion")
    a = _intrinsic_form(T, alpha, "alpha")
    if align is not None and not (isinstance(align, str) and align == "boundary"):
        align = face_field_from_input(T, alignment_target(mesh, n, "faces", align), n)
    if constraints is not None:
        idx, g = constraint_targets(mesh, constraints, n, "faces")
        g_face, rot = face_points_to_intrinsic(T, idx)
        u, first, cnt = np.unique(g_face, return_index=True, return_counts=True)
        if (cnt > 1).any():
            k = int(np.flatnonzero(cnt > 1)[0])
            both = idx[g_face == u[k]][:2]
            raise InputError(f"constrained faces {int(both[0])} and {int(both[1])} fall in one face of the intrinsic "
                             "Delaunay triangulation that face fields are solved on (the default): constrain fewer "
                             "faces there, or pass intrinsic=False")
        constraints = (g_face, g * np.exp(1j * n * rot))
    res = solve(T.mesh, None, n=n, torsion=tau, on="faces", alpha=a, align=align, constraints=constraints,
                intrinsic=False, **options)
    u = face_field_to_input(T, res.u, n)
    info = dict(res.info, intrinsic=T, intrinsic_result=res)
    if isinstance(res, AlignedField):
        at, _ = face_points_to_intrinsic(T, np.arange(mesh.nF))          # the T face of each input face
        return AlignedField(mesh, "faces", n, u, res.eigenvalue, res.energy, res.L, res.M, info,
                            target_energy=res.target_energy, target=face_field_to_input(T, res.target, n),
                            weight=res.weight[at], fixed=res.fixed[at])
    return OptimalField(mesh, "faces", n, u, res.eigenvalue, res.energy, res.L, res.M, info)


# --------------------------------------------------------------------------------------------
# the linear solve
# --------------------------------------------------------------------------------------------

def solve_hermitian(A, b, solver: str = "auto", tol: float | None = None, maxiter: int | None = None,
                    what: str = "Hermitian system"):
    """(x, info) with A x = b for a sparse complex Hermitian A that is positive definite (or,
    with cotan weights on obtuse meshes, indefinite but nonsingular), through the solver layer.

    ``solver``: ``"direct"`` / ``"cholesky"`` — one factorisation (:class:`~torsion.solvers.Analysis`:
    LLᴴ, LDLᴴ when LLᴴ fails; residual checked); ``"amg"`` — conjugate gradients preconditioned
    by one complex smoothed-aggregation V-cycle (:class:`~torsion.solvers.AMGPreconditioner`),
    stopping at ‖b − A x‖∞ ≤ tol · ‖b‖∞ (default 1e-8) or after ``maxiter`` (default 1000)
    iterations (then :class:`~torsion.errors.SolverError`); ``"auto"`` — direct when the
    predicted factor fits in memory.  ``info``: solver, iterations, residual (relative, ∞-norm),
    converged.
    """
    b = np.asarray(b, dtype=complex)
    bn = float(np.abs(b).max()) if b.size else 0.0
    if bn == 0.0:
        return np.zeros_like(b), {"solver": "none (zero right-hand side)", "iterations": 0, "residual": 0.0,
                                  "converged": True}
    an = None
    if solver in ("auto", "direct", "cholesky"):
        an = Analysis(A, what)
        if solver == "auto":
            solver = "direct" if fits_in_memory(an.predicted_bytes(np.complex128)) else "amg"
    if solver in ("direct", "cholesky"):
        fac = an.factor(A, what=what)
        x = fac.solve(b)
        res = float(np.abs(b - A @ x).max()) / bn
        if tol is not None and not res <= tol:
            raise SolverError(f"{what}: relative residual {res:.2e} of the direct solve exceeds tol = {tol:g} "
                              f"({fac.kind})", kind="residual")
        return x, {"solver": f"direct ({fac.kind})", "iterations": 0, "residual": res, "converged": True}
    tol = 1e-8 if tol is None else float(tol)
    maxiter = 1000 if maxiter is None else int(maxiter)
    P = AMGPreconditioner(A, what=what)
    x, it, res = pcg(A, b, P, tol * bn, maxiter)
    res /= bn
    if not res <= tol:
        raise SolverError(f"{what}: multigrid-preconditioned CG did not reach the relative residual tol = {tol:g} "
                          f"in {it} iterations (residual {res:.2e}); raise maxiter or use solver='direct'",
                          kind="not_converged")
    return x, {"solver": "amg", "iterations": it, "residual": res, "converged": True}
