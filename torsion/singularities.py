"""Singularities of n-direction fields: reading them, and placing them by Poincaré–Hopf.

A singularity is a vertex with an integer index k in units of 1/n turns (k = 1 for a +1/4
singularity of a cross field, n = 4).  On a closed component of Euler characteristic χ the
indices of a trivial connection sum to n·χ (Poincaré–Hopf; :mod:`torsion.trivial` refuses
anything else, naming both numbers); boundary vertices are free and carry none — a boundary
loop's index is prescribed per loop instead (``boundary_holonomy`` of
:func:`torsion.trivial_connection`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import dec
from ._checks import as_int, check_index, check_n
from .errors import InputError
from .mesh import Mesh, as_mesh

__all__ = ["singularity_pairs", "parse_singularities", "parse_boundary_indices",
           "boundary_loop_of_vertex", "poincare_hopf_singularities"]


def singularity_pairs(mapping, what: str):
    if mapping is None:
        return []
    if isinstance(mapping, Mapping):
        return list(mapping.items())
    try:
        items = list(mapping)
    except TypeError:
        raise InputError(f"{what} must be a mapping {{vertex: index}} or a list of (vertex, index) pairs") from None
    out = []
    for it in items:
        try:
            a, b = it
        except (TypeError, ValueError):
            raise InputError(f"{what} must be a mapping {{vertex: index}} or a list of (vertex, index) "
                             f"pairs, got the item {it!r}") from None
        out.append((a, b))
    return out


def parse_singularities(mesh: Mesh, singularities, n: int) -> np.ndarray:
    """Per-vertex integer k (units of 1/n turns) from a mapping vertex → k or (vertex, k) pairs;
    :class:`InputError` for a vertex out of range or given twice, a non-integer k (with a hint at
    the n that would make it one), or a non-zero k on a boundary vertex (boundaries are free)."""
    k = np.zeros(mesh.nV, np.int64)
    seen = set()
    for v, kv in singularity_pairs(singularities, "singularities"):
        vi = check_index(v, mesh.nV, "singularity vertex")
        if vi in seen:
            raise InputError(f"singularity vertex {vi} is given twice")
        seen.add(vi)
        try:
            kf = as_int(kv, f"index of singularity vertex {vi}")
        except InputError:
            hint = ""
            kf = float(kv) if isinstance(kv, (float, np.floating)) else float("nan")
            if np.isfinite(kf) and kf == round(kf):
                hint = f" (pass the integer {int(kf)}, not a float)"
            elif np.isfinite(kf):
                for m in (2, 3, 4, 6, 8):
                    if abs(kf * m - round(kf * m)) < 1e-9:
                        hint = (f" (an index of {kf:g} turns is k = {round(kf * m * n)} for n = {m * n}, "
                                f"i.e. pass n={m * n}, k={round(kf * m * n)})" if n == 1 else
                                f" (indices are k/n turns with integer k: {kf:g}/{n} turns needs a finer n)")
                        break
            raise InputError(f"index of singularity vertex {vi} must be an integer k (in units of 1/n turns, "
                             f"n = {n}), got {kv!r}{hint}") from None
        if kf != 0 and mesh.is_boundary_vertex[vi]:
            loop = boundary_loop_of_vertex(mesh)[vi]
            raise InputError(f"singularity at vertex {vi} lies on boundary loop {loop}: boundary vertices are "
                             "free (no holonomy constraint); prescribe the loop with boundary_holonomy instead")
        k[vi] = kf
    return k


def boundary_loop_of_vertex(mesh: Mesh) -> np.ndarray:
    """(nV,) index of the boundary loop (order of ``mesh.boundary_loops``) through each vertex, −1
    for interior vertices (cached on the mesh)."""
    c = dec.mesh_cache(mesh)
    if "boundary_loop_of_vertex" not in c:
        lab = np.full(mesh.nV, -1, np.int64)
        for i, loop in enumerate(mesh.boundary_loops):
            lab[loop] = i
        c["boundary_loop_of_vertex"] = lab
    return c["boundary_loop_of_vertex"]


def parse_boundary_indices(mesh: Mesh, boundary_holonomy, n: int) -> dict:
    """{loop: k} from a mapping boundary loop → k (units of 1/n turns) or (loop, k) pairs, checked."""
    out = {}
    nb = len(mesh.boundary_loops)
    for l, kv in singularity_pairs(boundary_holonomy, "boundary_holonomy"):
        li = as_int(l, "boundary loop index")
        if nb == 0:
            raise InputError("boundary_holonomy given, but the mesh has no boundary")
        if li < 0 or li >= nb:
            raise InputError(f"boundary loop {li} is out of range: the mesh has {nb} boundary loops (0..{nb - 1})")
        if li in out:
            raise InputError(f"boundary loop {li} is given twice")
        kk = as_int(kv, f"index of boundary loop {li} (k, in units of 1/n turns, n = {n})")
        out[li] = kk
    return out


def poincare_hopf_singularities(V, F=None, n: int = 1, boundary: bool = False, seed_vertex: int | None = None) -> dict:
    """Singularities that satisfy Poincaré–Hopf: on each closed component of Euler
    characteristic χ, |n χ| vertices of index k = sign(χ) (units of 1/n), placed far apart by
    farthest-point sampling (Euclidean; on a mesh given by its edge lengths, shortest edge
    paths) among interior vertices.  Components with boundary get
    none (their boundary is free) unless ``boundary=True``, which places |n χ| there as well.
    A component with fewer interior vertices than |n χ| (a cross field, n = 4, on a tetrahedron:
    8 quarter-turns, 4 vertices) gets every interior vertex, in farthest-point order, with the
    |n χ| units dealt out in turn (k = ±2 at each of the tetrahedron's vertices).
    """
    mesh = as_mesh(V, F)
    n = check_n(n)
    seed_vertex = None if seed_vertex is None else check_index(seed_vertex, mesh.nV, "seed_vertex")
    out = {}
    P = mesh.V if mesh.has_positions else None
    for c in range(mesh.n_components):
        if mesh.component_boundary_loops[c] and not boundary:
            continue
        chi = int(mesh.component_euler[c])
        cnt = abs(n * chi)
        if cnt == 0:
            continue
        cand = np.flatnonzero((mesh.vertex_components == c) & ~mesh.is_boundary_vertex)
        if len(cand) == 0:
            raise InputError(f"component {c} has no interior vertex for its {cnt} singularities")
        if P is not None:
            Q = P[cand]
            dist = lambda i: np.linalg.norm(Q - Q[i], axis=1)
        else:                                   # a metric mesh: shortest edge paths (Dijkstra)
            dist = lambda i: mesh.edge_path_distances(cand[i])[0][cand]
        if seed_vertex is not None and seed_vertex in set(cand.tolist()):
            first = int(np.flatnonzero(cand == seed_vertex)[0])
        elif P is not None:                     # start at the vertex farthest from the centroid
            first = int(np.argmax(np.linalg.norm(Q - Q.mean(0), axis=1)))
        else:                                   # ... or from the component's first interior vertex
            first = int(np.argmax(dist(0)))
        chosen = [first]
        d = dist(first)
        for _ in range(min(cnt, len(cand)) - 1):
            nxt = int(np.argmax(d))
            chosen.append(nxt)
            d = np.minimum(d, dist(nxt))
        sgn = 1 if chi > 0 else -1
        for r, i in enumerate(chosen):          # cnt units dealt out in turn over the chosen vertices
            out[int(cand[i])] = sgn * (cnt // len(chosen) + (r < cnt % len(chosen)))
    return out
