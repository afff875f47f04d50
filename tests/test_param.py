"""torsion.parametrize (PARAM.md, issue 19): the sign-pinning tests, the torsion knob, the map
invariants (no flips, seams R^k + integer t, cones at integer points) and the bad input."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import torsion
from torsion import meshgen
from torsion.connection import dual_loop_edges
from torsion.cycles import generators
from torsion.param.grid import jacobians, rotate

TOL = 1e-9


def quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", torsion.TorsionWarning)
        return fn(*a, **k)


def cube(n=4):
    V, F = meshgen.cube(n)
    m = torsion.Mesh(V, F, name="cube")
    corners = np.flatnonzero(np.all((V == 0) | (V == 1), axis=1))
    return m, {int(c): 1 for c in corners}


def flat_torus(n, m, a=1.0, b=1.0, s=None, offsets=False):
    """A periodic n × m grid of the flat torus [0, a) × [0, b) given by its edge lengths only
    (optionally scaled conformally, ℓ'_ij = e^{(s_i + s_j)/2} ℓ_ij), and the grid coordinates."""
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    i, j = i.ravel(), j.ravel()
    v = lambda x, y: (x % n) * m + (y % m)
    F = np.concatenate([np.stack([v(i, j), v(i + 1, j), v(i + 1, j + 1)], 1),
                        np.stack([v(i, j), v(i + 1, j + 1), v(i, j + 1)], 1)])
    off = np.concatenate([np.tile([[0, 0], [1, 0], [1, 1]], (len(i), 1, 1)),
                          np.tile([[0, 0], [1, 1], [0, 1]], (len(i), 1, 1))])
    d = np.roll(off, -1, axis=1) - off
    L = np.hypot(d[..., 0] * a / n, d[..., 1] * b / m)
    if s is not None:
        L = L * np.exp(0.5 * (s[F] + s[np.roll(F, -1, axis=1)]))
    X = np.stack([i * a / n, j * b / m], 1).astype(float)
    return torsion.Mesh.from_lengths(F, L, name="flat torus"), (off if offsets else X)


def corners_of(m, uv, e):
    hL, hR = m.edge_halfedges[e].T
    nxt = lambda h: 3 * (h // 3) + (h % 3 + 1) % 3
    flat = uv.reshape(-1, 2)
    return flat[hL], flat[nxt(hL)], flat[nxt(hR)], flat[hR]


def check_map(m, p, integer=True):
    """Every map: no flipped triangle, uv_L = R^k uv_R + t at both ends of every interior edge
    (from the returned transitions), integer t and cones at integer points."""
    uv = p.uv
    assert np.all(np.isfinite(uv))
    det = np.linalg.det(jacobians(m, uv))
    assert (det > 0).all(), f"{int((det <= 0).sum())} flipped triangles"
    e = np.flatnonzero(~m.is_boundary_edge)
    k, t = p.transitions.k[e], p.transitions.t[e]
    assert set(np.unique(k)) <= {0, 1, 2, 3}
    Li, Lj, Ri, Rj = corners_of(m, uv, e)
    scale = max(1.0, float(np.abs(uv).max()))
    assert np.abs(Li - rotate(k, Ri) - t).max() <= TOL * scale
    assert np.abs(Lj - rotate(k, Rj) - t).max() <= TOL * scale
    off = ~p.cut[e]
    assert np.all(k[off] == 0) and np.abs(t[off]).max(initial=0) <= TOL * scale
    if integer:
        assert np.abs(t - np.round(t)).max(initial=0) <= TOL * scale
        for v in p.singularities:
            c = uv[m.F == v]
            assert np.abs(c - np.round(c)).max() <= TOL * scale, f"cone {v} off the integer grid"


# ------------------------------------------------------------------------------ sign pinning
@pytest.mark.parametrize("h", [0.25, 0.5])
def test_cube_is_unfolded_with_zero_distortion_and_gives_the_cube_grid(h):
    """Subdivided cube, +1/4 at the corners, minimal torsion w.r.t. the hinge map: s constant,
    the map the cube's unfolding (zero angle and area distortion to round-off) and the
    integer-grid map the cube's grid (every grid vertex at (i, j)·(1/4)/h)."""
    m, sing = cube(4)
    for integer in (False, True):
        p = torsion.parametrize(m, singularities=sing, reference="hinge", edge_length=h, integer=integer)
        st = p.stats
        assert st["valid"] and st["flipped"] == 0
        assert np.ptp(p.log_scale) < 1e-12
        assert st["angle_distortion_max"] - 1 < 1e-10 and st["area_distortion_max"] < 1e-10
        assert st["ls_residual"] < 1e-20
        J = jacobians(m, p.uv) * h                      # a rotation in every face
        assert np.abs(np.einsum("fij,fkj->fik", J, J) - np.eye(2)).max() < 1e-10
        check_map(m, p, integer)
    # the cube's grid: grid vertices at multiples of (1/4)/h, cube corners at integers
    grid = p.uv * (4 * h)
    assert np.abs(grid - np.round(grid)).max() < 1e-10
    assert np.any(p.transitions.k[p.cut] % 2 == 1)                 # quarter turns across some seams


def test_cube_with_levi_civita_reference_is_only_nearly_isometric():
    """α^LC spreads the corner curvature over the one-rings (Eq. 10): the map is no longer the
    unfolding (the hinge map is the exact connection of the flat faces), but it stays close."""
    m, sing = cube(4)
    p = torsion.parametrize(m, singularities=sing, edge_length=0.25)
    st = p.stats
    assert st["valid"]
    assert 1e-4 < st["angle_distortion_max"] - 1 < 0.1


def test_flat_torus_from_lengths_is_its_flat_coordinates():
    """A flat torus given by edge lengths only, no singularities: the map is the flat coordinates
    (isometric up to 1/h), the seam transitions are pure translations by the periods."""
    a, b, h = 2.0, 1.5, 0.25
    m, X = flat_torus(8, 6, a, b)
    p = torsion.parametrize(m, edge_length=h)
    st = p.stats
    assert st["singularities"] == 0 and st["valid"]
    assert st["angle_distortion_max"] - 1 < 1e-10 and st["area_distortion_max"] < 1e-10
    assert st["ls_residual"] < 1e-20
    check_map(m, p)
    # every edge vector of the map is the flat one, X_j − X_i, divided by h and turned by one
    # rotation (the same for all faces: no seam rotates)
    _, off = flat_torus(8, 6, a, b, offsets=True)
    dx = (np.roll(off, -1, axis=1) - off) * np.array([a / 8, b / 6])
    duv = np.roll(p.uv, -1, axis=1) - p.uv
    ratio = (duv[..., 0] + 1j * duv[..., 1]) / (dx[..., 0] + 1j * dx[..., 1]) * h
    assert np.abs(ratio - ratio.flat[0]).max() < 1e-10 and abs(abs(ratio.flat[0]) - 1) < 1e-12
    se = np.flatnonzero(p.cut)
    assert np.all(p.transitions.k[se] == 0)
    periods = {tuple(np.abs(np.round(t, 9))) for t in p.transitions.t[se]}
    assert periods <= {(a / h, 0.0), (0.0, b / h), (a / h, b / h), (0.0, a / h), (b / h, 0.0)}


def _loop_rotation(m, p, g):
    """Quarter turns of the charts accumulated around dual generator loop g (R → L crossings add
    k_e, L → R crossings subtract it), mod 4."""
    e, sign = dual_loop_edges(m, generators(m).dual_loops[g])
    return int(np.round((sign * p.transitions.k[e]).sum())) % 4


@pytest.mark.parametrize("g", [0, 1])
def test_flat_torus_quarter_turn_harmonic_edit(g):
    """The harmonic edit of one generator's holonomy by 2π/4: the transition across that
    generator becomes a quarter turn, the other stays a translation, and the least-squares
    residual, zero before, becomes large — it measures the non-integrable harmonic part."""
    m, _ = flat_torus(8, 6, 2.0, 1.5)
    base = torsion.parametrize(m, edge_length=0.25, integer=False)
    c = np.zeros(2)
    c[g] = np.pi / 2
    p = quiet(torsion.parametrize, m, edge_length=0.25, harmonic=c, integer=False)
    assert _loop_rotation(m, base, 0) == _loop_rotation(m, base, 1) == 0
    assert _loop_rotation(m, p, g) in (1, 3)
    assert _loop_rotation(m, p, 1 - g) == 0
    assert base.stats["ls_residual"] < 1e-20 < 0.1 < p.stats["ls_residual"]
    assert p.stats["torsion_rest_norm"] > 0.5 > base.stats["torsion_rest_norm"]
    assert p.stats["seam_residual"] <= TOL


def _scaled(V, F, s):
    """The flat mesh (V, F) with its lengths scaled conformally: ℓ'_ij = e^{(s_i + s_j)/2} ℓ_ij."""
    L = torsion.Mesh(V, F).he_lengths * np.exp(0.5 * (s[F] + s[np.roll(F, -1, axis=1)]))
    return torsion.Mesh.from_lengths(F, L)


def _conformal_error(n, case):
    if case == "torus":                     # closed: the minimal-torsion trivial connection, no cones
        X0 = flat_torus(n, n)[1]
        s = 0.3 * np.sin(2 * np.pi * X0[:, 0]) * np.cos(2 * np.pi * X0[:, 1]) + 0.2 * np.sin(2 * np.pi * X0[:, 1])
        m, _ = flat_torus(n, n, s=s)
        r = torsion.parametrize(m, singularities={}, integer=False, edge_length=0.1).log_scale
    elif case == "disk":                    # free boundary: p = 0 on it, so s vanishing there
        V, F = meshgen.disk(n_rings=n)
        x, y = V[:, 0], V[:, 1]
        s = (1 - x * x - y * y) * (0.4 + 0.3 * x - 0.2 * y * y)
        m = _scaled(V, F, s)
        r = torsion.parametrize(m, singularities={}, integer=False, edge_length=0.1).log_scale
    else:                                   # a patch's own flat field, made integrable
        from torsion.param.crossfield import integrable_cross_field
        from torsion.param.scale import log_scale

        V, F = meshgen.equilateral_lattice(n, shape="hexagon")
        V = V / np.abs(V).max()
        s = 0.3 * V[:, 0] * V[:, 1] + 0.2 * np.sin(2 * V[:, 0])
        m = _scaled(V, F, s)
        e = V[F[:, 1]] - V[F[:, 0]]
        cf = integrable_cross_field(m, -np.arctan2(e[:, 1], e[:, 0]))    # x in the first edge's frame
        r = log_scale(m, cf.torsion, cf.star)
    d = r + s                                   # the map undoes the scaling: s_map = −s + c
    return float(np.abs(d - d.mean()).max())


@pytest.mark.parametrize("case", ["torus", "disk"])
def test_conformal_scaling_is_recovered_at_second_order(case):
    """ℓ'_ij = e^{(s_i + s_j)/2} ℓ_ij of a flat torus or a flat disk (s = 0 on its boundary, where
    the trivial connection's potential vanishes), no cones: the log-scale of the map is
    −s + const to O(h²) — the error falls by about 4 per halving of the mesh size."""
    errs = [_conformal_error(n, case) for n in (8, 16, 32)]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 0.01
    assert rates.min() > 1.5 and rates[-1] > 1.75, (errs, rates)


def test_conformal_scaling_of_a_patch_field_is_recovered_at_first_order():
    """A hexagonal patch's own flat field, scaled, through the field path (the exact part removed,
    whose fit must keep the harmonic part 0.3xy of s): −s + const at first order — limited by the
    free boundary, where the interior-edge least squares of the log-scale sees half a one-ring."""
    errs = [_conformal_error(n, "patch") for n in (8, 16, 32)]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 0.015
    assert np.all(rates > 0.8), (errs, rates)


# ------------------------------------------------------------------------------ every map
@pytest.mark.parametrize("name", ["sphere", "torus", "genus2", "disk", "annulus"])
def test_generated_meshes_give_valid_integer_grid_maps(meshes, name):
    m = meshes(name)
    p = quiet(torsion.parametrize, m)
    st = p.stats
    assert st["flipped_seamless"] == 0
    assert st["seam_residual"] <= TOL and st["integer_residual"] <= TOL
    assert sum(p.singularities.values()) == 4 * m.euler_characteristic or not m.is_closed
    if st["valid"]:
        check_map(m, p)
    else:                                  # said so, never silently
        assert st["problems"]


def test_cut_graph_cuts_every_component_to_a_disk(meshes):
    """χ of the cut mesh (wedges − (edges + seam edges) + faces) is 1 and every cone is on the seam."""
    from torsion.param.crossfield import trivial_cross_field
    from torsion.param.cut import build_cut

    for name in ("sphere", "torus", "genus2", "annulus", "disk"):
        m = meshes(name)
        sing = torsion.poincare_hopf_singularities(m, n=4)
        cf = trivial_cross_field(m, sing)
        cut = build_cut(m, cf.alpha, cf.root_angle, cf.k)
        chi = cut.n_wedges - (m.nE + int(cut.seam.sum())) + m.nF
        assert chi == m.n_components, name
        on = np.zeros(m.nV, bool)
        on[m.E[cut.seam].ravel()] = True
        assert all(on[v] for v in sing), name


def test_transition_sign_convention_on_the_cube():
    """uv_L = R^k uv_R + t with L the face holding i → j: recomputed from the corners here."""
    m, sing = cube(2)
    p = torsion.parametrize(m, singularities=sing, reference="hinge", edge_length=0.5)
    e = np.flatnonzero(p.cut)
    Li, Lj, Ri, Rj = corners_of(m, p.uv, e)
    R = np.array([[0, -1], [1, 0]])
    for q, k in zip(range(len(e)), p.transitions.k[e]):
        Rk = np.linalg.matrix_power(R, int(k))
        assert np.allclose(Li[q] - Rk @ Ri[q], Lj[q] - Rk @ Rj[q], atol=1e-12)
        assert np.allclose(Li[q] - Rk @ Ri[q], p.transitions.t[e[q]], atol=1e-12)


# ------------------------------------------------------------------------------ torsion knob
def test_torsion_potential_steers_the_layout_and_costs_integrability():
    """d1ᵀf rotates the field by f (exactly, mod π/2) and keeps singularities and seam rotations;
    the least-squares residual grows with the amplitude (the curl the map cannot follow)."""
    V, F = meshgen.torus(48, 24)
    m = torsion.Mesh(V, F)
    c = m.face_barycenters
    bump = np.exp(-np.sum((c - np.array([1.4, 0, 0])) ** 2, 1) / 0.3 ** 2)
    res, base = [], None
    for amp in (0.0, 0.5, 1.0):
        p = torsion.parametrize(m, torsion_potential=amp * bump)
        assert p.stats["valid"]
        res.append(p.stats["ls_residual"])
        if base is None:
            base = p
        z = np.exp(4j * (p.field.angles() - base.field.angles() - amp * (bump - bump[0])))
        assert np.abs(z - z[0]).max() < 1e-8
        assert p.singularities == base.singularities
        ex = torsion.d1(m).T @ bump
        st = np.abs(torsion.dec.star1_diagonal(m, p.field.star))
        assert np.isclose(p.stats["torsion_exact_norm"], amp * np.sqrt(np.sum(ex ** 2 / st)), rtol=1e-9)
    assert res[0] < res[1] < res[2]


def test_harmonic_edit_on_the_embedded_torus():
    V, F = meshgen.torus(48, 24)
    m = torsion.Mesh(V, F)
    base = torsion.parametrize(m, singularities={}, integer=False)
    p = quiet(torsion.parametrize, m, singularities={}, harmonic=[np.pi / 2, 0.0], integer=False)
    assert _loop_rotation(m, p, 0) in (1, 3) and _loop_rotation(m, p, 1) == 0
    assert _loop_rotation(m, base, 0) == 0
    assert base.stats["ls_residual"] < 1e-2 < 0.1 < p.stats["ls_residual"]


# ------------------------------------------------------------------------------ field sources
def test_removing_the_exact_part_gives_the_minimal_torsion_field(meshes):
    """A trivial field rotated by f (torsion potential) given back as a face field: the exact part
    removed is d1ᵀf (up to a constant), the integrable field is the unrotated one up to a global
    rotation, and the log-scale is the same."""
    from torsion.param.crossfield import integrable_cross_field, trivial_cross_field
    from torsion.param.scale import log_scale

    m = meshes("torus")
    f = np.sin(3 * m.face_barycenters[:, 0]) * 0.7
    plain = trivial_cross_field(m, {})
    edited = trivial_cross_field(m, {}, torsion_potential=f)
    back = integrable_cross_field(m, edited.angles())
    z = np.exp(4j * (back.angles() - plain.angles()))          # one global rotation (mod π/2)
    assert np.abs(z - z[0]).max() < 1e-8
    ex = back.exact_potential
    assert np.abs((ex - ex.mean()) - (f - f.mean())).max() < 1e-8
    s0 = log_scale(m, plain.torsion, plain.star)
    s1 = log_scale(m, back.torsion, back.star)
    assert np.abs(s0 - s1).max() < 1e-6
    assert back.singularities == plain.singularities == {}


def test_field_sources(meshes, tmp_path):
    from torsion.io.fields import write_raw_field

    m = meshes("sphere")
    p_opt = quiet(torsion.parametrize, m, field="optimal", integer=False)
    assert p_opt.stats["field"] == "field" and p_opt.stats["flipped"] == 0
    assert sum(p_opt.singularities.values()) == 8
    X = torsion.optimal_field(m, n=4).directions()                     # (nF, 4, 3)
    p_arr = quiet(torsion.parametrize, m, field=X, integer=False)
    assert p_arr.singularities == p_opt.singularities
    assert np.allclose(p_arr.seamless_uv, p_opt.seamless_uv, atol=1e-8)
    path = write_raw_field(tmp_path / "f.rawfield", m, X, n=4)
    p_raw = quiet(torsion.parametrize, m, rawfield=path, integer=False)
    assert np.allclose(p_raw.seamless_uv, p_opt.seamless_uv, atol=1e-8)
    p_al = quiet(torsion.parametrize, m, field="aligned", integer=False)
    assert p_al.stats["seam_residual"] <= TOL


def test_directional_raw_field_of_eight():
    from conftest import shared_mesh_path

    m = torsion.load_mesh(shared_mesh_path("eight.off"))
    from torsion.io.fields import read_singularities

    p = quiet(torsion.parametrize, m, rawfield=shared_mesh_path("eight.rawfield"))
    sings, n = read_singularities(shared_mesh_path("eight.sings"), m)
    assert n == 4 and p.singularities == {v: k for v, k in sings.items() if k}     # Directional's own file
    assert p.stats["flipped_seamless"] == 0
    assert p.stats["seam_residual"] <= TOL and p.stats["integer_residual"] <= TOL
    assert sum(p.singularities.values()) == 4 * m.euler_characteristic


def test_against_libigl_lscm_on_a_disk():
    """On a curved disk (no cones, free boundary) the map is conformal up to the discretisation,
    as libigl's least-squares conformal map is: the mean conformal distortions agree within a
    few per cent, and both fall with refinement."""
    import igl

    out = []
    for n in (8, 16):
        V, F = meshgen.quadratic_patch(1.0, -0.6, n=n)
        m = torsion.Mesh(V, F)
        p = torsion.parametrize(m, integer=False, boundary="free")     # LSCM's natural boundary
        b = np.array([0, int(np.argmax(np.linalg.norm(V - V[0], axis=1)))])
        bc = np.array([[0.0, 0.0], [1.0, 0.0]])
        res = igl.lscm(V, F, b, bc)
        uv = res[0] if isinstance(res, tuple) else res
        from torsion.param.stats import distortion

        ours = p.stats["angle_distortion_mean"]
        lscm = distortion(m, np.asarray(uv)[m.F])["angle_distortion_mean"]
        assert abs(ours - lscm) < 0.05
        out.append((ours, lscm))
    assert out[1][0] - 1 < out[0][0] - 1 and out[1][1] - 1 < out[0][1] - 1


# ------------------------------------------------------------------------------ bad input
def test_bad_input_is_refused_in_one_line(meshes):
    m = meshes("sphere")
    bad = [dict(edge_length=0.0), dict(edge_length=-1), dict(edge_length=float("nan")), dict(edge_length="x"),
           dict(edge_length=1e6), dict(scale="log"), dict(integer=1), dict(field="smooth"),
           dict(singularities="random"), dict(singularities={0: 8}, field="optimal"),
           dict(field=np.zeros((3, 3))), dict(harmonic=[1.0, 2.0])]
    for kw in bad:
        with pytest.raises(torsion.TorsionError) as exc:
            torsion.parametrize(m, **kw)
        assert "\n" not in str(exc.value) and str(exc.value), kw
    t = meshes("torus")
    with pytest.raises(torsion.InputError, match="multiple of 2π/4"):
        torsion.parametrize(t, harmonic=[0.3, 0.0])
    with pytest.raises(torsion.InputError, match="Poincaré"):
        torsion.parametrize(m, singularities={0: 1})


def test_non_manifold_and_non_orientable_input_is_refused():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1.0]])
    F = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    with pytest.raises(torsion.MeshError):
        torsion.parametrize(V, F)
    from conftest import mobius_strip

    V, F = mobius_strip()
    with pytest.raises(torsion.MeshError, match="non-orientable"):
        torsion.parametrize(V, F)


def test_too_coarse_a_grid_is_reported_not_silent():
    """A grid far coarser than the cones' spacing folds the integer-grid map: one warning line and
    stats["valid"] False with the reason; the map is still returned (finite, seamless)."""
    V, F = meshgen.icosphere(2)
    m = torsion.Mesh(V, F)
    area = m.face_areas.sum()
    with pytest.warns(torsion.TorsionWarning, match="not a valid integer-grid map") as rec:
        p = torsion.parametrize(m, singularities="poincare_hopf", edge_length=0.9 * np.sqrt(area))
    assert len([r for r in rec if "not a valid" in str(r.message)]) == 1
    st = p.stats
    assert not st["valid"] and st["problems"] and np.all(np.isfinite(p.uv))
    assert st["seam_residual"] <= TOL


def test_progress_bar_and_timings(meshes, capsys):
    p = quiet(torsion.parametrize, meshes("torus"), singularities={}, progress=True)
    assert set(p.stats["timings"]) == {"cross field", "log-scale", "cut graph", "seamless system", "seamless map",
                                       "integer-grid map"}
    assert "parametrize" in capsys.readouterr().err


def test_quad_mesh_of_the_integer_grid_map(meshes):
    """The contract with torsion.param.quads: the cube's integer-grid map is its 6 × 4² quads with
    the 8 corners of valence 3; the torus's a quad mesh with the torus's χ = 0 and no irregular vertex."""
    m, sing = cube(4)
    q = torsion.parametrize(m, singularities=sing, reference="hinge", edge_length=0.25).quad_mesh()
    st = q.stats
    assert q.Q.shape == (96, 4) and st["usable"] and st["euler_characteristic"] == 2
    assert st["n_irregular_vertices"] == 8 and st["n_cones_wrong"] == 0
    t = meshes("torus")
    p = torsion.parametrize(t, singularities={})
    q = p.quad_mesh()
    assert p.stats["valid"] and q.stats["usable"] and q.stats["euler_characteristic"] == 0
    assert q.stats["n_irregular_vertices"] == 0 and len(q.Q) > 50


def test_progress_bar_is_closed_when_a_step_fails(meshes, monkeypatch, capsys):
    """A failure mid-way (here the log-scale step) raises the step's own error with the progress
    bar already closed: while the caller handles the error (the CLI prints its one line) no
    half-drawn bar is alive — the traceback keeps the failed call's frame, and its bar, alive."""
    from tqdm.std import tqdm as std_tqdm

    import torsion.param.parametrization as P

    def fail(*a, **k):
        raise torsion.InputError("log-scale failed on purpose")

    monkeypatch.setattr(P, "log_scale", fail)
    try:
        quiet(torsion.parametrize, meshes("torus"), singularities={}, progress=True)
    except torsion.InputError as exc:
        assert "on purpose" in str(exc)
        assert not list(std_tqdm._instances)
    else:
        raise AssertionError("the failing step did not raise")
    assert "parametrize" in capsys.readouterr().err
