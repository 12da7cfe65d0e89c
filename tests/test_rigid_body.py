"""The rigid-body plant against RotorPy's dynamics, closed forms and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadrobust.model import layout as L
from quadrobust.model.actuator_config import Actuators
from quadrobust.model.actuators import apply_actuators
from quadrobust.model.parts import HELD
from quadrobust.model.plants import chapter as chapter_plant
from quadrobust.model.plants import rigid_body as rb
from quadrobust.model.tableau import TABLEAUX
from quadrobust.model.vehicle import load_vehicle

H = 1e-3
RK4 = TABLEAUX["rk4"]
S = rb.S


def _bare(**extra):
    """Vehicle A with the terms RotorPy lacks switched off (gyroscopic term, linear and angular
    drag) and its gravity (9.81)."""
    over = {"Jr": 0.0, "k_dx": 0.0, "k_dy": 0.0, "k_dz": 0.0, "k_dphi": 0.0, "k_dtheta": 0.0,
            "k_dpsi": 0.0, "gravity": 9.81}
    over.update(extra)
    return load_vehicle("A", over)


def _advance(plant, state, p, w, n_steps=1, dist=None, substeps=1, wind=(0.0, 0.0, 0.0)):
    """n_steps periods H of `plant` (RK4, `substeps` sub-steps each) with the rotor speeds w
    and the wind (m/s, world) held (no motor dynamics)."""
    n_stage = RK4.b.size
    d = np.zeros((1, n_stage * substeps, 6)) if dist is None else np.tile(
        dist, (1, n_stage * substeps, 1))
    work = np.zeros(plant.work_size(n_stage))
    tableau = np.ascontiguousarray(np.vstack([RK4.a, RK4.b, RK4.c]))
    rot = plant.state.span("rotors")
    held = np.zeros(HELD.size)
    held[HELD.span("dist_scale")] = 1.0
    held[HELD.span("wind")] = wind
    for _ in range(n_steps):
        state[rot] = w
        held[HELD.span("w_cmd")] = w
        held[HELD.span("u")] = _mixed(w, p)
        held[HELD.at.varpi] = w[0] - w[1] + w[2] - w[3]
        plant.advance(state, held, p, d, 0, substeps, H / substeps, tableau, work)
    return state


def _mixed(w, p):
    sq = w * np.abs(w)
    b, d, l = p[L.P.thrust], p[L.P.drag], p[L.P.arm]
    return (b * sq.sum(), l * b * (sq[3] - sq[1]), l * b * (sq[2] - sq[0]),
            d * (-sq[0] + sq[1] - sq[2] + sq[3]))


def _rotorpy(v, rotor_drag=0.0):
    from rotorpy.vehicles import multirotor as rotorpy  # installed by the test extra
    l = v.arm_length
    params = {
        "mass": v.mass, "Ixx": v.Ixx, "Iyy": v.Iyy, "Izz": v.Izz, "Ixy": 0.0, "Ixz": 0.0,
        "Iyz": 0.0, "num_rotors": 4,
        "rotor_pos": {"r1": np.array([l, 0, 0]), "r2": np.array([0, -l, 0]),
                      "r3": np.array([-l, 0, 0]), "r4": np.array([0, l, 0])},
        "rotor_directions": np.array([-1, 1, -1, 1]),  # rotors 1, 3 spin about +z_b
        "rotor_speed_min": 0.0, "rotor_speed_max": 1e4, "k_eta": v.thrust_factor,
        "k_m": v.drag_factor, "k_d": rotor_drag, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "tau_m": 0.02,
    }
    return rotorpy.Multirotor(params, aero=rotor_drag > 0.0)


def _speeds(v, t):
    """Rotor speeds that tilt the vehicle to about 60 degrees (roll and pitch of 1 - cos form,
    bounded) and turn it slowly in yaw."""
    h = v.hover_speed
    return h * np.array([1.0 - 0.0028 * math.cos(1.5 * t), 1.0 - 0.0052 * math.cos(2.0 * t) + 0.002,
                         1.0 + 0.0028 * math.cos(1.5 * t), 1.0 + 0.0052 * math.cos(2.0 * t) + 0.002])


def _fly_both(v, quad, seconds, wind=(0.0, 0.0, 0.0)):
    p = v.pack()
    ours = rb.initial_state(np.zeros((1, 12)), p[None, :])[0]
    ours[rb.STATE.span("velocity")] = (0.3, -0.2, 0.1)
    theirs = np.zeros(20)  # RotorPy's x, v, q (i, j, k, w), w, wind, rotor speeds
    theirs[3:6] = (0.3, -0.2, 0.1)
    theirs[9] = 1.0
    theirs[13:16] = wind  # RotorPy's wind state: constant (zero slope), air velocity v - wind
    max_tilt = 0.0
    for k in range(int(round(seconds / H))):
        w = _speeds(v, k * H)
        _advance(rb.PLANT, ours, p, w, wind=wind)
        theirs[16:20] = w  # held: RotorPy's rotor ODE has zero slope at its command

        def f(s, w=w):
            return quad._s_dot_fn(0.0, s, w)

        k1 = f(theirs)
        k2 = f(theirs + 0.5 * H * k1)
        k3 = f(theirs + 0.5 * H * k2)
        k4 = f(theirs + H * k3)
        theirs = theirs + H / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        theirs[6:10] /= np.linalg.norm(theirs[6:10])  # as RotorPy's step
        qz = ours[rb.STATE.span("quaternion")]
        max_tilt = max(max_tilt, math.acos(min(1.0, 1.0 - 2.0 * (qz[1] ** 2 + qz[2] ** 2))))
    return ours, theirs, max_tilt


@pytest.mark.slow
def test_rigid_body_equals_rotorpy_without_aerodynamics():
    """Same vehicle, same held rotor speeds, RK4 at 1 ms, 5 s with tilts up to 60 degrees:
    positions, velocities, attitudes and rates agree to 1e-9 relative."""
    v = _bare()
    ours, theirs, max_tilt = _fly_both(v, _rotorpy(v), 5.0)
    assert math.radians(45) < max_tilt < math.radians(75), max_tilt  # the range is covered
    q_theirs = np.array([theirs[9], theirs[6], theirs[7], theirs[8]])  # (w, i, j, k)
    for ours_part, theirs_part in ((ours[S.position : S.position + 3], theirs[0:3]),
                                   (ours[S.velocity : S.velocity + 3], theirs[3:6]),
                                   (ours[S.quaternion : S.quaternion + 4], q_theirs),
                                   (ours[S.rates : S.rates + 3], theirs[10:13])):
        scale = max(1.0, np.max(np.abs(theirs_part)))
        np.testing.assert_allclose(ours_part, theirs_part, rtol=0, atol=1e-9 * scale)


def test_rigid_body_rotor_drag_equals_rotorpy_rotor_drag():
    """RotorPy's rotor drag (H force -k_d Omega_i v_i at each hub; its induced inflow,
    translational lift, flapping and parasitic drag at 0) with the same coefficient, 2 s."""
    k_rd = 1.19e-4  # RotorPy's Hummingbird value, N/(rad m/s^2)
    v = _bare(rotor_drag=k_rd)
    ours, theirs, _ = _fly_both(v, _rotorpy(v, rotor_drag=k_rd), 2.0)
    assert np.linalg.norm(theirs[3:6]) > 1.0  # it flew fast enough for the drag to matter
    q_theirs = np.array([theirs[9], theirs[6], theirs[7], theirs[8]])
    np.testing.assert_allclose(ours[S.position : S.position + 3], theirs[0:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours[S.quaternion : S.quaternion + 4], q_theirs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours[S.rates : S.rates + 3], theirs[10:13], rtol=0, atol=1e-9)


def test_rigid_body_in_wind_equals_rotorpy_in_wind():
    """A constant wind of (4, -3, 1) m/s in both: RotorPy's rotor drag acts on each hub's
    body-frame air velocity R^T (v - w) + omega x r_i, as ours (W10); 2 s."""
    k_rd = 1.19e-4
    v = _bare(rotor_drag=k_rd)
    wind = (4.0, -3.0, 1.0)
    ours, theirs, _ = _fly_both(v, _rotorpy(v, rotor_drag=k_rd), 2.0, wind=wind)
    calm, _, _ = _fly_both(v, _rotorpy(v, rotor_drag=k_rd), 2.0)
    assert np.max(np.abs(ours[S.position : S.position + 3] - calm[S.position : S.position + 3])
                  ) > 0.1  # the wind moved it
    q_theirs = np.array([theirs[9], theirs[6], theirs[7], theirs[8]])
    np.testing.assert_allclose(ours[S.position : S.position + 3], theirs[0:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours[S.velocity : S.velocity + 3], theirs[3:6], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours[S.quaternion : S.quaternion + 4], q_theirs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours[S.rates : S.rates + 3], theirs[10:13], rtol=0, atol=1e-9)


def test_angular_momentum_and_energy_are_conserved_without_torques():
    """Rotors spinning (varpi != 0, gyroscopic term on) but producing no wrench: the world-frame
    angular momentum R (J omega + Jr varpi e3) and the body's kinetic energy are invariants."""
    v = load_vehicle("A", {"thrust_factor": 1e-30, "drag_factor": 1e-30, "k_dphi": 0.0,
                           "k_dtheta": 0.0, "k_dpsi": 0.0, "Jr": 3e-4})
    p = v.pack()
    state = rb.initial_state(np.zeros((1, 12)), p[None, :])[0]
    state[S.rates : S.rates + 3] = (2.0, -1.0, 3.0)
    w = np.array([400.0, 100.0, 400.0, 100.0])
    J = np.diag([v.Ixx, v.Iyy, v.Izz])

    def invariants(s):
        q = s[S.quaternion : S.quaternion + 4]
        R = np.array(rb.rotation(*q))
        omega = s[S.rates : S.rates + 3]
        body = J @ omega + np.array([0, 0, v.Jr * (w[0] - w[1] + w[2] - w[3])])
        return R @ body, 0.5 * omega @ J @ omega

    L0, E0 = invariants(state)
    drift = []
    for substeps in (1, 2):  # RK4's truncation error: 16 times smaller at half the step
        s = state.copy()
        _advance(rb.PLANT, s, p, w, n_steps=2000, substeps=substeps)
        L1, E1 = invariants(s)
        drift.append(max(np.max(np.abs(L1 - L0)) / np.linalg.norm(L0), abs(E1 / E0 - 1.0)))
        assert np.linalg.norm(s[S.quaternion : S.quaternion + 4]) == pytest.approx(1.0, abs=4e-16)
    assert drift[0] < 1e-6 and drift[1] < drift[0] / 16.0, drift  # 32x measured


def test_hover_is_exact():
    v = load_vehicle("A")
    p = v.pack()
    state = rb.initial_state(np.zeros((1, 12)), p[None, :])[0]
    state[S.position + 2] = 1.0
    _advance(rb.PLANT, state, p, np.full(4, v.hover_speed), n_steps=5000)
    np.testing.assert_allclose(state[S.position : S.position + 3], (0, 0, 1), rtol=0, atol=1e-11)
    np.testing.assert_allclose(state[S.quaternion : S.quaternion + 4], (1, 0, 0, 0), atol=1e-15)


def _view(plant, state, p, previous):
    view = previous.copy()
    plant.observe(state, p, view)
    return view


@pytest.mark.parametrize("plant", [chapter_plant.PLANT, rb.PLANT])
def test_observe_inverts_initial_state(plant):
    rng = np.random.default_rng(3)
    p = load_vehicle("A").pack()
    for _ in range(20):
        view = rng.uniform(-1.2, 1.2, 12)
        state = plant.initial_state(view[None, :], p[None, :])[0]
        np.testing.assert_allclose(_view(plant, state, p, view), view, rtol=0, atol=1e-12)


def test_small_angles_match_the_chapter_plant_to_first_order():
    """From a tilt eps with rates of order eps and the same held rotor speeds, the two plants
    differ by O(eps^2): halving eps divides the difference after 0.3 s by about 4."""
    v = load_vehicle("A")
    p = v.pack()
    errors = []
    for eps in (0.04, 0.02, 0.01):
        w = v.hover_speed * np.array([1.0, 1.0 + eps / 40, 1.0, 1.0 - eps / 40])  # torque O(eps)
        view = np.zeros(12)
        view[L.V.q + 3 : L.V.q + 6] = (eps, -0.8 * eps, 0.5 * eps)
        view[L.V.dq + 3 : L.V.dq + 6] = (0.5 * eps, eps, -0.3 * eps)
        a = chapter_plant.initial_state(view[None, :], p[None, :])[0]
        b = rb.initial_state(view[None, :], p[None, :])[0]
        _advance(chapter_plant.PLANT, a, p, w, n_steps=300)
        _advance(rb.PLANT, b, p, w, n_steps=300)
        va = _view(chapter_plant.PLANT, a, p, view)
        vb = _view(rb.PLANT, b, p, view)
        angles = slice(L.V.q + 3, L.V.q + 6)
        errors.append(np.max(np.abs(va[angles] - vb[angles])))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.3 < r < 4.7 for r in ratios), (errors, ratios)


def test_actuator_settings_reach_the_parameter_vector():
    p = apply_actuators(load_vehicle("A").pack(), Actuators(
        rotor_limits=True, omega_min=50.0, omega_max=300.0, motor_time_constant=0.04,
        max_acceleration=2000.0))
    assert p[L.P.limits_on] == 1.0 and p[L.P.omega_min] == 50.0 and p[L.P.omega_max] == 300.0
    assert p[L.P.inv_tau] == pytest.approx(25.0) and p[L.P.lag_on] == 1.0
    assert p[L.P.accel_on] == 1.0 and p[L.P.accel_max] == 2000.0


@pytest.mark.parametrize("plant", [chapter_plant.PLANT, rb.PLANT])
def test_rotor_drag_decays_a_horizontal_velocity_at_its_closed_form_rate(plant):
    """Level hover with a horizontal velocity and only rotor drag: v(t) = v0 exp(-k_rd sum|Omega|
    t / m) on both plants (the chapter plant takes the rotor drag to first order, which is exact
    at level attitude), with reversed rotors too (the drag opposes the flow either way)."""
    k_rd = 1.19e-4
    v = load_vehicle("hummingbird")
    p = v.pack()
    for sign in (1.0, -1.0):
        w = np.full(4, v.hover_speed) * np.array([1.0, sign, 1.0, sign])
        view = np.zeros(12)
        view[L.V.dq] = 1.0
        state = plant.initial_state(view[None, :], p[None, :])[0]
        _advance(plant, state, p, w, n_steps=1000)
        out = _view(plant, state, p, view)
        rate = k_rd * 4 * v.hover_speed / v.mass
        assert out[L.V.dq] == pytest.approx(math.exp(-rate * 1.0), rel=1e-9)


def test_initial_rotor_speeds_respect_the_limits():
    p = apply_actuators(load_vehicle("A").pack(), Actuators(rotor_limits=True, omega_max=150.0,
                                                            motor_time_constant=0.02))
    for plant in (chapter_plant.PLANT, rb.PLANT):
        x = plant.initial_state(np.zeros((1, 12)), p[None, :])[0]
        np.testing.assert_array_equal(x[plant.state.span("rotors")], 150.0)
