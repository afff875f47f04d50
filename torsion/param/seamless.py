"""The seamless least-squares map: per-corner (u, v) minimising

    E = Σ_f A_f |∇(u, v)_f − (e^{s_f}/h) (X_f, JX_f)|²                          (PARAM.md, step 4)

with, across every seam edge, uv_L = R^{k_e} uv_R + t_e (R a quarter turn; k from the combed
field, t one per arc: :mod:`torsion.param.cut`).  ∇u of a face is the gradient of the linear
interpolant of its corner values (∇φ_c = J(p_{c+2} − p_{c+1}) / 2A_f in the face frame), X_f the
combed field direction, JX_f its quarter turn: the target Jacobian is (e^{s}/h) R(θ_f)ᵀ.

Unknowns (constraints eliminated, not multiplied)
-------------------------------------------------
Every wedge w of the cut mesh is an affine function of the unknowns,

    x_w = R^{r_w} x_{p(w)} + Σ_a M_{w,a} t_a,

with p(w) the *primary* wedge of its vertex and M_{w,a} integer 2 × 2 matrices (sums of rotations):
off the seam a vertex has one wedge (its own primary); on an arc the right-side wedge is primary
and the left one is R^{K_a} x_right + t_a; around a node the wedges are reached from the primary
one through the arcs' relations (a breadth-first walk), and each relation left over closes a
cycle and gives two linear equations,

    (R^{K + r_r} − R^{r_l}) x_p + Σ_b (R^K M_{r,b} − M_{l,b} + [b = a] I) t_b = 0 .

At a regular node R^{K + r_r} = R^{r_l} and the equations only involve translations (the arcs
meeting there must compose to the identity); at a singular node they fix its position from them.
The unknowns split into y — the primaries of regular vertices (about 2 nV numbers) — and the few
z — the arc translations t_a and the singular vertices' primaries (the integer candidates of
:mod:`torsion.param.integer`), with the node equations C z = 0.  The translation symmetry of E is
removed by fixing one block at 0: a singular vertex's position (no loss for the integer-grid map:
an integer translation maps integer-grid maps to integer-grid maps), else the translation of an
arc with a rotation, else (no rotation at all) one regular vertex.

Solve
-----
E = ‖W^{1/2}(G P [y; z] − g)‖² with G the per-face gradient (4 rows per face), P the wedge
expressions and W the face areas.  The node equations are solved once for all: z = B w with B
an integer basis of the lattice {z ∈ ℤᵐ : C z = 0} (:func:`torsion.param.integer.integer_kernel`),
so the unknowns are y and the lattice coordinates w (r ≤ m of them).  K_yy = (GP)_yᵀ W (GP)_y is
sparse, symmetric positive definite and factored once through :mod:`torsion.solvers`; the Schur
complement

    S = K_ww − K_ywᵀ K_yy⁻¹ K_yw     (dense, r × r)

is formed with one multi-column solve (blocks of 128 columns), and W = K_yy⁻¹ K_yw is kept when
it fits the memory budget.  Every target g (the torsion's log-scale and s = 0, for the residual
split) then costs one solve for its reduced right-hand side r = b_w − K_ywᵀ K_yy⁻¹ b_y, the small
system S w = r, and a product for y = K_yy⁻¹ b_y − W w; the integer rounding never refactors K_yy.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import scipy.sparse as sp

from .. import dec
from ..errors import SolverError
from ..mesh import Mesh
from ..solvers import Analysis, fits_in_memory
from .cut import Cut
from .grid import ROT, gradient_operator, jacobians
from .stats import distortion

__all__ = ["SeamlessSystem", "target_gradients", "relaxed_solution"]

BLOCK = 128
#: stiffening: at most this many re-solves; the stiffness grows by 1 + STIFFEN_RATE · residual
STIFFEN_ITERATIONS = 8
STIFFEN_RATE = 4.0
STIFFNESS_MAX = 1e4
STIFFEN_MAX_FLIPS = 20
STIFFEN_PATIENCE = 2          # stop after this many steps without fewer flips
STIFFEN_MAX_FRACTION = 0.01


def target_gradients(theta: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(nF, 4) the target (∂1u, ∂2u, ∂1v, ∂2v) = scale · (cos θ, sin θ, −sin θ, cos θ) per face."""
    c, s = np.cos(theta), np.sin(theta)
    return scale[:, None] * np.stack([c, s, -s, c], axis=1)


class _Expr:
    """Affine expression of a wedge around a node: x = R^r x_p + Σ_a M_a t_a."""

    __slots__ = ("r", "M")

    def __init__(self, r=0, M=None):
        self.r = r
        self.M = {} if M is None else M


class SeamlessSystem:
    """The reduced least-squares system of one cut (module docstring).

    Attributes: ``P`` (2 nW × (ny + nz)) wedge expressions, ``ny``, ``nz``, ``C`` (rows × nz, int)
    node equations, ``z_kind`` ("t" or "p"), ``z_owner`` (arc or vertex) per z block, ``S`` the
    Schur complement, ``factorization`` of K_yy."""

    def __init__(self, cut: Cut):
        self.cut = cut
        m = self.mesh = cut.mesh
        self._build_expressions()
        self._assemble()

    # ---------------------------------------------------------------- wedge expressions
    def _build_expressions(self):
        cut, m = self.cut, self.mesh
        nW = cut.n_wedges
        wv = cut.wedge_vertex
        node = cut.is_node
        se = np.flatnonzero(cut.seam)
        nA = cut.n_arcs
        # left/right wedge (relative to the arc) at both ends of every seam edge
        wl_i, wr_i, wl_j, wr_j = cut.edge_wedges(se)
        fwd = cut.forward[se]
        L_i, R_i = np.where(fwd, wl_i, wr_i), np.where(fwd, wr_i, wl_i)
        L_j, R_j = np.where(fwd, wl_j, wr_j), np.where(fwd, wr_j, wl_j)
        arc = cut.arc[se]
        K = cut.arc_K[arc] if se.size else np.zeros(0, np.int64)
        i, j = m.E[se].T if se.size else (np.zeros(0, np.int64), np.zeros(0, np.int64))
        # kinds of wedges: -1 undecided; primaries get blocks
        prim = np.full(nW, -1, np.int64)          # primary wedge
        rot = np.zeros(nW, np.int64)
        left_arc = np.full(nW, -1, np.int64)      # arc-left wedges of non-node seam vertices
        on_node = node[wv]
        # non-node wedges: every wedge is primary, except the arc-left ones at non-node seam vertices
        prim[~on_node] = np.flatnonzero(~on_node)
        for Lw, Rw, v in ((L_i, R_i, i), (L_j, R_j, j)):
            sel = ~node[v]
            prim[Lw[sel]] = Rw[sel]
            rot[Lw[sel]] = K[sel]
            left_arc[Lw[sel]] = arc[sel]
        # nodes: breadth-first walk over the arc relations at each node vertex (few vertices)
        rel = {}
        for Lw, Rw, v in ((L_i, R_i, i), (L_j, R_j, j)):
            for q in np.flatnonzero(node[v]):
                rel.setdefault(int(v[q]), []).append((int(Lw[q]), int(Rw[q]), int(arc[q]), int(K[q])))
        node_v = np.flatnonzero(node)
        start = np.searchsorted(wv, node_v)
        stop = np.searchsorted(wv, node_v, side="right")
        expr = {}
        closing = []                               # (vertex, primary wedge, coefficient of x_p, {arc: M})
        for v, a0, b0 in zip(node_v.tolist(), start.tolist(), stop.tolist()):
            rels = rel.get(v, [])
            adj = {}
            for q, (wl, wr, a, k) in enumerate(rels):
                adj.setdefault(wl, []).append(q)
                adj.setdefault(wr, []).append(q)
            p = a0
            ex = {p: _Expr()}
            used = np.zeros(len(rels), bool)
            queue = deque([p])
            while queue:
                w = queue.popleft()
                for q in adj.get(w, []):
                    if used[q]:
                        continue
                    wl, wr, a, k = rels[q]
                    other = wr if w == wl else wl
                    if other in ex:
                        continue
                    used[q] = True
                    src = ex[w]
                    if w == wr:                    # x_l = R^K x_r + t_a
                        M = {b: ROT[k] @ Mb for b, Mb in src.M.items()}
                        M[a] = M.get(a, 0) + np.eye(2, dtype=np.int64)
                        ex[other] = _Expr((src.r + k) % 4, M)
                    else:                          # x_r = R^{-K} (x_l − t_a)
                        Ri = ROT[(-k) % 4]
                        M = {b: Ri @ Mb for b, Mb in src.M.items()}
                        M[a] = M.get(a, 0) - Ri
                        ex[other] = _Expr((src.r - k) % 4, M)
                    queue.append(other)
            if len(ex) != b0 - a0:
                raise SolverError(f"internal: the seam relations at vertex {v} do not reach all its wedges", kind="seam")
            for q in np.flatnonzero(~used):
                wl, wr, a, k = rels[q]
                El, Er = ex[wl], ex[wr]
                cp = ROT[(k + Er.r) % 4] - ROT[El.r]
                M = {b: ROT[k] @ Mb for b, Mb in Er.M.items()}
                for b, Mb in El.M.items():
                    M[b] = M.get(b, 0) - Mb
                M[a] = M.get(a, 0) + np.eye(2, dtype=np.int64)
                closing.append((v, p, cp, M))
            for w, e in ex.items():
                expr[w] = e
                prim[w] = p
                rot[w] = e.r
        self._expr, self._closing, self._left_arc = expr, closing, left_arc
        self._prim, self._rot = prim, rot
        # blocks of unknowns: y = primaries of regular vertices, z = arc translations, singular primaries
        is_prim = prim == np.arange(nW)
        sing = cut.singular[wv]
        yw = np.flatnonzero(is_prim & ~sing)
        sw = np.flatnonzero(is_prim & sing)
        block = np.full(nW, -1, np.int64)
        block[yw] = np.arange(yw.size)
        nyb = yw.size
        block[sw] = nyb + nA + np.arange(sw.size)
        z_kind = np.array(["t"] * nA + ["p"] * sw.size)
        z_owner = np.concatenate([np.arange(nA), wv[sw]]).astype(np.int64)
        # translation symmetry: fix one block per component (module docstring)
        comp_of_w = m.vertex_components[wv]
        ncomp = m.n_components
        fixed = []
        arc_comp = np.full(nA, -1, np.int64)
        if se.size:
            arc_comp[arc] = m.edge_components[se]
        for c in range(ncomp):
            s_here = sw[comp_of_w[sw] == c]
            if s_here.size:
                fixed.append(int(block[s_here[0]]))
                continue
            rot_arcs = np.flatnonzero((arc_comp == c) & (cut.arc_K != 0))
            if rot_arcs.size:
                fixed.append(nyb + int(rot_arcs[0]))
                continue
            y_here = yw[comp_of_w[yw] == c]
            if y_here.size:
                fixed.append(int(block[y_here[0]]))
        self._block, self._nyb, self._nA, self._nsb = block, nyb, nA, sw.size
        self._fixed_blocks = np.array(sorted(fixed), np.int64)
        self._z_kind_all, self._z_owner_all = z_kind, z_owner

    # ---------------------------------------------------------------- assembly
    def _assemble(self):
        cut, m = self.cut, self.mesh
        nW = cut.n_wedges
        nyb, nA, nsb = self._nyb, self._nA, self._nsb
        nblocks = nyb + nA + nsb
        block, prim, rot = self._block, self._prim, self._rot
        rows, cols, vals = [], [], []

        def put(w, b, Mat):                       # P[2w:2w+2, 2b:2b+2] += Mat (vectorised over w, b)
            for a in range(2):
                for c in range(2):
                    v = Mat[..., a, c]
                    nz = v != 0
                    rows.append((2 * w + a)[nz])
                    cols.append((2 * b + c)[nz])
                    vals.append(v[nz].astype(float))

        # every wedge: R^r x_primary
        wall = np.arange(nW)
        put(wall, block[prim], ROT[rot])
        # arc-left wedges at non-node seam vertices: + t_a
        la = np.flatnonzero(self._left_arc >= 0)
        put(la, nyb + self._left_arc[la], np.broadcast_to(np.eye(2, dtype=np.int64), (la.size, 2, 2)))
        # node wedges: their translation terms
        for w, e in self._expr.items():
            for a, Ma in e.M.items():
                put(np.array([w]), np.array([nyb + a]), np.asarray(Ma)[None])
        P = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(2 * nW, 2 * nblocks))
        # node equations C z = 0 on the z blocks
        nzb = nA + nsb
        crow = []
        for v, p, cp, M in self._closing:
            row = np.zeros((2, 2 * nzb), np.int64)
            if np.any(cp):
                b = block[p] - nyb
                if b < nA:
                    raise SolverError(f"internal: the seam does not close around the regular vertex {v}", kind="seam")
                row[:, 2 * b:2 * b + 2] += cp
            for a, Ma in M.items():
                row[:, 2 * a:2 * a + 2] += np.asarray(Ma)
            crow.append(row)
        C = np.concatenate(crow, axis=0) if crow else np.zeros((0, 2 * nzb), np.int64)
        C = C[np.any(C != 0, axis=1)]
        # drop the fixed blocks' columns
        keep_b = np.ones(nblocks, bool)
        keep_b[self._fixed_blocks] = False
        keep = np.repeat(keep_b, 2)
        P = P[:, np.flatnonzero(keep)]
        zkeep = keep[2 * nyb:]
        C = C[:, zkeep]
        C = C[np.any(C != 0, axis=1)]
        self.ny = int(keep[:2 * nyb].sum())
        self.nz = int(zkeep.sum())
        zk = np.repeat(self._z_kind_all, 2)[zkeep]
        zo = np.repeat(self._z_owner_all, 2)[zkeep]
        zc = np.tile([0, 1], nzb)[zkeep]
        self.z_kind, self.z_owner, self.z_coord = zk, zo, zc
        self.P, self.C = P, C
        # per-face gradient operator on the wedges: rows (∂1u, ∂2u, ∂1v, ∂2v) of every face
        grad, A = gradient_operator(m)
        nF = m.nF
        wc = cut.wedge                                     # (nF, 3)
        r = np.arange(4 * nF).reshape(nF, 4)
        R_ = np.concatenate([np.repeat(r[:, 0], 3), np.repeat(r[:, 1], 3), np.repeat(r[:, 2], 3), np.repeat(r[:, 3], 3)])
        C_ = np.concatenate([2 * wc.ravel(), 2 * wc.ravel(), 2 * wc.ravel() + 1, 2 * wc.ravel() + 1])
        V_ = np.concatenate([grad[..., 0].ravel(), grad[..., 1].ravel(), grad[..., 0].ravel(), grad[..., 1].ravel()])
        G = sp.csr_matrix((V_, (R_, C_)), shape=(4 * nF, 2 * nW))
        self.G = G
        self.areas = A
        self.w0 = np.repeat(A, 4)
        GP = (G @ P).tocsc()
        Ay, Az = GP[:, :self.ny], GP[:, self.ny:]
        self.Ay, self.Az = Ay.tocsr(), Az.tocsr()
        # the lattice of admissible z: z = B w (torsion.param.integer); the Schur complement is
        # formed on w directly (r ≤ nz columns to solve for instead of nz)
        from .integer import integer_kernel

        self.B = integer_kernel(self.C)
        self.Aw = (self.Az @ sp.csc_matrix(self.B.astype(float))).tocsr()
        self.nw = self.B.shape[1]
        self._analysis = self._pattern = None
        self.set_weights(np.ones(nF))

    def set_weights(self, stiffness: np.ndarray) -> None:
        """Weights W = A_f · stiffness_f of the energy (1 everywhere: the energy of the module
        docstring; > 1 where :func:`torsion.param.parametrization` stiffens flipped faces): K_yy is
        refactored on the symbolic analysis of the first factorisation; S is recomputed when asked."""
        self.stiffness = np.asarray(stiffness, dtype=float)
        self.w = np.repeat(self.areas * self.stiffness, 4)
        Ay, Aw = self.Ay, self.Aw
        Wd = sp.diags(self.w)
        WAy = (Wd @ Ay).tocsc()
        Kyy = (Ay.T @ WAy).tocsc()
        self.Kyw = (WAy.T @ Aw).tocsc()
        self.Kww = (Aw.T @ Wd @ Aw).toarray()
        what = "seamless-map normal matrix (rows are (u, v) of cut-mesh vertices)"
        if self.ny == 0:
            self.factorization = None
        else:
            Kyy.eliminate_zeros()
            Kyy.sort_indices()
            pattern = (Kyy.indptr.tobytes(), Kyy.indices.tobytes())
            if self._analysis is None or self._pattern != pattern:    # (weights that cancel an entry)
                self._analysis, self._pattern = Analysis(Kyy, what), pattern
            self.factorization = self._analysis.factor(Kyy, what=what)
        self._S = None
        self._W = None
        self._checked_once = False

    @property
    def S(self) -> np.ndarray:
        """The Schur complement on the lattice coordinates w (z = B w): K_ww − K_ywᵀ K_yy⁻¹ K_yw
        (dense, symmetrised; formed on first use) — the matrix Q = BᵀSB of the rounding."""
        if self._S is None:
            self._schur(None)
        return self._S

    def _schur(self, by):
        """Form S (and keep W = K_yy⁻¹ K_yw when it fits the memory budget) in blocks of columns;
        returns K_yy⁻¹ by (solved first: the factor's one checked solve)."""
        keep = fits_in_memory(8 * self.ny * self.nw)
        S = self.Kww.copy()
        W = np.empty((self.ny, self.nw)) if keep else None
        # the first solve of the factor checks its backward error (torsion.solvers.factor): do it
        # on the few right-hand sides, then the blocks of K_yw unchecked (finite values only)
        y0 = None if by is None else self._solve_y(by)
        for c0 in range(0, self.nw, BLOCK):
            blk = self.Kyw[:, c0:c0 + BLOCK].toarray()
            k = blk.shape[1]
            blk_x = self._solve_y(blk, check=False if self._checked_once else None)
            self._checked_once = True
            S[:, c0:c0 + k] -= self.Kyw.T @ blk_x
            if keep:
                W[:, c0:c0 + k] = blk_x
        self._S, self._W = 0.5 * (S + S.T), W
        return y0

    def _solve_y(self, b, check=None):
        if self.ny == 0:
            return np.zeros_like(b)
        self._checked_once = True
        return self.factorization.solve(b, check=check)

    # ---------------------------------------------------------------- solves
    def reduced_rhs(self, g: np.ndarray):
        """(y0, r) for targets ``g`` (4 nF,) or (4 nF, k): y0 = K_yy⁻¹ b_y (b = (GP)ᵀ W g) and the
        reduced right-hand side r = b_w − K_ywᵀ y0 on the lattice coordinates (the first call forms
        S in the same solve)."""
        wg = self.w[:, None] * (g if g.ndim == 2 else g[:, None])
        by = self.Ay.T @ wg
        bw = self.Aw.T @ wg
        y0 = self._schur(by) if self._S is None else self._solve_y(by)
        return y0, bw - self.Kyw.T @ y0

    def relaxed(self, g: np.ndarray):
        """(y, z) (columns per target) of the seamless map: the minimiser over the real points of
        C z = 0, z = B w, w = S⁻¹ r (:func:`relaxed_solution`)."""
        y0, r = self.reduced_rhs(g)
        w = relaxed_solution(self.S, r)
        return self.solve_y(y0, w), self.B @ w

    def stiffen(self, g: np.ndarray, uv: np.ndarray, z: np.ndarray):
        """Local stiffening (Bommes et al. 2009, Sec. 5.3) of the map ``uv`` with the unknowns z
        (translations, cone positions) fixed, until no triangle is flipped: multiply the weight
        of every face by 1 + c·d_f, d_f = |J_f − T_f| / |T_f| its relative residual (at least 1
        where flipped), spread to the neighbouring faces (max over each vertex's faces, mean over
        each face's vertices), refactor K_yy and re-solve y, at most :data:`STIFFEN_ITERATIONS`
        times and not after :data:`STIFFEN_PATIENCE` steps without fewer flips; the weights are
        reset afterwards.  A map with more than
        :data:`STIFFEN_MAX_FLIPS` + :data:`STIFFEN_MAX_FRACTION` · nF flips is left as it is
        (a field that is not integrable there, not a local fold).  Returns (the map with the
        fewest flips, iterations)."""
        mesh = self.mesh
        best, best_flips = uv, distortion(mesh, uv)["flipped"]
        if best_flips == 0 or best_flips > STIFFEN_MAX_FLIPS + STIFFEN_MAX_FRACTION * mesh.nF:
            return best, 0
        stiff = np.ones(mesh.nF)
        T = g.reshape(-1, 2, 2)
        tn = np.maximum(np.linalg.norm(T.reshape(-1, 4), axis=1), 1e-300)
        it = stale = 0
        for it in range(1, STIFFEN_ITERATIONS + 1):
            J = jacobians(mesh, uv)
            d = np.linalg.norm((J - T).reshape(-1, 4), axis=1) / tn
            d = np.where(np.linalg.det(J) <= 0, np.maximum(d, 1.0), d)
            vmax = np.zeros(mesh.nV)
            np.maximum.at(vmax, mesh.F.ravel(), np.repeat(1.0 + STIFFEN_RATE * d, 3))
            stiff = np.minimum(stiff * vmax[mesh.F].mean(axis=1), STIFFNESS_MAX)
            self.set_weights(stiff)
            uv = self.corner_uv(self.y_for(g, z), z)
            flips = distortion(mesh, uv)["flipped"]
            if flips < best_flips:
                best, best_flips, stale = uv, flips, 0
            else:
                stale += 1
            if flips == 0 or stale >= STIFFEN_PATIENCE:
                break
        self.set_weights(np.ones(mesh.nF))
        return best, it

    def y_for(self, g: np.ndarray, z: np.ndarray) -> np.ndarray:
        """y minimising the energy for targets ``g`` (4 nF,) with z fixed: K_yy⁻¹ (b_y − K_yz z), one
        solve (no Schur complement: what stiffening with the integers fixed needs)."""
        return self._solve_y(self.Ay.T @ (self.w * (g - self.Az @ z)))

    def solve_y(self, y0: np.ndarray, w: np.ndarray) -> np.ndarray:
        """y = K_yy⁻¹ (b_y − K_yw w) = y0 − W w for lattice coordinates w (W = K_yy⁻¹ K_yw kept
        from the Schur complement, else one solve)."""
        if self._W is None:
            self.S
        if self._W is not None:
            return y0 - self._W @ w
        return y0 - self._solve_y(self.Kyw @ w)

    def corner_uv(self, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(nF, 3, 2) per-corner (u, v) of the unknowns (y, z)."""
        x = self.P @ np.concatenate([y, z])
        return x.reshape(-1, 2)[self.cut.wedge]

    def energy(self, y: np.ndarray, z: np.ndarray, g: np.ndarray) -> float:
        """E = Σ_f A_f |∇(u, v)_f − g_f|² of the unknowns (y, z) for targets ``g`` (4 nF,) (the
        energy of the module docstring, whatever the stiffness)."""
        res = self.Ay @ y + self.Az @ z - g
        return float(np.dot(self.w0, res * res))


def relaxed_solution(Q: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The real minimiser w = Q⁻¹ b of wᵀQw − 2bᵀw (dense Cholesky; SolverError when Q is not
    positive definite)."""
    if Q.shape[0] == 0:
        return np.zeros((0,) + b.shape[1:])
    try:
        Lc = np.linalg.cholesky(Q)
    except np.linalg.LinAlgError:
        raise SolverError("seamless map: the reduced system of seam translations and singular positions is not "
                          "positive definite (a translation or a seam arc the energy does not see)",
                          kind="not_positive_definite") from None
    return np.linalg.solve(Lc.T, np.linalg.solve(Lc, b))
