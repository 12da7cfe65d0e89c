"""The engine's parts besides the controller: plants, actuators and measurement models.

Each part is a set of compiled functions with a fixed signature, handed to the engine kernel as
first-class function values the way a controller's step is (control/contract.py), so one cached
engine kernel serves every combination, a user's own parts included. Each part declares its own
state size in one place (its `Layout`). One sample of the sampled-data loop is

    measure(view) -> controller step -> actuate -> plant.advance over the period (RK, the
    disturbances at the stage times) -> plant.observe (the Euler view of the new state)

Signatures (all arrays float64, contiguous):

- ``advance(state, held, p, dstages, k, substeps, h, tableau, work)``: integrate the plant's
  state over one control period of `substeps` sub-steps of the explicit tableau, inputs held
  (zero-order hold). `held` (layout HELD) holds the commanded rotor speeds after the limits
  (`w_cmd`), the wrench and residual rotor speed applied at the sample (`u`, `varpi`), the
  run's disturbance scale and the wind (air velocity, world frame, m/s) held over the period
  (the plant's drag acts on v - wind); `tableau` is (S + 2, S): the rows of a, then b, then
  c. The disturbance of stage s of sub-step `sub` is ``dstages[k, sub * S + s, :] * dist_scale``.
  `work` is the plant's scratch (``work_size(S)`` entries).
- ``observe(state, p, view)``: the 12-entry Euler view (model/layout.py: VIEW) of the state. On
  entry `view` holds the previous view (a plant that computes yaw by atan2 unwraps it against
  the previous value).
- ``measure(t, view, params, mstate, out)``: what the controller sees, from the true view;
  `mstate` is the measurement model's own state.
- ``actuate(u_cmd, p, rotors, held, wsq_cmd) -> varpi``: commanded inputs -> commanded squared
  speeds (`wsq_cmd`, unclipped, for the feasibility metrics), commanded speeds after the limits
  (held `w_cmd`), the rotor speeds applied at the sample (`rotors`, the plant's rotor states:
  set to `w_cmd` when the rotors have no dynamics), the inputs they apply (held `u`) and their
  residual speed varpi.

The arrays are few and packed (HELD, the tableau) because every array argument of a call
through a function pointer is passed as its seven-word structure.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import float64, int64, types, void

from quadrobust.errors import ConfigError
from quadrobust.layouts import Layout
from quadrobust.model import layout as L

_v = float64[::1]
_m = float64[:, ::1]
_t3 = float64[:, :, ::1]
ADVANCE_SIGNATURE = void(_v, _v, _v, _t3, int64, int64, float64, _m, _v)
OBSERVE_SIGNATURE = void(_v, _v, _v)
MEASURE_SIGNATURE = void(float64, _v, _v, _v, _v)
ACTUATE_SIGNATURE = float64(_v, _v, _v, _v, _v)
# what the actuators hand the plant for one period, and the run's disturbance scale
HELD = Layout("Held", [("w_cmd", 4), ("u", L.INPUT_NAMES), "varpi",
                       ("dist_scale", tuple("s_" + c for c in L.CHANNELS)),
                       ("wind", ("wind_x", "wind_y", "wind_z"))])
ADVANCE_TYPE = types.FunctionType(ADVANCE_SIGNATURE)
OBSERVE_TYPE = types.FunctionType(OBSERVE_SIGNATURE)
MEASURE_TYPE = types.FunctionType(MEASURE_SIGNATURE)
ACTUATE_TYPE = types.FunctionType(ACTUATE_SIGNATURE)

MAX_PLANT_STATE = 64  # entries a plant's state may have
MAX_PLANT_LOG = 32  # plant state entries a plant may add to the log


@dataclass(frozen=True)
class Plant:
    """A registered plant.

    state: its state layout, with a field `rotors` (4 rotor speeds, rad/s);
    advance/observe: compiled kernels (signatures above); work_size: S stages -> scratch entries;
    initial_state: (Euler views (N, 12), packed parameters (N, P)) -> states (N, n); log_fields:
    fields of `state` logged besides the Euler view and the rotor speeds; view_is_state: the
    state starts with its Euler view, which `observe` copies (the engine then reads the slice);
    all_attitudes: the plant flies every attitude (a quaternion), so the engine does not stop
    a run at |roll| or |pitch| = pi/2, the singularity of an Euler-angle plant.
    advance_lanes: `advance` on every lane of a lane block (model/lane_block.py:
    LANE_ADVANCE_SIGNATURE), the same bits per lane, for the runs `lanes_cover(packed plants,
    tableau)` accepts; None: the plant flies in the per-vehicle batch. It advances the lane
    state (model/lane_block.py): the state itself where view_is_state (its rotor speeds at
    LANE_ROTORS); otherwise the Euler view and the rotor speeds, which it reads (the actuators
    set them) and writes after the period, then the state from OWN_STATE. lane_group: packed
    plants (N, P) -> (N,) whole numbers, for a lane form that needs some runs in blocks of
    their own (the chapter plant's blocks are with or without motor dynamics); runs of one
    number share blocks; None: any runs may.
    """

    name: str
    title: str
    state: Layout
    advance: Any
    observe: Any
    work_size: Callable[[int], int]
    initial_state: Callable[[np.ndarray, np.ndarray], np.ndarray]
    log_fields: tuple[str, ...] = ()
    view_is_state: bool = False
    all_attitudes: bool = False
    advance_lanes: Any = None
    lanes_cover: Callable[[np.ndarray, np.ndarray], str | None] | None = None
    lane_group: Callable[[np.ndarray], np.ndarray] | None = None

    @property
    def log_names(self) -> tuple[str, ...]:
        return tuple(n for f in self.log_fields for n in self.state.entries(f))

    @property
    def log_index(self) -> np.ndarray:
        return np.array([i for f in self.log_fields for i in range(*self.state.span(f).indices(
            self.state.size))], dtype=np.int64)


@dataclass(frozen=True)
class Measurement:
    """A registered measurement model: measure (signature above), its state layout, and
    (params, view at t0) -> initial state."""

    name: str
    title: str
    measure: Any
    state: Layout
    initial_state: Callable[[np.ndarray, np.ndarray], np.ndarray]


_PLANTS: dict[str, Plant] = {}
_MEASUREMENTS: dict[str, Measurement] = {}


def _check_plant(plant: Plant) -> None:
    s = plant.state
    if "rotors" not in s.fields or s.span("rotors").stop - s.span("rotors").start != 4:
        raise ValueError(f"plant '{plant.name}': its state layout needs a field 'rotors' of 4")
    if s.size > MAX_PLANT_STATE:
        raise ValueError(f"plant '{plant.name}': {s.size} state entries, more than the "
                         f"{MAX_PLANT_STATE} the engine holds")
    if len(plant.log_names) > MAX_PLANT_LOG:
        raise ValueError(f"plant '{plant.name}': {len(plant.log_names)} logged entries, more "
                         f"than {MAX_PLANT_LOG}")
    clash = set(plant.log_names) & set(L.STATE_NAMES + L.ROTOR_NAMES)
    if clash:
        raise ValueError(f"plant '{plant.name}': logged names {sorted(clash)} are already "
                         "log columns")
    for name, fn, sig in (("advance", plant.advance, ADVANCE_SIGNATURE),
                          ("observe", plant.observe, OBSERVE_SIGNATURE)):
        _check_compiled(f"plant '{plant.name}'", name, fn, sig)


def _check_compiled(owner: str, name: str, fn: Any, sig: Any) -> None:
    sigs = getattr(fn, "signatures", None)
    if not sigs or sig.args not in [tuple(x) for x in sigs]:
        raise ValueError(f"{owner}: {name} must be compiled with numba.njit({name.upper()}"
                         "_SIGNATURE) of quadrobust.model.parts")


def register_plant(plant: Plant, replace: bool = False) -> Plant:
    _check_plant(plant)
    if plant.name in _PLANTS and not replace:
        raise ValueError(f"plant '{plant.name}' is already registered")
    _PLANTS[plant.name] = plant
    return plant


def register_measurement(model: Measurement, replace: bool = False) -> Measurement:
    _check_compiled(f"measurement '{model.name}'", "measure", model.measure, MEASURE_SIGNATURE)
    if model.name in _MEASUREMENTS and not replace:
        raise ValueError(f"measurement model '{model.name}' is already registered")
    _MEASUREMENTS[model.name] = model
    return model


def _load_builtins() -> None:
    from quadrobust.model import sensing  # noqa: F401
    from quadrobust.model.plants import chapter, rigid_body  # noqa: F401  (register on import)


def get_plant(name: str, source: str = "--plant") -> Plant:
    _load_builtins()
    if name not in _PLANTS:
        raise ConfigError(source, f"unknown plant model '{name}'; registered: "
                          f"{', '.join(plant_names())}")
    return _PLANTS[name]


def plant_names() -> list[str]:
    _load_builtins()
    return sorted(_PLANTS)


def get_measurement(name: str) -> Measurement:
    _load_builtins()
    if name not in _MEASUREMENTS:
        raise ConfigError("measurement", f"unknown measurement model '{name}'; registered: "
                          f"{', '.join(sorted(_MEASUREMENTS))}")
    return _MEASUREMENTS[name]

