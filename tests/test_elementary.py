"""The inlined sin/cos and tanh of model/elementary.py against libm (NumPy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from quadrobust.model.elementary import sincos, sincos_near, tanh
from quadrobust.model.elementary.bits import rint

EPS = 2.0**-53  # unit roundoff


@njit(cache=False)
def _sincos_all(x, s, c):
    for i in range(x.size):
        s[i], c[i] = sincos(x[i])


@njit(cache=False)
def _near_all(y, x, s, c):
    for i in range(x.size):
        sx, cx = sincos(x[i])
        s[i], c[i] = sincos_near(y[i], x[i], sx, cx)


def _run(f, *args):
    s = np.empty_like(args[0])
    c = np.empty_like(args[0])
    f(*args, s, c)
    return s, c


@pytest.mark.parametrize("half_width", [1e-6, 1.0, 4.0, 1e3, 1e5])
def test_sincos_matches_libm_within_an_ulp_or_two(half_width):
    x = np.random.default_rng(0).uniform(-half_width, half_width, 20_000)
    x = np.concatenate([x, [0.0, math.pi / 4, math.pi / 2, math.pi, -3 * math.pi / 4]])
    s, c = _run(_sincos_all, x)
    # both are within 1 ulp of the exact value (ours measured 0.75 ulp against 120-bit mpmath)
    assert np.all(np.abs(s - np.sin(x)) <= 2 * np.spacing(np.abs(np.sin(x))))
    assert np.all(np.abs(c - np.cos(x)) <= 2 * np.spacing(np.abs(np.cos(x))))


@njit(cache=False, error_model="numpy")
def _rounded(x, out):
    for i in range(x.size):
        out[i] = rint(x[i]) + 0.0


def test_rint_is_the_round_to_even_sum_bit_for_bit():
    """sincos's reduction rounds by rint(.) + 0.0: the bits of fdlibm's (x + 1.5 2^52) -
    1.5 2^52 (ties to even, +0 for a zero), for |x| < 2^51, zeros and ties included."""
    rng = np.random.default_rng(4)
    x = np.concatenate([rng.uniform(-1e5, 1e5, 100_000), np.arange(-8.0, 8.0, 0.25),
                        [0.0, -0.0, -0.3, 0.3, 2.0**50 - 0.5, -(2.0**50) + 0.5]])
    magic = 6755399441055744.0
    expected = (x + magic) - magic
    got = np.empty_like(x)
    _rounded(x, got)
    assert np.array_equal(got.view(np.int64), expected.view(np.int64))


def test_sincos_special_values():
    s, c = _run(_sincos_all, np.array([np.nan, np.inf, -np.inf, 1e300, -0.0]))
    assert np.all(np.isnan(s[:3])) and np.all(np.isnan(c[:3]))
    assert s[3] == math.sin(1e300) and c[3] == math.cos(1e300)  # libm fallback beyond 1e5
    assert s[4] == 0.0 and math.copysign(1.0, s[4]) == -1.0 and c[4] == 1.0  # sin(-0) = -0


@pytest.mark.parametrize("offset", [1e-9, 1e-4, 0.02, 0.5])
def test_sincos_near_matches_libm_in_absolute_terms(offset):
    """The angle-addition form is accurate to 2 units of roundoff in absolute terms (its relative
    error grows only where the value itself is near zero); past |d| = 0.02 it calls sincos."""
    rng = np.random.default_rng(1)
    x = rng.uniform(-4.0, 4.0, 20_000)
    y = x + rng.uniform(-offset, offset, x.size)
    s, c = _run(_near_all, y, x)
    assert np.max(np.abs(s - np.sin(y))) <= 4 * EPS
    assert np.max(np.abs(c - np.cos(y))) <= 4 * EPS


def test_sincos_near_at_zero_offset_returns_the_inputs():
    x = np.random.default_rng(2).uniform(-4.0, 4.0, 1000)
    s, c = _run(_near_all, x.copy(), x)
    s0, c0 = _run(_sincos_all, x)
    assert np.array_equal(s, s0) and np.array_equal(c, c0)


@njit(cache=False)
def _tanh_all(x, out):
    for i in range(x.size):
        out[i] = tanh(x[i])


@pytest.mark.parametrize("half_width", [1e-8, 0.625, 1.0, 5.0, 30.0])
def test_tanh_matches_libm_within_two_ulp(half_width):
    """Cephes' rational below 0.625 and 1 - 2/(exp(2|x|) + 1) above (1.3 ulp from the exact value
    measured against 120-bit mpmath while writing it)."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-half_width, half_width, 20_000), [0.625, -0.625, 44.0, 45.0]])
    out = np.empty_like(x)
    _tanh_all(x, out)
    ref = np.tanh(x)
    assert np.all(np.abs(out - ref) <= 2 * np.spacing(np.abs(ref)))


def test_tanh_special_values():
    x = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -1e-300, 1e300])
    out = np.empty_like(x)
    _tanh_all(x, out)
    assert out[0] == 0.0 and not np.signbit(out[0]) and out[1] == 0.0 and np.signbit(out[1])
    assert out[2] == 1.0 and out[3] == -1.0 and np.isnan(out[4])
    assert out[5] == 5e-324 and out[6] == -1e-300 and out[7] == 1.0

