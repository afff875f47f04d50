"""The log-scale s of a parametrization from the torsion of its cross field (PARAM.md).

Smooth fact: a map aligned with the unit field X and conformal, du + i dv = e^{s}(X♭ + i(JX)♭),
exists iff the torsion δ of X's connection (∇^X = ∇^LC + δJ) is the rotated gradient of −s —
the metric e^{2s}g is then flat away from the cones and X is parallel for it.  Discretely
(:mod:`torsion.connection` signs), the co-exact part of τ = α − α_ref is ⋆1 d0 p with

    d0ᵀ⋆1d0 p = d0ᵀτ = K_i^ref − 2π k_i/4        (interior vertices; K^ref the curvature of α_ref),

i.e. −Δp = K − cones, and the flattening scale is s = −p: Δs = K − Σ 2π k_i/4 δ_i, the conformal
factor of the cone metric with a deficit of 2π k/4 at every singularity (a cube corner for
k = 1).  With boundary the potential is fitted to τ on the interior edges only (τ has no value on
a boundary edge) — natural (Neumann) boundary, free boundary values:

    min_s Σ_{interior e} ⋆1_e (⋆1_e⁻¹ τ_e + (d0 s)_e)²   ⇔   L_int s = −d0ᵀτ,

L_int the Laplacian d0ᵀ⋆1d0 over the interior edges.  One sparse Poisson solve, grounded per
component (:class:`torsion.solvers.GroundedLaplacian` on the vertex graph's symbolic analysis,
shared with the heat operators); the factor is cached per (mesh, star) and reused by every
re-solve.  On the trivial path the minimal-torsion connection has τ = ⋆1 d0 p (+ harmonic) with
the same star, so s = −p is recovered exactly.  A vertex with no interior edge (an "ear" of the
boundary) gets the mean of its neighbours (a 10⁻⁸ coupling through its boundary edges).

Normalisation: s is shifted so that Σ_f A_f e^{2 s_f} = Σ_f A_f per component (the map's area is
the surface's, times 1/h²), s_f the mean of the face's vertex values.
"""

from __future__ import annotations

import numpy as np

from .. import dec
from ..mesh import Mesh
from ..solvers import GroundedLaplacian

__all__ = ["log_scale", "face_log_scale", "interior_laplacian"]

#: relative weight of the boundary edges at vertices that have no interior edge
EAR_WEIGHT = 1e-8


def interior_laplacian(mesh: Mesh, star: str) -> GroundedLaplacian:
    """L_int = d0ᵀ⋆1d0 over the interior edges (module docstring), grounded per component and
    factored once per (mesh, star) on the vertex graph's shared symbolic analysis."""
    cache = dec.mesh_cache(mesh)
    key = ("param_scale_laplacian", star)
    if key not in cache:
        from ..heat.operators import vertex_graph

        w = dec.star1_diagonal(mesh, star).copy()
        bnd = mesh.is_boundary_edge
        w[bnd] = 0.0
        g = vertex_graph(mesh)
        d = g.degree_sum(np.abs(w))
        ear = d <= 0
        if ear.any():
            i, j = mesh.E.T
            touch = bnd & (ear[i] | ear[j])
            w[touch] = EAR_WEIGHT * float(np.abs(w[~bnd]).mean() if (~bnd).any() else 1.0)
        vals = g.lower_values(g.degree_sum(w), -w)
        cache[key] = GroundedLaplacian(None, mesh.vertex_components, analysis=g.analysis(), values=vals,
                                       what=f"Laplacian d0ᵀ⋆1d0 on interior edges ({star} star; rows are vertices)",
                                       full=lambda: g.full(g.degree_sum(w), -w))
    return cache[key]


def face_log_scale(mesh: Mesh, s: np.ndarray) -> np.ndarray:
    """s_f: the mean of the face's three vertex values."""
    return s[mesh.F].mean(axis=1)


def log_scale(mesh: Mesh, tau: np.ndarray, star: str) -> np.ndarray:
    """(nV,) the log-scale s of the integrable part ``tau`` of a cross field's torsion (module
    docstring), normalised to preserve the area of every component."""
    i, j = mesh.E.T
    t = np.where(mesh.is_boundary_edge, 0.0, tau)
    div = np.bincount(j, weights=t, minlength=mesh.nV) - np.bincount(i, weights=t, minlength=mesh.nV)   # d0ᵀτ
    s = interior_laplacian(mesh, star).solve(-div, check=False)
    return normalise(mesh, s)


def normalise(mesh: Mesh, s: np.ndarray) -> np.ndarray:
    """s − c per component with Σ_f A_f e^{2(s_f − c)} = Σ_f A_f."""
    sf = face_log_scale(mesh, s)
    lab = mesh.face_components
    A = mesh.face_areas
    top = np.full(mesh.n_components, -np.inf)
    np.maximum.at(top, lab, sf)
    num = np.bincount(lab, weights=A * np.exp(2.0 * (sf - top[lab])), minlength=mesh.n_components)
    den = np.bincount(lab, weights=A, minlength=mesh.n_components)
    c = top + 0.5 * np.log(num / den)
    return s - c[mesh.vertex_components]
