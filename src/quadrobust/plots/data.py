"""What a figure draws of one run, as plain picklable data (a RunRecord holds compiled
controllers and cannot cross to a worker process): the logged columns the figures use, the
disturbance onsets, the rotor limits and the summary row."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

STATE = ("x", "y", "z", "phi", "theta", "psi")
COLUMNS = (*STATE, "x_ref", "y_ref", "z_ref", "psi_ref", "phi_ref", "theta_ref",
           "u_m", "u_phi", "u_theta", "u_psi",
           *(f"w{i}" for i in range(1, 5)), *(f"w{i}_cmd" for i in range(1, 5)),
           *(f"s_{q}" for q in STATE), *(f"{q}_meas" for q in STATE))


@dataclass
class FigureRun:
    """One run as the figures see it."""

    controller: str
    scenario: str
    variant: str
    t: np.ndarray
    columns: dict[str, np.ndarray]
    onsets: list[float]
    omega_min: float
    omega_max: float
    limits_enabled: bool
    summary: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def has(self, name: str) -> bool:
        return name in self.columns


def from_record(r: Any) -> FigureRun:
    """A RunRecord (analysis.runs) as a FigureRun. The rotor limits the run flew with: the
    scenario's [actuators] settings where given, else the vehicle's rotor_limits
    (model/vehicle.py: omega_min, and omega_max, set or from the thrust-to-weight ratio), as
    model/actuators.py packs them."""
    res = r.result
    plant = res.config["plant"]
    act = getattr(r.loaded.config, "actuators", None)
    lo = act.omega_min if act is not None and act.omega_min is not None else \
        plant.rotor_limits.omega_min
    hi = act.omega_max if act is not None and act.omega_max is not None else plant.omega_max
    on = act.rotor_limits if act is not None and act.rotor_limits is not None else \
        plant.rotor_limits.enabled
    cols = {c: np.asarray(res[c]) for c in COLUMNS if c in res.columns}
    onsets = sorted({float(e.time) for e in r.events if e.kind == "disturbance"})
    return FigureRun(controller=r.controller, scenario=r.scenario, variant=r.variant,
                     t=np.asarray(res.t), columns=cols, onsets=onsets,
                     omega_min=float(lo), omega_max=float(hi), limits_enabled=bool(on),
                     summary=dict(r.summary))


def as_runs(runs: list[Any]) -> list[FigureRun]:
    return [r if isinstance(r, FigureRun) else from_record(r) for r in runs]
