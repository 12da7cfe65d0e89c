"""Vehicle parameters (spec §5), presets as TOML files, and packing into the kernel vector."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from quadrobust.config import StrictModel, merge, read_toml, validate
from quadrobust.errors import ConfigError
from quadrobust.model import layout as L

UNITS = {
    "mass": "kg", "gravity": "m/s^2", "arm_length": "m", "Ixx": "kg m^2", "Iyy": "kg m^2",
    "Izz": "kg m^2", "Jr": "kg m^2", "thrust_factor": "N s^2", "drag_factor": "N m s^2",
    "k_dx": "N s/m", "k_dy": "N s/m", "k_dz": "N s/m", "k_dphi": "N m s^2",
    "k_dtheta": "N m s^2", "k_dpsi": "N m s^2", "omega_min": "rad/s", "omega_max": "rad/s",
    "rotor_drag": "N s/(m rad)",
}


class RotorLimits(StrictModel):
    """Optional rotor-speed limits. When enabled, the applied inputs are the forward mix of the
    clipped rotor speeds (spec §3.5 step 6)."""

    enabled: bool = False
    omega_min: float = Field(0.0, ge=0.0)
    thrust_to_weight: float = Field(2.0, gt=1.0)
    omega_max: float | None = Field(None, gt=0.0)


class Vehicle(StrictModel):
    name: str = "custom"
    title: str = ""
    source: str = ""
    mass: float = Field(gt=0.0)
    gravity: float = Field(gt=0.0)
    arm_length: float = Field(gt=0.0)
    Ixx: float = Field(gt=0.0)
    Iyy: float = Field(gt=0.0)
    Izz: float = Field(gt=0.0)
    Jr: float = Field(ge=0.0)
    thrust_factor: float = Field(gt=0.0)
    drag_factor: float = Field(gt=0.0)
    k_dx: float = Field(ge=0.0)
    k_dy: float = Field(ge=0.0)
    k_dz: float = Field(ge=0.0)
    k_dphi: float = Field(ge=0.0)
    k_dtheta: float = Field(ge=0.0)
    k_dpsi: float = Field(ge=0.0)
    angular_drag: Literal["chapter", "physical"] = "chapter"
    rotor_drag: float = Field(0.0, ge=0.0)  # k_rd: H force -k_rd Omega_i v_air (rigid body)
    rotor_limits: RotorLimits = RotorLimits()

    @property
    def hover_speed(self) -> float:
        """Omega_hover = sqrt(m g / (4 b)), rad/s (spec §5)."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.thrust_factor))

    @property
    def omega_max(self) -> float:
        lim = self.rotor_limits
        if lim.omega_max is not None:
            return lim.omega_max
        return math.sqrt(lim.thrust_to_weight) * self.hover_speed

    def resolved(self) -> dict[str, Any]:
        """Every field with its default filled in, plus the derived rotor limit."""
        data = self.model_dump()
        data["rotor_limits"]["omega_max"] = self.omega_max
        return data

    def pack(self) -> np.ndarray:
        """The float64 parameter vector the kernels read (layout in model/layout.py), with
        rotors that follow their command at once; model.actuators sets the motor model."""
        p = np.zeros(L.N_PARAMS)
        p[L.P.mass] = self.mass
        p[L.P.gravity] = self.gravity
        p[L.P.arm] = self.arm_length
        p[L.PARAMS.span("inertia")] = (self.Ixx, self.Iyy, self.Izz)
        p[L.P.Jr] = self.Jr
        p[L.P.thrust] = self.thrust_factor
        p[L.P.drag] = self.drag_factor
        p[L.PARAMS.span("k_d")] = (self.k_dx, self.k_dy, self.k_dz)
        p[L.PARAMS.span("k_ang")] = (self.k_dphi, self.k_dtheta, self.k_dpsi)
        p[L.P.drag_physical] = 1.0 if self.angular_drag == "physical" else 0.0
        p[L.P.rotor_drag] = self.rotor_drag
        p[L.P.limits_on] = 1.0 if self.rotor_limits.enabled else 0.0
        p[L.P.omega_min] = self.rotor_limits.omega_min
        p[L.P.omega_max] = self.omega_max
        if p[L.P.omega_max] <= p[L.P.omega_min]:
            raise ConfigError(self.name, "rotor_limits: omega_max must exceed omega_min")
        return derive(p)


def derive(p: np.ndarray) -> np.ndarray:
    """Fill the derived coefficients of a parameter vector (or an (N, N_PARAMS) array) in place
    from its primary entries (spec §1.1: a1..c3 and the reciprocals); returns it."""
    P = L.P
    ixx, iyy, izz = p[..., P.inertia], p[..., P.inertia + 1], p[..., P.inertia + 2]
    p[..., P.inv_mass] = 1.0 / p[..., P.mass]
    for j, inertia in enumerate((ixx, iyy, izz)):
        p[..., P.inv_inertia + j] = 1.0 / inertia
    p[..., P.a1] = (iyy - izz) / ixx
    p[..., P.a1 + 1] = (izz - ixx) / iyy
    p[..., P.a1 + 2] = (ixx - iyy) / izz
    p[..., P.a2] = p[..., P.Jr] / ixx
    p[..., P.a2 + 1] = p[..., P.Jr] / iyy
    for j, inertia in enumerate((ixx, iyy, izz)):
        p[..., P.a3 + j] = p[..., P.k_ang + j] / inertia
        p[..., P.k_d_m + j] = p[..., P.k_d + j] / p[..., P.mass]
    p[..., P.inv_4b] = 1.0 / (4.0 * p[..., P.thrust])
    p[..., P.inv_4d] = 1.0 / (4.0 * p[..., P.drag])
    p[..., P.inv_2bl] = 1.0 / (2.0 * p[..., P.thrust] * p[..., P.arm])
    tau = p[..., P.motor_tau]
    p[..., P.lag_on] = (tau > 0.0) * 1.0
    p[..., P.inv_tau] = np.where(tau > 0.0, 1.0 / np.where(tau > 0.0, tau, 1.0), 0.0)
    p[..., P.accel_on] = (p[..., P.accel_max] > 0.0) * 1.0
    return p


def vehicle_presets() -> list[str]:
    folder = resources.files("quadrobust.model") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _preset_path(name: str) -> Path:
    return Path(str(resources.files("quadrobust.model") / "presets" / f"{name}.toml"))


def vehicle_table(name_or_path: str, source: str) -> dict[str, Any]:
    """The raw [vehicle] table of a preset name or a user's vehicle file.

    A user's file may start from a preset with `base = "A"` and override any field.
    """
    if name_or_path in vehicle_presets():
        return read_toml(_preset_path(name_or_path))["vehicle"]
    path = Path(name_or_path)
    if not path.suffix == ".toml" and not path.exists():
        raise ConfigError(
            source,
            f"unknown vehicle '{name_or_path}'; presets: {', '.join(vehicle_presets())}, "
            "or give the path of a vehicle TOML file",
            key="vehicle",
        )
    doc = read_toml(path)
    if set(doc) != {"vehicle"}:
        extra = sorted(set(doc) - {"vehicle"})
        raise ConfigError(str(path), f"expected one table [vehicle], found {extra or 'none'}")
    table = doc["vehicle"]
    if not isinstance(table, dict):
        raise ConfigError(str(path), "expected a table", key="vehicle")
    table = dict(table)
    base = table.pop("base", None)
    if base is not None:
        if base not in vehicle_presets():
            raise ConfigError(str(path), f"unknown preset; presets: {vehicle_presets()}", key="vehicle.base")
        table = merge(vehicle_table(base, str(path)), table)
    return table


def load_vehicle(name_or_path: str = "A", overrides: dict[str, Any] | None = None,
                 source: str = "vehicle") -> Vehicle:
    """A preset name ('A', 'B') or a vehicle TOML path, with optional field overrides."""
    table = vehicle_table(name_or_path, source)
    if overrides:
        table = merge(table, overrides)
        return validate(Vehicle, table, source, prefix="vehicle_overrides")
    return validate(Vehicle, table, name_or_path if Path(name_or_path).suffix else source,
                    prefix="vehicle")
