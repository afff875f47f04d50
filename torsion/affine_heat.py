"""Log map by the affine heat method, local variant (Soliman & Sharp 2025; geometry-central's
``computeLogMap`` strategy "AffineLocal"), with torsion — the phase-1 names of what is now
``VectorHeatSolver.log_map(source, strategy="affine_local")``.

The method, its block-triangular structure (one scalar heat solve, one vector heat solve and the
parallel section, on the vector heat solver's own factorisations), the torsion twist and its
accuracy are described in :mod:`torsion.heat.affine`; the choice of the default log-map strategy
in :mod:`torsion.heat.toolbox`.  :class:`AffineLogMap` and :func:`affine_log_map` are kept for
callers of 0.1's phase 1: they hold a :class:`~torsion.heat.VectorHeatSolver` and ask it for
the ``"affine_local"`` strategy, so that nothing is factored twice.
"""

from __future__ import annotations

import numpy as np

from ._checks import check_index
from .heat import VectorHeatSolver
from .heat.reach import reachable
from .mesh import as_mesh

__all__ = ["AffineLogMap", "affine_log_map"]


class AffineLogMap:
    """Affine-heat (local) log map on one mesh: factor once, then three solves per source.

    Parameters: ``mesh`` (a :class:`~torsion.mesh.Mesh` or ``(V, F)``), heat time ``t`` (default
    ``t_coef`` × mean edge length²), ``torsion_potential`` u (β = d0 u, a gauge change) or
    ``torsion`` (any primal 1-form β), exclusive.  ``solver`` is the
    :class:`~torsion.heat.VectorHeatSolver` that holds the factorisations (share it with other
    queries: ``solver.log_map(s, strategy=...)``, ``solver.transport(...)``, …); ``intrinsic``
    as in that solver (default: on the intrinsic Delaunay triangulation, input frames).
    """

    def __init__(self, mesh, t=None, t_coef: float = 1.0, torsion_potential=None, torsion=None, intrinsic=True):
        if isinstance(mesh, tuple) and len(mesh) == 2:
            mesh = as_mesh(*mesh)
        self.solver = VectorHeatSolver(as_mesh(mesh), t=t, t_coef=t_coef, torsion_potential=torsion_potential,
                                       torsion=torsion, intrinsic=intrinsic)
        self.mesh = self.solver.input_mesh
        self.t = self.solver.t

    def parallel_section(self, source, unreachable: str = "raise") -> np.ndarray:
        """(nV,) unit complex: the source's X axis transported to every vertex (with the torsion);
        ``unreachable`` as in :meth:`log_map`."""
        reachable(self.mesh, check_index(source, self.mesh.nV, "source vertex"), unreachable, "parallel section")
        return self.solver.transport(source, 1.0 + 0j, unreachable="nan")

    def log_map(self, source, return_parts: bool = False, unreachable: str = "raise"):
        """(nV, 2) log map from ``source`` in the source's tangent frame (:mod:`torsion.heat.affine`).
        ``return_parts=True``: a dict with ``log``, ``distance``, the development ``position`` =
        p / w (complex, vertex frames), ``homogeneous`` w and the parallel section ``horizontal`` H.
        ``unreachable``: vertices off the source's component (:mod:`torsion.heat.reach`)."""
        return self.solver.log_map(source, strategy="affine_local", return_parts=return_parts,
                                   unreachable=unreachable)


def affine_log_map(V, F=None, source: int = 0, torsion_potential=None, torsion=None, t=None,
                   unreachable: str = "raise", intrinsic=True):
    """(nV, 2) log map from vertex ``source`` by the affine heat method's local strategy
    (potpourri3d's ``compute_log_map(v, strategy="AffineLocal")``) — the same as
    ``torsion.log_map(V, F, source, strategy="affine_local")``.  ``unreachable``:
    :meth:`AffineLogMap.log_map` (checked before any set-up); ``intrinsic``: :class:`AffineLogMap`."""
    mesh = as_mesh(V, F)
    reachable(mesh, check_index(source, mesh.nV, "source vertex"), unreachable, "affine log map")   # before set-up
    return AffineLogMap(mesh, t=t, torsion_potential=torsion_potential, torsion=torsion,
                        intrinsic=intrinsic).log_map(source, unreachable=unreachable)
