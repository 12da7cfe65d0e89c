"""LQR about hover, designed with python-control from quadrobust's own linearisation.

The design (`design_gain`): the chapter plant linearised at hover for the nominal vehicle the
controller believes in (linear/linearize.py), and K = control.lqr(A, B, Q, R). The weights come
from one rule, the chapter's nominal poles. R = diag(b_i^2) weighs the accelerations b_i u_i
the inputs make; for a double integrator q'' = v the LQR with Q = diag(w^4, 2 w^2), R = 1
places a double pole at -w (the Riccati equation solved by hand). So z gets w = omega_position,
roll and pitch omega_attitude, yaw omega_yaw; x and y, chains through the tilt (x'' = g theta),
take z's weights times (omega_attitude^2 / g)^2, which puts their four poles near the two
double poles (-1.8, -2.5, -8.1, -11.2 for set A; docs/controllers.md). A gain matrix designed
elsewhere (e.g. in python-control by the user) can be given as K.

The law, for the error delta of the Euler view from the reference (position and velocity
errors in the heading frame R_z(psi)^T, so the hover model at psi = 0 holds at every heading):
    phi_ff = (a_x sin psi - a_y cos psi) / g,  theta_ff = (a_x cos psi + a_y sin psi) / g
    delta  = (R_z^T e_p, phi - phi_ff, theta - theta_ff, wrap(psi - psi_r), R_z^T e_v,
              dphi, dtheta, dpsi - dpsi_r)
    u      = (m g + m ddz_r, 0, 0, 0) - K delta,  u_m divided by cos(phi) cos(theta)
with a = (ddx_r, ddy_r) the reference acceleration (the flat-output feedforward).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from quadrobust.control.cascade import wrap_angle
from quadrobust.control.contract import STEP_SIGNATURE
from quadrobust.lanes import lane
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import sincos_reduced
from quadrobust.model.lane_block import B

GAINS = Layout("LqrGains", [("K", 4 * L.N_STATE)])  # K row by row, columns in view order
G = GAINS.at
DIAGNOSTICS = tuple("delta_" + n for n in L.STATE_NAMES)


@njit(cache=True, error_model="numpy", inline="always")
def lqr_law(state, ref, nominal, gains, u, cmd, diag):
    """u = u_hover - K delta (B14, module docstring) on a single run's arrays or a lane's views
    (quadrobust/lanes.py): one body for both, so a lane has the single run's bits."""
    g = nominal[L.P.gravity]
    m = nominal[L.P.mass]
    psi = state[L.V.q + L.PSI]
    sp, cp = sincos_reduced(psi)  # the polynomial forms (model/elementary): no libm call
    ax = ref[L.R.ddr]
    ay = ref[L.R.ddr + 1]
    phi_ff = (ax * sp - ay * cp) / g
    theta_ff = (ax * cp + ay * sp) / g
    ex = state[L.V.q] - ref[L.R.r]
    ey = state[L.V.q + 1] - ref[L.R.r + 1]
    evx = state[L.V.dq] - ref[L.R.dr]
    evy = state[L.V.dq + 1] - ref[L.R.dr + 1]
    diag[L.X] = cp * ex + sp * ey
    diag[L.Y] = -sp * ex + cp * ey
    diag[L.Z] = state[L.V.q + L.Z] - ref[L.R.r + 2]
    diag[L.PHI] = state[L.V.q + L.PHI] - phi_ff
    diag[L.THETA] = state[L.V.q + L.THETA] - theta_ff
    diag[L.PSI] = wrap_angle(psi - ref[L.R.r + 3])
    diag[L.V.dq + L.X] = cp * evx + sp * evy
    diag[L.V.dq + L.Y] = -sp * evx + cp * evy
    diag[L.V.dq + L.Z] = state[L.V.dq + L.Z] - ref[L.R.dr + 2]
    diag[L.V.dq + L.PHI] = state[L.V.dq + L.PHI]
    diag[L.V.dq + L.THETA] = state[L.V.dq + L.THETA]
    diag[L.V.dq + L.PSI] = state[L.V.dq + L.PSI] - ref[L.R.dr + 3]
    for i in range(4):  # a fixed 4 x 12 product: unrolled by the compiler, per lane
        acc = 0.0
        for j in range(L.N_STATE):
            acc += gains[G.K + L.N_STATE * i + j] * diag[j]
        u[i] = -acc
    _, c_phi = sincos_reduced(state[L.V.q + L.PHI])
    _, c_theta = sincos_reduced(state[L.V.q + L.THETA])
    tilt = c_phi * c_theta
    u[0] = (m * (g + ref[L.R.ddr + 2]) + u[0]) / max(tilt, 0.1)
    cmd[0] = phi_ff
    cmd[1] = theta_ff
    return 0


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return lqr_law(state, ref, nominal, gains, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    for l in range(lanes):
        lqr_law(lane(blk, B.measured, l), lane(blk, B.ref, l), lane(blk, B.nominal, l),
                lane(blk, B.gains, l), lane(blk, B.u, l), lane(blk, B.cmd, l),
                lane(blk, B.diag, l))


def weights(b: np.ndarray, omega: np.ndarray, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Q, R of the bandwidth rule (module docstring) for the input gains b = (b_z, b_phi,
    b_theta, b_psi), the bandwidths omega = (position, attitude, attitude, yaw) and g."""
    q_pos = omega**4
    q_vel = 2.0 * omega**2
    lateral = (omega[1] ** 2 / gravity) ** 2  # x, y seen through the tilt: g theta
    q = np.array([q_pos[0] * lateral, q_pos[0] * lateral, q_pos[0], q_pos[1], q_pos[2],
                  q_pos[3], q_vel[0] * lateral, q_vel[0] * lateral, q_vel[0], q_vel[1],
                  q_vel[2], q_vel[3]])
    return np.diag(q), np.diag(b**2)


@lru_cache(maxsize=256)
def _design(nominal: bytes, omega: tuple[float, float, float]) -> np.ndarray:
    """K = control.lqr(A, B, Q, R) for the packed nominal vehicle. python-control is imported
    here, at the first design, not when the controller registers: the import takes about 1 s
    and brings matplotlib.pyplot with it (design-notes 35)."""
    import control

    from quadrobust.linear.linearize import jacobians, trim

    p = np.frombuffer(nominal, dtype=np.float64).copy()
    a, b_mat = jacobians("chapter", p, trim(p, "chapter"))
    b = np.array([b_mat[L.V.dq + L.Z, 0], b_mat[L.V.dq + L.PHI, 1],
                  b_mat[L.V.dq + L.THETA, 2], b_mat[L.V.dq + L.PSI, 3]])
    q, r = weights(b, np.array([omega[0], omega[1], omega[1], omega[2]]), p[L.P.gravity])
    k, _, _ = control.lqr(a, b_mat, q, r)
    return np.ascontiguousarray(k, dtype=np.float64)


def design_gain(nominal: np.ndarray, omega_position: float, omega_attitude: float,
                omega_yaw: float) -> np.ndarray:
    """K (4 x 12) for the packed nominal vehicle and the design bandwidths (rad/s)."""
    return _design(np.ascontiguousarray(nominal, dtype=np.float64).tobytes(),
                   (float(omega_position), float(omega_attitude), float(omega_yaw))).copy()
