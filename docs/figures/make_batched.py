"""The picture of the batched heat queries (docs/batched.md).

``python docs/figures/make_batched.py [OUT_DIR]`` writes ``logmaps.png``: four log maps (the
default strategy, "hybrid") from four sources spread by farthest-point sampling over spot,
computed by ONE call of :meth:`torsion.heat.VectorHeatSolver.log_maps` — the ``torsion logmap
MESH --sources …`` command (:mod:`torsion.apps.fig1`), whose ``logmaps.png`` is copied here.
The mesh comes from ``../shared/meshes`` (never copied into the repository); without it a
jittered icosphere stands in.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "meshes"


def main(out_dir=None):
    import igl
    import numpy as np

    import torsion
    from torsion import meshgen
    from torsion.apps import fig1
    from torsion.apps.transport import spread_sources

    out = Path(out_dir or REPO / "docs" / "figures")
    warnings.simplefilter("ignore", torsion.TorsionWarning)
    tmp = Path(tempfile.mkdtemp(prefix="make_batched_"))
    path = SHARED / "spot.obj"
    if not path.exists():
        V, F = meshgen.jittered_icosphere(4, jitter=0.2, seed=0)
        path = tmp / "sphere.obj"
        igl.write_triangle_mesh(str(path), V, np.asarray(F, np.int64))
    src = spread_sources(torsion.load_mesh(path), 4)
    res = fig1.run(path, out=tmp / "out", sources=src, style="local_check", progress=False)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy(tmp / "out" / "logmaps.png", out / "logmaps.png")
    print(f"sources {src}; {res['time_log_maps_s']:.3f} s for the {len(src)} log maps; wrote {out / 'logmaps.png'}")
    return out / "logmaps.png"


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
