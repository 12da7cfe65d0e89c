"""Confidence intervals of Monte Carlo summaries: pure functions, no I/O.

- Rates (failure, divergence): the Wilson score interval (Wilson 1927), which stays inside
  [0, 1] and keeps its coverage near the stated level at 0 or n failures, where the normal
  (Wald) interval collapses to a point.
- The mean, the 95th percentile and the CVaR of the worst 10 % of the completed runs: the
  percentile bootstrap (Efron & Tibshirani 1993, ch. 13) by `scipy.stats.bootstrap`, with a
  fixed number of resamples and a generator seeded from the study seed, the controller and the
  metric, so the same runs give the same intervals bit for bit.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
from scipy import special, stats

CONFIDENCE = 0.95  # the default confidence level of every interval
RESAMPLES = 2000  # bootstrap resamples (Efron & Tibshirani 1993, Sec. 13.3: >= 1000 for intervals)
METHOD = "percentile"  # the bootstrap interval method, as scipy.stats.bootstrap names it
CVAR_WORST = 0.10  # CVaR: mean of the worst 10 % (statistics.cvar)
BATCH_VALUES = 1 << 22  # resampled values held in memory at once (32 MiB of float64)
_BOOTSTRAP_TAG = 0xB0075  # keeps the bootstrap streams apart from the study's sampling streams
NAN_PAIR = (math.nan, math.nan)


def z_value(confidence: float) -> float:
    """The two-sided standard normal quantile: P(|Z| <= z) = confidence."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    return float(special.ndtri(0.5 + confidence / 2.0))


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (NaN, NaN for n = 0).

    Wilson 1927 (JASA 22:209-212), the roots p of (p_hat - p)^2 = z^2 p (1 - p) / n:
    centre (k + z^2/2) / (n + z^2), half-width z sqrt(n) / (n + z^2) sqrt(p_hat q_hat + z^2/(4n)).
    """
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= k <= n, got k = {k}, n = {n}")
    if n == 0:
        return NAN_PAIR
    z = z_value(confidence)
    z2 = z * z
    p = k / n
    centre = (k + z2 / 2.0) / (n + z2)
    half = z * math.sqrt(n) / (n + z2) * math.sqrt(p * (1.0 - p) + z2 / (4.0 * n))
    # at k = 0 (k = n) the lower (upper) root is exactly 0 (1); rounding must not cross it
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def tail_statistics(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """[mean, 95th percentile (linear interpolation, NumPy's default), CVaR10] along `axis`,
    stacked on a new first axis: the statistics the summary reports (statistics.describe)."""
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)
    s = np.sort(x, axis=-1)
    k = max(1, int(math.ceil(CVAR_WORST * s.shape[-1])))
    return np.stack([s.mean(axis=-1), np.percentile(s, 95, axis=-1), s[..., -k:].mean(axis=-1)])


STATISTICS = ("mean", "p95", "cvar10")  # the rows of tail_statistics


def bootstrap_seed(study_seed: int, *names: str) -> np.random.SeedSequence:
    """The bootstrap generator's seed of one summary row: the study seed and the row's names
    (CRC-32, stable across processes and platforms)."""
    return np.random.SeedSequence([_BOOTSTRAP_TAG, int(study_seed),
                                   *(zlib.crc32(n.encode("utf-8")) for n in names)])


def bootstrap_intervals(values: np.ndarray, seed: np.random.SeedSequence | int,
                        confidence: float = CONFIDENCE, resamples: int = RESAMPLES
                        ) -> dict[str, tuple[float, float]]:
    """Percentile-bootstrap intervals of the mean, p95 and CVaR10 of the finite `values` (the
    caller counts what it leaves out). Fewer than two values: NaN (one value says nothing about
    the spread); all values equal: the value itself, a zero-width interval."""
    v = np.asarray(values, dtype=float)
    if np.any(~np.isfinite(v)):
        raise ValueError("bootstrap_intervals takes finite values; exclude NaN runs first")
    if v.size < 2:
        return dict.fromkeys(STATISTICS, NAN_PAIR)
    if np.all(v == v[0]):
        return dict.fromkeys(STATISTICS, (float(v[0]), float(v[0])))
    res = stats.bootstrap((v,), tail_statistics, n_resamples=resamples, vectorized=True,
                          batch=max(1, BATCH_VALUES // v.size), confidence_level=confidence,
                          method=METHOD, rng=np.random.default_rng(seed))
    low, high = res.confidence_interval
    return {name: (float(low[j]), float(high[j])) for j, name in enumerate(STATISTICS)}


def method_note(confidence: float = CONFIDENCE) -> str:
    """How the summary's intervals are computed, in words (run.toml and the report)."""
    return (f"{confidence:.0%} confidence; Wilson score intervals of the failure and divergence "
            f"rates; {METHOD} bootstrap ({RESAMPLES} resamples, seeded from the study seed, the "
            "controller and the metric) of the mean, p95 and CVaR10")
