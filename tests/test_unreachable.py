"""Meshes with several connected components: heat queries are defined on the source's
component only (torsion.heat.reach).  Default ``unreachable="raise"``: an InputError saying how
many vertices on how many other components, and how to get them; ``unreachable="nan"``: NaN on
exactly those vertices (the only NaN the library returns); ``mesh.component(i)``: one component
as its own mesh, with the maps back.  The CLI's ``logmap`` keeps the NaN and warns in one line."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import torsion
from torsion import heat, meshgen
from torsion.affine_heat import AffineLogMap


@pytest.fixture(scope="module")
def three_components():
    """icosphere(2) (162 vertices), a torus (40) and a jittered icosphere(1) (42), apart."""
    V1, F1 = meshgen.icosphere(2)
    V2, F2 = meshgen.torus(8, 5)
    V3, F3 = meshgen.jittered_icosphere(1, jitter=0.2, seed=3)
    V = np.vstack([V1, V2 + [4.0, 0, 0], V3 - [4.0, 0, 0]])
    F = np.vstack([F1, F2 + len(V1), F3 + len(V1) + len(V2)])
    return torsion.Mesh(V, F), (len(V1), len(V2), len(V3))


def test_several_components_queries_refuse_by_default_naming_the_count(three_components):
    m, (n1, n2, n3) = three_components
    S = heat.VectorHeatSolver(m)
    queries = [("log map", lambda: S.log_map(3)), ("transport", lambda: S.transport(3)),
               ("log map", lambda: S.distance(3)), ("log map", lambda: torsion.log_map(m, source=3)),
               ("transport", lambda: torsion.transport_tangent_vector(m, source=3, as_3d=True)),
               ("affine log map", lambda: torsion.affine_log_map(m, source=3)),
               ("parallel section", lambda: AffineLogMap(m).parallel_section(3))]
    for what, q in queries:
        with pytest.raises(torsion.InputError) as ei:
            q()
        msg = str(ei.value)
        assert "\n" not in msg and msg.startswith(what + " from vertex 3 (component 0)"), msg
        assert f"{n2 + n3} vertices on 2 other connected components are not reachable" in msg
        assert 'unreachable="nan"' in msg and "mesh.component(0)" in msg
    # a source on the torus: the other two components
    with pytest.raises(torsion.InputError, match=f"{n1 + n3} vertices on 2 other"):
        S.log_map(n1 + 5)


def test_several_components_nan_exactly_off_the_source_component(three_components):
    m, (n1, n2, n3) = three_components
    S = heat.VectorHeatSolver(m)
    src = n1 + n2 + 7                       # on the jittered sphere (no symmetric cancellations)
    on = m.vertex_components == m.vertex_components[src]
    assert on.sum() == n3
    for L in (S.log_map(src, unreachable="nan"),
              torsion.log_map(m, source=src, unreachable="nan"),
              torsion.log_map(m, source=src, torsion_potential=np.sin(m.V[:, 0]), unreachable="nan"),
              S.transport(src, unreachable="nan")[:, None],
              torsion.transport_tangent_vector(m, source=src, unreachable="nan", as_3d=True),
              S.distance(src, unreachable="nan")[:, None],
              torsion.affine_log_map(m, source=src, unreachable="nan")):
        bad = ~np.isfinite(L).all(axis=1)
        assert np.array_equal(bad, ~on)
    # and the values on the component equal those on the component alone
    c = m.component(int(m.vertex_components[src]))
    alone = heat.VectorHeatSolver(c.mesh, t=S.t).log_map(       # same heat time (it depends on the mean edge)
        int(np.searchsorted(c.vertices, src)))
    np.testing.assert_allclose(S.log_map(src, unreachable="nan")[c.vertices], alone, atol=1e-10)


def test_connected_mesh_unreachable_nan_changes_nothing():
    m = torsion.Mesh(*meshgen.icosphere(2))
    S = heat.VectorHeatSolver(m)
    a, b = S.log_map(5), S.log_map(5, unreachable="nan")
    assert np.array_equal(a, b) and np.isfinite(a).all()
    with pytest.raises(torsion.InputError, match="unreachable must be one of 'raise', 'nan'"):
        S.log_map(5, unreachable="zero")
    with pytest.raises(torsion.InputError, match="unreachable must be"):
        torsion.log_map(m, source=5, unreachable=None)


def test_mesh_component_maps_back(three_components):
    m, (n1, n2, n3) = three_components
    assert m.n_components == 3
    for i, (nv, genus) in enumerate([(n1, 0), (n2, 1), (n3, 0)]):
        c = m.component(i)
        assert c.mesh.nV == nv and c.mesh.n_components == 1 and c.mesh.genus == genus
        assert np.array_equal(c.mesh.V, m.V[c.vertices])
        assert np.array_equal(c.vertices[c.mesh.F], m.F[c.faces])        # same faces, same orientation
        assert np.all(m.vertex_components[c.vertices] == i) and np.all(np.diff(c.vertices) > 0)
    with pytest.raises(torsion.InputError, match="component 3 is out of range: the mesh has 3 components"):
        m.component(3)
    with pytest.raises(torsion.InputError):
        m.component(1.0)


def test_several_components_cli_logmap_warns_once_and_keeps_nan(tmp_path, three_components):
    m, (n1, n2, n3) = three_components
    obj = tmp_path / "three.obj"
    obj.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in m.V)
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in m.F))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "torsion", "logmap", str(obj), "--source", "0", "--no-pictures",
                        "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    warns = [ln for ln in p.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warns) == 1 and f"{n2 + n3} vertices on 2 other connected components" in warns[0], p.stderr
    assert not [ln for ln in p.stderr.splitlines() if ln.strip() and not ln.startswith("warning:")], p.stderr
    with np.load(out / "fig1.npz") as z:
        bad = ~np.isfinite(z["log_plain"]).all(axis=1)
        assert bad.sum() == n2 + n3 and not bad[:n1].any()
        assert np.array_equal(bad, ~np.isfinite(z["log_twisted"]).all(axis=1))
    assert (out / "fig1.ply").is_file()
