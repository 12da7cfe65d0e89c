"""Active disturbance rejection control (ADRC) with a linear extended state observer (LESO) per
channel, in Gao's bandwidth parameterisation (Gao 2003, "Scaling and bandwidth-
parameterization based controller tuning", Eqs. 9-12), as a law of the cascade (chapter.py).

Every channel has e'' = f + g mu + d - ddr. The nominal model f, g is used as known dynamics
(the cascade's mu = g^-1 (-f + ddr + w) makes e'' = w + d), and the observer estimates the rest,
the "total disturbance" d, from the error alone (not from its measured rate):
    z1' = z2 + b1 (e - z1),  z2' = z3 + w + b2 (e - z1),  z3' = b3 (e - z1)   (Gao 2003, Eq. 9)
    b1 = 3 w_o, b2 = 3 w_o^2, b3 = w_o^3   (observer poles all at -w_o, Eq. 11)
    w = -k_p z1 - k_d z2 - z3,  k_p = w_c^2, k_d = 2 w_c   (controller poles at -w_c, Eq. 12)
Gao's observer watches the output q, not the error: a step of the reference would otherwise
enter the observer as a jump of the state it estimates, and z3 as a disturbance (a reviewer
measured 51 % undershoot on scenario 1's yaw step). The observer here runs on the error, which
is the output observer shifted by the reference, so it is made exactly that: before each sample
z1 and z2 are moved by the reference's jump beyond its own smooth motion, r_k - r_(k-1) - dt
(dr_k + dr_(k-1))/2 and dr_k - dr_(k-1) - dt (ddr_k + ddr_(k-1))/2 (zero up to O(dt^3) on a
smooth reference; the tracked channels x, y, z, psi; the attitude commands come out of the
command filter, continuous). The observer is integrated by the forward Euler rule over the
control period (stable for w_o dt well below 1; the defaults have w_o dt <= 0.03) and starts at
z1 = e, z2 = de, z3 = 0.
While the nominal rotor limits are hit, the applied input is not w and z3 would wind up on the
difference: with anti-windup on, z3 is then frozen (as PIDSMC's integrals).
"""

from __future__ import annotations

from numba import njit

from quadrobust.control.cascade import wrap_angle
from quadrobust.control.chapter import (
    GAINS_PER_CHANNEL,
    N_MEMORY,
    G,
    cascade_lanes_with,
    cascade_step,
    law_gains,
)
from quadrobust.control.contract import STEP_SIGNATURE
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import select

GAIN_NAMES = ("omega_c", "omega_o")
DERIVED_NAMES = ()
LG = law_gains(GAIN_NAMES, DERIVED_NAMES).at
MEMORY = Layout("AdrcMemory", [
    "started", ("z1", tuple("z1_" + c for c in L.CHANNELS)),
    ("z2", tuple("z2_" + c for c in L.CHANNELS)), ("z3", tuple("z3_" + c for c in L.CHANNELS)),
    ("w", tuple("w_" + c for c in L.CHANNELS)), ("e", tuple("e_" + c for c in L.CHANNELS)),
    ("ref_prev", L.N_REF),  # the previous sample's reference vector (r, dr, ddr of x, y, z, psi)
])
LM = MEMORY.at
DIAGNOSTICS = (tuple(f"dhat_{c}" for c in L.CHANNELS) + tuple(f"ehat_{c}" for c in L.CHANNELS)
               + ("phi_c", "theta_c", "dphi_c", "dtheta_c", "ddphi_c", "ddtheta_c"))


@njit(cache=True, error_model="numpy", inline="always")
def feedback(gains, off, switch, e_tilde, de_tilde, law_memory, j):
    """Returns (w, z3, z1 - e) for one channel: the disturbance estimate and the observer's
    error are logged as dhat_j and ehat_j."""
    wc = gains[off + LG.omega_c]
    first = law_memory[LM.started] == 0.0  # each channel's first call (the psi channel is last)
    law_memory[LM.z1 + j] = select(first, e_tilde, law_memory[LM.z1 + j])  # selects: lanes
    law_memory[LM.z2 + j] = select(first, de_tilde, law_memory[LM.z2 + j])
    if j == L.N_CHANNELS - 1:  # j is a constant at every call site (control/chapter.py)
        law_memory[LM.started] = 1.0
    z1 = law_memory[LM.z1 + j]
    z2 = law_memory[LM.z2 + j]
    z3 = law_memory[LM.z3 + j]
    w = -wc * wc * z1 - 2.0 * wc * z2 - z3  # Gao 2003, Eq. 12
    law_memory[LM.w + j] = w
    law_memory[LM.e + j] = e_tilde
    return w, z3, z1 - e_tilde


@njit(cache=True, error_model="numpy", inline="always")
def update_memory(law_memory, e, dt, hold, gains):
    """One forward-Euler step of each channel's observer (Gao 2003, Eq. 9) with the w applied."""
    for j in range(L.N_CHANNELS):
        wo = gains[G.size + GAINS_PER_CHANNEL * j + LG.omega_o]
        z1 = law_memory[LM.z1 + j]
        z2 = law_memory[LM.z2 + j]
        z3 = law_memory[LM.z3 + j]
        inn = law_memory[LM.e + j] - z1
        law_memory[LM.z1 + j] = z1 + dt * (z2 + 3.0 * wo * inn)
        law_memory[LM.z2 + j] = z2 + dt * (z3 + law_memory[LM.w + j] + 3.0 * wo * wo * inn)
        # anti-windup: the estimate is frozen while the rotor limits are hit (a select)
        law_memory[LM.z3 + j] = select(hold, z3, z3 + dt * (wo * wo * wo * inn))


TRACKED = (L.X, L.Y, L.Z, L.PSI)  # the channels whose reference is the reference vector's


@njit(cache=True, error_model="numpy", inline="always")
def _follow_channel(law_memory, prev, ref, dt, started, i, j, wrap):
    """follow_reference for tracked channel j (entry i of the reference vector); i, j and wrap
    are constants at each call site, so the loop over the lanes keeps no branch."""
    dr_jump = ref[L.R.r + i] - prev[L.R.r + i]
    if wrap:
        dr_jump = wrap_angle(dr_jump)
    jump = dr_jump - 0.5 * dt * (ref[L.R.dr + i] + prev[L.R.dr + i])
    jump_rate = (ref[L.R.dr + i] - prev[L.R.dr + i]
                 - 0.5 * dt * (ref[L.R.ddr + i] + prev[L.R.ddr + i]))
    z1 = law_memory[LM.z1 + j]
    z2 = law_memory[LM.z2 + j]
    law_memory[LM.z1 + j] = select(started, z1 - jump, z1)
    law_memory[LM.z2 + j] = select(started, z2 - jump_rate, z2)


@njit(cache=True, error_model="numpy", inline="always")
def follow_reference(law_memory, ref, dt):
    """Move z1, z2 of the tracked channels (x, y, z, psi) by the reference's jump since the
    last sample (the module docstring), then keep this sample's reference."""
    prev = law_memory[LM.ref_prev:]
    started = law_memory[LM.started] != 0.0
    _follow_channel(law_memory, prev, ref, dt, started, 0, L.X, False)
    _follow_channel(law_memory, prev, ref, dt, started, 1, L.Y, False)
    _follow_channel(law_memory, prev, ref, dt, started, 2, L.Z, False)
    _follow_channel(law_memory, prev, ref, dt, started, 3, L.PSI, True)
    for i in range(L.N_REF):
        prev[i] = ref[i]


@njit(cache=True, error_model="numpy", inline="always")
def _prepare(mem, ref, dt):
    follow_reference(mem[N_MEMORY:], ref, dt)


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    follow_reference(mem[N_MEMORY:], ref, dt)
    return cascade_step(feedback, update_memory, t, dt, state, ref, dist, omega_r_prev, mem,
                        gains, nominal, u, cmd, diag)


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block (engine/lanes.py): the same bits per lane."""
    cascade_lanes_with(_prepare, feedback, update_memory, t, dt, blk, lanes)
