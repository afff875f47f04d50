"""Hodge decomposition of dual 1-forms and the torsion edits of Sec. 3.3.

A dual 1-form ω (one number per edge, e.g. a torsion τ) splits uniquely into parts that are
mutually orthogonal in the inner product ⟨a, b⟩ = aᵀ ⋆1⁻¹ b (MATH.md §3):

    ω = d1ᵀ f  +  ⋆1 d0 p  +  h
        exact     co-exact    harmonic

* exact ``d1ᵀ f`` (f on faces): the "gradient" part of torsion; adding it to a connection leaves
  every holonomy unchanged (curl-preserving edit, Sec. 3.3);
* co-exact ``⋆1 d0 p`` (p on vertices): the 90°-rotated gradient; adding it changes the vertex
  curvatures by −d0ᵀ⋆1d0 p and keeps the exact part (divergence-preserving edit);
* harmonic ``h``: d0ᵀh = 0 and d1 ⋆1⁻¹ h = 0; dimension β1 (2g on a closed surface).

f solves the dual (face) Laplacian ``(d1 ⋆1⁻¹ d1ᵀ) f = d1 ⋆1⁻¹ ω``, p the primal one
``(d0ᵀ ⋆1 d0) p = d0ᵀ ω``; both are factored once per (mesh, star) and reused.

The star
--------
The inner product needs ⋆1 > 0.  ``star="auto"`` (default) takes the cotan star when all its
weights are positive (an intrinsic-Delaunay-like mesh) and the always-positive barycentric
star otherwise, with a :class:`~torsion.mesh.TorsionWarning`; ``"cotan"`` on a mesh with
non-positive cotan weights raises an error naming the edge.  "Positive" is relative:
a weight below ``STAR_RTOL`` (1e-12) × the largest is round-off of a zero — cot 90° = 6e-17
on the diagonals of a triangulated cube — and counts as zero (its inverse, 1.6e16, would
dominate the dual Laplacian and CHOLMOD would warn "not positive definite", issue 10).

Solvers
-------
Both Laplacians are positive semidefinite, with the constants per component as null space
(the dual one only on closed components): they are grounded and factored once per (mesh,
star) by :class:`torsion.solvers.GroundedLaplacian` (one diagonal entry doubled per singular
component; exact for compatible right-hand sides; any solve checks its residual).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import dec
from ._checks import per_element
from .cycles import generators
from .errors import InputError, MeshError
from .intrinsic.transfer import unpack as unpack_form
from .mesh import Mesh, TorsionWarning, as_mesh
from .solvers import GroundedLaplacian

__all__ = ["HodgeDecomposition", "hodge_decomposition", "harmonic_basis", "resolve_star",
           "inner", "norm2", "exact_form", "coexact_form", "add_exact", "add_coexact", "add_harmonic"]


STAR_RTOL = 1e-12


def _nonpositive(s: np.ndarray) -> np.ndarray:
    """Weights that are not safely positive (≤ STAR_RTOL × the largest, or not finite)."""
    top = float(np.max(np.abs(s[np.isfinite(s)]), initial=0.0))
    return ~(s > STAR_RTOL * top) | ~np.isfinite(s)


def resolve_star(mesh: Mesh, star: str = "auto") -> str:
    """Pick the Hodge star for a positive-definite ⋆1⁻¹ inner product (see module docstring)."""
    if star == "auto":
        s = dec.star1_diagonal(mesh, "cotan")
        if not _nonpositive(s).any():
            return "cotan"
        cache = dec.mesh_cache(mesh)
        if not cache.get("warned_auto_star"):
            bad = np.flatnonzero(_nonpositive(s))
            warnings.warn(f"{len(bad)} edges have zero or negative cotan weights (to round-off; first: edge "
                          f"{int(bad[0])}); "
                          "using the barycentric Hodge star for the ⋆1⁻¹ inner product", TorsionWarning,
                          stacklevel=3)
            cache["warned_auto_star"] = True
        return "barycentric"
    dec.check_star(star)
    s = dec.star1_diagonal(mesh, star)
    if np.any(_nonpositive(s)):
        bad = np.flatnonzero(_nonpositive(s))
        raise MeshError(f"the {star} Hodge star is not positive on {len(bad)} edges (first: edge "
                        f"{int(bad[0])} = {tuple(int(x) for x in mesh.E[bad[0]])}, ⋆1 = {s[bad[0]]:.3g}): "
                        "the ⋆1⁻¹ inner product is undefined; use star='barycentric' or 'auto'",
                        kind="nonpositive_star", elements=bad)
    return star


def _solvers(mesh: Mesh, star: str):
    cache = dec.mesh_cache(mesh)
    key = ("hodge_solvers", star)
    if key not in cache:
        s = dec.star1_diagonal(mesh, star)
        D0, D1 = dec.d0(mesh), dec.d1(mesh)
        Lv = (D0.T @ sp.diags(s) @ D0).tocsr()
        Lf = (D1 @ sp.diags(1.0 / s) @ D1.T).tocsr()
        closed = (mesh.component_boundary_loops == 0)
        primal = GroundedLaplacian(Lv, mesh.vertex_components,
                                   what=f"primal Laplacian d0ᵀ⋆1d0 ({star} star; rows are vertices)")
        dual = GroundedLaplacian(Lf, mesh.face_components, singular=closed,
                                 what=f"dual Laplacian d1⋆1⁻¹d1ᵀ ({star} star; rows are faces)")
        cache[key] = (primal, dual)
    return cache[key]


def inner(mesh: Mesh, a, b, star: str = "auto") -> float:
    """⟨a, b⟩ = aᵀ ⋆1⁻¹ b for dual 1-forms a, b."""
    star = resolve_star(mesh, star)
    return float(np.dot(a, np.asarray(b) / dec.star1_diagonal(mesh, star)))


def norm2(mesh: Mesh, a, star: str = "auto") -> float:
    """⟨a, a⟩ (e.g. the torsion norm ⟨τ, τ⟩ minimised by trivial connections)."""
    return inner(mesh, a, a, star)


def exact_form(mesh: Mesh, f) -> np.ndarray:
    """d1ᵀ f for a face potential f (a dual 0-form)."""
    f = per_element(f, mesh.nF, "face potential", "face")
    return dec.d1(mesh).T @ f


def coexact_form(mesh: Mesh, p, star: str = "auto") -> np.ndarray:
    """⋆1 d0 p for a vertex potential p."""
    p = per_element(p, mesh.nV, "vertex potential", "vertex")
    star = resolve_star(mesh, star)
    return dec.star1_diagonal(mesh, star) * (dec.d0(mesh) @ p)


@dataclass
class HodgeDecomposition:
    """ω = exact + coexact + harmonic, with the potentials: exact = d1ᵀ f, coexact = ⋆1 d0 p."""

    exact: np.ndarray
    coexact: np.ndarray
    harmonic: np.ndarray
    f: np.ndarray
    p: np.ndarray
    star: str
    #: the intrinsic triangulation the parts live on (an IntrinsicForm was decomposed), else None
    triangulation: object = None


def hodge_decomposition(mesh: Mesh, omega, star: str = "auto") -> HodgeDecomposition:
    """Split a dual 1-form into exact, co-exact and harmonic parts (module docstring).

    ``omega`` may be an :class:`~torsion.intrinsic.IntrinsicForm` (e.g. the torsion of
    ``trivial_connection(..., intrinsic=True)``): decomposed on its intrinsic triangulation, whose
    cotan star is positive (Delaunay), the parts per edge of ``triangulation.mesh``."""
    cm, omega, T = unpack_form(as_mesh(mesh), omega)
    if T is not None:
        d = hodge_decomposition(cm, omega, star)
        d.triangulation = T
        return d
    omega = per_element(omega, mesh.nE, "dual 1-form", "edge")
    star = resolve_star(mesh, star)
    s = dec.star1_diagonal(mesh, star)
    primal, dual = _solvers(mesh, star)
    D0, D1 = dec.d0(mesh), dec.d1(mesh)
    f = dual.solve(D1 @ (omega / s), check=False)
    p = primal.solve(D0.T @ omega, check=False)
    exact = D1.T @ f
    coexact = s * (D0 @ p)
    harmonic = omega - exact - coexact
    return HodgeDecomposition(exact, coexact, harmonic, f, p, star)


def harmonic_basis(mesh: Mesh, star: str = "auto") -> np.ndarray:
    """(nE, β1) basis of harmonic dual 1-forms (closed: d0ᵀh = 0; co-closed: d1 ⋆1⁻¹ h = 0).

    Column k comes from tree–cotree generator k (MATH.md §3): the ±1 indicator of its primal
    loop satisfies d0ᵀγ = 0; removing its exact part leaves a harmonic form.  Handle generators
    come first (2g per component), then all boundary generators but one per component.
    """
    star = resolve_star(mesh, star)
    cache = dec.mesh_cache(mesh)
    key = ("harmonic_basis", star)
    if key in cache:
        return cache[key]
    gens = generators(mesh)
    cols = []
    keep_boundary_dropped = set()
    for k, (es, sg) in enumerate(gens.primal_loops):
        if gens.kind[k] == "boundary":
            c = int(gens.component[k])
            if c not in keep_boundary_dropped:      # one boundary loop per component is dependent
                keep_boundary_dropped.add(c)
                continue
        g = np.zeros(mesh.nE)
        np.add.at(g, es, sg)
        cols.append((0 if gens.kind[k] == "handle" else 1, k, g))
    cols.sort(key=lambda t: (t[0], t[1]))
    if not cols:
        H = np.zeros((mesh.nE, 0))
    else:
        G = np.stack([c[2] for c in cols], axis=1)
        s = dec.star1_diagonal(mesh, star)
        _, dual = _solvers(mesh, star)
        D1 = dec.d1(mesh)
        Fpot = dual.solve(D1 @ (G / s[:, None]), check=False)
        H = G - D1.T @ Fpot
    H.flags.writeable = False
    cache[key] = H
    cache[("harmonic_basis_generators", star)] = [c[1] for c in cols]
    return H


# --------------------------------------------------------------------- edits (Sec. 3.3)
def _mesh_first(name: str, first, second):
    """``(mesh, alpha)`` of an edit called ``name(mesh, alpha, …)``, or in the old order
    ``name(alpha, mesh, …)`` (told apart by type) with a :class:`DeprecationWarning`."""
    if isinstance(first, Mesh):
        return first, second
    if isinstance(second, Mesh):
        warnings.warn(f"{name}(alpha, mesh, ...) is deprecated: the mesh comes first, as everywhere in "
                      f"torsion — call {name}(mesh, alpha, ...)", DeprecationWarning, stacklevel=3)
        return second, first
    raise InputError(f"{name}(mesh, alpha, ...) needs a torsion.Mesh as its first argument, "
                     f"got {type(first).__name__} and {type(second).__name__}")


def add_exact(mesh: Mesh, alpha, f) -> np.ndarray:
    """α + d1ᵀ f: curl-preserving torsion edit (keeps every holonomy).

    Mesh first, like every function of torsion; the old order ``add_exact(alpha, mesh, f)``
    still works and warns (DeprecationWarning)."""
    mesh, alpha = _mesh_first("add_exact", mesh, alpha)
    return np.asarray(alpha, dtype=float) + exact_form(mesh, f)


def add_harmonic(mesh: Mesh, alpha, coefficients, star: str = "auto") -> np.ndarray:
    """α + H c: curl-preserving edit that changes only the generator holonomies (H the
    :func:`harmonic_basis`).  Mesh first; ``add_harmonic(alpha, mesh, c)`` warns."""
    mesh, alpha = _mesh_first("add_harmonic", mesh, alpha)
    H = harmonic_basis(mesh, star)
    c = np.asarray(coefficients, dtype=float)
    if c.shape != (H.shape[1],):
        raise InputError(f"expected {H.shape[1]} harmonic coefficients (β1 of this mesh), got {c.shape}")
    return np.asarray(alpha, dtype=float) + H @ c


def add_coexact(mesh: Mesh, alpha, p, star: str = "auto") -> np.ndarray:
    """α + ⋆1 d0 p: divergence-preserving edit (keeps the exact part of the torsion).
    Mesh first; ``add_coexact(alpha, mesh, p)`` warns."""
    mesh, alpha = _mesh_first("add_coexact", mesh, alpha)
    return np.asarray(alpha, dtype=float) + coexact_form(mesh, p, star)
