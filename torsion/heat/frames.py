"""The heat toolbox on the intrinsic Delaunay triangulation, answered in the input's tangent bases.

:class:`VectorHeatSolver(mesh, intrinsic=True) <torsion.heat.VectorHeatSolver>` (the default, as
potpourri3d's ``use_intrinsic_delaunay=True``) keeps the input mesh as ``input_mesh`` and computes
on ``mesh`` = T.mesh, the metric-only mesh of the intrinsic Delaunay triangulation T of the input
(:func:`torsion.intrinsic.transfer.triangulation_of`, cached on the input; mollified, every cotan
weight ≥ 0).  Both triangulations have the same vertices, so

* **vertex scalars** (geodesic distance, ``extend_scalar``, the heat-method ``u``, a torsion
  potential u) are the same arrays: exact;
* **vertex tangent vectors** differ by one rotation per vertex, e^{iψ_i} = e^{i·T.vertex_rotation}
  (intrinsic coordinates → the input's, exact: both use the rescaled polar angle of the same
  vertex angle sum Θ_i; :func:`torsion.intrinsic.transfer.vertex_field_to_input`).  A transported
  field Z and the parts ``radial``, ``horizontal``, ``position`` turn per vertex,
  Z_input(x) = e^{iψ_x} Z(x); a log map lives in its *source's* tangent plane and turns as a
  whole, log_input = e^{iψ_s} log, its polar ``angle`` by +ψ_s; a source vector given in the
  input's basis (complex, (2,), or (3,) projected onto the *input's* tangent plane) enters as
  e^{−iψ_s} z;
* **per-face parts** (the heat method's unit gradient) live on T's faces and are moved to the
  input's faces at their barycentres (:func:`torsion.intrinsic.transfer.face_field_to_input`;
  piecewise constant, not exact);
* **a torsion** β = d0 u given as a potential carries over exactly (the same u); a general
  primal 1-form β on the input edges is carried to T's edges by integrating its Whitney
  interpolant along each traced intrinsic edge (:meth:`IntrinsicTriangulation.edge_form_from_input`):
  exact for exact forms (d0 u) and on the edges that were not flipped, and it keeps the
  integral of β around every loop of input edges; otherwise it is the Whitney interpolant's
  line integral, first-order accurate for a smooth 1-form.

A mesh that is already intrinsic Delaunay gets T with no flip: the same faces, lengths and
frames (ψ = 0), so ``intrinsic=True`` and ``intrinsic=False`` agree to round-off.  A
metric-only input (``Mesh.from_lengths``) is flipped intrinsically like any other (its
triangulation's input is that mesh); only the 3-D outputs (``as_3d``, 3-vectors in) need positions.

:class:`InputFrames` is the mix-in of the solver that does the moving; the strategies and the
column cores (:mod:`.toolbox`, :mod:`.batched`, :mod:`.solver`) compute on ``mesh`` and know
nothing of it: every log map passes through ``_log_map_columns`` (one source or a chunk), every
transport through ``_transport_chunk`` or the multi-source blend, every source vector through
``_source_vector(s)`` — the points where this mix-in turns frames.
"""

from __future__ import annotations

import numpy as np

from .. import laplacian as lap
from ..intrinsic.transfer import face_field_to_input

__all__ = ["InputFrames", "VERTEX_FIELD_PARTS", "SOURCE_ANGLE_PARTS"]

#: log-map parts that are vertex tangent fields (each vertex in its own frame): turned per vertex
VERTEX_FIELD_PARTS = ("radial", "horizontal", "position")
#: log-map parts that are polar angles in the source's frame: + ψ_source
SOURCE_ANGLE_PARTS = ("angle",)


class InputFrames:
    """The input ↔ intrinsic moves of :class:`~torsion.heat.VectorHeatSolver` (module
    docstring).  ``self.intrinsic`` is the triangulation T computed on (None: the input itself,
    nothing moves)."""

    intrinsic = None

    # ------------------------------------------------------------------ the rotation
    def _input_turn(self):
        """(nV,) e^{iψ}: intrinsic vertex coordinates → the input's (None without T or when
        nothing was flipped and ψ = 0)."""
        T = self.intrinsic
        if T is None:
            return None
        r = self.__dict__.get("_turn")
        if r is None:
            psi = T.vertex_rotation
            r = self.__dict__["_turn"] = False if not np.any(psi) else np.exp(1j * psi)
        return None if r is False else r

    def fields_to_input(self, Z) -> np.ndarray:
        """Vertex tangent fields Z (nV,) or (nV, k), computed on ``mesh``, in the input's vertex
        frames: e^{iψ_x} Z(x) (identity without an intrinsic triangulation)."""
        r = self._input_turn()
        if r is None:
            return Z
        return Z * (r if np.ndim(Z) == 1 else r[:, None])

    def _source_turn(self, src):
        """(k,) e^{iψ_s} at the sources (None: identity).  A log map needs ψ at its sources only
        (:meth:`IntrinsicTriangulation.vertex_rotation_at`, no trace layout of the input)."""
        T = self.intrinsic
        if T is None:
            return None
        src = np.asarray(src, np.int64)
        if "_turn" in self.__dict__:
            r = self._input_turn()
            return None if r is None else r[src]
        psi = T.vertex_rotation_at(src)
        return np.exp(1j * psi) if np.any(psi) else None

    # ------------------------------------------------------------------ inputs
    def _input_basis(self):
        """(X, Y, N) of the *input* mesh's vertex tangent planes (3-D source vectors are
        projected there; :func:`torsion.laplacian.vertex_tangent_basis`)."""
        return lap.vertex_tangent_basis(self.input_mesh)

    def _vectors_from_input(self, src, z):
        """Source vectors z (k,) in the input's frames at ``src`` → the frames of ``mesh``."""
        r = self._source_turn(src)
        return z if r is None else z * np.conj(r)

    # ------------------------------------------------------------------ outputs
    def _log_map_columns(self, src, strategy, reach, parts: bool = False, *args, **kwargs) -> dict:
        """The column core of every log map (:meth:`HeatToolbox._log_map_columns`) with its
        results in the input's frames: ``z`` turned by e^{iψ_s} per column, the parts of
        :data:`SOURCE_ANGLE_PARTS` by +ψ_s, those of :data:`VERTEX_FIELD_PARTS` per vertex."""
        out = super()._log_map_columns(src, strategy, reach, parts, *args, **kwargs)
        if self.intrinsic is None:
            return out
        r = self._source_turn(src)
        if r is not None:
            out["z"] = out["z"] * r[None, :]
            psi = np.angle(r)
            for key in SOURCE_ANGLE_PARTS:
                if key in out:
                    a = out[key] + psi[None, :]
                    out[key] = np.angle(np.exp(1j * a))             # back into (−π, π]
        for key in VERTEX_FIELD_PARTS:                              # per vertex, whatever ψ at the sources
            if key in out:
                out[key] = self.fields_to_input(out[key])
        return out

    def _heat_parts_to_input(self, parts: dict) -> dict:
        """The heat method's parts with its per-face ``gradient`` moved to the input's faces
        (barycentres located on T, face frames turned) and ``intrinsic`` = T."""
        T = self.intrinsic
        if T is None:
            return parts
        parts = dict(parts, intrinsic=T)
        if "gradient" in parts:
            parts["gradient"] = face_field_to_input(T, parts["gradient"])
        return parts
