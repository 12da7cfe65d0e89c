"""Measurement models: what a controller sees of the plant's Euler view.

Two are built in: "perfect" (the controller sees the true view at the sample) and "sensors"
(the scenario's [sensors]: white noise, a constant and a random-walk bias per entry, a latency
of whole control periods and a reading rate below the control rate, docs/equations.md S1-S4).
A user's model is a `measure` kernel with its own state layout, registered with
model.parts.register_measurement.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.elementary import select
from quadrobust.model.parts import MEASURE_SIGNATURE, Measurement, register_measurement
from quadrobust.model.random_streams import key_from, normal

PERFECT_STATE = Layout("PerfectSensing", [])


@njit(MEASURE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def measure_perfect(t, view, params, mstate, out):
    for i in range(L.N_STATE):
        out[i] = view[i]


PERFECT = register_measurement(Measurement(
    name="perfect", title="The true state at the sample", measure=measure_perfect,
    state=PERFECT_STATE, initial_state=lambda params, view: np.zeros(PERFECT_STATE.size),
))


# --- imperfect sensing: noise, bias, random-walk bias, latency, sample and hold (S1-S4) ---
QUANTITY_SLICES = {"position": slice(0, 3), "attitude": slice(3, 6), "velocity": slice(6, 9),
                   "rate": slice(9, 12)}  # in the Euler view [x y z phi theta psi, rates]
SENSORS = Layout("Sensors", [
    ("key", 4),  # the run's sensor stream (model/random_streams.py)
    ("noise", tuple("noise_" + n for n in L.STATE_NAMES)),  # white-noise std per sample
    ("walk", tuple("walk_" + n for n in L.STATE_NAMES)),  # bias increment std per reading
    ("bias0", tuple("bias0_" + n for n in L.STATE_NAMES)),  # initial bias
    "latency",  # control periods between a reading and its use
    "every",  # a reading every `every` control samples (sample and hold)
])
MAX_EVERY = 2**53  # samples between readings: the countdown is a float64, exact up to 2^53
SX = SENSORS.at
# the measurement state: samples seen, samples until the next reading, the biases, the last
# reading, then a ring of the readings of the last `latency + 1` samples (its length set per
# batch, sensor_state_size)
SENSOR_STATE = Layout("SensorState", ["count", "until", ("bias", L.N_STATE),
                                      ("reading", L.N_STATE)])
SS = SENSOR_STATE.at
DRAWS_PER_SAMPLE = 2 * L.N_STATE  # noise, then the bias walk: fixed slots per sample


def reads_perfectly(params: np.ndarray) -> bool:
    """Whether sensor vectors (rows of SENSORS) all give the true view at every sample: no
    noise, walk or bias, no latency, a reading every sample. The one test of 'perfect'."""
    p = np.atleast_2d(params)
    return not (np.any(p[:, SENSORS.span("noise")]) or np.any(p[:, SENSORS.span("walk")])
                or np.any(p[:, SENSORS.span("bias0")]) or np.any(p[:, SX.latency])
                or np.any(p[:, SX.every] != 1.0))


def sensor_state_size(max_latency: int) -> int:
    return SENSOR_STATE.size + L.N_STATE * (max_latency + 1)


@njit(cache=True, error_model="numpy", inline="always")
def reading_entry(view, params, mstate, i, base, draw_noise, draw_walk):
    """Entry i of sample k's reading (S1-S3), without a branch on the run's data: on the first
    sample the bias starts at bias0; where the sample is a reading (`until` is 0) the reading is
    view + bias + noise e and the bias walks by walk e'; elsewhere both hold. The draws are
    slots base + i and base + 12 + i of the run's stream (base = 24 k); draw_noise and
    draw_walk (constant over a run, or over a lane block) skip draws no run uses."""
    k1, k2 = key_from(params, SX.key)
    read = mstate[SS.until] == 0.0
    b = select(mstate[SS.count] == 0.0, params[SX.bias0 + i], mstate[SS.bias + i])
    r = view[i] + b
    noise = params[SX.noise + i]
    if draw_noise:
        r = select(noise != 0.0, r + noise * normal(k1, k2, base + np.uint64(i)), r)
    mstate[SS.reading + i] = select(read, r, mstate[SS.reading + i])
    walk = params[SX.walk + i]
    if draw_walk:
        e = normal(k1, k2, base + np.uint64(L.N_STATE + i))
        b = select(read & (walk != 0.0), b + walk * e, b)
    mstate[SS.bias + i] = b


@njit(cache=True, error_model="numpy", inline="always")
def reading_out(params, mstate, ring, cap, out):
    """After the entries of sample k: the reading into ring slot k mod cap (S4: held until the
    next one), the controller's view (the reading `latency` samples ago; the first reading
    until then), and the counters of the next sample."""
    k = int(mstate[SS.count])
    slot = (k % cap) * L.N_STATE
    for i in range(L.N_STATE):
        ring[slot + i] = mstate[SS.reading + i]
    lat = int(params[SX.latency])
    src = ((k - lat) % cap) * L.N_STATE if k >= lat else 0
    for i in range(L.N_STATE):
        out[i] = ring[src + i]
    until = mstate[SS.until]
    mstate[SS.until] = select(until == 0.0, params[SX.every] - 1.0, until - 1.0)
    mstate[SS.count] = k + 1


@njit(cache=True, error_model="numpy", inline="always")
def sensors_reading(view, params, mstate, ring, cap, out):
    """Sample k: every `every` samples a reading r = view + b + noise (S1, S2), then the bias
    walks b += walk e (S3); the reading is held until the next one (S4) and the controller gets
    the reading held `latency` samples ago (the first reading until then). `ring` holds the
    last `cap` readings (mstate after SENSOR_STATE). A single run's form; the lane batch runs
    reading_entry per entry over the lanes (engine/lane_kernel.py: _sense), the same bits."""
    base = np.uint64(DRAWS_PER_SAMPLE) * np.uint64(int(mstate[SS.count]))
    read = mstate[SS.until] == 0.0
    for i in range(L.N_STATE):
        reading_entry(view, params, mstate, i, base, read & (params[SX.noise + i] != 0.0),
                      read & (params[SX.walk + i] != 0.0))
    reading_out(params, mstate, ring, cap, out)


@njit(MEASURE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def measure_sensors(t, view, params, mstate, out):
    """The "sensors" model's measure (sensors_reading on a run's arrays)."""
    ring = mstate[SS.size :]
    sensors_reading(view, params, mstate, ring, ring.size // L.N_STATE, out)


SENSED = register_measurement(Measurement(
    name="sensors", title="Noisy, biased, delayed, sample-and-hold readings of the Euler view",
    measure=measure_sensors, state=SENSOR_STATE,
    initial_state=lambda params, view: np.zeros(sensor_state_size(int(params[SX.latency]))),
))
