"""The iterative fallback of the vector heat method: gauge-preconditioned conjugate gradients.

Used when the exact complex factorisation of :mod:`torsion.heat.solver` does not fit in the
memory budget (:mod:`torsion.solvers.policy`), or on request (``solver="gauge"`` / ``"cg"``):

* ``"gauge"``: iterations preconditioned by one sparse Cholesky factor of the *scalar* heat
  operator M + tL (real, half the memory of the complex factor), explained below;
* ``"cg"``: Jacobi-preconditioned CG alone (no factorisation; ~1.25 D iterations per query).

Why the iterative strategies are not plain conjugate gradients: the heat kernel of M + tL
decays like e^{−r/√t} = e^{−r/h̄}: across a mesh of D rings the
solution spans e^{−D} (1e-64 at 20k faces, 1e-290 at 1.3M faces), and only its *direction* is
used.  A normwise-accurate solution (conjugate gradients stopped by the residual norm, ~40
iterations) is exactly zero beyond the first ~40 rings: a Krylov method needs at least D
iterations to reach the far side.  Measured: Jacobi-preconditioned CG reproduces a direct
solve's directions everywhere to 1e-12° only after about 1.5 D iterations.  So ``"gauge"``
works in a gauge in which the connection Laplacian is almost real:

* the tree: the steepest-ascent tree of the scalar heat kernel u = (M + tL)⁻¹ δ_s (the parent
  of v is its neighbour of largest u; by Varadhan's formula a smooth shortest-path tree).  The
  heat right-hand sides live on the source's one-ring, where the tree gauge is known before
  the tree, so u is the δ_s column of the first preconditioner solve — no graph search
  (Dijkstra's tree is the fallback where u underflows or does not increase along a tree edge),
  and it gauges better than Dijkstra's tree (−10 to −20 % polish iterations);
* frames transported from the source along the tree (pointer jumping) define the gauge;
  conjugate gradients preconditioned by one sparse Cholesky factor of the *scalar* heat
  operator M + tL (real, factored once, reused for every source; the columns of one query —
  R and H — share each multi-right-hand-side solve) then carry the far field with the right
  decay in a few iterations.  A second short CG run in the gauge of that solution's own phase
  (nearly real everywhere except around the field's singularities) follows.
* The componentwise backward error then exceeds ``tol`` only on a band near the cut locus
  (10–16 % of the vertices on icospheres, 40–95 % on bumpy real meshes, whose curvature
  makes every tree gauge worse): each polish round takes the offending vertices and their
  descendants in the tree (the correction keeps its relative size downstream, away from the
  source: without them the defect moved outward a few rings per round and the rounds
  stalled at 1.3M faces, 5.2 s → 2.4 s per query), grows them by ``band_rings`` rings and
  solves the correction on that band alone (Jacobi-CG, Dirichlet outside), until ω ≤ tol
  everywhere; global Jacobi-CG remains the fallback.  Polish rounds update the residual only
  on their band (+ one ring) and grow bands by walking the adjacency; the divergence is one
  cached complex sparse product.  (Tried and dropped: an unweighted BFS tree — 5× cheaper than
  Dijkstra but +15 % polish iterations; both columns polished in lockstep on one band; SSOR or
  Gauss–Seidel sweeps in distance order, which propagate the *relative* error like a
  diffusion and barely reduce it; a band-local Cholesky factor as the polish preconditioner —
  23 ms to factor 7k band vertices, still 35 iterations near the singularity.)

The iterative strategies stop on the **componentwise** backward error
ω_v = |r_v| / (|A| |x| + |b|)_v (Oettli–Prager), which measures the accuracy of the tiny far-field
values relative to their own size.  The Poisson step (3) is an ordinary, smooth problem: a
grounded factorisation (≤ ``amg_threshold`` vertices) or AMG-preconditioned CG, set up once and
reused (a factorisation by default for the many-query strategies: 0.0023 s per solve at 82k
faces instead of AMG's 0.045 s).

The Poisson step is an ordinary, smooth problem: the grounded factorisation of
:mod:`torsion.solvers` when it fits, AMG-preconditioned CG otherwise.

:class:`GaugeStrategy` is a mixin of :class:`torsion.heat.VectorHeatSolver` (it reads the
solver's scaled operators ``_A``, diagonal ``_diag``, transport ``rho``/``beta``, heat time
``t``, tolerance ``tol`` and tuning attributes); the method bodies are those of torsion 0.1.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

__all__ = ["GaugeStrategy"]


def _rdot(a: np.ndarray, b: np.ndarray) -> float:
    """Re⟨a, b⟩ for complex vectors, without BLAS (OpenBLAS threading makes level-1 calls
    up to 100× slower when the cores are busy, PERF.md)."""
    return float(np.einsum("i,i->", a.view(np.float64), b.view(np.float64)))



class GaugeStrategy:
    """The ``"gauge"`` and ``"cg"`` strategies of :class:`~torsion.heat.VectorHeatSolver` (module docstring)."""

    def _abs_A(self) -> sp.csr_matrix:
        if self._absA is None:
            A = self._A[False]
            self._absA = sp.csr_matrix((np.abs(A.data), A.indices, A.indptr), shape=A.shape)
        return self._absA

    def _tree_graph(self):
        """Symmetric CSR vertex graph weighted by edge lengths and, per stored entry (v, w),
        its row v and signed edge id ±(e+1) (+ when E[e] = (v, w)) (cached)."""
        if self._graph is None:
            m = self.mesh
            i, j = m.E.T
            n = m.nV
            e1 = np.arange(m.nE) + 1
            if not self._vgraph.simple:                 # parallel edges: keep the shortest of each pair
                key = np.minimum(i, j) * np.int64(n) + np.maximum(i, j)
                order = np.lexsort((m.edge_lengths, key))
                keep = order[np.r_[True, key[order][1:] != key[order][:-1]]]
                i, j, e1 = i[keep], j[keep], e1[keep]
            S = sp.csr_matrix((np.concatenate([e1, -e1]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                              shape=(n, n))
            S.sort_indices()
            sgn = S.data.astype(np.int64)
            self._graph = sp.csr_matrix((m.edge_lengths[np.abs(sgn) - 1], S.indices, S.indptr), shape=(n, n))
            self._edge_lookup = (np.repeat(np.arange(n), np.diff(S.indptr)), sgn)
        return self._graph

    # ---------------------------------------------------------------- gauge from a shortest-path tree
    def _tree_gauge(self, source: int, twisted: bool):
        """Frames transported from the source along a shortest-path tree (Dijkstra, or the
        heat-kernel tree of :meth:`_heat_tree` when one is cached for this source).

        Returns (g, depth, reach): g_v = e^{iγ_v}, γ_v = Σ of the transports (ρ + β) along the
        tree path s → v, the tree depth (hops) and the vertices reached.  In this gauge the tree
        edges carry no rotation and the others carry the holonomy of the loop they close
        (enclosed curvature), small except near the cut locus.  (An unweighted breadth-first
        tree is 5× cheaper to build but gauges worse: measured +15 % polish iterations at 82k
        faces, no net gain.)
        """
        cached = self._tree_cache
        if cached is None or cached[0] != source:           # twisted and untwisted share the tree
            G = self._tree_graph()
            # G stores both directions of every edge: directed search = undirected, 25 % faster
            dist, pred = dijkstra(G, directed=True, indices=source, return_predecessors=True)
            par = pred.astype(np.int64)
            reach = par >= 0
            reach[source] = True
            par[~reach] = np.flatnonzero(~reach)
            par[source] = source
            decades = float(np.max(dist[reach])) / np.sqrt(self.t) * np.log10(np.e)
            self._tree_cache = (source, par, self._tree_edges(par, source), reach, decades)
        _, par, k, reach, _ = self._tree_cache
        g, depth = self._frames(par, k, twisted)
        return g, depth, reach

    def _tree_edges(self, par: np.ndarray, source: int) -> np.ndarray:
        """Signed edge ids ±(e+1) of the tree edges (par v → v), + when E[e] = (par v, v);
        0 at the roots (the source and vertices that are their own parent)."""
        G = self._tree_graph()
        rows, sgn = self._edge_lookup
        hit = np.flatnonzero(G.indices == par[rows])         # the entry (v, par v) of each row v
        k = np.zeros(self.mesh.nV, np.int64)
        k[rows[hit]] = -sgn[hit]
        k[source] = 0
        return k

    def _frames(self, par: np.ndarray, k: np.ndarray, twisted: bool):
        """(g, depth): g_v = e^{iγ_v}, γ_v the sum of the transports along the tree path from
        the root (pointer jumping, ⌈log2 depth⌉ vectorised passes), and the depth in hops."""
        rho = self.rho if not twisted else self.rho + self.beta
        e = np.maximum(np.abs(k) - 1, 0)
        # accumulate (angle + i·hops) in one complex array: one gather per pointer-jumping pass
        acc = np.where(k > 0, rho[e], -rho[e]) + 1j
        acc[k == 0] = 0.0                                          # roots
        anc = par
        for _ in range(64):
            nxt = anc[anc]
            if np.array_equal(anc, nxt):
                break
            acc += acc[anc]
            anc = nxt
        return np.exp(1j * acc.real), int(round(acc.imag.max()))

    def _one_ring_frames(self, source: int, twisted: bool):
        """(ring, g): the source and its neighbours, and the frames transported to them along
        their edges from the source (g_s = 1) — the tree gauge on the support of the heat
        right-hand sides, known before any tree is built."""
        G = self._tree_graph()
        rows, sgn = self._edge_lookup
        lo, hi = G.indptr[source], G.indptr[source + 1]
        nb = G.indices[lo:hi]
        e = np.abs(sgn[lo:hi]) - 1
        rho = self.rho if not twisted else self.rho + self.beta
        # the stored entry (s, w) has sign + when E[e] = (s, w): transport s -> w is +ρ_e
        ang = np.where(sgn[lo:hi] > 0, rho[e], -rho[e])
        return np.concatenate([[source], nb]), np.concatenate([[1.0 + 0j], np.exp(1j * ang)])

    def _heat_tree(self, source: int, u: np.ndarray):
        """Steepest-ascent tree of the scalar heat kernel u = (M + tL)⁻¹ δ_s: the parent of v is
        its neighbour of largest u, the source's neighbours hang from the source.

        By Varadhan's formula −√t log u approximates the geodesic distance, so the tree is a
        smooth shortest-path tree; it costs one segment maximum over the adjacency (no graph
        search: 4× cheaper than Dijkstra at 82k faces) and gauges better (measured −10 to −20 %
        polish iterations on jittered icospheres).  Returns (parent, reach, decades), or None
        when u underflowed on the source's component or u does not increase along every tree
        edge (no discrete maximum principle, e.g. many negative cotan weights): then the
        caller uses Dijkstra's tree.
        """
        n = self.mesh.nV
        comp = self.mesh.vertex_components
        reach = comp == comp[source]
        ur = u[reach]
        umax, umin = float(ur.max()), float(ur.min())
        if not (umin > 1e-300 and np.isfinite(umax)):
            return None
        G = self._tree_graph()
        rows, _ = self._edge_lookup
        key = u[G.indices]
        deg = np.diff(G.indptr)
        has = deg > 0
        rmax = np.full(n, -np.inf)
        rmax[has] = np.maximum.reduceat(key, G.indptr[:-1][has])
        hit = np.flatnonzero(key == rmax[rows])
        first = hit[np.r_[True, rows[hit][1:] != rows[hit][:-1]]]    # first maximiser per row
        par = np.arange(n)
        par[rows[first]] = G.indices[first]
        par[G.indices[G.indptr[source]:G.indptr[source + 1]]] = source
        par[source] = source
        par[~reach] = np.flatnonzero(~reach)
        climbs = u[par] > u
        climbs[par == np.arange(n)] = True
        if not climbs[reach].all():
            return None
        return par, reach, float(np.log10(umax / umin))

    def _descendants(self, mask: np.ndarray, par: np.ndarray) -> np.ndarray:
        """Vertices with an ancestor (or themselves) in ``mask`` in the tree ``par`` (pointer
        doubling: ⌈log2 depth⌉ vectorised passes)."""
        f = mask.copy()
        anc = par
        for _ in range(64):
            f |= f[anc]
            nxt = anc[anc]
            if np.array_equal(anc, nxt):
                break
            anc = nxt
        return f

    # ---------------------------------------------------------------- conjugate gradients
    @staticmethod
    def _cg(matvec, b, x0, precond, maxiter, check_every, stop, stats, rtol=0.0):
        """Preconditioned CG on a Hermitian PD operator for one complex vector (BLAS updates).

        Stops after ``maxiter`` iterations, when the preconditioned residual norm fell by
        ``rtol``, when ``stop(x, r, it)`` (called every ``check_every`` iterations) says so,
        or on breakdown (a residual that underflowed to zero).
        """
        x = np.array(x0, dtype=complex)
        r = b - matvec(x) if np.any(x) else b.astype(complex)
        z = precond(r)
        p = z.copy()
        rho = _rdot(r, z)
        rho0 = rho
        tmp = np.empty_like(x)
        it = 0
        while it < maxiter and rho > 0:
            it += 1
            q = matvec(p)
            pq = _rdot(p, q)
            if not (pq > 0 and np.isfinite(pq)):
                break
            alpha = rho / pq
            np.multiply(p, alpha, out=tmp)
            x += tmp
            np.multiply(q, alpha, out=tmp)
            r -= tmp
            z = precond(r)
            rn = _rdot(r, z)
            if not (rn > 0 and np.isfinite(rn)):
                break
            p *= rn / rho
            p += z
            rho = rn
            if rho <= rtol * rtol * rho0:
                break
            if stop is not None and it % check_every == 0 and stop(x, r, it):
                break
        stats["iterations"] = stats.get("iterations", 0) + it
        return x

    @staticmethod
    def _cg_columns(matvec, B, X0, precond, maxiter, rtol=0.0, miniter=0, Z0=None):
        """Independent preconditioned CGs for the k columns of B (n, k), run in lockstep so that
        the preconditioner (one multi-right-hand-side Cholesky solve) is applied to all columns
        at once.  A column stops on breakdown or when its residual norm ‖r‖ fell by ``rtol``
        (tested from iteration ``miniter`` on).
        Re⟨a, b⟩ per column is one einsum over the float64 views (real and imaginary parts
        interleaved; strided ``.real``/``.imag`` einsums cost 3× more).
        The preconditioner is not applied after the last iteration (``maxiter`` reached or
        every column stopped): maxiter + 1 preconditioner solves at most, one fewer than the
        textbook loop, whose last solve only serves its own stopping test.  ``Z0``: the
        preconditioned initial residual, when the caller already has it."""
        k = B.shape[1]

        def cdot(a, b):
            return np.einsum("ik,ik->k", a.view(np.float64), b.view(np.float64)).reshape(k, 2).sum(axis=1)

        X = np.array(X0, dtype=complex)
        R = B - matvec(X) if np.any(X) else np.array(B, dtype=complex)
        rr0 = cdot(R, R)
        Z = precond(R) if Z0 is None else Z0
        P = Z.copy()
        rho = cdot(R, Z)
        active = rho > 0
        it = 0
        while it < maxiter and active.any():
            it += 1
            Q = matvec(P)
            pq = cdot(P, Q)
            active &= (pq > 0) & np.isfinite(pq)
            alpha = np.where(active, rho / np.where(active, pq, 1.0), 0.0)
            X += P * alpha
            R -= Q * alpha
            if it >= miniter:
                active &= cdot(R, R) > rtol * rtol * rr0
            if it == maxiter or not active.any():
                break
            Z = precond(R)
            rn = cdot(R, Z)
            active &= (rn > 0) & np.isfinite(rn)
            beta = np.where(active, rn / np.where(rho > 0, rho, 1.0), 0.0)
            P = Z + P * beta
            rho = np.where(active, rn, rho)
        return X, it

    def _rhs_scale(self) -> float:
        """Power of ten that centres the heat kernel's dynamic range in double precision.

        The solution decays like e^{−d/√t}: over the source's largest graph distance d_max it
        spans D = d_max/√t · log10(e) decades (≈ 290 at 1.3M faces; measured on the scalar heat
        kernel by :meth:`_heat_tree`, estimated from Dijkstra's distances otherwise).  Scaling the right-hand
        side by 10^k, k = clip(D − 150, 0, 140), keeps the far field above 1e-150 (no underflow
        or subnormal products, PERF.md) and the near field below 1e140 (no overflow in inner
        products).  Only directions are used, so the scale cancels.
        """
        decades = self._tree_cache[4]
        if decades > 440 and not getattr(self, "_warned", False):
            import warnings
            from ..mesh import TorsionWarning
            warnings.warn(f"the heat kernel spans about 10^-{decades:.0f} over this mesh: its far field "
                          "underflows in double precision; increase the heat time (t or t_coef)",
                          TorsionWarning, stacklevel=4)
            self._warned = True
        return 10.0 ** float(np.clip(np.floor(decades - 150.0), 0.0, 140.0))

    def _backward_error(self, x, r, b_abs, mask):
        """max over ``mask`` of the componentwise backward error ω = |r| / (|A||x| + |b|)."""
        den = self._abs_A() @ np.abs(x) + b_abs
        num = np.abs(r)
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(den > 0, num / den, np.where(num > 0, np.inf, 1.0))
        return float(np.max(w[mask]))

    def _adjacency(self) -> sp.csr_matrix:
        """Vertex adjacency (with the diagonal) as int8, for growing bands of rings."""
        if self._adj is None:
            A = self._A[False]
            self._adj = sp.csr_matrix((np.ones(A.nnz, np.int8), A.indices, A.indptr), shape=A.shape)
        return self._adj

    def _grow(self, seeds: np.ndarray, rings: int):
        """Vertices within ``rings`` edges of ``seeds`` (sorted), and those within rings + 1,
        by frontier expansion on the adjacency's CSR arrays (cost ∝ the band, not the mesh)."""
        adj = self._adjacency()
        indptr, indices = adj.indptr, adj.indices
        mark = np.zeros(self.mesh.nV, bool)
        mark[seeds] = True
        front = np.asarray(seeds)
        inner = None
        for ring in range(rings + 1):
            if ring == rings:
                inner = np.flatnonzero(mark)
            start = indptr[front]
            cnt = indptr[front + 1] - start
            if cnt.sum() == 0:
                break
            pos = np.repeat(start - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())
            nb = indices[pos]
            front = np.unique(nb[~mark[nb]])
            mark[front] = True
        if inner is None:
            inner = np.flatnonzero(mark)
        return inner, np.flatnonzero(mark)

    def _submatrix(self, A: sp.csr_matrix, rows: np.ndarray, cols: np.ndarray) -> sp.csr_matrix:
        """A[rows][:, cols] (CSR, column order of ``cols``, which must be sorted), in time
        ∝ the rows' entries (scipy's column indexing costs O(n) per call)."""
        start = A.indptr[rows]
        cnt = A.indptr[rows + 1] - start
        pos = np.repeat(start - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())
        colmap = np.full(A.shape[1], -1, np.int64)
        colmap[cols] = np.arange(cols.size)
        c = colmap[A.indices[pos]]
        keep = c >= 0
        rowid = np.repeat(np.arange(rows.size), cnt)[keep]
        indptr = np.zeros(rows.size + 1, np.int64)
        np.cumsum(np.bincount(rowid, minlength=rows.size), out=indptr[1:])
        return sp.csr_matrix((A.data[pos[keep]], c[keep], indptr), shape=(rows.size, cols.size))

    def _local_polish(self, A, b, x, b_abs, reach, maxiter, stats, par, rounds: int = 8):
        """Fix the remaining defects of the gauge solve on small bands only.

        After the gauge-preconditioned steps the componentwise backward error exceeds ``tol``
        only on a band around the cut locus (~10–16 % of the vertices here).  Each round takes the
        vertices with ω_v > tol, grows them by ``band_rings`` rings into a band B and solves the
        correction A_BB δ = r_B (Dirichlet outside B) by Jacobi-preconditioned CG on B alone,
        stopped by the componentwise backward error on B at ``tol``/4.  Only the rows of B and
        its next ring see x change, so the residual r = b − A x and |A||x| are updated there
        alone (A restricted to those rows × B, sliced once per round; the band growth walks
        the adjacency from the offending vertices); when no offending vertex is left, one
        global recomputation of ω confirms it.  (The later rounds fix a few hundred vertices:
        with global residuals and ring growth each cost 4× its CG at 328k faces.)
        Returns (x, band size of the first round, converged); the caller falls back to global
        Jacobi-CG if ω > tol remains.  When converged, the final max ω (over the reached
        vertices, 0/0 counted as 1 like :meth:`_backward_error`) is left in ``self._polish_omega``.
        """
        absA = self._abs_A()
        tol = self.tol

        def omega(num, den):
            with np.errstate(invalid="ignore", divide="ignore"):
                return np.where(den > 0, num / den, np.where(num > 0, np.inf, 0.0))

        first = 0
        fresh = True
        r = b - A @ x
        den = absA @ np.abs(x) + b_abs
        w = omega(np.abs(r), den)
        for _ in range(2 * rounds):
            bad = (w > tol) & reach
            if not bad.any():
                if not fresh:                      # confirm with a recomputed residual
                    r = b - A @ x
                    den = absA @ np.abs(x) + b_abs
                    w = omega(np.abs(r), den)
                    fresh = True
                    continue
                num = np.abs(r)
                zero = (den == 0) & (num == 0) & reach
                self._polish_omega = 1.0 if zero.any() else float(np.max(w[reach]))
                return x, first, True
            if rounds <= 0:
                break
            rounds -= 1
            if self.downstream:
                bad = self._descendants(bad, par) & reach
            idx, ext = self._grow(np.flatnonzero(bad), self.band_rings)
            idx = idx[reach[idx]]
            first = first or idx.size
            Ae = self._submatrix(A, ext, idx)                # rows: band + next ring, columns: band
            Ab = Ae[np.searchsorted(ext, idx)]
            absb = sp.csr_matrix((np.abs(Ab.data), Ab.indices, Ab.indptr), shape=Ab.shape)
            xb = x[idx]
            bb = b_abs[idx]
            db = 1.0 / self._diag[idx]

            def stop(d, rr, it, Ab=absb, xb=xb, bb=bb):
                den = Ab @ np.abs(xb + d) + bb
                with np.errstate(invalid="ignore", divide="ignore"):
                    return float(np.max(np.where(den > 0, np.abs(rr) / den, 0.0))) <= 0.25 * tol

            d = self._cg(Ab.dot, r[idx], np.zeros(idx.size, complex), lambda q: db * q, maxiter,
                         10, stop, stats)
            x[idx] = xb + d
            r[ext] -= Ae @ d
            den[ext] += sp.csr_matrix((np.abs(Ae.data), Ae.indices, Ae.indptr), shape=Ae.shape) @ \
                (np.abs(x[idx]) - np.abs(xb))
            w[ext] = omega(np.abs(r[ext]), den[ext])
            fresh = False
        return x, first, False

    def _gauge_start(self, B, source: int, twisted: bool, Pf):
        """Tree gauge, scaling and first preconditioner solve of the ``"gauge"`` strategy.

        The heat right-hand sides live on the source's one-ring, where the tree gauge is known
        in advance (:meth:`_one_ring_frames`), so the first preconditioned residual
        Z0 = P⁻¹(ḡ B) is computed before the tree; its column of δ_s (or one extra real
        column) is the scalar heat kernel u that gives the tree (:meth:`_heat_tree`) and the
        kernel's range in decades (:meth:`_rhs_scale`).  The solve runs at the largest
        scale 10^140 (the far field above 1e-300 for up to 440 decades) and is rescaled.
        Returns (g, depth, reach, Z0 or None, B scaled).
        """
        n = self.mesh.nV
        cached = self._tree_cache
        if cached is not None and cached[0] == source:
            g, depth, reach = self._tree_gauge(source, twisted)
            return g, depth, reach, None, B * self._rhs_scale()
        ring, g1 = self._one_ring_frames(source, twisted)
        inside = np.zeros(n, bool)
        inside[ring] = True
        if np.any(B[~inside] != 0):                      # not a one-ring right-hand side
            g, depth, reach = self._tree_gauge(source, twisted)
            return g, depth, reach, None, B * self._rhs_scale()
        top = 1e140
        Bg = np.zeros_like(B)
        Bg[ring] = np.conj(g1)[:, None] * B[ring] * top
        k = B.shape[1]
        nnz = np.count_nonzero(B, axis=0)
        delta = np.flatnonzero((nnz == 1) & (B[source] != 0))
        R = np.ascontiguousarray(Bg).view(np.float64)
        if delta.size == 0:                               # one extra real column: δ_s
            extra = np.zeros((n, 1))
            extra[source] = top
            R = np.concatenate([R, extra], axis=1)
        Zr = Pf.solve(R, check=False)
        if delta.size:
            c = delta[0]
            ph = np.conj(B[source, c]) / abs(B[source, c])
            u = np.real(ph * Zr[:, 2 * c:2 * c + 2].copy().view(complex)[:, 0])
        else:
            u = Zr[:, -1].copy()
        Z0 = np.ascontiguousarray(Zr[:, :2 * k]).view(complex)
        tree = self._heat_tree(source, u)
        if tree is None:                                 # Dijkstra's tree, fresh first solve
            g, depth, reach = self._tree_gauge(source, twisted)
            return g, depth, reach, None, B * self._rhs_scale()
        par, reach, decades = tree
        self._tree_cache = (source, par, self._tree_edges(par, source), reach, decades)
        g, depth, reach = self._tree_gauge(source, twisted)
        scale = self._rhs_scale()
        Z0 *= scale / top
        return g, depth, reach, Z0, B * scale

    def _solve_iterative(self, B, twisted: bool, source: int):
        """Solve (M + t L∇) X = B for the columns of B (n, k) by the ``"gauge"`` or ``"cg"``
        strategy, accurate in the far field (module docstring).  ``B`` is already scaled by
        the solver's ``_scale``; an exact torsion was applied by the caller (a gauge change)."""
        A = self._A[twisted]
        stats = {"strategy": self.strategy, "iterations": 0, "gauge_iterations": 0}
        dinv = 1.0 / self._diag
        tol = self.tol
        worst = 0.0
        X = np.zeros_like(B)
        X0 = np.zeros_like(B)
        par = None
        if self.strategy == "gauge":
            Pf = self._scalar_factor()

            def pre(Rg):                      # (n, k) complex = (n, 2k) real columns, interleaved
                return Pf.solve(np.ascontiguousarray(Rg).view(np.float64), check=False).view(complex)

            g, depth, reach, Z0, B = self._gauge_start(B, source, twisted, Pf)
            par = self._tree_cache[1]
            gc = np.conj(g)[:, None]
            Y, it1 = self._cg_columns(lambda Y: gc * (A @ (np.conj(gc) * Y)), gc * B, X0, pre,
                                      self.gauge_iterations, rtol=1e-7 * tol,
                                      miniter=self.gauge_min_iterations, Z0=Z0)
            X0 = np.conj(gc) * Y
            # re-gauge: in the gauge of the current solution's own phase the far field is
            # nearly real except around the field's singularities (near the cut locus)
            a = np.abs(X0)
            g2 = np.where(a > 0, X0 / np.where(a > 0, a, 1.0), np.conj(gc))
            g2c = np.conj(g2)
            Y, it2 = self._cg_columns(lambda Y: g2c * (A @ (g2 * Y)), g2c * B, g2c * X0, pre,
                                      self.regauge_iterations, rtol=0.0)
            X0 = g2 * Y
            stats["gauge_iterations"] = it1 + it2
        else:
            g, depth, reach = self._tree_gauge(source, twisted)
            B = B * self._rhs_scale()
        maxiter = 3 * depth + 200             # Jacobi-CG needs ~1.25 D iterations to cross D rings
        for c in range(B.shape[1]):
            b = B[:, c]
            b_abs = np.abs(b)
            x0 = X0[:, c].copy()
            polished = False
            if self.strategy == "gauge":
                x0, nband, polished = self._local_polish(A, b, x0, b_abs, reach, maxiter, stats, par)
                stats["band_vertices"] = stats.get("band_vertices", 0) + nband

            def stop(x, r, it):
                return self._backward_error(x, r, b_abs, reach) <= tol

            if self.strategy == "gauge" and polished:
                x = x0                                # the local polish converged (the usual case)
                worst = max(worst, self._polish_omega)   # its final check, no new residual needed
            else:
                x = self._cg(A.dot, b, x0, lambda r: dinv * r, maxiter, 10, stop, stats)
                worst = max(worst, self._backward_error(x, b - A @ x, b_abs, reach))
            x[~reach] = 0.0
            X[:, c] = x
        stats["backward_error"] = worst
        stats["converged"] = bool(worst <= tol)
        stats["max_iterations"] = maxiter
        self.last_stats = stats
        return X
