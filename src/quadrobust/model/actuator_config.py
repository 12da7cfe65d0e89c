"""The `[actuators]` table of a scenario (model/actuators.py has the kernels; this module
imports no Numba, so that reading a scenario does not load them)."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from quadrobust.config import StrictModel


class Actuators(StrictModel):
    """The `[actuators]` table of a scenario. Unset limits take the vehicle's `rotor_limits`."""

    rotor_limits: bool | None = None
    omega_min: float | None = Field(None, ge=0.0)
    omega_max: float | None = Field(None, gt=0.0)
    motor_time_constant: float = Field(0.0, ge=0.0, le=10.0)  # s; 0: no motor dynamics
    max_acceleration: float = Field(0.0, ge=0.0)  # rad/s^2; 0: none

    @model_validator(mode="after")
    def _order(self) -> Actuators:
        if (self.omega_min is not None and self.omega_max is not None
                and self.omega_max <= self.omega_min):
            raise ValueError("omega_max must exceed omega_min")
        if self.max_acceleration > 0.0 and self.motor_time_constant == 0.0:
            raise ValueError("max_acceleration needs motor_time_constant > 0 (rotors without "
                             "dynamics change speed at once)")
        if not math.isfinite(self.max_acceleration):
            raise ValueError("max_acceleration must be finite (0 for none)")
        return self

