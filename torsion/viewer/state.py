"""The viewer's model: :class:`ViewerState` holds the design (reference connection, n,
singularities, torsion potential, the source vertices of the heat toolbox — log map and its
strategy, geodesic distance, transport, extend_scalar —, the optimal field's alignment and
direction constraints) and every action and result, without a GUI."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import dec, hodge
from ..connection import hinge_angles, levi_civita_angles
from ..errors import InputError, TorsionError
from ..mesh import Mesh, TorsionWarning
from .._checks import as_int, check_n
from .face_vectors import dual_form_to_face_vectors
from .sources import SourceQueries

REFERENCES = ("levi_civita", "hinge")
_REFERENCE_ALIASES = {"lc": "levi_civita", "LC": "levi_civita", "eta": "hinge"}
DUALS = ("barycentric", "circumcentric", "mixed")
AXES = {"x": 0, "y": 1, "z": 2}
ALIGNMENTS = ("none", "curvature", "boundary")


def suggest_singularities(mesh: Mesh, n: int) -> dict:
    """Singularities satisfying Poincaré–Hopf (Σ k_i/n = χ on every closed component), spread out
    by farthest-point sampling: :func:`torsion.trivial.poincare_hopf_singularities`."""
    from ..trivial import poincare_hopf_singularities

    return poincare_hopf_singularities(mesh, n=n)


@dataclass
class Bump:
    """Gaussian bump of the torsion potential: f(x) = amplitude · exp(−|x − center|² / (2 radius²))."""

    center: np.ndarray
    radius: float
    amplitude: float
    face: int = -1

    def __call__(self, X: np.ndarray) -> np.ndarray:
        r2 = ((X - self.center) ** 2).sum(axis=1)
        return self.amplitude * np.exp(-0.5 * r2 / self.radius ** 2)


@dataclass
class LinearPotential:
    """Global potential f(x) = amplitude · ((x − c)·axis) / extent (c the bounding-box centre,
    extent its size along axis): a field twist of ``amplitude`` radians from one end to the other."""

    axis: str = "z"
    amplitude: float = 0.0



class ViewerState(SourceQueries):
    """Everything the viewer edits and computes, without any GUI (see the module docstring);
    the heat toolbox's queries from the source vertices come from :class:`SourceQueries`.

    Parameters
    ----------
    mesh : Mesh
    n : int              symmetry of the direction field (1 vector, 2 line, 4 cross field, ...)
    reference : "levi_civita" (alias "lc") | "hinge"   reference the trivial connection is offset from
    dual : str           dual used for α^LC and the torsion τ = α − α^LC
    star : str           Hodge star of the ⋆1⁻¹ norm and Hodge decomposition ("auto")
    singularities : dict vertex → k (index k/n); None = :func:`suggest_singularities`
    """

    def __init__(self, mesh: Mesh, n: int = 1, reference: str = "levi_civita", dual: str = "barycentric",
                 star: str = "auto", singularities: dict | None = None):
        self.mesh = mesh
        reference = self._check_reference(reference, dual)
        self.reference, self.dual = reference, dual
        self.n = check_n(n)
        self.star = hodge.resolve_star(mesh, star)
        self.singularities: dict[int, int] = {}
        self.bumps: list[Bump] = []
        self.linear = LinearPotential()
        self.log_source: int | None = None
        self.extra_sources: list[int] = []        # more sources of the distance / transport / extend_scalar
        from ..heat import DEFAULT_LOG_MAP_STRATEGY
        self.log_strategy = DEFAULT_LOG_MAP_STRATEGY
        self.alignment = "none"               # the optimal field's target: none, curvature, boundary
        self.alignment_weight: float | None = None   # None: torsion.aligned's default for the target
        self.constraints: dict[int, np.ndarray] = {}  # face -> 3-D direction (tangent)
        self.hard_constraints = False
        self.stripes_of = "parallel"
        self.seed_face = 0
        self.status = ""
        self.timings: dict[str, float] = {}
        self.results: dict = {}
        self._version = 0                 # bumps on every edit
        self._computed = -1               # version the results belong to
        self._lazy: dict = {}             # on-demand results, keyed with the version
        self._solvers: dict = {}
        lo, hi = mesh.V.min(axis=0), mesh.V.max(axis=0)
        self.center = 0.5 * (lo + hi)
        self.extent = np.maximum(hi - lo, 1e-12)
        self.diagonal = float(np.linalg.norm(hi - lo)) or 1.0
        # stripes along the diagonal: one period per ~6 mean edge lengths (torsion.stripes default)
        self.stripe_frequency = float(max(1.0, round(self.diagonal / (6.0 * mesh.mean_edge_length))))
        self.max_stripe_frequency = float(max(2.0, self.diagonal / (3.0 * mesh.mean_edge_length)))
        if singularities is None:
            singularities = suggest_singularities(mesh, self.n)
        for v, k in dict(singularities).items():
            self.add_singularity(int(v), int(k))

    # ---------------------------------------------------------------- checks
    @staticmethod
    def _check_reference(reference, dual) -> str:
        reference = _REFERENCE_ALIASES.get(reference, reference)
        if reference not in REFERENCES:
            raise InputError(f"reference connection must be one of {', '.join(REFERENCES)}, got {reference!r}")
        dec.check_dual(dual)
        return reference

    def _check_vertex(self, v) -> int:
        vi = as_int(v, "vertex")
        if not 0 <= vi < self.mesh.nV:
            raise InputError(f"vertex {v} out of range [0, {self.mesh.nV - 1}]")
        return vi

    def _edit(self):
        self._version += 1

    # ---------------------------------------------------------------- actions
    def set_reference(self, reference: str | None = None, dual: str | None = None) -> None:
        """Choose the reference connection ("lc" = α^LC of Eq. 10, "hinge" = η) and the dual."""
        reference = self.reference if reference is None else reference
        dual = self.dual if dual is None else dual
        reference = self._check_reference(reference, dual)
        if (reference, dual) != (self.reference, self.dual):
            self.reference, self.dual = reference, dual
            self._edit()

    def set_n(self, n: int) -> None:
        """Change the symmetry; indices k/n are kept (k rescaled) where that stays an integer."""
        n = check_n(n)
        if n == self.n:
            return
        old, new = self.singularities, {}
        dropped = []
        for v, k in old.items():
            kn = k * n / self.n
            if kn == int(kn) and kn != 0:
                new[v] = int(kn)
            else:
                dropped.append(v)
        self.n = n
        self.singularities = new
        self.status = (f"n = {n}: dropped {len(dropped)} singularities whose index is not a multiple of 1/{n}"
                       if dropped else f"n = {n}")
        self._edit()

    def add_singularity(self, v: int, k: int = 1) -> None:
        """Add index k/n at vertex v (adds to an existing singularity there; 0 removes it)."""
        v = self._check_vertex(v)
        k = as_int(k, "singularity index numerator k (index = k/n)")
        if self.mesh.is_boundary_vertex[v]:
            raise InputError(f"vertex {v} is on the boundary; singularities go on interior vertices")
        total = self.singularities.get(v, 0) + k
        if total == 0:
            self.singularities.pop(v, None)
        else:
            self.singularities[v] = total
        self._edit()

    def remove_singularity(self, v: int) -> bool:
        """Remove the singularity at v; returns whether there was one."""
        v = self._check_vertex(v)
        had = self.singularities.pop(v, None) is not None
        if had:
            self._edit()
        return had

    def nearest_singularity(self, point) -> int | None:
        if not self.singularities:
            return None
        vs = np.fromiter(self.singularities, dtype=np.int64)
        return int(vs[np.argmin(np.linalg.norm(self.mesh.V[vs] - np.asarray(point, float), axis=1))])

    def clear_singularities(self) -> None:
        self.singularities = {}
        self._edit()

    def suggest_singularities(self) -> None:
        """Replace the singularities by :func:`suggest_singularities` (Poincaré–Hopf satisfied)."""
        self.singularities = suggest_singularities(self.mesh, self.n)
        self._edit()

    def add_bump(self, face: int | None = None, point=None, radius: float = 0.15,
                 amplitude: float = np.pi) -> Bump:
        """Add a Gaussian bump of the torsion potential centred at ``point`` (or face ``face``'s
        barycentre); ``radius`` is a fraction of the bounding-box diagonal, amplitude in radians."""
        if point is None:
            if face is None:
                raise InputError("add_bump needs a face or a point")
            if int(face) != face or not 0 <= int(face) < self.mesh.nF:
                raise InputError(f"face {face} out of range [0, {self.mesh.nF - 1}]")
            point = self.mesh.face_barycenters[int(face)]
        point = np.asarray(point, dtype=float).reshape(3)
        if not np.all(np.isfinite(point)):
            raise InputError("bump centre must be a finite point")
        if not (radius > 0 and np.isfinite(radius)):
            raise InputError(f"bump radius must be positive, got {radius}")
        if not np.isfinite(amplitude):
            raise InputError(f"bump amplitude must be finite, got {amplitude}")
        b = Bump(point, float(radius) * self.diagonal, float(amplitude), -1 if face is None else int(face))
        self.bumps.append(b)
        self._edit()
        return b

    def clear_bumps(self) -> None:
        self.bumps = []
        self._edit()

    def set_linear_potential(self, amplitude: float, axis: str = "z") -> None:
        """Global potential f = amplitude · ((x − c)·axis)/extent (radians of twist end to end)."""
        if axis not in AXES:
            raise InputError(f"axis must be one of x, y, z, got {axis!r}")
        if not np.isfinite(amplitude):
            raise InputError("amplitude must be finite")
        if (amplitude, axis) != (self.linear.amplitude, self.linear.axis):
            self.linear = LinearPotential(axis, float(amplitude))
            self._edit()

    def set_log_source(self, v: int | None) -> None:
        self.log_source = None if v is None else self._check_vertex(v)
        self._edit()

    def set_log_strategy(self, strategy: str) -> None:
        """How the log map is computed: "hybrid" (default), "vector_heat" or "affine_local"
        (:mod:`torsion.heat.toolbox`)."""
        from ..heat import check_strategy
        strategy = check_strategy(strategy)
        if strategy != self.log_strategy:
            self.log_strategy = strategy
            self._lazy.pop("log map", None)

    # ---------------------------------------------------------------- alignment and constraints
    def set_alignment(self, alignment: str | None, weight: float | None = None) -> None:
        """The optimal field's target (:mod:`torsion.aligned`): "none" (or None: the smoothest
        field), "curvature" (principal directions; needs an even n) or "boundary" (tangent to
        the boundary; needs a boundary), and its weight against smoothness (None: the default
        of :func:`torsion.aligned.aligned_field`)."""
        alignment = "none" if alignment is None else alignment
        if alignment not in ALIGNMENTS:
            raise InputError(f"alignment must be one of {', '.join(ALIGNMENTS)}, got {alignment!r}")
        if alignment == "boundary" and self.mesh.is_closed:
            raise InputError("alignment 'boundary' needs a mesh with boundary; this mesh is closed")
        if weight is not None:
            try:
                weight = float(weight)
            except (TypeError, ValueError):
                raise InputError(f"alignment weight must be a positive number, got {weight!r}") from None
            if not weight > 0:
                raise InputError(f"alignment weight must be a positive number, got {weight!r}")
        if (alignment, weight) != (self.alignment, self.alignment_weight):
            self.alignment, self.alignment_weight = alignment, weight
            self._lazy.pop("optimal field", None)
            self._lazy.pop("stripes", None)

    def add_constraint(self, face: int, direction) -> np.ndarray:
        """Constrain the optimal field at ``face`` to ``direction`` (a 3-D vector, projected onto
        the face's plane; replaces a constraint there).  Returns the unit tangent direction."""
        f = as_int(face, "face")
        if not 0 <= f < self.mesh.nF:
            raise InputError(f"face {face} out of range [0, {self.mesh.nF - 1}]")
        d = np.asarray(direction, dtype=float).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise InputError(f"constraint direction must be a finite 3-D vector, got {direction!r}")
        nrm = self.mesh.face_normals[f]
        t = d - (d @ nrm) * nrm
        ln = float(np.linalg.norm(t))
        if not ln > 1e-12 * max(float(np.linalg.norm(d)), 1e-300):
            raise InputError(f"constraint direction at face {f} is zero or normal to the face: no tangent direction")
        self.constraints[f] = t / ln
        self._lazy.pop("optimal field", None)
        self._lazy.pop("stripes", None)
        return self.constraints[f]

    def constraint_from_drag(self, face: int, start, end) -> np.ndarray:
        """A constraint at ``face`` along the drag from ``start`` to ``end`` (points in space, e.g.
        the surface points under the mouse when the button went down and up), projected onto the
        face's plane.  A drag shorter than 1% of a mean edge length is refused."""
        a = np.asarray(start, dtype=float).reshape(-1)
        b = np.asarray(end, dtype=float).reshape(-1)
        if a.shape != (3,) or b.shape != (3,) or not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise InputError("a drag needs two finite 3-D points")
        if np.linalg.norm(b - a) < 1e-2 * self.mesh.mean_edge_length:
            raise InputError("drag a direction: press on a face and release the button a little away from it")
        return self.add_constraint(face, b - a)

    def remove_constraint(self, face: int) -> bool:
        had = self.constraints.pop(as_int(face, "face"), None) is not None
        if had:
            self._lazy.pop("optimal field", None)
            self._lazy.pop("stripes", None)
        return had

    def nearest_constraint(self, point) -> int | None:
        if not self.constraints:
            return None
        fs = np.fromiter(self.constraints, dtype=np.int64)
        c = self.mesh.face_barycenters[fs]
        return int(fs[np.argmin(np.linalg.norm(c - np.asarray(point, float), axis=1))])

    def clear_constraints(self) -> None:
        if self.constraints:
            self.constraints = {}
            self._lazy.pop("optimal field", None)
            self._lazy.pop("stripes", None)

    def set_hard_constraints(self, hard: bool) -> None:
        """Impose the constraints exactly (True) or as soft targets (False)."""
        hard = bool(hard)
        if hard != self.hard_constraints:
            self.hard_constraints = hard
            self._lazy.pop("optimal field", None)
            self._lazy.pop("stripes", None)

    def set_stripe_frequency(self, frequency: float) -> None:
        if not frequency > 0:
            raise InputError(f"stripe frequency must be positive, got {frequency}")
        if frequency != self.stripe_frequency:
            self.stripe_frequency = float(frequency)
            self._lazy.pop("stripes", None)

    def nearest_vertex(self, point, face: int | None = None) -> int:
        """The vertex nearest to ``point`` (among face ``face``'s corners if given)."""
        p = np.asarray(point, dtype=float).reshape(3)
        if face is not None and 0 <= face < self.mesh.nF:
            cand = self.mesh.F[face]
        else:
            cand = np.arange(self.mesh.nV)
        return int(cand[np.argmin(np.linalg.norm(self.mesh.V[cand] - p, axis=1))])

    # ---------------------------------------------------------------- derived quantities
    def potential(self, at: str = "faces") -> np.ndarray:
        """Torsion potential f: Σ bumps + linear potential, at face barycentres (a dual 0-form,
        the trivial connection gets d1ᵀ f) or at vertices (a primal 0-form u, the log map's
        torsion β = d0 u, Fig. 1)."""
        if at not in ("faces", "vertices"):
            raise InputError(f"potential at must be 'faces' or 'vertices', got {at!r}")
        X = self.mesh.face_barycenters if at == "faces" else self.mesh.V
        f = np.zeros(len(X))
        for b in self.bumps:
            f += b(X)
        if self.linear.amplitude:
            a = AXES[self.linear.axis]
            f += self.linear.amplitude * (X[:, a] - self.center[a]) / self.extent[a]
        return f

    def index_sum(self) -> float:
        return sum(self.singularities.values()) / self.n

    def reference_alpha(self) -> np.ndarray:
        if self.reference == "hinge":
            return hinge_angles(self.mesh)
        return levi_civita_angles(self.mesh, self.dual)

    # ---------------------------------------------------------------- compute
    def _trivial_solver(self):
        """The trivial-connection solver of :mod:`torsion.trivial` for the current settings.  Its
        Poisson factorisation is cached on the mesh, so a new n or reference costs nothing."""
        key = (self.reference, self.dual, self.n)
        if key not in self._solvers:
            from .. import trivial
            self._solvers[key] = trivial.trivial_solver(self.mesh, n=self.n, reference=self.reference,
                                                        dual=self.dual)
        return self._solvers[key]

    def compute(self, force: bool = False) -> dict:
        """Recompute the connection, its parallel field, the torsion and its Hodge parts.

        Returns ``results`` (also stored on the state): ``alpha``, ``alpha_ref``, ``alpha_lc``,
        ``potential``, ``curvature`` (per vertex), ``tau`` and ``tau_exact`` / ``tau_coexact`` /
        ``tau_harmonic`` (per edge), their face vectors ``*_vectors``, ``field`` (complex per face
        in the face frames, the representative direction of the n-field) and ``field_3d``.
        If the singularities violate Poincaré–Hopf the previous results are kept and
        ``status`` says why.  Raises nothing on such user errors; returns the results.
        """
        if self._computed == self._version and not force:
            return self.results
        m = self.mesh
        t_all = time.perf_counter()
        timings = {}
        try:
            t0 = time.perf_counter()
            solver = self._trivial_solver()
            f = self.potential()
            sol = solver.solve(dict(self.singularities), torsion_potential=f if np.any(f) else None)
            alpha = sol.alpha
            timings["trivial connection"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            from .. import fields
            theta = fields.parallel_field_angles(m, None, alpha, seed_face=self.seed_face, n=self.n)
            field = np.exp(1j * theta)
            timings["parallel field"] = time.perf_counter() - t0
        except TorsionError as exc:
            self.status = f"error: {exc}"
            self._computed = self._version
            return self.results
        t0 = time.perf_counter()
        alpha_lc = levi_civita_angles(m, self.dual)
        alpha_ref = self.reference_alpha()
        tau = alpha - alpha_lc
        tau[m.is_boundary_edge] = 0.0
        hd = hodge.hodge_decomposition(m, tau, self.star)
        timings["torsion + Hodge parts"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        eta = hinge_angles(m)
        from ..connection import unwrapped_holonomy
        curv = m.angle_defect + unwrapped_holonomy(m, alpha - eta)
        curv[m.is_boundary_vertex] = np.nan
        res = {
            "alpha": alpha, "alpha_ref": alpha_ref, "alpha_lc": alpha_lc, "potential": f,
            "curvature": curv, "tau": tau, "tau_exact": hd.exact, "tau_coexact": hd.coexact,
            "tau_harmonic": hd.harmonic, "hodge_star": hd.star,
            "torsion_norm": float(np.sqrt(max(hodge.norm2(m, tau, hd.star), 0.0))),
        }
        for k in ("tau", "tau_exact", "tau_coexact", "tau_harmonic"):
            res[k + "_vectors"] = dual_form_to_face_vectors(m, res[k])
        res["field"] = field
        e1, e2 = m.frames
        res["field_3d"] = field.real[:, None] * e1 + field.imag[:, None] * e2
        timings["display data"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - t_all
        self.timings.update(timings)
        self.results = res
        self._computed = self._version
        self._lazy = {}
        self.status = (f"ok: {len(self.singularities)} singularities, Σ index = {self.index_sum():g}, "
                       f"|τ| = {res['torsion_norm']:.3g}, update {1000 * timings['total']:.0f} ms")
        return res

    def parametrization(self):
        """The seamless / integer-grid parametrization of the current design
        (:func:`torsion.parametrize`, docs/parametrize.md): its cones are the singularities when
        n = 4 (index k/4; the default cones otherwise), and the torsion potential f steers the grid
        (d1ᵀf: it turns by f).  Re-solved after every edit of either; the mesh's factorisations are
        kept, so a moved cone re-solves without refactoring (a cone drag at 20k faces: ~0.2 s on a
        quiet machine, benchmarks/results/param.txt).  None and ``status`` saying why when no map
        exists; a map that is not a valid integer-grid map is returned and ``status`` names its
        problems."""
        def fn():
            import warnings
            from ..param import parametrize
            f = self.potential()
            sing = dict(self.singularities) if self.n == 4 else None
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", TorsionWarning)
                p = parametrize(self.mesh, singularities=sing, torsion_potential=f if np.any(f) else None)
            st = p.stats
            self.status = (f"parametrization: {st['singularities']} cones, {st['flipped']} flipped triangles"
                           + ("" if st["valid"] else " — not a valid integer-grid map: " + "; ".join(st["problems"])))
            return p
        return self._lazy_get("parametrization", fn)

    # on-demand (slower) results, recomputed when something changed
    def _lazy_get(self, key, fn):
        hit = self._lazy.get(key)
        if hit is not None and hit[0] == self._version:
            return hit[1]
        t0 = time.perf_counter()
        try:
            val = fn()
        except TorsionError as exc:
            self.status = f"{key}: error: {exc}"
            val = None
        self.timings[key] = time.perf_counter() - t0
        self._lazy[key] = (self._version, val)
        return val

    def optimal_field(self):
        """Smoothest n-field (Knöppel 2013) for the connection α_ref + d1ᵀ f (Fig. 4), complex per
        face — aligned to the curvature or the boundary and/or following the direction
        constraints when those are set (:mod:`torsion.aligned`).

        Without a target only the reference connection's field u0 is an eigenproblem (solved once
        per reference, n and dual).  An exact torsion d1ᵀf is a gauge change of the dual
        connection Laplacian: with (d1ᵀf)_e = f_L − f_R, |e^{inf_L}u_L − e^{in(α_e + f_L − f_R)}
        e^{inf_R}u_R| = |u_L − e^{inα_e}u_R|, so the smoothest field of α_ref + d1ᵀf is e^{inf} u0
        with the same eigenvalue — every potential edit updates the optimal field instantly and
        exactly.  A target does not turn with the gauge, so an aligned / constrained field is
        solved again (one sparse Hermitian solve) for every edit.
        """
        def fn():
            from .. import optimal
            alpha = hinge_angles(self.mesh) if self.reference == "hinge" else None   # None: α^LC
            if self.alignment != "none" or self.constraints:
                f = self.potential()
                tors = hodge.exact_form(self.mesh, f) if np.any(f) else None
                res = optimal.optimal_field(      # on the mesh as given: the gauge below is exact there
                    self.mesh, None, n=self.n, torsion=tors, on="faces", alpha=alpha, dual=self.dual,
                    align=None if self.alignment == "none" else self.alignment,
                    alignment_weight=self.alignment_weight if self.alignment != "none" else None,
                    constraints=dict(self.constraints) if self.constraints else None,
                    hard=self.hard_constraints and bool(self.constraints), intrinsic=False)
                return res.z
            key = ("optimal_u0", self.reference, self.n, self.dual)
            u0 = self._solvers.get(key)
            if u0 is None:
                res = optimal.optimal_field(self.mesh, None, n=self.n, torsion=None, on="faces", alpha=alpha,
                                            dual=self.dual, tol=1e-3, intrinsic=False)
                u0 = self._solvers[key] = res.u
            u = np.exp(1j * self.n * self.potential()) * u0
            return np.exp(1j * np.angle(u) / self.n)
        return self._lazy_get("optimal field", fn)

    def stripes(self):
        """Stripe pattern (Knöppel et al. 2015, :func:`torsion.stripes.stripe_pattern`) of the
        parallel field (``stripes_of="parallel"``) or of the optimal field (``"optimal"``):
        cos α per corner (3 nF,), row 3f + k for corner k of face f (``StripePattern.values``; the
        cosine does not see the sign flips of a line field's phase between sheets).
        Stripes need a vector (n = 1) or line field (n = 2); ``stripe_frequency`` is the number
        of stripes along the bounding-box diagonal."""
        if self.n > 2:
            self.status = f"stripes need a vector (n = 1) or line field (n = 2), not n = {self.n}"
            return None

        def fn():
            from .. import stripes
            z = self.optimal_field() if self.stripes_of == "optimal" else self.compute().get("field")
            if z is None:
                return None
            pat = stripes.stripe_pattern(self.mesh, None, field=z, frequency=self.stripe_frequency / self.diagonal,
                                         n=self.n, on="faces")
            return pat.values
        return self._lazy_get("stripes", fn)

    def log_map(self):
        """Log map from ``log_source`` with the torsion-twisted heat toolbox (Fig. 1), by
        ``log_strategy`` (:meth:`set_log_strategy`)."""
        if self.log_source is None:
            return None

        def fn():       # NaN off the source's component
            return self._heat_solver().log_map(self.log_source, strategy=self.log_strategy, unreachable="nan")
        return self._lazy_get("log map", fn)

    # ---------------------------------------------------------------- save
    def save(self, out, screenshot: bool = True) -> list:
        """Write ``viewer.npz`` (connection, torsion parts, field, potential, singularities; with
        a source also ``sources``, ``geodesic_distance``, ``transport``, ``extend_scalar``),
        ``viewer.ply`` (per-vertex curvature, singularity index and those heat queries; per-face
        field, potential, |τ|)
        and, if polyscope runs, ``viewer.png``.  Returns the files written."""
        from ..io import write_npz, write_ply

        res = self.compute()
        if not res:
            raise InputError(f"nothing to save: {self.status}")
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        m = self.mesh
        sv = np.fromiter(self.singularities, dtype=np.int64, count=len(self.singularities))
        sk = np.array([self.singularities[v] for v in sv], dtype=np.int64)
        arrays = {k: v for k, v in res.items() if isinstance(v, np.ndarray)}
        arrays.update(V=m.V, F=m.F, E=m.E, n=self.n, singular_vertices=sv, singular_k=sk,
                      reference=self.reference, dual=self.dual)
        opt = self._lazy.get("optimal field", (None, None))[1]
        if opt is not None:
            arrays["optimal_field"] = opt
        lm = self._lazy.get("log map", (None, None))[1]
        if lm is not None:
            arrays["log_map"] = lm
            arrays["log_strategy"] = self.log_strategy
        heat_parts = {}                   # with sources: what they give (cached unless edited since)
        if self.log_source is not None:
            for name, get in (("geodesic_distance", self.geodesic_distance), ("transport", self.transport),
                              ("extend_scalar", self.extend_scalar)):
                val = get()
                if val is not None:
                    heat_parts[name] = val
        if heat_parts:
            arrays.update(heat_parts, sources=np.array(self.sources(), dtype=np.int64))
        arrays["alignment"] = self.alignment
        if self.constraints:
            cf = np.fromiter(self.constraints, dtype=np.int64)
            arrays.update(constraint_faces=cf, constraint_directions=np.array([self.constraints[f] for f in cf]),
                          hard_constraints=self.hard_constraints)
        write_npz(out / "viewer.npz", **arrays)
        files = [out / "viewer.npz"]
        index = np.zeros(m.nV)
        index[sv] = sk / self.n
        vd = {"angle_defect": m.angle_defect, "curvature": np.nan_to_num(res["curvature"]),
              "singularity_index": index}
        if lm is not None:
            vd["log_map"] = lm
        vd.update(heat_parts)
        fd = {"potential": res["potential"], "tau": res["tau_vectors"],
              "tau_norm": np.linalg.norm(res["tau_vectors"], axis=1)}
        if "field_3d" in res:
            fd["field"] = res["field_3d"]
        ed = {"alpha": res["alpha"], "tau": res["tau"], "tau_exact": res["tau_exact"],
              "tau_coexact": res["tau_coexact"], "tau_harmonic": res["tau_harmonic"]}
        files.append(write_ply(out / "viewer.ply", m.V, m.F, vd, fd, edges=m.E, edge_data=ed,
                               comments=[f"torsion viewer: n={self.n} reference={self.reference} dual={self.dual}"]))
        if screenshot:
            try:
                import polyscope as ps
                if ps.is_initialized():
                    from ..io import atomic_path
                    with atomic_path(out / "viewer.png") as tmp:               # the current view
                        ps.screenshot(str(tmp.resolve()), transparent_bg=False)
                    files.append(out / "viewer.png")
            except Exception as exc:  # noqa: BLE001 — a missing picture must not lose the data
                self.status = f"saved data; no screenshot ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
        return files

