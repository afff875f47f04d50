"""Intrinsic triangulations: mollification, intrinsic Delaunay flips with signposts, and the
correspondence between the intrinsic triangulation and its input surface.

``torsion.intrinsic_delaunay(V, F=None, mollify=True)`` → :class:`IntrinsicTriangulation`
(Sharp, Soliman & Crane 2019, "Navigating intrinsic triangulations"; Sharp & Crane 2020,
intrinsic mollification).  Its ``.mesh`` is a metric-only :class:`~torsion.mesh.Mesh` on the
input's vertices that every operator of the library accepts.

Modules (one concept each): ``lengths`` (half-angle tangents, cotangents and face layouts from
edge lengths, Kahan's stable formulas; the angles are :mod:`torsion.metric`'s), ``mollify``, ``halfedges`` (the Δ-complex as flat halfedge arrays), ``signposts``
(polar angles around vertices, reference halfedges, corner look-up), ``flips`` (vectorised
Delaunay flip rounds), ``trace`` (tracing straight lines over a triangulation, many at once),
``triangulation`` (:class:`IntrinsicTriangulation`, the public entry point), ``transfer``
(moving fields, operators and forms between the input and its triangulation, the cached
:func:`triangulation_of` and :class:`IntrinsicForm` behind every ``intrinsic=`` argument).
See docs/intrinsic.md for the conventions.
"""

from .flips import DELAUNAY_TOL
from .mollify import mollify_lengths
from .triangulation import IntrinsicTriangulation, Located, TracedEdges, intrinsic_delaunay
from .transfer import IntrinsicForm, triangulation_of

__all__ = ["intrinsic_delaunay", "IntrinsicTriangulation", "TracedEdges", "Located", "mollify_lengths",
           "DELAUNAY_TOL", "IntrinsicForm", "triangulation_of"]
