"""Monte Carlo study files (TOML, validated like scenarios) and the per-run sampling.

Every run i draws from its own generator, spawned from the root seed as
``np.random.SeedSequence(seed).spawn(n)[i]``, in a fixed order of the declared quantities, so
run i's plant is the same whatever the number of threads, the chunking, or the controller
(common random numbers: every controller flies the same sampled plants).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator
from scipy import special

from quadrobust.analysis.sampling import check_sampling, unit_points
from quadrobust.config import StrictModel, read_toml, validate
from quadrobust.errors import ConfigError
from quadrobust.model import layout as L
from quadrobust.model.vehicle import Vehicle, derive
from quadrobust.scenario.weather_config import MAX_LATENCY

# vehicle parameters a study may vary: vehicle field -> index in the parameter vector
_ENTRY = {"thrust_factor": "thrust", "drag_factor": "drag"}  # field names the vector shortens
VEHICLE_PARAMETERS = {
    name: L.PARAMS.names.index(_ENTRY.get(name, name))
    for name in ("mass", "Ixx", "Iyy", "Izz", "Jr", "thrust_factor", "drag_factor", "k_dx",
                 "k_dy", "k_dz", "k_dphi", "k_dtheta", "k_dpsi", "rotor_drag")
}
MUST_BE_POSITIVE = {"mass", "Ixx", "Iyy", "Izz", "thrust_factor", "drag_factor"}
STATE_NAMES = L.STATE_NAMES
WEATHER_FACTORS = ("turbulence_scale", "gust_scale", "noise_scale")


class Spread(StrictModel):
    """Uniform: nominal +- spread. Normal: sigma = spread, truncated at `truncate` sigmas."""

    relative: float | None = Field(None, ge=0.0)
    absolute: float | None = Field(None, ge=0.0)
    distribution: Literal["uniform", "normal"] = "uniform"
    truncate: float | None = Field(None, gt=0.0)

    @model_validator(mode="after")
    def _one(self) -> Spread:
        if (self.relative is None) == (self.absolute is None):
            raise ValueError("give exactly one of 'relative' or 'absolute'")
        if self.distribution == "uniform" and self.truncate is not None:
            raise ValueError("'truncate' applies to the normal distribution only")
        return self

    def half_width(self, nominal: float) -> float:
        """Largest deviation from nominal the distribution can produce (inf if unbounded)."""
        s = self.relative * abs(nominal) if self.relative is not None else self.absolute
        if self.distribution == "uniform":
            return s
        return s * self.truncate if self.truncate is not None else math.inf

    def sigma(self, nominal: float) -> float:
        return self.relative * abs(nominal) if self.relative is not None else self.absolute


class DisturbanceScale(StrictModel):
    """Scaling of the disturbance amplitudes: one factor for all six channels, drawn per run."""

    nominal: float = Field(1.0, ge=0.0)
    spread: Spread | None = None


class _Range(StrictModel):
    """A quantity drawn per run from min..max; its subclasses declare the two bounds."""

    min: Any
    max: Any

    @model_validator(mode="after")
    def _order(self) -> _Range:
        if self.max < self.min:
            raise ValueError(f"max ({self.max}) must be >= min ({self.min})")
        return self


class LatencyRange(_Range):
    """A sensor latency drawn per run, uniform over the whole numbers min..max (periods)."""

    min: int = Field(ge=0, le=MAX_LATENCY)
    max: int = Field(ge=0, le=MAX_LATENCY)


class MotorRange(_Range):
    """A first-order motor time constant drawn per run, uniform over min..max (s), in place of
    the scenario's [actuators] motor_time_constant (experiments/montecarlo.py:
    check_motor_range holds both ends to the scenario's bounds)."""

    min: float = Field(ge=0.0, le=10.0)
    max: float = Field(ge=0.0, le=10.0)


class ActuatorSpread(StrictModel):
    """`[actuators]` of a study: what of the actuators is drawn per run."""

    motor_time_constant: MotorRange | None = None


class WeatherSpread(StrictModel):
    """`[weather]` of a study: factors on the scenario's turbulence intensities, gust amplitudes
    and sensor noise (standard deviations), and the sensor latency, drawn per run. Each run's
    wind and noise come from its own streams, the same for every controller."""

    turbulence_scale: DisturbanceScale = DisturbanceScale()
    gust_scale: DisturbanceScale = DisturbanceScale()
    noise_scale: DisturbanceScale = DisturbanceScale()
    latency: LatencyRange | None = None


class RotorLimitsOption(StrictModel):
    """A study's rotor limits; what is not given is the vehicle's own (rotor_limits)."""

    enabled: bool | None = None
    thrust_to_weight: float | None = Field(None, gt=1.0)


class Failure(StrictModel):
    """A run fails if it diverges or its whole-run 3-D position RMSE exceeds max_rmse_pos."""

    max_rmse_pos: float = Field(0.5, gt=0.0)


class StudyHeader(StrictModel):
    name: str = Field("study", min_length=1, max_length=100)
    description: str = ""
    # how the runs spread over the sampled quantities (analysis/sampling.py)
    sampling: Literal["random", "latin_hypercube", "sobol"] = "random"


class StatisticsOption(StrictModel):
    """`[statistics]`: the confidence level of every interval of the summary."""

    confidence: float = Field(0.95, ge=0.5, le=0.999)


class Study(StrictModel):
    study: StudyHeader = StudyHeader()
    vehicle: dict[str, Spread] = {}
    initial_state: dict[str, Spread] = {}
    disturbance: DisturbanceScale = DisturbanceScale()
    rotor_limits: RotorLimitsOption = RotorLimitsOption()
    weather: WeatherSpread = WeatherSpread()
    actuators: ActuatorSpread = ActuatorSpread()
    failure: Failure = Failure()
    statistics: StatisticsOption = StatisticsOption()

    @model_validator(mode="after")
    def _names(self) -> Study:
        for name in self.vehicle:
            if name not in VEHICLE_PARAMETERS:
                raise ValueError(f"vehicle.{name}: unknown parameter; allowed: "
                                 f"{', '.join(VEHICLE_PARAMETERS)}")
        for name in self.initial_state:
            if name not in STATE_NAMES:
                raise ValueError(f"initial_state.{name}: unknown state; allowed: "
                                 f"{', '.join(STATE_NAMES)}")
        return self


def load_study(path: str | None) -> Study:
    """The study file at `path`; None: the default study, which varies nothing (a Monte Carlo
    study without one is refused unless the scenario varies: analysis/study_variation.py)."""
    if path is None:
        return Study()
    return validate(Study, read_toml(Path(path)), str(path))


def with_sampling(study: Study, sampling: str | None) -> Study:
    """The study with its [study] sampling replaced by `sampling` (--sampling), if given."""
    if sampling is None:
        return study
    check_sampling(sampling, 1)
    return study.model_copy(update={"study": study.study.model_copy(
        update={"sampling": sampling})})


def check_physical(study: Study, vehicle: Vehicle, source: str) -> None:
    """Reject distributions that can produce a non-positive mass, inertia or factor, or a
    negative drag, rotor inertia or disturbance scale."""
    for name, spread in study.vehicle.items():
        nominal = float(getattr(vehicle, name))
        reach = spread.half_width(nominal)
        floor_ok = nominal - reach > 0 if name in MUST_BE_POSITIVE else nominal - reach >= 0
        if not floor_ok:
            what = "non-positive" if name in MUST_BE_POSITIVE else "negative"
            hint = ("state a truncation, e.g. truncate = 3, with truncate * spread < nominal"
                    if math.isinf(reach) else "reduce the spread")
            raise ConfigError(source, f"this distribution can produce a {what} {name} "
                              f"(nominal {nominal:g}, reach {reach:g}); {hint}",
                              key=f"vehicle.{name}")
    ds = study.disturbance
    if ds.spread is not None and ds.nominal - ds.spread.half_width(ds.nominal) < 0:
        raise ConfigError(source, "this distribution can produce a negative disturbance scale; "
                          "state a truncation or reduce the spread", key="disturbance.spread")
    for name in WEATHER_FACTORS:
        f = getattr(study.weather, name)
        if f.spread is not None and f.nominal - f.spread.half_width(f.nominal) < 0.0:
            raise ConfigError(source, f"this distribution can produce a negative {name}; "
                              "state a truncation or reduce the spread",
                              key=f"weather.{name}.spread")
    for name, spread in study.initial_state.items():
        if name in ("phi", "theta") and spread.half_width(0.0) >= math.pi / 2:
            raise ConfigError(source, f"the spread of {name} can reach pi/2 (Euler singularity); "
                              "state a truncation or reduce it", key=f"initial_state.{name}")


def _draw(rng: np.random.Generator, spread: Spread, nominal: float) -> float:
    if spread.distribution == "uniform":
        return nominal + spread.half_width(nominal) * (2.0 * rng.random() - 1.0)
    sigma = spread.sigma(nominal)
    if spread.truncate is None:
        return nominal + sigma * rng.standard_normal()
    return nominal + sigma * truncated_normal(rng.random(), spread.truncate)


def truncated_normal(u: float, a: float) -> float:
    """The standard normal truncated to [-a, a] at probability u in [0, 1), by its inverse CDF.

    One uniform per draw: bounded work for any a (rejection needs ~1/P(|z| <= a) tries, 1e12
    at a = 1e-12). The interval is symmetric, so F(z) = 1/2 + erf(z/sqrt2) / (2 erf(a/sqrt2))
    and z = sqrt2 * erfinv((2u - 1) erf(a/sqrt2)), accurate relative to a even when a is tiny
    (erf and erfinv are linear there, with no cancellation). u (a multiple of 2^-53) is moved
    to the middle of its step, exactly, so 2u - 1 lies in [-1 + 2^-53, 1 - 2^-53], symmetric
    and never -1: erfinv(-1) = -inf would become -a where erf(a/sqrt2) rounds to 1 (a > 8), a
    1e300-sigma draw for truncate = 1e300. The clip keeps the roundings inside the bound.
    """
    y = (2.0 * u - 1.0 + 2.0**-53) * math.erf(a / math.sqrt(2.0))
    z = math.sqrt(2.0) * float(special.erfinv(y))
    return min(max(z, -a), a)


def from_uniform(spread: Spread, nominal: float, u: float) -> float:
    """The value at probability u in [0, 1) of the distribution of `spread` about `nominal`
    (its inverse CDF): the mapping of a Latin hypercube or Sobol coordinate."""
    if spread.distribution == "uniform":
        return nominal + spread.half_width(nominal) * (2.0 * u - 1.0)
    a = math.inf if spread.truncate is None else spread.truncate
    return nominal + spread.sigma(nominal) * truncated_normal(u, a)


def _latency_from_uniform(lat: LatencyRange, u: float) -> float:
    span = lat.max - lat.min + 1  # equal probability 1/span for each whole number
    return float(lat.min + min(int(u * span), span - 1))


def _range_from_uniform(r: MotorRange, u: float) -> float:
    """min + (max - min) u, kept inside [min, max] against rounding."""
    return min(max(r.min + (r.max - r.min) * u, r.min), r.max)


def _draw_one(rng: np.random.Generator, label: str, what: Any, nominal: float) -> float:
    """A random-sampling draw of one quantity (one generator per run, in the fixed order)."""
    if label == "latency":
        return float(rng.integers(what.min, what.max + 1))
    if label == "motor_time_constant":
        return _range_from_uniform(what, float(rng.random()))
    return _draw(rng, what, nominal)


def _from_unit(label: str, what: Any, nominal: float, u: float) -> float:
    """A design point's value of one quantity at coordinate u in [0, 1)."""
    if label == "latency":
        return _latency_from_uniform(what, u)
    if label == "motor_time_constant":
        return _range_from_uniform(what, u)
    return from_uniform(what, nominal, u)


def _quantities(study: Study, vehicle: Vehicle, x0: np.ndarray) -> list[tuple[str, Any, float]]:
    """(label, spread or latency range, nominal) of every sampled quantity, in the fixed
    order of the draws: vehicle, initial state (each sorted), disturbance, weather, latency."""
    out: list[tuple[str, Any, float]] = []
    for name in sorted(study.vehicle):
        out.append((name, study.vehicle[name], float(getattr(vehicle, name))))
    for name in sorted(study.initial_state):
        out.append((f"x0_{name}", study.initial_state[name],
                    float(x0[STATE_NAMES.index(name)])))
    if study.disturbance.spread is not None:
        out.append(("disturbance_scale", study.disturbance.spread, study.disturbance.nominal))
    for name in WEATHER_FACTORS:  # after the others: older studies draw the same values
        f = getattr(study.weather, name)
        if f.spread is not None:
            out.append((name, f.spread, f.nominal))
    if study.weather.latency is not None:
        out.append(("latency", study.weather.latency, 0.0))
    if study.actuators.motor_time_constant is not None:  # last: older studies draw the same
        out.append(("motor_time_constant", study.actuators.motor_time_constant, 0.0))
    return out


def sample_runs(study: Study, vehicle: Vehicle, x0: np.ndarray, n: int, seed: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, float]], Vehicle]:
    """Plants (n, N_PARAMS), initial states (n, 12), disturbance scales (n, 6) and the sampled
    values of each run. Random sampling: each run from its own generator spawned from `seed`;
    Latin hypercube and Sobol: one design of all n runs from `seed` (analysis/sampling.py)."""
    if n <= 0:
        raise ConfigError("--runs", f"a study needs at least one run, got {n}")
    method = study.study.sampling
    check_sampling(method, n)
    limits = study.rotor_limits
    update: dict[str, object] = {}
    if limits.enabled is not None:
        update["enabled"] = limits.enabled
    if limits.thrust_to_weight is not None:  # the study's T/W replaces the vehicle's omega_max
        update.update(thrust_to_weight=limits.thrust_to_weight, omega_max=None)
    base = vehicle.model_copy(update={"rotor_limits": vehicle.rotor_limits.model_copy(
        update=update)})
    p0 = base.pack()
    plants = np.tile(p0, (n, 1))
    x0s = np.tile(x0, (n, 1))
    scales = np.full((n, 6), study.disturbance.nominal)
    quantities = _quantities(study, vehicle, x0)
    samples: list[dict[str, float]] = []
    if method == "random":
        for child in np.random.SeedSequence(seed).spawn(n):
            rng = np.random.default_rng(child)
            samples.append({label: _draw_one(rng, label, what, nominal)
                            for label, what, nominal in quantities})
    else:
        u = unit_points(method, n, len(quantities), seed)
        for i in range(n):
            samples.append({label: _from_unit(label, what, nominal, float(u[i, j]))
                            for j, (label, what, nominal) in enumerate(quantities)})
    for i, drawn in enumerate(samples):
        for label, v in drawn.items():
            if label in VEHICLE_PARAMETERS:
                plants[i, VEHICLE_PARAMETERS[label]] = v
            elif label.startswith("x0_"):
                x0s[i, STATE_NAMES.index(label[3:])] = v
            elif label == "disturbance_scale":
                scales[i, :] = v
    derive(plants)
    return plants, x0s, scales, samples, base
