"""Assembly of the vector heat method's operators and right-hand sides on the vertex graph.

All operators of :mod:`torsion.heat` live on one sparsity pattern — the vertex graph (one entry
per vertex and per edge) — and are assembled straight into it (:class:`VertexGraph`): the vector
heat operator M + tL∇ (complex Hermitian), the scalar heat operator M + tL and the cotan
Laplacian L of the Poisson step (real).  One :class:`~torsion.solvers.Analysis` of that pattern,
cached on the mesh, serves all their factorisations (and any other solver built on the same
mesh's vertex graph).

Conventions (:mod:`torsion.laplacian`): edge e = (i, j) of ``mesh.E``; transport from i's
tangent coordinates into j's is e^{iρ_e}; the connection Laplacian has L∇[j, i] = −w_e e^{iρ_e},
L∇[i, j] = −w_e e^{−iρ_e}, L∇[i, i] = Σ_e w_e, w_e the cotan weights (positive semidefinite).
M is the lumped (barycentric) vertex area.  Heat operators are stored divided by mean(M), so
their entries are O(1) whatever the mesh's scale (a mesh scaled by 10^±100 gives the same
matrices).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .. import dec
from .._checks import check_index
from .. import laplacian as lap
from ..errors import InputError
from ..mesh import Mesh, as_mesh
from ..solvers import Analysis

__all__ = ["VertexGraph", "vertex_graph", "outward_ball_rhs", "vector_divergence"]


class VertexGraph:
    """The vertex graph's sparsity pattern with the position of every entry.

    Lower triangle (CSC, sorted; what the factorisations read): ``lower_indptr``,
    ``lower_indices``, ``lower_diag`` (position of (v, v)), ``lower_edge`` (position of the
    lower entry of edge e: (j, i) when i < j, (i, j) otherwise — ``lower_swap[e]``).  Full matrix
    (CSR, sorted; products — built on first use): ``full_indptr``, ``full_indices``,
    ``full_diag``, ``full_ji``, ``full_ij``.  An operator is given by its diagonal ``d`` (nV,)
    and, per edge, the entry ``a`` = A[j, i] (A[i, j] = conj(a): Hermitian).

    The mesh's edges are sorted by (min, max) (:mod:`torsion.mesh`), which is the column-major
    order of the lower triangle: column c holds (c, c) and then the edges whose smaller vertex
    is c, so edge e sits at position e + c + 1 — no sort is needed.
    """

    def __init__(self, mesh: Mesh):
        n = mesh.nV
        i, j = mesh.E[:, 0].astype(np.int64), mesh.E[:, 1].astype(np.int64)
        self.n, self.nE = n, len(i)
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        key = lo * n + hi
        if len(key) > 1 and not np.all(key[1:] > key[:-1]):        # not the Mesh order: sort once
            order = np.argsort(key, kind="stable")
            ks = key[order]
            first = np.concatenate([[True], ks[1:] != ks[:-1]])
            slot = np.empty_like(order)
            slot[order] = np.cumsum(first) - 1                      # parallel edges share a slot
            lo_s = lo[order][first]
        else:
            slot, lo_s = None, lo
        #: False when two edges join the same two vertices (a Δ-complex, e.g. an intrinsic
        #: triangulation): their entries are then summed into one slot of the pattern
        self.simple = slot is None or len(lo_s) == self.nE
        counts = np.bincount(lo_s, minlength=n) + 1
        self.lower_indptr = np.zeros(n + 1, np.int64)
        np.cumsum(counts, out=self.lower_indptr[1:])
        self.lower_diag = self.lower_indptr[:-1].copy()
        pos_slot = np.arange(len(lo_s), dtype=np.int64) + lo_s + 1
        self.lower_edge = pos_slot if slot is None else pos_slot[slot]
        self.lower_indices = np.empty(n + len(lo_s), np.int64)
        self.lower_indices[self.lower_diag] = np.arange(n)
        self.lower_indices[self.lower_edge] = hi
        self.lower_swap = i > j
        self.i, self.j = i, j
        self._full = None
        self._analysis = None

    def put(self, vals: np.ndarray, pos: np.ndarray, x) -> None:
        """``vals[pos] = x``, summing the entries of parallel edges (``pos`` repeats) when the
        graph is not :attr:`simple`; ``vals`` must then hold zeros (or the diagonal) there."""
        if self.simple:
            vals[pos] = x
        else:
            np.add.at(vals, pos, x)

    def _full_pattern(self):
        if self._full is None:
            n, i, j = self.n, self.i, self.j
            v = np.arange(n, dtype=np.int64)
            rows = np.concatenate([v, j, i])
            cols = np.concatenate([v, i, j])
            key = rows * n + cols
            order = np.argsort(key, kind="stable")
            ks = key[order]
            first = np.concatenate([[True], ks[1:] != ks[:-1]])
            pos = np.empty_like(order)
            pos[order] = np.cumsum(first) - 1                       # parallel edges share a slot
            indptr = np.zeros(n + 1, np.int64)
            np.cumsum(np.bincount(rows[order][first], minlength=n), out=indptr[1:])
            self._full = (indptr, cols[order][first], pos[:n], pos[n:n + self.nE], pos[n + self.nE:])
        return self._full

    full_indptr = property(lambda self: self._full_pattern()[0])
    full_indices = property(lambda self: self._full_pattern()[1])
    full_diag = property(lambda self: self._full_pattern()[2])
    full_ji = property(lambda self: self._full_pattern()[3])
    full_ij = property(lambda self: self._full_pattern()[4])

    def lower_values(self, d, a) -> np.ndarray:
        """Lower-triangle values (pattern order) of the operator (d, a)."""
        a = np.asarray(a)
        vals = (np.empty if self.simple else np.zeros)(self.lower_indices.size, np.result_type(d, a))
        vals[self.lower_diag] = d
        self.put(vals, self.lower_edge, np.where(self.lower_swap, np.conj(a), a) if np.iscomplexobj(a) else a)
        return vals

    def full(self, d, a) -> sp.csr_matrix:
        """The full operator (d, a) as a CSR matrix with sorted indices."""
        a = np.asarray(a)
        indptr, indices, fd, fji, fij = self._full_pattern()
        vals = (np.empty if self.simple else np.zeros)(indices.size, np.result_type(d, a))
        vals[fd] = d
        self.put(vals, fji, a)
        self.put(vals, fij, np.conj(a))
        A = sp.csr_matrix((vals, indices, indptr), shape=(self.n, self.n))
        A.has_sorted_indices = True
        return A

    def degree_sum(self, w) -> np.ndarray:
        """Σ_{e ∋ v} w_e per vertex (the diagonal of a Laplacian with edge weights w)."""
        return np.bincount(self.i, weights=w, minlength=self.n) + np.bincount(self.j, weights=w, minlength=self.n)

    def analysis(self) -> Analysis:
        """The symbolic analysis of this pattern (computed once, shared by every operator on it)."""
        if self._analysis is None:
            lower = sp.csc_matrix((np.ones(self.lower_indices.size), self.lower_indices, self.lower_indptr),
                                  shape=(self.n, self.n), copy=False)
            self._analysis = Analysis.from_lower(lower, "vertex-graph operator (rows are vertices)")
        return self._analysis


def vertex_graph(mesh: Mesh) -> VertexGraph:
    """The mesh's :class:`VertexGraph` (cached on the mesh)."""
    cache = dec.mesh_cache(mesh)
    if "vertex_graph" not in cache:
        cache["vertex_graph"] = VertexGraph(mesh)
    return cache["vertex_graph"]


def _check_vertex(mesh: Mesh, source) -> int:
    return check_index(source, mesh.nV, "source vertex")


def outward_ball_rhs(mesh, source: int) -> np.ndarray:
    """(nV,) complex right-hand side of the radial field: the outward unit vectors integrated
    against the hat functions over the source's one-ring (Sharp et al. 2019, Appendix A;
    geometry-central's ``addVertexOutwardBall``), in vertex tangent coordinates.

    For each face (a = source, b, c) with corner angle θ at a, and h_v the height of the face
    at vertex v: b gets (−θ sin θ + i(θ cos θ − sin θ)) / (2 h_b) · ê(b→a), c gets the
    mirror image (−θ sin θ − i(θ cos θ − sin θ)) / (2 h_c) · ê(c→a), and a gets
    (−(θ cos α + cos(α − θ) sin θ) / (2 h_a) − i (cos α − cos(α − 2θ) + 2θ sin α) / (4 h_a)) · ê(a→b)
    with α = π/2 − γ, γ the corner angle at b; ê(v→w) = e^{i θ_vw} is the unit direction of
    the edge v→w in v's tangent coordinates.
    """
    mesh = as_mesh(mesh)
    s = _check_vertex(mesh, source)
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    return _ball_rhs(mesh, [s], lap.vertex_corner_angles(mesh), th_ij, th_ji)[:, 0]


def _ball_rhs(mesh, sources, ang, th_ij, th_ji, out: np.ndarray | None = None, support: bool = False):
    """(nV, k) complex: :func:`outward_ball_rhs` of the checked vertices ``sources`` (k,), one
    column each (repeats allowed), with the vertex angles given (the solver keeps them).  One
    pass over the faces finds every source's corners; each column sums its source's one-ring
    faces in face order, so a column does not depend on the other sources of the block.
    ``out``: a zero (nV, k) complex array (any layout: a block of the caller's right-hand
    sides) to add the columns into, returned.  ``support``: return (rhs, the rows it can be
    nonzero on — the sources' one-rings)."""
    F = mesh.F
    src = np.asarray(sources, dtype=np.int64).reshape(-1)
    col = np.full(mesh.nV, -1, np.int64)
    col[src] = np.arange(src.size)
    distinct = bool(np.all(col[src] == np.arange(src.size)))      # no repeats: one column per source, in order
    if distinct:
        uniq = src
    else:
        uniq, col_of_source = np.unique(src, return_inverse=True)
        col[:] = -1
        col[uniq] = np.arange(uniq.size)
    hit = np.flatnonzero(col[F.ravel()] >= 0)                # corners of the sources, face order
    fs, cs = np.divmod(hit, 3)
    k = col[F[fs, cs]]                                        # the column of each corner's source
    cb, cc = (cs + 1) % 3, (cs + 2) % 3
    b, c = F[fs, cb], F[fs, cc]
    A2 = 2.0 * mesh.face_areas[fs]
    hl = mesh.he_lengths                              # length of halfedge F[f,k] -> F[f,k+1]
    h_a = A2 / hl[fs, cb]                             # base b->c
    h_b = A2 / hl[fs, cc]                             # base c->a
    h_c = A2 / hl[fs, cs]                             # base a->b
    th = mesh.corner_angles[fs, cs]
    gam = mesh.corner_angles[fs, cb]
    e_ab = mesh.he_edge[3 * fs + cs]
    dir_ab_at_a = np.exp(1j * ang[fs, cs])
    dir_ba_at_b = np.exp(1j * np.where(mesh.E[e_ab, 0] == b, th_ij[e_ab], th_ji[e_ab]))
    dir_ca_at_c = np.exp(1j * ang[fs, cc])            # halfedge c -> a lies in this face
    sn, cn = np.sin(th), np.cos(th)
    val_b = (-th * sn + 1j * (th * cn - sn)) / (2.0 * h_b)
    val_c = (-th * sn - 1j * (th * cn - sn)) / (2.0 * h_c)
    al = 0.5 * np.pi - gam
    val_a = (-(th * np.cos(al) + np.cos(al - th) * sn) / (2.0 * h_a)
             - 1j * (np.cos(al) - np.cos(al - 2.0 * th) + 2.0 * th * np.sin(al)) / (4.0 * h_a))
    rhs = out if distinct and out is not None else np.zeros((mesh.nV, uniq.size), complex)
    np.add.at(rhs, (b, k), val_b * dir_ba_at_b)
    np.add.at(rhs, (c, k), val_c * dir_ca_at_c)
    np.add.at(rhs, (F[fs, cs], k), val_a * dir_ab_at_a)
    if not distinct:
        if out is None:
            rhs = rhs[:, col_of_source]
        else:
            out[...] = rhs[:, col_of_source]
            rhs = out
    return (rhs, np.unique(F[fs])) if support else rhs


def _product(a: np.ndarray, b: np.ndarray, conj: bool = False) -> np.ndarray:
    """a · b (a · b̄ with ``conj``) of complex arrays (broadcast), in real arithmetic: every
    element is the same whatever the arrays' sizes and memory layout.  (NumPy's complex
    multiply does not promise that: on a large temporary it runs in place in another kernel,
    whose rounding differs in the last bit — which would make a chunk's rows depend on its
    size.)"""
    ar, ai, br, bi = a.real, a.imag, b.real, b.imag
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), complex)
    re, im = out.real, out.imag
    np.multiply(ar, br, out=re)
    if conj:
        re += ai * bi
        np.multiply(ai, br, out=im)
        im -= ar * bi
    else:
        re -= ai * bi
        np.multiply(ar, bi, out=im)
        im += ai * br
    return out


#: the squares re² + im² for which the modulus is the plain √(re² + im²) (closed interval; the
#: one rule of the package's three moduli: this one, ``upwind._modulus`` and ``face_step``'s);
#: outside it, where a square has lost digits to underflow or overflowed, ``hypot``, which rescales
SQUARE_LO, SQUARE_HI = 1e-290, 1e290


def _modulus(re: np.ndarray, im: np.ndarray, inverse: bool = False) -> np.ndarray:
    """√(re² + im²) of (n, k) arrays — with ``inverse`` its reciprocal, 0 where it is 0 — by the
    plain formula (5× cheaper than ``np.hypot``, which rescales every element), and ``np.hypot``
    for the columns whose squares leave the normal range (a far field below ~1e-145 or a lifted
    near field above ~1e145), chosen per column: a column does not depend on the others.  The
    per-column tests run only when the block's smallest or largest square calls for them (two
    reductions over the whole block in the common case)."""
    with np.errstate(over="ignore", under="ignore"):
        s = re * re
        t = im * im
        s += t
    bad = np.zeros(s.shape[1:], bool)
    lo = 1.0
    if s.size:
        lo, hi = s.min(), s.max()
        if hi > SQUARE_HI:
            bad = s.max(axis=0) > SQUARE_HI
        if lo < SQUARE_LO:
            for c in np.flatnonzero(s.min(axis=0) < SQUARE_LO):   # exact zeros are fine (a source's own row)
                sc = s[:, c]
                bad[c] |= bool(np.any((sc < SQUARE_LO) & ((re[:, c] != 0) | (im[:, c] != 0))))
    out = np.sqrt(s, out=s)
    if bad.any():
        cols = np.flatnonzero(bad)
        out[:, cols] = np.hypot(re[:, cols], im[:, cols])
    if inverse:
        if lo > 0:
            np.divide(1.0, out, out=out)                        # nothing is 0: no mask
        else:
            np.reciprocal(out, out=out, where=out > 0)          # 0 stays 0
    return out


def _unit_parts(X: np.ndarray, aX: np.ndarray):
    """(Re, Im) of X / |X| as two real arrays (NaN where |X| = 0: 0 · ∞), from X and its modulus aX."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / aX
        return X.real * inv, X.imag * inv


def vector_divergence(mesh, Z, transport=None) -> np.ndarray:
    """(nV,) −(integrated divergence) of a vertex vector field Z, the right-hand side of L φ = ·.

    Per edge e = (i, j) with cotan weight w, edge vectors ℓ e^{iθ_ij} (at i) and ℓ e^{iθ_ji} (at j):
    vertex i gets −w ⟨½(Z_i + e^{−iρ} Z_j), ℓ e^{iθ_ij}⟩ and j gets −w ⟨½(Z_j + e^{iρ} Z_i), ℓ e^{iθ_ji}⟩
    (geometry-central's log-map divergence), ρ the vertex transport (default Levi-Civita).
    """
    mesh = as_mesh(mesh)
    rho = lap.vertex_transport(mesh) if transport is None else transport
    return _divergence_apply(mesh, _divergence_coefficients(mesh, rho), Z)


def _divergence_coefficients(mesh, rho):
    """Source-independent parts of :func:`vector_divergence` (cached by the solver):
    (e^{iρ}, ½ w ℓ e^{iθ_ij}, ½ w ℓ e^{iθ_ji})."""
    th_ij, th_ji = lap.vertex_edge_angles(mesh)
    hw = 0.5 * dec.star1_diagonal(mesh, "cotan") * mesh.edge_lengths
    return np.exp(1j * rho), hw * np.exp(1j * th_ij), hw * np.exp(1j * th_ji)


def _divergence_apply(mesh, coef, Z):
    r, ci, cj = coef
    i, j = mesh.E.T
    fi = np.real(np.conj(ci) * (Z[i] + np.conj(r) * Z[j]))
    fj = np.real(np.conj(cj) * (Z[j] + r * Z[i]))
    return -(np.bincount(i, weights=fi, minlength=mesh.nV) + np.bincount(j, weights=fj, minlength=mesh.nV))


def _divergence_matrix(mesh, coef, pattern=None):
    """(K_off, K_diag) with −Re(K_off Z + K_diag Z) = :func:`_divergence_apply` (mesh, coef, Z):
    per edge e = (i, j), K_ij = c̄_i e^{−iρ}, K_ji = c̄_j e^{iρ}, K_ii += c̄_i, K_jj += c̄_j (one
    sparse product per query instead of edge gathers and two bincounts: 5× cheaper).
    ``pattern``: (indptr, indices, signed edge ids ±(e+1)) of the symmetric vertex graph
    (:meth:`VectorHeatSolver._tree_graph`), reused so that no sparse matrix is assembled."""
    r, ci, cj = coef
    i, j = mesh.E.T
    n = mesh.nV
    if pattern is None:
        e1 = np.arange(mesh.nE) + 1
        S = sp.csr_matrix((np.concatenate([e1, -e1]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                          shape=(n, n))
        pattern = (S.indptr, S.indices, S.data.astype(np.int64))
    indptr, indices, sgn = pattern
    e = np.abs(sgn) - 1
    vals = np.where(sgn > 0, np.conj(ci[e]) * np.conj(r[e]), np.conj(cj[e]) * r[e])
    K = sp.csr_matrix((vals, indices, indptr), shape=(n, n))
    diag = (np.bincount(i, weights=ci.real, minlength=n) + np.bincount(j, weights=cj.real, minlength=n)
            - 1j * (np.bincount(i, weights=ci.imag, minlength=n) + np.bincount(j, weights=cj.imag, minlength=n)))
    return K, diag



class SplitOperator:
    """A non-Hermitian operator on the vertex graph stored as two matrices on the *lower*
    pattern (no full pattern, no sort): ``K Z = Klow Z + Wᵀ Z`` with Klow the lower triangle
    (diagonal included) and W the transpose of the strict upper triangle.  ``K @ Z``."""

    def __init__(self, G: VertexGraph, diag, a_ji, a_ij):
        """``diag`` (nV,), and per edge e = (i, j) the entries K[j, i] = ``a_ji``, K[i, j] = ``a_ij``."""
        n = G.n
        low = np.zeros(G.lower_indices.size, np.result_type(diag, a_ji))
        low[G.lower_diag] = diag
        G.put(low, G.lower_edge, np.where(G.lower_swap, a_ij, a_ji))
        up = np.zeros_like(low)
        G.put(up, G.lower_edge, np.where(G.lower_swap, a_ji, a_ij))
        self.low = sp.csc_matrix((low, G.lower_indices, G.lower_indptr), shape=(n, n), copy=False)
        self.upT = sp.csc_matrix((up, G.lower_indices, G.lower_indptr), shape=(n, n), copy=False).T
        self.shape = (n, n)

    def __matmul__(self, Z):
        return self.low @ Z + self.upT @ Z

    def _real_parts(self):
        """(low.real, low.imag, upT.real, upT.imag) as real sparse matrices (cached)."""
        if not hasattr(self, "_parts"):
            self._parts = tuple(M.astype(np.float64, copy=True) for M in (self.low.real, self.low.imag,
                                                                          self.upT.real, self.upT.imag))
        return self._parts

    def real_product(self, Zr, Zi):
        """Re(K Z) for Z = Zr + i Zi given by its real and imaginary parts (real (n, k) arrays):
        four real sparse products, half the work of the complex product and its discarded
        imaginary part."""
        lr, li, ur, ui = self._real_parts()
        out = lr @ Zr
        out -= li @ Zi
        out += ur @ Zr
        out -= ui @ Zi
        return out

    def stacked(self):
        """−(Re K, −Im K) as one real CSR matrix (n × 2n, cached): −Re(K Z) = ``stacked() @``
        (Re Z; Im Z) for Z given by its parts stacked in one (2n, k) array — one sparse product
        instead of the four of :meth:`real_product` (the divergence of the batched log maps)."""
        if not hasattr(self, "_stacked"):
            K = (self.low + self.upT).tocsr()
            S = sp.hstack([-K.real, K.imag], format="csr")
            S.sort_indices()
            self._stacked = S
        return self._stacked

    def of_real(self, w):
        """(Re, Im) of K w for a real (n, k) array w: four real sparse products."""
        lr, li, ur, ui = self._real_parts()
        re = lr @ w
        re += ur @ w
        im = li @ w
        im += ui @ w
        return re, im


def divergence_split(mesh, graph: VertexGraph, eij, eji, er) -> SplitOperator:
    """:func:`divergence_operator` as a :class:`SplitOperator` (what the solver keeps: no full
    pattern), from the edge directions e^{iθ_ij}, e^{iθ_ji} and the transport e^{iρ};
    −Re(K Z) = :func:`vector_divergence` (mesh, Z, ρ)."""
    hw = 0.5 * dec.star1_diagonal(mesh, "cotan") * mesh.edge_lengths
    ci, cj = hw * eij, hw * eji
    n, i, j = mesh.nV, graph.i, graph.j
    diag = (np.bincount(i, weights=ci.real, minlength=n) + np.bincount(j, weights=cj.real, minlength=n)
            - 1j * (np.bincount(i, weights=ci.imag, minlength=n) + np.bincount(j, weights=cj.imag, minlength=n)))
    return SplitOperator(graph, diag, np.conj(cj) * er, np.conj(ci * er))


def divergence_operator(mesh, rho, graph: VertexGraph | None = None) -> sp.csr_matrix:
    """K (nV × nV, complex, on the vertex graph's full pattern) with −Re(K Z) = :func:`vector_divergence`
    (mesh, Z, rho): per edge e = (i, j), K_ij = c̄_i e^{−iρ}, K_ji = c̄_j e^{iρ}, K_ii += c̄_i,
    K_jj += c̄_j with (c_i, c_j) = ½ w ℓ (e^{iθ_ij}, e^{iθ_ji}) (one sparse product per query)."""
    G = vertex_graph(mesh) if graph is None else graph
    r, ci, cj = _divergence_coefficients(mesh, rho)
    n = mesh.nV
    i, j = G.i, G.j
    diag = (np.bincount(i, weights=ci.real, minlength=n) + np.bincount(j, weights=cj.real, minlength=n)
            - 1j * (np.bincount(i, weights=ci.imag, minlength=n) + np.bincount(j, weights=cj.imag, minlength=n)))
    vals = (np.empty if G.simple else np.zeros)(G.full_indices.size, complex)
    vals[G.full_diag] = diag
    G.put(vals, G.full_ij, np.conj(ci) * np.conj(r))
    G.put(vals, G.full_ji, np.conj(cj) * r)
    K = sp.csr_matrix((vals, G.full_indices, G.full_indptr), shape=(n, n))
    K.has_sorted_indices = True
    return K
