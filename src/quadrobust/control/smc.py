"""Classical sliding mode control (SMC), spec §3.3: Section 3 of the chapter made explicit (E17).

Per channel, with e = q - r and the surface s = de + lambda e (Eq. 26, r = 2, E13):
    mu = g^-1 [ -f + ddr - lambda de - k s - K sw(s) ]     Eq. (33) with Eq. (35) (k = 0) or (36)
    V  = s^2/2,  dV <= -k s^2 - (K - D)|s|                 Eqs. (27)-(31) with E14
sw is sign (default, Eq. 30 with sign(0) = 0), sat(s/phi) or tanh(s/phi).
"""

from __future__ import annotations

from numba import njit

from quadrobust.control.cascade import switching_for
from quadrobust.control.chapter import (
    cascade_lanes_switched,
    cascade_step,
    law_gains,
    no_memory,
    switching_kinds,
)
from quadrobust.control.contract import STEP_SIGNATURE
from quadrobust.layouts import Layout

GAIN_NAMES = ("lam", "K", "k", "phi")
MEMORY = Layout("NoMemory", [])  # no memory of its own
DERIVED_NAMES = ("1/phi",)  # filled by the packer after GAIN_NAMES (no division per step)
LG = law_gains(GAIN_NAMES, DERIVED_NAMES).at  # where feedback finds its gains


@njit(cache=True, error_model="numpy", inline="always")
def feedback(gains, off, switch, e_tilde, de_tilde, law_memory, j):
    """Returns (w, s, V) for one channel; w enters mu = g^-1 (-f + ddr + w)."""
    lam = gains[off + LG.lam]
    big_k = gains[off + LG.K]
    k = gains[off + LG.k]
    inv_width = gains[off + LG.inv_phi]
    s = de_tilde + lam * e_tilde  # Eq. (26)
    w = -lam * de_tilde - k * s - big_k * switching_for(gains, switch, s, inv_width)  # Eqs. (33), (35)/(36)
    return w, s, 0.5 * s * s


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(feedback, no_memory, t, dt, state, ref, dist, omega_r_prev, mem, gains,
                        nominal, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    cascade_lanes_switched(feedback, no_memory, t, dt, blk, lanes)


lane_group = switching_kinds  # each switching kind in lane blocks of its own
