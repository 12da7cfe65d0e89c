"""The open-loop player: the four inputs (u_m, u_phi, u_theta, u_psi) replayed as functions of
time, for identification and for checking the plant against a known input (docs/controllers.md).

Its memory is a schedule (control/contract.py: schedule_columns): memory[0] counts the samples
and row k of memory[1:] holds the inputs of sample k, evaluated once on the run's grid by the
scenario compiler. A single run's `step` reads the row the count points at; in the lane batch
the engine keeps each distinct schedule once beside the blocks and puts the lane's row of
sample k into its memory before `step_lanes` (engine/lane_kernel.py: _schedule_rows), so both
return the same bits.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from quadrobust.control.contract import STEP_SIGNATURE
from quadrobust.errors import ConfigError
from quadrobust.lanes import lane
from quadrobust.model import layout as L
from quadrobust.model.lane_block import B

COLUMNS = len(L.INPUT_NAMES)  # the schedule's entries per sample: one per input


@njit(STEP_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    """The inputs of the sample memory[0] counts, from the schedule; no attitude command."""
    k = int(mem[0])
    for i in range(COLUMNS):
        u[i] = mem[1 + COLUMNS * k + i]
    mem[0] += 1.0
    cmd[0] = np.nan
    cmd[1] = np.nan
    return 0


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_STEP_SIGNATURE, at first use
def step_lanes(t, dt, blk, lanes):
    """step on every lane of a lane block: the engine has put the sample's row of the lane's
    schedule at memory[1 : 1 + COLUMNS]."""
    for l in range(lanes):
        mem = lane(blk, B.memory, l)
        u = lane(blk, B.u, l)
        cmd = lane(blk, B.cmd, l)
        for i in range(COLUMNS):
            u[i] = mem[1 + i]
        cmd[0] = np.nan
        cmd[1] = np.nan


def memory(gains: Any, t: np.ndarray) -> np.ndarray:
    """The count (0) and the schedule: the inputs' expressions (gains.inputs, a validated
    control/builtin.py: OpenLoopGains) on the sample times t."""
    from quadrobust.scenario.compile import evaluate_pieces

    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    mem = np.zeros(1 + COLUMNS * t.size)
    sched = mem[1:].reshape(t.size, COLUMNS)
    for i, name in enumerate(L.INPUT_NAMES):
        sched[:, i] = evaluate_pieces(getattr(gains.inputs, name), t, t, dt)
    if not np.all(np.isfinite(sched)):
        raise ConfigError("openloop inputs", "an input expression is not finite on the grid")
    return mem
