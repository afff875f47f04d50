"""Triangle geometry from edge lengths for the flips and the tracer: half-angle tangents,
cotangents and face layouts, stable on needles and slivers.

The angles themselves are :func:`torsion.metric.corner_angles` (the same formula); the flips need
tan(θ/2) — the cotangent (1 − t²)/(2t) keeps its absolute accuracy ~ε(1 + |cot θ|) even for θ
near π, where 1/tan(θ) of a rounded angle does not — and the tracer the layouts.

Kahan, "Miscalculating area and angles of a needle-like triangle" (2014), §2–3: with the
sides of a triangle sorted so that ``a ≥ b``, the angle ``C`` opposite ``c`` is

    C = 2 atan √( ((a − b) + c) μ / ((a + (b + c)) ((a − c) + b)) ),
    μ = c − (a − b)  if b ≥ c,   μ = b − (a − c)  if c > b,

which keeps its relative accuracy where the law of cosines loses every digit (a needle's tiny
angle, a sliver's angle near π).  The parentheses are part of the formula.  Every function here
works on arrays (one triangle per row or per element) and returns ``tan(C/2)`` first: the
angle is ``2 atan t`` and its cotangent ``(1 − t²) / (2t)``, both without cancellation beyond
one rounding (absolute error ~ε(1 + |cot C|)).

The triangle inequality must hold (``a < b + c``, strictly for a non-zero area); the callers
mollify first (:mod:`torsion.intrinsic.mollify`).  A degenerate triangle gives t = 0 or inf
(a zero or a straight angle) and cot = ±inf, with numpy's divide warning unless the caller
silences it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["tan_half_angle", "corner_tan_half", "corner_tan_half3", "cot_from_tan_half", "face_layout",
           "halfedge_frame_angles"]


def tan_half_angle(a, b, c) -> np.ndarray:
    """tan(C/2) of the angle C opposite side ``c`` in the triangle with sides a, b, c (Kahan)."""
    a, b = np.maximum(a, b), np.minimum(a, b)
    mu = np.where(b >= c, c - (a - b), b - (a - c))
    num = ((a - b) + c) * mu
    den = (a + (b + c)) * ((a - c) + b)
    return np.sqrt(np.maximum(num, 0.0) / den)


def corner_tan_half(L: np.ndarray) -> np.ndarray:
    """(n, 3) tan(θ_c/2) at corner c of each triangle, ``L[:, c]`` the length of halfedge c
    (from corner c to corner c+1), so the side opposite corner c is ``L[:, (c+1) % 3]``."""
    out = np.empty(L.shape)
    out[:, 0], out[:, 1], out[:, 2] = corner_tan_half3(L[:, 0], L[:, 1], L[:, 2])
    return out


def corner_tan_half3(L0, L1, L2):
    """:func:`corner_tan_half` on three 1-D arrays of halfedge lengths: (t0, t1, t2)."""
    return tan_half_angle(L0, L2, L1), tan_half_angle(L0, L1, L2), tan_half_angle(L1, L2, L0)


def cot_from_tan_half(t: np.ndarray) -> np.ndarray:
    """cot θ from t = tan(θ/2): (1 − t²) / (2t)."""
    return (1.0 - t * t) / (2.0 * t)


def face_layout(L: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(n, 3, 2) corner positions of each triangle in its face frame: corner 0 at the origin,
    corner 1 on the +x axis (e1 along halfedge 0), corner 2 at ℓ_2 (cos θ_0, sin θ_0) —
    counter-clockwise, as ``torsion.dec.face_coords`` lays out an embedded mesh."""
    P = np.zeros((len(L), 3, 2))
    P[:, 1, 0] = L[:, 0]
    P[:, 2, 0] = L[:, 2] * np.cos(theta[:, 0])
    P[:, 2, 1] = L[:, 2] * np.sin(theta[:, 0])
    return P


def halfedge_frame_angles(theta: np.ndarray) -> np.ndarray:
    """(n, 3) angle of halfedge c in its face frame: 0, π − θ_1, −(π − θ_0) (as ``Mesh.he_angles``)."""
    A = np.zeros(theta.shape)
    A[:, 1] = np.pi - theta[:, 1]
    A[:, 2] = -(np.pi - theta[:, 0])
    return A
