"""Render every subcommand's pictures of a set of meshes into one folder, plus a contact sheet.

    python tools/gallery.py [MESH ...] [--out out/gallery] [--jobs 2] [--only info,trivial] [--repair]

Default meshes: the public test meshes in ../shared/meshes (those that exist).  For each mesh
and subcommand the command runs as a user runs it (``python -m torsion CMD MESH --out
OUT/<mesh>/<cmd>``); a refusal is recorded as its one-line error.  ``OUT/contact_sheet.png``
tiles the main picture of every (mesh, subcommand) with its name, so that one look shows
whether every picture is upright, legible and uncluttered; ``OUT/gallery.json`` records each
run's status, seconds and error line.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "meshes"
DEFAULT_MESHES = ["spot.obj", "camelhead.off", "fertility.off", "bumpy-cube.obj", "lilium.obj", "mountain.obj",
                  "airplane.obj", "eight.off", "chassis-upright.off", "ogre.obj"]

# column -> (argv after the mesh, picture inside the run folder)
COLUMNS = {
    "info": (["info"], "info.png"),
    "connections": (["connections"], "lc_curvature.png"),
    "trivial": (["trivial"], "fig3_compact.png"),
    "trivial cross": (None, "fig3_cross.png"),                     # same run as "trivial"
    "optimal stripes": (["optimal"], "fig4_torsion_stripes.png"),
    "optimal field": (None, "fig4_torsion_field.png"),             # same run as "optimal"
    "logmap": (["logmap"], "fig1_twisted.png"),
    "distance": (["distance"], "distance.png"),
    "transport": (["transport", "--twist", "1"], "transport_twisted.png"),
    "curvature": (["accuracy", "curvature"], "curvature_difference.png"),
    "view τ (bump)": (["view", "--show", "tau", "--bump", "100:2", "--screenshot", "{out}/view.png"], "view.png"),
    "view distance": (["view", "--show", "distance", "--overlay", "transport", "--screenshot", "{out}/view_distance.png"],
                      "view_distance.png"),
}
RUN_OF = {"trivial cross": "trivial", "optimal field": "optimal stripes"}


def run_one(mesh: Path, column: str, out: Path, repair: bool = False) -> dict:
    argv, _ = COLUMNS[column]
    folder = out / mesh.stem / column.split()[0]
    folder.mkdir(parents=True, exist_ok=True)
    args = [a.format(out=folder) for a in argv]
    cmd = [sys.executable, "-m", "torsion", args[0]] + (args[1:2] if args[0] == "accuracy" else []) + [str(mesh)]
    cmd += args[2:] if args[0] == "accuracy" else args[1:]
    if args[0] != "view":
        cmd += ["--out", str(folder)]
    if repair:
        cmd += ["--repair"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, timeout=1800)
    err = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    warn = [ln for ln in p.stderr.splitlines() if ln.startswith("warning:")]
    return {"mesh": mesh.name, "column": column, "status": "ok" if p.returncode == 0 else "error",
            "seconds": round(time.perf_counter() - t0, 1), "error": err[0] if err else
            (p.stderr.strip().splitlines()[-1] if p.returncode and p.stderr.strip() else ""),
            "warnings": warn, "command": " ".join(cmd[2:])}


def _thumb(png: Path, w: int = 360, h: int = 300):
    """The picture scaled to fit a w × h white cell (nearest-neighbour, no extra dependency)."""
    import matplotlib.image as mpimg
    import numpy as np

    im = mpimg.imread(png)[..., :3]
    if im.dtype != np.float32 and im.max() > 1:
        im = im / 255.0
    s = min(w / im.shape[1], h / im.shape[0])
    ys = (np.arange(int(im.shape[0] * s)) / s).astype(int)
    xs = (np.arange(int(im.shape[1] * s)) / s).astype(int)
    small = im[ys][:, xs]
    cell = np.ones((h, w, 3))
    y0, x0 = (h - small.shape[0]) // 2, (w - small.shape[1]) // 2
    cell[y0:y0 + small.shape[0], x0:x0 + small.shape[1]] = small
    return cell


def contact_sheet(out: Path, meshes, columns, records) -> Path:
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    status = {(r["mesh"], r["column"]): r for r in records}
    fig, axes = plt.subplots(len(meshes), len(columns), figsize=(2.4 * len(columns), 2.1 * len(meshes)),
                             squeeze=False)
    for i, mesh in enumerate(meshes):
        for j, col in enumerate(columns):
            ax = axes[i, j]
            ax.set_xticks([])
            ax.set_yticks([])
            png = out / mesh.stem / col.split()[0] / COLUMNS[col][1]
            r = status.get((mesh.name, RUN_OF.get(col, col)), {})
            if png.exists() and r.get("status") == "ok":
                ax.imshow(_thumb(png))
            else:
                ax.imshow(np.ones((300, 360, 3)))
                ax.text(180, 150, "\n".join(textwrap.wrap(r.get("error") or "no picture", 38)[:6]),
                        ha="center", va="center", fontsize=5.5, color="firebrick")
            if i == 0:
                ax.set_title(col, fontsize=9)
            if j == 0:
                ax.set_ylabel(mesh.name, fontsize=8)
    fig.subplots_adjust(left=0.02, right=0.995, top=0.98, bottom=0.005, wspace=0.03, hspace=0.03)
    path = out / "contact_sheet.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("meshes", nargs="*", help="meshes (default: the shared public meshes)")
    ap.add_argument("--out", default="out/gallery", help="output folder (default out/gallery)")
    ap.add_argument("--jobs", type=int, default=2, help="commands run at the same time (default 2)")
    ap.add_argument("--only", default=None, help="comma-separated columns: " + ", ".join(COLUMNS))
    ap.add_argument("--repair", action="store_true", help="pass --repair to every command (e.g. ogre.obj)")
    ap.add_argument("--sheet-only", action="store_true", help="only redraw the contact sheet")
    a = ap.parse_args(argv)
    meshes = [Path(m).resolve() for m in a.meshes] or [SHARED / m for m in DEFAULT_MESHES if (SHARED / m).exists()]
    columns = [c.strip() for c in a.only.split(",")] if a.only else list(COLUMNS)
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    log = out / "gallery.json"
    records = json.loads(log.read_text()) if log.exists() else []
    if not a.sheet_only:
        todo = [(m, c) for m in meshes for c in columns if COLUMNS[c][0] is not None]
        with ThreadPoolExecutor(max_workers=a.jobs) as pool:
            futures = [pool.submit(run_one, m, c, out, a.repair) for m, c in todo]
            for k, f in enumerate(futures, 1):
                r = f.result()
                print(f"[{k}/{len(todo)}] {r['mesh']:22s} {r['column']:16s} {r['status']:5s} {r['seconds']:7.1f} s "
                      f"{r['error']}", flush=True)
                records = [x for x in records if (x["mesh"], x["column"]) != (r["mesh"], r["column"])] + [r]
                log.write_text(json.dumps(records, indent=1))
    print(contact_sheet(out, meshes, columns, records))


if __name__ == "__main__":
    main()
