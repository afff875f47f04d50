"""The fuzz suite (tests/fuzz.py): seeded random meshes through every public entry point, each
mesh in a child process with a timeout.  Invariant: finite results that pass their own checks, or
a one-line TorsionError; never another exception, NaN, a silent violation, a hang or a crash.

* fast slice (default run): seeds 0..199, one test per entry point;
* long run (``-m slow``): 10,000 seeds, ≥ 50% of the meshes accepted, every invariant;
* counts by outcome: ``python -m tests.fuzz --n 10000``.
"""
from __future__ import annotations

import pytest

import fuzz

FAST_SEEDS = range(200)
BAD = ("violation", "nonfinite", "generic", "hang", "crash")

CALLS = ["Mesh", "levi_civita", "trivial_connection_n1", "trivial_connection_n4", "log_map",
         "smoothest_field_faces", "smoothest_field_vertices", "connection_laplacian",
         "optimal_field+stripe_pattern", "hodge_decomposition", "intrinsic_delaunay", "parametrize",
         "batched_queries"]


@pytest.fixture(scope="module")
def fast():
    return fuzz.fuzz(FAST_SEEDS, workers=2, timeout=60)


def _failures(records, call):
    out = []
    for r in records:
        o, msg = (r["mesh"] or ("crash", "no report")) if call == "Mesh" else r["calls"].get(call, ("ok", ""))
        if o in BAD:
            out.append(f"seed {r['seed']} {o}: {msg} [{r['recipe']}]")
    return out


@pytest.mark.parametrize("call", CALLS)
def test_fuzz_fast_slice(fast, call):
    bad = _failures(fast, call)
    assert not bad, f"{len(bad)} failures of {call}:\n" + "\n".join(bad[:20])


def test_fuzz_fast_slice_accepts_and_runs_every_call(fast):
    s = fuzz.summarise(fast)
    assert s["n"] == len(FAST_SEEDS)
    assert s["accepted"] >= 0.5 * s["n"], s
    for call in CALLS[1:]:
        assert sum(s["per_call"].get(call, {}).values()) == s["accepted"], (call, s["per_call"].get(call))


def test_fuzz_generator_is_deterministic_and_varied():
    a = [fuzz.make_case(s) for s in range(40)]
    b = [fuzz.make_case(s) for s in range(40)]
    assert all((x[0] == y[0]).all() and (x[1] == y[1]).all() and x[2] == y[2] for x, y in zip(a, b))
    kinds = {r.split(" ")[0].split("(")[0] for _, _, r in a}
    assert {"soup", "hull"} <= kinds and len(kinds) >= 6


@pytest.mark.slow
def test_fuzz_long_run():
    recs = fuzz.fuzz(range(10_000), workers=2, timeout=60)
    s = fuzz.summarise(recs)
    fuzz.print_report(s)
    assert s["n"] == 10_000 and s["accepted"] >= 5_000, s["accepted"]
    bad = {o: c for o, c in s["by_outcome"].items() if o in BAD and c}
    assert not bad, bad
