"""The sampled-data loop (spec §3.5) as Numba kernels, single run and batch.

Per sample t_k: reference sample -> controller step (zero-order hold over the period) ->
actuators (mixer, optional rotor limits, varpi) -> log and metric accumulation -> RK
integration of the plant over `substeps` sub-steps with the disturbances at the stage times ->
divergence checks. The batch kernel maps the single-run kernel over runs with `prange`: there is
one copy of the physics.
"""

from __future__ import annotations

import math

from numba import float64, int64, njit, prange, void
from numba.np.unsafe.ndarray import to_fixed_tuple

from quadrobust.control.contract import STEP_TYPE
from quadrobust.engine import layout as E
from quadrobust.model import layout as L
from quadrobust.model.elementary import (
    NEAR_MAX,
    REDUCE_MAX,
    sincos,
    sincos_near,
    sincos_near_series,
    sincos_reduced,
)
from quadrobust.model.mixer import actuate
from quadrobust.model.plant import derivative_trig

_v = float64[::1]
_m = float64[:, ::1]
_t3 = float64[:, :, ::1]
SINGLE_SIGNATURE = void(STEP_TYPE, _v, _v, _v, _v, _v, _m, _t3, _m, _v, float64, int64, _m, _v,
                        _v, float64, float64, int64, _m, _v, _v, _v)
BATCH_SIGNATURE = void(STEP_TYPE, _m, _m, _m, _m, _m, _m, _t3, _m, _m, float64, int64, _m, _v, _v,
                       float64, float64, int64, _t3, _m, _m, _m)
MAX_DIAG = 64  # diagnostics a controller may write
_N_PARAMS = L.N_PARAMS


def work_size(n_stages: int) -> int:
    """Length of the work array simulate_one needs (no allocation inside the kernel)."""
    return 12 + 12 + 12 * n_stages + 4 * 6 + 2 + MAX_DIAG + 12


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate(acc, k, t, dt, state, ref, u, u_prev, omega_sq, omega, plant):
    """Whole-run metric accumulators of one sample (spec §7 formulas, rectangle rule).

    Sums are kept without the factor dt (applied once, in engine/result.py); maxima by max();
    counts by adding comparison results: no branches in the per-step path."""
    sumsq = 0.0
    for c in range(3):
        e = state[c] - ref[c]
        ae = abs(e)
        acc[E.A_ISE + c] += e * e
        acc[E.A_IAE + c] += ae
        acc[E.A_ITAE + c] += t * ae
        acc[E.A_EMAX + c] = max(acc[E.A_EMAX + c], ae)
        sumsq += e * e
    e = state[L.PSI] - ref[3]
    e = e - 2.0 * math.pi * math.ceil((e - math.pi) / (2.0 * math.pi))  # wrap to (-pi, pi]
    ae = abs(e)
    acc[E.A_ISE + 3] += e * e
    acc[E.A_IAE + 3] += ae
    acc[E.A_ITAE + 3] += t * ae
    acc[E.A_EMAX + 3] = max(acc[E.A_EMAX + 3], ae)
    acc[E.A_SUMSQ_POS] += sumsq
    first = 1.0 if k == 0 else 0.0
    hover = plant[L.P_MASS] * plant[L.P_GRAVITY]
    for i in range(4):
        acc[E.A_TV + i] += (1.0 - first) * abs(u[i] - u_prev[i])
        ui = u[i] - hover * (i == 0)
        acc[E.A_ENERGY + i] += ui * ui
        acc[E.A_UMAX + i] = max(acc[E.A_UMAX + i], abs(u[i]))
    lo2 = plant[L.P_OMEGA_MIN] * plant[L.P_OMEGA_MIN]
    hi2 = plant[L.P_OMEGA_MAX] * plant[L.P_OMEGA_MAX]
    sq_min = min(min(omega_sq[0], omega_sq[1]), min(omega_sq[2], omega_sq[3]))
    sq_max = max(max(omega_sq[0], omega_sq[1]), max(omega_sq[2], omega_sq[3]))
    acc[E.A_SAT] += (sq_min < lo2) | (sq_max > hi2)
    acc[E.A_NEG] += sq_min < 0.0
    w0, w1, w2, w3 = omega[0], omega[1], omega[2], omega[3]
    acc[E.A_PEAK_OMEGA] = max(acc[E.A_PEAK_OMEGA], max(max(w0, w1), max(w2, w3)))
    acc[E.A_AERO] += plant[L.P_DRAG] * (w0 * w0 * w0 + w1 * w1 * w1 + w2 * w2 * w2 + w3 * w3 * w3)
    acc[E.A_MAX_TILT] = max(acc[E.A_MAX_TILT], math.sqrt(state[3] * state[3] + state[4] * state[4]))
    acc[E.A_N] += 1.0


@njit(cache=True, error_model="numpy", inline="always")
def _check(state, max_position, max_speed):
    """Divergence status of the state. The common case is one pass of comparisons that are all
    false for NaN (so they also prove the state finite); only a failing state is examined
    again, in the order of the codes."""
    ok = math.isfinite(state[5]) and abs(state[3]) < 0.5 * math.pi and abs(state[4]) < 0.5 * math.pi
    for i in range(3):
        ok = ok & (abs(state[i]) <= max_position)
    for i in range(6, 12):
        ok = ok & (abs(state[i]) <= max_speed)
    if ok:
        return E.STATUS_OK
    for i in range(12):
        if not math.isfinite(state[i]):
            return E.STATUS_NONFINITE
    if abs(state[3]) >= 0.5 * math.pi or abs(state[4]) >= 0.5 * math.pi:
        return E.STATUS_TILT
    for i in range(3):
        if abs(state[i]) > max_position:
            return E.STATUS_POSITION
    return E.STATUS_SPEED


@njit(cache=True, error_model="numpy", inline="always")
def _stage_derivative(s, stage, state, trig0, u, d, omega_r, plant, out, exact):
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
            sphi, cphi = sincos(state[3])
            sth, cth = sincos(state[4])
            spsi, cpsi = sincos(state[5])
            ok = True
        else:
            sphi, cphi = sincos_reduced(state[3])
            sth, cth = sincos_reduced(state[4])
            spsi, cpsi = sincos_reduced(state[5])
            ok = ((abs(state[3]) <= REDUCE_MAX) & (abs(state[4]) <= REDUCE_MAX)
                  & (abs(state[5]) <= REDUCE_MAX))  # false for NaN too
        trig0 = (sphi, cphi, sth, cth, spsi, cpsi)
    elif exact:
        sphi, cphi = sincos_near(stage[3], state[3], trig0[0], trig0[1])
        sth, cth = sincos_near(stage[4], state[4], trig0[2], trig0[3])
        spsi, cpsi = sincos_near(stage[5], state[5], trig0[4], trig0[5])
        ok = True
    else:
        sphi, cphi = sincos_near_series(stage[3], state[3], trig0[0], trig0[1])
        sth, cth = sincos_near_series(stage[4], state[4], trig0[2], trig0[3])
        spsi, cpsi = sincos_near_series(stage[5], state[5], trig0[4], trig0[5])
        ok = ((abs(stage[3] - state[3]) <= NEAR_MAX) & (abs(stage[4] - state[4]) <= NEAR_MAX)
              & (abs(stage[5] - state[5]) <= NEAR_MAX))
    derivative_trig(stage, u, d, omega_r, plant, out, sphi, cphi, sth, cth, spsi, cpsi)
    return trig0, ok


@njit(cache=True, error_model="numpy", inline="always")
def _stage_state(s, state, stage_state, work, h, tab_a):
    """Y_s = y + h * sum_r a_sr k_r (explicit tableau), into stage_state; without the positions,
    which do not enter the derivative (their stage slopes are the stage velocities)."""
    for i in range(3, 12):
        acc_i = state[i]
        for r in range(s):
            acc_i += h * tab_a[s, r] * work[24 + 12 * r + i]
        stage_state[i] = acc_i


@njit(cache=True, error_model="numpy", inline="always")
def tableau_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
                   plant, h, tab_a, exact):
    """The stage slopes k_1..k_S of one sub-step of any explicit tableau, into work; returns
    whether the trigonometry was in range (always true when `exact`)."""
    n_stage = tab_a.shape[0]
    trig0 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # set by stage 0
    ok = True
    for s in range(n_stage):
        _stage_state(s, state, stage_state, work, h, tab_a)
        for j in range(6):
            d_stage[j] = dstages[k, sub * n_stage + s, j] * dist_scale[j]
        trig0, ok_s = _stage_derivative(s, stage_state, state, trig0, u, d_stage, omega_r, plant,
                                        work[24 + 12 * s : 36 + 12 * s], exact)
        ok = ok & ok_s
    return ok


@njit(cache=True, error_model="numpy")
def _stages_exact(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
                  plant, h, tab_a):
    """The rare redo of a sub-step whose angles left the range of the call-free trigonometry,
    with the forms that fall back to libm. Called, not inlined, so that the libm calls stay out
    of the hot loop; the same arithmetic, so the same bits where the ranges hold."""
    tableau_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
                   plant, h, tab_a, True)


@njit(cache=True, error_model="numpy", inline="always")
def rk4_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage, u, omega_r,
               plant, h):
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
            prev = work[24 + 12 * (s - 1) : 36 + 12 * (s - 1)]
            for i in range(3, 12):  # positions do not enter the derivative (_stage_state)
                stage_state[i] = state[i] + h * a * prev[i]
            src = stage_state
        for j in range(6):
            d_stage[j] = dstages[k, base + s, j] * dist_scale[j]
        trig0, ok_s = _stage_derivative(s, src, state, trig0, u, d_stage, omega_r, plant,
                                        work[24 + 12 * s : 36 + 12 * s], False)
        ok = ok & ok_s
    return ok


@njit(SINGLE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def simulate_one(step, x0, plant, nominal, gains, memory, ref, dstages, dsamples, dist_scale, dt,
                 substeps, tab_a, tab_b, tab_c, max_position, max_speed, log_every, log, acc,
                 status, work):
    """One closed-loop run. Writes `log` rows (every `log_every` samples; none if log has no
    rows), the accumulators `acc` and `status` = [code, k at stop, t at stop, rows logged].

    `work` (length work_size(stages)) holds every buffer: the kernel allocates nothing and runs
    without reference counting (_nrt=False), which halves the cost of a step.
    """
    n = ref.shape[0] - 1
    n_stage = tab_b.size
    h = dt / substeps
    n_diag = log.shape[1] - E.N_LOG_BASE
    state = work[0:12]
    stage_state = work[12:24]
    o = 24 + 12 * n_stage
    u = work[o : o + 4]
    u_applied = work[o + 4 : o + 8]
    u_prev = work[o + 8 : o + 12]
    omega_sq = work[o + 12 : o + 16]
    omega = work[o + 16 : o + 20]
    scratch = work[o + 20 : o + 24]
    cmd = work[o + 24 : o + 26]
    diag = work[o + 26 : o + 26 + MAX_DIAG]
    d_now = work[o + 26 + MAX_DIAG : o + 32 + MAX_DIAG]
    d_stage = work[o + 32 + MAX_DIAG : o + 38 + MAX_DIAG]
    for i in range(work.size):
        work[i] = 0.0
    for i in range(12):
        state[i] = x0[i]
    # the plant's parameters as a tuple: values the compiler keeps in registers, where the
    # array's entries would be re-read after every store into the work arrays (possible alias)
    plant_t = to_fixed_tuple(plant, _N_PARAMS)
    omega_r = 0.0
    classic_rk4 = n_stage == 4 and tab_c[1] == 0.5 and tab_c[2] == 0.5 and tab_c[3] == 1.0
    for s in range(n_stage):
        for r in range(n_stage):
            expect = 0.5 if (s, r) in ((1, 0), (2, 1)) else (1.0 if (s, r) == (3, 2) else 0.0)
            if n_stage == 4 and tab_a[s, r] != expect:
                classic_rk4 = False
    rows = 0
    code = E.STATUS_OK
    k_stop = n
    for i in range(acc.size):
        acc[i] = 0.0
    for k in range(n + 1):
        t = k * dt
        for j in range(6):
            d_now[j] = dsamples[k, j] * dist_scale[j]
        step(t, dt, state, ref[k], d_now, omega_r, memory, gains, nominal, u, cmd, diag)
        for i in range(4):
            if not math.isfinite(u[i]):
                code = E.STATUS_CONTROL_NONFINITE
        if code != E.STATUS_OK:
            k_stop = k
            break
        omega_r_new, saturated = actuate(u, plant_t, omega_sq, omega, u_applied, scratch)
        if log.shape[0] > 0 and k % log_every == 0:
            row = log[rows]
            row[E.C_T] = t
            for i in range(12):
                row[E.C_STATE + i] = state[i]
            for i in range(4):
                row[E.C_REF + i] = ref[k, i]
                row[E.C_U + i] = u_applied[i]
                row[E.C_ROTOR + i] = omega[i]
            row[E.C_ATT_REF] = cmd[0]
            row[E.C_ATT_REF + 1] = cmd[1]
            row[E.C_OMEGA_R] = omega_r_new
            for j in range(6):
                row[E.C_DIST + j] = d_now[j]
            for i in range(n_diag):
                row[E.N_LOG_BASE + i] = diag[i]
            rows += 1
        if k == n:
            break
        _accumulate(acc, k, t, dt, state, ref[k], u_applied, u_prev, omega_sq, omega, plant_t)
        for i in range(4):
            u_prev[i] = u_applied[i]
        omega_r = omega_r_new
        for sub in range(substeps):  # explicit RK over the period, inputs held (ZOH)
            if classic_rk4:
                ok = rk4_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage,
                                u_applied, omega_r, plant_t, h)
            else:
                ok = tableau_stages(state, stage_state, work, dstages, k, sub, dist_scale,
                                    d_stage, u_applied, omega_r, plant_t, h, tab_a, False)
            if not ok:  # an angle outside the call-free formulas' range (rare): redo the stages
                _stages_exact(state, stage_state, work, dstages, k, sub, dist_scale, d_stage,
                              u_applied, omega_r, plant_t, h, tab_a)
            if classic_rk4:  # y + h * sum_s b_s k_s, the same bits in both forms
                for i in range(12):
                    state[i] += h * (tab_b[0] * work[24 + i] + tab_b[1] * work[36 + i]
                                     + tab_b[2] * work[48 + i] + tab_b[3] * work[60 + i])
            else:
                for i in range(12):
                    inc = 0.0
                    for s in range(n_stage):
                        inc += tab_b[s] * work[24 + 12 * s + i]
                    state[i] += h * inc
        code = _check(state, max_position, max_speed)
        if code != E.STATUS_OK:
            k_stop = k + 1
            break
    status[0] = code
    status[1] = k_stop
    status[2] = k_stop * dt
    status[3] = rows


@njit(BATCH_SIGNATURE, cache=True, error_model="numpy", parallel=True)
def simulate_batch(step, x0, plant, nominal, gains, memory, ref, dstages, dsamples, dist_scale,
                   dt, substeps, tab_a, tab_b, tab_c, max_position, max_speed, log_every, logs,
                   acc, status, work):
    """Runs i = 0..N-1 in parallel, each with its own plant, nominal, gains, memory, x0 and
    disturbance scale; the scenario arrays are shared."""
    for i in prange(x0.shape[0]):
        simulate_one(step, x0[i], plant[i], nominal[i], gains[i], memory[i], ref, dstages,
                     dsamples, dist_scale[i], dt, substeps, tab_a, tab_b, tab_c, max_position,
                     max_speed, log_every, logs[i], acc[i], status[i], work[i])
