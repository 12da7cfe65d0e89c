"""Counter-based normal draws for the compiled parts: turbulence and sensor noise.

A run's random signals are drawn inside the kernel, sample by sample, so that a study of a
million runs holds no noise arrays (80 s at 1 kHz of 12 noisy channels would be 7.7 MB a run).
Draw n of a stream is a pure function of (key, n): SplitMix64's output function (Steele, Lea &
Flood 2014, the generator of Java's SplittableRandom) applied to key + (n + 1) * gamma, i.e.
the n-th output of the SplitMix64 generator started at `key`. So a draw does not depend on the
thread that makes it, on the chunking or on the order of the runs, only on the run's key. Keys
are 64-bit words spawned from the scenario seed by NumPy's SeedSequence (scenario/compile.py).
Normals are Box-Muller pairs, the cosine branch (two uniforms a normal).

Why by hand (docs/design-notes.md): NumPy's generators cannot be called from a Numba function
passed as a first-class function value, and Numba's own np.random is one Mersenne Twister per
thread seeded by 32 bits. `normal_reference` is the same stream in NumPy, the tests' oracle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_S32 = np.uint64(32)
_ONE = np.uint64(1)
_TWO = np.uint64(2)
_INV53 = 1.0 / 9007199254740992.0  # 2^-53


@njit(uint64(uint64), cache=True, error_model="numpy", inline="always")
def mix64(z):
    """SplitMix64's output function (a bijection of 64-bit words)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, error_model="numpy", inline="always")
def uniform(key, n):
    """Draw n of stream `key`, uniform on (0, 1): 53 bits, never 0 or 1."""
    z = mix64(key + (n + _ONE) * GAMMA)
    return (float(z >> _S11) + 0.5) * _INV53


@njit(cache=True, error_model="numpy", inline="always")
def normal(key, n):
    """Normal draw n of stream `key` (mean 0, variance 1): Box-Muller on uniforms 2n, 2n+1."""
    m = np.uint64(n) * _TWO
    u1 = uniform(key, m)
    u2 = uniform(key, m + _ONE)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, error_model="numpy", inline="always")
def key_from(hi, lo):
    """The 64-bit key held in two float64 entries of a parameter vector (32 bits each)."""
    return (np.uint64(hi) << _S32) | np.uint64(lo)


def key_halves(key: int) -> tuple[float, float]:
    """A 64-bit key as the two float64 entries key_from reads (both exact integers)."""
    key = int(key) & 0xFFFFFFFFFFFFFFFF
    return float(key >> 32), float(key & 0xFFFFFFFF)


def spawn_keys(seed: int, *spawn_key: int, n: int = 1) -> np.ndarray:
    """n 64-bit stream keys from NumPy's SeedSequence(seed, spawn_key=...)."""
    return np.random.SeedSequence(int(seed), spawn_key=tuple(int(s) for s in spawn_key)) \
        .generate_state(n, np.uint64)


def normal_reference(key: int, n: np.ndarray) -> np.ndarray:
    """The same draws as `normal`, computed in NumPy (the tests' independent implementation)."""
    def mix(z: np.ndarray) -> np.ndarray:
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        return z ^ (z >> np.uint64(31))

    with np.errstate(over="ignore"):
        n = np.asarray(n, dtype=np.uint64)
        k = np.uint64(key)

        def unif(m: np.ndarray) -> np.ndarray:
            return ((mix(k + (m + _ONE) * GAMMA) >> _S11).astype(np.float64) + 0.5) * _INV53

        u1 = unif(n * _TWO)
        u2 = unif(n * _TWO + _ONE)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
