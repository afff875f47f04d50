"""``torsion parametrize`` and ``torsion batch parametrize`` (issue 19 item 5): the files it writes
read back as the map, the quad mesh and the stats; bad input is one line."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import igl
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"


def torsion_cmd(*args, timeout=600):
    env = dict(os.environ)
    env.pop("TORSION_DEBUG", None)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return subprocess.run([sys.executable, "-m", "torsion", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, env=env, timeout=timeout)


def test_parametrize_writes_the_map_the_quads_and_the_stats(tmp_path):
    p = torsion_cmd("parametrize", "--quads", "--no-pictures", "--no-progress", "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    files = p.stdout.strip().splitlines()[-1]
    for name in ("param.obj", "param.npz", "param.json", "quads.obj"):
        assert str(tmp_path / name) in files
    z = np.load(tmp_path / "param.npz")
    V, TC, _, F, FTC, _ = igl.readOBJ(str(tmp_path / "param.obj"))
    assert np.array_equal(F, z["F"]) and np.allclose(TC[FTC], z["uv"], rtol=0, atol=1e-12)
    st = json.loads((tmp_path / "param.json").read_text())
    assert st["stats"]["valid"] and st["stats"]["flipped"] == 0
    assert st["stats"]["seam_residual"] <= 1e-9 and st["stats"]["integer_residual"] <= 1e-9
    q = st["quads"]
    assert q["usable"] and q["n_non_quad_faces"] == 0 and q["euler_matches"] and q["n_cones_wrong"] == 0
    Vq, _, _, Q, _, _ = igl.readOBJ(str(tmp_path / "quads.obj"))
    assert Q.shape == (q["n_quads"], 4) and len(Vq) == q["n_vertices"]
    # the transitions of the map: uv_L = R^k uv_R + t at both ends of every seam edge
    assert set(np.unique(z["transition_k"]).tolist()) <= {0, 1, 2, 3}


def test_parametrize_options_and_bad_input(tmp_path):
    p = torsion_cmd("parametrize", DATA / "torus.obj", "--singularities", "poincare_hopf", "--torsion-potential",
                    "height:0.25", "--edge-length", "0.15", "--no-integer", "--no-pictures", "--no-progress",
                    "--out", tmp_path / "a")
    assert p.returncode == 0, p.stderr
    st = json.loads((tmp_path / "a" / "param.json").read_text())
    assert st["integer"] is False and st["singularities"] == {}
    for args, words in [(["--edge-length", "100"], ["edge_length", "too large"]),
                        (["--rawfield", tmp_path / "missing.rawfield"], ["missing.rawfield"]),
                        (["--singularities", "3:x"], ["VERTEX:K"]),
                        (["--torsion-potential", "height:many"], ["height:TURNS"]),
                        (["--no-integer", "--quads"], ["--quads needs the integer-grid map"])]:
        p = torsion_cmd("parametrize", DATA / "torus.obj", *args, "--no-pictures", "--no-progress",
                        "--out", tmp_path / "b")
        lines = [l for l in p.stderr.strip().splitlines() if l.strip()]
        assert p.returncode == 1 and len(lines) == 1, p.stderr
        assert all(w in lines[0] for w in words), lines[0]


def test_an_invalid_map_is_reported_not_hidden(tmp_path):
    """An edge length at which the grid cannot fit the geometry: the files are written, the map
    says valid = false with its problems, and one warning line says so."""
    p = torsion_cmd("parametrize", DATA / "genus2.obj", "--edge-length", "1.3", "--quads",
                    "--no-pictures", "--no-progress", "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    st = json.loads((tmp_path / "param.json").read_text())
    assert st["stats"]["valid"] is False and st["stats"]["flipped"] > 0
    assert any("flipped triangles" in x for x in st["stats"]["problems"])
    assert any(l.startswith("warning:") for l in p.stderr.splitlines())


def test_batch_parametrize(tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    for name in ("torus.obj", "disk.obj"):
        (folder / name).write_bytes((DATA / name).read_bytes())
    p = torsion_cmd("batch", "parametrize", folder, "--serial", "--no-progress", "--set", "pictures=false",
                    "--out", tmp_path / "out")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "2 ok, 0 errors" in p.stdout, p.stdout
