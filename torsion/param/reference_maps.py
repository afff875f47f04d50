"""Analytic integer-grid maps with known quad meshes: references for tests, benchmarks and pictures.

Each function returns ``(V, F, uv)``: a triangle mesh and the per-corner coordinates (nF, 3, 2)
of an integer-grid map on it whose quad mesh is known in closed form.

* :func:`plane_grid_map` — a jittered triangulated square ``[0, n]²`` with ``uv = xy / h``:
  the quads are the lattice ``h ℤ²`` (a disk whose boundary lies on isolines when ``h | n``);
* :func:`cube_grid_map` — the surface of the unit cube, ``m × m`` squares per side, each side's
  chart its own coordinates times ``n``: ``6 n²`` quads, the 8 corners cones of index +1/4
  (uv angle 3π/2), transitions quarter turns plus integer translations;
* :func:`torus_grid_map` — :func:`torsion.meshgen.torus` with ``uv = (a θ, b φ) / 2π`` from its
  two angles: ``a · b`` quads, transitions pure integer translations, no cone;
* :func:`square_fan_map` — ``k`` unit squares glued around one vertex (a disk), each its own
  chart times ``n``: a cone of index ``(4 − k)/4`` at the centre (valence ``k``), ``k n²`` quads.
"""

from __future__ import annotations

import numpy as np

from .. import meshgen

__all__ = ["plane_grid_map", "cube_grid_map", "torus_grid_map", "square_fan_map"]


def _square_grid(m: int):
    """Vertices (i, j) of an (m+1)² grid and its 2 m² counter-clockwise triangles."""
    i, j = np.meshgrid(np.arange(m + 1), np.arange(m + 1), indexing="ij")
    st = np.stack([i.ravel(), j.ravel()], axis=1).astype(float)
    a = (i[:-1, :-1] * (m + 1) + j[:-1, :-1]).ravel()
    b, c, d = a + (m + 1), a + (m + 2), a + 1
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return st, F


def _jitter_inside(st, m, jitter, rng):
    inner = ((st > 0) & (st < m)).all(1)
    st = st.copy()
    st[inner] += jitter * rng.uniform(-0.5, 0.5, size=(int(inner.sum()), 2))
    return st


def plane_grid_map(n: int = 12, h: float = 3.0, jitter: float = 0.3, seed: int = 0):
    """``[0, n]²`` in ``n × n`` squares (two triangles each), interior vertices jittered by up
    to ``jitter / 2`` per coordinate; ``uv = (x, y) / h`` (z = 0)."""
    st, F = _square_grid(int(n))
    st = _jitter_inside(st, n, jitter, np.random.default_rng(seed))
    V = np.column_stack([st, np.zeros(len(st))])
    return V, F, st[F] / h


#: the cube's sides: origin and the two in-plane axes (e1 × e2 = outward normal)
_SIDES = [((0, 0, 0), (0, 1, 0), (1, 0, 0)), ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
          ((0, 0, 0), (1, 0, 0), (0, 0, 1)), ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
          ((0, 0, 0), (0, 0, 1), (0, 1, 0)), ((1, 0, 0), (0, 1, 0), (0, 0, 1))]


def cube_grid_map(m: int = 8, n: int = 4, jitter: float = 0.3, seed: int = 0):
    """Unit cube, ``m × m`` squares per side (interior vertices jittered in the side's plane),
    ``uv`` = the side's coordinates ``(s, t) ∈ [0, 1]²`` times ``n``: ``6 n²`` quads."""
    m, n = int(m), int(n)
    st0, F0 = _square_grid(m)
    rng = np.random.default_rng(seed)
    Vs, Fs, STs = [], [], []
    for k, (o, e1, e2) in enumerate(_SIDES):
        st = _jitter_inside(st0, m, jitter, rng) / m
        P = np.asarray(o, float) + st[:, :1] * np.asarray(e1, float) + st[:, 1:] * np.asarray(e2, float)
        Vs.append(P)
        Fs.append(F0 + k * len(st0))
        STs.append(st[F0])
    P = np.concatenate(Vs)
    F = np.concatenate(Fs)
    # weld the sides' shared boundary vertices (exact grid positions on the cube's edges)
    key = np.rint(P * m).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    on_edge = np.isclose(P * m, np.rint(P * m), atol=1e-9).all(1)
    ids = np.where(on_edge, first[inv.ravel()], np.arange(len(P)))
    used, Fw = np.unique(ids[F], return_inverse=True)
    return P[used], Fw.reshape(-1, 3), np.concatenate(STs) * n


def torus_grid_map(n_major: int = 48, n_minor: int = 24, a: int = 24, b: int = 8, R: float = 1.0,
                   r: float = 0.4):
    """:func:`torsion.meshgen.torus` with ``uv = (a θ, b φ) / 2π`` (θ around the z axis, φ around
    the tube), unwrapped per face, oriented positively: ``a · b`` quads."""
    V, F = meshgen.torus(n_major, n_minor, R=R, r=r)
    theta = np.arctan2(V[:, 1], V[:, 0])
    phi = np.arctan2(V[:, 2], np.hypot(V[:, 0], V[:, 1]) - R)
    ang = np.stack([theta, phi], axis=1)[F] / (2 * np.pi)          # turns, (nF, 3, 2)
    ang -= np.rint(ang - ang[:, :1])                                 # unwrap against corner 0
    uv = ang * np.array([a, b], float)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    if (area < 0).all():
        uv[..., 1] *= -1
    return V, F, uv


def square_fan_map(k: int = 5, m: int = 4, n: int = 2, jitter: float = 0.0, seed: int = 0):
    """``k`` squares ``[0, 1]²`` (``m × m`` cells each) around a common corner: square ``q``'s
    side ``s = 0`` is glued to square ``q + 1``'s side ``t = 0`` (transition a quarter turn), so
    the centre has uv angle ``k π/2``: a cone of index ``(4 − k)/4``.  Embedded flat, square ``q``
    filling the sector of angles ``[q, q + 1] · 2π/k``; ``uv = n (s, t)`` per square."""
    k, m, n = int(k), int(m), int(n)
    st0, F0 = _square_grid(m)
    st0 = _jitter_inside(st0, m, jitter, np.random.default_rng(seed)) / m
    i = np.rint(st0[:, 0] * m).astype(np.int64)
    j = np.rint(st0[:, 1] * m).astype(np.int64)
    on_s0 = (i == 0) & ~((st0 > 0) & (st0 < 1)).all(1)       # side s = 0 (exact grid positions)
    per = len(st0)
    ids = np.arange(k * per).reshape(k, per)
    for q in range(k):                                        # (0, x) of q is (x, 0) of q + 1
        nxt = (q + 1) % k
        src = np.flatnonzero(on_s0)
        ids[q, src] = nxt * per + (j[src] * (m + 1) + 0)      # vertex (i = j, j = 0) of square q+1
    ids[:, 0] = 0                                             # the centre (i = j = 0)
    rho = np.hypot(st0[:, 0], st0[:, 1])
    phi = np.arctan2(st0[:, 1], st0[:, 0]) / (np.pi / 2)
    P = np.concatenate([np.column_stack([rho * np.cos((q + phi) * 2 * np.pi / k),
                                         rho * np.sin((q + phi) * 2 * np.pi / k), np.zeros(per)])
                        for q in range(k)])
    F = np.concatenate([ids[q][F0] for q in range(k)])
    uv = np.concatenate([st0[F0] * n for _ in range(k)])
    used, Fw = np.unique(F, return_inverse=True)
    return P[used], Fw.reshape(-1, 3), uv
