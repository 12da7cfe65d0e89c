"""sin and cos, inlined instead of called from libm.

The plant needs sin and cos of phi, theta and psi at every RK stage: twelve libm sincos calls
per control step were about a quarter of its instructions, and each call spills every live
floating-point register. Here:

- `sincos` is plain arithmetic that the compiler inlines: Cody-Waite reduction by pi/2 (two 33-bit
  parts and a tail, as fdlibm's e_rem_pio2.c), then the fdlibm/FreeBSD polynomial kernels
  k_sin.c and k_cos.c on [-pi/4, pi/4]; |x| > 1e5 falls back to libm. Within 0.75 ulp of the
  exact value over the sampled ranges (checked against 120-bit mpmath while writing it;
  tests/test_elementary.py checks it against libm).
- `sincos_near` gives the trigonometry of RK stages 2-4 from that of stage 1 by the
  angle-addition formula: the stages move the angles by h * rate only; beyond |d| = 0.02 it
  falls back to libm.
- `sincos_reduced` and `sincos_near_series` are the same arithmetic without the range checks
  and their libm fallbacks. The engine's RK stages use them and test the ranges themselves:
  a libm call anywhere in the stage code, even on a path never taken, made the compiler keep
  the live values in memory, so out-of-range sub-steps are redone in a separate function
  (engine/kernel.py: _stages_exact), with the same bits wherever the ranges hold.

Both are the same bits on every machine with IEEE double arithmetic, which libm does not
promise across versions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadrobust.model.elementary.bits import rint, select

_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - PIO2_1 - PIO2_2
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
REDUCE_MAX = 1.0e5  # |x| up to which sincos uses its own reduction


@njit(cache=True, error_model="numpy", forceinline=True)
def _kernel_sin(x, y):
    """sin(x + y) for |x + y| <= pi/4, y the tail of the reduced argument (k_sin.c)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@njit(cache=True, error_model="numpy", forceinline=True)
def _kernel_cos(x, y):
    """cos(x + y) for |x + y| <= pi/4 (k_cos.c)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@njit(cache=True, error_model="numpy", forceinline=True)
def sincos_reduced(x):
    """(sin x, cos x) for |x| <= 1e5 (REDUCE_MAX), without the range check: plain arithmetic
    and no call, for the engine's hot loop, which checks the range itself (engine/kernel.py)."""
    # fdlibm's (x c + 1.5 2^52) - 1.5 2^52, the same bits: rint keeps the sign of a zero, the
    # sum gives +0 (and so does rint(.) + 0.0), which keeps sin(-0) = -0
    fn = rint(x * _INV_PIO2) + 0.0
    t = x - fn * _PIO2_1  # exact: PIO2_1 has 33 bits and |fn| < 2^17
    w = fn * _PIO2_2
    hi = t - w
    w = fn * _PIO2_2T - ((t - hi) - w)
    r = hi - w  # (r, y): the reduced argument as a head and a tail
    y = (hi - r) - w
    s = _kernel_sin(r, y)
    c = _kernel_cos(r, y)
    return quadrant(fn, s, c)


@njit(cache=True, error_model="numpy", forceinline=True)
def quadrant(fn, s, c):
    """(sin, cos) of r + fn pi/2 from s = sin r, c = cos r, by selects (no branch): quadrant
    q = fn mod 4 as a float (floor is an instruction); odd q swaps, q >= 2 negates. NaN fn
    leaves (s, c) as they are."""
    q = fn - 4.0 * np.floor(0.25 * fn)  # np: a float (math.floor gives an int)
    odd = (q == 1.0) | (q == 3.0)
    s1 = select(odd, c, s)
    c1 = select(odd, -s, c)
    neg = q >= 2.0
    return select(neg, -s1, s1), select(neg, -c1, c1)


@njit(cache=True, error_model="numpy", forceinline=True)
def sincos(x):
    """(sin x, cos x)."""
    if abs(x) > REDUCE_MAX:
        return math.sin(x), math.cos(x)
    return sincos_reduced(x)


NEAR_MAX = 0.02  # |y - x| up to which sincos_near uses the series (truncation < 1e-19)


@njit(cache=True, error_model="numpy", forceinline=True)
def sincos_near_series(y, x, sx, cx):
    """sincos_near without the range check (valid for |y - x| <= NEAR_MAX)."""
    d = y - x
    z = d * d
    sd = d + d * z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0)))
    e = z * (0.5 + z * (-1.0 / 24.0 + z * (1.0 / 720.0)))  # 1 - cos d
    return sx - sx * e + cx * sd, cx - cx * e - sx * sd


@njit(cache=True, error_model="numpy", forceinline=True)
def sincos_near(y, x, sx, cx):
    """(sin y, cos y) from sx = sin x, cx = cos x of a nearby x, by the angle-addition formula
    with the Taylor series of sin and 1 - cos of d = y - x: the RK stages of one step move the
    angles by h * rate, so stages 2-4 reuse the trigonometry of stage 1. Falls back to libm
    when |d| > 0.02 (a rate above 20 rad/s at h = 1 ms)."""
    if not abs(y - x) <= NEAR_MAX:  # rare: libm, so that the inlined code stays small
        return math.sin(y), math.cos(y)
    return sincos_near_series(y, x, sx, cx)
