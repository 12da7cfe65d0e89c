"""The scenario's [wind] and [sensors] compiled for the engine: the deterministic wind on the
sample grid, the run's weather vector (model/weather.py: WEATHER) and sensor vector
(model/sensing.py: SENSORS), with the run's random-stream keys.

Keys: every random signal of a run is drawn from a stream whose key (two 64-bit words, S5) comes
from NumPy's SeedSequence(simulation.seed, spawn_key=(stream, *run)), with stream 0 the
turbulence and 1 the sensors, and `run` empty for a single run or (study seed, run index) in a
Monte Carlo study. The key does not involve the controller: every controller of run i meets
the same wind and noise (common random numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadrobust.errors import ConfigError
from quadrobust.model import layout as L
from quadrobust.model import weather as wx
from quadrobust.model.random_streams import key_entries, spawn_keys
from quadrobust.model.sensing import MAX_EVERY, QUANTITY_SLICES, SENSORS, SX, reads_perfectly
from quadrobust.scenario.config import LoadedScenario
from quadrobust.scenario.weather_config import MAX_WIND, QUANTITIES

TURBULENCE_STREAM = 0
SENSOR_STREAM = 1
MIN_AIRSPEED = 0.5  # m/s; below it frozen turbulence (omega = V Omega) has no meaning
MAX_TIME_SCALE_PERIODS = 1e7  # L/V up to 1e7 control periods: the discretisation stays exact


@dataclass(frozen=True)
class CompiledWeather:
    wind: np.ndarray  # (N+1, 6): mean wind, then the gusts at their stated amplitudes (m/s)
    weather: np.ndarray  # (N_WEATHER,) of the single run
    sensors: np.ndarray  # (SENSORS.size,) of the single run
    wind_on: bool
    sensing_on: bool
    turbulence: dict[str, object]  # the resolved turbulence settings (reports, figures)
    seed: int  # simulation.seed, the root of the run's streams


def stream_keys(seed: int, stream: int, runs: tuple[int, ...] | None = None,
                study_seed: int = 0) -> np.ndarray:
    """Stream keys (n, 2): a single run's (runs None, n = 1) or those of study runs `runs`."""
    if runs is None:
        return spawn_keys(seed, stream)[None, :]
    return np.array([spawn_keys(seed, stream, study_seed, i) for i in runs], dtype=np.uint64)


def _speed(w: np.ndarray) -> np.ndarray:
    """|w| of each row without overflow for huge entries (a refused wind is not a warning)."""
    return np.hypot(np.hypot(w[:, 0], w[:, 1]), w[:, 2])


def _mean_wind(loaded: LoadedScenario, t: np.ndarray, dt: float) -> np.ndarray:
    from quadrobust.scenario.compile import evaluate_pieces

    w = np.zeros((t.size, 3))
    mean = loaded.config.wind.mean
    for j, ch in enumerate("xyz"):  # parsed and checked when loaded; non-finite values below
        w[:, j] = evaluate_pieces(getattr(mean, ch), t, t, dt)
    speed = _speed(w)
    if not np.all(np.isfinite(w)) or np.any(speed > MAX_WIND):
        k = int(np.argwhere(~(np.isfinite(speed) & (speed <= MAX_WIND)))[0][0])
        raise ConfigError(loaded.source, f"the mean wind is not finite or faster than "
                          f"{MAX_WIND:g} m/s at t = {t[k]:.6g} s", key="wind.mean")
    return w


def _gusts(loaded: LoadedScenario, t: np.ndarray) -> np.ndarray:
    g = np.zeros((t.size, 3))
    for gust in loaded.config.wind.gust:
        shape = wx.gust_profile(t, gust.onset, gust.length, gust.shape == "rise")
        g += gust.amplitude * shape[:, None] * np.array(gust.unit_direction())[None, :]
    return g


def resolve_turbulence(loaded: LoadedScenario, reference: np.ndarray, mean: np.ndarray
                       ) -> dict[str, object]:
    """Intensities, scale lengths, altitude and airspeed of the turbulence (stated or derived,
    docs/scenarios.md), with the key that each came from for the messages."""
    tb = loaded.config.wind.turbulence
    src = loaded.source
    if tb.altitude == "reference":
        altitude = float(np.mean(reference[:, L.R.r + 2]))
        altitude_from = "the mean altitude of the reference"
    else:
        altitude = float(tb.altitude)
        altitude_from = "wind.turbulence.altitude"
    if tb.intensity is not None:
        if altitude >= wx.LOW_ALTITUDE_MAX:
            raise ConfigError(src, f"{altitude_from} is {altitude:.4g} m, above the 1000 ft "
                              f"({wx.LOW_ALTITUDE_MAX:.1f} m) of the low-altitude form: give "
                              "explicit sigma and length", key="wind.turbulence.intensity")
        h = max(altitude, wx.LOW_ALTITUDE_MIN)  # the form is stated from 10 ft up
        sigma, length = wx.low_altitude_turbulence(h, wx.W20_KNOTS[tb.intensity] * wx.KNOT)
    else:
        h = altitude
        sigma, length = np.array(tb.sigma), np.array(tb.length)
    if tb.airspeed == "auto":
        rel = reference[:, L.R.dr : L.R.dr + 3] - mean
        airspeed = float(np.mean(np.linalg.norm(rel, axis=1)))
        if airspeed < MIN_AIRSPEED:
            raise ConfigError(src, f"the mean airspeed along the reference is {airspeed:.3g} "
                              f"m/s, below {MIN_AIRSPEED} m/s, where frozen turbulence has no "
                              "time scale: give wind.turbulence.airspeed (m/s)",
                              key="wind.turbulence.airspeed")
    else:
        airspeed = float(tb.airspeed)
    dt = loaded.config.simulation.control_period
    for j, comp in enumerate(wx.COMPONENTS):
        scale = float(length[j]) / airspeed
        if not dt <= scale <= MAX_TIME_SCALE_PERIODS * dt:
            raise ConfigError(src, f"the time scale L/V of component {comp} is {scale:.3g} s "
                              f"(length {float(length[j]):.4g} m / airspeed {airspeed:.4g} m/s); "
                              f"it must lie between the control period ({dt:g} s) and "
                              f"{MAX_TIME_SCALE_PERIODS:.0e} periods for an exact "
                              "discretisation", key="wind.turbulence")
    return {"model": tb.model, "sigma": sigma, "length": length, "airspeed": airspeed,
            "altitude": h, "direction": mean.mean(axis=0)}


def weather_vector(turb: dict[str, object] | None, key: np.ndarray, dt: float) -> np.ndarray:
    wp = np.zeros(wx.N_WEATHER)
    wp[wx.WEATHER.span("key")] = key_entries(key)
    wp[wx.WX.gust_scale] = 1.0
    if turb is not None:
        wx.pack_turbulence(wp, str(turb["model"]), np.asarray(turb["sigma"]),
                           np.asarray(turb["length"]), float(turb["airspeed"]),
                           wx.turbulence_frame(np.asarray(turb["direction"])), dt)
    return wp


def sensor_vector(loaded: LoadedScenario, key: np.ndarray) -> np.ndarray:
    cfg = loaded.config
    sn = cfg.sensors
    dt = cfg.simulation.control_period
    sp = np.zeros(SENSORS.size)
    sp[SENSORS.span("key")] = key_entries(key)
    every = 1
    if sn.sample_rate is not None:
        with np.errstate(over="ignore", divide="ignore"):
            ratio = float(np.float64(1.0) / (np.float64(sn.sample_rate) * dt))
        if not ratio <= MAX_EVERY:  # inf where the product underflows
            raise ConfigError(loaded.source, f"{sn.sample_rate:.6g} Hz is a reading every "
                              f"{ratio:.6g} control periods; at most {MAX_EVERY} (2^53) are "
                              "counted exactly", key="sensors.sample_rate")
        every = int(round(ratio))
        # a whole number: within 1e-6 of it relative (a rate written to 7 digits) but never
        # more than 1e-3 periods off, beyond float64's own rounding of the quotient
        tol = max(min(1e-6 * ratio, 1e-3), 8 * np.finfo(np.float64).eps * ratio)
        if every < 1 or abs(ratio - every) > tol:
            raise ConfigError(loaded.source, f"{sn.sample_rate} Hz is not the control rate "
                              f"{1 / dt:.6g} Hz divided by a whole number", key="sensors.sample_rate")
    sp[SX.every] = every
    sp[SX.latency] = sn.latency
    for q in QUANTITIES:
        ch = getattr(sn, q)
        s = QUANTITY_SLICES[q]
        sp[SX.noise + s.start : SX.noise + s.stop] = ch.noise
        sp[SX.bias0 + s.start : SX.bias0 + s.stop] = ch.bias
        # a reading every `every` samples: the bias walks by N(0, q^2 every dt) between them
        sp[SX.walk + s.start : SX.walk + s.stop] = np.array(ch.bias_walk) * math.sqrt(every * dt)
    return sp


def compile_weather(loaded: LoadedScenario, t: np.ndarray, reference: np.ndarray
                    ) -> CompiledWeather:
    cfg = loaded.config
    dt = cfg.simulation.control_period
    wind_on = not cfg.wind.is_calm()
    seed = cfg.simulation.seed
    wind = np.zeros((t.size, 6)) if wind_on else np.zeros((1, 6))
    turb = None
    if wind_on:
        wind[:, :3] = _mean_wind(loaded, t, dt)
        wind[:, 3:] = _gusts(loaded, t)
        if np.any(_speed(wind[:, 3:]) > MAX_WIND):
            raise ConfigError(loaded.source, f"the gusts add up to more than {MAX_WIND:g} m/s",
                              key="wind.gust")
        if cfg.wind.turbulence.on:
            turb = resolve_turbulence(loaded, reference, wind[:, :3])
    try:
        weather = weather_vector(turb, stream_keys(seed, TURBULENCE_STREAM)[0], dt)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError(loaded.source, f"the turbulence filters cannot be discretised at the "
                          f"control period ({exc}); bring L/V closer to the period",
                          key="wind.turbulence") from None
    sensors = sensor_vector(loaded, stream_keys(seed, SENSOR_STREAM)[0])
    return CompiledWeather(wind=np.ascontiguousarray(wind), weather=weather, sensors=sensors,
                           wind_on=wind_on, sensing_on=not reads_perfectly(sensors),
                           turbulence=turb or {},
                           seed=seed)
