"""Every real mesh in ../shared/meshes through every CLI subcommand: it runs, or it is refused in ONE line.

For each mesh and each subcommand (``info``, ``connections``, ``trivial``, ``optimal``, ``parametrize``,
``stripes``, ``logmap``, ``accuracy curvature``, ``accuracy dual``, ``view --screenshot``, and
``batch curvature`` over the whole folder) the command runs in a subprocess, numbers only (no
pictures; ``view`` renders one headless screenshot), and the outcome is

* ``ok``       exit status 0;
* ``refused``  exit status 1 and exactly one line on stderr, ``error: ...`` (not "unexpected");
* ``FAIL``     anything else: a traceback, several lines, an "unexpected" error, a signal, a
  time-out (``--timeout`` seconds).

    python benchmarks/real_meshes.py [--meshes ../shared/meshes] [--only spot.obj,...] [--commands info,...]
           [--repair] [--timeout 900]

Prints one row per mesh and one column per command (with seconds), then the failures; exit
status 1 if any command failed.  tests/test_real_meshes.py runs it under ``-m slow``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_MESHES = REPO.parent / "shared" / "meshes"

COMMANDS = {
    "info": ["info", "{mesh}"],
    "connections": ["connections", "{mesh}", "--out", "{out}", "--no-pictures"],
    "trivial": ["trivial", "{mesh}", "--out", "{out}", "--no-pictures"],
    "optimal": ["optimal", "{mesh}", "--out", "{out}", "--no-pictures"],
    "stripes": ["stripes", "{mesh}", "--out", "{out}", "--no-pictures"],
    "logmap": ["logmap", "{mesh}", "--out", "{out}", "--no-pictures"],
    "distance": ["distance", "{mesh}", "--out", "{out}", "--no-pictures"],
    "transport": ["transport", "{mesh}", "--twist", "1", "--out", "{out}", "--no-pictures"],
    "parametrize": ["parametrize", "{mesh}", "--quads", "--out", "{out}", "--no-pictures", "--no-progress"],
    "curvature": ["accuracy", "curvature", "{mesh}", "--out", "{out}", "--no-pictures"],
    "dual": ["accuracy", "dual", "{mesh}", "--out", "{out}", "--no-pictures"],
    "view": ["view", "{mesh}", "--screenshot", "{out}/view.png"],
}


def classify(p: subprocess.CompletedProcess | None) -> tuple[str, str]:
    if p is None:
        return "FAIL", "timed out"
    err = [ln for ln in p.stderr.splitlines() if ln.strip()]
    # warnings are one line each ("warning: ..."); libigl/CHOLMOD chatter is not ours to judge here
    errors = [ln for ln in err if not ln.startswith("warning:")]
    if p.returncode == 0:
        tb = any("Traceback" in ln for ln in err)
        return ("FAIL", "exit 0 with a traceback on stderr") if tb else ("ok", "")
    if p.returncode == 1 and len(errors) >= 1 and errors[-1].startswith("error:") and \
            "unexpected" not in errors[-1] and not any("Traceback" in ln for ln in err):
        extra = [ln for ln in errors[:-1] if not ln.startswith("CHOLMOD")]
        if not extra:
            return "refused", errors[-1][len("error:"):].strip()
    tail = " | ".join(err[-3:])[:300]
    return "FAIL", f"exit {p.returncode}: {tail}"


def run(cmd_args, timeout: float, env) -> tuple[subprocess.CompletedProcess | None, float]:
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "torsion", *cmd_args], capture_output=True, text=True,
                           timeout=timeout, env=env, cwd=REPO)
    except subprocess.TimeoutExpired:
        p = None
    return p, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=str(DEFAULT_MESHES))
    ap.add_argument("--only", default="", help="comma-separated mesh file names")
    ap.add_argument("--commands", default=",".join(list(COMMANDS) + ["batch"]))
    ap.add_argument("--repair", action="store_true", help="pass --repair to every command")
    ap.add_argument("--timeout", type=float, default=900.0)
    a = ap.parse_args(argv)
    folder = Path(a.meshes)
    if not folder.is_dir():
        print(f"no meshes at {folder}")
        return 0
    meshes = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".obj", ".off", ".ply", ".stl"))
    if a.only:
        keep = set(a.only.split(","))
        meshes = [m for m in meshes if m.name in keep]
    cmds = [c for c in a.commands.split(",") if c]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")}
    env.pop("TORSION_DEBUG", None)
    results: dict = {}
    print(f"{len(meshes)} meshes × {len(cmds)} commands, load average {os.getloadavg()[0]:.2f}", flush=True)
    with tempfile.TemporaryDirectory(prefix="torsion-real-") as tmp:
        for mesh in meshes:
            for c in cmds:
                if c == "batch":
                    continue
                out = Path(tmp) / mesh.stem / c
                out.mkdir(parents=True, exist_ok=True)
                args = [s.format(mesh=mesh, out=out) for s in COMMANDS[c]]
                if a.repair:
                    args.append("--repair")
                p, secs = run(args, a.timeout, env)
                results[(mesh.name, c)] = (*classify(p), secs)
                o, msg, _ = results[(mesh.name, c)]
                print(f"  {mesh.name:22s} {c:12s} {o:8s} {secs:7.1f} s  {msg[:110]}", flush=True)
        if "batch" in cmds:
            sub = Path(tmp) / "meshes"
            sub.mkdir()
            for m in meshes:
                os.symlink(m, sub / m.name)
            p, secs = run(["batch", "curvature", str(sub), "--out", str(Path(tmp) / "batch"), "--serial",
                           "--set", "pictures=false"] + (["--repair"] if a.repair else []),
                          a.timeout * max(1, len(meshes)), env)
            o, msg = classify(p)
            rows = ""
            if p is not None:
                rows = next((ln for ln in p.stdout.splitlines() if " rows: " in ln), "")
            results[("(folder)", "batch")] = (o, msg or rows, secs)
            print(f"  {'(all, one batch)':22s} {'batch':12s} {o:8s} {secs:7.1f} s  {rows}", flush=True)
    # table
    print()
    w = max(len(m.name) for m in meshes) if meshes else 10
    shown = [c for c in cmds if c != "batch"]
    print(f"{'mesh':{w}s} " + " ".join(f"{c:>12s}" for c in shown))
    for m in meshes:
        cells = []
        for c in shown:
            o, _, s = results[(m.name, c)]
            cells.append(f"{o} {s:.0f}s")
        print(f"{m.name:{w}s} " + " ".join(f"{x:>12s}" for x in cells))
    counts = {}
    for o, _, _ in results.values():
        counts[o] = counts.get(o, 0) + 1
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    refused = [(k, v) for k, v in results.items() if v[0] == "refused"]
    if refused:
        print("refused (one line each):")
        for (mname, c), (o, msg, _) in refused:
            print(f"  {mname} {c}: {msg[:200]}")
    fails = [(k, v) for k, v in results.items() if v[0] == "FAIL"]
    if fails:
        print("FAILURES:")
        for (mname, c), (o, msg, _) in fails:
            print(f"  {mname} {c}: {msg}")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
