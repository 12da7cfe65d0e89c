"""The engine's parts: motor lag and limits through the engine, the logged speeds against the
applied inputs, and the contract every registered controller and plant must keep."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadrobust.control.contract import controller_names, get_controller, load_plugin
from quadrobust.engine import layout as E
from quadrobust.engine.simulate import simulate, simulate_batch
from quadrobust.examples import FOLDER as EXAMPLES
from quadrobust.model import layout as L
from quadrobust.model.parts import plant_names
from quadrobust.model.vehicle import load_vehicle
from quadrobust.scenario.config import load_scenario

EXAMPLE = str(EXAMPLES / "pd_controller.py")
HOVER = "0.486*9.81"


def _openloop(tmp_path, u_m, u_phi="0", u_theta="0", u_psi="0"):
    path = tmp_path / "ol.toml"
    path.write_text(f'[controller]\nname = "openloop"\n[inputs]\nu_m = "{u_m}"\nu_phi = "{u_phi}"\n'
                    f'u_theta = "{u_theta}"\nu_psi = "{u_psi}"\n')
    return str(path)


def _scenario(tmp_path, actuators="", plant="chapter", duration=1.0, reference='z = "1"'):
    """A scenario file; `reference` gives z (x, y and psi stay 0)."""
    path = tmp_path / "s.toml"
    path.write_text(f'[scenario]\nname = "parts"\n[plant]\nmodel = "{plant}"\n[actuators]\n'
                    f'{actuators}\n[simulation]\nduration = {duration}\n[initial_state]\nz = 1.0\n'
                    f'[reference]\nx = "0"\ny = "0"\n{reference}\npsi = "0"\n')
    return str(path)


@pytest.mark.parametrize("plant", ["chapter", "rigid_body"])
def test_motor_lag_step_response_has_the_time_constant(tmp_path, plant):
    """A thrust step from hover to 1.2 x hover: each rotor follows
    Omega(t) = Omega_c + (Omega_h - Omega_c) exp(-t / tau)."""
    tau = 0.05
    r = simulate(_scenario(tmp_path, f"motor_time_constant = {tau}", plant), "openloop",
                 _openloop(tmp_path, f"1.2*{HOVER}"))
    v = load_vehicle("A")
    w_h = v.hover_speed
    w_c = math.sqrt(1.2 * 0.486 * 9.81 / (4 * v.thrust_factor))
    expect = w_c + (w_h - w_c) * np.exp(-r.t / tau)
    for w in ("w1", "w2", "w3", "w4"):
        np.testing.assert_allclose(r[w], expect, rtol=1e-9)
        np.testing.assert_allclose(r[w + "_cmd"][1:], w_c, rtol=1e-12)
    # the applied thrust is the forward mix of the lagging rotors, not the command
    np.testing.assert_allclose(r["u_m"], 4 * v.thrust_factor * r["w1"] ** 2, rtol=1e-12)


def test_rotor_limits_and_acceleration_limit_hold(tmp_path):
    amax = 3000.0
    r = simulate(_scenario(tmp_path, "rotor_limits = true\nomega_min = 150.0\nomega_max = 240.0\n"
                           f"motor_time_constant = 0.02\nmax_acceleration = {amax}", "rigid_body",
                           reference='z = "1 + 0.5*sin(6*t)"'), "pidsmc")
    rotors = np.stack([r[w] for w in L.ROTOR_NAMES])
    assert rotors.min() >= 150.0 - 1e-9 and rotors.max() <= 240.0 + 1e-9
    rate = np.abs(np.diff(rotors, axis=1)) / 1e-3
    assert rate.max() <= amax * (1 + 1e-9)
    assert rate.max() > 0.5 * amax  # the limit was reached, not merely respected
    assert r.metrics["infeasible_time"] > 0.0


@pytest.mark.parametrize("limits", ["", "rotor_limits = true"])
@pytest.mark.parametrize("plant", ["chapter", "rigid_body"])
def test_logged_speeds_reproduce_the_applied_inputs(tmp_path, limits, plant):
    """u = mix(Omega |Omega|) of the logged applied speeds, in a run that asks for negative
    Omega^2 (scenario 2's first seconds) with and without limits."""
    loaded = load_scenario("scenario2", duration=2.0,
                           overrides={"plant": {"model": plant}, "actuators": {
                               "rotor_limits": bool(limits)}})
    r = simulate(loaded, "pidsmc")
    v = loaded.vehicle
    sq = np.stack([r[w] * np.abs(r[w]) for w in L.ROTOR_NAMES])
    b, d, l = v.thrust_factor, v.drag_factor, v.arm_length
    mixed = np.stack([b * sq.sum(0), l * b * (sq[3] - sq[1]), l * b * (sq[2] - sq[0]),
                      d * (-sq[0] + sq[1] - sq[2] + sq[3])])
    for i, name in enumerate(L.INPUT_NAMES):
        scale = np.max(np.abs(r[name])) + 1e-300
        np.testing.assert_allclose(mixed[i], r[name], rtol=0, atol=1e-12 * scale)
    cmd_sq = np.stack([r[w + "_cmd"] * np.abs(r[w + "_cmd"]) for w in L.ROTOR_NAMES])
    assert (cmd_sq < 0).any() == (r.metrics["negative_omega_sq_time"] > 0)
    assert r.metrics["negative_omega_sq_time"] > 0  # the case the issue names is covered


def _all_controllers():
    load_plugin(EXAMPLE)
    return controller_names()


@pytest.mark.parametrize("plant", plant_names())
@pytest.mark.parametrize("controller", _all_controllers())
def test_contract_every_controller_on_every_plant(plant, controller, tmp_path):
    """Each registered controller flies each registered plant: the log has the engine's
    columns, the plant's and the controller's diagnostics, finite values, and a batch of two
    equals two single runs bit for bit."""
    ctrl = get_controller(controller)
    gains = _openloop(tmp_path, HOVER) if controller == "openloop" else None
    loaded = load_scenario("scenario2", duration=1.0, overrides={"plant": {"model": plant}})
    r = simulate(loaded, ctrl, gains)
    assert r.ok, r.status
    assert r.columns[: E.N_LOG_BASE] == E.LOG_COLUMNS
    assert len(r.columns) == len(set(r.columns))
    assert r.columns[len(r.columns) - len(ctrl.diagnostics):] == tuple(ctrl.diagnostics) or \
        not ctrl.diagnostics
    finite = [i for i in range(E.N_LOG_BASE) if i not in range(*E.LOG.span("att_ref").indices(
        E.N_LOG_BASE))]  # attitude commands are NaN for a controller without them
    assert np.all(np.isfinite(r.data[:, finite]))
    gm = ctrl.load_gains(gains) if gains else ctrl.default_gains
    batch = simulate_batch(loaded, ctrl, gains=[gm, gm], log_every=1)
    for i in range(2):
        np.testing.assert_array_equal(batch.logs[i], r.data)


def test_packed_gains_build_their_memory_or_are_refused(tmp_path):
    """simulate_batch(gains=<array>) builds each run's memory from its packed gains (cascade
    laws), and refuses a controller whose memory needs its gains model."""
    ctrl = get_controller("pidsmc")
    packed = np.tile(ctrl.pack(ctrl.default_gains), (2, 1))
    a = simulate_batch("scenario1", ctrl, gains=packed, duration=1.0)
    b = simulate_batch("scenario1", ctrl, gains=[ctrl.default_gains] * 2, duration=1.0)
    np.testing.assert_array_equal(a.accumulators, b.accumulators)
    from quadrobust.errors import ConfigError

    ol = get_controller("openloop")
    with pytest.raises(ConfigError, match="gains model"):
        simulate_batch("scenario1", ol, gains=np.zeros((2, 1)), duration=1.0)


def test_registration_refuses_what_the_engine_cannot_hold():
    import dataclasses

    from quadrobust.control.contract import MAX_DIAG, register_controller

    base = get_controller("bsc")
    too_many = dataclasses.replace(base, name="wide", diagnostics=tuple(
        f"d{i}" for i in range(MAX_DIAG + 6)))
    with pytest.raises(ValueError, match="70 diagnostics, more than the 64"):
        register_controller(too_many)
    with pytest.raises(ValueError, match="repeat"):
        register_controller(dataclasses.replace(base, name="twice", diagnostics=("a", "a")))
    with pytest.raises(ValueError, match="STEP_SIGNATURE"):
        register_controller(dataclasses.replace(base, name="plain", step=lambda *a: 0))
    with pytest.raises(ValueError, match="1-D float64"):
        register_controller(dataclasses.replace(base, name="nan", pack=lambda g: np.array([np.nan])))
    assert "wide" not in controller_names()


@pytest.mark.parametrize("plant", plant_names())
def test_engine_shortcuts_give_the_bits_of_the_full_path(plant):
    """The kernel's shortcuts (the view read from the state, perfect sensing without a measure
    call) must change nothing: the same log as through observe and measure."""
    from quadrobust.engine import kernel
    from quadrobust.engine.simulate import single_run_arguments
    from quadrobust.model.parts import get_plant
    from quadrobust.scenario.compile import compile_scenario

    loaded = load_scenario("scenario2", duration=2.0)
    comp = compile_scenario(loaded)
    ctrl = get_controller("pidsmc")
    p = loaded.vehicle.pack()
    logs = []
    for full in (False, True):
        args = single_run_arguments(comp, ctrl, ctrl.default_gains, get_plant(plant), p, p)
        if full:
            args["shortcuts"] = 0
        kernel.simulate_one(*args.values())
        logs.append(args["log"])
    np.testing.assert_array_equal(logs[0], logs[1])


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("name", __import__("quadrobust.scenario.config", fromlist=["x"])
                         .builtin_scenarios())
def test_contract_every_builtin_disturbance(name, substeps):
    """The disturbance the engine integrates: one row of 6 per stage of every sub-step, finite,
    the same on every compilation, and at each sample equal to the first stage of its step
    (the same time, the same piece)."""
    from quadrobust.scenario.compile import compile_scenario

    loaded = load_scenario(name, duration=5.0, overrides={"simulation": {"substeps": substeps}})
    a, b = compile_scenario(loaded), compile_scenario(loaded)
    n_stage = a.tableau.b.size
    assert a.disturbance_stages.shape == (a.n_steps, substeps * n_stage, L.N_CHANNELS)
    assert a.disturbance_samples.shape == (a.n_steps + 1, L.N_CHANNELS)
    assert np.all(np.isfinite(a.disturbance_stages)) and np.all(np.isfinite(a.disturbance_samples))
    np.testing.assert_array_equal(a.disturbance_stages, b.disturbance_stages)
    np.testing.assert_array_equal(a.disturbance_stages[:, 0, :], a.disturbance_samples[:-1])


def test_a_study_keeps_the_vehicles_own_rotor_limits():
    """A study without [rotor_limits] flies the vehicle's own (a preset's omega_max too)."""
    from quadrobust.analysis.study_config import Study, sample_runs

    v = load_vehicle("crazyflie")
    plants, *_ = sample_runs(Study(), v, np.zeros(12), 2, 0)
    assert np.all(plants[:, L.P.limits_on] == 1.0) and np.all(plants[:, L.P.omega_max] == 2500.0)
    tw = Study.model_validate({"rotor_limits": {"thrust_to_weight": 1.5}})
    plants, *_ = sample_runs(tw, v, np.zeros(12), 1, 0)
    assert plants[0, L.P.omega_max] == pytest.approx(math.sqrt(1.5) * v.hover_speed)


@pytest.mark.parametrize("actuators, key, text", [
    ("omega_min = 500.0", "key 'actuators'", "omega_max = 282.634 rad/s (vehicle 'A' rotor_limits"),
    ("motor_time_constant = 0.0005", "key 'actuators.motor_time_constant'",
     "shorter than the RK sub-step 0.001 s"),
    ("max_acceleration = 100.0", "actuators", "needs motor_time_constant > 0"),
    ("omega_min = 300.0\nomega_max = 200.0", "actuators", "omega_max must exceed omega_min"),
])
def test_bad_actuators_are_refused_naming_the_key(tmp_path, actuators, key, text):
    from typer.testing import CliRunner

    from quadrobust.cli import app

    path = _scenario(tmp_path, actuators)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", path, "-c", "bsc", "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert key in res.output and text in res.output and path in res.output
    assert not out.exists()
