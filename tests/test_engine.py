"""Engine: hover equilibrium, free fall, RK order, disturbance switching, batch = single runs."""

from __future__ import annotations

import numpy as np
import pytest

from quadrobust.engine import layout as E
from quadrobust.engine.simulate import simulate, simulate_batch
from quadrobust.model import layout as L
from quadrobust.model.tableau import TABLEAUX
from quadrobust.model.vehicle import load_vehicle
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import load_scenario


def _openloop_gains(tmp_path, u_m="0.486*9.81", u_phi="0", u_theta="0", u_psi="0"):
    path = tmp_path / "ol.toml"
    path.write_text(f'[controller]\nname = "openloop"\n[inputs]\nu_m = "{u_m}"\nu_phi = "{u_phi}"\n'
                    f'u_theta = "{u_theta}"\nu_psi = "{u_psi}"\n')
    return str(path)


def test_tableaux_are_consistent():
    for tab in TABLEAUX.values():
        assert tab.b.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(tab.a.sum(axis=1), tab.c)


def test_hover_equilibrium_is_exact(make_scenario, tmp_path):
    r = simulate(str(make_scenario(duration=10.0)), "openloop", _openloop_gains(tmp_path))
    assert r.ok
    pos = np.stack([r["x"], r["y"], r["z"]], axis=1)
    assert np.max(np.abs(pos - [1, 2, 3])) < 1e-10
    assert np.max(np.abs(r.data[:, E.C.state + L.V.dq : E.LOG.span("state").stop])) < 1e-12  # all rates
    assert np.all(r["psi"] == 0.3)


def test_free_fall_matches_closed_form(make_scenario, tmp_path):
    scen = make_scenario(duration=2.0)
    r = simulate(str(scen), "openloop", _openloop_gains(tmp_path, u_m="0"))
    v = load_vehicle("A")
    t = r.t
    k = v.k_dz / v.mass
    z = 3.0 - v.gravity / k * t - v.gravity / k**2 * np.expm1(-k * t)  # linear drag
    np.testing.assert_allclose(r["z"], z, atol=1e-10)
    np.testing.assert_allclose(r["dz"], v.gravity / k * np.expm1(-k * t), atol=1e-10)


def test_rk4_observed_order_is_four(make_scenario, tmp_path):
    """Control rate fixed (ZOH inputs at 1 ms): refine the RK sub-steps only."""
    gains = _openloop_gains(tmp_path, u_m="4.9 + 0.5*sin(3*t)", u_phi="2e-3*cos(2*t)",
                            u_theta="1e-3*sin(5*t)", u_psi="1e-3*cos(t)")
    dist = 'x = "0.5*cos(t)"\nphi = "0.5*cos(4*t)"\ntheta = "0.3*sin(2*t)"'
    finals = {}
    for n in (1, 2, 4, 64):
        scen = make_scenario(name=f"order{n}", duration=2.0, disturbance=dist,
                             simulation=f"control_period = 0.05\nsubsteps = {n}")
        r = simulate(str(scen), "openloop", gains)
        finals[n] = r.data[-1, E.LOG.span("state")]
    errs = [np.max(np.abs(finals[n] - finals[64])) for n in (1, 2, 4)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.3), orders


def test_disturbance_switches_on_its_step():
    for substeps in (1, 3):
        loaded = load_scenario("scenario1", overrides={"simulation": {"substeps": substeps}})
        c = compile_scenario(loaded)
        k5 = 5000  # step [5.000, 5.001): d_x = 1 from this step on, not in the one before
        assert np.all(c.disturbance_stages[k5 - 1, :, 0] == 0.0)  # incl. its last stage at 5.0
        assert np.all(c.disturbance_stages[k5, :, 0] == 1.0)
        assert c.disturbance_samples[k5 - 1, 0] == 0.0 and c.disturbance_samples[k5, 0] == 1.0
        assert np.all(c.disturbance_stages[60000] == 1.0)  # "hold" after 40 s (E38)
    zero = compile_scenario(load_scenario("scenario1", overrides={"disturbance": {"beyond": "zero"}}))
    assert np.all(zero.disturbance_stages[39999] == 1.0)
    assert np.all(zero.disturbance_stages[40000] == 0.0)


def test_time_varying_disturbance_at_stage_times():
    c = compile_scenario(load_scenario("scenario2"))
    k = 1234
    t = k * 1e-3 + np.array([0.0, 0.5e-3, 0.5e-3, 1e-3])
    np.testing.assert_allclose(c.disturbance_stages[k, :, 3], 0.5 * np.cos(t), rtol=1e-14)


def test_batch_equals_single_runs():
    loaded = load_scenario("scenario2", duration=3.0)
    base = loaded.vehicle
    plants = [base, load_vehicle("A", {"mass": 0.55}), load_vehicle("A", {"Ixx": 4.5e-3})]
    x0 = np.tile(compile_scenario(loaded).x0, (3, 1))
    x0[2, 0] += 0.3
    for ctrl in ("bsc", "smc", "pidsmc"):
        batch = simulate_batch(loaded, ctrl, plants=plants, nominals=[base] * 3, x0=x0,
                               log_every=1, threads=2)
        for i in range(3):
            single = simulate(loaded, ctrl, plant=plants[i], nominal=base, x0=x0[i])
            assert np.array_equal(batch.logs[i], single.data)
            assert batch.metrics(i) == single.metrics


def test_batch_is_independent_of_thread_count():
    loaded = load_scenario("scenario1", duration=5.0)
    plants = [load_vehicle("A", {"mass": m}) for m in (0.4, 0.45, 0.5, 0.55, 0.6)]
    one = simulate_batch(loaded, "pidsmc", plants=plants, nominals=[loaded.vehicle] * 5, threads=1)
    two = simulate_batch(loaded, "pidsmc", plants=plants, nominals=[loaded.vehicle] * 5, threads=2)
    assert np.array_equal(one.accumulators, two.accumulators)
    assert one.logs is None  # metrics only: no per-step memory


def test_divergence_stops_with_status(make_scenario, tmp_path):
    r = simulate(str(make_scenario(duration=10.0)), "openloop",
                 _openloop_gains(tmp_path, u_phi="0.01"))
    assert not r.ok and "pi/2" in r.status
    assert 0 < r.t_stop < 10.0
    assert r.data.shape[0] == int(round(r.t_stop / 1e-3))  # data kept up to the stop
    assert np.all(np.isfinite(r.data[:, : E.LOG.span("state").stop]))  # state up to the stop


def test_classic_rk4_path_equals_the_generic_tableau_loop_bit_for_bit():
    """The written-out RK4 (the common case) must give the generic loop's bits exactly."""
    from quadrobust.control.contract import get_controller
    from quadrobust.engine import kernel

    loaded = load_scenario("scenario2", duration=3.0)
    c = compile_scenario(loaded)
    ctrl = get_controller("pidsmc")
    p = loaded.vehicle.pack()
    from quadrobust.engine.simulate import single_run_arguments
    from quadrobust.model.parts import get_plant

    logs = []
    for tab_c in (c.tableau.c, np.array([0.0, 0.5, 0.5, 0.999])):  # c only selects the path
        args = single_run_arguments(c, ctrl, ctrl.default_gains, get_plant("chapter"), p, p)
        args["tableau"][-1] = tab_c  # the row of c (model/parts.py)
        kernel.simulate_one(*args.values())
        logs.append(args["log"])
    assert np.array_equal(logs[0], logs[1])


@pytest.mark.parametrize("psi0", [0.3, 2.0e5])
def test_sub_steps_outside_the_call_free_trigonometry_are_still_rk4(make_scenario, tmp_path, psi0):
    """A yaw rate above 20 rad/s (stage offsets |h dpsi| > 0.02) or a yaw beyond 1e5 rad puts the
    engine's call-free sin/cos out of range, and it redoes the sub-step with libm's: the run must
    be the RK4 of the plant all the same (an independent NumPy RK4, same held inputs)."""
    from test_plant import numpy_plant, to_spec

    scen = make_scenario(duration=1.5, initial=f"x = 1.0\ny = 2.0\nz = 3.0\npsi = {psi0}\n"
                                                "dphi = 0.5\ndpsi = 40.0")
    r = simulate(str(scen), "openloop",
                 _openloop_gains(tmp_path, u_phi="1e-4*sin(7*t)", u_psi="0.3"))
    assert r.ok
    assert np.max(np.abs(r["dpsi"])) > 30.0  # far beyond 20 rad/s: many redone sub-steps
    v = load_vehicle("A")
    h = 1e-3
    X = to_spec(r.data[0, E.LOG.span("state")])
    zero = np.zeros(6)
    for k in range(r.data.shape[0] - 1):
        u = r.data[k, E.LOG.span("u")]
        varpi = r.data[k, E.C.omega_r]
        k1 = numpy_plant(X, u, zero, varpi, v)
        k2 = numpy_plant(X + 0.5 * h * k1, u, zero, varpi, v)
        k3 = numpy_plant(X + 0.5 * h * k2, u, zero, varpi, v)
        k4 = numpy_plant(X + h * k3, u, zero, varpi, v)
        X = X + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        np.testing.assert_allclose(to_spec(r.data[k + 1, E.LOG.span("state")]), X, rtol=1e-11, atol=1e-9)


def test_stage_trigonometry_reports_when_it_is_out_of_range():
    """The switch to the libm redo: stage 0 needs |angle| <= 1e5, later stages offsets <= 0.02."""
    from numba import njit

    from quadrobust.model.plants import chapter_stages

    @njit(cache=False)
    def in_range(s, state, stage, p):
        out = np.zeros(12)
        trig0 = (0.0, 1.0, 0.0, 1.0, 0.0, 1.0)
        _, ok = chapter_stages._stage_derivative(s, stage, state, trig0, np.zeros(4),
                                                 np.zeros(6), 0.0, p, out, False, 0.0,
                                                 (0.0, 0.0, 0.0))
        return ok

    p = load_vehicle("A").pack()
    state = np.zeros(12)
    for angle in (3, 4, 5):
        for value, expect in ((0.3, True), (-9.9e4, True), (2.0e5, False), (np.nan, False)):
            x = state.copy()
            x[angle] = value
            assert in_range(0, x, x, p) == expect, (angle, value)
        for offset, expect in ((0.0199, True), (-0.0201, False), (0.5, False)):
            stage = state.copy()
            stage[angle] = offset
            assert in_range(1, state, stage, p) == expect, (angle, offset)
