"""Shared fixtures: bundled meshes, generated meshes and the optional public meshes."""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # before numpy is imported (PERF.md)

import warnings
from pathlib import Path

import numpy as np
import pytest

import torsion
from torsion import meshgen

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
#: the public test meshes (../shared/meshes/README.md); TORSION_SHARED_MESHES=DIR points elsewhere
SHARED_MESHES = Path(os.environ.get("TORSION_SHARED_MESHES", REPO.parent / "shared" / "meshes"))
SHARED_SKIP = "public test meshes not available"

# clean public meshes (../shared/meshes/README.md): name -> (χ, genus, boundary loops)
CLEAN_SHARED = {
    "spot.obj": (2, 0, 0),
    "bumpy-cube.obj": (2, 0, 0),
    "eight.off": (-2, 2, 0),
    "fertility.off": (-6, 4, 0),
    "camelhead.off": (1, 0, 1),
    "lilium.obj": (1, 0, 1),
    "mountain.obj": (1, 0, 1),
    "airplane.obj": (-25, 0, 27),
    "chassis-upright.off": (-2, 2, 0),
}


def load_benchmark(name: str):
    """The module ``benchmarks/<name>.py`` (benchmarks are scripts, not a package)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def mobius_strip(n: int = 12):
    """(V, F) of a Möbius strip: n quads around a circle, split in two, the last one glued with a
    half twist (non-orientable)."""
    import numpy as np

    V, F = [], []
    for i in range(n):
        t = 2 * np.pi * i / n
        for w in (-0.3, 0.3):
            V.append([(1 + w * np.cos(t / 2)) * np.cos(t), (1 + w * np.cos(t / 2)) * np.sin(t), w * np.sin(t / 2)])
    for i in range(n):
        a, b = 2 * i, 2 * i + 1
        c, d = (2 * i + 2, 2 * i + 3) if i < n - 1 else (1, 0)      # the half twist
        F += [[a, c, b], [b, c, d]]
    return np.array(V), np.array(F)


def shared_mesh_path(name: str) -> Path:
    p = SHARED_MESHES / name
    if not p.exists():
        pytest.skip(f"{SHARED_SKIP} ({SHARED_MESHES})")
    return p


def glue_fin(V, F, i: int, j: int, up=None):
    """``(V, F)`` plus a *fin* on edge (i, j): a new apex vertex half an edge length from the
    edge's midpoint along ``up`` (default: away from the origin) and the back-to-back pair
    (i, j, apex), (j, i, apex) appended as the last two faces."""
    import numpy as np
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    mid = (V[i] + V[j]) / 2
    d = np.asarray(mid if up is None else up, float)
    apex = mid + 0.5 * np.linalg.norm(V[i] - V[j]) * d / np.linalg.norm(d)
    k = len(V)
    return np.vstack([V, apex]), np.vstack([F, [[i, j, k], [j, i, k]]])


def make(name: str) -> torsion.Mesh:
    """Small generated meshes used throughout the tests."""
    gens = {
        "sphere": lambda: meshgen.icosphere(3),
        "jsphere": lambda: meshgen.jittered_icosphere(3, jitter=0.25, seed=1),
        "torus": lambda: meshgen.torus(),
        "genus2": lambda: meshgen.genus2(),
        "disk": lambda: meshgen.disk(),
        "annulus": lambda: meshgen.annulus(),
        "lattice": lambda: meshgen.equilateral_lattice(6),
        "icosahedron": lambda: meshgen.regular_icosahedron(),
        "octahedron": lambda: meshgen.octahedron(),
        "quadratic": lambda: meshgen.quadratic_patch(1.0, -0.5, n=12, jitter=0.3, seed=2),
    }
    V, F = gens[name]()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.Mesh(V, F, name=name)


def three_components() -> torsion.Mesh:
    """A torus, a disk and a lone triangle (one face: fewer rows than an eigen-solver block)."""
    V1, F1 = torsion.meshgen.torus()
    V2, F2 = torsion.meshgen.disk()
    V3, F3 = np.array([[0, 0, 9.0], [1, 0, 9], [0, 1, 9]]), np.array([[0, 1, 2]])
    V = np.vstack([V1, V2 + [5.0, 0, 0], V3])
    F = np.vstack([F1, F2 + len(V1), F3 + len(V1) + len(V2)])
    return torsion.Mesh(V, F)


def count_live_factors(monkeypatch) -> list:
    """Patch ``Analysis.factor`` to record, at each call, how many factors of that analysis are
    still alive (one factor at a time: the list holds only zeros)."""
    import gc

    from torsion.solvers import Analysis, Factorization
    live = []
    factor = Analysis.factor

    def counting(self, *a, **kw):
        gc.collect()
        live.append(sum(isinstance(o, Factorization) and o.analysis is self for o in gc.get_objects()))
        return factor(self, *a, **kw)

    monkeypatch.setattr(Analysis, "factor", counting)
    return live


@pytest.fixture(scope="session")
def meshes():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = make(name)
        return cache[name]
    return get


def flat_jittered_disk() -> torsion.Mesh:
    """The bundled-style disk in z = 0 with its interior vertices jittered in the plane (seed 5):
    a flat surface whose triangulation is not Delaunay (intrinsic edges are straight segments)."""
    import numpy as np

    V, F = meshgen.disk(n_rings=8)
    V = V.copy()
    V[:, 2] = 0
    rng = np.random.default_rng(5)
    inner = np.linalg.norm(V[:, :2], axis=1) < 0.95 * np.linalg.norm(V[:, :2], axis=1).max()
    h = 0.3 * np.linalg.norm(V[F[0, 1]] - V[F[0, 0]])
    V[inner, :2] += rng.uniform(-h, h, size=(inner.sum(), 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return torsion.Mesh(V, F, name="flat jittered disk")


@pytest.fixture(scope="module")
def flat_disk():
    """The bundled-style disk flattened into z = 0 (a flat surface with boundary)."""
    V, F = meshgen.disk()
    V = V.copy()
    V[:, 2] = 0.0
    return torsion.Mesh(V, F, name="flat_disk")


# ------------------------------------------------------------------------------ skip summary
def pp3d_frame_angles(mesh, solver):
    """Per vertex, the polar angle φ (our rescaled tangent coordinates) of potpourri3d's basis X:
    a vector at angle a in our frame has angle a − φ in its.

    The frames are read off the two connection Laplacians, which must agree up to that change of
    frames, L_pp[i, j] = e^{−iφ_i} L[i, j] e^{iφ_j}: φ is integrated along a spanning tree from
    the vertex where potpourri3d's X most clearly runs along an edge (its definition), and every
    other edge checks the result (so the Laplacians themselves are compared).  ``solver``: a
    potpourri3d ``MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=False)`` (the frames are the
    input's whatever the triangulation computed on)."""
    import numpy as np
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csg

    from torsion import laplacian as lap

    Lp = sp.csr_matrix(solver.get_connection_laplacian())
    Lo = sp.csr_matrix(lap.connection_laplacian(mesh, n=1, on="vertices", intrinsic=False)[0])
    i, j = mesh.E[:, 0], mesh.E[:, 1]
    lp, lo = np.asarray(Lp[i, j]).ravel(), np.asarray(Lo[i, j]).ravel()
    np.testing.assert_allclose(np.abs(lp), np.abs(lo), rtol=1e-9, atol=1e-12 * np.abs(lo).max())   # the same weights
    np.testing.assert_allclose(Lp.diagonal(), Lo.diagonal(), rtol=1e-9)
    d = np.angle(lp / lo)                                                           # φ_j − φ_i
    # the anchor: the edge (either orientation) that potpourri3d's X follows most closely
    bx, _, bn = solver.get_tangent_frames()
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    tail, head, th = np.r_[i, j], np.r_[j, i], np.r_[th_ij, th_ji]
    e = mesh.V[head] - mesh.V[tail]
    e -= (e * bn[tail]).sum(1)[:, None] * bn[tail]
    cos = (e * bx[tail]).sum(1) / np.linalg.norm(e, axis=1)
    phi = np.full(mesh.nV, np.nan)
    G = sp.csr_matrix((np.ones(2 * mesh.nE), (tail, head)), shape=(mesh.nV, mesh.nV))
    ncomp, comp = csg.connected_components(G, directed=False)
    sgn = sp.csr_matrix((np.r_[d, -d], (tail, head)), shape=(mesh.nV, mesh.nV))
    for c in range(ncomp):
        on = comp[tail] == c
        k = np.flatnonzero(on)[np.argmax(cos[on])]
        assert cos[k] > 0.9999
        root = int(tail[k])
        order, pred = csg.breadth_first_order(G, root, directed=False, return_predecessors=True)
        phi[root] = th[k]
        for v in order[1:]:                                        # φ_v = φ_pred + (φ_v − φ_pred)
            phi[v] = phi[pred[v]] + sgn[pred[v], v]
    closing = np.angle(np.exp(1j * (phi[j] - phi[i] - d)))
    assert np.abs(closing).max() < 1e-8, "potpourri3d's connection Laplacian differs from ours beyond a change of frames"
    return phi


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Say once, at the end of the run, what was skipped and how to run it (pytest -q only
    prints an "s" per skipped test)."""
    reasons = {}
    for rep in terminalreporter.stats.get("skipped", []):
        longrepr = getattr(rep, "longrepr", None)
        reason = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
        reason = reason.removeprefix("Skipped: ")
        key = SHARED_SKIP if SHARED_SKIP in reason else reason
        reasons[key] = reasons.get(key, 0) + 1
    if not reasons:
        return
    how = {SHARED_SKIP: f"put the meshes of ../shared/meshes/README.md in {SHARED_MESHES}, "
                        "or set TORSION_SHARED_MESHES=DIR to a folder holding them"}
    terminalreporter.write_sep("-", "skipped")
    for reason, count in sorted(reasons.items(), key=lambda kv: -kv[1]):
        line = f"{count} skipped: {reason}"
        if reason in how:
            line += f" — to run them, {how[reason]}"
        terminalreporter.write_line(line)
