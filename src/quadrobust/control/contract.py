"""The controller contract and registry.

A controller is a compiled ``step`` kernel with the fixed signature :data:`STEP_SIGNATURE`, a
function that builds its initial memory, and a gains schema. The engine receives ``step`` as a
first-class function of that signature, so one cached engine kernel serves every controller,
the built-in ones and a user's own alike.

Rules a controller must follow:

1. ``step(t, dt, state, ref, dist, omega_r_prev, memory, gains, nominal, u_out, cmd_out,
   diag_out) -> flags`` is compiled with ``numba.njit(STEP_SIGNATURE)``.
2. Inputs: ``t`` sample time (s); ``dt`` control period (s); ``state`` the 12-state in channel
   order (model/layout.py); ``ref`` = r, dr, ddr of (x, y, z, psi) (12); ``dist`` the true
   disturbance at t (6), which a controller may read only for an explicitly declared oracle
   ablation; ``omega_r_prev`` varpi of the previous sample (rad/s); ``nominal`` the vehicle the
   controller believes in (parameter vector, separate from the plant's).
3. Outputs, written in place: ``u_out`` = [u_m, u_phi, u_theta, u_psi] (N, N m) held over the
   period; ``cmd_out`` = raw attitude commands [phi_d, theta_d] (rad), NaN if the controller has
   none; ``diag_out`` its diagnostics, named by ``diagnostics``. The return value is a bit set of
   flags (:data:`FLAG_SATURATED`, :data:`FLAG_CLAMPED`).
4. All controller state lives in ``memory`` (a float64 array made by ``init_memory``), updated
   in place; no hidden state, no globals, no randomness.
5. ``gains`` is the packed float64 vector made by ``pack`` from the validated gains model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import float64, int64, types

from quadrobust.errors import ConfigError, PartError
from quadrobust.model.lane_block import MAX_DIAG, MAX_MEMORY  # a controller's diag, a lane's memory

_vec = float64[::1]
STEP_SIGNATURE = int64(float64, float64, _vec, _vec, _vec, float64, _vec, _vec, _vec, _vec, _vec,
                       _vec)
STEP_TYPE = types.FunctionType(STEP_SIGNATURE)

FLAG_SATURATED = 1  # the controller's nominal rotor limits were hit (anti-windup active)
FLAG_CLAMPED = 2  # the v_z >= -0.9 g safeguard of spec §1.2 was active


@dataclass(frozen=True)
class Tunable:
    """One coordinate that `tune` searches, in log space: `label` (e.g. "xy.c1"), the paths in
    the gains model (model_dump keys) it sets, all to the same value, and an optional lower
    bound from the theory, floor(default gains, disturbance bound per channel) -> (bound, note)
    or None."""

    label: str
    paths: tuple[tuple[str, ...], ...]
    floor: Callable[[Any, dict[str, float]], tuple[float, str] | None] | None = None


@dataclass(frozen=True)
class Controller:
    """A registered controller.

    name: registry key; step: the compiled kernel; gains_model: pydantic model of its gains
    file; default_gains: the validated defaults; pack: gains model -> float64 vector;
    init_memory: (gains model, sample times t) -> initial memory; diagnostics: names of diag_out;
    design: (gains model, packed nominal vehicle) -> packed gains, for a law designed from the
    vehicle it believes in (the engine calls pack_for); tunable: what `tune` searches.
    """

    name: str
    title: str
    step: Any
    gains_model: type
    default_gains: Any
    pack: Callable[[Any], np.ndarray]
    init_memory: Callable[[Any, np.ndarray], np.ndarray]
    diagnostics: tuple[str, ...] = ()
    load_gains: Callable[[str | None], Any] | None = None
    oracle: Callable[[Any], bool] = field(default=lambda g: False)
    memory_from_packed: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    # the step on every lane of a lane block (model/lane_block.py: LANE_STEP_SIGNATURE), the
    # same bits per lane as `step`; None: the law flies in the per-vehicle batch
    step_lanes: Any = None
    # packed gains (N, G) -> (N,) whole numbers for a lane form that wants some runs in blocks
    # of their own (SMC's and PIDSMC's: one lane loop per switching kind); None: any runs may
    # share a block (engine/lanes.py: block_order)
    lane_group: Callable[[np.ndarray], np.ndarray] | None = None
    # > 0: a scheduled controller (the open-loop player): memory[0] counts the samples and
    # memory[1:] is a schedule of this many entries per sample of t, which step reads at the
    # sample's row. The lane batch keeps each distinct schedule once beside the blocks and puts
    # the row of sample k into memory[1 : 1 + schedule_columns] before step_lanes (memory[0]
    # then numbers the lane's schedule; engine/lanes.py: schedules)
    schedule_columns: int = 0
    design: Callable[[Any, np.ndarray], np.ndarray] | None = None
    tunable: tuple[Tunable, ...] = ()

    def pack_for(self, gains: Any, nominal: np.ndarray) -> np.ndarray:
        """The packed gains for a controller that believes in the packed vehicle `nominal`:
        `design(gains, nominal)` for a law designed from the vehicle (LQR), else pack(gains)."""
        if self.design is not None:
            packed = self.design(gains, np.ascontiguousarray(nominal, dtype=np.float64))
            check_vector(self.name, "design(gains, nominal)", packed)
            return packed
        return self.pack(gains)


_REGISTRY: dict[str, Controller] = {}


def check_controller(c: Controller) -> None:
    """Refuse what the engine cannot hold: more diagnostics than its buffer, repeated names, a
    step of another signature, gains or memory that are not flat finite float vectors."""
    if len(c.diagnostics) > MAX_DIAG:
        raise ValueError(f"controller '{c.name}': {len(c.diagnostics)} diagnostics, more than "
                         f"the {MAX_DIAG} the engine holds")
    if len(set(c.diagnostics)) != len(c.diagnostics):
        raise ValueError(f"controller '{c.name}': its diagnostics repeat a name")
    sigs = getattr(c.step, "signatures", None)
    if not sigs or STEP_SIGNATURE.args not in [tuple(s) for s in sigs]:
        raise ValueError(f"controller '{c.name}': step must be compiled with "
                         "numba.njit(STEP_SIGNATURE)")
    checks = [("init_memory(default_gains, t)", c.init_memory(c.default_gains,
                                                               np.arange(3) * 1e-3))]
    if c.design is None:  # a designed law's gains are checked when pack_for designs them
        checks.append(("pack(default_gains)", c.pack(c.default_gains)))
    for what, v in checks:
        check_vector(c.name, what, v)
    if not (type(c.schedule_columns) is int and 0 <= c.schedule_columns <= MAX_MEMORY - 1):
        raise ValueError(f"controller '{c.name}': schedule_columns must be a Python int from 0 "
                         f"to {MAX_MEMORY - 1} (a lane's memory holds the sample's row), got "
                         f"{c.schedule_columns!r}")
    mem = checks[0][1]
    if c.schedule_columns and (mem.size != 1 + 3 * c.schedule_columns or mem[0] != 0.0):
        raise ValueError(f"controller '{c.name}': a scheduled controller's init_memory over 3 "
                         f"samples must hold 1 + 3 x {c.schedule_columns} entries, a count of 0 "
                         f"and then a row per sample; got {mem.size} entries, the first "
                         f"{float(mem[0])!r}")
    if c.step_lanes is not None and not c.schedule_columns:
        longer = c.init_memory(c.default_gains, np.arange(5) * 1e-3)
        if longer.size != mem.size:
            raise ValueError(f"controller '{c.name}': its init_memory grows with the run's "
                             f"samples ({mem.size} entries over 3, {longer.size} over 5), which "
                             "a lane's memory cannot hold: declare schedule_columns, or give "
                             "it no step_lanes")


def check_vector(name: str, what: str, v: Any) -> None:
    if not (isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype == np.float64
            and v.size > 0 and np.all(np.isfinite(v))):
        raise PartError(f"controller '{name}': {what} must return a non-empty 1-D "
                        "float64 array of finite values")


def register_controller(controller: Controller, replace: bool = False) -> Controller:
    """Add a controller to the registry under its name (a user's own registers the same way),
    after check_controller."""
    check_controller(controller)
    if controller.name in _REGISTRY and not replace:
        raise ValueError(f"controller '{controller.name}' is already registered")
    _REGISTRY[controller.name] = controller
    return controller


def get_controller(name: str) -> Controller:
    _load_builtins()
    if name not in _REGISTRY:
        raise ConfigError("--controller", f"unknown controller '{name}'; registered: "
                          f"{', '.join(controller_names())}")
    return _REGISTRY[name]


def controller_names() -> list[str]:
    _load_builtins()
    return sorted(_REGISTRY)


def _load_builtins() -> None:
    from quadrobust.control import builtin  # noqa: F401  (registers on import)

    global _ENTRY_POINTS_LOADED
    if not _ENTRY_POINTS_LOADED:  # installed packages that declare quadrobust.controllers
        _ENTRY_POINTS_LOADED = True
        from importlib.metadata import entry_points

        for ep in entry_points(group="quadrobust.controllers"):
            try:
                ep.load()
            except Exception as exc:  # noqa: BLE001
                raise ConfigError(f"entry point {ep.name}", f"failed to load: {exc}") from None


_ENTRY_POINTS_LOADED = False


def load_plugin(path: str) -> list[str]:
    """Import a Python file that calls register_controller; returns the names it registered."""
    import importlib.util
    from pathlib import Path

    _load_builtins()
    p = Path(path)
    if p.suffix != ".py" or not p.is_file():
        raise ConfigError("--plugin", f"{path}: expected an existing Python file (.py)")
    before = set(_REGISTRY)
    spec = importlib.util.spec_from_file_location(f"quadrobust_plugin_{p.stem}", p)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)  # type: ignore[union-attr]
    except Exception as exc:  # noqa: BLE001 - a user's file: report, do not crash
        raise ConfigError(str(p), f"the plugin failed to import: {type(exc).__name__}: "
                          f"{exc}") from None
    added = sorted(set(_REGISTRY) - before)
    if not added and not any(getattr(module, k, None) is v.step for k in dir(module)
                             for v in _REGISTRY.values()):
        raise ConfigError(str(p), "the plugin registered no controller (call "
                          "quadrobust.register_controller)")
    return added
