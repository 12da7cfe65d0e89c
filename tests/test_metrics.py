"""Each metric of spec §7 against signals whose value is known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadrobust.analysis import metrics as M

DT = 1e-3
T = np.arange(0, 20, DT)


def test_rmse_iae_ise_itae_of_closed_forms():
    a, w = 0.3, 2 * np.pi * 0.5  # whole periods over 20 s
    e = a * np.sin(w * T)
    assert M.rmse(e) == pytest.approx(a / math.sqrt(2), rel=1e-6)
    assert M.ise(e, DT) == pytest.approx(a**2 / 2 * 20, rel=1e-6)
    assert M.iae(e, DT) == pytest.approx(2 * a / np.pi * 20, rel=1e-5)
    c = np.full_like(T, -0.2)
    assert M.itae(T, c, DT) == pytest.approx(0.2 * 20**2 / 2, rel=1e-3)
    assert M.iae(c, DT) == pytest.approx(0.2 * 20, rel=1e-9)


def test_settling_overshoot_rise_of_first_and_second_order():
    tau = 0.5
    e = np.exp(-T / tau)
    assert M.settling_time(T, e, 0.02) == pytest.approx(tau * math.log(50), abs=2 * DT)
    assert M.overshoot(e) == 0.0
    assert M.rise_time(T, e) == pytest.approx(tau * math.log(9), abs=2 * DT)
    zeta, wn = 0.3, 4.0
    wd = wn * math.sqrt(1 - zeta**2)
    e2 = np.exp(-zeta * wn * T) * (np.cos(wd * T) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * T))
    os_expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert M.overshoot(e2) == pytest.approx(os_expected, rel=1e-3)
    assert math.isnan(M.settling_time(T, np.ones_like(T), 0.02))  # never settles


def test_input_metrics_of_closed_forms():
    a = 0.7
    u = a * np.sin(2 * np.pi * 1.0 * T)  # 20 periods: TV = 4 a per period
    assert M.total_variation(u) == pytest.approx(4 * a * 20, abs=2 * np.pi * a * DT)  # last step
    assert M.chattering_index(u, DT) == pytest.approx(0.0, abs=1e-3)  # below 5 Hz
    hf = 0.1 * np.sin(2 * np.pi * 100 * T)  # far above 5 Hz: CI = RMS
    assert M.chattering_index(u + hf, DT) == pytest.approx(0.1 / math.sqrt(2), rel=1e-3)
    assert M.high_frequency_fraction(hf, DT) == pytest.approx(1.0, abs=1e-6)
    assert M.high_frequency_fraction(u, DT) < 1e-4  # leakage of the detrended window only
    square = np.where((np.arange(T.size) // 10) % 2 == 0, 1.0, -1.0)  # flips every 10 ms
    # Delta u alternates +2, -2 at each flip: one sign change per flip, 100 flips per second
    assert M.switching_rate(square, 20.0) == pytest.approx(100.0, rel=0.01)


def test_wrap_is_half_open():
    assert M.wrap(np.array([math.pi]))[0] == pytest.approx(math.pi)
    assert M.wrap(np.array([-math.pi]))[0] == pytest.approx(math.pi)
    assert M.wrap(np.array([3 * math.pi / 2]))[0] == pytest.approx(-math.pi / 2)


def _signals(e_x):
    n = e_x.size
    z = np.zeros(n)
    sig = {k: z.copy() for k in ("y", "z", "psi", "x_ref", "y_ref", "z_ref", "psi_ref", "phi",
                                 "theta", "u_phi", "u_theta", "u_psi")}
    sig["t"] = T[:n]
    sig["x"] = e_x
    sig["u_m"] = np.full(n, 4.0)
    for i in range(1, 5):
        sig[f"w{i}"] = np.full(n, 200.0)
    return sig


def test_event_metrics_disturbance_peak_and_recovery():
    e = np.where(T < 5, 0.0, 0.2 * (1 - np.exp(-(T - 5) / 0.5)) + 0.3 * np.exp(-(T - 5) / 0.5)
                 * np.sin(3 * (T - 5)))
    sig = _signals(e)
    rows = M.event_metrics(sig, [M.Event(0.0, "start", "s"), M.Event(5.0, "disturbance", "d")], 20.0)
    row = next(r for r in rows if r["kind"] == "disturbance" and r["axis"] == "x")
    assert row["ess"] == pytest.approx(0.2, abs=1e-6)
    assert row["peak_deviation"] == pytest.approx(np.max(np.abs(e[(T >= 5) & (T <= 10)])), rel=1e-9)
    band = np.abs(e - 0.2) > 0.02
    expect = T[np.flatnonzero(band)[-1] + 1] - 5.0
    assert row["recovery_time"] == pytest.approx(expect, abs=1e-9)


def test_window_metrics_energy_and_feasibility():
    sig = _signals(np.zeros(T.size))
    sig["u_m"] = np.full(T.size, 5.0)
    sig["w1"][: T.size // 4] = 300.0
    m = M.window_metrics(sig, DT, np.ones(T.size, bool), mass_gravity=4.0, omega_max=282.0)
    assert m["energy_u_m"] == pytest.approx(1.0 * 20, rel=1e-9)
    assert m["energy_u_m_raw"] == pytest.approx(25.0 * 20, rel=1e-9)
    assert m["infeasible_time"] == pytest.approx(5.0, abs=2 * DT)
    assert m["peak_omega"] == 300.0
    assert m["rmse_pos"] == 0.0


@pytest.mark.parametrize("controller", ["bsc", "smc"])
def test_in_kernel_metrics_equal_the_logged_signal_metrics(controller):
    """The batch path accumulates metrics in the kernel; they must equal spec §7 on the logs."""
    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.scenario.config import load_scenario

    s = load_scenario("scenario1", duration=12.0)
    r = simulate(s, controller)
    full = analyse(r, s).windows["all"]
    for key in ("rmse_x", "rmse_psi", "iae_y", "itae_z", "emax_psi", "rmse_pos", "tv_u_m",
                "energy_u_phi", "energy_u_m", "umax_u_theta", "peak_omega", "max_tilt"):
        assert r.metrics[key] == pytest.approx(full[key], rel=1e-9), key
    assert r.metrics["negative_omega_sq_time"] <= r.metrics["infeasible_time"]


@pytest.mark.parametrize("where", ["vehicle_overrides", "actuators"])
def test_the_infeasible_time_of_the_logs_equals_the_kernels_with_a_lower_rotor_limit(
        where, tmp_path):
    """Both count a commanded Omega^2 below omega_min^2 or above omega_max^2 (they disagreed
    when omega_min > 0: the logs counted only Omega^2 < 0)."""
    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.scenario.config import builtin_dir, load_scenario

    text = (builtin_dir() / "scenario2.toml").read_text()
    limit = ("\n[vehicle_overrides.rotor_limits]\nomega_min = 180.0\n"
             if where == "vehicle_overrides" else "")
    path = tmp_path / "s.toml"
    path.write_text(text + limit)
    overrides = {"actuators": {"omega_min": 180.0}} if where == "actuators" else {}
    s = load_scenario(str(path), duration=4.0, overrides=overrides)
    r = simulate(s, "smc")
    logs = analyse(r, s).windows["all"]
    assert r.metrics["infeasible_time"] > r.metrics["negative_omega_sq_time"]  # the limit bites
    assert logs["infeasible_time"] == pytest.approx(r.metrics["infeasible_time"], abs=1e-12)
