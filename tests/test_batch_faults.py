"""Nothing lost (issue 10): a batch killed mid-run keeps every finished row, a task that kills its
process is an error row in both modes, outputs never collide or get picked up as inputs."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import igl
import numpy as np
import pandas as pd
import pytest

pytest.importorskip("distributed")
pytestmark = pytest.mark.filterwarnings("ignore:Port .* is already in use:UserWarning")

import batch_tasks  # noqa: E402  (tests/ is on sys.path under pytest)
from torsion import batch, meshgen  # noqa: E402

from conftest import REPO  # noqa: E402


def _tasks(xs, **kw):
    return [batch.Task(key=f"t{x}", fn=batch_tasks.crash_on, kwargs={"x": x, **kw}, meta={"x_in": x})
            for x in xs]


def test_serial_task_that_kills_its_process_is_an_error_row(tmp_path):
    tasks = _tasks(range(5), bad=(1, 3))
    t = batch.run_tasks(tasks, tmp_path / "tab", parallel=False, progress=False)
    err = t[t.status == "error"]
    assert sorted(err["x_in"]) == [1, 3]
    assert err["error"].str.contains("process died").all() and err["error"].str.contains("SIGABRT").all()
    assert sorted(t[t.status == "ok"]["x"].astype(int).unique()) == [0, 2, 4]
    # a re-run does not stop at the crashing tasks: they are done (error rows), nothing recomputed
    t2 = batch.run_tasks(tasks, tmp_path / "tab", parallel=False, progress=False)
    assert t2.attrs["n_computed"] == 0 and len(t2) == len(t)
    assert not (tmp_path / "tab.log.jsonl").exists()


def test_serial_task_timeout_is_an_error_row(tmp_path):
    tasks = _tasks(range(3), hang=(1,))
    t0 = time.perf_counter()
    # 8 s: a child process's start-up (imports) took more than 2 s on a 2-core machine at load 16
    t = batch.run_tasks(tasks, tmp_path / "tab", parallel=False, progress=False, task_timeout=8.0)
    assert time.perf_counter() - t0 < 60
    err = t[t.status == "error"]
    assert list(err["x_in"]) == [1] and "longer than 8 s" in err["error"].iloc[0]
    assert sorted(t[t.status == "ok"]["x_in"].unique()) == [0, 2]


def test_dask_task_that_kills_its_worker_is_an_error_row(tmp_path):
    tasks = _tasks(range(4), bad=(2,))
    t = batch.run_tasks(tasks, tmp_path / "tab", n_workers=1, progress=False)
    err = t[t.status == "error"]
    assert list(err["x_in"]) == [2] and err["error"].iloc[0]
    assert sorted(t[t.status == "ok"]["x_in"].unique()) == [0, 1, 3]


def test_log_rows_survive_and_merge_without_duplicates(tmp_path):
    """The rows log of a killed run (with a half-written last line) merges into the table."""
    stem = tmp_path / "tab"
    tasks = _tasks(range(4))
    batch.run_tasks(tasks[:2], stem, parallel=False, isolate=False, progress=False)
    log = batch._RowLog(batch._log_path(stem))
    log.append("t1", [{"task_key": "t1", "status": "ok", "error": "", "x": 1, "y": 100}])   # a retry
    log.append("t2", [{"task_key": "t2", "status": "ok", "error": "", "x": 2, "y": 4}])
    log.close()
    with open(batch._log_path(stem), "ab") as fh:
        fh.write(b'{"task_key": "t3", "rows": [{"task_k')          # killed mid-write
    t = batch.read_table(stem)
    assert sorted(t["task_key"].unique()) == ["t0", "t1", "t2"]
    assert t.loc[t.task_key == "t1", "y"].tolist() == [100]
    t2 = batch.run_tasks(tasks, stem, parallel=False, isolate=False, progress=False)
    assert t2.attrs["n_computed"] == 1 and t2.groupby("task_key").size().to_dict() == {
        "t0": 2, "t1": 1, "t2": 1, "t3": 2}
    assert len(pd.read_parquet(stem.with_suffix(".parquet"))) == len(pd.read_csv(stem.with_suffix(".csv"))) == 6


def _mesh_folder(d, n):
    d.mkdir()
    for i in range(n):
        V, F = meshgen.jittered_icosphere(2, 0.2, seed=i)
        igl.write_triangle_mesh(str(d / f"m{i:02d}.obj"), V, F)
    return d


def _log_lines(p):
    return [json.loads(ln) for ln in p.read_text().splitlines() if ln.strip()] if p.exists() else []


@pytest.mark.parametrize("mode", ["serial", pytest.param("dask", marks=pytest.mark.slow)])
def test_sigkill_mid_run_keeps_every_finished_row(tmp_path, mode):
    meshes = _mesh_folder(tmp_path / "meshes", 8)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "torsion", "batch", "curvature", str(meshes), "--out", str(out),
           "--set", "pictures=false"] + (["--serial"] if mode == "serial" else ["--workers", "1"])
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    logp = out / "curvature_batch.log.jsonl"
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                         start_new_session=True)
    try:
        t0 = time.time()
        while len(_log_lines(logp)) < 3 and p.poll() is None and time.time() - t0 < 120:
            time.sleep(0.05)
        assert p.poll() is None, "the batch finished before it could be killed"
        os.killpg(p.pid, signal.SIGKILL)                  # the batch and its children
    finally:
        p.wait(30)
    before = {rec["task_key"]: rec["rows"] for rec in _log_lines(logp)}
    assert len(before) >= 3
    assert not (out / "curvature_batch.parquet").exists()
    part = batch.read_table(out / "curvature_batch")       # the killed run's table parses
    assert set(part["task_key"]) == set(before)
    # the re-run computes only the rest and keeps every finished row exactly as it was
    subprocess.run(cmd, check=True, capture_output=True, env=env, timeout=300)
    t = pd.read_parquet(out / "curvature_batch.parquet")
    c = pd.read_csv(out / "curvature_batch.csv")
    assert len(t) == len(c) == 8 and t["task_key"].is_unique and (t.status == "ok").all()
    for key, rows in before.items():
        r = t[t.task_key == key].iloc[0]
        assert r["duration_s"] == pytest.approx(rows[0]["duration_s"], rel=0, abs=0)
    assert not logp.exists()


def test_recursive_rerun_ignores_its_own_outputs(tmp_path):
    d = _mesh_folder(tmp_path / "meshes", 2)
    out = d / "results"                                   # the output folder inside the input folder
    kw = dict(settings={"pictures": False}, recursive=True, parallel=False, progress=False)
    t = batch.run_folder("curvature", d, out=out, **kw)
    assert len(t) == 2
    # outputs that look like meshes, and a killed writer's temporary file
    (out / "curvature" / "m00" / "result.ply").write_text("ply\n")
    (d / ".m00.obj.x1y2.tmp.obj").write_text("v 0 0 0\n")
    t2 = batch.run_folder("curvature", d, out=out, **kw)
    assert t2.attrs["n_computed"] == 0 and len(t2) == 2
    assert [q.name for q in batch.mesh_files(d, recursive=True, exclude=[out])] == ["m00.obj", "m01.obj"]


def test_same_stem_different_suffix_get_their_own_outputs(tmp_path):
    d = tmp_path / "meshes"
    d.mkdir()
    V, F = meshgen.jittered_icosphere(2, 0.2, seed=0)
    igl.write_triangle_mesh(str(d / "mesh.obj"), V, F)
    V2, F2 = meshgen.torus(16, 8)
    igl.write_triangle_mesh(str(d / "mesh.off"), V2, F2)
    t = batch.run_folder("curvature", d, out=tmp_path / "out", settings={"pictures": False},
                         parallel=False, progress=False)
    assert (t.status == "ok").all() and t["output"].nunique() == 2
    K = {Path(o).name: np.load(Path(o) / "curvature.npz")["K"].shape[0] for o in t["output"]}
    assert K == {"mesh_obj": len(V), "mesh_off": len(V2)}


def test_cli_refuses_to_overwrite_its_input(tmp_path):
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    run = lambda *a: subprocess.run([sys.executable, "-m", "torsion", *map(str, a)], capture_output=True,
                                    text=True, env=env, timeout=120)
    p = run("connections", REPO / "data" / "torus.obj", "--out", tmp_path, "--no-pictures")
    assert p.returncode == 0, p.stderr
    src = tmp_path / "connections.ply"
    before = src.read_bytes()
    p = run("connections", src, "--out", tmp_path, "--no-pictures")
    assert p.returncode == 1 and "refusing to overwrite the input" in p.stderr
    assert len([ln for ln in p.stderr.splitlines() if ln.strip()]) == 1
    assert src.read_bytes() == before


from pathlib import Path  # noqa: E402
