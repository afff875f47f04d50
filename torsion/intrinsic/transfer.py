"""Moving results between an input mesh and its intrinsic Delaunay triangulation.

Both triangulations share the surface and the input's vertices (a boundary-refined
triangulation, ``refine_boundary=True``, has more: the inserted boundary vertices come after the
input's, :attr:`IntrinsicTriangulation.n_inserted`), so

* **scalars on vertices** are the same arrays (the input's rows ``[:input.nV]``; on inserted
  vertices a vertex scalar of the input is its linear interpolant along the input boundary edge,
  :func:`vertex_values_from_input`);
* **vertex tangent vectors** differ by one rotation per vertex (the input's rescaled polar angle
  ψ_i of the intrinsic reference direction, :attr:`IntrinsicTriangulation.vertex_rotation`): in
  the power representation u = zⁿ of an n-direction field, u_input = u_intrinsic · e^{inψ_i},
  exactly; a vertex operator conjugates the same way, L_input = D L_intrinsic Dᴴ with
  D = diag(e^{inψ}) (:func:`torsion.laplacian.primal_edge_terms` with ``intrinsic=``); inserted
  vertices have no input tangent space, so vertex fields stay on unrefined triangulations;
* **face fields** are moved through points: an input face takes the value of the intrinsic
  face that contains its barycentre, turned from that face's frame into its own by the
  rotation the trace measured there (:meth:`IntrinsicTriangulation.locate`): u_input =
  u_intrinsic · e^{−in·rotation}; the reverse (targets, constraints) locates the intrinsic faces'
  barycentres on the input;
* **1-forms on edges** live on the edges of one triangulation: a vertex potential carries over
  exactly (β = d0 u on either), a general primal 1-form is integrated along the traced paths
  (:meth:`IntrinsicTriangulation.edge_form_from_input`), and per-edge results of the intrinsic
  triangulation are returned with it (:class:`IntrinsicForm`).

The triangulation of a mesh is built once and cached on it (:func:`triangulation_of`; the
boundary-refined one apart, and it *is* the unrefined one when no boundary edge needed a split).

Which operators refine (docs/intrinsic.md, "Boundary refinement"): the edge-based ones with
``intrinsic=True`` — η and α^LC (:func:`torsion.connection.hinge`, ``levi_civita``) and the
``connections`` app — compute on the boundary-refined triangulation (:data:`EDGES_REFINE_BOUNDARY`),
so that no circumcentric dual edge area is negative, boundary edges included, and the face fields
(:func:`resolve_faces`, :data:`FACES_REFINE_BOUNDARY`: their cotan ⋆1 stays positive); the
vertex-based heat toolbox, vertex fields and trivial connections keep the unrefined one.
"""

from __future__ import annotations

from typing import NamedTuple

import weakref

import numpy as np

from ..errors import InputError
from ..mesh import Mesh, as_mesh
from .triangulation import IntrinsicTriangulation, Located

__all__ = ["IntrinsicForm", "triangulation_of", "resolve", "resolve_faces", "unpack", "default_intrinsic", "FACE_FIELDS_INTRINSIC", "face_field_to_input", "face_field_from_input",
           "vertex_field_to_input", "vertex_field_from_input",
           "face_points_to_intrinsic", "primal_form_from_input", "vertex_values_from_input", "face_values_from_input",
           "boundary_loops_to_intrinsic"]


class IntrinsicForm(NamedTuple):
    """A per-edge array (a connection, a dual or primal 1-form) on the edges of ``triangulation``
    (order and orientation of ``triangulation.mesh.E``), as returned by the edge-based functions
    with ``intrinsic=True``; pass it back to the functions that take a connection or a 1-form
    (``parallel_field``, ``connection_indices``, ``hodge_decomposition``, …) and they compute on
    the same triangulation and return fields on the input mesh."""
    form: np.ndarray
    triangulation: IntrinsicTriangulation


def triangulation_of(mesh: Mesh, refine_boundary: bool = False) -> IntrinsicTriangulation:
    """The intrinsic Delaunay triangulation of ``mesh`` (mollified, with signposts), built on
    first use and reused while it lives; ``refine_boundary``: its boundary-refined version
    (:mod:`torsion.intrinsic.refine`), cached apart — the same object as the unrefined one when
    no boundary edge is opposite an obtuse angle.

    Ownership (no reference cycle, so ``del`` frees a mesh at once): a triangulation holds its
    input mesh; the mesh holds only weak references to its triangulations; the triangulations
    of the one mesh triangulated last are also held here (:data:`_LAST`), so that a sequence
    of calls on one mesh builds them once."""
    mesh = as_mesh(mesh)
    T = _cached(mesh, "_intrinsic_delaunay")
    if T is None:
        T = _cache(mesh, "_intrinsic_delaunay", IntrinsicTriangulation(mesh))
    if refine_boundary:
        R = _cached(mesh, "_intrinsic_delaunay_refined")
        if R is None:
            R = _cache(mesh, "_intrinsic_delaunay_refined",
                       T if not T.needs_boundary_refinement else IntrinsicTriangulation(mesh, refine_boundary=True))
        _keep(R)
    _keep(T)
    return R if refine_boundary else T


#: the triangulations of the mesh triangulated last (strong references: at most that one mesh
#: and its triangulations stay alive after the caller lets them go)
_LAST: list = []


def _cached(mesh: Mesh, key: str):
    ref = mesh.__dict__.get(key)
    return None if ref is None else ref()


def _cache(mesh: Mesh, key: str, T: IntrinsicTriangulation) -> IntrinsicTriangulation:
    mesh.__dict__[key] = weakref.ref(T)
    return T


def _keep(T: IntrinsicTriangulation) -> None:
    if _LAST and _LAST[0].input is not T.input:
        _LAST.clear()
    if not any(t is T for t in _LAST):
        _LAST.append(T)


#: ``intrinsic=True`` of the edge-based operators (η, α^LC, the ``connections`` app) means the
#: boundary-refined triangulation (no negative circumcentric dual edge area, boundary included)
EDGES_REFINE_BOUNDARY = True


#: the default of ``intrinsic=`` for face fields (smoothest, aligned, constrained; vertex-based
#: operators default to True, as potpourri3d's), chosen by measurement (docs/intrinsic.md, "The
#: face default"): on meshes with obtuse triangles the input's cotan star is not positive, the
#: face Laplacian falls back to the barycentric star and its smallest eigenvalue stalls ~5% from
#: the smooth one; on the intrinsic Delaunay triangulation it converges at second order.
#: Trivial connections keep ``intrinsic=False`` (their per-edge result lives on one triangulation).
FACE_FIELDS_INTRINSIC = True


def default_intrinsic(on: str, alpha=None, torsion=None) -> bool:
    """The default of ``intrinsic=`` for a field or Laplacian ``on`` faces or vertices: vertices
    compute on the intrinsic Delaunay triangulation unless a transport override ``alpha`` (which
    lives on the input edges) is given; faces follow :data:`FACE_FIELDS_INTRINSIC` unless
    ``alpha`` or ``torsion`` is a dual 1-form on the input's edges (it does not carry over to the
    intrinsic edges; an :class:`IntrinsicForm` does)."""
    if on == "vertices":
        return alpha is None
    on_input = [x for x in (alpha, torsion) if x is not None and not isinstance(x, IntrinsicForm)]
    return FACE_FIELDS_INTRINSIC and not on_input


def resolve(mesh: Mesh, intrinsic, refine_boundary: bool = False) -> IntrinsicTriangulation | None:
    """``intrinsic``: False/None → None; True → :func:`triangulation_of` (mesh, refine_boundary); an
    :class:`IntrinsicTriangulation` of this mesh → itself (anything else: InputError)."""
    if intrinsic is None or intrinsic is False:
        return None
    if intrinsic is True:
        return triangulation_of(mesh, refine_boundary)
    if isinstance(intrinsic, IntrinsicTriangulation):
        if intrinsic.input is not mesh:
            raise InputError("intrinsic= is the intrinsic triangulation of another mesh")
        return intrinsic
    raise InputError(f"intrinsic must be True, False or an IntrinsicTriangulation, got {intrinsic!r}")


#: ``intrinsic=True`` of the face fields (and their default) means the boundary-refined
#: triangulation: on the unrefined one a boundary edge opposite an obtuse angle has a negative
#: cotan weight, so ``star="auto"`` falls back to the barycentric ⋆1 for the whole face Laplacian
#: (airplane, mountain), the operator the face default was chosen to avoid (docs/intrinsic.md)
FACES_REFINE_BOUNDARY = True


def resolve_faces(mesh: Mesh, intrinsic, alpha=None, torsion=None) -> IntrinsicTriangulation | None:
    """The triangulation a face field computes on: ``intrinsic`` None → :func:`default_intrinsic`;
    True → the triangulation of an :class:`IntrinsicForm` ``alpha`` / ``torsion`` when one is given,
    else :func:`triangulation_of` (mesh, :data:`FACES_REFINE_BOUNDARY`); otherwise :func:`resolve`."""
    if intrinsic is None:
        intrinsic = default_intrinsic("faces", alpha, torsion)
    if intrinsic is True:
        forms = [x for x in (alpha, torsion) if isinstance(x, IntrinsicForm)]
        if forms:
            return forms[0].triangulation
        return resolve(mesh, True, refine_boundary=FACES_REFINE_BOUNDARY)
    return resolve(mesh, intrinsic)


def unpack(mesh: Mesh, form):
    """(compute mesh, array, triangulation or None) for a connection / 1-form argument: an
    :class:`IntrinsicForm` computes on its triangulation (of this mesh), anything else on ``mesh``."""
    if not isinstance(form, IntrinsicForm):
        return mesh, form, None
    T = form.triangulation
    m = T.input
    if m is not mesh and not (m.nF == mesh.nF and m.nV == mesh.nV and np.array_equal(m.F, mesh.F)):
        raise InputError("this IntrinsicForm lives on the intrinsic triangulation of another mesh")
    return T.mesh, form.form, T


def _power(n: int, angle: np.ndarray) -> np.ndarray:
    return np.exp(1j * n * angle)


def _located(T: IntrinsicTriangulation, key: str, fn):
    c = T.__dict__.setdefault("_transfer_cache", {})
    if key not in c and T.n_flips == 0 and np.array_equal(T.F, T.input.F):
        # nothing flipped: face f is input face f, same corners, same first edge (no trace needed)
        nF = T.nF
        c[key] = Located(np.arange(nF), np.full((nF, 3), 1.0 / 3.0), np.zeros(nF), np.ones(nF, bool))
    if key not in c:
        loc = fn()
        if not np.all(loc.ok):
            bad = int(np.flatnonzero(~loc.ok)[0])
            raise InputError(f"face {bad}: its barycentre could not be traced across the other triangulation")
        c[key] = loc
    return c[key]


def _input_barycentres(T):
    m = T.input
    return _located(T, "input->intrinsic", lambda: T.locate(np.arange(m.nF), np.full((m.nF, 3), 1 / 3)))


def _intrinsic_barycentres(T):
    return _located(T, "intrinsic->input", lambda: T.locate_on_input(np.arange(T.nF), np.full((T.nF, 3), 1 / 3)))


def face_field_to_input(T: IntrinsicTriangulation, u, n: int = 1) -> np.ndarray:
    """(nF_input,) complex: per-face values u (power representation, intrinsic face frames) at the
    input faces' barycentres, in the input face frames."""
    loc = _input_barycentres(T)
    u = np.asarray(u, dtype=complex)
    return u[loc.face] * _power(n, -loc.rotation)


def face_field_from_input(T: IntrinsicTriangulation, u, n: int = 1) -> np.ndarray:
    """(nF_intrinsic,) complex: per-input-face values u (power representation, input frames) at
    the intrinsic faces' barycentres, in the intrinsic face frames."""
    loc = _intrinsic_barycentres(T)          # rotation: intrinsic frame → input frame
    u = np.asarray(u, dtype=complex)
    return u[loc.face] * _power(n, -loc.rotation)


def face_values_from_input(T: IntrinsicTriangulation, f) -> np.ndarray:
    """(nF_intrinsic,) a scalar per input face sampled at the intrinsic faces' barycentres (a
    face potential, a weight): piecewise constant, so exact only where f is constant."""
    return np.asarray(f)[_intrinsic_barycentres(T).face]


def boundary_loops_to_intrinsic(T: IntrinsicTriangulation) -> np.ndarray:
    """(loops,) the index in ``T.mesh.boundary_loops`` of each of ``T.input.boundary_loops``:
    boundary edges are never flipped, so the loops are the same vertex cycles, maybe in
    another order."""
    of = np.full(T.nV, -1, np.int64)
    for k, loop in enumerate(T.mesh.boundary_loops):
        of[loop] = k
    return np.array([of[loop[0]] for loop in T.input.boundary_loops], np.int64)


def face_points_to_intrinsic(T: IntrinsicTriangulation, faces):
    """(intrinsic face, rotation) of the barycentres of the input ``faces``: a tangent angle in
    the input face's frame plus rotation is its angle in the intrinsic face's frame."""
    loc = _input_barycentres(T)
    f = np.asarray(faces, np.int64)
    return loc.face[f], loc.rotation[f]


def vertex_field_to_input(T: IntrinsicTriangulation, u, n: int = 1) -> np.ndarray:
    """u · e^{inψ} per vertex: intrinsic vertex tangent coordinates (power n) → the input's (the
    input vertices' rows of u)."""
    u = np.asarray(u, dtype=complex)[:T.input.nV]
    r = _power(n, T.vertex_rotation)
    return u * (r if u.ndim == 1 else r[:, None])


def vertex_field_from_input(T: IntrinsicTriangulation, u, n: int = 1) -> np.ndarray:
    """The inverse of :func:`vertex_field_to_input` (InputError on a refined triangulation)."""
    if T.refined:
        raise InputError("vertex fields do not move onto a boundary-refined triangulation (its inserted "
                         "vertices have no input tangent space): use the unrefined one")
    u = np.asarray(u, dtype=complex)
    r = _power(n, -T.vertex_rotation)
    return u * (r if u.ndim == 1 else r[:, None])


def vertex_values_from_input(T: IntrinsicTriangulation, u) -> np.ndarray:
    """(T.nV, ...) a vertex scalar of the input on the triangulation's vertices: the same values,
    then at each inserted vertex the linear interpolant along its input boundary edge (so
    ``d0`` of it on T is :meth:`~IntrinsicTriangulation.edge_form_from_input` of the input's d0 u)."""
    u = np.asarray(u)
    E = T.input.E[T.inserted_edge]
    t = T.inserted_t.reshape((-1,) + (1,) * (u.ndim - 1))
    return np.concatenate([u, u[E[:, 0]] * (1.0 - t) + u[E[:, 1]] * t])


def primal_form_from_input(T: IntrinsicTriangulation, beta) -> np.ndarray:
    """A primal 1-form on the input edges → the intrinsic edges (Whitney integral along the
    traced paths; exact for d0 u): :meth:`IntrinsicTriangulation.edge_form_from_input`."""
    return T.edge_form_from_input(beta)
