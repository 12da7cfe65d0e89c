"""atan, atan2 and asin without branches or calls: Cephes' atan (S. L. Moshier, atan.c, freely
usable) with its three argument ranges chosen by selects, and atan2 and asin built on it.

Every special case of C99 Annex F is a select on the finished value (NaN in, NaN out; signed
zeros; infinities), so each function is straight-line arithmetic that a lane loop vectorises.
Measured maximum errors (tests/test_elementary.py checks them against libm on dense grids and at
the edges; docs/elementary.md gives the method):
    atan   1 ulp      atan2   2 ulp      asin   2 ulp     over every finite double.
"""

from __future__ import annotations

import math

from numba import njit

from quadrobust.model.elementary.bits import select, sqrt

_P0 = -8.750608600031904122785e-01
_P1 = -1.615753718733365076637e01
_P2 = -7.500855792314704667340e01
_P3 = -1.228866684490136173410e02
_P4 = -6.485021904942025371773e01
_Q0 = 2.485846490142306297962e01
_Q1 = 1.650270098316988542046e02
_Q2 = 4.328810604912902668951e02
_Q3 = 4.853903996359136964868e02
_Q4 = 1.945506571482613964425e02
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float(pi/2)
_PIO2 = 1.57079632679489661923
_PIO4 = 7.85398163397448309616e-01
_PI = 3.14159265358979323846


@njit(cache=True, error_model="numpy", forceinline=True)
def atan(t):
    """arctan t (Cephes atan.c): |t| > tan(3 pi/8) reduces by -1/|t| about pi/2, |t| > 0.66 by
    (|t| - 1)/(|t| + 1) about pi/4, then a (4, 5) rational in the square; odd by copysign."""
    x = abs(t)
    big = x > _T3P8
    mid = x > 0.66
    y0 = select(big, _PIO2, select(mid, _PIO4, 0.0))
    more = select(big, _MOREBITS, select(mid, 0.5 * _MOREBITS, 0.0))
    # one division for the three ranges: -1/x, (x - 1)/(x + 1), x/1
    num = select(big, -1.0, select(mid, x - 1.0, x))
    den = select(big, x, select(mid, x + 1.0, 1.0))
    xr = num / den
    z = xr * xr
    p = ((((_P0 * z + _P1) * z + _P2) * z + _P3) * z + _P4) * z
    q = ((((z + _Q0) * z + _Q1) * z + _Q2) * z + _Q3) * z + _Q4
    r = y0 + ((xr * (p / q) + xr) + more)
    return math.copysign(r, t)


@njit(cache=True, error_model="numpy", forceinline=True)
def atan2(y, x):
    """The angle of (x, y) in [-pi, pi] (C99 atan2, special cases included): atan(y/x), plus
    copysign(pi, y) where x < 0 or x is -0; both zero or both infinite by selects."""
    neg_x = math.copysign(1.0, x) < 0.0  # x < 0, and x = -0
    a = atan(y / x)
    a = select(neg_x, a + math.copysign(_PI, y), a)  # a select, not + 0.0: -0 stays -0
    zeros = (x == 0.0) & (y == 0.0)
    a = select(zeros, select(neg_x, math.copysign(_PI, y), math.copysign(0.0, y)), a)
    infs = (abs(x) == math.inf) & (abs(y) == math.inf)
    a = select(infs, math.copysign(select(neg_x, 3.0 * _PIO4, _PIO4), y), a)
    return a


@njit(cache=True, error_model="numpy", forceinline=True)
def asin(a):
    """arcsin a = atan2(a, sqrt((1 - a)(1 + a))): accurate up to |a| = 1 (the product keeps the
    cancellation exact), NaN beyond, odd."""
    return atan2(a, sqrt((1.0 - a) * (1.0 + a)))
