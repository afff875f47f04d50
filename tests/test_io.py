"""The I/O layer: atomic writes and the write journal, and field exchange with other tools
(Directional raw fields and singularity files, face fields in PLY, potpourri3d-style tangent
coordinates with their basis) — round trips, the formats as the other tools write them, and
refusals naming the line."""

from __future__ import annotations

import numpy as np
import pytest

import torsion
from torsion import io

from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"

pp3d = None
try:
    import potpourri3d as pp3d
except ImportError:  # pragma: no cover
    pass


# ------------------------------------------------------------------------------ atomic writes
def test_atomic_write_journal_and_failure_keeps_the_old_file(tmp_path):
    target = tmp_path / "a.json"
    with io.track_writes() as outer:
        io.write_json(target, {"x": 1})
        with io.track_writes() as inner:
            io.write_npz(tmp_path / "b.npz", z=np.arange(3))
        assert inner == [str(tmp_path / "b.npz")]
    assert outer == [str(target), str(tmp_path / "b.npz")]
    with pytest.raises(RuntimeError):
        with io.atomic_write(target, "w") as fh:
            fh.write('{"x": 2, "trunc')
            raise RuntimeError("killed mid-write")
    assert target.read_text().strip().endswith("}") and '"x": 1' in target.read_text()
    assert [p.name for p in tmp_path.iterdir() if io.is_temporary(p)] == []
    with io.track_writes() as j1, io.track_writes() as j2:   # equal journals are still told apart
        pass
    assert j1 == j2 == [] and io.atomic._JOURNALS == []
    import os
    mask = os.umask(0o022)
    try:                                   # a new file gets open()'s mode, a replaced one keeps its own
        io.write_json(tmp_path / "new.json", {})
        assert (tmp_path / "new.json").stat().st_mode & 0o777 == 0o644
        os.chmod(target, 0o640)
        io.write_json(target, {"x": 3})
        assert target.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(mask)


# ------------------------------------------------------------------------------ Directional
def _two_faces():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.2]], float)
    F = np.array([[0, 1, 2], [1, 3, 2]])
    return torsion.Mesh(V, F)


def test_raw_field_as_directional_writes_it(tmp_path):
    """A file laid out as ``directional::write_raw_field`` writes it (``N nF`` then N·3 numbers per
    face, space separated, a trailing space) reads back; our writer produces the same layout."""
    m = _two_faces()
    p = tmp_path / "d.rawfield"
    p.write_text("2 2\n1 0 0 -1 0 0 \n0 1 0 0 -1 0 \n")
    r = io.read_raw_field(p, mesh=m)
    assert r.N == 2 and r.vectors.shape == (2, 2, 3)
    np.testing.assert_array_equal(r.representative, [[1, 0, 0], [0, 1, 0]])
    io.write_raw_field(tmp_path / "ours.rawfield", m, r.vectors, n=2)
    lines = (tmp_path / "ours.rawfield").read_text().splitlines()
    assert lines[0] == "2 2" and [len(ln.split()) for ln in lines[1:]] == [6, 6]
    np.testing.assert_array_equal(io.read_raw_field(tmp_path / "ours.rawfield").vectors, r.vectors)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_raw_field_roundtrip_of_a_trivial_field(tmp_path, meshes, n):
    m = meshes("torus")
    alpha = torsion.trivial_connection(m, None, {}, n=n, torsion_potential=np.sin(3 * m.face_barycenters[:, 0]))
    X = torsion.parallel_field(m, None, alpha, n=n)
    p = io.write_raw_field(tmp_path / "f.rawfield", m, X, n=n)
    r = io.read_raw_field(p, mesh=m)
    assert r.N == n
    np.testing.assert_array_equal(r.representative, X)          # 17 significant digits: exact
    D = r.vectors
    N = m.face_normals
    for k in range(n):                                           # directions k: X rotated by 2πk/n CCW
        c = np.sum(D[:, k] * X, axis=1)
        s = np.sum(np.cross(X, D[:, k]) * N, axis=1)
        np.testing.assert_allclose(np.arctan2(s, c) % (2 * np.pi), (2 * np.pi * k / n) % (2 * np.pi) + 0 * c,
                                   atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(D[:, k], axis=1), 1.0, atol=1e-12)
    # the complex representative in the face frames gives the same file content
    th = torsion.face_angles(m, None, X)
    io.write_raw_field(tmp_path / "g.rawfield", m, np.exp(1j * th), n=n)
    np.testing.assert_allclose(io.read_raw_field(tmp_path / "g.rawfield").vectors, D, atol=1e-14)


@pytest.mark.parametrize("n", [1, 4])
def test_raw_field_numbers_are_the_shortest_repr_of_each_double(tmp_path, meshes, n):
    """Every number of a raw field file is ``repr`` of its double (the shortest text that reads
    back exactly: −0.0, 1e-05 style exponents, 17 digits where needed), one face per line, N·3
    numbers separated by single spaces."""
    m = meshes("torus")
    X = torsion.parallel_field(m, None, torsion.trivial_connection(m, None, {}, n=n), n=n)
    p = io.write_raw_field(tmp_path / "f.rawfield", m, X, n=n)
    D = io.read_raw_field(p, mesh=m).vectors.reshape(m.nF, 3 * n)
    want = [f"{n} {m.nF}"] + [" ".join(repr(float(x)) for x in row) for row in D]
    assert p.read_text() == "\n".join(want) + "\n"


def test_singularities_roundtrip_and_drive_a_trivial_connection(tmp_path, meshes):
    m = meshes("sphere")
    sing = torsion.poincare_hopf_singularities(m, n=4)
    p = io.write_singularities(tmp_path / "s.sing", {**sing, 5: 0}, n=4)     # k = 0 is not written
    text = p.read_text().splitlines()
    assert text[0] == f"4 {len(sing)}" and all(len(t.split()) == 2 for t in text[1:])
    back, n = io.read_singularities(p, mesh=m)
    assert (back, n) == (sing, 4)
    alpha = torsion.trivial_connection(m, None, back, n=n)
    assert torsion.connection_indices(m, None, alpha, n=n) == sing


@pytest.mark.parametrize("content, words", [
    ("", "empty"),
    ("2\n", "header"),
    ("x 2\n1 2 3 4 5 6\n", "numbers"),
    ("2 2\n1 0 0 -1 0 0\n", "announces 2 faces"),
    ("1 2\n1 0 0\n0 1\n", "line 3 (face 1): expected N·3 = 3 numbers, got 2"),
    ("1 2\n1 0 0\nnan 1 0\n", "face 1 (line 3) has NaN"),
    ("1 3\n1 0 0\n0 1 0\n0 0 1\n", "3 faces but the mesh has 2"),
])
def test_raw_field_refusals_name_the_line(tmp_path, content, words):
    p = tmp_path / "bad.rawfield"
    p.write_text(content)
    with pytest.raises(torsion.InputError, match=words.replace("(", r"\(").replace(")", r"\)")):
        io.read_raw_field(p, mesh=_two_faces())


@pytest.mark.parametrize("content, words", [
    ("4 1\n3 1\n3 2\n", "announces 1 singularities"),
    ("4 2\n3 1\n3 2\n", "line 3: vertex 3 is listed twice"),
    ("4 1\n3 1.5\n", "line 2: expected two integers"),
    ("4 1\n99 1\n", "line 2: vertex 99 out of range"),
    ("0 0\n", "header"),
])
def test_singularity_refusals_name_the_line(tmp_path, content, words):
    p = tmp_path / "bad.sing"
    p.write_text(content)
    with pytest.raises(torsion.InputError, match=words):
        io.read_singularities(p, mesh=_two_faces())


def test_write_refusals(tmp_path, meshes):
    m = meshes("torus")
    with pytest.raises(torsion.InputError, match="nF = 2304, n = 4"):
        io.write_raw_field(tmp_path / "x.rawfield", m, np.zeros((5, 3)), n=4)
    with pytest.raises(torsion.InputError, match="n must be an integer"):
        io.write_raw_field(tmp_path / "x.rawfield", m, np.zeros((m.nF, 3)), n=4.0)
    X = np.ones((m.nF, 3))
    X[7] = np.nan
    with pytest.raises(torsion.InputError, match="first at face 7"):
        io.write_raw_field(tmp_path / "x.rawfield", m, X, n=1)
    assert not (tmp_path / "x.rawfield").exists()


# ------------------------------------------------------------------------------ PLY
def test_face_field_ply_roundtrip_and_libigl_reads_the_mesh(tmp_path, meshes):
    import igl

    m = meshes("genus2")
    X = torsion.smoothest_field(m, None, n=2)
    p = io.write_face_field_ply(tmp_path / "f.ply", m, X, n=2)
    V, F, Y, n = io.read_face_field_ply(p)
    np.testing.assert_array_equal(V, m.V)
    np.testing.assert_array_equal(F, m.F)
    np.testing.assert_array_equal(Y, X)
    assert n == 2
    V2, F2 = igl.read_triangle_mesh(str(p))
    np.testing.assert_array_equal(F2, m.F)
    with pytest.raises(torsion.InputError, match="no vector property 'speed'"):
        io.read_face_field_ply(p, name="speed")


# ------------------------------------------------------------------------------ tangent coordinates
def test_tangent_field_roundtrip_and_change_of_basis(tmp_path, meshes):
    m = meshes("jsphere")
    X, Y, N = torsion.vertex_tangent_basis(m)
    z = torsion.transport_tangent_vector(m, None, source=3, vector=1 + 0.5j)
    p = io.write_tangent_field(tmp_path / "t.npz", z, (X, Y, N))
    t = io.read_tangent_field(p)
    assert t.on == "vertices" and not t.shared_basis
    np.testing.assert_array_equal(t.complex, z)
    np.testing.assert_allclose(t.vectors(), z.real[:, None] * X + z.imag[:, None] * Y, atol=1e-15)
    # another basis of the same planes, rotated by a per-vertex angle a: coordinates turn by −a
    a = np.linspace(0, 5, m.nV)
    X2 = np.cos(a)[:, None] * X + np.sin(a)[:, None] * Y
    Y2 = np.cross(N, X2)
    np.testing.assert_allclose(t.in_basis(X2, Y2), np.stack([(z * np.exp(-1j * a)).real,
                                                             (z * np.exp(-1j * a)).imag], 1), atol=1e-12)
    with pytest.raises(torsion.InputError, match="NaN or infinite"):
        io.write_tangent_field(tmp_path / "u.npz", np.full(m.nV, np.nan + 0j), (X, Y))


def test_log_map_is_written_in_the_source_frame(tmp_path, meshes):
    m = meshes("jsphere")
    s = 11
    X, Y, N = torsion.vertex_tangent_basis(m)
    lm = torsion.log_map(m, None, source=s)
    t = io.read_tangent_field(io.write_tangent_field(tmp_path / "log.npz", lm, (X[s], Y[s], N[s])))
    assert t.shared_basis and t.basis_x.shape == (1, 3)
    w = t.vectors()
    np.testing.assert_allclose(w @ N[s], 0.0, atol=1e-12)                 # all in T_s
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), np.linalg.norm(lm, axis=1), atol=1e-12)


@pytest.mark.skipif(pp3d is None, reason="potpourri3d not installed")
def test_potpourri3d_transport_read_back_in_torsion_basis(tmp_path, meshes):
    """potpourri3d's (V, 2) transport written with its own frames, read back and moved into
    torsion's vertex basis, agrees with torsion's transport of the same vector (both
    libraries' vertex coordinates are intrinsic: the 3-D embedding agrees to a fraction of a
    degree on a jittered sphere, measured 0.12° median / 0.34° max)."""
    m = meshes("jsphere")
    X, Y, N = torsion.vertex_tangent_basis(m)
    solver = pp3d.MeshVectorHeatSolver(m.V, m.F, use_intrinsic_delaunay=False)
    bX, bY, bN = solver.get_tangent_frames()
    s = 0
    v_pp = np.array([X[s] @ bX[s], X[s] @ bY[s]])                        # our X at s, in pp3d's frame
    t = io.read_tangent_field(io.write_tangent_field(tmp_path / "pp.npz", solver.transport_tangent_vector(s, v_pp),
                                                     (bX, bY, bN)))
    c = t.in_basis(X, Y)
    ours = torsion.transport_tangent_vector(m, None, source=s, vector=1 + 0j, intrinsic=False)
    diff = np.degrees(np.abs(np.angle((c[:, 0] + 1j * c[:, 1]) * np.conj(ours))))
    assert np.median(diff) < 0.3 and diff.max() < 1.0, (np.median(diff), diff.max())


@pytest.mark.parametrize("app, kwargs", [
    ("info", {}), ("connections", {}), ("fig3", {}), ("fig4", {}), ("fig1", {}), ("curvature", {"study": False}),
])
def test_every_file_an_app_writes_goes_through_the_atomic_writers(tmp_path, app, kwargs):
    """Per-mesh outputs (.npz, .ply, .png, .json, field files) are written through
    ``torsion.io`` (temporary file + rename, issue 10): each file in the folder is in the write
    journal, none is left half-named."""
    import importlib

    from torsion import render

    mod = importlib.import_module(f"torsion.apps.{app}")
    with io.track_writes() as written:
        mod.run(str(DATA / "torus.obj"), out=str(tmp_path), pictures=render.available(), **kwargs)
    on_disk = sorted(str(p) for p in tmp_path.rglob("*") if p.is_file())
    assert on_disk and sorted(set(written)) == on_disk
    assert not [p for p in on_disk if io.is_temporary(p)]
