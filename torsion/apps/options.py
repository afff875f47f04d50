"""The one flag vocabulary of the ``torsion`` command: every subcommand builds its parser from
these (docs/CLI.md, "Options", lists every flag of every subcommand in one table).

* ``MESH`` (positional, optional: a bundled mesh by default) and ``--repair`` — :func:`base_parser`;
* ``--out DIR`` — every subcommand writes into a folder (default ``out/<command>``);
* ``--no-pictures`` — numbers and data only (:func:`add_pictures_flag`; the old spellings
  ``--no-render`` and ``--no-plot`` still work and print a deprecation warning);
* ``--workers N`` / ``--scheduler ADDR`` / ``--parallel`` / ``--serial`` — where a study's tasks
  run (:func:`add_parallel_flags`, :func:`use_parallel`);
* ``--no-progress`` — no progress bar (:func:`add_progress_flag`);
* ``--up AXIS`` — the up axis of the 3D pictures (:func:`add_camera_flag`; default ``auto``, the
  camera policy of :mod:`torsion.render.camera`);
* ``--sources V …`` and ``--t`` / ``--t-coef`` — the source vertices and the heat time of the
  heat-toolbox commands (:func:`add_sources_flag`, :func:`add_heat_time_flags`);
* ``--intrinsic`` / ``--no-intrinsic`` — compute on the intrinsic Delaunay triangulation or on
  the mesh as given (:func:`add_intrinsic_flag`; the default is each command's, as the API's);
* :class:`Deprecated` — an old spelling kept working, hidden from ``--help``, with one
  ``warning:`` line.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["base_parser", "add_pictures_flag", "add_camera_flag", "add_parallel_flags", "use_parallel", "add_progress_flag",
           "add_sources_flag", "source_vertices", "default_source", "add_heat_time_flags", "add_intrinsic_flag",
           "parse_args", "apply_shared", "Deprecated"]


def base_parser(command: str, description: str, default_out: str, mesh: bool = True,
                mesh_help: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``torsion <command>`` with the shared arguments: ``MESH`` and ``--repair``
    (if ``mesh``), ``--out DIR`` (default ``default_out``)."""
    # the command line sets argv[0] to "torsion <subcommand>" (e.g. "torsion stripes", an alias)
    prog = sys.argv[0] if sys.argv and sys.argv[0].startswith("torsion ") else f"torsion {command}"
    ap = argparse.ArgumentParser(prog=prog, description=description)
    if mesh:
        ap.add_argument("mesh", nargs="?", default=None, metavar="MESH",
                        help=mesh_help or "triangle mesh (OBJ, OFF, PLY, STL); default: a bundled mesh from data/")
        ap.add_argument("--repair", action="store_true",
                        help="remove duplicate faces and fix the orientation instead of refusing the mesh")
    ap.add_argument("--out", default=default_out, metavar="DIR",
                    help=f"output folder (default: {default_out})")
    return ap


class Deprecated(argparse.Action):
    """A flag kept for old command lines (hidden from ``--help``): sets ``dest`` to True and
    prints one ``warning: --old is deprecated; use --new`` line on stderr."""

    def __init__(self, option_strings, dest, new: str = "", nargs=0, store=None, **kwargs):
        self.new = new
        self.store = store          # for a flag with values: store(namespace, values)
        super().__init__(option_strings, dest, nargs=nargs, default=argparse.SUPPRESS, help=argparse.SUPPRESS,
                         **{k: v for k, v in kwargs.items() if k in ("type", "metavar")})

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"warning: {option_string} is deprecated; use {self.new}", file=sys.stderr)
        if self.store is None:
            setattr(namespace, self.dest, True)
        else:
            self.store(namespace, values)


def add_pictures_flag(ap: argparse.ArgumentParser, what: str = "numbers and data only") -> None:
    """``--no-pictures`` (dest ``no_pictures``), plus the deprecated ``--no-render`` / ``--no-plot``."""
    ap.add_argument("--no-pictures", action="store_true", help=f"write no PNG: {what}")
    ap.add_argument("--no-render", "--no-plot", dest="no_pictures", action=Deprecated, new="--no-pictures")


UP_CHOICES = ("auto", "x", "y", "z", "-x", "-y", "-z", "+x", "+y", "+z")


def add_camera_flag(ap: argparse.ArgumentParser) -> None:
    """``--up AXIS`` (dest ``up``): the up axis of every 3D picture; :func:`parse_args` hands it
    to :func:`torsion.render.set_up_axis`."""
    ap.add_argument("--up", default="auto", choices=UP_CHOICES, metavar="AXIS",
                    help="up axis of the pictures: auto (+y, or +z for a shape flat in z), "
                         "x, y, z, or a negative axis as --up=-z")


def add_parallel_flags(ap: argparse.ArgumentParser, parallel_default: bool = True) -> None:
    """``--workers N``, ``--scheduler ADDR`` and ``--parallel`` / ``--serial`` (either; the default
    is the study's, ``parallel_default``): where a study's tasks run (:mod:`torsion.batch`).
    Read the choice back with :func:`use_parallel`."""
    ap.add_argument("--workers", type=int, default=None, metavar="N",
                    help="local Dask workers (default: all cores)")
    ap.add_argument("--scheduler", default=None, metavar="ADDR",
                    help="address of a running Dask scheduler (tcp://HOST:PORT) to run the tasks on")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--parallel", action="store_true",
                   help="run the tasks on Dask" + (" (default)" if parallel_default else ""))
    g.add_argument("--serial", action="store_true",
                   help="no Dask: run every task in this process" + ("" if parallel_default else " (default)"))
    ap.set_defaults(parallel_default=parallel_default)


def use_parallel(a: argparse.Namespace) -> bool:
    """Whether the tasks run on Dask: ``--parallel`` / ``--scheduler``, else not ``--serial`` when
    the study is parallel by default."""
    return bool(a.parallel or a.scheduler or (a.parallel_default and not a.serial))


def add_progress_flag(ap: argparse.ArgumentParser) -> None:
    """``--no-progress``: no tqdm progress bar on stderr."""
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_sources_flag(ap: argparse.ArgumentParser, default_help: str) -> None:
    """``--sources V [V …]`` (dest ``sources``, a list of strings): source vertices, separated by
    spaces or commas (``--sources 0,17 40``); :func:`source_vertices` reads them.
    ``default_help`` says what is used without the flag."""
    ap.add_argument("--sources", nargs="+", default=None, metavar="V",
                    help=f"source vertices, separated by spaces or commas (default: {default_help})")


def source_vertices(value, mesh) -> list | None:
    """Source vertices from the command line or a ``run()`` argument: None (none given), an int,
    a string of indices separated by commas or spaces (``"0,17 40"``), or a sequence of ints or
    such strings (``--sources 0,17 40``).  Each is checked against the mesh and none may repeat:
    :class:`~torsion.errors.InputError` naming the first bad one."""
    import numpy as np

    from .._checks import check_index
    from ..errors import InputError

    if value is None:
        return None
    items = [value] if isinstance(value, (str, int, np.integer)) else list(value)
    out = []
    for it in items:
        words = str(it).replace(",", " ").split() if isinstance(it, str) else [it]
        for w in words:
            if isinstance(w, str):
                try:
                    w = int(w)
                except ValueError:
                    raise InputError(f"bad source vertex {w!r}: expected vertex indices separated by commas "
                                     "or spaces") from None
            out.append(check_index(w, mesh.nV, "source vertex"))
    if not out:
        raise InputError("no source vertex given: --sources needs at least one vertex index")
    seen = set()
    for v in out:
        if v in seen:
            raise InputError(f"source vertex {v} is given twice")
        seen.add(v)
    return out


def default_source(mesh) -> int:
    """The default source of the heat-toolbox commands (logmap, distance, transport): an interior
    vertex near the middle of the largest flat-ish region seen from outside — the vertex closest
    to the centre of the bounding box's top face (its face across the thinnest axis)."""
    import numpy as np

    lo, hi = mesh.V.min(0), mesh.V.max(0)
    ax = int(np.argmin(hi - lo))                       # thinnest axis: look along it
    target = 0.5 * (lo + hi)
    target[ax] = hi[ax]
    interior = np.flatnonzero(~mesh.is_boundary_vertex)
    if len(interior) == 0:
        interior = np.arange(mesh.nV)
    return int(interior[np.argmin(np.linalg.norm(mesh.V[interior] - target, axis=1))])


def add_heat_time_flags(ap: argparse.ArgumentParser) -> None:
    """``--t T`` (the heat time) and ``--t-coef C`` (its multiple of the default, mean edge
    length²; Crane et al. 2013 use C = 1, a larger C smooths): give one of them."""
    ap.add_argument("--t", type=float, default=None, help="heat time (default: mean edge length²)")
    ap.add_argument("--t-coef", type=float, default=None, metavar="C",
                    help="heat time as C × mean edge length² (default 1; larger smooths, e.g. 4 on meshes with "
                         "obtuse triangles)")


def add_intrinsic_flag(ap: argparse.ArgumentParser, default: bool) -> None:
    """``--intrinsic`` / ``--no-intrinsic`` (dest ``intrinsic``): compute on the intrinsic
    Delaunay triangulation of the mesh (:mod:`torsion.intrinsic`; results on the mesh's own
    vertices and faces) or on the triangulation as given; ``default`` is the command's."""
    ap.add_argument("--intrinsic", action=argparse.BooleanOptionalAction, default=default,
                    help="compute on the intrinsic Delaunay triangulation (cotan weights >= 0; results on this "
                         "mesh's vertices and faces) or, with --no-intrinsic, on the mesh as given (default: "
                         + ("intrinsic)" if default else "as given)"))


def parse_args(ap: argparse.ArgumentParser, argv=None) -> argparse.Namespace:
    """``ap.parse_args(argv)`` for every application: the one place where the shared arguments
    are checked after parsing (e.g. that ``--out`` is not the input mesh's own file) and
    applied (``--up``)."""
    a = ap.parse_args(argv)
    apply_shared(a)
    return a


def apply_shared(a: argparse.Namespace) -> None:
    """Apply the shared options that set state for the whole command (``--up``)."""
    if getattr(a, "up", "auto") != "auto":
        from ..render.camera import set_up_axis
        set_up_axis(a.up)


