"""The main job: α^LC and torsion statistics of a mesh, with pictures.

For the hinge map η and the discrete Levi-Civita connection α^LC (Eq. 10) on each dual, it
reports how far they are apart (the torsion of η, τ = η − α^LC, Eq. 11) and the Hodge split of
that torsion, checks Gauss–Bonnet and the per-vertex curvature identity of MATH.md §2, and
draws the angle-defect curvature density K_i / A_i, the curvature of α^LC, and |α^LC − η| on
faces.

    torsion connections [MESH] [--out out/connections] [--dual barycentric] [--intrinsic]

``--intrinsic``: every statistic and picture on the mesh's intrinsic Delaunay triangulation with
its boundary refined (:mod:`torsion.intrinsic`, :mod:`torsion.intrinsic.refine`: boundary edges
opposite an obtuse angle are split at their midpoints, so no circumcentric dual edge area is
negative; the input's vertices come first, so the per-vertex pictures are drawn on the mesh as
given; per-edge values are drawn on the mesh's faces through the intrinsic faces that contain
their barycentres).  Either way ``stats.json`` has an ``intrinsic_delaunay`` block: its flips, the
inserted boundary vertices, and the negative circumcentric dual edge areas (interior and boundary
edges) on the input, the intrinsic Delaunay triangulation and its boundary refinement.
"""

from __future__ import annotations

import time

import numpy as np

from .. import dec, hodge
from ..connection import Connection, unwrapped_holonomy, wrap_angle
from ..dec import DUALS
from ..intrinsic.transfer import face_points_to_intrinsic, triangulation_of
from ..io import out_dir, write_json, write_npz
from ._common import (add_camera_flag, add_intrinsic_flag, add_pictures_flag, base_parser, draw, parse_args,
                      read_mesh, run_main)

DEFAULT_MESH = "genus2.obj"   # positive and negative curvature
DEFAULT_OUT = "out/connections"


def curvature_identity_residual(mesh, dual: str) -> float:
    """max |hol_i(α^LC) − hol_i(η) + ½ Σ_j K_j (A*ji/A_j − φ*ji/Φ_j)| over interior vertices."""
    q = dec.dual_quantities(mesh, dual)
    i, j = mesh.E.T
    with np.errstate(divide="ignore", invalid="ignore"):
        r_head = np.where(q.K[j] != 0, q.K[j] * (q.A_star / q.A_vertex[j] - q.phi_head / q.angle_sum[j]), 0.0)
        r_tail = np.where(q.K[i] != 0, q.K[i] * (q.A_star / q.A_vertex[i] - q.phi_tail / q.angle_sum[i]), 0.0)
    predicted = -0.5 * (np.bincount(i, r_head, mesh.nV) + np.bincount(j, r_tail, mesh.nV))
    lc = Connection.levi_civita(mesh, dual)
    eta = Connection.hinge(mesh)
    actual = unwrapped_holonomy(mesh, lc.alpha - eta.alpha)
    inner = ~mesh.is_boundary_vertex
    return float(np.abs(predicted - actual)[inner].max()) if inner.any() else 0.0


def connection_statistics(mesh, dual: str) -> dict:
    """Numbers describing α^LC on ``dual`` against η (see module docstring)."""
    t0 = time.perf_counter()
    lc = Connection.levi_civita(mesh, dual)
    t_build = time.perf_counter() - t0
    eta = Connection.hinge(mesh)
    delta = lc - eta
    interior_e = ~mesh.is_boundary_edge
    inner_v = ~mesh.is_boundary_vertex
    q = dec.dual_quantities(mesh, dual)
    curv = lc.curvature()
    K = mesh.angle_defect
    hol_eta = eta.vertex_holonomy()
    stats = {
        "dual": dual,
        "build_seconds": t_build,
        "lc_minus_eta_max": float(np.abs(delta[interior_e]).max()) if interior_e.any() else 0.0,
        "lc_minus_eta_rms": float(np.sqrt(np.mean(delta[interior_e] ** 2))) if interior_e.any() else 0.0,
        "hinge_holonomy_residual": float(np.abs(wrap_angle(hol_eta - K)[inner_v]).max()) if inner_v.any() else 0.0,
        "curvature_identity_residual": curvature_identity_residual(mesh, dual),
        "lc_curvature_minus_defect_max": float(np.abs(curv - K)[inner_v].max()) if inner_v.any() else 0.0,
        "negative_dual_edge_areas": int((q.A_star[interior_e] <= 0).sum()),
        "negative_boundary_dual_edge_areas": int((q.A_star[~interior_e] < 0).sum()),
        "negative_dual_cell_areas": int((q.A_vertex <= 0).sum()),
    }
    if mesh.is_closed:
        stats["gauss_bonnet_residual"] = float(np.nansum(curv) - 2 * np.pi * mesh.euler_characteristic)
    else:
        stats["gauss_bonnet_residual"] = float(np.nansum(curv) + lc.boundary_turning().sum()
                                               - 2 * np.pi * mesh.euler_characteristic)
    # torsion of the hinge map relative to α^LC and its Hodge split
    tau = eta.alpha - lc.alpha
    tau[mesh.is_boundary_edge] = 0.0
    hd = hodge.hodge_decomposition(mesh, tau)
    n = lambda a: float(np.sqrt(max(hodge.norm2(mesh, a, hd.star), 0.0)))
    stats.update({
        "hodge_star": hd.star,
        "torsion_of_hinge_norm": n(tau),
        "torsion_exact_norm": n(hd.exact),
        "torsion_coexact_norm": n(hd.coexact),
        "torsion_harmonic_norm": n(hd.harmonic),
    })
    return stats


def intrinsic_summary(mesh, T, R=None) -> dict:
    """What the intrinsic Delaunay triangulation T (and its boundary refinement R) change: flips,
    inserted boundary vertices, and the non-positive circumcentric dual edge areas (cotan weights)
    on interior edges and the negative ones on boundary edges, before and after."""
    R = T if R is None else R

    def neg(m):
        A, b = dec.dual_quantities(m, "circumcentric").A_star, m.is_boundary_edge
        return int((A[~b] <= 0).sum()), int((A[b] < 0).sum())
    n_in, n_t, n_r = neg(mesh), neg(T.mesh), neg(R.mesh)
    return {"flips": T.n_flips, "edges_flipped": int(T.flipped.sum()), "multi_edges": T.stats["multi_edges"],
            "mollified_by": T.mollified_by, "negative_circumcentric_dual_edge_areas_input": n_in[0],
            "negative_circumcentric_dual_edge_areas_intrinsic": n_t[0],
            "negative_boundary_dual_edge_areas_input": n_in[1], "negative_boundary_dual_edge_areas_intrinsic": n_t[1],
            "refined_inserted_vertices": R.n_inserted, "refined_split_rounds": R.split_rounds,
            "refined_flips": R.n_flips, "negative_circumcentric_dual_edge_areas_refined": n_r[0],
            "negative_boundary_dual_edge_areas_refined": n_r[1]}


def run(mesh_path=None, out=DEFAULT_OUT, dual: str = "barycentric", pictures: bool = True,
        repair: bool = False, intrinsic: bool = False) -> dict:
    """Compute the statistics for every dual, write ``stats.json``, ``connections.npz`` and PNGs
    (``intrinsic``: on the intrinsic Delaunay triangulation, module docstring)."""
    dec.check_dual(dual)
    mesh = read_mesh(mesh_path, default=DEFAULT_MESH, repair=repair)
    out = out_dir(out)
    summary = mesh.summary()
    T0 = triangulation_of(mesh)
    T = triangulation_of(mesh, refine_boundary=True)   # boundary-refined (T0 itself when nothing to split)
    cm = T.mesh if intrinsic else mesh              # the triangulation the connections live on
    per_dual = {}
    for d in DUALS:
        try:
            per_dual[d] = connection_statistics(cm, d)
        except Exception as exc:  # a dual may be undefined on a bad mesh; report, do not stop
            per_dual[d] = {"dual": d, "error": str(exc)}
    result = {"mesh": summary, "duals": per_dual, "chosen_dual": dual, "intrinsic": bool(intrinsic),
              "intrinsic_delaunay": intrinsic_summary(mesh, T0, T), "files": []}
    eta = Connection.hinge(cm)
    lc = Connection.levi_civita(cm, dual)
    write_npz(out / "connections.npz", F=cm.F, E=cm.E, eta=eta.alpha,
              alpha_lc=lc.alpha, K=cm.angle_defect, lc_curvature=lc.curvature(),
              **({"V": mesh.V} if not intrinsic else {"edges": T.edges, "lengths": T.lengths,
                                                       "inserted_edge": T.inserted_edge, "inserted_t": T.inserted_t}),
              **{f"alpha_lc_{d}": Connection.levi_civita(cm, d).alpha
                 for d in DUALS if "error" not in per_dual[d]})
    result["files"].append(str(out / "connections.npz"))
    if pictures:
        draw(result, _pictures, mesh, eta, lc, dual, out, T if intrinsic else None)
    write_json(out / "stats.json", result)
    result["files"].append(str(out / "stats.json"))
    return result


def _pictures(mesh, eta, lc, dual, out, T=None) -> list:
    """The three pictures on ``mesh``; with ``T`` (the connections live on its intrinsic
    triangulation) per-vertex values are the same vertices' and per-face values are read at
    the intrinsic face containing each face's barycentre."""
    from .. import render

    files = []
    cm = mesh if T is None else T.mesh
    nv = mesh.nV                                    # the input's vertices (an inserted one comes after)
    A = dec.dual_quantities(cm, dual).A_vertex[:nv]
    inner = ~mesh.is_boundary_vertex
    with np.errstate(divide="ignore", invalid="ignore"):
        K_density = np.where(inner, mesh.angle_defect / A, 0.0)
        lc_density = np.where(inner, np.nan_to_num(lc.curvature()[:nv]) / A, 0.0)
    vmax = float(np.percentile(np.abs(K_density[inner]), 90)) if inner.any() else 1.0
    delta = np.abs(lc - eta)
    face_delta = delta[cm.he_edge].reshape(-1, 3).max(axis=1)
    if T is not None:
        face_delta = face_delta[face_points_to_intrinsic(T, np.arange(mesh.nF))[0]]
    for name, title, values, on, kw in [
        ("curvature.png", "angle defect K_i / A_i", K_density, "vertices",
         dict(cmap="coolwarm", vminmax=(-vmax, vmax))),
        ("lc_curvature.png", "curvature of α^LC / A_i", lc_density, "vertices",
         dict(cmap="coolwarm", vminmax=(-vmax, vmax))),
        ("lc_minus_eta.png", "|α^LC − η| (max over a face's edges)", face_delta, "faces",
         dict(cmap="viridis", vminmax=(0.0, float(np.percentile(face_delta, 98)) or 1.0))),
    ]:
        with render.figure(out / name) as fig:
            fig.mesh(mesh.V, mesh.F).scalar(title, values, on=on, **kw)
        files.append(str(out / name))
    where = "" if T is None else ", iDT"
    panel = render.render_panels([out / "curvature.png", out / "lc_curvature.png", out / "lc_minus_eta.png"],
                                 out / "summary.png",
                                 titles=["angle defect density", f"α^LC curvature ({dual}{where})",
                                         f"|α^LC − η| (clipped at 98th percentile{where})"])
    files.append(str(panel))
    return files


def _print(result) -> None:
    m = result["mesh"]
    print(f"{m['name']}: V={m['vertices']} E={m['edges']} F={m['faces']} χ={m['euler_characteristic']} "
          f"genus={m['genus']} boundary loops={m['boundary_loops']} components={m['components']} "
          f"min angle={m['min_angle_deg']:.2f}°")
    for note in m["notes"]:
        print(f"  note: {note}")
    it = result["intrinsic_delaunay"]
    print(f"  intrinsic Delaunay: {it['flips']} flips; non-positive circumcentric dual edge areas "
          f"{it['negative_circumcentric_dual_edge_areas_input']} → {it['negative_circumcentric_dual_edge_areas_intrinsic']}; "
          f"boundary edges {it['negative_boundary_dual_edge_areas_input']} → "
          f"{it['negative_boundary_dual_edge_areas_intrinsic']} → {it['negative_boundary_dual_edge_areas_refined']} "
          f"with {it['refined_inserted_vertices']} boundary vertices inserted"
          + ("  (statistics below on the boundary-refined intrinsic triangulation)" if result["intrinsic"] else ""))
    cols = ["build_seconds", "lc_minus_eta_rms", "lc_minus_eta_max", "gauss_bonnet_residual",
            "hinge_holonomy_residual", "curvature_identity_residual", "negative_dual_edge_areas",
            "negative_boundary_dual_edge_areas",
            "torsion_of_hinge_norm", "torsion_exact_norm", "torsion_coexact_norm", "torsion_harmonic_norm"]
    print(f"  {'quantity':32s}" + "".join(f"{d:>15s}" for d in result["duals"]))
    for c in cols:
        row = []
        for d, s in result["duals"].items():
            v = s.get(c, s.get("error", "")[:14] if c == cols[0] else "")
            row.append(f"{v:15.3e}" if isinstance(v, float) else f"{str(v):>15s}")
        print(f"  {c:32s}" + "".join(row))


def parser():
    ap = base_parser("connections", "α^LC and torsion statistics of a mesh (paper Eq. 10–11) for every dual, "
                     "with pictures of the angle defect, the curvature of α^LC and |α^LC − η|.", DEFAULT_OUT,
                     mesh_help=f"triangle mesh (OBJ, OFF, PLY, STL); default: bundled {DEFAULT_MESH}")
    ap.add_argument("--dual", default="barycentric", choices=DUALS,
                    help="dual of α^LC in the pictures (barycentric, circumcentric, mixed; default barycentric); "
                         "the statistics cover all three")
    add_intrinsic_flag(ap, default=False)
    add_pictures_flag(ap)
    add_camera_flag(ap)
    return ap


def main(argv=None) -> dict:
    a = parse_args(parser(), argv)
    result = run_main(run, a.mesh, out=a.out, dual=a.dual, pictures=not a.no_pictures, repair=a.repair,
                      intrinsic=a.intrinsic)
    _print(result)
    return result


if __name__ == "__main__":
    main()
