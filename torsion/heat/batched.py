"""Many queries at once on one :class:`~torsion.heat.VectorHeatSolver`: K log maps, K geodesic
distances, K transports, one per source, as multi-column solves on the factors it holds.

:class:`BatchedQueries` is a mix-in of the solver.  Each query answers K sources with the
*same* column core as its one-source query (:meth:`log_map`, :meth:`geodesic_distance`,
:meth:`transport` are the K = 1 case; :mod:`.toolbox`, :mod:`.solver`, :mod:`.affine`):

* ``log_maps(sources, strategy=None)`` → (K, nV, 2): row k is ``log_map(sources[k], strategy)``.
  Vector heat: R and H of a chunk of k sources are one 2k-column complex solve, the k distances
  one k-column Poisson solve; affine local: one k-column scalar heat solve w, one 2k-column
  complex solve for the development p and the parallel section H; hybrid: that,
  plus the heat-method gradient of the same w and one k-column Poisson solve; spread blend (the
  default): the hybrid's solves, one k-column scalar heat solve more (the second moment) and
  the upwind sweeps of each source (:mod:`.spread_blend`).  On a solver that
  iterates (``"gauge"``, ``"cg"``: meshes too large to factor) the default is the vector heat
  strategy as for one source, and its heat solves run source after source (the gauge of
  :mod:`.gauge` is built around one source), the Poisson step on all columns of the chunk.
* ``geodesic_distances(sources)`` → (K, nV): row k is the heat-method distance from
  ``sources[k]`` alone (``geodesic_distance(sources)`` stays the distance to the *nearest*).
* ``transports(sources, vectors)`` → (K, nV) complex in the vertex frames: row k is
  ``transport(sources[k], vectors[k])``, K separate fields, twisted by the solver's torsion.

Every column is solved on its own terms — its far-field lift, its residual check and
refinement (:meth:`torsion.solvers.Factorization.solve`), its checks — so a row does not depend
on the other sources of its chunk: a chunked run equals an unchunked one (tested to 1e-15; in
practice bit for bit on the CHOLMOD binding) and each row equals the one-source query to
round-off (tested to 1e-12 of the largest value; 1e-11 for ``spread_blend``, whose upwind sweeps
amplify the last bit near the cut locus: docs/batched.md).

The chunk rule (memory stays bounded)
-------------------------------------
The sources are processed in chunks of

    K_chunk = max(1, min(cap, ⌊budget / (c · 8 B · nV)⌋)),   rounded down to a multiple of the tile from the tile on,

with ``budget`` = :data:`BATCH_BYTES` (256 MiB; or ``chunk_bytes=``), c the float64 working
values per vertex and source of the query (:data:`WORK_DOUBLES`: 56 spread blend (an estimate:
the hybrid's 40 and the second moment, spread and upwind arrays), 32 vector heat, 36 affine
local, 40 hybrid, 8 distance, 16 transport — numpy's share measured with tracemalloc,
20–28, 5 for the distance (its per-face step keeps no per-face block: :mod:`.face_step`)
and 10 for the transport, plus CHOLMOD's own solution block and workspace), so the working
memory stays below ``budget`` whatever K; the result itself is K × nV × 16 B (log maps), × 8 B
(distances), × 16 B (transports).  ``cap`` (:data:`CHUNK_CAP`: 24 sources for the log maps, 64
for distances, 36 for transports) keeps the blocks where the triangular solves are fastest per
column: measured (one thread, CPU time), a complex column costs 0.31–0.33 ms in blocks of 24–48
columns at 11k faces and 0.43 ms in a block of 132, 3.5 ms in a block of 24 at 82k faces and
5.5 ms in one of 132 (the block no longer fits the caches); 64 vector heat log maps take the
least CPU time in chunks of 24–48 (1k–20k faces).  64 distances, since their per-face work is
one sparse product each way (docs/batched.md, "Our own work"), are cheapest in one chunk of 64:
2.9 / 12.1 / 29.0 / 63.7 ms against 3.6 / 13.2 / 30.2 / 68.1 ms in chunks of 36 and
4.1 / 13.6 / 30.5 / 71.7 ms in chunks of 24 on ico3 / spot / eight / ico5.  The tile
(:data:`CHUNK_TILE`) is the column tile of the factors the query solves on
(:data:`torsion.solvers.COLUMN_TILES`): 12 (complex) for the log maps and transports, 4 (real)
for the distances — no padding but in the last chunk.  With these constants a chunk holds 24
sources up to ~35k vertices (hybrid), 12 up to ~70k, then fewer, down to 1 from ~420k vertices
on; 64 distances up to ~65k vertices, 48 up to ~87k.
``chunk=`` fixes K_chunk instead.

Arguments: ``sources`` is a vertex index or a sequence of them (repeats allowed: a repeated
source gives the same row again); a bad one is refused with an
:class:`~torsion.errors.InputError` naming its position (``sources[3]``).  ``unreachable=``,
the heat-time checks and the torsion are those of the one-source queries (:mod:`.reach`).
"""

from __future__ import annotations

import numpy as np

from .._checks import as_int
from ..errors import InputError
from ..solvers import COLUMN_TILES
from .reach import reachable

__all__ = ["BatchedQueries", "BATCH_BYTES", "WORK_DOUBLES", "CHUNK_CAP", "CHUNK_TILE", "chunk_size"]

#: the default working-memory budget of one chunk of a batched query (bytes)
BATCH_BYTES = 256 * 2 ** 20
#: float64 working values per vertex and source of each batched query (module docstring)
WORK_DOUBLES = {"spread_blend": 56, "vector_heat": 32, "affine_local": 36, "hybrid": 40, "distance": 8, "transport": 16}
#: at most this many sources per chunk: the triangular solves are fastest per column in blocks
#: of 24–48 columns (module docstring), and each complex query solves two columns per source
CHUNK_CAP = {"spread_blend": 24, "vector_heat": 24, "affine_local": 24, "hybrid": 24, "distance": 64, "transport": 36}
#: chunks are a multiple of this many sources from there on (the column tile of the factors the
#: query solves on, :data:`torsion.solvers.COLUMN_TILES`: the distances use real factors only)
CHUNK_TILE = {"distance": COLUMN_TILES["real"]}


def chunk_size(n_vertices: int, doubles_per_vertex: float, budget: int | None = None, cap: int | None = None,
               tile: int | None = None) -> int:
    """K_chunk = max(1, min(cap, ⌊budget / (c · 8 · nV)⌋)): sources per chunk of a batched query
    whose working arrays take c = ``doubles_per_vertex`` float64 values per vertex and source
    (``budget``: bytes, default :data:`BATCH_BYTES`), rounded down to a multiple of ``tile``
    (default the complex column tile, 12) from ``tile`` on."""
    budget = BATCH_BYTES if budget is None else budget
    k = max(1, int(budget // (doubles_per_vertex * 8 * max(int(n_vertices), 1))))
    if cap is not None:
        k = min(k, int(cap))
    tile = COLUMN_TILES["complex"] if tile is None else int(tile)
    return k - k % tile if k >= tile else k


class BatchedQueries:
    """The batched queries of :class:`~torsion.heat.VectorHeatSolver` (module docstring)."""

    # ------------------------------------------------------------------ arguments
    def _chunks(self, k: int, work: str, chunk, chunk_bytes) -> list:
        """Slices of the k sources, ``chunk`` at a time (None: the chunk rule for ``work``)."""
        if chunk is None:
            size = chunk_size(self.mesh.nV, WORK_DOUBLES[work], chunk_bytes, CHUNK_CAP[work], CHUNK_TILE.get(work))
        else:
            size = as_int(chunk, "chunk")
            if size < 1:
                raise InputError(f"chunk must be a positive number of sources, got {size}")
        return [slice(a, min(a + size, k)) for a in range(0, k, size)]

    def _prepare(self, sources, unreachable: str, what: str) -> np.ndarray:
        """Checked sources; the ``unreachable`` policy and the heat time, before any solve."""
        src = self._source_list(sources, distinct=False)
        reachable(self.mesh, int(src[0]), unreachable, what)      # "raise": refuses any mesh with several components
        for v in np.unique(src):
            self._check_heat_time(int(v))
        return src

    def _chunk_loop(self, k: int, work: str, chunk, chunk_bytes, progress: bool, what: str):
        """Yield the slices of :meth:`_chunks` with every factor solve in column tiles
        (:data:`torsion.solvers.COLUMN_TILES`: a column's bits do not depend on the other columns
        of its chunk), under a progress bar over the chunks with ``progress``."""
        chunks = self._chunks(k, work, chunk, chunk_bytes)
        if progress and len(chunks) > 1:
            from tqdm.auto import tqdm
            chunks = tqdm(chunks, desc=what, unit="chunk")
        old, self._tile = self._tile, True
        try:
            yield from chunks
        finally:
            self._tile = old

    # ------------------------------------------------------------------ queries
    def log_maps(self, sources, strategy: str | None = None, unreachable: str = "raise", chunk=None,
                 chunk_bytes: int | None = None, progress: bool = False) -> np.ndarray:
        """(K, nV, 2): the log map from each of the K ``sources`` (row k = :meth:`log_map`
        (sources[k], strategy)), in chunks of multi-column solves (module docstring).

        ``strategy``: as :meth:`log_map` (default ``"spread_blend"``, ``"vector_heat"`` on a solver that
        iterates); ``unreachable``: ``"raise"`` or ``"nan"`` (NaN rows off each source's
        component); ``chunk``: sources per chunk (default: the chunk rule with ``chunk_bytes``);
        ``progress``: a progress bar over the chunks."""
        strategy = self._log_map_strategy(strategy)
        src = self._prepare(sources, unreachable, "log maps")
        out = np.empty((len(src), self.mesh.nV, 2))
        for sl in self._chunk_loop(len(src), strategy, chunk, chunk_bytes, progress, "log maps"):
            s = src[sl]
            z = self._log_map_columns(s, strategy, self._column_reach(s))["z"]
            out[sl].view(np.complex128)[..., 0] = z.T            # (x, y) = (Re, Im): one transposed copy
        return out

    def geodesic_distances(self, sources, unreachable: str = "raise", chunk=None, chunk_bytes: int | None = None,
                           progress: bool = False) -> np.ndarray:
        """(K, nV): the heat-method geodesic distance from each of the K ``sources`` alone (row k
        = :meth:`geodesic_distance` (sources[k])), in chunks of a k-column scalar heat solve and
        a k-column Poisson solve; torsion-free by definition.  Arguments as :meth:`log_maps`."""
        src = self._prepare(sources, unreachable, "geodesic distances")
        out = np.empty((len(src), self.mesh.nV))
        for sl in self._chunk_loop(len(src), "distance", chunk, chunk_bytes, progress, "distances"):
            s = src[sl]
            reach = self._column_reach(s)
            if reach is None:
                self._distance_columns(s, None, out=out[sl])          # written in place, row per source
            else:
                out[sl] = self._distance_columns(s, reach).T
        return out

    def transports(self, sources, vectors=1.0 + 0j, twisted: bool = True, unreachable: str = "raise", chunk=None,
                   chunk_bytes: int | None = None, progress: bool = False) -> np.ndarray:
        """(K, nV) complex in the vertex frames: row k is the tangent vector ``vectors[k]``
        transported from ``sources[k]`` alone (:meth:`transport` (sources[k], vectors[k])), with
        the solver's torsion if ``twisted``; K separate fields (:meth:`transport` of a list
        blends the sources into one field).  ``vectors``: one tangent vector for every source
        (complex, default 1 = the source's X axis) or (K,) complex, (K, 2) in each source's
        frame, (K, 3) in space (projected).  Other arguments as :meth:`log_maps`."""
        src = self._prepare(sources, unreachable, "transport")
        if np.ndim(vectors) == 0:
            Z = self._source_vectors(src, np.full(len(src), vectors))
        else:
            Z = self._source_vectors(src, vectors)
        out = np.empty((len(src), self.mesh.nV), complex)
        for sl in self._chunk_loop(len(src), "transport", chunk, chunk_bytes, progress, "transports"):
            s = src[sl]
            out[sl] = self._transport_chunk(s, Z[sl], twisted, self._column_reach(s)).T
        return out
