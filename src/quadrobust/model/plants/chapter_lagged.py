"""The chapter plant with motor dynamics (plants/chapter.py): the rotor speeds are states,
integrated with the body by the generic explicit RK of plants/integrate.py, and the wrench of
every stage is the forward mix of that stage's rotor speeds. One derivative serves the single
run (`lagged_derivative`, with the trigonometry that falls back to libm far out of range) and
the lane form (`advance_lanes`: plants/integrate_lanes.py with the call-free trigonometry, the
rare exact redo of a sub-step lane by lane), so a lane gives the single run's bits
(tests/test_lane_engine.py).
"""

from __future__ import annotations

from numba import njit

from quadrobust.lanes import lane
from quadrobust.model import layout as L
from quadrobust.model.actuators import rotor_rate, signed_squares
from quadrobust.model.elementary import REDUCE_MAX, sincos, sincos_reduced
from quadrobust.model.lane_block import MAX_WORK, B
from quadrobust.model.mixer import mixed, residual_speed
from quadrobust.model.parts import HELD
from quadrobust.model.plant import derivative_trig, rotor_drag_rate
from quadrobust.model.plants.chapter_stages import STATE
from quadrobust.model.plants.integrate import rk_stages, rk_work_size
from quadrobust.model.plants.integrate_lanes import MAX_STAGES, explicit_rk_lanes

S = STATE.at
N = STATE.size
assert rk_work_size(N, MAX_STAGES) <= MAX_WORK
_PHI, _THETA, _PSI = L.V.q + L.PHI, L.V.q + L.THETA, L.V.q + L.PSI
H = HELD.at
_as_tuple = L.PARAMS.tuple_reader()


@njit(cache=True, error_model="numpy", inline="always")
def _with_trig(y, w_cmd, wind, d, p, out, sphi, cphi, sth, cth, spsi, cpsi):
    """The chapter's equations (model/plant.py) with the wrench and varpi of the stage's rotor
    speeds (forward mix of Omega |Omega|, E2), and the rotors' first-order lag (actuators.py)."""
    r = y[S.rotors : S.rotors + 4]
    derivative_trig(y, mixed(signed_squares(r), p), d, residual_speed(r), p, out, sphi, cphi,
                    sth, cth, spsi, cpsi, rotor_drag_rate(r, p), wind)
    for i in range(4):
        out[S.rotors + i] = rotor_rate(w_cmd[i], r[i], p)


@njit(cache=True, error_model="numpy", inline="always")
def lagged_derivative(y, w_cmd, u_applied, varpi, wind, d, p, out):
    """The derivative of plants/integrate.py's signature (u_applied and varpi unused: the stage's
    rotor speeds give them)."""
    sphi, cphi = sincos(y[_PHI])
    sth, cth = sincos(y[_THETA])
    spsi, cpsi = sincos(y[_PSI])
    _with_trig(y, w_cmd, wind, d, p, out, sphi, cphi, sth, cth, spsi, cpsi)


@njit(cache=True, error_model="numpy", inline="always")
def _derivative_lane(y, w_cmd, u_applied, varpi, wind, d, p, out):
    """lagged_derivative with the call-free sines and cosines, for plants/integrate_lanes.py:
    returns whether the angles were in their range (false for NaN too)."""
    sphi, cphi = sincos_reduced(y[_PHI])
    sth, cth = sincos_reduced(y[_THETA])
    spsi, cpsi = sincos_reduced(y[_PSI])
    _with_trig(y, w_cmd, wind, d, p, out, sphi, cphi, sth, cth, spsi, cpsi)
    return ((abs(y[_PHI]) <= REDUCE_MAX) & (abs(y[_THETA]) <= REDUCE_MAX)
            & (abs(y[_PSI]) <= REDUCE_MAX))


@njit(cache=True, error_model="numpy")
def _redo(blk, l, dstages, k, sub, h, tableau):
    """The single run's stages of lane l's sub-step (libm beyond the call-free range), called,
    not inlined, so that the libm calls stay out of the vectorised loops."""
    rk_stages(lagged_derivative, N, lane(blk, B.state, l), lane(blk, B.held, l),
              _as_tuple(lane(blk, B.plant, l)), dstages, k, sub, h, tableau, lane(blk, B.work, l))


@njit(cache=True, error_model="numpy", inline="always")
def _no_projection(y, p):
    pass


@njit(cache=True, error_model="numpy", _nrt=False)
def advance_lanes(blk, dstages, k, substeps, h, tableau, lanes):
    """plants/integrate.py's explicit_rk with lagged_derivative on every lane
    (plants/integrate_lanes.py), any explicit tableau of up to MAX_STAGES stages (lanes_cover
    in plants/chapter_lanes.py)."""
    explicit_rk_lanes(_derivative_lane, _redo, _no_projection, N, B.state, blk, dstages, k,
                      substeps, h, tableau, lanes)
