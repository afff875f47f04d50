"""Fig. 4: optimal (smoothest) vector fields for different connections, shown as stripes.

On any mesh (default: the bundled ``genus2.obj``) the app computes the globally optimal field
of Knöppel et al. 2013 (:func:`torsion.optimal.optimal_field`, the smallest eigenvector of the
dual connection Laplacian, paper Sec. 4.2) for

1. the discrete Levi-Civita connection α^LC (Eq. 10) — streamlines as straight as possible;
2. α^LC plus a *gradient torsion* τ = d1ᵀ f (Eq. 11; f a face potential, by default the height
   along the mesh's principal axis scaled to ``turns`` full turns) — the field twists.

Because d1ᵀ f is a gauge change of the connection Laplacian, the second field is exactly the
first rotated by f (u' = e^{inf} u, same eigenvalue): the app checks this and prints the error.
Both are drawn as stripe patterns (Knöppel et al. 2015, :func:`torsion.stripes.stripe_pattern`,
stripes along the field), with the field's directions as arrows in a second pair of pictures.

**Aligned and constrained fields** (``--align curvature|boundary``, ``--alignment-weight W``,
``--constraints FILE``, ``--hard``; :mod:`torsion.aligned`): both fields then follow the same
targets — the principal directions (n = 2), the boundary tangent, or user constraints read from
a file of ``face x y z`` lines (:func:`torsion.io.read_constraints`) — for α^LC and for
α^LC + d1ᵀf.  A geometric target does not turn with the gauge, so the torsion genuinely changes
the aligned field; the gauge check is then reported for the constraints alone where it applies
(``hard`` constraints e^{inf}c under the twisted connection give exactly e^{inf} × the field
for c), otherwise not at all.

Writes ``fig4.npz`` (fields, eigenvalues, potential, corner stripe phases, singular faces),
``fig4.json``, the PNGs ``fig4_levi_civita_stripes.png``, ``fig4_torsion_stripes.png``,
``fig4_levi_civita_field.png``, ``fig4_torsion_field.png`` and the panel ``fig4.png``, and both
fields for other tools: Directional raw fields ``fig4_<connection>.rawfield`` and PLYs with the
field per face ``fig4_<connection>_field.ply`` (:mod:`torsion.io.fields`).

    torsion optimal [MESH] [--out out/optimal] [--turns 1.5] [--n 1] [--align curvature] [--constraints FILE]
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from .. import optimal
from ..errors import InputError
from ..hodge import exact_form
from ..io import out_dir, read_constraints, write_face_field_ply, write_json, write_npz, write_raw_field
from ..mesh import Mesh, TorsionWarning
from ..optimal import optimal_field
from ..solvers import shared_analyses
from ..stripes import stripe_pattern
from ..intrinsic.transfer import IntrinsicForm, face_points_to_intrinsic, face_values_from_input, triangulation_of
from ._common import (add_camera_flag, add_intrinsic_flag, add_pictures_flag, base_parser, draw, glyph_layout, mesh_line,
                      parse_args, read_mesh, run_main)

DEFAULT_MESH = "genus2.obj"
DEFAULT_OUT = "out/optimal"
MAX_GLYPHS = 900
ALIGNMENTS = ("none", "curvature", "boundary")


def height_potential(mesh: Mesh, turns: float, axis=None) -> np.ndarray:
    """f on faces: the height of the face barycentres along ``axis`` (default: the mesh's principal
    axis), scaled to span 2π·turns over the mesh (f = 0 at the lowest face)."""
    C = mesh.face_barycenters
    c0 = mesh.V.mean(0)
    if axis is None:
        X = mesh.V - c0
        _, _, vt = np.linalg.svd(X[:: max(1, len(X) // 20000)], full_matrices=False)
        axis = vt[0]
    axis = np.asarray(axis, dtype=float)
    if axis.shape != (3,) or not np.isfinite(axis).all() or np.linalg.norm(axis) == 0:
        raise InputError(f"axis must be a non-zero 3-vector, got {axis!r}")
    t = (C - c0) @ (axis / np.linalg.norm(axis))
    span = max(float(t.max() - t.min()), 1e-300)
    return 2 * np.pi * turns * (t - t.min()) / span


def compute(mesh: Mesh, turns: float = 1.5, n: int = 1, frequency=None, solver: str = "auto",
            axis=None, tol: float = 1e-7, align=None, alignment_weight=None, constraints=None,
            hard: bool = False, intrinsic: bool = True) -> dict:
    """The two optimal fields and their stripe patterns (no pictures); see :func:`_compute`.  The
    fields' matrices share one pattern (one triangulation) and so do the stripe patterns' (the
    vertex graph): each pattern is analysed once (:func:`torsion.solvers.shared_analyses`; the
    results are bit for bit those of separate analyses)."""
    with shared_analyses():
        return _compute(mesh, turns, n, frequency, solver, axis, tol, align, alignment_weight, constraints, hard,
                        intrinsic)


def _compute(mesh: Mesh, turns: float = 1.5, n: int = 1, frequency=None, solver: str = "auto",
             axis=None, tol: float = 1e-7, align=None, alignment_weight=None, constraints=None,
             hard: bool = False, intrinsic: bool = True) -> dict:
    """The two optimal fields and their stripe patterns (no pictures).  ``align``,
    ``alignment_weight``, ``constraints`` ({face: 3-vector}) and ``hard`` as in
    :func:`torsion.optimal_field` (then both fields are aligned ones).

    ``intrinsic`` (the API's default for face fields, docs/intrinsic.md "The face default"): both
    fields are solved on the intrinsic Delaunay triangulation and read on this mesh's faces; the
    potential f is then sampled at the intrinsic faces (f_T) and the torsion is d1ᵀf_T on their
    edges, so the gauge check compares the two solves there, with f_T read at each face."""
    f = height_potential(mesh, turns, axis)
    if intrinsic:
        T = triangulation_of(mesh)
        f_T = face_values_from_input(T, f)
        tau = IntrinsicForm(exact_form(T.mesh, f_T), T)
        f_seen = f_T[face_points_to_intrinsic(T, np.arange(mesh.nF))[0]]     # the rotation at each face
    else:
        tau = exact_form(mesh, f)
        f_seen = f
    aligned = align is not None or constraints is not None
    kw = dict(align=align, alignment_weight=alignment_weight, constraints=constraints, hard=hard) if aligned else {}
    out = {"f": f, "tau": tau.form if intrinsic else tau, "fields": {}, "stripes": {}, "stats": {},
           "intrinsic": bool(intrinsic)}
    # both fields on one triangulation: the gauge check below compares two solves there (Fig. 4)
    for name, t in (("levi_civita", None), ("torsion", tau)):
        t0 = time.perf_counter()
        of = optimal_field(mesh, n=n, torsion=t, on="faces", solver=solver, tol=None if aligned else tol,
                           intrinsic=intrinsic, **kw)
        t1 = time.perf_counter()
        pat = stripe_pattern(mesh, field=of, frequency=frequency, n=min(n, 2) if n <= 2 else 2,
                             direction="along")
        t2 = time.perf_counter()
        out["fields"][name] = of
        out["stripes"][name] = pat
        out["stats"][name] = {
            "eigenvalue": float(of.eigenvalue.min()), "energy": float(of.energy.min()),
            "unit_energy": of.unit_energy, "iterations": int(of.info["iterations"]),
            "residual": float(np.max(of.info["residual"])), "solver": of.info["solver"],
            "field_seconds": t1 - t0, "stripe_seconds": t2 - t1,
            "field_singular_faces": int((pat.field_index != 0).sum()),
            "stripe_zero_faces": int((pat.zero_index != 0).sum()),
            "frequency": float(np.median(pat.frequency)),
        }
        if aligned:
            out["stats"][name]["target_energy"] = float(of.target_energy.sum())
    a, b = out["fields"]["torsion"], out["fields"]["levi_civita"]
    out["stats"]["torsion"]["eigenvalue_change"] = float(a.eigenvalue.min() / b.eigenvalue.min() - 1.0)
    if not aligned:
        # gauge check: u_torsion = e^{inf} u_LC up to one global phase
        d = mesh.face_areas
        v = np.exp(1j * n * f_seen) * b.u
        overlap = abs(np.vdot(a.u, d * v)) / np.sqrt(np.vdot(a.u, d * a.u).real * np.vdot(v, d * v).real)
        out["stats"]["torsion"]["gauge_overlap"] = float(overlap)
    elif align is None and hard:
        # constraints only, imposed exactly: with the constraints turned by e^{inf} the twisted field
        # is exactly e^{inf} × the untwisted one (module docstring of torsion.aligned)
        idx = np.fromiter(constraints, dtype=np.int64)
        c = {int(k): _turned(mesh, k, constraints[k], f_seen[k]) for k in idx}
        g = optimal_field(mesh, n=n, torsion=tau, on="faces", solver=solver, constraints=c, hard=True,
                          intrinsic=intrinsic)
        d = mesh.face_areas
        v = np.exp(1j * n * f_seen) * b.u
        overlap = abs(np.vdot(g.u, d * v)) / np.sqrt(np.vdot(g.u, d * g.u).real * np.vdot(v, d * v).real)
        out["stats"]["torsion"]["gauge_overlap"] = float(overlap)
    return out


def _turned(mesh: Mesh, face: int, vector, angle: float) -> np.ndarray:
    """The tangent part of ``vector`` at ``face`` turned by ``angle`` about the face normal."""
    nrm = mesh.face_normals[face]
    v = np.asarray(vector, dtype=float)
    v = v - (v @ nrm) * nrm
    return np.cos(angle) * v + np.sin(angle) * np.cross(nrm, v)


def _constraints(mesh: Mesh, constraints):
    """``constraints`` as {face: 3-vector}: a dict, or the path of a constraints file."""
    if constraints is None or isinstance(constraints, dict):
        return constraints
    return read_constraints(constraints, count=mesh.nF, element="face")


def _pictures(mesh: Mesh, res: dict, out, n: int, glyphs: int, axis=None) -> list:
    from .. import render

    cam = render.upright_camera(mesh.V)           # the one camera policy: upright, 3/4 view
    mask, length, _ = glyph_layout(mesh, glyphs, n)
    files = []
    for name in ("levi_civita", "torsion"):
        pat = res["stripes"][name]
        of = res["fields"][name]
        path = out / f"fig4_{name}_stripes.png"
        with render.figure(path, camera=cam, size=(900, 900)) as fig:
            m = fig.mesh(mesh.V, mesh.F, smooth=True)
            m.uv("stripes", pat.uv, on="corners", style="checker", checker_size=0.5,
                 checker_colors=((0.12, 0.14, 0.20), (0.93, 0.93, 0.90)))
        files.append(path)
        path = out / f"fig4_{name}_field.png"
        with render.figure(path, camera=cam, size=(900, 900)) as fig:
            m = fig.mesh(mesh.V, mesh.F)
            if name == "torsion":
                m.scalar("potential f", res["f"], on="faces", cmap="viridis", lighten=0.45)
            X = np.where(mask[:, None], of.vectors, 0.0)
            m.directions("optimal field", X, n=n, length=length)
        files.append(path)
    titles = ["α^LC: stripes", "α^LC: field", "α^LC + d1ᵀf: stripes", "α^LC + d1ᵀf: field (colour f)"]
    panel = render.render_panels(files, out / "fig4.png", titles=titles, ncols=2)
    return [str(p) for p in files] + [str(panel)]


def run(mesh_path=None, out=DEFAULT_OUT, turns: float = 1.5, n: int = 1, frequency=None,
        solver: str = "auto", axis=None, pictures: bool = True, glyphs: int = MAX_GLYPHS,
        repair: bool = False, align=None, alignment_weight=None, constraints=None, hard: bool = False,
        intrinsic: bool = True) -> dict:
    """Compute the Fig. 4 fields on ``mesh_path``; write ``fig4.npz``, ``fig4.json`` and PNGs.

    ``align`` (None / "none", "curvature", "boundary"), ``alignment_weight``, ``constraints`` (a
    {face: 3-vector} dict or the path of a ``face x y z`` file) and ``hard``: aligned and
    constrained fields (module docstring)."""
    mesh = read_mesh(mesh_path, default=DEFAULT_MESH, repair=repair)
    if align == "none":
        align = None
    if align is not None and align not in ALIGNMENTS:
        raise InputError(f"unknown alignment {align!r}: choose one of {', '.join(ALIGNMENTS)}")
    if align == "curvature" and int(n) % 2:
        raise InputError(f"curvature alignment needs a line field (principal directions have no sign): use n=2, not n={n}")
    constraints = _constraints(mesh, constraints)
    if hard and constraints is None:
        raise InputError("--hard needs --constraints FILE")
    if not np.isfinite(turns):
        raise InputError(f"turns must be a finite number, got {turns}")
    if frequency is not None and not (np.isfinite(frequency) and frequency > 0):
        raise InputError(f"frequency must be a positive number of stripes per unit length, got {frequency}")
    if int(n) not in (1, 2):
        raise InputError(f"Fig. 4 shows vector fields (n=1) or line fields (n=2) as stripes, got n={n}")
    n = int(n)
    out = out_dir(out)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorsionWarning)
        res = compute(mesh, turns=turns, n=n, frequency=frequency, solver=solver, axis=axis, align=align,
                      alignment_weight=alignment_weight, constraints=constraints, hard=hard, intrinsic=intrinsic)
    arrays = {"V": mesh.V, "F": mesh.F, "f": res["f"]}
    if not intrinsic:                  # on the intrinsic triangulation τ lives on its edges, not this mesh's
        arrays["tau"] = res["tau"]
    for name in ("levi_civita", "torsion"):
        of, pat = res["fields"][name], res["stripes"][name]
        arrays[f"u_{name}"] = of.u
        arrays[f"field_{name}"] = of.vectors
        arrays[f"eigenvalue_{name}"] = of.eigenvalue
        arrays[f"stripe_phase_{name}"] = pat.phase
        arrays[f"stripe_singular_{name}"] = pat.singular
        arrays[f"psi_{name}"] = pat.psi
    write_npz(out / "fig4.npz", **arrays)
    result = {"mesh": mesh.summary(), "n": n, "turns": turns, "stats": res["stats"],
              "align": align, "alignment_weight": alignment_weight, "hard": bool(hard),
              "constraints": None if constraints is None else len(constraints),
              "total_seconds": time.perf_counter() - t0, "files": [str(out / "fig4.npz")]}
    for name in ("levi_civita", "torsion"):
        X = res["fields"][name].vectors
        result["files"].append(str(write_raw_field(out / f"fig4_{name}.rawfield", mesh, X, n=n)))
        result["files"].append(str(write_face_field_ply(out / f"fig4_{name}_field.ply", mesh, X, n=n)))
    if pictures:
        draw(result, _pictures, mesh, res, out, n, glyphs, axis)
    write_json(out / "fig4.json", result)
    result["files"].append(str(out / "fig4.json"))
    return result


def _print(result) -> None:
    print(f"{mesh_line(result['mesh'])}; n={result['n']}, torsion d1ᵀf with f = {result['turns']} turns")
    if result.get("align") or result.get("constraints"):
        print(f"  aligned: align={result['align'] or 'none'}, weight={result['alignment_weight'] or 'default'}, "
              f"constraints={result['constraints'] or 0}{' (hard)' if result['hard'] else ''}")
    print(f"  {'connection':>12} {'λ = E(u)':>11} {'unit E':>9} {'iters':>5} {'residual':>9} "
          f"{'field sing.':>11} {'stripe forks':>12} {'field s':>7} {'stripes s':>9}")
    for name, s in result["stats"].items():
        print(f"  {name:>12} {s['eigenvalue']:11.6g} {s['unit_energy']:9.4g} {s['iterations']:5d} "
              f"{s['residual']:9.1e} {s['field_singular_faces']:11d} {s['stripe_zero_faces']:12d} "
              f"{s['field_seconds']:7.2f} {s['stripe_seconds']:9.2f}")
    t = result["stats"]["torsion"]
    if "gauge_overlap" in t:
        print(f"  gauge check: |⟨u_τ, e^(inf) u_LC⟩_M| = {t['gauge_overlap']:.12f} (1 = exact), "
              f"relative eigenvalue change {t['eigenvalue_change']:.1e}")
    else:
        print("  no gauge check: the alignment target does not turn with the gauge, so torsion changes the field "
              f"(relative Rayleigh-quotient change {t['eigenvalue_change']:.1e})")
    print(f"  solver: {result['stats']['levi_civita']['solver']}; total {result['total_seconds']:.2f} s")


def parser(command: str = "optimal"):
    import sys
    if sys.argv and sys.argv[0] == "torsion stripes":      # the alias writes into out/stripes
        command = "stripes"
    ap = base_parser(command, "Fig. 4: optimal (smoothest, Knöppel et al. 2013) vector or line fields for α^LC "
                     "and for α^LC + a gradient torsion d1ᵀf, as fields and as stripe patterns.", f"out/{command}",
                     mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    ap.add_argument("--turns", type=float, default=1.5,
                    help="span of the torsion potential f (height along the principal axis) in full turns (default 1.5)")
    ap.add_argument("--n", type=int, default=1, help="symmetry: 1 vector field (default), 2 line field")
    ap.add_argument("--frequency", type=float, default=None,
                    help="stripes per unit length (default: one period per six mean edge lengths)")
    solvers = ", ".join(getattr(optimal, "SOLVERS", ("auto",)))
    ap.add_argument("--solver", default="auto", metavar="NAME",
                    help=f"linear solver of the inverse iteration, passed to torsion.optimal_field: {solvers} "
                         "(default auto: chosen from the problem's size)")
    ap.add_argument("--align", choices=ALIGNMENTS, default="none",
                    help="alignment target (torsion.aligned): none (the smoothest field, default), curvature "
                         "(principal directions, needs --n 2) or boundary (tangent to every boundary loop)")
    ap.add_argument("--alignment-weight", type=float, default=None, metavar="W",
                    help="weight of the alignment against smoothness (default 1 for curvature, 10 for boundary; "
                         "inf imposes the target)")
    ap.add_argument("--constraints", default=None, metavar="FILE",
                    help="direction constraints: a text file of 'face x y z' lines (# comments allowed), each a "
                         "face index and a 3-D direction projected onto the face")
    ap.add_argument("--hard", action="store_true",
                    help="impose the --constraints exactly (default: soft, weighted)")
    add_intrinsic_flag(ap, default=True)
    add_pictures_flag(ap)
    add_camera_flag(ap)
    return ap


def main(argv=None) -> dict:
    a = parse_args(parser(), argv)
    result = run_main(run, a.mesh, out=a.out, turns=a.turns, n=a.n, frequency=a.frequency, solver=a.solver,
                      pictures=not a.no_pictures, repair=a.repair, align=a.align,
                      alignment_weight=a.alignment_weight, constraints=a.constraints, hard=a.hard,
                      intrinsic=a.intrinsic)
    _print(result)
    return result


if __name__ == "__main__":
    main()
