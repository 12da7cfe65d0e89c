"""Measurement models: what a controller sees of the plant's Euler view.

Only perfect sensing is built in (the controller sees the true view at the sample). A model
with noise, bias or latency is a `measure` kernel with its own state layout, registered with
model.parts.register_measurement.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.parts import MEASURE_SIGNATURE, Measurement, register_measurement

PERFECT_STATE = Layout("PerfectSensing", [])


@njit(MEASURE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def measure_perfect(t, view, params, mstate, out):
    for i in range(L.N_STATE):
        out[i] = view[i]


PERFECT = register_measurement(Measurement(
    name="perfect", title="The true state at the sample", measure=measure_perfect,
    state=PERFECT_STATE, initial_state=lambda params, view: np.zeros(PERFECT_STATE.size),
))
