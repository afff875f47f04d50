"""Fig. 3: torsion-controlled trivial connections and their parallel fields (paper Sec. 3.4, 4.1).

On any mesh (default: the bundled ``jittered_sphere.obj``) with singularities that satisfy
Poincaré–Hopf (chosen automatically: |χ| far-apart vertices of index sign(χ) on closed
surfaces, ``--singularities v:k ...`` to choose), the app computes

1. the minimal-torsion trivial connection (:func:`torsion.trivial_connection`, reference
   α^LC) and its parallel vector field;
2. the same with a *compact* torsion potential f (a Gaussian bump on faces, d1ᵀ f added):
   the field twists only near the bump;
3. the same with a *globally supported* potential (a scaled height function): the field
   twists everywhere;
4. a cross field (n = 4; on a sphere 8 singularities of index +1/4), without and with the
   global potential,

checks that the potentials rotate the field by exactly f − f(seed) and that the singularities
read back, writes ``fig3.npz`` (fields, connections, potentials) and the PNGs
``fig3_minimal.png``, ``fig3_compact.png``, ``fig3_global.png``, ``fig3_cross.png``,
``fig3_cross_global.png`` and ``fig3_summary.png`` (fields as arrows / 4-direction glyphs,
potentials as face colours, singularities as red (+) and blue (−) spheres).

The minimal vector field and the cross field are also written for other tools: Directional
raw fields ``fig3_minimal.rawfield`` / ``fig3_cross.rawfield`` and singularity files
``fig3_minimal.sing`` / ``fig3_cross.sing`` (:mod:`torsion.io.fields`).

    torsion trivial [MESH] [--out out/trivial] [--singularities 12:1 40:1]
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from ..errors import InputError
from ..fields import connection_indices, field_indices, parallel_field, parallel_field_angles, wrap_n
from ..io import out_dir, write_json, write_npz, write_raw_field, write_singularities
from ..mesh import Mesh, TorsionWarning
from .._checks import check_index
from ..trivial import TrivialConnectionSolver, poincare_hopf_singularities
from ._common import (add_camera_flag, add_pictures_flag, base_parser, draw, glyph_layout, mesh_line, parse_args, read_mesh,
                      run_main)

DEFAULT_MESH = "jittered_sphere.obj"
DEFAULT_OUT = "out/trivial"
MAX_GLYPHS = 900            # faces that get a glyph (evenly spread) on bigger meshes


def _farthest_face(mesh: Mesh, points: np.ndarray) -> int:
    """The face whose barycentre is farthest from every point (the centroid-farthest face if none)."""
    C = mesh.face_barycenters
    if len(points) == 0:
        return int(np.argmax(np.linalg.norm(C - C.mean(0), axis=1)))
    d = np.min(np.linalg.norm(C[:, None, :] - points[None, :, :], axis=2), axis=1)
    return int(np.argmax(d))


def compact_potential(mesh: Mesh, center_face: int, radius: float, amplitude: float) -> np.ndarray:
    """Gaussian bump f = A exp(−|c_f − c_0|² / (2 r²)) on face barycentres (cut at 3 r)."""
    C = mesh.face_barycenters
    d2 = np.sum((C - C[center_face]) ** 2, axis=1)
    f = amplitude * np.exp(-0.5 * d2 / radius**2)
    f[d2 > 9 * radius**2] = 0.0
    return f


def global_potential(mesh: Mesh, turns: float) -> np.ndarray:
    """Height along the principal axis of the mesh, scaled to span 2π·turns over the mesh."""
    C = mesh.face_barycenters
    X = mesh.V - mesh.V.mean(0)
    _, _, vt = np.linalg.svd(X[:: max(1, len(X) // 20000)], full_matrices=False)
    t = (C - mesh.V.mean(0)) @ vt[0]
    span = max(float(t.max() - t.min()), 1e-300)
    return 2 * np.pi * turns * (t - t.min()) / span


def _parse_singularities(items) -> dict:
    out = {}
    for it in items:
        try:
            v, k = str(it).split(":")
            out[int(v)] = int(k)
        except ValueError:
            raise InputError(f"singularities are VERTEX:K pairs (K the index in units of 1/n), got {it!r}") from None
    return out


def compute(mesh: Mesh, singularities=None, cross_singularities=None, bump_radius: float = 0.1,
            bump_amplitude: float = np.pi, global_turns: float = 0.5, seed_face: int | None = None,
            n_cross: int = 4, seed_angle: float = 0.0) -> dict:
    """All fields of Fig. 3 (no pictures).  Sizes are relative to the bounding-box diagonal."""
    sing1 = poincare_hopf_singularities(mesh, n=1) if singularities is None else dict(singularities)
    sing4 = (poincare_hopf_singularities(mesh, n=n_cross) if cross_singularities is None
             else dict(cross_singularities))
    for v in (*sing1, *sing4):                 # before indexing V with them
        check_index(v, mesh.nV, "singularity vertex")
    diag = float(np.linalg.norm(np.ptp(mesh.V, axis=0)))
    sp = mesh.V[np.array(sorted(sing1), dtype=np.int64)] if sing1 else np.zeros((0, 3))
    bump_face = _farthest_face(mesh, sp)
    C = mesh.face_barycenters
    # seed far from the bump (f = 0 there): away from the bump the field equals the minimal one
    seed = int(np.argmax(np.sum((C - C[bump_face]) ** 2, axis=1))) if seed_face is None else int(seed_face)
    f_compact = compact_potential(mesh, bump_face, bump_radius * diag, bump_amplitude)
    f_global = global_potential(mesh, global_turns)

    t0 = time.perf_counter()
    s1 = TrivialConnectionSolver(mesh, n=1)
    s4 = TrivialConnectionSolver(mesh, n=n_cross)
    runs = {
        "minimal": (s1, sing1, None),
        "compact": (s1, sing1, f_compact),
        "global": (s1, sing1, f_global),
        "cross": (s4, sing4, None),
        "cross_global": (s4, sing4, f_global),
    }
    out = {"singularities": sing1, "cross_singularities": sing4, "seed_face": seed, "bump_face": bump_face,
           "potentials": {"compact": f_compact, "global": f_global}, "fields": {}, "stats": {}}
    for name, (solver, sing, f) in runs.items():
        t = time.perf_counter()
        res = solver.solve(sing, torsion_potential=f)
        dt = time.perf_counter() - t
        n = solver.n
        th = parallel_field_angles(mesh, None, res.alpha, seed_face=seed, angle=seed_angle, n=n)
        X = parallel_field(mesh, None, res.alpha, seed_face=seed, angle=seed_angle, n=n)
        stats = {"n": n, "seconds": dt, "torsion_norm2": res.torsion_norm2(), "star": res.star,
                 "method": res.method, **{f"residual_{k}": v for k, v in res.residuals().items()}}
        want = {v: k for v, k in sing.items() if k}
        stats["indices_from_connection_ok"] = connection_indices(mesh, None, res.alpha, n=n) == want
        stats["indices_from_field_ok"] = field_indices(mesh, None, th, n=n) == want
        out["fields"][name] = {"alpha": res.alpha, "theta": th, "X": X, "torsion": res.torsion, "n": n}
        out["stats"][name] = stats
    # exact rotation by the potential: θ_f − θ_0 = f − f(seed) (mod 2π/n)
    for name, base, key in (("compact", "minimal", "compact"), ("global", "minimal", "global"),
                            ("cross_global", "cross", "global")):
        f = out["potentials"][key]
        n = out["fields"][name]["n"]
        d = out["fields"][name]["theta"] - out["fields"][base]["theta"] - (f - f[seed])
        out["stats"][name]["rotation_error"] = float(np.abs(wrap_n(d, n)).max())
    out["total_seconds"] = time.perf_counter() - t0
    return out


def _pictures(mesh: Mesh, res: dict, out, glyphs: int) -> list:
    from .. import render

    files = []
    # upright (the policy of render.upright_camera), turned towards the compact bump
    cam = render.upright_camera(mesh.V, facing=mesh.face_barycenters[res["bump_face"]])
    titles = {"minimal": "minimal torsion", "compact": "+ compact potential (colours)",
              "global": "+ global potential (colours)", "cross": "cross field (n = 4)",
              "cross_global": "cross field + global potential"}
    for name, F in res["fields"].items():
        n = F["n"]
        sing = res["cross_singularities"] if name.startswith("cross") else res["singularities"]
        mask, length, spacing = glyph_layout(mesh, glyphs, n)
        X = np.where(mask[:, None], F["X"], 0.0)
        path = out / f"fig3_{name}.png"
        with render.figure(path, camera=cam, size=(900, 900)) as fig:
            m = fig.mesh(mesh.V, mesh.F)
            key = "compact" if name == "compact" else ("global" if name.endswith("global") else None)
            if key is not None:
                m.scalar(f"potential f ({key})", res["potentials"][key], on="faces", cmap="viridis", lighten=0.45)
            m.directions("field", X, n=n, length=length)
            if sing:
                vs = np.array(sorted(sing))
                m.singularities(vs, np.array([sing[v] for v in vs]), radius=0.4 * spacing)
        files.append(path)
    panel = render.render_panels(files, out / "fig3_summary.png", titles=[titles[k] for k in res["fields"]], ncols=3)
    return [str(p) for p in files] + [str(panel)]


def run(mesh_path=None, out=DEFAULT_OUT, singularities=None, cross_singularities=None, bump_radius: float = 0.1,
        bump_amplitude: float = np.pi, global_turns: float = 0.5, seed_face=None, pictures: bool = True,
        glyphs: int = MAX_GLYPHS, repair: bool = False) -> dict:
    """Compute the Fig. 3 fields on ``mesh_path``; write ``fig3.npz``, ``fig3.json`` and PNGs."""
    mesh = read_mesh(mesh_path, default=DEFAULT_MESH, repair=repair)
    if not 0 < bump_radius <= 2:
        raise InputError(f"bump radius must be in (0, 2] (fraction of the bounding-box diagonal), got {bump_radius}")
    if seed_face is not None and not 0 <= int(seed_face) < mesh.nF:
        raise InputError(f"seed face {seed_face} is out of range: the mesh has {mesh.nF} faces")
    out = out_dir(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorsionWarning)
        res = compute(mesh, singularities, cross_singularities, bump_radius, bump_amplitude, global_turns,
                      seed_face)
    arrays = {"V": mesh.V, "F": mesh.F, "E": mesh.E, "f_compact": res["potentials"]["compact"],
              "f_global": res["potentials"]["global"],
              "singular_vertices": np.array(sorted(res["singularities"]), dtype=np.int64),
              "singular_k": np.array([res["singularities"][v] for v in sorted(res["singularities"])], dtype=np.int64),
              "cross_singular_vertices": np.array(sorted(res["cross_singularities"]), dtype=np.int64),
              "cross_singular_k": np.array([res["cross_singularities"][v] for v in sorted(res["cross_singularities"])],
                                           dtype=np.int64)}
    for name, F in res["fields"].items():
        arrays[f"alpha_{name}"] = F["alpha"]
        arrays[f"theta_{name}"] = F["theta"]
        arrays[f"field_{name}"] = F["X"]
        arrays[f"torsion_{name}"] = F["torsion"]
    write_npz(out / "fig3.npz", **arrays)
    result = {"mesh": mesh.summary(), "singularities": res["singularities"],
              "cross_singularities": res["cross_singularities"], "seed_face": res["seed_face"],
              "stats": res["stats"], "total_seconds": res["total_seconds"], "files": [str(out / "fig3.npz")]}
    for name, sing_key in (("minimal", "singularities"), ("cross", "cross_singularities")):
        F = res["fields"][name]
        result["files"].append(str(write_raw_field(out / f"fig3_{name}.rawfield", mesh, F["X"], n=F["n"])))
        result["files"].append(str(write_singularities(out / f"fig3_{name}.sing", res[sing_key], n=F["n"])))
    if pictures:
        draw(result, _pictures, mesh, res, out, glyphs)
    write_json(out / "fig3.json", result)
    result["files"].append(str(out / "fig3.json"))
    return result


def _print(result) -> None:
    print(mesh_line(result["mesh"]))
    print(f"  vector-field singularities {result['singularities']}")
    print(f"  cross-field singularities  {result['cross_singularities']}")
    hdr = (f"  {'field':>13} {'n':>2} {'⟨τ,τ⟩':>10} {'vertex res':>10} {'loop res':>9} {'rot. err':>9} "
           f"{'idx(conn)':>9} {'idx(field)':>10} {'time s':>7}")
    print(hdr)
    for name, s in result["stats"].items():
        rot = s.get("rotation_error")
        print(f"  {name:>13} {s['n']:>2} {s['torsion_norm2']:10.4g} {s['residual_vertex']:10.1e} "
              f"{max(s['residual_generator'], s['residual_boundary']):9.1e} "
              f"{'' if rot is None else f'{rot:9.1e}':>9} {str(s['indices_from_connection_ok']):>9} "
              f"{str(s['indices_from_field_ok']):>10} {s['seconds']:7.3f}")


def parser():
    ap = base_parser("trivial", "Fig. 3: trivial connections with prescribed torsion (minimal, a compact and a "
                     "global potential d1ᵀf) and their parallel vector and cross fields.", DEFAULT_OUT,
                     mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    ap.add_argument("--singularities", nargs="+", default=None, metavar="V:K",
                    help="vector-field singularities as vertex:index pairs (default: automatic, Poincaré–Hopf)")
    ap.add_argument("--cross-singularities", nargs="+", default=None, metavar="V:K",
                    help="cross-field singularities vertex:k (index k/4; default: automatic)")
    ap.add_argument("--bump-radius", type=float, default=0.1,
                    help="radius of the compact potential (× bounding-box diagonal; default 0.1)")
    ap.add_argument("--bump-amplitude", type=float, default=float(np.pi),
                    help="height of the compact potential in radians (default π)")
    ap.add_argument("--global-turns", type=float, default=0.5,
                    help="span of the global potential in full turns (default 0.5)")
    ap.add_argument("--seed-face", type=int, default=None, metavar="FACE",
                    help="face the parallel transport starts from (default: the face farthest from the bump)")
    add_pictures_flag(ap)
    add_camera_flag(ap)
    return ap


def main(argv=None) -> dict:
    a = parse_args(parser(), argv)
    sing = None if a.singularities is None else _parse_singularities(a.singularities)
    cross = None if a.cross_singularities is None else _parse_singularities(a.cross_singularities)
    result = run_main(run, a.mesh, out=a.out, singularities=sing, cross_singularities=cross,
                      bump_radius=a.bump_radius, bump_amplitude=a.bump_amplitude, global_turns=a.global_turns,
                      seed_face=a.seed_face, pictures=not a.no_pictures, repair=a.repair)
    _print(result)
    return result


if __name__ == "__main__":
    main()
