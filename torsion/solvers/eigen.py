"""Smallest eigenpairs of a Hermitian pencil by shift-invert block Lanczos on one factorisation.

The problem (per connected component, the rows of one ``labels`` value)
------------------------------------------------------------------------
``L u = λ M u`` with L Hermitian (complex or real), M = diag(Md) > 0, and a factorisation of
``A = L − σM`` with σ below the spectrum (A positive definite: :func:`.semidefinite.shifted_factor`).
The shift-invert operator ``OP = A⁻¹ M`` is self-adjoint and positive in the M-inner product
⟨x, y⟩_M = xᴴ M y, with eigenvalues μ = 1 / (λ − σ): the smallest λ are the largest μ, and
they are far apart in μ even where they are close in λ.

Method (Lanczos 1950; block form Golub & Underwood 1977; shift-invert Ericsson & Ruhe 1980)
-------------------------------------------------------------------------------------------
Block Lanczos in the M-inner product, with full re-orthogonalisation (classical Gram–Schmidt
twice, Giraud et al. 2005; the first pass against the last two blocks only, which hold every
large projection, the second against the whole basis): from an M-orthonormal start block V₀
(p columns, p = the block size), step j solves ``W = A⁻¹ M V_j`` (one p-column solve: one pass
over the factor serves all p columns), M-orthogonalises W against V₀ … V_j (the projections fill
the block tridiagonal ``T = Vᴴ M OP V``) and M-orthonormalises it per component into V_{j+1}
(W = V_{j+1} R_j).
The Ritz pairs of ``T`` are the Rayleigh–Ritz approximations of (μ, u) from the whole block
Krylov space span{V₀, OP V₀, OP² V₀, …}: λ̃ = σ + 1/θ for each Ritz value θ, u ≈ V s.

Why Lanczos, and why blocks.  Inverse iteration (and the locally optimal LOBPCG form that this
library used before, :func:`torsion.optimal.smallest_eigenpairs` ``method="lobpcg"``) keeps
3p vectors; Lanczos keeps the whole Krylov space, so the Ritz vector is the best polynomial in
OP applied to the start — Chebyshev-accelerated: the error falls per step like
1/(r + √(r² − 1)), r = 1 + 2 (λ_{p+1} − λ₁)/(λ₁ − σ), instead of (λ₁ − σ)/(λ₂ − σ).  A cluster of
q ≤ p eigenvalues at the bottom (round spheres: three face-field eigenvalues within 2.4e-4 λ;
handle bodies: pairs 1e-3 apart) is taken as a whole by a block of p columns: the rate is set
by the gap to λ_{p+1}, and the Rayleigh–Ritz step separates the cluster's members exactly.  A
single vector must instead resolve the cluster by the polynomial (factor Π (μ_j − 0)/(μ₁ − μ_j)
over the cluster ≈ 4e7 on the sphere: 12–13 solves where a good block of three needs four
block steps; ``benchmarks/results/optimal_eigen.txt``).

Convergence (ARPACK's criterion, so the same as ``scipy.sparse.linalg.eigsh``'s ``tol``)
-----------------------------------------------------------------------------------------
For the Ritz pair (θ, y = V s) the Lanczos relation gives ``OP y − θ y = V_{j+1} R_j s_j``
(s_j the last block of s), so the relative residual of the shift-inverted problem

    δ = ‖OP y − θ y‖_M / θ = ‖R_j s_j‖₂ / θ = ‖(L − σM)⁻¹ (L y − λ̃ M y)‖_M      (‖y‖_M = 1)

costs nothing; the iteration stops when every component has δ ≤ tol.  δ bounds the M-norm error
of y off the eigenvalues near λ̃: sin∠_M(y, u₁) ≲ δ (λ₂ − σ)/(λ₂ − λ₁), and λ̃ − λ₁ ≲ δ² (λ̃ − σ)
times the spread (measured against eigsh at tol 1e-13, tests/test_eigen.py).  The energy-norm
residual η of the other eigen-solvers, ‖L y − λ̃ M y‖_{A⁻¹} / ‖y‖_A, weights the error at λ_j by
√((λ_j − σ)/(λ̃ − σ)) more; it is reported as well (``energy_residual``, a bound from the same
relation: η² ≤ ‖V_{j+1} R_j s_j‖²_A / θ, one product with L per block at the end).

Deterministic and scale-invariant
---------------------------------
No random numbers: the start block is the caller's (for the optimal fields, smooth fields
derived from the mesh, :func:`torsion.optimal.optimal_field`), and every decision (stopping,
deflation, re-targeting) compares ratios.  Every small dense problem (Gram matrices, T) is
brought to unit size by an exact power of two before LAPACK sees it, so a mesh scaled by 2^k
(L unchanged or scaled by 2^{2k}, M by 2^{2k}) gives the identical iteration and results scaled
by exact powers of two, bit for bit (tests/test_solver_regressions.py).

Deflation, components, restarts
-------------------------------
Directions whose norm after re-orthogonalisation is below ``DROP`` = 1e-10 of their image's
(the block Krylov space of a component is invariant: a component with fewer elements than the
basis, or an exact eigenvector) are dropped, per component; a component whose block is empty has
converged exactly.  Components are independent problems sharing the solves: vectors hold all of
them, coefficients are per component (``component_gram`` / ``component_apply``), a converged
component is frozen (its rows of later blocks are zero).  When the basis reaches
``max_basis`` columns the iteration restarts thickly (Wu & Simon 2000): the best Ritz vectors (half
the basis, at least p) and the last block are kept, with their known projections, and the Krylov
relation continues.

Narrowing the block.  Once every δ ≤ ``NARROW_DELTA`` and the Ritz pairs 2 … q + 1 have δ_i ≤
``NARROW_RITZ_DELTA``, the block may go on with q < p columns: a thick restart onto the q best Ritz
vectors y_i and their residual space (OP y_i − θ_i y_i = V_{j+1} R_j s_i, orthonormalised: an exact
Krylov relation of width q), when the steps predicted from the Chebyshev rate to λ̃_{q+1} times
the cost of a q-column solve are below ``NARROW_MARGIN`` × those of going on (:func:`_narrow_width`;
once, Ritz values and costs only).  A separated bottom eigenvalue (spot: λ₂ ≈ 1.55 λ₁) then costs
3 four-column and 6 one-column solves instead of 7 four-column ones; a cluster keeps the block.

Re-targeting (``retarget=``, an object with the factor's predicted cost; :mod:`torsion.optimal`)
-------------------------------------------------------------------------------------------------
Once every component has δ ≤ ``RETARGET_DELTA`` (so λ̃₁ is within ~δ² of λ₁), the iteration may
refactor at σ' = (1 − ``RETARGET_GAP``) min λ̃₁ (same symbolic analysis) and restart from the
p best Ritz vectors of each component — when :func:`lanczos_retarget_pays`, from the Ritz values
and the costs predicted from the symbolic analysis (no clocks), says the steps it saves cost more
than the factorisation.  L − σ'M that is not positive definite (σ' above λ₁) is refused by the
factorisation; the iteration then goes on with the old factor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["component_dot", "component_gram", "component_apply", "block_lanczos", "LanczosResult",
           "lanczos_retarget_pays", "chebyshev_rate", "DROP", "DEGENERATE", "RETARGET_DELTA", "RETARGET_GAP"]

DROP = 1e-10               # a direction shorter than this × its image is numerically in the basis
DEGENERATE = 1e-10         # Ritz values within this × θ₁ of the largest are one repeated eigenvalue
RETARGET_DELTA = 1e-2      # re-targeting is considered once every δ is below this
RETARGET_GAP = 0.01        # σ' = min λ̃₁ − max(RETARGET_GAP, RETARGET_DELTA_MULT δ) (min λ̃₁ − σ)
RETARGET_DELTA_MULT = 2.0
RETARGET_MARGIN = 0.8      # ... and done only when predicted to cost < 0.8 × going on
RESTART_CLUSTER = 2.0      # after it, the block holds the Ritz values with λ̃ − σ' ≤ 2 (λ̃₁ − σ')
NARROW_DELTA = 0.1         # the block width is reconsidered once every δ is below this
NARROW_RITZ_DELTA = 0.1    # ... to q columns when the Ritz pairs 2 … q + 1 have δ_i below this (λ̃_i to ~1 %)
NARROW_MARGIN = 0.8        # ... and narrowed only when predicted to cost < 0.8 × going on


# --------------------------------------------------------------------------------------------
# per-component linear algebra (vectors hold every component; coefficients are per component)
# --------------------------------------------------------------------------------------------

def component_dot(labels, k, x, y):
    """Per-component Σ conj(x) y, shape (k,) (real for real vectors).  One BLAS call for one
    component; for several, bincounts of the elementwise products."""
    if k == 1:
        return np.array([np.vdot(x, y)])
    p = np.conj(x) * y
    if not np.iscomplexobj(p):
        return np.bincount(labels, p, minlength=k)
    return np.bincount(labels, p.real, minlength=k) + 1j * np.bincount(labels, p.imag, minlength=k)


def component_gram(labels, k, X, Y):
    """(k, q, r) per-component Gram matrices Σ conj(X_i) Y_j of X (N, q) and Y (N, r): one BLAS
    product Xᴴ Y for one component (without forming conj(X))."""
    if k == 1:
        from scipy.linalg import blas
        if np.iscomplexobj(X) or np.iscomplexobj(Y):
            return blas.zgemm(1.0, np.asarray(X, complex), np.asarray(Y, complex), trans_a=2)[None]
        return blas.dgemm(1.0, X, Y, trans_a=1)[None]
    q, r = X.shape[1], Y.shape[1]
    G = np.empty((k, q, r), np.result_type(X, Y))
    for i in range(q):
        for j in range(r):
            G[:, i, j] = component_dot(labels, k, X[:, i], Y[:, j])
    return G


def component_apply(labels, k, B, Y):
    """B @ Y per component: B (N, m), Y (k, m, c) → (N, c) (row i uses Y[labels[i]]); one
    component: column-major, as the Gram products read it (BLAS takes no copy)."""
    if k == 1:
        return (Y[0].T @ B.T).T
    return np.einsum("nm,nmc->nc", B, Y[labels])


class Components:
    """The rows of each connected component, contiguous: ``order`` sorts the rows by label (None
    when they already are), ``bounds[c]:bounds[c + 1]`` are component c's rows in that order.
    Gram matrices, dot products and block combinations per component are then one BLAS call per
    component (a loop over the components, up to ``LOOP_BELOW`` of them) or, for many small
    components, segment sums (``np.add.reduceat``) over the rows."""

    LOOP_BELOW = 64

    def __init__(self, labels, k):
        labels = np.asarray(labels, np.int64)
        self.k, self.n = int(k), labels.size
        ordered = bool(np.all(labels[1:] >= labels[:-1])) if labels.size > 1 else True
        self.order = None if ordered else np.argsort(labels, kind="stable")
        self.inverse = None if ordered else np.argsort(self.order)
        self.labels = labels if ordered else labels[self.order]
        self.bounds = np.searchsorted(self.labels, np.arange(self.k + 1))
        self.counts = np.diff(self.bounds)

    def sort(self, X):
        """Rows of X (original order) in component order."""
        return X if self.order is None else X[self.order]

    def unsort(self, X):
        return X if self.order is None else X[self.inverse]

    def expand(self, per_component):
        """Per-component values (k, ...) repeated on each component's rows."""
        return per_component[0:1].repeat(self.n, axis=0) if self.k == 1 else \
            np.repeat(per_component, self.counts, axis=0)

    def dot(self, x, y):
        """(k,) per-component Σ conj(x) y."""
        if self.k == 1:
            return np.array([np.vdot(x, y)])
        return np.add.reduceat(np.conj(x) * y, self.bounds[:-1])

    def gram(self, X, Y):
        """(k, q, r) per-component Xᴴ Y."""
        if self.k == 1:
            return component_gram(None, 1, X, Y)
        q, r = X.shape[1], Y.shape[1]
        G = np.empty((self.k, q, r), np.result_type(X, Y))
        if self.k < self.LOOP_BELOW:
            for c in range(self.k):
                a, b = self.bounds[c], self.bounds[c + 1]
                G[c] = np.conj(X[a:b]).T @ Y[a:b]
        else:
            for i in range(q):
                G[:, i, :] = np.add.reduceat(np.conj(X[:, i])[:, None] * Y, self.bounds[:-1], axis=0)
        return G

    def apply(self, B, Y):
        """(N, c): each component's rows of B (N, m) times its Y[c] (m, c) (one component:
        column-major, :func:`component_apply`)."""
        if self.k == 1:
            return component_apply(None, 1, B, Y)
        out = np.zeros((B.shape[0], Y.shape[2]), np.result_type(B, Y))
        if self.k < self.LOOP_BELOW:
            for c in range(self.k):
                a, b = self.bounds[c], self.bounds[c + 1]
                out[a:b] = B[a:b] @ Y[c]
        else:
            for i in range(B.shape[1]):
                out += B[:, i:i + 1] * np.repeat(Y[:, i, :], self.counts, axis=0)
        return out


def _pow2_scale(a, even=False):
    """Per batch entry, the exponent e with a · 2^−e of unit size (``even``: e even, so that
    square roots stay exact under the scaling)."""
    e = np.frexp(np.where(a > 0, a, 1.0))[1].astype(np.int64)
    if even:
        e += e & 1
    return e


def _eigh_unit(H, even=False):
    """eigh of a batch (b, m, m) of Hermitian matrices, each scaled by an exact power of two to
    unit size first: (eigenvalues (b, m) ascending, eigenvectors (b, m, m)).  A matrix and its
    2^k multiple give the same eigenvectors and eigenvalues scaled by 2^k, bit for bit."""
    H = 0.5 * (H + np.conj(np.swapaxes(H, 1, 2)))
    size = np.max(np.abs(np.diagonal(H, axis1=1, axis2=2)), axis=1)
    e = _pow2_scale(size, even)
    f = np.ldexp(1.0, -e)
    w, U = np.linalg.eigh(H * f[:, None, None])
    return w * np.ldexp(1.0, e)[:, None], U


def _m_orthonormalize(parts, W, Md, ref):
    """Per component, an M-orthonormal Q (N, p) and R (k, p, p) with W ≈ Q R: directions of W
    whose squared M-norm is below DROP² × ``ref`` (k,) are dropped (zero columns of Q, zero rows
    of R), the kept ones come first.  Returns (Q, R, rank per component)."""
    G = parts.gram(W, Md[:, None] * W)
    ev, U = _eigh_unit(G, even=True)
    ev, U = ev[:, ::-1], U[:, :, ::-1]                   # largest first: the kept directions lead
    keep = ev > (DROP * DROP) * ref[:, None]
    s = np.sqrt(np.where(keep, ev, 1.0))
    C = U * np.where(keep, 1.0 / s, 0.0)[:, None, :]
    R = np.where(keep, s, 0.0)[:, :, None] * np.conj(np.swapaxes(U, 1, 2))
    return parts.apply(W, C), R, keep.sum(axis=1)


# --------------------------------------------------------------------------------------------
# the re-targeting decision
# --------------------------------------------------------------------------------------------

def chebyshev_rate(lam1, lam_next, sigma):
    """Predicted error reduction per block step of shift-invert Lanczos at shift σ for the bottom
    eigenvalue λ₁ when the block's next eigenvalue outside it is λ_next:
    1/(r + √(r² − 1)), r = 1 + 2 (λ_next − λ₁)/(λ₁ − σ) (Chebyshev polynomials on [0, μ_next])."""
    g = np.maximum((np.asarray(lam_next, float) - lam1) / np.maximum(lam1 - sigma, 1e-300), 0.0)
    with np.errstate(over="ignore"):
        return 1.0 / (np.sqrt(g + 1.0) + np.sqrt(g)) ** 2          # = 1/(r + √(r² − 1)), no overflow


def lanczos_retarget_pays(delta, tol, lam1, next_now, next_new, sigma, sigma_new, factor_cost, step_now,
                          step_new) -> bool:
    """Whether refactoring at σ' and restarting is predicted to cost less than going on: the
    block steps still needed at the current shift, log(tol/δ)/log ρ(σ), each costing
    ``step_now``, against one numeric factorisation (``factor_cost``) plus 1 + log(tol/δ)/log ρ(σ')
    steps of the restarted block, ``step_new`` each (ρ: :func:`chebyshev_rate` with the first
    Ritz value outside the block, ``next_now`` / ``next_new``; the slowest component counts;
    costs in one-column solves).  Ritz values and costs only: no clocks, the same decision on
    every run and at every scale."""
    if not (delta > tol):
        return False
    rho0 = float(np.max(chebyshev_rate(lam1, next_now, sigma)))
    rho1 = float(np.max(chebyshev_rate(lam1, next_new, sigma_new)))
    if not (0.0 < rho1 < 1.0 and 0.0 < rho0 < 1.0):
        return False
    need = np.log(tol / delta)
    n0 = need / np.log(rho0)
    n1 = 1.0 + need / np.log(rho1)
    return bool(factor_cost + step_new * n1 < RETARGET_MARGIN * step_now * n0)


# --------------------------------------------------------------------------------------------
# the iteration
# --------------------------------------------------------------------------------------------

@dataclass
class LanczosResult:
    """What :func:`block_lanczos` returns: per component the M-normalised Ritz vector ``x`` (all
    components in one (N,) array), its Rayleigh quotient ``lam`` (k,), ``residual`` δ (k,), the
    energy-norm bound ``energy_residual`` η (k,), ``steps`` (block steps), ``solves`` (columns
    solved), ``sigma`` (the shift of the last factor), ``retarget`` (σ' or None / NaN refused),
    ``history`` (min λ̃ per step), ``restarts`` and ``widths`` (the columns of each block step)."""

    x: np.ndarray
    lam: np.ndarray
    residual: np.ndarray
    energy_residual: np.ndarray
    steps: int
    solves: int
    sigma: float
    retarget: float | None = None
    history: list = field(default_factory=list)
    restarts: int = 0
    widths: list = field(default_factory=list)


def _ritz(T, m, p_last, R_last, frozen):
    """Largest Ritz pair of each component from T[:, :m, :m]: (θ (k,), s (k, m, 1), all Ritz
    values (k, m) descending, δ (k,))."""
    w, S = _eigh_unit(T[:, :m, :m])
    w, S = w[:, ::-1], S[:, :, ::-1]
    theta = w[:, 0]
    s = S[:, :, :1]
    last = s[:, m - p_last:m, 0]                                        # (k, p_last)
    rop = np.einsum("kij,kj->ki", R_last, last)
    delta = np.sqrt(np.sum(np.abs(rop) ** 2, axis=1)) / np.where(theta > 0, theta, 1.0)
    delta = np.where((theta > 0) & ~frozen, delta, 0.0)
    return theta, S, w, delta


def block_lanczos(op, L, Md, labels, k, X0, tol, maxiter, retarget=None, max_basis=None,
                  solve_cost=None) -> LanczosResult:
    """Shift-invert block Lanczos for the smallest eigenpair of every component (module
    docstring).

    ``op``: ``op(B)`` = (L − σM)⁻¹ B for (N, c) blocks, with ``op.shift`` = σ (below the
    spectrum); with ``retarget`` (the same object, or None) also ``op.retarget(σ')`` → bool (refactor
    at σ'; False: refused, the old factor kept) and ``op.factor_cost`` (a numeric factorisation in
    one-column solves).  ``labels`` (N,): the component of each row, ``k`` components.  ``X0``
    (N, p): the start block (any scale; per component, directions it lacks are dropped, and a
    component it misses entirely starts from ones).  ``tol``: δ per component; ``maxiter``: block
    steps in all (restarts included).  ``max_basis``: columns kept before a thick restart
    (default max(8p, 48)).  ``solve_cost(c)``: the cost of a c-column solve in one-column solves
    (for the re-targeting decision; default c).
    """
    N, p = X0.shape
    dtype = np.result_type(X0.dtype, L.dtype, np.float64)
    parts = Components(labels, k)
    X0 = parts.sort(np.asarray(X0, dtype))
    Md = parts.sort(np.asarray(Md, float))
    if parts.order is None:
        solve, Lmul = op, (lambda x: L @ x)
    else:                                        # rows grouped by component inside, the caller's order outside
        def solve(B):
            return parts.sort(np.asarray(op(parts.unsort(B))).reshape(B.shape))

        def Lmul(x):
            return parts.sort(L @ parts.unsort(x))
    # exact power-of-two units (no overflow at any mesh scale, bit-for-bit scale invariance):
    # M̂ = M 2^−eM (eM even: √ stays exact), L̂ = L 2^−f, λ̂ = λ 2^(eM − f), OP̂ = 2^f A⁻¹ M̂
    eM = int(_pow2_scale(np.array([float(np.max(Md))]), even=True)[0])
    dL = float(np.max(np.abs(L.diagonal()))) if L.shape[0] else 0.0
    f = int(_pow2_scale(np.array([dL]))[0]) if dL > 0 else 0
    to_hat = np.ldexp(1.0, eM - f)              # λ̂ = λ · to_hat
    Md = Md * np.ldexp(1.0, -eM)
    Lscale = np.ldexp(1.0, -f)
    opscale = np.ldexp(1.0, f)
    Mcol = Md[:, None]
    # the right-hand sides M̂ V_j are formed as (2^f M̂) V_j: the solve returns 2^f A⁻¹ M̂ V_j = OP̂ V_j
    # with the same bits as multiplying its result by 2^f (a power of two scales every operation of
    # a linear solve exactly — and torsion's solve takes each column to its own power-of-two size
    # first anyway), one pass over the block less per step; kept apart when 2^f M̂ could leave the
    # normal range
    fold = abs(f) <= 256
    Mop = Mcol * opscale if fold else Mcol
    post = 1.0 if fold else opscale
    max_basis = max(int(max_basis or max(8 * p, 48)), 3 * p)
    cap = max_basis + p
    solve_cost = solve_cost or (lambda c: float(c))
    frozen = np.zeros(k, bool)
    hist, widths = [], []
    solves = restarts = steps = 0
    sigma = float(op.shift) * to_hat
    decided = retarget is None
    narrowed = False
    sigma_new = None
    x_done = np.zeros(N, dtype)                 # converged components' vectors (frozen rows)
    delta_done = np.zeros(k)
    eta_done = np.zeros(k)

    def start(X):
        V = np.zeros((N, cap), dtype, order="F")
        T = np.zeros((k, cap, cap), dtype)
        ref = np.real(np.diagonal(parts.gram(X, Mcol * X), axis1=1, axis2=2)).max(axis=1)
        Q, _, rank = _m_orthonormalize(parts, X, Md, np.where(ref > 0, ref, 1.0))
        w = max(int(rank.max()), 1)
        V[:, :w] = Q[:, :w]
        return V, T, [(0, w)], rank

    def live_rows():
        return parts.expand(~frozen)[:, None]

    V, T, blocks, rank = start(X0)
    if np.any(rank == 0):                      # a component the start block misses: ones there
        X0 = X0.copy()
        X0[parts.expand(rank == 0), 0] = 1.0
        V, T, blocks, rank = start(X0)
    Xref = X0
    theta = np.zeros(k)
    delta = np.full(k, np.inf)
    while True:
        c0, w = blocks[-1]
        m = c0 + w
        Wimg = np.asarray(solve(Mop * V[:, c0:m])).reshape(N, w)      # (layout kept: F from the factor)
        if post != 1.0:
            Wimg = Wimg * post
        solves += w
        widths.append(w)
        steps += 1
        if frozen.any():
            Wimg = Wimg * live_rows()
        MW = Mcol * Wimg
        ref = np.real(np.diagonal(parts.gram(Wimg, MW), axis1=1, axis2=2)).max(axis=1)
        W = Wimg
        # classical Gram–Schmidt twice: first against the last two blocks — the only ones OP V_j
        # meets in exact arithmetic (T is block tridiagonal, an arrow after a thick restart) and
        # so the only large projections — then against the whole basis (the reorthogonalisation:
        # round-off and the lost orthogonality); one pass over the basis per step instead of two
        # (M W of the first pass is the one the norms above used)
        lo = blocks[-2][0] if len(blocks) > 1 else 0
        for a0 in (lo, 0):
            if MW is None:
                MW = Mcol * W
            H = parts.gram(V[:, a0:m], MW)
            W = W - parts.apply(V[:, a0:m], H)
            T[:, a0:m, c0:m] += H
            MW = None
        Q, R, rank = _m_orthonormalize(parts, W, Md, np.where(ref > 0, ref, 1.0))
        theta, S, wall, delta = _ritz(T, m, w, R, frozen)
        hist.append(float(np.min(sigma + 1.0 / theta[theta > 0])) if np.any(theta > 0) else np.nan)
        newly = ~frozen & ((delta <= tol) | (rank == 0))
        if newly.any():                         # freeze: keep the component's Ritz vector
            y = _ritz_vector(parts, V[:, :m], S, wall, Xref, Md)
            rows = parts.expand(newly)
            x_done[rows] = y[rows]
            delta_done[newly] = delta[newly]
            eta_done[newly] = _energy_bound(parts, Lmul, Lscale, Md, sigma, Q, R, S[:, m - w:m, 0], theta)[newly]
            frozen |= newly
        if frozen.all() or steps >= maxiter:
            break
        if not decided and np.all(frozen | (delta <= RETARGET_DELTA)) and m > p:
            decided = True
            act = ~frozen
            lam = sigma + 1.0 / np.where(wall[act] > 0, wall[act], np.nan)           # ascending λ̃
            lam = np.where(np.isfinite(lam), lam, np.inf)
            dmax = float(np.max(delta[act]))
            # σ' below min λ̃₁ by RETARGET_GAP of λ̃₁ − σ, or by 2δ of it when δ is larger (an
            # eigenvalue lies within δ (λ̃ − σ) of λ̃: Krylov–Weinstein, in μ)
            l1 = float(np.min(lam[:, 0]))
            s_new = l1 - (l1 - sigma) * max(RETARGET_GAP, RETARGET_DELTA_MULT * dmax)
            # the restarted block: the Ritz values near the new shift (a cluster), at most p
            near = lam - s_new <= RESTART_CLUSTER * (lam[:, :1] - s_new)
            q = int(min(p, max(1, near[:, :p].sum(axis=1).max())))
            nxt_now = lam[:, p] if lam.shape[1] > p else np.full(lam.shape[0], np.inf)
            nxt_new = lam[:, q] if lam.shape[1] > q else np.full(lam.shape[0], np.inf)
            if s_new > sigma and lanczos_retarget_pays(dmax, tol, lam[:, 0], nxt_now, nxt_new, sigma, s_new,
                                                       op.factor_cost, solve_cost(p), solve_cost(q)):
                if op.retarget(s_new / to_hat):
                    sigma_new = sigma = s_new
                    Y = parts.apply(V[:, :m], S[:, :m, :q])
                    V, T, blocks, rank = start(Y * live_rows())
                    restarts += 1
                    continue
                sigma_new = np.nan
        rmax = int(rank.max())
        if not narrowed and m > w and np.all(frozen | (delta <= NARROW_DELTA)):
            q = _narrow_width(R[:, :rmax], S[:, m - w:m], wall, theta, frozen, sigma, tol, w, solve_cost)
            if q < w:                           # thick restart onto q Ritz vectors and their residual space
                narrowed = True
                Bc = np.einsum("kij,kjq->kiq", R[:, :rmax], S[:, m - w:m, :q])   # OP y_i − θ_i y_i = Q Bc_i
                U, Rq = np.linalg.qr(Bc)                                        # Q Bc = (Q U) Rq
                V, T, blocks = _thick_restart(parts, V[:, :m], S, wall, q, parts.apply(Q[:, :rmax], U), Rq, cap)
                restarts += 1
                continue
        if m + rmax > max_basis:                # thick restart: the best Ritz vectors + the new block
            q = min(m, max(p, max_basis // 2))
            Bc = np.einsum("kij,kjq->kiq", R[:, :rmax], S[:, m - w:m, :q])       # (k, rmax, q) coupling
            V, T, blocks = _thick_restart(parts, V[:, :m], S, wall, q, Q[:, :rmax], Bc, cap)
            restarts += 1
            continue
        V[:, m:m + rmax] = Q[:, :rmax]
        T[:, m:m + rmax, c0:m] = R[:, :rmax]
        blocks.append((m, rmax))
    # components still running: their current Ritz vector
    c0, w = blocks[-1]
    m = c0 + w
    act = ~frozen
    x = x_done
    if act.any():
        y = _ritz_vector(parts, V[:, :m], S, wall, Xref, Md)
        rows = parts.expand(act)
        x[rows] = y[rows]
        delta_done[act] = delta[act]
        eta_done[act] = _energy_bound(parts, Lmul, Lscale, Md, sigma, Q, R, S[:, m - w:m, 0], theta)[act]
    nrm = np.sqrt(np.maximum(parts.dot(x, Md * x).real, 1e-300))
    x = x / parts.expand(nrm)
    lam = parts.dot(x, Lmul(x)).real * Lscale / to_hat                      # x̂ᴴ L̂ x̂, in λ's units
    x = parts.unsort(x * np.ldexp(1.0, -eM // 2))                          # ‖x‖_M = 1
    back = 1.0 / to_hat
    return LanczosResult(x, lam, delta_done, eta_done, steps, solves, sigma * back,
                         None if sigma_new is None else sigma_new * back, [h * back for h in hist], restarts, widths)


def _thick_restart(parts, V, S, wall, q, Qn, C, cap):
    """The basis [y_1 … y_q, Qn] of a thick restart (Wu & Simon 2000): the q best Ritz vectors
    y = V S[:, :q], then the next block Qn with OP y_i − θ_i y_i = Qn C_i, so that T starts as
    diag(θ_1 … θ_q) with the coupling C below it.  Returns (V, T, blocks)."""
    N, k, c = V.shape[0], S.shape[0], Qn.shape[1]
    Vn = np.zeros((N, cap), np.result_type(V, Qn), order="F")
    Vn[:, :q] = parts.apply(V, S[:, :V.shape[1], :q])
    Vn[:, q:q + c] = Qn
    T = np.zeros((k, cap, cap), Vn.dtype)
    idx = np.arange(q)
    T[:, idx, idx] = wall[:, :q]
    T[:, q:q + c, :q] = C
    return Vn, T, [(0, q), (q, c)]


def _narrow_width(R, S_last, wall, theta, frozen, sigma, tol, w, solve_cost) -> int:
    """The block width q ≤ w predicted to reach ``tol`` at the least cost: the steps
    log(tol/δ)/log ρ_q (ρ_q: :func:`chebyshev_rate` from λ̃₁ to λ̃_{q+1}, the slowest component)
    times ``solve_cost(q)``; a width q < w is considered only when the Ritz pairs 1 … q + 1 all have
    δ_i ≤ ``NARROW_RITZ_DELTA`` (so that λ̃_{q+1}, which bounds λ_{q+1} from above, is within
    ~δ_i² of an eigenvalue), and
    taken only when predicted below ``NARROW_MARGIN`` × the cost of width w.  Ritz values and
    costs only: the same decision on every run and at every scale."""
    act = ~frozen
    if not act.any():
        return w
    th = wall[act]                                                      # (a, m) descending θ
    lam = sigma + 1.0 / np.where(th > 0, th, np.nan)
    lam = np.where(np.isfinite(lam), lam, np.inf)                       # ascending λ̃
    rop = np.einsum("kij,kjm->kim", R, S_last)[act]                     # (a, r, m) residual coefficients
    d_all = np.sqrt(np.sum(np.abs(rop) ** 2, axis=1)) / np.where(th > 0, th, 1.0)
    need = np.log(tol / max(float(np.max(np.sqrt(np.sum(np.abs(rop[:, :, 0]) ** 2, axis=1)) /
                                            np.where(th[:, 0] > 0, th[:, 0], 1.0))), tol * 1.0000001))

    def cost(q):
        nxt = lam[:, q] if lam.shape[1] > q else np.full(lam.shape[0], np.inf)
        rho = float(np.max(chebyshev_rate(lam[:, 0], nxt, sigma)))
        return solve_cost(q) * need / np.log(rho) if 0.0 < rho < 1.0 else (0.0 if rho == 0.0 else np.inf)

    now = cost(w)
    best, q_best = now, w
    for q in range(1, w):
        if lam.shape[1] > q and np.all(d_all[:, :q + 1] <= NARROW_RITZ_DELTA):
            c = cost(q)
            if c < best:
                best, q_best = c, q
    return q_best if best < NARROW_MARGIN * now else w


def _ritz_vector(parts, V, S, wall, Xref, Md):
    """Per component the Ritz vector of the largest θ — or, when Ritz values within
    ``DEGENERATE`` × θ of it form a numerically repeated eigenvalue (an exact symmetry: the
    torus of revolution, the stripe energy's ψ ↦ iψ pair), the M-orthogonal projection of the
    first start column that has one (≥ 1e-3 of the largest) onto their Ritz space: a choice that
    does not depend on round-off, as the single-vector iterations' do."""
    m = V.shape[1]
    y = parts.apply(V, S[:, :m, :1])[:, 0]
    close = wall[:, :m] >= wall[:, :1] * (1.0 - DEGENERATE)
    many = np.flatnonzero(close.sum(axis=1) > 1)
    if many.size == 0:
        return y
    C = parts.gram(V, Md[:, None] * Xref)                               # Vᴴ M X0, (k, m, p)
    for c in many:
        cols = np.flatnonzero(close[c])
        a = np.conj(S[c][:, cols]).T @ C[c]                              # (q, p): the start columns' projections
        nrm = np.sqrt(np.sum(np.abs(a) ** 2, axis=0))
        j = int(np.flatnonzero(nrm >= 1e-3 * nrm.max())[0]) if nrm.max() > 0 else 0
        lo, hi = parts.bounds[c], parts.bounds[c + 1]
        y[lo:hi] = V[lo:hi] @ (S[c][:, cols] @ a[:, j])
    return y


def _energy_bound(parts, Lmul, Lscale, Md, sigma, Q, R, s_last, theta):
    """η ≤ ‖V_{j+1} R_j s_j‖_Â / √θ per component (module docstring; Â = L̂ − σ̂M̂, L̂ = Lscale · L):
    one product with L."""
    c = np.einsum("kij,kj->ki", R, s_last)                 # coefficients of the residual in Q
    r = parts.apply(Q, c[:, :, None])[:, 0]
    a = parts.dot(r, Lmul(r) * Lscale - sigma * (Md * r)).real
    return np.sqrt(np.maximum(a, 0.0) / np.where(theta > 0, theta, np.inf))
