"""Units and long names of every logged signal, whole-run metric and sampled parameter, in the
spelling the CSV sidecar, NetCDF, .mat and the xarray/pandas views write.

Units are UDUNITS-2 spellings (CF conventions 1.10, section 3.1): "m", "rad", "m s-1",
"rad s-2", "N m", "1" for a dimensionless number. They are derived here, by udunits(), from the
one table of each kind, which holds the human spelling ("m/s", "rad/s^2", "-"):
analysis/signal_table.py (signals, diagnostics), analysis/metric_table.py (metrics) and
model/vehicle.py UNITS (vehicle parameters). A name no table knows (a plugin's controller
diagnostic) gets "1" and a long name that says so: a unit is never left empty.
"""

from __future__ import annotations

import re

from quadrobust.analysis import metric_table as MT
from quadrobust.analysis import signal_table as ST
from quadrobust.model.vehicle import UNITS as VEHICLE_UNITS

# the unit symbols a table may use (SI and the radian; UDUNITS-2 knows each by this symbol)
SYMBOLS = frozenset({"m", "s", "kg", "g", "N", "J", "W", "Hz", "rad", "K", "A", "V", "Pa"})
_SYMBOL = re.compile(r"[A-Za-z]+")
_POWER = re.compile(r"\^(-?\d+)")
_SPACE = re.compile(r" +")


class _Reader:
    """Recursive-descent reader of a human unit:
    unit = product ["/" product]; product = factor {" " factor};
    factor = (symbol | "(" unit ")") ["^" integer]; "1/..." is a pure reciprocal."""

    def __init__(self, text: str) -> None:
        self.text, self.pos = text, 0

    def fail(self, what: str) -> ValueError:
        return ValueError(f"unit {self.text!r}: {what} at character {self.pos + 1} (expected "
                          f"symbols {', '.join(sorted(SYMBOLS))} joined by single spaces, "
                          "'^' and an integer power, at most one '/', parentheses)")

    def unit(self) -> dict[str, int]:
        powers = self.product(numerator=True)
        if self.text.startswith("/", self.pos):
            self.pos += 1
            for sym, p in self.product(numerator=False).items():
                powers[sym] = powers.get(sym, 0) - p
            if self.text.startswith("/", self.pos):
                raise self.fail("a second '/'")
        return powers

    def product(self, numerator: bool) -> dict[str, int]:
        if numerator and self.text.startswith("1/", self.pos):
            self.pos += 1
            return {}
        powers: dict[str, int] = {}
        while True:
            for sym, p in self.factor().items():
                powers[sym] = powers.get(sym, 0) + p
            space = _SPACE.match(self.text, self.pos)
            if not space:
                return powers
            self.pos = space.end()

    def factor(self) -> dict[str, int]:
        if self.text.startswith("(", self.pos):
            self.pos += 1
            inner = self.unit()
            if not self.text.startswith(")", self.pos):
                raise self.fail("an unclosed '('")
            self.pos += 1
        else:
            m = _SYMBOL.match(self.text, self.pos)
            if not m:
                raise self.fail("no unit symbol")
            if m.group() not in SYMBOLS:
                raise self.fail(f"the unknown symbol {m.group()!r}")
            inner, self.pos = {m.group(): 1}, m.end()
        power = _POWER.match(self.text, self.pos)
        k = 1
        if power:
            k, self.pos = int(power.group(1)), power.end()
        return {sym: p * k for sym, p in inner.items()}


def udunits(human: str) -> str:
    """The UDUNITS-2 spelling of a unit in the human spelling of the tables:
    "m/s^2" -> "m s-2", "(N m)^2 s" -> "N2 m2 s", "N s/(m rad)" -> "N s m-1 rad-1",
    "1/s" -> "s-1", "-" or "" -> "1", "%" -> "%". Powers of a repeated symbol add up, in the
    order the symbols first appear. ValueError for anything else (a new odd unit is caught)."""
    if human in ("", "-", "1"):
        return "1"
    if human == "%":
        return "%"
    reader = _Reader(human)
    powers = reader.unit()
    if reader.pos != len(human):
        raise reader.fail(f"unexpected {human[reader.pos:]!r}")
    parts = [sym if p == 1 else f"{sym}{p}" for sym, p in powers.items() if p != 0]
    return " ".join(parts) or "1"


def _udunits_table(table: dict[str, tuple[str, str]]) -> dict[str, tuple[str, str]]:
    return {name: (udunits(u), long) for name, (u, long) in table.items()}


# name -> (unit, long name); the logged base columns (engine/layout.py LOG) and plant states
SIGNALS: dict[str, tuple[str, str]] = _udunits_table(ST.SIGNALS)

# CF standard names (CF standard name table) where one exists
# (the world frame's x and y are not tied to east and north, so the wind has none)
STANDARD_NAMES = {"t": "time"}

_DIAG = ST.DIAG
# the built-in controllers' diagnostics (control/*.py DIAGNOSTICS) whose unit is known
DIAGNOSTICS: dict[str, tuple[str, str]] = _udunits_table(ST.DIAGNOSTICS)

# whole-run metrics (engine/result.py metrics_from_accumulators; rectangle rule over samples)
METRICS: dict[str, tuple[str, str]] = {name: (udunits(m.unit), m.long_name)
                                       for name, m in MT.METRICS.items() if m.whole_run}

# vehicle parameters (model/vehicle.py UNITS, here in UDUNITS spelling)
VEHICLE: dict[str, str] = {name: udunits(u) for name, u in VEHICLE_UNITS.items()}


def describe(name: str) -> tuple[str, str]:
    """(unit, long name) of a logged signal; never an empty unit."""
    if name in SIGNALS:
        return SIGNALS[name]
    if name in DIAGNOSTICS:
        return DIAGNOSTICS[name]
    if name.endswith("_meas") and name[:-5] in SIGNALS:
        unit, long = SIGNALS[name[:-5]]
        return unit, f"measured {long} (the view the controller used: noise, bias, delay)"
    return "1", f"{_DIAG} '{name}' (unit not declared by the controller)"


def unit(name: str) -> str:
    return describe(name)[0]


def long_name(name: str) -> str:
    return describe(name)[1]


def standard_name(name: str) -> str | None:
    return STANDARD_NAMES.get(name)


def describe_quantity(name: str) -> tuple[str, str]:
    """(unit, long name) of a per-run table column: a metric, a sampled parameter or a signal."""
    if name in METRICS:
        return METRICS[name]
    if name in VEHICLE:
        return VEHICLE[name], f"sampled vehicle parameter {name}"
    if name.startswith("x0_") and name[3:] in SIGNALS:
        unit, long = SIGNALS[name[3:]]
        return unit, f"sampled initial {long}"
    if name == "latency":
        return "1", "sampled sensor latency (whole control periods)"
    if name == "motor_time_constant":
        return "s", "first-order motor time constant of the run"
    if name.endswith("_scale"):
        return "1", f"sampled scale factor {name}"
    if name in SIGNALS or name in DIAGNOSTICS:
        return describe(name)
    return "1", f"sampled parameter {name} (unit not declared)"


# the units of 0.2/0.3 files (kept for readers of the old spelling): name -> unit
UNITS = {name: unit(name) for name in SIGNALS}
