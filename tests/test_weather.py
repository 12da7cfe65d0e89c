"""Wind as an air velocity: the generated turbulence against the Dryden and von Karman spectra,
the 1-cosine gust's shape, the drag model's analytic drift in a constant wind, and calm wind
leaving every bit of the engine as it was."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy import signal

from quadrobust.engine.simulate import simulate
from quadrobust.errors import ConfigError
from quadrobust.model import weather as wx
from quadrobust.model.random_streams import key_entries, normal, normal_reference, spawn_keys
from quadrobust.scenario.config import load_scenario


@njit(cache=True)
def _draws(k1, k2, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = normal(k1, k2, i)  # an int64 counter: cast inside
    return out


def _weather(model: str, sigma: np.ndarray, length: np.ndarray, airspeed: float, dt: float,
             seed: int = 3) -> np.ndarray:
    wp = np.zeros(wx.N_WEATHER)
    wp[wx.WEATHER.span("key")] = key_entries(spawn_keys(seed))
    wx.pack_turbulence(wp, model, sigma, length, airspeed, wx.turbulence_frame(
        np.array([1.0, 0.0, 0.0])), dt)
    return wp


def test_streams_match_the_numpy_reference_and_are_standard_normal() -> None:
    from scipy import stats

    key = spawn_keys(11)
    a = _draws(key[0], key[1], 200_000)
    b = normal_reference(key, np.arange(200_000))
    assert np.max(np.abs(a - b)) < 1e-14  # libm and NumPy's cos and log: a few ulp at most
    assert abs(a.mean()) < 4 / math.sqrt(a.size)
    assert abs(a.std() - 1.0) < 0.01
    assert stats.kstest(a, "norm").pvalue > 1e-3
    lag1 = np.corrcoef(a[:-1], a[1:])[0, 1]
    assert abs(lag1) < 4 / math.sqrt(a.size)
    k2 = spawn_keys(12)
    other = _draws(k2[0], k2[1], 1000)
    assert abs(np.corrcoef(a[:1000], other)[0, 1]) < 0.15  # another key: another stream
    # keys whose first words differ by a multiple of gamma: SplitMix64 alone would give the same
    # stream shifted by one draw; the second word keeps them apart
    shifted = _draws(np.uint64(int(key[0]) + 0x9E3779B97F4A7C15 * 2 & (2**64 - 1)), k2[1], 1000)
    assert not np.any(np.isin(shifted, a[:1002]))


SIGMA = np.array([2.0, 1.5, 1.0])
LENGTH = np.array([30.0, 30.0, 5.0])
AIRSPEED = 3.0
DT = 0.01  # a coarse period makes the record long in correlation times (~1e4 L/V)


@pytest.fixture(scope="module", params=["dryden", "von_karman"])
def record(request):
    wp = _weather(request.param, SIGMA, LENGTH, AIRSPEED, DT)
    return request.param, wx.turbulence_series(wp, 3_000_000)


def test_turbulence_has_the_stated_variance(record) -> None:
    model, y = record
    std = y.std(axis=0)
    # 3e6 samples at 0.01 s span 3e4 s = 3000 (u, v) to 18000 (w) correlation times L/V
    np.testing.assert_allclose(std, SIGMA, rtol=0.04)
    assert np.all(np.abs(y.mean(axis=0)) < 0.1 * SIGMA)


def test_turbulence_spectrum_matches_the_analytic_one(record) -> None:
    """Welch estimate against Phi(omega) (W1-W4) averaged in half-decade bins of L omega / V;
    Dryden's filters are exact, von Karman's a rational approximation (MIL-HDBK-1797)."""
    model, y = record
    tol = 0.12 if model == "dryden" else 0.2
    for j, comp in enumerate(wx.COMPONENTS):
        f, pxx = signal.welch(y[:, j], fs=1 / DT, nperseg=2**15)
        omega = 2 * np.pi * f
        analytic = 2 * np.pi * wx.spectrum(model, comp, SIGMA[j], LENGTH[j], AIRSPEED, omega)
        x = LENGTH[j] * omega / AIRSPEED
        for lo in (0.1, 0.3, 1.0, 3.0, 10.0):
            sel = (x >= lo) & (x < 3.0 * lo) & (f < 0.2 / DT)  # below aliasing
            if sel.sum() < 3:
                continue
            ratio = pxx[sel].mean() / analytic[sel].mean()
            assert abs(ratio - 1.0) < tol, (model, comp, lo, ratio)


def test_dryden_autocorrelation_length_is_the_scale_length() -> None:
    """R_u(tau) = sigma^2 exp(-V tau / L) (the integral scale L/V); R_w(tau) = sigma^2
    (1 - V tau / (2 L)) exp(-V tau / L)."""
    y = wx.turbulence_series(_weather("dryden", SIGMA, LENGTH, AIRSPEED, DT, seed=4), 3_000_000)
    for j, tau_scale in ((0, 1.0), (2, 1.0)):
        t = LENGTH[j] / AIRSPEED * tau_scale
        lag = int(round(t / DT))
        yy = y[:, j] - y[:, j].mean()
        r = float(np.mean(yy[:-lag] * yy[lag:]) / np.var(yy))
        expect = math.exp(-1.0) if j == 0 else 0.5 * math.exp(-1.0)
        assert abs(r - expect) < 0.05, (j, r, expect)


def test_low_altitude_intensity_and_lengths() -> None:
    """MIL-F-8785C at 20 ft, moderate (W20 = 30 kt): sigma_w = 3 kt, L_w = 20 ft, L_u = 143.59
    ft, sigma_u / sigma_w = 1.9291 (by hand: 0.19346^1.2 = 0.13929, 0.19346^0.4 = 0.51838); at
    1000 ft the form becomes isotropic (L = 1000 ft, equal sigmas)."""
    sigma, length = wx.low_altitude_turbulence(20 * wx.FT, 30 * wx.KNOT)
    assert sigma[2] == pytest.approx(3 * wx.KNOT)
    assert length[2] == pytest.approx(20 * wx.FT)
    assert length[0] / wx.FT == pytest.approx(143.59, abs=0.01)
    assert sigma[0] / sigma[2] == pytest.approx(1.9291, abs=2e-4)
    sigma, length = wx.low_altitude_turbulence(1000 * wx.FT, 45 * wx.KNOT)
    np.testing.assert_allclose(length / wx.FT, 1000.0, rtol=1e-12)
    np.testing.assert_allclose(sigma, 4.5 * wx.KNOT, rtol=1e-12)


@pytest.mark.parametrize("model", ["dryden", "von_karman"])
def test_shaping_filters_against_the_spectra(model: str) -> None:
    """|H(jw)|^2 of the unit filters (white noise of intensity pi) against W1-W4 on a grid:
    Dryden exactly, with variance 1 before any scaling (the W5 gains); von Karman's rational
    approximation, scaled to unit variance as it flies, within 7 % up to L w / V = 10 and 20 %
    to 30, its raw variance within 4 % of 1."""
    from scipy import integrate

    length, airspeed = 20.0, 4.0
    x = np.logspace(-3, np.log10(30.0), 400)
    omega = x * airspeed / length
    for comp in wx.COMPONENTS:
        num, den = wx.shaping_filter(model, comp, length, airspeed)
        h2 = np.abs(np.polyval(num, 1j * omega) / np.polyval(den, 1j * omega)) ** 2
        ratio = h2 / wx.spectrum(model, comp, 1.0, length, airspeed, omega)
        def h2_at(w, num=num, den=den):
            return abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) ** 2

        var = integrate.quad(h2_at, 0, np.inf, limit=500)[0]
        if model == "dryden":
            np.testing.assert_allclose(ratio, 1.0, rtol=1e-12)
            assert var == pytest.approx(1.0, rel=1e-8)
        else:
            assert var == pytest.approx(1.0, rel=0.04)
            ratio = ratio / var  # the scaled filter the runs fly
            assert np.max(np.abs(ratio[x <= 10] - 1.0)) < 0.07
            assert np.max(np.abs(ratio - 1.0)) < 0.2


def test_discrete_filters_have_the_analytic_dryden_autocorrelation() -> None:
    """The discretised filter's lag covariance c Ad^k P c' against R_u = e^{-tau/T} and R_v =
    (1 - tau/(2T)) e^{-tau/T}, T = L/V, to 1e-8 (deterministic: W7's exactness)."""
    dt, length, airspeed = 1e-3, 30.0, 3.0
    t_scale = length / airspeed
    for comp, analytic in (("u", lambda tau: np.exp(-tau / t_scale)),
                           ("v", lambda tau: (1 - tau / (2 * t_scale)) * np.exp(-tau / t_scale))):
        ad, ld, c, ls = wx.discrete_filter(*wx.shaping_filter("dryden", comp, length, airspeed),
                                           dt)
        p = ls @ ls.T
        for lag in (0, 1, 100, 5000, 20000, 60000):
            r = float(c @ np.linalg.matrix_power(ad, lag) @ p @ c)
            assert r == pytest.approx(float(analytic(lag * dt)), abs=1e-8), (comp, lag)


def _wind_scenario(make_scenario, wind: str, **kw) -> str:
    path = make_scenario(**kw)
    with open(path, "a", encoding="utf-8") as fh:
        fh.write("\n" + wind + "\n")
    return str(path)


def test_one_cosine_gust_has_its_analytic_shape(make_scenario) -> None:
    path = _wind_scenario(make_scenario, """
[[wind.gust]]
onset = 1.0
length = 0.5
amplitude = 2.0
direction = [0.0, 3.0, 4.0]
[[wind.gust]]
onset = 2.0
length = 1.0
amplitude = -1.0
shape = "pulse"
""", duration=4.0)
    r = simulate(path, "bsc")
    t = r["t"]
    s = t - 1.0
    rise = np.where(s > 0.5, 1.0, np.where(s >= 0.0, 0.5 * (1 - np.cos(np.pi * s / 0.5)), 0.0))
    s2 = t - 2.0
    pulse = np.where((s2 >= 0) & (s2 <= 1.0), 0.5 * (1 - np.cos(2 * np.pi * s2)), 0.0)
    np.testing.assert_allclose(r["wind_x"], -pulse, atol=1e-12)
    np.testing.assert_allclose(r["wind_y"], 2.0 * 0.6 * rise, atol=1e-12)
    np.testing.assert_allclose(r["wind_z"], 2.0 * 0.8 * rise, atol=1e-12)


@pytest.mark.parametrize("plant", ["chapter", "rigid_body"])
@pytest.mark.parametrize("rotor_drag", [0.0, 1.2e-4])
def test_constant_wind_gives_the_drag_models_analytic_drift(make_scenario, plant: str,
                                                          rotor_drag: float) -> None:
    """Hover thrust, no torques (openloop), wind w along x: m dv/dt = -(k_dx + k_rd sum|Omega|)
    (v - w), so v = w (1 - e^{-a t}), x = x0 + w t - w (1 - e^{-a t}) / a."""
    w = 2.5
    path = _wind_scenario(make_scenario, f'[plant]\nmodel = "{plant}"\n[wind.mean]\nx = "{w}"',
                          duration=5.0, initial="x = 1.0\ny = 2.0\nz = 3.0",
                          vehicle_overrides=f"k_dx = 0.25\nrotor_drag = {rotor_drag}")
    loaded = load_scenario(path)
    r = simulate(loaded, "openloop")
    v = loaded.vehicle
    omega = math.sqrt(v.mass * v.gravity / (4 * v.thrust_factor))
    a = (0.25 + rotor_drag * 4 * omega) / v.mass
    t = r["t"]
    np.testing.assert_allclose(r["dx"], w * (1 - np.exp(-a * t)), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(r["x"], 1.0 + w * t - w * (1 - np.exp(-a * t)) / a,
                               rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(r["wind_x"], w)


def test_calm_wind_leaves_the_bits_unchanged(make_scenario) -> None:
    """A zero gust switches the wind path on (computed, held, logged) and changes nothing; the
    air velocity v - 0 is v exactly."""
    plain = make_scenario(name="plain", disturbance='x = "0.3*sin(t)"', duration=3.0)
    gusty = _wind_scenario(make_scenario, "[[wind.gust]]\nonset = 1.0\nlength = 1.0\n"
                           "amplitude = 0.0", name="gusty", disturbance='x = "0.3*sin(t)"',
                           duration=3.0)
    for plant in ("chapter", "rigid_body"):
        a = simulate(plain, "pidsmc", plant_model=plant)
        b = simulate(gusty, "pidsmc", plant_model=plant)
        assert "wind_x" in b.columns and "wind_x" not in a.columns
        cols = [a.columns.index(c) for c in a.columns]
        same = b.data[:, [b.columns.index(c) for c in a.columns]]
        assert np.array_equal(a.data[:, cols], same)
        assert a.metrics == b.metrics


def test_turbulence_run_is_reproducible_and_seeded(make_scenario) -> None:
    text = ('[wind.mean]\nx = "3"\n[wind.turbulence]\nmodel = "dryden"\n'
            'intensity = "light"\n')
    p1 = _wind_scenario(make_scenario, text, name="s1", duration=2.0, simulation="seed = 5")
    p2 = _wind_scenario(make_scenario, text, name="s2", duration=2.0, simulation="seed = 6")
    a, b, c = simulate(p1, "bsc"), simulate(p1, "bsc"), simulate(p2, "bsc")
    assert np.array_equal(a.data, b.data)
    assert not np.allclose(a["wind_x"], c["wind_x"])
    assert a["wind_x"].std() > 0.05


def test_turbulence_settings_are_checked(make_scenario) -> None:
    hover = ('[wind.turbulence]\nmodel = "dryden"\nintensity = "moderate"\n')
    with pytest.raises(ConfigError, match="airspeed") as exc:  # hover in calm mean air
        simulate(_wind_scenario(make_scenario, hover, name="h1", duration=1.0), "bsc")
    assert exc.value.key == "wind.turbulence.airspeed"
    with pytest.raises(ConfigError, match="length"):
        load_scenario(_wind_scenario(make_scenario, '[wind.turbulence]\nmodel = "dryden"\n'
                                     "sigma = 1.0", name="h2", duration=1.0))
    with pytest.raises(ConfigError, match="direction"):
        load_scenario(_wind_scenario(make_scenario, "[[wind.gust]]\nonset = 0.0\nlength = 1.0\n"
                                     "amplitude = 1.0\ndirection = [0, 0, 0]", name="h3",
                                     duration=1.0))
    high = hover + "altitude = 400.0\nairspeed = 5.0\n"
    with pytest.raises(ConfigError, match="1000 ft"):
        simulate(_wind_scenario(make_scenario, high, name="h4", duration=1.0), "bsc")


@pytest.mark.parametrize("text, key, fragment", [
    ('model = "dryden"\nsigma = 1.0\nlength = 1e6\nairspeed = 0.01', "wind.turbulence",
     "time scale L/V"),
    ('model = "von_karman"\nsigma = 1.0\nlength = 1e-9\nairspeed = 3.0', "wind.turbulence",
     "time scale L/V"),
    ('model = "dryden"\nintensity = "severe"\nlength = 5.0', "wind.turbulence", "not both"),
    ('model = "dryden"\nsigma = 1.0\nlength = 5.0\naltitude = 50.0', "wind.turbulence",
     "ignored"),
    ('airspeed = 3.0', "wind.turbulence", "need a model"),
    ('model = "dryden"\nsigma = [1.0, 2.0]\nlength = 5.0', "wind.turbulence.sigma",
     "expected 3 numbers"),
    ('model = "dryden"\nintensity = "light"\nairspeed = "fast"', "wind.turbulence.airspeed",
     '"auto"'),
    ('model = "dryden"\nsigma = 1e4\nlength = 5.0', "wind.turbulence.sigma", "[0, 1000]"),
])
def test_bad_turbulence_is_refused_naming_its_key(make_scenario, text, key, fragment) -> None:
    path = _wind_scenario(make_scenario, "[wind.mean]\nx = \"3\"\n[wind.turbulence]\n" + text,
                          duration=1.0)
    with pytest.raises(ConfigError) as exc:
        simulate(path, "bsc")
    assert exc.value.key.startswith(key) and fragment in str(exc.value), str(exc.value)


def test_wind_speeds_are_bounded_and_huge_directions_normalised(make_scenario) -> None:
    with pytest.raises(ConfigError, match="1000 m/s") as exc:
        simulate(_wind_scenario(make_scenario, '[wind.mean]\nx = "1e200"', name="m",
                                duration=1.0), "bsc")
    assert exc.value.key == "wind.mean"
    r = simulate(_wind_scenario(make_scenario, "[[wind.gust]]\nonset = 0.2\nlength = 0.3\n"
                                "amplitude = 5.0\ndirection = [1e200, 0, 0]", name="g",
                                duration=1.0), "bsc")
    assert r["wind_x"][-1] == pytest.approx(5.0)
    with pytest.raises(ConfigError, match="expected 3 numbers"):
        load_scenario(_wind_scenario(make_scenario, "[[wind.gust]]\nonset = 0.2\nlength = 0.3"
                                     "\namplitude = 5.0\ndirection = 1.0", name="d",
                                     duration=1.0))


def test_a_mean_wind_too_costly_to_evaluate_is_refused_before_allocating(make_scenario) -> None:
    """The mean wind counts in the scenario's expression-work cap like the other signals."""
    expr = " + ".join(f"sin({i}*t)*cos({i}*t)*tanh({i}*t)" for i in range(1, 26))  # 198 parts
    # 3 channels x 198 parts x 4e7 samples = 2.4e10 node-samples, above the 1e10 cap
    path = _wind_scenario(make_scenario, f'[wind.mean]\nx = "{expr}"\ny = "{expr}"\n'
                          f'z = "{expr}"', duration=40000.0)
    with pytest.raises(ConfigError, match="wind.mean") as exc:
        load_and_compile(path)
    assert exc.value.key == "simulation"


def load_and_compile(path: str):
    from quadrobust.scenario.compile import compile_scenario

    return compile_scenario(load_scenario(path))
