"""The geometric tracking controller on SE(3) of Lee, Leok and McClamroch (2010), in the form
RotorPy and the other simulators of the field fly it (z up, gains per unit mass and inertia).

    e_x = x - x_d,  e_v = v - v_d
    F   = m (-k_x e_x - k_v e_v + g e3 + a_d)                  (Lee et al. 2010, Eq. 15, z up)
    f   = F . R e3                                              (Eq. 15)
    R_d = [b1d, b2d, b3d], b3d = F/|F|, b1d from the yaw      (Sec. IV; rotations.py)
    e_R = 1/2 vee(R_d^T R - R^T R_d),  e_W = W - R^T R_d W_d    (Eqs. 10-11)
    M   = J (-k_R e_R - k_W e_W) + W x J W                      (Eq. 16 without the W_d-dot
                                                                 terms, RotorPy's form)
with W_d = (0, 0, dpsi_d) (RotorPy; the feed-forward of the yaw rate only). The attitude error
lives on SO(3) and is defined for every rotation below 180 degrees, unlike the Euler-angle laws
of the cascade; Lee et al. prove the attitude mode's convergence for Psi < 2 with a bound on
e_W (and the position mode for Psi < 1). In our runs it recovers from 150 degrees of roll. The body rates
W come from the Euler view (rotations.body_rates). Where F . R e3 < 0 (a vehicle upside down)
the thrust is set to 0, not negative: rotors do not reverse, and the torques stay available.
"""

from __future__ import annotations

from numba import njit

from quadrobust.control.cascade import nominal_saturated
from quadrobust.control.contract import FLAG_SATURATED, STEP_SIGNATURE
from quadrobust.control.rotations import (
    attitude_error,
    body_rates,
    desired_rotation,
    rotation_from_euler,
)
from quadrobust.lanes import lane
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import asin, atan2, select
from quadrobust.model.lane_block import B

GAINS = Layout("Se3Gains", [("k_x", ("k_x", "k_y", "k_z")), ("k_v", ("k_vx", "k_vy", "k_vz")),
                            ("k_R", ("k_Rx", "k_Ry", "k_Rz")),
                            ("k_W", ("k_Wx", "k_Wy", "k_Wz"))])
G = GAINS.at
MEMORY = Layout("Se3Memory", [("wsq", 4)])
M = MEMORY.at
DIAGNOSTICS = ("e_Rx", "e_Ry", "e_Rz", "e_Wx", "e_Wy", "e_Wz", "thrust_f")


@njit(cache=True, error_model="numpy", inline="always")
def _force(i, state, ref, gains, m, g):
    """Axis i of F = m (-k_x e_x - k_v e_v + g e3 + a_d) (Lee et al. 2010, Eq. 15, z up); g is
    the axis' part of g e3."""
    return m * (-gains[G.k_x + i] * (state[L.V.q + i] - ref[L.R.r + i])
                - gains[G.k_v + i] * (state[L.V.dq + i] - ref[L.R.dr + i]) + g + ref[L.R.ddr + i])


@njit(cache=True, error_model="numpy", inline="always")
def _moment(i, w_i, r, c0, c1, c2, e_r_i, inertia_i, gyro_i, gains, u, diag):
    """Body axis i of M = J (-k_R e_R - k_W e_W) + W x J W (Eq. 16, RotorPy's form), with
    e_W = W - R^T R_d W_d (Eq. 11) and R^T R_d W_d = R^T (c0, c1, c2)."""
    e_w = w_i - (r[0][i] * c0 + r[1][i] * c1 + r[2][i] * c2)
    u[1 + i] = inertia_i * (-gains[G.k_R + i] * e_r_i - gains[G.k_W + i] * e_w) + gyro_i
    diag[i] = e_r_i
    diag[3 + i] = e_w


@njit(cache=True, error_model="numpy", inline="always")
def se3_law(state, ref, mem, gains, nominal, u, cmd, diag):
    """The law (module docstring) on a single run's arrays or a lane's views
    (quadrobust/lanes.py): one body for both, branch-free, so a lane has the single run's bits."""
    m = nominal[L.P.mass]
    g = nominal[L.P.gravity]
    f0 = _force(0, state, ref, gains, m, 0.0)
    f1 = _force(1, state, ref, gains, m, 0.0)
    f2 = _force(2, state, ref, gains, m, g)
    phi, theta, psi = state[L.V.q + L.PHI], state[L.V.q + L.THETA], state[L.V.q + L.PSI]
    r = rotation_from_euler(phi, theta, psi)
    # f = F . R e3 (Eq. 15), at least 0: rotors do not reverse, and with all four at their
    # minimum the vehicle could not turn (as PX4 and RotorPy bound the collective thrust)
    u[0] = max(f0 * r[0][2] + f1 * r[1][2] + f2 * r[2][2], 0.0)
    # no direction to aim at: keep the vehicle level
    f2 = select(f0 * f0 + f1 * f1 + f2 * f2 == 0.0, 1e-9, f2)
    rd = desired_rotation(f0, f1, f2, ref[L.R.r + 3])
    e_r = attitude_error(r, rd)  # Eq. 10
    w = body_rates(phi, theta, state[L.V.dq + L.PHI], state[L.V.dq + L.THETA],
                   state[L.V.dq + L.PSI])
    # W_d = (0, 0, dpsi_d): R^T R_d W_d = dpsi_d R^T b3d  (Eq. 11)
    wz_d = ref[L.R.dr + 3]
    c0, c1, c2 = rd[0][2] * wz_d, rd[1][2] * wz_d, rd[2][2] * wz_d
    ixx, iyy, izz = nominal[L.P.inertia], nominal[L.P.inertia + 1], nominal[L.P.inertia + 2]
    jw0, jw1, jw2 = ixx * w[0], iyy * w[1], izz * w[2]
    # the axes written out: a loop indexing tuples compiles to a switch (a scalar lane loop)
    _moment(0, w[0], r, c0, c1, c2, e_r[0], ixx, w[1] * jw2 - w[2] * jw1, gains, u, diag)
    _moment(1, w[1], r, c0, c1, c2, e_r[1], iyy, w[2] * jw0 - w[0] * jw2, gains, u, diag)
    _moment(2, w[2], r, c0, c1, c2, e_r[2], izz, w[0] * jw1 - w[1] * jw0, gains, u, diag)
    diag[6] = u[0]
    cmd[0] = atan2(rd[2][1], rd[2][2])  # the Euler angles of R_d, for the logs
    cmd[1] = -asin(max(-1.0, min(1.0, rd[2][0])))
    return select(nominal_saturated(u, nominal, mem[M.wsq : M.wsq + 4]), FLAG_SATURATED, 0)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return se3_law(state, ref, mem, gains, nominal, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    for l in range(lanes):
        se3_law(lane(blk, B.measured, l), lane(blk, B.ref, l), lane(blk, B.memory, l),
                lane(blk, B.gains, l), lane(blk, B.nominal, l), lane(blk, B.u, l),
                lane(blk, B.cmd, l), lane(blk, B.diag, l))
