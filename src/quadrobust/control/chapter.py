"""The cascade of the chapter's three controllers (spec §3.5), written once for all of them.

Every channel j has q''_j = f_j + g_j mu_j + d_j (spec §3.1), and every law of the chapter,
once corrected, has the form mu_j = g_j^-1 (-f_j + ddr_j + w_j): the laws differ only in the
feedback w_j (bsc.py, smc.py, pidsmc.py). One step therefore serves BsC, SMC and PIDSMC:

    reference sample -> outer loop (x, y, z) -> attitude extraction (§1.2) -> command filter
    -> inner loop (phi, theta, psi) -> nominal mixer check (anti-windup) -> memory update
"""

from __future__ import annotations

from numba import njit

from quadrobust.control import bsc, pidsmc, smc
from quadrobust.control.cascade import (
    attitude_from_virtual,
    filter_accel,
    filter_discretise,
    wrap_angle,
)
from quadrobust.control.contract import FLAG_CLAMPED, FLAG_SATURATED, STEP_SIGNATURE
from quadrobust.model import layout as L
from quadrobust.model.mixer import unmix
from quadrobust.model.plant import drift, input_gain_inverse

LAW_BSC = 0
LAW_SMC = 1
LAW_PIDSMC = 2

# gains vector: header, then GAINS_PER_CHANNEL entries for each channel x..psi. Slot 0 is
# unused: the law is a compile-time constant of each controller's step.
G_SWITCH = 1
G_FILTER = 2  # 1: command filter; 0: raw phi_d, theta_d with zero derivatives
G_OMEGA_F = 3
G_ZETA_F = 4
G_FEEDFORWARD = 5  # chapter-literal oracle: w -= d (Eqs. 44-45 as printed, E25)
G_ANTIWINDUP = 6
G_CHANNELS = 8
GAINS_PER_CHANNEL = 7  # a law's gains, then its derived entries (bsc.py, smc.py, pidsmc.py)
N_GAINS = G_CHANNELS + 6 * GAINS_PER_CHANNEL

# memory: filter state, integrals, then work space
M_STARTED = 0
M_FILTER = 1  # phi_c, dphi_c, theta_c, dtheta_c
M_INTEGRAL = 5  # six integrals of e (PIDSMC)
M_R = 11  # work: r, dr, ddr of the six channels (18), f (6), 1/g (6), e (6), rotor squares (4)
M_DR = M_R + 6
M_DDR = M_R + 12
M_F = M_R + 18
M_G = M_R + 24
M_E = M_R + 30
M_W = M_R + 36
M_FD = M_W + 4  # the filter's discrete-time coefficients (Phi, Gamma), set on the first call
N_MEMORY = M_FD + 6

DIAGNOSTICS = (
    tuple(f"s_{c}" for c in L.CHANNELS)
    + tuple(f"V_{c}" for c in L.CHANNELS)
    + ("phi_c", "theta_c", "dphi_c", "dtheta_c", "ddphi_c", "ddtheta_c")
)
N_DIAG = len(DIAGNOSTICS)


@njit(cache=True, error_model="numpy", inline="always")
def channel_feedback(law, gains, off, switch, e, de, integral):
    if law == LAW_BSC:
        return bsc.feedback(gains, off, switch, e, de, integral)
    if law == LAW_SMC:
        return smc.feedback(gains, off, switch, e, de, integral)
    return pidsmc.feedback(gains, off, switch, e, de, integral)


@njit(cache=True, error_model="numpy", inline="always")
def channel_input(law, j, state, dist, mem, gains, diag):
    """mu_j = g_j^-1 (-f_j + ddr_j + w_j) for channel j (spec §3.2-§3.4); logs s_j and V_j.
    mem[M_G + j] holds g_j^-1."""
    e = state[j] - mem[M_R + j]
    if j == L.PSI:
        e = wrap_angle(e)  # spec §3.5: yaw error in (-pi, pi]
    de = state[6 + j] - mem[M_DR + j]
    mem[M_E + j] = e
    off = G_CHANNELS + GAINS_PER_CHANNEL * j
    w, s, v = channel_feedback(law, gains, off, int(gains[G_SWITCH]), e, de, mem[M_INTEGRAL + j])
    # oracle ablation only (gains[G_FEEDFORWARD] = 1): the chapter's "- d" of Eqs. (44)-(45);
    # written without a branch, which is ~15x faster here than `if ...: w -= d`
    w -= gains[G_FEEDFORWARD] * dist[j]
    diag[j] = s
    diag[6 + j] = v
    return (-mem[M_F + j] + mem[M_DDR + j] + w) * mem[M_G + j]


@njit(cache=True, error_model="numpy", inline="always")
def cascade_step(law, t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    """The cascade for one law; `law` is a compile-time constant in each controller's step, so
    the compiled step contains only its own law (a runtime switch costs ~5x per step)."""
    flags = 0
    drift(state, omega_r_prev, nominal, mem[M_F : M_F + 6])  # nominal model, varpi_{k-1} (§1.3)
    input_gain_inverse(nominal, mem[M_G : M_G + 6])
    for j in range(3):  # reference of x, y, z
        mem[M_R + j] = ref[j]
        mem[M_DR + j] = ref[4 + j]
        mem[M_DDR + j] = ref[8 + j]
    mem[M_R + 5] = ref[3]  # psi
    mem[M_DR + 5] = ref[7]
    mem[M_DDR + 5] = ref[11]
    vx = channel_input(law, 0, state, dist, mem, gains, diag)  # outer loop: virtual accelerations
    vy = channel_input(law, 1, state, dist, mem, gains, diag)
    vz = channel_input(law, 2, state, dist, mem, gains, diag)
    u_m, phi_d, theta_d, clamped = attitude_from_virtual(vx, vy, vz, state[5], nominal)
    if clamped:
        flags |= FLAG_CLAMPED
    cmd[0] = phi_d
    cmd[1] = theta_d
    if mem[M_STARTED] == 0.0:  # filter initialised at (q_d(t0), 0) (spec §3.5 step 4)
        mem[M_FILTER] = phi_d
        mem[M_FILTER + 1] = 0.0
        mem[M_FILTER + 2] = theta_d
        mem[M_FILTER + 3] = 0.0
        filter_discretise(gains[G_OMEGA_F], gains[G_ZETA_F], dt, mem[M_FD : M_FD + 6])
        mem[M_STARTED] = 1.0
    omega_f = gains[G_OMEGA_F]
    zeta_f = gains[G_ZETA_F]
    for i in range(2):
        q_d = phi_d if i == 0 else theta_d
        if gains[G_FILTER] != 0.0:
            q_c = mem[M_FILTER + 2 * i]
            dq_c = mem[M_FILTER + 2 * i + 1]
            ddq_c = filter_accel(q_d, q_c, dq_c, omega_f, zeta_f)
        else:
            q_c = q_d
            dq_c = 0.0
            ddq_c = 0.0
        mem[M_R + 3 + i] = q_c
        mem[M_DR + 3 + i] = dq_c
        mem[M_DDR + 3 + i] = ddq_c
        diag[12 + i] = q_c
        diag[14 + i] = dq_c
        diag[16 + i] = ddq_c
    u[0] = u_m
    for j in range(3, 6):  # inner loop: torques
        u[j - 2] = channel_input(law, j, state, dist, mem, gains, diag)
    saturated = False
    if nominal[L.P_LIMITS_ON] != 0.0:  # the controller's own view of its rotor limits
        wsq = mem[M_W : M_W + 4]
        unmix(u, nominal, wsq)
        lo = nominal[L.P_OMEGA_MIN]
        hi = nominal[L.P_OMEGA_MAX]
        for i in range(4):
            if wsq[i] > hi * hi or wsq[i] < lo * lo:
                saturated = True
        if saturated:
            flags |= FLAG_SATURATED
    if law == LAW_PIDSMC and not (saturated and gains[G_ANTIWINDUP] != 0.0):
        for j in range(6):
            mem[M_INTEGRAL + j] += mem[M_E + j] * dt  # spec §3.5 step 8
    if gains[G_FILTER] != 0.0:  # exact ZOH update of the filter over the period
        for i in range(2):
            q_d = phi_d if i == 0 else theta_d
            q_c = mem[M_FILTER + 2 * i]
            dq_c = mem[M_FILTER + 2 * i + 1]
            mem[M_FILTER + 2 * i] = mem[M_FD] * q_c + mem[M_FD + 1] * dq_c + mem[M_FD + 4] * q_d
            mem[M_FILTER + 2 * i + 1] = (mem[M_FD + 2] * q_c + mem[M_FD + 3] * dq_c
                                         + mem[M_FD + 5] * q_d)
    return flags


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def bsc_step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(LAW_BSC, t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u,
                        cmd, diag)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def smc_step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(LAW_SMC, t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u,
                        cmd, diag)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def pidsmc_step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(LAW_PIDSMC, t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal,
                        u, cmd, diag)
