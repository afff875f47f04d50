"""Vertices a heat query from a source cannot reach: the ``unreachable=`` policy.

Heat flow, transport, geodesic distance and the log map from a source vertex are defined on the
source's connected component only: a vertex on another component has no path to the source,
hence no distance, no transported vector, no log-map coordinates.  Every query of
:mod:`torsion.heat` (and :mod:`torsion.affine_heat`) that gives one value per vertex calls
:func:`reachable` first, with its ``unreachable`` keyword:

* ``"raise"`` (the default): an :class:`~torsion.errors.InputError` when some vertex is on a
  component without a source, naming how many vertices on how many other components, and the
  two ways to get them — ``unreachable="nan"`` or one component alone (``mesh.component(i)``);
* ``"nan"``: those vertices get NaN — the **only** NaN the library ever returns on purpose.
  Everything else is finite or an error (:func:`mark_unreachable` sets exactly those rows).

On a connected mesh (or when the sources cover every component) both return ``None`` and
nothing is checked or masked.  Multi-source queries pass every source: the union of their
components is reached.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..mesh import Mesh

__all__ = ["UNREACHABLE", "reachable", "mark_unreachable"]

UNREACHABLE = ("raise", "nan")


def reachable(mesh: Mesh, sources, unreachable: str = "raise", what: str = "log map"):
    """(nV,) bool mask of the vertices on a component of ``sources`` (an int or a sequence of
    validated vertex indices), or ``None`` when every vertex is reachable.

    With ``unreachable="raise"`` a mask is never returned: an :class:`InputError` is raised
    instead (module docstring); ``what`` names the query in that message."""
    if not isinstance(unreachable, str) or unreachable not in UNREACHABLE:
        raise InputError(f"unreachable must be one of {', '.join(map(repr, UNREACHABLE))}, got {unreachable!r}")
    if mesh.n_components == 1:
        return None
    comp = mesh.vertex_components
    src = np.atleast_1d(np.asarray(sources, dtype=np.int64))
    hit = np.zeros(mesh.n_components, bool)
    hit[comp[src]] = True
    if hit.all():
        return None
    reach = hit[comp]
    if unreachable == "raise":
        n_off, k_off = int((~reach).sum()), int((~hit).sum())
        own = sorted({int(c) for c in comp[src]})
        one = own[0]
        here = (f"vertex {int(src[0])}" if src.size == 1 else f"{src.size} sources") + \
               f" (component {', '.join(map(str, own))})"
        raise InputError(f"{what} from {here}: {n_off} vertices on {k_off} other connected "
                         f"component{'s' if k_off != 1 else ''} are not reachable (no path on the surface); "
                         f"pass unreachable=\"nan\" to get NaN there, or run on one component: "
                         f"mesh.component({one}) (mesh.vertex_components labels the vertices)")
    return reach


def mark_unreachable(values: np.ndarray, reach) -> np.ndarray:
    """``values`` (one row per vertex, any trailing shape) with NaN on the rows off ``reach``
    (unchanged when ``reach`` is None; complex values get NaN in both parts).  ``reach`` may
    also have one column per field: (nV, k) for values (nV, k, …).  Returns a float or complex
    array."""
    if reach is None:
        return values
    out = np.array(values, dtype=np.result_type(values, np.float64), copy=True)
    out[~reach] = complex(np.nan, np.nan) if np.iscomplexobj(out) else np.nan
    return out
