"""Confidence intervals (analysis/intervals.py) against closed forms, coverage and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadrobust.analysis.intervals import (
    bootstrap_intervals,
    bootstrap_seed,
    tail_statistics,
    wilson,
    z_value,
)
from quadrobust.analysis.statistics import describe, summarise

# Wilson 95 % intervals published by Newcombe (1998, Stat. Med. 17:857-872, Table I), and the
# textbook cases 0/10, 5/10, 10/10 worked by hand from centre +- half-width (4 decimals)
PUBLISHED = [((81, 263), (0.2553, 0.3662)), ((15, 148), (0.0624, 0.1605)),
             ((0, 20), (0.0, 0.1611)), ((1, 29), (0.0061, 0.1718)),
             ((0, 10), (0.0, 0.2775)), ((5, 10), (0.2366, 0.7634)), ((10, 10), (0.7225, 1.0))]


@pytest.mark.parametrize("kn, want", PUBLISHED)
def test_wilson_matches_published_values(kn, want):
    low, high = wilson(*kn)
    assert low == pytest.approx(want[0], abs=6e-5) and high == pytest.approx(want[1], abs=6e-5)


def test_wilson_endpoints_solve_the_score_equation():
    """Wilson 1927: the endpoints are the roots p of (p_hat - p)^2 = z^2 p (1 - p) / n."""
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(1, 5000))
        k = int(rng.integers(0, n + 1))
        conf = float(rng.uniform(0.5, 0.999))
        z = z_value(conf)
        for p in wilson(k, n, conf):
            assert (k / n - p) ** 2 == pytest.approx(z * z * p * (1 - p) / n, abs=1e-12)
        low, high = wilson(k, n, conf)
        assert 0.0 <= low <= k / n <= high <= 1.0
    assert wilson(0, 10) == (0.0, wilson(0, 10)[1]) and wilson(10, 10)[1] == 1.0
    assert all(math.isnan(x) for x in wilson(0, 0))
    assert z_value(0.95) == pytest.approx(1.959963984540054, rel=1e-12)
    for bad in ((-1, 3), (4, 3)):
        with pytest.raises(ValueError):
            wilson(*bad)
    with pytest.raises(ValueError):
        z_value(1.0)


def test_bootstrap_mean_covers_the_true_mean_at_about_the_stated_rate():
    hits = 0
    trials = 200
    for t in range(trials):
        x = np.random.default_rng(1000 + t).normal(3.0, 2.0, size=40)
        low, high = bootstrap_intervals(x, bootstrap_seed(t, "c", "m"))["mean"]
        hits += low <= 3.0 <= high
    assert 0.90 <= hits / trials <= 0.99, hits


def test_bootstrap_interval_shrinks_like_one_over_sqrt_n():
    widths = {}
    for n in (100, 400, 1600):
        x = np.random.default_rng(n).normal(0.0, 1.0, size=n)
        low, high = bootstrap_intervals(x, 7)["mean"]
        normal = 2 * z_value(0.95) * x.std(ddof=1) / math.sqrt(n)  # the CLT interval's width
        assert (high - low) / normal == pytest.approx(1.0, abs=0.1)
        widths[n] = high - low
    assert widths[100] / widths[400] == pytest.approx(2.0, rel=0.15)
    assert widths[400] / widths[1600] == pytest.approx(2.0, rel=0.15)


def test_bootstrap_is_reproducible_and_seeded_per_row():
    x = np.random.default_rng(0).lognormal(size=200)
    a = bootstrap_intervals(x, bootstrap_seed(3, "bsc", "rmse_pos"))
    b = bootstrap_intervals(x, bootstrap_seed(3, "bsc", "rmse_pos"))
    c = bootstrap_intervals(x, bootstrap_seed(3, "smc", "rmse_pos"))
    assert a == b and a != c
    stat = tail_statistics(x)
    d = describe(x)
    assert stat[0] == pytest.approx(d["mean"], rel=1e-14)
    assert stat[1] == pytest.approx(d["p95"], rel=1e-14)
    assert stat[2] == pytest.approx(d["cvar10"], rel=1e-14)
    for name, (low, high) in a.items():  # every interval holds its statistic of the sample
        assert low <= d[name] <= high, name
    assert a["mean"][1] < a["cvar10"][1]


def test_degenerate_samples():
    for n in (0, 1):
        out = bootstrap_intervals(np.ones(n), 0)
        assert all(math.isnan(v) for pair in out.values() for v in pair)
    assert bootstrap_intervals(np.full(7, 2.5), 0) == {k: (2.5, 2.5)
                                                       for k in ("mean", "p95", "cvar10")}
    with pytest.raises(ValueError, match="exclude NaN"):
        bootstrap_intervals(np.array([1.0, math.nan]), 0)


def test_summary_counts_excludes_nan_runs_and_gives_intervals():
    rows = [{"controller": "a", "status": "ok", "rmse_pos": x} for x in (0.1, 0.2, 0.9, 0.3)]
    rows.append({"controller": "a", "status": "ok", "rmse_pos": math.nan})
    rows.append({"controller": "a", "status": "diverged: state not finite at t = 1 s",
                 "rmse_pos": 5.0})
    s = summarise(rows, ["a"], max_rmse_pos=0.5, metrics=("rmse_pos",), seed=2)[0]
    assert (s["runs"], s["completed"], s["diverged"], s["failed"]) == (6, 5, 1, 2)
    assert (s["n"], s["excluded"]) == (4, 1)
    assert s["mean"] == pytest.approx(0.375)
    assert s["mean_low"] <= s["mean"] <= s["mean_high"]
    assert (s["failure_rate_low"], s["failure_rate_high"]) == wilson(2, 6)
    assert (s["divergence_rate_low"], s["divergence_rate_high"]) == wilson(1, 6)
    assert s["divergence_rate"] == pytest.approx(1 / 6) and s["confidence"] == 0.95
    assert summarise(rows, ["a"], 0.5, ("rmse_pos",), seed=2) == [s]  # bit for bit
    empty = summarise([], ["a"], 0.5, ("rmse_pos",))[0]
    assert empty["runs"] == 0 and math.isnan(empty["failure_rate_low"])
    assert math.isnan(empty["mean_low"]) and empty["n"] == 0
