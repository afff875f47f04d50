"""Headless pictures of meshes and the quantities on them, drawn with polyscope.

This package is the only place in torsion that draws pictures with polyscope (the
interactive viewer, :mod:`torsion.viewer`, drives its own window). A picture is a
:class:`Figure`: you describe what goes in it and it is drawn when it is saved.
Use it as a context manager, which saves the picture when the block ends::

    from torsion import render

    with render.figure("out/curvature.png") as fig:
        fig.mesh(V, F).scalar("K", K, on="vertices", cmap="coolwarm", symmetric=True)

    with render.figure("out/field.png", camera=dict(up=(0, 0, 1))) as fig:
        m = fig.mesh(V, F)
        m.scalar("alpha - eta", a - eta, on="faces", cmap="coolwarm", symmetric=True)
        m.directions("cross", X, n=4)                # one (F, 3) tangent vector per face
        m.singularities(sing_vertices, sing_index)   # red: positive index, blue: negative

The methods of a figure's mesh (:class:`Mesh`) return the mesh, so calls chain.
Saving renders headless with EGL and writes the picture (parent folders are created).
Then it clears polyscope, so the next figure starts empty.

Design notes
------------
* **Drawing is deferred.** ``fig.mesh(...)``, ``.scalar(...)`` and the like check
  their arguments straight away (shapes, ``on=``, colormap names) and store them.
  Polyscope is touched only in :meth:`Figure.save`. So one figure can be saved
  several times, e.g. with other cameras (``fig.save("b.png", camera=...)``).
* **True colours.** Per-vertex and per-face scalars are mapped to colours with
  matplotlib's colormap of that name. They are lit by a soft light from the
  camera and drawn with polyscope's unlit ``flat`` material, so the colormap's
  colours stay readable; polyscope's default ``clay`` material washes them out.
  Passing ``material=`` to :meth:`Figure.mesh` uses polyscope's own colormaps and
  lighting instead. Plain meshes and UV textures use ``clay``.
* **Sizes are in world units.** ``length`` is the world length of the longest
  arrow (the others are scaled in proportion). ``radius`` is a world radius. By
  default both come from the mesh's mean edge length.
* **One colour quantity is shown per mesh.** A scalar, colours or a UV texture:
  the last one added is shown. Vector and direction fields are drawn on top of it.
* **Failure is one line.** Without an OpenGL/EGL backend, saving raises
  :class:`RenderError` with the message
  ``cannot render <file>: no OpenGL/EGL backend available (<reason>)``.
  Scripts catch it and still write their numbers::

      try:
          with render.figure(path) as fig:
              ...
      except render.RenderError as err:
          print(err)

* **Backends.** polyscope can be initialised only once per process.
  :func:`init` is idempotent. By default it uses ``'openGL3_egl'``, which is
  headless. ``init('openGL_mock')`` selects polyscope's mock backend, which draws
  nothing. It is meant for tests of the code that builds scenes: saving still
  writes a file, but its pixels mean nothing.

Public API
----------
``init(backend=None) -> str``, ``available(backend=None) -> bool``,
``figure(path, camera="auto", size=(1024, 768), transparent=False) -> Figure``,
``Figure.mesh / points / curve / save``,
``Mesh.scalar / colors / vectors / directions / uv / singularities``,
``screenshot(path, camera="auto", size=(1024, 768), transparent=False) -> Path``
(a lower-level call that photographs whatever is registered in polyscope now),
``render_panels(paths, out_path, titles=None, ncols=None) -> Path``.
``camera`` is ``"auto"`` (the camera policy of :func:`upright_camera`: +y up, or +z
up for a shape flat in z, a 3/4 view fitted to the frame) or a dict. ``dict(position=..., target=..., up=...)`` fixes the camera.
``dict(direction=..., up=...)`` or ``dict(azimuth=deg, elevation=deg, up=...)``
chooses the side to look from, and the distance is then fitted.

Modules
-------
``backend`` (starting polyscope, :class:`RenderError`), ``camera`` (fitted and fixed views),
``colors`` (palette, colormaps), ``scene`` (:class:`Figure`, :class:`Mesh`: the figure model),
``capture`` (writing an image file), ``panels`` (pictures side by side), ``glyphs``
(how many field glyphs, where, how long).
"""

from .backend import BACKENDS, DEFAULT_BACKEND, RenderError, available, init, one_line
from .colors import (ARROW_COLOR, CURVE_COLOR, MESH_COLOR, NAN_COLOR, NEGATIVE_COLOR, POINT_COLOR,
                     POLYSCOPE_CMAPS, POSITIVE_COLOR, ZERO_COLOR)
from .panels import render_panels
from .camera import set_up_axis, upright_camera, upright_up
from .glyphs import DEFAULT_MAX_GLYPHS, glyph_layout, glyph_mask
from .scene import EDGE_MIN_PIXELS, UV_STYLES, Figure, Mesh, edge_width_for, figure
from .capture import DEFAULT_SIZE, screenshot

__all__ = [
    "RenderError",
    "init",
    "available",
    "one_line",
    "figure",
    "Figure",
    "Mesh",
    "screenshot",
    "render_panels",
    "set_up_axis",
    "upright_camera",
    "upright_up",
    "glyph_layout",
    "glyph_mask",
    "DEFAULT_MAX_GLYPHS",
    "edge_width_for",
    "EDGE_MIN_PIXELS",
    "BACKENDS", "DEFAULT_BACKEND", "DEFAULT_SIZE", "UV_STYLES", "POLYSCOPE_CMAPS",
    "MESH_COLOR", "ARROW_COLOR", "CURVE_COLOR", "POINT_COLOR", "NAN_COLOR",
    "POSITIVE_COLOR", "NEGATIVE_COLOR", "ZERO_COLOR",
]
