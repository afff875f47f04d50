"""Tracing straight lines (geodesics) over a triangulation from its edge lengths, many at once.

A triangulation is laid out face by face in its face frames (:func:`~torsion.intrinsic.lengths.face_layout`:
corner 0 at the origin, e1 along halfedge 0, counter-clockwise).  A ray starts at a vertex in
a direction given by its polar angle φ there (:mod:`~torsion.intrinsic.signposts`) and walks
a given length: in each face it meets the edge it leaves by,
crosses it at the same point of the neighbour face (the edge parameter s ↦ 1 − s on the twin),
and its direction angle is carried across by unfolding the hinge,

    ang_g = ang_f − A_f[h] + π + A_g[twin h]        (A = halfedge angles in their face frames),

until the remaining length ends inside a face.  All rays advance together, one face per pass,
until the last one finishes (no Python loop over rays).  Which edge a ray leaves by is decided
by one orientation test against the face's third vertex, so every step crosses exactly one edge
even when the ray passes within round-off of a vertex.  A ray whose remaining length is within
1e-12 of its length from the edge it would cross ends on that edge: otherwise a ray that ends
on a vertex (every traced intrinsic edge) could step around it through faces it only touches,
turning by the vertex's angle defect each time.  Rays start at vertices (the tracing of an
intrinsic edge from its tail, :func:`locate` from the nearest corner); the layout is kept in flat
per-slot arrays (a slot's tail corner), for fast gathers.

:class:`Layout` holds a triangulation's layout, twins and signposts; :meth:`Layout.trace` the
walk; :class:`Trace` what it returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lengths import face_layout, halfedge_frame_angles
from .halfedges import slot_tables
from .signposts import CornerLookup, polar_angles, reference_halfedges

__all__ = ["Layout", "Trace"]

TWO_PI = 2.0 * np.pi


@dataclass
class Trace:
    """The result of :meth:`Layout.trace` for n rays.

    ``face`` (n,), ``bary`` (n, 3): where each ray ends (barycentric in that face's corners);
    ``angle`` (n,): its direction there, in the end face's frame; ``ok`` (n,): False where the
    ray hit the boundary or ran out of steps.  With ``record=True``, the pieces (one per face
    passed through, in order along each ray): ``piece_ray``, ``piece_face``, ``piece_from`` /
    ``piece_to`` (barycentric start and end in that face), ``piece_exit`` (slot crossed at the
    end of the piece, −1 for the last piece) and ``piece_s`` (parameter of the crossing along
    that slot, tail → head)."""

    face: np.ndarray
    bary: np.ndarray
    angle: np.ndarray
    ok: np.ndarray
    piece_ray: np.ndarray | None = None
    piece_face: np.ndarray | None = None
    piece_from: np.ndarray | None = None
    piece_to: np.ndarray | None = None
    piece_exit: np.ndarray | None = None
    piece_s: np.ndarray | None = None


class Layout:
    """A triangulation laid out for tracing: ``F`` (nF, 3), ``twin`` (3 nF,), per-slot lengths
    ``L`` (nF, 3) and corner angles ``theta`` (nF, 3), signposts ``phi`` (3 nF,) and the
    vertices' angle sums ``Theta`` / ``interior``."""

    def __init__(self, F, twin, L, theta, phi, Theta, interior, faces: tuple | None = None):
        """``faces``: a patch — the arrays are those of these faces of a triangulation with
        ``n_slots`` slots (renumbered 0 … in this order; ``twin`` in the whole triangulation's slot
        numbers): twins leaving the patch become boundary (−1), and the corners at each vertex are
        ordered by their polar angles rather than by a walk around the fan (a vertex's patch faces
        need not form one fan).  A direction in a corner outside the patch is then reported by
        :meth:`corner_direction` (``checked``)."""
        self.patch = faces is not None
        if self.patch:
            faces, n_slots = faces
            slots = (3 * np.asarray(faces, np.int64)[:, None] + np.arange(3)).ravel()
            new = np.full(n_slots, -1, np.int64)
            new[slots] = np.arange(len(slots))
            tw = np.asarray(twin)
            twin = np.where(tw >= 0, new[np.maximum(tw, 0)], -1)
        self.F = np.asarray(F)
        self.twin = np.asarray(twin)
        self.theta = np.asarray(theta)
        self.P = face_layout(L, self.theta)
        self.A = halfedge_frame_angles(self.theta)
        self.Px = np.ascontiguousarray(self.P[:, :, 0]).ravel()    # flat, per slot (its tail corner)
        self.Py = np.ascontiguousarray(self.P[:, :, 1]).ravel()
        self.Af = self.A.ravel()
        self.nxt, self.prv = slot_tables(len(self.F))
        self.phi = np.asarray(phi)
        self.Theta = Theta
        self.interior = interior
        tail = self.F.ravel()
        if self.patch:                          # corners by polar angle, from φ = 0
            first = np.zeros(len(Theta))
            key = np.where(interior[tail], np.mod(self.phi, Theta[tail]), self.phi)
            order = np.lexsort((key, tail))
            start = np.zeros(len(Theta) + 1, np.int64)
            np.cumsum(np.bincount(tail, minlength=len(Theta)), out=start[1:])
            rank = np.empty(len(tail), np.int64)
            rank[order] = np.arange(len(tail)) - start[tail[order]]
        else:
            ref = reference_halfedges(self.F, self.twin, len(Theta))
            _, rank = polar_angles(self.F, self.twin, self.theta.ravel(), len(Theta), ref, rank=True)
            first = self.phi[ref]
            key = self.phi - first[tail]
            key = np.where(interior[tail], np.mod(key, Theta[tail]), key)
        self.lookup = CornerLookup(tail, key, rank, first, Theta, interior)

    # ------------------------------------------------------------------ directions at vertices
    def corner_direction(self, v, phi, checked: bool = False):
        """(face, corner, angle in the face frame) of the direction with polar angle φ at v;
        ``checked``: also whether the corner found holds φ (False: beyond it by more than
        round-off — on a patch, φ lies in a corner outside it)."""
        h, off = self.lookup.find(v, phi, partial=self.patch)
        f, c = h // 3, h % 3
        th = self.theta[f, c]
        tiny = 1e-12 * np.maximum(self.Theta[v], 1.0)
        held = (off >= -tiny) & (off <= th + tiny)
        out = f, c, self.A[f, c] + np.clip(off, 0.0, th)
        return out + (held,) if checked else out

    def polar_angle(self, face, corner, angle, clamp: bool = True):
        """Polar angle at the vertex of ``corner`` of the direction ``angle`` (face frame).

        ``clamp``: the direction points into the face (clamped to the corner).  Otherwise it may
        point a little outside it (e.g. a ray that arrives at a vertex through a neighbouring
        face): the angle from the corner's first halfedge is taken in [−π, π), i.e. the
        neighbouring corners are unfolded beside this one."""
        th = self.theta[face, corner]
        if clamp:
            off = np.mod(angle - self.A[face, corner], TWO_PI)
            off = np.where(off > 0.5 * (TWO_PI + th), 0.0, np.minimum(off, th))
        else:
            off = np.mod(angle - self.A[face, corner] + np.pi, TWO_PI) - np.pi
        v = self.F[face, corner]
        phi = self.phi[3 * face + corner] + off
        return np.where(self.interior[v], np.mod(phi, self.Theta[v]), phi)

    def point(self, face, bary) -> np.ndarray:
        """(n, 2) position of barycentric points in their face frames."""
        return np.einsum("nk,nkd->nd", bary, self.P[face])

    # ------------------------------------------------------------------ the walk
    def trace(self, face, length, angle, corner, record: bool = False, max_steps: int | None = None) -> Trace:
        """Walk n rays of ``length`` from corner ``corner`` (n,) of ``face``, leaving in direction
        ``angle`` (face frame)."""
        face = np.asarray(face, np.int64)
        n = len(face)
        Px, Py, A, twin, nxt, prv = self.Px, self.Py, self.Af, self.twin, self.nxt, self.prv
        ang = np.asarray(angle, float).copy()
        r = np.asarray(length, float).copy()
        r0 = r.copy()
        slack = 1e-12 * r            # a ray ends on the edge it would cross this close to its end
        ids = np.arange(n)
        hin = 3 * face + np.asarray(corner, np.int64)         # at the vertex of slot hin
        s_in = np.zeros(n)
        qx, qy = Px[hin], Py[hin]
        at_v = np.ones(n, bool)                                # from a vertex: the opposite edge
        out_face = np.empty(n, np.int64)
        out_bary = np.empty((n, 3))
        out_ang = np.empty(n)
        out_ok = np.ones(n, bool)
        rec = []
        steps = 0
        limit = max_steps if max_steps is not None else 4 * len(self.F) + 16
        while len(ids):
            steps += 1
            ux, uy = np.cos(ang), np.sin(ang)
            o = prv[hin]                                       # the corner opposite the entry edge
            side = ux * (Py[o] - qy) - uy * (Px[o] - qx)
            ex = np.where(at_v | (side > 0), nxt[hin], o)
            nb = nxt[ex]
            ax, ay = Px[ex], Py[ex]
            exx, eyy = Px[nb] - ax, Py[nb] - ay
            dx, dy = ax - qx, ay - qy
            den = ux * eyy - uy * exx
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (dx * eyy - dy * exx) / den
                s = (dx * uy - dy * ux) / den
            t = np.where(np.isfinite(t), np.maximum(t, 0.0), np.inf)
            s = np.clip(np.nan_to_num(s, nan=0.5), 0.0, 1.0)
            tw = twin[ex]
            fin = t >= r - slack[ids]
            end = fin | (tw < 0) | (steps >= limit)
            if end.any():
                e = np.flatnonzero(end)
                d = np.minimum(r[e], t[e])
                f3 = ex[e] - ex[e] % 3
                be = _barycentric_flat(Px, Py, f3, qx[e] + d * ux[e], qy[e] + d * uy[e])
                k = ids[e]
                out_face[k] = f3 // 3
                out_bary[k] = be
                out_ang[k] = ang[e]
                # a ray that meets the boundary this close to its end ends there (a trace to a
                # boundary vertex along the boundary, in round-off); otherwise it failed
                ok = fin[e] | ((tw[e] < 0) & (r[e] - t[e] <= 1e-9 * r0[k]))
                # a ray that *grazes* the boundary — it runs along a boundary edge, crossing its
                # line in round-off (a trace to a vertex inserted on that edge: refine_boundary,
                # fuzz seed 31752) — slides the rest of its length along the edge when that
                # misses the straight continuation by ≤ 1e-9 of the ray's length
                g = np.flatnonzero(~ok & (tw[e] < 0) & ~fin[e])
                if len(g):
                    eg = e[g]
                    el = np.hypot(exx[eg], eyy[eg])
                    cos = (ux[eg] * exx[eg] + uy[eg] * eyy[eg]) / el
                    sin = np.abs(ux[eg] * eyy[eg] - uy[eg] * exx[eg]) / el
                    rest = r[eg] - t[eg]
                    s_end = s[eg] + rest * cos / el                  # the slide's end along the edge
                    slide = (rest * sin <= 1e-9 * r0[k[g]]) & (s_end >= -1e-9) & (s_end <= 1.0 + 1e-9)
                    if slide.any():
                        gs, es = g[slide], eg[slide]
                        se = np.clip(s_end[slide], 0.0, 1.0)
                        px = ax[es] + se * exx[es]
                        py = ay[es] + se * eyy[es]
                        out_bary[k[gs]] = _barycentric_flat(Px, Py, f3[gs], px, py)
                        ok[gs] = True
                out_ok[k] = ok
            if record:
                rec.append((ids, hin, s_in, np.where(end, -1, ex), np.where(end, 0.0, s)))
            go = np.flatnonzero(~end)
            ids, ex, tw, s, ang, r, t = ids[go], ex[go], tw[go], s[go], ang[go], r[go], t[go]
            # cross into the neighbour: the same point, 1 − s along the twin; the hinge unfolded
            s_in = 1.0 - s
            hin = tw
            nt = nxt[tw]
            qx = Px[tw] + s_in * (Px[nt] - Px[tw])
            qy = Py[tw] + s_in * (Py[nt] - Py[tw])
            ang = ang - A[ex] + np.pi + A[tw]
            r = r - t
            at_v = np.zeros(len(ids), bool)
        tr = Trace(out_face, out_bary, out_ang, out_ok)
        if record:
            tr = self._pieces(tr, rec)
        return tr

    def _pieces(self, tr: Trace, rec: list) -> Trace:
        """The recorded steps as pieces in order along each ray, with barycentric end points."""
        if rec:
            ray, hin, s_in, ex, s = (np.concatenate([x[k] for x in rec]) for k in range(5))
        else:
            ray = hin = ex = np.zeros(0, np.int64)
            s_in = s = np.zeros(0)
        order = np.argsort(ray, kind="stable")
        ray, hin, s_in, ex, s = ray[order], hin[order], s_in[order], ex[order], s[order]
        m = len(ray)
        f3 = hin - hin % 3
        b_from = np.zeros((m, 3))
        rows = np.arange(m)
        c_in = hin - f3
        b_from[rows, c_in] = 1.0 - s_in
        b_from[rows, (c_in + 1) % 3] += s_in
        b_to = np.empty((m, 3))
        last = ex < 0
        b_to[last] = tr.bary[ray[last]]
        c_out = ex[~last] - f3[~last]
        lr = rows[~last]
        b_to[~last] = 0.0
        b_to[lr, c_out] = 1.0 - s[~last]
        b_to[lr, (c_out + 1) % 3] = s[~last]
        tr.piece_ray, tr.piece_face, tr.piece_from, tr.piece_to = ray, f3 // 3, b_from, b_to
        tr.piece_exit, tr.piece_s = ex, s
        return tr


def _barycentric_flat(Px, Py, f3, px, py) -> np.ndarray:
    """(n, 3) barycentric coordinates of the points (px, py) in the faces with first slot f3."""
    ax, ay, bx, by, cx, cy = Px[f3], Py[f3], Px[f3 + 1], Py[f3 + 1], Px[f3 + 2], Py[f3 + 2]
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) / area
    l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) / area
    return np.stack([l0, l1, 1.0 - l0 - l1], axis=1)
