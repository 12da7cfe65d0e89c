"""The lane batch (engine/lanes.py, engine/lane_kernel.py) against the per-vehicle batch and
single runs: the same bits for every controller and plant with a lane form, whatever the lane,
block, batch size or thread count; lanes that diverge stop on their own; batches the lanes do not
cover fly per vehicle, and the result says so."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

from quadrobust.control.contract import controller_names, get_controller
from quadrobust.engine import layout as E
from quadrobust.engine.lanes import LANE_ENGINE, block_order
from quadrobust.engine.prepared import RunArrays
from quadrobust.engine.simulate import prepare_batch, run_prepared, simulate, simulate_batch
from quadrobust.lanes import W
from quadrobust.model import layout as L
from quadrobust.model.parts import get_plant, plant_names
from quadrobust.model.vehicle import derive
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import LoadedScenario, load_scenario

LANE_CONTROLLERS = [n for n in controller_names() if get_controller(n).step_lanes is not None]


def test_every_built_in_controller_has_a_lane_form():
    """The matrices below run over LANE_CONTROLLERS: pinned here, so that a law losing its lane
    form fails instead of leaving the matrices quietly. The open-loop player is among them."""
    assert set(LANE_CONTROLLERS) == {"adrc", "bsc", "lqr", "openloop", "pid", "pidsmc", "se3",
                                     "smc", "stsmc"}
LANE_PLANTS = [n for n in plant_names() if get_plant(n).advance_lanes is not None]


def _varied(loaded, n: int, seed: int = 0) -> dict:
    """Per-run plants, initial views and disturbance scales that differ from run to run."""
    rng = np.random.default_rng(seed)
    p = np.tile(loaded.vehicle.pack(), (n, 1))
    p[:, L.P.mass] *= rng.uniform(0.8, 1.2, n)
    p[:, L.P.inertia] *= rng.uniform(0.8, 1.2, n)
    x0 = np.tile(compile_scenario(loaded).x0, (n, 1))
    x0[:, :3] += rng.normal(0.0, 0.2, (n, 3))
    ds = rng.uniform(0.5, 1.5, (n, 6))
    return {"plants": derive(p), "dist_scale": ds, "x0": x0}


def _both(scenario: str, controller: str, duration: float, n: int, **kw):
    loaded = load_scenario(scenario, duration=duration)
    args = _varied(loaded, n)
    args.update(kw)
    lanes = simulate_batch(loaded, controller, **args)
    single = simulate_batch(loaded, controller, lanes=False, **args)
    return lanes, single


def _flown_alike(setup, runs):
    """The batch flown in lanes, after checking that it did fly in lanes and gave the
    per-vehicle batch's status, accumulators and logs bit for bit (the open-loop player logs
    no attitude command: NaN, compared by its bits too)."""
    lanes = run_prepared(setup, runs)
    single = run_prepared(setup, runs, lanes=False)
    assert lanes.engine == LANE_ENGINE
    assert np.array_equal(lanes.status, single.status)
    assert np.array_equal(lanes.accumulators, single.accumulators)
    assert (lanes.logs is None) == (single.logs is None)
    if single.logs is not None:
        assert lanes.logs.shape == single.logs.shape
        assert np.array_equal(lanes.logs.view(np.uint64), single.logs.view(np.uint64))
    return lanes


@pytest.mark.parametrize("plant", LANE_PLANTS)
@pytest.mark.parametrize("controller", LANE_CONTROLLERS)
@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_lane_batch_equals_the_per_vehicle_batch_bit_for_bit(scenario, controller, plant):
    lanes, single = _both(scenario, controller, 3.0, 2 * W + 3, plant_model=plant)
    assert lanes.engine == LANE_ENGINE
    assert single.engine == "per-vehicle (asked for)"
    assert np.array_equal(lanes.status, single.status)
    assert np.array_equal(lanes.accumulators, single.accumulators)


SWITCHED = [n for n in LANE_CONTROLLERS  # the laws whose gains choose a switching function
            if hasattr(getattr(get_controller(n).default_gains, "options", None), "switching")]


def _with_switching(controller: str, kinds: list[str]) -> list:
    g = get_controller(controller).default_gains
    return [g.model_copy(update={"options": g.options.model_copy(update={"switching": k})})
            for k in kinds]


@pytest.mark.parametrize("controller", SWITCHED)
def test_every_switching_kind_and_a_mix_of_kinds_fly_in_lanes_with_the_per_vehicle_bits(controller):
    """A block whose lanes share a kind runs that kind's own loop (control/chapter.py:
    cascade_lanes_switched). The batch packs each kind in blocks of its own (the law's
    lane_group); a block of mixed kinds, packed so by a controller without that grouping, runs
    each lane through its own kind's loop. The per-vehicle bits every way."""
    kinds = ["sign", "sat", "tanh"]
    uniform = [k for k in kinds for _ in range(W)]  # three blocks, one kind each
    mixed = [kinds[i % 3] for i in range(W + 3)]  # a mixed block and a mixed partial one
    loaded = load_scenario("scenario2", duration=2.0)
    for order in (uniform, mixed):
        n = len(order)
        args = _varied(loaded, n, seed=3)
        setup, runs = prepare_batch(loaded, controller, gains=_with_switching(controller, order),
                                    **args)
        _flown_alike(setup, runs)
        ungrouped = replace(setup, controller=replace(setup.controller, lane_group=None))
        assert block_order(ungrouped, runs) is None  # so the mixed order packs mixed blocks
        _flown_alike(ungrouped, runs)  # mixed blocks: lane by lane
    by_kind = [simulate_batch(loaded, controller, gains=_with_switching(controller, [k] * n),
                              **args).accumulators for k in kinds]
    for a, b in ((0, 1), (0, 2), (1, 2)):
        assert not np.array_equal(by_kind[a], by_kind[b])  # the kinds do fly differently


def test_the_laws_with_a_switching_kind_are_tested_by_kind():
    assert {"smc", "pidsmc"} <= set(SWITCHED)


def test_a_lane_group_answer_that_is_not_one_whole_number_per_run_names_the_part():
    """A plugin's lane_group may return anything: block_order refuses what is not one finite
    whole number per run with a message naming the controller or plant, and takes whole
    floats, integers and booleans alike."""
    loaded = load_scenario("scenario2", duration=1.0)
    setup, runs = prepare_batch(loaded, "bsc", **_varied(loaded, W + 3, seed=5))
    n = runs.n
    bad = [(lambda g: [0] * len(g), "got list"),
           (lambda g: np.zeros((len(g), 1)), f"got shape ({n}, 1), dtype float64"),
           (lambda g: np.zeros(len(g) - 1), f"got shape ({n - 1},), dtype float64"),
           (lambda g: np.full(len(g), np.nan), "got a value that is not a finite whole number"),
           (lambda g: np.full(len(g), 0.5), "got a value that is not a finite whole number"),
           (lambda g: np.array(["a"] * len(g)), f"got shape ({n},), dtype <U1")]
    for f, got in bad:
        grouped = replace(setup, controller=replace(setup.controller, lane_group=f))
        with pytest.raises(ValueError) as refused:
            block_order(grouped, runs)
        assert str(refused.value) == (f"controller 'bsc': lane_group(gains) must return a "
                                      f"NumPy array of {n} whole numbers, one per run; {got}")
    plant = replace(setup, plant=replace(setup.plant, lane_group=bad[3][0]))
    with pytest.raises(ValueError, match=r"plant 'chapter': lane_group\(plants\) .* not a finite"):
        block_order(plant, runs)
    def broken(g):  # type: ignore[no-untyped-def]
        raise RuntimeError("plugin bug")

    with pytest.raises(ValueError, match=r"controller 'bsc': lane_group\(gains\) raised "
                       "RuntimeError: plugin bug"):
        block_order(replace(setup, controller=replace(setup.controller, lane_group=broken)), runs)

    def scribbles(g):  # type: ignore[no-untyped-def]
        g[:] = 0.0  # a part that writes into its argument gets a copy
        return np.zeros(len(g), dtype=np.int64)

    before = runs.gains.copy()
    block_order(replace(setup, controller=replace(setup.controller, lane_group=scribbles)), runs)
    assert np.array_equal(runs.gains, before)
    # whole numbers are compared in their own dtype: 2^53 and 2^53 + 1 are two groups
    big = np.int64(2**53) + np.arange(runs.n) % 2
    order = block_order(replace(setup, controller=replace(setup.controller,
                                                          lane_group=lambda g: big)), runs)
    assert order is not None and set(big[order[:W]]) == {2**53}
    halves = np.arange(runs.n) % 2
    for answer in (halves, halves.astype(np.float64), halves.astype(bool)):
        grouped = replace(setup, controller=replace(setup.controller, lane_group=lambda g, a=answer: a))
        order = block_order(grouped, runs)
        assert order is not None and set(halves[order[:W]]) == {0}  # the evens' block first


def test_mean_wind_and_gusts_fly_in_lanes_with_the_bits_of_the_per_vehicle_batch():
    """scenario1_gusts: 1-cosine gusts at the steps, each run its own gust scale."""
    loaded = load_scenario("scenario1_gusts", duration=8.0)
    from quadrobust.model.weather import WX
    setup, runs = prepare_batch(loaded, "pidsmc", **_varied(loaded, W + 3, 9))
    runs.weather[:, WX.gust_scale] = np.linspace(0.0, 3.0, runs.n)
    lanes = run_prepared(setup, runs)
    single = run_prepared(setup, runs, lanes=False)
    assert lanes.engine == LANE_ENGINE
    assert np.array_equal(lanes.accumulators, single.accumulators)
    assert np.array_equal(lanes.status, single.status)
    still = RunArrays(*(getattr(runs, f.name).copy() for f in fields(runs)))
    still.weather[:, WX.gust_scale] = 0.0  # the same runs without gusts: run 0 had none anyway
    calm = run_prepared(setup, still)
    assert np.array_equal(calm.accumulators[0], lanes.accumulators[0])
    assert not np.any(np.all(calm.accumulators[1:] == lanes.accumulators[1:], axis=1))


@pytest.mark.parametrize("lanes", [True, False])
def test_flying_prepared_runs_leaves_them_as_they_were(lanes):
    """The kernels update the controller's memory and the sensing state in place: on copies,
    so that a prepared batch flown twice gives the same bits (it did not, per vehicle, before)."""
    loaded = load_scenario("scenario1", duration=1.0)
    setup, runs = prepare_batch(loaded, "pidsmc", n_runs=3)
    before = RunArrays(*(getattr(runs, f.name).copy() for f in fields(runs)))
    first = run_prepared(setup, runs, lanes=lanes)
    for f in fields(runs):
        assert np.array_equal(getattr(runs, f.name), getattr(before, f.name)), f.name
    again = run_prepared(setup, runs, lanes=lanes)
    assert np.array_equal(first.accumulators, again.accumulators)


def test_a_lane_equals_the_single_run():
    loaded = load_scenario("scenario1", duration=2.0)
    batch = simulate_batch(loaded, "pidsmc", n_runs=3)
    one = simulate(loaded, "pidsmc", log_every=1)
    assert batch.engine == LANE_ENGINE
    for i in range(3):
        assert batch.metrics(i) == one.metrics


def test_results_do_not_depend_on_lane_block_batch_size_or_threads():
    """Run i's bits are the same wherever it sits: alone, in another lane of another block, in
    a partial last block, with one thread or two."""
    loaded = load_scenario("scenario1", duration=2.0)
    setup, runs = prepare_batch(loaded, "smc", **_varied(loaded, 3 * W + 5, 4))
    whole = run_prepared(setup, runs, threads=2)
    one_thread = run_prepared(setup, runs, threads=1)
    assert np.array_equal(whole.accumulators, one_thread.accumulators)
    for a, b in [(0, 1), (5, 6), (W - 1, W + 2), (2 * W, 3 * W + 5), (7, 7 + 2 * W)]:
        part = run_prepared(setup, runs.rows(a, b))
        assert np.array_equal(part.accumulators, whole.accumulators[a:b])
        assert np.array_equal(part.status, whole.status[a:b])
    shuffled = np.random.default_rng(1).permutation(runs.n)
    perm = RunArrays(*(np.ascontiguousarray(getattr(runs, f.name)[shuffled])
                       for f in fields(runs)))
    moved = run_prepared(setup, perm)
    assert np.array_equal(moved.accumulators, whole.accumulators[shuffled])


def test_a_diverging_lane_stops_alone_with_the_status_time_and_metrics_of_its_single_run():
    """Some lanes of each block diverge (a disturbance scaled far past what the law rejects):
    each stops with the code, the sample and the accumulators its single run has, and the
    lanes beside it fly on to the end with their own bits."""
    loaded = load_scenario("scenario2", duration=6.0)
    n = 2 * W
    ds = np.ones((n, 6))
    wild = np.arange(n) % 3 == 1
    ds[wild] = 400.0
    lanes = simulate_batch(loaded, "bsc", dist_scale=ds)
    single = simulate_batch(loaded, "bsc", dist_scale=ds, lanes=False)
    assert lanes.engine == LANE_ENGINE
    assert np.all(lanes.status[wild, 0] != E.STATUS_OK), "the wild runs must diverge"
    assert np.all(lanes.status[~wild, 0] == E.STATUS_OK)
    assert len(set(lanes.status[wild, 1])) >= 1 and np.all(lanes.status[wild, 1] < 6000)
    assert np.array_equal(lanes.status, single.status)
    assert np.array_equal(lanes.accumulators, single.accumulators)
    calm = simulate_batch(loaded, "bsc", dist_scale=ds[~wild])
    assert np.array_equal(calm.accumulators, lanes.accumulators[~wild])


@pytest.mark.parametrize("controller, scenario, log_every", [
    ("bsc", "scenario2", 1), ("smc", "scenario1_gusts", 7), ("lqr", "scenario1", 10),
])
def test_logs_from_the_lanes_are_the_per_vehicle_logs_bit_for_bit(controller, scenario,
                                                                    log_every):
    """Every column of every row (the wind's too, under gusts), the rows each run logged, and
    nothing after a lane's stop: some lanes diverge mid-run, a partial block is padded."""
    loaded = load_scenario(scenario, duration=3.0)
    n = W + 5
    args = _varied(loaded, n, seed=11)
    wild = np.arange(n) % 4 == 2
    args["dist_scale"][wild] = 400.0
    lanes = simulate_batch(loaded, controller, log_every=log_every, **args)
    single = simulate_batch(loaded, controller, log_every=log_every, lanes=False, **args)
    assert lanes.engine == LANE_ENGINE
    assert lanes.columns == single.columns
    assert np.array_equal(lanes.status, single.status)
    assert np.array_equal(lanes.accumulators, single.accumulators)
    assert lanes.logs.shape == single.logs.shape
    assert np.array_equal(lanes.logs, single.logs)
    rows = lanes.status[:, 3].astype(int)
    assert np.all(rows[~wild] == 3000 // log_every + 1)
    if controller == "bsc":  # 400 times the disturbance: the wild lanes stop early
        assert np.all(lanes.status[wild, 0] != E.STATUS_OK) and np.all(rows[wild] < rows[0])


def test_a_nonfinite_control_stops_its_lane_before_actuation():
    loaded = load_scenario("scenario1", duration=1.0)
    setup, runs = prepare_batch(loaded, "smc", n_runs=W)
    runs.gains[3, 7] = np.nan  # one run's gain: its control is NaN from the first sample
    lanes = run_prepared(setup, runs)
    single = run_prepared(setup, runs, lanes=False)
    assert lanes.status[3, 0] == E.STATUS_CONTROL_NONFINITE and lanes.status[3, 1] == 0
    assert np.array_equal(lanes.status, single.status)
    assert np.array_equal(lanes.accumulators, single.accumulators, equal_nan=True)


@pytest.fixture
def plugin_without_lanes():
    """A plugin's controller with no lane form (BsC's step alone), registered for one test."""
    import dataclasses

    from quadrobust.control import contract

    plugin = dataclasses.replace(get_controller("bsc"), name="plugin_bsc", step_lanes=None)
    contract.register_controller(plugin)
    try:
        yield plugin.name
    finally:
        contract._REGISTRY.pop(plugin.name)


def test_a_controller_without_a_lane_form_flies_per_vehicle_and_says_why(plugin_without_lanes):
    loaded = load_scenario("scenario1", duration=0.5)
    res = simulate_batch(loaded, plugin_without_lanes, n_runs=3)
    assert res.engine == "per-vehicle (controller 'plugin_bsc' has no lane form)"
    assert np.array_equal(res.accumulators, simulate_batch(loaded, "bsc", n_runs=3).accumulators)


def test_a_plant_without_a_lane_form_flies_per_vehicle_and_says_why():
    import dataclasses

    mine = dataclasses.replace(get_plant("rigid_body"), name="mine", advance_lanes=None,
                               lanes_cover=None)
    loaded = load_scenario("scenario1", duration=0.5)
    res = simulate_batch(loaded, "bsc", n_runs=3, plant_model=mine)
    assert res.engine == "per-vehicle (plant 'mine' has no lane form)"
    rigid = simulate_batch(loaded, "bsc", n_runs=3, plant_model="rigid_body")
    assert rigid.engine == LANE_ENGINE
    assert np.array_equal(res.accumulators, rigid.accumulators)


SENSORS = """
[sensors]
latency = {latency}
sample_rate = 500.0
position = {{ noise = 0.002, bias = [0.01, 0.0, -0.02] }}
velocity = {{ noise = [0.05, 0.02, 0.01] }}
attitude = {{ noise = 0.003 }}
rate = {{ noise = 0.04, bias_walk = 0.05 }}
"""


def _sensed(make_scenario, latency: int, duration: float = 3.0,
            disturbance: str = "") -> LoadedScenario:
    path = make_scenario(name=f"sensed{latency}", duration=duration, disturbance=disturbance)
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(SENSORS.format(latency=latency))
    return load_scenario(str(path))


@pytest.mark.parametrize("controller", ["bsc", "pid"])
def test_sensor_noise_bias_walk_latency_and_hold_fly_in_lanes_with_the_single_runs_bits(
        make_scenario, controller):
    """The "sensors" model in the lane kernel (a scalar loop over the lanes): status,
    accumulators and logs, the measured view's columns included, equal the per-vehicle batch
    bit for bit: 19 runs (a padded block), each with its own sensor stream, latency (0-3
    periods) and reading interval (1-3 samples), as a study's rows give them."""
    from quadrobust.model.random_streams import key_entries, spawn_keys
    from quadrobust.model.sensing import SENSORS

    loaded = _sensed(make_scenario, 3)
    sensors = prepare_batch(loaded, controller, n_runs=19)[1].sensors.copy()
    for i in range(19):
        sensors[i, SENSORS.span("key")] = key_entries(spawn_keys(7, i))
        sensors[i, SENSORS.at.latency] = i % 4
        sensors[i, SENSORS.at.every] = 1 + i % 3
    setup, runs = prepare_batch(loaded, controller, n_runs=19, log_every=7, sensors=sensors)
    assert setup.sensing.name == "sensors"
    lanes = _flown_alike(setup, runs)
    meas = [setup.columns.index(n + "_meas") for n in L.STATE_NAMES]
    true = [setup.columns.index(n) for n in L.STATE_NAMES]
    err = lanes.logs[:, 1:, meas] - lanes.logs[:, 1:, true]
    assert np.all(np.std(err, axis=1) > 0.0)  # noisy readings, not the true view
    assert not np.array_equal(lanes.logs[0, :, meas], lanes.logs[1, :, meas])  # own streams


@pytest.mark.parametrize("controller", ["bsc", "pid"])
def test_a_long_sensor_latency_flies_in_lanes_with_the_per_vehicle_bits(make_scenario,
                                                                         controller):
    """The reading ring is a buffer beside each block, as long as the batch's longest latency
    needs: latencies of 0 to 400 periods in one batch (a ring of 401 readings, wrapped over
    the 0.6 s flight) give the per-vehicle batch's status, accumulators and logs bit for bit,
    and each run sees its own delay."""
    from quadrobust.model.sensing import SENSORS

    loaded = _sensed(make_scenario, 400, 0.6)
    n = W + 3  # a full block and a padded one
    sensors = prepare_batch(loaded, controller, n_runs=n)[1].sensors.copy()
    sensors[:, SENSORS.at.latency] = np.resize([0, 400, 7, 333, 21, 150, 399, 1, 64, 250], n)
    setup, runs = prepare_batch(loaded, controller, n_runs=n, log_every=1, sensors=sensors)
    lanes = _flown_alike(setup, runs)
    x_meas = lanes.logs[:, :, setup.columns.index(L.STATE_NAMES[0] + "_meas")]
    for i, latency in enumerate(sensors[:, SENSORS.at.latency].astype(int)):
        # the first reading until `latency` samples have passed (a reading every 2 samples,
        # so it is still the one in use a sample later), then the reading of sample 2
        assert np.all(x_meas[i, : latency + 2] == x_meas[i, 0])
        assert x_meas[i, latency + 2] != x_meas[i, 0]


def test_a_user_measurement_model_flies_per_vehicle(make_scenario):
    import dataclasses

    setup, runs = prepare_batch(_sensed(make_scenario, 2, 0.2), "bsc", n_runs=3)
    mine = dataclasses.replace(setup, sensing=dataclasses.replace(setup.sensing, name="mine"))
    res = run_prepared(mine, runs)
    assert res.engine == "per-vehicle (measurement model 'mine' has no lane form)"
    assert np.array_equal(res.accumulators, run_prepared(setup, runs).accumulators)


def _turbulent(model: str, duration: float) -> LoadedScenario:
    loaded = load_scenario("helix_turbulence", duration=duration)
    wind = loaded.config.wind
    turb = wind.turbulence.model_copy(update={"model": model})
    config = loaded.config.model_copy(update={"wind": wind.model_copy(update={"turbulence": turb})})
    return LoadedScenario(config, loaded.vehicle, loaded.source)


@pytest.mark.parametrize(("model", "controller"), [("dryden", "bsc"), ("von_karman", "pid")])
def test_turbulence_flies_in_lanes_with_the_single_runs_bits(model, controller):
    """Dryden (filters of orders 1, 2, 2) and von Karman (2, 3, 3) turbulence in the lane kernel
    (the filters lane by lane in a scalar loop): status, accumulators and logs, the wind columns
    included, equal the per-vehicle batch bit for bit on 19 runs (a padded block), each with its
    own stream and gust scale, and two without turbulence, whose wind is the mean wind alone."""
    from quadrobust.model.random_streams import key_entries, spawn_keys
    from quadrobust.model.weather import WEATHER, WX

    loaded = _turbulent(model, 3.0)
    weather = prepare_batch(loaded, controller, n_runs=19)[1].weather.copy()
    for i in range(19):
        weather[i, WEATHER.span("key")] = key_entries(spawn_keys(11, i))
        weather[i, WX.gust_scale] = 0.5 + 0.1 * i
    weather[[4, 17], WX.turbulence_on] = 0.0
    setup, runs = prepare_batch(loaded, controller, n_runs=19, log_every=7, weather=weather,
                                **_varied(loaded, 19, 4))
    lanes = _flown_alike(setup, runs)
    wind = lanes.logs[:, :, [setup.columns.index(f"wind_{a}") for a in "xyz"]]
    assert np.all(wind[[4, 17], :, 0] == 3.0) and np.all(wind[[4, 17], :, 1:] == 0.0)
    turbulent = np.delete(wind, [4, 17], axis=0)
    assert np.all(np.std(turbulent[:, :, 2], axis=1) > 0.1)  # m/s: gusts, not the mean
    assert not np.array_equal(turbulent[0], turbulent[1])  # each run its own stream


def _lagged(scenario: str, tau: float, accel: float, duration: float) -> LoadedScenario:
    loaded = load_scenario(scenario, duration=duration)
    act = loaded.config.actuators.model_copy(update={"motor_time_constant": tau,
                                                     "max_acceleration": accel})
    return LoadedScenario(loaded.config.model_copy(update={"actuators": act}), loaded.vehicle,
                          loaded.source)


def _integrated(loaded: LoadedScenario, integrator: str, substeps: int = 1) -> LoadedScenario:
    sim = loaded.config.simulation.model_copy(update={"integrator": integrator,
                                                      "substeps": substeps})
    return LoadedScenario(loaded.config.model_copy(update={"simulation": sim}), loaded.vehicle,
                          loaded.source)


@pytest.mark.parametrize(("integrator", "substeps", "controller"), [
    ("euler", 1, "bsc"), ("midpoint", 2, "smc"), ("heun", 1, "pid"), ("rk3", 3, "stsmc")])
def test_the_chapter_plant_under_any_tableau_flies_in_lanes_with_the_single_runs_bits(
        integrator, substeps, controller):
    """The chapter plant without motor dynamics under the one-, two- and three-stage tableaux
    (and sub-steps): status, accumulators and logs equal the per-vehicle batch bit for bit, on
    runs with their own masses, inertias, start points and disturbance scales. Two lanes leave
    the call-free sines' range and are redone with the exact forms, alone: one starts at a yaw
    of 2e5 rad (stage 0's range), one spins in yaw fast enough that its later stages' offsets
    pass NEAR_MAX."""
    from quadrobust.model.elementary import NEAR_MAX, REDUCE_MAX

    loaded = _integrated(load_scenario("scenario2", duration=2.0), integrator, substeps)
    args = _varied(loaded, W + 5, 5)
    h = 1e-3 / substeps
    args["x0"][2, L.V.dq + L.PSI] = 2.5 * NEAR_MAX / h
    args["x0"][W + 1, L.V.q + L.PSI] = 2.0 * REDUCE_MAX
    setup, runs = prepare_batch(loaded, controller, log_every=7, **args)
    assert setup.comp.tableau.b.size == {"euler": 1, "midpoint": 2, "heun": 2, "rk3": 3}[
        integrator]
    lanes = _flown_alike(setup, runs)
    row1 = lanes.logs[:, 1]  # sample 7
    assert abs(row1[2, setup.columns.index("dpsi")]) * h > NEAR_MAX
    assert abs(row1[W + 1, setup.columns.index("psi")]) > REDUCE_MAX
    assert not np.array_equal(lanes.logs[0], lanes.logs[1])  # each lane its own run


@pytest.mark.parametrize(("scenario", "controller", "accel", "integrator"), [
    ("scenario1", "bsc", 0.0, "rk4"), ("scenario2", "smc", 400.0, "rk4"),
    ("scenario1", "lqr", 400.0, "heun"), ("scenario2", "pid", 0.0, "euler")])
def test_motor_dynamics_fly_in_lanes_with_the_single_runs_bits(scenario, controller, accel,
                                                               integrator):
    """First-order motors (with and without the acceleration limit) integrated with the body in
    the lane form of plants/chapter_lagged.py, under four-, two- and one-stage tableaux: status,
    accumulators and logs (rotor speeds included) equal the per-vehicle batch bit for bit, on
    runs with their own masses, inertias, motor time constants and start points."""
    loaded = _lagged(scenario, 0.02, accel, 3.0)
    config = loaded.config.model_copy(update={"simulation": loaded.config.simulation.model_copy(
        update={"integrator": integrator})})
    loaded = LoadedScenario(config, loaded.vehicle, loaded.source)
    setup, runs = prepare_batch(loaded, controller, log_every=11, **_varied(loaded, W + 5, 3))
    runs.plants[:, L.P.motor_tau] = np.linspace(0.01, 0.05, W + 5)  # the scenario's is 0.02
    runs.plants[:] = derive(runs.plants.copy())
    lanes = _flown_alike(setup, runs)
    rotors = lanes.logs[:, :, [setup.columns.index(n) for n in L.ROTOR_NAMES]]
    assert not np.array_equal(rotors[0], rotors[-1])  # each lane its own motors


@pytest.mark.parametrize("scenario", ["scenario1_realistic", "scenario2_realistic"])
def test_the_realistic_scenarios_fly_in_lanes_with_the_single_runs_bits(scenario):
    """The rigid-body plant with rotor limits, 20 ms motors, motion-capture noise and a
    one-period latency: lanes = per-vehicle bit for bit (status, accumulators, logs with the
    quaternion, the rates and the measured view) on runs with their own masses, inertias,
    start points and disturbance scales."""
    loaded = load_scenario(scenario, duration=3.0)
    setup, runs = prepare_batch(loaded, "se3", log_every=13, **_varied(loaded, W + 3, 5))
    lanes = _flown_alike(setup, runs)
    cols = setup.columns
    x, x_meas, qw = (lanes.logs[:, 1:, cols.index(c)] for c in ("x", "x_meas", "qw"))
    assert np.all(np.std(x_meas - x, axis=1) > 1e-4)  # m: the motion-capture noise
    assert np.all(np.abs(qw) <= 1.0) and not np.array_equal(qw[0], qw[-1])


def test_a_rigid_body_lane_that_tumbles_stops_alone_with_its_single_runs_status():
    """The rigid body flies every attitude (no tilt stop): lanes driven far past what the law
    rejects leave by the position or speed bound or a non-finite state, each at the sample and
    with the accumulators of its single run, while the others fly on."""
    loaded = load_scenario("scenario2", duration=4.0)
    ds = np.ones((W + 4, 6))
    wild = np.arange(W + 4) % 4 == 1
    ds[wild] = 600.0
    lanes = simulate_batch(loaded, "bsc", dist_scale=ds, plant_model="rigid_body")
    single = simulate_batch(loaded, "bsc", dist_scale=ds, plant_model="rigid_body",
                            lanes=False)
    assert lanes.engine == LANE_ENGINE
    assert np.all(lanes.status[wild, 0] != E.STATUS_OK), "the wild runs must stop"
    assert np.all(lanes.status[~wild, 0] == E.STATUS_OK)
    assert np.array_equal(lanes.status, single.status)
    assert np.array_equal(lanes.accumulators, single.accumulators)


@pytest.mark.parametrize("controller", ["bsc", "smc"])
def test_a_batch_mixing_runs_with_and_without_motor_dynamics_flies_in_lanes(controller):
    """The chapter plant's blocks hold runs with motor dynamics or runs without (lane_group):
    a batch that mixes them, unsorted and in groups that are not whole blocks, flies each group
    in blocks of its own and returns every run in its place, with the per-vehicle batch's
    status, metrics and logs, some lanes diverging; a run without motors has the bits it has in
    a batch of unlagged runs alone."""
    loaded = _lagged("scenario1", 0.02, 0.0, 1.0)
    n = 2 * W + 3
    args = _varied(loaded, n, seed=5)
    wild = np.arange(n) % 5 == 3  # a roll rate of 80 rad/s: these lanes stop within 25 ms
    args["x0"][wild, L.STATE_NAMES.index("dphi")] = 80.0
    setup, runs = prepare_batch(loaded, controller, log_every=7, **args)
    unlagged = np.arange(n) % 3 == 1  # 6 of 19 runs: no group fills whole blocks
    runs.plants[unlagged, L.P.motor_tau] = 0.0
    runs.plants[:] = derive(runs.plants.copy())
    lanes = _flown_alike(setup, runs)
    assert np.all(lanes.status[wild, 0] != E.STATUS_OK) and np.all(lanes.status[wild, 2] < 0.1)
    assert np.all(lanes.status[~wild, 0] == E.STATUS_OK)
    alone = {k: v[unlagged] for k, v in args.items()}
    apart = simulate_batch(load_scenario("scenario1", duration=1.0), controller, log_every=7,
                           **alone)
    assert apart.engine == LANE_ENGINE
    assert np.array_equal(lanes.accumulators[unlagged], apart.accumulators)
    assert np.array_equal(lanes.logs[unlagged], apart.logs)
    lagged = {k: v[~unlagged] for k, v in args.items()}  # the runs with motors, alone
    alone = simulate_batch(loaded, controller, log_every=7, **lagged)
    assert np.array_equal(lanes.accumulators[~unlagged], alone.accumulators)
    assert np.array_equal(lanes.logs[~unlagged], alone.logs)
    twin = simulate_batch(load_scenario("scenario1", duration=1.0), controller,
                          **{k: v[:1] for k, v in args.items()})  # run 0 without its motors
    assert not np.array_equal(lanes.accumulators[0], twin.accumulators[0])


def test_rows_gathered_in_place_are_the_rows_numpy_gathers():
    from quadrobust.engine.lanes import gather_rows_in_place

    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(1, 30))
        source = rng.permutation(n)[: int(rng.integers(0, n + 1))]
        a = rng.normal(size=(n, 3, 2))
        want = a[source]
        gather_rows_in_place(a, source)
        assert np.array_equal(a[: source.size], want)


def test_block_order_keeps_each_group_in_blocks_of_its_own():
    loaded = _lagged("scenario1", 0.02, 0.0, 0.1)
    setup, runs = prepare_batch(loaded, "bsc", n_runs=W + 3)
    assert block_order(setup, runs) is None  # one group: the runs in order
    runs.plants[[0, 4, 5], L.P.lag_on] = 0.0
    blocks = block_order(setup, runs).reshape(-1, W)
    assert list(blocks[0]) == [0, 4, 5] + [5] * (W - 3)  # padded with its last run
    assert list(blocks[1]) == [i for i in range(W + 3) if i not in (0, 4, 5)]
    rigid, rigid_runs = prepare_batch(loaded, "bsc", n_runs=3, plant_model="rigid_body")
    rigid_runs.plants[0, L.P.lag_on] = 0.0
    assert block_order(rigid, rigid_runs) is None  # its lanes mix motor dynamics
    smc, smc_runs = prepare_batch(loaded, "smc", n_runs=W + 3, gains=_with_switching(
        "smc", ["sign", "tanh"] * 5 + ["sign"] * (W - 7)))
    smc_runs.plants[[0, 4, 5], L.P.lag_on] = 0.0  # four groups: motors or not x two kinds
    blocks = block_order(smc, smc_runs).reshape(-1, W)
    kind = smc.controller.lane_group(smc_runs.gains)
    assert len(blocks) == 4 and sorted(set(blocks.ravel())) == list(range(W + 3))
    for b in blocks:  # each block one group: one lag and one switching kind
        assert len(set(zip(smc_runs.plants[b, L.P.lag_on], kind[b], strict=True))) == 1


@pytest.mark.parametrize(("key", "value"), [
    ("every", 1.5), ("every", 0.0), ("every", np.inf), ("every", np.nan),
    ("every", 2.0**53 + 2), ("latency", -1.0),
    ("latency", 0.5), ("latency", 1001.0), ("latency", np.inf), ("latency", np.nan)])
def test_sensor_rows_that_are_not_whole_sample_counts_are_refused(key, value):
    """A study's per-run sensor rows: `every` and `latency` count samples (a countdown of 1.5
    would never reach a reading again); refused by name before anything flies."""
    from quadrobust.errors import ConfigError
    from quadrobust.model.sensing import SENSORS

    loaded = load_scenario("scenario1_realistic", duration=0.2)
    sensors = prepare_batch(loaded, "bsc", n_runs=3)[1].sensors.copy()
    sensors[1, getattr(SENSORS.at, key)] = value
    with pytest.raises(ConfigError, match=f"'{key}' must be a whole number in .*run 1 "):
        prepare_batch(loaded, "bsc", n_runs=3, sensors=sensors)


def _openloop(tmp_path, name: str, u_m: str, u_phi: str = "0", u_theta: str = "0"):
    path = tmp_path / f"{name}.toml"
    path.write_text(f'[controller]\nname = "openloop"\n[inputs]\nu_m = "{u_m}"\nu_phi = '
                    f'"{u_phi}"\nu_theta = "{u_theta}"\nu_psi = "0"\n')
    return get_controller("openloop").load_gains(str(path))


def test_open_loop_schedules_fly_in_lanes_each_kept_once_with_the_per_vehicle_bits(tmp_path):
    """Runs with three different schedules, interleaved, and a schedule that differs from
    another only by the sign of a zero (its bits differ, and a sign reaches the plant through
    the rotor mix): each lane replays its own run's inputs, logs included, bit for bit."""
    from quadrobust.engine.lanes import schedules

    loaded = load_scenario("scenario1", duration=2.0)
    hover = _openloop(tmp_path, "hover", "0.486*9.81")
    wobble = _openloop(tmp_path, "wobble", "4.9 + 0.5*sin(3*t)", u_phi="2e-3*cos(2*t)")
    tilt = _openloop(tmp_path, "tilt", "4.77", u_theta="1e-3")
    signed = _openloop(tmp_path, "signed", "0.486*9.81", u_theta="-0.0")
    kinds = [hover, wobble, tilt, signed]
    n = 2 * W + 3
    gains = [kinds[i % 4] for i in range(n)]
    args = _varied(loaded, n, seed=5)
    setup, runs = prepare_batch(loaded, "openloop", gains=gains, log_every=5, **args)
    table, lane_memory = schedules(4, runs.memory, setup.comp.reference.shape[0])
    assert table.shape == (4, setup.comp.reference.shape[0], 4)
    assert np.array_equal(lane_memory[:, 0], np.arange(n) % 4)
    assert np.array_equal(np.signbit(table[:, :, 2]).any(axis=1), [False, False, False, True])
    lanes = _flown_alike(setup, runs)
    x = lanes.logs[:, -1, lanes.columns.index("x")]
    assert len(set(np.round(x, 9))) > 4  # the plants and the schedules differ
    for i in range(4):  # a run of each schedule alone: its bits in the mixed batch
        alone = run_prepared(setup, runs.take(slice(i, i + 1)))
        assert alone.engine == LANE_ENGINE
        assert np.array_equal(alone.accumulators, lanes.accumulators[i : i + 1])
        assert np.array_equal(alone.logs.view(np.uint64), lanes.logs[i : i + 1].view(np.uint64))


@pytest.mark.parametrize("lanes", [True, False])
def test_a_schedule_built_by_hand_that_either_engine_would_misread_is_refused(lanes):
    """A RunArrays memory built by hand, one sample short or with a count that does not start
    at 0: a single run's step reads the row its count points at, unchecked, so both engines
    refuse it, naming the key, before anything flies."""
    from quadrobust.errors import ConfigError

    setup, runs = prepare_batch("scenario1", "openloop", n_runs=3, duration=0.5)
    n = setup.comp.reference.shape[0]
    short = replace(runs, memory=np.ascontiguousarray(runs.memory[:, :-4]))
    late = replace(runs, memory=runs.memory.copy())
    late.memory[1, 0] = 100.0
    for bad, why in ((short, f"a memory of {1 + 4 * (n - 1)} entries is not its count and a "
                             f"schedule of 4 entries per sample over the run's {n} samples "
                             f"({1 + 4 * n} entries)"),
                     (late, "a schedule's count (memory[0]) must start at 0, run 1 starts at "
                            "100.0")):
        with pytest.raises(ConfigError) as err:
            run_prepared(setup, bad, lanes=lanes)
        assert err.value.source == "memory"
        assert str(err.value).endswith(f"controller 'openloop': {why}")


def test_many_schedules_that_agree_almost_everywhere_are_told_apart_in_one_pass(tmp_path):
    """A doublet at 0.5 s whose amplitude differs per run: schedules equal but for 100
    samples, in an order where equal ones are not neighbours; each run's lanes replay its own
    (the per-vehicle bits), and equal schedules share one number."""
    from quadrobust.engine.lanes import schedules

    loaded = load_scenario("scenario1", duration=1.0)
    kinds = []
    for j in range(7):
        path = tmp_path / f"d{j}.toml"
        path.write_text('[controller]\nname = "openloop"\n[inputs]\nu_m = "4.77"\nu_phi = [ '
                        f'{{ until = 0.5, expr = "0" }}, {{ until = 0.6, expr = "{1e-4 * (j + 1)}"'
                        ' }, { expr = "0" } ]\nu_theta = "0"\nu_psi = "0"\n')
        kinds.append(get_controller("openloop").load_gains(str(path)))
    n = 3 * W
    gains = [kinds[(5 * i) % 7] for i in range(n)]
    setup, runs = prepare_batch(loaded, "openloop", gains=gains)
    _, lane_memory = schedules(4, runs.memory, setup.comp.reference.shape[0])
    first_seen = {k: j for j, k in reversed(list(enumerate((5 * i) % 7 for i in range(n))))}
    order = sorted(first_seen, key=first_seen.get)
    assert np.array_equal(lane_memory[:, 0], [order.index((5 * i) % 7) for i in range(n)])
    _flown_alike(setup, runs)


@pytest.mark.parametrize("columns, why", [
    (-1, "schedule_columns must be a Python int from 0 to 127"),
    (True, "schedule_columns must be a Python int from 0 to 127"),
    (2.0, "schedule_columns must be a Python int from 0 to 127"),
    (np.int64(4), "schedule_columns must be a Python int from 0 to 127"),
    (128, "schedule_columns must be a Python int from 0 to 127"),
    (3, "a scheduled controller's init_memory over 3 samples must hold 1 + 3 x 3 entries, a "
        "count of 0 and then a row per sample; got 13 entries, the first 0.0"),
    (0, "its init_memory grows with the run's samples (13 entries over 3, 21 over 5), which a "
        "lane's memory cannot hold: declare schedule_columns, or give it no step_lanes"),
])
def test_a_controller_with_a_schedule_that_the_engine_cannot_hold_is_refused(columns, why):
    from quadrobust.control.contract import check_controller

    with pytest.raises(ValueError, match="controller 'openloop2': ") as err:
        check_controller(replace(get_controller("openloop"), name="openloop2",
                                 schedule_columns=columns))
    assert why in str(err.value)
