"""``torsion info``: load and validate a mesh; counts, χ, genus, boundary loops, components,
triangle quality and what validation found (:meth:`torsion.Mesh.summary`).

Writes ``info.json`` (the summary), ``info.npz`` / ``info.ply`` (per-vertex angle defect K,
boundary flag, component; per-face area, smallest and largest angle, component; per-edge
length) and ``info.png`` (smallest angle per face, 0°–60°) into ``--out`` (default ``out/info``).

    python -m torsion info [MESH] [--out out/info] [--json] [--repair] [--no-pictures]
"""

from __future__ import annotations

import json

import numpy as np

from ..io import out_dir, write_json, write_npz
from ._common import DEFAULT_MESH, add_camera_flag, add_pictures_flag, base_parser, draw, parse_args, read_mesh, run_main

DEFAULT_OUT = "out/info"


def summary(mesh, path=None) -> dict:
    """:meth:`Mesh.summary` plus per-component topology, quality percentiles, ΣK/2π."""
    s = mesh.summary()
    s["path"] = str(path) if path is not None else f"(bundled) {DEFAULT_MESH}"
    s["closed"] = mesh.is_closed
    s["component_euler"] = [int(x) for x in mesh.component_euler]
    s["component_genus"] = [int(x) for x in mesh.component_genus]
    s["component_boundary_loops"] = [int(x) for x in mesh.component_boundary_loops]
    s["boundary_loop_lengths"] = [int(len(loop)) for loop in mesh.boundary_loops]
    s["dropped_unreferenced_vertices"] = mesh.n_dropped_vertices
    ang = np.degrees(mesh.corner_angles)
    s["angle_deg_percentiles_1_50_99"] = [float(x) for x in np.percentile(ang.min(axis=1), [1, 50, 99])]
    L = mesh.edge_lengths
    s["edge_length_min_mean_max"] = [float(L.min()), float(L.mean()), float(L.max())]
    s["total_area"] = float(mesh.face_areas.sum())
    s["angle_defect_sum_over_2pi"] = float(mesh.angle_defect.sum() / (2 * np.pi))
    s["validation"] = "ok" + (f" ({'; '.join(mesh.notes)})" if mesh.notes else "")
    return s


def _fixed(x: float, digits: int = 6) -> str:
    """``x`` with ``digits`` decimals and no negative zero (−1e-12 prints as 0.000000)."""
    return f"{round(float(x), digits) + 0.0:.{digits}f}"


def format_summary(s: dict) -> str:
    lines = [f"{s['path']}",
             f"  vertices {s['vertices']}, edges {s['edges']}, faces {s['faces']}",
             f"  Euler characteristic χ = {s['euler_characteristic']}, genus {s['genus']}, "
             f"boundary loops {s['boundary_loops']}, components {s['components']}"
             + ("" if s["closed"] else f" (boundary loop lengths {s['boundary_loop_lengths']})")]
    if s["components"] > 1:
        for c in range(s["components"]):
            lines.append(f"    component {c}: χ = {s['component_euler'][c]}, genus {s['component_genus'][c]}, "
                         f"boundary loops {s['component_boundary_loops'][c]}")
    lines.append(f"  triangle quality: angles {s['min_angle_deg']:.2f}° … {s['max_angle_deg']:.2f}°, "
                 f"{100 * s['obtuse_faces_fraction']:.1f}% obtuse faces; smallest angle per face: "
                 "1%/50%/99% = " + " / ".join(f"{x:.1f}°" for x in s["angle_deg_percentiles_1_50_99"]))
    lines.append("  edge length min/mean/max = " + " / ".join(f"{x:.4g}" for x in s["edge_length_min_mean_max"])
                 + f", area {s['total_area']:.4g}, ΣK/2π = {_fixed(s['angle_defect_sum_over_2pi'])}")
    lines.append(f"  validation: {s['validation']}")
    return "\n".join(lines)


def _picture(mesh, out) -> list:
    from .. import render

    ang = np.degrees(mesh.corner_angles).min(axis=1)
    with render.figure(out / "info.png", camera=render.upright_camera(mesh.V)) as fig:
        fig.mesh(mesh.V, mesh.F, edges="auto").scalar("smallest angle per face (deg)", ang, on="faces",
                                                     cmap="viridis", vminmax=(0.0, 60.0))
    return [str(out / "info.png")]


def run(mesh_path=None, out=DEFAULT_OUT, pictures: bool = True, repair: bool = False) -> dict:
    """Validate the mesh, write info.json / info.npz / info.png; return the summary."""
    mesh = read_mesh(mesh_path, repair=repair)
    s = summary(mesh, mesh_path)
    folder = out_dir(out)
    ang = np.degrees(mesh.corner_angles)
    write_npz(folder / "info.npz", V=mesh.V, F=mesh.F, E=mesh.E, angle_defect=mesh.angle_defect,
              boundary_vertex=mesh.is_boundary_vertex, vertex_component=mesh.vertex_components,
              face_area=mesh.face_areas, face_min_angle_deg=ang.min(axis=1), face_max_angle_deg=ang.max(axis=1),
              face_component=mesh.face_components, edge_length=mesh.edge_lengths)
    s["files"] = [str(folder / "info.npz")]
    if pictures:
        draw(s, _picture, mesh, folder)
    write_json(folder / "info.json", s)
    s["files"].append(str(folder / "info.json"))
    return s


def parser():
    ap = base_parser("info", "Load and validate a triangle mesh; print counts, Euler characteristic χ, genus, "
                     "boundary loops, components, triangle quality and what validation found; write them "
                     "(info.json), per-element data (info.npz, info.ply) and a triangle-quality picture.",
                     DEFAULT_OUT, mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON instead of text")
    add_pictures_flag(ap, "no triangle-quality picture")
    add_camera_flag(ap)
    return ap


def main(argv=None) -> dict:
    a = parse_args(parser(), argv)
    s = run_main(run, a.mesh, out=a.out, pictures=not a.no_pictures, repair=a.repair)
    print(json.dumps({k: v for k, v in s.items() if k != "files"}, indent=2) if a.json else format_summary(s))
    return s


if __name__ == "__main__":
    main()
