"""The sampled-data loop of engine/kernel.py on blocks of W vehicles (quadrobust/lanes.py).

Per sample k, every stage is one loop over the lanes of a block, with no call and no branch
inside (the compiler vectorises it), or one call of a part's lane form that loops over the
lanes itself:

    the air velocity (mean wind, gusts and turbulence) -> measure (the Euler view; then the
    "sensors" model where the batch has it) and the sample's reference and disturbance
    -> the controller's step_lanes -> the check of its outputs
    -> actuate (kernel.py's in-place actuators), the log row (every log_every samples; a
       scalar loop: each lane's row goes to its own run) and the metric accumulators
    -> the plant's advance_lanes -> the divergence check.

Each lane performs the arithmetic of simulate_one in the same order, so it gives the same bits
as a single run (tests/test_lane_engine.py). A lane that stops (a non-finite control, a
divergence) has its status, cause, time and accumulators recorded at that sample, as
simulate_one's `break` leaves them; its registers keep computing until the block ends (a vector
instruction has no way to skip one lane), and what they compute is never read. A block ends
when its last lane stops. The batch flies in spans of samples (run_block's k_from, k_to), and
between spans engine/lane_spans.py packs the lanes still flying into fewer blocks, where enough
have stopped.
"""

from __future__ import annotations

import numpy as np
from numba import float64, int64, njit, prange, void

from quadrobust.engine import layout as E
from quadrobust.engine.kernel import _accumulate, write_log_row
from quadrobust.lanes import W, lane
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.actuators import actuate_rotors_inline
from quadrobust.model.elementary import select
from quadrobust.model.lane_block import BLOCK, LANE_ADVANCE_TYPE, LANE_ROTORS, LANE_STEP_TYPE, B
from quadrobust.model.parts import HELD
from quadrobust.model.sensing import (
    DRAWS_PER_SAMPLE,
    SS,
    SX,
    reading_entry,
    reading_out,
)
from quadrobust.model.weather import (
    MAX_ORDER,
    WX,
    filter_advance,
    turbulence_output,
    turbulence_start,
)

# the engine's rows, after the parts' (model/lane_block.py)
ENGINE = Layout("LaneEngine", [
    ("u_prev", 4), ("acc", E.N_ACCUMULATORS), ("acc_final", E.N_ACCUMULATORS),
    "active", "stop_code", "code", "k_stop", "omega_new", "rows",
])
R = ENGINE.at
ROWS = BLOCK.size + ENGINE.size  # rows of a block
_E = BLOCK.size  # where the engine's rows start
H = HELD.at
V = L.V
_as_tuple = L.PARAMS.tuple_reader()
ROTORS = LANE_ROTORS  # a lane state: the Euler view, then the rotor speeds (model/lane_block.py)


@njit(cache=True, error_model="numpy", inline="always")
def _measure(blk, l, r, d):
    """The controller's inputs of lane l: the Euler view (perfect sensing), the sample's
    reference r and disturbance d (tuples shared by the lanes) times the lane's scale."""
    state = lane(blk, B.state, l)
    measured = lane(blk, B.measured, l)
    for i in range(L.N_STATE):
        measured[i] = state[i]
    # the tuples by constant indices: a loop over a tuple's entries compiles to a switch per
    # entry, and a switch keeps the loop over the lanes scalar
    ref = lane(blk, B.ref, l)
    ref[0], ref[1], ref[2], ref[3], ref[4], ref[5] = r[0], r[1], r[2], r[3], r[4], r[5]
    ref[6], ref[7], ref[8], ref[9], ref[10], ref[11] = r[6], r[7], r[8], r[9], r[10], r[11]
    s = lane(blk, B.held + H.dist_scale, l)
    dist = lane(blk, B.dist, l)
    dist[0], dist[1], dist[2] = d[0] * s[0], d[1] * s[1], d[2] * s[2]
    dist[3], dist[4], dist[5] = d[3] * s[3], d[4] * s[4], d[5] * s[5]


@njit(cache=True, error_model="numpy", _nrt=False)
def _sense(blk, ring, lanes, cap):
    """The "sensors" model (model/sensing.py) for every lane: what the controller sees, from the
    Euler view (the state's first rows). Each entry of the reading is one loop over the lanes
    (reading_entry: call-free draws, selects), so it vectorises; a draw that no lane of the
    block uses at this sample (no noise or walk on the entry, or no lane reading) is skipped
    for the block. Then the ring and the view lane by lane (each lane reads its own latency's
    slot; the ring, cap readings of every lane, quantity-major like the block, is the block's
    own buffer `ring`)."""
    # every lane has seen the same samples (the engine calls this at every sample of the block)
    base = np.uint64(DRAWS_PER_SAMPLE) * np.uint64(int(lane(blk, B.sensing, 0)[SS.count]))
    reading = False
    for l in range(lanes):
        reading = reading | (lane(blk, B.sensing, l)[SS.until] == 0.0)
    if reading:
        for i in range(L.N_STATE):
            noisy = False
            walks = False
            for l in range(lanes):
                params = lane(blk, B.sensors, l)
                noisy = noisy | (params[SX.noise + i] != 0.0)
                walks = walks | (params[SX.walk + i] != 0.0)
            for l in range(lanes):
                reading_entry(lane(blk, B.state, l), lane(blk, B.sensors, l),
                              lane(blk, B.sensing, l), i, base, noisy, walks)
    for l in range(lanes):
        reading_out(lane(blk, B.sensors, l), lane(blk, B.sensing, l), lane(ring, 0, l), cap,
                    lane(blk, B.measured, l))


@njit(cache=True, error_model="numpy", _nrt=False)
def _schedule_rows(blk, schedules, k, lanes, columns):
    """A scheduled controller's inputs of sample k (control/contract.py: schedule_columns):
    row k of the lane's schedule (its number at memory[0]) into memory[1 : 1 + columns]."""
    for l in range(lanes):
        mem = lane(blk, B.memory, l)
        row = schedules[int(mem[0]), k]
        for i in range(columns):
            mem[1 + i] = row[i]


@njit(cache=True, error_model="numpy", inline="always")
def _control_check(blk, l):
    """STATUS_CONTROL_NONFINITE where an active lane's controller output is not finite."""
    u = lane(blk, B.u, l)
    ok = (abs(u[0]) < 1e400) & (abs(u[1]) < 1e400) & (abs(u[2]) < 1e400) & (abs(u[3]) < 1e400)
    eng = lane(blk, _E, l)
    eng[R.stop_code] = select(ok | (eng[R.active] == 0.0), 0.0,
                              float(E.STATUS_CONTROL_NONFINITE))


@njit(cache=True, error_model="numpy", inline="always")
def _actuate(blk, l):
    """kernel.simulate_one's actuate for lane l: the rotor speeds and the applied inputs."""
    held = lane(blk, B.held, l)
    state = lane(blk, B.state, l)
    lane(blk, _E, l)[R.omega_new] = actuate_rotors_inline(
        lane(blk, B.u, l), _as_tuple(lane(blk, B.plant, l)), state[ROTORS:], held,
        lane(blk, B.wsq, l))


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate_lane(blk, l, k, t):
    """kernel.simulate_one after the log row: the metric accumulators of lane l."""
    held = lane(blk, B.held, l)
    state = lane(blk, B.state, l)
    plant_t = _as_tuple(lane(blk, B.plant, l))
    eng = lane(blk, _E, l)
    u_applied = held[H.u:]
    u_prev = eng[R.u_prev:]
    _accumulate(eng[R.acc:], k, t, state, lane(blk, B.ref, l), u_applied, u_prev,
                lane(blk, B.wsq, l), state[ROTORS:], plant_t)
    for i in range(4):
        u_prev[i] = u_applied[i]
    omega_r_new = eng[R.omega_new]
    held[H.varpi] = omega_r_new
    lane(blk, B.omega_r, l)[0] = omega_r_new


@njit(cache=True, error_model="numpy", inline="always")
def _actuate_accumulate(blk, l, k, t):
    """kernel.simulate_one from actuate to the accumulators, for lane l (one loop)."""
    _actuate(blk, l)
    _accumulate_lane(blk, l, k, t)


@njit(cache=True, error_model="numpy", inline="always")
def _write_logs(blk, lanes, logs, lane_runs, t, log_index, wind_on, sensed):
    """kernel.simulate_one's log row of sample k for every active lane (a loop over the lanes
    that runs every log_every samples; scalar: rows go to separate runs). Lane l writes the
    rows-th row of logs[lane_runs[l]]; the columns as kernel.simulate_one writes them (the
    measured view where a measurement model is sensed)."""
    n_wind = 3 if wind_on != 0 else 0
    n_meas = L.N_STATE if sensed != 0 else 0
    n_diag = logs.shape[2] - E.N_LOG_BASE - log_index.size - n_wind - n_meas
    for l in range(lanes):
        eng = lane(blk, _E, l)
        if eng[R.active] == 0.0:
            continue
        rows = int(eng[R.rows])
        state = lane(blk, B.state, l)
        held = lane(blk, B.held, l)
        write_log_row(logs[lane_runs[l], rows], t, state, lane(blk, B.ref, l), held[H.u:],
                      state[ROTORS:], lane(blk, B.wsq, l), lane(blk, B.cmd, l),
                      eng[R.omega_new], lane(blk, B.dist, l), state, log_index, held, n_wind,
                      lane(blk, B.measured, l), n_meas, lane(blk, B.diag, l), n_diag)
        eng[R.rows] = rows + 1


@njit(cache=True, error_model="numpy", inline="always")
def _divergence(blk, l, max_position, max_speed, tilt_limit):
    """kernel._check without branches: the status code of lane l's Euler view."""
    view = lane(blk, B.state, l)
    phi = view[V.q + L.PHI]
    theta = view[V.q + L.THETA]
    finite = True
    for i in range(L.N_STATE):
        finite = finite & (abs(view[i]) < 1e400)  # false for inf and NaN
    tilt = (abs(phi) >= tilt_limit) | (abs(theta) >= tilt_limit)
    position = (abs(view[V.q]) > max_position) | (abs(view[V.q + 1]) > max_position) \
        | (abs(view[V.q + 2]) > max_position)
    ok = (abs(view[V.q + L.PSI]) < 1e400) & (abs(phi) < tilt_limit) & (abs(theta) < tilt_limit)
    for i in range(3):
        ok = ok & (abs(view[V.q + i]) <= max_position)
    for i in range(L.N_CHANNELS):
        ok = ok & (abs(view[V.dq + i]) <= max_speed)
    code = select(position, float(E.STATUS_POSITION), float(E.STATUS_SPEED))
    code = select(tilt, float(E.STATUS_TILT), code)
    code = select(finite, code, float(E.STATUS_NONFINITE))
    eng = lane(blk, _E, l)
    eng[R.stop_code] = select(ok | (eng[R.active] == 0.0), 0.0, code)


@njit(cache=True, error_model="numpy", inline="always")
def _any_stop(blk, lanes):
    """Whether a lane's stop code is set: its own loop (a reduction in the loop of the check
    would keep that loop scalar: a sum of floats is not reassociated without fast-math)."""
    stop = False
    for l in range(lanes):
        stop = stop | (lane(blk, _E, l)[R.stop_code] != 0.0)
    return stop


@njit(cache=True, error_model="numpy", inline="always")
def _record_stops(blk, lanes, k_stop):
    """Lanes whose stop_code is set stop here: status and accumulators as simulate_one's
    break leaves them. Returns how many lanes are still active (a scalar loop: rare work)."""
    active = 0
    for l in range(lanes):
        eng = lane(blk, _E, l)
        if eng[R.stop_code] != 0.0:
            eng[R.code] = eng[R.stop_code]
            eng[R.k_stop] = float(k_stop)
            eng[R.active] = 0.0
            eng[R.stop_code] = 0.0
            for i in range(E.N_ACCUMULATORS):
                eng[R.acc_final + i] = eng[R.acc + i]
        active += eng[R.active] != 0.0
    return active


@njit(cache=True, error_model="numpy", _nrt=False)
def _turbulence_start(blk, lanes):
    """kernel.simulate_one's turbulence_start for every lane whose weather has turbulence (the
    others keep zeros). A scalar loop, once per block."""
    for l in range(lanes):
        weather = lane(blk, B.weather, l)
        if weather[WX.turbulence_on] != 0.0:
            turbulence_start(weather, lane(blk, B.turbulence, l))


@njit(cache=True, error_model="numpy", inline="always")
def _advance_filters(blk, lanes, k, j, n):
    """filter_advance of component j on every lane, n a constant at each call site (so that
    the loops over the filter's entries unroll and the loop over the lanes vectorises)."""
    for l in range(lanes):
        filter_advance(lane(blk, B.weather, l), k, lane(blk, B.turbulence, l),
                       lane(blk, B.turb_scratch, l), j, n)


@njit(cache=True, error_model="numpy", _nrt=False)
def _turbulence(blk, lanes, k):
    """The turbulence of sample k on every lane (model/weather.py: turbulence_output, each run
    its own stream and filters) into its turb_now rows, then the filters to sample k + 1, one
    loop over the lanes per component, over the block's largest filter order (a lane of a
    lower order, or without turbulence, has zero padding: the same bits). Call-free."""
    for l in range(lanes):
        turbulence_output(lane(blk, B.weather, l), lane(blk, B.turbulence, l),
                          lane(blk, B.turb_scratch, l), lane(blk, B.turb_now, l))
    for j in range(3):
        n = 0
        for l in range(lanes):
            n = max(n, int(lane(blk, B.weather, l)[WX.order + j]))
        if n == 1:
            _advance_filters(blk, lanes, k, j, 1)
        elif n == 2:
            _advance_filters(blk, lanes, k, j, 2)
        elif n == 3:
            _advance_filters(blk, lanes, k, j, MAX_ORDER)


@njit(cache=True, error_model="numpy", inline="always")
def _wind(blk, l, w):
    """The air velocity of the sample, held over the period (kernel.simulate_one): the mean
    wind plus the lane's gust scale times the gusts plus the lane's turbulence (zeros for a lane
    without, as in the single run)."""
    held = lane(blk, B.held, l)
    weather = lane(blk, B.weather, l)
    g = weather[WX.gust_scale]
    on = weather[WX.turbulence_on] != 0.0  # a lane without turbulence adds 0.0, as a single run
    turb = lane(blk, B.turb_now, l)
    held[H.wind] = w[0] + g * w[3] + select(on, turb[0], 0.0)
    held[H.wind + 1] = w[1] + g * w[4] + select(on, turb[1], 0.0)
    held[H.wind + 2] = w[2] + g * w[5] + select(on, turb[2], 0.0)


BLOCK_SIGNATURE = void(LANE_STEP_TYPE, LANE_ADVANCE_TYPE, float64[::1], float64[::1],
                       float64[:, :, ::1], int64, float64[:, ::1], float64[:, :, ::1],
                       float64[:, ::1], float64[:, ::1], int64, float64, int64, float64[:, ::1],
                       float64, float64, float64, int64, float64[:, :, ::1], int64[::1], int64,
                       int64[::1], int64, int64, int64, int64, int64)


@njit(BLOCK_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def run_block(step_lanes, advance_lanes, blk, ring, schedules, columns, ref, dstages, dsamples,
              wind, wind_on, dt, substeps, tableau, max_position, max_speed, tilt_limit, lanes,
              logs, lane_runs, log_every, log_index, sensed, sense_cap, turbulent, k_from, k_to):
    """Samples k_from <= k < k_to of one block (k_from 0 starts its lanes; all samples, 0 to
    N, end them); the per-lane results are left in the engine's rows, and a block of lanes
    that have all stopped returns at once. Every value a sample carries to the next is in the
    block's rows and its ring, so a flight in spans gives the bits of one flight over all
    samples. `wind` (N+1, 6): the mean wind and the gusts at the samples, used where wind_on
    is 1. Lane l's log rows, every log_every samples (none where logs has no rows), go to
    logs[lane_runs[l]]. sensed 1: the "sensors" measurement model, its reading ring `ring`
    sense_cap readings of the W lanes long; 0: perfect sensing (ring unused). turbulent 1:
    some lane's weather has turbulence (flown where wind_on is 1). columns > 0: a scheduled
    controller, `schedules` (S, N+1, columns) its batch's distinct schedules, each lane's row
    of sample k put into its memory before the step (_schedule_rows)."""
    n = ref.shape[0] - 1
    h = dt / float(substeps)  # float(): a float32 batch stays float32 (engine/precision.py)
    gusty = (wind_on != 0) & (turbulent != 0)
    if k_from == 0:
        for l in range(lanes):
            eng = lane(blk, _E, l)
            eng[R.active] = 1.0
            eng[R.code] = float(E.STATUS_OK)
            eng[R.k_stop] = float(n)
            eng[R.rows] = 0.0
        if gusty:
            _turbulence_start(blk, lanes)
    flying = 0
    for l in range(lanes):
        flying += lane(blk, _E, l)[R.active] != 0.0
    if flying == 0:
        return
    logging = logs.shape[1] > 0
    for k in range(k_from, min(k_to, n + 1)):
        t = float(k) * dt
        rk = ref[k]
        r = (rk[0], rk[1], rk[2], rk[3], rk[4], rk[5], rk[6], rk[7], rk[8], rk[9], rk[10],
             rk[11])
        dk = dsamples[k]
        d = (dk[0], dk[1], dk[2], dk[3], dk[4], dk[5])
        if wind_on != 0:
            wk = wind[k]
            w = (wk[0], wk[1], wk[2], wk[3], wk[4], wk[5])
            if gusty:
                _turbulence(blk, lanes, k)
            for l in range(lanes):
                _wind(blk, l, w)
        for l in range(lanes):
            _measure(blk, l, r, d)
        if sensed != 0:
            _sense(blk, ring, lanes, sense_cap)
        if columns != 0:
            _schedule_rows(blk, schedules, k, lanes, columns)
        step_lanes(t, dt, blk, lanes)
        for l in range(lanes):
            _control_check(blk, l)
        if _any_stop(blk, lanes) and _record_stops(blk, lanes, k) == 0:
            break
        if logging and k % log_every == 0:  # actuate, log, then the accumulators
            for l in range(lanes):
                _actuate(blk, l)
            _write_logs(blk, lanes, logs, lane_runs, t, log_index, wind_on, sensed)
            if k == n:
                break
            for l in range(lanes):
                _accumulate_lane(blk, l, k, t)
        else:
            if k == n:
                break
            for l in range(lanes):
                _actuate_accumulate(blk, l, k, t)
        advance_lanes(blk, dstages, k, substeps, h, tableau, lanes)
        for l in range(lanes):
            _divergence(blk, l, max_position, max_speed, tilt_limit)
        if _any_stop(blk, lanes) and _record_stops(blk, lanes, k + 1) == 0:
            break
    if k_to <= n:
        return
    for l in range(lanes):  # completed lanes: their accumulators as they stand
        eng = lane(blk, _E, l)
        if eng[R.active] != 0.0:
            for i in range(E.N_ACCUMULATORS):
                eng[R.acc_final + i] = eng[R.acc + i]


BATCH_SIGNATURE = void(LANE_STEP_TYPE, LANE_ADVANCE_TYPE, float64[:, ::1], float64[:, ::1],
                       float64[:, :, ::1], int64, float64[:, ::1], float64[:, :, ::1],
                       float64[:, ::1], float64[:, ::1], int64, float64, int64, float64[:, ::1],
                       float64, float64, float64, float64[:, :, ::1], int64[:, ::1], int64,
                       int64[::1], int64, int64, int64, int64, int64)


@njit(BATCH_SIGNATURE, cache=True, error_model="numpy", parallel=True)
def simulate_blocks(step_lanes, advance_lanes, blocks, rings, schedules, columns, ref, dstages,
                    dsamples, wind, wind_on, dt, substeps, tableau, max_position, max_speed,
                    tilt_limit, logs, lane_runs, log_every, log_index, sensed, sense_cap,
                    turbulent, k_from, k_to):
    """Samples k_from <= k < k_to of every block in parallel (Numba threads over blocks; a
    block is W lanes, lane l of block b writes its logs to logs[lane_runs[b, l]]; rings[b] its
    reading ring, no entries without sensors; schedules and columns as run_block's)."""
    for b in prange(blocks.shape[0]):
        run_block(step_lanes, advance_lanes, blocks[b], rings[b], schedules, columns, ref,
                  dstages, dsamples, wind, wind_on, dt, substeps, tableau, max_position,
                  max_speed, tilt_limit, W, logs, lane_runs[b], log_every, log_index, sensed,
                  sense_cap, turbulent, k_from, k_to)
