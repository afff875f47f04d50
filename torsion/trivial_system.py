"""The linear system behind trivial connections (paper Sec. 3.4; Crane et al. 2010; MATH.md §4).

:mod:`torsion.trivial` states the constraints and the minimal-torsion solution
x = ⋆1 d0 p + Γ λ; this module holds what depends only on (mesh, Hodge star, prescribed
boundary loops, solver method) and is therefore built and factored once per mesh:

* the Poisson matrix A = R ᵀ d0ᵀ ⋆1 d0 R on the free unknowns (interior vertices, one unknown
  per prescribed boundary loop; one unknown grounded on every fully constrained component),
  factored through :mod:`torsion.solvers` (:class:`DirectPoisson`) or, when the predicted factor
  does not fit the memory budget, multigrid-CG (:class:`IterativePoisson`);
* the extra constraints Γ with one multiplier each — the dual handle loops of the tree–cotree
  generators and the rings around the unprescribed boundary loops but the longest of each
  component (:func:`ring_loops`) — and their Schur complement C − Bᵀ A⁻¹ B;
* the default targets of those loops, the multiples of 2π/n of least added norm
  (T − h0)ᵀ S⁻¹ (T − h0): a closest-vector problem, LLL-reduced once per system and solved by
  Schnorr–Euchner enumeration (:func:`minimal_norm_targets`; torsion.trivial, Default generator
  holonomies).

Assembly (no sparse products): A's lower triangle is assembled from the edges — ⋆1_e on the
diagonal at both free ends, −⋆1_e at (var i, var j) — straight into the CSC arrays the solver
layer reads when the unknowns number the vertices in order (``mesh.E`` is sorted by
(min, max) vertex, so the entries arrive column by column: no prescribed boundary loop), through
COO otherwise; (d0 R) z and (d0 R)ᵀ x are a gather and two bincounts (:meth:`ConstraintSystem.d0r`,
:meth:`~ConstraintSystem.d0r_t`).  With a factorisation, the m columns A⁻¹B are solved together
with the first right-hand side (one pass through the factor), so the Schur complement and its
singularity check (``MeshError`` ``kind="singular_generators"``) come with the first solve.
"""

from __future__ import annotations

import weakref

import numpy as np
import scipy.sparse as sp

from . import dec
from .errors import MeshError
from .mesh import Mesh
from .solvers import AMGSolver, Analysis, fits_in_memory

__all__ = ["ConstraintSystem", "constraint_system", "ring_loops", "DirectPoisson", "IterativePoisson",
           "minimal_norm_targets", "closest_lattice_point", "reduced_basis"]



class DirectPoisson:
    """A factored once through :mod:`torsion.solvers` (Cholesky; LDLᵀ if round-off made it indefinite)."""

    name = "cholesky"

    def __init__(self, A, analysis, values=None):
        # check=False: the trivial solve measures its own residual — every constraint of the
        # returned α is checked against tol after iterative refinement in x (torsion.trivial,
        # Solvers), which refining p here cannot replace; non-finite solutions still raise
        self.F = analysis.factor(A, values=values, check=False,
                                 what="trivial-connection Poisson matrix d0ᵀ⋆1d0 (rows are free vertices)")
        self.last_iterations = 0

    def solve(self, b, tol=None, x0=None):
        return self.F.solve(b)


class IterativePoisson:
    """Multigrid-preconditioned CG (:class:`torsion.solvers.AMGSolver`), for a factor that does not fit."""

    name = "amg"

    def __init__(self, A):
        self.s = AMGSolver(A, "trivial-connection Poisson matrix d0ᵀ⋆1d0 (rows are free vertices)")
        self.last_iterations = 0

    def solve(self, b, tol=1e-10, x0=None):
        x = self.s.solve(b, tol=tol, x0=x0)
        self.last_iterations = self.s.last_iterations
        return x


def ring_loops(mesh: Mesh, prescribed) -> list:
    """Unprescribed boundary loops whose holonomy is rounded to a multiple of 2π/n: on each
    component all but the longest unprescribed loop (the last one is then implied)."""
    out = []
    pres = set(prescribed)
    by_comp: dict = {}
    for l, loop in enumerate(mesh.boundary_loops):
        if l not in pres:
            by_comp.setdefault(int(mesh.vertex_components[loop[0]]), []).append(l)
    for c, ls in sorted(by_comp.items()):
        keep = max(ls, key=lambda l: (len(mesh.boundary_loops[l]), -l))
        out += [l for l in ls if l != keep]
    return out


class ConstraintSystem:
    """Everything about the KKT system that depends only on (mesh, star, prescribed loops)."""

    @property
    def mesh(self) -> Mesh:
        """The mesh (held weakly: the system is cached on it, ARCHITECTURE.md "Ownership")."""
        return self._mesh_ref()

    def __init__(self, mesh: Mesh, star: str, loops: tuple, method: str):
        self._mesh_ref = weakref.ref(mesh)       # cached on the mesh: point down only (no cycle)
        self.star, self.loops = star, loops
        nV = mesh.nV
        S = dec.star1_diagonal(mesh, star).copy()
        S[mesh.is_boundary_edge] = 0.0                  # no dual edge, x = 0 there
        self.S = S
        # unknowns: interior vertices, one per prescribed loop; free boundary vertices: p = 0
        var = np.full(nV, -1, np.int64)
        inner = ~mesh.is_boundary_vertex
        var[inner] = np.arange(int(inner.sum()))
        nvar = int(inner.sum())
        for l in loops:
            var[mesh.boundary_loops[l]] = nvar
            nvar += 1
        # fully constrained components (closed, or every loop prescribed): ground one unknown
        ncomp = mesh.n_components
        prescribed_per_comp = np.zeros(ncomp, np.int64)
        for l in loops:
            prescribed_per_comp[mesh.vertex_components[mesh.boundary_loops[l][0]]] += 1
        self.full = prescribed_per_comp == mesh.component_boundary_loops
        var_comp = np.full(nvar, -1, np.int64)
        has = var >= 0
        var_comp[var[has]] = mesh.vertex_components[has]
        drop = np.zeros(nvar, bool)
        first = np.full(ncomp, nvar, np.int64)
        np.minimum.at(first, var_comp, np.arange(nvar))
        for c in np.flatnonzero(self.full & (first < nvar)):
            drop[first[c]] = True
        self.grounded_vertex = np.full(ncomp, -1, np.int64)
        for c in np.flatnonzero(self.full & (first < nvar)):
            self.grounded_vertex[c] = int(np.flatnonzero(var == first[c])[0])
        newid = np.cumsum(~drop) - 1
        at = np.where(has, var, nvar)                   # nvar: a sentinel slot (also when nvar = 0)
        var = np.where(np.append(drop, True)[at], -1, np.append(newid, -1)[at])
        self.var = var
        self.nz = int((~drop).sum())
        rows = np.flatnonzero(var >= 0)
        self.R = sp.csr_matrix((np.ones(len(rows)), (rows, var[rows])), shape=(nV, self.nz))
        # d0 R (E × nz) and A = (d0 R)ᵀ ⋆1 (d0 R) assembled from the edges directly: edge e = (i, j)
        # is the row −1 at var(i), +1 at var(j) (free unknowns only) and adds ⋆1_e to A at
        # (var i, var i), (var j, var j) and −⋆1_e at (var i, var j), (var j, var i)
        vi, vj = var[mesh.E[:, 0]], var[mesh.E[:, 1]]
        self._vi, self._vj = vi, vj
        self._D0R = None
        lower = self._poisson_lower(vi, vj, S)
        self._lower = lower
        self._A = None
        an = None
        what = "trivial-connection Poisson matrix d0ᵀ⋆1d0 (rows are free vertices)"
        if self.nz and method in ("auto", "cholesky"):
            an = Analysis.from_lower(lower, what)               # symmetric by construction
            if method == "auto":
                method = "cholesky" if fits_in_memory(an.predicted_bytes(np.float64)) else "amg"
        elif method == "auto":
            method = "cholesky"
        self.method = method
        self.n_factorizations = 0
        if self.nz == 0:
            self.solver = None
        elif method == "amg":
            self.solver = IterativePoisson(self.A)
        else:
            self.solver = DirectPoisson(None, an, values=lower.data)
        self.n_factorizations += 1
        # extra constraints with one multiplier each: the dual handle loops (crossing indicators)
        # and the rings around the unprescribed boundary loops but the longest of each component
        cols = []
        self.handle = np.zeros(0, np.int64)
        if mesh.genus > 0:
            from .cycles import generators

            gens = generators(mesh)
            self.handle = gens.handle
            for g in self.handle:
                e, sg = gens.dual_loop_crossings[g]
                cols.append((e, sg))
            # the same (edges, signs) the constraint residuals read (torsion.trivial.constraint_residuals)
            dec.mesh_cache(mesh).setdefault("handle_loop_edges", list(cols))
        self.ring_loops = ring_loops(mesh, loops)
        interior_e = ~mesh.is_boundary_edge
        for l in self.ring_loops:
            ind = np.zeros(nV)
            ind[mesh.boundary_loops[l]] = 1.0
            g = ind[mesh.E[:, 1]] - ind[mesh.E[:, 0]]   # d0 1_ℓ: ±1 on edges leaving the loop's vertices
            e = np.flatnonzero((g != 0) & interior_e)
            cols.append((e, g[e]))
        self.n_extra = len(cols)
        self.gamma = None
        if cols:
            ge = np.concatenate([c[0] for c in cols])
            gs = np.concatenate([c[1] for c in cols])
            gc = np.concatenate([np.full(len(c[0]), j) for j, c in enumerate(cols)])
            m = len(cols)
            self.gamma = sp.csr_matrix((gs, (ge, gc)), shape=(mesh.nE, m))
            # B = (d0R)ᵀ ⋆1 Γ (nz × m) and C = Γᵀ ⋆1 Γ (m × m) from the triplets (e, ±1, column)
            # of Γ (⋆1Γ holds ⋆1_e · ±1): no sparse products
            self.B = self._d0r_t_triplets(ge, gc, S[ge] * gs, m)
            Gc = sp.csc_matrix((gs, (ge, gc)), shape=(mesh.nE, m))
            SGc = sp.csc_matrix((Gc.data * S[Gc.indices], Gc.indices, Gc.indptr), shape=Gc.shape)
            self.C = (Gc.T @ SGc).toarray()
        self._W = None
        self._schur = None
        self._lattice = None
        self._last = None
        self._last_c = None
        self._last_tol = None
        if cols and not isinstance(self.solver, DirectPoisson):
            self._set_w(self._solve(self.B, tol=1e-11) if self.nz else np.zeros_like(self.B))
        # with a factorisation, W = A⁻¹B is solved together with the first right-hand side (one
        # pass through the factor for 1 + m columns instead of two passes): see solve()

    # ---------------------------------------------------------------- d0 R and its transpose
    def d0r(self, z: np.ndarray) -> np.ndarray:
        """(d0 R) z per edge: z at var(j) minus z at var(i), 0 for an end that is not free."""
        ze = np.append(z, 0.0)                          # var −1 (not free) reads the appended 0
        return ze[self._vj] - ze[self._vi]

    def d0r_t(self, x: np.ndarray) -> np.ndarray:
        """(d0 R)ᵀ x per free unknown: Σ x over the edges with head there − Σ over tails."""
        vi, vj = self._vi, self._vj
        return (np.bincount(vj + 1, weights=x, minlength=self.nz + 1)[1:]
                - np.bincount(vi + 1, weights=x, minlength=self.nz + 1)[1:])

    def _d0r_t_triplets(self, rows, cols, vals, m: int) -> np.ndarray:
        """(d0 R)ᵀ M, dense nz × m, for the E × m matrix M given as triplets (edge, column, value)."""
        k = self.nz + 1                                 # slot 0 collects the ends that are not free
        out = (np.bincount((self._vj[rows] + 1) * m + cols, weights=vals, minlength=k * m)
               - np.bincount((self._vi[rows] + 1) * m + cols, weights=vals, minlength=k * m))
        return out.reshape(k, m)[1:]

    @property
    def D0R(self) -> sp.csr_matrix:
        """d0 R (E × nz) as a sparse matrix (built on first use; the solves use :meth:`d0r`)."""
        if self._D0R is None:
            self._D0R = self._d0r_matrix(self._vi, self._vj)
        return self._D0R

    # ---------------------------------------------------------------- assembly
    def _d0r_matrix(self, vi, vj) -> sp.csr_matrix:
        """d0 R: row e = (i, j) holds −1 at var(i) and +1 at var(j) where those are free."""
        nE = len(vi)
        cols = np.stack([vi, vj], axis=1).ravel()
        vals = np.tile([-1.0, 1.0], nE)
        keep = cols >= 0
        counts = keep.reshape(-1, 2).sum(axis=1)
        indptr = np.zeros(nE + 1, np.int64)
        np.cumsum(counts, out=indptr[1:])
        M = sp.csr_matrix((vals[keep], cols[keep], indptr), shape=(nE, self.nz))
        M.sum_duplicates()                              # both ends on one prescribed loop: one 0 entry
        return M

    def _poisson_lower(self, vi, vj, S) -> sp.csc_matrix:
        """The lower triangle (CSC, sorted, every diagonal entry stored) of A = (d0R)ᵀ ⋆1 (d0R)."""
        nz = self.nz
        act = (S != 0) & (vi != vj)
        a, b, w = vi[act], vj[act], S[act]
        both = (a >= 0) & (b >= 0)
        ra, rb = np.maximum(a[both], b[both]), np.minimum(a[both], b[both])
        diag = (np.bincount(a + 1, weights=w, minlength=nz + 1) + np.bincount(b + 1, weights=w, minlength=nz + 1))[1:]
        wo = -w[both]
        key = rb * np.int64(nz) + ra
        if key.size == 0 or np.all(key[1:] > key[:-1]):
            # mesh.E is sorted by (min, max) vertex and the unknowns number the vertices in order
            # (no prescribed loop): the entries come column by column, rows ascending; put each
            # column's diagonal first and the arrays are the CSC matrix (no sort, no duplicates)
            counts = np.bincount(rb, minlength=nz) + 1
            indptr = np.zeros(nz + 1, np.int64)
            np.cumsum(counts, out=indptr[1:])
            indices = np.empty(indptr[-1], np.int64)
            data = np.empty(indptr[-1])
            dpos = indptr[:-1]
            opos = np.arange(len(rb)) + rb + 1            # k-th entry: k earlier entries, rb + 1 diagonals
            indices[dpos], data[dpos] = np.arange(nz), diag
            indices[opos], data[opos] = ra, wo
            lower = sp.csc_matrix((data, indices, indptr), shape=(nz, nz))
            lower.has_sorted_indices = True
            return lower
        rows = np.concatenate([ra, np.arange(nz)])
        cols = np.concatenate([rb, np.arange(nz)])
        vals = np.concatenate([wo, diag])
        lower = sp.csc_matrix((vals, (rows, cols)), shape=(nz, nz))
        lower.sum_duplicates()
        lower.sort_indices()
        return lower

    @property
    def A(self) -> sp.csr_matrix:
        """The Poisson matrix (full, symmetric), assembled from its lower triangle on first use."""
        if self._A is None:
            Lo = self._lower
            self._A = (Lo + Lo.T - sp.diags(Lo.diagonal())).tocsr()
            self._A.sort_indices()
        return self._A

    # ---------------------------------------------------------------- the generator-loop block
    def _set_w(self, W):
        # W and the Schur complement are kept only once the check has passed: a system that
        # raised stays unset and raises again on its next use (it is cached across n)
        schur = self.C - self.B.T @ W
        schur = 0.5 * (schur + schur.T)
        ev = np.abs(np.linalg.eigvalsh(schur))          # indefinite only with negative weights
        if ev.min() <= 1e-12 * max(ev.max(), 1e-300):
            raise MeshError(f"the generator-loop system is singular on the {self.star} star (smallest "
                            f"eigenvalue {ev.min():.3g}); try star='barycentric'", kind="singular_generators")
        self._W, self._schur = W, schur

    @property
    def W(self) -> np.ndarray:
        """A⁻¹ B (nz × m), the generator-loop columns through the Poisson solve."""
        if self._W is None and self.n_extra:
            self._set_w(self._solve(self.B, tol=1e-11) if self.nz else np.zeros_like(self.B))
        return self._W

    @property
    def schur(self) -> np.ndarray:
        """The m × m Schur complement C − Bᵀ A⁻¹ B (symmetrised); MeshError when it is singular."""
        if self._schur is None and self.n_extra:
            self.W
        return self._schur

    def default_targets(self, h0: np.ndarray, q: float, prescribed=None):
        """:func:`minimal_norm_targets` with this system's Schur complement (its factor and the
        reduced lattice basis are kept for the next solve)."""
        if self._lattice is None or self._lattice[0] is not self.schur:
            self._lattice = (self.schur, {})
        return minimal_norm_targets(h0, self.schur, q, prescribed, cache=self._lattice[1])

    def _solve(self, b, tol=1e-10, x0=None):
        return self.solver.solve(b, tol=tol, x0=x0)

    def solve(self, c, tol=1e-10, warm_start=True):
        """A z = c.  The same right-hand side as last time (only the torsion potential, the
        harmonic part or the generator targets changed) costs nothing; multigrid-CG starts from
        the previous solution."""
        if self.nz == 0:
            return np.zeros(0)
        if self._last_c is not None and self._last_tol <= tol and np.array_equal(c, self._last_c):
            if self.solver is not None:
                self.solver.last_iterations = 0
            return self._last
        x0 = self._last if (warm_start and isinstance(self.solver, IterativePoisson) and self._last is not None) else None
        if self.n_extra and self._W is None and isinstance(self.solver, DirectPoisson):
            rhs = np.empty((len(c), 1 + self.n_extra), order="F")    # c and the m columns of B at once,
            rhs[:, 0], rhs[:, 1:] = c, self.B                        # in the solver's column-major layout
            Z = self._solve(rhs)
            z = np.ascontiguousarray(Z[:, 0])
            self._set_w(np.ascontiguousarray(Z[:, 1:]))
        else:
            z = self._solve(c, tol=tol, x0=x0)
        self._last, self._last_c, self._last_tol = z, np.array(c, copy=True), tol
        return z


def constraint_system(mesh: Mesh, star: str, loops: tuple, method: str) -> ConstraintSystem:
    """The :class:`ConstraintSystem` of (mesh, star, prescribed boundary loops, method), cached on
    the mesh: built and factored once, reused by every solve."""
    cache = dec.mesh_cache(mesh)
    key = ("trivial_system", star, loops, method)
    if key not in cache:
        cache[key] = ConstraintSystem(mesh, star, loops, method)
    return cache[key]


# -------------------------------------------------------------------- default loop holonomies
#: the largest number of extra loops (2g + rounded boundary loops) searched exactly; beyond it the
#: default holonomies are rounded one loop at a time (basis-dependent, see minimal_norm_targets)
MAX_EXACT_LOOPS = 64
#: nodes of the enumeration before it stops with the best point found so far
MAX_NODES = 50_000


def _lll(B: np.ndarray, delta: float = 0.99):
    """LLL reduction of the columns of B (rows × m, full column rank): (B U, U), U unimodular.
    Floating-point Gram–Schmidt from a QR, updated by the size reductions, recomputed on swaps."""
    B = np.array(B, dtype=float)
    m = B.shape[1]
    U = np.eye(m, dtype=np.int64)
    R = np.linalg.qr(B, mode="r")
    k, swaps = 1, 0
    while k < m and swaps < 100 * m * m:
        for j in range(k - 1, -1, -1):
            mu = np.round(R[j, k] / R[j, j])
            if mu:
                B[:, k] -= mu * B[:, j]
                R[:, k] -= mu * R[:, j]
                U[:, k] -= np.int64(mu) * U[:, j]
        mu1 = R[k - 1, k] / R[k - 1, k - 1]
        if R[k, k] ** 2 >= (delta - mu1 * mu1) * R[k - 1, k - 1] ** 2:
            k += 1
        else:
            B[:, [k - 1, k]] = B[:, [k, k - 1]]
            U[:, [k - 1, k]] = U[:, [k, k - 1]]
            R = np.linalg.qr(B, mode="r")
            k, swaps = max(k - 1, 1), swaps + 1
    return B, U


def reduced_basis(B: np.ndarray):
    """(U, Q, R) with B U = Q R, U unimodular and B U LLL-reduced: what
    :func:`closest_lattice_point` needs of the basis B (kept for the next target y)."""
    Bred, U = _lll(B)
    Q, R = np.linalg.qr(Bred)
    return U, Q, R


def closest_lattice_point(B: np.ndarray, y: np.ndarray, max_nodes: int = MAX_NODES, reduced=None):
    """The integer vector k minimising ‖B k − y‖ (B: rows × m, full column rank), by LLL
    reduction and Schnorr–Euchner enumeration, and whether the search was exact (``False`` when
    it stopped after ``max_nodes`` nodes with the best point found, at worst Babai's).
    ``reduced``: :func:`reduced_basis` of B, if already computed."""
    m = B.shape[1]
    if m == 0:
        return np.zeros(0, np.int64), True
    U, Q, R = reduced_basis(B) if reduced is None else reduced
    z = Q.T @ y
    diag = np.diag(R)
    best = np.zeros(m)
    best_d = np.inf
    k = np.zeros(m)
    nodes = 0

    def search(i: int, dist: float) -> bool:             # False: the node budget ran out
        nonlocal best, best_d, nodes
        c = (z[i] - R[i, i + 1:] @ k[i + 1:]) / diag[i]
        x = np.round(c)
        step = 1.0 if c >= x else -1.0                    # zigzag: x, x ± 1, x ∓ 1, x ± 2, ...
        off = 0
        while True:
            nodes += 1
            if nodes > max_nodes:
                return False
            k[i] = x
            d = dist + (diag[i] * (x - c)) ** 2
            if d >= best_d:
                return True                               # |x − c| only grows from here
            if i == 0:
                best, best_d = k.copy(), d
            elif not search(i - 1, d):
                return False
            off += 1
            x = x + step * off
            step = -step

    exact = search(m - 1, 0.0)
    return U @ best.astype(np.int64), exact


def minimal_norm_targets(h0: np.ndarray, schur: np.ndarray, q: float, prescribed=None, cache=None):
    """Default holonomies T of the extra loops (handle generators and rounded boundary loops):
    the multiples of q = 2π/n that minimise the norm added by the harmonic correction,

        min over T ∈ qℤᵐ of (T − h0)ᵀ S⁻¹ (T − h0),   S = C − Bᵀ A⁻¹ B (the Schur complement),

    which is ⟨x, x⟩ of the solution minus that of the free solution (μ = 0, loop holonomies
    h0).  The value, and so the connection, does not depend on which loops represent the
    homology classes (a change of loops maps qℤᵐ to itself and the norm with it), unlike rounding
    each h0_γ on its own.  ``prescribed`` (array, NaN where free) holds the entries of T that are
    given (prescribed generator holonomies); the others minimise the same norm.

    Returns (T, how): ``how`` is ``"minimal"``; ``"budget"`` if the search stopped after
    :data:`MAX_NODES` nodes (the best point found); ``"rounded"`` (each loop's h0 rounded on its
    own, as before) when S is not positive definite — negative cotan weights make the norm
    indefinite — or there are more than :data:`MAX_EXACT_LOOPS` loops.  ``cache`` (a dict kept
    with ``schur``) keeps the factor of S and the reduced basis per set of free entries and q."""
    h0 = np.asarray(h0, dtype=float)
    m = len(h0)
    T = np.full(m, np.nan) if prescribed is None else np.array(prescribed, dtype=float)
    free = np.isnan(T)
    rounded = np.where(free, q * np.round(h0 / q), T)
    if not free.any():
        return T, "minimal"
    if m > MAX_EXACT_LOOPS:
        return rounded, "rounded"
    cache = {} if cache is None else cache
    if "Minv" not in cache:
        try:
            Ls = np.linalg.cholesky(0.5 * (schur + schur.T))
        except np.linalg.LinAlgError:
            Ls = None
        cache["Minv"] = None if Ls is None else np.linalg.solve(Ls, np.eye(m))
    Minv = cache["Minv"]
    if Minv is None:
        return rounded, "rounded"
    # (T − h0)ᵀ S⁻¹ (T − h0) = ‖Ls⁻¹ (T − h0)‖²: with T = q k on the free entries a closest-vector
    # problem for the lattice basis q Ls⁻¹[:, free] and the target Ls⁻¹ (h0 − T on the prescribed)
    B = q * Minv[:, free]
    key = (free.tobytes(), float(q))
    if key not in cache:
        cache[key] = reduced_basis(B)
    y = Minv @ (h0 - np.where(free, 0.0, T))
    kf, exact = closest_lattice_point(B, y, reduced=cache[key])
    T[free] = q * kf
    return T, ("minimal" if exact else "budget")
