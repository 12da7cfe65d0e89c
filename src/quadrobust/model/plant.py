"""Equations of motion of the chapter's quadrotor, corrected (spec §1.1).

Every channel j has the form  q''_j = f_j(state, varpi) + (input term)_j + d_j  (spec §3.1), so
the known drift f is one function shared by the plant (with the true parameters) and by the
controllers (with their nominal parameters and the previous sample's varpi).

Kernels are pure: parameters `p` (model/layout.py), state, inputs, disturbances and the rotor
residual speed go in as arguments; results are written into the caller's `out` array.
"""

from __future__ import annotations

from numba import njit

from quadrobust.model import layout as L
from quadrobust.model.elementary import sincos


@njit(cache=True, error_model="numpy", inline="always")
def angular_drag(p, rate, k):
    """Quadratic angular drag term k*rate^2 as printed (E4), or k*rate*|rate| (physical);
    written without a branch (p[P_DRAG_PHYSICAL] is 0 or 1)."""
    phys = p[L.P.drag_physical]
    return k * rate * (phys * abs(rate) + (1.0 - phys) * rate)


@njit(cache=True, error_model="numpy", inline="always")
def drift_air(state, wind, omega_r, p, f):
    """Drift f_j of every channel (spec §3.1, Eq. 1a / Eq. 38 rho terms), into f[0:6], with the
    translational drag on the air-relative velocity v - wind (W10; wind a 3-tuple, m/s).

    x, y, z:  f = -(k_d/m) * (velocity - wind)                       (Eq. 1a, rho_X X8, ...)
    phi:      f = a1*dtheta*dpsi - a2*varpi*dtheta - a3*dphi^2      (Eq. 1a, E2, E4)
    theta:    f = b1*dphi*dpsi + b2*varpi*dphi - b3*dtheta^2
    psi:      f = c1*dphi*dtheta - c3*dpsi^2
    The coefficients a1..c3 and k_d/m are the derived entries of p (model.vehicle.derive).
    v - 0.0 is v exactly, so calm air gives the bits of the drift without wind.
    """
    for j in range(3):
        f[j] = -p[L.P.k_d_m + j] * (state[6 + j] - wind[j])
    dphi = state[9]
    dtheta = state[10]
    dpsi = state[11]
    f[3] = p[L.P.a1] * dtheta * dpsi - p[L.P.a2] * omega_r * dtheta \
        - angular_drag(p, dphi, p[L.P.a3])
    f[4] = p[L.P.a1 + 1] * dphi * dpsi + p[L.P.a2 + 1] * omega_r * dphi \
        - angular_drag(p, dtheta, p[L.P.a3 + 1])
    f[5] = p[L.P.a1 + 2] * dphi * dtheta - angular_drag(p, dpsi, p[L.P.a3 + 2])


CALM = (0.0, 0.0, 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def drift(state, omega_r, p, f):
    """The known drift as the controllers model it: the drag of the ground velocity (the wind
    is unknown to them, a disturbance)."""
    drift_air(state, CALM, omega_r, p, f)


@njit(cache=True, error_model="numpy", inline="always")
def input_gain_inverse(p, g):
    """1/g_j of the channel template (spec §3.1), g_j = 1 for the virtual accelerations v_x, v_y,
    v_z and 1/Ixx, 1/Iyy, 1/Izz for the torques: the laws multiply by it."""
    g[0] = 1.0
    g[1] = 1.0
    g[2] = 1.0
    g[3] = p[L.P.inertia]
    g[4] = p[L.P.inertia + 1]
    g[5] = p[L.P.inertia + 2]


@njit(cache=True, error_model="numpy", inline="always")
def derivative(state, u, d, omega_r, p, out, drag_rate, wind):
    """Time derivative of the 12-state (channel order x..psi, then rates) into out[0:12].

    u = [u_m, u_phi, u_theta, u_psi] (N, N m); d = six disturbance accelerations entered as
    accelerations (E1, m/s^2 and rad/s^2); omega_r = varpi = O1 - O2 + O3 - O4 (E2, rad/s);
    drag_rate = k_rd sum_i |Omega_i| / m (1/s), the rotor drag to first order (0: none);
    wind = the air velocity (3-tuple, m/s, W10).
    """
    sphi, cphi = sincos(state[3])
    sth, cth = sincos(state[4])
    spsi, cpsi = sincos(state[5])
    derivative_trig(state, u, d, omega_r, p, out, sphi, cphi, sth, cth, spsi, cpsi, drag_rate,
                    wind)


@njit(cache=True, error_model="numpy", inline="always")
def rotor_drag_rate(rotors, p):
    """k_rd sum_i |Omega_i| / m: the rotor drag (RotorPy's H force, model/plants/rigid_body.py)
    to first order in the tilt, a linear drag on the horizontal velocity."""
    return p[L.P.rotor_drag] * (abs(rotors[0]) + abs(rotors[1]) + abs(rotors[2])
                                + abs(rotors[3])) * p[L.P.inv_mass]


@njit(cache=True, error_model="numpy", inline="always")
def derivative_trig(state, u, d, omega_r, p, out, sphi, cphi, sth, cth, spsi, cpsi,
                    drag_rate, wind):
    """derivative() with the sines and cosines of phi, theta, psi given by the caller (the RK
    stages reuse them, model/elementary.py)."""
    for j in range(6):
        out[j] = state[6 + j]
    drift_air(state, wind, omega_r, p, out[6:])
    a = u[0] * p[L.P.inv_mass]
    # Eq. (1a)/(38) with E1: R e3 u_m/m + d (d is an acceleration, not divided by m)
    out[6] += (cphi * sth * cpsi + sphi * spsi) * a + d[0]
    out[7] += (cphi * sth * spsi - sphi * cpsi) * a + d[1]
    out[8] += cphi * cth * a - p[L.P.gravity] + d[2]
    # rotor drag of the air-relative velocity, world-horizontal (0 for the chapter's sets)
    out[6] -= drag_rate * (state[6] - wind[0])
    out[7] -= drag_rate * (state[7] - wind[1])
    out[9] += u[1] * p[L.P.inv_inertia] + d[3]
    out[10] += u[2] * p[L.P.inv_inertia + 1] + d[4]
    out[11] += u[3] * p[L.P.inv_inertia + 2] + d[5]
