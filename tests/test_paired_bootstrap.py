"""The paired two-stage bootstrap of the accuracy benchmark's angle ratios
(benchmarks/paired_bootstrap.py, docs/heat.md "How precise the angle verdict is")."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import load_benchmark

pb = load_benchmark("paired_bootstrap")


def _clusters(rng, n_src, n, draw):
    return [draw(rng, n) for _ in range(n_src)]


def test_an_exactly_scaled_method_has_a_zero_width_interval_because_the_draws_are_paired():
    """ours = c × peer on every path: every replicate has the ratio c exactly (median and p95 are
    positively homogeneous).  An unpaired bootstrap would spread it: the test fails if the two
    methods were resampled independently."""
    rng = np.random.default_rng(3)
    peer = _clusters(rng, 4, 60, lambda r, n: r.exponential(2.0, n))
    ours = [0.8 * p for p in peer]
    ci = pb.ratio_intervals(ours, [peer], n_boot=300, seed=1)
    for stat in ("median", "p95"):
        point, lo, hi = ci[stat]
        assert point == pytest.approx(0.8, rel=1e-12)
        assert lo == pytest.approx(0.8, rel=1e-12) and hi == pytest.approx(0.8, rel=1e-12)
    assert pb.decision(ci["median"][1], ci["median"][2]) == "≤ 1"


def test_the_best_peer_is_chosen_per_replicate_and_per_statistic():
    """Peer A = 2 × ours, peer B = 4 × ours except on its tail: the minimum over the peers is taken
    per statistic (median from A, p95 from B when B's tail is the smaller) — R is ours / min."""
    rng = np.random.default_rng(4)
    ours = _clusters(rng, 3, 200, lambda r, n: r.uniform(1.0, 2.0, n))
    a = [2.0 * x for x in ours]
    b = [4.0 * x for x in ours]
    ci = pb.ratio_intervals(ours, [b, a], n_boot=200, seed=2)
    assert ci["median"][1] == pytest.approx(0.5) and ci["median"][2] == pytest.approx(0.5)
    # B with its top 10 % of every source brought down below A's: the p95 minimum switches to B
    b2 = [np.where(x > np.quantile(x, 0.9), 0.5 * x, 4.0 * x) for x in ours]
    full = np.concatenate(ours)
    want = np.percentile(full, 95) / min(np.percentile(2 * full, 95),
                                         np.percentile(np.concatenate(b2), 95))
    assert pb.ratio_intervals(ours, [b2, a], n_boot=50)["p95"][0] == pytest.approx(want, rel=1e-12)


def test_a_draw_resamples_sources_then_paths_within_each_source():
    """Every replicate consists of whole draws from n_src drawn sources (with replacement), each of
    that source's own size, with indices inside it; over many draws every source appears about
    equally often."""
    sizes = np.array([5, 9, 2, 7])
    off = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    owner = np.repeat(np.arange(4), sizes)
    rng = np.random.default_rng(0)
    seen = np.zeros(4)
    for _ in range(2000):
        idx = pb.replicate_indices(sizes, rng)
        src = owner[idx]
        # runs of one source each, of that source's size; 4 runs in all
        change = np.flatnonzero(np.diff(src) != 0) + 1
        runs = np.split(src, change)
        lengths = np.array([len(r) for r in runs])
        k = np.array([r[0] for r in runs])
        # adjacent equal draws merge into one run: its length is a multiple of the size
        assert (lengths % sizes[k] == 0).all() and (lengths // sizes[k]).sum() == 4
        assert ((idx >= off[src]) & (idx < off[src] + sizes[src])).all()
        seen += np.bincount(np.repeat(k, lengths // sizes[k]), minlength=4)
    assert np.allclose(seen / seen.sum(), 0.25, atol=0.02)


def test_the_90_percent_interval_covers_a_known_ratio_about_90_percent_of_the_time():
    """A known distribution: ours ~ Exp(scale 1), the peer ~ Exp(scale 1.25), independent,
    8 sources × 100 paths with no source effect — the true ratio of the medians (and of the 95th
    percentiles) is 0.8.  With no between-source variance the two-stage bootstrap counts the
    within-source variance twice (once through the sources, once through the paths: Davison &
    Hinkley 1997, Sec. 3.8), so its 90 % interval is ≈ √2 too wide and covers with probability
    ≈ P(|Z| ≤ 1.645 √2) = 0.98 — conservative, the safe side for a "decided" verdict.  Over 200
    simulated benchmarks it must cover 0.8 in 93–100 % of them (≥ 90 %: never anti-conservative),
    and its median width must shrink about as 1/√N from 2 × 50 to 8 × 100 paths."""
    rng = np.random.default_rng(11)
    cover = {"median": 0, "p95": 0}
    reps = 200
    widths = []
    for t in range(reps):
        ours = _clusters(rng, 8, 100, lambda r, n: r.exponential(1.0, n))
        peer = _clusters(rng, 8, 100, lambda r, n: r.exponential(1.25, n))
        ci = pb.ratio_intervals(ours, [peer], n_boot=400, seed=t)
        for s in cover:
            cover[s] += ci[s][1] <= 0.8 <= ci[s][2]
        widths.append(ci["median"][2] - ci["median"][1])
    for s, c in cover.items():
        assert 0.93 <= c / reps <= 1.0, (s, c / reps)
    small = []
    for t in range(60):
        ours = _clusters(rng, 2, 50, lambda r, n: r.exponential(1.0, n))
        peer = _clusters(rng, 2, 50, lambda r, n: r.exponential(1.25, n))
        ci = pb.ratio_intervals(ours, [peer], n_boot=400, seed=t)
        small.append(ci["median"][2] - ci["median"][1])
    shrink = np.median(small) / np.median(widths)
    assert 2.0 <= shrink <= 4.0, shrink            # √(800 / 100) = 2.83


def test_a_source_effect_widens_the_interval_through_the_source_stage():
    """When the ratio differs between sources (ours = 0.6 × peer at half the sources, 1.4 × at the
    others) the path stage alone would give a narrow interval around the pooled ratio; the
    source stage must spread it over much of [0.6, 1.4]."""
    rng = np.random.default_rng(5)
    peer = _clusters(rng, 4, 400, lambda r, n: r.exponential(1.0, n))
    ours = [c * p for c, p in zip((0.6, 1.4, 0.6, 1.4), peer)]
    _, lo, hi = pb.ratio_intervals(ours, [peer], n_boot=1000, seed=0)["median"]
    assert lo < 0.85 and hi > 1.15
    assert pb.decision(lo, hi) == "undecided"


def test_decision_reads_the_interval():
    assert pb.decision(0.7, 1.0) == "≤ 1"
    assert pb.decision(1.01, 1.3) == "> 1"
    assert pb.decision(0.9, 1.1) == "undecided"


def test_unpaired_or_invalid_input_is_refused():
    ours = [np.ones(5), np.ones(4)]
    with pytest.raises(ValueError, match="paired"):
        pb.ratio_intervals(ours, [[np.ones(5), np.ones(5)]])
    with pytest.raises(ValueError, match="at least one sample"):
        pb.ratio_intervals([np.ones(5), np.array([])], [[np.ones(5), np.array([])]])
    with pytest.raises(ValueError, match="finite"):
        pb.ratio_intervals([np.array([1.0, np.nan])], [[np.ones(2)]])
    with pytest.raises(ValueError, match="peer"):
        pb.ratio_intervals(ours, [])
    with pytest.raises(ValueError, match="level"):
        pb.ratio_intervals(ours, [ours], level=1.5)


def test_unequal_source_sizes_take_the_per_replicate_path_and_agree_with_a_direct_computation():
    """Sources with different numbers of samples (exact angles that failed are dropped): the
    replicate loop is used; the point estimate is the statistic of the pooled sample."""
    rng = np.random.default_rng(8)
    ours = [rng.exponential(1.0, n) for n in (30, 45, 12)]
    peer = [rng.exponential(1.0, n) for n in (30, 45, 12)]
    ci = pb.ratio_intervals(ours, [peer], n_boot=300, seed=0)
    want = np.median(np.concatenate(ours)) / np.median(np.concatenate(peer))
    assert ci["median"][0] == pytest.approx(want, rel=1e-12)
    assert ci["median"][1] < want < ci["median"][2]
