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


def spread_varies(spread, nominal: float) -> bool:
    """A spread whose draws can differ from the nominal value in floating point: a positive
    width that is not lost when added to the nominal (a relative spread of 1e-20, or a normal
    truncated at 1e-300 sigmas, gives the nominal value in every run)."""
    if spread is None or not spread.sigma(nominal) > 0.0:
        return False
    reach = spread.half_width(nominal)
    return bool(np.isinf(reach) or nominal + reach != nominal or nominal - reach != nominal)


def _factor_can_be_nonzero(study: Study, name: str) -> bool:
    f = getattr(study.weather, name)
    return f.nominal != 0.0 or spread_varies(f.spread, f.nominal)


def _random_signals(study: Study, comp: CompiledScenario) -> tuple[bool, bool, bool]:
    """(turbulent, noisy, walking): the scenario's turbulence of non-zero intensity, its white
    sensor noise and its random-walk biases, each before the study's scale factors."""
    cw = comp.weather
    turbulent = (cw.wind_on and cw.weather[WX.turbulence_on] != 0.0
                 and bool(np.any(cw.weather[WEATHER.span("sigma")] > 0.0)))
    noisy = bool(np.any(cw.sensors[SENSORS.span("noise")] > 0.0))
    walking = bool(np.any(cw.sensors[SENSORS.span("walk")] > 0.0))
    return turbulent, noisy, walking


def what_varies(study: Study, vehicle: Vehicle, comp: CompiledScenario) -> list[str]:
    """The quantities that differ between runs (empty: every run would be the same run).

    A spread varies if its width (relative x nominal, or absolute) is positive; the
    disturbance scale only if the scenario has a disturbance; a latency range if max > min.
    The scenario varies by itself if it has turbulence of non-zero intensity or sensor noise
    or a random-walk bias (new streams per run), unless the study scales it to zero."""
    out = []
    for name, spread in sorted(study.vehicle.items()):
        if spread_varies(spread, float(getattr(vehicle, name))):
            out.append(f"vehicle.{name}")
    for name, spread in sorted(study.initial_state.items()):
        if spread_varies(spread, float(comp.x0[STATE_NAMES.index(name)])):
            out.append(f"initial_state.{name}")
    ds = study.disturbance
    has_disturbance = bool(np.any(comp.disturbance_samples) or np.any(comp.disturbance_stages))
    if spread_varies(ds.spread, ds.nominal) and has_disturbance:
        out.append("disturbance scale")
    for name in WEATHER_FACTORS:
        f = getattr(study.weather, name)
        if spread_varies(f.spread, f.nominal):
            out.append(f"weather.{name}")
    lat = study.weather.latency
    if lat is not None and lat.max > lat.min:
        out.append("weather.latency")
    tau = study.actuators.motor_time_constant
    if tau is not None and tau.max > tau.min:
        out.append("actuators.motor_time_constant")
    turbulent, noisy, walking = _random_signals(study, comp)
    if turbulent and _factor_can_be_nonzero(study, "turbulence_scale"):
        out.append("turbulence (the scenario's [wind.turbulence], new in every run)")
    if (noisy and _factor_can_be_nonzero(study, "noise_scale")) or walking:
        out.append("sensor noise (the scenario's [sensors], new in every run)")
    return out


def _why_the_scenario_does_not_vary(study: Study, comp: CompiledScenario) -> str:
    """Why the scenario's own random signals vary nothing: it has none, or the study scales
    them to zero (a noisy scenario with noise_scale nominal 0 must not read "has no noise")."""
    turbulent, noisy, _ = _random_signals(study, comp)
    signals = [s for s, on in (("turbulence", turbulent), ("sensor noise", noisy)) if on]
    factors = [f for f, on in (("turbulence_scale", turbulent), ("noise_scale", noisy)) if on]
    if not signals:
        return f"scenario '{comp.name}' has no turbulence or sensor noise"
    return (f"the study scales the {' and '.join(signals)} of scenario '{comp.name}' to zero "
            f"([weather] {' and '.join(factors)} of nominal 0 and no spread)")


def refuse_if_nothing_varies(study: Study, vehicle: Vehicle, comp: CompiledScenario, runs: int,
                             study_source: str | None) -> list[str]:
    """What varies; raises ConfigError when nothing does and more than one run is asked for
    (--runs 1 is the nominal run, flown once per controller)."""
    varied = what_varies(study, vehicle, comp)
    if varied or runs == 1:
        return varied
    why = ("no --study was given, and the default study varies nothing"
           if study_source is None else
           "every spread of this study is zero, lost in rounding, or has nothing to act "
           "on")
    raise ConfigError(
        "--study" if study_source is None else study_source,
        f"nothing varies between the runs: {why}, and "
        f"{_why_the_scenario_does_not_vary(study, comp)}, so all {runs} runs would fly the "
        "same plant and the statistics would be those of one run (std 0, mean = p95 = "
        "CVaR). Give a study file that varies something (--study FILE; `quadrobust init "
        "study study.toml` writes a commented template), or --runs 1 for the nominal run "
        "of each controller")
