"""The grid automorphisms of a seamless map and the per-face Jacobian of a per-corner map.

R = [[0, −1], [1, 0]] is a quarter turn counter-clockwise in the (u, v) plane; a transition of a
seamless map is x ↦ R^k x + t (k in 0..3), of an integer-grid map with t ∈ ℤ².  The Jacobian of
a per-corner map in face f is J_f = Σ_c uv_c ⊗ ∇φ_c with ∇φ_c = J(p_{c+2} − p_{c+1}) / 2A_f the
gradient of corner c's hat function in the face frame (:func:`torsion.dec.face_coords`).
"""

from __future__ import annotations

import numpy as np

from .. import dec
from ..mesh import Mesh

__all__ = ["ROT", "rotate", "gradient_operator", "jacobians"]

#: R^r, r = 0..3: quarter turns counter-clockwise in the (u, v) plane
ROT = np.array([[[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]]], dtype=np.int64)


def rotate(k, uv):
    """R^k applied to points ``uv`` (..., 2), k broadcast (integers, taken mod 4)."""
    k = np.mod(np.asarray(k), 4)
    return np.einsum("...ij,...j->...i", ROT[k].astype(float), uv)


def gradient_operator(mesh: Mesh):
    """(∇φ (nF, 3, 2), areas): the gradients of the corner hat functions in the face frames."""
    cache = dec.mesh_cache(mesh)
    if "param_grad" not in cache:
        P = dec.face_coords(mesh)
        A = mesh.face_areas
        opp = P[:, [2, 0, 1]] - P[:, [1, 2, 0]]            # p_{c+2} − p_{c+1}
        cache["param_grad"] = np.stack([-opp[..., 1], opp[..., 0]], axis=-1) / (2.0 * A)[:, None, None]
    return cache["param_grad"], mesh.face_areas


def jacobians(mesh: Mesh, uv: np.ndarray) -> np.ndarray:
    """(nF, 2, 2) J_f = [∇u; ∇v] of the per-corner map ``uv`` (nF, 3, 2) in the face frames."""
    grad, _ = gradient_operator(mesh)
    return np.einsum("fcr,fcd->frd", uv, grad)
