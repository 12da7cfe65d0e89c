"""The cascade of spec §3.5, written once for every law of the channel template.

Every channel j has q''_j = f_j + g_j mu_j + d_j (spec §3.1), and every law of the chapter,
once corrected, has the form mu_j = g_j^-1 (-f_j + ddr_j + w_j): the laws differ only in the
feedback w_j and in the memory they keep (bsc.py, smc.py, pidsmc.py). `cascade_step` takes the
law's two functions as compile-time arguments, so one cascade serves the built-in laws and a
plugin's alike:

    reference sample -> outer loop (x, y, z) -> attitude extraction (§1.2) -> command filter
    -> inner loop (phi, theta, psi) -> nominal mixer check (anti-windup) -> law memory update

A law module provides GAIN_NAMES, DERIVED_NAMES, MEMORY (a Layout of its own memory) and
    feedback(gains, off, switch, e, de, law_memory, j) -> (w_j, s_j, V_j)
    update_memory(law_memory, e, dt, hold, gains)     (hold: anti-windup asks to freeze)
with `off` the first index of channel j's gains and e the six channel errors q - r.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from quadrobust.control.cascade import (
    SWITCH_SAT,
    SWITCH_SIGN,
    SWITCH_TANH,
    attitude_from_virtual,
    filter_accel,
    nominal_saturated,
    wrap_angle,
)
from quadrobust.control.contract import FLAG_CLAMPED, FLAG_SATURATED
from quadrobust.lanes import lane
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import select
from quadrobust.model.lane_block import B
from quadrobust.model.plant import drift, input_gain_inverse

# gains vector: the cascade's header, then GAINS_PER_CHANNEL entries for each channel x..psi
GAINS = Layout("CascadeGains", ["switch", "filter", "omega_f", "zeta_f", "feedforward",
                                "antiwindup"])
G = GAINS.at  # filter: 1 command filter, 0 raw phi_d, theta_d; feedforward: the chapter-literal
# oracle w -= d (Eqs. 44-45 as printed, E25)
GAINS_PER_CHANNEL = 7  # a law's gains, then its derived entries (bsc.py, smc.py, pidsmc.py)
N_GAINS = G.size + L.N_CHANNELS * GAINS_PER_CHANNEL

# memory: the cascade's (filter state and work space), then the law's own (law.MEMORY)
MEMORY = Layout("CascadeMemory", [
    "started", ("filter", ("phi_c", "dphi_c", "theta_c", "dtheta_c")),
    ("r", L.N_CHANNELS), ("dr", L.N_CHANNELS), ("ddr", L.N_CHANNELS),  # the six channels' r
    ("f", L.N_CHANNELS), ("g", L.N_CHANNELS), ("e", L.N_CHANNELS),  # drift, 1/g, errors
    ("wsq", 4),  # nominal squared rotor speeds (anti-windup)
    ("fd", 6),  # the filter's discrete-time coefficients (Phi, Gamma), set by init_memory
])
M = MEMORY.at
N_MEMORY = MEMORY.size  # the cascade's part; a law's memory follows it


def law_gains(gain_names: tuple[str, ...], derived_names: tuple[str, ...]) -> Layout:
    """The layout of one channel's block of a law's gains: its gains in order, then the
    derived entries ("1/X" is named inv_X); feedback reads gains[off + G.name]."""
    names = [*gain_names, *("inv_" + n.removeprefix("1/") for n in derived_names)]
    return Layout("LawGains", names)


def memory_size(law: Any) -> int:
    return N_MEMORY + law.MEMORY.size


DIAGNOSTICS = (
    tuple(f"s_{c}" for c in L.CHANNELS)
    + tuple(f"V_{c}" for c in L.CHANNELS)
    + ("phi_c", "theta_c", "dphi_c", "dtheta_c", "ddphi_c", "ddtheta_c")
)
N_DIAG = len(DIAGNOSTICS)


@njit(cache=True, error_model="numpy", inline="always")
def channel_input(feedback, switch, j, state, dist, mem, law_memory, gains, diag):
    """mu_j = g_j^-1 (-f_j + ddr_j + w_j) for channel j (spec §3.2-§3.4); logs s_j and V_j.
    mem[M.g + j] holds g_j^-1; switch is the switching kind (cascade.SWITCH_*)."""
    e = state[L.V.q + j] - mem[M.r + j]
    if j == L.PSI:
        e = wrap_angle(e)  # spec §3.5: yaw error in (-pi, pi]
    de = state[L.V.dq + j] - mem[M.dr + j]
    mem[M.e + j] = e
    off = G.size + GAINS_PER_CHANNEL * j
    w, s, v = feedback(gains, off, switch, e, de, law_memory, j)
    # oracle ablation only (gains[G.feedforward] = 1): the chapter's "- d" of Eqs. (44)-(45);
    # written without a branch, which is ~15x faster here than `if ...: w -= d`
    w -= gains[G.feedforward] * dist[j]
    diag[j] = s
    diag[L.N_CHANNELS + j] = v
    return (-mem[M.f + j] + mem[M.ddr + j] + w) * mem[M.g + j]


@njit(cache=True, error_model="numpy", inline="always")
def cascade_step(feedback, update_memory, t, dt, state, ref, dist, omega_r_prev, mem, gains,
                 nominal, u, cmd, diag):
    """The cascade for one law; `feedback` and `update_memory` are compile-time arguments, so
    each law's compiled step contains only its own law (a runtime switch costs ~5x per step)."""
    return cascade_step_switched(feedback, update_memory, int(gains[G.switch]), t, dt, state,
                                 ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag)


@njit(cache=True, error_model="numpy", inline="always")
def cascade_step_switched(feedback, update_memory, switch, t, dt, state, ref, dist,
                          omega_r_prev, mem, gains, nominal, u, cmd, diag):
    """cascade_step with the switching kind given: a constant where the lane engine knows
    that every lane of a block has the same kind (cascade_lanes_switched), so the compiler
    drops the forms the block does not use."""
    flags = 0
    law_memory = mem[N_MEMORY:]  # the law's own memory, after the cascade's (one view per step)
    drift(state, omega_r_prev, nominal, mem[M.f : M.f + 6])  # nominal model, varpi_{k-1} (§1.3)
    input_gain_inverse(nominal, mem[M.g : M.g + 6])
    for j in range(3):  # reference of x, y, z
        mem[M.r + j] = ref[L.R.r + j]
        mem[M.dr + j] = ref[L.R.dr + j]
        mem[M.ddr + j] = ref[L.R.ddr + j]
    mem[M.r + L.PSI] = ref[L.R.r + 3]  # psi
    mem[M.dr + L.PSI] = ref[L.R.dr + 3]
    mem[M.ddr + L.PSI] = ref[L.R.ddr + 3]
    vx = channel_input(feedback, switch, 0, state, dist, mem, law_memory, gains, diag)  # outer loop
    vy = channel_input(feedback, switch, 1, state, dist, mem, law_memory, gains, diag)
    vz = channel_input(feedback, switch, 2, state, dist, mem, law_memory, gains, diag)
    u_m, phi_d, theta_d, clamped = attitude_from_virtual(vx, vy, vz, state[L.V.q + L.PSI],
                                                         nominal)
    flags |= select(clamped, FLAG_CLAMPED, 0)
    cmd[0] = phi_d
    cmd[1] = theta_d
    first = mem[M.started] == 0.0  # filter initialised at (q_d(t0), 0) (spec §3.5 step 4);
    mem[M.filter] = select(first, phi_d, mem[M.filter])  # selects, no branch (engine/lanes.py)
    mem[M.filter + 1] = select(first, 0.0, mem[M.filter + 1])
    mem[M.filter + 2] = select(first, theta_d, mem[M.filter + 2])
    mem[M.filter + 3] = select(first, 0.0, mem[M.filter + 3])
    mem[M.started] = 1.0
    omega_f = gains[G.omega_f]
    zeta_f = gains[G.zeta_f]
    n_diag_law = 2 * L.N_CHANNELS
    filtered = gains[G.filter] != 0.0
    for i in range(2):  # without the filter: q_c = q_d, dq_c = ddq_c = 0 (selects, no branch)
        q_d = phi_d if i == 0 else theta_d
        q_c = select(filtered, mem[M.filter + 2 * i], q_d)
        dq_c = select(filtered, mem[M.filter + 2 * i + 1], 0.0)
        ddq_c = select(filtered, filter_accel(q_d, q_c, dq_c, omega_f, zeta_f), 0.0)
        mem[M.r + L.PHI + i] = q_c
        mem[M.dr + L.PHI + i] = dq_c
        mem[M.ddr + L.PHI + i] = ddq_c
        diag[n_diag_law + i] = q_c
        diag[n_diag_law + 2 + i] = dq_c
        diag[n_diag_law + 4 + i] = ddq_c
    u[0] = u_m
    # inner loop: torques (written out: a loop whose body holds a law's switching function is
    # not unrolled by the compiler, and a loop inside the lane loop keeps it scalar)
    u[1] = channel_input(feedback, switch, 3, state, dist, mem, law_memory, gains, diag)
    u[2] = channel_input(feedback, switch, 4, state, dist, mem, law_memory, gains, diag)
    u[3] = channel_input(feedback, switch, 5, state, dist, mem, law_memory, gains, diag)
    saturated = nominal_saturated(u, nominal, mem[M.wsq : M.wsq + 4])  # its own rotor limits
    flags |= select(saturated, FLAG_SATURATED, 0)
    update_memory(law_memory, mem[M.e : M.e + 6], dt,
                  saturated & (gains[G.antiwindup] != 0.0), gains)  # spec §3.5 step 8
    for i in range(2):  # exact ZOH update of the filter over the period (kept without it)
        q_d = phi_d if i == 0 else theta_d
        q_c = mem[M.filter + 2 * i]
        dq_c = mem[M.filter + 2 * i + 1]
        q_next = mem[M.fd] * q_c + mem[M.fd + 1] * dq_c + mem[M.fd + 4] * q_d
        dq_next = mem[M.fd + 2] * q_c + mem[M.fd + 3] * dq_c + mem[M.fd + 5] * q_d
        mem[M.filter + 2 * i] = select(filtered, q_next, q_c)
        mem[M.filter + 2 * i + 1] = select(filtered, dq_next, dq_c)
    return flags


@njit(cache=True, error_model="numpy", inline="always")
def no_memory(law_memory, e, dt, hold, gains):
    """update_memory of a law without memory of its own."""
    pass


@njit(cache=True, error_model="numpy", inline="always")
def cascade_lanes_with(prepare, feedback, update_memory, t, dt, blk, lanes):
    """cascade_step on every lane of a lane block (model/lane_block.py), after
    prepare(memory, ref, dt) (a law's own work before the cascade, ADRC's): the same code on
    lane views, so each lane gives the bits of a single run; the loop over the lanes is
    vectorised."""
    _lanes_of_kind(prepare, feedback, update_memory, ANY_KIND, t, dt, blk, 0, lanes)


ANY_KIND = -1  # the lanes of a block differ in switching kind: each lane reads its own


@njit(cache=True, error_model="numpy", inline="always")
def _lanes_of_kind(prepare, feedback, update_memory, kind, t, dt, blk, first, end):
    """The cascade on lanes first..end-1, with switching kind `kind` (a constant the compiler
    folds) or each lane's own (ANY_KIND)."""
    for l in range(first, end):
        mem = lane(blk, B.memory, l)
        ref = lane(blk, B.ref, l)
        gains = lane(blk, B.gains, l)
        prepare(mem, ref, dt)
        switch = select(kind == ANY_KIND, int(gains[G.switch]), kind)  # folded for a constant
        cascade_step_switched(feedback, update_memory, switch, t, dt, lane(blk, B.measured, l),
                              ref, lane(blk, B.dist, l), lane(blk, B.omega_r, l)[0], mem,
                              gains, lane(blk, B.nominal, l), lane(blk, B.u, l),
                              lane(blk, B.cmd, l), lane(blk, B.diag, l))


@njit(cache=True, error_model="numpy", inline="always")
def block_switch(blk, lanes):
    """The switching kind every lane of the block has, or ANY_KIND where they differ."""
    kind = int(lane(blk, B.gains, 0)[G.switch])
    for l in range(1, lanes):
        kind = select(int(lane(blk, B.gains, l)[G.switch]) == kind, kind, ANY_KIND)
    return kind


@njit(cache=True, error_model="numpy", inline="always")
def cascade_lanes_switched(feedback, update_memory, t, dt, blk, lanes):
    """cascade_lanes for a law with a switching function (smc.py, pidsmc.py): a lane loop
    compiled for each kind, chosen per block, so a block of sign laws computes no tanh (the
    selects of cascade.switching evaluate all three forms). The batch packs each kind in blocks
    of its own (switching_kinds, the law's lane_group); a block of mixed kinds all the same
    runs each lane through its own kind's loop, one lane at a time. The same bits either way.
    A code other than sign's and sat's runs as tanh, as in cascade.switching_branching."""
    kind = block_switch(blk, lanes)
    mixed = kind == ANY_KIND
    for first in range(lanes if mixed else 1):
        end = first + 1 if mixed else lanes
        own = int(lane(blk, B.gains, first)[G.switch])  # the block's kind where not mixed
        if own == SWITCH_SIGN:
            _lanes_of_kind(_nothing_first, feedback, update_memory, SWITCH_SIGN, t, dt, blk,
                           first, end)
        elif own == SWITCH_SAT:
            _lanes_of_kind(_nothing_first, feedback, update_memory, SWITCH_SAT, t, dt, blk,
                           first, end)
        else:
            _lanes_of_kind(_nothing_first, feedback, update_memory, SWITCH_TANH, t, dt, blk,
                           first, end)


def switching_kinds(gains: np.ndarray) -> np.ndarray:
    """Each run's switching kind from its packed gains (N, G): the lane_group of a law whose
    lane form is cascade_lanes_switched, so that each kind flies in blocks of its own."""
    return gains[..., G.switch].astype(np.int64)


@njit(cache=True, error_model="numpy", inline="always")
def _nothing_first(mem, ref, dt):
    pass


@njit(cache=True, error_model="numpy", inline="always")
def cascade_lanes(feedback, update_memory, t, dt, blk, lanes):
    """cascade_lanes_with for a law with nothing to do before the cascade."""
    cascade_lanes_with(_nothing_first, feedback, update_memory, t, dt, blk, lanes)
