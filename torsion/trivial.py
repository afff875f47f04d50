"""Trivial connections with prescribed singularities and torsion (paper Sec. 3.4, 4.1;
Crane, Desbrun & Schröder 2010; MATH.md §4).

A *trivial connection* for n-direction fields (n = 1 vectors, 2 lines, 4 crosses, any n ≥ 1)
has holonomy a multiple of 2π/n around every dual loop, so parallel transport of one seed
direction gives a continuous n-direction field (:func:`torsion.fields.parallel_field`).  Its
singularities are the vertices with non-zero curvature.

Sign convention (Sec. 3.1, :mod:`torsion.connection`)
----------------------------------------------------
α_e rotates coordinates in the right face R's frame into those of the transported vector in
the left face L's frame (dual edge R → L, counter-clockwise about the tail i of e = (i, j)).
hol_i(a) = Σ_{e ∋ i} ±a_e = −(d0ᵀ a)_i.  Boundary edges carry 0.

Constraints (real numbers, no mod-2π ambiguity)
-----------------------------------------------
Unknown α = α_ref + x with α_ref = α^LC (Eq. 10, ``reference="levi_civita"``: x is the torsion
τ = α − α^LC of Eq. 11, the paper's *minimal-torsion* trivial connection) or α_ref = η
(``reference="hinge"``: Crane et al. 2010's minimal offset from the hinge map).  With the true
angle defect K_i = 2π − Φ_i and k_i the singularity index in units of 1/n turns:

* every interior vertex i:       hol_i(α − η) = −K_i + 2π k_i / n,
  i.e. the curvature K_i + hol_i(α − η) of :meth:`Connection.curvature` is 2π k_i / n;
* every dual handle generator γ: Σ_{e ∈ γ} ±α_e = T_γ (tree–cotree loops,
  :func:`torsion.cycles.generators`, sign +1 for a crossing R → L), a multiple of 2π/n;
  likewise around the unprescribed boundary loops (see "Boundaries" below);
* optionally, a boundary loop ℓ:  Σ_{i ∈ ℓ} hol_i(α − η) = −κ_ℓ + 2π k_ℓ / n with
  κ_ℓ = Σ_{i ∈ ℓ} (π − Φ_i) its total geodesic turning.  Equivalently the boundary turning of
  the connection (:meth:`Connection.boundary_turning`) sums to 2π k_ℓ/n along ℓ: k_ℓ/n is the
  number of turns the boundary tangent makes relative to the parallel field (1 on a flat disk
  with a constant field).  With it Poincaré–Hopf reads Σ k_i/n + Σ_ℓ k_ℓ/n = χ.

Poincaré–Hopf: on a closed component the vertex rows sum to zero (Σ_i hol_i(a) = 0 for any a
and Σ K_i = 2πχ), so Σ k_i / n = χ is required and checked; on a component with boundary
whose loops are all prescribed, Σ k_i/n + Σ k_ℓ/n = χ.

Boundaries (default)
~~~~~~~~~~~~~~~~~~~~
Boundary *vertices* are free (no curvature constraint, as in geometry-central; Directional
prescribes one holonomy per loop instead, available here through ``boundary_holonomy``).
The holonomy around a boundary loop is not fixed by the interior vertices once a component
has two or more loops, and the field would not close up around a hole.  So, like the handle
generators below, every unprescribed loop of a component but its longest is constrained to a
multiple of 2π/n (an integer k_ℓ), chosen with the handle targets by the least-norm rule of
"Default generator holonomies"; the holonomy around the remaining loop is then implied (an
integer k_ℓ too, by the vertex sum).  A disk
has no such constraint.  :meth:`TrivialConnection.boundary_loop_indices` reports every k_ℓ.

Minimal norm (Sec. 3.4)
-----------------------
min ⟨x, x⟩ = xᵀ ⋆1⁻¹ x subject to the constraints, x = 0 on boundary edges.  The KKT
conditions give x = ⋆1 Cᵀ λ for the constraint rows C: the vertex rows are rows of d0ᵀ, so

    x = ⋆1 d0 p + ⋆1 Γ μ,

with p a vertex potential that vanishes on free boundary vertices (they carry no multiplier:
a *Dirichlet* condition p = 0 there), is constant on a prescribed boundary loop (one
multiplier for the loop's summed row), and is grounded at one vertex per fully constrained
component (its row is implied by Poincaré–Hopf); Γ (E × m) holds the ±1 crossing indicators
of the 2g dual handle loops and of the rings d0 1_ℓ around the rounded boundary loops.  On a
closed surface ⋆1 Γ is co-closed and ⋆1 d0 p + ⋆1 Γ μ spans exactly the co-exact plus harmonic
forms of the Hodge decomposition (Sec. 3.3): μ fixes the harmonic part of the solution.
Substituting into the constraints:

    [ A   B ] [p]   [c]        A = Rᵀ d0ᵀ ⋆1 d0 R   (the cotan/DEC Laplacian, restricted)
    [ Bᵀ  C ] [μ] = [t],       B = Rᵀ d0ᵀ ⋆1 Γ,  C = Γᵀ ⋆1 Γ,

R mapping the free unknowns to vertices.  One sparse SPD Poisson solve A p0 = c, plus the
m × m Schur complement (C − Bᵀ A⁻¹ B) μ = t − Bᵀ p0 whose m solves A⁻¹ B are done once per
mesh; then p = p0 − A⁻¹B μ.  A is factored (or its multigrid hierarchy set up) once per
(mesh, star, prescribed boundary loops) and cached on the mesh: changing singularities,
potentials, generator holonomies, n or the reference only changes right-hand sides.

Default generator holonomies
----------------------------
Let h0 be the loop holonomies of the solution with the extra loops left free (μ = 0, the
minimal-norm solution of the vertex constraints alone).  Imposing targets T adds exactly
(T − h0)ᵀ S⁻¹ (T − h0) to ⟨x, x⟩, S = C − Bᵀ A⁻¹ B the Schur complement (the harmonic
correction is ⋆1-orthogonal to the free solution).  Without ``generator_holonomy`` the targets
of the 2g handle loops and of the rounded boundary loops are the multiples of 2π/n that
minimise it together — a closest-vector problem in m = 2g + (rings) dimensions, solved exactly
by LLL reduction and enumeration (:func:`torsion.trivial_system.minimal_norm_targets`): the
*least-norm trivial connection over every admissible choice*, the field as parallel as the
topology allows.  Changing the loops that represent the homology classes (another tree–cotree,
another vertex numbering) maps the admissible targets to themselves and leaves the norm
unchanged, so the connection does not depend on the loops.  Rounding each h0_γ on its own (the
rule before this version) did: on the genus-5 benchmark mesh, rounding in two loop bases
(minimum-spanning and breadth-first trees) gave connections up to 0.17 rad apart per edge
(n = 1; 0.05 rad for n = 4); the least-norm rule gives the same one to 1e-13 in both.  Where S
is not positive definite (negative cotan weights can make ⟨x, x⟩ indefinite) or m > 64, each
h0_γ is rounded on its own; a search stopped after 50,000 nodes (about 0.2 s, seen only on
random ill-conditioned S with m ≥ 40) keeps the best point found.
``TrivialConnection.target_choice`` says which: ``"minimal"``, ``"budget"`` or ``"rounded"``.
A prescribed value θ_γ (radians, taken mod 2π) uses the lift nearest to h0_γ:
T_γ = h0_γ + wrap(θ_γ − h0_γ), and the remaining (ring) targets minimise the same norm given
those.  Values that are not multiples of 2π/n give a connection whose parallel field has a
seam (warned).

Torsion edits (Sec. 3.3)
------------------------
``torsion_potential`` f (one value per face) adds the exact form d1ᵀ f (zeroed on boundary
edges): every constraint above stays satisfied exactly, and the parallel field rotates by
exactly f − f(seed face).  ``harmonic`` c adds H c with H = :func:`torsion.hodge.harmonic_basis`
with its default star (zeroed on boundary edges): vertex constraints are kept, generator (and boundary-loop)
holonomies change by Γᵀ H c — use ``generator_holonomy`` to keep the field continuous.

The Hodge star
--------------
``star="auto"`` uses the cotan star whenever it is defined (finite weights) and its constraint
system can be solved to ``tol`` (on slivers, cotan weights of 1e10 and more put torsions of
1e6 rad and more on their edges, whose round-off alone breaks the 1e-10 rad constraints: then
the barycentric star, with a warning; fuzz: ~1 % of the meshes); its Laplacian is
the P1 finite-element stiffness matrix, positive semi-definite on every mesh and linearly
precise, which is what trivial connections need to converge (MATH.md §3: with the barycentric
star the Fig. 6 error stalls).  Crane et al. 2010 and geometry-central use it too.  On edges
with negative cotan weights ⟨x, x⟩ is then an indefinite form, so "minimal norm" means "KKT
point"; ``star="barycentric"`` gives a true norm (always positive weights).  This differs from
:func:`torsion.hodge.resolve_star`, whose "auto" falls back to barycentric when any cotan
weight is ≤ 0 (a Hodge decomposition needs a true inner product).

Solvers
-------
A is factored once through :mod:`torsion.solvers` (sparse Cholesky, CHOLMOD or cholespy):
``method="auto"`` factors it whenever the factor predicted by the symbolic analysis fits the
memory budget (:mod:`torsion.solvers.policy`) and uses smoothed-aggregation multigrid (pyamg) as
a preconditioner for conjugate gradients otherwise (``"cholesky"`` / ``"amg"`` force either).
A is positive semidefinite in exact arithmetic (the P1 stiffness matrix), grounded where it is
singular; when round-off makes it indefinite — cotan weights of ±1e10 beside 1 on slivers —
the solver layer falls back to an LDLᵀ factorisation.  Either way the constraints are then
checked on the computed connection and corrected by up to three steps of iterative refinement
*in x* (x += the minimal-norm correction for the residual): refining the potential p instead
cannot work, because x = ⋆1 d0 p multiplies the round-off of p_i − p_j by ⋆1 (1.6e-5 rad on
a mesh with a vertex 3e-11·|e| off an edge, issue 10).  The solution meets every constraint to
``tol`` (default 1e-10 radians) or :class:`~torsion.errors.SolverError` says by how much it
does not.
"""

from __future__ import annotations

import warnings
import weakref
from dataclasses import dataclass, field

import numpy as np

from . import dec
from ._checks import check_n, per_element
from .connection import Connection, unwrapped_holonomy, hinge_angles, levi_civita_angles
from .errors import InputError, MeshError, SolverError
from .intrinsic.transfer import (IntrinsicForm, boundary_loops_to_intrinsic, face_values_from_input,
                                 resolve as resolve_intrinsic)
from .mesh import Mesh, TorsionWarning, as_mesh
from .singularities import parse_boundary_indices, parse_singularities, poincare_hopf_singularities
from .trivial_system import ConstraintSystem, constraint_system

__all__ = ["REFERENCES", "TrivialConnection", "TrivialConnectionSolver",
           "trivial_connection", "trivial_solver", "poincare_hopf_singularities", "check_n",
           "resolve_trivial_star"]

REFERENCES = ("levi_civita", "hinge")
METHODS = ("auto", "cholesky", "amg")

_TWO_PI = 2.0 * np.pi


# --------------------------------------------------------------------------------------------
# argument checking
# --------------------------------------------------------------------------------------------

def _face_array(mesh: Mesh, f, what: str) -> np.ndarray:
    return per_element(f, mesh.nF, what, "face")


def resolve_trivial_star(mesh: Mesh, star: str = "auto") -> str:
    """Hodge star for trivial connections: ``"auto"`` → cotan when its weights are finite (module
    docstring), else barycentric with a warning; ``"cotan"`` / ``"barycentric"`` as given."""
    if star not in ("auto", "cotan", "barycentric"):
        raise InputError(f"unknown Hodge star {star!r}: choose 'auto', 'cotan' or 'barycentric'")
    s = dec.star1_diagonal(mesh, "cotan")
    finite = np.all(np.isfinite(s[~mesh.is_boundary_edge]))
    if star == "auto":
        if finite:
            return "cotan"
        warnings.warn("cotan weights are not finite on this mesh (degenerate angles); using the "
                      "barycentric Hodge star", TorsionWarning, stacklevel=3)
        return "barycentric"
    if star == "cotan" and not finite:
        bad = np.flatnonzero(~np.isfinite(s) & ~mesh.is_boundary_edge)
        raise MeshError(f"cotan weight of edge {int(bad[0])} is not finite (degenerate angle); use "
                        "star='barycentric'", kind="nonfinite_star", elements=bad)
    return star


# --------------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------------

@dataclass
class TrivialConnection:
    """A solved trivial connection and the quantities behind it.

    ``alpha`` is the connection (order of ``torsion.edges``), ``k`` the per-vertex singularity
    index in units of 1/n turns, ``torsion`` τ = α − α^LC (Eq. 11, on ``dual``), ``potential``
    the vertex potential p of the co-exact part ⋆1 d0 p, ``mu`` the generator multipliers,
    ``generator_targets`` T_γ and ``generator_free`` h0_γ (module docstring).
    """

    mesh: Mesh
    alpha: np.ndarray
    n: int
    k: np.ndarray
    reference: str
    dual: str
    star: str
    method: str
    torsion: np.ndarray
    potential: np.ndarray
    mu: np.ndarray
    generator_targets: np.ndarray
    generator_free: np.ndarray
    boundary_indices: dict = field(default_factory=dict)
    ring_loops: list = field(default_factory=list)
    ring_targets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    iterations: int = 0
    target_choice: str = ""           # how the default loop holonomies were chosen (minimal_norm_targets)
    #: the intrinsic triangulation ``mesh`` is (``intrinsic=True``), else None
    triangulation: object = None

    def boundary_loop_indices(self) -> dict:
        """{boundary loop: k_ℓ} for every loop: n/(2π) × its summed boundary turning (an integer
        for every loop of a trivial connection; prescribed, rounded or implied, module docstring)."""
        h = unwrapped_holonomy(self.mesh, self.alpha - hinge_angles(self.mesh))
        t = self.mesh.boundary_turning
        out = {}
        for l, loop in enumerate(self.mesh.boundary_loops):
            out[l] = int(np.round((h[loop].sum() + t[loop].sum()) * self.n / _TWO_PI))
        return out

    @property
    def singularities(self) -> dict:
        """{vertex: k} of the non-zero indices."""
        v = np.flatnonzero(self.k)
        return {int(i): int(self.k[i]) for i in v}

    @property
    def connection(self) -> Connection:
        return Connection(self.mesh, self.alpha, name=f"trivial[{self.reference}, n={self.n}]")

    def torsion_norm2(self) -> float:
        """⟨τ, τ⟩ = τᵀ ⋆1⁻¹ τ on interior edges with this solve's star."""
        S = dec.star1_diagonal(self.mesh, self.star)
        inner = ~self.mesh.is_boundary_edge
        t, w = self.torsion[inner], S[inner]
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.where(t == 0, 0.0, t * t / w)       # a zero weight forces zero torsion there
        return float(q.sum())

    def residuals(self) -> dict:
        """Largest violation of each constraint family (radians)."""
        return constraint_residuals(self.mesh, self.alpha, self.k, self.n, self.generator_targets,
                                    self.boundary_indices)

    def field(self, seed_face: int = 0, angle: float = 0.0) -> np.ndarray:
        """(nF, 3) parallel n-direction field (one representative per face; on the input mesh's
        faces, in their frames, when solved on an intrinsic triangulation)."""
        from .fields import parallel_field

        if self.triangulation is not None:
            return parallel_field(self.triangulation.input, None, IntrinsicForm(self.alpha, self.triangulation),
                                  seed_face=seed_face, angle=angle, n=self.n)
        return parallel_field(self.mesh, None, self.alpha, seed_face=seed_face, angle=angle, n=self.n)


def constraint_residuals(mesh: Mesh, alpha, k, n: int, generator_targets=None, boundary_indices=None) -> dict:
    """max |hol_i(α − η) + K_i − 2π k_i/n| over interior vertices, max |Σ_γ ±α − T_γ| over the
    handle generators (or the distance of the wrapped holonomy to 2π/n·Z without targets), and
    over the boundary loops the distance of the summed turning to 2π k_ℓ/n (prescribed) or to
    the nearest multiple of 2π/n (the field must close up around every loop)."""
    eta = hinge_angles(mesh)
    h = unwrapped_holonomy(mesh, np.asarray(alpha) - eta)
    inner = ~mesh.is_boundary_vertex
    r_v = (h + mesh.angle_defect - _TWO_PI * np.asarray(k) / n)[inner]
    out = {"vertex": float(np.abs(r_v).max()) if r_v.size else 0.0}
    gmax = 0.0
    if mesh.genus > 0:
        cache = dec.mesh_cache(mesh)
        if "handle_loop_edges" not in cache:          # (edges, signs) of each handle generator's dual loop
            from .cycles import generators

            gens = generators(mesh)
            cache["handle_loop_edges"] = [gens.dual_loop_crossings[g] for g in gens.handle]
        for c, (e, s) in enumerate(cache["handle_loop_edges"]):
            hol = float((s * np.asarray(alpha)[e]).sum())
            if generator_targets is not None and len(generator_targets):
                gmax = max(gmax, abs(hol - generator_targets[c]))
            else:
                q = _TWO_PI / n
                gmax = max(gmax, abs(hol - q * np.round(hol / q)))
    out["generator"] = gmax
    bmax = 0.0
    bidx = boundary_indices or {}
    q = _TWO_PI / n
    for l, loop in enumerate(mesh.boundary_loops):
        tot = float(h[loop].sum() + mesh.boundary_turning[loop].sum())
        want = q * bidx[l] if l in bidx else q * np.round(tot / q)     # prescribed, else closes up
        bmax = max(bmax, abs(tot - want))
    out["boundary"] = bmax
    return out


# --------------------------------------------------------------------------------------------
# the solver
# --------------------------------------------------------------------------------------------

class TrivialConnectionSolver:
    """Trivial connections on one mesh with fixed settings; re-solves reuse one factorisation.

    ``TrivialConnectionSolver(mesh, n=1, reference="levi_civita", dual="barycentric",
    star="auto", method="auto", tol=1e-10)``; :meth:`solve` takes the singularities and the
    optional torsion, generator and boundary data and returns a :class:`TrivialConnection`.
    The Poisson matrix (and its factorisation or multigrid hierarchy, plus the 2g generator
    solves) is cached on the mesh per (star, prescribed boundary loops, method), so every
    solver on the same mesh shares it; a new set of singularities costs one back-substitution
    (Cholesky) or one warm-started multigrid-CG solve.
    """

    def __init__(self, mesh, n=1, reference: str = "levi_civita", dual: str = "barycentric",
                 star: str = "auto", method: str = "auto", tol: float = 1e-10):
        self._mesh = as_mesh(mesh)
        self._mesh_ref = None
        self.n = check_n(n)
        if reference not in REFERENCES:
            raise InputError(f"unknown reference {reference!r}: choose 'levi_civita' (minimal torsion) or "
                             "'hinge' (Crane et al. 2010)")
        self.reference = reference
        self.dual = dec.check_dual(dual)
        self.star = resolve_trivial_star(self.mesh, star)
        self._star_auto = star == "auto"
        if method not in METHODS:
            raise InputError(f"unknown solver method {method!r}: choose one of {', '.join(METHODS)}")
        self.method = method
        if not (np.isfinite(tol) and tol > 0):
            raise InputError(f"tol must be a positive number, got {tol!r}")
        self.tol = float(tol)

    @property
    def mesh(self) -> Mesh:
        """The mesh (held weakly when :func:`trivial_solver` caches the solver on it: ARCHITECTURE.md "Ownership")."""
        m = self._mesh if self._mesh is not None else self._mesh_ref()
        if m is None:
            raise InputError("this trivial-connection solver was cached on a mesh that no longer exists: keep a "
                             "reference to the mesh, or build TrivialConnectionSolver(mesh) yourself")
        return m

    # the reference connection and the fixed part of the right-hand side
    def reference_angles(self) -> np.ndarray:
        m = self.mesh
        return levi_civita_angles(m, self.dual) if self.reference == "levi_civita" else hinge_angles(m)

    def _geometric_rhs(self) -> np.ndarray:
        """g_i = K̃_i − (d0ᵀ(α_ref − η))_i with K̃ = K inside and π − Φ on the boundary."""
        cache = dec.mesh_cache(self.mesh)
        key = ("trivial_geo_rhs", self.reference, self.dual)
        if key not in cache:
            m = self.mesh
            Kt = m.angle_defect + m.boundary_turning
            if self.reference == "levi_civita":
                from .connection import levi_civita_offset

                Kt = Kt + unwrapped_holonomy(m, levi_civita_offset(m, self.dual))   # −d0ᵀδ = hol(δ)
            cache[key] = Kt
        return cache[key]

    def system(self, boundary_loops=()) -> ConstraintSystem:
        return constraint_system(self.mesh, self.star, tuple(sorted(boundary_loops)), self.method)

    def solve(self, singularities=None, torsion_potential=None, harmonic=None, generator_holonomy=None,
              boundary_holonomy=None) -> TrivialConnection:
        """Solve for the trivial connection (see the module docstring for every argument).

        With ``star="auto"``, a cotan system too ill-conditioned to meet ``tol`` (SolverError
        ``kind="residual"``) is solved again on the barycentric star, with a warning, and the
        solver keeps that star (module docstring, The Hodge star)."""
        args = (singularities, torsion_potential, harmonic, generator_holonomy, boundary_holonomy)
        try:
            return self._solve_once(*args)
        except SolverError as exc:
            if not (self._star_auto and self.star == "cotan" and exc.kind == "residual"):
                raise
            w = np.abs(dec.star1_diagonal(self.mesh, "cotan"))
            e = int(np.argmax(w))
            warnings.warn(f"trivial connection: cotan weights up to {w[e]:.2g} (edge {e}, "
                          f"{self.mesh.describe_face(int(self.mesh.edge_faces[e, 0]))}) make the constraints "
                          f"unreachable to {self.tol:g} rad; using the barycentric Hodge star", TorsionWarning,
                          stacklevel=2)
            self.star = "barycentric"
            return self._solve_once(*args)

    def _solve_once(self, singularities, torsion_potential, harmonic, generator_holonomy,
                    boundary_holonomy) -> TrivialConnection:
        m, n = self.mesh, self.n
        k = parse_singularities(m, singularities, n)
        bidx = parse_boundary_indices(m, boundary_holonomy, n)
        f = None if torsion_potential is None else _face_array(m, torsion_potential, "torsion_potential")
        sysm = self.system(bidx.keys())
        # Poincaré–Hopf on fully constrained components
        self._check_poincare_hopf(k, bidx, sysm)
        # right-hand side: (d0ᵀ x)_i = K̃_i − 2π k̃_i/n − (d0ᵀ(α_ref − η))_i, summed per unknown
        kt = k.astype(float).copy()
        for l, kl in bidx.items():
            kt[m.boundary_loops[l][0]] += kl
        g = self._geometric_rhs() - (_TWO_PI / n) * kt
        # on a fully constrained component the vertex rows sum to zero exactly (Gauss–Bonnet and
        # Poincaré–Hopf, checked above), but Σ g carries the rounding of ~nV terms (1e-10 rad at
        # 1.3M faces): grounding one vertex would put that whole defect on it.  Spreading it
        # evenly (the least-squares right-hand side) leaves δ/nV per vertex instead.
        full = sysm.full & (sysm.grounded_vertex >= 0)
        if full.any():
            g = g - np.where(full[m.vertex_components], m.vertex_component_means(g), 0.0)
        c = sysm.R.T @ g
        z0 = sysm.solve(c, tol=self.tol)
        iters = sysm.solver.last_iterations if sysm.solver is not None else 0
        alpha_ref = self.reference_angles()
        S = sysm.S
        ng = len(sysm.handle)
        nx = sysm.n_extra
        mu = np.zeros(nx)
        T = np.zeros(nx)
        h0 = np.zeros(nx)
        choice = ""
        if generator_holonomy is not None:
            th = np.asarray(generator_holonomy, dtype=float).reshape(-1)
            if th.shape != (ng,):
                raise InputError(f"generator_holonomy needs one angle per handle generator loop: this mesh "
                                 f"has {ng} (2g, g = {m.genus}), got {th.size}")
            if not np.all(np.isfinite(th)):
                raise InputError("generator_holonomy has NaN or infinite values")
        if nx:
            x0 = S * sysm.d0r(z0)
            h0 = np.asarray(sysm.gamma.T @ (alpha_ref + x0)).ravel()
            q = _TWO_PI / n
            given = np.full(nx, np.nan)
            if generator_holonomy is not None and ng:
                given[:ng] = h0[:ng] + (np.pi - np.mod(np.pi - (th - h0[:ng]), _TWO_PI))
                off = np.abs(given[:ng] / q - np.round(given[:ng] / q))
                if np.any(off > 1e-9):
                    warnings.warn(f"generator_holonomy: {int((off > 1e-9).sum())} values are not multiples of "
                                  f"2π/n (n = {n}); the connection is not trivial along those loops and its "
                                  "parallel field has a seam", TorsionWarning, stacklevel=2)
            # default: the multiples of 2π/n of least added norm (module docstring)
            T, choice = sysm.default_targets(h0, q, given)
            mu = np.linalg.solve(sysm.schur, T - h0)
            z = z0 - sysm.W @ mu
        else:
            z = z0
        x = S * sysm.d0r(z)
        if nx:
            x = x + S * np.asarray(sysm.gamma @ mu).ravel()
        x = self._refine(sysm, c, T, alpha_ref, x)
        alpha = alpha_ref + x
        if f is not None:
            ex = dec.d1(m).T @ f
            ex[m.is_boundary_edge] = 0.0
            alpha = alpha + ex
        if harmonic is not None:
            from .hodge import harmonic_basis

            H = harmonic_basis(m)               # the library's default star (hodge.resolve_star)
            cvec = np.asarray(harmonic, dtype=float).reshape(-1)
            if cvec.shape != (H.shape[1],):
                raise InputError(f"harmonic needs {H.shape[1]} coefficients (β1 of this mesh), got {cvec.size}")
            if not np.all(np.isfinite(cvec)):
                raise InputError("harmonic has NaN or infinite values")
            hx = H @ cvec
            hx[m.is_boundary_edge] = 0.0
            alpha = alpha + hx
            if nx:
                T = T + np.asarray(sysm.gamma.T @ hx).ravel()
        alpha[m.is_boundary_edge] = 0.0
        p = sysm.R @ z
        tau = alpha - levi_civita_angles(m, self.dual)
        tau[m.is_boundary_edge] = 0.0
        tc = TrivialConnection(mesh=m, alpha=alpha, n=n, k=k, reference=self.reference, dual=self.dual,
                               star=self.star, method=sysm.method, torsion=tau, potential=p, mu=mu,
                               generator_targets=T[:ng], generator_free=h0[:ng], boundary_indices=bidx,
                               ring_loops=list(sysm.ring_loops), ring_targets=T[ng:], iterations=iters,
                               target_choice=choice)
        # the contract is on what the caller gets: the constraints of the returned α, to tol
        # (rounding α^ref + x can cost more than the refinement saw when |x| is 1e6 rad)
        res = tc.residuals()
        worst = max(res.values())
        if not worst <= self.tol:
            raise SolverError(f"trivial connection: the constraints are violated by {worst:.2e} rad (tolerance "
                              f"{self.tol:g}; largest |α| {np.abs(alpha).max():.2g} rad): the Poisson matrix is too "
                              f"ill-conditioned on the {self.star} star (near-degenerate triangles?)", kind="residual")
        return tc

    def _refine(self, sysm, c, T, alpha_ref, x):
        """Iterative refinement of the minimal-norm solution *in x* (module docstring, Solvers):
        with the constraint residuals r1 = c − (d0R)ᵀx (vertex rows) and r2 = T − Γᵀ(α_ref + x)
        (generator and ring loops), add the minimal-norm correction solving the same KKT system
        for (r1, r2).  Raises :class:`SolverError` if the constraints are still violated by more
        than 10 × tol after three steps."""
        S, nx = sysm.S, sysm.n_extra
        worst = 0.0
        for step in range(4):
            r1 = c - sysm.d0r_t(x)
            r2 = (T - np.asarray(sysm.gamma.T @ (alpha_ref + x)).ravel()) if nx else np.zeros(0)
            worst = max(float(np.abs(r1).max(initial=0.0)), float(np.abs(r2).max(initial=0.0)))
            if worst <= 0.1 * self.tol or step == 3 or sysm.nz == 0:
                break
            dz = sysm._solve(r1, tol=0.1 * self.tol)
            if nx:
                dh = np.asarray(sysm.gamma.T @ (S * sysm.d0r(dz))).ravel()
                dmu = np.linalg.solve(sysm.schur, r2 - dh)
                dz = dz - sysm.W @ dmu
                x = x + S * sysm.d0r(dz) + S * np.asarray(sysm.gamma @ dmu).ravel()
            else:
                x = x + S * sysm.d0r(dz)
        if not worst <= 10 * self.tol:
            raise SolverError(f"trivial connection: the constraints are violated by {worst:.2e} rad after "
                              f"iterative refinement (tolerance {self.tol:g}); the Poisson matrix is too "
                              f"ill-conditioned on the {self.star} star (near-degenerate triangles?)", kind="residual")
        return x

    def _check_poincare_hopf(self, k, bidx, sysm):
        m, n = self.mesh, self.n
        comp_k = np.bincount(m.vertex_components, weights=k, minlength=m.n_components)
        for l, kl in bidx.items():
            comp_k[m.vertex_components[m.boundary_loops[l][0]]] += kl
        for c in np.flatnonzero(sysm.full):
            chi = int(m.component_euler[c])
            tot = int(round(comp_k[c]))
            if tot != n * chi:
                where = f" on component {c}" if m.n_components > 1 else ""
                what = "closed surface" if m.component_boundary_loops[c] == 0 else \
                    "every boundary loop prescribed"
                unit = f"{tot}/{n} = {tot / n:g}" if n > 1 else f"{tot}"
                incl = " (singularities plus boundary loops)" if m.component_boundary_loops[c] else ""
                raise InputError(f"Poincaré–Hopf: singularity indices{incl}{where} sum to {unit} but the "
                                 f"Euler characteristic is χ = {chi} ({what}; Σ k/n must equal χ, i.e. Σ k = "
                                 f"{n * chi} for n = {n})")


def trivial_solver(mesh, n=1, reference="levi_civita", dual="barycentric", star="auto",
                   method="auto", tol=1e-10) -> TrivialConnectionSolver:
    """A :class:`TrivialConnectionSolver` cached on the mesh per settings (plain-array API helper;
    it holds the mesh weakly: keep the mesh while using it)."""
    mesh = as_mesh(mesh)
    cache = dec.mesh_cache(mesh)
    key = ("trivial_solver", check_n(n), reference, dual, star, method, float(tol))
    if key not in cache:
        s = TrivialConnectionSolver(mesh, n=n, reference=reference, dual=dual, star=star, method=method, tol=tol)
        s._mesh, s._mesh_ref = None, weakref.ref(mesh)          # the cache points down only (no cycle)
        cache[key] = s
    return cache[key]


def trivial_connection(V, F=None, singularities=None, n=1, reference: str = "levi_civita",
                       torsion_potential=None, harmonic=None, generator_holonomy=None,
                       boundary_holonomy=None, dual: str = "barycentric", star: str = "auto",
                       method: str = "auto", full_output: bool = False, intrinsic=False):
    """Trivial connection with prescribed singularities (Sec. 3.4), per edge in the order of
    ``torsion.edges(V, F)``.

    Parameters
    ----------
    V, F : arrays, or a :class:`~torsion.mesh.Mesh` as ``V`` (then ``trivial_connection(mesh,
        singularities, ...)`` works too).
    singularities : mapping vertex → k (or (vertex, k) pairs): index k/n turns; Σ k/n = χ on
        every closed component (Poincaré–Hopf).  Boundary vertices cannot be singular.
    n : symmetry order (1 vector, 2 line, 4 cross field, any integer ≥ 1).
    reference : ``"levi_civita"`` (minimal torsion ⟨τ, τ⟩, τ = α − α^LC, the paper) or
        ``"hinge"`` (minimal ⟨α − η, α − η⟩, Crane et al. 2010).
    torsion_potential : optional face potential f: adds d1ᵀ f (the field rotates by f − f_seed).
    harmonic : optional coefficients c of :func:`torsion.hodge.harmonic_basis`: adds H c.
    generator_holonomy : optional 2g angles (radians, mod 2π) around the dual handle loops of
        :func:`torsion.cycles.generators`; default: the multiples of 2π/n of least torsion
        norm, independent of the loops (module docstring).
    boundary_holonomy : optional mapping boundary loop (index into ``mesh.boundary_loops``) → k_ℓ
        (units of 1/n turns): the boundary tangent turns k_ℓ/n times relative to the field.
        Default: boundary vertices free; the holonomy around each hole (all loops of a component
        but its longest) is a multiple of 2π/n so the field closes up (least-norm choice).
    dual : dual of α^LC (Eq. 10); star : Hodge star of the norm (``"auto"`` = cotan, see module
        docstring); method : ``"auto"``, ``"cholesky"`` or ``"amg"``.
    full_output : return the :class:`TrivialConnection` instead of the array.
    intrinsic : True (or an :class:`~torsion.IntrinsicTriangulation` of the mesh): solve on the
        intrinsic Delaunay triangulation (its cotan star is positive) and return an
        :class:`~torsion.intrinsic.IntrinsicForm` ``(alpha, triangulation)``; pass it to
        :func:`torsion.parallel_field` / :func:`torsion.connection_indices` for the field on the
        input faces and its indices.  The singular vertices are the input's; a
        ``torsion_potential`` per input face is sampled at the intrinsic faces' barycentres;
        ``boundary_holonomy`` loops are the input's; ``harmonic`` / ``generator_holonomy``
        refer to the intrinsic mesh's basis and loops.

    Raises
    ------
    InputError : Poincaré–Hopf violated (both numbers given), a singularity on a boundary
        vertex, a vertex out of range, n < 1 or not an integer, a non-integer k, bad shapes.
    """
    if isinstance(V, Mesh) and F is not None and singularities is None and not hasattr(F, "shape"):
        singularities, F = F, None                  # trivial_connection(mesh, {v: k}, ...)
    mesh = as_mesh(V, F)
    T = resolve_intrinsic(mesh, intrinsic)
    if T is not None:
        if torsion_potential is not None:
            torsion_potential = face_values_from_input(T, _face_array(mesh, torsion_potential, "torsion_potential"))
        if boundary_holonomy is not None:
            loops = boundary_loops_to_intrinsic(T)
            boundary_holonomy = {int(loops[int(l)]): k for l, k in parse_boundary_indices(mesh, boundary_holonomy,
                                                                                          check_n(n)).items()}
        mesh = T.mesh
    res = trivial_solver(mesh, n=n, reference=reference, dual=dual, star=star, method=method).solve(
        singularities, torsion_potential=torsion_potential, harmonic=harmonic,
        generator_holonomy=generator_holonomy, boundary_holonomy=boundary_holonomy)
    if T is not None:
        res.triangulation = T
        return res if full_output else IntrinsicForm(res.alpha.copy(), T)
    return res if full_output else res.alpha.copy()
