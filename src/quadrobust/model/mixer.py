"""The "+" rotor mixer, its inverse and the rotor residual speed (spec §1.3, E2, E3).

Rotor 1 at +x (front), 2 at -y (right), 3 at -x (rear), 4 at +y (left); rotors 1 and 3 spin
about +z_b, rotors 2 and 4 about -z_b.
"""

from __future__ import annotations

from numba import njit

from quadrobust.model import layout as L


@njit(cache=True, error_model="numpy", inline="always")
def mixed(omega_sq, p):
    """Forward mix: squared rotor speeds (rad^2/s^2) -> (u_m, u_phi, u_theta, u_psi) (spec
    §1.3); omega_sq an array or a tuple."""
    b = p[L.P.thrust]
    d = p[L.P.drag]
    l = p[L.P.arm]
    return (b * (omega_sq[0] + omega_sq[1] + omega_sq[2] + omega_sq[3]),
            l * b * (omega_sq[3] - omega_sq[1]),
            l * b * (omega_sq[2] - omega_sq[0]),
            d * (-omega_sq[0] + omega_sq[1] - omega_sq[2] + omega_sq[3]))


@njit(cache=True, error_model="numpy", inline="always")
def mix(omega_sq, p, u):
    """mixed() into u = [u_m, u_phi, u_theta, u_psi]."""
    u[0], u[1], u[2], u[3] = mixed(omega_sq, p)


@njit(cache=True, error_model="numpy", inline="always")
def unmix(u, p, omega_sq):
    """Inverse mix (spec §1.3): inputs -> commanded squared rotor speeds (may be negative), with
    the reciprocals 1/(4b), 1/(4d), 1/(2bl) of the parameter vector (model.vehicle.derive)."""
    thrust = u[0] * p[L.P.inv_4b]
    yaw = u[3] * p[L.P.inv_4d]
    roll = u[1] * p[L.P.inv_2bl]
    pitch = u[2] * p[L.P.inv_2bl]
    omega_sq[0] = thrust - pitch - yaw
    omega_sq[1] = thrust - roll + yaw
    omega_sq[2] = thrust + pitch - yaw
    omega_sq[3] = thrust + roll + yaw


@njit(cache=True, error_model="numpy", inline="always")
def residual_speed(omega):
    """varpi = Omega1 - Omega2 + Omega3 - Omega4 (E2)."""
    return omega[0] - omega[1] + omega[2] - omega[3]
