"""Counter-based normal draws for the compiled parts: turbulence and sensor noise (S5).

A run's random signals are drawn inside the kernel, sample by sample, so that a study of a
million runs holds no noise arrays (80 s at 1 kHz of 12 noisy channels would be 7.7 MB a run).
A stream's key is two 64-bit words (k1, k2) spawned from the scenario seed by NumPy's
SeedSequence (scenario/compile_weather.py). Word j of the stream is mix(mix(k1 + (j + 1) gamma)
XOR k2), mix being SplitMix64's output function (Steele, Lea & Flood 2014, the generator of
Java's SplittableRandom): the inner term is the j-th output of SplitMix64 started at k1, and the
outer mix with k2 keeps two streams apart even where their k1 differ by a multiple of gamma
(their k2 must then coincide too: a chance of 2^-64 a pair). A draw is a pure function of
(key, j), so it does not depend on the thread that makes it, on the chunking or on the order of
the runs. Uniforms are (top 52 bits + 1/2) 2^-52, strictly inside (0, 1); normals are
Box-Muller pairs, the cosine branch (two uniforms a normal).

Why by hand (docs/design-notes.md): NumPy's generators cannot be called from a Numba function
passed as a first-class function value, and Numba's own np.random is one Mersenne Twister per
thread seeded by 32 bits. `normal_reference` is the same stream in NumPy, the tests' oracle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

from quadrobust.model.elementary import log, sincos_reduced, sqrt

GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S12 = np.uint64(12)
_S32 = np.uint64(32)
_ONE = np.uint64(1)
_TWO = np.uint64(2)
_INV52 = 1.0 / 4503599627370496.0  # 2^-52


@njit(uint64(uint64), cache=True, error_model="numpy", inline="always")
def mix64(z):
    """SplitMix64's output function (a bijection of 64-bit words)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, error_model="numpy", inline="always")
def uniform(k1, k2, j):
    """Word j of stream (k1, k2) as a uniform on (0, 1), 52 bits, never 0 or 1. Every argument
    is cast to uint64 (Numba types uint64 + int64 as float64)."""
    k1 = np.uint64(k1)
    j = np.uint64(j)
    z = mix64(mix64(k1 + (j + _ONE) * GAMMA) ^ np.uint64(k2))
    return (float(z >> _S12) + 0.5) * _INV52


@njit(cache=True, error_model="numpy", inline="always")
def normal(k1, k2, n):
    """Normal draw n of stream (k1, k2), mean 0, variance 1: Box-Muller on words 2n, 2n+1."""
    m = np.uint64(n) * _TWO
    u1 = uniform(k1, k2, m)
    u2 = uniform(k1, k2, m + _ONE)
    # the call-free log and cosine (model/elementary; 2 pi u2 is within the cosine's range), so
    # that a loop of draws over the lanes vectorises
    return sqrt(-2.0 * log(u1)) * sincos_reduced(2.0 * math.pi * u2)[1]


@njit(cache=True, error_model="numpy", inline="always")
def key_from(a, at):
    """The stream key (k1, k2) held in four float64 entries a[at:at+4] (32 bits each)."""
    k1 = (np.uint64(a[at]) << _S32) | np.uint64(a[at + 1])
    k2 = (np.uint64(a[at + 2]) << _S32) | np.uint64(a[at + 3])
    return k1, k2


def key_entries(key: np.ndarray) -> np.ndarray:
    """A key (k1, k2) as the four float64 entries key_from reads (exact integers < 2^32)."""
    out = np.zeros(4)
    for i, word in enumerate(np.asarray(key, dtype=np.uint64).reshape(2)):
        w = int(word)
        out[2 * i], out[2 * i + 1] = float(w >> 32), float(w & 0xFFFFFFFF)
    return out


def spawn_keys(seed: int, *spawn_key: int) -> np.ndarray:
    """A stream key (2 uint64 words) from NumPy's SeedSequence(seed, spawn_key=...)."""
    return np.random.SeedSequence(int(seed), spawn_key=tuple(int(s) for s in spawn_key)) \
        .generate_state(2, np.uint64)


def normal_reference(key: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The same draws as `normal`, computed in NumPy (the tests' independent implementation)."""
    def mix(z: np.ndarray) -> np.ndarray:
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        return z ^ (z >> np.uint64(31))

    k1, k2 = (np.uint64(w) for w in np.asarray(key, dtype=np.uint64).reshape(2))
    with np.errstate(over="ignore"):
        n = np.asarray(n, dtype=np.uint64)

        def unif(m: np.ndarray) -> np.ndarray:
            z = mix(mix(k1 + (m + _ONE) * GAMMA) ^ k2)
            return ((z >> _S12).astype(np.float64) + 0.5) * _INV52

        u1 = unif(n * _TWO)
        u2 = unif(n * _TWO + _ONE)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
