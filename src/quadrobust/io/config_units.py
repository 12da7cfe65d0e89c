"""Units of the keys of scenario and vehicle files, for the comments `quadrobust show` writes.

Declared once here and read by path (table names, then the key); `*` matches any one name.
The vehicle's own units come from model/vehicle.py (UNITS), the single table of vehicle units.
"""

from __future__ import annotations

from fnmatch import fnmatchcase

from quadrobust.analysis.signal_table import signal_unit
from quadrobust.model import layout as L
from quadrobust.model.vehicle import UNITS as VEHICLE_UNITS

_STATE = {n: signal_unit(n) for n in L.STATE_NAMES}  # x .. dpsi: m, rad, m/s, rad/s
_ACCEL = {c: signal_unit(f"d_{c}") for c in L.CHANNELS}  # the disturbance accelerations
_SENSED = {"position": signal_unit("x"), "velocity": signal_unit("dx"),
           "attitude": signal_unit("phi"), "rate": signal_unit("dphi")}

SCENARIO_UNITS: dict[str, str] = {
    "actuators.omega_min": "rad/s", "actuators.omega_max": "rad/s",
    "actuators.motor_time_constant": "s", "actuators.max_acceleration": "rad/s^2",
    "simulation.duration": "s", "simulation.control_period": "s",
    "simulation.max_position": "m", "simulation.max_speed": "m/s and rad/s",
    "disturbance.defined_until": "s",
    "wind.mean.*": "m/s, world frame, expression of t in s",
    "wind.turbulence.sigma": "m/s (u, v, w)", "wind.turbulence.length": "m (u, v, w)",
    "wind.turbulence.altitude": "m, or \"reference\"",
    "wind.turbulence.airspeed": "m/s, or \"auto\"",
    "wind.gust": "onset s, length s, amplitude m/s",
    "sensors.latency": "control periods", "sensors.sample_rate": "Hz",
    **{f"initial_state.{k}": u for k, u in _STATE.items()},
    **{f"reference.{k}": f"{_STATE[k]}, expression of t in s" for k in ("x", "y", "z", "psi")},
    **{f"disturbance.{k}": f"{u}, expression of t in s" for k, u in _ACCEL.items()},
    **{f"sensors.{s}.{k}": u for s, u in _SENSED.items() for k in ("noise", "bias")},
    **{f"sensors.{s}.bias_walk": f"{u}/sqrt(s)" for s, u in _SENSED.items()},
    **{f"vehicle_overrides.{k}": u for k, u in VEHICLE_UNITS.items()},
    **{f"vehicle.{k}": u for k, u in VEHICLE_UNITS.items()},
    **{f"vehicle.rotor_limits.{k}": u for k, u in VEHICLE_UNITS.items() if k.startswith("omega")},
}


def scenario_unit(path: tuple[str, ...]) -> str | None:
    """The unit of the key at path (e.g. ("simulation", "duration") -> "s"), or None."""
    dotted = ".".join(path)
    if dotted in SCENARIO_UNITS:
        return SCENARIO_UNITS[dotted]
    for pattern, unit in SCENARIO_UNITS.items():
        if "*" in pattern and fnmatchcase(dotted, pattern):
            return unit
    return None
