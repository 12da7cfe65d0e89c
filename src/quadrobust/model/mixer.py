"""The "+" rotor mixer, its inverse and the rotor residual speed (spec §1.3, E2, E3).

Rotor 1 at +x (front), 2 at -y (right), 3 at -x (rear), 4 at +y (left); rotors 1 and 3 spin
about +z_b, rotors 2 and 4 about -z_b.
"""

from __future__ import annotations

import math

from numba import njit

from quadrobust.model import layout as L


@njit(cache=True, error_model="numpy", inline="always")
def mix(omega_sq, p, u):
    """Forward mix: squared rotor speeds (rad^2/s^2) -> u = [u_m, u_phi, u_theta, u_psi]."""
    b = p[L.P_THRUST]
    d = p[L.P_DRAG]
    l = p[L.P_ARM]
    u[0] = b * (omega_sq[0] + omega_sq[1] + omega_sq[2] + omega_sq[3])
    u[1] = l * b * (omega_sq[3] - omega_sq[1])
    u[2] = l * b * (omega_sq[2] - omega_sq[0])
    u[3] = d * (-omega_sq[0] + omega_sq[1] - omega_sq[2] + omega_sq[3])


@njit(cache=True, error_model="numpy", inline="always")
def unmix(u, p, omega_sq):
    """Inverse mix (spec §1.3): inputs -> commanded squared rotor speeds (may be negative), with
    the reciprocals 1/(4b), 1/(4d), 1/(2bl) of the parameter vector (model.vehicle.derive)."""
    thrust = u[0] * p[L.P_INV_4B]
    yaw = u[3] * p[L.P_INV_4D]
    roll = u[1] * p[L.P_INV_2BL]
    pitch = u[2] * p[L.P_INV_2BL]
    omega_sq[0] = thrust - pitch - yaw
    omega_sq[1] = thrust - roll + yaw
    omega_sq[2] = thrust + pitch - yaw
    omega_sq[3] = thrust + roll + yaw


@njit(cache=True, error_model="numpy", inline="always")
def residual_speed(omega):
    """varpi = Omega1 - Omega2 + Omega3 - Omega4 (E2)."""
    return omega[0] - omega[1] + omega[2] - omega[3]


@njit(cache=True, error_model="numpy", inline="always")
def actuate(u_cmd, p, omega_sq, omega, u_applied, scratch):
    """Commanded inputs -> rotor speeds, applied inputs and varpi; returns (varpi, saturated).

    Without limits the commanded inputs are applied unmodified and Omega_i = sqrt(max(Omega_i^2,
    0)) serves only to evaluate varpi (spec §1.3). With limits on (p[P_LIMITS_ON]), Omega_i is
    clipped to [omega_min, omega_max] and the applied inputs are the forward mix of the clipped
    speeds (spec §3.5 step 6); `scratch` is a 4-array of work space. `omega_sq` keeps the
    commanded squares (feasibility metrics).
    """
    unmix(u_cmd, p, omega_sq)
    limited = p[L.P_LIMITS_ON] != 0.0
    lo = p[L.P_OMEGA_MIN]
    hi = p[L.P_OMEGA_MAX]
    saturated = False
    for i in range(4):
        w = math.sqrt(omega_sq[i]) if omega_sq[i] > 0.0 else 0.0
        if limited:
            if w > hi:
                w = hi
                saturated = True
            elif w < lo or omega_sq[i] < lo * lo:
                w = lo
                saturated = True
        omega[i] = w
    if limited:
        for i in range(4):
            scratch[i] = omega[i] * omega[i]
        mix(scratch, p, u_applied)
    else:
        for i in range(4):
            u_applied[i] = u_cmd[i]
    return residual_speed(omega), saturated
