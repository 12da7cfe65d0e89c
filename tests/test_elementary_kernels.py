"""The branch-free kernels of model/elementary (atan, atan2, asin, exp, log, tanh, sqrt, select)
against libm (NumPy) on dense grids over their whole argument range and at the edges, with the
maximum errors their docstrings state; and the proof that they are branch-free: a loop over
lanes of each vectorises (packed instructions in the machine code)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from numba import njit

from quadrobust.lanes import W, lane
from quadrobust.model.elementary import asin, atan, atan2, exp, log, select, sincos_reduced, sqrt, tanh

RNG = np.random.default_rng(20261216)
EDGES = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1.0, -1.0, 5e-324, -5e-324,
                  2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308,
                  0.66, 2.414213562373095, 0.625, -0.625, 44.0, 709.782712893384,
                  -745.1332191019412, 709.79, -745.2, 1.0 - 2.0**-53, -1.0 + 2.0**-53])


def _dense(lo: float, hi: float, n: int = 100_000) -> np.ndarray:
    return np.concatenate([np.linspace(lo, hi, n), RNG.uniform(lo, hi, n)])


def _every_magnitude(n: int = 100_000) -> np.ndarray:
    """Doubles spread over every binade, both signs."""
    m = 10.0 ** RNG.uniform(-323.0, 308.2, n)
    return np.concatenate([m, -m])


def _ulps(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """|got - ref| in units of the last place of ref; 0 where both are the same inf or NaN."""
    same = (got == ref) | (np.isnan(got) & np.isnan(ref))
    with np.errstate(invalid="ignore", over="ignore"):
        err = np.abs(got - ref) / np.spacing(np.abs(ref))
    return np.where(same, 0.0, err)


@njit(cache=False, error_model="numpy")
def _one(kind, x, out):
    for i in range(x.size):
        v = x[i]
        if kind == 0:
            out[i] = atan(v)
        elif kind == 1:
            out[i] = asin(v)
        elif kind == 2:
            out[i] = exp(v)
        elif kind == 3:
            out[i] = log(v)
        elif kind == 4:
            out[i] = tanh(v)
        else:
            out[i] = sqrt(v)


@njit(cache=False, error_model="numpy")
def _atan2(y, x, out):
    for i in range(x.size):
        out[i] = atan2(y[i], x[i])


CASES = {  # kernel: (index in _one, libm reference, argument sets, maximum error in ulp)
    "atan": (0, np.arctan, [_dense(-10.0, 10.0), _every_magnitude()], 1.0),
    "asin": (1, np.arcsin, [_dense(-1.0, 1.0), 1.0 - 10.0 ** RNG.uniform(-16, 0, 50_000),
                            _dense(-3.0, 3.0, 1000)], 2.0),
    "exp": (2, np.exp, [_dense(-745.2, 709.8), _dense(-1.0, 1.0), _every_magnitude()], 2.0),
    "log": (3, np.log, [_every_magnitude(), _dense(0.5, 2.0), _dense(1e-320, 1e-300, 1000)], 1.0),
    "tanh": (4, np.tanh, [_dense(-3.0, 3.0), _dense(-50.0, 50.0), _every_magnitude()], 2.0),
    "sqrt": (5, np.sqrt, [_every_magnitude()], 0.0),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_kernel_within_its_stated_error_of_libm_everywhere(name):
    kind, ref, grids, max_ulp = CASES[name]
    x = np.concatenate([*grids, EDGES])
    out = np.empty_like(x)
    _one(kind, x, out)
    with np.errstate(all="ignore"):
        expected = ref(x)
    err = _ulps(out, expected)
    bad = x[~np.isfinite(err)][:3]
    assert np.all(np.isfinite(err)), f"{name}: a special value differs from libm at {bad}"
    assert err.max() <= max_ulp, f"{name}: {err.max():.2f} ulp at x = {x[np.argmax(err)]!r}"
    zeros = out == 0.0
    assert np.array_equal(np.signbit(out[zeros]), np.signbit(expected[zeros])), "sign of zero"


def test_atan2_within_two_ulp_and_every_special_case_of_c99():
    y = np.concatenate([_dense(-10.0, 10.0), _every_magnitude()[:200_000]])
    x = np.concatenate([RNG.permutation(_dense(-10.0, 10.0)), _every_magnitude()[::-1][:200_000]])
    sy, sx = np.meshgrid(EDGES, EDGES)  # every pair of edge values: zeros, infinities, NaN
    y = np.concatenate([y, sy.ravel()])
    x = np.concatenate([x, sx.ravel()])
    out = np.empty_like(x)
    _atan2(y, x, out)
    expected = np.arctan2(y, x)
    err = _ulps(out, expected)
    bad = ~np.isfinite(err)
    assert not bad.any(), f"special case differs at y, x = {y[bad][:3]}, {x[bad][:3]}"
    assert err.max() <= 2.0
    zeros = out == 0.0
    assert np.array_equal(np.signbit(out[zeros]), np.signbit(expected[zeros]))


@njit(cache=False, error_model="numpy")
def _select_all(c, a, b, out):
    for i in range(a.size):
        out[i] = select(c[i], a[i], b[i])


def test_select_picks_like_a_conditional_and_keeps_nan_and_signed_zero():
    a = np.array([1.0, np.nan, -0.0, np.inf])
    b = np.array([2.0, 3.0, 0.0, -np.inf])
    out = np.empty(4)
    _select_all(np.array([True, True, True, False]), a, b, out)
    assert out[0] == 1.0 and np.isnan(out[1]) and out[2] == 0.0 and np.signbit(out[2])
    assert out[3] == -np.inf


def _lane_loop(f):  # noqa: ANN001, ANN202
    @njit(cache=False, error_model="numpy", _nrt=False)
    def loop(blk, lanes):  # noqa: ANN001, ANN202
        for l in range(lanes):
            v = lane(blk, 0, l)
            v[1] = f(v[0])
    return loop


LANE_KERNELS = {  # name: (kernel, libm reference)
    "atan": (atan, math.atan), "asin": (asin, math.asin), "exp": (exp, math.exp),
    "log": (log, math.log), "tanh": (tanh, math.tanh), "sqrt": (sqrt, math.sqrt),
    "sincos": (lambda x: sincos_reduced(x)[0], math.sin),
    "atan2": (lambda x: atan2(x, 1.5), lambda x: math.atan2(x, 1.5)),
}


@pytest.mark.parametrize("name", sorted(LANE_KERNELS))
def test_a_lane_loop_of_each_kernel_runs_on_packed_vector_instructions(name):
    """No call and no branch: LLVM vectorises the loop over the lanes (packed double
    instructions on 256- or 512-bit registers in the machine code), with the same values."""
    kernel, reference = LANE_KERNELS[name]
    loop = _lane_loop(kernel if hasattr(kernel, "py_func") else njit(inline="always")(kernel))
    blk = np.zeros(2 * W)
    blk[:W] = np.linspace(0.1, 0.9, W)
    loop(blk, W)
    asm = next(iter(loop.inspect_asm().values()))
    assert len(re.findall(r"\bv\w+pd\s[^\n]*%[yz]mm", asm)) >= 2  # load, op, store: packed
    expected = np.array([reference(v) for v in blk[:W]])
    assert np.all(_ulps(blk[W:], expected) <= 2.0)
