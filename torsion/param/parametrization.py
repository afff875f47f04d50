"""``torsion.parametrize``: a cross field, its log-scale from torsion, a cut, the seamless map and
the integer-grid map (PARAM.md; issue 19) — and the :class:`Parametrization` result.

Pipeline
--------
1. Cross field (:mod:`torsion.param.crossfield`): the trivial connection of the singularities
   (given, or Poincaré–Hopf) with the torsion potential and harmonic edits, or any face cross
   field made integrable by removing the exact part d1ᵀf of its torsion.
2. Log-scale s (:mod:`torsion.param.scale`) from the co-exact part of the torsion (one Poisson
   solve), or s = 0 (``scale="zero"``, the MIQ choice).
3. Cut graph through the singularities (:mod:`torsion.param.cut`).
4. Seamless least-squares map (:mod:`torsion.param.seamless`) with target Jacobian
   (e^{s}/h) R(θ)ᵀ: the u-isolines are normal to the field, one unit of (u, v) is the length h on
   the surface.
5. Integer-grid map (:mod:`torsion.param.integer`): greedy rounding of the singular positions and
   seam translations, re-solved on the Schur complement (no refactorisation).

Conventions of the result
-------------------------
``uv`` (nF, 3, 2): the (u, v) of corner c of face f (vertex F[f, c]).  ``transitions``: for every
edge e = (i, j) of ``mesh.E``, uv_L = R^k uv_R + t with L the face containing i → j, R the one
containing j → i, R = [[0, −1], [1, 0]] a quarter turn counter-clockwise in the (u, v) plane, k in
0..3; k = 0 and t = 0 off the seam and on boundary edges.  ``log_scale`` s (nV,): the map
stretches lengths by e^{s}/h (area-preserving normalisation before 1/h).

Boundaries
----------
``boundary="aligned"`` (the default on a mesh with boundary, unless a trivial connection's
singularities, torsion potential or harmonic edits are given): the cross field is the smoothest
field tangent to the boundary (:func:`torsion.aligned_field` with ``align="boundary"`` imposed
exactly; its curl removed as for any field, :func:`~torsion.param.crossfield.integrable_cross_field`
— which keeps it on the boundary faces), every boundary edge lies on an isoline of the seamless
map and on an *integer* isoline of the integer-grid map (:mod:`torsion.param.boundary`: one
integer candidate per boundary segment), and the boundary vertices where the boundary turns by
a quarter turn relative to the field are boundary cones (``boundary_cones``, index k/4: valence
3 − k in the quad mesh).  Poincaré–Hopf with boundary: Σ k/4 over both kinds of cones = χ.
``boundary="free"`` (natural boundary, the only choice with a trivial connection): boundary
vertices are not forced onto isolines; the quad mesh is then *cut* by the boundary (partial
cells are dropped and the quad mesh is open there: ``stats["usable"]`` is False).

Bad input
---------
Non-manifold and non-orientable meshes are refused by :class:`torsion.Mesh`.  An edge length for
which the surface holds less than one grid cell is refused (:class:`~torsion.InputError`: nothing
usable).  A map that exists but is not a valid integer-grid map at that edge length (flipped
triangles — cones closer than the grid spacing, a grid too coarse for the geometry — or residuals
above 1e-9) is returned with ``stats["valid"] = False``, the reasons in ``stats["problems"]``, and
one :class:`~torsion.TorsionWarning` line.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from dataclasses import field as _dc_field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import dec
from ..errors import InputError
from ..mesh import Mesh, TorsionWarning, as_mesh
from .cones import cone_spacing, smoothest_field_cones, spaced_cones
from .crossfield import CrossField, boundary_trivial_cross_field, integrable_cross_field, trivial_cross_field
from .boundary import MODES, boundary_indices, boundary_isolines, boundary_residual
from .cut import build_cut
from .integer import integer_grid_map
from .scale import face_log_scale, log_scale
from .seamless import SeamlessSystem, target_gradients
from .stats import distortion, integer_residual, ls_energy, seam_residual, transitions

__all__ = ["Parametrization", "Transitions", "parametrize", "TOL", "SCALES"]

#: seam and integer residual a valid integer-grid map meets
TOL = 1e-9
SCALES = ("torsion", "zero")
#: default target edge length, in mean edge lengths of the input
DEFAULT_EDGE_FACTOR = 2.0


class Transitions(NamedTuple):
    """Per edge of ``mesh.E``: uv_L = R^k uv_R + t (module docstring)."""
    k: np.ndarray           #: (nE,) int, quarter turns 0..3
    t: np.ndarray           #: (nE, 2)


@dataclass
class Parametrization:
    """Result of :func:`parametrize` (module docstring for the conventions).

    ``uv`` the map (integer-grid map when ``integer``, else the seamless map), ``seamless_uv`` the
    seamless map, ``cut`` (nE,) bool the seam, ``singularities`` {vertex: k} (index k/4),
    ``log_scale`` s (nV,), ``transitions``, ``edge_length`` h, ``field`` the
    :class:`~torsion.param.crossfield.CrossField` (``field.angles()``; ``theta`` its combed
    representative per face), ``stats`` (:mod:`torsion.param.stats` and the least-squares split)."""

    mesh: Mesh
    uv: np.ndarray
    seamless_uv: np.ndarray
    cut: np.ndarray
    singularities: dict
    log_scale: np.ndarray
    transitions: Transitions
    edge_length: float
    integer: bool
    stats: dict
    theta: np.ndarray = field(repr=False)
    field: CrossField = field(repr=False)
    boundary: str = "free"
    boundary_cones: dict = _dc_field(default_factory=dict)

    def quad_mesh(self):
        """The quad mesh of the integer isolines (``torsion.param.quads.extract_quads``), its
        irregular vertices checked against the cones (valence 4 − k for index k/4; on an aligned
        boundary 3 − k at the boundary cones)."""
        from .quads import extract_quads

        bc = self.boundary_cones if self.boundary == "aligned" else None
        return extract_quads(self.mesh, self.uv, cones=self.singularities, boundary_cones=bc)


# --------------------------------------------------------------------------------------------
# arguments
# --------------------------------------------------------------------------------------------

def _field_angles(mesh: Mesh, field, rawfield) -> np.ndarray:
    from ..fields import face_angles

    if rawfield is not None:
        if field is not None:
            raise InputError("give either field or rawfield, not both")
        from ..io.fields import RawField, read_raw_field

        raw = rawfield if isinstance(rawfield, RawField) else read_raw_field(rawfield, mesh)
        if raw.N != 4:
            raise InputError(f"a parametrization needs a cross field (N = 4); the raw field has N = {raw.N}")
        if raw.vectors.shape[0] != mesh.nF:
            raise InputError(f"the raw field has {raw.vectors.shape[0]} faces but the mesh has {mesh.nF}")
        return face_angles(mesh, None, raw.vectors[:, 0])
    if isinstance(field, str):
        if field == "optimal":
            from ..optimal import optimal_field

            u = optimal_field(mesh, n=4).u
        elif field == "aligned" and not mesh.is_closed:
            return _boundary_aligned_angles(mesh)
        elif field == "aligned":
            from ..aligned import aligned_field

            u = aligned_field(mesh, n=4, align="curvature").u
        else:
            raise InputError(f"unknown field {field!r}: choose 'optimal', 'aligned', an (nF, 3) or (nF, 4, 3) "
                             "array, or None (a trivial connection)")
        return np.angle(u) / 4.0
    a = np.asarray(field, dtype=float)
    if a.shape == (mesh.nF, 4, 3):
        a = a[:, 0]
    if a.shape != (mesh.nF, 3):
        raise InputError(f"field must be (nF, 3) or (nF, 4, 3) face vectors with nF = {mesh.nF}, got shape {a.shape}")
    return face_angles(mesh, None, a)


def _boundary_mode(mesh: Mesh, boundary, trivial_options: bool) -> str:
    if boundary is not None and (not isinstance(boundary, str) or boundary not in MODES):
        raise InputError(f"unknown boundary {boundary!r}: choose 'aligned' (boundary edges on integer isolines) "
                         "or 'free'")
    if mesh.is_closed:
        return "free"
    closed = [c for c in range(mesh.n_components) if not mesh.component_boundary_loops[c]]
    if boundary is None:                 # aligned where every component has a boundary to align to
        return "free" if trivial_options or closed else "aligned"
    if boundary == "aligned" and closed:
        raise InputError(f"boundary='aligned' needs a boundary on every connected component; component {closed[0]} "
                         f"is closed ({len(closed)} such components): use boundary='free', or parametrize each "
                         "component (mesh.component(c))")
    if boundary == "aligned" and trivial_options:
        raise InputError("boundary='aligned' needs a boundary-aligned cross field: singularities, torsion_potential "
                         "and harmonic set a trivial connection, whose boundary is free (use boundary='free')")
    return boundary


def _boundary_aligned_angles(mesh: Mesh) -> np.ndarray:
    """The smoothest cross field tangent to the boundary (imposed exactly on the boundary faces)."""
    from ..aligned import aligned_field

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorsionWarning)           # its Hodge-star choice: not ours to report
        u = aligned_field(mesh, n=4, align="boundary", alignment_weight=np.inf).u
    return np.angle(u) / 4.0


def _boundary_aligned_field(mesh: Mesh, h: float, scale: str, reference: str):
    """The default cross field of ``boundary="aligned"``: the smoothest boundary-aligned field
    gives the cones (interior: its singularities; boundary: its turning against the boundary,
    :func:`~torsion.param.boundary.boundary_indices`); where every component has genus 0 the interior cones are spaced for the grid (:func:`~torsion.param.cones.spaced_cones`)
    and the field is the boundary-aligned trivial connection of those cones
    (:func:`~torsion.param.crossfield.boundary_trivial_cross_field`); elsewhere the smoothest
    field itself, made integrable.  Returns (field, boundary indices, pairs removed, cones moved)."""
    cf0 = integrable_cross_field(mesh, _boundary_aligned_angles(mesh), reference)
    kb = boundary_indices(mesh, cf0.alpha, cf0.angles())
    if (mesh.component_genus > 0).any():
        return cf0, kb, 0, 0

    def scale_of(cones):
        c = boundary_trivial_cross_field(mesh, cones, kb, reference)
        return log_scale(mesh, c.torsion, c.star)

    sing, removed, moved = spaced_cones(mesh, cf0.singularities, h, scale_of if scale == "torsion" else None)
    return boundary_trivial_cross_field(mesh, sing, kb, reference), kb, removed, moved


def _edge_length(mesh: Mesh, edge_length) -> float:
    if edge_length is None:        # at least 4 grid cells on the smallest component
        small = np.bincount(mesh.face_components, weights=mesh.face_areas).min()
        return float(min(DEFAULT_EDGE_FACTOR * mesh.mean_edge_length, 0.5 * np.sqrt(small)))
    try:
        h = float(edge_length)
    except (TypeError, ValueError):
        raise InputError(f"edge_length must be a positive number, got {edge_length!r}") from None
    if isinstance(edge_length, (bool, np.bool_)) or not (np.isfinite(h) and h > 0):
        raise InputError(f"edge_length must be a positive number, got {edge_length!r}")
    return h


# --------------------------------------------------------------------------------------------
# the pipeline
# --------------------------------------------------------------------------------------------

def parametrize(V, F=None, *, singularities=None, field=None, rawfield=None, torsion_potential=None,
                harmonic=None, edge_length=None, scale: str = "torsion", integer: bool = True,
                reference: str = "levi_civita", boundary=None, progress: bool = False) -> Parametrization:
    """Seamless and integer-grid parametrization aligned with a cross field (module docstring).

    Parameters
    ----------
    V, F : arrays, or a :class:`~torsion.Mesh` as ``V``.
    singularities : None (those of the smoothest cross field, Knöppel et al. 2013: where the
        geometry puts them), ``"poincare_hopf"`` (|4χ| cones of index ±1/4 placed far apart on every
        closed component, none on components with boundary: a crude placement, see
        docs/parametrize.md), or {vertex: k} with k in quarter turns (Σ k/4 = χ on closed
        components).  Only for the trivial-connection field.
    field : None (the trivial connection's parallel field, rotated to follow the principal
        curvature directions), ``"optimal"`` (Knöppel et al. 2013), ``"aligned"`` (curvature-
        aligned; on a mesh with boundary the smoothest field tangent to it, imposed exactly),
        or a face cross field (nF, 3) / (nF, 4, 3);
        a field is made integrable by removing the exact part of its torsion.
    rawfield : a Directional raw field (path or :class:`torsion.io.fields.RawField`, N = 4).
    torsion_potential : face potential f of the trivial connection (adds d1ᵀf: the field rotates
        by f — not integrable, kept: it steers the layout).
    harmonic : harmonic coefficients of the trivial connection (radians per generator of
        :func:`torsion.hodge.harmonic_basis`): multiples of 2π/4 change the seam rotations across
        the handles.
    edge_length : the target quad edge length h on the surface (default: twice the mean edge
        length, at most half the square root of the smallest component's area).
    scale : ``"torsion"`` (the log-scale of the torsion) or ``"zero"``.
    integer : round to an integer-grid map (else the seamless map is returned as ``uv``).
    reference : ``"levi_civita"`` (α^LC, Eq. 10) or ``"hinge"`` (η): the reference of the torsion.
    boundary : ``"aligned"`` (default on a mesh with boundary on every component and without trivial-connection options:
        boundary-aligned field, boundary edges on integer isolines, boundary cones) or ``"free"``
        (module docstring).  With ``"aligned"`` and no ``field``, the field is the smoothest
        boundary-aligned one; a given field is taken as it is (its direction on each boundary
        edge, rounded to a quarter turn, says which coordinate is constant there).
    progress : show a tqdm progress bar on stderr.
    """
    if isinstance(V, Mesh) and F is not None:
        raise InputError("parametrize(mesh, ...) takes the options as keywords; F must not be given with a Mesh")
    mesh = as_mesh(V, F)
    if scale not in SCALES:
        raise InputError(f"unknown scale {scale!r}: choose 'torsion' (log-scale from the torsion) or 'zero'")
    if not isinstance(integer, (bool, np.bool_)):
        raise InputError(f"integer must be True or False, got {integer!r}")
    h = _edge_length(mesh, edge_length)
    trivial_options = any(x is not None for x in (singularities, torsion_potential, harmonic))
    bmode = _boundary_mode(mesh, boundary, trivial_options)
    default_aligned = bmode == "aligned" and field is None and rawfield is None
    total = float(mesh.face_areas.sum())
    if total / (h * h) < 1.0:
        raise InputError(f"edge_length {h:.6g} is too large: the surface (area {total:.6g}) holds less than one "
                         f"grid cell of side h; choose h below {np.sqrt(total):.6g}")
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=6 if integer else 5, desc="parametrize", leave=False)
    times = {}
    t0 = time.perf_counter()

    def step(name):
        nonlocal t0
        t1 = time.perf_counter()
        times[name] = t1 - t0
        t0 = t1
        if bar is not None:
            bar.set_postfix_str(name)
            bar.update(1)

    try:
        # 1. the cross field
        n_removed = n_moved = 0
        kb = None
        if default_aligned:
            cf, kb, n_removed, n_moved = _boundary_aligned_field(mesh, h, scale, reference)
        elif field is None and rawfield is None:
            sing = singularities
            if sing is None:
                def scale_of(cones):
                    c = trivial_cross_field(mesh, cones, None, None, reference, align=False)
                    return log_scale(mesh, c.torsion, c.star)

                sing, n_removed, n_moved = smoothest_field_cones(mesh, h, scale_of if scale == "torsion" else None)
            elif isinstance(sing, str) and sing == "poincare_hopf":
                from ..singularities import poincare_hopf_singularities

                sing = poincare_hopf_singularities(mesh, n=4)
            elif isinstance(sing, str):
                raise InputError(f"unknown singularities {sing!r}: None, 'poincare_hopf' or a {{vertex: k}} mapping")
            cf = trivial_cross_field(mesh, sing, torsion_potential, harmonic, reference)
        else:
            for name, val in (("singularities", singularities), ("torsion_potential", torsion_potential),
                              ("harmonic", harmonic)):
                if val is not None:
                    raise InputError(f"{name} applies to the trivial-connection field; a given field has its own "
                                     "singularities and torsion")
            cf = integrable_cross_field(mesh, _field_angles(mesh, field, rawfield), reference)
        step("cross field")
        # 2. log-scale
        s = log_scale(mesh, cf.torsion, cf.star) if scale == "torsion" else np.zeros(mesh.nV)
        s_torsion = s if scale == "torsion" else log_scale(mesh, cf.torsion, cf.star)
        step("log-scale")
        # 3. cut
        cut = build_cut(mesh, cf.alpha, cf.root_angle, cf.k)
        iso = None
        if bmode == "aligned":
            iso = boundary_isolines(mesh, cut.theta, cut.wedge)
            if kb is None:
                kb = boundary_indices(mesh, cf.alpha, cut.theta)
        else:
            kb = np.zeros(mesh.nV, np.int64)
        step("cut graph")
        # 4. seamless map (both targets: the log-scale of the torsion, and s = 0)
        sysm = SeamlessSystem(cut, iso)
        step("seamless system")
        lam = np.exp(face_log_scale(mesh, s_torsion)) / h
        g = np.stack([target_gradients(cut.theta, lam).ravel(),
                      target_gradients(cut.theta, np.full(mesh.nF, 1.0 / h)).ravel()], axis=1)
        use = 0 if scale == "torsion" else 1
        y, zr = sysm.relaxed(g)
        E = [sysm.energy(y[:, c], zr[:, c], g[:, c]) for c in range(2)]           # the minima (unstiffened)
        norm = [float(np.dot(sysm.w0, g[:, c] ** 2)) for c in range(2)]
        seamless_uv = sysm.corner_uv(y[:, use], zr[:, use])
        seamless_uv, n_stiff = sysm.stiffen(g[:, use], seamless_uv, zr[:, use])
        step("seamless map")
        # 5. integer-grid map
        uv = seamless_uv
        E_int = None
        igm = {}
        if integer:
            uv, igm = integer_grid_map(sysm, g[:, use])
            E_int = ls_energy(mesh, uv, g[:, use])
            step("integer-grid map")
    finally:
        if bar is not None:                 # also when a step fails: no half-drawn bar behind the error
            bar.close()
    k_e, t_e = transitions(mesh, uv, cut.k)
    sing_d = cf.singularities
    stats = _stats(mesh, cf, cut, sysm, uv, seamless_uv, E, norm, E_int, use, h, integer, s_torsion, iso, kb)
    stats["timings"] = times
    stats["cone_pairs_removed"] = n_removed
    stats["cones_moved"] = n_moved
    stats["cone_spacing"] = cone_spacing(mesh, cf.singularities, 4.0 * h, s) / h
    stats["stiffening_iterations"] = {"seamless": n_stiff, "integer": igm.get("stiffening", 0)}
    stats["rounding_passes"] = igm.get("passes", 0)
    stats["unknowns"] = {"y": int(sysm.ny), "z": int(sysm.nz), "integer": int(sysm.nw)}
    par = Parametrization(mesh, uv, seamless_uv, cut.seam.copy(), sing_d, s, Transitions(k_e, t_e), h,
                          bool(integer), stats, cut.theta, cf, bmode,
                          {int(v): int(kb[v]) for v in np.flatnonzero(kb)})
    if not stats["valid"]:
        warnings.warn(f"parametrize: not a valid {'integer-grid' if integer else 'seamless'} map at edge length "
                      f"{h:.4g}: " + "; ".join(stats["problems"]), TorsionWarning, stacklevel=2)
    return par


def _stats(mesh, cf, cut, sysm, uv, seamless_uv, E, norm, E_int, use, h, integer, s_torsion, iso, kb) -> dict:

    out = {"faces": int(mesh.nF), "edge_length": float(h), "singularities": len(cf.singularities),
           "seam_edges": int(cut.seam.sum()), "arcs": int(cut.n_arcs), "field": cf.source,
           "reference": cf.reference}
    d = distortion(mesh, uv)
    out.update(d)
    ds = distortion(mesh, seamless_uv)
    out["flipped_seamless"] = ds["flipped"]
    for key in ("angle_distortion_mean", "angle_distortion_max", "area_distortion_mean", "area_distortion_max"):
        out[key + "_seamless"] = ds[key]
    out["seam_residual"] = seam_residual(mesh, uv, cut.k)
    out["integer_residual"] = integer_residual(mesh, uv, cut.k, cut.seam, cut.singular) if integer else None
    out["boundary"] = "free" if iso is None else "aligned"
    if iso is not None:
        out["boundary_residual"] = boundary_residual(mesh, uv, iso, integer)
        out["boundary_segments"] = int(iso.n_segments)
        out["boundary_cones"] = int(np.count_nonzero(kb))
        out["boundary_cone_indices"] = {f"{int(k)}/4": int(c) for k, c in zip(*np.unique(kb[kb != 0], return_counts=True))}
        out["poincare_hopf"] = float((cf.k.sum() + kb.sum()) / 4.0 - mesh.euler_characteristic)
    # least-squares residual (relative to the target's norm) and its split
    r_s, r_0 = E[0] / norm[0], E[1] / norm[1]
    out["ls_residual"] = r_s if use == 0 else r_0
    out["ls_residual_torsion_scale"] = r_s
    out["ls_residual_zero_scale"] = r_0
    out["ls_explained_by_scale"] = r_0 - r_s
    out["ls_residual_integer"] = None if E_int is None else E_int / norm[use]
    # the torsion's parts (norms ⟨x, x⟩^½ with the ⋆1 of the log-scale, |⋆1| where cotan weights are
    # negative): the co-exact part −⋆1 d0 s the log-scale integrates, the rest (harmonic: not
    # integrable), and the exact part (a torsion-potential edit kept, or the part removed from a field)
    st = np.abs(dec.star1_diagonal(mesh, cf.star))
    inner = ~mesh.is_boundary_edge & (st > 0)
    i, j = mesh.E.T
    coex = -st * (s_torsion[j] - s_torsion[i])
    n2 = lambda x: float(np.sqrt(np.sum(x[inner] ** 2 / st[inner])))
    out["torsion_coexact_norm"] = n2(coex)
    out["torsion_rest_norm"] = n2(cf.torsion - coex)
    out["torsion_exact_norm"] = n2(cf.exact)
    problems = []
    if d["flipped"]:
        if ds["flipped"]:
            why = (f"the seamless map itself folds {ds['flipped']} triangles: the field is not integrable there "
                   "(degenerate triangles, cones too close, a large harmonic part)")
        else:
            why = "cones closer than the grid spacing, or a grid too coarse: try a smaller edge_length"
        problems.append(f"{d['flipped']} flipped triangles ({why})")
    if not out["seam_residual"] <= TOL:
        problems.append(f"seam residual {out['seam_residual']:.2g} > {TOL:g}")
    if integer and not out["integer_residual"] <= TOL:
        problems.append(f"integer residual {out['integer_residual']:.2g} > {TOL:g}")
    if iso is not None and not out["boundary_residual"] <= TOL:
        problems.append(f"boundary residual {out['boundary_residual']:.2g} > {TOL:g} (a boundary edge off its "
                        "integer isoline)")
    out["valid"] = not problems
    out["problems"] = problems
    return out
