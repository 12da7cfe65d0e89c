"""Metric labels, units and directions for the report, read by metric name.

The entries are those of the one metric table, analysis/metric_table.py: every metric of
analysis/metrics.py (window_metrics, event_metrics), of the summary rows of analysis/runs.py and
every whole-run metric of the engine has its label, its unit (human spelling) and which value is
best ("lower", "higher", "zero": closest to zero for a signed error, or None where no value is
better than another). Report tables whose header is a metric name show "label [unit]"; tables
that ask for it mark the best value of each metric column by its direction. The signal units
come from analysis/signal_table.py.
"""

from __future__ import annotations

from quadrobust.analysis.metric_table import AXES, INPUTS, METRICS, Metric
from quadrobust.analysis.signal_table import SIGNALS, SLIDING_UNITS

__all__ = ["AXES", "INPUTS", "LEAGUE", "METRICS", "Metric", "SIGNAL_UNITS", "SLIDING_UNITS",
           "better", "header", "league_header"]

# the units of the tracked channels, the 3-D position and the inputs (human spelling)
SIGNAL_UNITS: dict[str, str] = {**{n: SIGNALS[n][0] for n in AXES}, "pos": SIGNALS["x"][0],
                                **{n: SIGNALS[n][0] for n in INPUTS}}

# the league's metrics (docs/league.md), all lower-better; apart from METRICS, whose names a
# table header matches anywhere ("energy", "infeasible" mean other things in other tables)
LEAGUE: dict[str, Metric] = {
    "rmse": Metric("RMSE", "m", "lower", "3-D position RMSE, mean over the completed runs"),
    "worst": Metric("worst |e_pos|", "m", "lower", "largest |e_pos| after skip_initial"),
    "cvar": Metric("CVaR |e_pos|", "m", "lower", "CVaR at 0.95 of |e_pos| after skip_initial"),
    "energy": Metric("rotor energy", "J", "lower", "aerodynamic rotor energy (aero_energy)"),
    "input_tv": Metric("input TV (hover-scaled)", "-", "lower",
                       "total variation of the inputs, each over its hover scale"),
    "infeasible": Metric("infeasible share", "-", "lower",
                         "share of the run with an infeasible Omega^2"),
    "failure": Metric("failure rate", "-", "lower", "share of the entry's runs that failed"),
}


def league_header(name: str) -> str:
    m = LEAGUE[name]
    return f"{m.label} [{m.unit}]"


def header(name: str) -> str:
    """The column header of a metric: 'label [unit]'; any other header unchanged."""
    m = METRICS.get(name)
    if m is None:
        return name
    return f"{m.label} [{m.unit}]"


def better(name: str) -> str | None:
    """Which value of metric `name` is best ("lower", "higher", "zero"), None if not a metric."""
    m = METRICS.get(name)
    return m.better if m else None
