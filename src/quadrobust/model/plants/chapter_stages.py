"""The chapter plant's state layout and its RK stages without motor dynamics (plants/chapter.py):
the stage slopes of one sub-step, the sines and cosines of stage 1 reused by stages 2-4
(model/elementary), the exact redo where the call-free forms' ranges do not hold. Shared by the
plant's single-run advance and its lane form (plants/chapter_lanes.py).
"""

from __future__ import annotations

from numba import njit

from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import (
    NEAR_MAX,
    REDUCE_MAX,
    sincos,
    sincos_near,
    sincos_near_series,
    sincos_reduced,
)
from quadrobust.model.plant import derivative_trig

STATE = Layout("ChapterState", [("euler", L.STATE_NAMES), ("rotors", L.ROTOR_NAMES)])
N_BODY = L.N_STATE  # the Euler view is the body state
_PHI, _THETA, _PSI = L.V.q + L.PHI, L.V.q + L.THETA, L.V.q + L.PSI


@njit(cache=True, error_model="numpy", inline="always")
def _k(s):
    """Start of slope k_{s+1} in the fast path's scratch: after the stage state."""
    return N_BODY * (1 + s)


@njit(cache=True, error_model="numpy", inline="always")
def _slope(work, s):
    return work[_k(s) : _k(s + 1)]


@njit(cache=True, error_model="numpy", inline="always")
def _stage_derivative(s, stage, state, trig0, u, d, omega_r, plant, out, exact, drag_rate,
                      wind):
    """Derivative of RK stage s into out; returns the sub-step's stage-1 trigonometry and
    whether the trigonometry was in range.

    Stage 0 is the sub-step's state (explicit RK) and evaluates sin/cos of phi, theta, psi;
    later stages move them by their small angle offsets (model/elementary.py). `exact` is a
    constant at each call site. False, in the hot loop: the check-free forms, which call no
    libm (a call in the loop, even one never taken, made the compiler keep every live value in
    memory and halved the speed of the RK stages), and the returned flag says whether their
    ranges held. True, in _stages_exact only: the forms that fall back to libm out of range."""
    if s == 0:
        if exact:
            sphi, cphi = sincos(state[_PHI])
            sth, cth = sincos(state[_THETA])
            spsi, cpsi = sincos(state[_PSI])
            ok = True
        else:
            sphi, cphi = sincos_reduced(state[_PHI])
            sth, cth = sincos_reduced(state[_THETA])
            spsi, cpsi = sincos_reduced(state[_PSI])
            ok = ((abs(state[_PHI]) <= REDUCE_MAX) & (abs(state[_THETA]) <= REDUCE_MAX)
                  & (abs(state[_PSI]) <= REDUCE_MAX))  # false for NaN too
        trig0 = (sphi, cphi, sth, cth, spsi, cpsi)
    elif exact:
        sphi, cphi = sincos_near(stage[_PHI], state[_PHI], trig0[0], trig0[1])
        sth, cth = sincos_near(stage[_THETA], state[_THETA], trig0[2], trig0[3])
        spsi, cpsi = sincos_near(stage[_PSI], state[_PSI], trig0[4], trig0[5])
        ok = True
    else:
        sphi, cphi = sincos_near_series(stage[_PHI], state[_PHI], trig0[0], trig0[1])
        sth, cth = sincos_near_series(stage[_THETA], state[_THETA], trig0[2], trig0[3])
        spsi, cpsi = sincos_near_series(stage[_PSI], state[_PSI], trig0[4], trig0[5])
        ok = ((abs(stage[_PHI] - state[_PHI]) <= NEAR_MAX)
              & (abs(stage[_THETA] - state[_THETA]) <= NEAR_MAX)
              & (abs(stage[_PSI] - state[_PSI]) <= NEAR_MAX))
    derivative_trig(stage, u, d, omega_r, plant, out, sphi, cphi, sth, cth, spsi, cpsi,
                    drag_rate, wind)
    return trig0, ok


@njit(cache=True, error_model="numpy", inline="always")
def tableau_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
                   plant, h, tab_a, exact, drag_rate, wind):
    """The stage slopes k_1..k_S of one sub-step of any explicit tableau, into work; returns
    whether the trigonometry was in range (always true when `exact`). Y_s = y + h sum_r a_sr
    k_r without the positions, which do not enter the derivative."""
    n_stage = tab_a.shape[0]
    trig0 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # set by stage 0
    ok = True
    for s in range(n_stage):
        for i in range(_PHI, N_BODY):  # the angles and the rates
            acc_i = state[i]
            for r in range(s):
                acc_i += h * tab_a[s, r] * work[_k(r) + i]
            stage_state[i] = acc_i
        for j in range(6):
            d_stage[j] = dstages[k, sub * n_stage + s, j] * dist_scale[j]
        trig0, ok_s = _stage_derivative(s, stage_state, state, trig0, u, d_stage, omega_r, plant,
                                        _slope(work, s), exact, drag_rate, wind)
        ok = ok & ok_s
    return ok


@njit(cache=True, error_model="numpy")
def _stages_exact(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
                  plant, h, tab_a, drag_rate, wind):
    """The rare redo of a sub-step whose angles left the range of the call-free trigonometry,
    with the forms that fall back to libm. Called, not inlined, so that the libm calls stay out
    of the hot loop; the same arithmetic, so the same bits where the ranges hold."""
    tableau_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
                   plant, h, tab_a, True, drag_rate, wind)


@njit(cache=True, error_model="numpy", inline="always")
def rk4_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
               plant, h, drag_rate, wind):
    """The classic RK4 tableau's stage slopes k1..k4 written out: the common case, with the
    same arithmetic in the same order as the generic tableau loop (so the same bits) but without
    its zero terms. Returns whether the call-free trigonometry covered all stages."""
    base = 4 * sub
    trig0 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # set by stage 0
    ok = True
    for s in range(4):  # each RK4 stage uses only the previous stage's slope, a = 1/2, 1/2, 1
        if s == 0:
            src = state
        else:
            a = 1.0 if s == 3 else 0.5
            for i in range(_PHI, N_BODY):  # positions do not enter the derivative
                stage_state[i] = state[i] + h * a * work[_k(s - 1) + i]
            src = stage_state
        for j in range(6):
            d_stage[j] = dstages[k, base + s, j] * dist_scale[j]
        trig0, ok_s = _stage_derivative(s, src, state, trig0, u, d_stage, omega_r, plant,
                                        _slope(work, s), False, drag_rate, wind)
        ok = ok & ok_s
    return ok


@njit(cache=True, error_model="numpy", inline="always")
def _is_classic_rk4(tab_a, tab_b, tab_c):
    """Whether (a, b, c) is the classic RK4 tableau (a strictly lower triangular: explicit)."""
    if tab_b.size != 4:
        return False
    return (tab_c[1] == 0.5) & (tab_c[2] == 0.5) & (tab_c[3] == 1.0) & (tab_a[1, 0] == 0.5) \
        & (tab_a[2, 0] == 0.0) & (tab_a[2, 1] == 0.5) & (tab_a[3, 0] == 0.0) \
        & (tab_a[3, 1] == 0.0) & (tab_a[3, 2] == 1.0)
