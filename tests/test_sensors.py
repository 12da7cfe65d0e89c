"""Imperfect sensing and seeded weather in studies: latency, sample and hold, noise and bias
statistics, perfect settings keeping the bits, seeds, threads and chunks, common random
numbers across controllers, and a Monte Carlo study that varies wind and noise."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from quadrobust.analysis.study_config import Study
from quadrobust.cli import app
from quadrobust.config import validate
from quadrobust.engine.simulate import simulate, simulate_batch
from quadrobust.errors import ConfigError
from quadrobust.experiments.montecarlo import study_plan
from quadrobust.model import layout as L
from quadrobust.scenario.config import load_scenario

runner = CliRunner()
MEAS = [n + "_meas" for n in L.STATE_NAMES]


def _with(make_scenario, extra: str, **kw) -> str:
    path = make_scenario(**kw)
    with open(path, "a", encoding="utf-8") as fh:
        fh.write("\n" + extra + "\n")
    return str(path)


def _true(r) -> np.ndarray:
    return np.column_stack([r[n] for n in L.STATE_NAMES])


def _measured(r) -> np.ndarray:
    return np.column_stack([r[n] for n in MEAS])


@pytest.mark.parametrize("latency", [1, 3, 10])
def test_latency_delays_the_controllers_view_by_exactly_k_samples(make_scenario,
                                                                   latency: int) -> None:
    path = _with(make_scenario, f"[sensors]\nlatency = {latency}", name=f"lat{latency}",
                 duration=2.0, disturbance='x = "sin(3*t)"')
    r = simulate(path, "pidsmc")
    true, meas = _true(r), _measured(r)
    assert np.array_equal(meas[latency:], true[:-latency])
    assert np.array_equal(meas[:latency], np.repeat(true[:1], latency, axis=0))
    plain = simulate(make_scenario(name="plain", duration=2.0, disturbance='x = "sin(3*t)"'),
                     "pidsmc")
    assert not np.array_equal(plain["x"], r["x"])  # the delayed view changes the flight


def test_sample_rate_holds_each_reading(make_scenario) -> None:
    path = _with(make_scenario, "[sensors]\nsample_rate = 100.0", duration=1.0,
                 disturbance='x = "sin(3*t)"')
    r = simulate(path, "bsc")
    true, meas = _true(r), _measured(r)
    held = np.repeat(true[::10], 10, axis=0)[: true.shape[0]]
    assert np.array_equal(meas, held)
    with pytest.raises(ConfigError, match="whole number") as exc:
        simulate(_with(make_scenario, "[sensors]\nsample_rate = 300.0", name="bad",
                       duration=1.0), "bsc")
    assert exc.value.key == "sensors.sample_rate"


def test_a_reading_rate_far_below_the_control_rate_flies_in_a_batch_as_alone(
        make_scenario) -> None:
    """sample_rate = 1e-7 Hz at 1 kHz: a reading every 10^10 samples (above 2^31, below 2^53,
    where the float64 countdown is exact): the first reading is held for the whole flight,
    and a batch over the scenario gives the single run's bits."""
    path = _with(make_scenario, "[sensors]\nsample_rate = 1e-7", name="slow", duration=1.0,
                 disturbance='x = "sin(3*t)"')
    r = simulate(path, "bsc", log_every=1)
    true, meas = _true(r), _measured(r)
    assert np.array_equal(meas, np.repeat(true[:1], true.shape[0], axis=0))
    batch = simulate_batch(load_scenario(path), "bsc", n_runs=3, log_every=1)
    assert batch.columns == r.columns and batch.engine.startswith("lanes")
    for i in range(3):
        assert np.array_equal(batch.logs[i], r.data)


@pytest.mark.parametrize(("rate", "message"), [
    ("1e-14", r"1e-14 Hz is a reading every 1e\+17 control periods; at most 9007199254740992 "
              r"\(2\^53\) are counted exactly"),
    ("1e-310", r"a reading every inf control periods; at most 9007199254740992"),
    ("5e-324", r"a reading every inf control periods"),
    ("1.5e-9", r"1.5e-09 Hz is not the control rate 1000 Hz divided by a whole number"),
    ("7.3e-7", r"7.3e-07 Hz is not the control rate 1000 Hz divided by a whole number"),
    ("333.0", r"333.0 Hz is not the control rate 1000 Hz divided by a whole number")])
def test_a_reading_rate_that_is_not_a_whole_count_of_periods_is_refused_by_name(
        make_scenario, rate, message) -> None:
    """Too slow to count (beyond 2^53 periods, or a product that underflows to 0) or not a
    whole divisor of the control rate, also where the count is large (666,666,666,666.7
    periods): refused with the key, not rounded or crashed."""
    with pytest.raises(ConfigError, match=message) as exc:
        simulate(_with(make_scenario, f"[sensors]\nsample_rate = {rate}", name="bad",
                       duration=0.1), "bsc")
    assert exc.value.key == "sensors.sample_rate"


def test_noise_and_bias_statistics_match_the_settings(make_scenario) -> None:
    sens = """[sensors]
position = { noise = 0.002, bias = [0.01, 0.0, -0.02] }
velocity = { noise = [0.05, 0.02, 0.01] }
attitude = { noise = 0.003 }
rate = { noise = 0.04 }
"""
    r = simulate(_with(make_scenario, sens, duration=20.0), "bsc")
    err = _measured(r) - _true(r)
    n = err.shape[0]
    std = np.array([0.002] * 3 + [0.003] * 3 + [0.05, 0.02, 0.01] + [0.04] * 3)
    bias = np.array([0.01, 0.0, -0.02] + [0.0] * 9)
    assert np.all(np.abs(err.mean(axis=0) - bias) < 4 * std / math.sqrt(n))
    np.testing.assert_allclose(err.std(axis=0), std, rtol=0.03)
    # white: neighbouring samples uncorrelated
    c = [np.corrcoef(err[:-1, j], err[1:, j])[0, 1] for j in range(12)]
    assert np.max(np.abs(c)) < 4 / math.sqrt(n)


@pytest.mark.parametrize("rate", [None, 100.0])
def test_bias_random_walk_has_the_stated_intensity(make_scenario, rate) -> None:
    """Between readings T apart the bias moves by N(0, q^2 T): every sample at 1 kHz, every
    10th at 100 Hz (the held readings between them do not move)."""
    q = 0.05  # rad/s per sqrt(s)
    extra = "" if rate is None else f"\nsample_rate = {rate}"
    r = simulate(_with(make_scenario, f"[sensors]{extra}\nrate = {{ bias_walk = {q} }}",
                       name=f"w{rate}", duration=40.0), "bsc")
    every = 1 if rate is None else 10
    err = (_measured(r) - _true(r))[::every]  # at the reading samples: the bias alone
    inc = np.diff(err[:, 9:12], axis=0)
    np.testing.assert_allclose(inc.std(axis=0), q * math.sqrt(every * 1e-3), rtol=0.05)
    assert np.all(np.abs(err[0]) == 0.0)  # starts at the initial bias (0)


def test_perfect_sensor_settings_keep_the_bits(make_scenario) -> None:
    a = simulate(make_scenario(name="a", duration=2.0, disturbance='x = "sin(t)"'), "smc")
    b = simulate(_with(make_scenario, "[sensors]\nlatency = 0\nposition = { noise = 0.0 }",
                       name="b", duration=2.0, disturbance='x = "sin(t)"'), "smc")
    assert a.columns == b.columns and np.array_equal(a.data, b.data)


def test_the_sensor_part_with_zero_settings_is_the_true_view(make_scenario) -> None:
    """measure_sensors itself, forced with all settings zero (the engine would take the perfect
    shortcut): the same log as perfect sensing."""
    from quadrobust.control.contract import get_controller
    from quadrobust.engine import kernel
    from quadrobust.engine.simulate import single_run_arguments
    from quadrobust.model.parts import get_plant
    from quadrobust.model.sensing import SENSORS, SX, measure_sensors, sensor_state_size
    from quadrobust.scenario.compile import compile_scenario

    loaded = load_scenario(make_scenario(duration=2.0, disturbance='x = "sin(t)"'))
    comp = compile_scenario(loaded)
    ctrl = get_controller("smc")
    p = loaded.vehicle.pack()
    logs = []
    for forced in (False, True):
        args = single_run_arguments(comp, ctrl, ctrl.default_gains, get_plant("chapter"), p, p)
        if forced:
            params = np.zeros(SENSORS.size)
            params[SX.every] = 1.0
            args.update(measure=measure_sensors, mparams=params,
                        mstate=np.zeros(sensor_state_size(0)),
                        shortcuts=args["shortcuts"] & ~kernel.PERFECT_SENSING)
        kernel.simulate_one(*args.values())
        logs.append(args["log"])
    np.testing.assert_array_equal(logs[0], logs[1])


SENSED = """[sensors]
latency = 2
position = { noise = 0.001 }
rate = { noise = 0.01, bias_walk = 0.01 }
[wind.mean]
x = "2"
[wind.turbulence]
model = "dryden"
intensity = "light"
"""


def test_a_seed_decides_every_draw_at_any_thread_count_and_chunking(make_scenario) -> None:
    path = _with(make_scenario, SENSED, duration=2.0, simulation="seed = 9")
    one = simulate(path, "pidsmc")
    again = simulate(path, "pidsmc")
    assert np.array_equal(one.data, again.data)
    other = simulate(_with(make_scenario, SENSED, name="o", duration=2.0,
                           simulation="seed = 10"), "pidsmc")
    assert not np.array_equal(one["x_meas"], other["x_meas"])
    loaded = load_scenario(path)
    study = validate(Study, {"weather": {"noise_scale": {"spread": {"relative": 0.5}}}}, "t")
    plan, base = study_plan(study, loaded, 4, seed=1, gains=None)

    def batch(ids, threads):
        sub = plan.subset(ids)
        return simulate_batch(loaded, "pidsmc", plants=sub.plants, x0=sub.x0,
                              weather=sub.weather, sensors=sub.sensors, threads=threads,
                              log_every=1)

    full = batch([0, 1, 2, 3], 2)
    for ids, threads in (([0, 1], 1), ([2, 3], 2), ([3], 1)):
        part = batch(ids, threads)
        assert np.array_equal(part.logs, full.logs[ids])
        assert np.array_equal(part.accumulators, full.accumulators[ids])
    assert not np.array_equal(full.logs[0], full.logs[1])  # new streams per run


def test_monte_carlo_runs_share_wind_and_noise_across_controllers(make_scenario) -> None:
    loaded = load_scenario(_with(make_scenario, SENSED, duration=1.0))
    study = validate(Study, {"weather": {"turbulence_scale": {"spread": {"relative": 0.3}},
                                         "latency": {"min": 0, "max": 3}}}, "t")
    plan, _ = study_plan(study, loaded, 3, seed=2, gains=None)
    logs = {}
    for c in ("bsc", "smc"):
        res = simulate_batch(loaded, c, plants=plan.plants, x0=plan.x0, weather=plan.weather,
                             sensors=plan.sensors, log_every=1)
        cols = res.columns
        logs[c] = (res.logs[:, :, [cols.index(n) for n in ("wind_x", "wind_y", "wind_z")]],
                   res.logs[:, :, [cols.index(n) for n in MEAS]]
                   - res.logs[:, :, [cols.index(n) for n in L.STATE_NAMES]])
    wind_b, err_b = logs["bsc"]
    wind_s, err_s = logs["smc"]
    assert np.array_equal(wind_b, wind_s)  # the same wind realisation in run i
    assert not np.array_equal(wind_b[0], wind_b[1])
    # the same noise (measured - true is noise + bias + the latency's lag: compare the noise
    # alone on a study without latency)
    study = validate(Study, {"weather": {"noise_scale": {"spread": {"relative": 0.3}}}}, "t")
    plan, _ = study_plan(study, load_scenario(_with(make_scenario, "[sensors]\nposition = "
                                                    "{ noise = 0.01 }", name="n", duration=1.0)),
                         3, seed=2, gains=None)
    noise = []
    for c in ("bsc", "smc"):
        res = simulate_batch(plan_loaded(make_scenario), c, plants=plan.plants, x0=plan.x0,
                             weather=plan.weather, sensors=plan.sensors, log_every=1)
        noise.append(res.logs[:, :, res.columns.index("x_meas")]
                     - res.logs[:, :, res.columns.index("x")])
    np.testing.assert_allclose(noise[0], noise[1], rtol=0, atol=1e-12)
    assert not np.allclose(noise[0][0], noise[0][1])


def plan_loaded(make_scenario):
    return load_scenario(_with(make_scenario, "[sensors]\nposition = { noise = 0.01 }",
                               name="n", duration=1.0))


def test_each_runs_drawn_latency_delays_its_view(make_scenario) -> None:
    loaded = load_scenario(make_scenario(duration=1.0, disturbance='x = "sin(5*t)"'))
    study = validate(Study, {"weather": {"latency": {"min": 0, "max": 5}}}, "t")
    plan, _ = study_plan(study, loaded, 6, seed=4, gains=None)
    res = simulate_batch(loaded, "pidsmc", plants=plan.plants, x0=plan.x0, weather=plan.weather,
                         sensors=plan.sensors, log_every=1)
    meas = [res.columns.index(n) for n in MEAS]
    true = [res.columns.index(n) for n in L.STATE_NAMES]
    lats = [int(lab["latency"]) for lab in plan.labels]
    assert len(set(lats)) > 1
    for i, lat in enumerate(lats):
        m, t = res.logs[i][:, meas], res.logs[i][:, true]
        if lat:
            assert np.array_equal(m[lat:], t[:-lat]) and np.array_equal(m[:lat], t[[0] * lat])
        else:
            assert np.array_equal(m, t)


def test_a_study_factor_on_something_absent_is_refused(make_scenario) -> None:
    loaded = load_scenario(make_scenario(duration=1.0))
    for key in ("turbulence_scale", "gust_scale", "noise_scale"):
        study = validate(Study, {"weather": {key: {"spread": {"relative": 0.3}}}}, "t")
        with pytest.raises(ConfigError, match="change nothing") as exc:
            study_plan(study, loaded, 2, seed=0, gains=None)
        assert exc.value.key == f"weather.{key}"


def test_montecarlo_varies_wind_and_noise_and_reruns_identical(make_scenario, tmp_path) -> None:
    scen = _with(make_scenario, SENSED, duration=1.0)
    study = tmp_path / "w.toml"
    study.write_text("[weather]\nturbulence_scale = { spread = { relative = 0.5 } }\n"
                     "noise_scale = { spread = { relative = 0.5 } }\n"
                     "latency = { min = 0, max = 2 }\n")
    out = tmp_path / "mc"
    argv = ["montecarlo", scen, "--controllers", "bsc,pidsmc", "--runs", "6", "--study",
            str(study), "--out", str(out)]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", ["quadrobust", *argv])
        res = runner.invoke(app, argv)
    assert res.exit_code == 0, res.output
    header = (out / "runs.csv").read_text().splitlines()[0].split(",")
    for col in ("turbulence_scale", "noise_scale", "latency"):
        assert col in header
    res = runner.invoke(app, ["rerun", str(out)])
    assert res.exit_code == 0, res.output
    assert "runs.csv: identical" in " ".join(res.output.split()), res.output
    assert "verdict: re-run identical" in " ".join(res.output.split()), res.output


WEATHER_SCENARIOS = ("helix_turbulence", "scenario1_gusts", "scenario1_realistic",
                     "scenario2_realistic")


@pytest.mark.parametrize("name", WEATHER_SCENARIOS)
def test_every_registered_controller_flies_the_weather_scenarios(name: str) -> None:
    from quadrobust.control.contract import controller_names

    loaded = load_scenario(name, duration=1.0)
    for c in controller_names():
        r = simulate(loaded, c)
        cols = [r.columns.index(n) for n in (*L.STATE_NAMES, *L.INPUT_NAMES)]
        assert r.status_code == 0 and np.all(np.isfinite(r.data[:, cols])), c
        assert "wind_x" in r.columns or "x_meas" in r.columns


def test_a_turbulence_factor_on_zero_intensity_is_refused(make_scenario) -> None:
    loaded = load_scenario(_with(make_scenario, '[wind.mean]\nx = "3"\n[wind.turbulence]\n'
                                 'model = "dryden"\nsigma = 0.0\nlength = 5.0', duration=1.0))
    study = validate(Study, {"weather": {"turbulence_scale": {"spread": {"relative": 0.5}}}}, "t")
    with pytest.raises(ConfigError, match="non-zero intensity"):
        study_plan(study, loaded, 2, seed=0, gains=None)


def test_compare_survives_runs_that_stop_at_once(make_scenario, tmp_path) -> None:
    """Noise so large that the controllers' output is not finite at the first sample: the
    runs hold no rows; tables, figures and report are still written."""
    path = _with(make_scenario, "[sensors]\nposition = { noise = 1e308 }", duration=1.0)
    res = runner.invoke(app, ["compare", path, "--out", str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "c" / "report.html").is_file()


def test_a_study_factor_cannot_take_the_wind_beyond_its_bound() -> None:
    loaded = load_scenario("helix_turbulence", duration=1.0)
    study = validate(Study, {"weather": {"turbulence_scale": {"nominal": 1000.0}}}, "t")
    with pytest.raises(ConfigError, match="1000 m/s") as exc:
        study_plan(study, loaded, 2, seed=0, gains=None)
    assert exc.value.key == "weather.turbulence_scale"
