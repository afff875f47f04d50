"""Regression tests for issue 10 items 4-5: each bad input class gets a clear TorsionError (or is
repaired when asked), never a generic exception.  Test names follow the input class."""
from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import torsion
from torsion import InputError, MeshError, meshgen

from conftest import REPO, glue_fin, shared_mesh_path

TWO_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
TWO_F = np.array([[0, 1, 2], [1, 3, 2]])


def pentagon_fan():
    a = np.linspace(0, 2 * np.pi, 6)[:-1]
    V = np.vstack([[0, 0, 0], np.c_[np.cos(a), np.sin(a), 0 * a]])
    F = np.array([[0, 1 + i, 1 + (i + 1) % 5] for i in range(5)])
    return V, F


def one_line(err) -> str:
    msg = str(err)
    assert "\n" not in msg and msg
    return msg


# ---------------------------------------------------------------- arrays of the wrong kind
@pytest.mark.parametrize("V", [None, "abc", [["a", "b", "c"]], [[0, 0, 0], [1, 0]], [[True, False, True]] * 3])
def test_vertices_not_numeric(V):
    with pytest.raises(MeshError) as ei:
        torsion.Mesh(V, TWO_F[:1])
    assert ei.value.kind == "bad_vertices" and "V" in one_line(ei.value)


@pytest.mark.parametrize("F,word", [([["0", "1", "2"]], "integers"), (None, "missing"),
                                    (np.array([[0.0, 1.0, 2.0]]), "integers"),
                                    (np.array([[True, False, True]]), "integers")])
def test_face_indices_not_integers(F, word):
    with pytest.raises(MeshError) as ei:
        torsion.Mesh(TWO_V, F)
    assert word in one_line(ei.value)


@pytest.mark.parametrize("path", [None, 123, 4.5, ["a.obj"]])
def test_mesh_path_not_a_path(path):
    with pytest.raises(InputError, match="mesh path must be a file path"):
        torsion.load_mesh(path)


def test_mesh_path_as_bytes():
    m = torsion.load_mesh(str(REPO / "data" / "torus.obj").encode())
    assert m.nF > 0 and m.genus == 1


# ---------------------------------------------------------------- files
def test_truncated_obj_face_line(tmp_path):
    p = tmp_path / "cut.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4")
    with pytest.raises(MeshError) as ei:
        torsion.load_mesh(p)
    msg = one_line(ei.value)
    assert "line 6" in msg and "truncated" in msg and "face 1" in msg


def test_truncated_off_face_line(tmp_path):
    p = tmp_path / "cut.off"
    p.write_text("OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3")
    with pytest.raises(MeshError) as ei:
        torsion.load_mesh(p)
    assert "line 8" in one_line(ei.value) and "truncated" in str(ei.value)


def test_off_with_fewer_records_than_declared(tmp_path):
    p = tmp_path / "short.off"
    p.write_text("OFF\n4 3 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n")
    with pytest.raises(MeshError, match="declares 3 faces, the file has 2"):
        torsion.load_mesh(p)


def test_obj_malformed_vertex_names_its_line(tmp_path):
    p = tmp_path / "bad.obj"
    p.write_text("# a comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\n\nv 1 1 0\nf 1 2 3\nv 1 x 0\nf 2 4 3\n")
    with pytest.raises(MeshError) as ei:
        torsion.load_mesh(p)
    assert "line 8" in one_line(ei.value)


def test_polygon_file_refusal_names_file_faces(tmp_path):
    # face 0 is a quad (two triangles), face 1 repeats the quad's second triangle reversed
    p = tmp_path / "poly.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 4 3 1\n")
    with pytest.raises(MeshError) as ei:
        torsion.load_mesh(p)
    msg = one_line(ei.value)
    assert "face 0 (line 5)" in msg and "face 1 (line 6)" in msg and "--repair" in msg


def test_polygon_file_face_map(tmp_path):
    p = tmp_path / "quads.off"
    p.write_text("OFF\n6 2 0\n0 0 0\n1 0 0\n2 0 0\n0 1 0\n1 1 0\n2 1 0\n4 0 1 4 3\n4 1 2 5 4\n")
    m = torsion.load_mesh(p)
    assert m.nF == 4 and m.face_map.tolist() == [0, 0, 1, 1] and any("polygons" in n for n in m.notes)


def test_refusal_uses_input_numbers_after_repair():
    # repair removes face 1 (repeats a vertex); the remaining problem names input face 3
    V, F = meshgen.disk(n_rings=2)
    F = np.vstack([F[:1], [[0, 0, 1]], F[1:]])
    F[3] = F[3][::-1].copy()
    m = torsion.Mesh(V, F, repair=True)
    assert len(m.face_map) == m.nF and 1 not in m.face_map.tolist()
    G = np.vstack([F, [[0, 0, 1]]])
    with pytest.raises(MeshError, match="face 1"):
        torsion.Mesh(V, G)


# ---------------------------------------------------------------- repair
@pytest.mark.parametrize("where", ["after", "before"])
def test_duplicate_face_opposite_orientation_repaired(where):
    V, F = meshgen.icosphere(2)
    dup = F[5][::-1][None]
    F2 = np.vstack([F, dup]) if where == "after" else np.vstack([dup, F])
    with pytest.raises(MeshError) as ei:
        torsion.Mesh(V, F2)
    assert "opposite orientation" in one_line(ei.value) and "--repair" in str(ei.value)
    m = torsion.Mesh(V, F2, repair=True)
    assert m.nF == len(F) and m.euler_characteristic == 2
    # the input's majority orientation wins: outward normals on the unit sphere
    assert np.all(np.einsum("ij,ij->i", m.face_normals, m.face_barycenters) > 0)


def _quiet_mesh(V, F, **kw):
    """A Mesh, with the TorsionWarning of vertices left unreferenced by a repair recorded."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", torsion.TorsionWarning)
        m = torsion.Mesh(V, F, **kw)
    return m, [str(w.message) for w in caught]


def test_fin_pair_on_a_closed_surface_removed_on_repair():
    """Issue 20: a back-to-back pair glued onto a sphere's edge.  Keeping one face of it leaves
    that edge on three faces, so repair removes both and gives back the sphere exactly."""
    V, F = meshgen.icosphere(2)
    i, j = (int(x) for x in F[7, :2])
    V2, F2 = glue_fin(V, F, i, j)
    with pytest.raises(MeshError) as ei:
        torsion.Mesh(V2, F2)
    msg = one_line(ei.value)
    assert ei.value.kind == "duplicate_face" and "opposite orientation" in msg
    assert f"face {len(F)} and face {len(F) + 1}" in msg and "--repair" in msg and "removes both" in msg
    assert f"edge {(min(i, j), max(i, j))} shared by 3 faces" in msg
    m, warned = _quiet_mesh(V2, F2, repair=True)
    assert m.nF == len(F) and m.nV == len(V) and m.euler_characteristic == 2 and m.genus == 0
    assert m.is_closed and not m.is_boundary_edge.any()
    np.testing.assert_array_equal(m.F, F)                     # the sphere, not re-oriented
    np.testing.assert_array_equal(m.V, V)
    assert m.face_map.tolist() == list(range(len(F))) and m.vertex_map.tolist() == list(range(len(V)))
    fin_notes = [n for n in m.notes if "back-to-back" in n]
    assert len(fin_notes) == 1 and f"face {len(F)} and face {len(F) + 1}" in fin_notes[0]
    assert "both faces" in fin_notes[0] and "3 faces" in fin_notes[0]
    assert not any("keeping the first" in n for n in m.notes)   # no other duplicate was touched
    assert any("unreferenced" in n for n in m.notes) and warned  # the fin's apex, said so


@pytest.mark.parametrize("where", ["interior", "boundary"])
def test_fin_pair_on_a_mesh_with_boundary(where):
    """On an interior edge of a disk a fin is removed (keeping one face would leave the edge on
    three faces); on a boundary edge keeping the first face leaves a manifold flap, so the first
    is kept as for every other duplicate and the disk grows by one face and one vertex."""
    V, F = meshgen.disk(n_rings=3)
    base = torsion.Mesh(V, F)
    e = base.E[base.is_boundary_edge if where == "boundary" else ~base.is_boundary_edge][0]
    V2, F2 = glue_fin(V, F, int(e[0]), int(e[1]), up=(0, 0, 1))
    with pytest.raises(MeshError, match="duplicate faces with opposite orientation"):
        torsion.Mesh(V2, F2)
    m, _ = _quiet_mesh(V2, F2, repair=True)
    assert m.euler_characteristic == 1 and len(m.boundary_loops) == 1 and m.n_components == 1
    if where == "interior":
        assert m.nF == len(F) and m.nV == len(V)
        np.testing.assert_array_equal(m.F, F)
        assert any("back-to-back" in n and "both faces" in n for n in m.notes)
    else:
        assert m.nF == len(F) + 1 and m.nV == len(V) + 1 and m.nE == base.nE + 2
        assert m.face_map[-1] == len(F)                      # the first of the pair is the one kept
        assert any("keeping the first" in n for n in m.notes)
        assert not any("back-to-back" in n for n in m.notes)


def test_duplicates_that_are_not_fins_keep_their_first_face():
    """A lone back-to-back pair (a closed two-face component) keeps its first face, a disk of one
    triangle; a same-orientation duplicate of a fin face is not a back-to-back pair, so keeping
    one face is still the repair, and the edge it leaves on three faces is refused."""
    V, F = meshgen.icosphere(1)
    P = np.array([[3.0, 0, 0], [4, 0, 0], [3, 1, 0]])
    k = len(V)
    V2 = np.vstack([V, P])
    F2 = np.vstack([F, [[k, k + 1, k + 2], [k, k + 2, k + 1]]])
    m, _ = _quiet_mesh(V2, F2, repair=True)
    assert m.nF == len(F) + 1 and m.n_components == 2
    assert sorted(m.component_euler.tolist()) == [1, 2] and m.euler_characteristic == 3
    assert m.face_map[-1] == len(F) and any("keeping the first" in n for n in m.notes)
    # the same fin, both faces with one orientation: an ordinary non-manifold edge
    i, j = (int(x) for x in F[0, :2])
    V3, F3 = glue_fin(V, F, i, j)
    F3[-1] = F3[-2]
    with pytest.raises(MeshError) as ei:
        torsion.Mesh(V3, F3, repair=True)
    assert ei.value.kind == "non_manifold_edge" and "repair cannot fix" in one_line(ei.value)


def test_two_fins_and_a_plain_duplicate_repaired_together():
    V, F = meshgen.icosphere(2)
    (a, b), (c, d) = F[0, :2], F[100, 1:]
    V2, F2 = glue_fin(V, F, int(a), int(b))
    V2, F2 = glue_fin(V2, F2, int(c), int(d))
    F2 = np.vstack([F2, F[50][[1, 2, 0]]])                   # a same-orientation duplicate of face 50
    with pytest.raises(MeshError) as ei:
        torsion.Mesh(V2, F2)
    assert "3 duplicates" in one_line(ei.value) and "removes all 2 fins" in str(ei.value)
    m, _ = _quiet_mesh(V2, F2, repair=True)
    np.testing.assert_array_equal(m.F, F)
    assert m.nV == len(V) and m.euler_characteristic == 2
    assert any("the 4 faces of 2 back-to-back duplicate pairs" in n for n in m.notes)
    assert any("removed 1 duplicate faces, keeping the first" in n for n in m.notes)


def _file_refusal(path, text):
    """(kind, one-line message) of the refusal of the mesh file ``text`` written to ``path``."""
    path.write_text(text)
    with pytest.raises(MeshError) as ei:
        torsion.load_mesh(path)
    return ei.value.kind, one_line(ei.value)


def test_refusals_name_each_file_face_once(tmp_path):
    """Two triangles of one file polygon on a non-manifold edge are one file face: the message
    names it once ("2 triangles of face 0 (line 6)"), not twice."""
    kind, msg = _file_refusal(tmp_path / "quad_fin.obj",
                              "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nf 1 2 3 4\nf 1 3 5\n")
    assert kind == "non_manifold_edge" and "shared by 3 faces" in msg
    assert "2 triangles of face 0 (line 6), face 1 (line 7)" in msg and msg.count("face 0 (line 6)") == 1
    # a polygon folded back onto itself (1 2 3 2: its fan is a back-to-back pair), named once
    kind, msg = _file_refusal(tmp_path / "folded.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3 2\n")
    assert kind == "duplicate_face" and "faces with opposite orientation: 2 triangles of face 0 (line 4) (" in msg
    m = torsion.load_mesh(tmp_path / "folded.obj", repair=True)   # a lone pair: the first triangle kept
    assert m.nF == 1 and m.euler_characteristic == 1


def test_repairable_refusals_mention_repair():
    V, F = meshgen.disk(n_rings=3)
    F = F.copy()
    F[5] = F[5][::-1]
    cases = [(V, F), (V, np.vstack([F, [[0, 0, 1]]])), (TWO_V, np.vstack([TWO_F, TWO_F[:1]]))]
    for VV, FF in cases:
        with pytest.raises(MeshError) as ei:
            torsion.Mesh(VV, FF)
        assert "repair=True (command line: --repair)" in one_line(ei.value)


def test_non_manifold_vertex_split_on_repair():
    V, F = meshgen.icosphere(1)
    V2 = np.vstack([V, V[1:] + [0, 0, 3]])
    F2 = np.vstack([F, np.where(F == 0, 0, F + len(V) - 1)])     # two spheres sharing vertex 0
    with pytest.raises(MeshError, match="non-manifold vertex 0.*--repair"):
        torsion.Mesh(V2, F2)
    m = torsion.Mesh(V2, F2, repair=True)
    assert m.n_components == 2 and m.nV == len(V2) + 1 and m.vertex_map[-1] == 0
    assert sorted(m.component_euler.tolist()) == [2, 2]


def test_non_manifold_edge_is_refused_even_with_repair():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(MeshError, match="repair cannot fix"):
        torsion.Mesh(V, F, repair=True)


def test_zero_area_faces_mollified_or_removed_on_repair():
    V, F = meshgen.disk(n_rings=3)
    V = np.vstack([V, (V[F[0, 0]] + V[F[0, 1]]) / 2])          # a point on edge (F00, F01)
    F2 = np.vstack([F, [[F[0, 0], F[0, 1], len(V) - 1]]])       # collinear: zero area
    with pytest.raises(MeshError, match=f"zero-area face {len(F)}"):
        torsion.Mesh(V, F2, mollify=False)
    # a zero-area fin on an edge of two other faces cannot be kept, mollified or not
    with pytest.raises(MeshError, match=f"zero-area face {len(F)} .*more than two faces share.*repair=True"):
        torsion.Mesh(V, F2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = torsion.Mesh(V, F2, repair=True, mollify=False)
        m2 = torsion.Mesh(V, F2, repair=True)
    assert m.nF == len(F) and any("zero-area" in n for n in m.notes)
    assert m2.nF == len(F) and any("more than two faces" in n for n in m2.notes) and m2.mollified_by == 0
    # an interior zero-area face (a vertex moved onto the opposite edge of one of its faces) is
    # kept with a mollified metric, with or without repair: no hole, same topology
    V, F = meshgen.disk(n_rings=4)
    m0 = torsion.Mesh(V, F)
    f = int(np.flatnonzero(~m0.is_boundary_vertex[F].any(axis=1))[0])
    V3 = V.copy()
    V3[F[f, 0]] = 0.5 * (V[F[f, 1]] + V[F[f, 2]])
    for repair in (False, True):
        with pytest.warns(torsion.TorsionWarning, match="mollified"):
            kept = torsion.Mesh(V3, F, repair=repair)
        assert kept.nF == len(F) and kept.euler_characteristic == m0.euler_characteristic
        assert kept.mollified_by > 0 and kept.face_areas[f] > 0 and np.all(np.isfinite(kept.corner_angles))


@pytest.mark.shared
def test_ogre_refused_in_one_line_then_repaired():
    p = shared_mesh_path("ogre.obj")
    with pytest.raises(MeshError) as ei:
        torsion.load_mesh(p)
    assert "line" in one_line(ei.value) and "--repair" in str(ei.value)
    m = torsion.load_mesh(p, repair=True)
    assert m.nF > 120_000 and m.notes


# ---------------------------------------------------------------- tiny meshes in the algorithms
TINY = {"single_triangle": (TWO_V[:3], TWO_F[:1]), "two_triangles": (TWO_V, TWO_F),
        "pentagon_fan": pentagon_fan()}


@pytest.mark.parametrize("name", TINY)
def test_tiny_mesh_trivial_connection(name):
    V, F = TINY[name]
    m = torsion.Mesh(V, F)
    for n in (1, 4):
        a = torsion.trivial_connection(m, n=n)
        assert np.all(np.isfinite(a)) and a.shape == (m.nE,)
        assert torsion.connection_indices(m, alpha=a, n=n) == {}


@pytest.mark.parametrize("name", ["single_triangle", "two_triangles", "pentagon_fan"])
def test_tiny_mesh_smoothest_field(name):
    V, F = TINY[name]
    m = torsion.Mesh(V, F)
    for on in ("faces", "vertices"):
        try:
            X = torsion.smoothest_field(m, n=4, on=on)
        except torsion.TorsionError as e:       # a clear refusal is acceptable
            one_line(e)
            continue
        assert np.all(np.isfinite(X)) and np.allclose(np.linalg.norm(X, axis=1), 1)


# ---------------------------------------------------------------- one integer rule
def _calls(m):
    a = torsion.levi_civita(m)
    return {
        "trivial": lambda n: torsion.trivial_connection(m, n=n),
        "laplacian": lambda n: torsion.connection_laplacian(m, n=n),
        "optimal": lambda n: torsion.optimal_field(m, n=n),
        "parallel_field": lambda n: torsion.parallel_field(m, alpha=a, n=n),
        "indices": lambda n: torsion.connection_indices(m, alpha=a, n=n),
    }


@pytest.mark.parametrize("bad", ["4", 4.0, True, np.float64(2.0), None, 2.5])
def test_symmetry_order_not_an_int(meshes, bad):
    m = meshes("sphere")
    for name, call in _calls(m).items():
        with pytest.raises(InputError, match="symmetry order n must be an integer") as ei:
            call(bad)
        assert repr(bad)[:3] in str(ei.value), name


@pytest.mark.parametrize("good", [1, np.int64(1), np.int32(1), np.uint8(1)])
def test_symmetry_order_numpy_integers_accepted(meshes, good):
    m = meshes("disk")
    for name, call in _calls(m).items():
        if name != "trivial":
            call(good)


@pytest.mark.parametrize("bad", ["0", 0.0, True, -1, 10 ** 9])
def test_vertex_and_face_indices(meshes, bad):
    m = meshes("sphere")
    a = torsion.levi_civita(m)
    with pytest.raises(InputError, match="source vertex"):
        torsion.log_map(m, source=bad)
    with pytest.raises(InputError, match="seed_face"):
        torsion.parallel_field(m, alpha=a, seed_face=bad)
    with pytest.raises(InputError, match="singularity vertex"):
        torsion.trivial_connection(m, singularities={bad: 2})


def test_singularity_index_float_refused(meshes):
    m = meshes("sphere")
    with pytest.raises(InputError, match="pass the integer 2"):
        torsion.trivial_connection(m, singularities={0: 2.0})
    with pytest.raises(InputError, match="n=2, k=1"):
        torsion.trivial_connection(m, singularities={0: 0.5, 1: 1.5})


def test_cli_singularity_vertex_out_of_range():
    p = subprocess.run([sys.executable, "-m", "torsion", "trivial", str(REPO / "data" / "jittered_sphere.obj"),
                        "--singularities", "9999:2", "--no-pictures", "--out", "/nonexistent-never-written"],
                       capture_output=True, text=True, timeout=120)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 1 and len(lines) == 1, p.stderr
    assert "singularity vertex 9999 is out of range" in lines[0] and "unexpected" not in lines[0]


def test_cli_repair_flag_on_every_command(tmp_path):
    V, F = meshgen.icosphere(1)
    p = tmp_path / "dup.obj"
    p.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V) + "".join(
        f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in np.vstack([F, F[3][::-1]])))
    run = lambda *a: subprocess.run([sys.executable, "-m", "torsion", *map(str, a)], capture_output=True,
                                    text=True, timeout=120)
    q = run("connections", p, "--out", tmp_path / "o1", "--no-pictures")
    assert q.returncode == 1 and "--repair" in q.stderr and "duplicate faces" in q.stderr
    q = run("connections", p, "--out", tmp_path / "o2", "--no-pictures", "--repair")
    assert q.returncode == 0, q.stderr


def test_off_with_comments_colours_and_polygons(tmp_path):
    """The line-by-line OFF path: comments, colour columns after the coordinates, a quad."""
    p = tmp_path / "c.off"
    p.write_text("OFF\n# a comment\n5 3 0\n0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 9 9 9\n"
                 "0.5 0.5 1 1 1 1\n4 0 1 2 3  # the base\n3 0 4 1\n3 1 4 2\n")
    m = torsion.load_mesh(p)
    assert m.nF == 4 and m.face_map.tolist() == [0, 0, 1, 2]
    np.testing.assert_allclose(m.V[4], [0.5, 0.5, 1])


def test_off_header_counts_on_the_first_line(tmp_path):
    p = tmp_path / "h.off"
    p.write_text("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert torsion.load_mesh(p).nF == 1
