"""The ``torsion`` command (also ``python -m torsion``): one subcommand per application.

    torsion info [MESH]                  counts, χ, genus, boundary loops, components, triangle
                                         quality and what validation found (Mesh.summary())
    torsion connections [MESH] ...       α^LC (Eq. 10) and torsion statistics (Eq. 11), pictures
    torsion trivial [MESH] ...           torsion-controlled trivial connections (Fig. 3)
    torsion optimal [MESH] ...           smoothest fields with torsion (Fig. 4)
    torsion stripes [MESH] ...           stripe patterns of those fields (Fig. 4)
    torsion logmap [MESH] ...            log map with a torsion-twisted vector heat method (Fig. 1)
    torsion distance [MESH] ...          heat-method geodesic distance to one or many sources
    torsion transport [MESH] ...         tangent vectors from many sources in one solve, with torsion
    torsion accuracy STUDY [MESH] ...    STUDY ∈ fig5 (random quadratics), fig6 (sphere
                                         convergence), dual (Sec. 4.4), curvature (Sec. 5)
    torsion batch APP FOLDER ...         one application on every mesh of a folder (Dask)
    torsion figures [--quick]            regenerate the paper's figures into a folder
    torsion view [MESH]                  the interactive viewer (polyscope + ImGui)

Every subcommand hands its arguments to the ``main`` of its application module
(:mod:`torsion.apps`, :mod:`torsion.viewer` for ``view``); the CLI adds nothing to the
computation.  Every subcommand shares one flag vocabulary (``MESH``, ``--out DIR``,
``--no-pictures``, ``--repair``, …: :mod:`torsion.apps._common`, docs/CLI.md) and
``torsion SUB --help`` shows its options.

Around the application the CLI (1) records every file written through :mod:`torsion.io`
(:func:`torsion.io.track_writes`), (2) writes a ``.ply`` beside each ``.npz`` that holds a mesh
(arrays ``V`` and ``F``; :func:`torsion.io.npz_to_ply`), and (3) ends with one line
``files: a, b, …`` listing exactly the files the command wrote (on stderr with ``--json``, so
that stdout is the JSON document alone).

Bad input ends the command with exit status 1 and ONE line on stderr naming the problem, never
a traceback: :class:`torsion.TorsionError` (bad mesh or argument), :class:`OSError` (a file
that cannot be read or written) and :class:`torsion.render.RenderError` (no OpenGL).  Python
warnings are printed as one ``warning: …`` line each.  Set ``TORSION_DEBUG=1`` to see
tracebacks and Python's own warning format.

Start-up is kept short (issue 11: every subcommand on a 1k-face mesh under 1.5 s): this module
imports only the standard library at import time; polyscope, matplotlib, dask and pandas are
imported by the code that draws or runs a batch, when it does.
"""

from __future__ import annotations

import importlib
import os
import sys
import time
import warnings
from pathlib import Path

__all__ = ["main", "dispatch", "COMMANDS", "STUDIES", "subcommand_parser", "one_line_warnings"]

from .apps import MESH_APPS, STUDIES

# name -> (module, one-line description); modules are relative to torsion.apps unless dotted
COMMANDS = {k: v for k, v in MESH_APPS.items() if k != "curvature"}   # curvature: an accuracy study
COMMANDS.update({
    "batch": ("batch", "one application on every mesh of a folder, or a study, on Dask (resumable table)"),
    "figures": ("figures", "regenerate the paper's figures 1, 3, 4, 5, 6 and the Sec. 4.4 study into a folder"),
    "view": ("torsion.viewer", "interactive viewer: singularities, torsion potentials, fields, stripes, log map"),
})


class _BadUsage(Exception):
    pass


def _module(module: str):
    return importlib.import_module(module if "." in module else f"torsion.apps.{module}")


def subcommand_parser(argv_command):
    """The argparse parser of a subcommand (``"trivial"``, ``"accuracy fig5"``, …): what
    ``torsion SUB --help`` prints; used by the tests of the flag vocabulary and the docs."""
    words = argv_command.split()
    if words[0] == "accuracy":
        module = STUDIES[words[1]][0]
    else:
        module = (STUDIES.get(words[0]) or COMMANDS[words[0]])[0]
    ap = _module(module).parser()
    ap.prog = f"torsion {argv_command}"
    return ap


def _existing(paths) -> list:
    return [p for p in dict.fromkeys(str(p) for p in paths) if Path(p).is_file()]


def _run_app(command: str, module: str, argv: list) -> int:
    """Run ``<module>.main(argv)``, add PLYs beside the mesh archives it wrote, print ``files:``."""
    from .io import InputOverwriteError, npz_to_ply, result_files, track_writes

    app = _module(module)
    old_argv0 = sys.argv[0]
    sys.argv[0] = f"torsion {command}"         # argparse's usage line names the subcommand
    started = time.time()
    try:
        with track_writes() as written:
            result = app.main(list(argv))
            for npz in [p for p in written if p.endswith(".npz")]:
                try:
                    npz_to_ply(npz)            # None (nothing written) unless the archive holds V and F
                except InputOverwriteError:
                    raise                      # an output would replace the input mesh: refuse
                except (ValueError, OSError) as exc:
                    print(f"warning: no PLY for {npz}: {_one_line(exc)}", file=sys.stderr)
    finally:
        sys.argv[0] = old_argv0
    # files a library wrote itself (e.g. a pandas table) are named by the result: those written now
    named = [p for p in result_files(result) if Path(p).is_file() and Path(p).stat().st_mtime >= started - 1.0]
    files = _existing(list(written) + named)
    if files:       # with --json, stdout is the JSON document alone: the list goes to stderr
        print("files: " + ", ".join(files), file=sys.stderr if "--json" in argv else sys.stdout)
    return 0


def _cmd_accuracy(argv) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: torsion accuracy STUDY [MESH] [--out DIR] [options]\n\nstudies:")
        for k, (m, d) in STUDIES.items():
            print(f"  {k:10s} {d}  (torsion.apps.{m})")
        print("\n'torsion accuracy STUDY --help' lists a study's options.")
        return 0 if argv else 2
    study = argv[0]
    if study not in STUDIES:
        raise _BadUsage(f"unknown accuracy study {study!r}; choose one of {', '.join(STUDIES)}")
    return _run_app(f"accuracy {study}", STUDIES[study][0], argv[1:])


def _usage() -> str:
    lines = ["usage: torsion COMMAND [MESH] [--out DIR] [options]    (torsion COMMAND --help for options)",
             "", "commands:"]
    for k, (m, d) in COMMANDS.items():
        if k in ("figures", "view"):
            continue
        lines.append(f"  {k:12s} {d}")
    lines.append(f"  {'accuracy':12s} accuracy studies: " + ", ".join(STUDIES) + "  (torsion accuracy --help)")
    for k in ("figures", "view"):
        lines.append(f"  {k:12s} {COMMANDS[k][1]}")
    lines += ["", "Shared options (every command): --out DIR, --no-pictures, --repair; see docs/CLI.md.",
              "Bad input exits with status 1 and one line on stderr; TORSION_DEBUG=1 shows tracebacks."]
    return "\n".join(lines)


def _one_line(msg) -> str:
    lines = [ln.strip() for ln in str(msg).splitlines() if ln.strip()]
    return lines[0] if lines else type(msg).__name__


def _close_progress_bars() -> None:
    """Close every live tqdm bar before the error line is printed: a bar left mid-way (a command
    that fails inside a progress loop) would otherwise leave its half-drawn line on stderr in
    front of, or on the same line as, the one ``error:`` line.  Only if tqdm is already imported."""
    std = sys.modules.get("tqdm.std")
    if std is None:
        return
    for bar in list(getattr(std.tqdm, "_instances", ())):
        try:
            bar.leave = False                   # clear the half-drawn line instead of keeping it
            bar.close()
        except Exception:  # noqa: BLE001 — a bar that cannot close must not hide the error
            pass


def one_line_warnings() -> None:
    """Print every Python warning of this process as one ``warning: <first line>`` line on stderr
    (what the command does unless ``TORSION_DEBUG`` is set; batch tasks run inside
    :func:`torsion.errors.one_line_warnings`, the same format)."""
    from .errors import show_warning_line

    warnings.showwarning = show_warning_line


def dispatch(argv) -> int:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0 if argv else 2
    if argv[0] in ("--version", "-V"):
        from . import __version__
        print(f"torsion {__version__}")
        return 0
    cmd, rest = argv[0], list(argv[1:])
    from .io import MESH_SUFFIXES, protect_input
    for arg in rest:                     # no output replaces an input mesh (issue 10)
        if not arg.startswith("-") and Path(arg).suffix.lower() in MESH_SUFFIXES:
            protect_input(arg)
    if cmd == "accuracy":
        return _cmd_accuracy(rest)
    if cmd in STUDIES:                       # shortcuts: torsion fig5 ..., torsion dual ...
        return _run_app(cmd, STUDIES[cmd][0], rest)
    if cmd in COMMANDS:
        return _run_app(cmd, COMMANDS[cmd][0], rest)
    raise _BadUsage(f"unknown command {cmd!r}; commands: {', '.join(COMMANDS)}, accuracy")


def main(argv=None) -> int:
    """Entry point of the ``torsion`` console script; returns (and exits with) the status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = os.environ.get("TORSION_DEBUG", "") not in ("", "0")
    if not debug:
        one_line_warnings()
    try:
        status = dispatch(argv)
    except SystemExit:
        raise
    except _BadUsage as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 2
    except KeyboardInterrupt:
        _close_progress_bars()
        print("interrupted", file=sys.stderr)
        status = 130
    except Exception as exc:  # noqa: BLE001 — one line, never a traceback (unless TORSION_DEBUG)
        if debug:
            raise
        _close_progress_bars()
        from .errors import TorsionError
        from .render import RenderError
        if isinstance(exc, (TorsionError, RenderError)):
            msg = f"error: {_one_line(exc)}"
        elif isinstance(exc, OSError):
            where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
            msg = f"error: {exc.strerror or _one_line(exc)}{where}"
        else:
            msg = (f"error: unexpected {type(exc).__name__}: {_one_line(exc)} "
                   "(TORSION_DEBUG=1 shows the traceback)")
        print(msg, file=sys.stderr)
        status = 1
    if status:
        sys.exit(status)
    return status


if __name__ == "__main__":
    main()
