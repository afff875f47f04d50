"""Reading and writing files: the one I/O layer below everything that writes.

* :mod:`torsion.io.atomic` — every file goes through :func:`atomic_path` / :func:`atomic_write`
  (temporary file beside the target, fsync, rename), and is recorded for :func:`track_writes`;
* :mod:`torsion.io.meshes` — the mesh reading entry of the applications (:func:`read_mesh`:
  a path, a Mesh, or a bundled mesh; validated);
* :mod:`torsion.io.ply` — PLY with per-vertex / per-face / per-edge attributes;
* :mod:`torsion.io.results` — ``.npz`` archives, JSON, matplotlib figures, output folders;
* :mod:`torsion.io.fields` — field exchange: Directional's raw fields and singularity files,
  per-face vectors in PLY, potpourri3d-style tangent coordinates with their basis, direction
  constraints (``element x y z`` lines);
* :mod:`torsion.io.param` — OBJ of a parametrization (per-corner ``vt``, shared where the map
  is continuous) and of a quad mesh.

Layering: this package imports only :mod:`torsion.errors` and :mod:`torsion.mesh` (lazily);
everything that writes files (applications, pictures, viewer, command line) imports it.
"""

from .atomic import *  # noqa: F401,F403 — atomic_path, atomic_write, is_temporary, track_writes, …
from .atomic import __all__ as _atomic_all
from .fields import (RawField, TangentField, read_constraints, read_face_field_ply, read_raw_field,
                     read_singularities, read_tangent_field, rotations, write_constraints, write_face_field_ply,
                     write_raw_field, write_singularities, write_tangent_field)
from .param import corner_texture_indices, write_quad_obj, write_uv_obj
from .meshes import DATA_DIR, DEFAULT_MESH, MESH_SUFFIXES, data_path, read_mesh
from .ply import npz_to_ply, ply_vectors, read_ply, read_ply_header, write_ply
from .results import OUTPUT_SUFFIXES, out_dir, result_files, save_figure, write_json, write_npz

__all__ = list(_atomic_all) + [
    "read_mesh", "data_path", "DATA_DIR", "DEFAULT_MESH", "MESH_SUFFIXES",
    "write_ply", "read_ply", "read_ply_header", "npz_to_ply", "ply_vectors",
    "out_dir", "write_npz", "write_json", "save_figure", "result_files", "OUTPUT_SUFFIXES",
    "write_raw_field", "read_raw_field", "RawField", "write_singularities", "read_singularities",
    "write_face_field_ply", "read_face_field_ply", "write_tangent_field", "read_tangent_field",
    "TangentField", "rotations", "read_constraints", "write_constraints",
    "write_uv_obj", "write_quad_obj", "corner_texture_indices",
]
