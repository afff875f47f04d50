"""Intrinsic mollification of an input mesh's edge lengths before flipping (Sharp & Crane 2020,
"A Laplacian for nonmanifold triangle meshes", §4.5), on per-edge arrays.

With ε = 1e-6 × the mean edge length (:data:`torsion.metric.MOLLIFY_FACTOR`, geometry-central's
default), δ = max(0, max over faces and corners of (ε − ℓ_a − ℓ_b + ℓ_c)) is added to *every*
edge length, so that afterwards every face has triangle-inequality margin ≥ ε: zero-area,
collinear and coincident-vertex faces (ℓ = 0 edges) get a valid metric, no vertex moves, the
connectivity is unchanged.  The formula is :func:`torsion.metric.mollify` (which
``Mesh(V, F)`` already applies to a mesh with zero-area faces: :attr:`Mesh.mollified_by`); here
it also covers valid faces thinner than ε, and the refusal of ``mollify=False``.
"""

from __future__ import annotations

import numpy as np

from .. import metric
from ..errors import MeshError

__all__ = ["mollify_lengths", "check_triangle_inequality"]


def mollify_lengths(lengths: np.ndarray, he_edge: np.ndarray, factor: float = metric.MOLLIFY_FACTOR):
    """(mollified edge lengths (nE,), δ) for edge ``lengths`` (nE,) and slot → edge ``he_edge``."""
    lengths = np.asarray(lengths, float)
    mean = float(lengths.mean())
    if not (np.isfinite(mean) and mean > 0):
        raise MeshError(f"cannot mollify: the mean edge length is {mean:.3g} (every vertex at one point, "
                        "or non-finite lengths)", kind="degenerate_face")
    _, delta = metric.mollify(lengths[he_edge].reshape(-1, 3), factor, mean_length=mean)
    return (lengths + delta if delta > 0 else lengths.copy()), float(delta)


def check_triangle_inequality(lengths: np.ndarray, he_edge: np.ndarray, describe_face=None) -> None:
    """MeshError ``degenerate_face`` naming the first face that fails the strict triangle
    inequality (``mollify=False``)."""
    L = lengths[he_edge].reshape(-1, 3)
    margin = metric.triangle_inequality_margin(L)
    bad = ~(margin > 0)
    if bad.any():
        f = int(np.flatnonzero(bad)[0])
        name = describe_face(f) if describe_face else f"face {f}"
        raise MeshError(f"degenerate {name}: edge lengths {', '.join(f'{x:.6g}' for x in L[f])} fail the "
                        f"strict triangle inequality (margin {margin[f]:.3g}; {int(bad.sum())} such faces); "
                        "mollify=True gives them a valid metric", kind="degenerate_face",
                        elements=np.flatnonzero(bad))
