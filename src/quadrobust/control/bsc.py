"""Backstepping (BsC), spec §3.2: the chapter's Eqs. 2-24 with E7-E12 applied.

Per channel, with the chapter's error sign e = r - q (Eqs. 2, 13) and e1 = de + c1 e:
    mu = g^-1 [ -f + ddr + c1 de + e + c2 e1 ]            Eqs. (3), (11), (12), (14), (23), (24)
    V  = e^2/2 + e1^2/2,   dV = -c1 e^2 - c2 e1^2 - e1 d  (Eqs. 5-10 with E6)
"""

from __future__ import annotations

from numba import njit

from quadrobust.control.chapter import cascade_lanes, cascade_step, law_gains, no_memory
from quadrobust.control.contract import STEP_SIGNATURE
from quadrobust.layouts import Layout

GAIN_NAMES = ("c1", "c2")
MEMORY = Layout("NoMemory", [])  # no memory of its own
DERIVED_NAMES = ()
LG = law_gains(GAIN_NAMES, DERIVED_NAMES).at  # where feedback finds its gains


@njit(cache=True, error_model="numpy", inline="always")
def feedback(gains, off, switch, e_tilde, de_tilde, law_memory, j):
    """Returns (w, e1, V) for one channel; w enters mu = g^-1 (-f + ddr + w).

    e_tilde = q - r (the engine-wide error); BsC's own error is e = r - q = -e_tilde.
    """
    c1 = gains[off + LG.c1]
    c2 = gains[off + LG.c2]
    e = -e_tilde  # Eq. (2) / (13): e = r - q
    de = -de_tilde
    e1 = de + c1 * e  # Eq. (4); for x, y (Sec. 2b) E7 and for theta, psi E9 fix the sign of c1
    w = c1 * de + e + c2 * e1  # Eq. (3); Eqs. (11)-(12) with E8 (e instead of de1)
    return w, e1, 0.5 * (e * e + e1 * e1)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(feedback, no_memory, t, dt, state, ref, dist, omega_r_prev, mem, gains,
                        nominal, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    cascade_lanes(feedback, no_memory, t, dt, blk, lanes)
