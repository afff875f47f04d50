"""Mesh loading, validation (every bad-input class has its own error) and topology."""
from __future__ import annotations


import igl
import numpy as np
import pytest

import torsion
from torsion import TorsionWarning
from torsion import MeshError, meshgen

from conftest import make


def tet():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


def kind_of(V, F, **kw):
    with pytest.raises(MeshError) as ei:
        torsion.Mesh(V, F, **kw)
    assert "\n" not in str(ei.value)
    return ei.value


# ---------------------------------------------------------------- every bad-input class
def test_not_triangles():
    V, _ = tet()
    e = kind_of(V, np.array([[0, 1, 2, 3]]))
    assert e.kind == "not_triangles" and "4 vertices per face" in str(e)
    e = kind_of(V, [[0, 1, 2], [0, 1, 2, 3]])
    assert e.kind == "not_triangles"


def test_nonfinite_coordinates():
    V, F = tet()
    V[2, 1] = np.nan
    e = kind_of(V, F)
    assert e.kind == "nonfinite_vertex" and "vertex 2" in str(e)
    V[2, 1] = np.inf
    assert kind_of(V, F).kind == "nonfinite_vertex"


def test_index_out_of_range():
    V, F = tet()
    F[3, 1] = 7
    e = kind_of(V, F)
    assert e.kind == "index_out_of_range" and "face 3" in str(e) and "7" in str(e)
    F[3, 1] = -1
    assert kind_of(V, F).kind == "index_out_of_range"


def test_duplicate_faces():
    V, F = tet()
    F2 = np.vstack([F, F[[1]][:, ::-1]])
    e = kind_of(V, F2)
    assert e.kind == "duplicate_face" and "face 1 and face 4" in str(e) and "opposite orientation" in str(e)


def test_zero_area_faces():
    V, F = tet()
    e = kind_of(V, np.vstack([F, [[0, 0, 1]]]))           # a face repeating a vertex: always refused
    assert e.kind == "repeated_vertex" and "face 4 repeats a vertex" in str(e)
    # collinear vertices: a flat strip with a degenerate triangle — refused without mollification
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]], float)
    F = np.array([[0, 1, 3], [1, 2, 3], [0, 2, 1]])
    e = kind_of(V, F, mollify=False)
    assert e.kind == "zero_area_face" and "face 2" in str(e) and "mollify" in str(e)
    # ... and kept by default, with a mollified metric (Sharp & Crane 2020)
    with pytest.warns(TorsionWarning, match="mollified the metric of 1 zero-area faces"):
        m = torsion.Mesh(V, F)
    assert m.is_metric and m.mollified_by > 0 and m.nF == 3
    assert np.all(np.isfinite(m.corner_angles)) and np.all(m.face_areas > 0)
    assert np.allclose(m.corner_angles.sum(axis=1), np.pi, atol=1e-12)
    assert np.all(np.isfinite(m.face_normals)) and np.allclose(np.linalg.norm(m.face_normals, axis=1), 1)
    e1, e2 = m.frames
    assert np.allclose((e1 * e2).sum(1), 0) and np.allclose((e1 * m.face_normals).sum(1), 0)


def test_non_manifold_edge():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    e = kind_of(V, F)
    assert e.kind == "non_manifold_edge" and "(0, 1)" in str(e) and "3 faces" in str(e)


def test_non_manifold_vertex():
    # two tetrahedra sharing one vertex (a bow-tie of closed surfaces)
    V, F = tet()
    V2 = np.vstack([V, V[1:] + [0, 0, -2]])
    F2 = np.vstack([F, np.where(F == 0, 0, F + 3)[:, ::-1]])
    e = kind_of(V2, F2)
    assert e.kind == "non_manifold_vertex" and "vertex 0" in str(e)


def test_inconsistent_orientation_and_repair():
    V, F = meshgen.disk(n_rings=3)
    F = F.copy()
    F[5] = F[5][::-1]
    e = kind_of(V, F)
    assert e.kind == "inconsistent_orientation" and "repair=True" in str(e)
    m = torsion.Mesh(V, F, repair=True)
    assert m.nF == len(F) and any("re-oriented" in n for n in m.notes)


def test_non_orientable():
    # Moebius strip
    n = 12
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = []
    for s in (-1.0, 1.0):
        ring.append(np.stack([(1 + 0.3 * s * np.cos(t / 2)) * np.cos(t), (1 + 0.3 * s * np.cos(t / 2)) * np.sin(t),
                              0.3 * s * np.sin(t / 2)], 1))
    V = np.vstack(ring)
    F = []
    for k in range(n):
        a, b = k, (k + 1) % n
        c, d = n + k, n + (k + 1) % n
        if k == n - 1:     # the half twist swaps the two boundary rows
            c, d = n + k, b
            b = n
        F += [[a, b, d], [a, d, c]]
    e = kind_of(V, np.array(F))
    assert e.kind in ("non_orientable",)


def test_unreferenced_vertices_dropped_with_warning():
    V, F = tet()
    V2 = np.vstack([V[:2], [[5, 5, 5]], V[2:]])
    F2 = np.where(F >= 2, F + 1, F)
    with pytest.warns(torsion.TorsionWarning, match="unreferenced"):
        m = torsion.Mesh(V2, F2)
    assert m.nV == 4 and np.allclose(m.V, V)


def test_empty_and_missing_files(tmp_path):
    with pytest.raises(MeshError, match="not found"):
        torsion.load_mesh(tmp_path / "nope.obj")
    (tmp_path / "empty.obj").write_text("")
    with pytest.raises(MeshError, match="empty"):
        torsion.load_mesh(tmp_path / "empty.obj")
    (tmp_path / "junk.off").write_bytes(b"\x00\xffgarbage\n")
    with pytest.raises(MeshError):
        torsion.load_mesh(tmp_path / "junk.off")


@pytest.mark.parametrize("ext", ["obj", "off", "ply", "stl"])
def test_load_formats(tmp_path, ext):
    V, F = meshgen.icosphere(1)
    p = tmp_path / f"s.{ext}"
    igl.write_triangle_mesh(str(p), V, F)
    m = torsion.load_mesh(p)
    assert m.nF == len(F) and m.euler_characteristic == 2 and m.genus == 0


# ---------------------------------------------------------------- topology
@pytest.mark.parametrize("name,chi,genus,loops", [
    ("sphere", 2, 0, 0), ("torus", 0, 1, 0), ("genus2", -2, 2, 0), ("disk", 1, 0, 1), ("annulus", 0, 0, 2)])
def test_topology(meshes, name, chi, genus, loops):
    m = meshes(name)
    assert m.euler_characteristic == chi and m.genus == genus and len(m.boundary_loops) == loops
    assert m.nV - m.nE + m.nF == chi


def test_edge_order_and_orientation(meshes):
    for name in ("disk", "torus"):
        m = meshes(name)
        E = m.E
        # lexicographic by (min, max), each pair once
        key = np.minimum(E[:, 0], E[:, 1]) * m.nV + np.maximum(E[:, 0], E[:, 1])
        assert np.all(np.diff(key) > 0)
        # left face contains i -> j, right face contains j -> i
        L, R = m.edge_faces.T
        FL = m.F[L]
        assert np.all(((FL == E[:, [0]]) & (np.roll(FL, -1, axis=1) == E[:, [1]])).any(axis=1))
        inner = R >= 0
        FR = m.F[R[inner]]
        Ei = E[inner]
        assert np.all(((FR == Ei[:, [1]]) & (np.roll(FR, -1, axis=1) == Ei[:, [0]])).any(axis=1))
        assert (~inner).sum() == sum(len(l) for l in m.boundary_loops)
        assert np.array_equal(torsion.edges(m.V, m.F), E)


def test_several_components():
    V1, F1 = meshgen.icosphere(1)
    V2, F2 = meshgen.torus(12, 8)
    m = torsion.Mesh(np.vstack([V1, V2 + 3]), np.vstack([F1, F2 + len(V1)]))
    assert m.n_components == 2
    assert sorted(m.component_euler.tolist()) == [0, 2]
    assert m.genus == 1 and m.euler_characteristic == 2


def test_frames_and_halfedge_angles(meshes):
    m = meshes("jsphere")
    e1, e2 = m.frames
    n = m.face_normals
    assert np.allclose((e1 * n).sum(1), 0) and np.allclose((e1 * e2).sum(1), 0)
    assert np.allclose(np.cross(e1, e2), n)
    # he_angles agree with the atan2 of the halfedge vectors in the frames
    hv = m.he_vectors
    ang = np.arctan2(np.einsum("fcd,fd->fc", hv, e2), np.einsum("fcd,fd->fc", hv, e1))
    assert np.allclose(torsion.wrap_angle(ang - m.he_angles), 0, atol=1e-12)


def test_non_manifold_vertex_open_bowtie():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 0, 0], [-1, -1, 0]], float)
    e = kind_of(V, np.array([[0, 1, 2], [0, 3, 4]]))
    assert e.kind == "non_manifold_vertex" and "vertex 0" in str(e)


def test_corner_angles_accurate_on_slivers():
    """Corner angles from atan2(|e1 × e2|, e1 · e2): exact to round-off on needles.  The
    squared-length form atan2(4A, a² + b² − c²) lost 1.3e-8 rad on this face (fuzz seed 1325:
    two merged vertices 7e-9 apart, half a unit from the third; b − c cancels to the size of
    a) and broke the trivial connection's contract on 85 of 10,000 fuzz meshes.  Reference:
    dot and squared cross products of the stored coordinates in exact rational arithmetic."""
    from fractions import Fraction

    P = np.array([[0.0, 0.0, 0.0],
                  [0.22696810703547618, -0.3172065119633447, 0.31836884990713404],
                  [0.22696810198949888, -0.3172065174122657, 0.31836884500061524]])
    V = np.vstack([P, [[0.3, 0.4, -0.2]]])
    F = np.array([[0, 1, 2], [1, 0, 3]])
    m = torsion.Mesh(V, F)
    Q = [[Fraction(float(x)) for x in row] for row in m._Vn]    # the positions the angles use
    ref = []
    for c in range(3):
        p, q, r = Q[c], Q[(c + 1) % 3], Q[(c + 2) % 3]
        e1 = [q[k] - p[k] for k in range(3)]
        e2 = [r[k] - p[k] for k in range(3)]
        cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]]
        ref.append(np.arctan2(np.sqrt(float(sum(x * x for x in cr))), float(sum(a * b for a, b in zip(e1, e2)))))
    np.testing.assert_allclose(m.corner_angles[0], ref, rtol=1e-14, atol=1e-15)


def test_vertex_component_means():
    """Each vertex gets the mean of x over its own connected component."""
    from torsion import meshgen
    V1, F1 = meshgen.icosphere(1)
    V2, F2 = meshgen.icosphere(0)
    m = torsion.Mesh(np.vstack([V1, V2 + 5.0]), np.vstack([F1, F2 + len(V1)]))
    x = np.arange(m.nV, dtype=float) ** 2
    got = m.vertex_component_means(x)
    on1 = m.vertex_components == m.vertex_components[0]
    np.testing.assert_allclose(got[on1], x[on1].mean())
    np.testing.assert_allclose(got[~on1], x[~on1].mean())
    one = torsion.Mesh(V1, F1)
    np.testing.assert_allclose(one.vertex_component_means(x[:one.nV]), x[:one.nV].mean())


@pytest.mark.parametrize("name", ["sphere", "disk", "torus"])
def test_corners_by_vertex_groups_every_corner_under_its_tail_in_order(name):
    m = make(name)
    order, starts = m.corners_by_vertex
    assert starts[0] == 0 and starts[-1] == 3 * m.nF and len(starts) == m.nV + 1
    np.testing.assert_array_equal(np.sort(order), np.arange(3 * m.nF))
    for v in (0, m.nV // 2, m.nV - 1):
        mine = order[starts[v]:starts[v + 1]]
        np.testing.assert_array_equal(mine, np.flatnonzero(m.F.ravel() == v))     # all of v's, increasing


def test_corner_angles_of_a_few_faces_are_the_full_ones_bit_for_bit():
    """``Mesh.corner_angles_of`` (the log map's fan-local rotation uses it): its few-face form
    gives the full array's values exactly, embedded at extreme scales and metric-only."""
    rng = np.random.default_rng(0)
    V, F = meshgen.jittered_icosphere(3, jitter=0.4, seed=3)
    for m in (torsion.Mesh(V, F), torsion.Mesh(V * 1e-7, F), torsion.Mesh(V * 1e9, F),
              torsion.Mesh.from_lengths(F, torsion.Mesh(V, F).edge_lengths)):
        full = torsion.Mesh(m.V, m.F).corner_angles if not m.is_metric else m.corner_angles
        fresh = torsion.Mesh(m.V, m.F) if not m.is_metric else torsion.Mesh.from_lengths(m.F, m.edge_lengths)
        for _ in range(100):
            f = rng.integers(0, m.nF, rng.integers(1, 80))
            np.testing.assert_array_equal(fresh.corner_angles_of(f), full[f])
        np.testing.assert_array_equal(fresh.corner_angles_of(slice(None)), full)
