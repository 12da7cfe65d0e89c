"""The chapter plant's advance on every lane of a lane block (model/lane_block.py). Runs with
motor dynamics fly plants/chapter_lagged.py's lane form (any explicit tableau of up to 4
stages). Runs without fly this one: `advance_inline` of plants/chapter.py reordered so that
each RK stage is one loop over the lanes (the loop the compiler vectorises), the rare exact
redo of a sub-step whose angles left the range of the call-free trigonometry is done lane by
lane after the stages, and the update is one more loop. The classic RK4 tableau has its
stages written out, as `rk4_stages` has; any other explicit tableau of up to 4 stages takes
`tableau_stages`' loops, each operation one loop over the lanes. Each lane performs the
arithmetic of `advance_inline` in the same order, so it gives the same bits
(tests/test_lane_engine.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from quadrobust.lanes import lane
from quadrobust.model import layout as L
from quadrobust.model.lane_block import MAX_WORK, B
from quadrobust.model.parts import HELD
from quadrobust.model.plant import rotor_drag_rate
from quadrobust.model.plants import chapter_lagged
from quadrobust.model.plants.chapter_stages import (
    _is_classic_rk4,
    _k,
    _stage_derivative,
    _stages_exact,
)
from quadrobust.model.plants.integrate_lanes import MAX_STAGES, rk_update_lanes, stages_refusal

H = HELD.at
_as_tuple = L.PARAMS.tuple_reader()
D_STAGE = _k(MAX_STAGES)  # work rows after the slopes: the stage's disturbance
TRIG = D_STAGE + 6  # then the sub-step's stage-1 trigonometry
assert TRIG + 6 <= MAX_WORK
N_BODY = L.N_STATE


@njit(cache=True, error_model="numpy", inline="always")
def _lane_slope(blk, l, kind, src, s):
    """Lane l's slope of stage s at the stage state src, the stage disturbance in the work
    rows; kind (a constant at each call site) is 0 for stage 0, which keeps its sines and
    cosines in the work rows for the later stages, and 1 for the later stages, which move
    them (chapter_stages._stage_derivative). A stage out of their range marks the lane."""
    state = lane(blk, B.state, l)
    held = lane(blk, B.held, l)
    work = lane(blk, B.work, l)
    plant_t = _as_tuple(lane(blk, B.plant, l))
    trig = work[TRIG:]
    trig0 = (trig[0], trig[1], trig[2], trig[3], trig[4], trig[5])
    drag_rate = rotor_drag_rate(state[N_BODY:], plant_t)  # rotors held: no lag
    wind = (held[H.wind], held[H.wind + 1], held[H.wind + 2])
    trig0, ok = _stage_derivative(kind, src, state, trig0, held[H.u:], work[D_STAGE:],
                                  held[H.varpi], plant_t, work[_k(s):], False, drag_rate, wind)
    # by constant indices: a loop over a tuple compiles to a switch, which keeps a lane loop scalar
    trig[0], trig[1], trig[2], trig[3], trig[4], trig[5] = trig0
    in_range = lane(blk, B.in_range, l)
    in_range[0] = in_range[0] * (1.0 if ok else 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _stage(blk, l, s, h, d0, d1, d2, d3, d4, d5):
    """RK4 stage s (a constant at each call site) of lane l: rk4_stages' body for one s."""
    state = lane(blk, B.state, l)
    work = lane(blk, B.work, l)
    dist_scale = lane(blk, B.held, l)[H.dist_scale:]
    stage_state = work[0:]
    d_stage = work[D_STAGE:]
    if s == 0:
        src = state
    else:
        a = 1.0 if s == 3 else 0.5
        for i in range(L.V.q + L.PHI, N_BODY):  # positions do not enter the derivative
            stage_state[i] = state[i] + h * a * work[_k(s - 1) + i]
        src = stage_state
    d_stage[0] = d0 * dist_scale[0]
    d_stage[1] = d1 * dist_scale[1]
    d_stage[2] = d2 * dist_scale[2]
    d_stage[3] = d3 * dist_scale[3]
    d_stage[4] = d4 * dist_scale[4]
    d_stage[5] = d5 * dist_scale[5]
    _lane_slope(blk, l, s, src, s)


@njit(cache=True, error_model="numpy", inline="always")
def _four_stages(blk, lanes, h, dstages, k, base):
    """The four RK4 stages in one loop over the lanes: the compiler keeps a stage's slopes and
    trigonometry in registers for the next stage (fewer loads than a loop per stage)."""
    d = dstages[k]
    a0, a1, a2, a3, a4, a5 = d[base, 0], d[base, 1], d[base, 2], d[base, 3], d[base, 4], d[base, 5]
    b0, b1, b2, b3, b4, b5 = (d[base + 1, 0], d[base + 1, 1], d[base + 1, 2], d[base + 1, 3],
                              d[base + 1, 4], d[base + 1, 5])
    c0, c1, c2, c3, c4, c5 = (d[base + 2, 0], d[base + 2, 1], d[base + 2, 2], d[base + 2, 3],
                              d[base + 2, 4], d[base + 2, 5])
    e0, e1, e2, e3, e4, e5 = (d[base + 3, 0], d[base + 3, 1], d[base + 3, 2], d[base + 3, 3],
                              d[base + 3, 4], d[base + 3, 5])
    for l in range(lanes):
        _stage(blk, l, 0, h, a0, a1, a2, a3, a4, a5)
        _stage(blk, l, 1, h, b0, b1, b2, b3, b4, b5)
        _stage(blk, l, 2, h, c0, c1, c2, c3, c4, c5)
        _stage(blk, l, 3, h, e0, e1, e2, e3, e4, e5)


@njit(cache=True, error_model="numpy")
def _stage_slope(blk, lanes, s):
    """_lane_slope of stage s on every lane: one lane loop for stage 0 and one for every later
    stage (s a variable), so the branch on the stage is outside the loops that vectorise.
    Called, not inlined: inlined once per stage, the plant's lane form took 86 s to compile,
    not 68."""
    if s == 0:
        for l in range(lanes):
            _lane_slope(blk, l, 0, lane(blk, B.work, l)[0:], 0)
    else:
        for l in range(lanes):
            _lane_slope(blk, l, 1, lane(blk, B.work, l)[0:], s)


@njit(cache=True, error_model="numpy", inline="always")
def _tableau_stage(blk, lanes, s, sub, n_stage, h, tableau, dstages, k):
    """Stage s of an explicit tableau on every lane: chapter_stages.tableau_stages' body for
    one s, each operation one loop over the lanes in the single run's order."""
    for i in range(L.V.q + L.PHI, N_BODY):  # Y_s = y + h sum_r a_sr k_r without the positions
        for l in range(lanes):
            lane(blk, B.work, l)[i] = lane(blk, B.state, l)[i]
        for r in range(s):
            c = h * tableau[s, r]
            for l in range(lanes):
                work = lane(blk, B.work, l)
                work[i] = work[i] + c * work[_k(r) + i]
    for j in range(6):
        dj = dstages[k, sub * n_stage + s, j]
        for l in range(lanes):
            lane(blk, B.work, l)[D_STAGE + j] = dj * lane(blk, B.held, l)[H.dist_scale + j]
    _stage_slope(blk, lanes, s)


@njit(cache=True, error_model="numpy", inline="always")
def _tableau_advance(blk, dstages, k, substeps, h, tableau, lanes):
    """advance_inline's sub-steps under an explicit tableau of up to MAX_STAGES stages other
    than the classic RK4 (lanes_cover refuses more, which the work rows would not hold): the
    stages, the exact redo of the lanes
    that need it, then y + h sum_s b_s k_s (the stage state's rows hold the sum)."""
    n_stage = tableau.shape[1]
    tab_a = tableau[:n_stage]
    for sub in range(substeps):
        for l in range(lanes):
            lane(blk, B.in_range, l)[0] = 1.0
        for s in range(n_stage):
            _tableau_stage(blk, lanes, s, sub, n_stage, h, tableau, dstages, k)
        for l in range(lanes):  # rare: an angle out of range, the exact forms (libm)
            if lane(blk, B.in_range, l)[0] == 0.0:
                _redo(blk, l, dstages, k, sub, h, tab_a)
        rk_update_lanes(N_BODY, B.state, _k(0), blk, h, tableau, lanes)  # _k(s) = _k(0) + 12 s


@njit(cache=True, error_model="numpy")
def _redo(blk, l, dstages, k, sub, h, tab_a):
    """The exact redo of lane l's sub-step (advance_inline's `if not ok`), called, not inlined."""
    state = lane(blk, B.state, l)
    held = lane(blk, B.held, l)
    work = lane(blk, B.work, l)
    plant_t = _as_tuple(lane(blk, B.plant, l))
    _stages_exact(state, work[0:], work, dstages, k, sub, held[H.dist_scale:], work[D_STAGE:],
                  held[H.u:], held[H.varpi], plant_t, h, tab_a,
                  rotor_drag_rate(state[N_BODY:], plant_t),
                  (held[H.wind], held[H.wind + 1], held[H.wind + 2]))


@njit(cache=True, error_model="numpy", _nrt=False)  # for LANE_ADVANCE_SIGNATURE, at first use
def advance_lanes(blk, dstages, k, substeps, h, tableau, lanes):
    """plants/chapter.py's advance on every lane: advance_inline (no motor dynamics) or
    chapter_lagged's lane form. Every lane of a block has motor dynamics or none (lane_group),
    so lane 0 says which."""
    if lane(blk, B.plant, 0)[L.P.lag_on] != 0.0:
        chapter_lagged.advance_lanes(blk, dstages, k, substeps, h, tableau, lanes)
        return
    n = tableau.shape[1]
    if not _is_classic_rk4(tableau[:n], tableau[n], tableau[n + 1]):  # advance_inline's test
        _tableau_advance(blk, dstages, k, substeps, h, tableau, lanes)
        return
    tab_a = tableau[:4]
    b0, b1, b2, b3 = tableau[4, 0], tableau[4, 1], tableau[4, 2], tableau[4, 3]
    for sub in range(substeps):
        base = 4 * sub
        for l in range(lanes):
            lane(blk, B.in_range, l)[0] = 1.0
        _four_stages(blk, lanes, h, dstages, k, base)
        for l in range(lanes):  # rare: an angle out of range, the exact forms (libm)
            if lane(blk, B.in_range, l)[0] == 0.0:
                _redo(blk, l, dstages, k, sub, h, tab_a)
        for l in range(lanes):  # y + h * sum_s b_s k_s, as advance_inline
            state = lane(blk, B.state, l)
            work = lane(blk, B.work, l)
            for i in range(N_BODY):
                state[i] += h * (b0 * work[_k(0) + i] + b1 * work[_k(1) + i]
                                 + b2 * work[_k(2) + i] + b3 * work[_k(3) + i])


def lane_group(plants: np.ndarray) -> np.ndarray:
    """1 for a run with motor dynamics, 0 without: the two fly in blocks of their own, since
    advance_lanes reads lane 0's lag_on for its whole block."""
    return (plants[..., L.P.lag_on] != 0.0).astype(np.int64)


def lanes_cover(plants: np.ndarray, tableau: np.ndarray) -> str | None:
    """None when the lane form flies these runs, else why not (the per-vehicle batch does)."""
    lagged = plants[..., L.P.lag_on] != 0.0
    why = stages_refusal(tableau)
    if why is None:
        return None
    return f"motor dynamics under {why}" if np.any(lagged) else why
