"""Log map by the affine heat method, local variant (Soliman & Sharp 2025; geometry-central's
``computeLogMap`` strategy "AffineLocal"), with torsion.

Idea
----
Augment each vertex tangent space T_iM with a homogeneous coordinate: an element (p, w) with
w ≠ 0 stands for the point p / w of T_iM ≅ ℂ (vertex frames of :mod:`torsion.laplacian`).
Along edge i→j the *affine* transport from T_jM into T_iM rotates by the Levi-Civita
transport and then translates by the edge, (p, w) ↦ (e^{−iρ_ij} p − w e_ij, w), with e_ij
= ℓ_ij e^{iθ_ij} the edge vector of i→j in i's frame (rescaled polar angle θ_ij): if p_j / w is
the position of j relative to the source in j's frame, then p_i / w = (i − s) in i's frame.
Short-time heat flow of the source's origin (0, 1) under the affine connection Laplacian
therefore gives, at every vertex x, the vector x − s in x's own frame; dividing by the parallel
section H (the source's X axis transported to x) expresses it in the source's frame:

    log_s(x) = (p_x / w_x) / H_x.

Block structure (why no new factorisation is needed)
----------------------------------------------------
geometry-central assembles the 3N×3N real affine heat operator and factors it with a general
LU (it is not symmetric).  Its homogeneous row only couples homogeneous coordinates, so the
system is block triangular and falls apart into the solves the vector heat method already has:

    (M + t L) w = δ_s                              (scalar heat flow, real SPD)
    (M + t L∇) p = −t Σ_{j∼i} w_ij e_ij w_j        (vector heat flow, complex Hermitian)
    (M + t L∇^β) H = δ_s,   H ← H / |H|             (parallel section)

with M the lumped (barycentric) vertex areas, L the cotan Laplacian, L∇ the vertex connection
Laplacian (same cotan weights w_ij = (cot θ_k + cot θ_l)/2), t = mean edge length² (Sharp et
al. 2019).  Three sparse solves per source, two factorisations (scalar and complex) shared by
every source.

Torsion
-------
As for :func:`torsion.heat.log_map`: the torsion twists the parallel section only (the
development p / w, a distance-like quantity, stays untwisted), so with a torsion potential u
(β = d0 u) the polar angle changes by −(u(x) − u(source)) exactly (H^β = e^{i(u_x − u_s)} H, a
gauge change: no extra factorisation); a general primal 1-form β gets its own operator M + tL∇^β.

Accuracy and range
------------------
Near the source the development is second-order accurate and much more regular than the vector
heat method's integrated distance; far from it (across strong curvature, near the cut locus)
the heat-flowed affine average drifts.  Both numerator and homogeneous coordinate decay like
the heat kernel: where it underflows (beyond ~700 rings of a default heat time, meshes above
~1M faces) a :class:`~torsion.errors.SolverError` names the first such vertex.  Vertices off
the source's connected component: ``unreachable="raise"`` (default) refuses, ``"nan"`` gives
NaN there (:mod:`torsion.heat.reach`, as for every heat query).  ``benchmarks/bench_logmap_accuracy.py`` measures both
strategies against exact sphere and exact polyhedral (MMP) geodesics.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._checks import per_element
from . import dec
from . import laplacian as lap
from .errors import InputError, SolverError
from .heat.reach import mark_unreachable, reachable
from .mesh import as_mesh
from .solvers import ComplexSolver, SPDSolver

__all__ = ["AffineLogMap", "affine_log_map"]


class AffineLogMap:
    """Affine-heat (local) log map on one mesh: factor once, then three solves per source.

    Parameters: ``mesh`` (a :class:`~torsion.mesh.Mesh` or ``(V, F)``), heat time ``t`` (default
    ``t_coef`` × mean edge length²), ``torsion_potential`` u (β = d0 u, a gauge change) or
    ``torsion`` (any primal 1-form β), exclusive.
    """

    def __init__(self, mesh, t=None, t_coef: float = 1.0, torsion_potential=None, torsion=None):
        if isinstance(mesh, tuple) and len(mesh) == 2:
            mesh = as_mesh(*mesh)
        self.mesh = m = as_mesh(mesh)
        h = float(m.edge_lengths.mean())
        if t is None:
            if not (np.isfinite(t_coef) and t_coef > 0):
                raise InputError(f"t_coef must be a positive number, got {t_coef!r}")
            t = float(t_coef) * h * h
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError(f"heat time t must be a positive number, got {t!r}") from None
        if not (np.isfinite(t) and t > 0):
            raise InputError(f"heat time t must be a positive number, got {t!r}")
        if torsion_potential is not None and torsion is not None:
            raise InputError("give either torsion_potential (a vertex function u, β = d0 u) or torsion "
                             "(a primal 1-form β), not both")
        self.t = t
        mass = lap.mass_matrix(m, "vertices").diagonal()
        self._scale = s = 1.0 / float(mass.mean())           # entries O(1)
        Lc, _ = lap.connection_laplacian(m, n=1, on="vertices")
        self._vec = ComplexSolver((sp.diags(s * mass) + (s * t) * Lc).tocsc())
        self._sca = SPDSolver((sp.diags(s * mass) + (s * t) * dec.laplacian(m, "cotan")).tocsc())
        self._twist = None
        self._vec_twisted = None
        if torsion_potential is not None:
            u = per_element(torsion_potential, m.nV, "torsion potential", "vertex")
            self._twist = np.exp(1j * u)
        elif torsion is not None:
            beta = per_element(torsion, m.nE, "torsion (primal 1-form β)", "edge")
            Lt, _ = lap.connection_laplacian(m, n=1, on="vertices", torsion=beta)
            self._vec_twisted = ComplexSolver((sp.diags(s * mass) + (s * t) * Lt).tocsc())
        # edge data: cotan weights, lengths and rescaled polar angles at both ends
        self._w = dec.star1_diagonal(m, "cotan")
        self._th_ij, self._th_ji = lap.vertex_edge_angles(m)
        self._ell = m.edge_lengths

    @staticmethod
    def _source_index(mesh, source) -> int:
        if isinstance(source, (bool, np.bool_)) or not isinstance(source, (int, np.integer)):
            raise InputError(f"source must be a vertex index (an integer), got {source!r}")
        s = int(source)
        if not 0 <= s < mesh.nV:
            raise InputError(f"source vertex {s} is out of range: the mesh has {mesh.nV} vertices "
                             f"(0..{mesh.nV - 1})")
        return s

    def _source(self, source) -> int:
        return self._source_index(self.mesh, source)

    def parallel_section(self, source, unreachable: str = "raise") -> np.ndarray:
        """(nV,) unit complex: the source's X axis transported to every vertex (with the torsion);
        ``unreachable`` as in :meth:`log_map`."""
        s = self._source(source)
        reach = reachable(self.mesh, s, unreachable, "parallel section")
        d = np.zeros(self.mesh.nV, complex)
        if self._twist is not None:
            d[s] = np.conj(self._twist[s])
            H = self._twist * self._vec.solve(d)
        else:
            d[s] = 1.0
            H = (self._vec if self._vec_twisted is None else self._vec_twisted).solve(d)
        with np.errstate(invalid="ignore", divide="ignore"):
            return mark_unreachable(H / np.abs(H), reach)

    def log_map(self, source, return_parts: bool = False, unreachable: str = "raise"):
        """(nV, 2) log map from ``source`` in the source's tangent frame (module docstring).
        Vertices off the source's component: ``unreachable="raise"`` (default) refuses with an
        InputError, ``"nan"`` gives NaN there (:mod:`torsion.heat.reach`).
        ``return_parts=True``: a dict with ``log``, ``distance``, the development ``position`` =
        p / w (complex, vertex frames), ``homogeneous`` w and the parallel section ``horizontal`` H."""
        m = self.mesh
        s = self._source(source)
        reach = reachable(m, s, unreachable, "affine log map")
        delta = np.zeros(m.nV)
        delta[s] = 1.0
        w = self._sca.solve(delta)                            # any positive scale: p / w does not see it
        i, j = m.E.T
        c = -self.t * self._w * self._ell
        bi = c * np.exp(1j * self._th_ij) * w[j]                # the edge's term in row i
        bj = c * np.exp(1j * self._th_ji) * w[i]                # and in row j
        idx = np.concatenate([i, j])
        val = np.concatenate([bi, bj])
        b = (np.bincount(idx, weights=val.real, minlength=m.nV)
             + 1j * np.bincount(idx, weights=val.imag, minlength=m.nV))
        p = self._vec.solve(self._scale * b)
        reach = m.vertex_components == m.vertex_components[s]
        with np.errstate(invalid="ignore", divide="ignore"):
            pos = np.where(reach, p / w, complex(np.nan, np.nan))
        H = self.parallel_section(s, unreachable="nan")
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(reach, pos / H, complex(np.nan, np.nan))
        z[s] = 0.0
        out = mark_unreachable(np.stack([z.real, z.imag], axis=1), reach)
        bad = ~np.isfinite(out).all(axis=1) if reach is None else ~np.isfinite(out).all(axis=1) & reach
        if bad.any():
            v = int(np.flatnonzero(bad)[0])
            raise SolverError(f"affine log map from vertex {s}: the heat kernel underflows at {int(bad.sum())} "
                              f"vertices (first: vertex {v}); use a larger heat time (t or t_coef)",
                              kind="underflow", row=v)
        if return_parts:
            return {"log": out, "distance": np.abs(z), "position": pos, "homogeneous": w, "horizontal": H}
        return out


def affine_log_map(V, F=None, source: int = 0, torsion_potential=None, torsion=None, t=None,
                   unreachable: str = "raise"):
    """(nV, 2) log map from vertex ``source`` by the affine heat method's local strategy
    (:class:`AffineLogMap`; potpourri3d's ``compute_log_map(v, strategy="AffineLocal")``).
    For many sources keep an :class:`AffineLogMap`.  ``unreachable``: :meth:`AffineLogMap.log_map`."""
    mesh = as_mesh(V, F)
    reachable(mesh, AffineLogMap._source_index(mesh, source), unreachable, "affine log map")   # before set-up
    return AffineLogMap(mesh, t=t, torsion_potential=torsion_potential,
                        torsion=torsion).log_map(source, unreachable=unreachable)
