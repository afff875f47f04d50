"""The result of an n-direction field solve: :class:`OptimalField`.

Both the smoothest field (:func:`torsion.optimal.optimal_field`, an eigenproblem) and the
aligned / constrained field (:func:`torsion.aligned.aligned_field`, one linear solve; its result
:class:`torsion.aligned.AlignedField` is a subclass) return one, so that callers need not care
which was solved: the power representation ``u`` (one complex number per face or vertex in the
local frames, u = z^n), its energy, the connection Laplacian (L, M) it was computed with, the
3D directions and the singularities.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import laplacian as lap
from .fields import field_index_values, vertex_field_index_values
from .mesh import Mesh

__all__ = ["OptimalField"]


@dataclass
class OptimalField:
    """Result of :func:`torsion.optimal_field` (and, as :class:`torsion.aligned.AlignedField`,
    of its ``align=`` / ``constraints=`` forms).

    ``u``: power representation (complex, one per face or vertex); for the smoothest field
    uᴴ M u = 1 on each connected component and ``eigenvalue`` (one per component) = ``energy``
    = uᴴ L u per component; for an aligned field ``eigenvalue`` is the Rayleigh quotient
    uᴴ L u / uᴴ M u per component.  ``info``: how it was solved (solver, iterations, residual,
    converged, …; ``torsion`` for vertex fields, which :meth:`singularities` needs).

    A face field solved on an intrinsic Delaunay triangulation (the default for faces) has ``u``,
    :attr:`vectors` and :meth:`singularities` on the input faces, while ``L``, ``M``,
    ``eigenvalue``, ``energy`` and :attr:`unit_energy` are those of the solve on the intrinsic
    faces: ``info["intrinsic_result"]`` is that field (``L @ u`` mixes the two: use it there).
    """

    mesh: Mesh
    on: str
    n: int
    u: np.ndarray
    eigenvalue: np.ndarray
    energy: np.ndarray
    L: sp.csr_matrix = field(repr=False)
    M: sp.dia_matrix = field(repr=False)
    info: dict = field(repr=False)

    @property
    def z(self) -> np.ndarray:
        """Unit representative e^{i arg(u)/n} in the local frames (the others: × e^{2πik/n})."""
        return np.exp(1j * np.angle(self.u) / self.n)

    @property
    def vectors(self) -> np.ndarray:
        """Unit tangent vectors in 3D (one representative direction per element)."""
        if self.on == "faces":
            return lap.face_vectors_to_3d(self.mesh, self.z)
        return lap.vertex_vectors_to_3d(self.mesh, self.z)

    def directions(self) -> np.ndarray:
        """All n directions, shape (N, n, 3)."""
        zs = self.z[:, None] * np.exp(2j * np.pi * np.arange(self.n) / self.n)[None, :]
        to3 = lap.face_vectors_to_3d if self.on == "faces" else lap.vertex_vectors_to_3d
        return np.stack([to3(self.mesh, zs[:, k]) for k in range(self.n)], axis=1)

    def singularities(self) -> dict:
        """{element: k} with index k/n ≠ 0: interior vertices for face fields
        (:func:`torsion.fields.field_index_values`), faces for vertex fields
        (:func:`torsion.fields.vertex_field_index_values`, with the field's own torsion)."""
        if self.on == "faces":
            k = field_index_values(self.mesh, np.angle(self.u) / self.n, n=self.n)
        else:
            k = vertex_field_index_values(self.mesh, self.u, self.n, torsion=self.info.get("torsion"))
        kk = np.where(np.isfinite(k), np.round(k), 0).astype(np.int64)
        return {int(i): int(kk[i]) for i in np.flatnonzero(kk)}

    @property
    def unit_energy(self) -> float:
        """Energy uᴴ L u of the normalised field u/|u| divided by its mass (Σ area): a smoothness
        number that does not reward small |u| near singularities (of the solve on the intrinsic
        faces for a field solved there: L lives on them)."""
        inner = self.info.get("intrinsic_result")
        if inner is not None:
            return inner.unit_energy
        un = np.exp(1j * np.angle(self.u))
        return lap.field_energy(self.L, un, self.M)

    @property
    def converged(self) -> bool:
        return bool(self.info.get("converged", True))
