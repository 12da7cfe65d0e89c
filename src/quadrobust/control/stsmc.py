"""Super-twisting sliding mode control (STSMC): Levant's second-order sliding-mode algorithm on
the chapter's sliding surfaces (smc.py), as a law of the cascade (chapter.py).

Per channel, with e = q - r and the surface s = de + lam e (Eq. 26 of the chapter):
    mu = g^-1 [ -f + ddr - lam de + w ]
    w  = -k1 |s|^(1/2) sign(s) + nu,     dnu/dt = -k2 sign(s)   (Levant 1993, the super-twisting
                                          algorithm in its usual form, without the |u| > 1 switch)
so that ds/dt = -k1 |s|^(1/2) sign(s) + nu + d: the integral term nu takes up the disturbance d
and the control is continuous (no chattering of the first-order law). With |dd/dt| <= L, s and
ds/dt reach zero in finite time if k2 > L and k1^2 >= 4 L (k2 + L) / (k2 - L) (Levant 1998's
convergence condition of the differentiator, with its lambda, alpha, C = k1, k2, L; the gains
file states L and is refused otherwise). The guarantee is the ideal channel's: inside the
cascade the perturbation of s also holds the attitude loop's lag and the model's errors, whose
rate a reviewer measured far above the stated L (scenario 2: about 17 m/s^3 in x against L = 1),
and Levant's condition for an uncertain input gain is not checked; L is a design assumption.
nu is integrated by the rectangle rule and frozen while the nominal rotor limits are hit
(anti-windup, as PIDSMC's integral).
"""

from __future__ import annotations

import math

from numba import njit

from quadrobust.control.cascade import SWITCH_SIGN, switching
from quadrobust.control.chapter import GAINS_PER_CHANNEL, G, cascade_lanes, cascade_step, law_gains
from quadrobust.control.contract import STEP_SIGNATURE
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import select

GAIN_NAMES = ("lam", "k1", "k2")
DERIVED_NAMES = ()
LG = law_gains(GAIN_NAMES, DERIVED_NAMES).at
MEMORY = Layout("StsmcMemory", [("nu", tuple("nu_" + c for c in L.CHANNELS)),
                                ("s", tuple("s_" + c for c in L.CHANNELS))])
LM = MEMORY.at
DIAGNOSTICS = (tuple(f"s_{c}" for c in L.CHANNELS) + tuple(f"nu_{c}" for c in L.CHANNELS)
               + ("phi_c", "theta_c", "dphi_c", "dtheta_c", "ddphi_c", "ddtheta_c"))


@njit(cache=True, error_model="numpy", inline="always")
def feedback(gains, off, switch, e_tilde, de_tilde, law_memory, j):
    """Returns (w, s, nu) for one channel; w enters mu = g^-1 (-f + ddr + w). The surface is
    kept in memory for the update of nu after the step."""
    lam = gains[off + LG.lam]
    k1 = gains[off + LG.k1]
    s = de_tilde + lam * e_tilde  # Eq. (26) of the chapter
    nu = law_memory[LM.nu + j]
    law_memory[LM.s + j] = s
    sign = switching(SWITCH_SIGN, s, 1.0)  # sign(0) = 0
    w = -lam * de_tilde - k1 * math.sqrt(abs(s)) * sign + nu  # Levant 1993 (B9)
    return w, s, nu


@njit(cache=True, error_model="numpy", inline="always")
def update_memory(law_memory, e, dt, hold, gains):
    """nu += -k2 sign(s) dt for the six channels, unless anti-windup holds it."""
    for j in range(L.N_CHANNELS):  # a select, not a branch (engine/lanes.py)
        off = G.size + GAINS_PER_CHANNEL * j  # channel j's block (chapter.py)
        sign = switching(SWITCH_SIGN, law_memory[LM.s + j], 1.0)
        nu = law_memory[LM.nu + j]
        law_memory[LM.nu + j] = select(hold, nu, nu - gains[off + LG.k2] * sign * dt)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(feedback, update_memory, t, dt, state, ref, dist, omega_r_prev, mem,
                        gains, nominal, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    cascade_lanes(feedback, update_memory, t, dt, blk, lanes)
