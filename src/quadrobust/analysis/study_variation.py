"""What differs from one run of a Monte Carlo study to the next: the study's spreads, and the
scenario's random signals (turbulence and sensor noise get new streams in every run, the same
for every controller). A study in which nothing differs flies one plant n times: its
statistics would be those of a single run (std 0, mean = p95 = CVaR), so it is refused.
"""

from __future__ import annotations

import numpy as np

from quadrobust.analysis.study_config import STATE_NAMES, WEATHER_FACTORS, Study
from quadrobust.errors import ConfigError
from quadrobust.model.sensing import SENSORS
from quadrobust.model.vehicle import Vehicle
from quadrobust.model.weather import WEATHER, WX
from quadrobust.scenario.compile import CompiledScenario


def _factor_can_be_nonzero(study: Study, name: str) -> bool:
    f = getattr(study.weather, name)
    return f.nominal != 0.0 or (f.spread is not None and f.spread.sigma(f.nominal) > 0.0)


def what_varies(study: Study, vehicle: Vehicle, comp: CompiledScenario) -> list[str]:
    """The quantities that differ between runs (empty: every run would be the same run).

    A spread varies if its width (relative x nominal, or absolute) is positive; the
    disturbance scale only if the scenario has a disturbance; a latency range if max > min.
    The scenario varies by itself if it has turbulence of non-zero intensity or sensor noise
    or a random-walk bias (new streams per run), unless the study scales it to zero."""
    out = []
    for name, spread in sorted(study.vehicle.items()):
        if spread.sigma(float(getattr(vehicle, name))) > 0.0:
            out.append(f"vehicle.{name}")
    for name, spread in sorted(study.initial_state.items()):
        if spread.sigma(float(comp.x0[STATE_NAMES.index(name)])) > 0.0:
            out.append(f"initial_state.{name}")
    ds = study.disturbance
    has_disturbance = bool(np.any(comp.disturbance_samples) or np.any(comp.disturbance_stages))
    if ds.spread is not None and ds.spread.sigma(ds.nominal) > 0.0 and has_disturbance:
        out.append("disturbance scale")
    for name in WEATHER_FACTORS:
        f = getattr(study.weather, name)
        if f.spread is not None and f.spread.sigma(f.nominal) > 0.0:
            out.append(f"weather.{name}")
    lat = study.weather.latency
    if lat is not None and lat.max > lat.min:
        out.append("weather.latency")
    cw = comp.weather
    turbulent = (cw.wind_on and cw.weather[WX.turbulence_on] != 0.0
                 and bool(np.any(cw.weather[WEATHER.span("sigma")] > 0.0)))
    if turbulent and _factor_can_be_nonzero(study, "turbulence_scale"):
        out.append("turbulence (the scenario's [wind.turbulence], new in every run)")
    noisy = (bool(np.any(cw.sensors[SENSORS.span("noise")] > 0.0))
             and _factor_can_be_nonzero(study, "noise_scale"))
    if noisy or bool(np.any(cw.sensors[SENSORS.span("walk")] > 0.0)):
        out.append("sensor noise (the scenario's [sensors], new in every run)")
    return out


def refuse_if_nothing_varies(study: Study, vehicle: Vehicle, comp: CompiledScenario, runs: int,
                             study_source: str | None) -> list[str]:
    """What varies; raises ConfigError when nothing does and more than one run is asked for
    (--runs 1 is the nominal run, flown once per controller)."""
    varied = what_varies(study, vehicle, comp)
    if varied or runs == 1:
        return varied
    why = ("no --study was given, and the default study varies nothing"
           if study_source is None else
           "every spread of this study is zero or has nothing to act on")
    raise ConfigError(
        "--study" if study_source is None else study_source,
        f"nothing varies between the runs: {why}, and scenario '{comp.name}' has no turbulence "
        f"or sensor noise, so all {runs} runs would fly the same plant and the statistics "
        "would be those of one run (std 0, mean = p95 = CVaR). Give a study file that varies "
        "something (--study FILE; `quadrobust init study study.toml` writes a commented "
        "template), or --runs 1 for the nominal run of each controller")
