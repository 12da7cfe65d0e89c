"""The sampled-data loop (spec §3.5) as Numba kernels, single run and batch.

Per sample t_k: measure (the controller's view of the plant) -> controller step (zero-order
hold over the period) -> actuate (mixer, rotor limits, rotor speeds at the sample) -> log and
metric accumulation -> plant.advance over the period (RK sub-steps, disturbances at the stage
times) -> plant.observe (the Euler view of the new state) -> divergence checks. The plant, the
actuators and the measurement model are parts (model/parts.py) passed in as first-class
functions like the controller's step, so one cached kernel serves every combination. The batch
kernel maps the single-run kernel over runs with `prange`: there is one copy of the loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import float64, int64, njit, prange, void

from quadrobust.control.contract import STEP_TYPE
from quadrobust.engine import layout as E
from quadrobust.model import layout as L
from quadrobust.model.actuators import actuate_rotors_inline, signed_sqrt
from quadrobust.model.parts import (
    ACTUATE_TYPE,
    ADVANCE_TYPE,
    HELD,
    MEASURE_TYPE,
    OBSERVE_TYPE,
)
from quadrobust.model.plants.chapter import advance_inline as chapter_advance
from quadrobust.model.weather import WX, turbulence_sample, turbulence_start

_v = float64[::1]
_iv = int64[::1]
_m = float64[:, ::1]
_t3 = float64[:, :, ::1]
SINGLE_SIGNATURE = void(STEP_TYPE, ADVANCE_TYPE, OBSERVE_TYPE, MEASURE_TYPE, ACTUATE_TYPE,
                        _v, _v, _v, _v, _v, _v, _v, _m, _t3, _m, _v, _m, _v, float64, int64, _m,
                        float64, float64, int64, _iv, int64, int64, _m, _v, _v, _v)
BATCH_SIGNATURE = void(STEP_TYPE, ADVANCE_TYPE, OBSERVE_TYPE, MEASURE_TYPE, ACTUATE_TYPE,
                       _m, _m, _m, _m, _m, _m, _m, _m, _t3, _m, _m, _m, _m, float64, int64, _m,
                       float64, float64, int64, _iv, int64, int64, _t3, _m, _m, _m)
MAX_DIAG = E.MAX_DIAG
W = E.W
C = E.C
A = E.A
V = L.V
P = L.P
H = HELD.at
_as_tuple = L.PARAMS.tuple_reader()
# shortcuts, a bit set constant over a run: the plant's state starts with its Euler view (no
# observe call, the view is that slice); the controller sees the true view (no measure call)
VIEW_IS_STATE = 1
PERFECT_SENSING = 2
# and the built-in default parts, run in place (inlined) instead of through their pointers: the
# same functions, so the same bits (tests/test_parts.py), without the call (design-notes 24)
CHAPTER_PLANT = 4
BUILTIN_ACTUATORS = 8
# the run has wind (model/weather.py): the air velocity is computed per sample and logged
WIND = 16
# the log holds the measured view (a run whose controller sees a measurement model's output)
LOG_MEASURED = 32
# the plant flies every attitude (Plant.all_attitudes): no stop at |roll| or |pitch| = pi/2
ALL_ATTITUDES = 64


def work_size(plant_state: int, plant_work: int) -> int:
    """Length of the work array simulate_one needs (no allocation inside the kernel): the
    engine's part (engine/layout.py: WORK), the plant's state, the plant's scratch."""
    return E.WORK.size + plant_state + plant_work


@njit(cache=True, error_model="numpy", inline="always")
def write_log_row(row, t, view, ref, u_applied, rotors, wsq, cmd, omega_r_new, dist, state,
                  log_index, held, n_wind, measured, n_meas, diag, n_diag):
    """One log row in the columns of engine/layout.py (C): t, the Euler view, the reference,
    the applied inputs, the rotor speeds and their commands, the attitude setpoint, varpi, the
    disturbance, then the plant's logged states, the wind (n_wind), the measured view (n_meas)
    and the diagnostics (n_diag). simulate_one and the lane kernel's _write_logs both write
    their rows here (arrays or a lane's views), so the logs are the same bits."""
    row[C.t] = t
    for i in range(L.N_STATE):
        row[C.state + i] = view[i]
    for i in range(4):
        row[C.ref + i] = ref[L.R.r + i]
        row[C.u + i] = u_applied[i]
        row[C.rotor + i] = rotors[i]
        row[C.rotor_cmd + i] = signed_sqrt(wsq[i])  # as commanded, before limits
    row[C.att_ref] = cmd[0]
    row[C.att_ref + 1] = cmd[1]
    row[C.omega_r] = omega_r_new
    for j in range(6):
        row[C.dist + j] = dist[j]
    col = E.N_LOG_BASE
    for i in range(log_index.size):
        row[col + i] = state[log_index[i]]
    col += log_index.size
    for i in range(n_wind):
        row[col + i] = held[H.wind + i]
    col += n_wind
    for i in range(n_meas):
        row[col + i] = measured[i]
    col += n_meas
    for i in range(n_diag):
        row[col + i] = diag[i]


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate(acc, k, t, view, ref, u, u_prev, wsq, rotors, plant):
    """Whole-run metric accumulators of one sample (spec §7 formulas, rectangle rule).

    Sums are kept without the factor dt (applied once, in engine/result.py); maxima by max();
    counts by adding comparison results: no branches in the per-step path."""
    sumsq = 0.0
    for c in range(3):
        e = view[V.q + c] - ref[L.R.r + c]
        ae = abs(e)
        acc[A.ise + c] += e * e
        acc[A.iae + c] += ae
        acc[A.itae + c] += t * ae
        acc[A.emax + c] = max(acc[A.emax + c], ae)
        sumsq += e * e
    e = view[V.q + L.PSI] - ref[L.R.r + 3]
    e = e - 2.0 * math.pi * np.ceil((e - math.pi) / (2.0 * math.pi))  # wrap to (-pi, pi]
    ae = abs(e)
    acc[A.ise + 3] += e * e
    acc[A.iae + 3] += ae
    acc[A.itae + 3] += t * ae
    acc[A.emax + 3] = max(acc[A.emax + 3], ae)
    acc[A.sumsq_pos] += sumsq
    first = 1.0 if k == 0 else 0.0
    hover = plant[P.mass] * plant[P.gravity]
    for i in range(4):
        acc[A.tv + i] += (1.0 - first) * abs(u[i] - u_prev[i])
        ui = u[i] - hover * (i == 0)
        acc[A.energy + i] += ui * ui
        acc[A.umax + i] = max(acc[A.umax + i], abs(u[i]))
    # infeasible: a commanded Omega^2 below omega_min^2 (negative included) or above omega_max^2
    lo2 = plant[P.omega_min] * plant[P.omega_min]
    hi2 = plant[P.omega_max] * plant[P.omega_max]
    sq_min = min(min(wsq[0], wsq[1]), min(wsq[2], wsq[3]))
    sq_max = max(max(wsq[0], wsq[1]), max(wsq[2], wsq[3]))
    acc[A.infeasible] += (sq_min < lo2) | (sq_max > hi2)
    acc[A.negative] += sq_min < 0.0
    w0, w1, w2, w3 = abs(rotors[0]), abs(rotors[1]), abs(rotors[2]), abs(rotors[3])
    acc[A.peak_omega] = max(acc[A.peak_omega], max(max(w0, w1), max(w2, w3)))
    acc[A.aero_energy] += plant[P.drag] * (w0 * w0 * w0 + w1 * w1 * w1 + w2 * w2 * w2
                                           + w3 * w3 * w3)
    phi = view[V.q + L.PHI]
    theta = view[V.q + L.THETA]
    acc[A.max_tilt] = max(acc[A.max_tilt], math.sqrt(phi * phi + theta * theta))
    acc[A.n] += 1.0


@njit(cache=True, error_model="numpy", inline="always")
def _check(view, max_position, max_speed, tilt_limit):
    """Divergence status of the Euler view. The common case is one pass of comparisons that are
    all false for NaN (so they also prove the view finite); only a failing view is examined
    again, in the order of the codes."""
    phi = view[V.q + L.PHI]
    theta = view[V.q + L.THETA]
    ok = math.isfinite(view[V.q + L.PSI]) and abs(phi) < tilt_limit \
        and abs(theta) < tilt_limit
    for i in range(3):
        ok = ok & (abs(view[V.q + i]) <= max_position)
    for i in range(L.N_CHANNELS):
        ok = ok & (abs(view[V.dq + i]) <= max_speed)
    if ok:
        return E.STATUS_OK
    for i in range(L.N_STATE):
        if not math.isfinite(view[i]):
            return E.STATUS_NONFINITE
    if abs(phi) >= tilt_limit or abs(theta) >= tilt_limit:
        return E.STATUS_TILT
    for i in range(3):
        if abs(view[V.q + i]) > max_position:
            return E.STATUS_POSITION
    return E.STATUS_SPEED


@njit(SINGLE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def simulate_one(step, advance, observe, measure, actuate, x0, plant, nominal, gains, memory,
                 mparams, mstate, ref, dstages, dsamples, dist_scale, wind, weather, dt,
                 substeps, tableau, max_position, max_speed, rotor_offset, log_index, shortcuts,
                 log_every, log, acc, status, work):
    """One closed-loop run from the plant state x0. Writes `log` rows (every `log_every`
    samples; none if log has no rows), the accumulators `acc` and `status` = [code, k at stop,
    t at stop, rows logged]. `log_index` lists the plant state entries logged after the base
    columns, then come the wind (bit WIND) and the measured view (bit LOG_MEASURED),
    then the diagnostics; `rotor_offset` is where the plant's state keeps its four rotor
    speeds; `shortcuts` the bits below (the same results, fewer copies and calls). `wind`
    (N+1, 6) is the mean wind and the gusts at the samples, `weather` the run's vector
    (model/weather.py: WEATHER, its gust scale and turbulence).

    `work` (length work_size) holds every buffer: the kernel allocates nothing and runs without
    reference counting (_nrt=False), which halves the cost of a step.
    """
    n = ref.shape[0] - 1
    h = dt / substeps
    n_state = x0.size
    n_plant_log = log_index.size
    wind_on = (shortcuts & WIND) != 0
    perfect = (shortcuts & PERFECT_SENSING) != 0
    n_wind_log = 3 if wind_on else 0
    n_meas_log = L.N_STATE if (shortcuts & LOG_MEASURED) != 0 else 0
    n_diag = log.shape[1] - E.N_LOG_BASE - n_plant_log - n_wind_log - n_meas_log
    for i in range(work.size):
        work[i] = 0.0
    view = work[W.euler : W.euler + L.N_STATE]
    measured = work[W.measured : W.measured + L.N_STATE]
    held = work[W.held : W.held + H.size]
    u_applied = held[H.u : H.u + 4]
    u = work[W.u : W.u + 4]
    u_prev = work[W.u_prev : W.u_prev + 4]
    wsq = work[W.wsq : W.wsq + 4]
    cmd = work[W.cmd : W.cmd + 2]
    diag = work[W.diag : W.diag + MAX_DIAG]
    d_now = work[W.d_now : W.d_now + 6]
    turb_x = work[W.turbulence : W.turbulence + 9]
    turb_scratch = work[W.turb_scratch : W.turb_scratch + 6]
    turb_now = work[W.turb_now : W.turb_now + 3]
    state = work[W.size : W.size + n_state]
    plant_work = work[W.size + n_state :]
    rotors = state[rotor_offset : rotor_offset + 4]
    for i in range(n_state):
        state[i] = x0[i]
    for j in range(6):
        held[H.dist_scale + j] = dist_scale[j]
    view_is_state = (shortcuts & VIEW_IS_STATE) != 0
    tilt_limit = math.inf if (shortcuts & ALL_ATTITUDES) != 0 else 0.5 * math.pi
    if view_is_state:
        view = state[0 : L.N_STATE]
    else:
        observe(state, plant, view)
    turbulent = wind_on and weather[WX.turbulence_on] != 0.0
    if turbulent:
        turbulence_start(weather, turb_x)
    gust_scale = weather[WX.gust_scale]
    inline_plant = (shortcuts & CHAPTER_PLANT) != 0
    plant_t = _as_tuple(plant)  # in registers for the parts run in place (no alias with work)
    inline_actuators = (shortcuts & BUILTIN_ACTUATORS) != 0
    if perfect:
        measured = view
    omega_r = 0.0
    rows = 0
    code = E.STATUS_OK
    k_stop = n
    for i in range(acc.size):
        acc[i] = 0.0
    for k in range(n + 1):
        t = k * dt
        for j in range(6):
            d_now[j] = dsamples[k, j] * dist_scale[j]
        if wind_on:  # the air velocity of sample k, held over the period (model/weather.py)
            if turbulent:
                turbulence_sample(weather, k, turb_x, turb_scratch, turb_now)
            for j in range(3):
                held[H.wind + j] = wind[k, j] + gust_scale * wind[k, 3 + j] + turb_now[j]
        if not perfect:
            measure(t, view, mparams, mstate, measured)
        step(t, dt, measured, ref[k], d_now, omega_r, memory, gains, nominal, u, cmd, diag)
        for i in range(4):
            if not math.isfinite(u[i]):
                code = E.STATUS_CONTROL_NONFINITE
        if code != E.STATUS_OK:
            k_stop = k
            break
        if inline_actuators:
            omega_r_new = actuate_rotors_inline(u, plant_t, rotors, held, wsq)
        else:
            omega_r_new = actuate(u, plant, rotors, held, wsq)
        if log.shape[0] > 0 and k % log_every == 0:
            write_log_row(log[rows], t, view, ref[k], u_applied, rotors, wsq, cmd, omega_r_new,
                          d_now, state, log_index, held, n_wind_log, measured, n_meas_log, diag,
                          n_diag)
            rows += 1
        if k == n:
            break
        _accumulate(acc, k, t, view, ref[k], u_applied, u_prev, wsq, rotors, plant_t)
        for i in range(4):
            u_prev[i] = u_applied[i]
        omega_r = omega_r_new
        held[H.varpi] = omega_r
        if inline_plant:
            chapter_advance(state, held, plant_t, dstages, k, substeps, h, tableau, plant_work)
        else:
            advance(state, held, plant, dstages, k, substeps, h, tableau, plant_work)
        if not view_is_state:
            observe(state, plant, view)
        code = _check(view, max_position, max_speed, tilt_limit)
        if code != E.STATUS_OK:
            k_stop = k + 1
            break
    status[0] = code
    status[1] = k_stop
    status[2] = k_stop * dt
    status[3] = rows


@njit(BATCH_SIGNATURE, cache=True, error_model="numpy", parallel=True)
def simulate_batch(step, advance, observe, measure, actuate, x0, plant, nominal, gains, memory,
                   mparams, mstate, ref, dstages, dsamples, dist_scale, wind, weather, dt,
                   substeps, tableau, max_position, max_speed, rotor_offset, log_index,
                   shortcuts, log_every, logs, acc, status, work):
    """Runs i = 0..N-1 in parallel, each with its own plant state, plant, nominal, gains,
    memory, measurement parameters and state, disturbance scale and weather vector; the
    scenario arrays (the wind among them) are shared."""
    for i in prange(x0.shape[0]):
        simulate_one(step, advance, observe, measure, actuate, x0[i], plant[i], nominal[i],
                     gains[i], memory[i], mparams[i], mstate[i], ref, dstages, dsamples,
                     dist_scale[i], wind, weather[i], dt, substeps, tableau, max_position,
                     max_speed,
                     rotor_offset, log_index, shortcuts, log_every, logs[i], acc[i], status[i],
                     work[i])
