"""The baselines (PX4-style PID, SE(3), super-twisting, ADRC, LQR) against closed forms, linear
models and their theory; the linearisation against the hover closed form; python-control
interop and its example."""

from __future__ import annotations

import math
import runpy
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg as sl
from typer.testing import CliRunner

import quadrobust
from quadrobust.analysis.tuning import tunable_controllers
from quadrobust.cli import app
from quadrobust.control.contract import get_controller
from quadrobust.control.lqr import design_gain, weights
from quadrobust.engine.simulate import simulate
from quadrobust.errors import ConfigError
from quadrobust.examples import FOLDER as EXAMPLES
from quadrobust.linear.linearize import view_derivative
from quadrobust.model import layout as L
from quadrobust.model.vehicle import load_vehicle

runner = CliRunner()


def _scenario(make_scenario, dist="", duration=20.0, **kw):
    return str(make_scenario(duration=duration, disturbance=dist, **kw))


def _with_gains(name, **changes):
    gm = get_controller(name).default_gains
    data = gm.model_dump()
    for path, value in changes.items():
        node = data
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return type(gm).model_validate(data)


# -- linearisation --------------------------------------------------------------------------
@pytest.mark.parametrize("plant", ["chapter", "rigid_body"])
@pytest.mark.parametrize("preset", ["A", "hummingbird"])
def test_hover_linearisation_is_the_closed_form(plant, preset):
    """At hover (psi = 0): x'' = g theta - (k_dx/m + c) x', y'' = -g phi - (k_dy/m + c) y',
    z'' = du_m/m - k_dz/m z', and each rotation q'' = du_q / I_q, with c = 4 k_rd Omega_h / m
    the rotor drag; on the rigid body the hubs' drag also damps the yaw rate,
    psi'' += -4 k_rd Omega_h l^2 / Izz psi' (each hub moves at l r); nothing else."""
    v = load_vehicle(preset)
    sys = quadrobust.linearize(v, plant=plant)
    assert list(sys.state_labels) == list(L.STATE_NAMES)
    assert list(sys.input_labels) == list(L.INPUT_NAMES)
    g, m = v.gravity, v.mass
    c = 4 * v.rotor_drag * v.hover_speed / m
    a = np.zeros((12, 12))
    a[:6, 6:] = np.eye(6)
    a[6, 4], a[7, 3] = g, -g
    a[6, 6], a[7, 7], a[8, 8] = -v.k_dx / m - c, -v.k_dy / m - c, -v.k_dz / m
    if plant == "rigid_body":
        a[11, 11] = -4 * v.rotor_drag * v.hover_speed * v.arm_length**2 / v.Izz
    b = np.zeros((12, 4))
    b[8, 0], b[9, 1], b[10, 2], b[11, 3] = 1 / m, 1 / v.Ixx, 1 / v.Iyy, 1 / v.Izz
    np.testing.assert_allclose(sys.A, a, rtol=0, atol=1e-7 * np.abs(a).max())
    np.testing.assert_allclose(sys.B, b, rtol=0, atol=1e-7 * np.abs(b).max())


@pytest.mark.parametrize("plant", ["chapter", "rigid_body"])
def test_trim_in_forward_flight_balances_the_drag(plant):
    v = load_vehicle("hummingbird")
    t = quadrobust.trim(v, plant, velocity=(3.0, 0.0, 0.0))
    p = v.pack()
    np.testing.assert_allclose(view_derivative(plant, p, t.view, t.u)[6:], 0.0, atol=1e-9)
    assert t.view[L.V.q + L.THETA] > 0.0  # pitched into the flow
    if plant == "chapter":  # tan(theta) = drag / weight, exactly
        drag = (v.k_dx + 4 * v.rotor_drag * np.sqrt(t.u[0] / (4 * v.thrust_factor))) * 3.0
        assert math.tan(t.view[L.V.q + L.THETA]) == pytest.approx(drag / (m := v.mass) / v.gravity,
                                                                 rel=1e-6) and m > 0
    moving = quadrobust.linearize(v, plant, at={"velocity": (3.0, 0.0, 0.0)})
    hover = quadrobust.linearize(v, plant)
    assert not np.allclose(moving.A, hover.A)
    with pytest.raises(ConfigError, match="velocity"):
        quadrobust.trim(v, plant, velocity=(math.nan, 0.0, 0.0))
    with pytest.raises(ConfigError, match="unknown plant"):
        quadrobust.linearize(v, "bicycle")


def test_a_run_converts_to_time_response_data():
    r = simulate("scenario2", "bsc", duration=1.0, log_every=10)
    resp = quadrobust.to_time_response(r)
    assert isinstance(resp, control.TimeResponseData)
    np.testing.assert_array_equal(resp.time, r["t"])
    np.testing.assert_array_equal(resp.outputs[resp.output_labels.index("theta")], r["theta"])
    np.testing.assert_array_equal(resp.inputs[resp.input_labels.index("u_m")], r["u_m"])


def test_the_python_control_example_designs_and_flies():
    module = runpy.run_path(str(EXAMPLES / "python_control_design.py"))
    got = module["main"]()
    assert got["slowest_pole"] == pytest.approx(-1.5, abs=1e-6)
    assert 0.0 < got["rmse_pos"] < 1.0


# -- LQR ------------------------------------------------------------------------------------
def test_lqr_gain_solves_the_riccati_equation_and_places_the_rule_poles():
    """K (python-control's lqr on quadrobust's linearisation) against SciPy's Riccati solver
    directly, and the closed loop's eigenvalues against those python-control reports."""
    v = load_vehicle("A")
    p = v.pack()
    sys = quadrobust.linearize(v)
    k = design_gain(p, 2.0, 10.0, 10.0)
    b = np.array([sys.B[8, 0], sys.B[9, 1], sys.B[10, 2], sys.B[11, 3]])
    q, r = weights(b, np.array([2.0, 10.0, 10.0, 10.0]), v.gravity)
    x = sl.solve_continuous_are(sys.A, sys.B, q, r)
    np.testing.assert_allclose(k, np.linalg.solve(r, sys.B.T @ x), rtol=1e-8, atol=1e-10)
    _, _, e_ref = control.lqr(sys, q, r)
    eig = np.linalg.eigvals(sys.A - sys.B @ k)
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(e_ref), rtol=1e-8)
    # the rule: z and yaw get their double poles, (s + 2)^2 and (s + 10)^2 (up to the tiny
    # linear drag of set A, which the double-integrator rule leaves out)
    acl = sys.A - sys.B @ k
    np.testing.assert_allclose(np.poly(acl[np.ix_([2, 8], [2, 8])]), [1, 4, 4], atol=2e-3)
    np.testing.assert_allclose(np.poly(acl[np.ix_([5, 11], [5, 11])]), [1, 20, 100], atol=1e-6)
    ctrl = get_controller("lqr")
    heavy = v.model_copy(update={"mass": 2 * v.mass}).pack()
    assert not np.allclose(ctrl.pack_for(ctrl.default_gains, heavy),
                           ctrl.pack_for(ctrl.default_gains, p))  # designed for its nominal
    with pytest.raises(ConfigError, match="designed from the nominal vehicle"):
        ctrl.pack(ctrl.default_gains)


def test_lqr_small_deviation_follows_the_linear_closed_loop(make_scenario):
    """From 5 cm off hover the nonlinear run and python-control's linear closed loop agree."""
    path = _scenario(make_scenario, duration=3.0, reference='x = "1"\ny = "2"\nz = "3"\npsi = "0"',
                     initial="x = 1.05\ny = 2.0\nz = 3.03\npsi = 0.0")
    r = simulate(path, "lqr")
    sys = quadrobust.linearize("A")
    k = design_gain(load_vehicle("A").pack(), 2.0, 10.0, 10.0)
    x0 = np.zeros(12)
    x0[0], x0[2] = 0.05, 0.03
    lin = control.initial_response(control.ss(sys.A - sys.B @ k, np.zeros((12, 1)),
                                              np.eye(12), 0), r["t"], x0)
    np.testing.assert_allclose(r["x"] - 1.0, lin.outputs[0], atol=1e-3 * 0.05 + 2e-4)
    np.testing.assert_allclose(r["z"] - 3.0, lin.outputs[2], atol=1e-4)


# -- cascaded PID ---------------------------------------------------------------------------
def test_pid_integral_removes_a_constant_disturbance_offset(make_scenario):
    """With the integrals the offsets vanish; without them they are the P-P cascade's
    d / (P_vel P_pos) = 1 / (4.2 * 0.9403) m and d / (P_rate P_att) = 1 / (21 * 4.701) rad."""
    path = _scenario(make_scenario, 'x = "1"\nz = "1"\npsi = "1"', duration=40.0)
    r = simulate(path, "pid")
    tail = r.t > 30
    assert np.max(np.abs(r["x"][tail] - 1.0)) < 1e-3
    assert np.max(np.abs(r["z"][tail] - 3.0)) < 1e-3
    assert np.max(np.abs(r["psi"][tail] - 0.3)) < 1e-4
    no_i = _with_gains("pid", **{"velocity.i": [0.0] * 3, "rate.i": [0.0] * 3})
    r0 = simulate(path, "pid", no_i)
    assert np.mean(r0["z"][tail] - 3.0) == pytest.approx(1 / (4.2 * 0.9403), rel=0.01)
    assert np.mean(r0["psi"][tail] - 0.3) == pytest.approx(1 / (21 * 4.701), rel=0.02)


# -- super-twisting -------------------------------------------------------------------------
def st_reaching_bound(k1: float, k2: float, lip: float, zeta0: np.ndarray) -> float:
    """An upper bound of the super-twisting reaching time: V = zeta' P zeta with
    zeta = (|s|^1/2 sign s, nu + d), A' P + P A = -Q, A = [[-k1/2, 1/2], [-k2, 0]] (Moreno and
    Osorio 2012); with |dd/dt| <= L, Young's inequality gives dV/dt <= -zeta' Qt zeta / |zeta1|,
    Qt = Q - P B B' P - L^2 C' C, so dV/dt <= -gamma V^1/2, gamma = lmin(Qt) / lmax(P)^1/2,
    and T <= 2 V(0)^1/2 / gamma. The least T over a grid of Q = a diag(1, q2)."""
    a = np.array([[-k1 / 2, 0.5], [-k2, 0.0]])
    b = np.array([[0.0], [1.0]])
    c = np.array([[1.0, 0.0]])
    best = math.inf
    for q2 in np.geomspace(1e-3, 1e3, 61):
        p1 = sl.solve_continuous_lyapunov(a.T, -np.diag([1.0, q2]))
        for scale in np.geomspace(1e-4, 1e2, 121):
            p = scale * p1
            qt = scale * np.diag([1.0, q2]) - p @ b @ b.T @ p - lip**2 * c.T @ c
            lq = np.linalg.eigvalsh(qt).min()
            if lq > 0:
                gamma = lq / math.sqrt(np.linalg.eigvalsh(p).max())
                best = min(best, 2 * math.sqrt(zeta0 @ p @ zeta0) / gamma)
    return best


def test_stsmc_reaches_the_surface_in_finite_time_within_the_bound(make_scenario):
    """z channel, d = 0.5 + 0.5 sin t (|dd/dt| <= 0.5), s(0) = lam e(0) = -4: |s| comes to
    stay below 1e-3 before the Lyapunov bound (the second-order sliding mode)."""
    path = _scenario(make_scenario, 'z = "0.5 + 0.5*sin(t)"', duration=20.0,
                     initial="x = 1.0\ny = 2.0\nz = 1.0\npsi = 0.3")
    r = simulate(path, "stsmc")
    s = r["s_z"]
    gm = get_controller("stsmc").default_gains.gains.z
    assert s[0] == pytest.approx(gm.lam * (1.0 - 3.0))
    zeta0 = np.array([-math.sqrt(abs(s[0])), 0.0 + 0.5])
    bound = st_reaching_bound(gm.k1, gm.k2, 0.5, zeta0)
    # the trajectory twists about s = 0 before it stays: reached = after the last |s| >= 1e-3
    reached = int(np.nonzero(np.abs(s) >= 1e-3)[0][-1]) + 1
    assert reached < s.size - 1000 and r.t[reached] <= bound, (r.t[reached], bound)
    # nu takes up the disturbance on the surface: nu = -d
    tail = r.t > r.t[reached] + 1.0
    np.testing.assert_allclose(r["nu_z"][tail], -(0.5 + 0.5 * np.sin(r.t[tail])), atol=2e-2)


def test_stsmc_gains_must_meet_levants_condition(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text('[controller]\nname = "stsmc"\n[gains]\nz = { lam = 2.0, k1 = 1.0, k2 = 2.0, '
                    'L = 1.0 }\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"k1 = 1 is below sqrt\(4 L \(k2 \+ L\) / \(k2 - L\)\)"):
        get_controller("stsmc").load_gains(str(path))
    path.write_text('[controller]\nname = "stsmc"\n[gains]\nz = { lam = 2.0, k1 = 9.0, k2 = 0.5, '
                    'L = 1.0 }\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="k2 = 0.5 must exceed L = 1"):
        get_controller("stsmc").load_gains(str(path))


# -- ADRC -----------------------------------------------------------------------------------
def test_adrc_observer_estimates_a_constant_disturbance(make_scenario):
    path = _scenario(make_scenario, 'z = "1"\npsi = "0.5"', duration=15.0)
    r = simulate(path, "adrc")
    tail = r.t > 10
    np.testing.assert_allclose(r["dhat_z"][tail], 1.0, rtol=1e-3)
    np.testing.assert_allclose(r["dhat_psi"][tail], 0.5, rtol=1e-3)
    assert np.max(np.abs(r["z"][tail] - 3.0)) < 1e-3  # and rejects it: no offset
    assert np.max(np.abs(r["psi"][tail] - 0.3)) < 1e-4


def test_adrc_observer_watches_the_output_through_reference_steps(make_scenario):
    """A 0.1 m step of x_ref and a 0.3 rad step of psi_ref: the observer is moved with the
    reference (Gao's output observer), so no jump enters the disturbance estimate; the error
    form alone overshot 65 % and undershot 51 %."""
    path = _scenario(make_scenario, duration=12.0, reference=(
        'x = [ { until = 5, expr = "1" }, { expr = "1.1" } ]\ny = "2"\nz = "3"\n'
        'psi = [ { until = 6, expr = "0.3" }, { expr = "0.0" } ]'))
    r = simulate(path, "adrc")
    after = r.t > 5.0
    assert np.max(r["x"][after]) - 1.1 < 0.02 * 0.1
    assert np.min(r["psi"][r.t > 6.0]) > -0.02 * 0.3
    assert abs(r["x"][-1] - 1.1) < 1e-4 and abs(r["psi"][-1]) < 1e-4


# -- SE(3) ----------------------------------------------------------------------------------
def test_se3_recovers_from_150_degrees_of_roll_where_euler_laws_cannot(make_scenario):
    path = Path(_scenario(make_scenario, duration=6.0,
                          initial="x = 1.0\ny = 2.0\nz = 3.0\npsi = 0.3\nphi = 2.618"))
    path.write_text(path.read_text() + '\n[plant]\nmodel = "rigid_body"\n[actuators]\n'
                    'rotor_limits = true\n', encoding="utf-8")
    r = simulate(str(path), "se3")
    assert r.ok
    err = np.sqrt((r["x"] - 1) ** 2 + (r["y"] - 2) ** 2 + (r["z"] - 3) ** 2)
    assert err[-1] < 0.05 and abs(r["phi"][-1]) < 0.01
    assert r.t[np.argmax(np.abs(r["phi"]) < 0.1)] < 1.5  # upright within 1.5 s
    for euler in ("bsc", "smc", "pidsmc"):
        e = simulate(str(path), euler)
        final = np.sqrt((e["x"][-1] - 1) ** 2 + (e["y"][-1] - 2) ** 2 + (e["z"][-1] - 3) ** 2)
        assert not e.ok or final > 1.0, euler
    with pytest.raises(ConfigError, match="must be below pi/2 on the 'chapter' plant"):
        quadrobust.load_scenario(str(make_scenario(initial="phi = 2.0")))


# -- every baseline tunes -------------------------------------------------------------------
@pytest.mark.parametrize("name", [n for n in tunable_controllers()
                                  if n not in ("bsc", "smc", "pidsmc")])
def test_every_baseline_tunes_with_tune(name, tmp_path):
    out = tmp_path / "t"
    res = runner.invoke(app, ["tune", name, "--scenario", "scenario2", "--duration", "2",
                              "--budget", "8", "--seed", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    tuned = get_controller(name).load_gains(str(out / "tuned_gains.toml"))
    assert simulate("scenario2", name, tuned, duration=1.0).ok


def test_every_point_of_the_tuning_box_is_admissible():
    """The tuner's box of each baseline lies inside its gains' conditions (STSMC: k2 >= 2 L,
    k1 >= sqrt(12 L) inside Levant's condition), so no budget is spent on refused candidates."""
    from quadrobust.analysis.tuning import gains_at, make_space

    rng = np.random.default_rng(0)
    bound = dict.fromkeys(L.CHANNELS, 1.0)
    for name in ("stsmc", "adrc", "pid", "se3", "lqr"):
        default = get_controller(name).default_gains
        space = make_space(name, default, bound)
        for _ in range(200):
            gains_at(space, default, rng.uniform(space.lower, space.upper))  # raises if not
    notes = make_space("stsmc", get_controller("stsmc").default_gains, bound).notes
    assert any("inside Levant's condition" in n for n in notes)


def test_bad_lqr_gains_and_linearisation_arguments_are_refused(tmp_path):
    path = tmp_path / "g.toml"
    lqr = get_controller("lqr")
    head = '[controller]\nname = "lqr"\n'
    k12, k11 = "K = " + str([[0.0] * 12] * 4) + "\n", "K = " + str([[0.0] * 11] * 4) + "\n"
    for text, fragment in (
        (head + "[design]\nomega_attitude = 1e12\n", "less than or equal to 10000"),
        (head + "[design]\nomega_position = 1e-30\n", "greater than or equal to 0.001"),
        (k12 + head + "[design]\nomega_yaw = 5.0\n", "not both"),
        (k11 + head, "at least 12"),
    ):
        path.write_text(text, encoding="utf-8")
        with pytest.raises(ConfigError, match=fragment):
            lqr.load_gains(str(path))
    v = load_vehicle("A")
    for kwargs, fragment in ((dict(velocity="abc"), "three finite numbers"),
                             (dict(yaw=None), "finite yaw"),
                             (dict(velocity=(1e6, 0, 0)), "needs a tilt of 89")):
        with pytest.raises(ConfigError, match=fragment):
            quadrobust.trim(v, **kwargs)
    with pytest.raises(ConfigError, match="unknown trim keys"):
        quadrobust.linearize(v, at={"speed": 3.0})
    with pytest.raises(ConfigError, match="not an equilibrium"):
        quadrobust.linearize(v, at=quadrobust.Trim(np.zeros(12), np.zeros(4)))
    bad = v.pack()
    bad[L.P.mass] = -1.0
    with pytest.raises(ConfigError, match="positive mass"):
        quadrobust.linearize(bad)
    with pytest.raises(TypeError, match="takes a Result"):
        quadrobust.to_time_response({"t": [0.0]})
    # yaw is periodic: a yaw a million turns on linearises as its remainder
    a = quadrobust.linearize(v, at={"velocity": (1, 0, 0), "yaw": 0.3}).A
    b = quadrobust.linearize(v, at={"velocity": (1, 0, 0), "yaw": 0.3 + 2e6 * math.pi}).A
    np.testing.assert_allclose(a, b, atol=1e-7)
