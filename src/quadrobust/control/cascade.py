"""Pieces shared by every cascade controller (spec §1.2, §3.5): angle wrapping, the switching
functions, the inversion (v_x, v_y, v_z) -> (u_m, phi_d, theta_d) and the command filter."""

from __future__ import annotations

import math

from numba import njit

from quadrobust.model import layout as L

SWITCH_SIGN = 0
SWITCH_SAT = 1
SWITCH_TANH = 2
SWITCH_NAMES = ("sign", "sat", "tanh")

VZ_CLAMP_RATIO = 0.9  # spec §1.2 safeguard: v_z >= -0.9 g


@njit(cache=True, error_model="numpy", inline="always")
def wrap_angle(a):
    """Wrap to (-pi, pi] (spec §3.5: yaw errors)."""
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


@njit(cache=True, error_model="numpy", inline="always")
def switching(kind, s, width):
    """sign(s) with sign(0) = 0 (Eq. 30); sat(s/width); tanh(s/width) (spec §3.3, §3.4)."""
    if kind == SWITCH_SIGN:
        if s > 0.0:
            return 1.0
        if s < 0.0:
            return -1.0
        return 0.0
    x = s / width
    if kind == SWITCH_SAT:
        return max(-1.0, min(1.0, x))
    return math.tanh(x)


@njit(cache=True, error_model="numpy", inline="always")
def attitude_from_virtual(vx, vy, vz, psi, p):
    """Spec §1.2 (E5, E31): virtual accelerations and the measured yaw -> (u_m, phi_d, theta_d,
    clamped). Exact inversion of Eq. (1b) for psi* = psi; v_z is clamped at -0.9 g."""
    g = p[L.P_GRAVITY]
    m = p[L.P_MASS]
    clamped = False
    if vz < -VZ_CLAMP_RATIO * g:
        vz = -VZ_CLAMP_RATIO * g
        clamped = True
    a = math.sqrt(vx * vx + vy * vy + (vz + g) * (vz + g))
    u_m = m * a
    sp = math.sin(psi)
    cp = math.cos(psi)
    arg = (vx * sp - vy * cp) / a
    arg = max(-1.0, min(1.0, arg))
    phi_d = math.asin(arg)
    theta_d = math.atan2(vx * cp + vy * sp, vz + g)
    return u_m, phi_d, theta_d, clamped


@njit(cache=True, error_model="numpy", inline="always")
def filter_accel(q_d, q_c, dq_c, omega_f, zeta_f):
    """Command filter q_c'' = w_f^2 (q_d - q_c) - 2 zeta_f w_f q_c' (spec §3.5 step 4, E32)."""
    return omega_f * omega_f * (q_d - q_c) - 2.0 * zeta_f * omega_f * dq_c


@njit(cache=True, error_model="numpy", inline="always")
def filter_advance(q_d, q_c, dq_c, omega_f, zeta_f, dt):
    """Advance the command filter over one control period with q_d held (RK4; the filter is
    linear, so this is accurate to O((w_f dt)^5), about 3e-7 for w_f dt = 0.05)."""
    k1q = dq_c
    k1v = filter_accel(q_d, q_c, dq_c, omega_f, zeta_f)
    k2q = dq_c + 0.5 * dt * k1v
    k2v = filter_accel(q_d, q_c + 0.5 * dt * k1q, k2q, omega_f, zeta_f)
    k3q = dq_c + 0.5 * dt * k2v
    k3v = filter_accel(q_d, q_c + 0.5 * dt * k2q, k3q, omega_f, zeta_f)
    k4q = dq_c + dt * k3v
    k4v = filter_accel(q_d, q_c + dt * k3q, k4q, omega_f, zeta_f)
    q_new = q_c + dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
    dq_new = dq_c + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return q_new, dq_new
