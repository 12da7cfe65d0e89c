"""The `[wind]` and `[sensors]` tables of a scenario (docs/scenarios.md): strict models.

Both are off by default, so a scenario without them flies exactly as before (the same bits).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from quadrobust.config import StrictModel
from quadrobust.scenario.pieces import Piece, check_order, piece_list

MAX_LATENCY = 1000  # control periods of sensor latency (1 s at 1 kHz)
MAX_GUSTS = 100

Vector3 = tuple[float, float, float]


MIN_DIRECTION = 1e-12  # a gust direction's norm must reach it (the zero vector has none)
MAX_WIND = 1000.0  # m/s: no wind speed, gust or turbulence intensity beyond it


def _three(v: Any, scalar: bool) -> Any:
    """Three numbers; a scalar is shorthand for the same value on the three axes (`scalar`)."""
    if scalar and isinstance(v, int | float) and not isinstance(v, bool):
        return (v, v, v)
    if isinstance(v, list | tuple):
        if len(v) != 3:
            raise ValueError(f"expected 3 numbers (x, y, z or u, v, w), got {len(v)}")
        return tuple(v)
    raise ValueError("expected 3 numbers (x, y, z or u, v, w)" + (" or one number" if scalar
                                                                 else ""))


def _vector(v: Any) -> Any:
    return _three(v, scalar=True)


def _number_or(word: str, unit: str) -> Any:
    def check(v: Any) -> Any:
        if v == word or (isinstance(v, int | float) and not isinstance(v, bool)):
            return v
        raise ValueError(f'expected a number ({unit}) or "{word}"')
    return check


class MeanWind(StrictModel):
    """The mean wind, world frame (m/s), as piecewise expressions of t like the disturbances."""

    x: list[Piece] = [Piece(expr="0")]
    y: list[Piece] = [Piece(expr="0")]
    z: list[Piece] = [Piece(expr="0")]

    _pre = field_validator("x", "y", "z", mode="before")(piece_list)
    _order = field_validator("x", "y", "z")(lambda v: check_order(v))


class Turbulence(StrictModel):
    """Dryden or von Karman turbulence (MIL-F-8785C low-altitude form, model/weather.py).

    Either `intensity` (light / moderate / severe: W20 = 15 / 30 / 45 knots) with the altitude,
    or explicit `sigma` (m/s) and `length` (m) for the u, v, w components."""

    model: Literal["none", "dryden", "von_karman"] = "none"
    intensity: Literal["light", "moderate", "severe"] | None = None
    sigma: Vector3 | None = None  # m/s, u v w
    length: Vector3 | None = None  # m, u v w
    altitude: float | Literal["reference"] = "reference"  # m; "reference": mean reference z
    airspeed: float | Literal["auto"] = "auto"  # m/s; "auto": mean |dr/dt - mean wind|

    _vec = field_validator("sigma", "length", mode="before")(_vector)
    _alt = field_validator("altitude", mode="before")(_number_or("reference", "m"))
    _air = field_validator("airspeed", mode="before")(_number_or("auto", "m/s"))

    @field_validator("sigma")
    @classmethod
    def _sigma(cls, v: Vector3 | None) -> Vector3 | None:
        if v is not None and (min(v) < 0.0 or max(v) > MAX_WIND):
            raise ValueError(f"the intensities must lie in [0, {MAX_WIND:g}] m/s")
        return v

    @field_validator("length")
    @classmethod
    def _length(cls, v: Vector3 | None) -> Vector3 | None:
        if v is not None and min(v) <= 0.0:
            raise ValueError("the scale lengths must be > 0 m")
        return v

    @field_validator("airspeed", "altitude")
    @classmethod
    def _positive(cls, v: float | str) -> float | str:
        if not isinstance(v, str) and v <= 0.0:
            raise ValueError("must be > 0")
        return v

    @model_validator(mode="after")
    def _choice(self) -> Turbulence:
        if self.model == "none":
            if self.intensity is not None or self.sigma is not None or self.length is not None \
                    or self.altitude != "reference" or self.airspeed != "auto":
                raise ValueError("intensity, sigma, length, altitude and airspeed need a model "
                                 "('dryden' or 'von_karman')")
            return self
        if self.intensity is not None and (self.sigma is not None or self.length is not None):
            raise ValueError("give either 'intensity' (sigma and length from the altitude) or "
                             "'sigma' with 'length', not both")
        if self.sigma is not None and self.altitude != "reference":
            raise ValueError("'altitude' sets the intensity and lengths of an 'intensity'; with "
                             "explicit sigma and length it would be ignored: leave it out")
        if self.intensity is None and self.sigma is None:
            raise ValueError(f"model '{self.model}' needs 'intensity' (light, moderate, "
                             "severe) or 'sigma' (m/s for u, v, w)")
        if self.sigma is not None and self.length is None:
            raise ValueError("explicit 'sigma' needs explicit 'length' (m for u, v, w)")
        return self

    @property
    def on(self) -> bool:
        return self.model != "none"


class Gust(StrictModel):
    """A discrete 1-cosine gust (W9): `amplitude` m/s along `direction`, starting at `onset` s;
    `shape` "rise" reaches the amplitude after `length` s and holds it (MIL-F-8785C), "pulse"
    returns to zero after `length` s."""

    onset: float = Field(ge=0.0)
    length: float = Field(gt=0.0)
    amplitude: float = Field(ge=-MAX_WIND, le=MAX_WIND)  # m/s
    direction: Vector3 = (1.0, 0.0, 0.0)
    shape: Literal["rise", "pulse"] = "rise"

    _vec = field_validator("direction", mode="before")(lambda v: _three(v, scalar=False))

    @field_validator("direction")
    @classmethod
    def _unit(cls, v: Vector3) -> Vector3:
        if not math.hypot(*v) >= MIN_DIRECTION:  # hypot: no overflow for huge entries
            raise ValueError(f"the direction's length must be at least {MIN_DIRECTION:g} (any "
                             "scale; it is normalised), got "
                             f"{math.hypot(*v):.3g}")
        return v

    def unit_direction(self) -> tuple[float, float, float]:
        n = math.hypot(*self.direction)
        return (self.direction[0] / n, self.direction[1] / n, self.direction[2] / n)


class Wind(StrictModel):
    mean: MeanWind = MeanWind()
    turbulence: Turbulence = Turbulence()
    gust: list[Gust] = Field(default_factory=list, max_length=MAX_GUSTS)

    def is_calm(self) -> bool:
        """No wind at all: the engine skips the wind (the same bits as before)."""
        zero = all(len(p) == 1 and p[0].expr in ("0", 0, 0.0) for p in
                   (self.mean.x, self.mean.y, self.mean.z))
        return zero and not self.turbulence.on and not self.gust


class SensorChannel(StrictModel):
    """One measured quantity's three axes: white noise, a constant initial bias and a random-walk
    bias, in the quantity's units (position m, velocity m/s, attitude rad, rate rad/s)."""

    noise: Vector3 = (0.0, 0.0, 0.0)  # standard deviation per sample
    bias: Vector3 = (0.0, 0.0, 0.0)  # initial bias
    bias_walk: Vector3 = (0.0, 0.0, 0.0)  # random-walk intensity, units per sqrt(s)

    _vec = field_validator("noise", "bias", "bias_walk", mode="before")(_vector)

    @field_validator("noise", "bias_walk")
    @classmethod
    def _nonneg(cls, v: Vector3) -> Vector3:
        if min(v) < 0.0:
            raise ValueError("standard deviations must be >= 0")
        return v


QUANTITIES = ("position", "velocity", "attitude", "rate")  # the Euler view's four triples


class Sensors(StrictModel):
    """What the controller sees: the true Euler view sampled every `1/rate` s (sample and hold;
    default the control rate), with noise and bias, delivered `latency` control periods late."""

    position: SensorChannel = SensorChannel()
    velocity: SensorChannel = SensorChannel()
    attitude: SensorChannel = SensorChannel()
    rate: SensorChannel = SensorChannel()
    latency: int = Field(0, ge=0, le=MAX_LATENCY)  # control periods
    sample_rate: float | None = Field(None, gt=0.0)  # Hz; None: every control sample
