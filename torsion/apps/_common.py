"""Shared plumbing of the app modules: glyph selection for pictures, the render-or-say-so
pattern, one-line errors, and (re-exported from :mod:`torsion.apps.options`) the one flag
vocabulary of the ``torsion`` command."""

from __future__ import annotations

import sys

import numpy as np

from ..errors import TorsionError
from ..io import DATA_DIR, DEFAULT_MESH, data_path, out_dir, read_mesh, write_json
from ..mesh import Mesh
from .options import (add_camera_flag, add_heat_time_flags, add_intrinsic_flag, add_parallel_flags,
                      add_pictures_flag, add_progress_flag, add_sources_flag, base_parser, default_source,
                      parse_args, source_vertices, use_parallel)

__all__ = ["DATA_DIR", "DEFAULT_MESH", "data_path", "out_dir", "read_mesh", "resolve_mesh", "write_json",
           "glyph_mask", "glyph_layout", "draw", "mesh_line", "base_parser", "add_pictures_flag", "add_camera_flag", "add_parallel_flags",
           "add_progress_flag", "add_sources_flag", "add_heat_time_flags", "add_intrinsic_flag", "parse_args",
           "use_parallel", "run_main",
           "source_vertices", "heat_time", "default_source"]

#: the applications' historical name for :func:`torsion.io.read_mesh`
resolve_mesh = read_mesh


def glyph_mask(mesh: Mesh, max_glyphs: int) -> np.ndarray:
    """Faces that get a glyph in a picture (:func:`torsion.render.glyph_mask`)."""
    from ..render.glyphs import glyph_mask as mask

    return mask(mesh.V, mesh.F, max_glyphs)


def glyph_layout(mesh: Mesh, max_glyphs: int, n: int = 1):
    """``(mask, length, spacing)`` of the glyphs of an n-field (:func:`torsion.render.glyph_layout`):
    about ``max_glyphs`` evenly spread, each branch a fixed fraction of their spacing."""
    from ..render.glyphs import glyph_layout as layout

    return layout(mesh.V, mesh.F, max_glyphs, n)


def draw(result: dict, pictures, *args) -> None:
    """Run ``pictures(*args)`` (returns the PNG paths it wrote) and add them to ``result["files"]``;
    without a rendering backend print the one-line :class:`~torsion.render.RenderError` and
    record it, so the app still writes its numbers."""
    from .. import render

    try:
        result.setdefault("files", []).extend(pictures(*args))
    except render.RenderError as err:
        print(err)
        result["render_error"] = str(err)


def mesh_line(summary: dict) -> str:
    """One line naming the mesh and its topology, from :meth:`Mesh.summary`."""
    m = summary
    return (f"{m['name']}: V={m['vertices']} F={m['faces']} χ={m['euler_characteristic']} genus={m['genus']} "
            f"boundary loops={m['boundary_loops']}")


def run_main(fn, *args, **kwargs):
    """Call ``fn``; on a :class:`TorsionError` exit non-zero with one readable line."""
    try:
        return fn(*args, **kwargs)
    except TorsionError as e:
        sys.exit(f"error: {e}")


def heat_time(t, t_coef) -> dict:
    """The heat-time keywords of :class:`torsion.heat.VectorHeatSolver` from ``--t`` / ``--t-coef``
    (one of them, or neither: mean edge length²)."""
    from ..errors import InputError

    if t is not None and t_coef is not None:
        raise InputError("give the heat time either as --t or as --t-coef, not both")
    return {"t": t} if t_coef is None else {"t_coef": t_coef}
