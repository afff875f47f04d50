"""The heat method's compiled per-face step (torsion.heat.face_step) against the NumPy
implementation it replaced (tests/heat_step_reference.py), its column independence, its checks
of the heat u, and the padded CHOLMOD factors (torsion.solvers.cholmod.padding_rows)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import torsion
from torsion import heat, meshgen, solvers
from torsion.heat.face_step import face_step_data, heat_signs, unit_gradient_divergence
from torsion.solvers.cholmod import padding_rows

from conftest import make
from heat_step_reference import reference_step


def _corner_data(S):
    """(F, perp, g) in the mesh's face order, recovered from the solver's step data."""
    F, pr, pi, gr, gi, fid = S._heat_face_data()
    inv = np.empty_like(fid)
    inv[fid] = np.arange(fid.size)
    return F[inv], (pr + 1j * pi)[inv], (gr + 1j * gi)[inv]


def _heat_block(S, src):
    """(nV, k) the scalar heat of each source alone, as the batched distances solve it."""
    n = S.mesh.nV
    delta = np.zeros((n, len(src)), order="F")
    delta[src, np.arange(len(src))] = 1.0
    return S._scalar_factor().solve(delta, scale=S._far_scales(np.asarray(src)), unit_rhs=True)


@pytest.mark.parametrize("case", ["jsphere", "torus", "disk", "genus2", "quadratic"])
def test_compiled_face_step_equals_the_numpy_reference(case):
    """The compiled step (gradient → normalise → divergence in one pass) against the two sparse
    products and the block normalisation it replaced, on real heat fields from 7 sources and
    on columns that take every branch of the normalisation: scaled by 1e-160 (|X|² underflows:
    ``hypot``), by 1e160 (overflows: ``hypot``), a zero column (X = 0: Y = 0) and one that is
    zero on half the vertices (as on a component the source does not reach).  The divergence
    agrees to ≤ 1e-12 of each column's largest value, the unit directions Y to ≤ 1e-12 —
    measured 2.1e-16 – 3.2e-16 and 0 (the same bits: the same sums in the same order) here.
    Speed (one thread, the heat of 64 sources, CPU time, best of 7): 0.20 / 1.85 / 3.3 / 7.6 /
    19 ms on ico3 / eight / ico5 / mountain / ico6 against 0.71 / 8.1 / 17.7 / 29.7 / 94 ms for
    the reference (3.5–5.4×; max relative difference of the divergence 2.5e-16 – 5.5e-16)."""
    S = heat.VectorHeatSolver(make(case), intrinsic=False)
    m = S.mesh
    src = np.linspace(0, m.nV - 1, 7).astype(int)
    U = _heat_block(S, src)
    flat = U[:, 2].copy()
    flat[: m.nV // 2] = 0.0                                        # u = 0 on part of the mesh
    U = np.column_stack([U, 1e-160 * U[:, 0], 1e160 * U[:, 1], np.zeros(m.nV), flat])
    F, perp, g = _corner_data(S)
    div_ref, yr_ref, yi_ref = reference_step(F, perp, g, U)
    div, yr, yi = unit_gradient_divergence(S._heat_face_data(), U, m.nV, gradient=True)
    top = np.abs(div_ref).max(axis=0)
    assert np.all(np.abs(div - div_ref).max(axis=0) <= 1e-12 * np.where(top > 0, top, 1.0))
    assert np.abs(yr - yr_ref).max() <= 1e-12 and np.abs(yi - yi_ref).max() <= 1e-12
    np.testing.assert_array_equal(yr[:, -2], 0.0)                  # u = 0: no direction, no divergence
    np.testing.assert_array_equal(div[:, -2], 0.0)
    off = (flat[F] == 0).all(axis=1)                               # faces where the last column is 0
    assert off.any() and np.all(yr[off, -1] == 0) and np.all(yi[off, -1] == 0)
    assert np.all(np.isfinite(div))
    # unit directions wherever u is not constant on the face
    mod = np.hypot(yr, yi)
    assert np.allclose(mod[:, :-2], 1.0, atol=1e-14)
    # and column-major output: the same numbers
    np.testing.assert_array_equal(unit_gradient_divergence(S._heat_face_data(), U, m.nV, order="F"), div)


def test_a_column_of_the_step_does_not_depend_on_the_others():
    """Every column is computed from its own values and accumulated in the same face order
    whatever the block: any subset of columns gives the same bits (what makes chunked batched
    distances equal unchunked ones)."""
    S = heat.VectorHeatSolver(make("genus2"), intrinsic=False)
    m = S.mesh
    U = _heat_block(S, np.linspace(0, m.nV - 1, 13).astype(int))
    U[:, 5] *= 1e-170                                              # one column on the hypot path
    data = S._heat_face_data()
    whole = unit_gradient_divergence(data, U, m.nV)
    for cols in ([0], [5], [3, 5, 7], list(range(1, 13, 2)), list(range(12))):
        np.testing.assert_array_equal(unit_gradient_divergence(data, U[:, cols], m.nV), whole[:, cols])


def test_face_order_is_by_smallest_vertex_and_keeps_the_face_data():
    """face_step_data visits faces by their smallest vertex (stable) and carries every array
    along: the face indices it returns map each visited face back to the mesh's face."""
    m = make("torus")
    rng = np.random.default_rng(0)
    perp = rng.standard_normal((m.nF, 3)) + 1j * rng.standard_normal((m.nF, 3))
    g = rng.standard_normal((m.nF, 3)) + 1j * rng.standard_normal((m.nF, 3))
    F, pr, pi, gr, gi, fid = face_step_data(m.F, perp, g)
    assert np.all(np.diff(F.min(axis=1)) >= 0)
    np.testing.assert_array_equal(np.sort(fid), np.arange(m.nF))
    np.testing.assert_array_equal(F, m.F[fid])
    np.testing.assert_array_equal(pr + 1j * pi, perp[fid])
    np.testing.assert_array_equal(gr + 1j * gi, g[fid])


def test_heat_signs_equal_the_numpy_checks():
    """The one-pass checks of u: the columns with a value not ≥ the smallest normal number
    (underflow, zero, NaN), the vertices with a negative value in some column and those
    columns — on the reachable vertices only when a reach mask is given."""
    rng = np.random.default_rng(1)
    U = rng.random((300, 9)) + 0.5
    U[17, 2] = -1e-3
    U[40, 2] = -2.0
    U[40, 6] = -1.0
    U[99, 4] = 1e-310
    U[5, 7] = np.nan
    U[200, 8] = 0.0
    tiny = np.finfo(float).tiny
    for reach in (None, rng.random((300, 9)) < 0.7):
        R = np.ones_like(U, bool) if reach is None else reach
        vanish, rows, neg = heat_signs(U, reach)
        np.testing.assert_array_equal(vanish, (~(np.abs(U) >= tiny) & R).any(axis=0))
        np.testing.assert_array_equal(neg, ((U < 0) & R).any(axis=0))
        assert rows == int(((U < 0) & R).any(axis=1).sum())


def test_negative_heat_warns_with_the_count_of_vertices_and_fields():
    """Negative cotan weights (a strongly jittered sphere, a short heat time) make the heat
    kernel negative: the batched distances and the one-source distance warn with the number
    of vertices (and, batched, of fields) where it is, counted as NumPy counts them."""
    m = torsion.Mesh(*meshgen.jittered_icosphere(3, jitter=0.3, seed=4))
    S = heat.VectorHeatSolver(m, t_coef=0.05, intrinsic=False)
    src = [0, 100, 200, 300]
    U = _heat_block(S, np.array(src))
    rows, fields = int((U < 0).any(axis=1).sum()), int((U < 0).any(axis=0).sum())
    assert rows > 0
    with pytest.warns(torsion.TorsionWarning, match=f"negative at {rows} of {m.nV} vertices "
                                                    rf"\(in {fields} of 4 fields\)"):
        D = S.geodesic_distances(src)
    u1 = _heat_block(S, np.array([src[0]]))[:, 0]
    with pytest.warns(torsion.TorsionWarning, match=f"negative at {int((u1 < 0).sum())} of {m.nV} vertices \\("):
        d = S.geodesic_distance(src[0])
    assert np.abs(D[0] - d).max() <= 1e-12 * np.abs(d).max()


def test_padding_rows_pad_only_the_sizes_that_alias():
    """A row of a 64-column block at the padded size spreads over ≥ 16 sets of a 64-set L1 and
    a 1024-set L2 cache, real and complex; sizes that already do are not padded (≈ 95 %); the
    multiples of 512 (every column in one L1 set) are, mountain's 25,600 among them."""
    from torsion.solvers.cholmod import _cache_sets, _spread
    assert _cache_sets(25600, 8, 64) == 1 and _cache_sets(25600, 16, 64) == 1 and padding_rows(25600) > 0
    pads = [padding_rows(n) for n in range(500, 20000)]
    assert np.mean(np.array(pads) == 0) > 0.9
    for n, p in zip(range(500, 20000), pads):
        assert 0 <= p < 16 and _spread(n + p) >= 16
        assert p == 0 or _spread(n) < 16
    for n in range(512, 100000, 512):
        assert padding_rows(n) > 0


def _grid_matrix(n_side: int) -> sp.csc_matrix:
    """The 5-point Laplacian of an n_side × n_side grid + 0.01 I (positive definite)."""
    T = sp.diags([-np.ones(n_side - 1), 2 * np.ones(n_side), -np.ones(n_side - 1)], [-1, 0, 1])
    I = sp.identity(n_side)
    return (sp.kron(T, I) + sp.kron(I, T) + 0.01 * sp.identity(n_side ** 2)).tocsc()


@pytest.mark.parametrize("n_side", [32, 33])
def test_padded_factors_solve_the_matrix_itself(n_side):
    """n = 1024 rows (a multiple of 512: an aliasing size, padded) and 1089 (not padded):
    real and complex (D^H A D, D a diagonal of phases) multi-column solves equal SciPy's sparse
    LU to 1e-12; the permutation is one of the n rows; an indefinite matrix still falls back to
    LDLᴴ (padded too) and solves; a non-definite one, refused, names a row < n.  Measured on
    mountain (25,600 vertices, 160²): 64-column solves of the scalar heat operator took 1.23 ms
    per column unpadded and 0.58 ms padded (8-column blocks 1.0 and 0.97 ms); bumpy-cube
    (19,970 rows, not a bad size) 0.44 ms either way."""
    A = _grid_matrix(n_side)
    n = A.shape[0]
    assert (padding_rows(n) > 0) == (n == 1024)
    an = solvers.analyze(A, "grid")
    if not an.native:
        pytest.skip("the CHOLMOD binding is not in use")
    assert np.array_equal(np.sort(an.permutation), np.arange(n)) and an.nnz_factor >= sp.tril(A).nnz
    rng = np.random.default_rng(2)
    B = rng.standard_normal((n, 24))
    X = an.factor(A, check=True).solve(B)
    ref = sp.linalg.splu(A).solve(B)
    assert X.shape == B.shape and np.abs(X - ref).max() <= 1e-12 * np.abs(ref).max()
    D = sp.diags(np.exp(1j * rng.uniform(0, 2 * np.pi, n)))
    Ac = (D.conj() @ A @ D).tocsc()
    Bc = B[:, :12] + 1j * B[:, 12:]
    Xc = solvers.analyze(Ac, "grid, complex").factor(Ac, check=True).solve(Bc, tile=True)
    refc = sp.linalg.splu(Ac).solve(Bc)
    assert np.abs(Xc - refc).max() <= 1e-12 * np.abs(refc).max()
    Aind = (A - 1.2345 * sp.identity(n)).tocsc()
    Fi = an.factor(Aind)
    assert Fi.kind.startswith("LDL")
    xi = Fi.solve(B[:, 0])
    assert np.abs(Aind @ xi - B[:, 0]).max() <= 1e-8 * np.abs(B[:, 0]).max() * 10
    with pytest.raises(solvers.NotPositiveDefinite) as exc:
        an.factor((-A).tocsc(), indefinite="raise")
    assert exc.value.row is None or 0 <= exc.value.row < n
