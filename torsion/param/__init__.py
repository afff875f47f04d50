"""Parametrizations and quad meshes: from a cross field, through its torsion, to a seamless and an
integer-grid map, and the quad mesh of its integer isolines (PARAM.md; issue 19).

Modules (one concept each): :mod:`.crossfield` (the integrable cross field and its torsion),
:mod:`.cones` (default cones), :mod:`.scale` (the log-scale from the torsion), :mod:`.cut` (cut
graph, combing, wedges, arcs), :mod:`.grid` (quarter turns, face Jacobians), :mod:`.seamless`
(the seamless least-squares map), :mod:`.integer` (integer lattice and greedy rounding),
:mod:`.stats` (flips, distortion, residuals), :mod:`.parametrization` (:func:`parametrize` and
:class:`Parametrization`); quad extraction in :mod:`torsion.param.quads`.
"""

from .parametrization import Parametrization, Transitions, parametrize

__all__ = ["Parametrization", "Transitions", "parametrize"]
