"""What says whether a parametrization is usable: flips, distortion, seam and integer residuals.

Definitions (per face f, J_f the 2 × 2 Jacobian of the map from the face frame to (u, v), with
singular values σ1 ≥ σ2 and determinant det J_f = ± σ1 σ2):

* **flipped**: det J_f ≤ 0 (the uv triangle is degenerate or has the wrong orientation).
* **angle distortion**: the conformal distortion σ1/σ2 ≥ 1 (1 for a similarity), over the faces
  that are not flipped; the mean is area-weighted.
* **area distortion**: |log(det J_f / c)| with c = Σ A_f det J_f / Σ A_f (the map's area over the
  surface's: the global scale 1/h² taken out); 0 for a map of constant scale; mean area-weighted.
* **seam residual**: max over interior edges e = (i, j) of |uv_L(j) − R^{k_e} uv_R(j) − t_e| with
  t_e = uv_L(i) − R^{k_e} uv_R(i) (the transition read at one end, checked at the other), where
  uv_L / uv_R are the edge's vertex coordinates in its left / right face; 0 off the seam (shared
  corners).  Transitions are rotations R^k (k from the cut) by construction.
* **integer residual**: max distance of a seam translation t_e or a corner of a singular vertex
  to the nearest integer point (0 for an integer-grid map).
"""

from __future__ import annotations

import numpy as np

from ..mesh import Mesh
from .grid import jacobians, rotate

__all__ = ["ls_energy", "distortion", "transitions", "seam_residual", "integer_residual"]


def ls_energy(mesh: Mesh, uv: np.ndarray, g: np.ndarray) -> float:
    """Σ_f A_f |J_f − T_f|² of the map ``uv`` for the target Jacobians ``g`` ((nF, 4) or (4 nF,):
    rows (∂1u, ∂2u, ∂1v, ∂2v)) — the least-squares energy of :mod:`torsion.param.seamless`."""
    d = jacobians(mesh, uv).reshape(-1, 4) - np.asarray(g, dtype=float).reshape(-1, 4)
    return float(np.dot(mesh.face_areas, (d * d).sum(axis=1)))


def distortion(mesh: Mesh, uv: np.ndarray) -> dict:
    """Flip count and angle / area distortion of ``uv`` (module docstring)."""
    J = jacobians(mesh, uv)
    a, b, c, d = J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1]
    q = 0.5 * np.hypot(a + d, c - b)                 # σ1 = q + r, σ2 = |q − r|, det = q² − r²
    r = 0.5 * np.hypot(a - d, c + b)
    det = a * d - b * c
    A = mesh.face_areas
    scale = max(abs(float(np.abs(det).max(initial=0.0))), 1e-300)
    ok = det > 1e-14 * scale
    out = {"flipped": int((~ok).sum())}
    if ok.any():
        conf = (q + r)[ok] ** 2 / det[ok]                # σ1/σ2 = (q + r)/(q − r) = (q + r)²/det
        w = A[ok] / A[ok].sum()
        cglob = float((A * det).sum() / A.sum())
        la = np.abs(np.log(det[ok] / cglob)) if cglob > 0 else np.full(ok.sum(), np.inf)
        out.update(angle_distortion_mean=float((w * conf).sum()), angle_distortion_max=float(conf.max()),
                   area_distortion_mean=float((w * la).sum()), area_distortion_max=float(la.max()))
    else:
        out.update(angle_distortion_mean=float("inf"), angle_distortion_max=float("inf"),
                   area_distortion_mean=float("inf"), area_distortion_max=float("inf"))
    return out


def _edge_corners(mesh: Mesh, uv: np.ndarray, e: np.ndarray):
    """uv of the ends i, j of edges e in their left and right faces: (L_i, L_j, R_i, R_j)."""
    hL, hR = mesh.edge_halfedges[e].T
    flat = uv.reshape(-1, 2)
    nxt = lambda h: 3 * (h // 3) + (h % 3 + 1) % 3
    return flat[hL], flat[nxt(hL)], flat[nxt(hR)], flat[hR]


def transitions(mesh: Mesh, uv: np.ndarray, k: np.ndarray):
    """(k (nE,), t (nE, 2)): uv_L = R^k uv_R + t read at the tail i of every interior edge (0 on
    boundary edges)."""
    t = np.zeros((mesh.nE, 2))
    e = np.flatnonzero(~mesh.is_boundary_edge)
    Li, _, Ri, _ = _edge_corners(mesh, uv, e)
    t[e] = Li - rotate(k[e], Ri)
    return np.where(mesh.is_boundary_edge, 0, k), t


def seam_residual(mesh: Mesh, uv: np.ndarray, k: np.ndarray) -> float:
    """max |uv_L(j) − R^k uv_R(j) − t_e| over interior edges (module docstring)."""
    e = np.flatnonzero(~mesh.is_boundary_edge)
    if e.size == 0:
        return 0.0
    Li, Lj, Ri, Rj = _edge_corners(mesh, uv, e)
    res = (Lj - rotate(k[e], Rj)) - (Li - rotate(k[e], Ri))
    return float(np.abs(res).max())


def integer_residual(mesh: Mesh, uv: np.ndarray, k: np.ndarray, seam: np.ndarray, singular: np.ndarray) -> float:
    """max distance to ℤ² of the seam translations and of the singular vertices' corners."""
    out = 0.0
    se = np.flatnonzero(seam)
    if se.size:
        _, t = transitions(mesh, uv, k)
        out = float(np.abs(t[se] - np.round(t[se])).max())
    corners = singular[mesh.F]
    if corners.any():
        p = uv[corners]
        out = max(out, float(np.abs(p - np.round(p)).max()))
    return out
