"""Benchmark (accuracy and speed): face fields on the input triangulation or on its intrinsic
Delaunay triangulation — the measurements behind ``torsion.intrinsic.transfer.FACE_FIELDS_INTRINSIC``
(issue 18, "for face-based apps choose the default by measurement").

1. **Smoothest face fields, jittered spheres** (``--jitters``, ``--seeds``, ``--levels``): the
   smallest eigenvalue λ of the face connection Laplacian (Knöppel et al. 2013, α^LC, n = 1 and 4)
   against the smooth one, λ = n on the unit sphere (the Bochner Laplacian on sections of T^{⊗n},
   spin weight n: eigenvalues l(l+1) − n², l ≥ n).
2. **Smoothest face fields, ellipsoid** (a, b, c = 1, 0.8, 0.6, jitter 0.2): λ against a reference
   from the regular ellipsoid meshes of levels 6 and 7 on their intrinsic Delaunay triangulations
   (Richardson, second order).
3. **Curvature-aligned face fields**: the peanut surface of revolution (principal directions:
   meridians and parallels) and the ellipsoid (closed-form principal directions,
   ``torsion.studies.smooth.Ellipsoid``): angle between the field and the principal directions
   at the face barycentres away from the umbilics (median, p95), the singularities, and for the pure
   principal line field (n = 2, weight ∞) the distance of its singularities to the four umbilics.
4. **Shared meshes** (``../shared/meshes``): the smoothest cross field (n = 4): singular vertices, Σ k
   against 4χ, whether the indices read on the input faces are those of the intrinsic solve, and
   the time of ``optimal_field`` on a fresh mesh (one thread, best of 5, the two interleaved; with
   ``intrinsic=True`` it includes building the intrinsic Delaunay triangulation and the face look-ups).

Writes ``benchmarks/results/face_default.{txt,json}`` and ``docs/figures/face_default.png``.

    python benchmarks/bench_face_default.py [--levels 2 3 4 5 6] [--jitters 0.25 0.3] [--seeds 0 1 2]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402
import numpy as np  # noqa: E402

AXES = (1.0, 0.8, 0.6)
SHARED_MESHES = ("camelhead.off", "fertility.off", "chassis-upright.off", "spot.obj", "bumpy-cube.obj")
TRI = (("input", False), ("iDT", True))


def _mesh(V, F, name="mesh"):
    import torsion
    return torsion.Mesh(V, F, name=name)


def _order(h, e):
    from torsion.apps.fig6 import least_squares_order
    return least_squares_order([{"h": a, "e": b} for a, b in zip(h, e)], "e")


def _input_star(m) -> str:
    from torsion.hodge import resolve_star
    return resolve_star(m, "auto")


def smoothest_sphere(levels, jitters, seeds, tol):
    import torsion
    from torsion import meshgen
    rows = []
    for jit in jitters:
        for seed in seeds:
            for level in levels:
                m = _mesh(*meshgen.jittered_icosphere(level, jit, seed))
                for n in (1, 4):
                    for tri, intr in TRI:
                        lam = float(torsion.optimal_field(m, n=n, on="faces", intrinsic=intr, tol=tol).eigenvalue[0])
                        rows.append({"surface": "sphere", "jitter": jit, "seed": seed, "level": level, "faces": m.nF,
                                     "h": m.mean_edge_length, "n": n, "triangulation": tri,
                                     "star": "cotan" if intr else _input_star(m), "eigenvalue": lam,
                                     "exact": float(n), "rel_error": abs(lam / n - 1.0)})
    return rows


def smoothest_ellipsoid(levels, seeds, tol):
    import torsion
    from torsion import meshgen
    ref = {}
    for n in (1, 4):
        lam = [float(torsion.optimal_field(_mesh(*meshgen.ellipsoid(l, *AXES)), n=n, on="faces", intrinsic=True,
                                           tol=tol).eigenvalue[0]) for l in (6, 7)]
        ref[n] = (4 * lam[1] - lam[0]) / 3
    rows = []
    for seed in seeds:
        for level in levels:
            m = _mesh(*meshgen.ellipsoid(level, *AXES, jitter=0.2, seed=seed))
            for n in (1, 4):
                for tri, intr in TRI:
                    lam = float(torsion.optimal_field(m, n=n, on="faces", intrinsic=intr, tol=tol).eigenvalue[0])
                    rows.append({"surface": "ellipsoid", "jitter": 0.2, "seed": seed, "level": level, "faces": m.nF,
                                 "h": m.mean_edge_length, "n": n, "triangulation": tri,
                                 "star": "cotan" if intr else _input_star(m), "eigenvalue": lam, "exact": ref[n],
                                 "rel_error": abs(lam / ref[n] - 1.0)})
    return rows, ref


def _deviation_deg(m, X, d1, n):
    """Angle (degrees, mod 2π/n) between the face vectors X and the directions d1 (projected)."""
    N = m.face_normals
    d = d1 - (d1 * N).sum(1)[:, None] * N
    ang = np.arctan2((np.cross(d, X) * N).sum(1), (X * d).sum(1))
    return np.degrees(np.abs(np.angle(np.exp(1j * n * ang)) / n))


def aligned(levels):
    import torsion
    from torsion import meshgen
    from torsion.studies.smooth import Ellipsoid
    rows = []
    E = Ellipsoid(*AXES)
    U = meshgen.ellipsoid_umbilics(*AXES)
    for level in levels:
        pe = _mesh(*meshgen.surface_of_revolution(level, jitter=0.2, seed=0), name="peanut")
        P = pe.face_barycenters
        th = np.arctan2(P[:, 1], P[:, 0])
        parallels = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
        away_pe = np.abs(P[:, 2]) < 1.0                                  # away from the umbilic poles
        el = _mesh(*meshgen.ellipsoid(level, *AXES, jitter=0.2, seed=3), name="ellipsoid")
        d1 = E.principal_directions(el.face_barycenters)[0]
        away_el = np.linalg.norm(E.lift(el.face_barycenters)[:, None] - U[None], axis=2).min(1) > 0.25
        cases = (("peanut", pe, parallels, away_pe, 4, 1.0), ("ellipsoid", el, d1, away_el, 4, 1.0),
                 ("ellipsoid", el, d1, away_el, 2, 1.0), ("ellipsoid", el, d1, away_el, 2, np.inf))
        for surf, m, d, away, n, w in cases:
            for tri, intr in TRI:
                t = time.perf_counter()
                res = torsion.optimal_field(m, n=n, on="faces", align="curvature", alignment_weight=w, intrinsic=intr)
                sec = time.perf_counter() - t
                dev = _deviation_deg(m, res.vectors, d, n)[away]
                s = res.singularities()
                r = {"surface": surf, "level": level, "faces": m.nF, "h": m.mean_edge_length, "n": n,
                     "weight": w, "triangulation": tri, "median_deg": float(np.median(dev)),
                     "p95_deg": float(np.percentile(dev, 95)), "max_deg": float(dev.max()),
                     "singular_vertices": len(s), "index_sum": int(sum(s.values())), "seconds": sec}
                if surf == "ellipsoid" and n == 2 and s:
                    D = np.linalg.norm(m.V[list(s)][:, None] - U[None], axis=2)
                    r["umbilic_error_h"] = float(D.min(0).max() / m.mean_edge_length)
                rows.append(r)
    return rows


def shared(names, repeat):
    import torsion
    from torsion.intrinsic.transfer import triangulation_of
    rows = []
    for name in names:
        p = harness.SHARED / name
        if not p.exists():
            print(f"skipping {name}: not in {harness.SHARED}")
            continue
        V, F = harness.mesh_arrays(name)
        times = {tri: [] for tri, _ in TRI}
        results, meshes = {}, {}
        for _ in range(repeat):                         # interleaved, so that both see the same load
            for tri, intr in TRI:
                m = _mesh(V, F, name=name)                               # fresh: no cached triangulation
                t = time.perf_counter()
                results[tri] = torsion.optimal_field(m, n=4, on="faces", intrinsic=intr)
                times[tri].append(time.perf_counter() - t)
                meshes[tri] = m
        for tri, intr in TRI:
            res, m = results[tri], meshes[tri]
            s = res.singularities()
            r = {"mesh": name, "faces": m.nF, "chi": m.euler_characteristic, "closed": bool(m.is_closed),
                 "triangulation": tri, "star": "cotan" if intr else _input_star(m),
                 "eigenvalue": float(res.eigenvalue[0]), "singular_vertices": len(s),
                 "index_sum": int(sum(s.values())), "seconds_best": min(times[tri]), "seconds_all": times[tri]}
            if intr:
                T = triangulation_of(m)
                on_T = res.info["intrinsic_result"].singularities()
                r.update(flips=T.n_flips, singular_vertices_on_iDT=len(on_T), indices_match=(s == on_T),
                         **_index_agreement(m, s, on_T))
            rows.append(r)
    return rows


def _index_agreement(m, on_input, on_T) -> dict:
    """How the indices read on the input faces (the moved field) compare with those of the solve
    on the intrinsic triangulation (same vertices): singularities at the same vertex with the same
    index, and of the others how many sit one input edge away from a differing one."""
    same = {v for v, k in on_input.items() if on_T.get(v) == k}
    a = [v for v in on_input if v not in same]
    b = {v for v in on_T if v not in same}
    nb = [set() for _ in range(m.nV)]
    for i, j in m.E:
        nb[i].add(int(j))
        nb[j].add(int(i))
    return {"same": len(same), "differ_input": len(a), "differ_iDT": len(b),
            "differ_moved_one_edge": sum(1 for v in a if nb[v] & b)}


def _fmt(rows, cols, fmts):
    w = {c: max(len(c), *(len(f.format(r.get(c, float("nan"))) if r.get(c) is not None else "—") for r in rows))
         for c, f in zip(cols, fmts)}
    lines = [" ".join(f"{c:>{w[c]}}" for c in cols)]
    for r in rows:
        lines.append(" ".join(f"{(f.format(r[c]) if r.get(c) is not None else '—'):>{w[c]}}" for c, f in zip(cols, fmts)))
    return lines


def report(sph, ell, ref, al, sh) -> str:
    L = []
    L.append("1. smoothest face field, jittered unit spheres: smallest eigenvalue λ vs the smooth λ = n; "
             "relative error |λ/n − 1|, median over seeds; order = least-squares slope over every (seed, level)")
    for jit in sorted(set(r["jitter"] for r in sph)):
        for n in (1, 4):
            for tri, _ in TRI:
                rs = [r for r in sph if r["jitter"] == jit and r["n"] == n and r["triangulation"] == tri]
                lv = sorted(set(r["level"] for r in rs))
                med = [np.median([r["rel_error"] for r in rs if r["level"] == l]) for l in lv]
                stars = sorted(set(r["star"] for r in rs))
                L.append(f"  jitter {jit:.2f} n={n} {tri:>5} ({'/'.join(stars)} ⋆1): "
                         + "  ".join(f"L{l} {e:.2e}" for l, e in zip(lv, med))
                         + f"   order {_order([r['h'] for r in rs], [r['rel_error'] for r in rs]):.2f}"
                         + f"   λ at L{lv[-1]}: {np.median([r['eigenvalue'] for r in rs if r['level'] == lv[-1]]):.5f}")
    L.append("")
    L.append(f"2. smoothest face field, ellipsoid {AXES} (jitter 0.2): |λ/λ_ref − 1|, λ_ref (Richardson of the regular "
             f"level-6/7 iDT): n=1 {ref[1]:.6f}, n=4 {ref[4]:.6f}; median over seeds")
    for n in (1, 4):
        for tri, _ in TRI:
            rs = [r for r in ell if r["n"] == n and r["triangulation"] == tri]
            lv = sorted(set(r["level"] for r in rs))
            med = [np.median([r["rel_error"] for r in rs if r["level"] == l]) for l in lv]
            L.append(f"  n={n} {tri:>5} ({'/'.join(sorted(set(r['star'] for r in rs)))} ⋆1): "
                     + "  ".join(f"L{l} {e:.2e}" for l, e in zip(lv, med))
                     + f"   order {_order([r['h'] for r in rs], [r['rel_error'] for r in rs]):.2f}")
    L.append("")
    L.append("3. curvature-aligned face fields: angle to the principal directions away from the umbilics (degrees), "
             "singularities (count, Σ k = n χ); pure line field (n=2, weight ∞): max distance of an umbilic to the "
             "nearest singular vertex, in mean edge lengths")
    L += ["  " + x for x in _fmt(al, ("surface", "n", "weight", "level", "faces", "triangulation", "median_deg", "p95_deg",
                                      "max_deg", "singular_vertices", "index_sum", "umbilic_error_h"),
                                 ("{}", "{}", "{:g}", "{}", "{}", "{}", "{:.3f}", "{:.3f}", "{:.2f}", "{}", "{}", "{:.2f}"))]
    L.append("")
    L.append("4. shared meshes, smoothest cross field (n=4, faces): singular vertices and Σ k read on the input faces "
             "(4χ on closed meshes); with the iDT: singular vertices of the solve on the iDT, how many are read back "
             "at the same vertex with the same index, how many differ (and of those, how many moved by one input "
             "edge); optimal_field seconds on a fresh mesh (best of the runs, one thread)")
    L += ["  " + x for x in _fmt(sh, ("mesh", "faces", "chi", "triangulation", "star", "flips", "eigenvalue",
                                      "singular_vertices", "index_sum", "singular_vertices_on_iDT", "same",
                                      "differ_input", "differ_moved_one_edge", "seconds_best"),
                                 ("{}", "{}", "{}", "{}", "{}", "{}", "{:.5g}", "{}", "{}", "{}", "{}", "{}", "{}",
                                  "{:.3f}"))]
    for name in dict.fromkeys(r["mesh"] for r in sh):
        a = [r for r in sh if r["mesh"] == name]
        if len(a) == 2:
            L.append(f"  {name}: iDT / input time {a[1]['seconds_best'] / a[0]['seconds_best']:.2f}")
    return "\n".join(L)


def plot(sph, ell, al, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matplotlib.ticker import FixedLocator, NullLocator

    from torsion.io import save_figure

    def h_ticks(ax, rows):
        h = sorted(set(round(float(np.mean([r["h"] for r in rows if r["level"] == l])), 12)
                       for l in set(r["level"] for r in rows)))
        ax.xaxis.set_major_locator(FixedLocator(h))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_xticks(h, [f"{x:.3g}" for x in h])

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    col = {"input": "tab:blue", "iDT": "tab:red"}
    for ax, rows, title in ((axes[0], [r for r in sph if r["jitter"] == max(r["jitter"] for r in sph)],
                             f"smoothest field λ, jittered spheres (jitter {max(r['jitter'] for r in sph):g})"),
                            (axes[1], ell, "smoothest field λ, ellipsoid (jitter 0.2)")):
        for n, ls in ((1, "-"), (4, "--")):
            for tri, _ in TRI:
                rs = [r for r in rows if r["n"] == n and r["triangulation"] == tri]
                lv = sorted(set(r["level"] for r in rs))
                h = [np.mean([r["h"] for r in rs if r["level"] == l]) for l in lv]
                e = [np.median([r["rel_error"] for r in rs if r["level"] == l]) for l in lv]
                star = "/".join(sorted(set(r["star"] for r in rs)))
                ax.loglog(h, e, ls, color=col[tri], marker="o", ms=3.5, label=f"{tri} ({star} ⋆1), n = {n}")
        h = np.array(sorted(set(r["h"] for r in rows)))
        ax.loglog(h, 0.5 * min(r["rel_error"] for r in rows if r["triangulation"] == "iDT") * (h / h.min()) ** 2,
                  color="gray", lw=0.8, ls=(0, (4, 3)), label="slope 2")
        ax.set_title(title, fontsize=10)
        h_ticks(ax, rows)
        ax.set_xlabel("mean edge length h")
        ax.set_ylabel("relative error of the smallest eigenvalue")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, frameon=False)
    ax = axes[2]
    for surf, n, w, ls in (("ellipsoid", 4, 1.0, "-"), ("ellipsoid", 2, 1.0, "--"), ("peanut", 4, 1.0, ":")):
        for tri, _ in TRI:
            rs = [r for r in al if r["surface"] == surf and r["n"] == n and r["weight"] == w and r["triangulation"] == tri]
            ax.loglog([r["h"] for r in rs], [r["p95_deg"] for r in rs], ls, color=col[tri], marker="o", ms=3.5,
                      label=f"{tri}, {surf}, n = {n}")
    ax.set_title("curvature-aligned (weight 1): p95 angle to the principal dir.", fontsize=10)
    h_ticks(ax, [r for r in al if r["surface"] == "ellipsoid"])
    ax.set_xlabel("mean edge length h")
    ax.set_ylabel("degrees (away from umbilics)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, frameon=False)
    fig.suptitle("Face fields on the input triangulation (blue) and on its intrinsic Delaunay triangulation (red)")
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.12, top=0.86, wspace=0.3)
    save_figure(fig, path, dpi=150)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    harness.sweep_arguments(ap, "face_default.png")
    ap.add_argument("--meshes", default=",".join(SHARED_MESHES))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--tol", type=float, default=1e-10, help="eigen-solver tolerance of the λ studies")
    a = ap.parse_args(argv)
    if a.replot:
        import json
        d = json.loads((Path(a.out) / "face_default.json").read_text(encoding="utf-8"))
        plot(d["smoothest_sphere"], d["smoothest_ellipsoid"], d["aligned"], a.figure)
        return
    from torsion.mesh import TorsionWarning
    warnings.simplefilter("ignore", TorsionWarning)
    harness.prepare_torsion()
    load0 = harness.load_average()
    print(load0, flush=True)
    t0 = time.perf_counter()
    sh = shared([x for x in a.meshes.split(",") if x], a.repeat)
    load_shared = harness.load_average()
    print("shared meshes done", load_shared, flush=True)
    sph = smoothest_sphere(a.levels, a.jitters, a.seeds, a.tol)
    print("spheres done", flush=True)
    ell, ref = smoothest_ellipsoid([l for l in a.levels if l >= 3], a.seeds, a.tol)
    print("ellipsoids done", flush=True)
    al = aligned([l for l in a.levels if l >= 3])
    seconds = time.perf_counter() - t0
    load1 = harness.load_average()
    text = report(sph, ell, ref, al, sh)
    header = (f"Face fields: input vs intrinsic Delaunay triangulation; {seconds:.0f} s\n"
              f"{load0} (start), {load_shared} (after the timed shared-mesh runs), {load1} (end)\n"
              f"{harness.sweep_command('bench_face_default.py', a)}\n")
    files = harness.write_results(a.out, "face_default", header, text,
                                  {"load_average": [load0, load_shared, load1], "seconds": seconds,
                                   "smoothest_sphere": sph, "smoothest_ellipsoid": ell,
                                   "ellipsoid_reference": ref, "aligned": al, "shared": sh})
    plot(sph, ell, al, a.figure)
    print(header + "\n" + text)
    print(f"wrote {files[0]}, {files[1]}, {a.figure}")


if __name__ == "__main__":
    main()
