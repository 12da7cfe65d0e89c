"""Per-run weather and sensor vectors of a study (Monte Carlo): new streams per run, the same
for every controller (common random numbers), scaled by the study's [weather] factors.

Run i of a study with seed s draws its turbulence from the stream with key
SeedSequence(scenario seed, spawn_key=(0, s, i)) and its sensor noise from (1, s, i)
(scenario/compile_weather.py), whatever the controller, the chunk or the thread that flies it.
"""

from __future__ import annotations

import numpy as np

from quadrobust.analysis.study_config import WEATHER_FACTORS, Study
from quadrobust.errors import ConfigError
from quadrobust.model.random_streams import key_entries
from quadrobust.model.sensing import SENSORS, SX
from quadrobust.model.weather import WEATHER, WX
from quadrobust.scenario.compile import CompiledScenario
from quadrobust.scenario.compile_weather import SENSOR_STREAM, TURBULENCE_STREAM, stream_keys
from quadrobust.scenario.weather_config import MAX_WIND


def varies_weather(study: Study) -> bool:
    w = study.weather
    return w.latency is not None or any(
        getattr(w, n).spread is not None or getattr(w, n).nominal != 1.0
        for n in WEATHER_FACTORS)


def check_weather(study: Study, comp: CompiledScenario, source: str) -> None:
    """A factor on something the scenario does not have would vary nothing: refused."""
    w = study.weather
    cw = comp.weather
    needs = {"turbulence_scale": (cw.weather[WX.turbulence_on] != 0.0 and bool(np.any(
                                      cw.weather[WEATHER.span("sigma")] > 0.0)),
                                  "the scenario has no [wind.turbulence] of non-zero intensity"),
             "gust_scale": (bool(np.any(cw.wind[:, 3:])),
                            "the scenario has no [[wind.gust]] that acts within the run"),
             "noise_scale": (bool(np.any(cw.sensors[SENSORS.span("noise")])),
                             "the scenario's [sensors] have no noise")}
    for name, (present, why) in needs.items():
        f = getattr(w, name)
        if (f.spread is not None or f.nominal != 1.0) and not present:
            raise ConfigError(source, f"varies {name} but {why}: it would change nothing",
                              key=f"weather.{name}")
    # the largest factor a run can draw keeps the wind within the scenario's own bound
    peaks = {"turbulence_scale": float(np.max(cw.weather[WEATHER.span("sigma")])),
             "gust_scale": float(np.max(np.hypot(np.hypot(cw.wind[:, 3], cw.wind[:, 4]),
                                                 cw.wind[:, 5])))}
    for name, peak in peaks.items():
        f = getattr(w, name)
        reach = f.nominal + (f.spread.half_width(f.nominal) if f.spread is not None else 0.0)
        if peak > 0.0 and reach * peak > MAX_WIND:
            raise ConfigError(source, f"{name} can reach {reach:.4g}, which takes the scenario's "
                              f"{peak:.4g} m/s to more than {MAX_WIND:g} m/s; state a smaller "
                              "factor or a truncation", key=f"weather.{name}")


def study_weather(study: Study, comp: CompiledScenario, labels: list[dict[str, float]],
                  study_seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(weather (n, N_WEATHER), sensors (n, SENSORS.size)) of runs 0..n-1 (labels: the values
    each run drew, sample_runs)."""
    n = len(labels)
    cw = comp.weather
    seed = cw.seed
    runs = tuple(range(n))
    weather = np.tile(cw.weather, (n, 1))
    sensors = np.tile(cw.sensors, (n, 1))
    tk = stream_keys(seed, TURBULENCE_STREAM, runs, study_seed)
    sk = stream_keys(seed, SENSOR_STREAM, runs, study_seed)
    w = study.weather
    noise = SENSORS.span("noise")
    sigma = WEATHER.span("sigma")
    for i, drawn in enumerate(labels):
        weather[i, WEATHER.span("key")] = key_entries(tk[i])
        sensors[i, SENSORS.span("key")] = key_entries(sk[i])
        weather[i, sigma] *= drawn.get("turbulence_scale", w.turbulence_scale.nominal)
        weather[i, WX.gust_scale] = drawn.get("gust_scale", w.gust_scale.nominal)
        sensors[i, noise] *= drawn.get("noise_scale", w.noise_scale.nominal)
        if "latency" in drawn:
            sensors[i, SX.latency] = drawn["latency"]
    return weather, sensors

