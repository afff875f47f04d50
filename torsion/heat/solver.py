"""`VectorHeatSolver`: set up the vector heat method on one mesh once, then answer many queries.

The exact strategy (``"direct"``, the default whenever its factors fit in memory) factors the
complex Hermitian vector heat operator M + tL∇ by sparse Cholesky (CHOLMOD through
:mod:`torsion.solvers`) and the grounded cotan Laplacian of the Poisson step, both on the
vertex graph's one symbolic analysis; every query is then a pair of triangular solves for the
radial and horizontal fields (two columns, one call) and a pair for the distance.  The
iterative strategies (``"gauge"``, ``"cg"``) are the fallback of :mod:`torsion.heat.gauge`.
Algorithm, sign conventions and the torsion twist: :mod:`torsion.heat`.

Why this file is long: the solver's set-up (operators, factorisations, heat-time checks), its
heat solve with the per-column far-field lift, and the vector heat column core share one
object's state; the other queries live in the mix-ins (:mod:`.toolbox`, :mod:`.batched`,
:mod:`.frames`, :mod:`.gauge`).
"""

from __future__ import annotations

import numpy as np

from .. import dec
from .. import laplacian as lap
from .._checks import per_element
from ..errors import InputError, SolverError
from ..intrinsic.transfer import IntrinsicForm, resolve as resolve_intrinsic
from ..mesh import as_mesh
from ..solvers import GroundedLaplacian, fits_in_memory
from .gauge import GaugeStrategy
from .operators import _ball_rhs, _modulus, _product, divergence_split, vertex_graph
from .batched import BatchedQueries
from .frames import InputFrames
from .toolbox import HeatToolbox

__all__ = ["VectorHeatSolver", "STRATEGIES", "MAX_DECADES"]

STRATEGIES = ("auto", "direct", "gauge", "cg")
#: the heat kernel may span at most this many decades over the source's component (double
#: precision: the solver layer keeps solutions near 1e90, and subnormals start at 1e-308)
MAX_DECADES = 390.0


def _normalize(z: np.ndarray) -> np.ndarray:
    """z / |z|, NaN where z = 0 (off the source's component)."""
    a = np.abs(z)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(a > 0, z / a, np.nan)


class VectorHeatSolver(InputFrames, HeatToolbox, BatchedQueries, GaugeStrategy):
    """Vector heat method on one mesh: set up once, then many fast queries.

    Parameters
    ----------
    mesh : :class:`~torsion.mesh.Mesh` or ``(V, F)`` (kept as ``input_mesh``).
    intrinsic : ``True`` (default, as potpourri3d's ``use_intrinsic_delaunay=True``): compute on
        the intrinsic Delaunay triangulation T of the mesh (``self.intrinsic``; ``self.mesh`` is
        its metric-only mesh, every cotan weight ≥ 0, zero-area faces mollified) and answer on
        the input's vertices in the input's vertex tangent bases (:mod:`torsion.heat.frames`);
        an :class:`~torsion.IntrinsicTriangulation` of the mesh may be passed; ``False``: compute
        on the mesh as given (``self.mesh is self.input_mesh``).
    t : heat time (default ``t_coef`` × mean edge length² of the mesh computed on, Sharp et al. 2019).
    torsion_potential : optional (nV,) vertex function u; the torsion is β = d0 u (a gauge
        change: no extra operator, see :meth:`set_torsion_potential`).
    torsion : optional (nE,) primal 1-form β on the input's edges (any, not only exact; with
        ``intrinsic`` carried to T's edges along their traced paths, exact for d0 u —
        :mod:`torsion.heat.frames` — or an :class:`~torsion.IntrinsicForm` on T's edges);
        exclusive with ``torsion_potential`` (a second, twisted operator is factored).
    solver : ``"auto"`` (``"direct"`` whenever the complex factor and the Poisson factor,
        predicted by the symbolic analysis, fit the memory budget of
        :mod:`torsion.solvers.policy` — measured: 1.3 GiB + 0.65 GiB at 1.3M faces —, else
        ``"gauge"``, else ``"cg"``), ``"direct"``, ``"gauge"`` (one real factorisation, then
        iterations) or ``"cg"`` (no factorisation).
    direct_threshold : optional vertex count up to which ``"auto"`` means ``"direct"`` (and
        ``"gauge"`` above) instead of the memory rule.
    t_coef : multiplier of the default heat time.
    amg_threshold : optional vertex count above which the Poisson step uses AMG-preconditioned
        CG instead of a factorisation (default: factor whenever it fits; ``"cg"``: always AMG).
    tol : componentwise backward error at which the *iterative* strategies stop (1e-4 keeps the
        log map's angles within 0.1° of the direct solve on icospheres and within 1° on the
        shared real meshes, median ≤ 3e-4°).  The direct strategy checks its residual itself.

    Raises :class:`~torsion.errors.InputError` for a heat time so small that the heat kernel
    underflows in double precision over the mesh (``log_map(t=1e-20)``: before any
    factorisation, naming the smallest usable t) and :class:`~torsion.errors.SolverError` when
    a transported vector underflows or vanishes at some vertex anyway.

    Queries (the heat toolbox, :mod:`torsion.heat.toolbox`): :meth:`transport` (one or many
    sources), :meth:`log_map` (``strategy=`` vector heat, affine local or the hybrid),
    :meth:`geodesic_distance` (the heat method), :meth:`extend_scalar`, and :meth:`distance`
    (the vector heat log map's norm); :meth:`set_torsion_potential` changes an exact torsion
    and keeps the factorisations.  For algorithms built on the same
    operators (the heat toolbox): :meth:`solve_vector_heat`, :meth:`solve_scalar_heat`,
    :meth:`solve_poisson`, :meth:`divergence` — each takes any number of columns and shares
    the factorisations.  ``last_stats`` after a query: ``strategy``, ``backward_error`` (of
    this query's solve; ``None`` when it was not computed — ``checked`` is False: a later solve
    of a Cholesky factor whose first solve passed, :mod:`torsion.solvers.factor`),
    ``converged`` (and the iteration counts of the iterative strategies, :mod:`.gauge`).
    """

    def __init__(self, mesh, t=None, torsion_potential=None, torsion=None, solver: str = "auto",
                 t_coef: float = 1.0, amg_threshold=None, tol: float = 1e-4, direct_threshold=None,
                 intrinsic=True):
        if isinstance(mesh, tuple) and len(mesh) == 2:
            mesh = as_mesh(*mesh)
        self.input_mesh = as_mesh(mesh)
        self.intrinsic = resolve_intrinsic(self.input_mesh, intrinsic)
        self.mesh = m = self.input_mesh if self.intrinsic is None else self.intrinsic.mesh
        if solver not in STRATEGIES:
            raise InputError(f"unknown solver {solver!r}: choose one of {', '.join(STRATEGIES)}")
        h = float(m.edge_lengths.mean())
        if t is None:
            try:
                t_coef = float(t_coef)
            except (TypeError, ValueError):
                raise InputError(f"t_coef must be a positive number, got {t_coef!r}") from None
            if not (np.isfinite(t_coef) and t_coef > 0):
                raise InputError(f"t_coef must be a positive number, got {t_coef!r}")
            t = t_coef * h * h
        else:
            try:
                t = float(t)
            except (TypeError, ValueError):
                raise InputError(f"heat time t must be a positive number, got {t!r}") from None
            if not (np.isfinite(t) and t > 0):
                raise InputError(f"heat time t must be a positive number, got {t!r}")
        self.t = t
        self.mean_edge = h
        self.tol = float(tol)
        self.gauge_iterations = 12
        self.gauge_min_iterations = 4
        self.regauge_iterations = 2
        self.band_rings = 5
        self.downstream = True
        # torsion
        if torsion_potential is not None and torsion is not None:
            raise InputError("give either torsion_potential (a vertex function u, β = d0 u) or torsion "
                             "(a primal 1-form β), not both")
        self.torsion_potential = None
        self._twist = None        # e^{iu} for an exact torsion β = d0 u (a gauge change)
        self.beta = None
        if torsion_potential is not None:
            self.set_torsion_potential(torsion_potential)
        elif torsion is not None:
            self.beta = self._torsion_form(torsion)
        # operators on the vertex graph, all divided by mean(M) (entries O(1) at any mesh scale)
        G = self._vgraph = vertex_graph(m)
        self.rho = lap.vertex_transport(m)
        # lumped barycentric vertex areas (Σ of the incident face areas / 3, lap.mass_matrix)
        mass = np.bincount(m.F.ravel(), weights=np.repeat(m.face_areas / 3.0, 3), minlength=m.nV)
        self.mass = mass
        self._scale = 1.0 / float(mass.mean())
        self._w = w = dec.star1_diagonal(m, "cotan")
        deg = G.degree_sum(w)
        self._deg = deg
        self._diag = self._scale * (mass + t * deg)              # diagonal of every heat operator
        # the operators (twisted: a general β gets its own); full matrices only on demand (_A)
        self._transports = {False: self.rho}
        if self.beta is not None and self._twist is None:
            self._transports[True] = self.rho + self.beta
        self._A_full = None
        self._er = None           # e^{iθ_ij}, e^{iθ_ji}, e^{iρ} (_edge_directions)
        # strategy
        if solver == "auto":
            solver = self._auto_strategy(direct_threshold)
        self.strategy = solver
        self.amg_threshold = None if amg_threshold is None else int(amg_threshold)
        self._L = None
        self._absA = None
        self._P = None            # scalar heat factor
        self._lu = {}             # complex factor per operator (twisted: bool) — "direct"
        self._poisson = None
        self._graph = None
        self._edge_lookup = None
        self._adj = None
        self._div = None
        self._angles = None
        self._tree_cache = None   # "gauge": (source, parent, ±edge to parent, reached, decades of decay)
        self._decades_bound = None
        self._tile = False        # factor solves in column tiles (the batched queries: bit-for-bit columns)
        self.last_stats: dict = {}

    # ---------------------------------------------------------------- set-up pieces
    def _torsion_form(self, torsion) -> np.ndarray:
        """The primal 1-form β on the edges of ``mesh``: as given without an intrinsic
        triangulation; an :class:`~torsion.IntrinsicForm` of T as it is; one value per input
        edge carried to T's edges (Whitney integral along the traced paths, exact for d0 u)."""
        T = self.intrinsic
        if isinstance(torsion, IntrinsicForm):
            if T is None or torsion.triangulation is not T:
                raise InputError("torsion is an IntrinsicForm of another triangulation than the one solved on: pass "
                                 "intrinsic=<its triangulation>, or the 1-form on the input edges")
            return lap.edge_form(self.mesh, torsion.form, "torsion (primal 1-form β)")
        beta = lap.edge_form(self.input_mesh, torsion, "torsion (primal 1-form β)")
        return beta if T is None else T.edge_form_from_input(beta)

    def _heat_offdiag(self, transport) -> np.ndarray:
        """Per edge e = (i, j): the entry [j, i] = −s t w_e e^{iρ_e} of s(M + tL∇)."""
        if transport is self.rho:
            return (-self._scale * self.t) * self._w * self._edge_directions()[2]
        return (-self._scale * self.t) * self._w * np.exp(1j * transport)

    @property
    def _A(self) -> dict:
        """{twisted: s(M + tL∇) as a full CSR matrix} (the iterative strategies' products)."""
        if self._A_full is None:
            G = self._vgraph
            self._A_full = {k: G.full(self._diag, self._heat_offdiag(tr)) for k, tr in self._transports.items()}
        return self._A_full

    def _auto_strategy(self, direct_threshold) -> str:
        n = self.mesh.nV
        if direct_threshold is not None:
            return "direct" if n <= int(direct_threshold) else "gauge"
        an = self._vgraph.analysis()
        real, cplx = an.predicted_bytes(np.float64), an.predicted_bytes(np.complex128)
        if fits_in_memory(cplx * len(self._transports) + real):
            return "direct"
        return "gauge" if fits_in_memory(2 * real) else "cg"

    @property
    def L(self):
        """The cotan Laplacian (nV × nV, CSR) of the Poisson step."""
        if self._L is None:
            self._L = self._vgraph.full(self._deg, -self._w)
        return self._L

    def set_torsion_potential(self, torsion_potential) -> "VectorHeatSolver":
        """Use the torsion β = d0 u of a new vertex potential u (``None``: no torsion), keeping
        every factorisation: an exact torsion is a gauge change of the torsion-free operator
        (z ↦ e^{iu} z maps ρ-transport to (ρ + β)-transport), so only the untwisted operator
        is ever factored or iterated on.  Not for a solver built with a general 1-form
        ``torsion``.  Returns the solver."""
        if self.beta is not None and self._twist is None:
            raise InputError("this solver was built with a general torsion 1-form β; build a new "
                             "VectorHeatSolver to change it")
        if torsion_potential is None:
            self.torsion_potential, self._twist, self.beta = None, None, None
            return self
        u = per_element(torsion_potential, self.mesh.nV, "torsion_potential", "vertex")
        self.torsion_potential = u
        self._twist = np.exp(1j * u)
        self.beta = dec.d0(self.mesh) @ u
        return self

    def _heat_factor(self, twisted: bool):
        """The Cholesky factorisation of s(M + tL∇) (twisted: with the general β), on the vertex
        graph's shared analysis (computed on first use)."""
        if twisted not in self._lu:
            G = self._vgraph
            self._lu[twisted] = G.analysis().factor(
                values=G.lower_values(self._diag, self._heat_offdiag(self._transports[twisted])),
                what="vector heat operator M + tL∇ (rows are vertices)")
        return self._lu[twisted]

    def _scalar_factor(self):
        """The Cholesky factorisation of the scalar heat operator s(M + tL) (shared analysis)."""
        if self._P is None:
            G = self._vgraph
            off = (-self._scale * self.t) * self._w
            self._P = G.analysis().factor(values=G.lower_values(self._diag, off),
                                          what="scalar heat operator M + tL (rows are vertices)")
        return self._P

    def _poisson_solver(self) -> GroundedLaplacian:
        """The grounded cotan Laplacian (p = 0 at the first vertex of each component)."""
        if self._poisson is None:
            m, G = self.mesh, self._vgraph
            amg = self.strategy == "cg" or (self.amg_threshold is not None and m.nV > self.amg_threshold)
            if not amg and self.strategy == "gauge":
                amg = not fits_in_memory(2 * G.analysis().predicted_bytes(np.float64))
            what = "cotan Laplacian of the Poisson step (rows are vertices)"
            if amg:
                self._poisson = GroundedLaplacian(self.L, m.vertex_components, what=what, method="amg")
            else:
                self._poisson = GroundedLaplacian(None, m.vertex_components, analysis=G.analysis(), what=what,
                                                  values=G.lower_values(self._deg, -self._w),
                                                  full=lambda G=G, d=self._deg, w=self._w: G.full(d, -w))   # not self: no cycle
        return self._poisson

    def _edge_directions(self):
        """(e^{iθ_ij}, e^{iθ_ji}, e^{iρ}) per edge: the unit directions of each edge in its two
        vertices' tangent coordinates and the transport ρ = θ_ji + π − θ_ij, whose exponential is
        −e^{iθ_ji} e^{−iθ_ij} (two complex exponentials instead of three; the heat operator and
        the divergence share them)."""
        if self._er is None:
            th_ij, th_ji = lap.vertex_edge_angles(self.mesh)
            eij, eji = np.exp(1j * th_ij), np.exp(1j * th_ji)
            self._er = (eij, eji, -eji * np.conj(eij))
        return self._er

    def _divergence_operator(self):
        """K with −Re(K Z) = the divergence of Z (:func:`torsion.heat.vector_divergence`), on the
        vertex graph's lower pattern (:class:`~torsion.heat.operators.SplitOperator`)."""
        if self._div is None:
            self._div = divergence_split(self.mesh, self._vgraph, *self._edge_directions())
        return self._div

    def _balls(self, sources, out=None, support: bool = False):
        """(nV, k): the radial field's right-hand sides at the k ``sources``
        (:func:`torsion.heat.outward_ball_rhs`), with the vertex angles kept by the solver
        (``out``: a zero block to write them into; ``support``: also the rows they live on)."""
        if self._angles is None:
            th_ij, th_ji = lap.vertex_edge_angles(self.mesh)
            self._angles = (lap.vertex_corner_angles(self.mesh), th_ij, th_ji)
        return _ball_rhs(self.mesh, sources, *self._angles, out=out, support=support)

    def setup(self) -> "VectorHeatSolver":
        """Build every factorisation now (otherwise done on the first query)."""
        if self.strategy == "direct":
            for k in self._transports:
                self._heat_factor(k)
        if self.strategy == "gauge":
            self._scalar_factor()
            self._abs_A()
            self._adjacency()
            self._tree_graph()
        self._poisson_solver()
        self._divergence_operator()
        return self

    # ---------------------------------------------------------------- the heat solves
    def _far_distance(self, source: int) -> float:
        """Euclidean distance from ``source`` to the farthest vertex of its component (on a metric
        mesh, the longest shortest edge path from it: an upper bound of the geodesic one).  The
        input's positions serve the intrinsic triangulation too: it is the same surface."""
        m = self.input_mesh
        if not m.has_positions:                      # a metric mesh: the longest shortest edge path
            d = m.edge_path_distances(source)[0]
            return float(d[np.isfinite(d)].max())
        comp = m.vertex_components
        P = m.V if m.n_components == 1 else m.V[comp == comp[source]]
        return float(np.sqrt(((P - m.V[source]) ** 2).sum(axis=1).max()))

    def _decades(self, source: int, t: float | None = None) -> float:
        """Estimated decades the heat kernel spans from ``source`` to the farthest vertex of its
        component: rings · (−log10 λ), with rings = (Euclidean distance)/h and λ the decay per
        ring of the 1-D screened chain (1 + 2a)u_k = a(u_{k−1} + u_{k+1}), a = t/h², i.e.
        λ = 2a / (1 + 2a + √(1 + 4a)) (≈ e^{−h/√t} for t ≫ h², ≈ a for t ≪ h²).  Euclidean
        distances underestimate geodesic ones: an estimate; the solves check for underflow."""
        h = self.mean_edge
        a = (self.t if t is None else t) / (h * h)
        lam = 2.0 * a / (1.0 + 2.0 * a + np.sqrt(1.0 + 4.0 * a))
        return self._far_distance(source) / h * -np.log10(lam)

    def _check_heat_time(self, source: int) -> float:
        if self._decades_bound is None:                     # any source: the bounding-box diagonal
            m = self.input_mesh                             # (of the input: the same surface as T's)
            if m.has_positions:
                diag = float(np.linalg.norm(m.V.max(axis=0) - m.V.min(axis=0)))
            else:                                     # twice the eccentricity of each component's first vertex
                roots = np.unique(m.vertex_components, return_index=True)[1]
                d = m.edge_path_distances(roots)
                diag = 2.0 * float(d[np.isfinite(d)].max())
            h = self.mean_edge
            a = self.t / (h * h)
            self._decades_bound = diag / h * -np.log10(2.0 * a / (1.0 + 2.0 * a + np.sqrt(1.0 + 4.0 * a)))
        if self._decades_bound <= 250.0:                   # no scaling needed, nothing to refuse
            return self._decades_bound
        d = self._decades(source)
        if d > MAX_DECADES:
            lo, hi = np.log(self.t), np.log(self.t) + 200.0        # t_min by bisection on the estimate
            for _ in range(100):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if self._decades(source, np.exp(mid)) > 0.9 * MAX_DECADES else (lo, mid)
            t_min = float(np.exp(hi))
            raise InputError(f"heat time t = {self.t:.3g} is too small for this mesh: the heat kernel would fall "
                             f"by about 10^{d:.0f} from vertex {source} to the farthest vertex (double precision "
                             f"holds about 10^{MAX_DECADES:.0f}); use t ≥ {t_min:.2g} (t_coef ≥ "
                             f"{t_min / self.mean_edge ** 2:.2g})")
        return d

    @staticmethod
    def _lift_exponent(decades):
        """k such that 10^k lifts a heat kernel spanning ``decades`` (:meth:`_check_heat_time`;
        a number or an array) into the normal range of double precision: k = D − 250 clipped to
        [0, 280] (0 wherever D ≤ 250)."""
        return np.clip(np.ceil(decades) - 250.0, 0.0, 280.0)

    def _solve_heat(self, B, twisted: bool, source, with_abs: bool = False, overwrite: bool = False, rows=None):
        """Solve (M + t L∇) X = B for the columns of B (n, k), accurate in the far field, each
        column for its right-hand side at unit size (an exact power of two: only directions are
        used).  ``source``: the source vertex of every column (an int) or of each column ((k,)
        ints) — it sets the column's far-field lift and the vertices it must reach; a column does
        not depend on the other columns of the block.  ``with_abs``: return (X, |X|).
        ``overwrite``: B is the caller's temporary (the direct solve scales it in place; ``rows``:
        B is zero outside them, :meth:`torsion.solvers.Factorization.solve`)."""
        n = self.mesh.nV
        if twisted and self._twist is not None:       # β = d0 u: z ↦ e^{iu} z maps ρ-transport to (ρ+β)
            D = self._twist[:, None]
            B = _product(D, np.asarray(B, complex).reshape(n, -1), conj=True).conj()     # e^{−iu} B
            X = _product(D, self._solve_heat(B, False, source))
            return (X, np.abs(X)) if with_abs else X
        B = np.asarray(B, complex).reshape(n, -1)
        k = B.shape[1]
        cols_src = np.broadcast_to(np.asarray(source, dtype=np.int64), (k,))
        decades = {int(v): self._check_heat_time(int(v)) for v in np.unique(cols_src)}
        if self.strategy != "direct":
            big = np.abs(B).max(axis=0) if k else np.zeros(0)
            unit = np.where(big > 0, np.ldexp(1.0, -np.frexp(np.where(big > 0, big, 1.0))[1]), 1.0)
            X = self._solve_iterative_columns(np.ascontiguousarray(B * (self._scale * unit)), twisted, cols_src)
            return (X, np.abs(X)) if with_abs else X
        F = self._heat_factor(twisted)
        # the kernel spans ~10^-decades: return it scaled into the normal range (directions only)
        k_now = self._lift_exponent(np.array([decades[int(v)] for v in cols_src]))
        # (overwritten: a lift below re-solves B[:, cols], whose unit right-hand sides are the same)
        X = F.solve(B, scale=10.0 ** k_now, tile=self._tile, unit_rhs=True, overwrite_b=overwrite, rows=rows)
        eta = F.last_backward_error if F.last_checked else None     # η of this solve, when it was computed
        aX = _modulus(X.real, X.imag)
        reach = self._column_reach(cols_src)
        if reach is None and aX.min() >= np.finfo(float).tiny:     # the common case: one reduction
            low = np.zeros(k, bool)
        else:
            low = aX.min(axis=0) < np.finfo(float).tiny if reach is None else \
                ((aX < np.finfo(float).tiny) & reach).any(axis=0)
        bad = np.flatnonzero(low)
        if bad.size:                                    # lift the far field as far as the near field allows
            tiny = aX[:, bad] < np.finfo(float).tiny
            if reach is not None:
                tiny &= reach[:, bad]
            top = aX[:, bad].max(axis=0)
            kb = k_now[bad]
            k2 = np.where(top > 0, np.minimum(np.floor(300.0 - np.log10(np.where(top > 0, top, 1.0))), 300.0 - kb), 0.0)
            up = k2 > 0
            if up.any():
                cols = bad[up]
                X[:, cols] = F.solve(B[:, cols], scale=10.0 ** (kb[up] + k2[up]), tile=self._tile, unit_rhs=True)
                aX[:, cols] = _modulus(X[:, cols].real, X[:, cols].imag)
                again = aX[:, cols] < np.finfo(float).tiny
                tiny[:, up] = again if reach is None else again & reach[:, cols]
            still = np.flatnonzero(tiny.any(axis=0))
            if still.size:
                c = int(still[0])
                self._vanishing(np.flatnonzero(tiny[:, c]), decades[int(cols_src[bad[c]])], int(cols_src[bad[c]]))
        self.last_stats = {"strategy": "direct", "backward_error": None if eta is None else float(np.max(eta)),
                           "checked": F.last_checked, "converged": True, "kind": F.kind}
        return (X, aX) if with_abs else X

    def _column_reach(self, cols_src):
        """(n, k) bool: the vertices on the component of each column's source, or None on a
        connected mesh."""
        m = self.mesh
        if m.n_components == 1:
            return None
        comp = m.vertex_components
        return comp[:, None] == comp[np.asarray(cols_src)][None, :]

    def _solve_iterative_columns(self, B, twisted: bool, cols_src):
        """The iterative strategies (:mod:`.gauge`) are built around one source (its tree gauge,
        its decay): the columns of each source are solved together, one source after another."""
        uniq = np.unique(cols_src)
        if uniq.size == 1:
            return self._solve_iterative(B, twisted, int(uniq[0]))
        X = np.empty_like(B)
        stats = []
        for v in uniq:
            cols = np.flatnonzero(cols_src == v)
            X[:, cols] = self._solve_iterative(np.ascontiguousarray(B[:, cols]), twisted, int(v))
            stats.append(self.last_stats)
        self.last_stats = {"strategy": self.strategy, "sources": int(uniq.size),
                           "iterations": sum(st.get("iterations", 0) for st in stats),
                           "backward_error": max(st["backward_error"] for st in stats),
                           "converged": all(st["converged"] for st in stats)}
        return X

    def _vanishing(self, verts, decades, source):
        """SolverError for the vertices ``verts`` (reachable from ``source``) where a heat solve underflows."""
        if decades > 100.0 or verts.size > 1:
            raise SolverError(f"the heat kernel underflows in double precision at {verts.size} vertices (first: "
                              f"vertex {int(verts[0])}; from vertex {source} it falls by more than 10^300 "
                              f"at t = {self.t:.3g}): use a larger heat time (t or t_coef)",
                              kind="underflow", row=int(verts[0]))
        raise SolverError(f"the heat-diffused vector vanishes at vertex {int(verts[0])}: its direction is undefined "
                          "there (a symmetric configuration?); choose another source or heat time",
                          kind="vanishing", row=int(verts[0]))

    # ---------------------------------------------------------------- the toolbox (internal API)
    def solve_vector_heat(self, B, twisted: bool = True, scale: float = 1.0) -> np.ndarray:
        """(M + tL∇^β)⁻¹ B for B (nV,) or (nV, k) complex (any sources), with the solver's torsion
        when ``twisted``; exact (factors the operator on first use, whatever the strategy).
        ``scale`` multiplies the result inside the solve (far fields below 1e-300)."""
        B = np.asarray(B, dtype=complex)
        one = B.ndim == 1
        B2 = B.reshape(self.mesh.nV, -1)
        if twisted and self._twist is not None:
            D = self._twist[:, None]
            X = _product(D, self._heat_factor(False).solve(_product(D, B2, conj=True).conj() * self._scale,
                                                           scale=scale, tile=self._tile))
        else:
            X = self._heat_factor(bool(twisted and self.beta is not None)).solve(B2 * self._scale, scale=scale,
                                                                                 tile=self._tile)
        return X[:, 0] if one else X

    def solve_scalar_heat(self, B, scale: float = 1.0) -> np.ndarray:
        """(M + tL)⁻¹ B for B (nV,) or (nV, k), real or complex (one real factorisation)."""
        return self._scalar_factor().solve(np.asarray(B) * self._scale, scale=scale, tile=self._tile)

    def solve_poisson(self, b, check: bool = True, order: str = "C", overwrite_b: bool = False,
                      ground: bool = True) -> np.ndarray:
        """p with L p = b (L the cotan Laplacian), p = 0 at the first vertex of each connected
        component; ``b`` must sum to zero per component (checked unless ``check=False``).
        ``order``, ``overwrite_b``: as :meth:`torsion.solvers.Factorization.solve`; ``ground=False``
        (a connected mesh): p up to a constant (:meth:`torsion.solvers.GroundedLaplacian.solve`)."""
        return self._poisson_solver().solve(b, check=check, tile=self._tile, order=order, overwrite_b=overwrite_b,
                                            ground=ground)

    def divergence(self, Z) -> np.ndarray:
        """−(integrated divergence) of the vertex vector field Z (:func:`torsion.heat.vector_divergence`),
        as one cached sparse product."""
        Z = np.asarray(Z, dtype=complex)
        return -np.real(self._divergence_operator() @ Z)

    # ---------------------------------------------------------------- queries
    def _transport_columns(self, src: np.ndarray, Z: np.ndarray, twisted: bool = True) -> np.ndarray:
        """(nV, k) complex: the tangent vectors ``Z`` (k,) (complex, nonzero, each in its source's
        frame) transported from the checked sources ``src`` (k,) to every vertex by vector heat
        flow, one column per source, with the torsion if one was given (``twisted``); magnitude
        |z| everywhere, NaN where the diffused vector is zero (off the source's component).  The
        step of :meth:`transport` (one source: k = 1) and :meth:`transports` (:mod:`.toolbox`,
        which applies the ``unreachable`` policy and checks the result)."""
        k = len(src)
        b = np.zeros((self.mesh.nV, k), complex, order="F")
        b[src, np.arange(k)] = Z / np.abs(Z)
        X = self._solve_heat(b, twisted and self.beta is not None, src)
        return np.abs(Z)[None, :] * _normalize(X)

    def _source_vector(self, s: int, vector) -> complex:
        """One source vector, given in the *input's* frame at ``s`` (complex, (2,), or (3,) in
        space, projected onto the input's tangent plane), in the frame of ``mesh`` (the same
        without an intrinsic triangulation; :mod:`.frames`)."""
        v = np.asarray(vector)
        if v.dtype == object or not (np.issubdtype(v.dtype, np.number)):
            raise InputError(f"tangent vector must be numeric, got {vector!r}")
        if v.shape == ():
            if not np.isfinite(v):
                raise InputError(f"tangent vector must be finite, got {vector!r}")
            z = complex(v)
        elif not np.all(np.isfinite(v)):
            raise InputError(f"tangent vector must be finite, got {vector!r}")
        elif v.shape == (2,):
            v = v.astype(float)
            z = complex(v[0], v[1])
        elif v.shape == (3,):
            v = v.astype(float)
            X, Y, _ = self._input_basis()
            z = complex(v @ X[s], v @ Y[s])
        else:
            raise InputError(f"tangent vector must be complex, (2,) in the source's frame or (3,) in space; got shape {v.shape}")
        return complex(self._vectors_from_input([s], np.array([z]))[0])

    def _vector_heat_columns(self, src: np.ndarray, parts: bool = False) -> dict:
        """Steps 1–4 of :mod:`torsion.heat` from the checked sources ``src`` (k,), one column per
        source: ``z`` (nV, k) complex, the log maps in the sources' tangent frames (X, Y) whose
        norm is the geodesic distance; ``distance`` φ; ``reach`` (None, or (nV, k): where H is
        defined; NaN elsewhere) and the solves' ``stats``; with ``parts`` also the unit fields
        ``radial`` R and ``horizontal`` H (complex, vertex frames) and ``angle`` = arg(R H̄).
        The ``"vector_heat"`` strategy of :meth:`log_map` (k = 1) and :meth:`log_maps` (:mod:`.toolbox`).

        R and H of all k sources are one 2k-column solve (with β = d0 u, H^β = e^{iu} · the heat
        solve of e^{−iu_s} δ_s: no twisted operator), the k distances one k-column Poisson solve;
        the fields are kept as real and imaginary parts (real arithmetic: a column's bits do not
        depend on the other columns).
        """
        m = self.mesh
        n, k = m.nV, len(src)
        cols = np.arange(k)
        tw = self._twist
        if self.beta is None or tw is not None:
            # R untwisted, H twisted: with β = d0 u one untwisted solve gives both
            B = np.zeros((n, 2 * k), complex, order="F")       # column-major: what the native solve reads
            rows = self._balls(src, out=B[:, :k], support=True)[1]      # the one-rings hold the sources too
            B[src, k + cols] = 1.0 if tw is None else np.conj(tw[src])
            X, aX = self._solve_heat(B, False, np.concatenate([src, src]), with_abs=True, overwrite=True, rows=rows)
            st = dict(self.last_stats)
            Xr, aR, aH = X[:, :k], aX[:, :k], aX[:, k:]
            Xh = X[:, k:] if tw is None else _product(tw[:, None], X[:, k:])
        else:
            b_hor = np.zeros((n, k), complex)
            b_hor[src, cols] = 1.0
            Xr, aR = self._solve_heat(self._balls(src), False, src, with_abs=True, overwrite=True)
            st = dict(self.last_stats)
            Xh, aH = self._solve_heat(b_hor, True, src, with_abs=True, overwrite=True)
            st = {"untwisted": st, "twisted": dict(self.last_stats)}
        # the same formulas for every column, whatever the others hold (a chunk's rows do not
        # depend on its other sources): NaN where a field vanishes (off the source's component).
        # R = X_R / |X_R| is kept as (Re; Im) stacked in one (2n, k) block: the divergence is then
        # one sparse product (:meth:`~torsion.heat.operators.SplitOperator.stacked`)
        reach = None if m.n_components == 1 and aH.min() > 0 else aH > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_r = np.divide(1.0, aR)
            inv_h = np.divide(1.0, aH)
        RR = np.empty((2 * n, k))
        Rr, Ri = RR[:n], RR[n:]
        with np.errstate(invalid="ignore"):
            np.multiply(Xr.real, inv_r, out=Rr)
            np.multiply(Xr.imag, inv_r, out=Ri)
        Rr[src, cols] = 0.0
        Ri[src, cols] = 0.0
        K = self._divergence_operator().stacked()
        div = K @ (RR if reach is None else np.where(np.concatenate([reach, reach]), RR, 0.0))
        div -= m.vertex_component_means(div)    # the discrete divergence need not sum to exactly zero
        phi = self.solve_poisson(div, check=False, overwrite_b=True, ground=False)     # φ − φ(source) next
        phi -= phi[src, cols]
        if reach is not None:
            phi[~reach] = np.nan
        phi[src, cols] = 0.0
        # z = φ R H̄ = φ/|X_H| · (Rr Xr_H + Ri Xi_H, Ri Xr_H − Rr Xi_H)   (R = 0 at the source)
        Xhr, Xhi = Xh.real, Xh.imag
        with np.errstate(invalid="ignore"):
            scale = phi * inv_h
            dr = Rr * Xhr
            dr += Ri * Xhi
            di = Ri * Xhr
            di -= Rr * Xhi
            z = np.empty((n, k), complex)
            np.multiply(scale, dr, out=z.real)
            np.multiply(scale, di, out=z.imag)
        self.last_stats = st
        out = {"z": z, "distance": phi, "reach": reach, "stats": st}
        if parts:
            with np.errstate(invalid="ignore"):
                Hr, Hi = Xhr * inv_h, Xhi * inv_h
            out.update(radial=Rr + 1j * Ri, horizontal=Hr + 1j * Hi, angle=np.arctan2(di, dr))
        return out

    def distance(self, source, unreachable: str = "raise") -> np.ndarray:
        """(nV,) geodesic distance from ``source`` (the norm of the log map, vector heat method);
        ``unreachable`` as in :meth:`log_map`.  The heat method's distance is :meth:`geodesic_distance`."""
        return self.log_map(source, strategy="vector_heat", return_parts=True, unreachable=unreachable)["distance"]
