"""The rigid-body quadrotor: Newton-Euler dynamics with a unit quaternion and body rates.

State: position and velocity (world frame, z up), the attitude as a unit quaternion
q = (qw, qx, qy, qz) (Hamilton, body to world), the body rates omega = (p, q, r), and the four
rotor speeds. With the "+" rotor layout of model/mixer.py (rotor i at r_i = l (1,0,0),
l (0,-1,0), l (-1,0,0), l (0,1,0); rotors 1 and 3 spinning about +z_b):

    dp/dt     = v                                                   (Mahony et al. 2012, Eq. 4)
    m dv/dt   = R (T e3 + H) - m g e3 - k_d v + m d_xyz             (Eq. 4; H rotor drag)
    dq/dt     = 1/2 q (x) (0, omega)                                (Eq. 5, quaternion form)
    J domega/dt = tau + tau_H - omega x J omega - omega x (Jr varpi e3) - Jr dvarpi/dt e3
                  - k_ang omega^2 + J d_ang                          (Eq. 5; rotor terms)
    dOmega_i/dt = actuators.rotor_rate                              (first-order motors)

with T, tau the forward mix of Omega_i |Omega_i| (spec §1.3), varpi = O1 - O2 + O3 - O4 (E2),
the rotor drag H = sum_i -k_rd |Omega_i| (v_i,x, v_i,y, 0) of each hub's air-relative velocity
v_i = R^T v + omega x r_i and its moment tau_H = sum_i r_i x H_i (RotorPy's rotor-drag model,
induced inflow and translational lift left out). The disturbances enter as in the chapter
plant: d_xyz as world accelerations, d_ang = (d_phi, d_theta, d_psi) as body angular
accelerations (which equal the Euler-angle accelerations at level attitude). The quaternion is
renormalised after every RK sub-step (as RotorPy does after every step).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadrobust.lanes import lane
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.actuators import rotor_rate, signed_squares
from quadrobust.model.elementary import asin, atan2, sincos_reduced
from quadrobust.model.lane_block import LANE_ROTORS, OWN_STATE, B
from quadrobust.model.mixer import mixed, residual_speed
from quadrobust.model.parts import ADVANCE_SIGNATURE, OBSERVE_SIGNATURE, Plant, register_plant
from quadrobust.model.plant import angular_drag
from quadrobust.model.plants.chapter import hover_rotors
from quadrobust.model.plants.integrate import explicit_rk, rk_work_size
from quadrobust.model.plants.integrate_lanes import explicit_rk_lanes, stages_refusal

STATE = Layout("RigidBodyState", [
    ("position", ("x", "y", "z")), ("velocity", ("dx", "dy", "dz")),
    ("quaternion", ("qw", "qx", "qy", "qz")), ("rates", ("omega_x", "omega_y", "omega_z")),
    ("rotors", L.ROTOR_NAMES),
])
S = STATE.at
N_STATE = STATE.size
P = L.P
V = L.V
_as_tuple = L.PARAMS.tuple_reader()


def work_size(n_stage: int) -> int:
    return rk_work_size(N_STATE, n_stage)


@njit(cache=True, error_model="numpy", inline="always")
def rotation(qw, qx, qy, qz):
    """R(q), body to world, of a unit quaternion, row by row."""
    return ((1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)),
            (2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)),
            (2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)))


@njit(cache=True, error_model="numpy", inline="always")
def derivative(y, w_cmd, u_applied, varpi_held, wind, d, p, out):
    """dy/dt of the rigid-body state (module docstring); the wrench is that of the stage's rotor
    speeds, so the same function serves rotors with and without dynamics."""
    qw, qx, qy, qz = y[S.quaternion], y[S.quaternion + 1], y[S.quaternion + 2], y[S.quaternion + 3]
    wx, wy, wz = y[S.rates], y[S.rates + 1], y[S.rates + 2]
    # the air-relative velocity v - w enters every drag term (W10); v - 0.0 is v exactly
    vx = y[S.velocity] - wind[0]
    vy = y[S.velocity + 1] - wind[1]
    vz = y[S.velocity + 2] - wind[2]
    rot = y[S.rotors : S.rotors + 4]
    r0, r1, r2 = rotation(qw, qx, qy, qz)
    thrust, tx, ty, tz = mixed(signed_squares(rot), p)
    # rotor drag: body air velocity R^T (v - w), each hub's v_i = v_b + omega x r_i
    bx = r0[0] * vx + r1[0] * vy + r2[0] * vz
    by = r0[1] * vx + r1[1] * vy + r2[1] * vz
    l = p[P.arm]
    krd = p[P.rotor_drag]
    # hubs: r1 = (l,0,0): omega x r1 = (0, l wz, -l wy); r2 = (0,-l,0): (l wz, 0, -l wx)...
    # |Omega|: the drag opposes the air flow whichever way a (reversed) rotor spins
    a0, a1, a2, a3 = abs(rot[0]), abs(rot[1]), abs(rot[2]), abs(rot[3])
    h1x, h1y = -krd * a0 * bx, -krd * a0 * (by + l * wz)
    h2x, h2y = -krd * a1 * (bx + l * wz), -krd * a1 * by
    h3x, h3y = -krd * a2 * bx, -krd * a2 * (by - l * wz)
    h4x, h4y = -krd * a3 * (bx - l * wz), -krd * a3 * by
    hx = h1x + h2x + h3x + h4x
    hy = h1y + h2y + h3y + h4y
    # moments r_i x H_i, H_i = (hx_i, hy_i, 0): r x H = (-r_z hy, r_z hx, r_x hy - r_y hx)
    tz_h = l * h1y - (-l) * h2x + (-l) * h3y - l * h4x
    inv_m = p[P.inv_mass]
    for j in range(3):
        out[S.position + j] = y[S.velocity + j]
    out[S.velocity] = (r0[0] * hx + r0[1] * hy + r0[2] * thrust) * inv_m \
        - p[P.k_d_m] * vx + d[0]
    out[S.velocity + 1] = (r1[0] * hx + r1[1] * hy + r1[2] * thrust) * inv_m \
        - p[P.k_d_m + 1] * vy + d[1]
    out[S.velocity + 2] = (r2[0] * hx + r2[1] * hy + r2[2] * thrust) * inv_m \
        - p[P.k_d_m + 2] * vz - p[P.gravity] + d[2]
    out[S.quaternion] = -0.5 * (qx * wx + qy * wy + qz * wz)
    out[S.quaternion + 1] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[S.quaternion + 2] = 0.5 * (qw * wy + qz * wx - qx * wz)
    out[S.quaternion + 3] = 0.5 * (qw * wz + qx * wy - qy * wx)
    dvarpi = 0.0
    for i in range(4):
        rate = rotor_rate(w_cmd[i], rot[i], p)
        out[S.rotors + i] = rate
        dvarpi += rate if i % 2 == 0 else -rate
    jr = p[P.Jr]
    h_r = jr * residual_speed(rot)  # rotor angular momentum about z_b
    ixx, iyy, izz = p[P.inertia], p[P.inertia + 1], p[P.inertia + 2]
    # tau - omega x (J omega) - omega x (h_r e3) - Jr dvarpi e3 - angular drag
    mx = tx - (wy * izz * wz - wz * iyy * wy) - wy * h_r - angular_drag(p, wx, p[P.k_ang])
    my = ty - (wz * ixx * wx - wx * izz * wz) + wx * h_r - angular_drag(p, wy, p[P.k_ang + 1])
    mz = tz + tz_h - (wx * iyy * wy - wy * ixx * wx) - jr * dvarpi \
        - angular_drag(p, wz, p[P.k_ang + 2])
    out[S.rates] = mx * p[P.inv_inertia] + d[3]
    out[S.rates + 1] = my * p[P.inv_inertia + 1] + d[4]
    out[S.rates + 2] = mz * p[P.inv_inertia + 2] + d[5]


@njit(cache=True, error_model="numpy", inline="always")
def normalise(y, p):
    """Project the quaternion back onto the unit sphere after a sub-step."""
    n = 0.0
    for i in range(4):
        n += y[S.quaternion + i] * y[S.quaternion + i]
    inv = 1.0 / math.sqrt(n)
    for i in range(4):
        y[S.quaternion + i] *= inv


@njit(ADVANCE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def advance(state, held, p, dstages, k, substeps, h, tableau, work):
    explicit_rk(derivative, normalise, N_STATE, state, held, p, dstages, k, substeps, h, tableau,
                work)


@njit(cache=True, error_model="numpy", inline="always")
def _wrap(a):
    return a - 2.0 * math.pi * np.ceil((a - math.pi) / (2.0 * math.pi))  # np: a float


@njit(cache=True, error_model="numpy", inline="always")
def observe_inline(state, p, view):
    """ZYX Euler angles of q and their rates from the body rates (Euler-angle kinematics):
        dphi = p + tan(theta) (sin(phi) q + cos(phi) r),  dtheta = cos(phi) q - sin(phi) r,
        dpsi = (sin(phi) q + cos(phi) r) / cos(theta);
    yaw is unwrapped against the previous view (so that it is continuous, like the chapter's).
    The angles by the call-free atan2 and asin, their sines and cosines by the call-free sincos
    (|phi| <= pi, |theta| <= pi/2: model/elementary), so the lane form (advance_lanes)
    vectorises and has these bits."""
    qw, qx, qy, qz = (state[S.quaternion], state[S.quaternion + 1], state[S.quaternion + 2],
                      state[S.quaternion + 3])
    phi = atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx)))
    theta = asin(s)
    psi = atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    psi = view[V.q + L.PSI] + _wrap(psi - view[V.q + L.PSI])
    wx, wy, wz = state[S.rates], state[S.rates + 1], state[S.rates + 2]
    sphi, cphi = sincos_reduced(phi)  # |phi| <= pi (NaN stays NaN)
    cth = sincos_reduced(theta)[1]  # |theta| <= pi/2
    a = sphi * wy + cphi * wz
    for j in range(3):
        view[V.q + j] = state[S.position + j]
        view[V.dq + j] = state[S.velocity + j]
    view[V.q + L.PHI] = phi
    view[V.q + L.THETA] = theta
    view[V.q + L.PSI] = psi
    view[V.dq + L.PHI] = wx + s / cth * a
    view[V.dq + L.THETA] = cphi * wy - sphi * wz
    view[V.dq + L.PSI] = a / cth


@njit(OBSERVE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def observe(state, p, view):
    """The Euler view of the state (observe_inline)."""
    observe_inline(state, p, view)


@njit(cache=True, error_model="numpy", inline="always")
def _derivative_lane(y, w_cmd, u_applied, varpi_held, wind, d, p, out):
    """derivative for plants/integrate_lanes.py: call-free, so always in range."""
    derivative(y, w_cmd, u_applied, varpi_held, wind, d, p, out)
    return True


@njit(cache=True, error_model="numpy")
def _no_redo(blk, l, dstages, k, sub, h, tableau):
    pass


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_ADVANCE_SIGNATURE, at first use
def advance_lanes(blk, dstages, k, substeps, h, tableau, lanes):
    """advance on every lane of a lane block. The lane state (model/lane_block.py) holds the
    Euler view and the rotor speeds the engine reads, then this plant's state (OWN_STATE): the
    actuators' rotor speeds go in, the integrated state's view and rotor speeds come out."""
    for l in range(lanes):
        lane_state = lane(blk, B.state, l)
        for i in range(4):
            lane_state[OWN_STATE + S.rotors + i] = lane_state[LANE_ROTORS + i]
    explicit_rk_lanes(_derivative_lane, _no_redo, normalise, N_STATE, B.state + OWN_STATE, blk,
                      dstages, k, substeps, h, tableau, lanes)
    for l in range(lanes):
        lane_state = lane(blk, B.state, l)
        observe_inline(lane_state[OWN_STATE:], _as_tuple(lane(blk, B.plant, l)), lane_state)
        for i in range(4):
            lane_state[LANE_ROTORS + i] = lane_state[OWN_STATE + S.rotors + i]


def lanes_cover(plants: np.ndarray, tableau: np.ndarray) -> str | None:
    """The lane form flies any explicit tableau that explicit_rk_lanes has."""
    return stages_refusal(tableau)


def quaternion_from_euler(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """q of the ZYX Euler angles, q = q_z(psi) q_y(theta) q_x(phi); (..., 4)."""
    cf, sf = np.cos(phi / 2), np.sin(phi / 2)
    ct, st = np.cos(theta / 2), np.sin(theta / 2)
    cp, sp = np.cos(psi / 2), np.sin(psi / 2)
    return np.stack([cf * ct * cp + sf * st * sp, sf * ct * cp - cf * st * sp,
                     cf * st * cp + sf * ct * sp, cf * ct * sp - sf * st * cp], axis=-1)


def body_rates(phi: np.ndarray, theta: np.ndarray, dphi: np.ndarray, dtheta: np.ndarray,
               dpsi: np.ndarray) -> np.ndarray:
    """omega of the Euler rates (the inverse of observe's kinematics); (..., 3)."""
    return np.stack([dphi - np.sin(theta) * dpsi,
                     np.cos(phi) * dtheta + np.sin(phi) * np.cos(theta) * dpsi,
                     -np.sin(phi) * dtheta + np.cos(phi) * np.cos(theta) * dpsi], axis=-1)


def initial_state(views: np.ndarray, p: np.ndarray) -> np.ndarray:
    """States (N, 17) of the Euler views (N, 12), rotors at the hover speed of each vehicle."""
    q = views[:, L.VIEW.span("q")]
    dq = views[:, L.VIEW.span("dq")]
    x = np.zeros((views.shape[0], N_STATE))
    x[:, STATE.span("position")] = q[:, :3]
    x[:, STATE.span("velocity")] = dq[:, :3]
    x[:, STATE.span("quaternion")] = quaternion_from_euler(q[:, 3], q[:, 4], q[:, 5])
    x[:, STATE.span("rates")] = body_rates(q[:, 3], q[:, 4], dq[:, 3], dq[:, 4], dq[:, 5])
    x[:, STATE.span("rotors")] = hover_rotors(p)
    return x


PLANT = register_plant(Plant(
    name="rigid_body", title="Rigid body: Newton-Euler with a unit quaternion, rotor dynamics",
    state=STATE, advance=advance, observe=observe, work_size=work_size,
    initial_state=initial_state, log_fields=("quaternion", "rates"), all_attitudes=True,
    advance_lanes=advance_lanes, lanes_cover=lanes_cover,
))
