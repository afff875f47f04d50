"""Paired two-stage bootstrap of an error-statistic ratio "ours / best peer" (issue 18).

The accuracy benchmark (bench_logmap_accuracy.py) scores each method by statistics — the median
and the 95th percentile — of per-sample errors (here: polar-angle errors at exact shortest paths),
sampled in clusters: a few source vertices, and for each source a set of target vertices.  Every
method is evaluated on the *same* samples, so the comparison is paired.  The verdict statistic is

    R = stat(ours) / min_p stat(peer_p)

(the best peer per statistic, as in the verdict table).  Its sampling uncertainty is estimated by
the two-stage (cluster) bootstrap (Davison & Hinkley 1997, Sec. 3.8, "strategy 2": resample the
clusters with replacement, then the units within each chosen cluster with replacement): one
replicate draws n_src sources with replacement and, inside each drawn source k, n_k of its paths
with replacement; the *same* indices are applied to ours and to every peer (paired), and R is
recomputed on the replicate — the minimum over the peers included.  The interval is the percentile
interval of the replicates' R (level 0.90: the 5th and 95th percentiles).  Resampling at both
stages counts the within-source variance twice when the sources do not differ (the interval is
then ≈ √2 too wide, coverage ≈ 98 % for a nominal 90 %: tests/test_paired_bootstrap.py), and with
few sources (eight in the precise protocol) it resolves a between-source spread only coarsely:
conservative for a "decided" reading, not an exact coverage guarantee.

Reading: ``hi ≤ 1`` — decided, ours at least as accurate; ``lo > 1`` — decided, ours behind;
otherwise the sample cannot tell (:func:`decision`).
"""
from __future__ import annotations

import numpy as np

#: percentiles of the table's statistics
STATS = {"median": 50.0, "p95": 95.0}


def _stack(groups, name):
    """Per-source arrays → (concatenated (N,), offsets (n_src + 1,)), with the check that every
    source has at least one sample."""
    arrs = [np.asarray(g, float).ravel() for g in groups]
    if not arrs or any(a.size == 0 for a in arrs):
        raise ValueError(f"{name}: every source needs at least one sample")
    return np.concatenate(arrs), np.cumsum([0] + [a.size for a in arrs])


def replicate_indices(sizes, rng) -> np.ndarray:
    """One two-stage bootstrap draw of sample indices into the concatenation of clusters of the
    given ``sizes``: the sources with replacement, then within each drawn source its own number
    of samples with replacement (the replicate's length varies when the sizes differ)."""
    sizes = np.asarray(sizes, np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    row = rng.integers(0, sizes.size, size=sizes.size)
    n = sizes[row]
    return np.repeat(offsets[row], n) + rng.integers(0, np.repeat(n, n))


def ratio_intervals(ours, peers, n_boot: int = 2000, level: float = 0.90, seed: int = 0,
                    stats=("median", "p95"), chunk: int = 20) -> dict:
    """Paired two-stage bootstrap of R = stat(ours) / min_p stat(peer_p).

    ``ours``: a list over sources of per-sample errors; ``peers``: a list of such lists (one per
    peer), every source's array the same length as ours' (the same samples, paired).
    Returns ``{stat: (R on the full sample, lo, hi)}`` with [lo, hi] the ``level`` percentile
    interval of the bootstrap replicates of R.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if n_boot < 1:
        raise ValueError(f"n_boot must be ≥ 1, got {n_boot}")
    if not peers:
        raise ValueError("at least one peer is needed")
    x, off = _stack(ours, "ours")
    ys = []
    for k, p in enumerate(peers):
        y, off_p = _stack(p, f"peer {k}")
        if off_p.shape != off.shape or (off_p != off).any():
            raise ValueError(f"peer {k}: its per-source sample counts {np.diff(off_p).tolist()} differ from "
                             f"ours {np.diff(off).tolist()} (the comparison must be paired)")
        ys.append(y)
    E = np.vstack([x] + ys)                                    # (1 + peers, N)
    if not np.isfinite(E).all():
        raise ValueError("errors must be finite (map failures to a finite penalty first)")
    q = np.array([STATS[s] for s in stats])

    def ratio(P):                                              # P: (len(q), 1 + peers, ...)
        return P[:, 0] / P[:, 1:].min(axis=1)
    point = ratio(np.percentile(E, q, axis=1))
    rng = np.random.default_rng(seed)
    sizes = np.diff(off)
    reps = np.empty((len(q), n_boot))
    if (sizes == sizes[0]).all():                              # equal lengths: vectorised in chunks
        for a in range(0, n_boot, chunk):
            idx = np.vstack([replicate_indices(sizes, rng) for _ in range(min(chunk, n_boot - a))])
            reps[:, a:a + len(idx)] = ratio(np.percentile(E[:, idx], q, axis=2))
    else:
        for b in range(n_boot):
            reps[:, b] = ratio(np.percentile(E[:, replicate_indices(sizes, rng)], q, axis=1))
    a = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.percentile(reps, [a, 100.0 - a], axis=1)
    return {s: (float(point[k]), float(lo[k]), float(hi[k])) for k, s in enumerate(stats)}


def decision(lo: float, hi: float) -> str:
    """"≤ 1" (decided: at least as accurate), "> 1" (decided: behind) or "undecided"."""
    if hi <= 1.0:
        return "≤ 1"
    if lo > 1.0:
        return "> 1"
    return "undecided"
