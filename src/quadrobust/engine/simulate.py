"""Python entry points: `simulate` (one run) and `simulate_batch` (N runs in one prange)."""

from __future__ import annotations

import inspect
from typing import Any

import numba
import numpy as np

from quadrobust.control.contract import Controller, get_controller
from quadrobust.engine import kernel
from quadrobust.engine import layout as E
from quadrobust.engine.prepared import BatchSetup, RunArrays
from quadrobust.engine.result import BatchResult, Result, metrics_from_accumulators
from quadrobust.errors import ConfigError
from quadrobust.model import layout as L
from quadrobust.model.actuators import actuate_rotors, apply_actuators
from quadrobust.model.parts import Measurement, Plant, get_measurement, get_plant
from quadrobust.model.sensing import MAX_EVERY, SX, reads_perfectly
from quadrobust.model.vehicle import Vehicle, derive
from quadrobust.scenario.compile import CompiledScenario, compile_scenario
from quadrobust.scenario.config import LoadedScenario, load_scenario, motor_tau_problem
from quadrobust.scenario.weather_config import MAX_LATENCY

MAX_LOG_BYTES = 4 * 1024**3  # refuse to allocate more logs than this
KERNEL_PARAMETERS = tuple(inspect.signature(kernel.simulate_one.py_func).parameters)


def _scenario(scenario: str | LoadedScenario, duration: float | None) -> LoadedScenario:
    if isinstance(scenario, LoadedScenario):
        if duration is not None:
            raise ValueError("give duration when loading the scenario")
        return scenario
    return load_scenario(scenario, duration=duration)


def _controller(controller: str | Controller) -> Controller:
    return controller if isinstance(controller, Controller) else get_controller(controller)


def _gains(ctrl: Controller, gains: Any) -> Any:
    if gains is None:
        return ctrl.default_gains
    if isinstance(gains, ctrl.gains_model):
        return gains
    if ctrl.load_gains is None:
        raise ConfigError("--gains", f"controller '{ctrl.name}' takes no gains file")
    return ctrl.load_gains(str(gains))


def _plant_part(loaded: LoadedScenario, plant_model: str | Plant | None) -> Plant:
    if isinstance(plant_model, Plant):
        return plant_model
    return get_plant(plant_model or loaded.config.plant.model)


def _parts(plant: Plant, measurement: Measurement) -> tuple[Any, ...]:
    return plant.advance, plant.observe, measurement.measure, actuate_rotors


def sensing_part(comp: CompiledScenario, sensors: np.ndarray | None = None) -> Measurement:
    """The measurement model of the runs' sensor vectors (a study's per-run rows, default the
    scenario's): the sensors part unless they all read the true view."""
    perfect = reads_perfectly(comp.weather.sensors if sensors is None else sensors)
    return get_measurement("perfect" if perfect else "sensors")


def sensing_state(sensing: Measurement, mparams: np.ndarray) -> np.ndarray:
    """The measurement state of each run (rows of mparams), one length for the batch."""
    states = [sensing.initial_state(row, np.zeros(L.N_STATE)) for row in mparams]
    width = max(s.size for s in states)
    out = np.zeros((len(states), width))
    for i, st in enumerate(states):
        out[i, : st.size] = st
    return out


def shortcuts(plant: Plant, sensing: Measurement, p: np.ndarray, wind_on: bool = False) -> int:
    """The kernel's shortcut bits for this plant, measurement model and the packed plants p
    (kernel.py): the chapter plant runs in place where no run has motor dynamics."""
    from quadrobust.model.plants import chapter

    in_place = plant.advance is chapter.advance and not np.any(p[..., L.P.lag_on])
    return ((kernel.VIEW_IS_STATE if plant.view_is_state else 0)
            | (kernel.PERFECT_SENSING if sensing.name == "perfect" else 0)
            | (kernel.CHAPTER_PLANT if in_place else 0)
            | (kernel.WIND if wind_on else 0)
            | (kernel.LOG_MEASURED if sensing.name != "perfect" else 0)
            | (kernel.ALL_ATTITUDES if plant.all_attitudes else 0)
            | kernel.BUILTIN_ACTUATORS)  # the one actuator model: model/actuators.py


def log_columns(plant: Plant, ctrl: Controller, wind_on: bool = False,
                measured: bool = False) -> tuple[str, ...]:
    """The columns of a run's log: the engine's, the plant's own logged states, the wind and
    the measured view where the run has them, the controller's diagnostics."""
    columns = E.LOG_COLUMNS + plant.log_names + (E.WIND_COLUMNS if wind_on else ()) \
        + (E.MEASURED_COLUMNS if measured else ()) + tuple(ctrl.diagnostics)
    if len(set(columns)) != len(columns):
        clash = sorted({c for c in columns if columns.count(c) > 1})
        raise ConfigError(f"controller {ctrl.name} on plant {plant.name}", f"the log columns "
                          f"{clash} repeat: the engine's columns, the plant's logged states and "
                          "the controller's diagnostics must have distinct names")
    return columns


def _n_rows(n_steps: int, log_every: int) -> int:
    return 0 if log_every <= 0 else n_steps // log_every + 1


def check_log_size(n_runs: int, rows: int, cols: int) -> None:
    from quadrobust.scenario.compile import available_memory

    need = n_runs * rows * cols * 8
    if need > min(MAX_LOG_BYTES, available_memory() // 2):
        raise ConfigError("--log-every", f"the logs would take {need / 1024**3:.1f} GiB "
                          f"({n_runs} runs x {rows} rows x {cols} columns), more than "
                          f"the {min(MAX_LOG_BYTES, available_memory() // 2) / 1024**3:.1f} GiB "
                          "allowed (4 GiB or half the available memory); log less often or turn "
                          "logs off")


def tableau_array(c: CompiledScenario) -> np.ndarray:
    """The tableau as the plants take it (model/parts.py): the rows of a, then b, then c."""
    tab = c.tableau
    return np.ascontiguousarray(np.vstack([tab.a, tab.b, tab.c]))


def single_run_arguments(comp: CompiledScenario, ctrl: Controller, gm: Any, part: Plant,
                         p: np.ndarray, nominal: np.ndarray, log_every: int = 1,
                         x0: np.ndarray | None = None) -> dict[str, Any]:
    """The arguments of kernel.simulate_one for one run (packed plant p with its actuators,
    packed nominal vehicle), by the kernel's parameter names, in its order."""
    sensing = sensing_part(comp)
    cw = comp.weather
    view0 = comp.x0 if x0 is None else np.ascontiguousarray(x0, dtype=np.float64)
    state0 = np.ascontiguousarray(part.initial_state(view0[None, :], p[None, :])[0])
    columns = log_columns(part, ctrl, cw.wind_on, cw.sensing_on)
    rows = _n_rows(comp.n_steps, log_every)
    check_log_size(1, rows, len(columns))
    tableau = tableau_array(comp)
    n_stage = comp.tableau.b.size
    values = (ctrl.step, *_parts(part, sensing), state0, p, nominal, ctrl.pack_for(gm, nominal),
            np.ascontiguousarray(ctrl.init_memory(gm, comp.t), dtype=np.float64), cw.sensors,
            sensing_state(sensing, cw.sensors[None, :])[0], comp.reference,
            comp.disturbance_stages, comp.disturbance_samples, np.ones(6), cw.wind, cw.weather,
            comp.control_period, comp.substeps, tableau,
            comp.max_position, comp.max_speed, part.state.at.rotors, part.log_index,
            shortcuts(part, sensing, p, cw.wind_on), max(log_every, 1),
            np.zeros((rows, len(columns))),
            np.zeros(E.N_ACCUMULATORS),
            np.zeros(E.N_STATUS), np.zeros(kernel.work_size(part.state.size,
                                                             part.work_size(n_stage))))
    return dict(zip(KERNEL_PARAMETERS, values, strict=True))


def _pack_rows(ctrl: Controller, models: list[Any], nominals: np.ndarray) -> np.ndarray:
    """Packed gains of each run: pack_for(model, its nominal), each distinct pair packed once."""
    done: dict[tuple[int, bytes], np.ndarray] = {}
    rows = []
    for g, nom in zip(models, nominals, strict=True):
        key = (id(g), nom.tobytes() if ctrl.design is not None else b"")
        if key not in done:
            done[key] = ctrl.pack_for(g, nom)
        rows.append(done[key])
    return np.stack(rows)


def simulate(scenario: str | LoadedScenario, controller: str | Controller = "bsc",
             gains: Any = None, *, plant: Vehicle | None = None, nominal: Vehicle | None = None,
             duration: float | None = None, log_every: int = 1,
             x0: np.ndarray | None = None, plant_model: str | Plant | None = None) -> Result:
    """Fly `controller` through `scenario` once.

    scenario: a built-in name, a path, or a LoadedScenario. gains: None (defaults), a path of a
    gains TOML file, or a validated gains model. plant: the true vehicle (default: the
    scenario's). nominal: the vehicle the controller believes in (default: the plant).
    log_every: log one control sample in N (1 = every sample). x0: the initial Euler view (12,
    default the scenario's). plant_model: the equations of motion (default the scenario's
    [plant] model: "chapter" or "rigid_body").
    """
    loaded = _scenario(scenario, duration)
    ctrl = _controller(controller)
    gm = _gains(ctrl, gains)
    plant_v = plant or loaded.vehicle
    nominal_v = nominal or plant_v
    comp = compile_scenario(loaded)
    part = _plant_part(loaded, plant_model)
    args = single_run_arguments(comp, ctrl, gm, part, apply_actuators(
        plant_v.pack(), loaded.config.actuators), nominal_v.pack(), log_every, x0)
    kernel.simulate_one(*args.values())
    columns = log_columns(part, ctrl, comp.weather.wind_on, comp.weather.sensing_on)
    log, acc, status = args["log"], args["acc"], args["status"]
    n_logged = int(status[3])
    t_stop = float(status[2])
    dur = t_stop if status[0] != E.STATUS_OK else loaded.config.simulation.duration
    return Result(
        scenario=loaded.name, controller=ctrl.name, columns=columns, data=log[:n_logged],
        status_code=int(status[0]), t_stop=t_stop,
        metrics=metrics_from_accumulators(acc, max(dur, comp.control_period)),
        config={"gains": gm, "plant": plant_v, "nominal": nominal_v, "scenario": loaded,
                "log_every": log_every, "plant_model": part.name},
    )


def simulate_batch(scenario: str | LoadedScenario, controller: str | Controller = "bsc", *,
                   plants: list[Vehicle] | np.ndarray | None = None,
                   nominals: list[Vehicle] | np.ndarray | None = None,
                   gains: list[Any] | np.ndarray | None = None,
                   x0: np.ndarray | None = None, dist_scale: np.ndarray | None = None,
                   n_runs: int | None = None, duration: float | None = None,
                   log_every: int = 0, threads: int | None = None,
                   plant_model: str | Plant | None = None,
                   weather: np.ndarray | None = None,
                   sensors: np.ndarray | None = None, lanes: bool = True,
                   motor_tau: np.ndarray | None = None,
                   precision: str = "float64") -> BatchResult:
    """N runs of one scenario in one parallel kernel call.

    Per-run inputs (each optional, broadcast from the scenario's defaults): plants and nominals
    as Vehicles or packed (N, N_PARAMS) arrays; gains as gains models or packed (N, G) arrays;
    x0 (N, 12) initial Euler views; dist_scale (N, 6) multiplies each disturbance channel;
    weather (N, N_WEATHER) and sensors (N, SENSORS.size) packed per run (study_weather.py),
    default the scenario's single-run vectors (the same wind and noise in every run).
    log_every = 0: no logs (memory independent of the number of steps); N > 0: decimated logs.
    The scenario's [actuators] settings apply to every plant; motor_tau (N,), where given, is
    each run's first-order motor time constant in s in place of the scenario's (0: no motor
    dynamics; scenario/config.py: motor_tau_problem has the bounds). lanes=False flies the
    per-vehicle batch even where the lane batch covers the runs (the same bits).
    precision "float32" flies the lane batch in float32 arithmetic (engine/precision.py;
    engine/lanes.py: float32_refusal says which batches it covers; a ConfigError for others).
    """
    setup, runs = prepare_batch(scenario, controller, plants=plants, nominals=nominals,
                                gains=gains, x0=x0, dist_scale=dist_scale, n_runs=n_runs,
                                duration=duration, log_every=log_every,
                                plant_model=plant_model, weather=weather, sensors=sensors,
                                motor_tau=motor_tau, precision=precision)
    return run_prepared(setup, runs, threads, lanes)


def _motor_tau_numbers(values: Any) -> np.ndarray:
    """prepare_batch's motor_tau as a 1-D float64 array: real numbers (integers or floats, a
    single number for one run), not booleans, strings, complex or nested lists."""
    try:
        a = np.asarray(values)
    except (TypeError, ValueError):  # ragged nesting
        a = None
    if a is None or a.dtype.kind not in "iuf" or a.ndim > 1:
        got = type(values).__name__ if a is None else f"shape {a.shape}, dtype {a.dtype}"
        raise ConfigError("motor_tau", "expected a 1-D array of motor time constants in s, one "
                          f"number per run; got {got}")
    return np.atleast_1d(a).astype(np.float64)


def check_precision(name: str, precision: object) -> None:
    """A precision is one of limits.PRECISIONS (`name`: the key or option)."""
    from quadrobust.limits import PRECISIONS

    if precision not in PRECISIONS:
        raise ConfigError(name, f"expected one of {', '.join(PRECISIONS)}; got {precision!r}")


def _check_sensor_rows(rows: np.ndarray) -> None:
    """The sensor model counts samples in whole numbers: a reading every `every` samples
    (1 .. 2^53, where its float64 countdown is still exact; scenario/compile_weather.py holds a
    scenario's sample_rate to the same bound), a latency of `latency`
    control periods (0 .. MAX_LATENCY, as a scenario's [sensors]; model/sensing.py)."""
    for key, at, least, most in (("every", SX.every, 1, MAX_EVERY),
                                 ("latency", SX.latency, 0, MAX_LATENCY)):
        v = rows[:, at]
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(~((v >= least) & (v <= most) & (v == np.floor(v))))
        if bad.size:
            raise ConfigError("sensors", f"'{key}' must be a whole number in [{least}, {most}], "
                              f"got {v[bad[0]]!r} for run {int(bad[0])} ({bad.size} run(s))")


def prepare_batch(scenario: str | LoadedScenario, controller: str | Controller = "bsc", *,
                  plants: list[Vehicle] | np.ndarray | None = None,
                  nominals: list[Vehicle] | np.ndarray | None = None,
                  gains: list[Any] | np.ndarray | None = None,
                  x0: np.ndarray | None = None, dist_scale: np.ndarray | None = None,
                  n_runs: int | None = None, duration: float | None = None,
                  log_every: int = 0, plant_model: str | Plant | None = None,
                  weather: np.ndarray | None = None, sensors: np.ndarray | None = None,
                  comp: CompiledScenario | None = None,
                  motor_tau: np.ndarray | None = None,
                  precision: str = "float64") -> tuple[BatchSetup, RunArrays]:
    """simulate_batch's inputs packed for the kernel (engine/prepared.py), nothing flown. `comp`
    is the scenario compiled already (a caller packing many chunks compiles it once)."""
    check_precision("precision", precision)
    loaded = _scenario(scenario, duration)
    ctrl = _controller(controller)
    comp = compile_scenario(loaded) if comp is None else comp
    motor_tau = None if motor_tau is None else _motor_tau_numbers(motor_tau)
    sizes = [len(v) for v in (plants, nominals, gains, x0, dist_scale, weather, sensors)
             if v is not None]
    n = n_runs if n_runs is not None else (max(sizes) if sizes else
                                           1 if motor_tau is None else motor_tau.size)
    if n <= 0:
        raise ConfigError("n_runs" if motor_tau is None or sizes or n_runs is not None else
                          "motor_tau", "a batch needs at least one run")
    if motor_tau is not None and motor_tau.size != n:
        raise ConfigError("motor_tau", f"expected one value per run, {n} values, got "
                          f"{motor_tau.size}")
    if any(s != n for s in sizes):
        raise ValueError(f"per-run inputs must all have {n} rows, got {sizes}")

    def vehicles(v: Any, default: np.ndarray) -> np.ndarray:
        if v is None:
            return np.tile(default, (n, 1))
        if isinstance(v, np.ndarray):
            return np.ascontiguousarray(v, dtype=np.float64)
        return np.stack([x.pack() for x in v])

    part = _plant_part(loaded, plant_model)
    cw = comp.weather
    sensing = sensing_part(comp, sensors)
    measured = sensing.name != "perfect"
    weather_arr = np.tile(cw.weather, (n, 1)) if weather is None else \
        np.ascontiguousarray(weather, dtype=np.float64)
    sensor_arr = np.tile(cw.sensors, (n, 1)) if sensors is None else \
        np.ascontiguousarray(sensors, dtype=np.float64)
    _check_sensor_rows(sensor_arr)
    plant_vehicles = vehicles(plants, loaded.vehicle.pack())
    nominal_arr = plant_vehicles.copy() if nominals is None else vehicles(nominals,
                                                                          plant_vehicles[0])
    plant_arr = apply_actuators(plant_vehicles.copy(), loaded.config.actuators)
    if motor_tau is not None:  # each run's own motors, in place of the scenario's
        why = motor_tau_problem(motor_tau, loaded.config)
        if why is not None:
            raise ConfigError("motor_tau", why)
        plant_arr[:, L.P.motor_tau] = motor_tau
        plant_arr = derive(plant_arr)
    gm0 = ctrl.default_gains
    if gains is None:
        gain_arr = _pack_rows(ctrl, [gm0] * n, nominal_arr)
        mem = np.tile(ctrl.init_memory(gm0, comp.t), (n, 1))
    elif isinstance(gains, np.ndarray):
        gain_arr = np.ascontiguousarray(gains, dtype=np.float64)
        size = ctrl.pack_for(gm0, nominal_arr[0]).size
        if gain_arr.shape != (n, size):
            raise ConfigError("gains", f"a packed gains array of {ctrl.name} must have shape "
                              f"({n}, {size}), got {gain_arr.shape}")
        if ctrl.memory_from_packed is None:
            raise ConfigError("gains", f"controller '{ctrl.name}' builds its memory from its "
                              "gains model, not from packed gains: pass gains models")
        mem = np.stack([ctrl.memory_from_packed(g, comp.t) for g in gain_arr])
    else:
        gain_models = [_gains(ctrl, g) for g in gains]
        gain_arr = _pack_rows(ctrl, gain_models, nominal_arr)
        mem = np.stack([ctrl.init_memory(g, comp.t) for g in gain_models])
    view0 = np.tile(comp.x0, (n, 1)) if x0 is None else np.ascontiguousarray(x0, dtype=np.float64)
    x0_arr = np.ascontiguousarray(part.initial_state(view0, plant_arr))
    ds = np.ones((n, 6)) if dist_scale is None else np.ascontiguousarray(dist_scale, dtype=np.float64)
    columns = log_columns(part, ctrl, cw.wind_on, measured)
    check_log_size(n, _n_rows(comp.n_steps, log_every), len(columns))
    setup = BatchSetup(loaded.name, loaded.config.simulation.duration, ctrl, part, sensing, comp,
                       columns, log_every, precision)
    runs = RunArrays(x0_arr, plant_arr, np.ascontiguousarray(nominal_arr), gain_arr,
                     np.ascontiguousarray(mem), sensor_arr, sensing_state(sensing, sensor_arr),
                     ds, weather_arr)
    return setup, runs


def run_prepared(setup: BatchSetup, runs: RunArrays, threads: int | None = None,
                 lanes: bool = True) -> BatchResult:
    """Fly a prepared batch in one parallel kernel call (Numba `threads`, default all): in the
    lane batch where it covers the batch (engine/lanes.py), else, or with lanes=False, in the
    per-vehicle batch; the same bits either way, and the result's `engine` says which."""
    from quadrobust.engine.lanes import (
        LANE_ENGINE,
        float32_refusal,
        fly_lanes,
        lane_refusal,
        schedule_problem,
    )

    comp, part, cw, n = setup.comp, setup.plant, setup.comp.weather, runs.n
    tableau = tableau_array(comp)
    rows = _n_rows(comp.n_steps, setup.log_every)
    check_log_size(n, rows, len(setup.columns))
    check_precision("precision", setup.precision)  # a BatchSetup built by hand, too
    columns = setup.controller.schedule_columns
    why = schedule_problem(setup.controller.name, columns, runs.memory,
                           comp.reference.shape[0]) if columns else None
    if why is not None:  # either engine would read the schedule where the count points
        raise ConfigError("memory", why)
    if setup.precision == "float32":
        why = float32_refusal(setup, runs, tableau) if lanes else \
            "float32 flies in the lane batch only, and the per-vehicle batch was asked for"
        if why is not None:
            raise ConfigError("precision", f"{why}: fly this batch in float64")
        status, acc, logs = fly_lanes(setup, runs, tableau, rows, threads, float32=True)
        return setup.result(status, acc, logs if rows else None, f"{LANE_ENGINE}, float32")
    refusal = lane_refusal(setup, runs, tableau) if lanes else "asked for"
    if refusal is None:  # the lane batch: the same bits, several vehicles per instruction
        status, acc, logs = fly_lanes(setup, runs, tableau, rows, threads)
        return setup.result(status, acc, logs if rows else None, LANE_ENGINE)
    logs = np.zeros((n, rows, len(setup.columns)))
    acc = np.zeros((n, E.N_ACCUMULATORS))
    status = np.zeros((n, E.N_STATUS))
    n_stage = comp.tableau.b.size
    old = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(threads)
    try:
        kernel.simulate_batch(
            setup.controller.step, *_parts(part, setup.sensing), runs.x0, runs.plants,
            runs.nominals, runs.gains, runs.memory.copy(), runs.sensors,
            runs.sensing_state.copy(),  # copies: the kernel updates both in place
            comp.reference, comp.disturbance_stages, comp.disturbance_samples, runs.dist_scale,
            cw.wind, runs.weather, comp.control_period, comp.substeps, tableau,
            comp.max_position, comp.max_speed, part.state.at.rotors, part.log_index,
            shortcuts(part, setup.sensing, runs.plants, cw.wind_on),
            max(setup.log_every, 1),
            logs, acc, status,
            np.zeros((n, kernel.work_size(part.state.size, part.work_size(n_stage)))),
        )
    finally:
        numba.set_num_threads(old)
    return setup.result(status, acc, logs if rows else None, f"per-vehicle ({refusal})")
