"""The heat toolbox from the command line and the viewer (issue 13): ``torsion distance``,
``torsion transport`` and the viewer's distance / transport / extend_scalar.

The commands run as a user runs them (``python -m torsion …``) on generated closed, genus-2 and
boundary meshes; their archives must hold what the API (:class:`torsion.heat.VectorHeatSolver`,
tested against potpourri3d in tests/test_heat_toolbox.py) computes.  The torsion of
``transport --twist`` is checked against the gauge identity of an exact torsion on its own
(a single source: the transported vector turns by exactly u(x) − u(s)).  Bad input: one line,
exit 1.
"""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import torsion
from torsion import heat, meshgen
from torsion.apps.options import source_vertices
from torsion.apps.distance import isoline_period, isoline_segments
from torsion.errors import InputError, TorsionWarning
from torsion.viewer import ViewerState

REPO = Path(__file__).resolve().parents[1]


def torsion_cmd(*args, timeout=300):
    env = dict(os.environ)
    env.pop("TORSION_DEBUG", None)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return subprocess.run([sys.executable, "-m", "torsion", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, env=env, timeout=timeout)


def one_line_error(p, *words):
    assert p.returncode == 1, p.stdout + p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in p.stderr, p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


MESHES = {
    "closed": lambda: meshgen.jittered_icosphere(3, jitter=0.1, seed=1),
    "genus2": lambda: meshgen.genus2(resolution=16),
    "boundary": lambda: meshgen.disk(12, 6),
}


@pytest.fixture(scope="module", params=sorted(MESHES))
def mesh_file(request, tmp_path_factory):
    import igl
    V, F = MESHES[request.param]()
    path = tmp_path_factory.mktemp(request.param) / f"{request.param}.obj"
    igl.write_triangle_mesh(str(path), np.asarray(V, float), np.asarray(F, np.int64))
    return path


def test_distance_command_matches_the_api(mesh_file, tmp_path):
    m = torsion.load_mesh(mesh_file)
    src = [3, m.nV // 2, m.nV - 5]
    p = torsion_cmd("distance", mesh_file, "--sources", f"{src[0]},{src[1]}", str(src[2]), "--t-coef", "2",
                    "--out", tmp_path, "--no-pictures")
    assert p.returncode == 0, p.stderr
    a = np.load(tmp_path / "distance.npz")
    ref = heat.VectorHeatSolver(m, t_coef=2.0).geodesic_distance(src)
    assert a["sources"].tolist() == src and a["t"] == pytest.approx(2 * m.mean_edge_length ** 2)
    np.testing.assert_allclose(a["distance"], ref, rtol=0, atol=1e-12 * ref.max())
    res = json.loads((tmp_path / "distance.json").read_text())
    assert res["max_distance"] == pytest.approx(ref.max()) and res["median_distance"] == pytest.approx(np.median(ref))
    assert f"median {np.median(ref):.4g}" in p.stdout and "at the sources" in p.stdout
    assert torsion.io.read_ply(tmp_path / "distance.ply")["vertex"]["distance"].shape == (m.nV,)


def test_transport_command_matches_the_api_and_the_gauge_identity(mesh_file, tmp_path):
    m = torsion.load_mesh(mesh_file)
    interior = np.flatnonzero(~m.is_boundary_vertex)
    src = [int(interior[2]), int(interior[len(interior) // 2])]
    W = np.array([[1.0, 0.2, -0.3], [0.0, 1.0, 0.5]])
    (tmp_path / "v.txt").write_text("# vertex x y z\n" + "".join(f"{v} {w[0]} {w[1]} {w[2]}\n" for v, w in zip(src, W)))
    p = torsion_cmd("transport", mesh_file, "--vectors", tmp_path / "v.txt", "--twist", "0.5", "--out", tmp_path / "o",
                    "--no-pictures")
    assert p.returncode == 0, p.stderr
    a = np.load(tmp_path / "o" / "transport.npz")
    S = heat.VectorHeatSolver(m)
    np.testing.assert_allclose(a["transported"], S.transport(src, W), rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["extend"], S.extend_scalar(src, [0.0, 1.0]), rtol=0, atol=1e-12)
    # the twisted transport, solved with β = d0 u as a 1-form, against the gauge change of the plain solver
    u = a["u"]
    z = a["vectors"]
    gauge = np.exp(1j * u) * S.transport(src, np.exp(-1j * u[src]) * z)
    np.testing.assert_allclose(a["transported_twisted"], gauge, rtol=0, atol=1e-10)
    assert np.abs(np.angle(a["transported_twisted"] / a["transported"])).max() > 0.3     # the torsion did turn it
    res = json.loads((tmp_path / "o" / "transport.json").read_text())
    assert res["gauge_deviation_rad"] < 1e-12 and res["sources"] == src
    X, Y, _ = torsion.laplacian.vertex_tangent_basis(m)
    f = np.load(tmp_path / "o" / "transport_field.npz")
    assert f["coords"].shape == (m.nV, 2)


def test_transport_one_source_turns_by_the_potential(tmp_path):
    """One source, default vector: the twisted transport is e^{i(u(x) − u(s))} × the plain one."""
    V, F = meshgen.torus(24, 12)
    import igl
    igl.write_triangle_mesh(str(tmp_path / "t.obj"), V, np.asarray(F, np.int64))
    p = torsion_cmd("transport", tmp_path / "t.obj", "--sources", "7", "--potential", "height", "--twist", "1",
                    "--out", tmp_path, "--no-pictures")
    assert p.returncode == 0, p.stderr
    a = np.load(tmp_path / "transport.npz")
    u = a["u"]
    turn = np.angle(a["transported_twisted"] * np.conj(a["transported"]))
    dev = np.angle(np.exp(1j * (turn - (u - u[7]))))
    assert np.abs(dev).max() < 1e-9 and np.ptp(u) == pytest.approx(np.pi)
    assert a["transported"][7] == pytest.approx(1.0)          # the source keeps its vector (its frame's X axis)


def test_default_sources_and_pictures(tmp_path):
    p = torsion_cmd("transport", REPO / "data" / "disk.obj", "--out", tmp_path / "t")
    assert p.returncode == 0, p.stderr
    res = json.loads((tmp_path / "t" / "transport.json").read_text())
    assert len(res["sources"]) == 3
    p = torsion_cmd("distance", REPO / "data" / "disk.obj", "--out", tmp_path / "d")
    assert p.returncode == 0, p.stderr
    if "no OpenGL/EGL backend" in p.stdout:
        pytest.skip(p.stdout.strip())
    assert (tmp_path / "t" / "transport.png").exists() and (tmp_path / "d" / "distance.png").exists()
    assert "at the sources" not in p.stdout               # one source: min / max / median only


def test_bad_input_is_one_line(tmp_path):
    disk = REPO / "data" / "disk.obj"
    n = torsion.load_mesh(disk).nV
    one_line_error(torsion_cmd("distance", disk, "--sources", str(n), "--out", tmp_path), f"source vertex {n}",
                   "out of range")
    one_line_error(torsion_cmd("distance", disk, "--sources", "1,x", "--out", tmp_path), "'x'")
    one_line_error(torsion_cmd("distance", disk, "--sources", "4,4", "--out", tmp_path), "source vertex 4 is given twice")
    one_line_error(torsion_cmd("distance", disk, "--t", "1", "--t-coef", "2", "--out", tmp_path), "not both")
    one_line_error(torsion_cmd("distance", disk, "--t-coef", "-1", "--out", tmp_path), "t_coef")
    (tmp_path / "bad.txt").write_text("3 1 0 0\n5 1 zero 0\n")
    one_line_error(torsion_cmd("transport", disk, "--vectors", tmp_path / "bad.txt", "--out", tmp_path), "line 2")
    (tmp_path / "twice.txt").write_text("3 1 0 0\n3 0 1 0\n")
    one_line_error(torsion_cmd("transport", disk, "--vectors", tmp_path / "twice.txt", "--out", tmp_path), "twice")
    m = torsion.load_mesh(disk)
    nrm = torsion.laplacian.vertex_tangent_basis(m)[2][3]
    (tmp_path / "normal.txt").write_text(f"3 {nrm[0]} {nrm[1]} {nrm[2]}\n")
    one_line_error(torsion_cmd("transport", disk, "--vectors", tmp_path / "normal.txt", "--out", tmp_path),
                   "normal to its tangent plane")
    (tmp_path / "ok.txt").write_text("3 1 0 0\n")
    one_line_error(torsion_cmd("transport", disk, "--vectors", tmp_path / "ok.txt", "--sources", "3",
                               "--out", tmp_path), "not both")
    one_line_error(torsion_cmd("transport", disk, "--vectors", tmp_path / "missing.txt", "--out", tmp_path),
                   "missing.txt")


def test_several_components_are_nan_with_one_warning(tmp_path):
    import igl
    V, F = meshgen.icosphere(2)
    V2 = np.vstack([V, V + [3.0, 0, 0]])
    F2 = np.vstack([F, F + len(V)])
    igl.write_triangle_mesh(str(tmp_path / "two.obj"), V2, np.asarray(F2, np.int64))
    for cmd in ("distance", "transport"):
        p = torsion_cmd(cmd, tmp_path / "two.obj", "--sources", "0", "--out", tmp_path / cmd, "--no-pictures")
        assert p.returncode == 0, p.stderr
        warn = [ln for ln in p.stderr.splitlines() if ln.startswith("warning:")]
        assert len(warn) == 1 and f"{len(V)} vertices on 1 other connected component" in warn[0], p.stderr
    d = np.load(tmp_path / "distance" / "distance.npz")["distance"]
    assert np.isnan(d[len(V):]).all() and np.isfinite(d[:len(V)]).all()


# ------------------------------------------------------------------------------ batched queries
def _files_line(p):
    line = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.startswith("files: ")]
    assert len(line) == 1, p.stdout
    return [Path(f) for f in line[0][len("files: "):].split(", ")]


def test_logmap_many_sources_writes_one_archive_equal_to_the_api(mesh_file, tmp_path):
    """``torsion logmap MESH --sources …``: every log map in ONE archive (K, nV, 2), equal to the
    batched API (itself tested against the one-source log map), the PLY with one pair of vertex
    properties per source, the files line naming exactly what was written."""
    m = torsion.load_mesh(mesh_file)
    interior = np.flatnonzero(~m.is_boundary_vertex)
    src = [int(v) for v in interior[[3, len(interior) // 3, 2 * len(interior) // 3, -4]]]
    for strategy in ("hybrid", "vector_heat"):
        out = tmp_path / strategy
        p = torsion_cmd("logmap", mesh_file, "--sources", ",".join(map(str, src[:2])), *map(str, src[2:]),
                        "--strategy", strategy, "--no-pictures", "--out", out)
        assert p.returncode == 0, p.stderr
        a = np.load(out / "logmaps.npz")
        ref = heat.VectorHeatSolver(m).log_maps(src, strategy=strategy)
        assert a["log"].shape == (len(src), m.nV, 2) and a["sources"].tolist() == src and str(a["strategy"]) == strategy
        np.testing.assert_allclose(a["log"], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        ply = torsion.io.read_ply(out / "logmaps.ply")["vertex"]
        for k in range(len(src)):
            np.testing.assert_allclose(np.stack([ply[f"log_{k}_0"], ply[f"log_{k}_1"]], axis=1), ref[k], atol=1e-12)
        assert set(_files_line(p)) == {out / "logmaps.npz", out / "logmaps.ply", out / "logmaps.json"}
        res = json.loads((out / "logmaps.json").read_text())
        assert res["sources"] == src and res["max_distance"] == pytest.approx(np.hypot(*ref.transpose(2, 0, 1)).max())
        assert f"{len(src)} log maps ({strategy})" in p.stdout


def test_logmap_many_sources_with_torsion_and_without_a_ply_beyond_16(tmp_path):
    disk = REPO / "data" / "disk.obj"
    m = torsion.load_mesh(disk)
    src = list(range(3, 3 + 5 * 17, 5))                        # 17 sources: no PLY (torsion.io.PLY_MAX_STACK)
    p = torsion_cmd("logmap", disk, "--sources", *map(str, src), "--potential", "height", "--twist", "0.5",
                    "--no-pictures", "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    a = np.load(tmp_path / "logmaps.npz")
    S = heat.VectorHeatSolver(m, torsion_potential=a["u"])
    np.testing.assert_allclose(a["log"], S.log_maps(src), rtol=0, atol=1e-12 * np.abs(a["log"]).max())
    assert np.ptp(a["u"]) == pytest.approx(0.5 * np.pi)
    # too many maps for a PLY: the PLY holds the per-vertex potential u alone; without torsion, no PLY
    assert sorted(torsion.io.read_ply(tmp_path / "logmaps.ply")["vertex"]) == ["u"]
    p = torsion_cmd("logmap", disk, "--sources", *map(str, src), "--no-pictures", "--out", tmp_path / "plain")
    assert p.returncode == 0, p.stderr
    assert not (tmp_path / "plain" / "logmaps.ply").exists()
    assert set(_files_line(p)) == {tmp_path / "plain" / "logmaps.npz", tmp_path / "plain" / "logmaps.json"}


def test_distance_each_writes_one_distance_per_source(mesh_file, tmp_path):
    m = torsion.load_mesh(mesh_file)
    src = [3, m.nV // 2, m.nV - 5]
    p = torsion_cmd("distance", mesh_file, "--sources", *map(str, src), "--each", "--t-coef", "2", "--no-pictures",
                    "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    a = np.load(tmp_path / "distances.npz")
    ref = heat.VectorHeatSolver(m, t_coef=2.0).geodesic_distances(src)
    np.testing.assert_allclose(a["distance"], ref, rtol=0, atol=1e-12 * ref.max())
    ply = torsion.io.read_ply(tmp_path / "distances.ply")["vertex"]
    assert sorted(ply) == [f"distance_{k}" for k in range(3)]
    np.testing.assert_allclose(ply["distance_1"], ref[1], atol=1e-12)
    assert set(_files_line(p)) == {tmp_path / n for n in ("distances.npz", "distances.ply", "distances.json")}
    assert "3 distances, one from each" in p.stdout


def test_batched_commands_with_pictures_and_components(tmp_path):
    import igl
    V, F = meshgen.jittered_icosphere(2, jitter=0.2, seed=3)
    igl.write_triangle_mesh(str(tmp_path / "two.obj"), np.vstack([V, V + [3.0, 0, 0]]),
                            np.asarray(np.vstack([F, F + len(V)]), np.int64))
    for cmd, archive in (("logmap", "logmaps.npz"), ("distance", "distances.npz")):
        extra = ["--each"] if cmd == "distance" else []
        p = torsion_cmd(cmd, tmp_path / "two.obj", "--sources", "0", str(len(V) + 2), *extra, "--out", tmp_path / cmd)
        assert p.returncode == 0, p.stderr
        warn = [ln for ln in p.stderr.splitlines() if ln.startswith("warning:")]
        assert len(warn) == 1 and "not reachable from some of the 2 sources" in warn[0], p.stderr
        with np.load(tmp_path / cmd / archive) as z:
            vals = z["log"][..., 0] if cmd == "logmap" else z["distance"]
        assert np.isnan(vals[0, len(V):]).all() and np.isfinite(vals[0, :len(V)]).all()
        assert np.isnan(vals[1, :len(V)]).all() and np.isfinite(vals[1, len(V):]).all()
        png = tmp_path / cmd / ("logmaps.png" if cmd == "logmap" else "distances.png")
        if "no OpenGL/EGL backend" not in p.stdout:
            assert png.exists() and png in _files_line(p)


def test_batched_commands_refuse_bad_input_in_one_line(tmp_path):
    disk = REPO / "data" / "disk.obj"
    n = torsion.load_mesh(disk).nV
    one_line_error(torsion_cmd("logmap", disk, "--sources", f"0,{n}", "--out", tmp_path), f"source vertex {n}",
                   "out of range")
    one_line_error(torsion_cmd("logmap", disk, "--source", "3", "--sources", "4,5", "--out", tmp_path), "not both")
    one_line_error(torsion_cmd("logmap", disk, "--sources", "4,4", "--out", tmp_path), "given twice")
    one_line_error(torsion_cmd("distance", disk, "--sources", "2,x", "--each", "--out", tmp_path), "'x'")


def test_batch_runs_logmap_with_many_sources(tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    for name in ("disk.obj", "torus.obj"):
        (folder / name).write_bytes((REPO / "data" / name).read_bytes())
    p = torsion_cmd("batch", "logmap", folder, "--set", "sources=[0,7,20]", "--set", "pictures=false", "--serial",
                    "--no-progress", "--out", tmp_path / "b")
    assert p.returncode == 0, p.stderr
    import pandas as pd
    t = pd.read_csv(tmp_path / "b" / "fig1_batch.csv")
    assert (t["status"] == "ok").all() and len(t) == 2
    for name in ("disk", "torus"):
        a = np.load(tmp_path / "b" / "fig1" / name / "logmaps.npz")
        m = torsion.load_mesh(REPO / "data" / f"{name}.obj")
        np.testing.assert_allclose(a["log"], heat.VectorHeatSolver(m).log_maps([0, 7, 20]), rtol=0,
                                   atol=1e-12 * np.abs(a["log"]).max())


def test_helpers():
    m = torsion.load_mesh(REPO / "data" / "disk.obj")
    assert source_vertices(None, m) is None
    assert source_vertices(["0,5", "7"], m) == [0, 5, 7] and source_vertices(3, m) == [3]
    with pytest.raises(InputError):
        source_vertices([], m)
    assert isoline_period(3.38) == 0.25 and isoline_period(1.0) == 0.1 and isoline_period(0.0) == 1.0
    # marching triangles: on a flat lattice the isolines of x lie exactly on x = c
    V, F = meshgen.equilateral_lattice(6)
    seg = isoline_segments(V, F, V[:, 0], [0.1, 0.33])
    assert len(seg) > 0
    np.testing.assert_allclose(np.sort(np.unique(np.round(seg[..., 0], 12))), [0.1, 0.33], atol=1e-12)


# ------------------------------------------------------------------------------ the viewer
def test_viewer_distance_transport_extend_match_the_api():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorsionWarning)
        m = torsion.load_mesh(REPO / "data" / "torus.obj")
        st = ViewerState(m, n=1)
        assert st.geodesic_distance() is None and st.transport() is None and st.extend_scalar() is None
        st.set_log_source(5)
        st.add_source(200)
        with pytest.raises(InputError):
            st.add_source(200)
        S = heat.VectorHeatSolver(m)
        np.testing.assert_allclose(st.geodesic_distance(), S.geodesic_distance([5, 200]), atol=1e-12)
        np.testing.assert_allclose(st.extend_scalar(), S.extend_scalar([5, 200], [0.0, 1.0]), atol=1e-12)
        np.testing.assert_allclose(st.transport(), S.transport([5, 200], [1.0 + 0j, 1.0 + 0j]), atol=1e-12)
        # the torsion potential twists the transport (one source: by exactly u(x) − u(s)), not the distance
        st.clear_extra_sources()
        z0 = st.transport()
        st.add_bump(face=40, radius=0.3, amplitude=2.0)
        u = st.potential(at="vertices")
        z1 = st.transport()
        dev = np.angle(z1 * np.conj(z0) * np.exp(-1j * (u - u[5])))
        assert np.abs(dev).max() < 1e-9 and np.ptp(u) > 1.0
        np.testing.assert_allclose(st.geodesic_distance(), S.geodesic_distance(5), atol=1e-12)
        files = st.save(REPO / "out" / "test_toolbox_viewer", screenshot=False)
        a = np.load(files[0])
        assert a["sources"].tolist() == [5] and "geodesic_distance" in a and "transport" in a


VIEW_SESSION = r'''
import json, sys, warnings
import numpy as np
import polyscope as ps
warnings.simplefilter("ignore")
from torsion import load_mesh, viewer
from torsion.viewer.ui import CLICK_MODES
ps.set_allow_headless_backends(True)
ps.set_use_prefs_file(False)
ps.init("openGL_mock")
st = viewer.ViewerState(load_mesh(sys.argv[1]), n=1)
ui = viewer.ViewerUI(st)
ui.register()
ui.surface = viewer.SURFACE_QUANTITIES.index("geodesic distance")
ui.click_mode = CLICK_MODES.index("log-map source")
ui.handle_pick("vertex", 3, None)
ui.click_mode = CLICK_MODES.index("add a source (distance, transport)")
ui.handle_pick("vertex", 90, None)
ui.show["transported vector"] = True
ui.refresh()
s = ps.get_surface_mesh(ui.MESH)
log = {"surface": viewer.SURFACE_QUANTITIES[ui.surface], "sources": st.sources(), "message": ui.message,
       "cloud": ps.has_point_cloud("sources")}
ui.surface = viewer.SURFACE_QUANTITIES.index("nearest source (extend_scalar)")
ui.refresh()
log["extend"] = st.extend_scalar() is not None
print("RESULT " + json.dumps(log))
'''


def test_viewer_ui_distance_and_transport_with_mock_backend():
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", VIEW_SESSION, str(REPO / "data" / "torus.obj")], capture_output=True,
                       text=True, timeout=240, env=env, cwd=REPO)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    assert lines, p.stdout[-2000:] + p.stderr[-2000:]
    log = json.loads(lines[-1][7:])
    assert log["surface"] == "geodesic distance" and log["sources"] == [3, 90] and log["cloud"] and log["extend"]
    assert log["message"].startswith("source vertex 90")


def test_view_command_show_distance_headless(tmp_path):
    p = torsion_cmd("view", REPO / "data" / "torus.obj", "--show", "distance", "--sources", "3,90",
                    "--overlay", "transport", "--screenshot", tmp_path / "v.png", "--save", "--out", tmp_path)
    if "no OpenGL/EGL backend" in p.stderr:
        pytest.skip(p.stderr.strip())
    assert p.returncode == 0, p.stderr
    a = np.load(tmp_path / "viewer.npz")
    assert a["sources"].tolist() == [3, 90] and np.isfinite(a["geodesic_distance"]).all()
    one_line_error(torsion_cmd("view", REPO / "data" / "torus.obj", "--sources", "3,3", "--screenshot",
                               tmp_path / "x.png"), "given twice")
