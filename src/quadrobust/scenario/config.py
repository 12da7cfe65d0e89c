"""Scenario files: strict pydantic models of the TOML format (see docs/scenarios.md).

A scenario states the vehicle preset and overrides, the initial state, the duration, the control
period, the RK sub-steps, the reference of x, y, z, psi and the disturbance of each of the six
channels as ordered pieces ``{until = ..., expr = "..."}``, and every choice where the chapter is
silent as an explicit key.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from quadrobust.config import StrictModel, merge, read_toml, validate
from quadrobust.errors import ConfigError
from quadrobust.model.actuator_config import Actuators
from quadrobust.model.vehicle import Vehicle, load_vehicle
from quadrobust.scenario.pieces import Piece, check_order, piece_list
from quadrobust.scenario.weather_config import Sensors, Wind

MAX_SAMPLES = 50_000_000  # duration / control_period * substeps; far above any real scenario


class Signal(StrictModel):
    pieces: list[Piece]


class Simulation(StrictModel):
    duration: float = Field(gt=0.0)
    control_period: float = Field(0.001, gt=0.0)
    substeps: int = Field(1, ge=1, le=1000)
    integrator: Literal["rk4", "euler", "midpoint", "heun", "rk3"] = "rk4"
    max_position: float = Field(1.0e4, gt=0.0)  # m; beyond it the run stops as diverged
    max_speed: float = Field(1.0e3, gt=0.0)  # m/s and rad/s
    seed: int = Field(0, ge=0, le=2**63 - 1)  # every random signal of a run (wind, sensors)

    @model_validator(mode="after")
    def _grid(self) -> Simulation:
        # duration / control_period overflows to inf (1e300 / 1e-10, or any duration over the
        # smallest subnormal 5e-324), and round(inf) raises: test finiteness and size first.
        n = self.duration / self.control_period
        if not math.isfinite(n) or n * self.substeps > MAX_SAMPLES:
            shown = (f"= {n * self.substeps:.3g} integration steps" if math.isfinite(n) else
                     "is not finite (the division overflows): far too many integration steps")
            raise ValueError(
                f"duration / control_period * substeps {shown}, more than the {MAX_SAMPLES} "
                f"allowed (duration {self.duration} s, control_period {self.control_period} s)"
            )
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise ValueError(
                f"duration {self.duration} s is not a whole number of control periods "
                f"({self.control_period} s)"
            )
        # a duration far below one period passes the test above with round(n) = 0 steps
        if round(n) < 1:
            raise ValueError(
                f"duration {self.duration} s is shorter than one control period "
                f"({self.control_period} s)"
            )
        return self

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.control_period))  # finite and >= 1: see _grid


class InitialState(StrictModel):
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.0
    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    dphi: float = 0.0
    dtheta: float = 0.0
    dpsi: float = 0.0

    @model_validator(mode="after")
    def _tilt(self) -> InitialState:
        if abs(self.theta) >= math.pi / 2:
            raise ValueError("|theta| must be below pi/2 (the singularity of the ZYX Euler "
                             "angles)")
        if abs(self.phi) > math.pi:
            raise ValueError("|phi| must be at most pi")
        return self


def _piece_list_validator(v: Any) -> Any:
    return piece_list(v)


class Reference(StrictModel):
    x: list[Piece]
    y: list[Piece]
    z: list[Piece]
    psi: list[Piece]

    _pre = field_validator("x", "y", "z", "psi", mode="before")(_piece_list_validator)
    _order = field_validator("x", "y", "z", "psi")(lambda v: check_order(v))


class Disturbance(StrictModel):
    """Disturbance accelerations of the six channels (E1: m/s^2 and rad/s^2)."""

    x: list[Piece] = [Piece(expr="0")]
    y: list[Piece] = [Piece(expr="0")]
    z: list[Piece] = [Piece(expr="0")]
    phi: list[Piece] = [Piece(expr="0")]
    theta: list[Piece] = [Piece(expr="0")]
    psi: list[Piece] = [Piece(expr="0")]
    defined_until: float | None = Field(None, gt=0.0)
    beyond: Literal["hold", "zero"] = "hold"

    _pre = field_validator("x", "y", "z", "phi", "theta", "psi", mode="before")(
        _piece_list_validator)
    _order = field_validator("x", "y", "z", "phi", "theta", "psi")(lambda v: check_order(v))


class Header(StrictModel):
    name: str = Field(min_length=1, max_length=100)
    title: str = ""
    description: str = ""
    source: str = ""
    vehicle: str = "A"


BUILTIN_PLANTS = ("chapter", "rigid_body")  # model/plants/; a plugin may register more


class PlantSection(StrictModel):
    """`[plant]`: which equations of motion fly (model/plants/)."""

    model: str = Field("chapter", min_length=1, max_length=100)

    @field_validator("model")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in BUILTIN_PLANTS:
            from quadrobust.model.parts import plant_names  # loads the plant kernels

            if v not in plant_names():
                raise ValueError(f"unknown plant model '{v}'; registered: "
                                 f"{', '.join(plant_names())}")
        return v


class Scenario(StrictModel):
    scenario: Header
    vehicle_overrides: dict[str, Any] = {}
    plant: PlantSection = PlantSection()
    actuators: Actuators = Actuators()
    simulation: Simulation
    initial_state: InitialState = InitialState()
    reference: Reference
    disturbance: Disturbance = Disturbance()
    wind: Wind = Wind()
    sensors: Sensors = Sensors()

    @model_validator(mode="after")
    def _attitude(self) -> Scenario:
        if abs(self.initial_state.phi) >= math.pi / 2:
            from quadrobust.model.parts import get_plant

            if not get_plant(self.plant.model).all_attitudes:
                raise ValueError(f"initial_state.phi = {self.initial_state.phi:g}: |phi| must "
                                 f"be below pi/2 on the '{self.plant.model}' plant (Euler-angle "
                                 "singularity); a plant that flies every attitude (rigid_body) "
                                 "starts from any roll")
        return self

    @model_validator(mode="after")
    def _cover(self) -> Scenario:
        for group in ("reference", "disturbance", "wind.mean"):
            sig = self.wind.mean if group == "wind.mean" else getattr(self, group)
            for ch in type(sig).model_fields:
                pieces = getattr(sig, ch)
                if not isinstance(pieces, list):
                    continue
                end = pieces[-1].until_value
                if end < self.simulation.duration:
                    raise ValueError(
                        f"{group}.{ch}: pieces end at t = {end} s, before the duration "
                        f"{self.simulation.duration} s (omit 'until' on the last piece)"
                    )
        return self


def builtin_dir() -> Path:
    return Path(str(resources.files("quadrobust.scenario") / "builtin"))


def builtin_scenarios() -> list[str]:
    return sorted(p.stem for p in builtin_dir().glob("*.toml"))


def scenario_path(name_or_path: str) -> Path:
    if name_or_path in builtin_scenarios():
        return builtin_dir() / f"{name_or_path}.toml"
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise ConfigError(
            "SCENARIO",
            f"unknown scenario '{name_or_path}'; built-in: {', '.join(builtin_scenarios())}, "
            "or give the path of a scenario TOML file",
        )
    return path


class LoadedScenario:
    """A validated scenario together with its resolved vehicle and its source."""

    def __init__(self, config: Scenario, vehicle: Vehicle, source: str):
        self.config = config
        self.vehicle = vehicle
        self.source = source

    @property
    def name(self) -> str:
        return self.config.scenario.name

    def resolved(self) -> dict[str, Any]:
        """The scenario with every default filled in (a valid scenario file itself)."""
        return self.config.model_dump(mode="python")


def load_scenario(name_or_path: str, duration: float | None = None,
                  overrides: dict[str, Any] | None = None,
                  vehicle: Vehicle | None = None) -> LoadedScenario:
    """Load a built-in scenario by name or a scenario file by path, validated.

    `duration` replaces simulation.duration; `overrides` is merged into the raw table first
    (e.g. ``{"disturbance": {"beyond": "zero"}}``). `vehicle`, when given, is the resolved
    vehicle saved with the scenario (a partial job, a results folder): it is used as it is and
    the scenario's vehicle name and overrides are not read again.
    """
    path = scenario_path(name_or_path)
    data = read_toml(path)
    if overrides:
        data = merge(data, overrides)
    if duration is not None:
        data = merge(data, {"simulation": {"duration": float(duration)}})
    source = str(path) if name_or_path not in builtin_scenarios() else f"{name_or_path} ({path})"
    cfg = validate(Scenario, data, source)
    if vehicle is None:
        vehicle = load_vehicle(cfg.scenario.vehicle, dict(cfg.vehicle_overrides) or None, source)
    check_actuators(cfg, vehicle, source)
    return LoadedScenario(cfg, vehicle, source)


def motor_tau_problem(tau: np.ndarray, cfg: Scenario, item: str | None = "run") -> str | None:
    """What is wrong with per-run motor time constants (s) in place of the scenario's
    [actuators] motor_time_constant, or None: each finite, 0 (no motor dynamics) or from the RK
    sub-step to 10 s (check_actuators' bounds), and none 0 where the scenario sets a
    max_acceleration (which needs motor dynamics). The message names the first bad value and,
    with `item`, its index ("run 3")."""
    h = cfg.simulation.control_period / cfg.simulation.substeps
    for i, t in enumerate(np.asarray(tau, dtype=np.float64).ravel()):
        t = float(t)
        at = f"{t:g} s" + ("" if item is None else f" ({item} {i})")
        if not (math.isfinite(t) and 0.0 <= t <= 10.0):
            return f"{at}: a motor time constant is from 0 to 10 s"
        if 0.0 < t < h:  # explicit RK on dOmega/dt = -Omega/tau is unstable beyond h/tau ~ 2.8
            return (f"{at} is shorter than the RK sub-step {h:g} s (control_period / "
                    "substeps): the explicit integrator would be unstable or inaccurate; raise "
                    "simulation.substeps or give 0 for rotors without dynamics")
        if t == 0.0 and cfg.actuators.max_acceleration > 0.0:
            return (f"{at}: the scenario's actuators.max_acceleration needs motor dynamics (a "
                    "time constant above 0)")
    return None


def check_actuators(cfg: Scenario, vehicle: Vehicle, source: str) -> None:
    """The [actuators] settings against the vehicle and the integrator step."""
    act = cfg.actuators
    why = motor_tau_problem(np.array([act.motor_time_constant]), cfg, item=None)
    if why is not None:
        raise ConfigError(source, why, key="actuators.motor_time_constant")
    lo = act.omega_min if act.omega_min is not None else vehicle.rotor_limits.omega_min
    hi = act.omega_max if act.omega_max is not None else vehicle.omega_max
    if hi <= lo:
        lo_from = "actuators.omega_min" if act.omega_min is not None else \
            f"vehicle '{vehicle.name}' rotor_limits.omega_min"
        hi_from = "actuators.omega_max" if act.omega_max is not None else \
            f"vehicle '{vehicle.name}' rotor_limits (omega_max or thrust_to_weight)"
        raise ConfigError(source, f"omega_max = {hi:.6g} rad/s ({hi_from}) must exceed "
                          f"omega_min = {lo:.6g} rad/s ({lo_from})", key="actuators")
