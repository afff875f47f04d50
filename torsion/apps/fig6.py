"""Fig. 6: convergence of discrete trivial connections to the analytic minimal-torsion trivial
connection on the unit sphere (paper Sec. 4.3, Appendix C; MATH.md §5).

On icospheres of increasing level (regular by default, ``--jitter`` for irregular ones) the
singularities (four points of indices +1, +1, +1, −1, snapped to the nearest vertex) define

* the analytic field (:func:`torsion.sphere_reference.sphere_field`): the unit push-forward
  of the planar minimal-torsion field exp(i Σ n_k arg(z − s_k)) by stereographic projection;
  with a torsion potential f it is rotated by f − f(seed) (:func:`sphere_field_with_torsion`);
* the discrete fields: parallel transport (:func:`torsion.fields.parallel_field`) of the
  analytic direction at a seed face by the LC-based (minimal ⟨τ, τ⟩) and the hinge-based
  (Crane et al. 2010) trivial connections (:func:`torsion.trivial_connection`), with and
  without the torsion potential d1ᵀ f;

and reports the L∞ angle error over a spherical cap ("patch", 30° radius about the point
farthest from the singularities), plus the per-dual-edge connection error, for each Hodge
star of the norm.  The seed face is the patch centre, so the field error there is 0.

Where a face value lives matters (measured): the torsion ⋆1 d0 p rotates the field at an O(1)
rate per unit length, so comparing a face's direction with the analytic field at a point an
O(h) distance away from where the discrete transport "sits" costs O(h).  The cotan star's dual
vertices are the circumcentres: sampled there (``sample="dual"``, also f), the cotan errors
converge at second order; sampled at barycentres, at first order.  The barycentric star
(dual vertices = barycentres) lacks linear precision and stalls (MATH.md §3).  The default
study shows all three.  ``--duals`` adds the circumcentric (or mixed) dual of α^LC (Eq. 10) beside
the barycentric one.

``--intrinsic`` adds the same study on the intrinsic Delaunay triangulation (iDT,
:mod:`torsion.intrinsic`; ``trivial_connection(..., intrinsic=True)``), compared two ways:

* **drop-in** (``sample="barycenter"``): the parallel field moved onto the input faces
  (:func:`torsion.parallel_field` of the :class:`~torsion.intrinsic.IntrinsicForm`: the value of
  the intrinsic face holding each input barycentre) and compared there, with the torsion
  potential given per input face — what a user of the API gets;
* **at the intrinsic dual vertices** (``sample="dual"``): each intrinsic face's value at its own
  dual vertex (the circumcentre of the intrinsic triangle for the cotan star), located on the
  input surface (:func:`torsion.studies.smooth.intrinsic_dual_points`) and turned into the input
  face frame there; f is sampled at those points too.

and the per-dual-edge error of α^LC itself against the exact Levi-Civita transport along the
lifted dual edges, on the input and on the iDT (:func:`connection_errors`; the intrinsic dual
edge c_R → m_e → c_L has its three points located on the input surface,
:func:`torsion.studies.smooth.intrinsic_dual_edge_transport_angles`).

    torsion accuracy fig6 [MESH] [--levels 2 3 4 5 6] [--jitter 0.0] [--out out/fig6] [--intrinsic]

A positional MESH (a triangulated sphere; it is centred and scaled to the unit sphere) adds
one row for that mesh.

Why this file is long: it is one experiment on two triangulations — the evaluation on the input,
on the intrinsic Delaunay triangulation at its own dual vertices and as the drop-in field, the
per-dual-edge connection errors, the tables with their orders and the two pictures all share one
variant bookkeeping (:class:`Variant`) and one set of reference fields.
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import NamedTuple

import numpy as np

from .. import dec, meshgen
from ..errors import InputError
from ..fields import parallel_field, parallel_field_angles
from ..connection import hinge_angles, levi_civita, wrap_angle
from ..intrinsic.transfer import triangulation_of
from ..studies import smooth
from ..mesh import Mesh, TorsionWarning
from ..sphere_reference import angle_error, geodesic_distance, sphere_field, sphere_field_with_torsion
from ..trivial import trivial_connection
from ..io import out_dir, save_figure, write_json, write_npz
from ._common import add_pictures_flag, add_progress_flag, base_parser, parse_args, read_mesh, run_main

#: singularity positions (unit vectors) and indices (Σ = χ = 2)
SINGULARITIES = np.array([[0.0, 0.0, 1.0],
                          [0.94, 0.0, -0.34],
                          [-0.47, 0.81, -0.34],
                          [-0.47, -0.81, -0.34]])
SINGULARITIES /= np.linalg.norm(SINGULARITIES, axis=1, keepdims=True)
INDICES = np.array([1, 1, 1, -1])
KEYS = ("levi_civita", "hinge", "levi_civita+f", "hinge+f")


def torsion_potential(x: np.ndarray) -> np.ndarray:
    """The prescribed torsion potential f(x) on the unit sphere (globally supported, smooth)."""
    return 1.5 * x[:, 2] + np.sin(2.0 * x[:, 0]) * x[:, 1]


def patch_center() -> np.ndarray:
    """The point of the sphere farthest from every singularity (deterministic grid search)."""
    from ..sphere_reference import choose_pole

    return choose_pole(SINGULARITIES)


def sphere_mesh(level: int, jitter: float = 0.0, seed: int = 0) -> Mesh:
    V, F = meshgen.icosphere(level) if jitter == 0 else meshgen.jittered_icosphere(level, jitter, seed)
    return Mesh(V, F, name=f"icosphere{level}" + (f"_j{jitter:g}" if jitter else ""))


def _as_unit_sphere(mesh: Mesh) -> Mesh:
    c = mesh.V.mean(axis=0)
    r = np.linalg.norm(mesh.V - c, axis=1)
    if r.min() <= 0 or np.ptp(r) > 0.02 * r.mean():
        raise InputError(f"fig6 needs a triangulated sphere: the vertex radii about the centroid range "
                         f"from {r.min():.4g} to {r.max():.4g}")
    if not mesh.is_closed or mesh.genus != 0 or mesh.n_components != 1:
        raise InputError("fig6 needs a closed genus-0 mesh of a sphere")
    return Mesh((mesh.V - c) / r.mean(), mesh.F, name=mesh.name)


def sample_points(mesh: Mesh, star: str, sample: str = "dual") -> np.ndarray:
    """Where the face values live: ``"dual"`` = the dual vertex of the star's dual (circumcentres
    for the cotan star, barycentres for the barycentric one), ``"barycenter"`` = barycentres."""
    if sample == "barycenter" or (sample == "dual" and star == "barycentric"):
        return mesh.face_barycenters
    if sample == "dual":
        w = dec.dual_vertex_weights(mesh, "circumcentric")
        return np.einsum("fk,fkd->fd", w, mesh.V[mesh.F])
    raise InputError(f"unknown sample points {sample!r}: choose 'dual' or 'barycenter'")


def _singularities(mesh: Mesh):
    """{vertex: index} of the four singularities snapped to the nearest vertices, and their points."""
    P = mesh.V / np.linalg.norm(mesh.V, axis=1, keepdims=True)
    vs = np.argmin(geodesic_distance(SINGULARITIES, P), axis=1)          # nearest vertices
    if len(set(vs.tolist())) < len(vs):
        raise InputError("mesh too coarse: two singularities snap to the same vertex")
    return {int(v): int(k) for v, k in zip(vs, INDICES)}, P[vs]


def _unit(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _field_errors(cmesh, sing, sp, X, e1, e2, N, rot, star, dual, patch_deg, solve=None) -> dict:
    """The four L∞ field errors and per-dual-edge connection errors of the trivial connections
    on ``cmesh`` (the input or an intrinsic mesh), whose face values are compared at the points X
    (one per face of cmesh) in the frames (e1, e2, N) there; ``rot`` turns a tangent angle in
    cmesh's face frame into those frames (0 on the input)."""
    Xu = _unit(X)
    dist = geodesic_distance(Xu, patch_center()[None])[:, 0]
    patch = dist < np.deg2rad(patch_deg)
    seed = int(np.argmin(dist))
    f = torsion_potential(Xu)
    ref0 = sphere_field(Xu, sp, INDICES)
    reff = sphere_field_with_torsion(Xu, sp, INDICES, f, seed=seed)
    L, Rf = cmesh.edge_faces.T
    ie = (Rf >= 0) & patch[L] & patch[np.maximum(Rf, 0)]
    out = {"patch_faces": int(patch.sum()),
           "min_singularity_distance_deg": float(np.degrees(geodesic_distance(Xu[patch], sp).min()))}
    for key in KEYS:
        reference = "hinge" if key.startswith("hinge") else "levi_civita"
        with_f = key.endswith("+f")
        alpha = trivial_connection(cmesh, None, sing, n=1, reference=reference, star=star, dual=dual,
                                   torsion_potential=f if with_f else None)
        R = reff if with_f else ref0
        th = np.arctan2(np.sum(R * e2, 1), np.sum(R * e1, 1)) - rot        # analytic angle, cmesh frames
        ang = parallel_field_angles(cmesh, None, alpha, seed_face=seed, angle=float(th[seed])) + rot
        Y = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
        out[key] = float(np.abs(angle_error(Y, R, N)[patch]).max())
        ce = wrap_angle(alpha[ie] - (th[L[ie]] - th[Rf[ie]]))
        out["conn_" + key] = float(np.abs(ce).max())
    return out


def evaluate(mesh: Mesh, star: str = "cotan", patch_deg: float = 30.0, sample: str = "dual",
             dual: str = "barycentric") -> dict:
    """L∞ angle errors (radians) on the patch for the four discrete fields on one sphere mesh.

    Keys ``levi_civita``, ``hinge`` (+``+f`` with the torsion potential): field errors;
    ``conn_*``: the per-dual-edge connection errors |wrap(α_e − (θ*_L − θ*_R))| on edges with
    both faces in the patch (θ* the analytic field angle in the face frames: it is parallel for
    the analytic connection, so θ*_L − θ*_R is the analytic transport).  ``dual``: of α^LC.
    """
    sing, sp = _singularities(mesh)
    X = sample_points(mesh, star, sample)
    e1, e2 = mesh.frames
    out = {"faces": mesh.nF, "h": mesh.mean_edge_length,
           "sample": "barycenter" if (sample == "barycenter" or star == "barycentric") else "circumcenter"}
    out.update(_field_errors(mesh, sing, sp, X, e1, e2, mesh.face_normals, 0.0, star, dual, patch_deg))
    return out


def evaluate_intrinsic(mesh: Mesh, star: str = "cotan", patch_deg: float = 30.0, sample: str = "dual",
                       dual: str = "barycentric") -> dict:
    """:func:`evaluate` for the trivial connections solved on the intrinsic Delaunay triangulation
    (module docstring): ``sample="dual"`` compares each intrinsic face at its own dual vertex
    (circumcentre for the cotan star, barycentre for the barycentric one) located on the input
    surface; ``sample="barycenter"`` is the drop-in field on the input faces at their barycentres
    (``conn_*`` are then NaN: the input faces carry no connection of their own)."""
    sing, sp = _singularities(mesh)
    T = triangulation_of(mesh)
    out = {"faces": mesh.nF, "h": mesh.mean_edge_length, "flips": T.n_flips}
    if sample == "dual":
        at = smooth.intrinsic_dual_points(T, "barycentric" if star == "barycentric" else "circumcentric")
        e1, e2 = mesh.frames
        out["sample"] = "intrinsic " + ("barycenter" if star == "barycentric" else "circumcenter")
        out.update(_field_errors(T.mesh, sing, sp, at.points, e1[at.face], e2[at.face], mesh.face_normals[at.face],
                                 at.rotation, star, dual, patch_deg))
        return out
    if sample != "barycenter":
        raise InputError(f"unknown sample points {sample!r}: choose 'dual' or 'barycenter'")
    Xu = _unit(mesh.face_barycenters)
    dist = geodesic_distance(Xu, patch_center()[None])[:, 0]
    patch = dist < np.deg2rad(patch_deg)
    seed = int(np.argmin(dist))
    f = torsion_potential(Xu)
    e1, e2 = mesh.frames
    out.update(sample="input barycenter", patch_faces=int(patch.sum()),
               min_singularity_distance_deg=float(np.degrees(geodesic_distance(Xu[patch], sp).min())))
    for key in KEYS:
        with_f = key.endswith("+f")
        form = trivial_connection(mesh, None, sing, n=1, reference="hinge" if key.startswith("hinge") else "levi_civita",
                                  star=star, dual=dual, torsion_potential=f if with_f else None, intrinsic=True)
        R = sphere_field_with_torsion(Xu, sp, INDICES, f, seed=seed) if with_f else sphere_field(Xu, sp, INDICES)
        ang = float(np.arctan2(R[seed] @ e2[seed], R[seed] @ e1[seed]))
        Y = parallel_field(mesh, None, form, seed_face=seed, angle=ang)
        out[key] = float(np.abs(angle_error(Y, R, mesh.face_normals)[patch]).max())
        out["conn_" + key] = float("nan")
    return out


def connection_errors(mesh: Mesh, duals=("barycentric", "circumcentric")) -> list:
    """Per-dual-edge error of α^LC (Eq. 10) and of the hinge η against the exact Levi-Civita
    transport of the unit sphere along the lifted dual edges (every interior edge), on the input
    and on its intrinsic Delaunay triangulation: rows with ``rms`` / ``max`` (radians)."""
    S = smooth.Sphere()
    T = triangulation_of(mesh)
    rows = []
    for tri in ("input", "intrinsic"):
        for dual in duals:
            if tri == "input":
                cm, psi = mesh, smooth.dual_edge_transport_angles(mesh, S, dual=dual)
            else:
                cm, psi = T.mesh, smooth.intrinsic_dual_edge_transport_angles(T, S, dual=dual)
            ok = np.isfinite(psi)
            lc = wrap_angle(levi_civita(cm, dual=dual)[ok] - psi[ok])
            eta = wrap_angle(hinge_angles(cm)[ok] - psi[ok])
            rows.append({"triangulation": tri, "dual": dual, "faces": mesh.nF, "h": mesh.mean_edge_length,
                         "lc_rms": float(np.sqrt(np.mean(lc ** 2))), "lc_max": float(np.abs(lc).max()),
                         "hinge_rms": float(np.sqrt(np.mean(eta ** 2))), "hinge_max": float(np.abs(eta).max())})
    return rows


class Variant(NamedTuple):
    """One curve of the study: the Hodge star of the norm, where the face values are compared
    (``"dual"``: the star's dual vertices; ``"barycenter"``: the input faces' barycentres — the
    drop-in field on the intrinsic triangulation), the dual of α^LC, and the triangulation the
    connection is solved on (``"input"`` or ``"intrinsic"``)."""
    star: str
    sample: str
    dual: str = "barycentric"
    triangulation: str = "input"


#: (star, sample) variants of the default study: the cotan star sampled at its dual vertices
#: (circumcentres) and at barycentres, and the barycentric star (at its dual vertices, barycentres)
VARIANTS = (Variant("cotan", "dual"), Variant("cotan", "barycenter"), Variant("barycentric", "dual"))

_DUAL_TAG = {"barycentric": "", "circumcentric": ", circ. α^LC", "mixed": ", mixed α^LC"}


def variant_name(star: str, sample: str, dual: str = "barycentric", triangulation: str = "input") -> str:
    if triangulation == "intrinsic":
        if sample == "barycenter":
            return f"iDT {star} ⋆1, drop-in @ input barycentres" + _DUAL_TAG[dual]
        return f"iDT {star} ⋆1 @ iDT {'barycentres' if star == 'barycentric' else 'circumcentres'}" + _DUAL_TAG[dual]
    where = "barycentres" if (sample == "barycenter" or star == "barycentric") else "circumcentres"
    return f"{star} ⋆1 @ {where}" + _DUAL_TAG[dual]


def convergence(levels=(2, 3, 4, 5, 6), variants=VARIANTS, jitter: float = 0.0, patch_deg: float = 30.0,
                seed: int = 0, progress: bool = False) -> list:
    """One row per (level, variant): faces, mean edge length h, the four field errors and the
    four per-edge connection errors (see :func:`evaluate`, :func:`evaluate_intrinsic`).
    ``variants``: :class:`Variant` s or (star, sample[, dual, triangulation]) tuples."""
    rows = []
    variants = [Variant(*v) for v in variants]
    it = [(l, v) for l in levels for v in variants]
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="fig6", unit="mesh")
    meshes = {}
    for level, v in it:
        if level not in meshes:
            meshes[level] = sphere_mesh(level, jitter, seed)
        t = time.perf_counter()
        ev = evaluate_intrinsic if v.triangulation == "intrinsic" else evaluate
        r = ev(meshes[level], star=v.star, patch_deg=patch_deg, sample=v.sample, dual=v.dual)
        r.update(level=level, star=v.star, dual=v.dual, triangulation=v.triangulation, variant=variant_name(*v),
                 jitter=jitter, seed=seed, seconds=time.perf_counter() - t)
        rows.append(r)
    return rows


def connection_convergence(levels=(2, 3, 4, 5, 6), jitter: float = 0.0, seed: int = 0,
                           duals=("barycentric", "circumcentric")) -> list:
    """:func:`connection_errors` on every level: rows with ``level``, ``jitter``, ``seed``."""
    rows = []
    for level in levels:
        for r in connection_errors(sphere_mesh(level, jitter, seed), duals):
            r.update(level=level, jitter=jitter, seed=seed)
            rows.append(r)
    return rows


def least_squares_order(rows, key) -> float:
    """Slope of the least-squares line through (log h, log error) over ``rows`` (NaN with fewer
    than two finite points)."""
    h = np.array([r["h"] for r in rows], float)
    e = np.array([r[key] for r in rows], float)
    ok = np.isfinite(e) & (e > 0)
    if ok.sum() < 2 or np.ptp(np.log(h[ok])) == 0:
        return float("nan")
    return float(np.polyfit(np.log(h[ok]), np.log(e[ok]), 1)[0])


def _rate(a, b, key):
    """Observed order log(e_a/e_b)/log(h_a/h_b)."""
    return float(np.log(a[key] / b[key]) / np.log(a["h"] / b["h"]))


def format_table(rows) -> str:
    cols = KEYS + ("conn_levi_civita", "conn_hinge")
    head = ("LC", "hinge", "LC+f", "hinge+f", "conn LC", "conn hinge")
    w = max([30] + [len(r["variant"]) for r in rows])
    lines = ["L∞ angle errors (rad) on the patch: fields (LC/hinge-based, ±torsion potential) and "
             "per-dual-edge connection errors",
             f"{'variant':>{w}} {'level':>5} {'faces':>8} {'h':>7} " + " ".join(f"{k:>10}" for k in head)]
    for r in rows:
        lines.append(f"{r['variant']:>{w}} {str(r['level']):>5} {r['faces']:>8} {r['h']:7.4f} "
                     + " ".join(f"{r[k]:10.3e}" for k in cols))
    for v in dict.fromkeys(r["variant"] for r in rows):
        rs = [r for r in rows if r["variant"] == v and r["level"] != "mesh"]
        if len(rs) > 1:
            lines.append(f"{v:>{w}} observed order over the last two levels: "
                         + ", ".join(f"{h} {_rate(rs[-2], rs[-1], k):.2f}" for h, k in zip(head, cols)))
            lines.append(f"{'':>{w}} least-squares order over all levels:   "
                         + ", ".join(f"{h} {least_squares_order(rs, k):.2f}" for h, k in zip(head, cols)))
    return "\n".join(lines)


def format_connection_table(rows) -> str:
    """The per-dual-edge α^LC / hinge errors of :func:`connection_convergence`, with orders."""
    lines = ["per-dual-edge error of α^LC (Eq. 10) and of the hinge η against the exact Levi-Civita transport "
             "along the lifted dual edges (all interior edges, rad)",
             f"{'triangulation':>13} {'dual':>13} {'level':>5} {'faces':>7} {'h':>7} {'LC rms':>10} {'LC max':>10} "
             f"{'hinge rms':>10} {'hinge max':>10}"]
    for r in rows:
        lines.append(f"{r['triangulation']:>13} {r['dual']:>13} {r['level']:>5} {r['faces']:>7} {r['h']:7.4f} "
                     f"{r['lc_rms']:10.3e} {r['lc_max']:10.3e} {r['hinge_rms']:10.3e} {r['hinge_max']:10.3e}")
    for key in dict.fromkeys((r["triangulation"], r["dual"]) for r in rows):
        rs = [r for r in rows if (r["triangulation"], r["dual"]) == key]
        if len(rs) > 1:
            lines.append(f"{key[0]:>13} {key[1]:>13} least-squares order: "
                         + ", ".join(f"{k} {least_squares_order(rs, k):.2f}"
                                     for k in ("lc_rms", "lc_max", "hinge_rms", "hinge_max")))
    return "\n".join(lines)


def plot(rows, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, NullLocator

    fig, axes = plt.subplots(1, 2, figsize=(11, 5.4), sharey=True)
    variants = list(dict.fromkeys(r["variant"] for r in rows if r["level"] != "mesh"
                                  and r.get("triangulation", "input") == "input"
                                  and r.get("dual", "barycentric") == "barycentric"))
    styles = ["-", "--", ":", "-."]
    colors = {"levi_civita": "tab:red", "hinge": "tab:blue"}
    markers = {"levi_civita": "o", "hinge": "s"}
    for ax, suffix, title in [(axes[0], "", "minimal torsion"), (axes[1], "+f", "prescribed torsion d1ᵀf")]:
        hs = None
        for vi, v in enumerate(variants):
            rs = [r for r in rows if r["variant"] == v and r["level"] != "mesh"]
            h = np.array([r["h"] for r in rs])
            hs = h
            for ref in ("levi_civita", "hinge"):
                e = np.array([r[ref + suffix] for r in rs])
                label = f"{'LC' if ref == 'levi_civita' else 'hinge'}-based, {v}"
                ax.loglog(h, e, styles[vi % 4], color=colors[ref], marker=markers[ref], ms=5 if ref == "hinge" else 3.5,
                          mfc="none" if ref == "hinge" else None, label=label)
            if len(h) > 1 and vi < 2:            # slope guides under the two cotan curves
                p = 2 if vi == 0 else 1
                e = np.array([r["levi_civita" + suffix] for r in rs])
                ax.loglog(h, 0.45 * e[-1] * (h / h[-1]) ** p, color="gray", lw=0.9, ls=(0, (4, 3)),
                          label=f"slope {p}" if suffix == "" else None)
        if hs is not None and len(hs):
            ax.xaxis.set_major_locator(FixedLocator(hs))
            ax.xaxis.set_minor_locator(NullLocator())
            ax.set_xticks(hs, [f"{x:.3g}" for x in hs])
        ax.set_title(title)
        ax.set_xlabel("mean edge length h (icosphere levels)")
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel("L∞ angle error on the patch (rad)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("Fig. 6: trivial fields vs the analytic minimal-torsion sphere field")
    fig.tight_layout(rect=(0, 0.17, 1, 1))
    save_figure(fig, path, dpi=150)
    plt.close(fig)


#: the curves of :func:`plot_intrinsic`: (triangulation, sample, colour, line style, label)
_INTRINSIC_CURVES = (("input", "dual", "tab:blue", "-", "input, at circumcentres"),
                     ("input", "barycenter", "tab:blue", ":", "input, at barycentres"),
                     ("intrinsic", "dual", "tab:red", "-", "iDT, at iDT circumcentres"),
                     ("intrinsic", "barycenter", "tab:red", ":", "iDT drop-in, at input barycentres"))


def _median_band(rs, key):
    """(h, median, min, max) of ``key`` per level over the rows (several seeds)."""
    levels = sorted(set(r["level"] for r in rs))
    h, med, lo, hi = [], [], [], []
    for l in levels:
        e = np.array([r[key] for r in rs if r["level"] == l], float)
        h.append(np.mean([r["h"] for r in rs if r["level"] == l]))
        med.append(np.median(e))
        lo.append(e.min())
        hi.append(e.max())
    return tuple(np.array(x) for x in (h, med, lo, hi))


def plot_intrinsic(rows, path, connection_rows=None, title=None) -> None:
    """The input-vs-iDT picture (cotan star, LC-based): one row of panels per dual of α^LC
    (minimal torsion, prescribed torsion, and with ``connection_rows`` the per-dual-edge α^LC error);
    several rows per level (seeds) are drawn as the median with a min–max band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    duals = list(dict.fromkeys(r["dual"] for r in rows if r["star"] == "cotan"))
    ncol = 3 if connection_rows else 2
    fig, axes = plt.subplots(len(duals), ncol, figsize=(4.6 * ncol, 3.9 * len(duals)), squeeze=False)
    for i, dual in enumerate(duals):
        for j, (suffix, what) in enumerate((("", "minimal torsion"), ("+f", "prescribed torsion d1ᵀf"))):
            ax = axes[i, j]
            for tri, sample, col, ls, label in _INTRINSIC_CURVES:
                rs = [r for r in rows if r["star"] == "cotan" and r["dual"] == dual and r["triangulation"] == tri
                      and (r["sample"].endswith("circumcenter") if sample == "dual" else
                           r["sample"].endswith("barycenter")) and r["level"] != "mesh"]
                if not rs:
                    continue
                h, med, lo, hi = _median_band(rs, "levi_civita" + suffix)
                ax.loglog(h, med, ls, color=col, marker="o", ms=3.5,
                          label=f"{label} (order {least_squares_order(rs, 'levi_civita' + suffix):.2f})")
                if np.any(hi > lo):
                    ax.fill_between(h, lo, hi, color=col, alpha=0.15, lw=0)
            _slope_guides(ax, rows, dual, suffix)
            lo_y, hi_y = ax.get_ylim()
            ax.set_ylim(lo_y / 60.0, hi_y)                   # room for the legend under the curves
            ax.set_title(f"{what}, {dual} $\\alpha^{{LC}}$", fontsize=10)
            ax.set_xlabel("mean edge length h")
            ax.grid(True, which="major", alpha=0.3)
            ax.legend(fontsize=7, frameon=False, loc="lower right")
        axes[i, 0].set_ylabel("L∞ angle error on the 30° patch (rad)")
        if connection_rows:
            ax = axes[i, 2]
            for tri, col in (("input", "tab:blue"), ("intrinsic", "tab:red")):
                rs = [r for r in connection_rows if r["triangulation"] == tri and r["dual"] == dual]
                if not rs:
                    continue
                for key, ls in (("lc_rms", "-"), ("lc_max", "--")):
                    h, med, lo, hi = _median_band(rs, key)
                    ax.loglog(h, med, ls, color=col, marker="o", ms=3.5,
                              label=f"{'input' if tri == 'input' else 'iDT'} {key[3:]} "
                                    f"(order {least_squares_order(rs, key):.2f})")
            ax.set_title(f"$\\alpha^{{LC}}$ per dual edge vs exact transport, {dual}", fontsize=10)
            ax.set_xlabel("mean edge length h")
            ax.set_ylabel("error (rad)")
            ax.grid(True, which="major", alpha=0.3)
            ax.legend(fontsize=7, frameon=False, loc="upper left")
            _h_ticks(ax, h)
    fig.suptitle(title or "Fig. 6 on the input and on its intrinsic Delaunay triangulation (cotan ⋆1, LC-based)")
    fig.subplots_adjust(left=0.07, right=0.985, bottom=0.08, top=0.9, wspace=0.28, hspace=0.38)  # no tight_layout pass
    save_figure(fig, path, dpi=150)
    plt.close(fig)


def _slope_guides(ax, rows, dual, suffix):
    """Slope-1 and slope-2 guides under the curves, anchored at the finest level."""
    rs = [r for r in rows if r["star"] == "cotan" and r["dual"] == dual and r["level"] != "mesh"]
    if not rs:
        return
    finest = max(r["level"] for r in rs)
    h = np.array(sorted(set(np.mean([r["h"] for r in rs if r["level"] == l]) for l in set(r["level"] for r in rs))))
    e = [r["levi_civita" + suffix] for r in rs if r["level"] == finest]
    for p, ls, e0 in ((1, (0, (1, 2)), 0.5 * max(e)), (2, (0, (4, 3)), 0.5 * min(e))):
        ax.loglog(h, e0 * (h / h[0]) ** p, color="gray", lw=0.8, ls=ls, label=f"slope {p}")
    _h_ticks(ax, h)


def _h_ticks(ax, h):
    """Ticks at the meshes' mean edge lengths, plainly labelled (no overlapping minor labels)."""
    from matplotlib.ticker import FixedLocator, NullLocator

    ax.xaxis.set_major_locator(FixedLocator(h))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xticks(h, [f"{x:.3g}" for x in h])


def _parse_variants(stars, samples, duals=("barycentric",), intrinsic: bool = False):
    out = []
    for dual in duals:
        if dual not in ("barycentric", "circumcentric", "mixed"):
            raise InputError(f"unknown dual {dual!r}: choose barycentric, circumcentric or mixed")
        for star in stars:
            if star not in ("cotan", "barycentric"):
                raise InputError(f"unknown Hodge star {star!r}: choose cotan or barycentric")
            for sample in samples:
                if sample not in ("dual", "barycenter"):
                    raise InputError(f"unknown sample points {sample!r}: choose dual or barycenter")
                for tri in ("input", "intrinsic") if intrinsic else ("input",):
                    if tri == "input" and star == "barycentric" and any(
                            v[:3] == (star, other, dual) and v.triangulation == "input"
                            for v in out for other in ("dual", "barycenter")):
                        continue                 # the same points for the barycentric star
                    out.append(Variant(star, sample, dual, tri))
    return tuple(out)


def _tag(v: Variant) -> str:
    if v.triangulation == "intrinsic":
        where = "dropin" if v.sample == "barycenter" else ("bary" if v.star == "barycentric" else "circ")
    else:
        where = "bary" if (v.sample == "barycenter" or v.star == "barycentric") else "circ"
    return f"{v.star}_{where}" + ("" if v.dual == "barycentric" else f"_{v.dual}") \
        + ("_idt" if v.triangulation == "intrinsic" else "")


def run(mesh_path=None, out="out/fig6", levels=(2, 3, 4, 5, 6), jitter: float = 0.0,
        stars=("cotan", "barycentric"), samples=("dual", "barycenter"), patch_deg: float = 30.0,
        seed: int = 0, pictures: bool = True, progress: bool = True, repair: bool = False,
        duals=("barycentric",), intrinsic: bool = False) -> dict:
    """Compute the convergence table; write ``fig6.png``, ``fig6.npz`` and ``fig6.json``
    (``intrinsic``: also the rows on the intrinsic Delaunay triangulation, the α^LC per-dual-edge
    table, and ``fig6_intrinsic.png``)."""
    levels = tuple(int(l) for l in levels)
    if len(levels) == 0 or min(levels) < 1:
        raise InputError(f"levels must be icosphere levels ≥ 1, got {levels}")
    if not 0 <= jitter <= 0.3:
        raise InputError(f"jitter must be in [0, 0.3], got {jitter}")
    if not 0 < patch_deg < 60:
        raise InputError(f"patch radius must be in (0°, 60°), got {patch_deg}")
    variants = _parse_variants(stars, samples, tuple(duals), bool(intrinsic))
    out = out_dir(out)
    conn_rows = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorsionWarning)
        rows = convergence(levels, variants, jitter, patch_deg, seed, progress=progress)
        if intrinsic:
            conn_rows = connection_convergence(levels, jitter, seed, tuple(d for d in duals if d != "mixed")
                                               or ("barycentric",))
        if mesh_path is not None:
            m = _as_unit_sphere(read_mesh(mesh_path, repair=repair))
            for v in variants:
                ev = evaluate_intrinsic if v.triangulation == "intrinsic" else evaluate
                r = ev(m, star=v.star, patch_deg=patch_deg, sample=v.sample, dual=v.dual)
                r.update(level="mesh", star=v.star, dual=v.dual, triangulation=v.triangulation,
                         variant=variant_name(*v), jitter=None, name=m.name)
                rows.append(r)
    table = format_table(rows)
    if conn_rows:
        table += "\n\n" + format_connection_table(conn_rows)
    result = {"rows": rows, "table": table, "files": []}
    if conn_rows:
        result["connection_rows"] = conn_rows
    cols = KEYS + tuple("conn_" + k for k in KEYS) + ("h", "faces")
    arrays = {}
    for v in variants:
        name = variant_name(*v)
        for k in cols:
            arrays[f"{k}__{_tag(v)}"] = np.array([r[k] for r in rows if r["variant"] == name])
    write_npz(out / "fig6.npz", singularities=SINGULARITIES, indices=INDICES, **arrays)
    result["files"].append(str(out / "fig6.npz"))
    if pictures:
        plot(rows, out / "fig6.png")
        result["files"].append(str(out / "fig6.png"))
        if intrinsic and any(v.star == "cotan" for v in variants):
            plot_intrinsic(rows, out / "fig6_intrinsic.png", conn_rows)
            result["files"].append(str(out / "fig6_intrinsic.png"))
    write_json(out / "fig6.json", {k: v for k, v in result.items() if k != "table"})
    result["files"].append(str(out / "fig6.json"))
    return result


def parser():
    ap = base_parser("accuracy fig6", "Fig. 6: L∞ error of LC-based and hinge-based trivial fields vs the analytic "
                     "sphere field under refinement (with and without a torsion potential).", "out/fig6",
                     mesh_help="a triangulated sphere to add as one more row (optional; icospheres otherwise)")
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4, 5, 6], help="icosphere levels")
    ap.add_argument("--jitter", type=float, default=0.0, help="tangential vertex jitter (0 = regular icospheres)")
    ap.add_argument("--stars", nargs="+", default=["cotan", "barycentric"], help="Hodge stars of the norm")
    ap.add_argument("--samples", nargs="+", default=["dual", "barycenter"],
                    help="where face values are compared: the star's dual vertices and/or barycentres")
    ap.add_argument("--duals", nargs="+", default=["barycentric"],
                    help="duals of α^LC (Eq. 10): barycentric, circumcentric, mixed")
    ap.add_argument("--patch-deg", type=float, default=30.0, help="radius of the error patch (degrees)")
    ap.add_argument("--seed", type=int, default=0, help="jitter seed")
    ap.add_argument("--intrinsic", action=argparse.BooleanOptionalAction, default=False,
                    help="also solve on the intrinsic Delaunay triangulation: the drop-in field at the input "
                         "barycentres and the values at the intrinsic dual vertices, the α^LC per-dual-edge "
                         "errors, fig6_intrinsic.png (default: the input triangulation only)")
    add_pictures_flag(ap, "table only, no fig6.png")
    add_progress_flag(ap)
    return ap


def main(argv=None) -> dict:
    a = parse_args(parser(), argv)
    result = run_main(run, a.mesh, out=a.out, levels=a.levels, jitter=a.jitter, stars=a.stars,
                      samples=a.samples, patch_deg=a.patch_deg, seed=a.seed, pictures=not a.no_pictures,
                      progress=not a.no_progress, repair=a.repair, duals=a.duals, intrinsic=a.intrinsic)
    print(result["table"])
    return result


if __name__ == "__main__":
    main()
