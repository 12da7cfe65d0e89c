"""Results with labelled signals, a status and the whole-run metrics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadrobust.engine import layout as E


def status_text(code: int, t_stop: float) -> str:
    text = E.STATUS_TEXT.get(int(code), f"unknown status {code}")
    return text if code == E.STATUS_OK else f"{text} at t = {t_stop:.4f} s"


def metrics_from_accumulators(acc: np.ndarray, duration: float) -> dict[str, float]:
    """Whole-run metrics of spec §7 from the in-kernel accumulators (one run)."""
    a = dict(zip(E.ACCUMULATORS, (float(v) for v in acc), strict=True))
    n = max(a["n_samples"], 1.0)
    dt = duration / n
    for key in ("ise", "iae", "itae", "energy", "aero_energy"):  # sums kept without dt
        for name in a:
            if name == key or name.startswith(key + "_"):
                a[name] *= dt
    out: dict[str, float] = {}
    for c in E.TRACKED:
        out[f"rmse_{c}"] = float(np.sqrt(a[f"ise_{c}"] / duration))
        for m in ("ise", "iae", "itae", "emax"):
            out[f"{m}_{c}"] = a[f"{m}_{c}"]
    out["rmse_pos"] = float(np.sqrt(a["sumsq_pos"] / n))
    for key in a:
        if key.startswith(("tv_", "energy_", "umax_")):
            out[key] = a[key]
    out["infeasible_time"] = a["infeasible_samples"] * dt
    out["negative_omega_sq_time"] = a["negative_omega_sq_samples"] * dt
    out["peak_omega"] = a["peak_omega"]
    out["max_tilt"] = a["max_tilt"]
    out["aero_energy"] = a["aero_energy"]
    return out


@dataclass
class Result:
    """One run: the logged signals (one row per logged control sample), status and metrics.

    `result["x"]` is a column by name (LOG_COLUMNS, then the controller's diagnostics).
    """

    scenario: str
    controller: str
    columns: tuple[str, ...]
    data: np.ndarray  # (rows, len(columns))
    status_code: int
    t_stop: float
    metrics: dict[str, float]
    config: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no signal '{name}'; signals: {', '.join(self.columns)}") from None

    @property
    def t(self) -> np.ndarray:
        return self["t"]

    @property
    def ok(self) -> bool:
        return self.status_code == E.STATUS_OK

    @property
    def status(self) -> str:
        return status_text(self.status_code, self.t_stop)

    def to_xarray(self) -> Any:
        """The run as an xarray Dataset: time coordinate (s), the rotor speeds on a `rotor`
        dimension, units and long names as attributes (io/views.py; needs xarray)."""
        from quadrobust.io.views import result_to_xarray

        return result_to_xarray(self)

    def to_dataframe(self) -> Any:
        """The run as a pandas DataFrame indexed by time (s), one column per signal;
        `df.attrs["units"]` and `df.attrs["long_names"]` map columns to units (io/views.py)."""
        from quadrobust.io.views import result_to_dataframe

        return result_to_dataframe(self)


@dataclass
class BatchResult:
    """N runs of one scenario: status (N, 4), metrics per run, optional decimated logs."""

    scenario: str
    controller: str
    status: np.ndarray
    accumulators: np.ndarray
    duration: float
    columns: tuple[str, ...]
    logs: np.ndarray | None = None
    plant_model: str = "chapter"
    engine: str = ""  # which batch kernel flew it: the lanes, or per-vehicle and why

    def metrics(self, i: int) -> dict[str, float]:
        dur = min(self.duration, float(self.status[i, 2])) or self.duration
        return metrics_from_accumulators(self.accumulators[i], dur)
