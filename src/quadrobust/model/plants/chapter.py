"""The chapter's plant (spec §1.1): Euler angles integrated with the Euler-angle rates as body
rates, the equations of model/plant.py. Its state is the 12-entry Euler view and the 4 rotor
speeds (which have dynamics only with a motor time constant).

Without motor dynamics the RK stages below are the 0.2.0 engine's, unchanged: the rotors hold
over the period, so the inputs are the held `u_applied` and `varpi`, and the stages reuse the
trigonometry of stage 1 (model/elementary.py). With motor dynamics the rotor speeds are
integrated with the body by the generic integrator (plants/integrate.py) and the wrench of
every stage is the forward mix of that stage's rotor speeds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from quadrobust.model import layout as L
from quadrobust.model.parts import (
    ADVANCE_SIGNATURE,
    HELD,
    OBSERVE_SIGNATURE,
    Plant,
    register_plant,
)
from quadrobust.model.plant import rotor_drag_rate
from quadrobust.model.plants import chapter_lanes
from quadrobust.model.plants.chapter_lagged import lagged_derivative
from quadrobust.model.plants.chapter_stages import (
    STATE,
    _is_classic_rk4,
    _k,
    _stages_exact,
    rk4_stages,
    tableau_stages,
)
from quadrobust.model.plants.integrate import explicit_rk, rk_work_size

S = STATE.at
N_BODY = L.N_STATE  # the Euler view is the body state
N_STATE = STATE.size
_as_tuple = L.PARAMS.tuple_reader()
H = HELD.at


def work_size(n_stage: int) -> int:
    """Scratch of advance: the stage state, S slopes and the stage disturbance of the 12-state
    (fast path), or the generic integrator's scratch over the 16-state (motor dynamics)."""
    return max(_k(n_stage) + 6, rk_work_size(N_STATE, n_stage))


@njit(cache=True, error_model="numpy", inline="always")
def _no_projection(y, p):
    pass


@njit(ADVANCE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def _advance_lagged(state, held, p, dstages, k, substeps, h, tableau, work):
    explicit_rk(lagged_derivative, _no_projection, N_STATE, state, held, p, dstages, k,
                substeps, h, tableau, work)


@njit(cache=True, error_model="numpy", inline="always")
def advance_inline(state, held, p, dstages, k, substeps, h, tableau, work):
    """advance() without motor dynamics, inlined: the engine's kernel calls it in place for
    the default plant (engine/kernel.py: CHAPTER_PLANT, the same bits as the call, tested),
    with p the parameters as an array or as a tuple."""
    n_stage = tableau.shape[1]
    tab_a = tableau[:n_stage]
    tab_b = tableau[n_stage]
    tab_c = tableau[n_stage + 1]
    u_applied = held[H.u : H.u + 4]
    varpi = held[H.varpi]
    dist_scale = held[H.dist_scale : H.dist_scale + 6]
    stage_state = work[0:N_BODY]
    d_stage = work[_k(n_stage) : _k(n_stage) + 6]
    # the parameters as a tuple: values the compiler keeps in registers, where the array's
    # entries would be re-read after every store into the work arrays (possible alias)
    plant_t = _as_tuple(p)
    classic_rk4 = _is_classic_rk4(tab_a, tab_b, tab_c)
    drag_rate = rotor_drag_rate(state[S.rotors : S.rotors + 4], p)  # rotors held: no lag
    wind = (held[H.wind], held[H.wind + 1], held[H.wind + 2])  # held over the period (W10)
    for sub in range(substeps):  # explicit RK over the period, inputs held (ZOH)
        if classic_rk4:
            ok = rk4_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage,
                            u_applied, varpi, plant_t, h, drag_rate, wind)
        else:
            ok = tableau_stages(state, stage_state, work, dstages, k, sub, dist_scale, d_stage,
                                u_applied, varpi, plant_t, h, tab_a, False, drag_rate,
                                wind)
        if not ok:  # an angle outside the call-free formulas' range (rare): redo the stages
            _stages_exact(state, stage_state, work, dstages, k, sub, dist_scale, d_stage,
                          u_applied, varpi, plant_t, h, tab_a, drag_rate, wind)
        if classic_rk4:  # y + h * sum_s b_s k_s, the same bits in both forms
            for i in range(N_BODY):
                state[i] += h * (tab_b[0] * work[_k(0) + i] + tab_b[1] * work[_k(1) + i]
                                 + tab_b[2] * work[_k(2) + i] + tab_b[3] * work[_k(3) + i])
        else:
            for i in range(N_BODY):
                inc = 0.0
                for s in range(n_stage):
                    inc += tab_b[s] * work[_k(s) + i]
                state[i] += h * inc


@njit(ADVANCE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def advance(state, held, p, dstages, k, substeps, h, tableau, work):
    """The plant part's advance (model/parts.py) over one control period."""
    if p[L.P.lag_on] != 0.0:
        _advance_lagged(state, held, p, dstages, k, substeps, h, tableau, work)
    else:
        advance_inline(state, held, p, dstages, k, substeps, h, tableau, work)


@njit(OBSERVE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def observe(state, p, view):
    """The state's first 12 entries are the Euler view."""
    for i in range(N_BODY):
        view[i] = state[S.euler + i]


def hover_rotors(p: np.ndarray) -> np.ndarray:
    """Omega_hover = sqrt(m g / (4 b)) of each packed vehicle in p (..., N_PARAMS) (spec §5),
    for the four rotors, inside [omega_min, omega_max] where the limits are on: (..., 4)."""
    w = np.sqrt(p[..., L.P.mass] * p[..., L.P.gravity] * p[..., L.P.inv_4b])
    clipped = np.clip(w, p[..., L.P.omega_min], p[..., L.P.omega_max])
    w = np.where(p[..., L.P.limits_on] != 0.0, clipped, w)
    return np.repeat(w[..., None], 4, axis=-1)


def initial_state(views: np.ndarray, p: np.ndarray) -> np.ndarray:
    """States (N, 16) of the Euler views (N, 12), rotors at the hover speed of each vehicle."""
    x = np.zeros((views.shape[0], N_STATE))
    x[:, STATE.span("euler")] = views
    x[:, STATE.span("rotors")] = hover_rotors(p)
    return x


PLANT = register_plant(Plant(
    name="chapter", title="The chapter's Euler-angle model (spec §1.1)", state=STATE,
    advance=advance, observe=observe, work_size=work_size, initial_state=initial_state,
    view_is_state=True, advance_lanes=chapter_lanes.advance_lanes,
    lanes_cover=chapter_lanes.lanes_cover, lane_group=chapter_lanes.lane_group,
))
