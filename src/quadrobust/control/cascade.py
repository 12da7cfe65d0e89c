"""Pieces shared by every cascade controller (spec §1.2, §3.5): angle wrapping, the switching
functions, the inversion (v_x, v_y, v_z) -> (u_m, phi_d, theta_d) and the command filter."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import overload

from quadrobust.lanes import LaneViewType
from quadrobust.model import layout as L
from quadrobust.model.elementary import (
    asin,
    atan2,
    select,
    sincos_reduced,
    sqrt,
    tanh,
    tanh_branching,
)
from quadrobust.model.mixer import unmix

SWITCH_SIGN = 0
SWITCH_SAT = 1
SWITCH_TANH = 2
SWITCH_NAMES = ("sign", "sat", "tanh")

VZ_CLAMP_RATIO = 0.9  # spec §1.2 safeguard: v_z >= -0.9 g


@njit(cache=True, error_model="numpy", inline="always")
def wrap_angle(a):
    """Wrap to (-pi, pi] (spec §3.5: yaw errors)."""
    return a - 2.0 * math.pi * np.ceil((a - math.pi) / (2.0 * math.pi))  # np: a float, not an int


@njit(cache=True, error_model="numpy", inline="always")
def switching(kind, s, inv_width):
    """sign(s) with sign(0) = 0 (Eq. 30); sat(s/width); tanh(s/width) (spec §3.3, §3.4), with
    inv_width = 1/width precomputed by the packer."""
    x = s * inv_width
    sign = select(s > 0.0, 1.0, select(s < 0.0, -1.0, 0.0))
    sat = max(-1.0, min(1.0, x))
    smooth = tanh(x)  # Cephes' form (model/elementary): all three evaluated, one selected
    return select(kind == SWITCH_SIGN, sign, select(kind == SWITCH_SAT, sat, smooth))


@njit(cache=True, error_model="numpy", inline="always")
def switching_branching(kind, s, inv_width):
    """switching() with branches: the same values, without evaluating the forms it does not
    return (a sign law computes no tanh). For scalar code; a loop over lanes needs switching()."""
    if kind == SWITCH_SIGN:
        return select(s > 0.0, 1.0, select(s < 0.0, -1.0, 0.0))
    x = s * inv_width
    if kind == SWITCH_SAT:
        return max(-1.0, min(1.0, x))
    return tanh_branching(x)


def is_lane_view(x):  # noqa: ANN001, ANN201
    """True where x is a lane view (quadrobust.lanes), a constant the compiler folds."""
    raise NotImplementedError("compiled only")


@overload(is_lane_view, jit_options={"error_model": "numpy"})
def _is_lane_view(x):  # noqa: ANN001, ANN202
    if isinstance(x, LaneViewType):
        return lambda x: True
    return lambda x: False


@njit(cache=True, error_model="numpy", inline="always")
def switching_for(like, kind, s, inv_width):
    """The switching function for a law's step: switching() where `like` (the law's gains) is
    a lane view (engine/lanes.py), switching_branching() on a single run's arrays. Inlined
    where it is called, so a constant kind (control/chapter.py: cascade_lanes_switched) leaves
    only its own form in the compiled loop."""
    if is_lane_view(like):
        return switching(kind, s, inv_width)
    return switching_branching(kind, s, inv_width)


@njit(cache=True, error_model="numpy", inline="always")
def attitude_from_virtual(vx, vy, vz, psi, p):
    """Spec §1.2 (E5, E31): virtual accelerations and the measured yaw -> (u_m, phi_d, theta_d,
    clamped). Exact inversion of Eq. (1b) for psi* = psi; v_z is clamped at -0.9 g."""
    g = p[L.P.gravity]
    m = p[L.P.mass]
    clamped = vz < -VZ_CLAMP_RATIO * g
    vz = select(clamped, -VZ_CLAMP_RATIO * g, vz)
    a = sqrt(vx * vx + vy * vy + (vz + g) * (vz + g))
    u_m = m * a
    sp, cp = sincos_reduced(psi)  # the polynomial forms (model/elementary): no libm call
    arg = (vx * sp - vy * cp) / a
    arg = max(-1.0, min(1.0, arg))
    phi_d = asin(arg)
    theta_d = atan2(vx * cp + vy * sp, vz + g)
    return u_m, phi_d, theta_d, clamped


@njit(cache=True, error_model="numpy", inline="always")
def filter_accel(q_d, q_c, dq_c, omega_f, zeta_f):
    """Command filter q_c'' = w_f^2 (q_d - q_c) - 2 zeta_f w_f q_c' (spec §3.5 step 4, E32)."""
    return omega_f * omega_f * (q_d - q_c) - 2.0 * zeta_f * omega_f * dq_c


@njit(cache=True, error_model="numpy", inline="always")
def filter_discretise(omega_f, zeta_f, dt, out):
    """Exact zero-order-hold discretisation of the command filter over one control period:
    x+ = Phi x + Gamma q_d for x = (q_c, q_c'), A = [[0, 1], [-w^2, -2 zeta w]], B = [0, w^2].
    Phi = exp(A dt) and Gamma = sum A^k dt^(k+1)/(k+1)! B by their series (24 terms: exact to
    double precision for w dt up to about 2). out = [Phi00, Phi01, Phi10, Phi11, G0, G1]."""
    a10 = -omega_f * omega_f
    a11 = -2.0 * zeta_f * omega_f
    # term = A^k dt^k / k!  (2x2), accumulate Phi = sum term, Psi = sum term dt/(k+1)
    t00, t01, t10, t11 = 1.0, 0.0, 0.0, 1.0
    p00, p01, p10, p11 = 1.0, 0.0, 0.0, 1.0
    s00, s01, s10, s11 = dt, 0.0, 0.0, dt
    for k in range(1, 25):
        n00 = (t01 * a10) * dt / k
        n01 = (t00 + t01 * a11) * dt / k
        n10 = (t11 * a10) * dt / k
        n11 = (t10 + t11 * a11) * dt / k
        t00, t01, t10, t11 = n00, n01, n10, n11
        p00 += t00
        p01 += t01
        p10 += t10
        p11 += t11
        s00 += t00 * dt / (k + 1)
        s01 += t01 * dt / (k + 1)
        s10 += t10 * dt / (k + 1)
        s11 += t11 * dt / (k + 1)
    w2 = omega_f * omega_f
    out[0] = p00
    out[1] = p01
    out[2] = p10
    out[3] = p11
    out[4] = s01 * w2  # Gamma = Psi B, B = (0, w^2)
    out[5] = s11 * w2


@njit(cache=True, error_model="numpy", inline="always")
def nominal_saturated(u, nominal, wsq):
    """True when the inputs u ask the controller's own (nominal) rotors for a speed outside
    [omega_min, omega_max] (only where its limits are on); wsq receives the squared speeds."""
    unmix(u, nominal, wsq)
    lo = nominal[L.P.omega_min]
    hi = nominal[L.P.omega_max]
    out = False
    for i in range(4):
        out = out | (wsq[i] > hi * hi) | (wsq[i] < lo * lo)
    out = out & (nominal[L.P.limits_on] != 0.0)
    return out
