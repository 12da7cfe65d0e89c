"""How a study spreads its runs over the sampled quantities: random, Latin hypercube or Sobol.

Random sampling draws each run from its own generator (study_config.sample_runs). The other two
place all runs at once in the unit cube [0, 1)^d, one coordinate per sampled quantity, with
`scipy.stats.qmc`; each coordinate then goes through the quantity's inverse CDF (the same
mapping a random draw uses: study_config.from_uniform).

- Latin hypercube (McKay, Beckman & Conover 1979): each of the n equal strata of every
  coordinate holds exactly one run; a run's place inside its stratum is random (scrambled).
- Sobol (Sobol' 1967), scrambled (Owen 1998) with the study seed: a low-discrepancy sequence
  whose balance (every dyadic box of volume 1/n holds exactly one of n points) holds for n a
  power of two, so other run counts are refused.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from quadrobust.errors import ConfigError

SAMPLING_METHODS = ("random", "latin_hypercube", "sobol")
_SAMPLING_TAG = 0x5A3D1E  # keeps the design's generator apart from the per-run generators


def is_power_of_two(n: int) -> bool:
    return n >= 1 and n & (n - 1) == 0


def check_sampling(method: str, runs: int, where: str = "--runs") -> None:
    """Refuse what the method cannot do (an unknown name, Sobol off a power of two)."""
    if method not in SAMPLING_METHODS:
        raise ConfigError("--sampling", f"unknown sampling method '{method}'; expected one of "
                          f"{', '.join(SAMPLING_METHODS)}")
    if method == "sobol" and not is_power_of_two(runs):
        low = 1 << (runs.bit_length() - 1) if runs >= 1 else 1
        raise ConfigError(where, f"Sobol sampling is balanced only for a power-of-two number of "
                          f"runs, got {runs}; use {low} or {2 * low}, or sampling "
                          "'latin_hypercube' (any number of runs)")


def unit_points(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1)^d of the Latin hypercube or scrambled Sobol design of `seed`."""
    if method not in ("latin_hypercube", "sobol"):
        raise ValueError(f"unit_points needs a design method, got '{method}'")
    check_sampling(method, n)
    if d == 0:
        return np.empty((n, 0))
    rng = np.random.default_rng(np.random.SeedSequence([_SAMPLING_TAG, int(seed)]))
    if method == "latin_hypercube":
        engine: qmc.QMCEngine = qmc.LatinHypercube(d, scramble=True, rng=rng)
    else:
        engine = qmc.Sobol(d, scramble=True, rng=rng)
    return engine.random(n)
