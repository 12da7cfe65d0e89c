"""PID sliding mode control (PIDSMC), spec §3.4: the chapter's Eqs. 38-51 with E18-E30 applied.

Per channel, with e = q - r (Eq. 39, E18, E19), the integral I = int e dt (controller memory)
and the PID surface sigma = K_P e + K_I I + K_D de (Eq. 40):
    mu = g^-1 [ -f + ddr - (K_P de + K_I e + eta sw(sigma/zeta)) / K_D ]   Eqs. (44)-(45)
with E22-E24 (drift sign), E25 (no d: an unknown disturbance cannot be cancelled), E26-E27
(sw of sigma, not of d sigma / dt). V = sigma^2/2, dV <= -(eta - K_D D)|sigma| (E28).
"""

from __future__ import annotations

from numba import njit

from quadrobust.control.cascade import switching_for
from quadrobust.control.chapter import (
    cascade_lanes_switched,
    cascade_step,
    law_gains,
    switching_kinds,
)
from quadrobust.control.contract import STEP_SIGNATURE
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import select

GAIN_NAMES = ("K_P", "K_I", "K_D", "eta", "zeta")
DERIVED_NAMES = ("1/K_D", "1/zeta")  # filled by the packer after GAIN_NAMES (no division per step)
LG = law_gains(GAIN_NAMES, DERIVED_NAMES).at  # where feedback finds its gains
MEMORY = Layout("PidsmcMemory", [("integral", tuple("I_" + c for c in L.CHANNELS))])
LM = MEMORY.at


@njit(cache=True, error_model="numpy", inline="always")
def feedback(gains, off, switch, e_tilde, de_tilde, law_memory, j):
    """Returns (w, sigma, V) for one channel; w enters mu = g^-1 (-f + ddr + w)."""
    kp = gains[off + LG.K_P]
    ki = gains[off + LG.K_I]
    kd = gains[off + LG.K_D]
    eta = gains[off + LG.eta]
    inv_kd = gains[off + LG.inv_K_D]
    inv_zeta = gains[off + LG.inv_zeta]
    sigma = kp * e_tilde + ki * law_memory[LM.integral + j] + kd * de_tilde  # Eq. (40)
    w = -(kp * de_tilde + ki * e_tilde + eta * switching_for(gains, switch, sigma, inv_zeta)) * inv_kd  # (44)
    return w, sigma, 0.5 * sigma * sigma


@njit(cache=True, error_model="numpy", inline="always")
def update_memory(law_memory, e, dt, hold, gains):
    """I += e dt for the six channels (rectangle rule, spec §3.5 step 8), unless the nominal
    rotor limits were hit with anti-windup on (hold)."""
    for j in range(L.N_CHANNELS):  # a select, not a branch (engine/lanes.py)
        i = law_memory[LM.integral + j]
        law_memory[LM.integral + j] = select(hold, i, i + e[j] * dt)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(feedback, update_memory, t, dt, state, ref, dist, omega_r_prev, mem,
                        gains, nominal, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    cascade_lanes_switched(feedback, update_memory, t, dt, blk, lanes)


lane_group = switching_kinds  # each switching kind in lane blocks of its own
