"""Intrinsic geometry of triangles from their edge lengths alone (the metric layer).

Everything the paper uses — corner angles, areas, cotan weights, the dual quantities of Eq. 10,
η, α^LC — is intrinsic: it is a function of the three edge lengths of each face.  This module
holds the few formulas that turn lengths into angles and areas; :class:`torsion.mesh.Mesh` uses
them for meshes built from lengths (:meth:`torsion.mesh.Mesh.from_lengths`, intrinsic
triangulations) and for embedded meshes whose metric was mollified.

Stability.  The law of cosines, θ = acos((a² + b² − c²) / 2ab), and Heron's formula lose all
their digits on needles and caps.  Here both follow W. Kahan, "Miscalculating area and angles
of a needle-like triangle" (2014): with the lengths sorted so that the parentheses below never
subtract two rounded numbers of nearly equal size,

    area  = ¼ √((a + (b + c)) (c − (a − b)) (c + (a − b)) (a + (b − c))),   a ≥ b ≥ c;
    angle C opposite c, the other two sides a ≥ b:
        μ = c − (a − b)  if b ≥ c,   μ = b − (a − c)  if c > b,
        C = 2 atan(√( ((a − b) + c) μ / ((a + (b + c)) ((a − c) + b)) )),

each correct to a few ulps for every valid triangle (a triangle that fails the strict triangle
inequality gives area 0 and angles 0 or π).  Layout: halfedge ``c`` of a face runs
``F[f, c] → F[f, c+1]`` (:mod:`torsion.mesh`); ``L[f, c]`` is its length, the corner ``c`` sits
at ``F[f, c]`` between halfedges ``c`` and ``c − 1``, opposite halfedge ``c + 1``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["corner_angles", "double_areas", "triangle_inequality_margin", "mollify", "MOLLIFY_FACTOR"]


def _kahan_angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The angle opposite ``c`` in the triangle with sides a, b, c (Kahan; module docstring)."""
    hi, lo = np.maximum(a, b), np.minimum(a, b)
    mu = np.where(lo >= c, c - (hi - lo), lo - (hi - c))
    num = ((hi - lo) + c) * mu
    den = (hi + (lo + c)) * ((hi - c) + lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num / den
    # violated triangle inequality: μ < 0 (c ≥ a + b gives the straight angle, c ≤ |a − b| zero)
    r = np.where(num < 0, np.where(c >= lo, np.inf, 0.0), r)
    r = np.where(den <= 0, np.inf, r)
    return 2.0 * np.arctan(np.sqrt(r))


def corner_angles(L: np.ndarray) -> np.ndarray:
    """(nF, 3) interior angle at corner ``F[f, c]`` from the halfedge lengths ``L`` (nF, 3).

    The corner at ``F[f, c]`` lies between halfedges c and c − 1 and faces halfedge c + 1.
    """
    L = np.asarray(L, dtype=float)
    out = np.empty_like(L)
    for c in range(3):                                   # three corners, vectorised over faces
        out[:, c] = _kahan_angle(L[:, c], L[:, (c + 2) % 3], L[:, (c + 1) % 3])
    return out


def double_areas(L: np.ndarray) -> np.ndarray:
    """(nF,) twice the area of each face from its three edge lengths (Kahan's Heron; 0 for a
    face that fails the strict triangle inequality)."""
    L = np.asarray(L, dtype=float)
    # a ≥ b ≥ c: the rows sorted by minima and maxima per column (exact selections, as np.sort's)
    lo, hi = np.minimum(L[:, 0], L[:, 1]), np.maximum(L[:, 0], L[:, 1])
    c, b, a = np.minimum(lo, L[:, 2]), np.maximum(lo, np.minimum(hi, L[:, 2])), np.maximum(hi, L[:, 2])
    p = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
    return 0.5 * np.sqrt(np.maximum(p, 0.0))


def triangle_inequality_margin(L: np.ndarray) -> np.ndarray:
    """(nF,) min over the corners of ℓ_a + ℓ_b − ℓ_c: positive iff the face is a valid
    (non-degenerate) triangle; Sharp & Crane 2020 mollify until it is at least ε everywhere."""
    L = np.asarray(L, dtype=float)
    # per column, (ℓ0 + ℓ1) + ℓ2 − 2 max: the bits of L.sum(axis=1) − 2 L.max(axis=1), without
    # NumPy's slow reductions over a short inner axis or (nF, 3) temporaries
    L0, L1, L2 = L[:, 0], L[:, 1], L[:, 2]
    margin = L0 + L1
    margin += L2
    mx = np.maximum(L0, L1)
    np.maximum(mx, L2, out=mx)
    mx *= 2.0
    margin -= mx
    return margin


#: Sharp & Crane 2020's mollification tolerance, relative to the mean edge length (geometry-central's default)
MOLLIFY_FACTOR = 1e-6


def mollify(L: np.ndarray, factor: float = MOLLIFY_FACTOR,
            mean_length: float | None = None) -> tuple[np.ndarray, float]:
    """Intrinsic mollification (Sharp & Crane 2020, "A Laplacian for nonmanifold triangle meshes"):
    with ε = ``factor`` × the mean edge length, δ = max(0, max_f (ε − min_corner(ℓ_a + ℓ_b − ℓ_c)))
    is added to *every* edge length, so that every face satisfies the strict triangle inequality
    with margin ≥ ε.  No vertex moves, the topology is unchanged.  Returns ``(L + δ, δ)``; δ = 0
    (and ``L`` itself) when every face already has the margin.  ``L``: (nF, 3) lengths per
    halfedge (each edge appears once per face that contains it, so the shift is consistent);
    ``mean_length``: the mean over edges (default: over halfedges, which counts interior edges
    twice)."""
    L = np.asarray(L, dtype=float)
    eps = factor * float(L.mean() if mean_length is None else mean_length)
    delta = max(0.0, float(np.max(eps - triangle_inequality_margin(L), initial=-np.inf)))
    if delta == 0.0:
        return L, 0.0
    return L + delta, delta
