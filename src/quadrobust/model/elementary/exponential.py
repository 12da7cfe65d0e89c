"""exp, log and tanh without branches or calls.

- `exp`: Cephes' exp.c (S. L. Moshier): n = round(x log2 e), a two-part Cody-Waite reduction by
  ln 2, the (2, 3) Pade form 1 + 2 r P(r^2) / (Q(r^2) - r P(r^2)), then 2^n as two exact powers
  of two (so results down into the subnormals are one rounding of the exact value), with
  overflow, underflow and NaN by selects.
- `log`: fdlibm's e_log.c (Sun Microsystems, freely usable): the exponent and the mantissa in
  [sqrt(2)/2, sqrt(2)) from the bits, s = f/(2 + f), a degree-14 polynomial in s, its two forms
  chosen by a select; subnormals scaled by 2^54 first; 0, negatives, inf and NaN by selects.
- `tanh`: Cephes' form (S. L. Moshier; also Go's math.Tanh): a (2, 3) rational in x^2 below
  |x| = 0.625, 1 - 2/(exp(2|x|) + 1) above, with exp's Pade division folded into that one; both
  forms evaluated as a + n/d, their parts selected, one division (three in the plain forms).

Measured maximum errors (tests/test_elementary.py checks them against libm on dense grids and at
the edges; docs/elementary.md gives the method): exp 1 ulp, log 1 ulp, tanh 2 ulp.
"""

from __future__ import annotations

import math

from numba import njit

from quadrobust.model.elementary.bits import bits_of, float_of, pow2, select

_EP0 = 1.26177193074810590878e-4
_EP1 = 3.02994407707441961300e-2
_EP2 = 9.99999999999999999910e-1
_EQ0 = 3.00198505138664455042e-6
_EQ1 = 2.52448340349684104192e-3
_EQ2 = 2.27265548208155028766e-1
_EQ3 = 2.00000000000000000009e0
_C1 = 6.93145751953125e-1  # ln 2 in two parts (Cody-Waite)
_C2 = 1.42860682030941723212e-6
_LOG2E = 1.4426950408889634073599
EXP_MAX = 7.09782712893383996843e2  # above: inf
EXP_MIN = -7.451332191019412076235e2  # below: 0 (the smallest subnormal is 2^-1074)


@njit(cache=True, error_model="numpy", forceinline=True)
def _reduced_pade(x):
    """exp's steps before its division, shared with tanh: fn = round(x log2 e) (a float), the
    two-part Cody-Waite reduction r = x - fn ln 2, and the Pade parts px = r P(r^2) and
    qx = Q(r^2), so that e^r = (qx + px) / (qx - px)."""
    fn = math.floor(_LOG2E * x + 0.5)
    r = (x - fn * _C1) - fn * _C2
    rr = r * r
    px = r * ((_EP0 * rr + _EP1) * rr + _EP2)
    qx = ((_EQ0 * rr + _EQ1) * rr + _EQ2) * rr + _EQ3
    return fn, px, qx


@njit(cache=True, error_model="numpy", forceinline=True)
def exp(x):
    """e^x over every double: inf above EXP_MAX, 0 below EXP_MIN, NaN for NaN."""
    inside = (x >= EXP_MIN) & (x <= EXP_MAX)  # false for NaN
    xc = select(inside, x, 0.0)
    fn, px, qx = _reduced_pade(xc)
    e = 1.0 + 2.0 * (px / (qx - px))
    n = int(fn)
    n1 = n >> 1  # two exact factors: 2^n itself may be out of the normal range
    e = (e * pow2(n1)) * pow2(n - n1)
    out = select(inside, e, select(x > EXP_MAX, math.inf, 0.0))
    return select(x == x, out, x)


_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_TWO54 = 1.80143985094819840000e16
_LOW = 0xFFFFFFFF


@njit(cache=True, error_model="numpy", forceinline=True)
def log(x):
    """ln x over every double: -inf at +-0, NaN below 0 and for NaN, inf at inf."""
    sub = x < 2.2250738585072014e-308  # subnormal (or zero, or negative): scale first
    xs = select(sub, x * _TWO54, x)
    k = select(sub, -54, 0)
    bits = bits_of(xs)
    hx = bits >> 32
    k += (hx >> 20) - 1023
    hx &= 0x000FFFFF
    i = (hx + 0x95F64) & 0x100000
    m = float_of(((hx | (i ^ 0x3FF00000)) << 32) | (bits & _LOW))  # in [sqrt2/2, sqrt2)
    k += i >> 20
    f = m - 1.0
    s = f / (2.0 + f)
    dk = float(k)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    r = t2 + t1
    hfsq = 0.5 * f * f
    far = ((hx - 0x6147A) | (0x6B851 - hx)) > 0
    v = select(far, dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f),
               dk * _LN2_HI - ((s * (f - r) - dk * _LN2_LO) - f))
    v = select(x < math.inf, v, x)  # inf and NaN
    v = select(x == 0.0, -math.inf, v)
    return select(x < 0.0, math.nan, v)


_TANH_P0 = -9.64399179425052238628e-1
_TANH_P1 = -9.92877231001918586564e1
_TANH_P2 = -1.61468768441708447952e3
_TANH_Q0 = 1.12811678491632931402e2
_TANH_Q1 = 2.23548839060100448583e3
_TANH_Q2 = 4.84406305325125486048e3
_TANH_ONE = 44.0  # beyond, tanh x = 1 to double precision


@njit(cache=True, error_model="numpy", forceinline=True)
def _tanh_small(ax):
    """tanh |x| = a + n/d for |x| < 0.625: the (2, 3) rational in x^2, |x| + |x| P/Q."""
    s = ax * ax
    p = ((_TANH_P0 * s + _TANH_P1) * s + _TANH_P2) * s
    q = ((s + _TANH_Q0) * s + _TANH_Q1) * s + _TANH_Q2
    return ax, ax * p, q


@njit(cache=True, error_model="numpy", forceinline=True)
def _tanh_large(ax):
    """tanh |x| = a + n/d for 0.625 <= |x| <= _TANH_ONE: 1 - 2/(e^(2|x|) + 1) with exp's own
    steps (n, r, the Pade form) and its division folded into this one: e^(2|x|) =
    2^n (Q + rP)/(Q - rP), so tanh |x| = 1 - 2 (Q - rP) / (2^n (Q + rP) + (Q - rP))."""
    y = 2.0 * select(ax <= _TANH_ONE, ax, _TANH_ONE)  # NaN too: fn stays an integer
    fn, px, qx = _reduced_pade(y)
    below = qx - px
    return 1.0, -2.0 * below, pow2(int(fn)) * (qx + px) + below  # 2^n normal: n <= 127


@njit(cache=True, error_model="numpy", forceinline=True)
def tanh(x):
    """tanh x: odd (the sign of zero included), +-1 at +-inf, NaN for NaN. Both forms are
    evaluated and their parts selected, then one division (no branch: for loops over lanes)."""
    ax = abs(x)
    small = ax < 0.625
    a_s, n_s, d_s = _tanh_small(ax)
    a_l, n_l, d_l = _tanh_large(ax)
    z = select(small, a_s, a_l) + select(small, n_s, n_l) / select(small, d_s, d_l)
    z = select(ax > _TANH_ONE, 1.0, z)
    return select(x == x, math.copysign(z, x), x)


@njit(cache=True, error_model="numpy", forceinline=True)
def tanh_branching(x):
    """tanh with a branch between the two forms: the same bits as `tanh` (the same arithmetic
    on the chosen form), about half the work in scalar code, where the branch is cheap."""
    ax = abs(x)
    if x != x:
        return x
    if ax > _TANH_ONE:
        return math.copysign(1.0, x)
    if ax < 0.625:
        a, n, d = _tanh_small(ax)
    else:
        a, n, d = _tanh_large(ax)
    return math.copysign(a + n / d, x)
