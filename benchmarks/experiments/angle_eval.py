"""Polar-angle errors of the default log map and of potpourri3d's AffineLocal on one mesh, for
trying a change to the default's angle before any protocol run (the sources, targets and exact
references of benchmarks/bench_logmap_accuracy.py; pooled median and p95 over all sources, and
their ratios; no bootstrap).  Used for the crossing-weight experiment (README.md here).

    python benchmarks/experiments/angle_eval.py TAG "sphere L3|spot.obj|ho:genus-2" [SOURCES] [MORE]

``sphere LK``: the scored jittered icosphere of level K; ``ho:LABEL``: a held-out surface
(``heldout_jobs``); else a shared mesh.  MMP references are read from / written to ``out/mmp``
(the accuracy benchmark's cache); potpourri3d's errors are cached in ``out/angle_eval``.
"""
import os
import sys
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks"))

import numpy as np  # noqa: E402

import bench_logmap_accuracy as B  # noqa: E402
import torsion  # noqa: E402
from torsion import meshgen  # noqa: E402


def job(name):
    if name.startswith("sphere L"):
        lv = int(name[8:])
        return torsion.Mesh(*meshgen.jittered_icosphere(lv, jitter=0.25, seed=lv)), True
    if name.startswith("ho:"):
        for label, make, sphere in B.heldout_jobs():
            if label == name[3:]:
                return make(), sphere
        raise SystemExit(f"no held-out surface {name[3:]!r}")
    return torsion.load_mesh(B.SHARED / name), False


def errors(name, n_sources=8, more=24, paths=100):
    """(ours, AffineLocal): per source, the angle errors (degrees) at its targets."""
    import potpourri3d as pp3d
    mesh, sphere = job(name)
    label = name[3:] if name.startswith("ho:") else name
    srcs = B.pick_sources(mesh, n_sources, 0, more)
    rng = np.random.default_rng(1)
    refs = [B.reference(mesh, label, sphere, s, paths, rng, REPO / "out" / "mmp") for s in srcs]
    T, S = B._idt_setup(mesh)
    ours = []
    for s, (_, tg, ex) in zip(srcs, refs):
        z = B.to_input_frame(T, s, S.log_map(s, unreachable="nan"))
        ours.append(np.degrees(np.abs(B._wrap(np.angle(z[tg]) - ex)))[np.isfinite(ex)])
    cache = REPO / "out" / "angle_eval" / f"AL-{label.replace(' ', '_')}-{n_sources}-{more}-{paths}.npz"
    if cache.exists():
        z = np.load(cache)
        return ours, [z[f"a{i}"] for i in range(len(srcs))]
    bx, _, bn = pp3d.MeshVectorHeatSolver(mesh.V, mesh.F, use_intrinsic_delaunay=False).get_tangent_frames()
    P = pp3d.MeshVectorHeatSolver(mesh.V, mesh.F)
    peer = []
    for s, (_, tg, ex) in zip(srcs, refs):
        a = np.angle(B.as_complex(P.compute_log_map(s, strategy="AffineLocal"))[tg]) + B._pp3d_x_angle(mesh, bx, bn, s)
        peer.append(np.degrees(np.abs(B._wrap(a - ex)))[np.isfinite(ex)])
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, **{f"a{i}": x for i, x in enumerate(peer)})
    return ours, peer


def main():
    warnings.simplefilter("ignore")
    tag, names = sys.argv[1], sys.argv[2].split("|")
    ns = int(sys.argv[3]) if len(sys.argv) > 3 else 8
    more = int(sys.argv[4]) if len(sys.argv) > 4 else 24
    for name in names:
        o, a = (np.concatenate(x) for x in errors(name, ns, more))
        print(f"{tag:8s} {name:30s} ours median {np.median(o):.4f}° p95 {np.percentile(o, 95):.4f}° | AffineLocal "
              f"{np.median(a):.4f}° / {np.percentile(a, 95):.4f}° | ratio {np.median(o) / np.median(a):.3f} / "
              f"{np.percentile(o, 95) / np.percentile(a, 95):.3f}", flush=True)


if __name__ == "__main__":
    main()
