"""The three chapter controllers: per-channel formulas, closed-form oracles, Lyapunov decrease."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadrobust.control.contract import get_controller
from quadrobust.engine.simulate import simulate
from quadrobust.model import layout as L
from quadrobust.model.vehicle import load_vehicle


def _spec_law(name, gm, state, ref, varpi, v, integ, att):
    """Spec §1.2 + §3.2-3.4 written out per channel, independently of the package's code.
    `att` = (phi_c, dphi_c, ddphi_c, theta_c, dtheta_c, ddtheta_c) from the command filter."""
    q, dq = state[:6], state[6:]
    Ixx, Iyy, Izz, m, g = v.Ixx, v.Iyy, v.Izz, v.mass, v.gravity
    a1, a2, a3 = (Iyy - Izz) / Ixx, v.Jr / Ixx, v.k_dphi / Ixx
    b1, b2, b3 = (Izz - Ixx) / Iyy, v.Jr / Iyy, v.k_dtheta / Iyy
    c1, c3 = (Ixx - Iyy) / Izz, v.k_dpsi / Izz
    f = [-v.k_dx / m * dq[0], -v.k_dy / m * dq[1], -v.k_dz / m * dq[2],
         a1 * dq[4] * dq[5] - a2 * varpi * dq[4] - a3 * dq[3] ** 2,
         b1 * dq[3] * dq[5] + b2 * varpi * dq[3] - b3 * dq[4] ** 2,
         c1 * dq[3] * dq[4] - c3 * dq[5] ** 2]
    ginv = [1, 1, 1, Ixx, Iyy, Izz]

    def mu(j, r, dr, ddr):
        e_t = q[j] - r
        if j == 5:
            e_t = (e_t + math.pi) % (2 * math.pi) - math.pi
        de_t = dq[j] - dr
        gains = getattr(gm.gains, ("x", "y", "z", "phi", "theta", "psi")[j])
        if name == "bsc":
            e, de = -e_t, -de_t
            w = gains.c1 * de + e + gains.c2 * (de + gains.c1 * e)
        elif name == "smc":
            s = de_t + gains.lam * e_t
            w = -gains.lam * de_t - gains.K * np.sign(s)
        else:
            sig = gains.K_P * e_t + gains.K_I * integ[j] + gains.K_D * de_t
            w = -(gains.K_P * de_t + gains.K_I * e_t + gains.eta * np.tanh(sig / gains.zeta)) / gains.K_D
        return ginv[j] * (-f[j] + ddr + w)

    R = L.R  # the reference vector's layout: r, r', r'' of (x, y, z, psi)
    vx, vy, vz = (mu(j, ref[R.r + j], ref[R.dr + j], ref[R.ddr + j]) for j in range(3))
    vz = max(vz, -0.9 * g)  # spec §1.2 safeguard
    u_m = m * math.sqrt(vx**2 + vy**2 + (vz + g) ** 2)
    phi_d = math.asin(m * (vx * math.sin(q[5]) - vy * math.cos(q[5])) / u_m)
    theta_d = math.atan2(vx * math.cos(q[5]) + vy * math.sin(q[5]), vz + g)
    u_phi = mu(3, att[0], att[1], att[2])
    u_theta = mu(4, att[3], att[4], att[5])
    u_psi = mu(5, ref[R.r + 3], ref[R.dr + 3], ref[R.ddr + 3])
    return np.array([u_m, u_phi, u_theta, u_psi]), phi_d, theta_d


@pytest.mark.parametrize("name", ["bsc", "smc", "pidsmc"])
def test_law_equals_spec_formula_on_random_states(name):
    from quadrobust.control import chapter as ch
    from quadrobust.control import pidsmc

    ctrl = get_controller(name)
    v = load_vehicle("A")
    p = v.pack()
    g = ctrl.pack(ctrl.default_gains)
    rng = np.random.default_rng(7)
    for _ in range(100):
        state = rng.normal(scale=0.5, size=12)
        ref = rng.normal(scale=0.5, size=12)
        varpi = rng.normal(scale=100)
        mem = ctrl.init_memory(ctrl.default_gains, np.zeros(2))
        mem[ch.M.started] = 1.0
        filt = rng.normal(scale=0.2, size=4)  # phi_c, dphi_c, theta_c, dtheta_c
        mem[ch.M.filter : ch.M.filter + 4] = filt
        integ = rng.normal(scale=0.1, size=6)
        if name == "pidsmc":  # the law's own memory follows the cascade's
            mem[ch.N_MEMORY + pidsmc.LM.integral : ch.N_MEMORY + pidsmc.LM.integral + 6] = integ
        u, cmd, diag = np.zeros(4), np.zeros(2), np.zeros(64)
        ctrl.step(0.0, 1e-3, state, ref, np.zeros(6), varpi, mem, g, p, u, cmd, diag)
        # the filter acceleration is evaluated with the fresh commands: recompute them first
        _, phi_d, theta_d = _spec_law(name, ctrl.default_gains, state, ref, varpi, v, integ,
                                      (0,) * 6)
        wf, zf = 50.0, 1.0
        att = (filt[0], filt[1], wf**2 * (phi_d - filt[0]) - 2 * zf * wf * filt[1],
               filt[2], filt[3], wf**2 * (theta_d - filt[2]) - 2 * zf * wf * filt[3])
        expect, phi_d, theta_d = _spec_law(name, ctrl.default_gains, state, ref, varpi, v,
                                           integ, att)
        np.testing.assert_allclose(u, expect, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(cmd, [phi_d, theta_d], rtol=1e-12, atol=1e-14)


def _hold(make_scenario, dist, duration=40.0, **kw):
    return str(make_scenario(duration=duration, disturbance=dist, **kw))


def test_bsc_constant_disturbance_offset(make_scenario):
    """e_ss = -d/(1 + c1 c2): 0.2 m in z for c = 2, d = 1; 1/101 rad in yaw for c = 10."""
    r = simulate(_hold(make_scenario, 'z = "1"\npsi = "1"'), "bsc")
    tail = r.t > 35
    assert np.mean(r["z"][tail] - 3.0) == pytest.approx(0.2, abs=2e-4)
    assert np.mean(r["psi"][tail] - 0.3) == pytest.approx(1 / 101, abs=2e-5)


def test_bsc_sinusoidal_disturbance_amplitude(make_scenario):
    """A/|(1 + c1 c2 - w^2) + j (c1 + c2) w| = 0.5/|4 + 4j| = 0.0884 m (spec §3.2)."""
    r = simulate(_hold(make_scenario, 'z = "0.5*cos(t)"'), "bsc")
    tail = r.t > 30
    amp = 0.5 * (np.max(r["z"][tail]) - np.min(r["z"][tail]))
    assert amp == pytest.approx(0.5 / abs(complex(4, 4)), rel=0.01)


def test_pidsmc_rejects_constant_disturbance(make_scenario):
    r = simulate(_hold(make_scenario, 'x = "1"\nz = "1"\npsi = "1"'), "pidsmc")
    tail = r.t > 30
    assert np.max(np.abs(r["z"][tail] - 3.0)) < 1e-4
    assert np.max(np.abs(r["x"][tail] - 1.0)) < 1e-3
    assert np.max(np.abs(r["psi"][tail] - 0.3)) < 1e-5


def test_pidsmc_sinusoidal_amplitude_matches_linearisation(make_scenario):
    """E/D = K_D s / ((s + eta/zeta)(K_D s^2 + K_P s + K_I)) at s = j (spec §3.4)."""
    r = simulate(_hold(make_scenario, 'z = "0.5*cos(t)"'), "pidsmc")
    tail = r.t > 30
    amp = 0.5 * (np.max(r["z"][tail]) - np.min(r["z"][tail]))
    s = 1j
    pred = 0.5 * abs(s / ((s + 10.0) * (s * s + 4 * s + 4)))
    assert amp == pytest.approx(pred, rel=0.02)


def test_smc_reaching_time_bound(make_scenario):
    """t_r <= |s(0)| / (K - D) with K = 2, D = 0.5 on z; then quasi-sliding |s| = O(K Ts)."""
    r = simulate(_hold(make_scenario, 'z = "0.5"', duration=5.0,
                       initial="x = 1.0\ny = 2.0\nz = 1.0\npsi = 0.3"), "smc")
    s = r["s_z"]
    bound = abs(s[0]) / (2.0 - 0.5)
    reached = np.argmax(np.abs(s) < 0.01)
    assert 0 < r.t[reached] <= bound
    assert np.max(np.abs(s[reached:])) < 0.01


@pytest.mark.parametrize("name", ["bsc", "smc", "pidsmc"])
def test_lyapunov_decreases_without_disturbance(make_scenario, name):
    r = simulate(_hold(make_scenario, "", duration=3.0,
                       initial="x = 1.0\ny = 2.0\nz = 2.5\npsi = 0.3"), name)
    v = r["V_z"]
    if name == "pidsmc":  # practical stability: outside the boundary layer only
        v = v[np.abs(r["s_z"]) > 0.2 * 1.0]
    elif name == "smc":
        v = v[np.abs(r["s_z"]) > 0.01]
    assert v.size > 100
    assert np.all(np.diff(v) <= 1e-12)


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
@pytest.mark.parametrize("name", ["bsc", "smc", "pidsmc"])
def test_chapter_scenarios_bounded_and_tracking(scenario, name):
    r = simulate(scenario, name, log_every=10)
    assert r.ok
    assert r.metrics["max_tilt"] < math.radians(40)
    assert r.metrics["rmse_pos"] < 0.4
    assert r.metrics["rmse_psi"] < 0.1
    tail = r.t > r.t[-1] - 2
    err = np.sqrt((r["x"] - r["x_ref"]) ** 2 + (r["y"] - r["y_ref"]) ** 2 + (r["z"] - r["z_ref"]) ** 2)
    assert np.max(err[tail]) < 0.35


def test_disturbance_feedforward_oracle_is_flagged(tmp_path):
    from quadrobust.io.run_folder import write_run

    g = tmp_path / "g.toml"
    g.write_text("[cascade]\ndisturbance_feedforward = true\n")
    r = simulate("scenario2", "bsc", str(g), duration=2.0)
    write_run(r, tmp_path / "out")
    text = (tmp_path / "out" / "run.toml").read_text()
    assert "WARNING" in text and "disturbance_feedforward_oracle = true" in text
    base = simulate("scenario2", "bsc", duration=2.0)
    assert r.metrics["rmse_z"] < base.metrics["rmse_z"]


def test_pidsmc_antiwindup_freezes_integrals_while_saturated():
    """Spec §3.5 step 6/8: I <- I + e Ts, except while the (nominal) rotor limits are hit."""
    from quadrobust.control import chapter as ch
    from quadrobust.control import pidsmc
    from quadrobust.control.contract import FLAG_SATURATED

    ctrl = get_controller("pidsmc")
    limited = load_vehicle("A", {"rotor_limits": {"enabled": True, "thrust_to_weight": 1.2}})
    free = load_vehicle("A")
    state, ref = np.zeros(12), np.zeros(12)
    ref[L.R.r + L.Z] = 2.0  # 2 m below the reference: full thrust asked
    for vehicle, antiwindup, frozen in ((limited, True, True), (limited, False, False),
                                        (free, True, False)):
        gm = ctrl.default_gains.model_copy(
            update={"options": ctrl.default_gains.options.model_copy(
                update={"antiwindup": antiwindup})})
        mem = ctrl.init_memory(ctrl.default_gains, np.zeros(2))
        u, cmd, diag = np.zeros(4), np.zeros(2), np.zeros(64)
        flags = ctrl.step(0.0, 1e-3, state, ref, np.zeros(6), 0.0, mem, ctrl.pack(gm),
                          vehicle.pack(), u, cmd, diag)
        assert bool(flags & FLAG_SATURATED) == (vehicle is limited)
        integral_z = mem[ch.N_MEMORY + pidsmc.LM.integral + 2]
        assert integral_z == (0.0 if frozen else -2.0 * 1e-3)


@pytest.mark.parametrize("omega_f, zeta_f", [(50.0, 1.0), (40.0, 0.7), (20.0, 2.0)])
def test_command_filter_discretisation_is_exact(omega_f, zeta_f):
    """Phi = expm(A dt), Gamma = int_0^dt expm(A s) ds B (spec §3.5 step 4 filter, ZOH)."""
    from scipy.linalg import expm

    from quadrobust.control.cascade import filter_discretise

    dt = 1e-3
    a = np.array([[0.0, 1.0], [-omega_f**2, -2 * zeta_f * omega_f]])
    b = np.array([0.0, omega_f**2])
    big = np.zeros((3, 3))
    big[:2, :2] = a * dt
    big[:2, 2] = b * dt
    e = expm(big)
    out = np.zeros(6)
    filter_discretise(omega_f, zeta_f, dt, out)
    np.testing.assert_allclose(out[:4], e[:2, :2].ravel(), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(out[4:], e[:2, 2], rtol=1e-12, atol=1e-15)
