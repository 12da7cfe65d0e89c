"""Cascaded PID as PX4 flies it (mc_pos_control and mc_att_control/mc_rate_control).

    v_sp  = v_r + P_pos (r - p)                                  position P (PX4 PositionControl)
    a_sp  = a_r + P_vel (v_sp - v) + I_vel int(v_sp - v) - D_vel dv/dt      velocity PID
    F     = m (a_sp + g e3), tilt of F limited to tilt_max;  f = |F|   (PX4 thrustToAttitude)
    R_sp  from F and the reference yaw, its ZYX yaw exactly psi_r (PX4 bodyzToAttitude)
    q_e   = q^-1 (x) q_sp;  W_sp = 2 P_att sign(q_e,w) q_e,xyz + R^T e3 dpsi_r
                                                       attitude P (Brescianini et al. 2013)
    tau   = J [P_rate (W_sp - W) + I_rate int(W_sp - W) - D_rate dW/dt]      body-rate PID
The derivative terms act on the measurement (no kick on setpoint steps), by the backward
difference over the control period. Anti-windup as PX4's: each integral is clamped to
|I int| <= i_max, and frozen (with antiwindup on) in the step after the controller's own
rotor limits were hit. J is the nominal inertia (PX4's rate loop outputs normalised torque;
here the gains are per unit inertia so that the defaults are those of the bandwidth rule).
Not PX4's: the yaw error is not de-weighted (PX4 blends the full and the reduced attitude with
the weight yaw P / roll P, which equals this law while the two P gains are equal, as in the
defaults), and the velocity D is 0 by default (PX4: 0.2 horizontal, 0 vertical).
"""

from __future__ import annotations

from numba import njit

from quadrobust.control.cascade import nominal_saturated
from quadrobust.control.contract import FLAG_SATURATED, STEP_SIGNATURE
from quadrobust.control.rotations import (
    body_rates,
    desired_rotation_zyx,
    quaternion_error,
    rotation_from_euler,
)
from quadrobust.lanes import lane
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import asin, atan2, select, sincos_reduced, sqrt
from quadrobust.model.lane_block import B

GAINS = Layout("PidGains", [
    ("pos_p", 3), ("vel_p", 3), ("vel_i", 3), ("vel_d", 3),  # x, y, z
    ("att_p", 3), ("rate_p", 3), ("rate_i", 3), ("rate_d", 3),  # body x, y, z (roll, pitch, yaw)
    "vel_i_max", "rate_i_max", "tilt_max", "antiwindup",
])
G = GAINS.at
MEMORY = Layout("PidMemory", ["started", "saturated", ("vel_int", 3), ("rate_int", 3),
                              ("v_prev", 3), ("w_prev", 3), ("wsq", 4)])
M = MEMORY.at
DIAGNOSTICS = ("vsp_x", "vsp_y", "vsp_z", "asp_x", "asp_y", "asp_z", "wsp_p", "wsp_q", "wsp_r",
               "I_vx", "I_vy", "I_vz", "I_p", "I_q", "I_r")


@njit(cache=True, error_model="numpy", inline="always")
def _clamp(x, limit):
    return max(-limit, min(limit, x))


@njit(cache=True, error_model="numpy", inline="always")
def _integrate(mem, at, err, dt, ki, i_max, integrate):
    """The clamped integral |I int| <= i_max (PX4's anti-windup), where integrate and ki > 0;
    held otherwise (a select: no branch)."""
    grown = _clamp(mem[at] + err * dt, i_max / ki)
    mem[at] = select(integrate & (ki > 0.0), grown, mem[at])


@njit(cache=True, error_model="numpy", inline="always")
def _velocity_pid(i, state, ref, gains, mem, dt, integrate, diag):
    """Axis i: position P, then velocity PID (PX4 PositionControl); returns a_sp_i."""
    v_sp = ref[L.R.dr + i] + gains[G.pos_p + i] * (ref[L.R.r + i] - state[L.V.q + i])  # B1
    err = v_sp - state[L.V.dq + i]
    ki = gains[G.vel_i + i]
    _integrate(mem, M.vel_int + i, err, dt, ki, gains[G.vel_i_max], integrate)
    dv = (state[L.V.dq + i] - mem[M.v_prev + i]) / dt
    mem[M.v_prev + i] = state[L.V.dq + i]
    a_sp = (ref[L.R.ddr + i] + gains[G.vel_p + i] * err + ki * mem[M.vel_int + i]
            - gains[G.vel_d + i] * dv)  # B1, PX4 PositionControl
    diag[i] = v_sp
    diag[3 + i] = a_sp
    diag[9 + i] = mem[M.vel_int + i]
    return a_sp


@njit(cache=True, error_model="numpy", inline="always")
def _rate_pid(i, q_i, r2_i, w_i, inertia_i, ref, gains, mem, dt, integrate, u, diag):
    """Body axis i: attitude P on the quaternion error, yaw-rate feed-forward R^T e3 dpsi_r,
    then the body-rate PID (PX4 mc_att_control, mc_rate_control)."""
    w_sp = 2.0 * gains[G.att_p + i] * q_i + r2_i * ref[L.R.dr + 3]  # B3, Brescianini Eq. 18
    err = w_sp - w_i
    ki = gains[G.rate_i + i]
    _integrate(mem, M.rate_int + i, err, dt, ki, gains[G.rate_i_max], integrate)
    dw = (w_i - mem[M.w_prev + i]) / dt
    mem[M.w_prev + i] = w_i
    u[1 + i] = inertia_i * (gains[G.rate_p + i] * err + ki * mem[M.rate_int + i]
                            - gains[G.rate_d + i] * dw)  # B4, PX4 RateControl
    diag[6 + i] = w_sp
    diag[12 + i] = mem[M.rate_int + i]


@njit(cache=True, error_model="numpy", inline="always")
def pid_law(state, ref, mem, gains, nominal, dt, u, cmd, diag):
    """The law (module docstring) on a single run's arrays or a lane's views
    (quadrobust/lanes.py): one body for both, branch-free (selects), so a lane has the single
    run's bits. The axes are written out: a loop indexing tuples compiles to a switch, which
    keeps the loop over the lanes scalar."""
    m = nominal[L.P.mass]
    g = nominal[L.P.gravity]
    phi, theta, psi = state[L.V.q + L.PHI], state[L.V.q + L.THETA], state[L.V.q + L.PSI]
    w0, w1, w2 = body_rates(phi, theta, state[L.V.dq + L.PHI], state[L.V.dq + L.THETA],
                            state[L.V.dq + L.PSI])
    first = mem[M.started] == 0.0  # the derivatives' first samples: no kick
    for i in range(3):
        mem[M.v_prev + i] = select(first, state[L.V.dq + i], mem[M.v_prev + i])
    mem[M.w_prev] = select(first, w0, mem[M.w_prev])
    mem[M.w_prev + 1] = select(first, w1, mem[M.w_prev + 1])
    mem[M.w_prev + 2] = select(first, w2, mem[M.w_prev + 2])
    mem[M.started] = 1.0
    integrate = not ((mem[M.saturated] != 0.0) & (gains[G.antiwindup] != 0.0))
    ax = _velocity_pid(0, state, ref, gains, mem, dt, integrate, diag)
    ay = _velocity_pid(1, state, ref, gains, mem, dt, integrate, diag)
    az = _velocity_pid(2, state, ref, gains, mem, dt, integrate, diag)
    f0, f1, f2 = m * ax, m * ay, m * (az + g)  # B2
    # tilt limit (PX4 limitTilt): keep F's vertical part, shrink the horizontal one
    horiz = sqrt(f0 * f0 + f1 * f1)
    s_tilt, c_tilt = sincos_reduced(gains[G.tilt_max])
    max_h = max(f2, 0.0) * (s_tilt / c_tilt)
    scale = select(horiz > max_h, select(horiz > 0.0, max_h / horiz, 0.0), 1.0)
    f0 = select(horiz > max_h, f0 * scale, f0)
    f1 = select(horiz > max_h, f1 * scale, f1)
    f2 = select((f2 <= 0.0) & (horiz == 0.0), 1e-9, f2)  # free fall asked for: stay level
    r = rotation_from_euler(phi, theta, psi)
    # the collective thrust is |F| (PX4 ControlMath::thrustToAttitude), none for F downward
    up = max(f2, 0.0)
    u[0] = sqrt(f0 * f0 + f1 * f1 + up * up)
    rd = desired_rotation_zyx(f0, f1, max(f2, 1e-9), ref[L.R.r + 3])
    _, qx, qy, qz = quaternion_error(r, rd)  # B3: q_e = q^-1 (x) q_sp, w >= 0
    _rate_pid(0, qx, r[2][0], w0, nominal[L.P.inertia], ref, gains, mem, dt, integrate, u, diag)
    _rate_pid(1, qy, r[2][1], w1, nominal[L.P.inertia + 1], ref, gains, mem, dt, integrate, u,
              diag)
    _rate_pid(2, qz, r[2][2], w2, nominal[L.P.inertia + 2], ref, gains, mem, dt, integrate, u,
              diag)
    cmd[0] = atan2(rd[2][1], rd[2][2])
    cmd[1] = -asin(max(-1.0, min(1.0, rd[2][0])))
    saturated = nominal_saturated(u, nominal, mem[M.wsq : M.wsq + 4])
    mem[M.saturated] = select(saturated, 1.0, 0.0)
    return select(saturated, FLAG_SATURATED, 0)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return pid_law(state, ref, mem, gains, nominal, dt, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    for l in range(lanes):
        pid_law(lane(blk, B.measured, l), lane(blk, B.ref, l), lane(blk, B.memory, l),
                lane(blk, B.gains, l), lane(blk, B.nominal, l), dt, lane(blk, B.u, l),
                lane(blk, B.cmd, l), lane(blk, B.diag, l))
