"""Globally optimal ("smoothest") n-direction fields of Knöppel et al. 2013 for any connection.

Why this file is long: besides the field it holds the set-up of both eigen-solvers (the shift,
the factor or multigrid, the start block) and the LOBPCG inverse iteration itself in its
block-one and block forms (multigrid's, and ``method="lobpcg"``), both with the re-targeting;
the default with a factorisation, shift-invert block Lanczos, lives in
:mod:`torsion.solvers.eigen`.

The smoothest field is the eigenvector of the smallest eigenvalue of

    L u = λ M u,        E(u) = uᴴ L u  subject to  uᴴ M u = 1,

with ``(L, M)`` a connection Laplacian of :mod:`torsion.laplacian` (paper Sec. 4.2) and ``u`` the
power representation of the n-field (u = z^n).  The energy is exactly the Dirichlet energy of
the connection Laplacian for the chosen connection — faces: Σ_e w_e |u_L − e^{inα_e} u_R|² with
α = α^LC, the hinge η or α^LC + a torsion τ (Eq. 11); vertices: Σ_e w_e |u_j − e^{in(ρ_e+β_e)} u_i|²
with a primal torsion 1-form β — so the returned ``eigenvalue`` *is* the energy of the returned
field (and not a differently weighted energy, cf. geometry-central issue #71).  The minimiser is
unique up to a global phase e^{iφ} (a rotation of the whole field); we fix it on each connected
component so that ⟨r, u⟩_M is real and positive for the first smooth start field r
(:func:`smooth_start_block`) not orthogonal to u — unlike the element of largest |u|, which
round-off picks among equals on symmetric meshes, a continuous choice.

Solver (one set-up, then a Krylov iteration on it)
--------------------------------------------------
``A = L − σM`` with σ below the smallest eigenvalue (:func:`torsion.solvers.shifted_factor`:
σ = −ε, ε = 1e-8 · tr L / tr M, when L + εM is positive definite; the Gershgorin bound of
M^{-1/2} L M^{-1/2} when it is not — connection Laplacians with cotan weights are indefinite on
strongly obtuse meshes) is set up once.

**With a factorisation (the default), shift-invert block Lanczos** (:func:`torsion.solvers.eigen.block_lanczos`,
``method="lanczos"``): the Krylov space of OP = A⁻¹M from a start block of p = 4 smooth fields
derived from the mesh (:func:`smooth_start_block`: the coordinate axes projected into the frames,
which on a round sphere span the 3-fold bottom eigenspace, and one modulated by a generic plane
wave; no random numbers), one p-column solve per step, full re-orthogonalisation, Rayleigh–Ritz
on the whole space.  A cluster of ≤ 4 bottom eigenvalues is taken as a whole and the rate is
that of the gap to the next (Chebyshev: ~4 steps on the icospheres' cluster 2.4e-4 λ wide,
where the block-one inverse iteration needed 13–16).  It stops at δ = ‖A⁻¹(L u − λ M u)‖_M ≤ tol
(‖u‖_M = 1), ARPACK's criterion, hence ``scipy.sparse.linalg.eigsh``'s ``tol``; sin∠_M(u, E) ≤
δ (λ_out − σ)/(λ_out − λ) for the eigenspace E of the bottom eigenvalue (or cluster) and λ_out
the next, checked against eigsh in ``tests/test_eigen.py``.  Every small dense problem is
brought to unit size by an exact power of two: a mesh scaled by 2^k gives the same iteration,
bit for bit.  An exactly repeated eigenvalue (a symmetric mesh) returns the M-projection of the
first start field onto the cluster's Ritz space.

**With multigrid, or ``method="lobpcg"``**: ``T ≈ A⁻¹`` inside a locally optimal
block inverse iteration (LOBPCG, Knyazev 2001): p Ritz vectors X (``block=p``, default 1),
their preconditioned residuals W = T (L X − M X Λ) and the
previous updates P, both made M-orthogonal to X; each step is one p-column solve (one pass
over the factor serves all p columns) and one Rayleigh–Ritz on span{X, W, P} per component.
With an exact T this contains block inverse iteration and converges at least as fast.  Its
rate is set by the gap between the smallest eigenvalue and the (p+1)-th, not the second.
**Returned**: per component the Ritz vector of the *smallest* Ritz value.

**Re-targeting** (on by default with a factorisation; ``retarget=False`` turns it off; the
Lanczos form, with δ ≤ 1e-2 and predicted costs in column solves, is described in
:mod:`torsion.solvers.eigen`; the LOBPCG form here): once
every component's smallest Ritz pair has η ≤ ``RETARGET_ETA`` = 3e-2 (so θ − λ ≲ η² θ ≈ 1e-3 θ)
— decided once, at that step — and if the predicted cost says it pays (:func:`_retarget_pays`:
the steps still needed at the observed rate of η against one numeric factorisation plus the
steps at the shifted rate), the first factor is freed and A is factored once more as L − σM with
σ = (1 − ``RETARGET_GAP``) θ_min = 0.99 θ_min — same symbolic analysis, one numeric
factorisation, one factor held at a time.  The factorisation's cost is *predicted from the
symbolic analysis*, ``REFACTOR_STEPS + flops / (REFACTOR_FLOPS_PER_ENTRY · nnz(factor))`` steps
of the block-one iteration (predicted 4.4–7.7, measured 2.7–11.7 for the face and vertex
fields of 5k–328k rows, CHOLMOD, one thread: ``benchmarks/bench_optimal_costmodel.py``), and a step of block size p costs 1 + ``BLOCK_STEP_COST`` (p − 1) of them: no clock is
read, so the decision — and the result, bit for bit — is the same on every run and at every
scale.  The new factor is kept only if it is positive definite (σ below the spectrum);
otherwise (σ above λ₁: the iteration was heading for a higher eigenvalue) the original shift
is factored again and ``info["retarget"]`` is NaN.  The rate becomes (λ₁ − σ)/(λ_{p+1} − σ).
The stopping test keeps its meaning: η is then computed with (L − σM)⁻¹ ⪰ (L + εM)⁻¹ (Loewner
order, σ > −ε), so it bounds the η of the unshifted definition below.

**Measured (issue 20; ``benchmarks/bench_optimal_eigen.py``, ``bench_optimal.py``, results in
``benchmarks/results/optimal_eigen.txt``, docs/speed.md)**: from (L, M), the Lanczos solve of
the α^LC face field takes 16 column solves (4 steps) on the icospheres at 82k and 328k faces and
22 on the genus-5 mesh (with one re-targeting), against 14–17 and 11 steps of one column for the
block-one LOBPCG and 21 for ARPACK (eigsh, ncv = 20) on the same factor; 1.15–1.26× one
cholespy factor + solve on the icospheres (LOBPCG 1.46–2.14×, eigsh 1.82–1.97×).

* ``solver="direct"`` (also accepted: ``"cholesky"``, its 0.1 name): T = one sparse Cholesky
  factorisation of A through :mod:`torsion.solvers` — complex Hermitian LLᴴ (CHOLMOD) for the
  complex connection Laplacians, real for the real stripe energy; no real 2N × 2N form.
* ``solver="amg"``: T = one V-cycle of complex smoothed-aggregation multigrid (pyamg, Hermitian)
  whose near-null-space candidate is the field *parallel-transported along a spanning tree*
  (gauge-covariant aggregation: locally it is what the operator annihilates).
* ``solver="auto"``: ``"direct"`` whenever the factor predicted by the symbolic analysis fits the
  memory budget (:mod:`torsion.solvers.policy`), ``"amg"`` otherwise.  (0.1 picked AMG above a
  fixed size: 131 iterations per field and 154 s on an 82k-face genus-5 mesh where the direct
  path is several times faster.)

Connected components are independent problems: the iteration keeps one normalised field and one
eigenvalue per component (the Rayleigh–Ritz step is batched over components).

LOBPCG's convergence is measured in the energy norm, η = ‖L x − λ M x‖_{A⁻¹} / ‖x‖_A (with T r ≈ A⁻¹ r,
so it costs one dot product): η² bounds the energy excess of the components of x far from λ, so
stopping at η ≤ tol leaves the energy within about tol² · λ of the smallest eigenvalue plus the
spread of any eigenvalues within tol · λ of it, and the field accurate to about tol · λ / gap.
(A plain ‖r‖_{M⁻¹} is dominated by tiny high-frequency components and is a poor stopping rule.)
Default tol: 1e-6 with a factorisation (extra iterations are cheap), 1e-4 with multigrid — which
already gives fields within 0.05° (median) of the converged ones on the shared test meshes.  On
nearly symmetric surfaces (round spheres: a 3-fold complex cluster of width ~1e-4 · λ) fields of
the cluster are not told apart at tol = 1e-4; pass a smaller tol to resolve the cluster.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from . import laplacian as lap
from ._checks import check_n
from .errors import InputError
from .field_result import OptimalField
from .intrinsic.transfer import default_intrinsic, resolve as resolve_intrinsic, resolve_faces
from .mesh import Mesh, TorsionWarning, as_mesh
from .solvers import (AMGPreconditioner, Analysis, NotPositiveDefinite, default_shift, fits_in_memory,
                      hermitian_lower, shifted_factor, shifted_values)
from .solvers.eigen import block_lanczos, component_apply as _apply, component_dot as _cdot, \
    component_gram as _gram

__all__ = ["OptimalField", "optimal_field", "smoothest_field", "smallest_eigenpairs",
           "tree_parallel_field", "smooth_start_block", "SOLVERS", "METHODS"]

SOLVERS = ("auto", "direct", "cholesky", "amg")
DEFAULT_TOL = {"direct": 1e-6, "cholesky": 1e-6, "amg": 1e-4}
DEFAULT_BLOCK = {"direct": 1, "cholesky": 1, "amg": 1}   # measured: see the module docstring
DEFAULT_RETARGET = {"direct": True, "cholesky": True, "amg": False}   # (multigrid has nothing to refactor)
RETARGET_ETA = 3e-2        # refactor at a shift near the smallest Ritz value once every η ≤ this
RETARGET_GAP = 0.01        # σ = (1 − RETARGET_GAP) θ_min
RETARGET_MARGIN = 0.8      # ... and only when predicted to take < 0.8 × the time without
# predicted cost of one numeric factorisation, in steps of the block-one iteration, from the symbolic
# analysis alone (no clocks: the decision is the same on every run and at every scale):
# REFACTOR_STEPS + flops / (REFACTOR_FLOPS_PER_ENTRY · nnz(factor)).  Fitted to CHOLMOD (one thread,
# complex connection Laplacians of 5k–328k rows: within 0.64–1.64× of the measured ratio,
# ``benchmarks/bench_optimal_costmodel.py``, ``benchmarks/results/optimal_opt2.txt``)
REFACTOR_STEPS = 4.0
REFACTOR_FLOPS_PER_ENTRY = 170.0
BLOCK_STEP_COST = 0.9      # each further Ritz vector adds ≈ 0.9 block-one steps to a step (measured, p = 2, 3)
# the same for the Lanczos iteration, in one-column solves of the factor: a numeric factorisation
# costs FACTOR_SOLVES + flops / (FACTOR_SOLVES_FLOPS_PER_ENTRY · nnz(factor)) solves, a c-column
# solve BLOCK_SOLVE_COST[c] (CHOLMOD, one thread; benchmarks/bench_optimal_costmodel.py)
FACTOR_SOLVES = 4.0
FACTOR_SOLVES_FLOPS_PER_ENTRY = 40.0
BLOCK_SOLVE_COST = {1: 1.0, 2: 1.5, 3: 2.0, 4: 2.3}
METHODS = ("lanczos", "lobpcg")
DEFAULT_METHOD = {"direct": "lanczos", "cholesky": "lanczos", "amg": "lobpcg"}


# --------------------------------------------------------------------------------------------
# spanning-tree transport (near-null-space candidate and starting guess)
# --------------------------------------------------------------------------------------------

def tree_parallel_field(N: int, a, b, r, labels=None, conj=None) -> np.ndarray:
    """Unit field x with x_a = r x_b along a breadth-first spanning tree of the graph (a, b).

    Exactly parallel along the tree edges (one root per connected component, x_root = 1); the
    other edges carry the holonomy of the loops they close.  ``conj`` (bool per edge, optional):
    on those edges the transport is x_a = r x̄_b (the stripe energy's sheet flips).  The maps
    z ↦ e^{iα} z̄^c from each element to the root are composed by pointer jumping (⌈log2 depth⌉
    vectorised passes): (α, c) ∘ (α', c') = (α + (−1)^c α', c ⊕ c').
    """
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    phi = np.angle(r)
    cj = np.zeros(len(a), bool) if conj is None else np.asarray(conj, bool)
    ids = np.arange(len(a))
    # one edge per element pair (two edges may join the same two vertices, or two faces share two
    # edges, on an intrinsic triangulation: their signed ids must not be summed), no self-pairs
    key = np.minimum(a, b) * np.int64(N) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    keep = order[np.r_[True, key[order][1:] != key[order][:-1]]] if len(order) else order
    keep = keep[a[keep] != b[keep]]
    a, b, ids = a[keep], b[keep], ids[keep]
    # signed edge ids: G[a, b] = +(k+1) (x_a = r x_b), G[b, a] = −(k+1)
    G = sp.csr_matrix((np.concatenate([ids + 1, -(ids + 1)]).astype(float),
                       (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(N, N))
    ncomp, comp = csg.connected_components(G, directed=False)
    pred = np.full(N, -9999, np.int64)
    first = np.full(ncomp, N, np.int64)
    np.minimum.at(first, comp, np.arange(N))
    for c in range(ncomp):                      # one BFS per component (usually one)
        order, p = csg.breadth_first_order(G, int(first[c]), directed=False, return_predecessors=True)
        pred[order] = p[order]
        pred[first[c]] = first[c]
    child = np.flatnonzero(pred != np.arange(N))
    par = pred[child]
    k = np.asarray(G[child, par]).ravel().astype(np.int64) if len(child) else np.zeros(0, np.int64)
    # child = a of edge k (k > 0): x_child = r conj^c(x_par); child = b: x_child = r̄ x_par, or
    # r conj(x_par) on a conjugating edge (x_a = r x̄_b ⇔ x_b = r x̄_a)
    ke = np.abs(k) - 1
    step = np.zeros(N)
    flip = np.zeros(N, bool)
    step[child] = np.where((k > 0) | cj[ke], phi[ke], -phi[ke])
    flip[child] = cj[ke]
    acc = step.copy()
    p = pred.copy()
    for _ in range(64):
        if np.all(p == p[p]):
            break
        acc = acc + np.where(flip, -acc[p], acc[p])
        flip = flip ^ flip[p]
        p = p[p]
    return np.exp(1j * acc)


# --------------------------------------------------------------------------------------------
# preconditioners: T ≈ (L − σM)⁻¹
# --------------------------------------------------------------------------------------------

class _Direct:
    """(L − σM)⁻¹ by one factorisation: ``analysis`` is that of L's lower triangle and ``lower``
    its values (:func:`torsion.solvers.hermitian_lower`), so that every L − σM — the first shift,
    the fixed ``shift`` ε (σ = −ε), a re-targeted σ' — is formed on those values
    (:func:`torsion.solvers.shifted_values`) with no sparse matrix assembled."""

    def __init__(self, L, Md, what, analysis, lower, shift=None):
        if shift is None:
            self.F, self.shift = shifted_factor(L, Md, what=what, analysis=analysis, lower=lower)
        else:
            self.F = analysis.factor(values=shifted_values(analysis, lower, Md, -float(shift)), what=what)
            self.shift = -float(shift)
        self.name = f"direct ({self.F.kind})"
        self._L, self._Md, self._an, self._what, self._lower = L, Md, analysis, what, lower

    def __call__(self, r):
        return self.F.solve(r, check=False, order="F")       # column-major: the Gram products' layout

    @property
    def refactor_steps(self) -> float:
        """Predicted cost of one more numeric factorisation, in steps of the block-one iteration
        (module constants ``REFACTOR_*``; from the symbolic analysis, not from clocks)."""
        an = self._an
        return REFACTOR_STEPS + an.flops / (REFACTOR_FLOPS_PER_ENTRY * max(an.nnz_factor, 1))

    @property
    def factor_cost(self) -> float:
        """Predicted cost of one more numeric factorisation in one-column solves (module constants
        ``FACTOR_SOLVES*``; from the symbolic analysis, not from clocks)."""
        an = self._an
        return FACTOR_SOLVES + an.flops / (FACTOR_SOLVES_FLOPS_PER_ENTRY * max(an.nnz_factor, 1))

    @staticmethod
    def solve_cost(c: int) -> float:
        """Predicted cost of a c-column solve in one-column solves (``BLOCK_SOLVE_COST``)."""
        return float(BLOCK_SOLVE_COST.get(c, BLOCK_SOLVE_COST[max(BLOCK_SOLVE_COST)] * c / max(BLOCK_SOLVE_COST)))

    def retarget(self, sigma: float) -> bool:
        """Refactor as L − σM (same analysis; the old factor is freed first, so one factor is held
        at a time).  False when L − σM is not positive definite — σ was not below the smallest
        eigenvalue — and then the original L − shift·M is factored again."""
        self.F = None                                        # free the first factor before the second
        an, lower, Md = self._an, self._lower, self._Md
        try:
            self.F = an.factor(values=shifted_values(an, lower, Md, sigma), what=self._what, indefinite="raise")
            return True
        except NotPositiveDefinite:
            self.F = an.factor(values=shifted_values(an, lower, Md, self.shift), what=self._what)
            return False


class _AMG:
    name = "amg (complex smoothed aggregation, tree-transport candidate)"

    def __init__(self, A, candidate):
        self.P = AMGPreconditioner(A, candidate, check=False)

    def __call__(self, r):
        if r.ndim == 1:
            return self.P(r)
        return np.column_stack([self.P(np.ascontiguousarray(r[:, j])) for j in range(r.shape[1])])


# --------------------------------------------------------------------------------------------
# batched Rayleigh–Ritz over components
# --------------------------------------------------------------------------------------------

def _normalize(labels, k, x, Mx):
    nrm = np.sqrt(np.maximum(_cdot(labels, k, x, Mx).real, 1e-300))
    return 1.0 / nrm[labels]


def smallest_eigenpairs(L, M, labels=None, solver="auto", candidate=None, x0=None, tol: float | None = None,
                        maxiter: int | None = None, shift: float | None = None, seed: int = 0,
                        what: str = "connection Laplacian", block: int | None = None,
                        retarget: bool | None = None, method: str | None = None, start=None):
    """Smallest eigenpair of ``L x = λ M x`` on every block (component) of a Hermitian L (positive
    semidefinite, or indefinite: the shift goes below the spectrum, module docstring).

    Returns ``(x, lam, info)``: x with xᴴ M x = 1 on each component, λ per component, and a dict
    (iterations, solves, residual per component, converged, solver name, method, shift, retarget,
    setup/solve times).

    ``method``: ``"lanczos"`` (the default with a factorisation: shift-invert block Lanczos,
    :mod:`torsion.solvers.eigen`; ``tol`` bounds δ = ‖(L − σM)⁻¹(L − λM)x‖_M, eigsh's criterion)
    or ``"lobpcg"`` (the block inverse iteration, the only one with multigrid; ``tol`` bounds the
    energy-norm η).  ``start``: the (N, p) start block of the Lanczos iteration (default: x0, else
    the candidate); ``block``: its width p (default: that of ``start``; the LOBPCG block size,
    default 1).  ``candidate`` (an array, or a callable giving one when it is needed): a
    near-null vector for the AMG set-up and the default start.  ``shift``: a fixed ε > 0 for
    A = L + εM instead of the automatic choice (module docstring); ``what`` names the matrix in
    errors.  ``retarget``: refactor at a shift just below the smallest Ritz value once it is
    roughly converged and the cost predicted from the symbolic analysis says it pays (``None``,
    the default: on with a factorisation, off with multigrid; deterministic, module docstring).
    ``info["retarget"]`` is the shift used (None: not tried or not worth it, NaN: refused).
    ``seed`` only seeds the LOBPCG start; the Lanczos iteration uses no random numbers.
    """

    L = sp.csr_matrix(L)
    real = not np.iscomplexobj(L.data)
    dtype = float if real else complex
    N = L.shape[0]
    Md = np.asarray(M.diagonal() if sp.issparse(M) else M, dtype=float)
    if labels is None:
        labels = np.zeros(N, np.int64)
    labels = np.asarray(labels, np.int64)
    k = int(labels.max()) + 1
    if solver not in SOLVERS:
        raise InputError(f"unknown solver {solver!r}: choose one of {', '.join(SOLVERS)}")
    if method is not None and method not in METHODS:
        raise InputError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")

    def get_candidate():
        nonlocal candidate
        if candidate is None:
            candidate = np.ones(N, dtype)
        elif callable(candidate):
            candidate = candidate()
        candidate = np.asarray(candidate, dtype=dtype)
        return candidate

    t0 = time.perf_counter()
    an = lower = None
    if solver in ("auto", "direct", "cholesky"):
        # the pattern of every L − σM is L's (its diagonal is stored): one analysis of L's lower
        # triangle, read off L's CSR arrays, and the shifts formed on its values (_Direct)
        lower = hermitian_lower(L)
        an = Analysis.from_lower(lower, what, dtype=lower.dtype)
    if an is not None:
        if solver == "auto":
            solver = "direct" if fits_in_memory(an.predicted_bytes(dtype)) else "amg"
    if solver == "cholesky":
        solver = "direct"
    method = method or DEFAULT_METHOD[solver]
    if method == "lanczos" and solver == "amg":
        raise InputError("method='lanczos' needs a factorisation (solver='direct'); multigrid uses 'lobpcg'")
    if maxiter is None:
        maxiter = 300 if solver == "amg" else 100
    if tol is None:
        tol = DEFAULT_TOL[solver]
    if retarget is None:
        retarget = DEFAULT_RETARGET[solver]
    X0 = None
    if method == "lanczos":
        X0 = start if start is not None else (x0 if x0 is not None else get_candidate())
        X0 = np.asarray(X0, dtype=dtype)          # read only: the iteration copies before it writes
        X0 = X0.reshape(N, -1) if X0.ndim == 1 and X0.size == N else X0
        if X0.ndim != 2 or X0.shape[0] != N or X0.shape[1] < 1:
            raise InputError(f"start block must have shape ({N}, p), got {np.shape(start if start is not None else x0)}")
        if not np.all(np.isfinite(X0)):
            raise InputError("start block has NaN or infinite values")
        if block is None:
            block = min(X0.shape[1], N)
    elif block is None:
        block = DEFAULT_BLOCK[solver]
    if not (isinstance(block, (int, np.integer)) and 1 <= block <= max(N, 1)):
        raise InputError(f"block must be an integer from 1 to the number of rows ({N}), got {block!r}")
    block = int(block)
    if not (np.isfinite(tol) and tol > 0):
        raise InputError(f"tol must be a positive number, got {tol!r}")
    if solver == "direct":
        T = _Direct(L, Md, what, an, lower.data, shift)
        eps = -T.shift
    else:
        eps = shift if shift is not None else default_shift(L, Md)
        T = _AMG((L + sp.diags(eps * Md)).tocsr(), get_candidate())
    t_setup = time.perf_counter() - t0
    if method == "lanczos":
        X0 = _fit_block(X0, block)
        try:
            with _one_blas_thread(), np.errstate(invalid="ignore", over="ignore"):
                res = block_lanczos(T, L, Md, labels, k, X0, tol, maxiter, retarget=T if retarget else None,
                                    solve_cost=T.solve_cost)
            ok = bool(np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.lam)))
        except np.linalg.LinAlgError:
            ok = False
        if not ok:
            # round-off the power-of-two units could not absorb (a soup of needles at extent 1e-88:
            # fuzz seed 45): the self-correcting LOBPCG iteration on the same factor instead
            method, block = "lobpcg", DEFAULT_BLOCK[solver]
    if method == "lanczos":
        info = dict(iterations=res.steps, solves=res.solves, residual=res.residual,
                    energy_residual=res.energy_residual, converged=bool(np.all(res.residual <= tol)),
                    solver=T.name, method="lanczos", block=block, tol=tol, shift=eps, retarget=res.retarget,
                    restarts=res.restarts, widths=res.widths, setup_time=t_setup, solve_time=time.perf_counter() - t0 - t_setup,
                    history=np.array(res.history))
        return res.x, res.lam, info
    rng = np.random.default_rng(seed)
    if x0 is None:
        cand = get_candidate()
        x = cand * (1.0 + 0.05 * rng.standard_normal(N)) + 0.05 * rng.standard_normal(N)
        if not real:
            x = x + 0.05j * rng.standard_normal(N)
    else:
        x = np.asarray(x0, dtype=dtype).copy()
        if x.shape != (N,):
            raise InputError(f"starting vector must have shape ({N},), got {x.shape}")

    with _one_blas_thread():
        if block == 1:
            x, lam, it, res, hist, sigma = _iterate_single(L, Md, labels, k, T, x, eps, tol, maxiter, retarget)
        else:
            x, lam, it, res, hist, sigma = _iterate(L, Md, labels, k, T,
                                                    _start_block(x, get_candidate(), block, rng, real),
                                                    eps, tol, maxiter, retarget)
    solves = (it + 1 if bool(np.all(res <= tol)) else it) * block
    info = dict(iterations=it, solves=solves, residual=res, converged=bool(np.all(res <= tol)), solver=T.name,
                method="lobpcg", block=block, tol=tol, shift=eps, retarget=sigma, setup_time=t_setup,
                solve_time=time.perf_counter() - t0 - t_setup, history=np.array(hist))
    return x, lam, info


_BLAS_CONTROLLER = []
#: the environment variables that pin OpenBLAS, MKL and OpenMP pools to one thread at start-up
_ONE_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _blas_pinned_by_environment() -> bool:
    """True when every BLAS thread pool of the process is one thread without asking: the
    variables of :data:`_ONE_THREAD_VARS` all say 1 and threadpoolctl — the usual way to change
    a pool's size at run time — has not been imported."""
    return "threadpoolctl" not in sys.modules and all(os.environ.get(v, "").strip() == "1" for v in _ONE_THREAD_VARS)


def _one_blas_thread():
    """threadpoolctl's limit of the BLAS libraries to one thread (the iterations' Gram products then
    round the same way on every machine load), from one controller per process: its scan of the
    loaded libraries (~5 ms) is made once, at the first eigen-solve — numpy's and scipy's BLAS,
    the ones these iterations call, are loaded by then.  Nothing to limit (no import, no scan)
    when the environment already pins every pool to one thread (:func:`_blas_pinned_by_environment`)."""
    if not _BLAS_CONTROLLER and _blas_pinned_by_environment():
        return contextlib.nullcontext()
    if not _BLAS_CONTROLLER:
        from threadpoolctl import ThreadpoolController
        _BLAS_CONTROLLER.append(ThreadpoolController())
    return _BLAS_CONTROLLER[0].limit(limits=1, user_api="blas")


def _fit_block(X0, p):
    """The first p columns of the start block; when it has fewer, further deterministic columns:
    the last one times cos(jπ(i + ½)/N) over the row index i (independent, no random numbers)."""
    N, q = X0.shape
    if q >= p:
        return np.asfortranarray(X0[:, :p])
    t = (np.arange(N) + 0.5) / N
    cols = [X0[:, j] for j in range(q)]
    for j in range(1, p - q + 1):
        cols.append(X0[:, q - 1] * np.cos(j * np.pi * t))
    return np.asfortranarray(np.column_stack(cols))


def _iterate_single(L, Md, labels, k, T, x, eps, tol, maxiter, retarget=False):
    """Block size one (the default): the locally optimal inverse iteration of torsion 0.1–0.2
    (its path — hence the global phase it returns for an exactly degenerate eigenvalue, e.g. the
    stripe energy's u ↦ iu pair — is stable under round-off, which the scale-invariance tests
    rely on), plus the deterministic re-targeting of the module docstring when ``retarget``.

    The basis [x, w, p] and its images under L and M live in column-major blocks, X (N, 3) and
    [L X | M X] (N, 6), so that one BLAS product gives both Gram matrices;
    each step costs one solve, one product with L and about twenty passes over N-vectors:
    w and p are neither orthogonalised nor normalised in place — the 3 × 3 Rayleigh–Ritz
    problem is scaled to unit diagonal instead, and its solution is M-normalised, so x needs
    no separate normalisation and λ is its Ritz value.
    """
    N = x.size
    dtype = x.dtype
    X = np.zeros((N, 3), dtype, order="F")
    LMX = np.zeros((N, 6), dtype, order="F")            # [L X | M X]: one Gram product Xᴴ [L X | M X]
    LX, MX = LMX[:, :3], LMX[:, 3:]
    Mx = Md * x
    x = x * _normalize(labels, k, x, Mx)
    X[:, 0] = x
    MX[:, 0] = Md * x
    LX[:, 0] = L @ x
    lam = _cdot(labels, k, X[:, 0], LX[:, 0]).real
    res = np.full(k, np.inf)
    done = np.zeros(k, bool)
    hist = []
    q = 2
    it = 0
    retarget = T if retarget and hasattr(T, "retarget") else None
    sigma = None
    eta_hist = []
    nxt = np.full(k, np.inf)                    # the second Ritz value of the last step, per component
    for it in range(1, maxiter + 1):
        lam_rows = lam[0] if k == 1 else lam[labels]
        r = LX[:, 0] - lam_rows * MX[:, 0]
        w = T(r)
        # η = ‖r‖_{A⁻¹} / ‖x‖_A per component (w = T r ≈ A⁻¹ r): the energy-norm error of x
        res = np.sqrt(np.maximum(_cdot(labels, k, r, w).real, 0.0) / np.maximum(lam + eps, eps))
        hist.append(float(lam.min()))
        done |= res <= tol
        if done.all():
            it -= 1
            break
        eta_hist.append(float(np.max(np.where(done, 0.0, res))))
        if retarget is not None and sigma is None:          # (this step's w, from the old factor, is kept)
            sigma = _decide_retarget(T, res, eta_hist, tol, lam, nxt, done, eps, 1.0)
        X[:, 1] = w
        np.multiply(Md, w, out=MX[:, 1])
        LX[:, 1] = L @ w
        if k == 1:
            K = _gram(labels, k, X[:, :q], LMX)
            GA, GB = K[:, :, :q], K[:, :, 3:3 + q]
        else:
            GA = _gram(labels, k, X[:, :q], LX[:, :q])
            GB = _gram(labels, k, X[:, :q], MX[:, :q])
        GA = 0.5 * (GA + np.conj(np.swapaxes(GA, 1, 2)))
        GB = 0.5 * (GB + np.conj(np.swapaxes(GB, 1, 2)))
        dg = np.sqrt(np.maximum(np.real(np.diagonal(GB, axis1=1, axis2=2)), 1e-300))   # unit-diagonal scaling
        D = 1.0 / dg
        GA = GA * D[:, :, None] * D[:, None, :]
        GB = GB * D[:, :, None] * D[:, None, :]
        # drop directions that make the Gram matrix singular (converged, or p ∥ w)
        ev = np.linalg.eigvalsh(GB)
        bad = ev[:, 0] < 1e-10 * ev[:, -1]
        if bad.any() and q == 3:
            GA[bad, 2, :] = GA[bad, :, 2] = 0.0
            GB[bad, 2, :] = GB[bad, :, 2] = 0.0
            GA[bad, 2, 2] = 1e300
            GB[bad, 2, 2] = 1.0
            ev = np.linalg.eigvalsh(GB)
            bad = ev[:, 0] < 1e-10 * ev[:, -1]
        if bad.any():                             # w ∈ span(x): that component has converged
            for i in range(1, q):
                GA[bad, i, :] = GA[bad, :, i] = 0.0
                GB[bad, i, :] = GB[bad, :, i] = 0.0
                GA[bad, i, i] = 1e300
                GB[bad, i, i] = 1.0
            GA[bad, 0, 0] = lam[bad]
            GB[bad, 0, 0] = 1.0
        C = np.linalg.cholesky(GB)
        Ci = np.linalg.inv(C)
        H = Ci @ GA @ np.conj(np.swapaxes(Ci, 1, 2))
        H = 0.5 * (H + np.conj(np.swapaxes(H, 1, 2)))
        evals, evecs = np.linalg.eigh(H)
        nxt = evals[:, 1].real
        y = (np.conj(np.swapaxes(Ci, 1, 2)) @ evecs[:, :, 0:1])[:, :, 0] * D      # (k, q), yᴴ GB y = 1
        Y = np.stack([y, y], axis=2)                                               # (k, q, 2): x_new, p_new
        Y[:, 0, 1] = 0.0
        if done.any():                  # converged components are frozen (further steps only add noise)
            Y[done] = 0.0
            Y[done, 0, 0] = 1.0
        if k == 1:
            newX, newL, newM = X[:, :q] @ Y[0], LX[:, :q] @ Y[0], MX[:, :q] @ Y[0]
        else:
            Yr = Y[labels]
            newX = np.einsum("nq,nqc->nc", X[:, :q], Yr)
            newL = np.einsum("nq,nqc->nc", LX[:, :q], Yr)
            newM = np.einsum("nq,nqc->nc", MX[:, :q], Yr)
        for B, new in ((X, newX), (LX, newL), (MX, newM)):
            B[:, 0] = new[:, 0]
            B[:, 2] = new[:, 1]
        lam = np.where(done, lam, evals[:, 0].real)
        q = 3
    x = X[:, 0].copy()
    x *= _normalize(labels, k, x, Md * x)          # remove the round-off drift of the M-norm
    lam = _cdot(labels, k, x, L @ x).real
    return x, lam, it, res, hist, (None if sigma is False else sigma)


def _start_block(x, candidate, p, rng, real):
    """(N, p) start: x, then p − 1 columns candidate × (complex) noise — the candidate's phase
    with random amplitudes, so that the block spans the near-degenerate low modes quickly."""
    N = x.size
    X = np.empty((N, p), x.dtype, order="F")
    X[:, 0] = x
    for j in range(1, p):
        z = rng.standard_normal(N)
        if not real:
            z = z + 1j * rng.standard_normal(N)
        X[:, j] = candidate * z
    return X


def _rayleigh_ritz(labels, k, S, LS, MS, p, drop):
    """Per component, the p smallest Ritz pairs of (L, M) on span S: coefficients Y (k, m, p)
    with Yᴴ (Sᴴ M S) Y = I and the Ritz values (k, p) as exact Rayleigh quotients.

    The m × m Gram matrices are scaled to unit diagonal; directions whose eigenvalue of the
    scaled Sᴴ M S is below ``drop`` × its largest (a converged w, p ∥ w, a component with fewer
    than m elements) are left out of the basis (they get the Ritz value +∞ and zero columns)."""
    m = S.shape[1]
    if k == 1 and LS.base is not None and LS.base is MS.base:
        K = _gram(labels, k, S, LS.base)[0]           # Sᴴ [LS | MS]: one product
        off = (MS.__array_interface__["data"][0] - LS.__array_interface__["data"][0]) \
            // (LS.base.shape[0] * LS.itemsize)
        GA, GB = K[None, :, :m], K[None, :, off:off + m]
    else:
        GA = _gram(labels, k, S, LS)
        GB = _gram(labels, k, S, MS)
    GA = 0.5 * (GA + np.conj(np.swapaxes(GA, 1, 2)))
    GB = 0.5 * (GB + np.conj(np.swapaxes(GB, 1, 2)))
    dg = np.real(np.diagonal(GB, axis1=1, axis2=2))
    D = np.where(dg > 0, 1.0 / np.sqrt(np.maximum(dg, 1e-300)), 0.0)
    GA = GA * D[:, :, None] * D[:, None, :]
    GB = GB * D[:, :, None] * D[:, None, :]
    ev, U = np.linalg.eigh(GB)
    keep = ev > drop * np.maximum(ev[:, -1:], 1e-300)
    C = U * np.where(keep, 1.0 / np.sqrt(np.where(keep, ev, 1.0)), 0.0)[:, None, :]    # Cᴴ GB C = I (kept)
    H = np.conj(np.swapaxes(C, 1, 2)) @ GA @ C
    H = 0.5 * (H + np.conj(np.swapaxes(H, 1, 2)))
    idx = np.arange(m)
    H[:, idx, idx] = np.where(keep, np.real(H[:, idx, idx]), 1e300)
    evH, Z = np.linalg.eigh(H)
    nxt = evH[:, p] if m > p else np.full(k, np.inf)      # the next Ritz value: a rate estimate
    Y = C @ Z[:, :, :p]                                   # (k, m, p) in the scaled basis
    # exact Rayleigh quotients and M-normalisation of the chosen combinations
    gb = np.real(np.einsum("kip,kij,kjp->kp", np.conj(Y), GB, Y))
    ga = np.real(np.einsum("kip,kij,kjp->kp", np.conj(Y), GA, Y))
    ok = gb > 0
    nrm = np.where(ok, 1.0 / np.sqrt(np.where(ok, gb, 1.0)), 0.0)
    lam = np.where(ok, ga / np.where(ok, gb, 1.0), np.inf)
    Y = Y * nrm[:, None, :] * D[:, :, None]
    return Y, lam, nxt


def _retarget_pays(eta_hist, tol, theta, nxt, eps, sigma, c_factor, c_step) -> bool:
    """Whether refactoring at the shift σ is predicted to save work: the steps still needed at
    the observed rate ρ (the last ratio of η) against one factorisation plus the steps at the
    shifted rate, with ``c_factor`` / ``c_step`` the predicted costs of a factorisation and of a
    step (any common unit; from the symbolic analysis, never from clocks, so that the decision is
    deterministic).  Rates of plain inverse iteration, (θ + ε)/(θ' + ε) and
    (θ − σ)/(θ' − σ) with θ' the next Ritz value of each component (the slowest component
    counts), are mapped to the iteration's own by the exponent α = log ρ / log ρ_plain."""
    eta, prev = eta_hist[-1], eta_hist[-2]
    if not (eta > tol and prev > 0):
        return False
    rho = min(max(eta / prev, 1e-6), 0.999)
    plain = float(np.max((theta + eps) / np.maximum(nxt + eps, theta + eps)))
    shifted = float(np.max((theta - sigma) / np.maximum(nxt - sigma, theta - sigma)))
    if not (0 < plain < 1 and 0 < shifted < 1):
        return False
    alpha = min(max(np.log(rho) / np.log(plain), 0.5), 2.0)
    rho_s = max(shifted ** alpha, 1e-12)
    need = np.log(tol / eta)
    return bool(c_factor + c_step * need / np.log(rho_s) < RETARGET_MARGIN * c_step * need / np.log(rho))


def _decide_retarget(T, res, eta_hist, tol, lam, nxt, done, eps, step_cost):
    """The re-targeting decision of both iterations, taken once: ``None`` while some η is above
    RETARGET_ETA (or before η has a rate), else σ (refactored), NaN (σ was above λ₁: the old
    shift was factored again) or False (not worth it: not tried; info["retarget"] None).

    Every component's smallest Ritz value θ is then within ≈ η² θ of its eigenvalue: shift the
    factor to σ = (1 − RETARGET_GAP) min θ (one more numeric factorisation, same analysis) if
    :func:`_retarget_pays` from η's observed rate and the predicted costs (``step_cost``: one
    step, in block-one steps) and L − σM is positive definite.  The stopping test keeps its
    meaning: η is then computed with (L − σM)⁻¹ ⪰ (L + εM)⁻¹, so it bounds the unshifted η.
    Decided at the first step that qualifies (later, a rising η — a cluster member the block
    does not hold surfacing — would make every shift look worth it)."""
    if not (np.all(res <= RETARGET_ETA) and len(eta_hist) > 1):
        return None
    s = (1.0 - RETARGET_GAP) * float(np.min(lam))
    if s > 100.0 * eps and _retarget_pays(eta_hist, tol, lam[~done], nxt[~done], eps, s, T.refactor_steps, step_cost):
        return s if T.retarget(s) else np.nan
    return False


def _iterate(L, Md, labels, k, T, X0, eps, tol, maxiter, retarget=False):
    """The block locally optimal inverse iteration of :func:`smallest_eigenpairs` (module
    docstring): p = X0.shape[1] Ritz vectors X, their preconditioned residuals W = T R and the
    previous updates P; one Rayleigh–Ritz on span{X, W, P} per step and component.

    Each step costs one p-column solve (one pass over the factor), one sparse product with p
    columns and the (3p)² Gram entries (one BLAS product Sᴴ [LS | MS]); the iteration stops
    when the smallest Ritz pair of every component has η ≤ tol (the other p − 1 Ritz pairs only
    accelerate it: they span the near-degenerate eigenvalues next to it).
    """
    N, p = X0.shape
    dtype = X0.dtype
    Mcol = Md[:, None]
    S = np.zeros((N, 3 * p), dtype, order="F")           # [X | W | P]
    B2 = np.zeros((N, 6 * p), dtype, order="F")          # [L X | L W | L P | M X | M W | M P]
    LS, MS = B2[:, :3 * p], B2[:, 3 * p:]
    R = np.empty((N, p), dtype, order="F")
    S[:, :p] = X0
    LS[:, :p] = L @ X0
    MS[:, :p] = Mcol * X0
    Y, lamb, nxt = _rayleigh_ritz(labels, k, S[:, :p], LS[:, :p], MS[:, :p], p, 1e-10)
    S[:, :p] = _apply(labels, k, S[:, :p], Y)
    LS[:, :p] = _apply(labels, k, LS[:, :p], Y)
    np.multiply(Mcol, S[:, :p], out=MS[:, :p])
    lam = lamb[:, 0]
    res = np.full(k, np.inf)
    done = np.zeros(k, bool)
    hist = []
    nb = 2                                      # blocks in use: [X, W] first, then [X, W, P]
    it = 0
    retarget = T if retarget and hasattr(T, "retarget") else None
    sigma = None
    eta_hist = []
    step_cost = 1.0 + BLOCK_STEP_COST * (p - 1)          # one step of this block size, in block-one steps
    for it in range(1, maxiter + 1):
        lam_rows = np.where(np.isfinite(lamb), lamb, 0.0)
        np.multiply(MS[:, :p], lam_rows if k == 1 else lam_rows[labels], out=R)
        np.subtract(LS[:, :p], R, out=R)                 # R = L X − M X Λ
        W = np.asarray(T(R)).reshape(N, p)
        # η = ‖r‖_{A⁻¹} / ‖x‖_A for the smallest Ritz pair of each component
        res = np.sqrt(np.maximum(_cdot(labels, k, R[:, 0], W[:, 0]).real, 0.0) / np.maximum(lam + eps, eps))
        hist.append(float(lam.min()))
        done |= res <= tol
        if done.all():
            it -= 1
            break
        eta_hist.append(float(np.max(np.where(done, 0.0, res))))
        if retarget is not None and sigma is None:
            sigma = _decide_retarget(T, res, eta_hist, tol, lam, nxt, done, eps, step_cost)
        # W ⟂_M X (X is M-orthonormal): the Gram matrices stay well conditioned as X converges,
        # and L W is formed afresh from the orthogonalised W
        W = W - _apply(labels, k, S[:, :p], _gram(labels, k, MS[:, :p], W))
        S[:, p:2 * p] = W
        LS[:, p:2 * p] = L @ W
        np.multiply(Mcol, W, out=MS[:, p:2 * p])
        m = nb * p
        Y, lamb_new, nxt = _rayleigh_ritz(labels, k, S[:, :m], LS[:, :m], MS[:, :m], p, 1e-10)
        if done.any():                          # converged components are frozen
            Y[done] = 0.0
            fz = np.flatnonzero(done)[:, None]
            Y[fz, np.arange(p)[None, :], np.arange(p)[None, :]] = 1.0
            lamb_new[done] = lamb[done]
        YY = np.concatenate([Y, Y], axis=2)
        YY[:, :p, p:] = 0.0                      # [new X | new P]: P = the W and P parts of new X
        new = _apply(labels, k, S[:, :m], YY)
        S[:, :p] = new[:, :p]
        S[:, 2 * p:] = new[:, p:]
        # L X afresh (a combination of L W would carry the round-off of ‖L W‖ ≫ ‖L X‖ into the
        # residual: stagnation when λ ≈ 0); L P, which only enters the Gram matrices, combined
        LS[:, :p] = L @ S[:, :p]
        LS[:, 2 * p:] = _apply(labels, k, LS[:, :m], Y * (np.arange(m) >= p)[None, :, None])
        np.multiply(Mcol, S[:, :p], out=MS[:, :p])
        C = _gram(labels, k, MS[:, :p], S[:, 2 * p:])           # P ⟂_M X, L P alike
        S[:, 2 * p:] -= _apply(labels, k, S[:, :p], C)
        LS[:, 2 * p:] -= _apply(labels, k, LS[:, :p], C)
        np.multiply(Mcol, S[:, 2 * p:], out=MS[:, 2 * p:])
        lamb = lamb_new
        lam = np.where(done, lam, lamb[:, 0])
        nb = 3
    x = S[:, 0].copy()
    x *= _normalize(labels, k, x, Md * x)          # remove the round-off drift of the M-norm
    lam = _cdot(labels, k, x, L @ x).real
    return x, lam, it, res, hist, (None if sigma is False else sigma)


# --------------------------------------------------------------------------------------------
# the optimal field
# --------------------------------------------------------------------------------------------

START_COLUMNS = 4           # the Lanczos block size of the optimal fields (smooth_start_block)
#: the generic direction of the fourth start field (no symmetry of a mesh maps it to a coordinate axis)
START_DIRECTION = np.array([1.0, np.sqrt(2.0), np.sqrt(3.0)]) / np.sqrt(6.0)


def smooth_start_block(mesh: Mesh, n: int = 1, on: str = "faces", positions=None) -> np.ndarray:
    """(N, 4) start block of the eigen-solver: smooth fields derived from the mesh alone.

    Columns 1–3: the n-th powers of the tangential projections of the coordinate axes in the
    local frames, u_c = z_c^n / |z_c|^(n−1), z_c = ⟨e₁, ê_c⟩ + i ⟨e₂, ê_c⟩ (faces:
    :attr:`Mesh.frames`; vertices: :func:`torsion.laplacian.vertex_tangent_basis`).  On a round
    sphere, for n = 1, they span the three-fold smallest eigenspace (the gradients of the
    coordinate functions) exactly.  Column 4: u_x e^{2πi ⟨g, p̂⟩}, p̂ the element's position
    centred and divided by the mesh's extent, g = (1, √2, √3)/√6 — a smooth field that no mesh
    symmetry makes orthogonal to the smallest eigenvector (on a torus of revolution the first three
    are, for n = 4).

    ``positions`` (faces only): vertex positions for a mesh without its own (the intrinsic
    triangulation of an embedded mesh has the input's vertices): each face's frame is then that
    of its chord triangle (e₁ along the chord of its first edge, e₂ = n̂ × e₁), which is the
    intrinsic frame up to the small angle by which the geodesic edge and the chord differ — a
    start needs no more (a face whose chord triangle is flat gets 0).

    No random numbers: the same on every run; exactly the same for a mesh scaled by a power of
    two (the frames and p̂ are scale-free)."""
    Z = np.empty((mesh.nF if on == "faces" else mesh.nV, START_COLUMNS), complex, order="F")
    if positions is not None and on == "faces":
        P = np.asarray(positions, float)
        P = np.ldexp(P, -int(np.frexp(np.max(np.abs(P)) if P.size else 1.0)[1]))     # unit size, exactly
        # per coordinate ((nF,) arrays, each corner's coordinate gathered once, in place where the
        # same operations allow it: the values are those of the (nF, 3) formulas above)
        F0, F1, F2 = (np.ascontiguousarray(mesh.F[:, c]) for c in range(3))
        g = [[x[F0], x[F1], x[F2]] for x in (np.ascontiguousarray(P[:, c]) for c in range(3))]
        a = [g1 - g0 for g0, g1, _ in g]                                  # e1, unnormalised
        b = [g2 - g0 for g0, _, g2 in g]
        nn = [_cross_part(a[1], b[2], a[2], b[1]), _cross_part(a[2], b[0], a[0], b[2]),
              _cross_part(a[0], b[1], a[1], b[0])]
        l1, ln = _norm3(a), _norm3(nn)
        ok = (l1 > 0) & (ln > 0)
        if ok.all():                             # (the common case: no where() passes)
            u = [np.divide(x, l1, out=x) for x in a]
            v = [np.divide(x, ln, out=x) for x in nn]
        else:
            l1, ln = np.where(ok, l1, 1.0), np.where(ok, ln, 1.0)
            u = [np.where(ok, x / l1, 0.0) for x in a]
            v = [np.where(ok, x / ln, 0.0) for x in nn]
        # z_c = e1_c + i e2_c written as parts, the bits of e1 + 1j·e2: imaginary 0 + e2 (−0 → +0),
        # real e1 + (e2·0 − 0), which is e1 unless e1 is a zero (then formed that way)
        R, I = Z.real, Z.imag
        for c, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
            e2 = _cross_part(v[i], u[j], v[j], u[i])
            R[:, c] = u[c]
            zero = np.flatnonzero(u[c] == 0.0)
            if zero.size:
                R[zero, c] = u[c][zero] + (e2[zero] * 0.0 - 0.0)
            np.add(e2, 0.0, out=I[:, c])
        cen = []
        for g0, g1, g2 in g:
            np.add(g0, g1, out=g0)
            g0 += g2
            g0 /= 3.0
            cen.append(g0)
        lo = np.array([x.min() for x in cen])
        hi = np.array([x.max() for x in cen])
        P = np.stack(cen, axis=1)
    else:
        if on == "faces":
            e1, e2 = mesh.frames
            P = mesh.face_barycenters
        else:
            e1, e2, _ = lap.vertex_tangent_basis(mesh)
            P = mesh.V
        Z[:, :3] = np.asarray(e1, float) + 1j * np.asarray(e2, float)      # z_c for c = x, y, z
        P = np.asarray(P, float)
        lo, hi = P.min(axis=0), P.max(axis=0)
    if n > 1:
        mag = np.abs(Z[:, :3])
        Z[:, :3] = Z[:, :3] ** n / np.where(mag > 0, mag, 1.0) ** (n - 1)
    ext = float(np.max(hi - lo))
    phase = ((P - 0.5 * (lo + hi)) / (ext if ext > 0 else 1.0)) @ START_DIRECTION
    Z[:, 3] = Z[:, 0] * np.exp(2j * np.pi * phase)
    return Z


def _cross_part(p, q, r, s):
    """p q − r s elementwise, with one temporary."""
    out = p * q
    out -= r * s
    return out


def _norm3(x):
    """√(x₀² + x₁² + x₂²) elementwise over three arrays, summed in that order."""
    out = x[0] * x[0]
    out += x[1] * x[1]
    out += x[2] * x[2]
    return np.sqrt(out, out=out)


def _fix_phase(u, labels, k, ref=None, Md=None):
    """Rotate each component of u by a global phase: so that ⟨r, u⟩_M = Σ M r̄ u is real and
    positive for the first column r of ``ref`` (the start block) whose product with u is not
    negligible (≥ 1e-3 ‖r‖_M ‖u‖_M) — a continuous function of u, unchanged by round-off even on
    symmetric meshes, where many elements share the largest |u| — else (no ``ref``, or every
    product negligible) so that the element of largest |u| has arg u = 0."""
    mag = np.abs(u)
    if k == 1:
        top = np.array([int(np.argmax(mag))])
    else:
        order = np.lexsort((mag, labels))
        last = np.flatnonzero(np.r_[labels[order][1:] != labels[order][:-1], True])
        top = order[last]                               # argmax |u| per component (sorted labels)
    ph = np.ones(k, complex)
    ph[labels[top]] = np.conj(u[top]) / np.maximum(mag[top], 1e-300)
    if ref is not None:
        Mu = Md * u
        uu = np.sqrt(np.maximum(_cdot(labels, k, u, Mu).real, 0.0))
        chosen = np.zeros(k, bool)
        for j in range(ref.shape[1]):
            r = ref[:, j]
            c = _cdot(labels, k, r, Mu)
            rr = np.sqrt(np.maximum(_cdot(labels, k, r, Md * r).real, 0.0))
            ok = ~chosen & (np.abs(c) >= 1e-3 * rr * uu) & (np.abs(c) > 0)
            ph[ok] = np.conj(c[ok]) / np.abs(c[ok])
            chosen |= ok
    return u * ph[labels]


def optimal_field(V, F=None, n: int = 1, torsion=None, on: str = "faces", alpha=None,
                  dual: str = "barycentric", star: str = "auto", solver: str = "auto",
                  tol: float | None = None, maxiter: int | None = None, seed: int = 0,
                  align=None, alignment_weight=None, constraints=None, constraint_weight=None,
                  hard: bool = False, block: int | None = None, retarget: bool | None = None,
                  intrinsic=None, method: str | None = None, start=None):
    """Smoothest n-direction field of Knöppel et al. 2013 for a connection (paper Sec. 4.2, Fig. 4).

    Parameters as in :func:`torsion.laplacian.connection_laplacian`: ``on="faces"`` uses the dual
    connection Laplacian of α (default α^LC, Eq. 10) plus a dual torsion 1-form ``torsion``
    (Eq. 11: α = α^LC + τ, e.g. the gradient torsion ``d1ᵀ f``); ``on="vertices"`` the primal one,
    ``torsion`` a primal 1-form β (transport e^{i(ρ+β)}, positive β counter-clockwise).
    ``solver``: ``"auto"`` (the direct factorisation whenever it fits in memory, else multigrid),
    ``"direct"`` (= ``"cholesky"``) or ``"amg"``; ``tol``: with a factorisation the bound on
    δ = ‖(L − σM)⁻¹(L u − λ M u)‖_M of the shift-invert Lanczos solve (eigsh's ``tol``), with
    multigrid on the energy-norm residual η (default 1e-6 direct, 1e-4 multigrid; module
    docstring); an indefinite connection Laplacian
    (cotan weights on strongly obtuse meshes) is shifted below its spectrum, never refused; a
    :class:`~torsion.mesh.TorsionWarning` says when ``maxiter`` stopped the iteration first.
    Each connected component gets its own field, normalised to uᴴ M u = 1 on it.
    ``method``: ``"lanczos"`` (default with a factorisation) or ``"lobpcg"`` (the only one with
    multigrid); ``start``: the Lanczos start block (N, p) (default :func:`smooth_start_block`, p = 4;
    on the intrinsic triangulation from the input's vertex positions); ``block`` / ``retarget``:
    the block size (Lanczos: the width of ``start``; LOBPCG: default 1) and shift re-targeting
    (default: on with a factorisation, decided from the symbolic analysis; :func:`smallest_eigenpairs`).

    ``align`` (None, ``"curvature"``, ``"boundary"`` or an (N, 3) guidance field),
    ``alignment_weight``, ``constraints`` ({element: 3-vector}), ``constraint_weight`` and
    ``hard``: Knöppel-style aligned / constrained fields with the same connection and torsion,
    one sparse Hermitian solve instead of the eigenproblem; ``solver`` chooses how it is solved
    (the same names: direct factorisation or multigrid-preconditioned CG), ``tol`` bounds its
    relative residual and ``maxiter`` caps the CG iterations (:func:`torsion.aligned.aligned_field`).
    The result is then a :class:`torsion.aligned.AlignedField`, a subclass of
    :class:`OptimalField` with the targets it followed.

    ``intrinsic``: compute on the intrinsic Delaunay triangulation (True, or an
    :class:`~torsion.IntrinsicTriangulation` of the mesh).  Vertices: the default (unless
    ``alpha`` overrides the transport), the operator assembled there in the input's tangent
    bases (:func:`torsion.laplacian.primal_edge_terms`).  Faces: the default too (measured:
    docs/intrinsic.md), unless ``torsion`` / ``alpha`` are given on the input's edges; the field is
    solved on its faces and returned on the input's (:func:`torsion.aligned.intrinsic_face_field`).
    """
    if align is not None or constraints is not None or hard or alignment_weight is not None \
            or constraint_weight is not None:
        from .aligned import aligned_field       # dispatch only: aligned does not import optimal
        return aligned_field(V, F, n=n, torsion=torsion, align=align, alignment_weight=alignment_weight,
                             constraints=constraints, constraint_weight=constraint_weight, hard=hard,
                             on=on, alpha=alpha, dual=dual, star=star, solver=solver, tol=tol,
                             maxiter=maxiter, seed=seed, intrinsic=intrinsic)
    mesh = as_mesh(V, F)
    n = check_n(n)
    T = (resolve_faces(mesh, intrinsic, alpha, torsion) if on == "faces" else
         resolve_intrinsic(mesh, default_intrinsic(on, alpha, torsion) if intrinsic is None else intrinsic))
    if T is not None and on == "faces":
        from .aligned import intrinsic_face_field               # dispatch only: aligned does not import optimal
        if start is None and mesh.has_positions:                # T has the input's vertices (then inserted ones)
            start = smooth_start_block(T.mesh, n, "faces", positions=T.vertex_points)
        return intrinsic_face_field(mesh, T, n, optimal_field, torsion=torsion, alpha=alpha, dual=dual, star=star,
                                    solver=solver, tol=tol, maxiter=maxiter, seed=seed, block=block,
                                    retarget=retarget, method=method, start=start)
    if on == "faces":
        a, b, w, r = lap.dual_edge_terms(mesh, alpha, n, torsion, dual, star)
        N, labels, M = mesh.nF, mesh.face_components, lap.mass_matrix(mesh, "faces")
    elif on == "vertices":
        a, b, w, r = lap.primal_edge_terms(mesh, n, torsion, alpha, intrinsic=T)
        N, labels, M = mesh.nV, mesh.vertex_components, lap.mass_matrix(mesh, "vertices", dual, intrinsic=T)
    else:
        raise InputError(f"on must be 'faces' or 'vertices', got {on!r}")
    L = lap.assemble_energy(N, a, b, w, r)
    if start is None:                # smooth fields of the embedding, or (metric only) the tree transport
        start = smooth_start_block(mesh, n, on) if mesh.has_positions else \
            _fit_block(tree_parallel_field(N, a, b, r)[:, None], START_COLUMNS)
    x, lam, info = smallest_eigenpairs(L, M, labels, solver=solver, candidate=lambda: tree_parallel_field(N, a, b, r),
                                       tol=tol, maxiter=maxiter, seed=seed, block=block, retarget=retarget,
                                       start=start, method=method)
    if not info["converged"]:
        what = "residual δ" if info["method"] == "lanczos" else "energy-norm residual"
        warnings.warn(f"optimal field: the {info['method']} iteration stopped after {info['iterations']} iterations "
                      f"with {what} {float(np.max(info['residual'])):.2e} > tol = {info['tol']:g} "
                      "(nearly repeated smallest eigenvalue?); the energy is still within that of the "
                      "returned field", TorsionWarning, stacklevel=2)
    k = int(labels.max()) + 1
    u = _fix_phase(x, labels, k, None if start is None else np.asarray(start).reshape(N, -1), M.diagonal())
    Lu = L @ u
    energy = _cdot(labels, k, u, Lu).real
    if on == "vertices" and torsion is not None:
        info["torsion"] = np.asarray(torsion, dtype=float)        # what singularities() reads
    return OptimalField(mesh, on, n, u, lam, energy, L, M, info)


def smoothest_field(V, F=None, n: int = 1, torsion=None, on: str = "faces", alpha=None,
                    dual: str = "barycentric", **options) -> np.ndarray:
    """Per-face (or per-vertex) unit vectors in 3D of the smoothest n-field (one representative
    direction; the others are its rotations by 2πk/n).  See :func:`optimal_field` for the
    parameters and for the complex field, eigenvalue and energy."""
    return optimal_field(V, F, n=n, torsion=torsion, on=on, alpha=alpha, dual=dual, **options).vectors
