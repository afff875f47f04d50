"""The `torsion` command: every subcommand runs and writes what it says; bad input is one line.

Each test runs ``python -m torsion ...`` in a subprocess (as a user would), so exit codes and
stderr are the real ones.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from torsion.io import npz_to_ply, read_ply, read_ply_header, write_ply

from conftest import glue_fin

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"


def torsion_cmd(*args, cwd=None, timeout=300):
    env = dict(os.environ)
    env.pop("TORSION_DEBUG", None)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return subprocess.run([sys.executable, "-m", "torsion", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or REPO, env=env, timeout=timeout)


def assert_one_line_error(p, *words):
    assert p.returncode != 0, p.stdout + p.stderr
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{p.stderr}"
    assert lines[0].startswith("error:"), lines[0]
    for w in words:
        assert w.lower() in lines[0].lower(), (w, lines[0])
    return lines[0]


def _wrote(p) -> list:
    """Files the command says it wrote: its last 'files: a, b' line (or 'wrote: a, b')."""
    for head in ("files:", "wrote:"):
        lines = [ln.strip() for ln in p.stdout.splitlines() if ln.strip().startswith(head)]
        if lines:
            return [f.strip() for f in lines[-1][len(head):].split(",") if f.strip()]
    return []


# --------------------------------------------------------------------------------------------
# PLY helper (in-process)
# --------------------------------------------------------------------------------------------

def test_write_ply_roundtrip_and_libigl_reads_it(tmp_path):
    import igl
    from torsion import load_mesh

    m = load_mesh(DATA / "torus.obj")
    vd = {"K": m.angle_defect, "boundary": m.is_boundary_vertex}
    fd = {"area": m.face_areas, "normal": m.face_normals, "z": np.exp(1j * np.arange(m.nF))}
    ed = {"length": m.edge_lengths}
    p = write_ply(tmp_path / "t.ply", m.V, m.F, vd, fd, edges=m.E, edge_data=ed)
    h = read_ply_header(p)
    assert h["vertex"] == (m.nV, ["x", "y", "z", "K", "boundary"])
    assert h["face"][1] == ["vertex_indices", "area", "normal_x", "normal_y", "normal_z", "z_re", "z_im"]
    assert h["edge"] == (m.nE, ["vertex1", "vertex2", "length"])
    r = read_ply(p)
    np.testing.assert_array_equal(r["V"], m.V)
    np.testing.assert_array_equal(r["F"], m.F)
    np.testing.assert_allclose(r["vertex"]["K"], m.angle_defect)
    np.testing.assert_allclose(r["face"]["normal_y"], m.face_normals[:, 1])
    np.testing.assert_allclose(r["face"]["z_im"], np.sin(np.arange(m.nF)))
    np.testing.assert_array_equal(r["edge"]["v1"], m.E[:, 0])
    np.testing.assert_allclose(r["edge"]["length"], m.edge_lengths)
    V, F = igl.read_triangle_mesh(str(p))           # a standard mesh reader accepts it
    np.testing.assert_array_equal(F, m.F)
    np.testing.assert_allclose(V, m.V)


def test_npz_to_ply_sorts_arrays_by_element(tmp_path):
    from torsion import load_mesh

    m = load_mesh(DATA / "disk.obj")
    np.savez(tmp_path / "a.npz", V=m.V, F=m.F, k=m.angle_defect, area=m.face_areas, el=m.edge_lengths,
             scalar=np.float64(3.0), big=np.zeros((m.nF, 9)))
    r = read_ply(npz_to_ply(tmp_path / "a.npz"))
    assert set(r["vertex"]) == {"k"} and set(r["face"]) == {"area"} and set(r["edge"]) == {"v1", "v2", "el"}
    np.testing.assert_allclose(r["edge"]["el"], m.edge_lengths)
    np.savez(tmp_path / "b.npz", x=np.arange(3))
    assert npz_to_ply(tmp_path / "b.npz") is None
    # stacks of per-vertex arrays (one per source of a batched query): K ≤ 16 become K properties
    rng = np.random.default_rng(0)
    logs, d = rng.standard_normal((3, m.nV, 2)), rng.standard_normal((4, m.nV))
    np.savez(tmp_path / "c.npz", V=m.V, F=m.F, log=logs, distance=d, sources=np.arange(3))
    r = read_ply(npz_to_ply(tmp_path / "c.npz"))["vertex"]
    assert set(r) == {f"log_{k}_{c}" for k in range(3) for c in (0, 1)} | {f"distance_{k}" for k in range(4)}
    np.testing.assert_array_equal(r["log_2_1"], logs[2, :, 1])
    np.testing.assert_array_equal(r["distance_3"], d[3])
    np.savez(tmp_path / "d.npz", V=m.V, F=m.F, log=rng.standard_normal((17, m.nV, 2)), sources=np.arange(17))
    assert npz_to_ply(tmp_path / "d.npz") is None and not (tmp_path / "d.ply").exists()


# --------------------------------------------------------------------------------------------
# info and usage
# --------------------------------------------------------------------------------------------

def test_usage_lists_every_command():
    p = torsion_cmd("--help")
    assert p.returncode == 0
    for cmd in ("info", "connections", "trivial", "optimal", "stripes", "logmap", "accuracy", "batch",
                "figures", "view"):
        assert f"  {cmd} " in p.stdout, cmd
    p = torsion_cmd("nonsense")
    assert_one_line_error(p, "unknown command")


@pytest.mark.parametrize("name, chi, genus, loops", [("torus.obj", 0, 1, 0), ("disk.obj", 1, 0, 1),
                                                      ("genus2.obj", -2, 2, 0)])
def test_info_reports_topology_and_writes_files(tmp_path, name, chi, genus, loops):
    p = torsion_cmd("info", DATA / name, "--out", tmp_path, "--no-pictures")
    assert p.returncode == 0, p.stderr
    assert f"χ = {chi}, genus {genus}, boundary loops {loops}, components 1" in p.stdout
    assert "validation: ok" in p.stdout
    files = _wrote(p)
    assert {Path(f).name for f in files} == {"info.json", "info.npz", "info.ply"}
    for f in files:
        assert Path(f).exists()
    r = read_ply(tmp_path / "info.ply")
    assert "angle_defect" in r["vertex"] and "face_min_angle_deg" in r["face"]


def test_info_json_matches_mesh_summary():
    import json
    from torsion import load_mesh

    p = torsion_cmd("info", DATA / "genus2.obj", "--json")
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    ref = load_mesh(DATA / "genus2.obj").summary()
    for k in ("vertices", "edges", "faces", "euler_characteristic", "genus", "boundary_loops", "components"):
        assert s[k] == ref[k], k
    assert abs(s["angle_defect_sum_over_2pi"] - ref["euler_characteristic"]) < 1e-9   # Gauss–Bonnet


# --------------------------------------------------------------------------------------------
# bad input: one line, non-zero exit, no traceback — for info and for an app subcommand
# --------------------------------------------------------------------------------------------

def _write(path: Path, text) -> Path:
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def _mobius_obj(n=12) -> str:
    from conftest import mobius_strip

    V, F = mobius_strip(n)
    return "".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in V) + "".join(
        f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F)


BAD_MESHES = {
    # name: (file name, contents, words the error line must contain)
    "nan_off": ("nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", ["vertex 1", "nan"]),
    "nan_obj": ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", ["cannot read"]),
    "inf_off": ("inf.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 inf 0\n3 0 1 2\n", ["vertex 2", "infinite"]),
    "index_out_of_range": ("oor.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", ["face 0", "out of range"]),
    "index_out_of_range_obj": ("oor.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", ["out of range"]),
    "duplicate_faces": ("dup.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 3 2 1\n",
                        ["duplicate faces", "face 0 (line 5) and face 2 (line 7)", "--repair"]),
    "repeated_vertex_face": ("rep.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1\n", ["face 0", "repeats a vertex"]),
    "non_manifold_edge": ("nme.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n",
                          ["non-manifold edge (0, 1)"]),
    "non_manifold_vertex": ("nmv.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv -1 0 0\nv 0 -1 0\nf 1 2 3\nf 1 4 5\n",
                            ["non-manifold vertex 0"]),
    "inconsistent_orientation": ("orient.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 3 4\n",
                                 ["inconsistent orientation", "(1, 2)"]),
    "non_orientable_moebius": ("mobius.obj", _mobius_obj(), ["non-orientable"]),
    "garbage_bytes": ("garbage.off", bytes(range(256)) * 3, ["cannot read"]),
    "garbage_obj_text": ("garbage.obj", b"\x00\x01garbage\xff\xfe\nmore\n", ["cannot read", "no vertices or no faces"]),
    "empty_file": ("empty.obj", b"", ["empty"]),
    "only_vertices": ("verts.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", ["no vertices or no faces"]),
}


class _Done:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def torsion_inprocess(capfd, *args):
    """``torsion ARGS`` in this process (same code path as the console script), with the
    file-descriptor-level output captured, so C++ messages from libigl are seen too."""
    from torsion.cli import main

    capfd.readouterr()
    try:
        rc = main([str(a) for a in args])
    except SystemExit as e:
        rc = e.code if isinstance(e.code, int) else 1
        if not isinstance(e.code, int) and e.code is not None:
            print(e.code, file=sys.stderr)
    out, err = capfd.readouterr()
    return _Done(rc, out, err)


@pytest.mark.parametrize("case", sorted(BAD_MESHES))
def test_bad_mesh_is_one_line_error(tmp_path, capfd, case):
    fname, text, words = BAD_MESHES[case]
    path = _write(tmp_path / fname, text)
    p = torsion_inprocess(capfd, "info", path)
    line = assert_one_line_error(p, *words)
    assert fname in line or "cannot read" not in line.lower() or str(path) in line


@pytest.mark.parametrize("case", ["non_manifold_edge", "non_orientable_moebius", "empty_file", "garbage_bytes"])
def test_bad_mesh_refused_by_an_app_subcommand(tmp_path, case):
    fname, text, words = BAD_MESHES[case]
    path = _write(tmp_path / fname, text)
    p = torsion_cmd("connections", path, "--out", tmp_path / "out", "--no-pictures")
    assert_one_line_error(p, *words)


# every command that reads a mesh, with the options that keep it small and fast
FIN_COMMANDS = {
    "info": ["info"], "connections": ["connections"], "trivial": ["trivial"], "optimal": ["optimal"],
    "stripes": ["stripes"], "logmap": ["logmap"], "distance": ["distance"], "transport": ["transport"],
    "parametrize": ["parametrize", "--quads", "--no-progress"],
    "curvature": ["accuracy", "curvature"],
    "accuracy fig6": ["accuracy", "fig6", "--levels", "2", "--no-progress"],
    "accuracy dual": ["accuracy", "dual", "--level", "1", "--no-shared", "--no-progress"],
    "view": ["view"],
    "batch": ["batch", "connections"],
}


@pytest.fixture(scope="module")
def fin_mesh_file(tmp_path_factory):
    """An icosphere (320 faces) with a back-to-back pair glued onto one of its edges (issue 20)."""
    import igl
    from torsion import meshgen
    V, F = meshgen.icosphere(2)
    V2, F2 = glue_fin(V, F, int(F[0, 0]), int(F[0, 1]))
    folder = tmp_path_factory.mktemp("fin") / "meshes"
    folder.mkdir()
    path = folder / "fin.obj"
    igl.write_triangle_mesh(str(path), V2, F2)
    return path


def test_fin_commands_cover_every_mesh_app():
    from torsion.apps import MESH_APPS
    assert set(MESH_APPS) <= set(FIN_COMMANDS)


@pytest.mark.parametrize("cmd", sorted(FIN_COMMANDS))
def test_fin_pair_mesh_runs_every_command_with_repair(tmp_path, fin_mesh_file, cmd):
    """Without --repair a fin (a back-to-back duplicate pair on an edge) is one line, exit 1;
    with --repair both faces go and every command runs to the end (exit 0)."""
    words = FIN_COMMANDS[cmd]
    if cmd == "batch":
        args = [*words, fin_mesh_file.parent, "--serial", "--no-progress", "--set", "pictures=false"]
    elif cmd == "view":
        args = [*words, fin_mesh_file, "--screenshot", tmp_path / "view.png"]
    else:
        args = [*words, fin_mesh_file, "--no-pictures"]
    plain = torsion_cmd(*args, "--out", tmp_path / "plain")
    if cmd == "batch":                      # a batch records the refusal as the mesh's error row
        assert plain.returncode == 0 and "0 ok, 1 errors" in plain.stdout, plain.stdout + plain.stderr
        assert "duplicate faces with opposite orientation" in plain.stdout
    else:
        assert_one_line_error(plain, "duplicate faces with opposite orientation", "--repair", "removes both")
    p = torsion_cmd(*args, "--out", tmp_path / "repaired", "--repair")
    if cmd == "view" and p.returncode != 0 and "EGL" in p.stderr:
        pytest.skip("no EGL: the viewer cannot render headless here")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "Traceback" not in p.stderr and "non-manifold" not in p.stdout + p.stderr
    assert all(ln.startswith("warning: ") for ln in p.stderr.splitlines() if ln.strip()), p.stderr
    if cmd == "batch":
        assert "1 ok, 0 errors" in p.stdout, p.stdout
    elif cmd == "view":
        assert (tmp_path / "view.png").stat().st_size > 0
    else:
        assert _wrote(p) and all(Path(f).exists() for f in _wrote(p))
    if cmd == "info":
        assert "χ = 2, genus 0, boundary loops 0, components 1" in p.stdout
        assert "removed both faces of 1 back-to-back duplicate pair" in p.stdout


def test_missing_path_and_directory_are_refused(tmp_path):
    assert_one_line_error(torsion_cmd("info", tmp_path / "nope.obj"), "not found", "nope.obj")
    assert_one_line_error(torsion_cmd("info", tmp_path), "directory")
    assert_one_line_error(torsion_cmd("connections", tmp_path / "nope.off", "--out", tmp_path), "not found")


def test_unreadable_file_is_refused(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root can read a chmod-000 file")
    p = _write(tmp_path / "locked.obj", (DATA / "disk.obj").read_bytes())
    p.chmod(0)
    assert_one_line_error(torsion_cmd("info", p))


def test_polygons_are_triangulated_by_the_reader(tmp_path):
    """OBJ/OFF quads are split into triangles by libigl's reader (not an error in a file)."""
    for name, text in [("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"),
                       ("quad.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")]:
        p = torsion_cmd("info", _write(tmp_path / name, text), "--json")
        assert p.returncode == 0, p.stderr
        assert '"faces": 2' in p.stdout


def test_unwritable_output_folder_is_one_line(tmp_path):
    blocker = _write(tmp_path / "file", "x")
    p = torsion_cmd("info", DATA / "disk.obj", "--out", blocker / "sub", "--no-pictures")
    assert_one_line_error(p)


# --------------------------------------------------------------------------------------------
# every subcommand on a bundled mesh (quick options), writing what it says
# --------------------------------------------------------------------------------------------

def _check_outputs(p, out: Path, expect_ply=True, expect=(".npz",)):
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    files = _wrote(p)
    assert files, f"the command names no files it wrote:\n{p.stdout[-2000:]}"
    for f in files:
        assert Path(f).is_file(), f
        assert Path(f).resolve().is_relative_to(out.resolve()), f
    suffixes = {Path(f).suffix for f in files}
    for e in expect:
        assert e in suffixes, (e, files)
    if expect_ply:
        plys = [f for f in files if f.endswith(".ply")]
        assert plys, f"no PLY written: {files}"
        for f in plys:
            r = read_ply(f)
            assert len(r["V"]) and len(r.get("F", [])) and (r["vertex"] or r["face"] or r["edge"]), f
    return files


def test_connections_subcommand(tmp_path):
    p = torsion_cmd("connections", DATA / "torus.obj", "--out", tmp_path, "--no-pictures")
    _check_outputs(p, tmp_path, expect=(".npz", ".json"))
    r = read_ply(tmp_path / "connections.ply")
    assert "alpha_lc" in r["edge"] and "K" in r["vertex"]


def test_logmap_subcommand(tmp_path):
    p = torsion_cmd("logmap", DATA / "torus.obj", "--out", tmp_path, "--no-pictures")
    _check_outputs(p, tmp_path)


def test_accuracy_usage():
    p = torsion_cmd("accuracy", "--help")
    assert p.returncode == 0 and all(k in p.stdout for k in ("fig5", "fig6", "dual", "curvature"))
    assert_one_line_error(torsion_cmd("accuracy", "nonsense"), "unknown accuracy study")


ACCURACY_RUNS = {
    "fig6": (["--levels", "2", "3"], False, (".npz", ".png", ".json")),
    "fig5": (["--surfaces", "3", "--resolutions", "8,16", "--serial"], False, (".csv",)),
    "dual": (["--level", "2", "--no-shared", "--no-pictures"], False, (".csv",)),
    "curvature": ([DATA / "disk.obj", "--no-pictures"], True, (".npz",)),
}


@pytest.mark.parametrize("study", sorted(ACCURACY_RUNS))
def test_accuracy_study(tmp_path, study):
    args, ply, expect = ACCURACY_RUNS[study]
    p = torsion_cmd("accuracy", study, *args, "--out", tmp_path)
    _check_outputs(p, tmp_path, expect_ply=ply, expect=expect)
    if ply:
        assert read_ply(next(tmp_path.glob("*.ply")))["vertex"]


def test_batch_subcommand(tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    for name in ("disk.obj", "torus.obj"):
        (folder / name).write_bytes((DATA / name).read_bytes())
    (folder / "broken.obj").write_bytes(b"")          # a bad mesh is a row with an error, not a crash
    p = torsion_cmd("batch", "curvature", folder, "--serial", "--out", tmp_path / "out")
    _check_outputs(p, tmp_path / "out", expect_ply=False, expect=(".csv",))
    import pandas as pd
    t = pd.read_csv(next((tmp_path / "out").glob("*.csv")))
    assert len(t) == 3 and (t["status"] == "ok").sum() == 2


def test_trivial_subcommand(tmp_path):
    p = torsion_cmd("trivial", DATA / "jittered_sphere.obj", "--out", tmp_path, "--no-pictures")
    _check_outputs(p, tmp_path)
    r = read_ply(tmp_path / "fig3.ply")
    assert r["face"] or r["edge"], "the PLY carries the fields"


@pytest.mark.parametrize("cmd", ["optimal", "stripes"])
def test_optimal_and_stripes_subcommands(tmp_path, cmd):
    p = torsion_cmd(cmd, DATA / "torus.obj", "--out", tmp_path, "--no-pictures")
    _check_outputs(p, tmp_path)
    assert read_ply(tmp_path / "fig4.ply")["face"]


def test_optimal_aligned_and_constrained_from_the_command_line(tmp_path):
    """--align / --alignment-weight / --constraints FILE / --hard reach torsion.optimal_field: the
    hard constraints hold in the written fields, the gauge check of hard constraints is exact;
    a malformed constraints file is one line naming the line."""
    import json

    from torsion import load_mesh
    from torsion.io import read_raw_field, write_constraints

    m = load_mesh(DATA / "disk.obj")
    cons = {0: (1.0, 0.0, 0.0), 40: (0.0, 1.0, 0.0)}
    write_constraints(tmp_path / "c.txt", cons)
    p = torsion_cmd("optimal", DATA / "disk.obj", "--out", tmp_path / "o", "--align", "boundary",
                    "--alignment-weight", "5", "--constraints", tmp_path / "c.txt", "--hard", "--no-pictures")
    _check_outputs(p, tmp_path / "o")
    res = json.loads((tmp_path / "o" / "fig4.json").read_text())
    assert res["align"] == "boundary" and res["constraints"] == 2 and res["hard"]
    raw = read_raw_field(tmp_path / "o" / "fig4_levi_civita.rawfield", m)
    for f, v in cons.items():                    # the field's direction at a hard constraint is its projection
        nrm = m.face_normals[f]
        w = np.asarray(v) - (np.asarray(v) @ nrm) * nrm
        assert np.dot(raw.vectors[f, 0], w / np.linalg.norm(w)) == pytest.approx(1.0, abs=1e-9)
    p = torsion_cmd("optimal", DATA / "disk.obj", "--out", tmp_path / "g", "--constraints", tmp_path / "c.txt",
                    "--hard", "--no-pictures")
    _check_outputs(p, tmp_path / "g")
    gauge = json.loads((tmp_path / "g" / "fig4.json").read_text())["stats"]["torsion"]["gauge_overlap"]
    assert gauge == pytest.approx(1.0, abs=1e-9)
    (tmp_path / "bad.txt").write_text("0 1 0 0\n12 1 zero 0\n")
    assert_one_line_error(torsion_cmd("optimal", DATA / "disk.obj", "--out", tmp_path / "b", "--constraints",
                                      tmp_path / "bad.txt", "--no-pictures"), "line 2")
    assert_one_line_error(torsion_cmd("optimal", DATA / "disk.obj", "--out", tmp_path / "b", "--hard",
                                      "--no-pictures"), "--constraints")
    assert_one_line_error(torsion_cmd("optimal", DATA / "torus.obj", "--out", tmp_path / "b", "--align",
                                      "curvature", "--no-pictures"), "n=2")


def test_logmap_strategy_flag(tmp_path):
    import json

    for strategy in ("vector_heat", "affine_local"):
        p = torsion_cmd("logmap", DATA / "torus.obj", "--out", tmp_path / strategy, "--strategy", strategy,
                        "--no-pictures")
        _check_outputs(p, tmp_path / strategy)
        res = json.loads((tmp_path / strategy / "fig1.json").read_text())
        assert res["strategy"] == strategy and res["median_twist_deviation_rad"] < 1e-8
    p = torsion_cmd("logmap", DATA / "torus.obj", "--out", tmp_path, "--strategy", "nope")
    assert p.returncode == 2 and "invalid choice" in p.stderr and "Traceback" not in p.stderr   # argparse's usage


def test_bad_options_are_one_line_errors(tmp_path):
    # an app's own InputError
    assert_one_line_error(torsion_cmd("accuracy", "fig6", "--levels", "0", "--out", tmp_path), "levels")
    # Poincaré–Hopf violated in the viewer's headless mode
    p = torsion_cmd("view", DATA / "jittered_sphere.obj", "--singularity", "3:1", "--screenshot", tmp_path / "x.png")
    assert p.returncode == 0 or "error:" in p.stderr
    assert "Traceback" not in p.stderr


def test_view_without_display_is_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "TORSION_DEBUG")}
    p = subprocess.run([sys.executable, "-m", "torsion", "view", str(DATA / "disk.obj")], capture_output=True,
                       text=True, cwd=REPO, env=env, timeout=120)
    assert_one_line_error(p, "display")


def test_figures_command_writes_every_file_it_names(tmp_path):
    p = torsion_cmd("figures", "--quick", "--no-progress", "--out", tmp_path, timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    files = _wrote(p)
    for f in files:
        assert Path(f).is_file(), f
    import json
    index = json.loads((tmp_path / "figures.json").read_text())
    assert set(index) == {"fig1", "fig3", "fig4", "fig5", "fig6", "dual_sensitivity"}
    for name, entry in index.items():
        assert entry["status"] == "ok", (name, entry)
        assert entry["files"], name
        assert any(f.endswith(".png") for f in entry["files"]), name
        for f in entry["files"]:
            assert f in files and Path(f).is_file(), f


def test_warnings_are_one_line_and_not_fatal(tmp_path):
    path = _write(tmp_path / "unref.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 3\n")
    p = torsion_cmd("info", path)   # a subprocess: pytest would capture the warning itself
    assert p.returncode == 0
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert lines == ["warning: dropped 1 unreferenced vertices (first: 3)"]
    assert "validation: ok (dropped 1 unreferenced vertices" in p.stdout


def test_a_failure_inside_a_progress_bar_leaves_one_error_line(monkeypatch, capsys):
    """A command that fails while a tqdm bar is drawn: the bar is closed and its line cleared
    before the one ``error:`` line, so the error is the last line on stderr and no bar lives on."""
    from tqdm.auto import tqdm
    from tqdm.std import tqdm as std_tqdm

    from torsion import cli
    from torsion.errors import InputError

    def failing(argv):
        bar = tqdm(total=5, desc="parametrize", leave=True)
        bar.update(2)
        raise InputError("boundary='aligned' needs a boundary on component 3")

    monkeypatch.setattr(cli, "dispatch", failing)
    with pytest.raises(SystemExit) as exc:
        cli.main(["parametrize", "x.obj"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert [ln.strip() for ln in err.replace("\r", "\n").splitlines() if ln.strip()][-1] == \
        "error: boundary='aligned' needs a boundary on component 3"
    assert err.endswith("component 3\n")
    assert not list(std_tqdm._instances)
