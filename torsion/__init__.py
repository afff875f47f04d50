"""torsion — torsion control over discrete connections on triangle meshes.

Implements Braune, Gillespie, Tong & Desbrun, "Discrete Torsion of Connection Forms on
Simplicial Meshes", ACM TOG 44(4), 2025.  Conventions: see :mod:`torsion.mesh` (orientation,
edges, frames) and :mod:`torsion.connection` (sign of α, holonomy).

Plain-array entry points take ``(V, F)`` (or a :class:`Mesh` as first argument) and return
per-edge / per-face / per-vertex numpy arrays; per-edge arrays are in the order and orientation
of :func:`edges`.  The accuracy studies and the Dask batch runner live in
:mod:`torsion.studies` and :mod:`torsion.batch` (optional dependencies: ``pip install -e .[batch]``).
"""
import os as _os

# libigl's parallel_for starts fresh threads on every call above ~1k elements (edge lengths,
# angles): on a busy 2-core machine that cost a mean 0.93 ms and a 90th percentile of 3.8 ms
# per call at 1.3k faces, against 0.013 ms on one thread; on the largest meshes the set-up is the
# factorisations', not libigl's.  libigl reads IGL_NUM_THREADS once, at its first parallel call;
# a value the user has set is kept (docs/speed.md, "Solver backend": nothing starts a thread).
_os.environ.setdefault("IGL_NUM_THREADS", "1")

# glibc's malloc hands every freed NumPy temporary above ~128 KiB back to the system, and the next
# call faults the pages in again (~3–6 µs a page in a VM): keep them (torsion.allocator;
# TORSION_MALLOC_TUNING=0 or the user's own MALLOC_* settings leave malloc alone).
from . import allocator as _allocator

_allocator.tune()

from .errors import TorsionError, MeshError, InputError, SolverError
from .mesh import Mesh, load_mesh, as_mesh, edges, TorsionWarning
from .connection import Connection, hinge, levi_civita, torsion, vertex_holonomy, wrap_angle
from .dec import dual_quantities, d0, d1, star0, star1, star2
from .hodge import (hodge_decomposition, harmonic_basis, add_exact, add_coexact, add_harmonic,
                    exact_form, coexact_form, norm2)
from .cycles import generators
from .trivial import (trivial_connection, TrivialConnectionSolver, TrivialConnection,
                      poincare_hopf_singularities)
from .fields import (parallel_field, parallel_field_angles, field_indices, connection_indices,
                     face_vectors, face_angles)
from .laplacian import connection_laplacian, vertex_tangent_basis
from .optimal import smoothest_field, optimal_field
from .heat import (log_map, transport_tangent_vector, transport_tangent_vectors, extend_scalar,
                   geodesic_distance, VectorHeatSolver)
from .stripes import stripe_pattern
from .shape_operator import principal_curvatures
from .aligned import aligned_field, AlignedField
from .affine_heat import affine_log_map, AffineLogMap
from .intrinsic import intrinsic_delaunay, IntrinsicTriangulation, IntrinsicForm
from .param import parametrize, Parametrization

__version__ = "0.1.0"
