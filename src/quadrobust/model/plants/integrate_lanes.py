"""plants/integrate.py's explicit RK on every lane of a lane block (model/lane_block.py).

The stage state, the stage disturbance and the update are each one loop over the lanes per
state entry, and the derivative is one loop over the lanes per stage, so each loop is
element-wise and the compiler vectorises it. Every lane performs the arithmetic of
`explicit_rk` in the same order, so it gives the single run's bits. The plant's state is the
`n` rows from block row `row`, its scratch the block's work rows in `rk_work_size`'s layout.

The derivative's lane signature is that of plants/integrate.py plus a result:
``derivative(y, w_cmd, u_applied, varpi, wind, d, p, out) -> ok``, false where the stage left
the range of a call-free form (the call-free sine, say); such a lane's sub-step is then done
again by ``redo(blk, l, dstages, k, sub, h, tableau)``, a called (not inlined) function with
the single run's exact stages, before the update. The projection ``finish(y, p)`` is the single
run's.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from quadrobust.lanes import lane
from quadrobust.model import layout as L
from quadrobust.model.lane_block import B
from quadrobust.model.parts import HELD
from quadrobust.model.plants.integrate import N_DIST

H = HELD.at
_as_tuple = L.PARAMS.tuple_reader()
MAX_STAGES = 4  # the stages written out below


def stages_refusal(tableau: np.ndarray) -> str | None:
    """Why explicit_rk_lanes cannot fly this tableau (None when it can): for a plant's
    lanes_cover."""
    n = tableau.shape[1]
    return None if n <= MAX_STAGES else f"a tableau of {n} stages (the lane form has {MAX_STAGES})"


@njit(cache=True, error_model="numpy", inline="always")
def _stage(derivative, n, row, blk, lanes, s, sub, n_stage, h, tableau, dstages, k):
    """Stage s (a constant at each call site) of every lane: rk_stages' body for one s."""
    slopes = n + N_DIST
    for i in range(n):  # Y_s = y + h sum_r a_sr k_r, the single run's order of operations
        for l in range(lanes):
            lane(blk, B.work, l)[i] = lane(blk, row, l)[i]
        for r in range(s):
            c = h * tableau[s, r]
            for l in range(lanes):
                work = lane(blk, B.work, l)
                work[i] = work[i] + c * work[slopes + n * r + i]
    for j in range(N_DIST):
        dj = dstages[k, sub * n_stage + s, j]
        for l in range(lanes):
            lane(blk, B.work, l)[n + j] = dj * lane(blk, B.held, l)[H.dist_scale + j]
    for l in range(lanes):
        work = lane(blk, B.work, l)
        held = lane(blk, B.held, l)
        ok = derivative(work[0:], held[H.w_cmd:], held[H.u:], held[H.varpi],
                        (held[H.wind], held[H.wind + 1], held[H.wind + 2]), work[n:],
                        _as_tuple(lane(blk, B.plant, l)), work[slopes + n * s:])
        in_range = lane(blk, B.in_range, l)
        in_range[0] = in_range[0] * (1.0 if ok else 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def rk_update_lanes(n, row, slopes, blk, h, tableau, lanes):
    """y += h sum_s b_s k_s on every lane, in the single run's order: the n state rows from
    block row `row`, slope s of entry i at work row slopes + n s + i; the work rows 0..n-1
    (the stage state, free by now) hold the sum."""
    n_stage = tableau.shape[1]
    for i in range(n):
        for l in range(lanes):
            lane(blk, B.work, l)[i] = 0.0
        for s in range(n_stage):
            b = tableau[n_stage, s]
            for l in range(lanes):
                work = lane(blk, B.work, l)
                work[i] = work[i] + b * work[slopes + n * s + i]
        for l in range(lanes):
            state = lane(blk, row, l)
            state[i] = state[i] + h * lane(blk, B.work, l)[i]


@njit(cache=True, error_model="numpy", inline="always")
def explicit_rk_lanes(derivative, redo, finish, n, row, blk, dstages, k, substeps, h, tableau,
                      lanes):
    """explicit_rk on every lane, for tableaux of up to MAX_STAGES stages (the plant's
    lanes_cover refuses the others)."""
    n_stage = tableau.shape[1]
    slopes = n + N_DIST
    for sub in range(substeps):
        for l in range(lanes):
            lane(blk, B.in_range, l)[0] = 1.0
        _stage(derivative, n, row, blk, lanes, 0, sub, n_stage, h, tableau, dstages, k)
        if n_stage > 1:
            _stage(derivative, n, row, blk, lanes, 1, sub, n_stage, h, tableau, dstages, k)
        if n_stage > 2:
            _stage(derivative, n, row, blk, lanes, 2, sub, n_stage, h, tableau, dstages, k)
        if n_stage > 3:
            _stage(derivative, n, row, blk, lanes, 3, sub, n_stage, h, tableau, dstages, k)
        for l in range(lanes):  # rare: a stage out of a call-free form's range
            if lane(blk, B.in_range, l)[0] == 0.0:
                redo(blk, l, dstages, k, sub, h, tableau)
        rk_update_lanes(n, row, slopes, blk, h, tableau, lanes)
        for l in range(lanes):
            finish(lane(blk, row, l), _as_tuple(lane(blk, B.plant, l)))
